# client: the C client of terravol serve, over libcurl (plus a standard-library Python example)
find_package(CURL REQUIRED)

add_library(tv_client client_http.c)
target_include_directories(tv_client PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tv_client PUBLIC tv_tire tv_terrain PRIVATE CURL::libcurl PkgConfig::JANSSON
  tv_warnings m)
