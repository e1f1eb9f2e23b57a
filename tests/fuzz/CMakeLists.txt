# libFuzzer targets, one per reader (built only with -DTV_FUZZ=ON and clang; tools/fuzz.sh
# builds and runs them). Everything else of the build is instrumented for coverage, ASan and
# UBSan by the root CMakeLists when TV_FUZZ is on.
foreach(name las pcd ply xyz pose octomap mesh dem tvt)
  add_executable(fuzz_${name} fuzz_${name}.c)
  target_link_libraries(fuzz_${name} PRIVATE tv_terrain tv_warnings m)
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
endforeach()
