/* ev_road.c: the proposal's series-hybrid road vehicle (section 3.1, figure 3.2) in the pitch
 * plane, following a drive cycle: chassis (x, z, pitch), front and rear axle each one Fiala
 * tyre on hard road with a relaxation length, aerodynamic drag, rolling resistance, grade;
 * the traction motor and transmission reflected to the wheels; battery, genset, auxiliary
 * loads, friction brakes and the drive controller. Every power flow is integrated as a
 * quadrature, so the energy balance of a run can be checked term by term. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "ev_internal.h"

/* state vector */
enum {
  S_X = 0, /* distance along the road, m */
  S_Z,     /* mass-centre height above the road, m */
  S_TH,    /* pitch about +y (ISO: positive nose down), rad */
  S_VX,    /* mass-centre velocity along the road, m/s */
  S_VZ,
  S_Q,  /* pitch rate, rad/s */
  S_WF, /* front axle spin, rad/s (absolute, > 0 rolling forward) */
  S_WR,
  S_KF, /* transient longitudinal slip of the front tyre */
  S_KR,
  S_I, /* motor current, A */
  S_SOC,
  S_VP1, /* polarisation voltages of a cell, V */
  S_VP2,
  S_INT,  /* speed-error integral, m */
  S_FILT, /* derivative filter, m/s */
  NS
};

/* quadratures: energy terms (J) and a few integrals for the summary */
enum {
  Q_CHEM = 0,
  Q_TERM,
  Q_BLOSS,
  Q_CP,
  Q_CU,
  Q_FRIC,
  Q_CONV,
  Q_IND,
  Q_GEAR,
  Q_WTRAC,
  Q_WREGEN,
  Q_BRAKE,
  Q_REGEN_E,
  Q_TRAC_E,
  Q_AUX,
  Q_GEN,
  Q_FUEL,
  Q_GLOSS,
  Q_AERO,
  Q_RR,
  Q_SLIP,
  Q_TZ,
  Q_GRAV,
  Q_ERR2,
  Q_LIMIT,
  NQ
};

typedef struct Road {
  const tvEvRoadParams* p;
  const tvEvRoadScenario* sc;
  tvEvDriveControlParams ctl; /* gains of p with the feed-forward model of the current gear */
  int gear, genset_on;
  double share_f, share_r;
} Road;

/* every quantity of one evaluation, for the samples */
typedef struct Eval {
  double v_des, a_des, grade, demand, drive, brake, w_out, w_m, t_net, t_out, v_m, i;
  double p_m, p_bus, i_b, v_b, p_aux, p_gen, fx[2], fz[2], kappa[2], mode, sat;
} Eval;

tvEvRoadParams tv_ev_road_default(void) {
  tvEvRoadParams p;
  memset(&p, 0, sizeof p);
  snprintf(p.name, sizeof p.name, "series hybrid");
  p.mass_kg = 1600.0;
  p.pitch_inertia_kg_m2 = 2500.0;
  p.cg_to_front_m = 1.15;
  p.cg_to_rear_m = 1.55;
  p.cg_height_m = 0.55;
  tvEvTyreParams t = {
      .radius_m = 0.31,
      .spin_inertia_kg_m2 = 1.8,
      .vertical_stiffness_N_m = 4.0e5,
      .vertical_damping_N_s_m = 4000.0,
      .slip_stiffness_N = 1.6e5,
      .friction_static = 0.9,
      .friction_sliding = 0.8,
      .relaxation_length_m = 0.3,
      .longitudinal_damping_N_s_m = 3000.0,
      .rolling_resistance = 0.009,
  };
  p.front = p.rear = t;
  p.drag_coefficient = 0.30;
  p.frontal_area_m2 = 2.2;
  p.air_density_kg_m3 = 1.2;
  p.drag_height_m = 0.55;
  p.gravity_m_s2 = 9.81;
  p.motor = tv_ev_motor_default();
  p.motor.resistance_ohm = 0.03;
  p.motor.inductance_H = 5e-4;
  p.motor.k_e = p.motor.k_t = 0.5;
  p.motor.inertia_kg_m2 = 0.05;
  p.motor.viscous_N_m_s = 0.002;
  p.motor.coulomb_N_m = 0.3;
  p.motor.coulomb_speed_rad_s = 1.0;
  p.motor.current_max_A = 300.0;
  p.motor.voltage_max_V = 400.0;
  p.motor.regen_torque_max_N_m = 150.0;
  p.motor.regen_power_max_W = 50000.0;
  p.current_gain_ohm = 1.0;
  p.gearbox = tv_ev_gearbox_default();
  p.gearbox.gears = 2;
  p.gearbox.ratio[0] = 9.0;
  p.gearbox.ratio[1] = 5.5;
  p.gearbox.efficiency_forward[0] = p.gearbox.efficiency_forward[1] = 0.96;
  p.gearbox.efficiency_reverse[0] = p.gearbox.efficiency_reverse[1] = 0.95;
  p.gearbox.inertia_kg_m2 = 0.01;
  p.gearbox.upshift_speed_m_s = 14.0;
  p.gearbox.downshift_speed_m_s = 11.0;
  p.gearbox.layout = TV_EV_FWD;
  p.battery = tv_ev_battery_default();
  p.battery.capacity_Ah = 2.5;
  p.battery.r0_ohm = 0.015;
  p.battery.rc_pairs = 1;
  p.battery.rp_ohm[0] = 0.01;
  p.battery.cp_F[0] = 3000.0;
  p.battery.n_series = 96;
  p.battery.n_parallel = 12;
  p.battery.soc_min = 0.1;
  p.battery.soc_max = 0.95;
  p.battery.current_discharge_max_A = 400.0;
  p.battery.current_charge_max_A = 250.0;
  p.battery.voltage_min_V = 96 * 2.9;
  p.battery.voltage_max_V = 96 * 4.2;
  p.has_genset = 1;
  p.genset = tv_ev_genset_default();
  p.aux.base_W = 500.0;
  p.brake_torque_max_N_m = 6000.0;
  p.brake_front_share = 0.65;
  p.brake_speed_m_s = 0.05;
  p.regen_fade_speed_m_s = 2.0;
  p.control.kp_N_s_m = 4000.0;
  p.control.ki_N_m = 2000.0;
  p.control.kd_N_s2_m = 0.0;
  p.control.derivative_filter_s = 0.05;
  p.control.speed_deadband_m_s = 0.1;
  tv_ev_road_feedforward(&p, 0);
  return p;
}

