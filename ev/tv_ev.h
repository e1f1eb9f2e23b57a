/* tv_ev.h: the electric drivetrain: motors, gearboxes, battery, solar array, auxiliary loads,
 * series-hybrid genset, controllers, drive cycles, linear graphs, the road vehicle of the
 * proposal (section 3.1) and the exchange with a rover's multibody model.
 *
 * CONVENTIONS
 *   - Units: SI (V, A, ohm, F, H, W, J, s, kg, m, rad, rad/s, N, N m, kg m^2). The exceptions
 *     carry their unit in the name: battery capacity in A h (capacity_Ah), brake-specific fuel
 *     consumption in g/kWh, irradiance in W/m^2. SOC is a fraction in [0, 1]. JSON fields end
 *     in their unit (resistance_ohm, inertia_kg_m2) and are validated on load; an unknown or
 *     wrong field is an error naming it.
 *   - Signs: speeds and torques > 0 drive the vehicle forward; battery current > 0 discharges
 *     the pack (power out of the pack > 0); motor current > 0 in motor mode at forward speed;
 *     road grade is rise over run, > 0 uphill.
 *   - Linear graphs: each edge joins node `from` to node `to`; its across variable is
 *     x = potential(from) - potential(to) (voltage, angular speed), its through variable y flows
 *     from `from` to `to` inside the element (current, torque), and x*y is the power the element
 *     absorbs. A through source of value I takes I out of node `from` and puts it into `to`.
 *   - Ownership: create/destroy and load/free come in pairs; destroy and free accept
 *     NULL. Parameter structs are plain values with fixed-size tables: copy them freely.
 *   - Errors: functions that can fail return 0 or a negative tvStatus (or NULL) and fill a
 *     tvError with one line naming the file, field or line, the value and what was expected.
 *     Right-hand sides return 0, > 0 when the state is not physical yet (the integrator may
 *     retry with a smaller step), < 0 to stop -- the SUNDIALS convention.
 *   - No allocation inside a right-hand side; no global mutable state; SUNDIALS and jansson
 *     types stay inside ev_sundials.c and ev_json.c.
 */
#ifndef TV_EV_H
#define TV_EV_H

#include <stddef.h>

#include "tv_base.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TV_EV_TABLE_MAX 64 /* points of a 1-D table (OCV, torque curve) */
#define TV_EV_MAP_MAX 16   /* points per axis of a 2-D map (fuel map) */
#define TV_EV_MAX_WHEELS 8
#define TV_EV_SCHEDULE_MAX 16

/* ======================================================================= tables (ev_spline.c) */

/* A monotone piecewise-cubic Hermite interpolant (Fritsch-Carlson): it passes through every
 * point, is C1, and is monotone on every interval where the data are; outside the table it
 * continues along the end tangent. */
typedef struct tvEvSpline {
  int n;
  double x[TV_EV_TABLE_MAX], y[TV_EV_TABLE_MAX], m[TV_EV_TABLE_MAX]; /* m: dy/dx at x[k] */
} tvEvSpline;

/* Build from n (2..TV_EV_TABLE_MAX) points with strictly increasing, finite x; `field` names
 * the table in messages ("battery.ocv"). */
int tv_ev_spline_init(tvEvSpline* s, const double* x, const double* y, int n, const char* field,
                      tvError* err);
/* Value at x; the slope goes to *dydx when it is not NULL. */
double tv_ev_spline_eval(const tvEvSpline* s, double x, double* dydx);
/* Integral from x[0] to x, exact for the cubic pieces (x inside the table). */
double tv_ev_spline_integral(const tvEvSpline* s, double x);

/* A bilinear map z(x, y) on a rectangular grid, clamped at the edges (fuel maps). */
typedef struct tvEvMap {
  int nx, ny;
  double x[TV_EV_MAP_MAX], y[TV_EV_MAP_MAX];
  double z[TV_EV_MAP_MAX * TV_EV_MAP_MAX]; /* row-major: z[i * ny + j] at (x[i], y[j]) */
} tvEvMap;

int tv_ev_map_init(tvEvMap* m, const double* x, int nx, const double* y, int ny, const double* z,
                   const char* field, tvError* err);
double tv_ev_map_eval(const tvEvMap* m, double x, double y);

/* ======================================================================= motor (ev_motor.c) */

/* Brushed DC motor: L di/dt = V - R i - k_e w, torque k_t i minus friction b w + T_c tanh(w/w_c).
 * A generator when the shaft is driven backwards against the current (regenerative braking). */
typedef struct tvEvMotorParams {
  double resistance_ohm;       /* armature R, > 0 */
  double inductance_H;         /* armature L, >= 0 (0: the current follows the voltage) */
  double k_e;                  /* back-emf constant, V s/rad */
  double k_t;                  /* torque constant, N m/A (= k_e for a lossless conversion) */
  double inertia_kg_m2;        /* rotor J */
  double viscous_N_m_s;        /* viscous friction b, N m s/rad */
  double coulomb_N_m;          /* Coulomb friction T_c, N m */
  double coulomb_speed_rad_s;  /* w_c: speed over which T_c is reached (tanh), > 0 */
  double current_max_A;        /* |i| limit */
  double voltage_max_V;        /* |V| limit */
  double regen_torque_max_N_m; /* |torque| limit in generator mode */
  double regen_power_max_W;    /* electrical power limit in generator mode */
} tvEvMotorParams;

tvEvMotorParams tv_ev_motor_default(void);
int tv_ev_motor_validate(const tvEvMotorParams* p, const char* where, tvError* err);
/* Friction torque at shaft speed w (opposes w). */
double tv_ev_motor_friction(const tvEvMotorParams* p, double w);
/* di/dt of the armature at terminal voltage v, current i, speed w (needs L > 0). */
double tv_ev_motor_current_rate(const tvEvMotorParams* p, double v, double i, double w);
/* Shaft torque delivered to the load: k_t i - friction(w). */
double tv_ev_motor_shaft_torque(const tvEvMotorParams* p, double i, double w);

