/* test_ev_road.c: the series-hybrid road vehicle (ev_road.c): HWFET followed within the
 * proposal's 0.5 % and the distance within 0.1 %; energy that closes over a whole cycle, term by
 * term; regeneration never more than the braking energy; gravity's work against its closed
 * form; the genset switching only at its thresholds over repeated cycles. */
#include <string.h>

#include "test_util.h"
#include "tv_ev.h"

static tvEvRoadParams vehicle(void) {
  tvError err;
  tvEvRoadParams p;
  int rc = tv_ev_road_load(TV_MESH_DIR "/vehicles/series_hybrid.json", &p, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, TV_OK);
  return p;
}

static tvEvCycle* hwfet(void) {
  char buf[512];
  const char* path = test_data("drive_cycles/hwfet.txt", buf, sizeof buf);
  if (!path) return NULL;
  tvError err;
  tvEvCycle* c = tv_ev_cycle_load_epa(path, &err);
  assert_non_null(c);
  return c;
}

static void print_energy(const tvEvRoadEnergy* E) {
  printf(
      "  battery out %.1f kJ = wheels %.1f - %.1f (regen) + motor %.1f + gear %.1f + battery %.1f"
      " + aux %.1f - genset %.1f   [closure %.2e]\n",
      E->battery_chem / 1e3, E->wheel_traction / 1e3, E->wheel_regen / 1e3,
      (E->motor_copper + E->motor_friction + E->motor_conversion + E->motor_inductance) / 1e3,
      E->gear_loss / 1e3, (E->battery_loss + E->battery_cp) / 1e3, E->aux / 1e3,
      E->genset_electrical / 1e3, E->drivetrain_closure);
  printf(
      "  vehicle: kinetic %+.3f kJ, aero %.1f, rolling %.1f, tyre slip %.1f, tyre radial %.3f,"
      " gravity %.1f, brakes %.1f, shifts %.3f kJ   [closure %.2e]\n",
      E->kinetic_change / 1e3, E->aero / 1e3, E->rolling / 1e3, E->tyre_slip / 1e3,
      E->tyre_vertical / 1e3, E->gravity / 1e3, E->brake / 1e3, E->shift_loss / 1e3,
      E->vehicle_closure);
}

static void hwfet_tracking_and_energy(void** state) {
  (void)state;
  tvEvCycle* c = hwfet();
  if (!c) return;
  tvEvRoadParams p = vehicle();
  tvEvRoadScenario sc = {.cycle = c, .soc0 = 0.7, .rtol = 1e-6, .output_dt_s = 0.05};
  tvEvRoadSummary s;
  tvError err;
  int rc = tv_ev_road_run(&p, &sc, NULL, NULL, &s, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, TV_OK);
  double peak = tv_ev_cycle_peak_speed(c);
  printf("  HWFET: peak speed error %.4f m/s at %.1f s = %.3f %% of %.3f m/s; rms %.4f m/s\n",
         s.peak_speed_error, s.peak_speed_error_time, 100 * s.peak_speed_error / peak, peak,
         s.rms_speed_error);
  printf(
      "  distance %.2f m for %.2f m desired: %+.5f %%; SOC %.4f -> %.4f; %d shifts; %.2f s wall, "
      "%ld steps\n",
      s.distance, s.distance_des, 100 * s.distance_error, s.soc_start, s.soc_end, s.shifts,
      s.wall_time, s.steps);
  print_energy(&s.energy);
  // the proposal's claim for its figure 3.4, and the distance bound
  assert_true(s.peak_speed_error < 0.005 * 26.778);
  assert_true(fabs(s.distance_error) < 1e-3);
  // the energy closes within 0.2 % over the cycle, on the battery side and for the vehicle
  const tvEvRoadEnergy* E = &s.energy;
  assert_true(fabs(E->drivetrain_closure) < 2e-3);
  assert_true(fabs(E->vehicle_closure) < 2e-3);
  // regeneration: the generator returns less than the braking took, and did return some
  assert_true(E->regen_electrical > 0);
  assert_true(E->regen_electrical <= E->braking_total);
  assert_true(E->regen_electrical <= E->wheel_regen);
  // every loss is a loss
  assert_true(E->motor_copper > 0 && E->motor_friction > 0 && E->gear_loss > 0 &&
              E->battery_loss > 0);
  assert_true(E->aero > 0 && E->rolling > 0 && E->tyre_slip > 0);
  // back at rest on the level: no kinetic energy left, none gained from gravity
  assert_abs(E->kinetic_change, 0, 1.0);
  assert_abs(E->gravity, 0, 1.0);
  // the SOC fell by the charge the stored energy gave: OCV between the two SOCs
  assert_true(s.soc_end < s.soc_start);
  assert_int_equal(s.shifts % 2, 0);
  tv_ev_cycle_free(c);
}