static int check_tyre(const tvEvTyreParams* t, const char* where, tvError* err) {
  if (tv_ev_check_positive(t->radius_m, where, "radius_m", err) ||
      tv_ev_check_positive(t->spin_inertia_kg_m2, where, "spin_inertia_kg_m2", err) ||
      tv_ev_check_positive(t->vertical_stiffness_N_m, where, "vertical_stiffness_N_m", err) ||
      tv_ev_check_nonneg(t->vertical_damping_N_s_m, where, "vertical_damping_N_s_m", err) ||
      tv_ev_check_positive(t->slip_stiffness_N, where, "slip_stiffness_N", err) ||
      tv_ev_check_range(t->friction_static, 0.01, 3, where, "friction_static", err) ||
      tv_ev_check_range(t->friction_sliding, 0.01, 3, where, "friction_sliding", err) ||
      tv_ev_check_positive(t->relaxation_length_m, where, "relaxation_length_m", err) ||
      tv_ev_check_nonneg(t->longitudinal_damping_N_s_m, where, "longitudinal_damping_N_s_m", err) ||
      tv_ev_check_range(t->rolling_resistance, 0, 0.5, where, "rolling_resistance", err))
    return TV_ERR_INVALID;
  return TV_OK;
}

int tv_ev_road_validate(const tvEvRoadParams* p, tvError* err) {
  const char* w = "vehicle";
  if (tv_ev_check_positive(p->mass_kg, w, "mass_kg", err) ||
      tv_ev_check_positive(p->pitch_inertia_kg_m2, w, "pitch_inertia_kg_m2", err) ||
      tv_ev_check_positive(p->cg_to_front_m, w, "cg_to_front_axle_m", err) ||
      tv_ev_check_positive(p->cg_to_rear_m, w, "cg_to_rear_axle_m", err) ||
      tv_ev_check_positive(p->cg_height_m, w, "cg_height_m", err) ||
      tv_ev_check_positive(p->gravity_m_s2, w, "gravity_m_s2", err) ||
      check_tyre(&p->front, "tyres.front", err) || check_tyre(&p->rear, "tyres.rear", err) ||
      tv_ev_check_nonneg(p->drag_coefficient, "aero", "drag_coefficient", err) ||
      tv_ev_check_nonneg(p->frontal_area_m2, "aero", "frontal_area_m2", err) ||
      tv_ev_check_nonneg(p->air_density_kg_m3, "aero", "air_density_kg_m3", err) ||
      tv_ev_motor_validate(&p->motor, "motor", err) ||
      tv_ev_gearbox_validate(&p->gearbox, "transmission", err) ||
      tv_ev_battery_validate(&p->battery, "battery", err) ||
      (p->has_genset && tv_ev_genset_validate(&p->genset, "genset", err)) ||
      tv_ev_aux_validate(&p->aux, "aux", err) ||
      tv_ev_check_nonneg(p->brake_torque_max_N_m, "brakes", "max_torque_N_m", err) ||
      tv_ev_check_range(p->brake_front_share, 0, 1, "brakes", "front_share", err) ||
      tv_ev_check_positive(p->brake_speed_m_s, "brakes", "fade_speed_m_s", err) ||
      tv_ev_check_positive(p->current_gain_ohm, "controller", "current_gain_ohm", err) ||
      tv_ev_check_nonneg(p->regen_fade_speed_m_s, "controller", "regen_fade_speed_m_s", err) ||
      tv_ev_check_nonneg(p->control.kp_N_s_m, "controller", "kp_N_s_m", err) ||
      tv_ev_check_nonneg(p->control.ki_N_m, "controller", "ki_N_m", err) ||
      tv_ev_check_nonneg(p->control.kd_N_s2_m, "controller", "kd_N_s2_m", err) ||
      tv_ev_check_positive(p->control.derivative_filter_s, "controller", "derivative_filter_s",
                           err) ||
      tv_ev_check_positive(p->control.speed_deadband_m_s, "controller", "speed_deadband_m_s", err))
    return TV_ERR_INVALID;
  if (!(p->motor.inductance_H > 0))
    return tv_error_set(err, TV_ERR_INVALID,
                        "motor.inductance_H: %g, expected > 0 in the road vehicle",
                        p->motor.inductance_H);
  if (p->cg_height_m <= p->front.radius_m * 0.5 || p->cg_height_m <= p->rear.radius_m * 0.5)
    return tv_error_set(err, TV_ERR_INVALID,
                        "vehicle.cg_height_m: %g, expected above half the wheel radius",
                        p->cg_height_m);
  return TV_OK;
}

