/* ev_genset.c: the series-hybrid genset: engine torque limit, fuel map, generator efficiency,
 * on/off by SOC thresholds with hysteresis. */
#include <math.h>
#include <string.h>

#include "ev_internal.h"

tvEvGensetParams tv_ev_genset_default(void) {
  tvEvGensetParams p;
  memset(&p, 0, sizeof p);
  p.power_W = 30000.0;
  p.speed_rad_s = 314.159; /* 3000 rpm */
  static const double w[] = {100, 200, 300, 400, 500, 600};
  static const double tq[] = {110, 135, 150, 150, 140, 120};
  tv_ev_spline_init(&p.torque_max, w, tq, 6, "genset.torque_max", NULL);
  static const double mw[] = {100, 300, 600}, mt[] = {10, 50, 100, 150};
  static const double bsfc[] = {600, 320, 270, 260, 560, 290, 240, 235, 620, 330, 270, 255};
  tv_ev_map_init(&p.bsfc, mw, 3, mt, 4, bsfc, "genset.bsfc", NULL);
  p.generator_efficiency = 0.92;
  p.soc_on = 0.4;
  p.soc_off = 0.8;
  p.fuel_lhv_J_kg = 42.6e6;
  return p;
}

int tv_ev_genset_validate(const tvEvGensetParams* p, const char* where, tvError* err) {
  if (tv_ev_check_nonneg(p->power_W, where, "power_W", err) ||
      tv_ev_check_positive(p->speed_rad_s, where, "speed_rad_s", err) ||
      tv_ev_check_range(p->generator_efficiency, 1e-3, 1, where, "generator_efficiency", err) ||
      tv_ev_check_positive(p->fuel_lhv_J_kg, where, "fuel_lhv_J_kg", err))
    return TV_ERR_INVALID;
  if (!(p->soc_on >= 0 && p->soc_on < p->soc_off && p->soc_off <= 1))
    return tv_error_set(err, TV_ERR_INVALID,
                        "%s.soc_on/soc_off: %g/%g, expected 0 <= on < off <= 1", where, p->soc_on,
                        p->soc_off);
  if (p->torque_max.n < 2)
    return tv_error_set(err, TV_ERR_INVALID, "%s.torque_max: missing, expected a table", where);
  if (p->bsfc.nx < 1)
    return tv_error_set(err, TV_ERR_INVALID, "%s.bsfc: missing, expected a map", where);
  for (int k = 0; k < p->bsfc.nx * p->bsfc.ny; k++)
    if (!(p->bsfc.z[k] > 0))
      return tv_error_set(err, TV_ERR_INVALID, "%s.bsfc: value %g g/kWh, expected > 0", where,
                          p->bsfc.z[k]);
  double tmax = tv_ev_spline_eval(&p->torque_max, p->speed_rad_s, NULL);
  double need = p->power_W / p->generator_efficiency / p->speed_rad_s;
  if (need > tmax)
    return tv_error_set(err, TV_ERR_INVALID,
                        "%s.power_W: %g W needs %.1f N m at %g rad/s, above the full-load torque "
                        "%.1f N m",
                        where, p->power_W, need, p->speed_rad_s, tmax);
  return TV_OK;
}

int tv_ev_genset_logic(const tvEvGensetParams* p, int on, double soc) {
  // hysteresis: the state only changes at the threshold it is waiting for
  if (!on && soc <= p->soc_on) return 1;
  if (on && soc >= p->soc_off) return 0;
  return on;
}

double tv_ev_genset_power_max(const tvEvGensetParams* p) {
  double tmax = tv_ev_spline_eval(&p->torque_max, p->speed_rad_s, NULL);
  return tmax * p->speed_rad_s * p->generator_efficiency;
}

double tv_ev_genset_output(const tvEvGensetParams* p, int on, double load_W) {
  if (!on) return 0.0;
  // a thermostat with power following: never less than the rated power (it charges), more
  // when the load asks for more, up to the engine's full load
  double pw = load_W > p->power_W ? load_W : p->power_W;
  double mx = tv_ev_genset_power_max(p);
  return pw < mx ? pw : mx;
}

double tv_ev_genset_threshold(const tvEvGensetParams* p, int on) {
  return on ? p->soc_off : p->soc_on;
}

void tv_ev_genset_operate(const tvEvGensetParams* p, double pw, double* torque, double* fuel,
                          double* loss) {
  if (pw < 0.0) pw = 0.0;
  double mech = pw / p->generator_efficiency;
  double tq = mech / p->speed_rad_s;
  double tmax = tv_ev_spline_eval(&p->torque_max, p->speed_rad_s, NULL);
  if (tq > tmax) tq = tmax;
  // g/kWh times W: 1 g/kWh = 1e-3 kg / 3.6e6 J
  double bsfc = tv_ev_map_eval(&p->bsfc, p->speed_rad_s, tq);
  if (torque) *torque = tq;
  if (fuel) *fuel = bsfc * 1e-3 / 3.6e6 * mech;
  if (loss) *loss = mech - pw;
}