/* Losses of the motor at one instant, W. */
typedef struct tvEvMotorPower {
  double electrical; /* v i, into the terminals */
  double copper;     /* R i^2 */
  double friction;   /* friction(w) w */
  double conversion; /* (k_e - k_t) i w: zero when k_e = k_t */
  double mechanical; /* shaft torque times w, out of the shaft */
} tvEvMotorPower;
tvEvMotorPower tv_ev_motor_power(const tvEvMotorParams* p, double v, double i, double w);

/* A motor alone driving an inertia J_load with a load torque T_load (opposing when > 0):
 * state y = {i, w} (i is algebraic when L = 0 and then y[0] is ignored and ydot[0] = 0). */
int tv_ev_motor_rhs(const tvEvMotorParams* p, double v, double J_load, double T_load,
                    const double y[2], double ydot[2]);

/* =================================================================== gearbox (ev_gearbox.c) */

typedef enum tvEvDriveLayout { TV_EV_FWD = 0, TV_EV_RWD = 1, TV_EV_AWD = 2 } tvEvDriveLayout;

/* Fixed or two-speed transmission with final drive, efficiency that depends on the direction
 * of power flow, inertia reflected to the output, shift schedule on vehicle speed with
 * hysteresis, and the front/rear split of its output torque. */
typedef struct tvEvGearboxParams {
  int gears;                    /* 1 or 2 */
  double ratio[2];              /* input speed / output speed of each gear (final drive included) */
  double efficiency_forward[2]; /* power flowing input -> output (motor drives) */
  double efficiency_reverse[2]; /* power flowing output -> input (regenerative braking) */
  double inertia_kg_m2;         /* transmission inertia on the input shaft */
  double upshift_speed_m_s;     /* 1 -> 2 above this vehicle speed */
  double downshift_speed_m_s;   /* 2 -> 1 below this one (< upshift: hysteresis) */
  tvEvDriveLayout layout;
  double front_share;   /* AWD: share of the output torque to the front axle */
  double blend_power_W; /* the efficiency switches direction smoothly over this power */
} tvEvGearboxParams;

tvEvGearboxParams tv_ev_gearbox_default(void);
int tv_ev_gearbox_validate(const tvEvGearboxParams* p, const char* where, tvError* err);
/* Torque factor of a lossy transmission at input power p: eta_forward for p >> p_blend,
 * 1/eta_reverse for p << -p_blend, continuous, and 1 at p = 0 (so the loss is never < 0). */
double tv_ev_efficiency_factor(double eta_forward, double eta_reverse, double p, double p_blend);
/* Output torque for an input torque t_in at input speed w_in in gear g (0-based): the
 * efficiency follows the sign of t_in*w_in (power in > 0: forward), blended over
 * blend_power_W. *loss gets the power lost (>= 0) when not NULL. */
double tv_ev_gearbox_output_torque(const tvEvGearboxParams* p, int g, double t_in, double w_in,
                                   double* loss);
/* Input torque that yields output torque t_out at output speed w_out (the inverse map, used
 * by controllers). */
double tv_ev_gearbox_input_torque(const tvEvGearboxParams* p, int g, double t_out, double w_out);
/* Inertia j_in on the input shaft (motor + transmission) seen at the output: ratio^2 j_in. */
double tv_ev_gearbox_reflected_inertia(const tvEvGearboxParams* p, int g, double j_in);
/* The gear to use next at vehicle speed v, from the current gear (hysteresis). */
int tv_ev_gearbox_shift(const tvEvGearboxParams* p, int g, double v);
/* Kinematic and torque shares of the front and rear axle (sum 1). */
void tv_ev_gearbox_split(const tvEvGearboxParams* p, double* front, double* rear);

/* =================================================================== battery (ev_battery.c) */

/* Li-ion equivalent circuit of the proposal's figure 4.2 per cell: OCV(SOC) in series with R0
 * and one or two Rp||Cp pairs; the stored charge (capacity times SOC against OCV(SOC)) plays
 * the role of C0. A pack of n_series x n_parallel equal cells. */
typedef struct tvEvBatteryParams {
  tvEvSpline ocv;            /* cell open-circuit voltage against SOC, V (monotone) */
  double capacity_Ah;        /* cell capacity Q, > 0 */
  double r0_ohm;             /* cell series resistance */
  int rc_pairs;              /* 0, 1 or 2 */
  double rp_ohm[2], cp_F[2]; /* polarisation pairs of a cell */
  int n_series, n_parallel;
  double soc_min, soc_max; /* usable window: the controllers stay inside it */
  double current_discharge_max_A, current_charge_max_A; /* pack limits (magnitudes) */
  double power_discharge_max_W, power_charge_max_W;     /* pack limits (magnitudes) */
  double voltage_min_V, voltage_max_V;                  /* pack terminal voltage limits */
  double efficiency_charge; /* coulombic: share of the charge current that is stored */
  double
      efficiency_discharge; /* coulombic: share of the removed charge that reaches the terminal */
} tvEvBatteryParams;

/* The pack's states: SOC and the polarisation voltage of each pair (cell volts). */
typedef struct tvEvBatteryState {
  double soc;
  double vp[2];
} tvEvBatteryState;

/* Electrical quantities of the pack at one instant. */
typedef struct tvEvBatteryFlow {
  double current;    /* pack current, A, > 0 discharging */
  double voltage;    /* terminal voltage, V */
  double ocv;        /* pack open-circuit voltage, V */
  double power_chem; /* power drawn from the stored charge, W (coulombic losses included) */
  double power_loss; /* R0, Rp and coulombic losses, W */
  double power_cp;   /* rate of energy stored in the Cp capacitors, W */
} tvEvBatteryFlow;