/* loaded radius at the static load of each axle */
static void static_radii(const tvEvRoadParams* p, double* rf, double* rr) {
  double L = p->cg_to_front_m + p->cg_to_rear_m, W = p->mass_kg * p->gravity_m_s2;
  *rf = p->front.radius_m - W * p->cg_to_rear_m / L / p->front.vertical_stiffness_N_m;
  *rr = p->rear.radius_m - W * p->cg_to_front_m / L / p->rear.vertical_stiffness_N_m;
}

static double reflected(const tvEvRoadParams* p, int gear) {
  return tv_ev_gearbox_reflected_inertia(&p->gearbox, gear,
                                         p->motor.inertia_kg_m2 + p->gearbox.inertia_kg_m2);
}

void tv_ev_road_feedforward(tvEvRoadParams* p, int gear) {
  double rf, rr, sf, sr;
  static_radii(p, &rf, &rr);
  tv_ev_gearbox_split(&p->gearbox, &sf, &sr);
  // kinetic energy at speed v without slip: translation, wheel spin and the motor turning
  // with the output shaft, written as (1/2) m_eq v^2
  double k = sf / rf + sr / rr;
  p->control.mass_kg = p->mass_kg;
  p->control.equivalent_mass_kg = p->mass_kg + p->front.spin_inertia_kg_m2 / (rf * rf) +
                                  p->rear.spin_inertia_kg_m2 / (rr * rr) +
                                  reflected(p, gear) * k * k;
  p->control.wheel_radius_m = 1.0 / k;
  p->control.drag_area_m2 = p->drag_coefficient * p->frontal_area_m2;
  p->control.air_density_kg_m3 = p->air_density_kg_m3;
  p->control.rolling_resistance = 0.5 * (p->front.rolling_resistance + p->rear.rolling_resistance);
  p->control.gravity_m_s2 = p->gravity_m_s2;
}

/* Fiala longitudinal force (the form of MSC Adams' Fiala tyre): linear up to the critical
 * slip, then saturating towards mu Fz; mu falls linearly from static to sliding with |slip|. */
static double fiala(const tvEvTyreParams* t, double kappa, double fz) {
  if (fz <= 0.0) return 0.0;
  double a = fabs(kappa), s = a < 1.0 ? a : 1.0;
  double mu = t->friction_static - (t->friction_static - t->friction_sliding) * s;
  double c = t->slip_stiffness_N, crit = mu * fz / (2.0 * c);
  if (a <= crit) return c * kappa;
  double f = mu * fz - mu * fz * mu * fz / (4.0 * a * c);
  return kappa > 0 ? f : -f;
}

/* The right-hand side: ydot (may be NULL), the quadrature rates q (may be NULL) and every
 * intermediate in ev (may be NULL). Returns 0 or 1 (the battery cannot give the power). */
