/* tv_vehicle.h: vehicles on deformable terrain: the single-wheel test rig (and, later, the
 * multibody rover).
 *
 * CONVENTIONS
 *   - World frame z up, SI units; the rig drives along +x over a flat soil bin whose surface
 *     is at z = 0.
 *   - Slip ratio s = (R w - v) / max(|R w|, |v|): driving 0 < s < 1, braking -1 <= s < 0.
 *   - Sinkage: depth of the wheel's lowest point below the undisturbed surface, m.
 */
#ifndef TV_VEHICLE_H
#define TV_VEHICLE_H

#include "tv_engine.h"

#define TV_MAX_COORD_VALUES 40
#include "tv_ev.h"
#include "tv_soil.h"
#include "tv_tire.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- single-wheel test rig ---- */

typedef struct tvRigSpec {
  const tvWheel* wheel;
  tvSoilParams soil;   /* the bin's soil */
  tvForceParams force; /* force model */
  double load;         /* vertical load on the hub, N */
  double speed;        /* forward speed held by the carriage, m/s */
  double slip;         /* slip ratio held by the wheel drive, [-1, 1) */
  int is_static;       /* 1: pressed in place, no motion (both halves of the patch loaded) */
  double length;       /* travel per pass, m */
  double cell;         /* terrain cell, m */
  int passes;          /* passes over the same rut, >= 1 */
  int bulldozing;      /* 1: displaced soil goes on the rim of the rut */
  double kT, cT;       /* radial-spring tyre in series with the soil (seed eq. 3.2); kT 0 = rigid */
  double step;         /* travel per step as a share of the cell, (0, 1] */
  int threads;         /* contact-query threads */
} tvRigSpec;

/* Spec defaults: hypervolume force, 100 N, 0.1 m/s, slip 0, one pass of 1 m on 5 mm cells,
 * step 0.5 cell, rigid, no bulldozing. The caller sets the wheel and the soil. */
tvRigSpec tv_rig_spec_default(void);

typedef struct tvRigPass {
  double sinkage;      /* steady-state sinkage of the pass, m */
  double drawbar_pull; /* N (positive pulls the carriage) */
  double torque;       /* driving torque on the wheel, N m */
  double fz;           /* normal force, N */
  double compaction;   /* compaction resistance, N */
  double traction;     /* gross traction, N */
  double rut_depth;    /* plastic rut depth left behind, along the centre line, m */
} tvRigPass;

typedef struct tvRigResult {
  double slip; /* slip ratio held */
  int passes;
  tvRigPass pass[8];                                              /* per pass (at most 8) */
  double sinkage, drawbar_pull, torque, fz, compaction, traction; /* the last pass */
  double hub_drop;        /* hub below its unloaded height R above the surface, m */
  double tyre_deflection; /* m (0 for a rigid wheel) */
  double energy_in;       /* work done by the rig on the wheel: sum (T w - DP v) dt, J */
  double power_in;        /* steady state: T w - DP v, the power the wheel puts into the soil, W */
  double power_plastic;   /* steady state: the soil's compaction work per second, W */
  double power_shear;     /* steady state: shear stress times slip speed, W */
  tvSoilBalance soil;     /* volumes and energies of the soil over the run */
  int steps;
  double seconds; /* wall time */
} tvRigResult;

/* Run the rig; on success *bin (may be NULL) receives the deformed soil bin (caller destroys).
 * Fails with a clear message when the load cannot be carried before the rim is buried. */
int tv_rig_run(const tvRigSpec* spec, tvRigResult* out, tvTerrain** bin, tvError* err);

/* One rig result as a JSON object (jansson's json_t; the caller owns it): slip ("static" when
 * is_static), sinkage, drawbar_pull, torque, fz, compaction_resistance, traction, hub_drop,
 * tyre_deflection, passes (sinkage, rut_depth, drawbar_pull), balance (energies, powers and
 * soil volumes), steps, seconds. Non-finite numbers are null. */
struct json_t* tv_rig_result_json(const tvRigResult* r, int is_static);

