/* tools_info.c: `terravol info`: what a terrain file holds: grid, origin, layers with their
 * ranges, metadata. Loading it checks every checksum. */
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>

#include "tools_cmds.h"
#include "tools_spec.h"

static void usage(FILE* f) {
  fprintf(f, "usage: terravol info FILE.tvt [--json] [--no-verify]\n");
}

int tv_cmd_info(int argc, char** argv) {
  const char* path = NULL;
  int as_json = 0, flags = 0;
  for (int k = 1; k < argc; k++) {
    if (strcmp(argv[k], "--json") == 0)
      as_json = 1;
    else if (strcmp(argv[k], "--no-verify") == 0)
      flags |= TV_LOAD_NO_VERIFY;
    else if (strcmp(argv[k], "--help") == 0 || strcmp(argv[k], "-h") == 0) {
      usage(stdout);
      return 0;
    } else if (argv[k][0] != '-' && !path)
      path = argv[k];
    else {
      fprintf(stderr, "terravol info: unknown argument '%s'\n", argv[k]);
      usage(stderr);
      return 2;
    }
  }
  if (!path) {
    usage(stderr);
    return 2;
  }
  tvError err;
  double t0 = tv_now();
  tvTerrain* t = tv_terrain_load(path, flags, &err);
  double load_s = tv_now() - t0;
  if (!t) return tv_fail("info", &err);
  struct stat st;
  long long bytes = stat(path, &st) == 0 ? (long long)st.st_size : -1;
  const tvGrid* g = tv_terrain_grid(t);
  double geo[3];
  tv_terrain_geo_origin(t, geo);
  int nl = tv_terrain_layer_count(t);
  if (as_json) {
    json_t* j = json_object();
    json_object_set_new(j, "file", json_string(path));
    json_object_set_new(j, "bytes", json_integer(bytes));
    json_object_set_new(j, "version", json_integer(TV_TERRAIN_FILE_VERSION));
    json_object_set_new(j, "verified", json_boolean(!(flags & TV_LOAD_NO_VERIFY)));
    json_object_set_new(j, "load_seconds", json_real(load_s));
    json_object_set_new(j, "nx", json_integer(g->nx));
    json_object_set_new(j, "ny", json_integer(g->ny));
    json_object_set_new(j, "cell", json_real(g->cell));
    json_object_set_new(j, "x0", json_real(g->x0));
    json_object_set_new(j, "y0", json_real(g->y0));
    json_object_set_new(j, "geo_origin", tv_json_vec(geo, 3));
    json_object_set_new(j, "nodata_cells", json_integer(tv_terrain_nodata_count(t)));
    json_t* layers = json_array();
    for (int k = 0; k < nl; k++) {
      tvLayerType ty;
      const char* name = tv_terrain_layer_info(t, k, &ty);
      double lo, hi, mean;
      int64_t n = tv_terrain_layer_stats(t, k, &lo, &hi, &mean);
      json_t* l = json_object();
      json_object_set_new(l, "name", json_string(name));
      json_object_set_new(l, "type", json_string(tv_layer_type_name(ty)));
      json_object_set_new(l, "values", json_integer(n));
      json_object_set_new(l, "min", n ? json_real(lo) : json_null());
      json_object_set_new(l, "max", n ? json_real(hi) : json_null());
      json_object_set_new(l, "mean", n ? json_real(mean) : json_null());
      json_array_append_new(layers, l);
    }
    json_object_set_new(j, "layers", layers);
    json_t* m = json_object();
    for (int k = 0; k < tv_terrain_meta_count(t); k++) {
      const char *key, *val;
      tv_terrain_meta_at(t, k, &key, &val);
      json_object_set_new(m, key, json_string(val));
    }
    json_object_set_new(j, "metadata", m);
    tv_json_print(j);
    json_decref(j);
  } else {
    printf("%s: terravol terrain v%d, %lld bytes, %s in %.3f s\n", path, TV_TERRAIN_FILE_VERSION,
           bytes,
           flags & TV_LOAD_NO_VERIFY ? "mapped (checksums not verified)" : "mapped and verified",
           load_s);
    printf("  grid %d x %d cells of %g m, lower-left corner (%.17g, %.17g) local\n", g->nx, g->ny,
           g->cell, g->x0, g->y0);
    printf("  geo origin %.17g %.17g %.17g; %lld no-data cells\n", geo[0], geo[1], geo[2],
           (long long)tv_terrain_nodata_count(t));
    printf("  %-16s %-8s %12s %14s %14s %14s\n", "layer", "type", "values", "min", "max", "mean");
    for (int k = 0; k < nl; k++) {
      tvLayerType ty;
      const char* name = tv_terrain_layer_info(t, k, &ty);
      double lo, hi, mean;
      int64_t n = tv_terrain_layer_stats(t, k, &lo, &hi, &mean);
      printf("  %-16s %-8s %12lld %14.6g %14.6g %14.6g\n", name, tv_layer_type_name(ty),
             (long long)n, lo, hi, mean);
    }
    for (int k = 0; k < tv_terrain_meta_count(t); k++) {
      const char *key, *val;
      tv_terrain_meta_at(t, k, &key, &val);
      printf("  %s: %s\n", key, val);
    }
  }
  tv_terrain_destroy(t);
  return 0;
}
