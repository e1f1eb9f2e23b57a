/* vehicle_internal.h: the multibody model shared by the vehicle library's files. */
#ifndef TV_VEHICLE_INTERNAL_H
#define TV_VEHICLE_INTERNAL_H

#include "tv_vehicle.h"

#define TV_MAX_BODIES 32
#define TV_MAX_COORDS 40
#define TV_MAX_WHEELS 8

typedef enum tvJointType {
  TV_JOINT_FIXED = 0,
  TV_JOINT_REVOLUTE = 1,
  TV_JOINT_PRISMATIC = 2,
} tvJointType;

/* How a coordinate moves: by the dynamics, or as a motion driver prescribes. */
typedef enum tvDriveKind {
  TV_DRIVE_FREE = 0,  /* integrated */
  TV_DRIVE_ANGLE = 1, /* prescribed angle q(t) */
  TV_DRIVE_RATE = 2,  /* prescribed rate: q(t) the integral of a rate function */
} tvDriveKind;

/* prescribed functions of time */
typedef enum tvFunc {
  TV_FUNC_CONST = 0,      /* value a */
  TV_FUNC_SEED_SPIN = 1,  /* the seed's SPIN(t), eq. B.1 (an angle) */
  TV_FUNC_SEED_STEER = 2, /* the seed's STEER(t), eq. B.2 (an angle), amplitude a */
  TV_FUNC_RAMP = 3,       /* rate: a t / T for t < T, then a (T = b) */
  TV_FUNC_EXTERNAL = 4,   /* set each step by a controller (steering, wheel speed) */
} tvFunc;

typedef struct tvCoord {
  char name[32];
  tvDriveKind drive;
  tvFunc func;
  double a, b;        /* function parameters */
  double value, rate; /* TV_FUNC_EXTERNAL: the controller's target (angle or rate) */
} tvCoord;

typedef struct tvBody {
  char name[32];
  int parent; /* -1 for the chassis */
  tvJointType joint;
  double pos[3];     /* joint origin in the parent's frame at q = 0, m */
  double rot[9];     /* body axes in the parent's frame at q = 0 */
  double axis[3];    /* joint axis in the body's frame (unit) */
  int coord;         /* generalised coordinate it follows, or -1 */
  double ratio;      /* q_joint = ratio * q_coord (a differential: -1) */
  double mass;       /* kg */
  double com[3];     /* m, body frame */
  double inertia[9]; /* about the com, body frame, kg m^2 */
  double k, c, q0;   /* joint spring (N m/rad or N/m), damper, rest value */
  int wheel;         /* index of its wheel, or -1 */
} tvBody;

typedef struct tvWheelDef {
  char name[32];
  int body;
  char spec[512]; /* wheel spec (tools_spec syntax), resolved by the caller */
  tvWheel* shape; /* owned by the model */
  double kT, cT;  /* radial-spring tyre in series (0: rigid) */
} tvWheelDef;

struct tvModel {
  char name[64];
  int fixed_base; /* 1: the chassis is welded to the world (tests: pendulum) */
  int nbodies;
  tvBody body[TV_MAX_BODIES];
  int ncoords;
  tvCoord coord[TV_MAX_COORDS];
  int nwheels;
  tvWheelDef wheel[TV_MAX_WHEELS];
  double gravity[3];
};

/* kinematics and dynamics of the tree (vehicle_dynamics.c) */

/* Positions: base position (3), base quaternion (4), joint coordinates (ncoords). Velocities:
 * base linear and angular velocity in the base frame (6), coordinate rates (ncoords). */
typedef struct tvKin {
  double R[TV_MAX_BODIES][9]; /* body axes in the world */
  double p[TV_MAX_BODIES][3]; /* body origins in the world */
  double v[TV_MAX_BODIES][6]; /* spatial velocity (angular, linear) in body coordinates */
  /* each joint: the body's axes E and origin r in its parent, its motion subspace S and rate
   * (what tv_dyn_accelerations_kin takes instead of forming them again) */
  double E[TV_MAX_BODIES][9], r[TV_MAX_BODIES][3], S[TV_MAX_BODIES][6], qd[TV_MAX_BODIES];
} tvKin;

void tv_dyn_kinematics(const tvModel* m, const double* base_pos, const double* base_quat,
                       const double* q, const double* base_vel, const double* u, tvKin* k);

/* Generalised accelerations: base spatial acceleration (6, body frame) and coordinate
 * accelerations, for prescribed coordinate accelerations qdd_pres (entries of free coordinates
 * ignored), external wrenches per body (world, about the body origin: force 3, moment 3) and
 * joint torques from springs and dampers. Returns 0, or -1 when the mass matrix is singular. */
int tv_dyn_accelerations(const tvModel* m, const double* base_pos, const double* base_quat,
                         const double* q, const double* base_vel, const double* u,
                         const double* qdd_pres, const double (*ext)[6], double* base_acc,
                         double* qdd, double* tau_pres);
/* tau_pres (may be NULL): per coordinate, the generalised force its motion driver must apply
 * (0 for free coordinates): the drive torque of a prescribed wheel spin. */

/* The same from kinematics k that tv_dyn_kinematics formed at these coordinates and rates
 * (the simulation has them already for its contacts): the same bits. */
int tv_dyn_accelerations_kin(const tvModel* m, const tvKin* k, const double* q, const double* u,
                             const double* qdd_pres, const double (*ext)[6], double* base_acc,
                             double* qdd, double* tau_pres);

/* Kinetic energy of the whole tree. */
double tv_dyn_kinetic_energy(const tvModel* m, const tvKin* k);

/* Potential energy of gravity (and joint springs). */
double tv_dyn_potential_energy(const tvModel* m, const tvKin* k, const double* q);

/* Mass and centre of mass of the tree in the world. */
double tv_dyn_mass_centre(const tvModel* m, const tvKin* k, double* com);

#endif
