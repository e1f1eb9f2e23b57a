/* tools_import.c: `terravol import`: scans, meshes and DEMs into a terrain file. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "tools_cmds.h"
#include "tools_spec.h"
#include "tv_import.h"

static void usage(FILE* f) {
  fprintf(
      f,
      "usage: terravol import INPUT... -o OUT.tvt [options]\n"
      "  inputs: .las (1.0-1.4; .laz must be decompressed first), .pcd, .ply, .xyz/.csv/.txt,\n"
      "          .bt/.ot (OctoMap), .obj/.stl/.ply/.gltf/.glb/.dae (meshes), .tif (DEMs)\n"
      "  --cell H             cell edge, m (default: the DEM's pixel, the OctoMap's leaf, or a\n"
      "                       1-2-5 value giving about four points per cell)\n"
      "  --stat S             min | max | mean | median | lowest-cluster (default mean; max for\n"
      "                       OctoMap voxels)\n"
      "  --min-points N       cells with fewer points become no-data (default 1)\n"
      "  --cluster-gap G      lowest-cluster: largest height gap inside the ground cluster (0.2 "
      "m)\n"
      "  --cluster-min N      lowest-cluster: fewest points of a ground cluster (3)\n"
      "  --outliers K[,F]     reject points beyond K spreads of their neighbourhood and cells\n"
      "                       beyond K robust sigma of their neighbours, never within F m (0.05)\n"
      "  --fill MAXDIST       fill interior holes up to MAXDIST m from data (border holes stay)\n"
      "  --smooth N           N passes of a 3 x 3 binomial filter\n"
      "  --zrange A:B         keep world z in [A, B] (drops ceilings and overhangs)\n"
      "  --crop X0,Y0,X1,Y1   keep world x, y inside the rectangle\n"
      "  --origin auto|zero|X,Y[,Z]  local origin (auto: data farther than 10 km from their "
      "frame's\n"
      "                       origin, e.g. UTM, move to their centre rounded to a metre; z 0)\n"
      "  --sensor-origin X,Y,Z  sensor position of scans without a pose file (SCAN.pose: 4 x 4\n"
      "                       row-major matrix beside the scan)\n"
      "  --no-pose-files      ignore pose files\n"
      "  --fuse octomap       insert the scans into an OcTree from their sensor origins (rays\n"
      "                       carve free space) and grid its occupied voxels\n"
      "  --fuse-res R         OcTree leaf size for --fuse (default: the cell)\n"
      "  --up y|z             meshes' up axis (glTF is y-up; default z)\n"
      "  --points-only        read PLY meshes as point clouds of their vertices\n"
      "  --threads N          threads (default: OpenMP's)\n"
      "  --json               the summary as one JSON object\n");
}

typedef struct Bar {
  int on;
  int last;
} Bar;

static void draw_bar(double f, const char* stage, void* user) {
  Bar* b = user;
  int pct = (int)floor(100.0 * f);
  if (pct == b->last && f < 1.0) return;
  b->last = pct;
  int fill = (int)(40.0 * f);
  char bar[41];
  for (int k = 0; k < 40; k++) bar[k] = k < fill ? '#' : '.';
  bar[40] = '\0';
  fprintf(stderr, "\r  [%s] %3d%% %-12s", bar, pct, stage);
  fflush(stderr);
}

static int parse_range(const char* text, double* a, double* b, tvError* err) {
  char* end;
  *a = strtod(text, &end);
  if (end == text || *end != ':')
    return tv_error_set(err, TV_ERR_INVALID, "--zrange '%s': expected A:B (m)", text);
  const char* second = end + 1;
  *b = strtod(second, &end);
  if (end == second || *end || !isfinite(*a) || !isfinite(*b) || *a > *b)
    return tv_error_set(err, TV_ERR_INVALID, "--zrange '%s': expected A:B with finite A <= B (m)",
                        text);
  return 0;
}

int tv_cmd_import(int argc, char** argv) {
  tvImportOptions o = tv_terrain_import_options_default();
  const char* out = NULL;
  int as_json = 0;
  const char** inputs = calloc((size_t)argc, sizeof *inputs);
  int nin = 0;
  tvError err;
  tv_error_clear(&err);
  if (!inputs) return 1;
  for (int k = 1; k < argc; k++) {
    const char* a = argv[k];
    const char* v = k + 1 < argc ? argv[k + 1] : NULL;
    int need = 1;
    if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
      usage(stdout);
      free(inputs);
      return 0;
    }
    if (strcmp(a, "--json") == 0)
      as_json = 1, need = 0;
    else if (strcmp(a, "--no-pose-files") == 0)
      o.use_pose_files = 0, need = 0;
    else if (strcmp(a, "--points-only") == 0)
      o.points_only = 1, need = 0;
    else if (a[0] != '-' || strcmp(a, "-") == 0)
      inputs[nin++] = a, need = 0;
    else if (!v) {
      tv_error_set(&err, TV_ERR_INVALID, "%s needs a value", a);
      break;
    }
    if (!need) continue;
    k++;
    int bad = 0;
    long n;
    double list[4];
    if (strcmp(a, "-o") == 0 || strcmp(a, "--output") == 0)
      out = v;
    else if (strcmp(a, "--cell") == 0)
      bad = tv_parse_number(v, "--cell", 0, &o.cell, &err) || !(o.cell > 0);
    else if (strcmp(a, "--stat") == 0) {
      if (tv_terrain_stat_parse(v, &o.stat) != 0)
        bad = 1, tv_error_set(&err, TV_ERR_INVALID,
                              "--stat '%s': expected min, max, mean, median or lowest-cluster", v);
    } else if (strcmp(a, "--min-points") == 0)
      bad = tv_parse_int(v, "--min-points", 1, 1 << 30, &n, &err), o.min_points = (int)n;
    else if (strcmp(a, "--cluster-gap") == 0)
      bad = tv_parse_number(v, "--cluster-gap", 0, &o.cluster_gap, &err);
    else if (strcmp(a, "--cluster-min") == 0)
      bad = tv_parse_int(v, "--cluster-min", 1, 1000, &n, &err), o.cluster_min = (int)n;
    else if (strcmp(a, "--outliers") == 0) {
      int m = tv_parse_list(v, "--outliers", 0, list, 1, 2, &err);
      bad = m < 0 || !(list[0] > 0);
      if (!bad) o.outlier_k = list[0];
      if (!bad && m == 2) o.outlier_floor = list[1];
    } else if (strcmp(a, "--fill") == 0)
      bad = tv_parse_number(v, "--fill", 0, &o.fill_max, &err);
    else if (strcmp(a, "--smooth") == 0)
      bad = tv_parse_int(v, "--smooth", 0, 1000, &n, &err), o.smooth = (int)n;
    else if (strcmp(a, "--zrange") == 0)
      bad = parse_range(v, &o.zmin, &o.zmax, &err), o.has_zrange = 1;
    else if (strcmp(a, "--crop") == 0)
      bad = tv_parse_list(v, "--crop", 0, o.crop, 4, 4, &err) < 0, o.has_crop = 1;
    else if (strcmp(a, "--origin") == 0) {
      if (strcmp(v, "auto") == 0)
        o.origin_mode = TV_ORIGIN_AUTO;
      else if (strcmp(v, "zero") == 0)
        o.origin_mode = TV_ORIGIN_ZERO;
      else {
        int m = tv_parse_list(v, "--origin", 0, list, 2, 3, &err);
        bad = m < 0;
        o.origin_mode = TV_ORIGIN_GIVEN;
        o.origin[0] = list[0], o.origin[1] = list[1], o.origin[2] = m == 3 ? list[2] : 0.0;
      }
    } else if (strcmp(a, "--sensor-origin") == 0)
      bad = tv_parse_list(v, "--sensor-origin", 0, o.sensor_origin, 3, 3, &err) < 0,
      o.has_sensor_origin = 1;
    else if (strcmp(a, "--fuse") == 0) {
      if (strcmp(v, "octomap") != 0)
        bad = 1, tv_error_set(&err, TV_ERR_INVALID, "--fuse '%s': expected octomap", v);
      o.fuse_octomap = 1;
    } else if (strcmp(a, "--fuse-res") == 0)
      bad = tv_parse_number(v, "--fuse-res", 0, &o.fuse_resolution, &err);
    else if (strcmp(a, "--up") == 0) {
      if (strcmp(v, "y") == 0)
        o.mesh_up_y = 1;
      else if (strcmp(v, "z") != 0)
        bad = 1, tv_error_set(&err, TV_ERR_INVALID, "--up '%s': expected y or z", v);
    } else if (strcmp(a, "--threads") == 0)
      bad = tv_parse_int(v, "--threads", 1, 256, &n, &err), o.threads = (int)n;
    else {
      tv_error_set(&err, TV_ERR_INVALID, "unknown option '%s' (terravol import --help)", a);
      break;
    }
    if (bad) {
      if (!err.msg[0]) tv_error_set(&err, TV_ERR_INVALID, "%s: bad value '%s'", a, v);
      break;
    }
  }
  if (err.msg[0]) {
    free(inputs);
    return tv_fail("import", &err), 2;
  }
  if (!out || nin == 0) {
    usage(stderr);
    free(inputs);
    return 2;
  }
  Bar bar = {isatty(STDERR_FILENO), -1};
  if (bar.on) {
    o.progress = draw_bar;
    o.progress_user = &bar;
  }
  tvImportSummary s;
  tvTerrain* t = tv_terrain_import(inputs, nin, &o, &s, &err);
  if (bar.on) fprintf(stderr, "\r%70s\r", "");
  if (!t) {
    free(inputs);
    return tv_fail("import", &err);
  }
  double t_save = tv_now();
  int rc = tv_terrain_save(t, out, &err);
  s.seconds += tv_now() - t_save;
  if (rc != TV_OK) {
    tv_terrain_destroy(t);
    free(inputs);
    return tv_fail("import", &err);
  }
  struct stat st;
  long long bytes = stat(out, &st) == 0 ? (long long)st.st_size : -1;
  const tvGrid* g = tv_terrain_grid(t);
  double geo[3];
  tv_terrain_geo_origin(t, geo);
  int64_t rejected =
      s.rejected_nonfinite + s.rejected_zrange + s.rejected_crop + s.rejected_outlier;
  if (as_json) {
    json_t* j = json_object();
    json_object_set_new(j, "output", json_string(out));
    json_object_set_new(j, "bytes", json_integer(bytes));
    json_t* ins = json_array();
    for (int k = 0; k < nin; k++) json_array_append_new(ins, json_string(inputs[k]));
    json_object_set_new(j, "inputs", ins);
    json_object_set_new(j, "points_read", json_integer(s.points_read));
    json_object_set_new(j, "points_rejected", json_integer(rejected));
    json_t* why = json_object();
    json_object_set_new(why, "non_finite", json_integer(s.rejected_nonfinite));
    json_object_set_new(why, "zrange", json_integer(s.rejected_zrange));
    json_object_set_new(why, "crop", json_integer(s.rejected_crop));
    json_object_set_new(why, "outlier", json_integer(s.rejected_outlier));
    json_object_set_new(j, "rejected", why);
    json_object_set_new(j, "points_used", json_integer(s.points_used));
    json_object_set_new(j, "cells", json_integer(s.cells));
    json_object_set_new(j, "cells_with_data", json_integer(s.cells_with_data));
    json_object_set_new(j, "cells_filled", json_integer(s.cells_filled));
    json_object_set_new(j, "cells_sparse", json_integer(s.cells_sparse));
    json_object_set_new(j, "cells_outlier", json_integer(s.cells_outlier));
    json_object_set_new(j, "cells_nodata", json_integer(s.cells_nodata));
    json_object_set_new(j, "cells_rock", json_integer(s.cells_rock));
    json_t* gj = json_object();
    json_object_set_new(gj, "nx", json_integer(g->nx));
    json_object_set_new(gj, "ny", json_integer(g->ny));
    json_object_set_new(gj, "cell", json_real(g->cell));
    json_object_set_new(gj, "x0", json_real(g->x0));
    json_object_set_new(gj, "y0", json_real(g->y0));
    json_object_set_new(j, "grid", gj);
    json_object_set_new(j, "origin", tv_json_vec(geo, 3));
    json_t* bj = json_object();
    const char* names[6] = {"xmin", "ymin", "zmin", "xmax", "ymax", "zmax"};
    for (int k = 0; k < 6; k++)
      json_object_set_new(bj, names[k],
                          isfinite(s.bounds[k]) ? json_real(s.bounds[k]) : json_null());
    json_object_set_new(j, "bounds", bj);
    json_object_set_new(j, "passes", json_integer(s.passes));
    json_object_set_new(j, "seconds", json_real(s.seconds));
    tv_json_print(j);
    json_decref(j);
  } else {
    printf(
        "terravol import: %d input%s, %lld points read, %lld rejected (non-finite %lld, z range "
        "%lld, crop %lld, "
        "outliers %lld), %lld used\n",
        nin, nin == 1 ? "" : "s", (long long)s.points_read, (long long)rejected,
        (long long)s.rejected_nonfinite, (long long)s.rejected_zrange, (long long)s.rejected_crop,
        (long long)s.rejected_outlier, (long long)s.points_used);
    printf(
        "  grid %d x %d cells of %g m (%lld cells): %lld with data, %lld sparse dropped, %lld "
        "outliers dropped, "
        "%lld filled, %lld no-data, %lld rock\n",
        g->nx, g->ny, g->cell, (long long)s.cells, (long long)s.cells_with_data,
        (long long)s.cells_sparse, (long long)s.cells_outlier, (long long)s.cells_filled,
        (long long)s.cells_nodata, (long long)s.cells_rock);
    printf(
        "  bounds x %.3f .. %.3f, y %.3f .. %.3f, z %.3f .. %.3f (world); origin %.3f %.3f %.3f\n",
        s.bounds[0], s.bounds[3], s.bounds[1], s.bounds[4], s.bounds[2], s.bounds[5], geo[0],
        geo[1], geo[2]);
    printf("  wrote %s (%.1f MB) in %.2f s, %d passes over the inputs\n", out, (double)bytes / 1e6,
           s.seconds, s.passes);
  }
  tv_terrain_destroy(t);
  free(inputs);
  return 0;
}
