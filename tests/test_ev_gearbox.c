/* test_ev_gearbox.c: transmission (ev_gearbox.c): ratio and direction-dependent efficiency,
 * its inverse, the losses, reflected inertia, the shift schedule, the torque split. */
#include <string.h>

#include "test_util.h"
#include "tv_ev.h"

static void torque_and_losses(void** state) {
  (void)state;
  tvEvGearboxParams g = tv_ev_gearbox_default();
  g.gears = 2;
  g.ratio[0] = 9;
  g.ratio[1] = 5.5;
  g.efficiency_forward[1] = 0.96;
  g.efficiency_reverse[1] = 0.94;
  double loss;
  // motor drives (well above the blend power): T_out = n eta_f T_in
  double t = tv_ev_gearbox_output_torque(&g, 1, 50, 300, &loss);
  assert_rel(t, 5.5 * 0.96 * 50, 1e-12);
  assert_rel(loss, 50 * 300 * 0.04, 1e-12);
  // wheels drive the motor (regeneration): the motor gets eta_r of the wheel power
  t = tv_ev_gearbox_output_torque(&g, 1, -50, 300, &loss);
  assert_rel(t, -5.5 * 50 / 0.94, 1e-12);
  assert_rel(t * (300 / 5.5) * 0.94, -50 * 300, 1e-12);
  assert_true(loss > 0);
  // losses never negative, the torque continuous through zero power
  for (double w = -2; w <= 2; w += 0.01) {
    tv_ev_gearbox_output_torque(&g, 0, 10, w, &loss);
    assert_true(loss >= 0);
  }
  double a = tv_ev_gearbox_output_torque(&g, 0, 10, -1e-9, NULL);
  double b = tv_ev_gearbox_output_torque(&g, 0, 10, 1e-9, NULL);
  assert_abs(a, b, 1e-6);
  // the inverse map
  double tin = tv_ev_gearbox_input_torque(&g, 1, 200, 50);
  assert_rel(tv_ev_gearbox_output_torque(&g, 1, tin, 50 * 5.5, NULL), 200, 1e-6);
  assert_rel(tv_ev_gearbox_reflected_inertia(&g, 0, 0.06), 81 * 0.06, 1e-15);
}

static void shifts_and_split(void** state) {
  (void)state;
  tvEvGearboxParams g = tv_ev_gearbox_default();
  g.gears = 2;
  g.upshift_speed_m_s = 14;
  g.downshift_speed_m_s = 11;
  // hysteresis: between the two speeds the gear stays what it was
  assert_int_equal(tv_ev_gearbox_shift(&g, 0, 12.5), 0);
  assert_int_equal(tv_ev_gearbox_shift(&g, 1, 12.5), 1);
  assert_int_equal(tv_ev_gearbox_shift(&g, 0, 14.1), 1);
  assert_int_equal(tv_ev_gearbox_shift(&g, 1, 10.9), 0);
  double f, r;
  g.layout = TV_EV_FWD;
  tv_ev_gearbox_split(&g, &f, &r);
  assert_true(f == 1 && r == 0);
  g.layout = TV_EV_RWD;
  tv_ev_gearbox_split(&g, &f, &r);
  assert_true(f == 0 && r == 1);
  g.layout = TV_EV_AWD;
  g.front_share = 0.4;
  tv_ev_gearbox_split(&g, &f, &r);
  assert_rel(f, 0.4, 1e-15);
  assert_rel(r, 0.6, 1e-15);
  tvError err;
  g.downshift_speed_m_s = 15;
  assert_int_equal(tv_ev_gearbox_validate(&g, "transmission", &err), TV_ERR_INVALID);
  printf("  %s\n", err.msg);
  assert_non_null(strstr(err.msg, "downshift_speed_m_s"));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(torque_and_losses),
      cmocka_unit_test(shifts_and_split),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
