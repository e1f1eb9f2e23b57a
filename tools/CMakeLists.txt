# tools: the terravol command-line program and the project's own generators
add_executable(terravol
  terravol.c
  tools_spec.c
  tools_contact.c
  tools_bench.c
  tools_wheel.c
  tools_plot.c
  tools_version.c
  tools_serve.c
  tools_bench_serve.c)
target_compile_definitions(terravol PRIVATE TV_VERSION="${PROJECT_VERSION}"
  TV_MESH_DIR="${PROJECT_SOURCE_DIR}/meshes")
target_link_libraries(terravol PRIVATE tv_serve_http tv_client tv_vehicle tv_engine tv_terrain tv_tire tv_warnings PkgConfig::JANSSON PkgConfig::PLPLOT
  embree assimp::assimp SUNDIALS::generic_shared OpenMP::OpenMP_C m)

# the generator of the wheel meshes committed in meshes/
add_executable(tv-gen-wheels gen_wheels.c)
target_link_libraries(tv-gen-wheels PRIVATE tv_terrain tv_warnings m)
