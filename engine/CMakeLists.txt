# engine: the column method: volume metrics of a wheel against a heightfield
add_library(tv_engine
  engine_contact.c
  engine_columns.c
  engine_slice.c
  engine_lanes.c)
target_include_directories(tv_engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tv_engine PUBLIC tv_terrain tv_tire PRIVATE tv_warnings OpenMP::OpenMP_C m)
# sqrt and friends as single instructions: nothing here reads errno
target_compile_options(tv_engine PRIVATE -fno-math-errno)
# the lane kernel's sums must not depend on the vector width: no fused multiply-add
set_source_files_properties(engine_lanes.c PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