static int road_eval(const Road* r, double t, const double* y, double* ydot, double* q, Eval* ev) {
  const tvEvRoadParams* p = r->p;
  const tvEvTyreParams* ty[2] = {&p->front, &p->rear};
  Eval e;
  memset(&e, 0, sizeof e);
  double M = p->mass_kg, g = p->gravity_m_s2;
  double grade = tv_ev_grade_eval(&r->sc->grade, y[S_X]);
  double alpha = atan(grade), sa = sin(alpha), ca = cos(alpha);
  double th = y[S_TH], ct = cos(th), st = sin(th);
  double vx = y[S_VX], vz = y[S_VZ], qr = y[S_Q];
  double w[2] = {y[S_WF], y[S_WR]};
  // axles: body coordinates (x forward, z up from the mass centre), rotated into the road frame
  double xb[2] = {p->cg_to_front_m, -p->cg_to_rear_m};
  double zb[2] = {-(p->cg_height_m - p->front.radius_m), -(p->cg_height_m - p->rear.radius_m)};
  double rx[2], rz[2], vX[2], fx[2], fz[2], mrr[2], rl[2], kd[2];
  double p_slip = 0, p_tz = 0, p_rr = 0;
  for (int k = 0; k < 2; k++) {
    rx[k] = ct * xb[k] + st * zb[k];
    rz[k] = -st * xb[k] + ct * zb[k];
    double Z = y[S_Z] + rz[k];
    vX[k] = vx + qr * rz[k];
    double vZ = vz - qr * rx[k];
    double delta = ty[k]->radius_m - Z;
    // radial spring-damper; a tyre pulls nothing
    double f = delta > 0
                   ? ty[k]->vertical_stiffness_N_m * delta - ty[k]->vertical_damping_N_s_m * vZ
                   : 0.0;
    fz[k] = f > 0 ? f : 0.0;
    rl[k] = ty[k]->radius_m - (delta > 0 ? delta : 0.0);
    // transient slip with the relaxation length: sigma dk/dt + |v| k = r w - v; below walking
    // pace |v| is kept from vanishing (sqrt(v^2 + 0.5^2)), else the tyre's longitudinal spring
    // would ring undamped against the wheel while the vehicle stands
    double vs = vX[k] - rl[k] * w[k];
    double kap = y[S_KF + k];
    kd[k] = (-vs - sqrt(vX[k] * vX[k] + 0.25) * kap) / ty[k]->relaxation_length_m;
    // the carcass's longitudinal damping acts on its deflection rate sigma dk/dt: no effect in
    // steady rolling, but it damps the wheel's spin against the tyre's longitudinal spring,
    // a mode the relaxation-length model alone leaves ringing at town speeds
    fx[k] = fiala(ty[k], kap, fz[k]) +
            ty[k]->longitudinal_damping_N_s_m * ty[k]->relaxation_length_m * kd[k];
    // rolling resistance: a moment against the spin, faded in at walking pace
    mrr[k] = ty[k]->rolling_resistance * rl[k] * fz[k] * tanh(w[k] * rl[k] / 0.1);
    p_slip += -fx[k] * vs;
    p_tz += fz[k] * (-vZ);
    p_rr += mrr[k] * w[k];
    e.fx[k] = fx[k];
    e.fz[k] = fz[k];
    e.kappa[k] = kap;
  }
  // aerodynamic drag at its height above the road
  double raz = ct * (p->drag_height_m - p->cg_height_m),
         rax = st * (p->drag_height_m - p->cg_height_m);
  double va = vx + qr * raz;
  double drag =
      -0.5 * p->air_density_kg_m3 * p->drag_coefficient * p->frontal_area_m2 * va * fabs(va);
  (void)rax;
  // drivetrain kinematics: output shaft from the wheels' spin relative to the body
  double sh[2] = {r->share_f, r->share_r};
  double wrel[2] = {w[0] - qr, w[1] - qr};
  double wout = sh[0] * wrel[0] + sh[1] * wrel[1];
  int gear = r->gear;
  double ratio = p->gearbox.ratio[gear];
  double wm = ratio * wout;
  // battery and genset now
  tvEvBatteryState bs = {y[S_SOC], {y[S_VP1], y[S_VP2]}};
  double p_aux = tv_ev_aux_power(&p->aux, t);
  double pd_max, pc_max;
  tv_ev_battery_power_limits(&p->battery, &bs, &pd_max, &pc_max);
  double e_batt = tv_ev_battery_voltage(&p->battery, &bs, 0.0);
  // the drive controller: wheel torque demand
  tv_ev_cycle_eval(r->sc->cycle, t, &e.v_des, &e.a_des);
  e.grade = grade;
  tvEvDriveControlState cs = {y[S_INT], y[S_FILT]}, crate;
  double demand = tv_ev_drive_control(&r->ctl, &cs, e.v_des, e.a_des, grade, vx, &crate);
  // what the motor can give now: current, voltage and power limits
  const tvEvMotorParams* m = &p->motor;
  double fr = tv_ev_motor_friction(m, wm);
  double vlim = m->voltage_max_V < e_batt ? m->voltage_max_V : e_batt;
  double ilim = m->current_max_A, iv = (vlim - m->k_e * fabs(wm)) / m->resistance_ohm;
  if (iv < ilim) ilim = iv;
  if (ilim < 0) ilim = 0;
  double aw = fabs(wout) > 1.0 ? fabs(wout) : 1.0;
  double drive_max = tv_ev_gearbox_output_torque(&p->gearbox, gear, m->k_t * ilim - fr, 1.0, NULL);
  // the genset follows the load when on: up to its maximum it adds to what the motor may draw
  int gen_on = p->has_genset && r->genset_on;
  double p_gen_max = gen_on ? tv_ev_genset_power_max(&p->genset) : 0.0;
  double p_avail = pd_max + p_gen_max - p_aux;
  if (p_avail < 0) p_avail = 0;
  double drive_pow = p->gearbox.efficiency_forward[gear] * p_avail / aw;
  if (drive_pow < drive_max) drive_max = drive_pow;
  if (drive_max < 0) drive_max = 0;
  // what the generator can take: torque, power and the battery's charge limit, faded out
  // at low speed where little energy is left to recover
  double aw_m = fabs(wm) > 1.0 ? fabs(wm) : 1.0;
  double tg = m->regen_torque_max_N_m, tp = m->regen_power_max_W / aw_m;
  // with a genset, the top of its SOC band is the top of the battery's window for
  // regeneration too: the charge allowed fades to nothing at soc_off, so the SOC cannot pass it
  double top = 1.0;
  if (p->has_genset) {
    top = (p->genset.soc_off - y[S_SOC]) / 0.005;
    top = top < 0 ? 0 : top > 1 ? 1 : top;
  }
  double p_gen_min = gen_on ? p->genset.power_W : 0.0;
  double tb = (pc_max * top + p_aux - p_gen_min) / aw_m, ti = m->k_t * m->current_max_A;
  if (tp < tg) tg = tp;
  if (tb < tg) tg = tb;
  if (ti < tg) tg = ti;
  if (tg < 0) tg = 0;
  double fade = p->regen_fade_speed_m_s > 0 ? fabs(vx) / p->regen_fade_speed_m_s : 1.0;
  if (fade > 1) fade = 1;
  double regen_max = ratio * tg / p->gearbox.efficiency_reverse[gear] * fade;
  tvEvModeSplit ms = tv_ev_mode_logic(demand, drive_max, regen_max, p->brake_torque_max_N_m);
  // the motor's torque command through the inverse gearbox, then its current command
  double t_net_cmd = tv_ev_gearbox_input_torque(&p->gearbox, gear, ms.wheel_drive, wout);
  double i_cmd = (t_net_cmd + fr) / m->k_t;
  if (i_cmd > m->current_max_A) i_cmd = m->current_max_A;
  if (i_cmd < -m->current_max_A) i_cmd = -m->current_max_A;
  // current loop: feed-forward of R i and the back-emf, proportional on the current error
  double i = y[S_I];
  double vm = m->resistance_ohm * i_cmd + m->k_e * wm + p->current_gain_ohm * (i_cmd - i);
  if (vm > vlim) vm = vlim;
  if (vm < -vlim) vm = -vlim;
  double di = tv_ev_motor_current_rate(m, vm, i, wm);
  // motor torque through the gearbox to the output shaft
  double t_net = m->k_t * i - fr, g_loss;
  double t_out = tv_ev_gearbox_output_torque(&p->gearbox, gear, t_net, wm, &g_loss);
  // friction brakes, each axle's share, opposing its spin and fading out at rest
  double tbrk[2], p_brk = 0;
  double bsh[2] = {p->brake_front_share, 1.0 - p->brake_front_share};
  for (int k = 0; k < 2; k++) {
    tbrk[k] = ms.wheel_brake * bsh[k] * tanh(wrel[k] * rl[k] / p->brake_speed_m_s);
    p_brk += -tbrk[k] * wrel[k];
  }
  // the bus: motor, auxiliaries and genset; the battery supplies the rest
  double p_m = vm * i;
  // genset: off, or its rated power, more when the load asks for more (power follower)
  double p_gen = p->has_genset ? tv_ev_genset_output(&p->genset, r->genset_on, p_m + p_aux) : 0.0;
  double p_bus = p_m + p_aux - p_gen, ib;
  if (tv_ev_battery_current_for_power(&p->battery, &bs, p_bus, &ib)) return 1;
  tvEvBatteryFlow bf = tv_ev_battery_flow(&p->battery, &bs, ib);
  double dsoc, dvp[2];
  tv_ev_battery_rates(&p->battery, &bs, ib, &dsoc, dvp);
  // the genset's output lags its command
  double fuel = 0, gloss = 0;
  if (p->has_genset) tv_ev_genset_operate(&p->genset, p_gen, NULL, &fuel, &gloss);
  // equations of motion: translation, then pitch and the two spins with the motor inertia
  // coupling them through the output shaft (mass matrix D + J g g^T, solved exactly)
  double Fx = fx[0] + fx[1] + drag - M * g * sa;
  double Fz = fz[0] + fz[1] - M * g * ca;
  double Qv[3], D[3], gv[3] = {-(sh[0] + sh[1]), sh[0], sh[1]};
  Qv[0] = rz[0] * fx[0] - rx[0] * fz[0] + rz[1] * fx[1] - rx[1] * fz[1] + raz * drag;
  Qv[1] = -rl[0] * fx[0] - mrr[0];
  Qv[2] = -rl[1] * fx[1] - mrr[1];
  for (int k = 0; k < 3; k++) Qv[k] += t_out * gv[k];
  Qv[0] -= tbrk[0] + tbrk[1];
  Qv[1] += tbrk[0];
  Qv[2] += tbrk[1];
  D[0] = p->pitch_inertia_kg_m2;
  D[1] = p->front.spin_inertia_kg_m2;
  D[2] = p->rear.spin_inertia_kg_m2;
  double J = reflected(p, gear);
  double dq = 0, dg = 0;
  for (int k = 0; k < 3; k++) {
    dq += gv[k] * Qv[k] / D[k];
    dg += gv[k] * gv[k] / D[k];
  }
  double acc[3], c = J * dq / (1.0 + J * dg);
  for (int k = 0; k < 3; k++) acc[k] = (Qv[k] - c * gv[k]) / D[k];
  // conditional integration: no wind-up while the demand cannot be met
  double err_v = e.v_des - vx;
  if (ms.saturated && ((demand > 0 && err_v > 0) || (demand < 0 && err_v < 0)))
    crate.integral = 0.0;
  if (ydot) {
    ydot[S_X] = vx;
    ydot[S_Z] = vz;
    ydot[S_TH] = qr;
    ydot[S_VX] = Fx / M;
    ydot[S_VZ] = Fz / M;
    ydot[S_Q] = acc[0];
    ydot[S_WF] = acc[1];
    ydot[S_WR] = acc[2];
    ydot[S_KF] = kd[0];
    ydot[S_KR] = kd[1];
    ydot[S_I] = di;
    ydot[S_SOC] = dsoc;
    ydot[S_VP1] = dvp[0];
    ydot[S_VP2] = dvp[1];
    ydot[S_INT] = crate.integral;
    ydot[S_FILT] = crate.filtered;
  }
  if (q) {
    tvEvMotorPower mp = tv_ev_motor_power(m, vm, i, wm);
    double pw = t_out * wout;
    q[Q_CHEM] = bf.power_chem;
    q[Q_TERM] = bf.voltage * ib;
    q[Q_BLOSS] = bf.power_loss;
    q[Q_CP] = bf.power_cp;
    q[Q_CU] = mp.copper;
    q[Q_FRIC] = mp.friction;
    q[Q_CONV] = mp.conversion;
    q[Q_IND] = m->inductance_H * i * di;
    q[Q_GEAR] = g_loss;
    q[Q_WTRAC] = pw > 0 ? pw : 0.0;
    q[Q_WREGEN] = pw < 0 ? -pw : 0.0;
    q[Q_BRAKE] = p_brk;
    q[Q_REGEN_E] = p_m < 0 ? -p_m : 0.0;
    q[Q_TRAC_E] = p_m > 0 ? p_m : 0.0;
    q[Q_AUX] = p_aux;
    q[Q_GEN] = p_gen;
    q[Q_FUEL] = fuel;
    q[Q_GLOSS] = gloss;
    q[Q_AERO] = -drag * va;
    q[Q_RR] = p_rr;
    q[Q_SLIP] = p_slip;
    q[Q_TZ] = p_tz;
    q[Q_GRAV] = M * g * (sa * vx + ca * vz);
    q[Q_ERR2] = err_v * err_v;
    q[Q_LIMIT] = ms.saturated ? 1.0 : 0.0;
  }
  if (ev) {
    e.demand = demand;
    e.drive = ms.wheel_drive;
    e.brake = ms.wheel_brake;
    e.w_out = wout;
    e.w_m = wm;
    e.t_net = t_net;
    e.t_out = t_out;
    e.v_m = vm;
    e.i = i;
    e.p_m = p_m;
    e.p_bus = p_bus;
    e.i_b = ib;
    e.v_b = bf.voltage;
    e.p_aux = p_aux;
    e.p_gen = p_gen;
    e.mode = ms.mode;
    e.sat = ms.saturated;
    *ev = e;
  }
  for (int k = 0; ydot && k < NS; k++)
    if (!isfinite(ydot[k])) return 1;
  return 0;
}

