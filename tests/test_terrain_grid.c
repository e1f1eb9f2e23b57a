/* test_terrain_grid.c: the grid, layers, metadata, commit tiles, and terrains made in code
 * (terrain_grid.c, terrain_make.c, terrain_base.c). */
#include <omp.h>
#include <string.h>

#include "test_util.h"
#include "tv_terrain.h"

static void grid_checks(void** state) {
  (void)state;
  tvError err;
  tvGrid g = {10, 10, 0.0, 0, 0};
  assert_null(tv_terrain_create(&g, &err));
  assert_non_null(strstr(err.msg, "cell size"));
  g.cell = NAN;
  assert_null(tv_terrain_create(&g, &err));
  g.cell = 0.01;
  g.nx = 0;
  assert_null(tv_terrain_create(&g, &err));
  // a grid no machine holds: refused with the estimate
  tvGrid huge = {2000000, 2000000, 0.001, 0, 0};
  assert_null(tv_terrain_create(&huge, &err));
  assert_int_equal(err.code, TV_ERR_NOMEM);
  assert_non_null(strstr(err.msg, "GiB"));
  print_message("%s\n", err.msg);
}

static void layers_and_meta(void** state) {
  (void)state;
  tvError err;
  tvGrid g = {30, 20, 0.1, -1.5, -1.0};
  tvTerrain* t = tv_terrain_create(&g, &err);
  assert_non_null(t);
  assert_int_equal(tv_terrain_layer_count(t), 1);
  uint8_t* soil = tv_terrain_add_layer(t, "soil", TV_LAYER_U8, &err);
  assert_non_null(soil);
  assert_ptr_equal(tv_terrain_add_layer(t, "soil", TV_LAYER_U8, &err), soil);
  assert_null(tv_terrain_add_layer(t, "soil", TV_LAYER_F32, &err));
  assert_non_null(strstr(err.msg, "uint8"));
  tvLayerType ty;
  assert_ptr_equal(tv_terrain_layer(t, "soil", &ty), soil);
  assert_int_equal(ty, TV_LAYER_U8);
  soil[5] = 3;
  assert_int_equal(tv_terrain_remove_layer(t, "height"), TV_ERR_INVALID);
  tv_terrain_set_meta(t, "source", "a");
  tv_terrain_set_meta(t, "source", "b");
  assert_string_equal(tv_terrain_get_meta(t, "source"), "b");
  assert_int_equal(tv_terrain_meta_count(t), 1);
  tvTerrain* c = tv_terrain_clone(t, &err);
  assert_memory_equal(tv_terrain_layer(c, "soil", NULL), soil, 600);
  assert_string_equal(tv_terrain_get_meta(c, "source"), "b");
  assert_int_equal(tv_terrain_remove_layer(t, "soil"), TV_OK);
  assert_null(tv_terrain_layer(t, "soil", NULL));
  // cells: (x0 + i h) on the left edge belongs to cell i, the right border to none
  int32_t i, j;
  assert_int_equal(tv_terrain_cell_of(t, -1.5, -1.0, &i, &j), 0);
  assert_true(i == 0 && j == 0);
  assert_int_equal(tv_terrain_cell_of(t, -1.5 + 0.25, -1.0 + 0.15, &i, &j), 0);
  assert_true(i == 2 && j == 1);
  assert_int_equal(tv_terrain_cell_of(t, 1.5, 0, &i, &j), -1);
  tv_terrain_destroy(c);
  tv_terrain_destroy(t);
  tv_terrain_destroy(NULL);
}

