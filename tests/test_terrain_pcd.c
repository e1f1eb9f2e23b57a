/* test_terrain_pcd.c: the PCD reader (terrain_pcd.c) and the LZF decoder (terrain_lzf.c):
 * ascii, binary and binary_compressed files written here (with this file's own LZF encoder),
 * any field order, padding and double fields; the shared ISPRS scan; bad files refused. */
#define _DEFAULT_SOURCE
#include <string.h>

#include "terrain_reader.h"
#include "test_files.h"
#include "test_util.h"

/* an LZF encoder written for this test: greedy matches of 3 to 264 bytes up to 8 KiB back,
 * literal runs of up to 32 bytes; returns the compressed size */
static size_t lzf_encode(const unsigned char* in, size_t n, unsigned char* out) {
  size_t ip = 0, op = 0, lit_start = 0;
  while (ip < n) {
    size_t best = 0, dist = 0;
    size_t from = ip > 8192 ? ip - 8192 : 0;
    for (size_t c = from; c < ip; c++) {
      size_t l = 0;
      while (ip + l < n && l < 264 && in[c + l] == in[ip + l]) l++;
      if (l > best) best = l, dist = ip - c;
    }
    if (best >= 3) {
      // flush the pending literals, then the back reference
      while (lit_start < ip) {
        size_t run = ip - lit_start > 32 ? 32 : ip - lit_start;
        out[op++] = (unsigned char)(run - 1);
        memcpy(out + op, in + lit_start, run);
        op += run, lit_start += run;
      }
      size_t len = best - 2, d = dist - 1;
      if (len < 7)
        out[op++] = (unsigned char)((len << 5) | (d >> 8));
      else
        out[op++] = (unsigned char)((7 << 5) | (d >> 8)), out[op++] = (unsigned char)(len - 7);
      out[op++] = (unsigned char)(d & 0xFF);
      ip += best;
      lit_start = ip;
    } else {
      ip++;
    }
  }
  while (lit_start < n) {
    size_t run = n - lit_start > 32 ? 32 : n - lit_start;
    out[op++] = (unsigned char)(run - 1);
    memcpy(out + op, in + lit_start, run);
    op += run, lit_start += run;
  }
  return op;
}

static void lzf(void** state) {
  (void)state;
  unsigned char in[5000], comp[6000], back[5000];
  // random bytes, then runs and repeats of them: literals, short and long references
  tvRng r;
  tv_rng_seed(&r, 1);
  for (int k = 0; k < 5000; k++)
    in[k] = k < 1500 ? (unsigned char)tv_rng_next(&r) : k < 2000 ? 7 : in[k - 1400 - k % 3];
  size_t c = lzf_encode(in, sizeof in, comp);
  assert_true(c < sizeof in * 6 / 10); /* the data repeats: matches were found */
  const char* why = NULL;
  size_t at;
  assert_int_equal(tv_lzf_decompress(comp, c, back, sizeof back, &why, &at), 0);
  assert_memory_equal(in, back, sizeof in);
  // corrupt streams: a reference before the start, a cut stream, a too small output
  const unsigned char bad_ref[] = {0x00, 'a', 0x20, 0x05};
  assert_int_equal(tv_lzf_decompress(bad_ref, sizeof bad_ref, back, 10, &why, &at), -1);
  assert_non_null(strstr(why, "before the start"));
  assert_int_equal(tv_lzf_decompress(comp, c - 1, back, sizeof back, &why, &at), -1);
  assert_int_equal(tv_lzf_decompress(comp, c, back, sizeof back - 1, &why, &at), -1);
  // a literal run of 5 bytes and a back reference of 4 bytes 2 back: "abcdedede"
  const unsigned char ok[] = {0x04, 'a', 'b', 'c', 'd', 'e', 0x40, 0x01};
  assert_int_equal(tv_lzf_decompress(ok, sizeof ok, back, 9, &why, &at), 0);
  assert_memory_equal(back, "abcdedede", 9);
}

typedef struct Pt {
  double x, y, z;
} Pt;

static Pt point(int k) {
  return (Pt){10.0 + 0.5 * k, -3.0 + 0.25 * (k % 13), 0.125 * (k % 5)};
}

