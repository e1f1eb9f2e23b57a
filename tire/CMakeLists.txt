# tire: wheel geometry (analytic shapes, meshes through assimp and Embree) and force laws
add_library(tv_tire
  tire_wheel.c
  tire_mesh.c
  tire_embree.c
  tire_force.c
  tire_spec.c
  tire_reference.c)
target_include_directories(tv_tire PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tv_tire PUBLIC tv_terrain PRIVATE tv_warnings embree assimp::assimp OpenMP::OpenMP_C m)
