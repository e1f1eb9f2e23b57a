# tools: the terravol command-line program and the project's own generators
# PLplot (found at the top level) draws the figures of wheel, drive and sim as PNG

add_executable(terravol
  terravol.c
  tools_spec.c
  tools_contact.c
  tools_bench.c
  tools_wheel.c
  tools_drive.c
  tools_sim.c
  tools_plot.c
  tools_import.c
  tools_info.c
  tools_export.c
  tools_bench_import.c
  tools_version.c
  tools_serve.c
  tools_bench_serve.c)
target_compile_definitions(terravol PRIVATE TV_VERSION="${PROJECT_VERSION}"
  TV_MESH_DIR="${PROJECT_SOURCE_DIR}/meshes" TV_DATA_DIR="${TV_DATA_DIR}")
target_link_libraries(terravol PRIVATE tv_serve_http tv_client tv_vehicle tv_engine tv_terrain tv_tire tv_ev tv_warnings
  PkgConfig::JANSSON PkgConfig::PLPLOT embree assimp::assimp SUNDIALS::generic_shared
  OpenMP::OpenMP_C m)

# the generator of the wheel meshes committed in meshes/
add_executable(tv-gen-wheels gen_wheels.c)
target_link_libraries(tv-gen-wheels PRIVATE tv_terrain tv_warnings m)

# the generator of the default Mars-yard ground committed in meshes/marsyard.obj
add_executable(tv-gen-marsyard gen_marsyard.c)
target_link_libraries(tv-gen-marsyard PRIVATE tv_terrain tv_warnings m)
