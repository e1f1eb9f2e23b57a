/* test_ev_cycle.c: drive cycles (ev_cycle.c): the EPA reader on the real schedules, the CSV
 * reader on the project's rover traverse, interpolation and distance, and bad files refused
 * with the line named. */
#include <string.h>
#include <unistd.h>

#include "test_util.h"
#include "tv_ev.h"

/* the schedule read independently: sum of the trapezoids of the raw 1 Hz samples */
static double trapezoid_miles(const char* path, int* rows, double* peak_mph) {
  FILE* f = fopen(path, "r");
  assert_non_null(f);
  char line[256];
  int n = 0;
  double prev = 0, sum = 0, t, v;
  *peak_mph = 0;
  fgets(line, sizeof line, f);
  fgets(line, sizeof line, f);
  while (fgets(line, sizeof line, f))
    if (sscanf(line, "%lf %lf", &t, &v) == 2) {
      if (n) sum += 0.5 * (prev + v) / 3600.0;
      prev = v;
      *peak_mph = fmax(*peak_mph, v);
      n++;
    }
  fclose(f);
  *rows = n;
  return sum;
}

static void epa_schedules(void** state) {
  (void)state;
  char buf[512];
  const char* names[] = {"hwfet", "nycc", "udds", "us06"};
  for (int k = 0; k < 4; k++) {
    char rel[64];
    snprintf(rel, sizeof rel, "drive_cycles/%s.txt", names[k]);
    const char* path = test_data(rel, buf, sizeof buf);
    if (!path) return;
    tvError err;
    tvEvCycle* c = tv_ev_cycle_load_epa(path, &err);
    if (!c) print_error("%s\n", err.msg);
    assert_non_null(c);
    int rows;
    double peak;
    double miles = trapezoid_miles(path, &rows, &peak);
    assert_int_equal(c->n, rows);
    assert_rel(tv_ev_cycle_peak_speed(c), peak * 0.44704, 1e-15);
    // linear interpolation gives the trapezoids; the monotone cubic stays within 0.1 %
    tv_ev_cycle_set_interp(c, TV_EV_INTERP_LINEAR);
    double lin = tv_ev_cycle_distance(c, c->t[c->n - 1]);
    assert_rel(lin, miles * 1609.344, 1e-12);
    tv_ev_cycle_set_interp(c, TV_EV_INTERP_PCHIP);
    double cub = tv_ev_cycle_distance(c, c->t[c->n - 1]);
    printf("  %-6s %4d rows, %4.0f s, peak %.3f m/s, %.3f mi (trapezoids), pchip %+.4f %%\n",
           names[k], rows, tv_ev_cycle_duration(c), tv_ev_cycle_peak_speed(c), miles,
           100 * (cub - lin) / lin);
    assert_rel(cub, lin, 1e-3);
    // the interpolant never goes below zero and passes through the samples
    for (int i = 0; i + 1 < c->n; i++) {
      double v, a;
      tv_ev_cycle_eval(c, c->t[i], &v, &a);
      assert_abs(v, c->v[i], 1e-12);
      for (int j = 1; j < 10; j++) {
        tv_ev_cycle_eval(c, c->t[i] + 0.1 * j, &v, &a);
        assert_true(v >= 0);
      }
    }
    if (k == 0) {
      // HWFET: 766 rows, 765 s, 59.9 mph = 26.778 m/s, 10.26 mi
      assert_int_equal(c->n, 766);
      assert_rel(tv_ev_cycle_peak_speed(c), 26.778, 1e-4);
      assert_rel(miles, 10.26, 1e-3);
    }
    tv_ev_cycle_free(c);
  }
}