/* a synthetic trip (no data needed): 0 -> 16 m/s in 32 s, cruise, stop, up a constant 3 %
 * grade; the work against gravity must be M g (sin(a) dx + cos(a) dz) */
static void grade_work_closed_form(void** state) {
  (void)state;
  double t[] = {0, 2, 34, 80, 112, 116};
  double v[] = {0, 0, 16, 16, 0, 0};
  tvError err;
  tvEvCycle* c = tv_ev_cycle_create("trip", t, v, 6, &err);
  assert_non_null(c);
  tvEvRoadParams p = vehicle();
  tvEvRoadScenario sc = {.cycle = c, .soc0 = 0.7, .rtol = 1e-7, .output_dt_s = 0.1};
  sc.grade.n = 1;
  sc.grade.s[0] = 0;
  sc.grade.grade[0] = 0.03;
  tvEvRoadSummary s;
  int rc = tv_ev_road_run(&p, &sc, NULL, NULL, &s, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, TV_OK);
  double a = atan(0.03);
  double w = p.mass_kg * p.gravity_m_s2 * sin(a) * s.distance;
  printf(
      "  3 %% grade: gravity work %.3f kJ, M g sin(a) x = %.3f kJ; peak error %.4f m/s; distance "
      "%+.5f %%\n",
      s.energy.gravity / 1e3, w / 1e3, s.peak_speed_error, 100 * s.distance_error);
  print_energy(&s.energy);
  // the small residue is M g cos(a) dz: the tyres settle a little deeper on the slope
  assert_rel(s.energy.gravity, w, 1e-4);
  assert_true(fabs(s.energy.vehicle_closure) < 2e-3);
  assert_true(fabs(s.distance_error) < 1e-3);
  // on the way up the battery pays the climb: more than the level trip
  sc.grade.n = 0;
  tvEvRoadSummary flat;
  assert_int_equal(tv_ev_road_run(&p, &sc, NULL, NULL, &flat, &err), TV_OK);
  assert_true(s.energy.battery_chem > flat.energy.battery_chem + 0.9 * w);
  tv_ev_cycle_free(c);
}

/* four HWFETs from SOC 0.45: the genset starts at 0.40 and stops at 0.80, only there, and once
 * inside the band the SOC stays in it */
static void genset_band(void** state) {
  (void)state;
  tvEvCycle* one = hwfet();
  if (!one) return;
  tvError err;
  tvEvCycle* c = tv_ev_cycle_repeat(one, 4, &err);
  assert_non_null(c);
  tvEvRoadParams p = vehicle();
  tvEvRoadScenario sc = {.cycle = c, .soc0 = 0.45, .rtol = 1e-6, .output_dt_s = 0.5};
  tvEvRoadSummary s;
  int rc = tv_ev_road_run(&p, &sc, NULL, NULL, &s, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, TV_OK);
  printf(
      "  4 x HWFET from SOC 0.45: %d genset switches; SOC min %.5f max %.5f, end %.4f; fuel %.3f "
      "kg\n",
      s.genset_switches, s.soc_min, s.soc_max, s.soc_end, s.energy.genset_fuel_kg);
  for (int k = 0; k < s.n_events; k++)
    printf("    t %7.1f s  SOC %.7f  -> %s\n", s.event_t[k], s.event_soc[k],
           s.event_on[k] ? "on" : "off");
  assert_true(s.genset_switches >= 3);
  assert_int_equal(s.n_events, s.genset_switches);
  for (int k = 0; k < s.n_events; k++) {
    double th = s.event_on[k] ? p.genset.soc_on : p.genset.soc_off;
    assert_abs(s.event_soc[k], th, 1e-6);
    // alternating: on, off, on, ...
    assert_int_equal(s.event_on[k], k % 2 == 0);
  }
  // once the SOC reached the band (the first switch at 0.40) it never left it
  assert_true(s.soc_min >= p.genset.soc_on - 1e-6);
  assert_true(s.soc_max <= p.genset.soc_off + 1e-6);
  assert_true(fabs(s.energy.vehicle_closure) < 2e-3);
  assert_true(s.energy.genset_fuel_kg > 0);
  tv_ev_cycle_free(c);
  tv_ev_cycle_free(one);
}

static void refused_setup(void** state) {
  (void)state;
  tvEvRoadParams p = vehicle();
  tvError err;
  p.front.relaxation_length_m = 0;
  assert_int_equal(tv_ev_road_validate(&p, &err), TV_ERR_INVALID);
  printf("  %s\n", err.msg);
  assert_non_null(strstr(err.msg, "tyres.front.relaxation_length_m"));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(hwfet_tracking_and_energy),
      cmocka_unit_test(grade_work_closed_form),
      cmocka_unit_test(genset_band),
      cmocka_unit_test(refused_setup),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
