/* test_terrain_import.c: the import pipeline end to end (terrain_import.c) and the commands
 * around it (tools_import.c, tools_info.c, tools_export.c): the ISPRS scan's ground, scans
 * merged through their poses, the local origin keeping UTM millimetres, progress, and the
 * command line's summaries. */
#define _DEFAULT_SOURCE
#include <jansson.h>
#include <string.h>

#include "test_files.h"
#include "test_util.h"
#include "tv_import.h"

static int cmp_double(const void* a, const void* b) {
  double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}

/* samp11-utm.pcd gridded at 2 m with lowest-cluster, against the reference ground points of
 * samp11-utm-ground.pcd gridded by their mean on the same grid. Stated tolerance, over the
 * cells both have: median |difference| <= 0.05 m and 90th percentile <= 0.75 m (a steep,
 * wooded and built-up site: the lowest cluster of a 2 m cell leans low on slopes and finds
 * no ground under roofs); the plain mean must be at least three times worse at the 90th
 * percentile, which is what the statistic is for. */
static void isprs_ground(void** state) {
  (void)state;
  char full[512], ground[512];
  if (!test_data("scans/samp11-utm.pcd", full, sizeof full) ||
      !test_data("scans/samp11-utm-ground.pcd", ground, sizeof ground))
    skip();
  tvError err;
  double p90[2];
  for (int pass = 0; pass < 2; pass++) {
    tvImportOptions o = tv_terrain_import_options_default();
    o.cell = 2.0;
    o.stat = pass == 0 ? TV_STAT_LOWEST_CLUSTER : TV_STAT_MEAN;
    tvImportSummary s;
    const char* a = full;
    tvTerrain* t = tv_terrain_import(&a, 1, &o, &s, &err);
    assert_non_null(t);
    assert_int_equal(s.points_read, 38010);
    o.stat = TV_STAT_MEAN;
    const char* b = ground;
    tvTerrain* r = tv_terrain_import(&b, 1, &o, &s, &err);
    assert_non_null(r);
    assert_int_equal(s.points_read, 21786);
    const tvGrid *g = tv_terrain_grid(t), *gr = tv_terrain_grid(r);
    assert_int_equal(g->nx, gr->nx);
    assert_int_equal(g->ny, gr->ny);
    assert_true(g->x0 == gr->x0 && g->y0 == gr->y0);
    double o1[3], o2[3];
    tv_terrain_geo_origin(t, o1);
    tv_terrain_geo_origin(r, o2);
    assert_memory_equal(o1, o2, sizeof o1);
    // UTM: the local origin is the centre in whole metres, heights stay absolute
    assert_abs(o1[0], 512768, 0);
    assert_abs(o1[1], 5403699, 0);
    const float *h = tv_terrain_heights_const(t), *hr = tv_terrain_heights_const(r);
    int64_t n = (int64_t)g->nx * g->ny, m = 0;
    double* d = malloc(sizeof(double) * (size_t)n);
    for (int64_t k = 0; k < n; k++)
      if (!isnan(h[k]) && !isnan(hr[k])) d[m++] = fabs(h[k] - hr[k]);
    qsort(d, (size_t)m, sizeof *d, cmp_double);
    double med = d[m / 2];
    p90[pass] = d[m * 9 / 10];
    printf("samp11 %s vs ground reference: %lld cells, median %.3f m, 90th percentile %.3f m\n",
           pass ? "mean" : "lowest-cluster", (long long)m, med, p90[pass]);
    if (pass == 0) {
      assert_true(m > 7000);
      assert_true(med <= 0.05);
      assert_true(p90[0] <= 0.75);
    }
    free(d);
    tv_terrain_destroy(t);
    tv_terrain_destroy(r);
  }
  assert_true(p90[1] >= 3 * p90[0]);
}

