/* fuzz_dem.c: libFuzzer target of the DEM adapter (terrain_gdal.c): GDAL's parse of the bytes
 * as a raster, the geotransform and no-data checks, a small resampling. */
#include <stdint.h>

#include "terrain_import_internal.h"

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  tvError err;
  tvDem* d = tv_terrain_dem_load_memory(data, size, "fuzz.tif", &err);
  if (!d) return 0;
  const tvDemInfo* in = tv_terrain_dem_info(d);
  tvGrid g = {4, 4, in->pixel_x * in->nx / 4, in->left, in->bottom};
  const double origin[3] = {0, 0, 0};
  float h[16];
  if (g.cell > 0) tv_terrain_dem_sample(d, &g, origin, 0, 0, 4, 4, h, 1, &err);
  tv_terrain_dem_destroy(d);
  return 0;
}
