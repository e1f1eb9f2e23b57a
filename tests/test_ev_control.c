/* test_ev_control.c: controllers (ev_control.c): the drive controller's feed-forward against
 * the road load it models, the PID's action, the motor/generator mode logic, and the rover's
 * voltage-limited PI wheel controller. */
#include "test_util.h"
#include "tv_ev.h"

static tvEvDriveControlParams params(void) {
  tvEvDriveControlParams p = {.kp_N_s_m = 4000,
                              .ki_N_m = 2000,
                              .kd_N_s2_m = 300,
                              .derivative_filter_s = 0.05,
                              .mass_kg = 1600,
                              .equivalent_mass_kg = 1690,
                              .wheel_radius_m = 0.3,
                              .drag_area_m2 = 0.66,
                              .air_density_kg_m3 = 1.2,
                              .rolling_resistance = 0.009,
                              .gravity_m_s2 = 9.81,
                              .speed_deadband_m_s = 0.1};
  return p;
}

static void feedforward_is_the_road_load(void** state) {
  (void)state;
  tvEvDriveControlParams p = params();
  tvEvDriveControlState s = {0, 0}, r;
  // on speed, no error: the torque is exactly drag, rolling resistance and grade (at radius)
  double v = 25, grade = 0.03, a = atan(grade);
  double load = 0.5 * 1.2 * 0.66 * v * v + 0.009 * 1600 * 9.81 * cos(a) * tanh(v / 0.1) +
                1600 * 9.81 * sin(a);
  assert_rel(tv_ev_drive_control(&p, &s, v, 0, grade, v, &r), 0.3 * load, 1e-12);
  assert_abs(r.integral, 0, 0);
  // accelerating: plus the equivalent mass times the acceleration
  double t = tv_ev_drive_control(&p, &s, v, 1.2, 0, v, &r);
  double flat = 0.5 * 1.2 * 0.66 * v * v + 0.009 * 1600 * 9.81 * tanh(v / 0.1);
  assert_rel(t, 0.3 * (flat + 1690 * 1.2), 1e-12);
  // at rest and asked to stay there: nothing
  assert_abs(tv_ev_drive_control(&p, &s, 0, 0, 0, 0, &r), 0, 1e-12);
}

static void pid_action(void** state) {
  (void)state;
  tvEvDriveControlParams p = params();
  tvEvDriveControlState s = {0.5, 0.1}, r;
  // 0.2 m/s slow: kp e + ki z + kd (e - filtered) / T_f more force than the feed-forward
  double base = tv_ev_drive_control(&p, &(tvEvDriveControlState){0, 0.2}, 20, 0, 0, 20.0, &r);
  double t = tv_ev_drive_control(&p, &s, 20, 0, 0, 19.8, &r);
  double fb = 4000 * 0.2 + 2000 * 0.5 + 300 * (0.2 - 0.1) / 0.05;
  double ff = base / 0.3 - 300 * (0 - 0.2) / 0.05;
  assert_rel(t, 0.3 * (ff + fb), 1e-12);
  assert_rel(r.integral, 0.2, 1e-12);
  assert_rel(r.filtered, (0.2 - 0.1) / 0.05, 1e-12);
}

static void mode_logic(void** state) {
  (void)state;
  tvEvModeSplit m = tv_ev_mode_logic(500, 1000, 800, 3000);
  assert_int_equal(m.mode, TV_EV_MODE_MOTOR);
  assert_true(m.wheel_drive == 500 && m.wheel_brake == 0 && !m.saturated);
  m = tv_ev_mode_logic(1500, 1000, 800, 3000);
  assert_true(m.wheel_drive == 1000 && m.saturated);
  // braking: the generator first, up to its limit, then the friction brakes
  m = tv_ev_mode_logic(-600, 1000, 800, 3000);
  assert_int_equal(m.mode, TV_EV_MODE_REGEN);
  assert_true(m.wheel_drive == -600 && m.wheel_brake == 0);
  m = tv_ev_mode_logic(-2000, 1000, 800, 3000);
  assert_true(m.wheel_drive == -800 && m.wheel_brake == -1200 && !m.saturated);
  // no regeneration available (too slow): brakes alone
  m = tv_ev_mode_logic(-100, 1000, 0, 3000);
  assert_int_equal(m.mode, TV_EV_MODE_COAST);
  assert_true(m.wheel_drive == 0 && m.wheel_brake == -100);
  m = tv_ev_mode_logic(-5000, 1000, 800, 3000);
  assert_true(m.saturated && m.wheel_brake == -3000);
}

static void wheel_pi(void** state) {
  (void)state;
  tvEvWheelPiParams p = {.kp_V_s_rad = 20, .ki_V_rad = 100, .voltage_max_V = 28, .feedforward = 1};
  double dz;
  assert_rel(tv_ev_wheel_pi(&p, 0.1, 0.02, 10, &dz), 20 * 0.1 + 100 * 0.02 + 10, 1e-12);
  assert_rel(dz, 0.1, 1e-15);
  // at the voltage limit the integral stops in the error's direction, not against it
  assert_rel(tv_ev_wheel_pi(&p, 2, 0, 10, &dz), 28, 1e-15);
  assert_abs(dz, 0, 0);
  assert_rel(tv_ev_wheel_pi(&p, -0.01, 0.5, 10, &dz), 28, 1e-15);
  assert_rel(dz, -0.01, 1e-15);
  assert_rel(tv_ev_wheel_pi(&p, -5, 0, 10, &dz), -28, 1e-15);
  assert_abs(dz, 0, 0);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(feedforward_is_the_road_load),
      cmocka_unit_test(pid_action),
      cmocka_unit_test(mode_logic),
      cmocka_unit_test(wheel_pi),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
