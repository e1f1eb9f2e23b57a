/* test_ev_solar.c: the solar array (ev_solar.c): constant and day profiles. */
#include "test_util.h"
#include "tv_ev.h"

static void constant_and_day(void** state) {
  (void)state;
  tvEvSolarParams s = tv_ev_solar_default();
  s.area_m2 = 2;
  s.efficiency = 0.3;
  s.irradiance_W_m2 = 590;
  s.incidence_rad = TV_PI / 3;
  assert_rel(tv_ev_solar_power(&s, 123), 2 * 0.3 * 590 * 0.5, 1e-12);
  // day: zero at night, noon power A eta G sin(elevation + tilt)
  s.profile = TV_EV_SUN_DAY;
  s.start_h = 0;
  s.sunrise_h = 6;
  s.sunset_h = 18;
  s.noon_elevation_rad = 1.0;
  s.tilt_rad = 0.2;
  assert_abs(tv_ev_solar_power(&s, 3 * 3600.0), 0, 0);
  assert_abs(tv_ev_solar_power(&s, 20 * 3600.0), 0, 0);
  assert_rel(tv_ev_solar_power(&s, 12 * 3600.0), 2 * 0.3 * 590 * sin(1.2), 1e-12);
  // symmetric about noon, repeating every day
  assert_rel(tv_ev_solar_power(&s, 9 * 3600.0), tv_ev_solar_power(&s, 15 * 3600.0), 1e-12);
  assert_rel(tv_ev_solar_power(&s, 33 * 3600.0), tv_ev_solar_power(&s, 9 * 3600.0), 1e-9);
  tvError err;
  s.efficiency = 1.5;
  assert_int_equal(tv_ev_solar_validate(&s, "solar", &err), TV_ERR_INVALID);
}

int main(void) {
  const struct CMUnitTest tests[] = {cmocka_unit_test(constant_and_day)};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