/* a PCD with fields "rgb z _ x y" (z double, a 3-byte padding field, x y float) in a mode */
static size_t make_pcd(unsigned char* b, const char* mode, int n, int declared) {
  int len = sprintf((char*)b,
                    "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS rgb z _ x "
                    "y\nSIZE 4 8 1 4 4\n"
                    "TYPE U F U F F\nCOUNT 1 1 3 1 1\nWIDTH %d\nHEIGHT 1\nVIEWPOINT 1 2 3 1 0 0 "
                    "0\nPOINTS %d\nDATA %s\n",
                    declared, declared, mode);
  unsigned char* p = b + len;
  const int rec = 4 + 8 + 3 + 4 + 4;
  if (strcmp(mode, "ascii") == 0) {
    for (int k = 0; k < n; k++) {
      Pt q = point(k);
      p += sprintf((char*)p, "%u %.17g 0 0 0 %.9g %.9g\n", 4278190080u, q.z, q.x, q.y);
    }
    return (size_t)(p - b);
  }
  unsigned char* recs = malloc((size_t)rec * n);
  for (int k = 0; k < n; k++) {
    Pt q = point(k);
    unsigned char* r = recs + (size_t)rec * k;
    le32(r, 0xFF00FF00u);
    lef64(r + 4, q.z);
    r[12] = r[13] = r[14] = 0x77;
    lef32(r + 15, (float)q.x);
    lef32(r + 19, (float)q.y);
  }
  if (strcmp(mode, "binary") == 0) {
    memcpy(p, recs, (size_t)rec * n);
    free(recs);
    return (size_t)(p - b) + (size_t)rec * n;
  }
  // binary_compressed: field-major, then LZF
  unsigned char* soa = malloc((size_t)rec * n);
  size_t at = 0;
  const int off[5] = {0, 4, 12, 15, 19}, sz[5] = {4, 8, 3, 4, 4};
  for (int f = 0; f < 5; f++)
    for (int k = 0; k < n; k++, at += (size_t)sz[f])
      memcpy(soa + at, recs + (size_t)rec * k + off[f], (size_t)sz[f]);
  size_t c = lzf_encode(soa, (size_t)rec * n, p + 8);
  le32(p, (uint32_t)c);
  le32(p + 4, (uint32_t)(rec * n));
  free(recs);
  free(soa);
  return (size_t)(p - b) + 8 + c;
}

static void modes_and_fields(void** state) {
  (void)state;
  const char* modes[3] = {"ascii", "binary", "binary_compressed"};
  static unsigned char buf[200000];
  double xyz[3 * 500];
  for (int m = 0; m < 3; m++) {
    size_t n = make_pcd(buf, modes[m], 500, 500);
    tvError err;
    tvPointReader* r = tv_terrain_points_open_memory(buf, n, TV_POINTS_AUTO, "gen.pcd", &err);
    if (!r) print_error("%s: %s\n", modes[m], err.msg);
    assert_non_null(r);
    assert_int_equal(tv_terrain_points_info(r)->format, TV_POINTS_PCD);
    assert_true(tv_terrain_points_info(r)->has_viewpoint);
    assert_abs(tv_terrain_points_info(r)->viewpoint[2], 3.0, 0);
    for (int pass = 0; pass < 2; pass++) {
      int64_t got = 0, g;
      while ((g = tv_terrain_points_read(r, xyz + 3 * got, 500 - got, &err)) > 0) got += g;
      assert_int_equal(g, 0);
      assert_int_equal(got, 500);
      for (int k = 0; k < 500; k++) {
        Pt q = point(k);
        assert_abs(xyz[3 * k], q.x, 1e-5);
        assert_abs(xyz[3 * k + 1], q.y, 1e-6);
        assert_abs(xyz[3 * k + 2], q.z, 0);
      }
      assert_int_equal(tv_terrain_points_rewind(r, &err), TV_OK);
    }
    tv_terrain_points_close(r);
  }
}

