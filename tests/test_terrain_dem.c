/* test_terrain_dem.c: DEM rasters through GDAL (terrain_gdal.c): the Mars-yard height map
 * against its own pixels read here with GDAL directly, resampling against bilinear
 * interpolation done here, GeoTIFF export read back bit for bit, bad rasters refused.
 *
 * How the Mars-yard file maps to metres: its geotransform is (-25, 50/257, 0, 25, 0, -50/257),
 * 257 x 257 pixels of 0.19455 m covering x, y in [-25, 25] m exactly (pixel-is-area, the first
 * row north); the values are heights in metres already (0.0144 to 4.8208: the 4.82 m of the
 * simulator's world model is the file's maximum) with no scale or offset. The simulator's model
 * stretches the same 257 samples as vertices over 50 m (spacing 50/256 = 0.19531 m, 0.4 % more);
 * the import keeps the file's own georeferencing. */
#define _DEFAULT_SOURCE
#include <gdal.h>
#include <string.h>

#include "test_files.h"
#include "test_util.h"
#include "tv_import.h"

static float* raw_pixels(const char* path, int* nx, int* ny, double gt[6]) {
  GDALAllRegister();
  GDALDatasetH d = GDALOpen(path, GA_ReadOnly);
  assert_non_null(d);
  *nx = GDALGetRasterXSize(d), *ny = GDALGetRasterYSize(d);
  assert_int_equal(GDALGetGeoTransform(d, gt), CE_None);
  float* z = malloc(sizeof(float) * (size_t)*nx * (size_t)*ny);
  assert_int_equal(GDALRasterIO(GDALGetRasterBand(d, 1), GF_Read, 0, 0, *nx, *ny, z, *nx, *ny,
                                GDT_Float32, 0, 0),
                   CE_None);
  GDALClose(d);
  return z;
}

static void marsyard_native(void** state) {
  (void)state;
  char p[512];
  if (!test_data("dem/marsyard2022_terrain_hm.tif", p, sizeof p)) skip();
  int nx, ny;
  double gt[6];
  float* raw = raw_pixels(p, &nx, &ny, gt);
  assert_int_equal(nx, 257);
  assert_int_equal(ny, 257);
  assert_abs(gt[1] * 257, 50.0, 1e-9);
  tvImportOptions o = tv_terrain_import_options_default();
  tvImportSummary s;
  tvError err;
  const char* path = p;
  tvTerrain* t = tv_terrain_import(&path, 1, &o, &s, &err);
  assert_non_null(t);
  const tvGrid* g = tv_terrain_grid(t);
  assert_int_equal(g->nx, 257);
  assert_int_equal(g->ny, 257);
  assert_abs(g->cell, 50.0 / 257.0, 1e-12);
  assert_abs(g->x0, -25.0, 1e-9);
  assert_abs(g->y0, -25.0, 1e-9);
  // cell (i, j) is pixel (i, 256 - j): the file is north up
  const float* h = tv_terrain_heights_const(t);
  for (int j = 0; j < 257; j++)
    for (int i = 0; i < 257; i++) assert_true(h[j * 257 + i] == raw[(256 - j) * 257 + i]);
  double lo, hi;
  tv_terrain_height_range(t, &lo, &hi);
  assert_abs(hi, 4.82, 0.005); /* the world model's height */
  assert_true(lo > 0.0 && lo < 0.05);
  assert_int_equal(s.points_read, 257 * 257);
  assert_non_null(strstr(tv_terrain_get_meta(t, "import.cell"), "the DEM's pixel"));
  tv_terrain_destroy(t);

  // resampled at 0.5 m: bilinear between pixel centres
  o.cell = 0.5;
  t = tv_terrain_import(&path, 1, &o, &s, &err);
  assert_non_null(t);
  g = tv_terrain_grid(t);
  h = tv_terrain_heights_const(t);
  for (int c = 0; c < g->nx * g->ny; c += 97) {
    int i = c % g->nx, j = c / g->nx;
    double x = g->x0 + (i + 0.5) * g->cell, y = g->y0 + (j + 0.5) * g->cell;
    double u = (x - gt[0]) / gt[1] - 0.5, v = (y - gt[3]) / gt[5] - 0.5;
    u = fmin(fmax(u, 0), 256), v = fmin(fmax(v, 0), 256);
    int c0 = (int)floor(u), r0 = (int)floor(v);
    int c1 = c0 < 256 ? c0 + 1 : c0, r1 = r0 < 256 ? r0 + 1 : r0;
    double fu = u - c0, fv = v - r0;
    double want = (1 - fu) * (1 - fv) * raw[r0 * 257 + c0] + fu * (1 - fv) * raw[r0 * 257 + c1] +
                  (1 - fu) * fv * raw[r1 * 257 + c0] + fu * fv * raw[r1 * 257 + c1];
    assert_abs(h[c], want, 1e-5);
  }
  tv_terrain_destroy(t);
  free(raw);
}

static void geotiff_round_trip(void** state) {
  (void)state;
  char dir[256], tif[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  tvGrid g = {31, 17, 0.2, -3.0, 1.0};
  tvError err;
  tvTerrain* t = tv_terrain_create(&g, &err);
  float* h = tv_terrain_heights(t);
  for (int k = 0; k < 31 * 17; k++) h[k] = k % 10 == 3 ? NAN : (float)(0.001 * k * k - 1.0);
  const double geo[3] = {400000.0, 5000000.0, 0.0};
  tv_terrain_set_geo_origin(t, geo);
  assert_int_equal(tv_terrain_export_geotiff(t, scratch_path(dir, "t.tif", tif, sizeof tif), &err),
                   TV_OK);
  tvImportOptions o = tv_terrain_import_options_default();
  o.origin_mode = TV_ORIGIN_GIVEN;
  memcpy(o.origin, geo, sizeof geo);
  const char* path = tif;
  tvTerrain* r = tv_terrain_import(&path, 1, &o, NULL, &err);
  if (!r) print_error("%s\n", err.msg);
  assert_non_null(r);
  const tvGrid* gr = tv_terrain_grid(r);
  assert_int_equal(gr->nx, 31);
  assert_int_equal(gr->ny, 17);
  assert_abs(gr->x0, -3.0, 1e-9);
  assert_abs(gr->y0, 1.0, 1e-9);
  assert_memory_equal(tv_terrain_heights_const(r), h, sizeof(float) * 31 * 17);
  tv_terrain_destroy(r);
  tv_terrain_destroy(t);
  scratch_remove(dir);
}

static void bad_rasters(void** state) {
  (void)state;
  char dir[256], p[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  tvError err;
  const char* path = p;
  tvImportOptions o = tv_terrain_import_options_default();
  write_bytes(scratch_path(dir, "empty.tif", p, sizeof p), "", 0);
  assert_null(tv_terrain_import(&path, 1, &o, NULL, &err));
  assert_non_null(strstr(err.msg, "empty.tif: empty file"));
  write_text(scratch_path(dir, "junk.tif", p, sizeof p), "II*\0 not really a tiff");
  assert_null(tv_terrain_import(&path, 1, &o, NULL, &err));
  assert_non_null(strstr(err.msg, "junk.tif"));
  assert_null(strchr(err.msg, '\n'));
  scratch_remove(dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(marsyard_native),
      cmocka_unit_test(geotiff_round_trip),
      cmocka_unit_test(bad_rasters),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