/* the count of possible writes: moved on by every mutable accessor, never by the const ones */
static void edits_count_writers(void** state) {
  (void)state;
  tvError err;
  tvGrid g = {8, 8, 0.1, 0, 0};
  tvTerrain* t = tv_terrain_create(&g, &err);
  assert_non_null(t);
  uint64_t e = tv_terrain_edits(t);
  // readers leave it
  (void)tv_terrain_heights_const(t);
  (void)tv_terrain_layer_const(t, "height", NULL);
  (void)tv_terrain_max_over(t, 0, 0, 7, 7);
  assert_true(tv_terrain_edits(t) == e);
  // each writer moves it
  (void)tv_terrain_heights(t);
  assert_true(tv_terrain_edits(t) > e);
  e = tv_terrain_edits(t);
  assert_non_null(tv_terrain_add_layer(t, "a", TV_LAYER_F32, &err));
  assert_true(tv_terrain_edits(t) > e);
  e = tv_terrain_edits(t);
  assert_non_null(tv_terrain_add_layer(t, "a", TV_LAYER_F32, &err)); /* the existing one */
  assert_true(tv_terrain_edits(t) > e);
  e = tv_terrain_edits(t);
  assert_non_null(tv_terrain_layer(t, "a", NULL));
  assert_true(tv_terrain_edits(t) > e);
  e = tv_terrain_edits(t);
  assert_null(tv_terrain_layer(t, "missing", NULL)); /* nothing handed out */
  assert_true(tv_terrain_edits(t) == e);
  assert_int_equal(tv_terrain_remove_layer(t, "a"), TV_OK);
  assert_true(tv_terrain_edits(t) > e);
  tv_terrain_destroy(t);
}

static void plane_and_normal(void** state) {
  (void)state;
  tvError err;
  tvGrid g = {50, 40, 0.02, 10.0, -3.0};
  tvTerrain* t = tv_terrain_make_plane(&g, 0.5, 0.2, -0.1, &err);
  for (int32_t j = 0; j < g.ny; j += 7)
    for (int32_t i = 0; i < g.nx; i += 5) {
      double x = g.x0 + (i + 0.5) * g.cell, y = g.y0 + (j + 0.5) * g.cell;
      assert_abs(tv_terrain_heights_const(t)[j * g.nx + i], 0.5 + 0.2 * x - 0.1 * y, 1e-5);
      double n[3];
      tv_terrain_normal(t, i, j, n);
      double k = 1 / sqrt(1 + 0.04 + 0.01);
      assert_abs(n[0], -0.2 * k, 1e-4);
      assert_abs(n[1], 0.1 * k, 1e-4);
      assert_abs(n[2], k, 1e-4);
    }
  double lo, hi;
  tv_terrain_height_range(t, &lo, &hi);
  assert_abs(lo, 0.5 + 0.2 * 10.01 - 0.1 * (-3 + 0.79), 1e-5);
  assert_abs(hi, 0.5 + 0.2 * 10.99 - 0.1 * (-2.99), 1e-5);
  tv_terrain_destroy(t);
}

/* the same seed gives the same bytes on 1 and 2 threads; the RMS is what was asked */
static void rough_deterministic(void** state) {
  (void)state;
  tvError err;
  tvGrid g = {800, 600, 0.01, -4, -3};
  tvRoughSpec r = {0.1, 0.02, 1.0, 6, 0.5, 99};
  omp_set_num_threads(1);
  tvTerrain* a = tv_terrain_make_rough(&g, &r, &err);
  omp_set_num_threads(2);
  tvTerrain* b = tv_terrain_make_rough(&g, &r, &err);
  assert_memory_equal(tv_terrain_heights_const(a), tv_terrain_heights_const(b), 800 * 600 * 4);
  r.seed = 100;
  tvTerrain* c = tv_terrain_make_rough(&g, &r, &err);
  assert_true(memcmp(tv_terrain_heights_const(a), tv_terrain_heights_const(c), 800 * 600 * 4) != 0);
  const float* h = tv_terrain_heights_const(a);
  double m = 0, v = 0;
  for (int k = 0; k < 800 * 600; k++) m += h[k];
  m /= 800 * 600;
  for (int k = 0; k < 800 * 600; k++) v += (h[k] - m) * (h[k] - m);
  double rms = sqrt(v / (800 * 600));
  print_message("rough: mean %.4f rms %.4f (asked 0.1, 0.02)\n", m, rms);
  assert_abs(m, 0.1, 0.01);
  assert_rel(rms, 0.02, 0.25);
  r.octaves = 0;
  assert_null(tv_terrain_make_rough(&g, &r, &err));
  assert_non_null(strstr(err.msg, "octaves"));
  tv_terrain_destroy(a);
  tv_terrain_destroy(b);
  tv_terrain_destroy(c);
}

