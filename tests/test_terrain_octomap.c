/* test_terrain_octomap.c: OctoMap maps (terrain_octomap.cpp and the import of their voxels):
 * a map built voxel by voxel, written as .bt and .ot and gridded back; pruned leaves covering
 * every cell under them; the z range dropping a ceiling, on the built map and on geb079.bt;
 * other tree types, cut and forged files refused; scans fused so that rays carve away
 * spurious returns. */
#define _DEFAULT_SOURCE
#include <string.h>

#include "test_files.h"
#include "test_util.h"
#include "tv_import.h"
#include "tv_octomap.h"

/* floor voxels (tops at z = 0) over [0, 2) x [0, 1), a ceiling (tops at 2.5), and a full
 * block of 8 voxels at [0.4, 0.6)^3 that prunes into one 0.2 m leaf, at resolution 0.1 */
static tvOctoMap* room(void) {
  tvError err;
  tvOctoMap* m = tv_octomap_create(0.1, &err);
  assert_non_null(m);
  for (int i = 0; i < 20; i++)
    for (int j = 0; j < 10; j++) {
      double f[3] = {0.05 + 0.1 * i, 0.05 + 0.1 * j, -0.05}, c[3] = {f[0], f[1], 2.45};
      assert_int_equal(tv_octomap_mark(m, f, 1, &err), TV_OK);
      assert_int_equal(tv_octomap_mark(m, c, 1, &err), TV_OK);
    }
  for (int k = 0; k < 8; k++) {
    double p[3] = {0.45 + 0.1 * (k & 1), 0.45 + 0.1 * (k >> 1 & 1), 0.45 + 0.1 * (k >> 2 & 1)};
    assert_int_equal(tv_octomap_mark(m, p, 1, &err), TV_OK);
  }
  assert_int_equal(tv_octomap_finish(m, &err), TV_OK);
  return m;
}

