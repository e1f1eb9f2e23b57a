# client: the C client of terravol serve, over libcurl (plus a standard-library Python example)
find_package(CURL REQUIRED)

add_library(tv_client client_http.c)
# the library's result types (tv_tire.h) are used, not its code: only the headers
target_include_directories(tv_client PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tire)
target_link_libraries(tv_client PUBLIC tv_terrain PRIVATE CURL::libcurl PkgConfig::JANSSON
  tv_warnings m)
