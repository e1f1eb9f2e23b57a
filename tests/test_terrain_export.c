/* test_terrain_export.c: meshes and images of a terrain (terrain_export.c, terrain_png.c):
 * a PLY or OBJ export rasterised again gives the heights back, no-data stays no-data; the PNG
 * decoded here equals the PGM and the grey mapping. */
#define _DEFAULT_SOURCE
#include <png.h>
#include <string.h>

#include "terrain_internal.h"
#include "test_files.h"
#include "test_util.h"
#include "tv_import.h"

static tvTerrain* sample(void) {
  tvGrid g = {24, 16, 0.25, -1.5, 2.0};
  tvError err;
  tvTerrain* t = tv_terrain_create(&g, &err);
  float* h = tv_terrain_heights(t);
  for (int j = 0; j < 16; j++)
    for (int i = 0; i < 24; i++) h[j * 24 + i] = (float)(0.3 * sin(0.4 * i) + 0.02 * j);
  h[5 * 24 + 7] = NAN;
  h[10 * 24 + 12] = NAN;
  h[10 * 24 + 13] = NAN;
  tv_terrain_commit(t, &err);
  return t;
}

static void mesh_round_trip(void** state) {
  (void)state;
  char dir[256], p[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  tvTerrain* t = sample();
  const char* names[2] = {"t.ply", "t.obj"};
  for (int f = 0; f < 2; f++) {
    tvError err;
    assert_int_equal(tv_terrain_export(t, scratch_path(dir, names[f], p, sizeof p), &err), TV_OK);
    tvImportOptions o = tv_terrain_import_options_default();
    o.cell = 0.25;
    const char* path = p;
    tvTerrain* r = tv_terrain_import(&path, 1, &o, NULL, &err);
    if (!r) print_error("%s: %s\n", names[f], err.msg);
    assert_non_null(r);
    const tvGrid *g = tv_terrain_grid(t), *gr = tv_terrain_grid(r);
    assert_int_equal(gr->nx, g->nx);
    assert_int_equal(gr->ny, g->ny);
    assert_abs(gr->x0, g->x0, 1e-9);
    assert_abs(gr->y0, g->y0, 1e-9);
    const float *a = tv_terrain_heights_const(t), *b = tv_terrain_heights_const(r);
    for (int k = 0; k < 24 * 16; k++) {
      if (isnan(a[k]))
        assert_true(isnan(b[k]));
      else
        assert_abs(b[k], a[k], 3e-5); /* rim cells are sampled 1e-4 cell aside (terrain_mesh.c) */
    }
    tv_terrain_destroy(r);
  }
  tvError err;
  assert_int_not_equal(tv_terrain_export(t, scratch_path(dir, "t.xyz", p, sizeof p), &err), TV_OK);
  assert_non_null(strstr(err.msg, "expected .ply, .obj, .tif, .png or .pgm"));
  tv_terrain_destroy(t);
  scratch_remove(dir);
}

static void images(void** state) {
  (void)state;
  char dir[256], png[512], pgm[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  tvTerrain* t = sample();
  tvError err;
  assert_int_equal(tv_terrain_export(t, scratch_path(dir, "t.png", png, sizeof png), &err), TV_OK);
  assert_int_equal(tv_terrain_export(t, scratch_path(dir, "t.pgm", pgm, sizeof pgm), &err), TV_OK);
  // decode the PNG
  FILE* f = fopen(png, "rb");
  png_structp ps = png_create_read_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
  png_infop pi = png_create_info_struct(ps);
  png_init_io(ps, f);
  png_read_info(ps, pi);
  assert_int_equal(png_get_image_width(ps, pi), 24);
  assert_int_equal(png_get_image_height(ps, pi), 16);
  assert_int_equal(png_get_bit_depth(ps, pi), 8);
  unsigned char img[16 * 24];
  for (int r = 0; r < 16; r++) png_read_row(ps, img + 24 * r, NULL);
  png_destroy_read_struct(&ps, &pi, NULL);
  fclose(f);
  size_t n;
  unsigned char* p5 = read_bytes(pgm, &n);
  const char head[] = "P5\n24 16\n255\n";
  assert_memory_equal(p5, head, sizeof head - 1);
  assert_memory_equal(p5 + sizeof head - 1, img, sizeof img);
  // the mapping: row 0 is the north (j = 15); no-data 0; lowest 1, highest 255
  const float* h = tv_terrain_heights_const(t);
  double lo, hi;
  tv_terrain_height_range(t, &lo, &hi);
  int saw_lo = 0, saw_hi = 0;
  for (int j = 0; j < 16; j++)
    for (int i = 0; i < 24; i++) {
      unsigned char g = img[(15 - j) * 24 + i];
      float v = h[j * 24 + i];
      if (isnan(v))
        assert_int_equal(g, 0);
      else
        assert_int_equal(g, 1 + (int)lround(254.0 * (v - lo) / (hi - lo)));
      saw_lo |= g == 1, saw_hi |= g == 255;
    }
  assert_true(saw_lo && saw_hi);
  free(p5);
  tv_terrain_destroy(t);
  scratch_remove(dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(mesh_round_trip),
      cmocka_unit_test(images),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
