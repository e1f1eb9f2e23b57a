/* test_tools_drive.c: `terravol drive` end to end (tools_drive.c, tools_plot.c): the HWFET
 * scenario writes its CSV, JSON summary and PNG figures, prints one JSON object with --json,
 * gives the same bytes twice, and a missing cycle is a one-line error that says where to get
 * the EPA schedules. */
#define _POSIX_C_SOURCE 200809L
#include <string.h>
#include <unistd.h>

#include "test_util.h"

static int run(const char* args, char* out, size_t n) { return run_tool("drive", args, out, n); }

static int same_bytes(const char* a, const char* b) {
  char cmd[1024];
  snprintf(cmd, sizeof cmd, "cmp -s '%s' '%s'", a, b);
  return system(cmd) == 0;
}

static void hwfet_outputs(void** state) {
  (void)state;
  char buf[512];
  if (!test_data("drive_cycles/hwfet.txt", buf, sizeof buf)) return;
  char dir1[128], dir2[128], args[512], out[16384], path[256], path2[256];
  snprintf(dir1, sizeof dir1, "/tmp/tv_drive_%d_a", (int)getpid());
  snprintf(dir2, sizeof dir2, "/tmp/tv_drive_%d_b", (int)getpid());
  snprintf(args, sizeof args, "--out %s --json", dir1);
  assert_int_equal(run(args, out, sizeof out), 0);
  // one JSON object on one line, with the figures of the run
  assert_true(out[0] == '{');
  assert_non_null(strstr(out, "\"peak_speed_error_relative\""));
  assert_non_null(strstr(out, "\"energy_closure\""));
  assert_non_null(strstr(out, "\"plots\":true"));
  const char* files[] = {"timeseries.csv", "summary.json", "speed.png", "speed_error.png",
                         "battery.png"};
  for (int k = 0; k < 5; k++) {
    snprintf(path, sizeof path, "%s/%s", dir1, files[k]);
    assert_true(file_size(path) > 1000);
  }
  // a PNG is a PNG
  snprintf(path, sizeof path, "%s/speed.png", dir1);
  FILE* f = fopen(path, "rb");
  unsigned char sig[8];
  assert_int_equal(fread(sig, 1, 8, f), 8);
  fclose(f);
  assert_memory_equal(sig, "\x89PNG\r\n\x1a\n", 8);
  // the same run gives the same bytes
  snprintf(args, sizeof args, "--out %s --no-plots", dir2);
  assert_int_equal(run(args, out, sizeof out), 0);
  assert_non_null(strstr(out, "speed error"));
  for (int k = 0; k < 2; k++) {
    snprintf(path, sizeof path, "%s/%s", dir1, files[k]);
    snprintf(path2, sizeof path2, "%s/%s", dir2, files[k]);
    assert_true(same_bytes(path, path2));
  }
  char cmd[512];
  snprintf(cmd, sizeof cmd, "rm -rf '%s' '%s'", dir1, dir2);
  assert_int_equal(system(cmd), 0);
}

static void clear_errors(void** state) {
  (void)state;
  char out[4096];
  int rc = run("--cycle nosuch --out /tmp/tv_drive_never", out, sizeof out);
  assert_true(rc != 0);
  printf("  %s", out);
  assert_non_null(strstr(out, "terravol drive: cycle 'nosuch' not found"));
  assert_non_null(strstr(out, "epa.gov"));
  // one line
  int lines = 0;
  for (const char* c = out; *c; c++) lines += *c == '\n';
  assert_int_equal(lines, 1);
  rc = run("--soc 1.5", out, sizeof out);
  assert_true(rc != 0);
  assert_non_null(strstr(out, "--soc: 1.5"));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(hwfet_outputs),
      cmocka_unit_test(clear_errors),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
