/* ev_control.c: the drive controller of the proposal (feed-forward + PID), the motor/generator
 * mode logic, and the rover's per-wheel PI speed controllers. */
#include <math.h>

#include "ev_internal.h"

double tv_ev_drive_control(const tvEvDriveControlParams* p, const tvEvDriveControlState* s,
                           double v_des, double a_des, double grade, double v,
                           tvEvDriveControlState* rates) {
  double alpha = atan(grade);
  // model-based feed-forward: the force that gives the desired acceleration at the desired
  // speed against drag, rolling resistance and the grade
  double f_ff = p->equivalent_mass_kg * a_des +
                0.5 * p->air_density_kg_m3 * p->drag_area_m2 * v_des * fabs(v_des) +
                p->rolling_resistance * p->mass_kg * p->gravity_m_s2 * cos(alpha) *
                    tv_ev_smooth_sign(v_des, p->speed_deadband_m_s) +
                p->mass_kg * p->gravity_m_s2 * sin(alpha);
  // PID on the speed error; the derivative acts on a first-order filtered error
  double e = v_des - v;
  double de = (e - s->filtered) / p->derivative_filter_s;
  double f_fb = p->kp_N_s_m * e + p->ki_N_m * s->integral + p->kd_N_s2_m * de;
  rates->integral = e;
  rates->filtered = de;
  return p->wheel_radius_m * (f_ff + f_fb);
}

tvEvModeSplit tv_ev_mode_logic(double demand, double drive_max, double regen_max,
                               double brake_max) {
  tvEvModeSplit m = {TV_EV_MODE_COAST, 0.0, 0.0, 0};
  if (demand >= 0.0) {
    m.wheel_drive = demand < drive_max ? demand : drive_max;
    m.saturated = demand > drive_max;
    if (m.wheel_drive > 0.0) m.mode = TV_EV_MODE_MOTOR;
  } else {
    // braking: the generator first (it returns energy), the friction brakes for the rest
    m.wheel_drive = demand > -regen_max ? demand : -regen_max;
    double rest = demand - m.wheel_drive;
    m.wheel_brake = rest > -brake_max ? rest : -brake_max;
    m.saturated = rest < -brake_max;
    if (m.wheel_drive < 0.0) m.mode = TV_EV_MODE_REGEN;
  }
  return m;
}

double tv_ev_wheel_pi(const tvEvWheelPiParams* p, double e, double z, double v_ff, double* dz) {
  double v = p->kp_V_s_rad * e + p->ki_V_rad * z + (p->feedforward ? v_ff : 0.0);
  double vmax = p->voltage_max_V;
  *dz = e;
  if (v > vmax) {
    v = vmax;
    if (e > 0) *dz = 0.0;
  } else if (v < -vmax) {
    v = -vmax;
    if (e < 0) *dz = 0.0;
  }
  return v;
}
