/* ev_battery.c: the Li-ion equivalent circuit of the proposal's figure 4.2: OCV(SOC), R0 and
 * one or two Rp||Cp pairs per cell, scaled to a pack of n_series x n_parallel cells. */
#include <math.h>
#include <string.h>

#include "ev_internal.h"

tvEvBatteryParams tv_ev_battery_default(void) {
  tvEvBatteryParams p;
  memset(&p, 0, sizeof p);
  // a generic NMC cell, 2.5 A h
  static const double soc[] = {0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0};
  static const double ocv[] = {3.00, 3.30, 3.45, 3.55, 3.62, 3.68,
                               3.74, 3.82, 3.91, 4.00, 4.08, 4.20};
  tv_ev_spline_init(&p.ocv, soc, ocv, 12, "battery.ocv", NULL);
  p.capacity_Ah = 2.5;
  p.r0_ohm = 0.03;
  p.rc_pairs = 1;
  p.rp_ohm[0] = 0.015;
  p.cp_F[0] = 2000.0;
  p.n_series = 1;
  p.n_parallel = 1;
  p.soc_min = 0.05;
  p.soc_max = 0.95;
  p.current_discharge_max_A = INFINITY;
  p.current_charge_max_A = INFINITY;
  p.power_discharge_max_W = INFINITY;
  p.power_charge_max_W = INFINITY;
  p.voltage_min_V = 0.0;
  p.voltage_max_V = INFINITY;
  p.efficiency_charge = 1.0;
  p.efficiency_discharge = 1.0;
  return p;
}

int tv_ev_battery_validate(const tvEvBatteryParams* p, const char* where, tvError* err) {
  const tvEvSpline* s = &p->ocv;
  if (s->n < 2)
    return tv_error_set(err, TV_ERR_INVALID, "%s.ocv: %d points, expected at least 2", where, s->n);
  // a falling OCV would make the stored energy and the charge controller meaningless
  for (int k = 1; k < s->n; k++)
    if (!(s->y[k] > s->y[k - 1]))
      return tv_error_set(err, TV_ERR_INVALID,
                          "%s.ocv[%d]: %g V at SOC %g after %g V at SOC %g, expected an OCV that "
                          "rises with SOC",
                          where, k, s->y[k], s->x[k], s->y[k - 1], s->x[k - 1]);
  if (s->x[0] > 0.0 || s->x[s->n - 1] < 1.0)
    return tv_error_set(err, TV_ERR_INVALID,
                        "%s.ocv: SOC from %g to %g, expected the table to cover 0 to 1", where,
                        s->x[0], s->x[s->n - 1]);
  if (!(s->y[0] > 0.0))
    return tv_error_set(err, TV_ERR_INVALID, "%s.ocv[0]: %g V, expected > 0", where, s->y[0]);
  if (tv_ev_check_positive(p->capacity_Ah, where, "capacity_Ah", err) ||
      tv_ev_check_nonneg(p->r0_ohm, where, "r0_ohm", err))
    return TV_ERR_INVALID;
  if (p->rc_pairs < 0 || p->rc_pairs > 2)
    return tv_error_set(err, TV_ERR_INVALID, "%s.rc_pairs: %d, expected 0, 1 or 2", where,
                        p->rc_pairs);
  for (int k = 0; k < p->rc_pairs; k++) {
    char f[32];
    snprintf(f, sizeof f, "rc_pairs[%d].rp_ohm", k);
    if (tv_ev_check_positive(p->rp_ohm[k], where, f, err)) return TV_ERR_INVALID;
    snprintf(f, sizeof f, "rc_pairs[%d].cp_F", k);
    if (tv_ev_check_positive(p->cp_F[k], where, f, err)) return TV_ERR_INVALID;
  }
  if (p->n_series < 1 || p->n_parallel < 1)
    return tv_error_set(err, TV_ERR_INVALID,
                        "%s.n_series x n_parallel: %d x %d, expected >= 1 each", where, p->n_series,
                        p->n_parallel);
  if (!(p->soc_min >= 0 && p->soc_min < p->soc_max && p->soc_max <= 1))
    return tv_error_set(err, TV_ERR_INVALID,
                        "%s.soc_min/soc_max: %g/%g, expected 0 <= min < max <= 1", where,
                        p->soc_min, p->soc_max);
  if (!(p->current_discharge_max_A > 0) || !(p->current_charge_max_A > 0) ||
      !(p->power_discharge_max_W > 0) || !(p->power_charge_max_W > 0))
    return tv_error_set(err, TV_ERR_INVALID, "%s: current and power limits must be > 0", where);
  if (!(p->voltage_min_V >= 0 && p->voltage_min_V < p->voltage_max_V))
    return tv_error_set(err, TV_ERR_INVALID,
                        "%s.voltage_min_V/voltage_max_V: %g/%g, expected 0 <= min < max", where,
                        p->voltage_min_V, p->voltage_max_V);
  if (tv_ev_check_range(p->efficiency_charge, 1e-3, 1, where, "efficiency_charge", err) ||
      tv_ev_check_range(p->efficiency_discharge, 1e-3, 1, where, "efficiency_discharge", err))
    return TV_ERR_INVALID;
  return TV_OK;
}