/* 4000 x 4000 cells work; the tiles bound the heights from above and follow edits */
static void large_and_tiles(void** state) {
  (void)state;
  tvError err;
  tvGrid g = {4000, 4000, 0.005, -10, -10};
  tvRoughSpec r = {0.0, 0.01, 2.0, 4, 0.5, 5};
  tvTerrain* t = tv_terrain_make_rough(&g, &r, &err);
  assert_non_null(t);
  double scan = -INFINITY;
  const float* h = tv_terrain_heights_const(t);
  for (int32_t j = 1000; j <= 1100; j++)
    for (int32_t i = 2000; i <= 2050; i++) scan = fmax(scan, h[(size_t)j * 4000 + i]);
  double tiles = tv_terrain_max_over(t, 2000, 1000, 2050, 1100);
  assert_true(tiles >= scan);
  float* w = tv_terrain_heights(t); /* stale: scanning from now on */
  w[(size_t)1050 * 4000 + 2025] = 5.0f;
  w[(size_t)1050 * 4000 + 2026] = NAN;
  assert_abs(tv_terrain_max_over(t, 2000, 1000, 2050, 1100), 5.0, 0);
  tv_terrain_update_region(t, 2025, 1050, 2026, 1050);
  assert_abs(tv_terrain_max_over(t, 2000, 1000, 2050, 1100), 5.0, 0);
  assert_int_equal(tv_terrain_nodata_count(t), 1);
  assert_true(tv_terrain_max_over(t, 5000, 5000, 5001, 5001) == -INFINITY);
  tv_terrain_destroy(t);
}

/* every tile's maximum and no-data flag against a scan of its cells, on a grid of many tile
 * columns (611: more than one span of the refresh, a partial last tile) with no-data and
 * infinite cells, after a commit and after an edit refreshed over part of it */
static void check_tiles(const tvTerrain* t, int32_t nx, int32_t ny) {
  const float* h = tv_terrain_heights_const(t);
  for (int32_t tj = 0; tj * TV_TILE < ny; tj++)
    for (int32_t ti = 0; ti * TV_TILE < nx; ti++) {
      float m = -INFINITY;
      int nodata = 0;
      for (int32_t j = tj * TV_TILE; j < (tj + 1) * TV_TILE && j < ny; j++)
        for (int32_t i = ti * TV_TILE; i < (ti + 1) * TV_TILE && i < nx; i++) {
          float v = h[(size_t)j * (size_t)nx + (size_t)i];
          if (isnan(v))
            nodata = 1;
          else
            m = fmaxf(m, v);
        }
      int32_t i0 = ti * TV_TILE, j0 = tj * TV_TILE;
      double got = tv_terrain_max_over(t, i0, j0, i0 + TV_TILE - 1, j0 + TV_TILE - 1);
      assert_true(got == (double)m);
      assert_int_equal(tv_terrain_nodata_near(t, i0, j0, i0, j0), nodata);
    }
}

static void tiles_against_scan(void** state) {
  (void)state;
  tvError err;
  const int32_t nx = 611, ny = 45;
  tvGrid g = {nx, ny, 0.01, 0, 0};
  tvRoughSpec r = {0.0, 0.01, 2.0, 4, 0.5, 7};
  tvTerrain* t = tv_terrain_make_rough(&g, &r, &err);
  assert_non_null(t);
  float* w = tv_terrain_heights(t);
  for (int32_t k = 0; k < nx * ny; k += 97) w[k] = NAN;
  w[5 * nx + 300] = INFINITY;
  w[40 * nx + 610] = -INFINITY;
  for (int32_t i = 0; i < nx; i++) w[(size_t)44 * nx + (size_t)i] = NAN; /* a row all no-data */
  assert_int_equal(tv_terrain_commit(t, &err), TV_OK);
  check_tiles(t, nx, ny);
  // an edit across several spans of tiles, refreshed over it
  w = tv_terrain_heights(t);
  for (int32_t j = 10; j <= 30; j++)
    for (int32_t i = 100; i <= 590; i++) w[(size_t)j * nx + (size_t)i] += 0.001f * (float)(i % 13);
  w[20 * nx + 400] = NAN;
  w[12 * nx + 260] = 1.0f;
  tv_terrain_update_region(t, 100, 10, 590, 30);
  check_tiles(t, nx, ny);
  tv_terrain_destroy(t);
}

/* a tile whose highest cells are zeros of both signs keeps the zero of its first column that
 * reaches it: the tiles' maxima come out the same bits whatever loops the machine takes (ties
 * in neighbouring columns, in neighbouring pairs and between the halves of a tile) */
