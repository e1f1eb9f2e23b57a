/* fuzz_ply.c: libFuzzer target of the PLY reader (terrain_ply.c). */
#include "fuzz_points.h"

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return fuzz_points(data, size, TV_POINTS_PLY, "fuzz.ply");
}