/* two halves of a plane, each scanned in its own sensor frame, meet through their poses */
static void poses_merge_scans(void** state) {
  (void)state;
  char dir[256], a[512], b[512], pa[600], pb[600];
  assert_non_null(scratch_dir(dir, sizeof dir));
  // world plane z = 0.1 x + 0.05 y; scan A (identity pose, shifted) covers x < 5, scan B
  // (yawed 90 degrees and shifted) covers x >= 5
  const double ta[3] = {100, 200, 3}, tb[3] = {-50, 20, 1};
  FILE* fa = fopen(scratch_path(dir, "a.xyz", a, sizeof a), "w");
  FILE* fb = fopen(scratch_path(dir, "b.xyz", b, sizeof b), "w");
  for (int j = 0; j < 50; j++)
    for (int i = 0; i < 100; i++) {
      double x = 0.1 * i + 0.05, y = 0.1 * j + 0.05, z = 0.1 * x + 0.05 * y;
      if (x < 5) fprintf(fa, "%.17g %.17g %.17g\n", x - ta[0], y - ta[1], z - ta[2]);
      // B's frame: world = R_z(90) p + tb, so p = R_z(-90) (world - tb) = (wy, -wx)
      else
        fprintf(fb, "%.17g %.17g %.17g\n", y - tb[1], -(x - tb[0]), z - tb[2]);
    }
  fclose(fa);
  fclose(fb);
  snprintf(pa, sizeof pa, "%s.pose", a);
  snprintf(pb, sizeof pb, "%s/b.pose", dir);
  FILE* f = fopen(pa, "w");
  fprintf(f, "1 0 0 %g\n0 1 0 %g\n0 0 1 %g\n0 0 0 1\n", ta[0], ta[1], ta[2]);
  fclose(f);
  f = fopen(pb, "w");
  fprintf(f, "0 -1 0 %g\n1 0 0 %g\n0 0 1 %g\n0 0 0 1\n", tb[0], tb[1], tb[2]);
  fclose(f);
  const char* inputs[2] = {a, b};
  tvImportOptions o = tv_terrain_import_options_default();
  o.cell = 0.1;
  tvImportSummary s;
  tvError err;
  tvTerrain* t = tv_terrain_import(inputs, 2, &o, &s, &err);
  if (!t) print_error("%s\n", err.msg);
  assert_non_null(t);
  const tvGrid* g = tv_terrain_grid(t);
  assert_int_equal(g->nx, 100);
  assert_int_equal(g->ny, 50);
  assert_int_equal(tv_terrain_nodata_count(t), 0);
  for (int j = 0; j < 50; j += 7)
    for (int i = 0; i < 100; i += 3) {
      double x = g->x0 + (i + 0.5) * g->cell, y = g->y0 + (j + 0.5) * g->cell;
      assert_abs(tv_terrain_heights_const(t)[j * 100 + i], 0.1 * x + 0.05 * y, 1e-6);
    }
  assert_non_null(strstr(tv_terrain_get_meta(t, "import.sensors"), "pose file"));
  tv_terrain_destroy(t);
  scratch_remove(dir);
}

