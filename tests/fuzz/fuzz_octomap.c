/* fuzz_octomap.c: libFuzzer target of the OctoMap reader (terrain_octomap.cpp): the header,
 * the pre-walk of the tree, OctoMap's own parse of what passed, the occupied leaves. */
#include <stdint.h>
#include <stdlib.h>

#include "tv_octomap.h"

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  tvError err;
  tvOctoMap* m = tv_octomap_load_memory(data, size, "fuzz.bt", &err);
  if (!m) return 0;
  tvVoxel* v = NULL;
  if (tv_octomap_occupied(m, &v, &err) >= 0) free(v);
  tv_octomap_destroy(m);
  return 0;
}