/* states and quadratures in one pass: the rates of the quadratures follow the states' */
static int rhs_cb(double t, const double* y, double* ydot, void* user) {
  return road_eval(user, t, y, ydot, ydot + NS, NULL);
}

/* events: the gear shift speeds and the genset's SOC thresholds */
static int root_cb(double t, const double* y, double* gout, void* user) {
  (void)t;
  const Road* r = user;
  const tvEvRoadParams* p = r->p;
  gout[0] = p->gearbox.gears == 2 ? y[S_VX] - (r->gear == 0 ? p->gearbox.upshift_speed_m_s
                                                            : p->gearbox.downshift_speed_m_s)
                                  : 1.0;
  gout[1] = p->has_genset ? y[S_SOC] - tv_ev_genset_threshold(&p->genset, r->genset_on) : 1.0;
  return 0;
}

/* kinetic energy of the vehicle, wheels and reflected inertias */
static double kinetic(const Road* r, const double* y) {
  const tvEvRoadParams* p = r->p;
  double wout = r->share_f * (y[S_WF] - y[S_Q]) + r->share_r * (y[S_WR] - y[S_Q]);
  return 0.5 * p->mass_kg * (y[S_VX] * y[S_VX] + y[S_VZ] * y[S_VZ]) +
         0.5 * p->pitch_inertia_kg_m2 * y[S_Q] * y[S_Q] +
         0.5 * p->front.spin_inertia_kg_m2 * y[S_WF] * y[S_WF] +
         0.5 * p->rear.spin_inertia_kg_m2 * y[S_WR] * y[S_WR] +
         0.5 * reflected(p, r->gear) * wout * wout;
}

