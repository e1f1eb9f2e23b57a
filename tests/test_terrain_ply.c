/* test_terrain_ply.c: the PLY reader (terrain_ply.c): ascii, binary little- and big-endian,
 * old and sized type names, elements before the vertices, meshes; the shared file; bad files. */
#define _DEFAULT_SOURCE
#include <string.h>

#include "test_files.h"
#include "test_util.h"
#include "tv_import.h"

static int64_t read_all(tvPointReader* r, double* xyz, int64_t max, tvError* err) {
  int64_t n = 0, got;
  while ((got = tv_terrain_points_read(r, xyz + 3 * n, max - n, err)) > 0) n += got;
  return got < 0 ? got : n;
}

static double px(int k) {
  return 1.5 * k - 7.0;
}
static double py(int k) {
  return 0.25 * (k % 9);
}
static double pz(int k) {
  return -0.5 + 0.0625 * k;
}

/* a PLY: a 2-record "camera" element with a list before the vertices; vertices with
 * "uchar red, type x, type y, double z, float nx"; a face element */
static size_t make_ply(unsigned char* b, const char* fmt, const char* ftype, int n, int declared,
                       int faces) {
  int len = sprintf(
      (char*)b,
      "ply\nformat %s 1.0\ncomment made by test_terrain_ply\nobj_info nothing\nelement camera 2\n"
      "property list uchar int ids\nproperty float focal\nelement vertex %d\nproperty uchar red\n"
      "property %s x\nproperty %s y\nproperty double z\nproperty float nx\nelement face %d\n"
      "property list uchar int vertex_indices\nend_header\n",
      fmt, declared, ftype, ftype, faces);
  unsigned char* p = b + len;
  int big = strcmp(fmt, "binary_big_endian") == 0, ascii = strcmp(fmt, "ascii") == 0;
  int dbl = strcmp(ftype, "double") == 0 || strcmp(ftype, "float64") == 0;
  if (ascii) {
    p += sprintf((char*)p, "3 1 2 3 0.5\n0 0.75\n");
    for (int k = 0; k < n; k++)
      p += sprintf((char*)p, "200 %.17g %.17g %.17g 0.5\n", px(k), py(k), pz(k));
    for (int k = 0; k < faces; k++) p += sprintf((char*)p, "3 0 1 2\n");
    return (size_t)(p - b);
  }
  // binary: camera records (a list of 3 ints, then one of none), then vertices
  unsigned char cam[64];
  memset(cam, 0, sizeof cam);
  size_t c = 0;
  cam[c++] = 3;
  for (int k = 0; k < 3; k++, c += 4)
    cam[big ? c + 3 : c] = (unsigned char)k; /* small ints either way */
  c += 4;                                    /* focal: any bytes */
  cam[c++] = 0;
  c += 4;
  memcpy(p, cam, c);
  p += c;
  for (int k = 0; k < n; k++) {
    *p++ = 200;
    double v[3] = {px(k), py(k), pz(k)};
    for (int a = 0; a < 3; a++) {
      int as_double = a == 2 || dbl;
      unsigned char tmp[8];
      if (as_double) {
        uint64_t u;
        memcpy(&u, &v[a], 8);
        for (int q = 0; q < 8; q++) tmp[q] = (unsigned char)(u >> (8 * (big ? 7 - q : q)));
        memcpy(p, tmp, 8);
        p += 8;
      } else {
        if (big)
          bef32(p, (float)v[a]);
        else
          lef32(p, (float)v[a]);
        p += 4;
      }
    }
    lef32(p, 0.5f);
    p += 4;
  }
  for (int k = 0; k < faces; k++) {
    *p++ = 3;
    for (int q = 0; q < 3; q++, p += 4) le32(p, (uint32_t)q);
  }
  return (size_t)(p - b);
}