tvEvBatteryParams tv_ev_battery_default(void);
int tv_ev_battery_validate(const tvEvBatteryParams* p, const char* where, tvError* err);
int tv_ev_battery_states(const tvEvBatteryParams* p); /* 1 + rc_pairs */
/* Pack OCV, V. */
double tv_ev_battery_ocv(const tvEvBatteryParams* p, double soc);
/* Terminal voltage at pack current i. */
double tv_ev_battery_voltage(const tvEvBatteryParams* p, const tvEvBatteryState* s, double i);
/* State derivatives at pack current i: dsoc/dt and dvp/dt of each pair. */
void tv_ev_battery_rates(const tvEvBatteryParams* p, const tvEvBatteryState* s, double i,
                         double* dsoc, double dvp[2]);
/* Flow at pack current i. */
tvEvBatteryFlow tv_ev_battery_flow(const tvEvBatteryParams* p, const tvEvBatteryState* s, double i);
/* The pack current that delivers terminal power pw (W, > 0 out; < 0 charging): the smaller
 * root of R i^2 - E i + pw = 0 with E the pack voltage behind R0. Returns 0, or 1 when pw is
 * beyond the pack's maximum power E^2/(4R) (not physical: the integrator should retry). */
int tv_ev_battery_current_for_power(const tvEvBatteryParams* p, const tvEvBatteryState* s,
                                    double pw, double* i);
/* Terminal power the pack can deliver (> 0) and absorb (> 0) now within its current, power,
 * voltage and SOC limits. */
void tv_ev_battery_power_limits(const tvEvBatteryParams* p, const tvEvBatteryState* s,
                                double* discharge, double* charge);

/* ===================================================================== solar (ev_solar.c) */

typedef enum tvEvIrradiance { TV_EV_SUN_CONSTANT = 0, TV_EV_SUN_DAY = 1 } tvEvIrradiance;

/* Solar array: P = area * efficiency * G(t) * cos(incidence), G constant or a day profile
 * (half-sine between sunrise and sunset, sun elevation following the same half-sine). */
typedef struct tvEvSolarParams {
  double area_m2;
  double efficiency; /* cells and power electronics together */
  tvEvIrradiance profile;
  double irradiance_W_m2;     /* constant G, or the noon peak of the day profile */
  double incidence_rad;       /* constant profile: angle between the sun and the panel normal */
  double sunrise_h, sunset_h; /* day profile: local solar time of sunrise and sunset */
  double start_h;             /* day profile: local solar time at t = 0 */
  double noon_elevation_rad;  /* day profile: sun elevation at noon */
  double tilt_rad;            /* day profile: panel tilt towards the sun */
} tvEvSolarParams;

tvEvSolarParams tv_ev_solar_default(void);
int tv_ev_solar_validate(const tvEvSolarParams* p, const char* where, tvError* err);
/* Electrical power of the array at time t, W (>= 0). */
double tv_ev_solar_power(const tvEvSolarParams* p, double t);

/* ================================================================= auxiliary (ev_aux.c) */

/* Constant base load plus scheduled loads, each on in [start, end) (repeated every period
 * when period > 0). */
typedef struct tvEvAuxParams {
  double base_W;
  int n;
  double start_s[TV_EV_SCHEDULE_MAX], end_s[TV_EV_SCHEDULE_MAX];
  double power_W[TV_EV_SCHEDULE_MAX], period_s[TV_EV_SCHEDULE_MAX];
} tvEvAuxParams;

int tv_ev_aux_validate(const tvEvAuxParams* p, const char* where, tvError* err);
double tv_ev_aux_power(const tvEvAuxParams* p, double t);
/* The next time after t at which the load changes (inf when none): integrators stop there. */
double tv_ev_aux_next_change(const tvEvAuxParams* p, double t);

/* ================================================================== genset (ev_genset.c) */

/* Series-hybrid genset: an engine at a fixed operating speed driving a generator directly,
 * switched on at soc_on and off at soc_off (a thermostat). When on it gives its rated power,
 * or the load when the load is larger, up to the engine's full-load torque (a power
 * follower), so the battery does not discharge below soc_on. The fuel rate comes from the
 * brake-specific fuel consumption map. */
typedef struct tvEvGensetParams {
  double power_W;        /* electrical output when on */
  double speed_rad_s;    /* engine = generator speed */
  tvEvSpline torque_max; /* engine full-load torque against speed, N m */
  tvEvMap bsfc;          /* g/kWh against (speed rad/s, torque N m) */
  double generator_efficiency;
  double soc_on, soc_off; /* thresholds, soc_on < soc_off */
  double fuel_lhv_J_kg;   /* lower heating value of the fuel */
} tvEvGensetParams;

tvEvGensetParams tv_ev_genset_default(void);
int tv_ev_genset_validate(const tvEvGensetParams* p, const char* where, tvError* err);
/* The on/off logic with hysteresis: next state from the current one and the SOC. */
int tv_ev_genset_logic(const tvEvGensetParams* p, int on, double soc);
/* Electrical output at full load (full-load torque x speed x generator efficiency), W. */
double tv_ev_genset_power_max(const tvEvGensetParams* p);
/* Electrical output: 0 when off; when on, max(rated power, load) up to the maximum. */
double tv_ev_genset_output(const tvEvGensetParams* p, int on, double load_W);
/* The SOC at which the state `on` switches next (soc_off when on, soc_on when off). */
double tv_ev_genset_threshold(const tvEvGensetParams* p, int on);
/* Engine torque (N m), fuel rate (kg/s) and generator loss (W) at electrical output pw. */
void tv_ev_genset_operate(const tvEvGensetParams* p, double pw, double* torque, double* fuel,
                          double* loss);

