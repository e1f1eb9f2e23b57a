# serve: the contact engine as an HTTP/JSON service (terravol serve). tv_serve is the
# transport-free core (routes, store, contact, sessions, jobs) that the tests and the fuzz
# target drive directly; tv_serve_http adds the libmicrohttpd transport, its only user.
pkg_check_modules(MHD REQUIRED IMPORTED_TARGET libmicrohttpd)

set(core
  serve_api.c
  serve_json.c
  serve_paths.c
  serve_store.c
  serve_metrics.c
  serve_terrain.c
  serve_wheel.c
  serve_contact.c
  serve_jobs.c
  serve_job_wheel.c
  serve_job_sim.c
  serve_pool.c)
add_library(tv_serve ${core})
# the fuzz target compiles the core itself, instrumented (tests/CMakeLists.txt)
list(TRANSFORM core PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/)
set(TV_SERVE_CORE_SOURCES ${core} PARENT_SCOPE)
target_include_directories(tv_serve PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(tv_serve PRIVATE TV_VERSION="${PROJECT_VERSION}" _XOPEN_SOURCE=700)
target_link_libraries(tv_serve PUBLIC tv_vehicle tv_engine tv_tire tv_terrain PkgConfig::JANSSON
  Threads::Threads PRIVATE tv_warnings m)

add_library(tv_serve_http serve_http.c)
target_compile_definitions(tv_serve_http PRIVATE _XOPEN_SOURCE=700)
target_link_libraries(tv_serve_http PUBLIC tv_serve PRIVATE PkgConfig::MHD tv_warnings)
