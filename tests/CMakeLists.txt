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

# ev: the electric drivetrain
tv_test(test_ev_graph SOURCES test_ev_graph.c LIBS tv_ev)
tv_test(test_ev_sundials SOURCES test_ev_sundials.c LIBS tv_ev)
tv_test(test_ev_spline SOURCES test_ev_spline.c LIBS tv_ev)
tv_test(test_ev_motor SOURCES test_ev_motor.c LIBS tv_ev)
tv_test(test_ev_battery SOURCES test_ev_battery.c LIBS tv_ev)
tv_test(test_ev_gearbox SOURCES test_ev_gearbox.c LIBS tv_ev)
tv_test(test_ev_solar SOURCES test_ev_solar.c LIBS tv_ev)
tv_test(test_ev_aux SOURCES test_ev_aux.c LIBS tv_ev)
tv_test(test_ev_genset SOURCES test_ev_genset.c LIBS tv_ev)
tv_test(test_ev_control SOURCES test_ev_control.c LIBS tv_ev)
tv_test(test_ev_cycle SOURCES test_ev_cycle.c LIBS tv_ev)
tv_test(test_ev_json SOURCES test_ev_json.c LIBS tv_ev)
tv_test(test_ev_road SOURCES test_ev_road.c LIBS tv_ev)
tv_test(test_ev_rover SOURCES test_ev_rover.c LIBS tv_ev)
tv_test(test_tools_drive SOURCES test_tools_drive.c LIBS m)
add_dependencies(test_tools_drive terravol)
