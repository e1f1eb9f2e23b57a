/* test_terrain_gridding.c: gridding and clean-up (terrain_gridding.c, terrain_fill.c,
 * terrain_filter.c, terrain_import.c): a known surface recovered from a noisy cloud with
 * outliers, each statistic against a direct computation, hole filling against the plane it
 * must reproduce, the same bytes for 1 and 2 threads, rejections counted, impossible grids
 * refused. */
#define _DEFAULT_SOURCE
#include <string.h>

#include "terrain_import_internal.h"
#include "test_files.h"
#include "test_util.h"

/* a binary PLY of n double points */
static void write_cloud(const char* path, const double* xyz, int64_t n) {
  FILE* f = fopen(path, "wb");
  assert_non_null(f);
  fprintf(f,
          "ply\nformat binary_little_endian 1.0\nelement vertex %lld\nproperty double x\nproperty "
          "double y\n"
          "property double z\nend_header\n",
          (long long)n);
  for (int64_t k = 0; k < 3 * n; k++) {
    unsigned char b[8];
    lef64(b, xyz[k]);
    fwrite(b, 1, 8, f);
  }
  fclose(f);
}

static double surface(double x, double y) {
  return 0.3 * sin(x / 2.0) * cos(y / 3.0) + 0.05 * x;
}

/* the mean of the surface over cell (i, j) by a 16 x 16 midpoint rule: what a cell's mean
 * of uniformly placed points estimates */
static double cell_mean(const tvGrid* g, int i, int j) {
  double s = 0;
  for (int a = 0; a < 16; a++)
    for (int b = 0; b < 16; b++)
      s += surface(g->x0 + (i + (a + 0.5) / 16) * g->cell, g->y0 + (j + (b + 0.5) / 16) * g->cell);
  return s / 256;
}

typedef struct Errs {
  double rms, max;
  int64_t cells;
} Errs;

static Errs compare(const tvTerrain* t) {
  const tvGrid* g = tv_terrain_grid(t);
  const float* h = tv_terrain_heights_const(t);
  Errs e = {0, 0, 0};
  if (getenv("TV_TEST_VERBOSE")) printf("== compare\n");
  for (int j = 0; j < g->ny; j++)
    for (int i = 0; i < g->nx; i++) {
      float v = h[j * g->nx + i];
      if (isnan(v)) continue;
      double d = fabs(v - cell_mean(g, i, j));
      if (getenv("TV_TEST_VERBOSE") && d > 0.02)
        printf("cell %d %d: %.4f off, %u points\n", i, j, d,
               ((const uint32_t*)tv_terrain_layer_const(t, TV_LAYER_COUNT, NULL))[j * g->nx + i]);
      e.rms += d * d;
      e.max = fmax(e.max, d);
      e.cells++;
    }
  e.rms = sqrt(e.rms / (double)(e.cells ? e.cells : 1));
  return e;
}

/* 20 m x 20 m, ~20 points per 0.25 m cell, 1 cm noise, 2 % outliers 0.5-3 m up or down */
static int64_t make_noisy(double** out, int64_t* n_out, int64_t* outliers) {
  const int64_t n = 128000;
  double* xyz = malloc(sizeof(double) * 3 * n);
  tvRng r;
  tv_rng_seed(&r, 77);
  *outliers = 0;
  for (int64_t k = 0; k < n; k++) {
    double x = 20.0 * tv_rng_uniform(&r), y = 20.0 * tv_rng_uniform(&r);
    double z = surface(x, y) + 0.01 * tv_rng_normal(&r);
    if (tv_rng_uniform(&r) < 0.02) {
      z += (tv_rng_uniform(&r) < 0.5 ? -1 : 1) * (0.5 + 2.5 * tv_rng_uniform(&r));
      (*outliers)++;
    }
    xyz[3 * k] = x, xyz[3 * k + 1] = y, xyz[3 * k + 2] = z;
  }
  *out = xyz;
  *n_out = n;
  return n;
}

static tvTerrain* import1(const char* path, tvImportOptions* o, tvImportSummary* s) {
  tvError err;
  tvTerrain* t = tv_terrain_import(&path, 1, o, s, &err);
  if (!t) print_error("import: %s\n", err.msg);
  assert_non_null(t);
  return t;
}