/* ================================================================ controllers (ev_control.c) */

/* The proposal's drive controller: model-based feed-forward from the desired speed,
 * acceleration and grade, plus PID on the speed error with a filtered derivative and
 * conditional integration (no wind-up while the actuators saturate). */
typedef struct tvEvDriveControlParams {
  double kp_N_s_m;  /* force per speed error, N/(m/s) */
  double ki_N_m;    /* force per integrated error, N/m */
  double kd_N_s2_m; /* force per error rate, N/(m/s^2) */
  double derivative_filter_s;
  /* feed-forward model of the vehicle */
  double mass_kg;            /* translating mass */
  double equivalent_mass_kg; /* mass plus rotating inertias seen at the wheel radius */
  double wheel_radius_m;
  double drag_area_m2; /* C_d A */
  double air_density_kg_m3;
  double rolling_resistance;
  double gravity_m_s2;
  double speed_deadband_m_s; /* rolling resistance fades in over this speed */
} tvEvDriveControlParams;

/* Controller states: integrated speed error (m) and the derivative filter state (m/s). */
typedef struct tvEvDriveControlState {
  double integral;
  double filtered;
} tvEvDriveControlState;

/* Wheel torque demand (sum over the axles, N m) at desired speed v_des and acceleration a_des,
 * grade (rise/run) and actual speed v; the controller's state rates go to *rates
 * (rates->integral is the speed error: callers set it to 0 while the actuators saturate in the
 * error's direction, the conditional integration that prevents wind-up). */
double tv_ev_drive_control(const tvEvDriveControlParams* p, const tvEvDriveControlState* s,
                           double v_des, double a_des, double grade, double v,
                           tvEvDriveControlState* rates);

/* The motor/generator mode logic: how a wheel torque demand is met. */
typedef enum tvEvMode { TV_EV_MODE_COAST = 0, TV_EV_MODE_MOTOR = 1, TV_EV_MODE_REGEN = 2 } tvEvMode;
typedef struct tvEvModeSplit {
  tvEvMode mode;
  double wheel_drive; /* part of the demand given to the motor through the gearbox, N m */
  double wheel_brake; /* part given to the friction brakes (<= 0), N m */
  int saturated;      /* the demand exceeded what motor and brakes give */
} tvEvModeSplit;
/* demand: wheel torque demand; drive_max: largest wheel torque the motor gives now (>= 0);
 * regen_max: largest braking wheel torque the generator gives now (>= 0, faded at low speed);
 * brake_max: friction brake capacity (>= 0). */
tvEvModeSplit tv_ev_mode_logic(double demand, double drive_max, double regen_max, double brake_max);

/* Per-wheel PI speed controller of a rover, voltage limited; the integral stops while the
 * voltage sits at its limit in the error's direction (no wind-up). */
typedef struct tvEvWheelPiParams {
  double kp_V_s_rad; /* volts per rad/s of speed error */
  double ki_V_rad;   /* volts per rad of integrated error */
  double voltage_max_V;
  int feedforward; /* 1: add k_e * commanded motor speed to the voltage */
} tvEvWheelPiParams;
/* Voltage command for speed error e (rad/s at the wheel) with integral state z and
 * feed-forward voltage v_ff (used when p->feedforward is 1); *dz gets dz/dt. */
double tv_ev_wheel_pi(const tvEvWheelPiParams* p, double e, double z, double v_ff, double* dz);

/* ===================================================================== cycles (ev_cycle.c) */

typedef enum tvEvInterp { TV_EV_INTERP_LINEAR = 0, TV_EV_INTERP_PCHIP = 1 } tvEvInterp;

/* A speed-time profile: samples (t, v) with v >= 0, times strictly increasing without gaps. */
typedef struct tvEvCycle {
  char name[64];
  int n;
  double* t; /* s */
  double* v; /* m/s */
  double* m; /* tangents dv/dt at the samples (pchip), m/s^2 */
  double* s; /* distance travelled at each sample, m (exact for the interpolant) */
  tvEvInterp interp;
} tvEvCycle;

/* EPA text format: two header lines, then `time_s<TAB>speed_mph` at 1 Hz (1 mph = 0.44704 m/s). */
tvEvCycle* tv_ev_cycle_load_epa(const char* path, tvError* err);
/* CSV: a header line, then `time_s,speed_m_s` rows; no step may exceed twice the median step. */
tvEvCycle* tv_ev_cycle_load_csv(const char* path, tvError* err);
/* By extension: .csv -> CSV, anything else -> EPA. */
tvEvCycle* tv_ev_cycle_load(const char* path, tvError* err);
/* A cycle from arrays (speeds in m/s); `name` for messages. */
tvEvCycle* tv_ev_cycle_create(const char* name, const double* t, const double* v, int n,
                              tvError* err);
void tv_ev_cycle_free(tvEvCycle* c);
/* Choose the interpolant (pchip: C1, monotone, no overshoot below zero; linear: the samples
 * joined by straight lines) and recompute the distances. */
void tv_ev_cycle_set_interp(tvEvCycle* c, tvEvInterp interp);
/* The cycle repeated n times back to back (the joins share their end sample). */
tvEvCycle* tv_ev_cycle_repeat(const tvEvCycle* c, int n, tvError* err);
/* Desired speed and acceleration at t (zero outside the cycle); distance up to t. */
void tv_ev_cycle_eval(const tvEvCycle* c, double t, double* v, double* a);
double tv_ev_cycle_distance(const tvEvCycle* c, double t);
double tv_ev_cycle_duration(const tvEvCycle* c);
double tv_ev_cycle_peak_speed(const tvEvCycle* c);