static void formats_and_types(void** state) {
  (void)state;
  const char* fmts[3] = {"ascii", "binary_little_endian", "binary_big_endian"};
  const char* types[4] = {"float", "float32", "double", "float64"};
  static unsigned char buf[100000];
  double xyz[3 * 300];
  for (int f = 0; f < 3; f++)
    for (int t = 0; t < 4; t++) {
      size_t n = make_ply(buf, fmts[f], types[t], 300, 300, 2);
      tvError err;
      tvPointReader* r = tv_terrain_points_open_memory(buf, n, TV_POINTS_AUTO, "gen.ply", &err);
      if (!r) print_error("%s %s: %s\n", fmts[f], types[t], err.msg);
      assert_non_null(r);
      assert_int_equal(tv_terrain_points_info(r)->mesh_faces, 2);
      for (int pass = 0; pass < 2; pass++) {
        assert_int_equal(read_all(r, xyz, 300, &err), 300);
        for (int k = 0; k < 300; k++) {
          assert_abs(xyz[3 * k], px(k), 0);
          assert_abs(xyz[3 * k + 1], py(k), 0);
          assert_abs(xyz[3 * k + 2], pz(k), 0);
        }
        assert_int_equal(tv_terrain_points_rewind(r, &err), TV_OK);
      }
      tv_terrain_points_close(r);
    }
}

static void bad_files(void** state) {
  (void)state;
  static unsigned char buf[100000];
  tvError err;
  size_t n = make_ply(buf, "binary_little_endian", "float", 100, 101, 0);
  assert_null(tv_terrain_points_open_memory(buf, n, TV_POINTS_PLY, "count.ply", &err));
  assert_non_null(strstr(err.msg, "header says 101 vertices"));
  n = make_ply(buf, "ascii", "float", 100, 101, 0);
  tvPointReader* r = tv_terrain_points_open_memory(buf, n, TV_POINTS_PLY, "count.ply", &err);
  assert_non_null(r);
  double xyz[3 * 200];
  assert_true(read_all(r, xyz, 200, &err) < 0);
  assert_non_null(strstr(err.msg, "file ends after 100 of the 101 vertices"));
  tv_terrain_points_close(r);
  const char* bad[] = {"plx\nformat ascii 1.0\nend_header\n",
                       "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                       "property float y\nend_header\n1 2\n",
                       "ply\nformat binary 1.0\nend_header\n",
                       "ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n",
                       "ply\nformat ascii 1.0\nelement face 1\nend_header\n",
                       "ply\nformat ascii 1.0\nelement vertex 3\n"};
  const char* want[] = {"expected 'ply'",    "no property 'z'",
                        "format 'binary'",   "unknown property type 'quad'",
                        "no vertex element", "without end_header"};
  for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
    assert_null(
        tv_terrain_points_open_memory(bad[k], strlen(bad[k]), TV_POINTS_PLY, "bad.ply", &err));
    if (!strstr(err.msg, want[k])) print_error("case %zu: '%s'\n", k, err.msg);
    assert_non_null(strstr(err.msg, want[k]));
  }
  assert_null(tv_terrain_points_open_memory("", 0, TV_POINTS_PLY, "empty.ply", &err));
  assert_non_null(strstr(err.msg, "empty file"));
}

/* simple_binary.ply: three float vertices, (-1, 0, 0), (0, 1, 0), (1, 0, 0) */
static void shared_file(void** state) {
  (void)state;
  char p[512];
  if (!test_data("scans/simple_binary.ply", p, sizeof p)) skip();
  tvError err;
  tvPointReader* r = tv_terrain_points_open(p, TV_POINTS_AUTO, &err);
  assert_non_null(r);
  double xyz[9];
  assert_int_equal(read_all(r, xyz, 3, &err), 3);
  const double want[9] = {-1, 0, 0, 0, 1, 0, 1, 0, 0};
  for (int k = 0; k < 9; k++) assert_abs(xyz[k], want[k], 0);
  assert_int_equal(tv_terrain_points_info(r)->mesh_faces, 0);
  tv_terrain_points_close(r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(formats_and_types),
      cmocka_unit_test(bad_files),
      cmocka_unit_test(shared_file),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
