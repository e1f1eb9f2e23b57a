#define _POSIX_C_SOURCE 200809L
/* test_tools_contact.c: the `terravol contact` command as users run it: JSON keys, the same
 * bytes on 1 and 2 threads, the depth-buffer CSV, and one-line errors for bad input
 * (tools_contact.c, tools_spec.c). */
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "test_util.h"

/* run the tool with args; stdout and stderr into buffers; returns the exit status */
static int run(const char* args, char* out, size_t nout, char* err, size_t nerr) {
  char cmd[4096], ef[64];
  snprintf(ef, sizeof ef, "/tmp/tv_cli_err_%d", (int)getpid());
  snprintf(cmd, sizeof cmd, "%s %s 2>%s", TV_TOOL, args, ef);
  FILE* p = popen(cmd, "r");
  assert_non_null(p);
  size_t n = fread(out, 1, nout - 1, p);
  out[n] = 0;
  int st = pclose(p);
  FILE* e = fopen(ef, "r");
  n = e ? fread(err, 1, nerr - 1, e) : 0;
  err[n] = 0;
  if (e) fclose(e);
  unlink(ef);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

static int lines(const char* s) {
  int n = 0;
  for (; *s; s++) n += *s == '\n';
  return n;
}

static void json_keys_and_closed_form(void** state) {
  (void)state;
  char out[8192], err[4096];
  int rc = run("contact --wheel cylinder:radius=0.125,width=0.16 --terrain flat:z=0,size=1x1,cell=0.001 "
               "--pose 0,0,0.105 --json", out, sizeof out, err, sizeof err);
  assert_int_equal(rc, 0);
  const char* keys[] = {"\"volume\"", "\"centroid\"", "\"inertia\"", "\"area\"", "\"normal\"",
                        "\"max_depth\"", "\"hypervolume\"", "\"columns_visited\"",
                        "\"columns_in_contact\""};
  for (size_t k = 0; k < sizeof keys / sizeof keys[0]; k++) assert_non_null(strstr(out, keys[k]));
  double v = atof(strstr(out, "\"volume\":") + 9);
  assert_rel(v, 2.943513e-4, 1e-3);
  assert_int_equal(lines(out), 1);
}

/* one and two threads: byte-identical JSON (the footprint is big enough to be split) */
static void threads_same_bytes(void** state) {
  (void)state;
  static char a[16384], b[16384];
  char err[4096];
  const char* base = "contact --wheel mesh:file=" TV_MESH_DIR "/grouser_wheel.obj "
                     "--terrain rough:rms=0.005,wavelength=0.3,seed=4,size=1x1,cell=0.001 "
                     "--pose 0.01,0.02,0.232,0.05,0.3,0.4 --n 1.1 --json --threads ";
  char cmd[2048];
  snprintf(cmd, sizeof cmd, "%s1", base);
  assert_int_equal(run(cmd, a, sizeof a, err, sizeof err), 0);
  snprintf(cmd, sizeof cmd, "%s2", base);
  assert_int_equal(run(cmd, b, sizeof b, err, sizeof err), 0);
  assert_string_equal(a, b);
  snprintf(cmd, sizeof cmd,
           "contact --wheel torus:outer=0.25,tube=0.1 --terrain rough:seed=3,size=1x1,cell=0.001 "
           "--pose 0,0,0.235,0.1,0.2,0.3 --json --threads 1");
  assert_int_equal(run(cmd, a, sizeof a, err, sizeof err), 0);
  cmd[strlen(cmd) - 1] = '2';
  assert_int_equal(run(cmd, b, sizeof b, err, sizeof err), 0);
  assert_string_equal(a, b);
}

/* the depth buffer: one row per penetrated column, depths summing to the volume */
static void depth_buffer_csv(void** state) {
  (void)state;
  char out[8192], err[4096], path[128], cmd[1024];
  snprintf(path, sizeof path, "/tmp/tv_cols_%d.csv", (int)getpid());
  snprintf(cmd, sizeof cmd,
           "contact --wheel torus:outer=0.125,tube=0.05 --terrain flat:z=0,size=1x1,cell=0.002 "
           "--pose 0,0,0.115 --columns %s --json", path);
  assert_int_equal(run(cmd, out, sizeof out, err, sizeof err), 0);
  double v = atof(strstr(out, "\"volume\":") + 9);
  long n = atol(strstr(out, "\"columns_in_contact\":") + 21);
  FILE* f = fopen(path, "r");
  assert_non_null(f);
  char line[256];
  assert_non_null(fgets(line, sizeof line, f));
  assert_non_null(strstr(line, "depth_m"));
  long rows = 0;
  double sum = 0;
  while (fgets(line, sizeof line, f)) {
    int i, j;
    double x, y, d, z;
    assert_int_equal(sscanf(line, "%d,%d,%lf,%lf,%lf,%lf", &i, &j, &x, &y, &d, &z), 6);
    sum += d * 0.002 * 0.002;
    rows++;
  }
  fclose(f);
  unlink(path);
  assert_int_equal(rows, n);
  assert_rel(sum, v, 1e-5);
}

/* bad input: a one-line message naming what is wrong, a non-zero exit, no crash */
static void bad_input(void** state) {
  (void)state;
  char open_mesh[128], corrupt[128], novert[128];
  snprintf(open_mesh, sizeof open_mesh, "/tmp/tv_open_%d.obj", (int)getpid());
  snprintf(corrupt, sizeof corrupt, "/tmp/tv_corrupt_%d.stl", (int)getpid());
  snprintf(novert, sizeof novert, "/tmp/tv_notri_%d.obj", (int)getpid());
  FILE* f = fopen(open_mesh, "w");
  fputs("v 0 0 0\nv 0.1 0 0\nv 0.1 0 0.1\nf 1 2 3\n", f);
  fclose(f);
  f = fopen(corrupt, "wb");
  fputs("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0\n", f);
  fclose(f);
  f = fopen(novert, "w");
  fputs("# nothing but a comment\nv 1 2 3\n", f);
  fclose(f);
  const char* T = "--terrain flat:z=0,size=1x1,cell=0.01 --pose 0,0,0.1";
  struct {
    const char* args;
    const char* word;
  } cases[] = {
      {"--wheel sphere:radius=0.1", "unknown shape"},
      {"--wheel cylinder:radius=-0.1,width=0.2", "radius"},
      {"--wheel cylinder:radius=0.1", "width"},
      {"--wheel torus:outer=0.1,tube=0.2", "tube"},
      {"--wheel mesh:file=/nonexistent.obj", "/nonexistent.obj"},
      {"--wheel mesh:file=@corrupt", "tv_corrupt"},
      {"--wheel mesh:file=@novert", "tv_notri"},
      {"--wheel mesh:file=@open,mode=solid", "open"},
      {"--wheel mesh:file=@open,mode=glass", "mode"},
  };
  for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
    char args[1024], a2[512], out[4096], err[4096];
    const char* at = strchr(cases[k].args, '@');
    if (at) {
      const char* file = strstr(at, "@corrupt") == at ? corrupt : strstr(at, "@novert") == at ? novert : open_mesh;
      const char* rest = strchr(at, ',');
      snprintf(a2, sizeof a2, "%.*s%s%s", (int)(at - cases[k].args), cases[k].args, file, rest ? rest : "");
    } else {
      snprintf(a2, sizeof a2, "%s", cases[k].args);
    }
    snprintf(args, sizeof args, "contact %s %s", a2, T);
    int rc = run(args, out, sizeof out, err, sizeof err);
    print_message("%s -> %d: %s", a2, rc, err);
    assert_true(rc != 0 && rc < 128);
    assert_int_equal(lines(err), 1);
    assert_non_null(strstr(err, cases[k].word));
  }
  const char* more[][2] = {
      {"contact --wheel cylinder:radius=0.1,width=0.1 --terrain flat:z=0,size=1x1,cell=0.01 --pose 0,0,nan", "pose"},
      {"contact --wheel cylinder:radius=0.1,width=0.1 --terrain flat:z=0,size=1x1,cell=0.01 --pose 0,0", "pose"},
      {"contact --wheel cylinder:radius=0.1,width=0.1 --terrain flat:z=0,size=1x1,cell=-1 --pose 0,0,0", "cell"},
      {"contact --wheel cylinder:radius=0.1,width=0.1 --terrain lava:z=0 --pose 0,0,0", "lava"},
      {"contact --wheel cylinder:radius=0.1,width=0.1 --terrain flat:z=0,size=1x1,cell=0.01 --pose 0,0,0 --n 9", "--n"},
      {"contact --wheel cylinder:radius=0.1,width=0.1 --terrain flat:z=0,size=1e9x1e9,cell=0.001 --pose 0,0,0", "GiB"},
  };
  for (size_t k = 0; k < sizeof more / sizeof more[0]; k++) {
    char out[4096], err[4096];
    int rc = run(more[k][0], out, sizeof out, err, sizeof err);
    print_message("-> %d: %s", rc, err);
    assert_true(rc != 0 && rc < 128);
    assert_int_equal(lines(err), 1);
    assert_non_null(strstr(err, more[k][1]));
  }
  unlink(open_mesh);
  unlink(corrupt);
  unlink(novert);
}

