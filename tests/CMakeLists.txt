# tests: one cmocka program per source file it checks, registered with CTest
#   tv_test(NAME SOURCES... LIBS ...): builds tests/NAME from the sources and links cmocka
function(tv_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} ${CMOCKA_LIBRARIES} tv_warnings m)
  target_include_directories(${name} PRIVATE ${CMOCKA_INCLUDE_DIR})
  target_compile_definitions(${name} PRIVATE
    TV_DATA_DIR="${TV_DATA_DIR}" TV_MESH_DIR="${PROJECT_SOURCE_DIR}/meshes"
    TV_TOOL="$<TARGET_FILE:terravol>")
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES TIMEOUT 300)
endfunction()

tv_test(test_engine_contact SOURCES test_engine_contact.c test_quadrature.c LIBS tv_engine)

# the terrain import pipeline, its readers and its files
tv_test(test_terrain_file SOURCES test_terrain_file.c LIBS tv_terrain)
tv_test(test_terrain_las SOURCES test_terrain_las.c LIBS tv_terrain)
tv_test(test_terrain_pcd SOURCES test_terrain_pcd.c LIBS tv_terrain)
tv_test(test_terrain_ply SOURCES test_terrain_ply.c LIBS tv_terrain)
tv_test(test_terrain_xyz SOURCES test_terrain_xyz.c LIBS tv_terrain)
tv_test(test_terrain_gridding SOURCES test_terrain_gridding.c LIBS tv_terrain)
tv_test(test_terrain_octomap SOURCES test_terrain_octomap.c LIBS tv_terrain)
tv_test(test_terrain_mesh SOURCES test_terrain_mesh.c LIBS tv_terrain)
tv_test(test_terrain_dem SOURCES test_terrain_dem.c LIBS tv_terrain GDAL::GDAL)
tv_test(test_terrain_export SOURCES test_terrain_export.c LIBS tv_terrain PNG::PNG)
tv_test(test_terrain_import SOURCES test_terrain_import.c LIBS tv_terrain PkgConfig::JANSSON)
add_dependencies(test_terrain_import terravol)

# fuzz targets of the readers: not tests, built only on request (tools/fuzz.sh)
if(TV_FUZZ)
  add_subdirectory(fuzz)
endif()
