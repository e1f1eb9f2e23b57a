/* ev_rover.c: the rover's drivetrain as states appended to the vehicle's integrator: one DC
 * motor and gearbox per wheel under PI speed control, a battery with a solar array and
 * auxiliary loads. The vehicle gives wheel speeds and commands, it gets wheel torques. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "ev_internal.h"

struct tvEvRoverDrive {
  tvEvRoverParams p;
  int n, has_i;        /* wheels; 1 when the armature inductance gives a current state */
  int i0, z0, soc, vp; /* offsets of the states in the appended block */
  int count;
  char names[2 * TV_EV_MAX_WHEELS + 3][32];
};

tvEvRoverParams tv_ev_rover_default(void) {
  tvEvRoverParams p;
  memset(&p, 0, sizeof p);
  p.n_wheels = 6;
  // a Curiosity-class wheel drive: 24 V class motor, 1:100 harmonic gearing
  p.motor = tv_ev_motor_default();
  p.motor.resistance_ohm = 0.6;
  p.motor.inductance_H = 2e-4;
  p.motor.k_e = p.motor.k_t = 0.03;
  p.motor.inertia_kg_m2 = 2e-5;
  p.motor.viscous_N_m_s = 1e-6;
  p.motor.coulomb_N_m = 0.002;
  p.motor.coulomb_speed_rad_s = 5.0;
  p.motor.current_max_A = 8.0;
  p.motor.voltage_max_V = 28.0;
  p.gear_ratio = 100.0;
  p.gear_efficiency = 0.7;
  p.gear_inertia_kg_m2 = 1e-6;
  p.gear_blend_power_W = 0.01;
  p.battery = tv_ev_battery_default();
  p.battery.n_series = 7;
  p.battery.n_parallel = 8;
  p.solar = tv_ev_solar_default();
  p.solar.area_m2 = 1.0;
  p.aux.base_W = 40.0;
  p.pi.kp_V_s_rad = 20.0;
  p.pi.ki_V_rad = 100.0;
  p.pi.voltage_max_V = 28.0;
  p.pi.feedforward = 1;
  p.soc0 = 0.9;
  return p;
}

int tv_ev_rover_validate(const tvEvRoverParams* p, const char* where, tvError* err) {
  char w[128];
  if (p->n_wheels < 1 || p->n_wheels > TV_EV_MAX_WHEELS)
    return tv_error_set(err, TV_ERR_INVALID, "%s.n_wheels: %d, expected 1 to %d", where,
                        p->n_wheels, TV_EV_MAX_WHEELS);
  snprintf(w, sizeof w, "%.100s.motor", where);
  if (tv_ev_motor_validate(&p->motor, w, err)) return TV_ERR_INVALID;
  snprintf(w, sizeof w, "%.100s.gear", where);
  if (tv_ev_check_positive(p->gear_ratio, w, "ratio", err) ||
      tv_ev_check_range(p->gear_efficiency, 1e-3, 1, w, "efficiency", err) ||
      tv_ev_check_nonneg(p->gear_inertia_kg_m2, w, "inertia_kg_m2", err) ||
      tv_ev_check_positive(p->gear_blend_power_W, w, "blend_power_W", err))
    return TV_ERR_INVALID;
  snprintf(w, sizeof w, "%.100s.battery", where);
  if (tv_ev_battery_validate(&p->battery, w, err)) return TV_ERR_INVALID;
  snprintf(w, sizeof w, "%.100s.solar", where);
  if (tv_ev_solar_validate(&p->solar, w, err)) return TV_ERR_INVALID;
  snprintf(w, sizeof w, "%.100s.aux", where);
  if (tv_ev_aux_validate(&p->aux, w, err)) return TV_ERR_INVALID;
  snprintf(w, sizeof w, "%.100s.wheel_controller", where);
  if (tv_ev_check_nonneg(p->pi.kp_V_s_rad, w, "kp_V_s_rad", err) ||
      tv_ev_check_nonneg(p->pi.ki_V_rad, w, "ki_V_rad", err) ||
      tv_ev_check_positive(p->pi.voltage_max_V, w, "voltage_max_V", err))
    return TV_ERR_INVALID;
  return tv_ev_check_range(p->soc0, 0, 1, where, "initial_soc", err);
}

tvEvRoverDrive* tv_ev_rover_create(const tvEvRoverParams* p, tvError* err) {
  if (tv_ev_rover_validate(p, "rover_drive", err)) return NULL;
  tvEvRoverDrive* d = calloc(1, sizeof *d);
  if (!d) {
    tv_error_set(err, TV_ERR_NOMEM, "rover_drive: out of memory");
    return NULL;
  }
  d->p = *p;
  d->n = p->n_wheels;
  d->has_i = p->motor.inductance_H > 0;
  int k = 0;
  d->i0 = k;
  if (d->has_i) k += d->n;
  d->z0 = k;
  k += d->n;
  d->soc = k++;
  d->vp = k;
  k += p->battery.rc_pairs;
  d->count = k;
  for (int w = 0; w < d->n; w++) {
    if (d->has_i) snprintf(d->names[d->i0 + w], sizeof d->names[0], "motor%d_current_A", w);
    snprintf(d->names[d->z0 + w], sizeof d->names[0], "pi%d_integral_rad", w);
  }
  snprintf(d->names[d->soc], sizeof d->names[0], "battery_soc");
  for (int j = 0; j < p->battery.rc_pairs; j++)
    snprintf(d->names[d->vp + j], sizeof d->names[0], "battery_vp%d_V", j + 1);
  return d;
}

