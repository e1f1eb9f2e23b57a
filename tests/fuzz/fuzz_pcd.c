/* fuzz_pcd.c: libFuzzer target of the PCD reader (terrain_pcd.c). */
#include "fuzz_points.h"

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return fuzz_points(data, size, TV_POINTS_PCD, "fuzz.pcd");
}