static void rover_traverse_csv(void** state) {
  (void)state;
  tvError err;
  tvEvCycle* c = tv_ev_cycle_load(TV_MESH_DIR "/cycles/rover_traverse.csv", &err);
  if (!c) print_error("%s\n", err.msg);
  assert_non_null(c);
  assert_int_equal(c->n, 361);
  assert_rel(tv_ev_cycle_peak_speed(c), 0.1, 1e-12);
  // the distance of the piecewise-linear profile, from its corners
  tv_ev_cycle_set_interp(c, TV_EV_INTERP_LINEAR);
  double d = 0.5 * 10 * 0.08 + 105 * 0.08 + 0.5 * 10 * 0.08 + 0.5 * 10 * 0.05 + 100 * 0.05 +
             0.5 * 5 * (0.05 + 0.1) + 65 * 0.1 + 0.5 * 10 * 0.1;
  assert_rel(tv_ev_cycle_distance(c, 400), d, 1e-12);
  tvEvCycle* r = tv_ev_cycle_repeat(c, 3, &err);
  assert_non_null(r);
  assert_int_equal(r->n, 3 * 361 - 2);
  assert_rel(tv_ev_cycle_distance(r, r->t[r->n - 1]), 3 * d, 1e-12);
  tv_ev_cycle_free(r);
  tv_ev_cycle_free(c);
}

/* write a small file and expect the reader to refuse it naming `expect` */
static void refuse(const char* name, const char* text, const char* expect) {
  char path[256];
  snprintf(path, sizeof path, "/tmp/tv_ev_cycle_%d_%s", (int)getpid(), name);
  FILE* f = fopen(path, "w");
  assert_non_null(f);
  fputs(text, f);
  fclose(f);
  tvError err;
  tv_error_clear(&err);
  tvEvCycle* c = tv_ev_cycle_load(path, &err);
  remove(path);
  assert_null(c);
  printf("  %s\n", err.msg);
  if (!strstr(err.msg, expect)) print_error("expected '%s' in the message\n", expect);
  assert_non_null(strstr(err.msg, expect));
}

static void bad_files(void** state) {
  (void)state;
  const char* head = "X.TXT\tA cycle\nTest Time, secs Target Speed, mph\n";
  char text[512];
  snprintf(text, sizeof text, "%s0\t0\n1\t2\n3\t4\n4\t5\n", head);
  refuse("gap.txt", text, "gap.txt:5: time 3 s after 1 s, a gap");
  snprintf(text, sizeof text, "%s0\t0\n1\t2\n2\t-1.5\n", head);
  refuse("neg.txt", text, "neg.txt:5: speed -1.5 mph");
  snprintf(text, sizeof text, "%s0\t0\n1\t2\n\n2\t3\n", head);
  refuse("blank.txt", text, "blank.txt:5: empty line");
  snprintf(text, sizeof text, "%s0\t0\n1\tfast\n", head);
  refuse("word.txt", text, "word.txt:4: time 1 has no speed");
  refuse("gap.csv", "time_s,speed_m_s\n0,0\n0.5,0.1\n1.0,0.1\n2.5,0.1\n3.0,0\n",
         "gap.csv:5: time 2.5 s after 1 s, a gap");
  refuse("neg.csv", "time_s,speed_m_s\n0,0\n1,-0.1\n", "neg.csv:3: speed -0.1 m/s");
  refuse("back.csv", "time_s,speed_m_s\n0,0\n2,1\n1,1\n", "back.csv:4: time 1 s after 2 s");
  tvError err;
  assert_null(tv_ev_cycle_load("/nonexistent/cycle.txt", &err));
  assert_non_null(strstr(err.msg, "/nonexistent/cycle.txt"));
}

static void grade(void** state) {
  (void)state;
  tvEvGrade g = {.n = 3, .s = {0, 1000, 2000}, .grade = {0, 0.04, -0.02}};
  tvError err;
  assert_int_equal(tv_ev_grade_validate(&g, "road", &err), TV_OK);
  assert_abs(tv_ev_grade_eval(&g, 500), 0.02, 1e-15);
  assert_abs(tv_ev_grade_eval(&g, 1500), 0.01, 1e-15);
  assert_abs(tv_ev_grade_eval(&g, 5000), -0.02, 0);
  g.s[2] = 900;
  assert_int_equal(tv_ev_grade_validate(&g, "road", &err), TV_ERR_INVALID);
  assert_non_null(strstr(err.msg, "road.grade[2]"));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(epa_schedules),
      cmocka_unit_test(rover_traverse_csv),
      cmocka_unit_test(bad_files),
      cmocka_unit_test(grade),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
