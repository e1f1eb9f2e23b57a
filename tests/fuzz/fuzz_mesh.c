/* fuzz_mesh.c: libFuzzer target of the mesh adapter (terrain_mesh.c): assimp's parse of the
 * bytes (the first byte picks OBJ, STL, PLY or OFF), the node walk and rock naming, the BVH,
 * and a small raster over the mesh's bounds. */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

#include "terrain_import_internal.h"

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 2) return 0;
  static const char* const hints[4] = {"obj", "stl", "ply", "off"};
  tvError err;
  tvTerrainMesh* m = tv_terrain_mesh_load_memory(data + 1, size - 1, hints[data[0] & 3],
                                                 "fuzz.mesh", data[0] >> 7, &err);
  if (!m) return 0;
  const double* b = tv_terrain_mesh_info(m)->bounds;
  double w = b[3] - b[0], h = b[4] - b[1];
  if (w > 0 && h > 0 && w < 1e6 && h < 1e6 && isfinite(b[2]) && isfinite(b[5])) {
    double cell = fmax(w, h) / 8;
    tvGrid g = {8, 8, cell, b[0], b[1]};
    const double origin[3] = {0, 0, 0};
    float hh[64];
    uint8_t soil[64];
    tv_terrain_mesh_raster(m, &g, origin, 0, 0, 8, 8, b[5] + 1, b[2] - 1, hh, soil, 1, &err);
  }
  tv_terrain_mesh_destroy(m);
  return 0;
}