/* `terravol bench --json`: one entry per thread count with the keys the issue names; the
 * thread counts' runs are paired, so the first count's speedup is its own time over itself,
 * exactly 1, and the second's a positive ratio; bad options are one-line errors */
static void bench_json(void** state) {
  (void)state;
  char out[8192], err[4096];
  int rc = run("bench --only torus_upright_1cm --threads 1,2 --repeat 3 --seconds 0.01 --json", out,
               sizeof out, err, sizeof err);
  assert_int_equal(rc, 0);
  const char* keys[] = {"\"workloads\"", "\"name\":\"torus_upright_1cm\"", "\"threads\":1",
                        "\"threads\":2", "\"queries_per_s\"", "\"columns_per_s\"",
                        "\"us_per_query\"", "\"us_per_query_min\""};
  for (size_t k = 0; k < sizeof keys / sizeof keys[0]; k++) assert_non_null(strstr(out, keys[k]));
  const char* a = strstr(out, "\"speedup_vs_first\":");
  assert_non_null(a);
  assert_true(strtod(a + strlen("\"speedup_vs_first\":"), NULL) == 1.0);
  const char* b = strstr(a + 1, "\"speedup_vs_first\":");
  assert_non_null(b);
  double s2 = strtod(b + strlen("\"speedup_vs_first\":"), NULL);
  assert_true(s2 > 0.0 && s2 < 100.0);
  assert_null(strstr(out, "\"thread_busy\""));
  rc = run("bench --threads 0", out, sizeof out, err, sizeof err);
  assert_true(rc != 0);
  assert_int_equal(lines(err), 1);
  assert_non_null(strstr(err, "--threads"));
}