/* Road grade (rise/run) as a function of distance, linear between points, constant beyond. */
typedef struct tvEvGrade {
  int n;                         /* 0: flat */
  double s[TV_EV_TABLE_MAX];     /* distance, m, strictly increasing */
  double grade[TV_EV_TABLE_MAX]; /* rise/run */
} tvEvGrade;
int tv_ev_grade_validate(const tvEvGrade* g, const char* where, tvError* err);
double tv_ev_grade_eval(const tvEvGrade* g, double s);

/* ============================================================ ODE and DAE (ev_sundials.c) */

/* A stiff ODE integrator (CVODE, BDF, dense Newton) with quadratures and root functions, for
 * drivetrain models run alone. Callbacks follow the right-hand-side convention above. */
typedef int (*tvEvRhsFn)(double t, const double* y, double* ydot, void* user);
typedef int (*tvEvRootFn)(double t, const double* y, double* g, void* user);
typedef struct tvEvOde tvEvOde;

typedef struct tvEvOdeOptions {
  double rtol;
  const double* atol; /* per state (n values), or NULL to use atol_scalar */
  double atol_scalar;
  double max_step; /* 0: unlimited */
  int nquad;       /* quadratures: integrated with the states, excluded from the error test */
  tvEvRhsFn quad;  /* quadrature rates q' = quad(t, y); NULL: rhs writes them after the
                      n state rates (one pass for both) */
  int nroots;
  tvEvRootFn roots;
  int max_steps; /* per advance; 0: 50000 */
  int adams;     /* 1: Adams-Moulton (non-stiff) instead of BDF; both with the dense Newton */
  int fixed_point; /* with adams: fixed-point (functional) iteration, no Jacobian, no linear
                      solves (for non-stiff problems) */
} tvEvOdeOptions;

tvEvOde* tv_ev_ode_create(int n, tvEvRhsFn rhs, void* user, const tvEvOdeOptions* opt, double t0,
                          const double* y0, tvError* err);
void tv_ev_ode_destroy(tvEvOde* o);
/* Integrate to tout (never past tstop when tstop > t). Returns 0 at tout (or at tstop), 1 at
 * a root (t and y at the root; *which gets a bit mask of the root functions that fired, when
 * not NULL), or a negative code with err naming the time. */
int tv_ev_ode_advance(tvEvOde* o, double tout, double tstop, double* t, double* y, int* which,
                      tvError* err);
/* Restart from (t, y) after a discontinuity (a mode switch), keeping the quadratures. */
int tv_ev_ode_restart(tvEvOde* o, double t, const double* y, tvError* err);
/* The same, starting with the step size the solver last used (for a right-hand side that
 * changed a little, not for one that jumped). */
int tv_ev_ode_restart_warm(tvEvOde* o, double t, const double* y, tvError* err);
/* One internal step, never past tstop: 0 (t, y the step's end), 1 at a root, or < 0 and err. */
int tv_ev_ode_step(tvEvOde* o, double tstop, double* t, double* y, tvError* err);
void tv_ev_ode_quad(const tvEvOde* o, double* q);
long tv_ev_ode_steps(const tvEvOde* o);
long tv_ev_ode_rhs_evals(const tvEvOde* o);

/* ====================================================================== graphs (ev_graph.c) */

/* A drivetrain as a linear graph. Edges are elements with a constitutive law; nodes are their
 * connections. commit() checks the topology, picks a normal tree (across sources, then
 * capacitive elements, resistive ones, transducers, inductive ones, through sources), writes
 * the cutset equations of the tree branches and the circuit equations of the chords (the
 * principle of orthogonality: B = -Q^T), eliminates the transducers' linear relations and
 * keeps as unknowns the independent tree across and chord through variables, plus each
 * element's internal states. The result is an implicit DAE F(t, u, u') = 0 of index one,
 * solved by IDA; nobody writes its equations and no element's causality is fixed. */
typedef enum tvEvDomain {
  TV_EV_ELECTRICAL = 0,    /* across: voltage V, through: current A */
  TV_EV_ROTATIONAL = 1,    /* across: angular speed rad/s, through: torque N m */
  TV_EV_TRANSLATIONAL = 2, /* across: speed m/s, through: force N */
} tvEvDomain;

typedef enum tvEvElementType {
  TV_EV_ACROSS_SOURCE = 0, /* x = value (voltage or speed source) */
  TV_EV_THROUGH_SOURCE,    /* y = value (current or torque source) */
  TV_EV_RESISTOR,          /* x = value * y */
  TV_EV_DAMPER,            /* y = value * x + coulomb * tanh(x / coulomb_speed) */
  TV_EV_CAPACITOR,         /* value * dx/dt = y (capacitor, inertia, mass); initial: x */
  TV_EV_INDUCTOR, /* value * dy/dt = x (inductor; a spring of stiffness k has value 1/k); initial: y
                   */
  TV_EV_OCV,      /* x = OCV(soc), dsoc/dt = y / (3600 capacity_Ah); initial: soc */
  TV_EV_TRANSDUCER, /* two-port: x_a = value * x_b, y_b = -value * y_a (gear, DC motor emf) */
  TV_EV_GYRATOR,    /* two-port: x_a = value * y_b, x_b = -value * y_a */
} tvEvElementType;

/* One element as the user describes it. Two-ports use from/to for port a and from_b/to_b for
 * port b. Strings are copied. */
typedef struct tvEvElement {
  tvEvElementType type;
  const char* name;   /* two-ports: port a's edge (NAME.a when name_b is NULL) */
  const char* name_b; /* two-ports: port b's edge */
  tvEvDomain domain, domain_b;
  const char* from;
  const char* to;
  const char* from_b;
  const char* to_b;
  double value;
  double initial;                /* NAN: not given (a state then starts at 0, unchecked) */
  double coulomb, coulomb_speed; /* damper */
  double capacity_Ah;            /* OCV */
  const tvEvSpline* ocv;         /* OCV (copied) */
  double efficiency_charge, efficiency_discharge; /* OCV: coulombic (0 means 1) */
  int input; /* sources: >= 0 takes the value from tv_ev_graph_set_input */
} tvEvElement;