static void built_map(void** state) {
  (void)state;
  char dir[256], bt[512], ot[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  tvOctoMap* m = room();
  tvVoxel* v;
  tvError err;
  int64_t n = tv_octomap_occupied(m, &v, &err);
  // 400 floor and ceiling leaves (some pruned into bigger ones) and the block as one leaf
  int block = 0;
  for (int64_t k = 0; k < n; k++)
    if (fabs(v[k].size - 0.2) < 1e-6 && fabs(v[k].z - 0.5) < 1e-6) block++;
  assert_int_equal(block, 1);
  free(v);
  assert_int_equal(tv_octomap_save(m, scratch_path(dir, "room.bt", bt, sizeof bt), 1, &err), TV_OK);
  assert_int_equal(tv_octomap_save(m, scratch_path(dir, "room.ot", ot, sizeof ot), 0, &err), TV_OK);
  tv_octomap_destroy(m);
  const char* files[2] = {bt, ot};
  for (int f = 0; f < 2; f++) {
    tvImportOptions o = tv_terrain_import_options_default();
    o.cell = 0.05;
    tvImportSummary s;
    // no z range: the ceiling's tops are the heights
    tvTerrain* t = tv_terrain_import(&files[f], 1, &o, &s, &err);
    if (!t) print_error("%s\n", err.msg);
    assert_non_null(t);
    double lo, hi;
    tv_terrain_height_range(t, &lo, &hi);
    assert_abs(lo, 2.5, 1e-6);
    assert_abs(hi, 2.5, 1e-6);
    tv_terrain_destroy(t);
    // z range below the ceiling: the floor, and the block's top over all 4 x 4 cells under it
    o.has_zrange = 1, o.zmin = -1, o.zmax = 1.5;
    t = tv_terrain_import(&files[f], 1, &o, &s, &err);
    assert_non_null(t);
    const tvGrid* g = tv_terrain_grid(t);
    assert_int_equal(g->nx, 40);
    assert_int_equal(g->ny, 20);
    int top = 0;
    for (int j = 0; j < g->ny; j++)
      for (int i = 0; i < g->nx; i++) {
        double x = g->x0 + (i + 0.5) * g->cell, y = g->y0 + (j + 0.5) * g->cell;
        double h = tv_terrain_heights_const(t)[j * g->nx + i];
        int under = x > 0.4 && x < 0.6 && y > 0.4 && y < 0.6;
        assert_abs(h, under ? 0.6 : 0.0, 1e-6);
        top += under;
      }
    assert_int_equal(top, 16);
    assert_string_equal(tv_terrain_get_meta(t, "import.stat"), "max");
    tv_terrain_destroy(t);
  }
  scratch_remove(dir);
}

static void bad_maps(void** state) {
  (void)state;
  char dir[256], bt[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  tvOctoMap* m = room();
  tvError err;
  assert_int_equal(tv_octomap_save(m, scratch_path(dir, "room.bt", bt, sizeof bt), 1, &err), TV_OK);
  tv_octomap_destroy(m);
  size_t n;
  unsigned char* b = read_bytes(bt, &n);
  // cut anywhere in the tree data
  for (size_t len = n - 1; len > n - 40; len -= 7) {
    assert_null(tv_octomap_load_memory(b, len, "cut.bt", &err));
    assert_non_null(strstr(err.msg, "cut file"));
  }
  // a header whose node count is off
  char* size = strstr((char*)b, "size ");
  assert_non_null(size);
  size[5] = size[5] == '9' ? '8' : (char)(size[5] + 1);
  assert_null(tv_octomap_load_memory(b, n, "size.bt", &err));
  assert_non_null(strstr(err.msg, "size.bt"));
  free(b);
  // another tree type
  const char color[] =
      "# Octomap OcTree file\nid ColorOcTree\nsize 1\nres 0.1\ndata\n\0\0\0\0\0\0\0\0";
  assert_null(tv_octomap_load_memory(color, sizeof color - 1, "color.ot", &err));
  assert_non_null(strstr(err.msg, "tree type 'ColorOcTree'"));
  // a forged chain of inner nodes deeper than the tree's 16 levels
  char deep[256];
  int h = sprintf(deep, "# Octomap OcTree binary file\nid OcTree\nsize 100\nres 0.1\ndata\n");
  for (int k = 0; k < 40; k++) deep[h + 2 * k] = 0x03, deep[h + 2 * k + 1] = 0x00;
  assert_null(tv_octomap_load_memory(deep, (size_t)h + 80, "deep.bt", &err));
  assert_non_null(strstr(err.msg, "levels deep"));
  // not an OctoMap, empty, a bad resolution
  assert_null(tv_octomap_load_memory("hello\n", 6, "x.bt", &err));
  assert_non_null(strstr(err.msg, "not an OctoMap file"));
  assert_null(tv_octomap_load_memory("", 0, "e.bt", &err));
  assert_non_null(strstr(err.msg, "empty file"));
  const char res[] = "# Octomap OcTree binary file\nid OcTree\nsize 0\nres -1\ndata\n";
  assert_null(tv_octomap_load_memory(res, sizeof res - 1, "res.bt", &err));
  assert_non_null(strstr(err.msg, "resolution"));
  scratch_remove(dir);
}

/* geb079.bt: an indoor floor whose top voxels are the ceiling */
static void geb079(void** state) {
  (void)state;
  char p[512];
  if (!test_data("scans/geb079.bt", p, sizeof p)) skip();
  tvError err;
  tvOctoMap* m = tv_octomap_load(p, &err);
  assert_non_null(m);
  assert_abs(tv_octomap_resolution(m), 0.08, 1e-12);
  tv_octomap_destroy(m);
  const char* path = p;
  for (int z = 0; z < 2; z++) {
    tvImportOptions o = tv_terrain_import_options_default();
    o.has_zrange = z, o.zmin = -1, o.zmax = 1.5;
    tvImportSummary s;
    tvTerrain* t = tv_terrain_import(&path, 1, &o, &s, &err);
    assert_non_null(t);
    const tvGrid* g = tv_terrain_grid(t);
    assert_abs(g->cell, 0.08, 1e-12);
    const float* h = tv_terrain_heights_const(t);
    int64_t cells = 0, high = 0, floor_cells = 0;
    for (int64_t k = 0; k < (int64_t)g->nx * g->ny; k++) {
      if (isnan(h[k])) continue;
      cells++;
      high += h[k] > 2.0;
      floor_cells += h[k] < 0.3;
    }
    printf("geb079 %s: %lld cells, %lld above 2 m, %lld below 0.3 m\n",
           z ? "z range -1:1.5" : "no z range", (long long)cells, (long long)high,
           (long long)floor_cells);
    if (!z) {
      // the ceiling covers most of the map from above
      assert_true(high > cells / 2);
    } else {
      double lo, hi;
      tv_terrain_height_range(t, &lo, &hi);
      assert_true(hi <= 1.5);
      assert_int_equal(high, 0);
      assert_true(floor_cells > cells * 45 / 100);
      assert_true(s.rejected_zrange > 0);
    }
    tv_terrain_destroy(t);
  }
}

/* write a scan in its sensor's frame with a pose file (identity rotation, translation s) */
static void write_scan(const char* dir, const char* name, const double* pts, int n,
                       const double s[3]) {
  char p[512], q[600];
  scratch_path(dir, name, p, sizeof p);
  FILE* f = fopen(p, "w");
  for (int k = 0; k < n; k++)
    fprintf(f, "%.17g %.17g %.17g\n", pts[3 * k] - s[0], pts[3 * k + 1] - s[1],
            pts[3 * k + 2] - s[2]);
  fclose(f);
  snprintf(q, sizeof q, "%s.pose", p);
  f = fopen(q, "w");
  fprintf(f, "1 0 0 %.17g\n0 1 0 %.17g\n0 0 1 %.17g\n0 0 0 1\n", s[0], s[1], s[2]);
  fclose(f);
}

/* scan A sees the ground and one spurious return in the air at m; three scans B see the
 * ground beyond m along rays through it. Gridded directly, m's column takes the spurious
 * height; fused, three misses outweigh one hit (log-odds 0.85 - 3 x 0.41 < 0) and the column
 * is ground again. Points sit on voxel centres (resolution 0.1) so the rays are exact. */
static void fuse_carves_free_space(void** state) {
  (void)state;
  char dir[256];
  assert_non_null(scratch_dir(dir, sizeof dir));
  const double m[3] = {-0.45, 0.05, 0.95};
  double ground[3 * 400];
  int ng = 0;
  for (int i = 0; i < 40; i++)
    for (int j = 0; j < 10; j++) {
      ground[3 * ng] = -2.95 + 0.1 * i, ground[3 * ng + 1] = -0.45 + 0.1 * j,
                 ground[3 * ng + 2] = -0.05;
      ng++;
    }
  double a[3 * 401];
  memcpy(a, ground, sizeof ground);
  memcpy(a + 3 * ng, m, sizeof m);
  const double sa[3] = {-0.45, 0.05, 4.95};
  write_scan(dir, "a.xyz", a, ng + 1, sa);
  const double targets[3][3] = {{4.05, 0.05, -0.05}, {4.05, 0.15, -0.05}, {3.95, 0.05, -0.05}};
  char names[3][16];
  for (int k = 0; k < 3; k++) {
    double s[3] = {2 * m[0] - targets[k][0], 2 * m[1] - targets[k][1], 2 * m[2] - targets[k][2]};
    snprintf(names[k], sizeof names[k], "b%d.xyz", k);
    write_scan(dir, names[k], targets[k], 1, s);
  }
  char pa[512], pb[3][512];
  const char* inputs[4] = {
      scratch_path(dir, "a.xyz", pa, sizeof pa), scratch_path(dir, names[0], pb[0], 512),
      scratch_path(dir, names[1], pb[1], 512), scratch_path(dir, names[2], pb[2], 512)};
  tvError err;
  tvImportOptions o = tv_terrain_import_options_default();
  o.cell = 0.1;
  o.stat = TV_STAT_MAX;
  tvTerrain* plain = tv_terrain_import(inputs, 4, &o, NULL, &err);
  if (!plain) print_error("%s\n", err.msg);
  assert_non_null(plain);
  assert_abs(tv_terrain_height_at(plain, m[0], m[1]), 0.95, 1e-6);
  o.fuse_octomap = 1;
  tvImportSummary s;
  tvTerrain* fused = tv_terrain_import(inputs, 4, &o, &s, &err);
  if (!fused) print_error("%s\n", err.msg);
  assert_non_null(fused);
  // the fused column: the ground voxel's top
  assert_abs(tv_terrain_height_at(fused, m[0], m[1]), 0.0, 1e-6);
  assert_abs(tv_terrain_height_at(fused, 0.55, 0.05), 0.0, 1e-6);
  assert_non_null(strstr(tv_terrain_get_meta(fused, "import.sensors"), "pose file"));
  tv_terrain_destroy(plain);
  tv_terrain_destroy(fused);
  // without sensor origins fusion is refused
  o.use_pose_files = 0;
  assert_null(tv_terrain_import(inputs, 4, &o, NULL, &err));
  assert_non_null(strstr(err.msg, "sensor origin"));
  scratch_remove(dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(built_map),
      cmocka_unit_test(bad_maps),
      cmocka_unit_test(geb079),
      cmocka_unit_test(fuse_carves_free_space),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
