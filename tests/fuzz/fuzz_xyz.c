/* fuzz_xyz.c: libFuzzer target of the XYZ reader (terrain_xyz.c). */
#include "fuzz_points.h"

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return fuzz_points(data, size, TV_POINTS_XYZ, "fuzz.xyz");
}