/* UTM coordinates with millimetre detail keep it through the local origin */
static void utm_millimetres(void** state) {
  (void)state;
  char dir[256], p[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  FILE* f = fopen(scratch_path(dir, "utm.xyz", p, sizeof p), "w");
  // points in the middle of 1 cm cells, so that no rounding puts two in one cell
  for (int k = 0; k < 100; k++)
    fprintf(f, "%.3f %.3f %.3f\n", 636000.005 + 0.01 * k, 4848000.005, 400.0 + 0.001 * k);
  fclose(f);
  tvImportOptions o = tv_terrain_import_options_default();
  o.cell = 0.01;
  const char* path = p;
  tvError err;
  tvTerrain* t = tv_terrain_import(&path, 1, &o, NULL, &err);
  assert_non_null(t);
  double geo[3];
  tv_terrain_geo_origin(t, geo);
  assert_abs(geo[0], 636000.0, 1.0);
  // every point in a cell of its own, its height to float precision at 400 m
  assert_int_equal(tv_terrain_grid(t)->nx, 100);
  for (int k = 0; k < 100; k++) assert_abs(tv_terrain_heights_const(t)[k], 400.0 + 0.001 * k, 4e-5);
  tv_terrain_destroy(t);
  scratch_remove(dir);
}

/* a mesh and a cloud side by side in one grid: the mesh's samples and the points share it */
static void mixed_inputs(void** state) {
  (void)state;
  char dir[256], m[512], c[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  write_text(scratch_path(dir, "plane.obj", m, sizeof m),
             "o ground\nv 0 0 0\nv 4 0 0\nv 4 2 0\nv 0 2 0\nf 1 2 3 4\n");
  FILE* f = fopen(scratch_path(dir, "cloud.xyz", c, sizeof c), "w");
  for (int j = 0; j < 20; j++)
    for (int i = 0; i < 20; i++) fprintf(f, "%.17g %.17g 1\n", 4.05 + 0.1 * i, 0.05 + 0.1 * j);
  fclose(f);
  const char* inputs[2] = {m, c};
  tvImportOptions o = tv_terrain_import_options_default();
  o.cell = 0.1;
  tvImportSummary s;
  tvError err;
  tvTerrain* t = tv_terrain_import(inputs, 2, &o, &s, &err);
  if (!t) print_error("%s\n", err.msg);
  assert_non_null(t);
  const tvGrid* g = tv_terrain_grid(t);
  assert_int_equal(g->nx, 60);
  assert_int_equal(g->ny, 20);
  assert_int_equal(tv_terrain_nodata_count(t), 0);
  assert_abs(tv_terrain_height_at(t, 1.05, 1.05), 0.0, 1e-6);
  assert_abs(tv_terrain_height_at(t, 5.05, 1.05), 1.0, 1e-6);
  assert_int_equal(s.points_read, 800 + 400);
  tv_terrain_destroy(t);
  scratch_remove(dir);
}

typedef struct Seen {
  double last;
  int calls, monotone;
} Seen;

static void watch(double f, const char* stage, void* user) {
  Seen* s = user;
  (void)stage;
  if (f < s->last) s->monotone = 0;
  s->last = f;
  s->calls++;
}

static void progress_reported(void** state) {
  (void)state;
  char p[512];
  if (!test_data("scans/autzen_trim.las", p, sizeof p)) skip();
  Seen seen = {0, 0, 1};
  tvImportOptions o = tv_terrain_import_options_default();
  o.cell = 2;
  o.progress = watch;
  o.progress_user = &seen;
  const char* path = p;
  tvError err;
  tvTerrain* t = tv_terrain_import(&path, 1, &o, NULL, &err);
  assert_non_null(t);
  assert_true(seen.calls >= 1);
  assert_true(seen.monotone);
  assert_abs(seen.last, 1.0, 1e-12);
  tv_terrain_destroy(t);
}

/* the commands: import --json keys, info --json layer ranges, export, one-line errors */
static void commands(void** state) {
  (void)state;
  char p[512];
  if (!test_data("scans/autzen_trim.las", p, sizeof p)) skip();
  char dir[256], out[512], png[512], cmd[2048];
  static char buf[1 << 16];
  assert_non_null(scratch_dir(dir, sizeof dir));
  snprintf(cmd, sizeof cmd, "%s import %s -o %s --cell 2 --fill 4 --json", TV_TOOL, p,
           scratch_path(dir, "autzen.tvt", out, sizeof out));
  assert_int_equal(run_capture(cmd, buf, sizeof buf), 0);
  json_error_t je;
  json_t* j = json_loads(buf, 0, &je);
  assert_non_null(j);
  const char* keys[] = {"points_read",  "points_rejected", "cells",
                        "cells_filled", "bounds",          "seconds"};
  for (size_t k = 0; k < sizeof keys / sizeof keys[0]; k++)
    assert_non_null(json_object_get(j, keys[k]));
  assert_int_equal(json_integer_value(json_object_get(j, "points_read")), 110000);
  assert_int_equal(json_integer_value(json_object_get(j, "points_rejected")), 0);
  assert_true(json_integer_value(json_object_get(j, "cells_filled")) > 0);
  json_t* bounds = json_object_get(j, "bounds");
  assert_abs(json_real_value(json_object_get(bounds, "xmin")), 636001.76, 0.005);
  assert_abs(json_real_value(json_object_get(bounds, "zmax")), 520.51, 0.005);
  json_decref(j);

  snprintf(cmd, sizeof cmd, "%s info %s --json", TV_TOOL, out);
  assert_int_equal(run_capture(cmd, buf, sizeof buf), 0);
  j = json_loads(buf, 0, &je);
  assert_non_null(j);
  json_t* layers = json_object_get(j, "layers");
  assert_int_equal(json_array_size(layers), 5);
  json_t* height = json_array_get(layers, 0);
  assert_string_equal(json_string_value(json_object_get(height, "name")), "height");
  assert_true(json_real_value(json_object_get(height, "min")) >= 406.26 - 1e-3);
  assert_true(json_real_value(json_object_get(height, "max")) <= 520.51 + 1e-3);
  assert_non_null(json_object_get(height, "mean"));
  assert_non_null(json_object_get(json_object_get(j, "metadata"), "import.stat"));
  json_decref(j);

  // the contact engine takes the file as its terrain
  snprintf(
      cmd, sizeof cmd,
      "%s contact --wheel cylinder:radius=0.125,width=0.16 --terrain %s --pose -10,20,%g --json",
      TV_TOOL, out, 430.0);
  assert_int_equal(run_capture(cmd, buf, sizeof buf), 0);
  assert_non_null(strstr(buf, "\"volume\""));

  snprintf(cmd, sizeof cmd, "%s export %s -o %s", TV_TOOL, out,
           scratch_path(dir, "autzen.png", png, sizeof png));
  assert_int_equal(run_capture(cmd, buf, sizeof buf), 0);
  size_t n;
  unsigned char* b = read_bytes(png, &n);
  assert_non_null(b);
  assert_memory_equal(b, "\x89PNG", 4);
  free(b);

  // a LAZ file: one line on stderr, status 1
  char laz[512];
  n = 0;
  unsigned char* las = read_bytes(p, &n);
  las[104] |= 0x80;
  write_bytes(scratch_path(dir, "autzen.laz", laz, sizeof laz), las, n);
  free(las);
  snprintf(cmd, sizeof cmd, "%s import %s -o %s/x.tvt 2>&1", TV_TOOL, laz, dir);
  assert_int_equal(run_capture(cmd, buf, sizeof buf), 1);
  assert_non_null(strstr(buf, "decompress it first"));
  assert_non_null(strchr(buf, '\n'));
  assert_true(strchr(buf, '\n') == buf + strlen(buf) - 1);
  scratch_remove(dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(isprs_ground),      cmocka_unit_test(poses_merge_scans),
      cmocka_unit_test(utm_millimetres),   cmocka_unit_test(mixed_inputs),
      cmocka_unit_test(progress_reported), cmocka_unit_test(commands),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
