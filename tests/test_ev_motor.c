/* test_ev_motor.c: the DC motor alone (ev_motor.c) against its closed forms: no-load speed,
 * stall torque, mechanical time constant, and its power balance. */
#include <string.h>

#include "test_util.h"
#include "tv_ev.h"

typedef struct Rig {
  tvEvMotorParams m;
  double v, J_load, T_load;
} Rig;

static int rig_rhs(double t, const double* y, double* f, void* u) {
  (void)t;
  const Rig* r = u;
  return tv_ev_motor_rhs(&r->m, r->v, r->J_load, r->T_load, y, f);
}

static void run(Rig* r, double t_end, double* y) {
  tvError err;
  tvEvOdeOptions o = {.rtol = 1e-11, .atol_scalar = 1e-12};
  tvEvOde* ode = tv_ev_ode_create(2, rig_rhs, r, &o, 0.0, y, &err);
  assert_non_null(ode);
  double t;
  assert_int_equal(tv_ev_ode_advance(ode, t_end, 0.0, &t, y, NULL, &err), 0);
  tv_ev_ode_destroy(ode);
}

static tvEvMotorParams motor(void) {
  tvEvMotorParams m = tv_ev_motor_default();
  m.resistance_ohm = 0.8;
  m.inductance_H = 0.0;
  m.k_e = m.k_t = 0.04;
  m.inertia_kg_m2 = 2e-5;
  return m;
}

static void no_load_speed(void** state) {
  (void)state;
  const double V = 24;
  // frictionless: V / k_e
  Rig r = {motor(), V, 0.0, 0.0};
  double tau = r.m.inertia_kg_m2 * r.m.resistance_ohm / (r.m.k_e * r.m.k_t);
  double y[2] = {0, 0};
  run(&r, 40 * tau, y);
  assert_rel(y[1], V / r.m.k_e, 1e-9);
  // viscous friction b: k_t V / (k_t k_e + R b)
  r.m.viscous_N_m_s = 2e-6;
  y[0] = y[1] = 0;
  run(&r, 40 * tau, y);
  double R = r.m.resistance_ohm, k = r.m.k_e, b = r.m.viscous_N_m_s;
  assert_rel(y[1], k * V / (k * k + R * b), 1e-9);
  // Coulomb friction T_c: (V - R T_c / k_t) / k_e ("minus friction")
  r.m.viscous_N_m_s = 0;
  r.m.coulomb_N_m = 0.01;
  r.m.coulomb_speed_rad_s = 1e-3;
  y[0] = y[1] = 0;
  run(&r, 40 * tau, y);
  printf("  no-load speed with Coulomb friction: %.6f rad/s, closed form %.6f\n", y[1],
         (V - R * 0.01 / k) / k);
  assert_rel(y[1], (V - R * 0.01 / k) / k, 1e-9);
}

static void stall_torque(void** state) {
  (void)state;
  const double V = 12;
  Rig r = {motor(), V, 1e300, 0.0}; /* a shaft held still */
  r.m.inductance_H = 2e-3;
  double y[2] = {0, 0}, tau_e = r.m.inductance_H / r.m.resistance_ohm;
  run(&r, 50 * tau_e, y);
  assert_abs(y[1], 0.0, 1e-200);
  assert_rel(tv_ev_motor_shaft_torque(&r.m, y[0], 0.0), r.m.k_t * V / r.m.resistance_ohm, 1e-9);
  // and the current on its way: V/R (1 - e^(-t R/L))
  y[0] = y[1] = 0;
  run(&r, tau_e, y);
  assert_rel(y[0], V / r.m.resistance_ohm * (1 - exp(-1.0)), 1e-8);
}

static void mechanical_time_constant(void** state) {
  (void)state;
  const double V = 24;
  Rig r = {motor(), V, 3e-5, 0.0};
  double J = r.m.inertia_kg_m2 + r.J_load;
  double tau = J * r.m.resistance_ohm / (r.m.k_t * r.m.k_t);
  double y[2] = {0, 0};
  // without inductance the speed rises as (V/k)(1 - e^(-t/tau)): 63.2 % at tau
  run(&r, tau, y);
  assert_rel(y[1], V / r.m.k_e * (1 - exp(-1.0)), 1e-8);
  // with inductance: the two-pole closed form of s^2 + (R/L) s + k^2/(L J)
  r.m.inductance_H = 1e-4;
  double b = r.m.resistance_ohm / r.m.inductance_H, c = r.m.k_e * r.m.k_t / (r.m.inductance_H * J);
  double s1 = 0.5 * (-b + sqrt(b * b - 4 * c)), s2 = 0.5 * (-b - sqrt(b * b - 4 * c));
  y[0] = y[1] = 0;
  run(&r, tau, y);
  double w = V / r.m.k_e * (1 + (s2 * exp(s1 * tau) - s1 * exp(s2 * tau)) / (s1 - s2));
  printf("  tau_m = J R / k^2 = %.4f s; w(tau) = %.6f rad/s (L = 0.1 mH), closed form %.6f\n", tau,
         y[1], w);
  assert_rel(y[1], w, 1e-8);
}

static void power_balance(void** state) {
  (void)state;
  tvEvMotorParams m = motor();
  m.inductance_H = 1e-3;
  m.k_t = 0.039; /* a conversion loss */
  m.viscous_N_m_s = 1e-5;
  m.coulomb_N_m = 0.02;
  double v = 17, i = -3.2, w = 410;
  tvEvMotorPower p = tv_ev_motor_power(&m, v, i, w);
  double didt = tv_ev_motor_current_rate(&m, v, i, w);
  // v i = R i^2 + L i di/dt + (k_e - k_t) i w + friction w + mechanical
  assert_rel(p.electrical,
             p.copper + m.inductance_H * i * didt + p.conversion + p.friction + p.mechanical,
             1e-13);
  // generator mode: driven backwards against its current, the motor returns power
  assert_true(p.electrical < 0 && p.mechanical < 0);
}

static void validation(void** state) {
  (void)state;
  tvEvMotorParams m = motor();
  tvError err;
  m.resistance_ohm = -0.1;
  assert_int_equal(tv_ev_motor_validate(&m, "motor", &err), TV_ERR_INVALID);
  printf("  %s\n", err.msg);
  assert_non_null(strstr(err.msg, "motor.resistance_ohm"));
  m = motor();
  m.current_max_A = 0;
  assert_int_equal(tv_ev_motor_validate(&m, "motor", &err), TV_ERR_INVALID);
  assert_non_null(strstr(err.msg, "current_max_A"));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(no_load_speed),
      cmocka_unit_test(stall_torque),
      cmocka_unit_test(mechanical_time_constant),
      cmocka_unit_test(power_balance),
      cmocka_unit_test(validation),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