void tv_ev_rover_destroy(tvEvRoverDrive* d) {
  free(d);
}

int tv_ev_rover_state_count(const tvEvRoverDrive* d) {
  return d->count;
}

const char* tv_ev_rover_state_name(const tvEvRoverDrive* d, int k) {
  return k >= 0 && k < d->count ? d->names[k] : NULL;
}

void tv_ev_rover_initial(const tvEvRoverDrive* d, double* y) {
  for (int k = 0; k < d->count; k++) y[k] = 0.0;
  y[d->soc] = d->p.soc0;
}

double tv_ev_rover_reflected_inertia(const tvEvRoverDrive* d) {
  double g = d->p.gear_ratio;
  return g * g * (d->p.motor.inertia_kg_m2 + d->p.gear_inertia_kg_m2);
}

int tv_ev_rover_rhs(const tvEvRoverDrive* d, double t, const double* y, tvEvWheelIO* io,
                    double* ydot, double* edot) {
  const tvEvRoverParams* p = &d->p;
  const tvEvMotorParams* m = &p->motor;
  double gr = p->gear_ratio, eta = p->gear_efficiency;
  tvEvBatteryState bs = {y[d->soc], {0, 0}};
  for (int j = 0; j < p->battery.rc_pairs; j++) bs.vp[j] = y[d->vp + j];
  // the voltage the converters can give: the battery's, behind R0, at most
  double vbus = tv_ev_battery_voltage(&p->battery, &bs, 0.0);
  double vmax = p->pi.voltage_max_V < vbus ? p->pi.voltage_max_V : vbus;
  if (vmax < 0) vmax = 0;
  tvEvWheelPiParams pi = p->pi;
  pi.voltage_max_V = vmax;
  double p_motors = 0, e[TV_EV_RE_COUNT];
  memset(e, 0, sizeof e);
  int n = io->n < d->n ? io->n : d->n;
  for (int w = 0; w < d->n; w++) {
    double ww = w < n ? io->wheel_speed[w] : 0.0, wc = w < n ? io->speed_command[w] : 0.0;
    double wm = gr * ww;
    // PI on the wheel's speed error, with the back-emf of the commanded speed fed forward
    double dz;
    double v = tv_ev_wheel_pi(&pi, wc - ww, y[d->z0 + w], m->k_e * gr * wc, &dz);
    double i;
    if (d->has_i) {
      i = y[d->i0 + w];
      ydot[d->i0 + w] = tv_ev_motor_current_rate(m, v, i, wm);
    } else {
      i = (v - m->k_e * wm) / m->resistance_ohm;
    }
    ydot[d->z0 + w] = dz;
    double tn = tv_ev_motor_shaft_torque(m, i, wm);
    // the gearbox loses power in the direction it flows
    double tw = gr * tn * tv_ev_efficiency_factor(eta, eta, tn * wm, p->gear_blend_power_W);
    tvEvMotorPower mp = tv_ev_motor_power(m, v, i, wm);
    p_motors += mp.electrical;
    io->wheel_torque[w] = tw;
    io->motor_current[w] = i;
    io->motor_voltage[w] = v;
    double pw = tw * ww;
    e[TV_EV_RE_COPPER] += mp.copper;
    e[TV_EV_RE_FRICTION] += mp.friction;
    e[TV_EV_RE_CONVERSION] += mp.conversion;
    e[TV_EV_RE_INDUCTANCE] += d->has_i ? m->inductance_H * i * ydot[d->i0 + w] : 0.0;
    e[TV_EV_RE_GEAR] += tn * wm - pw;
    e[TV_EV_RE_WHEEL] += pw;
    e[TV_EV_RE_WHEEL_REGEN] += pw < 0 ? -pw : 0.0;
    e[TV_EV_RE_REGEN] += mp.electrical < 0 ? -mp.electrical : 0.0;
  }
  double p_aux = tv_ev_aux_power(&p->aux, t);
  double p_sun = tv_ev_solar_power(&p->solar, t);
  // a full battery cannot take the array's surplus: the array is curtailed
  double pd, pc;
  tv_ev_battery_power_limits(&p->battery, &bs, &pd, &pc);
  double take = p_motors + p_aux + pc;
  if (p_sun > take) p_sun = take > 0 ? take : 0.0;
  double p_bus = p_motors + p_aux - p_sun, ib;
  if (tv_ev_battery_current_for_power(&p->battery, &bs, p_bus, &ib)) return 1;
  double dsoc, dvp[2];
  tv_ev_battery_rates(&p->battery, &bs, ib, &dsoc, dvp);
  ydot[d->soc] = dsoc;
  for (int j = 0; j < p->battery.rc_pairs; j++) ydot[d->vp + j] = dvp[j];
  tvEvBatteryFlow bf = tv_ev_battery_flow(&p->battery, &bs, ib);
  io->battery_voltage = bf.voltage;
  io->battery_current = ib;
  io->solar_power = p_sun;
  io->aux_power = p_aux;
  io->soc = bs.soc;
  if (edot) {
    e[TV_EV_RE_CHEM] = bf.power_chem;
    e[TV_EV_RE_BATT_LOSS] = bf.power_loss;
    e[TV_EV_RE_CP] = bf.power_cp;
    e[TV_EV_RE_AUX] = p_aux;
    e[TV_EV_RE_SOLAR] = p_sun;
    memcpy(edot, e, sizeof e);
  }
  for (int k = 0; k < d->count; k++)
    if (!isfinite(ydot[k])) return 1;
  return 0;
}
