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

# terravol serve: the real server over HTTP (C client, Python example, raw sockets), its request
# parser, and the load test (a program: 64 clients x 200 batches, prints latency p50/p99)
find_package(Python3 REQUIRED COMPONENTS Interpreter)
tv_test(test_serve_api SOURCES test_serve_api.c LIBS tv_client tv_serve PkgConfig::JANSSON Threads::Threads)
target_compile_definitions(test_serve_api PRIVATE TV_PYTHON="${Python3_EXECUTABLE}"
  TV_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(test_serve_api terravol)
tv_test(test_serve_json SOURCES test_serve_json.c LIBS tv_serve_http)
add_executable(test_serve_load test_serve_load.c)
target_link_libraries(test_serve_load PRIVATE tv_client tv_engine Threads::Threads tv_warnings m)
target_compile_definitions(test_serve_load PRIVATE TV_TOOL="$<TARGET_FILE:terravol>")
add_test(NAME test_serve_load COMMAND test_serve_load --clients 64 --batches 200 --threads 2)
set_tests_properties(test_serve_load PROPERTIES TIMEOUT 120)
add_dependencies(test_serve_load terravol)

# the libFuzzer target of the server's request handling: not a test, built only on request
# (-DTV_FUZZ=ON with clang; tools/fuzz_serve.sh builds and runs it)
if(TV_FUZZ)
  if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "TV_FUZZ needs clang: configure with CC=clang CXX=clang++ (tools/fuzz_serve.sh does)")
  endif()
  add_executable(fuzz_serve_request fuzz/fuzz_serve_request.c ${TV_SERVE_CORE_SOURCES})
  target_include_directories(fuzz_serve_request PRIVATE ${PROJECT_SOURCE_DIR}/serve)
  target_compile_definitions(fuzz_serve_request PRIVATE _XOPEN_SOURCE=700 TV_VERSION="fuzz")
  target_compile_options(fuzz_serve_request PRIVATE -fsanitize=fuzzer,address,undefined
    -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  target_link_options(fuzz_serve_request PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_serve_request PRIVATE tv_vehicle tv_engine tv_tire tv_terrain
    PkgConfig::JANSSON Threads::Threads tv_warnings m)
endif()
