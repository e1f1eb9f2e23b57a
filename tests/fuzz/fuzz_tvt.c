/* fuzz_tvt.c: libFuzzer target of the terrain file reader (terrain_file.c): every check of
 * header, table, metadata, padding and checksums, then reading each layer. */
#include <stdint.h>

#include "tv_terrain.h"

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  tvError err;
  tvTerrain* t = tv_terrain_load_memory(data, size, "fuzz.tvt", &err);
  if (!t) return 0;
  for (int k = 0; k < tv_terrain_layer_count(t); k++) {
    double lo, hi, mean;
    tv_terrain_layer_stats(t, k, &lo, &hi, &mean);
  }
  tv_terrain_destroy(t);
  return 0;
}