/* ---- multibody vehicles (vehicle_model.c, vehicle_dynamics.c) ---- */

/* A vehicle: a chassis (floating, or fixed for tests) carrying a tree of bodies on revolute,
 * prismatic and fixed joints; each moving joint follows a generalised coordinate (several may
 * share one with ratios: a rocker differential); coordinates are free or driven (motion
 * drivers); some bodies are wheels. JSON format: README, "Vehicles". */
typedef struct tvModel tvModel;

/* A vehicle from JSON text; `where` (a file name) prefixes messages, which name the field.
 * Wheel shapes are resolved later (tv_model_resolve_wheels). */
tvModel* tv_model_from_json(const char* text, const char* where, tvError* err);
/* Load every wheel's shape; relative mesh paths are taken from base_dir. */
int tv_model_resolve_wheels(tvModel* m, const char* base_dir, tvError* err);
void tv_model_destroy(tvModel* m);
int tv_model_find_coord(const tvModel* m, const char* name);
/* Drive a coordinate: type free|angle|rate, func constant|ramp|seed_spin|seed_steer|external
 * with parameters a, b (README). */
int tv_model_set_drive(tvModel* m, const char* coord, const char* type, const char* func, double a,
                       double b, const char* where, tvError* err);
/* Multiply every tyre's stiffness and damping (the seed's 2x, 10x stiffer tyres). */
void tv_model_scale_tyres(tvModel* m, double k_scale, double c_scale);
/* Replace the vehicle's gravity (world, m/s^2). */
void tv_model_set_gravity(tvModel* m, const double g[3]);
int tv_model_wheel_count(const tvModel* m);
const char* tv_model_wheel_name(const tvModel* m, int k);
double tv_model_mass(const tvModel* m);

/* ---- simulation (vehicle_sim.c, vehicle_scenario.c) ---- */

#define TV_SIM_WHEELS 8
#define TV_SIM_PATH 256

/* what the path follower drives at a wheel */
typedef struct tvSimWheelCtl {
  int spin_coord;  /* the wheel's spin coordinate, or -1 */
  int steer_coord; /* its steering coordinate, or -1 */
  double x, y;     /* position in the chassis frame, m */
  double radius;   /* m */
} tvSimWheelCtl;

/* one output sample */
typedef struct tvSimRecord {
  double t;
  double pos[3], rpy[3], vel[3], omega[3], com[3]; /* chassis, world */
  struct {
    double force[3], moment[3]; /* ISO wheel frame at the wheel centre */
    double sinkage, slip, slip_angle, deflection, torque;
    double motor_current; /* A, with a drivetrain */
  } wheel[TV_SIM_WHEELS];
  int has_drivetrain;
  double soc, battery_voltage, battery_current; /* -, V, A */
  double battery_energy;                        /* J out of the pack's terminals so far */
} tvSimRecord;

/* return non-zero to stop the run (an output failed) */
typedef int (*tvSimCallback)(void* user, const tvSimRecord* r);
typedef void (*tvSimProgress)(void* user, double t, double duration, double wall);

