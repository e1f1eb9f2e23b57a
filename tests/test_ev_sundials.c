/* test_ev_sundials.c: the CVODE adapter (ev_sundials.c): accuracy on a closed form,
 * quadratures, root finding and restarts that keep the quadratures' sums. */
#include <string.h>

#include "test_util.h"
#include "tv_ev.h"

/* y' = -y, quadrature q' = y: y = e^-t, q = 1 - e^-t; root y = 0.5 at t = ln 2 */
static int decay(double t, const double* y, double* f, void* u) {
  (void)t;
  (void)u;
  f[0] = -y[0];
  return 0;
}
static int decay_q(double t, const double* y, double* q, void* u) {
  (void)t;
  (void)u;
  q[0] = y[0];
  return 0;
}
static int half(double t, const double* y, double* g, void* u) {
  (void)t;
  (void)u;
  g[0] = y[0] - 0.5;
  return 0;
}

static void decay_quadrature_root(void** state) {
  (void)state;
  tvError err;
  double y[1] = {1.0}, t;
  tvEvOdeOptions o = {
      .rtol = 1e-10, .atol_scalar = 1e-12, .nquad = 1, .quad = decay_q, .nroots = 1, .roots = half};
  tvEvOde* ode = tv_ev_ode_create(1, decay, NULL, &o, 0.0, y, &err);
  assert_non_null(ode);
  int which = 0;
  assert_int_equal(tv_ev_ode_advance(ode, 5.0, 0.0, &t, y, &which, &err), 1);
  assert_int_equal(which, 1);
  assert_abs(t, log(2.0), 1e-8);
  assert_abs(y[0], 0.5, 1e-8);
  // restart at the root, as after a mode switch: the quadrature keeps its sum
  assert_int_equal(tv_ev_ode_restart(ode, t, y, &err), TV_OK);
  assert_int_equal(tv_ev_ode_advance(ode, 3.0, 0.0, &t, y, NULL, &err), 0);
  double q;
  tv_ev_ode_quad(ode, &q);
  assert_abs(t, 3.0, 1e-12);
  assert_rel(y[0], exp(-3.0), 1e-8);
  assert_rel(q, 1.0 - exp(-3.0), 1e-8);
  // a stop time short of the output time is honoured
  assert_int_equal(tv_ev_ode_advance(ode, 10.0, 4.0, &t, y, NULL, &err), 0);
  assert_abs(t, 4.0, 1e-12);
  assert_true(tv_ev_ode_steps(ode) > 0 && tv_ev_ode_rhs_evals(ode) > 0);
  tv_ev_ode_destroy(ode);
  tv_ev_ode_destroy(NULL);
}

static int blow_up(double t, const double* y, double* f, void* u) {
  (void)t;
  (void)y;
  (void)u;
  f[0] = 1.0;
  return -1; /* fatal */
}

static void failure_names_time(void** state) {
  (void)state;
  tvError err;
  double y[1] = {0.0}, t;
  tvEvOdeOptions o = {.rtol = 1e-6, .atol_scalar = 1e-8};
  tvEvOde* ode = tv_ev_ode_create(1, blow_up, NULL, &o, 0.0, y, &err);
  assert_non_null(ode);
  tv_error_clear(&err);
  assert_true(tv_ev_ode_advance(ode, 1.0, 0.0, &t, y, NULL, &err) < 0);
  printf("  %s\n", err.msg);
  assert_non_null(strstr(err.msg, "t = "));
  tv_ev_ode_destroy(ode);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(decay_quadrature_root),
      cmocka_unit_test(failure_names_time),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
