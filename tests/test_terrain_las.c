/* test_terrain_las.c: the LAS reader (terrain_las.c) on the shared real files and on files
 * written here for every version and point format, and every bad header refused. */
#define _DEFAULT_SOURCE
#include <string.h>

#include "test_files.h"
#include "test_util.h"
#include "tv_import.h"

static const uint16_t min_len[11] = {20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67};

/* a LAS file of n points at x = 636000 + 0.125 k, y = 848000 - 0.25 k, z = 400 + 0.001 k
 * (scale 0.001, offsets 636000 848000 0), each record `extra` bytes longer than its format */
static size_t make_las(unsigned char* b, int minor, int fmt, int extra, uint32_t n, uint64_t n64) {
  size_t hsize = minor >= 4 ? 375 : minor == 3 ? 235 : 227;
  uint16_t rec = (uint16_t)(min_len[fmt] + extra);
  memset(b, 0, hsize + (size_t)rec * n64 + 64);
  memcpy(b, "LASF", 4);
  b[24] = 1, b[25] = (unsigned char)minor;
  le16(b + 94, (uint16_t)hsize);
  // one 54-byte VLR between header and points, as real files have
  le32(b + 96, (uint32_t)(hsize + 54));
  le32(b + 100, 1);
  b[104] = (unsigned char)fmt;
  le16(b + 105, rec);
  le32(b + 107, n);
  lef64(b + 131, 0.001), lef64(b + 139, 0.001), lef64(b + 147, 0.001);
  lef64(b + 155, 636000.0), lef64(b + 163, 848000.0), lef64(b + 171, 0.0);
  if (minor >= 4) le64(b + 247, n64);
  unsigned char* p = b + hsize + 54;
  for (uint64_t k = 0; k < n64; k++, p += rec) {
    le32(p, (uint32_t)(125 * k));
    le32(p + 4, (uint32_t)(int32_t)(-250 * (int64_t)k));
    le32(p + 8, (uint32_t)(400000 + k));
    memset(p + 12, 0xA5, rec - 12u); /* attributes and extra bytes must not leak into x y z */
  }
  return hsize + 54 + (size_t)rec * n64;
}

static int64_t read_all(tvPointReader* r, double* xyz, int64_t max) {
  tvError err;
  int64_t n = 0, got;
  while ((got = tv_terrain_points_read(r, xyz + 3 * n, max - n, &err)) > 0) n += got;
  assert_true(got == 0);
  return n;
}

static void every_version_and_format(void** state) {
  (void)state;
  static unsigned char buf[375 + 54 + 80 * 100 + 64];
  double xyz[3 * 100];
  for (int minor = 0; minor <= 4; minor++)
    for (int fmt = 0; fmt <= 10; fmt++)
      for (int extra = 0; extra <= 3; extra += 3) {
        // LAS 1.4 files may leave the legacy count at 0 (formats 6-10 must)
        uint32_t legacy = minor == 4 && fmt >= 6 ? 0 : 100;
        size_t n = make_las(buf, minor, fmt, extra, legacy, 100);
        tvError err;
        tvPointReader* r = tv_terrain_points_open_memory(buf, n, TV_POINTS_AUTO, "gen.las", &err);
        if (!r) print_error("LAS 1.%d format %d extra %d: %s\n", minor, fmt, extra, err.msg);
        assert_non_null(r);
        assert_int_equal(tv_terrain_points_info(r)->declared, 100);
        assert_int_equal(read_all(r, xyz, 100), 100);
        for (int k = 0; k < 100; k += 33) {
          assert_abs(xyz[3 * k], 636000.0 + 0.125 * k, 1e-9);
          assert_abs(xyz[3 * k + 1], 848000.0 - 0.25 * k, 1e-9);
          assert_abs(xyz[3 * k + 2], 400.0 + 0.001 * k, 1e-9);
        }
        // a second pass reads the same
        assert_int_equal(tv_terrain_points_rewind(r, &err), TV_OK);
        assert_int_equal(read_all(r, xyz, 100), 100);
        assert_abs(xyz[3 * 99], 636000.0 + 0.125 * 99, 1e-9);
        tv_terrain_points_close(r);
      }
}

