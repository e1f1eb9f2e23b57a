/* test_ev_json.c: JSON loading (ev_json.c): the presets under meshes/ read back as the
 * documented values, and bad input refused with the field named. */
#include <string.h>
#include <unistd.h>

#include "test_util.h"
#include "tv_ev.h"

static void presets(void** state) {
  (void)state;
  tvError err;
  tvEvRoadParams p, d = tv_ev_road_default();
  int rc = tv_ev_road_load(TV_MESH_DIR "/vehicles/series_hybrid.json", &p, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, TV_OK);
  // the preset file and the built-in defaults describe the same vehicle
  assert_rel(p.mass_kg, d.mass_kg, 0);
  assert_rel(p.front.slip_stiffness_N, d.front.slip_stiffness_N, 0);
  assert_rel(p.motor.resistance_ohm, d.motor.resistance_ohm, 0);
  assert_rel(p.motor.k_t, d.motor.k_t, 0);
  assert_int_equal(p.gearbox.gears, 2);
  assert_rel(p.gearbox.ratio[1], 5.5, 0);
  assert_int_equal(p.battery.n_series * p.battery.n_parallel, 96 * 12);
  assert_rel(p.battery.voltage_max_V, d.battery.voltage_max_V, 1e-15);
  for (int k = 0; k < d.battery.ocv.n; k++)
    assert_rel(p.battery.ocv.m[k], d.battery.ocv.m[k], 1e-15);
  assert_true(p.has_genset);
  assert_rel(p.genset.soc_on, 0.4, 0);
  assert_rel(tv_ev_map_eval(&p.genset.bsfc, 300, 100), tv_ev_map_eval(&d.genset.bsfc, 300, 100),
             1e-15);
  assert_rel(p.control.equivalent_mass_kg, d.control.equivalent_mass_kg, 1e-15);
  tvEvRoverParams r;
  rc = tv_ev_rover_load(TV_MESH_DIR "/vehicles/rover_drive.json", &r, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, TV_OK);
  assert_int_equal(r.n_wheels, 6);
  assert_int_equal(r.solar.profile, TV_EV_SUN_DAY);
  assert_true(r.pi.feedforward);
  tvEvDriveScenario s;
  rc = tv_ev_drive_scenario_load(TV_MESH_DIR "/scenarios/udds_hills.json", &s, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, TV_OK);
  assert_string_equal(s.cycle, "udds");
  assert_non_null(strstr(s.vehicle_path, "scenarios/../vehicles/series_hybrid.json"));
  assert_int_equal(s.grade.n, 9);
  assert_rel(s.grade.grade[2], 0.04, 1e-15);
}

static void expect(int rc, const tvError* err, const char* text) {
  assert_true(rc != TV_OK);
  printf("  %s\n", err->msg);
  if (!strstr(err->msg, text)) print_error("expected '%s'\n", text);
  assert_non_null(strstr(err->msg, text));
}

static void bad_components(void** state) {
  (void)state;
  tvError err;
  tvEvBatteryParams b = tv_ev_battery_default();
  // a non-monotone OCV table: the point that falls is named
  expect(tv_ev_battery_from_json(
             "{\"ocv\": {\"soc\": [0, 0.5, 0.8, 1], \"voltage_V\": [3.0, 3.7, 3.6, 4.2]}}",
             "battery", &b, &err),
         &err, "battery.ocv[2]: 3.6 V at SOC 0.8 after 3.7 V");
  b = tv_ev_battery_default();
  expect(tv_ev_battery_from_json("{\"capacity_Ah\": -2.5}", "battery", &b, &err), &err,
         "battery.capacity_Ah: -2.5, expected > 0");
  b = tv_ev_battery_default();
  expect(tv_ev_battery_from_json("{\"capacity_Ah\": \"lots\"}", "battery", &b, &err), &err,
         "battery.capacity_Ah: expected a number");
  b = tv_ev_battery_default();
  expect(tv_ev_battery_from_json("{\"capacity_ah\": 2}", "battery", &b, &err), &err,
         "battery.capacity_ah: unknown field");
  b = tv_ev_battery_default();
  expect(tv_ev_battery_from_json("{\"ocv\": {\"soc\": [0, 1], \"voltage_V\": [3.0]}}", "battery",
                                 &b, &err),
         &err, "battery.ocv: 2 SOC values but 1 voltages");
  b = tv_ev_battery_default();
  expect(tv_ev_battery_from_json("{\"rc_pairs\": [{\"rp_ohm\": 0.01, \"cp_F\": -5}]}", "battery",
                                 &b, &err),
         &err, "battery.rc_pairs[0].cp_F: -5");
  expect(tv_ev_battery_from_json("{\"capacity_Ah\": 2,", "battery", &b, &err), &err,
         "battery: line 1");
  tvEvMotorParams m = tv_ev_motor_default();
  expect(tv_ev_motor_from_json("{\"resistance_ohm\": 0}", "motor", &m, &err), &err,
         "motor.resistance_ohm: 0, expected > 0");
  tvEvGensetParams g = tv_ev_genset_default();
  expect(tv_ev_genset_from_json("{\"soc_on\": 0.8, \"soc_off\": 0.4}", "genset", &g, &err), &err,
         "genset.soc_on/soc_off: 0.8/0.4");
  tvEvGearboxParams x = tv_ev_gearbox_default();
  expect(tv_ev_gearbox_from_json("{\"layout\": \"6wd\"}", "transmission", &x, &err), &err,
         "transmission.layout: '6wd'");
  tvEvAuxParams a = {0};
  expect(tv_ev_aux_from_json("{\"schedule\": [{\"start_s\": 5, \"end_s\": 2, \"power_W\": 1}]}",
                             "aux", &a, &err),
         &err, "aux.schedule[0]");
  tvEvSolarParams s = tv_ev_solar_default();
  expect(tv_ev_solar_from_json("{\"profile\": \"lunar\"}", "solar", &s, &err), &err,
         "solar.profile: 'lunar'");
}

static void bad_vehicle_file(void** state) {
  (void)state;
  char path[128];
  snprintf(path, sizeof path, "/tmp/tv_ev_json_%d_car.json", (int)getpid());
  FILE* f = fopen(path, "w");
  assert_non_null(f);
  fputs("{\"mass_kg\": 1200, \"motor\": {\"k_V_s_rad\": -0.5}}", f);
  fclose(f);
  tvError err;
  tvEvRoadParams p;
  int rc = tv_ev_road_load(path, &p, &err);
  remove(path);
  expect(rc, &err, "car.json: motor.k_e_V_s_rad: -0.5, expected > 0");
  rc = tv_ev_road_load("/nonexistent/car.json", &p, &err);
  expect(rc, &err, "/nonexistent/car.json");
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(presets),
      cmocka_unit_test(bad_components),
      cmocka_unit_test(bad_vehicle_file),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
