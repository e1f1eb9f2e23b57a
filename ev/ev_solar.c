/* ev_solar.c: the solar array: area, efficiency, irradiance (constant or a day), sun angle. */
#include <math.h>

#include "ev_internal.h"

tvEvSolarParams tv_ev_solar_default(void) {
  tvEvSolarParams p = {
      .area_m2 = 0.0,
      .efficiency = 0.25,
      .profile = TV_EV_SUN_CONSTANT,
      .irradiance_W_m2 = 590.0, /* Mars at its mean distance from the Sun */
      .incidence_rad = 0.0,
      .sunrise_h = 6.0,
      .sunset_h = 18.0,
      .start_h = 12.0,
      .noon_elevation_rad = 1.2,
      .tilt_rad = 0.0,
  };
  return p;
}

int tv_ev_solar_validate(const tvEvSolarParams* p, const char* where, tvError* err) {
  if (tv_ev_check_nonneg(p->area_m2, where, "area_m2", err) ||
      tv_ev_check_range(p->efficiency, 0, 1, where, "efficiency", err) ||
      tv_ev_check_nonneg(p->irradiance_W_m2, where, "irradiance_W_m2", err) ||
      tv_ev_check_range(p->incidence_rad, -TV_PI / 2, TV_PI / 2, where, "incidence_rad", err) ||
      tv_ev_check_range(p->noon_elevation_rad, 0, TV_PI / 2, where, "noon_elevation_rad", err) ||
      tv_ev_check_range(p->tilt_rad, -TV_PI / 2, TV_PI / 2, where, "tilt_rad", err))
    return TV_ERR_INVALID;
  if (p->profile == TV_EV_SUN_DAY && !(p->sunrise_h < p->sunset_h))
    return tv_error_set(err, TV_ERR_INVALID, "%s.sunset_h: %g, expected after sunrise_h (%g)",
                        where, p->sunset_h, p->sunrise_h);
  return TV_OK;
}

double tv_ev_solar_power(const tvEvSolarParams* p, double t) {
  double g, c;
  if (p->profile == TV_EV_SUN_CONSTANT) {
    g = p->irradiance_W_m2;
    c = cos(p->incidence_rad);
  } else {
    // the local solar time of day; the day repeats every 24 h
    double h = fmod(p->start_h + t / 3600.0, 24.0);
    if (h < 0) h += 24.0;
    if (h <= p->sunrise_h || h >= p->sunset_h) return 0.0;
    double phase = TV_PI * (h - p->sunrise_h) / (p->sunset_h - p->sunrise_h);
    g = p->irradiance_W_m2 * sin(phase);
    // the sun climbs to its noon elevation and back; a panel tilted towards it by tilt
    double elev = p->noon_elevation_rad * sin(phase);
    c = sin(elev + p->tilt_rad);
  }
  if (c < 0.0) c = 0.0;
  return p->area_m2 * p->efficiency * g * c;
}
