/* fuzz_las.c: libFuzzer target of the LAS reader (terrain_las.c). */
#include "fuzz_points.h"

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return fuzz_points(data, size, TV_POINTS_LAS, "fuzz.las");
}
