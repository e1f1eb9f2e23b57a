# terrain: the heightfield, its layers, soil state and the shared base helpers
add_library(tv_terrain
  terrain_base.c
  terrain_grid.c
  terrain_make.c
  terrain_soil.c
  terrain_octomap.cpp)
target_include_directories(tv_terrain PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(tv_terrain PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_compile_definitions(tv_terrain PRIVATE TV_OCTOMAP_VERSION="${OCTOMAP_VERSION}")
target_link_libraries(tv_terrain PUBLIC m PRIVATE PkgConfig::JANSSON tv_warnings OpenMP::OpenMP_C ${OCTOMAP_LIBRARIES})
