cmake_minimum_required(VERSION 3.18)
project(terravol VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_CXX_STANDARD 17)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
set(CMAKE_C_FLAGS_RELWITHDEBINFO "-O2 -g")
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(TV_WERROR "Treat warnings as errors" ON)
option(TV_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(TV_FUZZ "Build the libFuzzer targets of the readers and the server (clang; see tools/fuzz.sh, tools/fuzz_serve.sh)" OFF)

# third-party libraries, all from Debian packages (see README)
find_package(embree 3 REQUIRED)
find_package(assimp REQUIRED)
find_package(octomap REQUIRED)
find_package(SUNDIALS REQUIRED COMPONENTS cvode ida nvecserial sunmatrixdense sunlinsoldense
  sunnonlinsolfixedpoint)
find_package(OpenMP REQUIRED COMPONENTS C CXX)
find_package(cmocka REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(JANSSON REQUIRED IMPORTED_TARGET jansson)
pkg_check_modules(PLPLOT REQUIRED IMPORTED_TARGET plplot)
find_package(Threads REQUIRED)
find_package(GDAL REQUIRED)
find_package(PNG REQUIRED)

# one warning set for every target of the project
add_library(tv_warnings INTERFACE)
target_compile_options(tv_warnings INTERFACE
  $<$<COMPILE_LANGUAGE:C>:-Wall -Wextra -Wpedantic -Wvla -Wshadow -Wstrict-prototypes>
  $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra>
  $<$<BOOL:${TV_WERROR}>:-Werror>)
if(TV_FUZZ)
  if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "TV_FUZZ needs clang: configure with CC=clang CXX=clang++ (tools/fuzz.sh does)")
  endif()
  # coverage for libFuzzer in every library, with the sanitizers that turn bugs into crashes
  target_compile_options(tv_warnings INTERFACE -fsanitize=fuzzer-no-link,address,undefined
    -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  target_link_options(tv_warnings INTERFACE -fsanitize=address,undefined)
endif()
if(TV_SANITIZE)
  target_compile_options(tv_warnings INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer)
  target_link_options(tv_warnings INTERFACE -fsanitize=address,undefined)
endif()

# the folder of the shared test data, beside the checkout
set(TV_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../shared/data" CACHE PATH "shared test data")

add_subdirectory(terrain)
add_subdirectory(tire)
add_subdirectory(engine)
add_subdirectory(ev)
add_subdirectory(vehicle)
add_subdirectory(serve)
add_subdirectory(client)
add_subdirectory(tools)

enable_testing()
add_subdirectory(tests)
