/* test_terrain_xyz.c: XYZ/CSV text (terrain_xyz.c) and sensor pose files (terrain_pose.c). */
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

static void separators_comments_columns(void** state) {
  (void)state;
  const char* texts[] = {
      "# a scan\n1 2 3\n4\t5\t6 # trailing comment\n\n7,8,9,100,200\r\n  10 ; 11 ; 12\n",
      "intensity,Z,x,\"y\"\n100,3,1,2\n100,6,4,5\n# z x y below\n0,9,7,8\n1,12,10,11\n",
  };
  for (int t = 0; t < 2; t++) {
    tvError err;
    tvPointReader* r =
        tv_terrain_points_open_memory(texts[t], strlen(texts[t]), TV_POINTS_XYZ, "a.xyz", &err);
    if (!r) print_error("%s\n", err.msg);
    assert_non_null(r);
    double xyz[3 * 10];
    for (int pass = 0; pass < 2; pass++) {
      assert_int_equal(read_all(r, xyz, 10, &err), 4);
      for (int k = 0; k < 12; k++) assert_abs(xyz[k], k + 1, 0);
      assert_int_equal(tv_terrain_points_rewind(r, &err), TV_OK);
    }
    tv_terrain_points_close(r);
  }
}

static void bad_text(void** state) {
  (void)state;
  tvError err;
  const char* few = "1 2 3\n4 5\n";
  tvPointReader* r =
      tv_terrain_points_open_memory(few, strlen(few), TV_POINTS_XYZ, "few.xyz", &err);
  assert_non_null(r);
  double xyz[30];
  assert_true(read_all(r, xyz, 10, &err) < 0);
  assert_string_equal(err.msg, "few.xyz: line 2: 2 values, expected at least 3 (x y z)");
  tv_terrain_points_close(r);
  const char* word = "1 2 3\n4 five 6\n";
  r = tv_terrain_points_open_memory(word, strlen(word), TV_POINTS_XYZ, "word.xyz", &err);
  assert_true(read_all(r, xyz, 10, &err) < 0);
  assert_non_null(strstr(err.msg, "line 2: column 2 'five' is not a number"));
  tv_terrain_points_close(r);
  assert_null(tv_terrain_points_open_memory("", 0, TV_POINTS_XYZ, "empty.xyz", &err));
  assert_non_null(strstr(err.msg, "empty file"));
  assert_null(tv_terrain_points_open_memory("# nothing\n\n", 11, TV_POINTS_XYZ, "c.xyz", &err));
  assert_non_null(strstr(err.msg, "no data lines"));
  const unsigned char bin[] = {0x01, 0x02, 0x00, 0x05, 'a', '\n'};
  assert_null(tv_terrain_points_open_memory(bin, sizeof bin, TV_POINTS_XYZ, "bin.xyz", &err));
  assert_non_null(strstr(err.msg, "control byte"));
  assert_null(
      tv_terrain_points_open_memory("a,b,c\n1,2,3\n", 12, TV_POINTS_XYZ, "names.csv", &err));
  assert_non_null(strstr(err.msg, "neither numbers nor column names"));
  // non-finite values are read; the import counts and drops them
  const char* nan = "1 2 3\nnan 2 3\n1 inf 3\n1 2 -inf\n";
  r = tv_terrain_points_open_memory(nan, strlen(nan), TV_POINTS_XYZ, "nan.xyz", &err);
  assert_int_equal(read_all(r, xyz, 10, &err), 4);
  assert_true(isnan(xyz[3]) && isinf(xyz[7]) && isinf(xyz[11]));
  tv_terrain_points_close(r);
}

static void pose_files(void** state) {
  (void)state;
  double m[16];
  tvError err;
  const char* ok = "# scan 1\n0 -1 0 10\n1 0 0 20\n0 0 1 0.5\n0 0 0 1\n";
  assert_int_equal(tv_terrain_pose_parse(ok, strlen(ok), "a.pose", m, &err), TV_OK);
  assert_abs(m[3], 10, 0);
  assert_abs(m[1], -1, 0);
  const char* commas = "1,0,0,1, 0,1,0,2, 0,0,1,3, 0,0,0,1";
  assert_int_equal(tv_terrain_pose_parse(commas, strlen(commas), "b.pose", m, &err), TV_OK);
  const char* shear = "1 0.5 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";
  assert_int_not_equal(tv_terrain_pose_parse(shear, strlen(shear), "s.pose", m, &err), TV_OK);
  assert_non_null(strstr(err.msg, "not a rigid pose"));
  const char* mirror = "-1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";
  assert_int_not_equal(tv_terrain_pose_parse(mirror, strlen(mirror), "m.pose", m, &err), TV_OK);
  assert_non_null(strstr(err.msg, "mirror"));
  const char* few = "1 0 0 0 0 1 0 0 0 0 1 0";
  assert_int_not_equal(tv_terrain_pose_parse(few, strlen(few), "f.pose", m, &err), TV_OK);
  assert_non_null(strstr(err.msg, "12 numbers, expected 16"));
  const char* row = "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 1 1\n";
  assert_int_not_equal(tv_terrain_pose_parse(row, strlen(row), "r.pose", m, &err), TV_OK);
  assert_non_null(strstr(err.msg, "last row"));
  // beside a scan: scan.las.pose first, then scan.pose
  char dir[256], scan[512], pose[512], found[600];
  assert_non_null(scratch_dir(dir, sizeof dir));
  write_text(scratch_path(dir, "scan.las", scan, sizeof scan), "");
  assert_int_equal(tv_terrain_pose_find(scan, found, sizeof found), 0);
  write_text(scratch_path(dir, "scan.pose", pose, sizeof pose), ok);
  assert_int_equal(tv_terrain_pose_find(scan, found, sizeof found), 1);
  assert_string_equal(found, pose);
  assert_int_equal(tv_terrain_pose_read(found, m, &err), TV_OK);
  write_text(scratch_path(dir, "scan.las.pose", pose, sizeof pose), commas);
  assert_int_equal(tv_terrain_pose_find(scan, found, sizeof found), 1);
  assert_string_equal(found, pose);
  scratch_remove(dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(separators_comments_columns),
      cmocka_unit_test(bad_text),
      cmocka_unit_test(pose_files),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
