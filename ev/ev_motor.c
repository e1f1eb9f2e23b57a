/* ev_motor.c: the brushed DC motor: armature circuit, torque, friction, losses. */
#include <math.h>

#include "ev_internal.h"

tvEvMotorParams tv_ev_motor_default(void) {
  tvEvMotorParams p = {
      .resistance_ohm = 1.0,
      .inductance_H = 1e-3,
      .k_e = 0.05,
      .k_t = 0.05,
      .inertia_kg_m2 = 1e-5,
      .viscous_N_m_s = 0.0,
      .coulomb_N_m = 0.0,
      .coulomb_speed_rad_s = 1.0,
      .current_max_A = INFINITY,
      .voltage_max_V = INFINITY,
      .regen_torque_max_N_m = INFINITY,
      .regen_power_max_W = INFINITY,
  };
  return p;
}

static int check_limit(double v, const char* where, const char* field, tvError* err) {
  // limits may be infinite (no limit) but must be positive
  if (!isnan(v) && v > 0.0) return TV_OK;
  return tv_error_set(err, TV_ERR_INVALID, "%s.%s: %g, expected > 0", where, field, v);
}

int tv_ev_motor_validate(const tvEvMotorParams* p, const char* where, tvError* err) {
  if (tv_ev_check_positive(p->resistance_ohm, where, "resistance_ohm", err) ||
      tv_ev_check_nonneg(p->inductance_H, where, "inductance_H", err) ||
      tv_ev_check_positive(p->k_e, where, "k_e_V_s_rad", err) ||
      tv_ev_check_positive(p->k_t, where, "k_t_N_m_A", err) ||
      tv_ev_check_nonneg(p->inertia_kg_m2, where, "inertia_kg_m2", err) ||
      tv_ev_check_nonneg(p->viscous_N_m_s, where, "viscous_friction_N_m_s_rad", err) ||
      tv_ev_check_nonneg(p->coulomb_N_m, where, "coulomb_friction_N_m", err) ||
      tv_ev_check_positive(p->coulomb_speed_rad_s, where, "coulomb_speed_rad_s", err) ||
      check_limit(p->current_max_A, where, "current_max_A", err) ||
      check_limit(p->voltage_max_V, where, "voltage_max_V", err) ||
      check_limit(p->regen_torque_max_N_m, where, "regen_torque_max_N_m", err) ||
      check_limit(p->regen_power_max_W, where, "regen_power_max_W", err))
    return TV_ERR_INVALID;
  return TV_OK;
}

double tv_ev_motor_friction(const tvEvMotorParams* p, double w) {
  // Coulomb friction through tanh: smooth at rest, so integrators do not chatter there
  return p->viscous_N_m_s * w + p->coulomb_N_m * tanh(w / p->coulomb_speed_rad_s);
}

double tv_ev_motor_current_rate(const tvEvMotorParams* p, double v, double i, double w) {
  return (v - p->resistance_ohm * i - p->k_e * w) / p->inductance_H;
}

double tv_ev_motor_shaft_torque(const tvEvMotorParams* p, double i, double w) {
  return p->k_t * i - tv_ev_motor_friction(p, w);
}

tvEvMotorPower tv_ev_motor_power(const tvEvMotorParams* p, double v, double i, double w) {
  tvEvMotorPower q;
  double f = tv_ev_motor_friction(p, w);
  q.electrical = v * i;
  q.copper = p->resistance_ohm * i * i;
  q.friction = f * w;
  q.conversion = (p->k_e - p->k_t) * i * w;
  q.mechanical = (p->k_t * i - f) * w;
  return q;
}

int tv_ev_motor_rhs(const tvEvMotorParams* p, double v, double J_load, double T_load,
                    const double y[2], double ydot[2]) {
  double w = y[1], i;
  if (p->inductance_H > 0.0) {
    i = y[0];
    ydot[0] = tv_ev_motor_current_rate(p, v, i, w);
  } else {
    // no inductance: the current is set by the voltage and the back-emf at once
    i = (v - p->k_e * w) / p->resistance_ohm;
    ydot[0] = 0.0;
  }
  double J = p->inertia_kg_m2 + J_load;
  if (!(J > 0.0)) return -1;
  ydot[1] = (tv_ev_motor_shaft_torque(p, i, w) - T_load) / J;
  return 0;
}
