/* fuzz_points.h: the body shared by the point-reader fuzz targets: open the bytes as one
 * format, read every point twice (with a rewind between), close. Any crash, leak or undefined
 * behaviour is the finding; errors are the expected outcome of most inputs. */
#ifndef TV_FUZZ_POINTS_H
#define TV_FUZZ_POINTS_H

#include <stdint.h>
#include <stdlib.h>

#include "tv_import.h"

static int fuzz_points(const uint8_t* data, size_t size, tvPointFormat format, const char* name) {
  tvError err;
  tvPointReader* r = tv_terrain_points_open_memory(data, size, format, name, &err);
  if (!r) return 0;
  static double xyz[3 * 4096];
  for (int pass = 0; pass < 2; pass++) {
    int64_t total = 0, n;
    // a forged count may promise billions of points in a few bytes: stop early
    while ((n = tv_terrain_points_read(r, xyz, 4096, &err)) > 0 && total < 1000000) total += n;
    (void)tv_terrain_points_progress(r);
    if (tv_terrain_points_rewind(r, &err) != TV_OK) break;
  }
  tv_terrain_points_close(r);
  return 0;
}

#endif