int tv_ev_battery_states(const tvEvBatteryParams* p) {
  return 1 + p->rc_pairs;
}

double tv_ev_battery_ocv(const tvEvBatteryParams* p, double soc) {
  return p->n_series * tv_ev_spline_eval(&p->ocv, soc, NULL);
}

/* pack voltage behind R0 (OCV minus the polarisation voltages) and pack R0 */
static void behind_r0(const tvEvBatteryParams* p, const tvEvBatteryState* s, double* e, double* r) {
  double v = tv_ev_spline_eval(&p->ocv, s->soc, NULL);
  for (int k = 0; k < p->rc_pairs; k++) v -= s->vp[k];
  *e = p->n_series * v;
  *r = p->n_series * p->r0_ohm / p->n_parallel;
}

double tv_ev_battery_voltage(const tvEvBatteryParams* p, const tvEvBatteryState* s, double i) {
  double e, r;
  behind_r0(p, s, &e, &r);
  return e - r * i;
}

/* cell current that changes the stored charge: coulombic efficiency either way */
static double stored_current(const tvEvBatteryParams* p, double ic) {
  return ic > 0.0 ? ic / p->efficiency_discharge : ic * p->efficiency_charge;
}

void tv_ev_battery_rates(const tvEvBatteryParams* p, const tvEvBatteryState* s, double i,
                         double* dsoc, double dvp[2]) {
  double ic = i / p->n_parallel;
  *dsoc = -stored_current(p, ic) / (3600.0 * p->capacity_Ah);
  for (int k = 0; k < 2; k++)
    dvp[k] = k < p->rc_pairs ? ic / p->cp_F[k] - s->vp[k] / (p->rp_ohm[k] * p->cp_F[k]) : 0.0;
}

tvEvBatteryFlow tv_ev_battery_flow(const tvEvBatteryParams* p, const tvEvBatteryState* s,
                                   double i) {
  tvEvBatteryFlow f;
  double cells = (double)p->n_series * p->n_parallel;
  double ic = i / p->n_parallel;
  double ocv = tv_ev_spline_eval(&p->ocv, s->soc, NULL);
  double is = stored_current(p, ic);
  f.current = i;
  f.voltage = tv_ev_battery_voltage(p, s, i);
  f.ocv = p->n_series * ocv;
  f.power_chem = cells * ocv * is;
  // ohmic losses in R0 and the Rp, plus the charge the coulombic efficiency loses
  double loss = p->r0_ohm * ic * ic + ocv * (is - ic), cp = 0.0;
  for (int k = 0; k < p->rc_pairs; k++) {
    loss += s->vp[k] * s->vp[k] / p->rp_ohm[k];
    cp += s->vp[k] * (ic - s->vp[k] / p->rp_ohm[k]);
  }
  f.power_loss = cells * loss;
  f.power_cp = cells * cp;
  return f;
}

int tv_ev_battery_current_for_power(const tvEvBatteryParams* p, const tvEvBatteryState* s,
                                    double pw, double* i) {
  double e, r;
  behind_r0(p, s, &e, &r);
  double disc = e * e - 4.0 * r * pw;
  if (!(disc >= 0.0) || !(e > 0.0)) return 1;
  // the rationalised root: exact for r -> 0 and free of cancellation
  *i = 2.0 * pw / (e + sqrt(disc));
  return 0;
}

void tv_ev_battery_power_limits(const tvEvBatteryParams* p, const tvEvBatteryState* s,
                                double* discharge, double* charge) {
  double e, r;
  behind_r0(p, s, &e, &r);
  // discharge: the current limit, the minimum voltage and the maximum-power point
  double id = p->current_discharge_max_A;
  if (r > 0.0) {
    double iv = (e - p->voltage_min_V) / r, ip = 0.5 * e / r;
    if (iv < id) id = iv;
    if (ip < id) id = ip;
  }
  if (id < 0.0) id = 0.0;
  double pd = isfinite(id) ? (e - r * id) * id : INFINITY;
  if (pd > p->power_discharge_max_W) pd = p->power_discharge_max_W;
  // charge: the current limit and the maximum voltage
  double ic = p->current_charge_max_A;
  if (r > 0.0) {
    double iv = (p->voltage_max_V - e) / r;
    if (iv < ic) ic = iv;
  } else if (e >= p->voltage_max_V) {
    ic = 0.0;
  }
  if (ic < 0.0) ic = 0.0;
  double pc = isfinite(ic) ? (e + r * ic) * ic : INFINITY;
  if (pc > p->power_charge_max_W) pc = p->power_charge_max_W;
  // near the ends of the SOC window the limits taper to zero over 1 % of SOC (continuous)
  const double taper = 0.01;
  double fd = (s->soc - p->soc_min) / taper, fc = (p->soc_max - s->soc) / taper;
  fd = fd < 0 ? 0 : fd > 1 ? 1 : fd;
  fc = fc < 0 ? 0 : fc > 1 ? 1 : fc;
  *discharge = pd * fd;
  *charge = pc * fc;
}