/* the number after key in s, past position *at (moved past it); NAN where there is none */
static double number_after(const char* s, const char* key, const char** at) {
  const char* p = strstr(*at ? *at : s, key);
  if (!p) return NAN;
  *at = p + strlen(key);
  return strtod(*at, NULL);
}

/* the six-wheel step's share of the threads' time on wheels and its time per wheel, at 1 and
 * 2 threads: each thread's work lies inside the timed passes, so a share is in (0, 1]; with one
 * thread only the serial glue between the parts is not work (under 1 % here, well under half
 * on any machine); a wheel's step is positive and, at one thread, at most the step's time over
 * its six wheels */
static void bench_six_wheel_busy(void** state) {
  (void)state;
  char out[8192], err[4096];
  int rc = run("bench --only step_rover_6_wheels_5mm --threads 1,2 --repeat 1 --seconds 0.001 --json",
               out, sizeof out, err, sizeof err);
  assert_int_equal(rc, 0);
  const char* at = NULL;
  double us1 = number_after(out, "\"us_per_query\":", &at);
  double busy1 = number_after(out, "\"thread_busy\":", &at);
  double wheel1 = number_after(out, "\"us_per_wheel\":", &at);
  double busy2 = number_after(out, "\"thread_busy\":", &at);
  double wheel2 = number_after(out, "\"us_per_wheel\":", &at);
  assert_true(busy1 > 0.5 && busy1 <= 1.0);
  assert_true(busy2 > 0.0 && busy2 <= 1.0);
  assert_true(wheel1 > 0.0 && wheel1 <= us1 / 6.0);
  assert_true(wheel2 > 0.0);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(json_keys_and_closed_form),
      cmocka_unit_test(threads_same_bytes),
      cmocka_unit_test(depth_buffer_csv),
      cmocka_unit_test(bad_input),
      cmocka_unit_test(bench_json),
      cmocka_unit_test(bench_six_wheel_busy),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