static void bad_files(void** state) {
  (void)state;
  static unsigned char buf[200000];
  tvError err;
  // header counts larger than the file, in each mode
  size_t n = make_pcd(buf, "binary", 100, 101);
  assert_null(tv_terrain_points_open_memory(buf, n, TV_POINTS_PCD, "count.pcd", &err));
  assert_non_null(strstr(err.msg, "header says 101 points"));
  n = make_pcd(buf, "ascii", 100, 101);
  tvPointReader* r = tv_terrain_points_open_memory(buf, n, TV_POINTS_PCD, "count.pcd", &err);
  assert_non_null(r);
  double xyz[3 * 200];
  int64_t got = 0, g;
  while ((g = tv_terrain_points_read(r, xyz, 200, &err)) > 0) got += g;
  assert_true(g < 0);
  assert_non_null(strstr(err.msg, "file ends after 100 of the 101 points"));
  tv_terrain_points_close(r);
  n = make_pcd(buf, "binary_compressed", 100, 100);
  assert_null(tv_terrain_points_open_memory(buf, n - 5, TV_POINTS_PCD, "cut.pcd", &err));
  assert_non_null(strstr(err.msg, "cut file"));
  // a corrupt LZF stream: a back reference before the start
  unsigned char* data = (unsigned char*)strstr((char*)buf, "DATA binary_compressed\n") + 23;
  data[8] = 0xE0;
  assert_null(tv_terrain_points_open_memory(buf, n, TV_POINTS_PCD, "lzf.pcd", &err));
  assert_non_null(strstr(err.msg, "LZF data corrupt"));
  // an uncompressed size that does not match the points
  n = make_pcd(buf, "binary_compressed", 100, 100);
  data = (unsigned char*)strstr((char*)buf, "DATA binary_compressed\n") + 23;
  le32(data + 4, 2300 + 1);
  assert_null(tv_terrain_points_open_memory(buf, n, TV_POINTS_PCD, "usize.pcd", &err));
  assert_non_null(strstr(err.msg, "uncompressed size"));
  // header faults
  const char* bad[] = {
      "VERSION 0.6\nFIELDS x y z\n",
      "FIELDS a b c\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nPOINTS 1\nDATA ascii\n1 2 3\n",
      "FIELDS x y z\nSIZE 4 4\n",
      "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 2\nPOINTS 3\nDATA ascii\n",
      "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 1\nDATA zip\n",
      "VERSION 0.7\n"};
  const char* want[] = {"VERSION 0.6",    "no 'x'",     "SIZE has 2 values",
                        "WIDTH x HEIGHT", "DATA 'zip'", "without a DATA line"};
  for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
    assert_null(
        tv_terrain_points_open_memory(bad[k], strlen(bad[k]), TV_POINTS_PCD, "bad.pcd", &err));
    if (!strstr(err.msg, want[k])) print_error("case %zu: '%s'\n", k, err.msg);
    assert_non_null(strstr(err.msg, want[k]));
  }
  assert_null(tv_terrain_points_open_memory("", 0, TV_POINTS_PCD, "empty.pcd", &err));
  assert_non_null(strstr(err.msg, "empty file"));
}

/* samp11-utm.pcd: binary_compressed, 38,010 float points (SOURCES.md) */
static void isprs_scan(void** state) {
  (void)state;
  char p[512];
  if (!test_data("scans/samp11-utm.pcd", p, sizeof p)) skip();
  tvError err;
  tvPointReader* r = tv_terrain_points_open(p, TV_POINTS_AUTO, &err);
  assert_non_null(r);
  assert_int_equal(tv_terrain_points_info(r)->declared, 38010);
  double* xyz = malloc(sizeof(double) * 3 * 40000);
  int64_t got = 0, g;
  while ((g = tv_terrain_points_read(r, xyz + 3 * got, 40000 - got, &err)) > 0) got += g;
  assert_int_equal(got, 38010);
  // UTM zone 32 coordinates of Stuttgart (ISPRS filter test sample 11), heights 295-405 m
  for (int64_t k = 0; k < got; k++) {
    assert_true(xyz[3 * k] > 512000 && xyz[3 * k] < 513000);
    assert_true(xyz[3 * k + 1] > 5403000 && xyz[3 * k + 1] < 5404000);
    assert_true(xyz[3 * k + 2] > 290 && xyz[3 * k + 2] < 410);
  }
  free(xyz);
  tv_terrain_points_close(r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(lzf),
      cmocka_unit_test(modes_and_fields),
      cmocka_unit_test(bad_files),
      cmocka_unit_test(isprs_scan),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
