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

tv_test(test_terrain_grid SOURCES test_terrain_grid.c LIBS tv_terrain OpenMP::OpenMP_C)
tv_test(test_terrain_soil SOURCES test_terrain_soil.c LIBS tv_terrain)
tv_test(test_tire_mesh SOURCES test_tire_mesh.c LIBS tv_tire assimp::assimp)
tv_test(test_tire_force SOURCES test_tire_force.c LIBS tv_engine)
tv_test(test_engine_contact SOURCES test_engine_contact.c test_quadrature.c LIBS tv_engine)
tv_test(test_engine_slice SOURCES test_engine_slice.c test_quadrature.c LIBS tv_engine)
tv_test(test_vehicle_rig SOURCES test_vehicle_rig.c LIBS tv_vehicle)
tv_test(test_tools_contact SOURCES test_tools_contact.c LIBS tv_terrain)
add_dependencies(test_tools_contact terravol)
