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
  double sinkage;       /* steady-state sinkage of the pass, m */
  double drawbar_pull;  /* N (positive pulls the carriage) */
  double torque;        /* driving torque on the wheel, N m */
  double fz;            /* normal force, N */
  double compaction;    /* compaction resistance, N */
  double traction;      /* gross traction, N */
  double rut_depth;     /* plastic rut depth left behind, along the centre line, m */
} tvRigPass;

typedef struct tvRigResult {
  double slip;          /* slip ratio held */
  int passes;
  tvRigPass pass[8];    /* per pass (at most 8) */
  double sinkage, drawbar_pull, torque, fz, compaction, traction; /* the last pass */
  double hub_drop;      /* hub below its unloaded height R above the surface, m */
  double tyre_deflection; /* m (0 for a rigid wheel) */
  double energy_in;     /* work done by the rig on the wheel: sum (T w - DP v) dt, J */
  double power_in;      /* steady state: T w - DP v, the power the wheel puts into the soil, W */
  double power_plastic; /* steady state: the soil's compaction work per second, W */
  double power_shear;   /* steady state: shear stress times slip speed, W */
  tvSoilBalance soil;   /* volumes and energies of the soil over the run */
  int steps;
  double seconds;       /* wall time */
} tvRigResult;

/* Run the rig; on success *bin (may be NULL) receives the deformed soil bin (caller destroys).
 * Fails with a clear message when the load cannot be carried before the rim is buried. */
int tv_rig_run(const tvRigSpec* spec, tvRigResult* out, tvTerrain** bin, tvError* err);

#ifdef __cplusplus
}
#endif

#endif
