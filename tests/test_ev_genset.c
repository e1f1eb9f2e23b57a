/* test_ev_genset.c: the genset (ev_genset.c): hysteresis logic, fuel from the BSFC map,
 * the torque-limit check; and a battery and genset under a load over many cycles, switching
 * only at the thresholds and keeping the SOC in the band. */
#include <string.h>

#include "test_util.h"
#include "tv_ev.h"

static void logic_and_fuel(void** state) {
  (void)state;
  tvEvGensetParams g = tv_ev_genset_default();
  // off: only at or below soc_on does it start; on: only at or above soc_off does it stop
  assert_int_equal(tv_ev_genset_logic(&g, 0, 0.41), 0);
  assert_int_equal(tv_ev_genset_logic(&g, 0, 0.40), 1);
  assert_int_equal(tv_ev_genset_logic(&g, 1, 0.79), 1);
  assert_int_equal(tv_ev_genset_logic(&g, 1, 0.60), 1);
  assert_int_equal(tv_ev_genset_logic(&g, 1, 0.80), 0);
  assert_int_equal(tv_ev_genset_logic(&g, 0, 0.60), 0);
  // fuel = BSFC(speed, torque) x mechanical power; torque = power / speed
  double tq, fuel, loss, pw = 20000;
  tv_ev_genset_operate(&g, pw, &tq, &fuel, &loss);
  // output: off, rated, following a larger load, capped at full load
  double full = tv_ev_genset_power_max(&g);
  assert_rel(full, 150.0 * g.speed_rad_s * g.generator_efficiency, 1e-12);
  assert_abs(tv_ev_genset_output(&g, 0, 20000), 0, 0);
  assert_rel(tv_ev_genset_output(&g, 1, 10000), g.power_W, 1e-15);
  assert_rel(tv_ev_genset_output(&g, 1, 38000), 38000, 1e-15);
  assert_rel(tv_ev_genset_output(&g, 1, 90000), full, 1e-15);
  double mech = pw / g.generator_efficiency;
  assert_rel(tq, mech / g.speed_rad_s, 1e-12);
  assert_rel(fuel, tv_ev_map_eval(&g.bsfc, g.speed_rad_s, tq) * mech / 3.6e9, 1e-12);
  assert_rel(loss, mech - pw, 1e-12);
  // a rated power beyond the engine's full-load torque is refused
  tvError err;
  g.power_W = 60000;
  assert_int_equal(tv_ev_genset_validate(&g, "genset", &err), TV_ERR_INVALID);
  printf("  %s\n", err.msg);
  assert_non_null(strstr(err.msg, "genset.power_W"));
}

/* a pack, a genset and a load that cycles between 8 kW and 45 kW (beyond the rated 30 kW:
 * the genset follows it up to its full load, 43 kW, so the pack gives the rest) */
typedef struct Hybrid {
  tvEvBatteryParams b;
  tvEvGensetParams g;
  int on;
} Hybrid;

static double load_W(double t) {
  return fmod(t, 600.0) < 300.0 ? 40000.0 : 8000.0;
}

static int hyb_rhs(double t, const double* y, double* f, void* u) {
  const Hybrid* h = u;
  tvEvBatteryState s = {y[0], {y[1], 0}};
  double i, dvp[2], load = load_W(t);
  if (tv_ev_battery_current_for_power(&h->b, &s, load - tv_ev_genset_output(&h->g, h->on, load),
                                      &i))
    return 1;
  tv_ev_battery_rates(&h->b, &s, i, &f[0], dvp);
  f[1] = dvp[0];
  return 0;
}

static int hyb_root(double t, const double* y, double* g, void* u) {
  (void)t;
  const Hybrid* h = u;
  g[0] = y[0] - tv_ev_genset_threshold(&h->g, h->on);
  return 0;
}

static void soc_band(void** state) {
  (void)state;
  Hybrid h = {tv_ev_battery_default(), tv_ev_genset_default(), 0};
  h.b.n_series = 96;
  h.b.n_parallel = 12;
  double y[2] = {0.55, 0}, t = 0;
  tvError err;
  tvEvOdeOptions o = {.rtol = 1e-9, .atol_scalar = 1e-9, .nroots = 1, .roots = hyb_root};
  tvEvOde* ode = tv_ev_ode_create(2, hyb_rhs, &h, &o, 0.0, y, &err);
  assert_non_null(ode);
  int switches = 0, inside = 0;
  double lo = 1, hi = 0;
  while (t < 6 * 3600.0) {
    // the load steps every 300 s: stop there, so no step straddles a step of the load
    double next = 300.0 * (floor(t / 300.0 + 1e-9) + 1);
    int rc = tv_ev_ode_advance(ode, t + 60 < next ? t + 60 : next, next, &t, y, NULL, &err);
    if (rc < 0) print_error("%s\n", err.msg);
    assert_true(rc >= 0);
    if (rc == 1) {
      // a switch: exactly at the threshold it waited for
      assert_abs(y[0], tv_ev_genset_threshold(&h.g, h.on), 1e-7);
      h.on = !h.on;
      switches++;
      inside = 1;
      assert_int_equal(tv_ev_ode_restart(ode, t, y, &err), TV_OK);
    }
    if (inside) {
      lo = fmin(lo, y[0]);
      hi = fmax(hi, y[0]);
    }
  }
  printf("  6 h of load cycles: %d switches, SOC between %.6f and %.6f after entering the band\n",
         switches, lo, hi);
  assert_true(switches >= 4);
  assert_true(lo >= h.g.soc_on - 1e-6 && hi <= h.g.soc_off + 1e-6);
  tv_ev_ode_destroy(ode);
}

int main(void) {
  const struct CMUnitTest tests[] = {cmocka_unit_test(logic_and_fuel), cmocka_unit_test(soc_band)};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
