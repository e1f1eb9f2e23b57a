# terrain: the heightfield, its layers, terrain files, the import pipeline (point readers,
# gridding, clean-up) and the adapters of the libraries it reads through: OctoMap
# (terrain_octomap.cpp), assimp and Embree (terrain_mesh.c), GDAL (terrain_gdal.c), libpng
# (terrain_png.c)
add_library(tv_terrain
  terrain_base.c
  terrain_grid.c
  terrain_make.c
  terrain_soil.c
  terrain_crc.c
  terrain_file.c
  terrain_export.c
  terrain_points.c
  terrain_las.c
  terrain_pcd.c
  terrain_lzf.c
  terrain_ply.c
  terrain_xyz.c
  terrain_pose.c
  terrain_gridding.c
  terrain_fill.c
  terrain_filter.c
  terrain_import.c
  terrain_mesh.c
  terrain_gdal.c
  terrain_png.c
  terrain_octomap.cpp)
target_include_directories(tv_terrain PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(tv_terrain PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_compile_definitions(tv_terrain PRIVATE TV_OCTOMAP_VERSION="${OCTOMAP_VERSION}"
  TV_VERSION="${PROJECT_VERSION}")
target_link_libraries(tv_terrain PUBLIC m PRIVATE PkgConfig::JANSSON tv_warnings OpenMP::OpenMP_C ${OCTOMAP_LIBRARIES}
  embree assimp::assimp GDAL::GDAL PNG::PNG Threads::Threads)