#define TV_EV_GRAPH_INPUTS 16

/* An element with every field at its neutral value (initial NAN, input -1). */
tvEvElement tv_ev_element(tvEvElementType type, const char* name, tvEvDomain domain,
                          const char* from, const char* to, double value);

typedef struct tvEvGraph tvEvGraph;

tvEvGraph* tv_ev_graph_create(const char* name);
void tv_ev_graph_destroy(tvEvGraph* g);
/* Add one element; returns its edge index or a negative code. */
int tv_ev_graph_add(tvEvGraph* g, const tvEvElement* e, tvError* err);
/* Subgraphs of the components: a DC motor (armature R, L, emf transducer, rotor inertia and
 * friction between shaft and ref, named NAME.R, NAME.L, NAME.emf, NAME.J, NAME.b) and a
 * battery pack (NAME.ocv, NAME.r0, NAME.rp1, NAME.cp1, ...), positive terminal `pos`. */
int tv_ev_graph_add_motor(tvEvGraph* g, const char* name, const char* pos, const char* neg,
                          const char* shaft, const char* ref, const tvEvMotorParams* m,
                          tvError* err);
int tv_ev_graph_add_battery(tvEvGraph* g, const char* name, const char* pos, const char* neg,
                            const tvEvBatteryParams* b, double soc0, tvError* err);
/* Check the topology and assemble the equations. Refuses a loop of across sources, a cutset
 * of through sources, a dangling node, a capacitive element forced by sources or an inductive
 * one forced by through sources, each with a message naming the edges. */
int tv_ev_graph_commit(tvEvGraph* g, tvError* err);

/* A JSON description: {"name": .., "edges": [{"name", "type", "from", "to", ...}]} with the
 * types of the README (resistor, capacitor, inductor, voltage_source, current_source,
 * inertia, damper, spring, torque_source, speed_source, gear, dc_motor, battery, ...).
 * Returns a committed graph or NULL. `where` names the source in messages. */
tvEvGraph* tv_ev_graph_parse(const char* json_text, const char* where, tvError* err);
tvEvGraph* tv_ev_graph_load(const char* path, tvError* err);

int tv_ev_graph_edge_count(const tvEvGraph* g);
int tv_ev_graph_find(const tvEvGraph* g, const char* edge_name); /* -1 when absent */
const char* tv_ev_graph_edge_name(const tvEvGraph* g, int edge);
/* Sizes of the assembled system: unknowns (= equations), tree branches, chords. */
int tv_ev_graph_unknowns(const tvEvGraph* g);
int tv_ev_graph_tree_size(const tvEvGraph* g);
/* 1 when the edge is a tree branch. */
int tv_ev_graph_in_tree(const tvEvGraph* g, int edge);
/* Write a readable account: tree, chords, unknowns and their kind. */
void tv_ev_graph_describe(const tvEvGraph* g, FILE* f);
/* Max |B Q^T| over the fundamental matrices (0 up to rounding: the principle of orthogonality). */
double tv_ev_graph_orthogonality(const tvEvGraph* g);

/* Set input k (sources declared with input = k) to value; applies from the next step. */
int tv_ev_graph_set_input(tvEvGraph* g, int k, double value);
/* Start IDA at t0 with consistent initial values (IDACalcIC). */
int tv_ev_graph_start(tvEvGraph* g, double t0, double rtol, double atol, tvError* err);
/* Integrate to tout. */
int tv_ev_graph_advance(tvEvGraph* g, double tout, tvError* err);
double tv_ev_graph_time(const tvEvGraph* g);
double tv_ev_graph_across(const tvEvGraph* g, int edge);
double tv_ev_graph_through(const tvEvGraph* g, int edge);
/* Internal state of an edge (SOC of an OCV element); NAN when it has none. */
double tv_ev_graph_internal(const tvEvGraph* g, int edge);
/* Sum of x*y over every edge (Tellegen: 0 up to the solver's tolerance). */
double tv_ev_graph_power_sum(const tvEvGraph* g);

/* For a host integrator that appends the graph's unknowns to its own: the residual
 * F(t, u, u') with the current inputs, the differential/algebraic flags (1/0) and the
 * initial values. No allocation. */
int tv_ev_graph_residual(tvEvGraph* g, double t, const double* u, const double* up, double* res);
void tv_ev_graph_ids(const tvEvGraph* g, double* id);
void tv_ev_graph_initial(const tvEvGraph* g, double* u);

/* ========================================================== rover drivetrain (ev_rover.c) */

/* The exchange with the vehicle: the vehicle gives wheel speeds (and the speed command), the
 * drivetrain gives wheel torques. Plain values, one per driven wheel. */
typedef struct tvEvWheelIO {
  int n;
  double wheel_speed[TV_EV_MAX_WHEELS];   /* in: wheel spin relative to its mount, rad/s */
  double speed_command[TV_EV_MAX_WHEELS]; /* in: commanded wheel spin, rad/s */
  double wheel_torque[TV_EV_MAX_WHEELS]; /* out: torque on the wheel, N m (reaction on the mount) */
  double motor_current[TV_EV_MAX_WHEELS];                               /* out, A */
  double motor_voltage[TV_EV_MAX_WHEELS];                               /* out, V */
  double battery_voltage, battery_current, solar_power, aux_power, soc; /* out */
} tvEvWheelIO;

/* One motor and gearbox per wheel, a battery with solar input and auxiliary loads, PI speed
 * control per wheel. */