/* static equilibrium on the tyres at the start: Newton on height and pitch */
static void settle(const Road* r, double t0, double* y) {
  for (int it = 0; it < 30; it++) {
    double f0[NS], f1[NS], f2[NS], y1[NS];
    if (road_eval(r, t0, y, f0, NULL, NULL)) return;
    memcpy(y1, y, sizeof y1);
    y1[S_Z] += 1e-7;
    road_eval(r, t0, y1, f1, NULL, NULL);
    memcpy(y1, y, sizeof y1);
    y1[S_TH] += 1e-7;
    road_eval(r, t0, y1, f2, NULL, NULL);
    // residuals: vertical acceleration and pitch acceleration
    double a11 = (f1[S_VZ] - f0[S_VZ]) / 1e-7, a12 = (f2[S_VZ] - f0[S_VZ]) / 1e-7;
    double a21 = (f1[S_Q] - f0[S_Q]) / 1e-7, a22 = (f2[S_Q] - f0[S_Q]) / 1e-7;
    double det = a11 * a22 - a12 * a21;
    if (det == 0) return;
    double dz = (-f0[S_VZ] * a22 + f0[S_Q] * a12) / det;
    double dth = (-f0[S_Q] * a11 + f0[S_VZ] * a21) / det;
    y[S_Z] += dz;
    y[S_TH] += dth;
    if (fabs(dz) < 1e-13 && fabs(dth) < 1e-13) return;
  }
}

static void fill_sample(const Road* r, double t, const double* y, const double* qsum,
                        tvEvRoadSample* s) {
  Eval e;
  road_eval(r, t, y, NULL, NULL, &e);
  memset(s, 0, sizeof *s);
  s->t = t;
  s->v_des = e.v_des;
  s->v = y[S_VX];
  s->a_des = e.a_des;
  s->distance = y[S_X];
  s->distance_des = tv_ev_cycle_distance(r->sc->cycle, t);
  s->grade = e.grade;
  s->gear = r->gear + 1;
  s->mode = (int)e.mode;
  s->genset_on = r->genset_on;
  s->pitch_rad = y[S_TH];
  s->height_m = y[S_Z];
  s->slip_front = e.kappa[0];
  s->slip_rear = e.kappa[1];
  s->fz_front_N = e.fz[0];
  s->fz_rear_N = e.fz[1];
  s->wheel_demand_N_m = e.demand;
  s->wheel_drive_N_m = e.t_out;
  s->wheel_brake_N_m = e.brake;
  s->motor_speed_rad_s = e.w_m;
  s->motor_torque_N_m = e.t_net;
  s->motor_current_A = e.i;
  s->motor_voltage_V = e.v_m;
  s->battery_voltage_V = e.v_b;
  s->battery_current_A = e.i_b;
  s->battery_power_W = e.p_bus;
  s->soc = y[S_SOC];
  s->genset_power_W = e.p_gen;
  s->fuel_kg = qsum[Q_FUEL];
  s->aux_power_W = e.p_aux;
  s->energy_out_J = qsum[Q_CHEM];
  s->energy_traction_J = qsum[Q_TRAC_E];
  s->energy_regen_J = qsum[Q_REGEN_E];
}