static void tiles_keep_the_first_zero(void** state) {
  (void)state;
  tvError err;
  const int32_t nx = 27, ny = 8; /* three whole tiles and a partial one */
  tvGrid g = {nx, ny, 0.01, 0, 0};
  tvTerrain* t = tv_terrain_make_flat(&g, -1.0, &err);
  assert_non_null(t);
  float* w = tv_terrain_heights(t);
  w[2 * nx + 0] = -0.0f, w[5 * nx + 1] = 0.0f;   /* tile 0: columns 0 and 1 */
  w[3 * nx + 9] = -0.0f, w[0 * nx + 10] = 0.0f;  /* tile 1: columns 9 and 10 */
  w[1 * nx + 19] = 0.0f, w[6 * nx + 20] = -0.0f; /* tile 2: columns 19 and 20 */
  w[4 * nx + 25] = -0.0f, w[2 * nx + 26] = 0.0f; /* tile 3 (three columns): 25 and 26 */
  assert_int_equal(tv_terrain_commit(t, &err), TV_OK);
  const int neg[4] = {1, 1, 0, 1};
  for (int k = 0; k < 4; k++) {
    double m = tv_terrain_max_over(t, k * TV_TILE, 0, k * TV_TILE, 0);
    assert_true(m == 0.0);
    assert_int_equal(signbit(m) != 0, neg[k]);
  }
  tv_terrain_destroy(t);
}

static void base_helpers(void** state) {
  (void)state;
  tvRng a, b;
  tv_rng_seed(&a, 1);
  tv_rng_seed(&b, 1);
  double s = 0, s2 = 0;
  for (int k = 0; k < 100000; k++) {
    double x = tv_rng_normal(&a);
    assert_true(x == tv_rng_normal(&b));
    s += x;
    s2 += x * x;
  }
  assert_abs(s / 1e5, 0, 0.02);
  assert_abs(s2 / 1e5, 1, 0.02);
  // roll, pitch, yaw: a point on the body x axis after yaw 90 deg lies on the world y axis
  tvPose p = tv_pose_from_euler(0, 0, 0, 0, 0, M_PI / 2);
  double m[9];
  tv_quat_to_mat(p.quat, m);
  assert_abs(m[3], 1, 1e-15);
  p = tv_pose_from_euler(0, 0, 0, 0.3, 0.2, 0.1);
  tv_quat_to_mat(p.quat, m);
  // z-y-x order: R = Rz Ry Rx; element (2,0) is -sin(pitch)
  assert_abs(m[6], -sin(0.2), 1e-15);
  assert_abs(m[7], cos(0.2) * sin(0.3), 1e-15);
  // atomic files: nothing at the path until the commit
  char tmp[512], path[256];
  snprintf(path, sizeof path, "/tmp/tv_base_%d.txt", 7);
  remove(path);
  tvError err;
  FILE* f = tv_file_begin(path, tmp, sizeof tmp, &err);
  fputs("x", f);
  assert_null(fopen(path, "r"));
  assert_int_equal(tv_file_commit(f, tmp, path, &err), TV_OK);
  FILE* g = fopen(path, "r");
  assert_non_null(g);
  fclose(g);
  remove(path);
}

/* tv_order_by_cost against its definition: costs non-increasing along the order, ties in index
 * order, every index once */
static void order_by_cost(void** state) {
  (void)state;
  const int64_t cost[7] = {3, 9, 3, 0, 9, 12, 3};
  const int want[7] = {5, 1, 4, 0, 2, 6, 3};
  int order[7];
  tv_order_by_cost(7, cost, order);
  assert_memory_equal(order, want, sizeof want);
  tv_order_by_cost(1, cost, order);
  assert_int_equal(order[0], 0);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(grid_checks),
      cmocka_unit_test(layers_and_meta),
      cmocka_unit_test(plane_and_normal),
      cmocka_unit_test(rough_deterministic),
      cmocka_unit_test(large_and_tiles),
      cmocka_unit_test(tiles_against_scan),
      cmocka_unit_test(tiles_keep_the_first_zero),
      cmocka_unit_test(base_helpers),
      cmocka_unit_test(edits_count_writers),
      cmocka_unit_test(order_by_cost),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
