/* test_terrain_mesh.c: terrain meshes rasterised by rays cast down (terrain_mesh.c): a plane
 * exactly, rock objects and materials becoming rigid cells, a mesh against a cloud sampled from
 * its own triangles, y-up files, a roof dropped by the z range, the project's Mars yard, and
 * bad files refused. */
#define _DEFAULT_SOURCE
#include <string.h>

#include "terrain_import_internal.h"
#include "test_files.h"
#include "test_util.h"

static tvTerrain* import1(const char* path, tvImportOptions* o, tvImportSummary* s) {
  tvError err;
  tvTerrain* t = tv_terrain_import(&path, 1, o, s, &err);
  if (!t) print_error("import %s: %s\n", path, err.msg);
  assert_non_null(t);
  return t;
}

static void plane_exact(void** state) {
  (void)state;
  char dir[256], p[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  // z = 0.1 + 0.2 x - 0.1 y over [0, 4] x [0, 2], two triangles
  write_text(scratch_path(dir, "plane.obj", p, sizeof p),
             "o ground\nv 0 0 0.1\nv 4 0 0.9\nv 4 2 0.7\nv 0 2 -0.1\nf 1 2 3\nf 1 3 4\n");
  tvImportOptions o = tv_terrain_import_options_default();
  o.cell = 0.1;
  tvImportSummary s;
  tvTerrain* t = import1(p, &o, &s);
  const tvGrid* g = tv_terrain_grid(t);
  assert_int_equal(g->nx, 40);
  assert_int_equal(g->ny, 20);
  assert_abs(g->x0, 0, 1e-12);
  const float* h = tv_terrain_heights_const(t);
  for (int j = 0; j < 20; j++)
    for (int i = 0; i < 40; i++) {
      double x = (i + 0.5) * 0.1, y = (j + 0.5) * 0.1;
      assert_abs(h[j * 40 + i], 0.1 + 0.2 * x - 0.1 * y, 2e-6);
    }
  assert_int_equal(s.points_read, 800);
  assert_int_equal(s.cells_rock, 0);
  tv_terrain_destroy(t);
  // y-up: the same plane written as (x, z, -y)
  write_text(scratch_path(dir, "yup.obj", p, sizeof p),
             "o ground\nv 0 0.1 0\nv 4 0.9 0\nv 4 0.7 -2\nv 0 -0.1 -2\nf 1 2 3\nf 1 3 4\n");
  o.mesh_up_y = 1;
  t = import1(p, &o, &s);
  h = tv_terrain_heights_const(t);
  assert_int_equal(tv_terrain_grid(t)->nx, 40);
  assert_abs(h[5 * 40 + 7], 0.1 + 0.2 * 0.75 - 0.1 * 0.55, 2e-6);
  tv_terrain_destroy(t);
  scratch_remove(dir);
}

/* a box [x0, x1] x [y0, y1] x [0, top] as an OBJ object */
static void box(FILE* f, const char* name, const char* mtl, double x0, double y0, double x1,
                double y1, double top, int* base) {
  fprintf(f, "o %s\n", name);
  if (mtl) fprintf(f, "usemtl %s\n", mtl);
  for (int k = 0; k < 8; k++)
    fprintf(f, "v %g %g %g\n", k & 1 ? x1 : x0, k & 2 ? y1 : y0, k & 4 ? top : -0.1);
  static const int q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                              {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (int k = 0; k < 6; k++)
    fprintf(f, "f %d %d %d %d\n", *base + q[k][0] + 1, *base + q[k][1] + 1, *base + q[k][2] + 1,
            *base + q[k][3] + 1);
  *base += 8;
}

static void rocks_and_roof(void** state) {
  (void)state;
  char dir[256], p[512], m[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  write_text(scratch_path(dir, "site.mtl", m, sizeof m),
             "newmtl RockMaterial\nKd 0.5 0.4 0.3\nnewmtl sand\nKd 0.8 0.7 0.5\n");
  FILE* f = fopen(scratch_path(dir, "site.obj", p, sizeof p), "w");
  fprintf(
      f, "mtllib site.mtl\no ground\nusemtl sand\nv 0 0 0\nv 4 0 0\nv 4 4 0\nv 0 4 0\nf 1 2 3 4\n");
  int base = 4;
  box(f, "rock_001", NULL, 1, 1, 2, 2, 0.5, &base);
  box(f, "boulder", "RockMaterial", 2.5, 0.5, 3.5, 1.5, 0.3, &base);
  box(f, "pebble", "sand", 3, 3, 3.5, 3.5, 0.2, &base);
  box(f, "roof", "sand", 0, 2.5, 2, 4, 2.0, &base);
  fclose(f);
  tvImportOptions o = tv_terrain_import_options_default();
  o.cell = 0.1;
  tvImportSummary s;
  tvTerrain* t = import1(p, &o, &s);
  const uint8_t* soil = tv_terrain_layer_const(t, TV_LAYER_SOIL, NULL);
  int32_t i, j;
  struct {
    double x, y, h;
    int rock;
  } probe[] = {{1.5, 1.5, 0.5, 1},
               {3.05, 1.05, 0.3, 1},
               {3.25, 3.25, 0.2, 0},
               {0.55, 0.55, 0, 0},
               {1.05, 3.05, 2.0, 0}};
  for (size_t k = 0; k < sizeof probe / sizeof probe[0]; k++) {
    assert_int_equal(tv_terrain_cell_of(t, probe[k].x, probe[k].y, &i, &j), 0);
    assert_abs(tv_terrain_height_at(t, probe[k].x, probe[k].y), probe[k].h, 1e-6);
    assert_int_equal(soil[j * tv_terrain_grid(t)->nx + i],
                     probe[k].rock ? TV_SOIL_ROCK : TV_SOIL_DEFAULT);
  }
  // rock cells: the two 1 m x 1 m tops, 100 cells each
  assert_int_equal(s.cells_rock, 200);
  tv_terrain_destroy(t);
  // a z range below the roof: the ground under it
  o.has_zrange = 1, o.zmin = -1, o.zmax = 1;
  t = import1(p, &o, &s);
  assert_abs(tv_terrain_height_at(t, 1.05, 3.05), 0.0, 1e-6);
  assert_abs(tv_terrain_height_at(t, 1.5, 1.5), 0.5, 1e-6);
  tv_terrain_destroy(t);
  scratch_remove(dir);
}

static double bump(double x, double y) {
  return 0.3 * sin(x) * cos(0.7 * y);
}

/* a smooth heightfield mesh, rasterised, against points sampled uniformly on its triangles
 * and gridded by their mean: the cell mean differs from the centre value by about
 * h^2/24 |laplacian| < 1 mm, and 60 samples a cell carry about 2 mm of sampling noise, so the
 * stated tolerances are 3 mm RMS and 12 mm at worst */
static void mesh_against_cloud(void** state) {
  (void)state;
  char dir[256], mp[512], cp[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  enum { N = 41 };
  double v[N * N][3];
  FILE* f = fopen(scratch_path(dir, "bumps.obj", mp, sizeof mp), "w");
  fprintf(f, "o ground\n");
  for (int j = 0; j < N; j++)
    for (int i = 0; i < N; i++) {
      double* q = v[j * N + i];
      q[0] = 0.2 * i, q[1] = 0.2 * j, q[2] = bump(q[0], q[1]);
      fprintf(f, "v %.17g %.17g %.17g\n", q[0], q[1], q[2]);
    }
  int tris[2 * (N - 1) * (N - 1)][3], nt = 0;
  for (int j = 0; j + 1 < N; j++)
    for (int i = 0; i + 1 < N; i++) {
      int a = j * N + i;
      int t1[3] = {a, a + 1, a + N + 1}, t2[3] = {a, a + N + 1, a + N};
      memcpy(tris[nt++], t1, sizeof t1);
      memcpy(tris[nt++], t2, sizeof t2);
      fprintf(f, "f %d %d %d\nf %d %d %d\n", t1[0] + 1, t1[1] + 1, t1[2] + 1, t2[0] + 1, t2[1] + 1,
              t2[2] + 1);
    }
  fclose(f);
  // sample: triangles by area (all equal in plan, so by their 3D area), points uniform inside
  const int64_t n = 96000;
  double* area = malloc(sizeof(double) * (size_t)nt);
  double total = 0;
  for (int k = 0; k < nt; k++) {
    const double *a = v[tris[k][0]], *b = v[tris[k][1]], *c = v[tris[k][2]];
    double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]},
           w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double cr[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2],
                    u[0] * w[1] - u[1] * w[0]};
    total += 0.5 * sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]);
    area[k] = total;
  }
  f = fopen(scratch_path(dir, "samples.xyz", cp, sizeof cp), "w");
  tvRng r;
  tv_rng_seed(&r, 11);
  for (int64_t s = 0; s < n; s++) {
    double pick = tv_rng_uniform(&r) * total;
    int lo = 0, hi = nt - 1;
    while (lo < hi) {
      int mid = (lo + hi) / 2;
      if (area[mid] < pick)
        lo = mid + 1;
      else
        hi = mid;
    }
    double r1 = sqrt(tv_rng_uniform(&r)), r2 = tv_rng_uniform(&r);
    const double *a = v[tris[lo][0]], *b = v[tris[lo][1]], *c = v[tris[lo][2]];
    double p[3];
    for (int q = 0; q < 3; q++) p[q] = (1 - r1) * a[q] + r1 * (1 - r2) * b[q] + r1 * r2 * c[q];
    fprintf(f, "%.17g %.17g %.17g\n", p[0], p[1], p[2]);
  }
  fclose(f);
  free(area);
  tvImportOptions o = tv_terrain_import_options_default();
  o.cell = 0.2;
  o.has_crop = 1, o.crop[0] = 0, o.crop[1] = 0, o.crop[2] = 7.9999, o.crop[3] = 7.9999;
  tvImportSummary s;
  tvTerrain* tm = import1(mp, &o, &s);
  tvTerrain* tc = import1(cp, &o, &s);
  const tvGrid *gm = tv_terrain_grid(tm), *gc = tv_terrain_grid(tc);
  assert_int_equal(gm->nx, 40);
  assert_int_equal(gc->nx, 40);
  assert_int_equal(gm->ny, gc->ny);
  assert_abs(gm->x0, gc->x0, 1e-12);
  const float *hm = tv_terrain_heights_const(tm), *hc = tv_terrain_heights_const(tc);
  double rms = 0, worst = 0;
  for (int k = 0; k < 1600; k++) {
    double d = fabs(hm[k] - hc[k]);
    rms += d * d;
    worst = fmax(worst, d);
  }
  rms = sqrt(rms / 1600);
  printf("mesh vs sampled cloud: rms %.4f m, worst %.4f m over 1600 cells\n", rms, worst);
  assert_true(rms < 0.003);
  assert_true(worst < 0.012);
  tv_terrain_destroy(tm);
  tv_terrain_destroy(tc);
  scratch_remove(dir);
}