static void bad_headers(void** state) {
  (void)state;
  static unsigned char buf[375 + 54 + 34 * 10 + 64];
  tvError err;
  size_t n = make_las(buf, 2, 3, 0, 10, 10);
  // header counts larger than the file
  le32(buf + 107, 11);
  assert_null(tv_terrain_points_open_memory(buf, n, TV_POINTS_LAS, "count.las", &err));
  assert_non_null(strstr(err.msg, "count.las"));
  assert_non_null(strstr(err.msg, "header says 11 points"));
  le32(buf + 107, 10);
  // a record shorter than its format needs
  le16(buf + 105, 20);
  assert_null(tv_terrain_points_open_memory(buf, n, TV_POINTS_LAS, "autzen.las", &err));
  assert_string_equal(err.msg,
                      "autzen.las: byte 105: point record length 20 < 34 required by format 3");
  le16(buf + 105, 34);
  // LAZ: the compression bit
  buf[104] = 0x83;
  assert_null(tv_terrain_points_open_memory(buf, n, TV_POINTS_LAS, "scan.laz", &err));
  assert_non_null(strstr(err.msg, "LAZ"));
  assert_non_null(strstr(err.msg, "decompress"));
  buf[104] = 3;
  // wrong magic, empty, cut header, unknown version, zero scale
  buf[0] = 'X';
  assert_null(tv_terrain_points_open_memory(buf, n, TV_POINTS_LAS, "magic.las", &err));
  assert_non_null(strstr(err.msg, "expected 'LASF'"));
  buf[0] = 'L';
  assert_null(tv_terrain_points_open_memory(buf, 0, TV_POINTS_LAS, "empty.las", &err));
  assert_non_null(strstr(err.msg, "empty file"));
  assert_null(tv_terrain_points_open_memory(buf, 100, TV_POINTS_LAS, "short.las", &err));
  assert_non_null(strstr(err.msg, "cut file"));
  buf[25] = 7;
  assert_null(tv_terrain_points_open_memory(buf, n, TV_POINTS_LAS, "v17.las", &err));
  assert_non_null(strstr(err.msg, "version 1.7"));
  buf[25] = 2;
  lef64(buf + 139, 0.0);
  assert_null(tv_terrain_points_open_memory(buf, n, TV_POINTS_LAS, "scale.las", &err));
  assert_non_null(strstr(err.msg, "scale"));
  lef64(buf + 139, 0.001);
  // a point offset past the end
  le32(buf + 96, (uint32_t)n + 10);
  assert_null(tv_terrain_points_open_memory(buf, n, TV_POINTS_LAS, "offset.las", &err));
  le32(buf + 96, 227 + 54);
  tvPointReader* r = tv_terrain_points_open_memory(buf, n, TV_POINTS_LAS, "fine.las", &err);
  assert_non_null(r);
  tv_terrain_points_close(r);
}

/* autzen_trim.las: 110,000 points whose extent is the header's (SOURCES.md) */
static void autzen(void** state) {
  (void)state;
  char p[512];
  if (!test_data("scans/autzen_trim.las", p, sizeof p)) skip();
  tvError err;
  tvPointReader* r = tv_terrain_points_open(p, TV_POINTS_AUTO, &err);
  assert_non_null(r);
  const tvPointInfo* in = tv_terrain_points_info(r);
  assert_int_equal(in->declared, 110000);
  double* xyz = malloc(sizeof(double) * 3 * 110000);
  assert_int_equal(read_all(r, xyz, 110000), 110000);
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (int k = 0; k < 110000; k++)
    for (int a = 0; a < 3; a++)
      lo[a] = fmin(lo[a], xyz[3 * k + a]), hi[a] = fmax(hi[a], xyz[3 * k + a]);
  // SOURCES.md: x 636001.76-637179.22, y 848935.20-849497.90, z 406.26-520.51 (scale 0.01)
  const double want[6] = {636001.76, 848935.20, 406.26, 637179.22, 849497.90, 520.51};
  for (int a = 0; a < 3; a++) {
    assert_abs(lo[a], want[a], 0.005);
    assert_abs(hi[a], want[a + 3], 0.005);
    assert_abs(in->bounds[a], want[a], 0.005);
    assert_abs(in->bounds[a + 3], want[a + 3], 0.005);
  }
  free(xyz);
  tv_terrain_points_close(r);
}

/* test1_4.las: LAS 1.4, format 6, 1,000 points (legacy and 64-bit counts) */
static void las14(void** state) {
  (void)state;
  char p[512];
  if (!test_data("scans/test1_4.las", p, sizeof p)) skip();
  tvError err;
  tvPointReader* r = tv_terrain_points_open(p, TV_POINTS_AUTO, &err);
  assert_non_null(r);
  assert_non_null(
      strstr(tv_terrain_points_info(r)->detail, "LAS 1.4 point format 6 (30-byte records)"));
  double xyz[3 * 1000];
  assert_int_equal(read_all(r, xyz, 1000), 1000);
  for (int k = 0; k < 1000; k++)
    for (int a = 0; a < 3; a++) {
      assert_true(xyz[3 * k + a] >= tv_terrain_points_info(r)->bounds[a] - 1e-6);
      assert_true(xyz[3 * k + a] <= tv_terrain_points_info(r)->bounds[a + 3] + 1e-6);
    }
  tv_terrain_points_close(r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(every_version_and_format),
      cmocka_unit_test(bad_headers),
      cmocka_unit_test(autzen),
      cmocka_unit_test(las14),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
