/* test_ev_spline.c: the monotone cubic (Fritsch-Carlson) and the bilinear map (ev_spline.c). */
#include <string.h>

#include "test_util.h"
#include "tv_ev.h"

static const double X[] = {0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0};
static const double Y[] = {3.00, 3.30, 3.45, 3.55, 3.62, 3.68, 3.74, 3.82, 3.91, 4.00, 4.08, 4.20};

static void through_points_and_monotone(void** state) {
  (void)state;
  tvEvSpline s;
  tvError err;
  assert_int_equal(tv_ev_spline_init(&s, X, Y, 12, "ocv", &err), TV_OK);
  for (int k = 0; k < 12; k++) assert_true(tv_ev_spline_eval(&s, X[k], NULL) == Y[k]);
  // monotone: the slope never negative, and every value between its interval's end values
  double prev = -1e9, min_slope = 1e9;
  for (int i = 0; i <= 100000; i++) {
    double x = i / 100000.0, d, y = tv_ev_spline_eval(&s, x, &d);
    assert_true(y >= prev - 1e-15);
    prev = y;
    min_slope = fmin(min_slope, d);
  }
  printf("  smallest slope over 1e5 samples: %.4f V per unit SOC\n", min_slope);
  assert_true(min_slope >= 0.0);
  // C1: slopes from both sides of every knot agree
  for (int k = 1; k < 11; k++) {
    double dl, dr;
    tv_ev_spline_eval(&s, X[k] - 1e-9, &dl);
    tv_ev_spline_eval(&s, X[k] + 1e-9, &dr);
    assert_abs(dl, dr, 1e-5 * (1 + fabs(dl)));
  }
}

static void no_overshoot_at_extrema(void** state) {
  (void)state;
  // data with a flat part and a peak: the interpolant stays inside each interval's range
  const double x[] = {0, 1, 2, 3, 4, 5, 6};
  const double y[] = {0, 0, 0, 5, 10, 2, 2};
  tvEvSpline s;
  assert_int_equal(tv_ev_spline_init(&s, x, y, 7, "profile", NULL), TV_OK);
  for (int i = 0; i <= 6000; i++) {
    double t = i / 1000.0, v = tv_ev_spline_eval(&s, t, NULL);
    int k = i / 1000 < 6 ? i / 1000 : 5;
    double lo = fmin(y[k], y[k + 1]), hi = fmax(y[k], y[k + 1]);
    assert_true(v >= lo - 1e-12 && v <= hi + 1e-12);
  }
}

static void integral_exact(void** state) {
  (void)state;
  tvEvSpline s;
  tv_ev_spline_init(&s, X, Y, 12, "ocv", NULL);
  // Simpson's rule on each cubic piece is exact
  double sum = 0;
  for (int k = 0; k < 11; k++) {
    double a = X[k], b = X[k + 1], m = 0.5 * (a + b);
    sum += (b - a) / 6 *
           (tv_ev_spline_eval(&s, a, NULL) + 4 * tv_ev_spline_eval(&s, m, NULL) +
            tv_ev_spline_eval(&s, b, NULL));
  }
  assert_rel(tv_ev_spline_integral(&s, 1.0), sum, 1e-13);
}

static void bad_tables(void** state) {
  (void)state;
  tvEvSpline s;
  tvError err;
  const double x[] = {0, 0.5, 0.5, 1};
  assert_int_equal(tv_ev_spline_init(&s, x, Y, 4, "battery.ocv", &err), TV_ERR_INVALID);
  printf("  %s\n", err.msg);
  assert_non_null(strstr(err.msg, "battery.ocv[2]"));
  assert_int_equal(tv_ev_spline_init(&s, x, Y, 1, "t", &err), TV_ERR_INVALID);
}

static void bilinear_map(void** state) {
  (void)state;
  const double x[] = {0, 1}, y[] = {0, 2, 4}, z[] = {1, 2, 3, 4, 5, 6};
  tvEvMap m;
  assert_int_equal(tv_ev_map_init(&m, x, 2, y, 3, z, "bsfc", NULL), TV_OK);
  assert_abs(tv_ev_map_eval(&m, 0, 2), 2, 1e-15);
  assert_abs(tv_ev_map_eval(&m, 1, 4), 6, 1e-15);
  // bilinear in between (z = 1 + 3x + y/2 here), clamped outside
  assert_abs(tv_ev_map_eval(&m, 0.25, 3), 1 + 0.75 + 1.5, 1e-14);
  assert_abs(tv_ev_map_eval(&m, 7, 9), 6, 1e-15);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(through_points_and_monotone),
      cmocka_unit_test(no_overshoot_at_extrema),
      cmocka_unit_test(integral_exact),
      cmocka_unit_test(bad_tables),
      cmocka_unit_test(bilinear_map),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
