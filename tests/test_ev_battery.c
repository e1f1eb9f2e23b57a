/* test_ev_battery.c: the Li-ion equivalent circuit (ev_battery.c) alone, against closed forms:
 * constant-current discharge, two polarisation pairs, pack scaling, coulombic efficiency,
 * the power-to-current root, the energy identity and the limits. */
#include <string.h>

#include "test_util.h"
#include "tv_ev.h"

typedef struct Rig {
  tvEvBatteryParams b;
  double i;
} Rig;

static int rig_rhs(double t, const double* y, double* f, void* u) {
  (void)t;
  const Rig* r = u;
  tvEvBatteryState s = {y[0], {y[1], y[2]}};
  double dvp[2];
  tv_ev_battery_rates(&r->b, &s, r->i, &f[0], dvp);
  f[1] = dvp[0];
  f[2] = dvp[1];
  return 0;
}

/* integrate the pack at constant current and compare SOC and voltage every 20 s */
static void discharge(Rig* r, double soc0, double t_end, double eta, double* worst_soc,
                      double* worst_v) {
  tvError err;
  double y[3] = {soc0, 0, 0}, t;
  tvEvOdeOptions o = {.rtol = 1e-12, .atol_scalar = 1e-14};
  tvEvOde* ode = tv_ev_ode_create(3, rig_rhs, r, &o, 0.0, y, &err);
  assert_non_null(ode);
  const tvEvBatteryParams* b = &r->b;
  double ic = r->i / b->n_parallel;
  *worst_soc = *worst_v = 0;
  for (double tt = 20; tt <= t_end + 1e-9; tt += 20) {
    assert_int_equal(tv_ev_ode_advance(ode, tt, 0.0, &t, y, NULL, &err), 0);
    double soc = soc0 - ic * tt / (3600 * b->capacity_Ah * eta);
    double v = tv_ev_spline_eval(&b->ocv, soc, NULL) - ic * b->r0_ohm;
    for (int k = 0; k < b->rc_pairs; k++)
      v -= ic * b->rp_ohm[k] * (1 - exp(-tt / (b->rp_ohm[k] * b->cp_F[k])));
    v *= b->n_series;
    tvEvBatteryState s = {y[0], {y[1], y[2]}};
    *worst_soc = fmax(*worst_soc, fabs(y[0] - soc));
    *worst_v = fmax(*worst_v, fabs(tv_ev_battery_voltage(b, &s, r->i) - v) / v);
  }
  tv_ev_ode_destroy(ode);
}

/* SOC(t) = SOC0 - I t / (3600 Q) exactly; V(t) = OCV - I R0 - I Rp (1 - e^(-t/(Rp Cp))) */
static void constant_current(void** state) {
  (void)state;
  Rig r = {tv_ev_battery_default(), 5.0};
  double ws, wv;
  discharge(&r, 0.95, 1200, 1.0, &ws, &wv);
  printf("  one pair, 5 A for 1200 s: max |SOC error| %.2e, max relative voltage error %.2e\n", ws,
         wv);
  assert_true(ws < 1e-13);
  assert_true(wv < 1e-6);
  // two pairs with different time constants
  r.b.rc_pairs = 2;
  r.b.rp_ohm[1] = 0.008;
  r.b.cp_F[1] = 40000;
  discharge(&r, 0.8, 1200, 1.0, &ws, &wv);
  printf("  two pairs: max |SOC error| %.2e, max relative voltage error %.2e\n", ws, wv);
  assert_true(ws < 1e-13);
  assert_true(wv < 1e-6);
  // a pack of 96 x 12 cells at 60 A: each cell carries 5 A, the voltages add
  r.b.n_series = 96;
  r.b.n_parallel = 12;
  r.i = 60;
  discharge(&r, 0.8, 600, 1.0, &ws, &wv);
  assert_true(ws < 1e-13);
  assert_true(wv < 1e-6);
  // a coulombic discharge efficiency removes charge faster: I t / (3600 Q eta)
  r.b.efficiency_discharge = 0.97;
  discharge(&r, 0.8, 600, 0.97, &ws, &wv);
  assert_true(ws < 1e-13);
}

static void power_root_and_energy(void** state) {
  (void)state;
  tvEvBatteryParams b = tv_ev_battery_default();
  b.n_series = 96;
  b.n_parallel = 12;
  b.efficiency_charge = 0.98;
  tvEvBatteryState s = {0.6, {0.004, 0}};
  for (double pw = -30000; pw <= 60000; pw += 15000) {
    double i;
    assert_int_equal(tv_ev_battery_current_for_power(&b, &s, pw, &i), 0);
    // the root delivers the power asked for
    assert_abs(tv_ev_battery_voltage(&b, &s, i) * i, pw, 1e-9 * (1 + fabs(pw)));
    // energy identity: stored-charge power = terminal power + losses + power into Cp
    tvEvBatteryFlow f = tv_ev_battery_flow(&b, &s, i);
    assert_abs(f.power_chem, f.voltage * i + f.power_loss + f.power_cp, 1e-9 * (1 + fabs(pw)));
    assert_true(f.power_loss >= 0);
  }
  // beyond the maximum power E^2 / (4 R) there is no current: a recoverable failure
  double e = tv_ev_battery_voltage(&b, &s, 0), r = b.n_series * b.r0_ohm / b.n_parallel, i;
  assert_int_equal(tv_ev_battery_current_for_power(&b, &s, 1.01 * e * e / (4 * r), &i), 1);
}

static void limits(void** state) {
  (void)state;
  tvEvBatteryParams b = tv_ev_battery_default();
  b.current_discharge_max_A = 10;
  b.current_charge_max_A = 4;
  b.voltage_max_V = 4.25;
  tvEvBatteryState s = {0.5, {0, 0}};
  double pd, pc;
  tv_ev_battery_power_limits(&b, &s, &pd, &pc);
  double e = tv_ev_battery_voltage(&b, &s, 0);
  assert_rel(pd, (e - b.r0_ohm * 10) * 10, 1e-12);
  // the charge current stops where the terminal voltage would pass its limit
  double ic = fmin(4.0, (4.25 - e) / b.r0_ohm);
  assert_rel(pc, (e + b.r0_ohm * ic) * ic, 1e-12);
  // none left below the usable window
  s.soc = b.soc_min - 0.001;
  tv_ev_battery_power_limits(&b, &s, &pd, &pc);
  assert_true(pd == 0.0 && pc > 0);
}

static void ocv_table(void** state) {
  (void)state;
  tvEvBatteryParams b = tv_ev_battery_default();
  // the pack OCV passes through every table point
  b.n_series = 3;
  for (int k = 0; k < b.ocv.n; k++)
    assert_rel(tv_ev_battery_ocv(&b, b.ocv.x[k]), 3 * b.ocv.y[k], 1e-15);
  tvError err;
  // a falling OCV is refused, naming the point
  b.ocv.y[4] = b.ocv.y[3] - 0.01;
  assert_int_equal(tv_ev_battery_validate(&b, "battery", &err), TV_ERR_INVALID);
  printf("  %s\n", err.msg);
  assert_non_null(strstr(err.msg, "battery.ocv[4]"));
  b = tv_ev_battery_default();
  b.capacity_Ah = -2.5;
  assert_int_equal(tv_ev_battery_validate(&b, "battery", &err), TV_ERR_INVALID);
  assert_non_null(strstr(err.msg, "battery.capacity_Ah: -2.5"));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(constant_current),
      cmocka_unit_test(power_root_and_energy),
      cmocka_unit_test(limits),
      cmocka_unit_test(ocv_table),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