int tv_ev_road_run(const tvEvRoadParams* p, const tvEvRoadScenario* sc, tvEvRoadSampleFn fn,
                   void* user, tvEvRoadSummary* out, tvError* err) {
  double wall0 = tv_now();
  int rc = tv_ev_road_validate(p, err);
  if (rc) return rc;
  if (!sc->cycle) return tv_error_set(err, TV_ERR_INVALID, "drive: no cycle");
  if (!(sc->soc0 >= 0 && sc->soc0 <= 1))
    return tv_error_set(err, TV_ERR_INVALID, "drive: initial SOC %g, expected 0 to 1", sc->soc0);
  if (!(sc->output_dt_s > 0) || !(sc->rtol > 0))
    return tv_error_set(err, TV_ERR_INVALID, "drive: output step %g s and rtol %g, expected > 0",
                        sc->output_dt_s, sc->rtol);
  Road r;
  memset(&r, 0, sizeof r);
  r.p = p;
  r.sc = sc;
  tv_ev_gearbox_split(&p->gearbox, &r.share_f, &r.share_r);
  const tvEvCycle* cy = sc->cycle;
  double t0 = cy->t[0], t_end = cy->t[cy->n - 1] + sc->extra_time_s;
  // initial state: at the cycle's first speed, rolling without slip, settled on the tyres
  double y[NS];
  memset(y, 0, sizeof y);
  double v0, a0, rf, rr;
  tv_ev_cycle_eval(cy, t0, &v0, &a0);
  static_radii(p, &rf, &rr);
  y[S_Z] = p->cg_height_m - 0.5 * (p->front.radius_m - rf + p->rear.radius_m - rr);
  y[S_VX] = v0;
  y[S_WF] = v0 / rf;
  y[S_WR] = v0 / rr;
  y[S_SOC] = sc->soc0;
  r.gear = tv_ev_gearbox_shift(&p->gearbox, 0, v0);
  r.genset_on = p->has_genset ? tv_ev_genset_logic(&p->genset, sc->genset_on0, sc->soc0) : 0;
  tvEvRoadParams pf = *p;
  tv_ev_road_feedforward(&pf, r.gear);
  r.ctl = pf.control;
  settle(&r, t0, y);
  // absolute tolerances per state, from the sizes each one takes
  double atol[NS] = {1e-4, 1e-7, 1e-8, 1e-6, 1e-6, 1e-6, 1e-5, 1e-5,
                     1e-8, 1e-8, 1e-3, 1e-9, 1e-6, 1e-6, 1e-6, 1e-6};
  tvEvOdeOptions o = {.rtol = sc->rtol,
                      .atol = atol,
                      .nquad = NQ,
                      .quad = NULL,
                      .nroots = 2,
                      .roots = root_cb,
                      .max_step = 0.5,
                      .max_steps = 200000};
  tvEvOde* ode = tv_ev_ode_create(NS, rhs_cb, &r, &o, t0, y, err);
  if (!ode) return err ? err->code : TV_ERR_NUMERIC;
  tvEvRoadSummary S;
  memset(&S, 0, sizeof S);
  S.soc_start = S.soc_min = S.soc_max = sc->soc0;
  S.min_battery_voltage = INFINITY;
  S.peak_cycle_speed = tv_ev_cycle_peak_speed(cy);
  double ke0 = kinetic(&r, y), shift_loss = 0, qs[NQ];
  memset(qs, 0, sizeof qs);
  long n_out = (long)floor((t_end - t0) / sc->output_dt_s + 1e-9);
  double t = t0;
  tvEvRoadSample smp;
  for (long k = 0; k <= n_out && rc == 0;) {
    double tout = t0 + k * sc->output_dt_s;
    if (tout > t_end) tout = t_end;
    if (tout > t) {
      // never step over a kink of the desired speed (linear cycles) or an auxiliary switch
      double tstop = t_end;
      if (cy->interp == TV_EV_INTERP_LINEAR) {
        int j = tv_ev_interval(cy->t, cy->n, t);
        while (j < cy->n - 1 && cy->t[j] <= t + 1e-12) j++;
        if (j < cy->n && cy->t[j] < tstop) tstop = cy->t[j];
      }
      double ta = tv_ev_aux_next_change(&p->aux, t);
      if (ta < tstop) tstop = ta;
      int which = 0;
      int a = tv_ev_ode_advance(ode, tout, tstop, &t, y, &which, err);
      if (a < 0) {
        rc = a;
        break;
      }
      // a stop time reached: the desired speed has a kink there, so restart the integrator
      int at_stop = tstop < t_end && fabs(t - tstop) <= 1e-12 * (1.0 + fabs(t));
      if (a == 1 || at_stop || t < tout - 1e-12) {
        // an event: a gear shift (the motor's speed jumps with the ratio: its kinetic energy
        // change is booked as shift loss) or a genset switch (recorded)
        if (a == 1 && (which & 1)) {
          int ng = tv_ev_gearbox_shift(&p->gearbox, r.gear, y[S_VX]);
          if (ng == r.gear) ng = 1 - r.gear;
          double before = kinetic(&r, y);
          r.gear = ng;
          shift_loss += before - kinetic(&r, y);
          tv_ev_road_feedforward(&pf, r.gear);
          r.ctl = pf.control;
          S.shifts++;
        }
        if (a == 1 && (which & 2)) {
          r.genset_on = !r.genset_on;
          S.genset_switches++;
          if (S.n_events < TV_EV_EVENTS_MAX) {
            S.event_t[S.n_events] = t;
            S.event_soc[S.n_events] = y[S_SOC];
            S.event_on[S.n_events] = r.genset_on;
            S.n_events++;
          }
        }
        if (tv_ev_ode_restart(ode, t, y, err)) {
          rc = TV_ERR_NUMERIC;
          break;
        }
        if (t < tout - 1e-12) continue;
      }
    }
    tv_ev_ode_quad(ode, qs);
    fill_sample(&r, t, y, qs, &smp);
    double e = fabs(smp.v_des - smp.v);
    if (e > S.peak_speed_error) {
      S.peak_speed_error = e;
      S.peak_speed_error_time = t;
    }
    if (smp.soc < S.soc_min) S.soc_min = smp.soc;
    if (smp.soc > S.soc_max) S.soc_max = smp.soc;
    if (fabs(smp.motor_current_A) > S.peak_motor_current)
      S.peak_motor_current = fabs(smp.motor_current_A);
    if (fabs(smp.battery_power_W) > S.peak_battery_power)
      S.peak_battery_power = fabs(smp.battery_power_W);
    if (smp.battery_voltage_V < S.min_battery_voltage)
      S.min_battery_voltage = smp.battery_voltage_V;
    if (fn && fn(&smp, user)) {
      rc = tv_error_set(err, TV_ERR_INVALID, "drive: stopped by the caller at t = %g s", t);
      break;
    }
    k++;
  }
  if (rc == 0) {
    tv_ev_ode_quad(ode, qs);
    S.sim_time = t - t0;
    S.steps = tv_ev_ode_steps(ode);
    S.rhs_evals = tv_ev_ode_rhs_evals(ode);
    S.distance = y[S_X];
    S.distance_des = tv_ev_cycle_distance(cy, t);
    S.distance_error = S.distance_des > 0 ? (S.distance - S.distance_des) / S.distance_des : 0.0;
    S.rms_speed_error = S.sim_time > 0 ? sqrt(qs[Q_ERR2] / S.sim_time) : 0.0;
    S.soc_end = y[S_SOC];
    S.limit_time = qs[Q_LIMIT];
    tvEvRoadEnergy* E = &S.energy;
    E->battery_chem = qs[Q_CHEM];
    E->battery_terminal = qs[Q_TERM];
    E->battery_loss = qs[Q_BLOSS];
    E->battery_cp = qs[Q_CP];
    E->motor_copper = qs[Q_CU];
    E->motor_friction = qs[Q_FRIC];
    E->motor_conversion = qs[Q_CONV];
    E->motor_inductance = qs[Q_IND];
    E->gear_loss = qs[Q_GEAR];
    E->shift_loss = shift_loss;
    E->wheel_traction = qs[Q_WTRAC];
    E->wheel_regen = qs[Q_WREGEN];
    E->brake = qs[Q_BRAKE];
    E->braking_total = qs[Q_WREGEN] + qs[Q_BRAKE];
    E->regen_electrical = qs[Q_REGEN_E];
    E->traction_electrical = qs[Q_TRAC_E];
    E->aux = qs[Q_AUX];
    E->genset_electrical = qs[Q_GEN];
    E->genset_fuel_kg = qs[Q_FUEL];
    E->genset_fuel_J = qs[Q_FUEL] * p->genset.fuel_lhv_J_kg;
    E->genset_loss = qs[Q_GLOSS];
    E->aero = qs[Q_AERO];
    E->rolling = qs[Q_RR];
    E->tyre_slip = qs[Q_SLIP];
    E->tyre_vertical = qs[Q_TZ];
    E->gravity = qs[Q_GRAV];
    E->kinetic_change = kinetic(&r, y) - ke0;
    // battery side: stored energy out = net work on the wheels + drivetrain and battery
    // losses + auxiliaries - genset
    double losses = E->motor_copper + E->motor_friction + E->motor_conversion +
                    E->motor_inductance + E->gear_loss + E->battery_loss + E->battery_cp;
    double dt_side = E->wheel_traction - E->wheel_regen + losses + E->aux - E->genset_electrical;
    double scale = fabs(E->battery_chem) + E->genset_electrical;
    E->drivetrain_closure = scale > 0 ? (E->battery_chem - dt_side) / scale : 0.0;
    // whole vehicle: battery + genset = kinetic energy + road losses + brakes + losses + aux
    double veh = E->kinetic_change + E->gravity + E->aero + E->rolling + E->tyre_slip +
                 E->tyre_vertical + E->brake + E->shift_loss + losses + E->aux;
    E->vehicle_closure = scale > 0 ? (E->battery_chem + E->genset_electrical - veh) / scale : 0.0;
    S.wall_time = tv_now() - wall0;
    if (out) *out = S;
  }
  tv_ev_ode_destroy(ode);
  return rc;
}