typedef struct tvEvRoverParams {
  int n_wheels;
  tvEvMotorParams motor;
  double gear_ratio;         /* motor speed / wheel speed */
  double gear_efficiency;    /* both directions */
  double gear_inertia_kg_m2; /* on the motor shaft */
  double gear_blend_power_W; /* see tv_ev_efficiency_factor */
  tvEvBatteryParams battery;
  tvEvSolarParams solar;
  tvEvAuxParams aux;
  tvEvWheelPiParams pi;
  double soc0;
} tvEvRoverParams;

/* Energy accumulators of the rover drivetrain (J), in the order of tv_ev_rover_rhs's edot. */
enum {
  TV_EV_RE_CHEM = 0,    /* drawn from the stored charge */
  TV_EV_RE_BATT_LOSS,   /* R0, Rp, coulombic */
  TV_EV_RE_CP,          /* into the Cp capacitors */
  TV_EV_RE_COPPER,      /* motors' R i^2 (the temperature proxy) */
  TV_EV_RE_FRICTION,    /* motors' friction */
  TV_EV_RE_CONVERSION,  /* motors' (k_e - k_t) i w */
  TV_EV_RE_INDUCTANCE,  /* into the armature inductances */
  TV_EV_RE_GEAR,        /* gearbox losses */
  TV_EV_RE_WHEEL,       /* net work on the wheels */
  TV_EV_RE_WHEEL_REGEN, /* work taken in at the wheels (braking, downhill) */
  TV_EV_RE_REGEN,       /* electrical energy the motors returned */
  TV_EV_RE_AUX,
  TV_EV_RE_SOLAR,
  TV_EV_RE_COUNT
};

tvEvRoverParams tv_ev_rover_default(void);
int tv_ev_rover_validate(const tvEvRoverParams* p, const char* where, tvError* err);

typedef struct tvEvRoverDrive tvEvRoverDrive;
tvEvRoverDrive* tv_ev_rover_create(const tvEvRoverParams* p, tvError* err);
void tv_ev_rover_destroy(tvEvRoverDrive* d);
/* Number of states the drivetrain appends to the vehicle's state vector. */
int tv_ev_rover_state_count(const tvEvRoverDrive* d);
const char* tv_ev_rover_state_name(const tvEvRoverDrive* d, int k);
void tv_ev_rover_initial(const tvEvRoverDrive* d, double* y);
/* Rotor and gear inertia each wheel sees (ratio^2 (J_motor + J_gear)): the vehicle adds it to
 * the wheel's spin inertia, since the motor turns rigidly with it. */
double tv_ev_rover_reflected_inertia(const tvEvRoverDrive* d);
/* Given the drivetrain's states y and io's wheel speeds and commands: ydot, io's outputs and,
 * when edot is not NULL, the TV_EV_RE_COUNT energy rates. Returns 0, or 1 when the battery
 * cannot deliver the power asked (a recoverable failure). No allocation. */
int tv_ev_rover_rhs(const tvEvRoverDrive* d, double t, const double* y, tvEvWheelIO* io,
                    double* ydot, double* edot);

/* ================================================= the road vehicle of section 3.1 (ev_road.c) */

/* One axle's tyre (both tyres of the axle lumped, as in the proposal): radial spring-damper,
 * Fiala longitudinal force with a relaxation length (transient slip: sigma dk/dt + |v| k =
 * r w - v) and carcass damping, rolling resistance moment. */
typedef struct tvEvTyreParams {
  double radius_m;
  double spin_inertia_kg_m2; /* both wheels of the axle */
  double vertical_stiffness_N_m;
  double vertical_damping_N_s_m;
  double slip_stiffness_N; /* dFx/dslip at zero slip */
  double friction_static;  /* mu at zero slip */
  double friction_sliding; /* mu at full slide (linear in |slip| between) */
  double relaxation_length_m;
  double longitudinal_damping_N_s_m; /* carcass damping on the deflection rate */
  double rolling_resistance;         /* moment = coefficient * loaded radius * Fz */
} tvEvTyreParams;

typedef struct tvEvRoadParams {
  char name[64];
  double mass_kg;                                  /* whole vehicle, wheels included */
  double pitch_inertia_kg_m2;                      /* about the mass centre */
  double cg_to_front_m, cg_to_rear_m, cg_height_m; /* b, a, h of the proposal's figure 3.2 */
  tvEvTyreParams front, rear;
  double drag_coefficient, frontal_area_m2, air_density_kg_m3, drag_height_m;
  double gravity_m_s2;
  tvEvMotorParams motor;
  double current_gain_ohm; /* current loop: volts per amp of current error */
  tvEvGearboxParams gearbox;
  tvEvBatteryParams battery;
  int has_genset;
  tvEvGensetParams genset;
  tvEvAuxParams aux;
  double brake_torque_max_N_m; /* friction brakes, all wheels */
  double brake_front_share;
  double brake_speed_m_s;         /* brakes fade out below this speed (no torque at rest) */
  double regen_fade_speed_m_s;    /* regeneration fades out below this speed */
  tvEvDriveControlParams control; /* gains; the feed-forward model is filled from the vehicle */
} tvEvRoadParams;

/* A run: cycle, grade, initial state, tolerances, output rate. */
typedef struct tvEvRoadScenario {
  const tvEvCycle* cycle; /* borrowed */
  tvEvGrade grade;
  double soc0;
  int genset_on0;
  double rtol;
  double output_dt_s;
  double extra_time_s; /* run on after the cycle ends */
} tvEvRoadScenario;

