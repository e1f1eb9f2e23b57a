/* tools_export.c: `terravol export`: a terrain file as a mesh, a GeoTIFF or an image. */
#include <stdio.h>
#include <string.h>

#include "tools_cmds.h"
#include "tools_spec.h"

static void usage(FILE* f) {
  fprintf(f,
          "usage: terravol export FILE.tvt -o OUT.{ply,obj,tif,png,pgm}\n"
          "  ply, obj: a mesh with a vertex at every cell centre with data (local coordinates)\n"
          "  tif: float32 GeoTIFF of the world heights; png, pgm: 8-bit grey quick look\n");
}

int tv_cmd_export(int argc, char** argv) {
  const char *in = NULL, *out = NULL;
  for (int k = 1; k < argc; k++) {
    if ((strcmp(argv[k], "-o") == 0 || strcmp(argv[k], "--output") == 0) && k + 1 < argc)
      out = argv[++k];
    else if (strcmp(argv[k], "--help") == 0 || strcmp(argv[k], "-h") == 0) {
      usage(stdout);
      return 0;
    } else if (argv[k][0] != '-' && !in)
      in = argv[k];
    else {
      fprintf(stderr, "terravol export: unknown argument '%s'\n", argv[k]);
      usage(stderr);
      return 2;
    }
  }
  if (!in || !out) {
    usage(stderr);
    return 2;
  }
  tvError err;
  tvTerrain* t = tv_terrain_load(in, 0, &err);
  if (!t) return tv_fail("export", &err);
  int rc = tv_terrain_export(t, out, &err);
  tv_terrain_destroy(t);
  if (rc != TV_OK) return tv_fail("export", &err);
  return 0;
}