/* the project's default ground: every cell on the mesh, rocks rigid, fast */
static void marsyard(void** state) {
  (void)state;
  const char* path = TV_MESH_DIR "/marsyard.obj";
  tvImportOptions o = tv_terrain_import_options_default();
  o.cell = 0.05;
  tvImportSummary s;
  tvTerrain* t = import1(path, &o, &s);
  const tvGrid* g = tv_terrain_grid(t);
  printf("marsyard at 5 cm: %d x %d cells, %lld rock, %.2f s\n", g->nx, g->ny,
         (long long)s.cells_rock, s.seconds);
  assert_int_equal(g->nx, 800);
  assert_int_equal(g->ny, 800);
  assert_abs(g->x0, -20, 1e-9);
  assert_int_equal(s.cells_nodata, 0);
  // rocks of 0.12 m to 1 m at Golombek-Rapp k = 0.05 cover a few percent of the ground
  assert_true(s.cells_rock > 640000 / 200 && s.cells_rock < 640000 / 20);
  double lo, hi;
  tv_terrain_height_range(t, &lo, &hi);
  assert_true(lo > -1.0 && hi < 1.0);
  tv_terrain_destroy(t);
  // the same bytes for 1 and 2 threads (heights and soil)
  char dir[256], a[512], b[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  tvError err;
  o.cell = 0.1;
  for (int th = 1; th <= 2; th++) {
    o.threads = th;
    t = import1(path, &o, &s);
    assert_int_equal(
        tv_terrain_save(t, scratch_path(dir, th == 1 ? "1.tvt" : "2.tvt", th == 1 ? a : b, 512),
                        &err),
        TV_OK);
    tv_terrain_destroy(t);
  }
  assert_true(same_bytes(a, b));
  scratch_remove(dir);
}

static void bad_meshes(void** state) {
  (void)state;
  char dir[256], p[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  tvError err;
  const char* path = p;
  tvImportOptions o = tv_terrain_import_options_default();
  o.cell = 0.1;
  write_bytes(scratch_path(dir, "empty.obj", p, sizeof p), "", 0);
  assert_null(tv_terrain_import(&path, 1, &o, NULL, &err));
  assert_non_null(strstr(err.msg, "empty.obj"));
  assert_null(strchr(err.msg, '\n'));
  write_text(scratch_path(dir, "points.obj", p, sizeof p), "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
  assert_null(tv_terrain_import(&path, 1, &o, NULL, &err));
  assert_non_null(strstr(err.msg, "points.obj"));
  write_text(scratch_path(dir, "junk.stl", p, sizeof p), "solid junk\n facet normal nonsense\n");
  assert_null(tv_terrain_import(&path, 1, &o, NULL, &err));
  assert_non_null(strstr(err.msg, "junk.stl"));
  scratch_remove(dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(plane_exact),        cmocka_unit_test(rocks_and_roof),
      cmocka_unit_test(mesh_against_cloud), cmocka_unit_test(marsyard),
      cmocka_unit_test(bad_meshes),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