/* One output sample. */
typedef struct tvEvRoadSample {
  double t, v_des, v, a_des, distance, distance_des, grade;
  int gear, mode, genset_on;
  double pitch_rad, height_m, slip_front, slip_rear, fz_front_N, fz_rear_N;
  double wheel_demand_N_m, wheel_drive_N_m, wheel_brake_N_m;
  double motor_speed_rad_s, motor_torque_N_m, motor_current_A, motor_voltage_V;
  double battery_voltage_V, battery_current_A, battery_power_W, soc;
  double genset_power_W, fuel_kg, aux_power_W;
  double energy_out_J;      /* cumulative energy drawn from the battery's stored charge */
  double energy_traction_J; /* cumulative electrical energy into the motor in motor mode */
  double energy_regen_J;    /* cumulative electrical energy from the motor in generator mode */
} tvEvRoadSample;

/* Energy terms of a run, J. */
typedef struct tvEvRoadEnergy {
  double battery_chem;     /* drawn from the stored charge (net) */
  double battery_terminal; /* at the terminals (net) */
  double battery_loss;     /* R0, Rp, coulombic */
  double battery_cp;       /* change of the energy in the Cp capacitors */
  double motor_copper, motor_friction, motor_conversion, motor_inductance;
  double gear_loss, shift_loss;
  double wheel_traction;   /* drive work delivered at the wheels */
  double wheel_regen;      /* work taken in at the wheels by the generator */
  double brake;            /* friction brakes */
  double braking_total;    /* energy removed at the wheels while braking: regen + brakes */
  double regen_electrical; /* electrical energy the generator returned */
  double traction_electrical;
  double aux, genset_electrical, genset_fuel_kg, genset_fuel_J, genset_loss;
  double aero, rolling, tyre_slip, tyre_vertical, gravity;
  double kinetic_change;     /* of the vehicle, wheels and reflected inertias */
  double drivetrain_closure; /* relative: battery - (wheel work + losses + aux - genset) */
  double vehicle_closure; /* relative: battery + genset - (kinetic + road + brake + losses + aux) */
} tvEvRoadEnergy;

#define TV_EV_EVENTS_MAX 256
typedef struct tvEvRoadSummary {
  double sim_time, wall_time;
  long steps, rhs_evals;
  double distance, distance_des, distance_error; /* relative error of the distance */
  double peak_speed_error, peak_speed_error_time, rms_speed_error;
  double peak_cycle_speed;
  double soc_start, soc_end, soc_min, soc_max;
  int shifts, genset_switches;
  int n_events; /* genset switches recorded below */
  double event_t[TV_EV_EVENTS_MAX], event_soc[TV_EV_EVENTS_MAX];
  int event_on[TV_EV_EVENTS_MAX];
  double peak_motor_current, peak_battery_power, min_battery_voltage;
  double limit_time; /* time the demand could not be met, s */
  tvEvRoadEnergy energy;
} tvEvRoadSummary;

/* Called for every output sample (and may print progress); a non-zero return stops the run. */
typedef int (*tvEvRoadSampleFn)(const tvEvRoadSample* s, void* user);

/* A mid-size series hybrid (the values of meshes/vehicles/series_hybrid.json). */
tvEvRoadParams tv_ev_road_default(void);
int tv_ev_road_validate(const tvEvRoadParams* p, tvError* err);
/* Fill p->control's feed-forward model from the vehicle (mass, equivalent mass in the given
 * gear, wheel radius, drag, rolling resistance, gravity). */
void tv_ev_road_feedforward(tvEvRoadParams* p, int gear);
/* Run the vehicle over the scenario's cycle; samples go to fn. Deterministic. */
int tv_ev_road_run(const tvEvRoadParams* p, const tvEvRoadScenario* sc, tvEvRoadSampleFn fn,
                   void* user, tvEvRoadSummary* out, tvError* err);

/* =================================================================== JSON (ev_json.c) */

/* Parameters of one component from a JSON object's text; `where` prefixes messages
 * ("series_hybrid.json: motor"). Fields missing from the object keep the values p holds. */
int tv_ev_motor_from_json(const char* text, const char* where, tvEvMotorParams* p, tvError* err);
int tv_ev_gearbox_from_json(const char* text, const char* where, tvEvGearboxParams* p,
                            tvError* err);
int tv_ev_battery_from_json(const char* text, const char* where, tvEvBatteryParams* p,
                            tvError* err);
int tv_ev_solar_from_json(const char* text, const char* where, tvEvSolarParams* p, tvError* err);
int tv_ev_aux_from_json(const char* text, const char* where, tvEvAuxParams* p, tvError* err);
int tv_ev_genset_from_json(const char* text, const char* where, tvEvGensetParams* p, tvError* err);
/* A whole road vehicle (meshes/vehicles/series_hybrid.json), starting from
 * tv_ev_road_default() (fields left out keep its values); the feed-forward model is filled. */
int tv_ev_road_load(const char* path, tvEvRoadParams* p, tvError* err);
/* A rover drivetrain (meshes/vehicles/rover_drive.json), from tv_ev_rover_default(). */
int tv_ev_rover_load(const char* path, tvEvRoverParams* p, tvError* err);

/* A drive scenario file (meshes/scenarios/hwfet.json): the vehicle file, the cycle (a name
 * such as "hwfet" looked up in data_dir/drive_cycles, or a path), grade and run settings.
 * Paths are relative to the scenario file. */
typedef struct tvEvDriveScenario {
  char vehicle_path[1024];
  char cycle[1024]; /* as written */
  int repeat;
  tvEvInterp interp;
  tvEvGrade grade;
  double soc0;
  int genset_on0;
  double rtol, output_dt_s, extra_time_s;
} tvEvDriveScenario;
/* Reads path into *s, starting from tv_ev_drive_scenario_default(). */
int tv_ev_drive_scenario_load(const char* path, tvEvDriveScenario* s, tvError* err);
tvEvDriveScenario tv_ev_drive_scenario_default(void);

#ifdef __cplusplus
}
#endif

#endif