typedef struct tvSimSpec {
  tvSoilTable soils; /* by soil id: 0 the soil, 1 rock, ... */
  tvForceParams force;
  double duration;       /* s */
  double rtol, atol;     /* CVODE tolerances (atol: positions m, angles rad, other states) */
  double atol_rate;      /* CVODE's absolute tolerance on the rates: the chassis twist and the
                            free coordinates' rates, m/s and rad/s */
  double max_step;       /* CVODE's largest internal step, s */
  double macro_step;     /* soil frozen over this, s, at most */
  double max_travel;     /* and at most this many cells of wheel travel (0.2: the rig's
                            convergence study; 0 = no limit) */
  int blend;             /* 1: a wheel's wrench is continuous in time: its jump at a macro
                            step's fresh contact fades out linearly over the step */
  int adams;             /* 1: Adams instead of BDF */
  int fixed_point;       /* with adams: functional iteration instead of Newton */
  long max_solver_steps; /* CVODE steps allowed in one macro step (CVODE's mxstep) */
  double every;          /* output interval, s */
  int threads;           /* contact queries in parallel */
  int bulldozing;
  double start_pos[3]; /* chassis origin, world */
  double start_yaw;    /* rad */
  double start_speed;  /* forward, m/s */
  double start_above;  /* > 0: start_pos[2] is set this far above the highest ground within
                          start_reach of the start (the caller does it, it has the terrain) */
  double start_reach;
  double start_q[TV_MAX_COORD_VALUES];
  /* path following: waypoints (x, y), cruise speed, lookahead, speed ramp, steering rate */
  int npath;
  double path[TV_SIM_PATH][2];
  double speed, lookahead, ramp, steer_rate;
  tvSimWheelCtl ctl[TV_SIM_WHEELS];
  tvSimProgress progress;
  /* an electric drivetrain turning the wheels (ctl[].spin_coord, free coordinates) at the
   * commanded rates through its PI controllers; NULL: the wheel rates are prescribed. Owned by
   * the caller (tv_sim_spec_release frees one tv_sim_load made). */
  tvEvRoverDrive* drivetrain;
} tvSimSpec;

void tv_sim_spec_release(tvSimSpec* spec);

tvSimSpec tv_sim_spec_default(void);

typedef struct tvSimSummary {
  double sim_time, wall_time, real_time_factor;
  double final_position[3];
  double distance;     /* travelled by the chassis, m */
  double peak_sinkage; /* m */
  double mean_slip;
  double wheel_energy; /* work of the wheel drives, J */
  long steps, solver_steps, rhs_evals;
  long cold_retries;       /* blended macro steps CVODE did again from a cold restart */
  double wall_contacts;    /* s of wall time in the contact queries and wrenches */
  double wall_commit;      /* s in the soil commits (beside the integration with 2 threads) */
  double wall_integration; /* s in CVODE */
  tvSoilBalance soil;
  int failed;
  /* with a drivetrain: energies over the run (J, TV_EV_RE_* order) and the battery's */
  int has_drivetrain;
  double drive_energy[TV_EV_RE_COUNT];
  double battery_energy;    /* out of the terminals: chemical - internal losses - into Cp */
  double battery_per_metre; /* J/m */
  double motor_energy;      /* into the motors: battery + solar - auxiliary loads, J */
  double motor_per_metre;   /* J/m */
  double soc_start, soc_end;
} tvSimSummary;

/* The summary as a JSON object (jansson's json_t; the caller owns it): sim_time, wall_time,
 * real_time_factor, distance, final_position, peak_sinkage, mean_slip, wheel_energy, steps,
 * solver_steps, rhs_evals, cold_retries, wall_contacts, wall_commit, wall_integration, soil
 * (removed, compacted, deposited, plastic_work, shear_work) and, with a drivetrain,
 * drivetrain (battery and motor energies, per metre, SOC, energies by flow). Non-finite
 * numbers are null. The command line and the service add their own keys (label, status). */
struct json_t* tv_sim_summary_json(const tvSimSummary* s);

/* Number of variants a scenario runs (its "variants" list, or 1). */
int tv_sim_count_variants(const char* scenario_text);

/* Load variant `variant` of the scenario at path: the spec, the vehicle (wheels loaded), the
 * variant's label, and the scenario's terrain section as compact JSON (relative files made
 * absolute) for the caller to build. Messages name the file and the field. */
int tv_sim_load(const char* path, int variant, tvSimSpec* spec, tvModel** model, char* label,
                size_t label_len, char* terrain, size_t terrain_len, tvError* err);

/* Run a vehicle on a terrain (deformed in place). Every output sample goes to cb. On failure
 * the samples sent so far stand and err names the time and the state. */
int tv_sim_run(const tvSimSpec* spec, tvModel* m, tvTerrain* t, tvSimCallback cb, void* user,
               tvSimSummary* sum, tvError* err);

#ifdef __cplusplus
}
#endif

#endif