/* the surface within stated tolerances: the error of a cell mean of ~20 points is about
 * sqrt(0.01^2 + (slope * 0.25)^2 / 12) / sqrt(20) ~ 4 mm at the steepest, so RMS 4 mm and
 * max 2 cm (5 sigma over 6400 cells); at least 98 % of the outliers rejected and at most
 * 0.1 % of the good points */
static void known_surface(void** state) {
  (void)state;
  char dir[256], p[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  double* xyz;
  int64_t n, outliers;
  make_noisy(&xyz, &n, &outliers);
  write_cloud(scratch_path(dir, "noisy.ply", p, sizeof p), xyz, n);
  tvImportOptions o = tv_terrain_import_options_default();
  o.cell = 0.25;
  o.origin_mode = TV_ORIGIN_ZERO;
  o.crop[0] = 0, o.crop[1] = 0, o.crop[2] = 20, o.crop[3] = 20;
  tvImportSummary s;
  // plain mean: the outliers spoil it
  tvTerrain* t = import1(p, &o, &s);
  Errs plain = compare(t);
  tv_terrain_destroy(t);
  assert_true(plain.max > 0.1);
  // mean with outlier rejection
  o.outlier_k = 3;
  t = import1(p, &o, &s);
  Errs clean = compare(t);
  printf(
      "mean: plain rms %.4f max %.3f; with --outliers 3: rms %.4f max %.4f over %lld cells; %lld "
      "of %lld outliers "
      "rejected\n",
      plain.rms, plain.max, clean.rms, clean.max, (long long)clean.cells,
      (long long)s.rejected_outlier, (long long)outliers);
  assert_true(clean.rms < 0.004);
  assert_true(clean.max < 0.02);
  assert_true(clean.cells > 6300);
  assert_true(s.rejected_outlier >= outliers * 98 / 100);
  assert_true(s.rejected_outlier <= outliers + (n - outliers) / 1000);
  assert_int_equal(s.points_read, n);
  assert_int_equal(s.points_used + s.rejected_outlier, n);
  tv_terrain_destroy(t);
  // median: robust on its own
  o.outlier_k = 0;
  o.stat = TV_STAT_MEDIAN;
  t = import1(p, &o, &s);
  Errs med = compare(t);
  printf("median: rms %.4f max %.4f\n", med.rms, med.max);
  assert_true(med.rms < 0.008);
  assert_true(med.max < 0.04);
  tv_terrain_destroy(t);
  free(xyz);
  scratch_remove(dir);
}

/* min, max, mean, count and spread of each cell against a direct computation */
static void statistics_direct(void** state) {
  (void)state;
  char dir[256], p[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  const int64_t n = 20000;
  double* xyz = malloc(sizeof(double) * 3 * n);
  tvRng r;
  tv_rng_seed(&r, 3);
  for (int64_t k = 0; k < n; k++)
    xyz[3 * k] = 10 * tv_rng_uniform(&r), xyz[3 * k + 1] = 5 * tv_rng_uniform(&r),
            xyz[3 * k + 2] = tv_rng_normal(&r);
  // corners pin the grid to [0, 10] x [0, 5] at 0.5 m: 20 x 10 cells
  xyz[0] = 0, xyz[1] = 0, xyz[3] = 9.999, xyz[4] = 4.999;
  write_cloud(scratch_path(dir, "c.ply", p, sizeof p), xyz, n);
  const tvStat stats[3] = {TV_STAT_MIN, TV_STAT_MAX, TV_STAT_MEAN};
  for (int s = 0; s < 3; s++) {
    tvImportOptions o = tv_terrain_import_options_default();
    o.cell = 0.5;
    o.stat = stats[s];
    o.origin_mode = TV_ORIGIN_ZERO;
    tvImportSummary sm;
    tvTerrain* t = import1(p, &o, &sm);
    const tvGrid* g = tv_terrain_grid(t);
    assert_int_equal(g->nx, 20);
    assert_int_equal(g->ny, 10);
    const float* h = tv_terrain_heights_const(t);
    const uint32_t* cnt = tv_terrain_layer_const(t, TV_LAYER_COUNT, NULL);
    const float* spr = tv_terrain_layer_const(t, TV_LAYER_SPREAD, NULL);
    for (int c = 0; c < 200; c += 7) {
      int i = c % 20, j = c / 20;
      double lo = INFINITY, hi = -INFINITY, sum = 0, sum2 = 0;
      int64_t m = 0;
      for (int64_t k = 0; k < n; k++)
        if ((int)floor(xyz[3 * k] / 0.5) == i && (int)floor(xyz[3 * k + 1] / 0.5) == j) {
          double z = xyz[3 * k + 2];
          lo = fmin(lo, z), hi = fmax(hi, z), sum += z, sum2 += z * z, m++;
        }
      double mean = sum / m, sd = sqrt(fmax(0, sum2 / m - mean * mean));
      double want = stats[s] == TV_STAT_MIN ? lo : stats[s] == TV_STAT_MAX ? hi : mean;
      assert_abs(h[c], want, 1e-6);
      assert_int_equal(cnt[c], m);
      assert_abs(spr[c], sd, 1e-5);
    }
    tv_terrain_destroy(t);
  }
  // min_points: every cell holds about 100 points; 150 leaves none
  tvImportOptions o = tv_terrain_import_options_default();
  o.cell = 0.5;
  o.min_points = 150;
  tvImportSummary sm;
  const char* path = p;
  tvError err;
  tvTerrain* t = tv_terrain_import(&path, 1, &o, &sm, &err);
  assert_non_null(t);
  assert_int_equal(sm.cells_sparse, 200);
  assert_int_equal(tv_terrain_nodata_count(t), 200);
  tv_terrain_destroy(t);
  free(xyz);
  scratch_remove(dir);
}

/* ground under vegetation: half the points of the cells are canopy 0.5-3 m up */
static void lowest_cluster_ground(void** state) {
  (void)state;
  const float v1[5] = {0.00f, 0.01f, 0.02f, 1.5f, 1.6f};
  assert_abs(tv_lowest_cluster(v1, 5, 5, 0.2, 3), 0.01, 1e-6);
  // a lone low outlier is skipped when the cell is dense enough to need 3
  const float v2[8] = {-2.0f, 0.0f, 0.1f, 0.2f, 0.25f, 2, 2.1f, 2.2f};
  assert_abs(tv_lowest_cluster(v2, 8, 40, 0.2, 3), 0.1375, 1e-6);
  // ... and taken in a sparse cell of 3 points (a quarter of the cell is 1 point)
  assert_abs(tv_lowest_cluster(v2, 3, 3, 0.2, 3), -2.0, 1e-6);
  float odd[5] = {5, 1, 4, 2, 3}, even[6] = {6, 1, 5, 2, 4, 3};
  assert_abs(tv_median_inplace(odd, 5), 3, 0);
  assert_abs(tv_median_inplace(even, 6), 3.5, 0);

  char dir[256], p[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  const int64_t n = 60000;
  double* xyz = malloc(sizeof(double) * 3 * n);
  tvRng r;
  tv_rng_seed(&r, 9);
  for (int64_t k = 0; k < n; k++) {
    double x = 10 * tv_rng_uniform(&r), y = 10 * tv_rng_uniform(&r);
    double z = 0.02 * x + 0.005 * tv_rng_normal(&r);
    if (x > 5 && tv_rng_uniform(&r) < 0.5) z += 0.5 + 2.5 * tv_rng_uniform(&r);
    xyz[3 * k] = x, xyz[3 * k + 1] = y, xyz[3 * k + 2] = z;
  }
  write_cloud(scratch_path(dir, "veg.ply", p, sizeof p), xyz, n);
  tvImportOptions o = tv_terrain_import_options_default();
  o.cell = 0.5;
  o.stat = TV_STAT_LOWEST_CLUSTER;
  o.origin_mode = TV_ORIGIN_ZERO;
  tvImportSummary s;
  tvTerrain* t = import1(p, &o, &s);
  const tvGrid* g = tv_terrain_grid(t);
  const float* h = tv_terrain_heights_const(t);
  double worst = 0;
  for (int j = 0; j < g->ny; j++)
    for (int i = 0; i < g->nx; i++) {
      double x = g->x0 + (i + 0.5) * g->cell;
      if (x > 9.9) continue;
      worst = fmax(worst, fabs(h[j * g->nx + i] - 0.02 * x));
    }
  printf("lowest-cluster under canopy: worst cell %.4f m from the ground\n", worst);
  // the 8 lowest of ~150 ground points in a cell sit at the bottom of its 1 cm slope and
  // noise: within 2.5 cm of the centre height
  assert_true(worst < 0.025);
  tv_terrain_destroy(t);
  free(xyz);
  scratch_remove(dir);
}

/* the same bytes for 1 and 2 threads, through every step that can use threads */
static void thread_count_invariance(void** state) {
  (void)state;
  char dir[256], p[512], a[512], b[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  double* xyz;
  int64_t n, outliers;
  make_noisy(&xyz, &n, &outliers);
  // a hole in the middle for the filling
  for (int64_t k = 0; k < n; k++)
    if (hypot(xyz[3 * k] - 10, xyz[3 * k + 1] - 10) < 1.0) xyz[3 * k + 2] = NAN;
  write_cloud(scratch_path(dir, "t.ply", p, sizeof p), xyz, n);
  const tvStat stats[2] = {TV_STAT_MEAN, TV_STAT_MEDIAN};
  for (int s = 0; s < 2; s++) {
    tvImportOptions o = tv_terrain_import_options_default();
    o.cell = 0.25;
    o.stat = stats[s];
    o.outlier_k = 3;
    o.fill_max = 2.0;
    o.smooth = 1;
    tvError err;
    o.threads = 1;
    tvTerrain* t1 = import1(p, &o, NULL);
    assert_int_equal(tv_terrain_save(t1, scratch_path(dir, "1.tvt", a, sizeof a), &err), TV_OK);
    o.threads = 2;
    tvImportSummary sm;
    tvTerrain* t2 = import1(p, &o, &sm);
    assert_int_equal(tv_terrain_save(t2, scratch_path(dir, "2.tvt", b, sizeof b), &err), TV_OK);
    assert_true(same_bytes(a, b));
    assert_true(sm.cells_filled > 25); /* cells wholly inside the 1 m disc: about 34 */
    assert_true(sm.rejected_nonfinite > 100);
    tv_terrain_destroy(t1);
    tv_terrain_destroy(t2);
  }
  free(xyz);
  scratch_remove(dir);
}

/* NaN and infinite coordinates dropped and counted; z range and crop counted */
static void rejections_counted(void** state) {
  (void)state;
  char dir[256], p[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  write_text(scratch_path(dir, "n.xyz", p, sizeof p),
             "0 0 0\n1 1 1\nnan 0 0\n0 inf 0\n0 0 -inf\n2 2 5\n3 3 0.5\n-50 3 0.5\n");
  tvImportOptions o = tv_terrain_import_options_default();
  o.cell = 1;
  o.has_zrange = 1, o.zmin = -1, o.zmax = 2;
  o.has_crop = 1, o.crop[0] = -10, o.crop[1] = -10, o.crop[2] = 10, o.crop[3] = 10;
  tvImportSummary s;
  tvTerrain* t = import1(p, &o, &s);
  assert_int_equal(s.points_read, 8);
  assert_int_equal(s.rejected_nonfinite, 3);
  assert_int_equal(s.rejected_zrange, 1);
  assert_int_equal(s.rejected_crop, 1);
  assert_int_equal(s.points_used, 3);
  assert_abs(s.bounds[3], 3, 0);
  assert_abs(s.bounds[5], 1, 0);
  tv_terrain_destroy(t);
  // all rejected: one line saying so
  write_text(p, "nan nan nan\n");
  const char* path = p;
  tvError err;
  assert_null(tv_terrain_import(&path, 1, &o, &s, &err));
  assert_non_null(strstr(err.msg, "no data to grid"));
  scratch_remove(dir);
}

/* a cell size that would need more memory than the machine has: refused with the estimate */
static void impossible_grid(void** state) {
  (void)state;
  char dir[256], p[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  write_text(scratch_path(dir, "wide.xyz", p, sizeof p), "0 0 0\n1000 1000 0\n");
  tvImportOptions o = tv_terrain_import_options_default();
  o.cell = 1e-4; /* 1e7 x 1e7 cells */
  const char* path = p;
  tvError err;
  assert_null(tv_terrain_import(&path, 1, &o, NULL, &err));
  printf("refused: %s\n", err.msg);
  assert_int_equal(err.code, TV_ERR_NOMEM);
  assert_non_null(strstr(err.msg, "would need"));
  assert_non_null(strstr(err.msg, "GiB"));
  o.cell = 2e-3; /* 5e5 x 5e5 = 2.5e11 cells: fits int32 per side, not the memory */
  assert_null(tv_terrain_import(&path, 1, &o, NULL, &err));
  assert_non_null(strstr(err.msg, "GiB"));
  scratch_remove(dir);
}

/* filling: a plane's interior hole comes back exactly; border holes and far cells stay */
static void hole_filling(void** state) {
  (void)state;
  tvGrid g = {60, 40, 0.1, 0, 0};
  int64_t n = 60 * 40;
  float* h = malloc(sizeof(float) * n);
  float* want = malloc(sizeof(float) * n);
  uint8_t* filled = calloc((size_t)n, 1);
  for (int j = 0; j < 40; j++)
    for (int i = 0; i < 60; i++)
      want[j * 60 + i] = h[j * 60 + i] = (float)(1.0 + 0.3 * i * 0.1 - 0.2 * j * 0.1);
  int64_t interior = 0;
  for (int j = 0; j < 40; j++)
    for (int i = 0; i < 60; i++) {
      double r = hypot(i - 20, j - 20);
      // an interior disc of radius 8 cells, a notch on the border, a long interior slot
      if (r < 8) h[j * 60 + i] = NAN, interior++;
      if (i < 3 && j > 10 && j < 15) h[j * 60 + i] = NAN;
      if (j == 30 && i > 35 && i < 58) h[j * 60 + i] = NAN, interior++;
    }
  tvError err;
  // every interior cell lies within 0.8 m of data
  int64_t f = tv_fill_holes(&g, h, filled, 0.8, 2, &err);
  assert_int_equal(f, interior);
  for (int64_t k = 0; k < n; k++) {
    int i = (int)(k % 60), j = (int)(k / 60);
    int border = i < 3 && j > 10 && j < 15;
    if (border) {
      assert_true(isnan(h[k]));
      assert_int_equal(filled[k], 0);
    } else {
      assert_abs(h[k], want[k], 2e-5);
    }
  }
  // a limit of 0.35 m fills only the hole's rim
  for (int64_t k = 0; k < n; k++) filled[k] = 0;
  for (int j = 0; j < 40; j++)
    for (int i = 0; i < 60; i++)
      if (hypot(i - 20, j - 20) < 8) h[j * 60 + i] = NAN;
  f = tv_fill_holes(&g, h, filled, 0.35, 1, &err);
  int64_t left = 0;
  for (int j = 0; j < 40; j++)
    for (int i = 0; i < 60; i++)
      if (hypot(i - 20, j - 20) < 8) {
        // the nearest data is the disc's outside: distance > 3.5 cells stays no-data
        double d = 8 - hypot(i - 20, j - 20);
        if (isnan(h[j * 60 + i])) left++;
        if (d < 2.0) assert_false(isnan(h[j * 60 + i]));
        if (d > 4.5) assert_true(isnan(h[j * 60 + i]));
      }
  assert_true(left > 0 && f > 0);
  free(h);
  free(want);
  free(filled);
}

/* neighbour outliers go, a plane survives both filters */
static void cell_filters(void** state) {
  (void)state;
  tvGrid g = {30, 30, 0.1, 0, 0};
  float h[900];
  for (int k = 0; k < 900; k++) h[k] = (float)(0.5 * (k % 30) * 0.1 + 0.25 * (k / 30) * 0.1);
  float plane[900];
  memcpy(plane, h, sizeof h);
  h[15 * 30 + 15] += 1.0f;
  h[3 * 30 + 20] -= 0.5f;
  tvError err;
  assert_int_equal(tv_filter_outlier_cells(&g, h, 3, 0.05, 2, &err), 2);
  assert_true(isnan(h[15 * 30 + 15]) && isnan(h[3 * 30 + 20]));
  memcpy(h, plane, sizeof h);
  assert_int_equal(tv_filter_smooth(&g, h, 3, 2, &err), TV_OK);
  // the binomial filter reproduces a plane away from the border (within float rounding)
  for (int j = 3; j < 27; j++)
    for (int i = 3; i < 27; i++) assert_abs(h[j * 30 + i], plane[j * 30 + i], 2e-6);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(known_surface),         cmocka_unit_test(statistics_direct),
      cmocka_unit_test(lowest_cluster_ground), cmocka_unit_test(thread_count_invariance),
      cmocka_unit_test(rejections_counted),    cmocka_unit_test(impossible_grid),
      cmocka_unit_test(hole_filling),          cmocka_unit_test(cell_filters),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
