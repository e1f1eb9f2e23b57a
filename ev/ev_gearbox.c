/* ev_gearbox.c: fixed or two-speed transmission: ratio, direction-dependent efficiency,
 * reflected inertia, shift schedule, front/rear torque split. */
#include <math.h>

#include "ev_internal.h"

tvEvGearboxParams tv_ev_gearbox_default(void) {
  tvEvGearboxParams p = {
      .gears = 1,
      .ratio = {10.0, 10.0},
      .efficiency_forward = {0.97, 0.97},
      .efficiency_reverse = {0.97, 0.97},
      .inertia_kg_m2 = 0.0,
      .upshift_speed_m_s = INFINITY,
      .downshift_speed_m_s = 0.0,
      .layout = TV_EV_FWD,
      .front_share = 0.5,
      .blend_power_W = 1.0,
  };
  return p;
}

int tv_ev_gearbox_validate(const tvEvGearboxParams* p, const char* where, tvError* err) {
  if (p->gears != 1 && p->gears != 2)
    return tv_error_set(err, TV_ERR_INVALID, "%s.ratios: %d gears, expected 1 or 2", where,
                        p->gears);
  for (int g = 0; g < p->gears; g++) {
    char f[64];
    snprintf(f, sizeof f, "ratios[%d]", g);
    if (tv_ev_check_positive(p->ratio[g], where, f, err)) return TV_ERR_INVALID;
    snprintf(f, sizeof f, "efficiency_forward[%d]", g);
    if (!(p->efficiency_forward[g] > 0 && p->efficiency_forward[g] <= 1))
      return tv_error_set(err, TV_ERR_INVALID, "%s.%s: %g, expected 0 < efficiency <= 1", where, f,
                          p->efficiency_forward[g]);
    snprintf(f, sizeof f, "efficiency_reverse[%d]", g);
    if (!(p->efficiency_reverse[g] > 0 && p->efficiency_reverse[g] <= 1))
      return tv_error_set(err, TV_ERR_INVALID, "%s.%s: %g, expected 0 < efficiency <= 1", where, f,
                          p->efficiency_reverse[g]);
  }
  if (tv_ev_check_nonneg(p->inertia_kg_m2, where, "inertia_kg_m2", err) ||
      tv_ev_check_positive(p->blend_power_W, where, "blend_power_W", err))
    return TV_ERR_INVALID;
  if (p->gears == 2 && !(p->downshift_speed_m_s < p->upshift_speed_m_s))
    return tv_error_set(err, TV_ERR_INVALID,
                        "%s.downshift_speed_m_s: %g, expected below upshift_speed_m_s (%g)", where,
                        p->downshift_speed_m_s, p->upshift_speed_m_s);
  if (p->layout == TV_EV_AWD && !(p->front_share >= 0 && p->front_share <= 1))
    return tv_error_set(err, TV_ERR_INVALID, "%s.front_share: %g, expected 0 to 1", where,
                        p->front_share);
  return TV_OK;
}

double tv_ev_efficiency_factor(double eta_forward, double eta_reverse, double p, double p_blend) {
  // the losses follow the power: eta_f when the input delivers power, 1/eta_r when it takes
  // it; the switch is blended over p_blend so that the torque stays continuous when a shaft
  // at rest carries torque, and the factor crosses 1 exactly at zero power, so the loss
  // p (1 - factor) is never negative
  if (p >= 0.0) return 1.0 - (1.0 - eta_forward) * tanh(p / p_blend);
  return 1.0 + (1.0 / eta_reverse - 1.0) * tanh(-p / p_blend);
}

double tv_ev_gearbox_output_torque(const tvEvGearboxParams* p, int g, double t_in, double w_in,
                                   double* loss) {
  double n = p->ratio[g];
  double f = tv_ev_efficiency_factor(p->efficiency_forward[g], p->efficiency_reverse[g],
                                     t_in * w_in, p->blend_power_W);
  double t_out = n * f * t_in;
  if (loss) *loss = t_in * w_in * (1.0 - f);
  return t_out;
}

double tv_ev_gearbox_input_torque(const tvEvGearboxParams* p, int g, double t_out, double w_out) {
  // the factor at the output power: the input power has the same sign, and a continuous map
  // keeps the controllers' commands continuous at rest
  double f = tv_ev_efficiency_factor(p->efficiency_forward[g], p->efficiency_reverse[g],
                                     t_out * w_out, p->blend_power_W);
  return t_out / (p->ratio[g] * f);
}

double tv_ev_gearbox_reflected_inertia(const tvEvGearboxParams* p, int g, double j_in) {
  return p->ratio[g] * p->ratio[g] * j_in;
}

int tv_ev_gearbox_shift(const tvEvGearboxParams* p, int g, double v) {
  if (p->gears < 2) return 0;
  if (g == 0 && v > p->upshift_speed_m_s) return 1;
  if (g == 1 && v < p->downshift_speed_m_s) return 0;
  return g;
}

void tv_ev_gearbox_split(const tvEvGearboxParams* p, double* front, double* rear) {
  switch (p->layout) {
    case TV_EV_RWD:
      *front = 0.0;
      break;
    case TV_EV_AWD:
      *front = p->front_share;
      break;
    default:
      *front = 1.0;
      break;
  }
  *rear = 1.0 - *front;
}
