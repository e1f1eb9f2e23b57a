/* vehicle_sim.c: a vehicle on deformable terrain, integrated by SUNDIALS CVODE.
 *
 * The run advances in macro steps. At the start of each, every wheel's contact is queried and
 * its wrench formed on the soil as it is (queries and wrenches in parallel, one scratch per
 * wheel); the previous step's deformation is then committed, wheel by wheel, while CVODE
 * integrates the step (the integration reads only the frozen contacts). Over the macro step the
 * soil is frozen: each right-hand side evaluation takes the wheel's normal force from the step's
 * value and its slopes (sinking: the virgin curve, rising: elastic unloading), and its traction
 * and lateral force from the seed's closed forms at the wheel's current slip. The multibody
 * equations (vehicle_dynamics.c) then give the accelerations. CVODE's state holds the base and
 * the free coordinates only: prescribed coordinates are functions of time. Blended (the
 * default), each wheel's wrench jump at a fresh contact fades out over the step, so the force
 * is continuous and CVODE goes on across steps without a restart; a step it cannot go on from
 * is done again cold. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <jansson.h>
#include <math.h>
#include <omp.h>
#include <stdlib.h>
#include <string.h>

#include "tv_ev.h"
#include "vehicle_internal.h"

/* the frozen contact of one wheel over a macro step */
typedef struct Snap {
  int contact;
  double N[3], c0[3]; /* contact normal; carcass centre at the snapshot */
  double fn0;         /* normal force along N */
  double kload, kunload;
  double ncp[3];  /* tread normal at the centre of pressure */
  double rcop[3]; /* centre of pressure from the carcass centre, world */
  double cohesion, tanphi, K, L;
  tvWrench w;
  double sinkage;
} Snap;

typedef struct Sim {
  tvModel* m;
  const tvSimSpec* spec;
  tvTerrain* t;
  tvSoilTable tab;
  tvForceParams fp;
  int n; /* states */
  int nc, nw;
  int nf;                        /* free coordinates (states) */
  int fidx[TV_MAX_COORDS];       /* a coordinate's index among the free ones, or -1 */
  double t_macro;                /* the macro step's start */
  double q_macro[TV_MAX_COORDS]; /* rate drives: the coordinate's value at t_macro */
  int tyre_state[TV_MAX_WHEELS]; /* index of a wheel's tyre deflection state, or -1 */
  Snap snap[TV_MAX_WHEELS];
  Snap snap_prev[TV_MAX_WHEELS]; /* the last macro step's contacts */
  int blend;                     /* carry the wrench's jump at a macro step over the step */
  double dW[TV_MAX_WHEELS][7];   /* old minus new wrench at the step's start, and normal force */
  double dt_macro;               /* the step's length */
  int started;                   /* CVODE has integrated a step (blended steps go on from it) */
  double* ysave;                 /* a blended step's start, for its cold retry */
  long cold_retries;             /* blended steps done again from a cold restart */
  tvContactScratch* cs[TV_MAX_WHEELS];
  tvForceScratch* fs[TV_MAX_WHEELS];
  double* work;                    /* scratch state */
  double mean_w[TV_MAX_WHEELS][6]; /* each wheel's mean force and moment over the last step */
  int have_mean;
  int ev0, nev;                  /* the drivetrain's states y[ev0 .. ev0 + nev) */
  double energy[TV_EV_RE_COUNT]; /* its energies so far, J */
  tvEvWheelIO io;                /* its last exchange */
  const float* h0;               /* the undisturbed surface */
  /* controller targets for external drives */
  double ext_value[TV_MAX_COORDS];
  /* the last right-hand side's drive torques and wheel forces, for the outputs */
  double tau[TV_MAX_COORDS];
  int rhs_fail;
  char fail_msg[256];
} Sim;

/* Layout of the state vector: the base, then the free coordinates' values and rates. A
 * prescribed coordinate is no state: its value and rate are functions of time (an angle drive's
 * angle, a rate drive's value at the macro step's start plus its rate's integral since). */
enum { S_POS = 0, S_QUAT = 3, S_VEL = 7, S_Q = 13 };

static int s_u(const Sim* s) {
  return S_Q + s->nf;
}

/* a drive function at t: an angle drive's angle, a rate drive's rate's integral from 0 (its
 * position function), and the function's first and second derivatives */
static void drive_function(const Sim* s, int c, double t, double* f, double* fd, double* fdd) {
  const tvCoord* k = &s->m->coord[c];
  int angle = k->drive == TV_DRIVE_ANGLE;
  *f = *fd = *fdd = 0;
  switch (k->func) {
    case TV_FUNC_CONST:
      if (angle)
        *f = k->a;
      else
        *f = k->a * t, *fd = k->a;
      break;
    case TV_FUNC_SEED_SPIN: {
      // the seed's eq. B.1: an angle; its rate 4 pi, then 4 pi (t - 2) + 4 pi, then 16 pi
      double ang, rate, acc;
      if (t < 2)
        ang = 4 * TV_PI * t, rate = 4 * TV_PI, acc = 0;
      else if (t < 5)
        ang = 2 * TV_PI * (t - 2) * (t - 2) + 4 * TV_PI * t, rate = 4 * TV_PI * (t - 2) + 4 * TV_PI,
        acc = 4 * TV_PI;
      else
        ang = 16 * TV_PI * (t - 5) + 38 * TV_PI, rate = 16 * TV_PI, acc = 0;
      // a scale a (default 1)
      double sc = k->a != 0 ? k->a : 1.0;
      *f = sc * ang;
      *fd = sc * rate;
      *fdd = sc * acc;
      break;
    }
    case TV_FUNC_SEED_STEER: {
      // eq. B.2: amplitude a (rad, the seed's 2 deg), a sine of period 10 s from 3 s to 13 s
      double A = k->a;
      if (t >= 3 && t < 13) {
        double w = TV_PI / 5;
        *f = A * sin(w * (t - 3));
        *fd = A * w * cos(w * (t - 3));
        *fdd = -A * w * w * sin(w * (t - 3));
      }
      break;
    }
    case TV_FUNC_RAMP: {
      double T = k->b > 0 ? k->b : 1.0;
      *f = t < T ? 0.5 * k->a * t * t / T : k->a * (t - 0.5 * T);
      *fd = t < T ? k->a * t / T : k->a;
      *fdd = t < T ? k->a / T : 0;
      break;
    }
    case TV_FUNC_EXTERNAL:
      // the controller's target, constant over a macro step
      if (angle)
        *f = s->ext_value[c];
      else
        *f = s->ext_value[c] * t, *fd = s->ext_value[c];
      break;
  }
}

/* prescribed value, rate and acceleration of coordinate c at time t (inside the macro step that
 * began at s->t_macro) */
static void prescribed(const Sim* s, int c, double t, double* q, double* qd, double* qdd) {
  double f, fd, fdd;
  drive_function(s, c, t, &f, &fd, &fdd);
  if (s->m->coord[c].drive == TV_DRIVE_ANGLE) {
    *q = f;
  } else {
    double f0, fd0, fdd0;
    drive_function(s, c, s->t_macro, &f0, &fd0, &fdd0);
    *q = s->q_macro[c] + (f - f0);
  }
  *qd = fd;
  *qdd = fdd;
}

/* generalised positions and rates the dynamics sees at (t, y) */
static void coords(const Sim* s, double t, const double* y, double* q, double* u,
                   double* qdd_pres) {
  for (int c = 0; c < s->nc; c++) {
    int f = s->fidx[c];
    if (f >= 0) {
      q[c] = y[S_Q + f];
      u[c] = y[s_u(s) + f];
      qdd_pres[c] = 0;
    } else {
      prescribed(s, c, t, &q[c], &u[c], &qdd_pres[c]);
    }
  }
}

/* coordinate c's rate at (t, y) */
static double coord_rate(const Sim* s, double t, const double* y, int c) {
  if (s->fidx[c] >= 0) return y[s_u(s) + s->fidx[c]];
  double q, qd, qdd;
  prescribed(s, c, t, &q, &qd, &qdd);
  return qd;
}

/* the prescribed coordinates' values at t become the next macro step's start values */
static void macro_start(Sim* s, double t) {
  for (int c = 0; c < s->nc; c++) {
    if (s->fidx[c] >= 0 || s->m->coord[c].drive == TV_DRIVE_ANGLE) continue;
    double q, qd, qdd;
    prescribed(s, c, t, &q, &qd, &qdd);
    s->q_macro[c] = q;
  }
  s->t_macro = t;
}

static void unit_quat(const double* y, double* q) {
  memcpy(q, y + S_QUAT, 4 * sizeof(double));
  if (tv_quat_normalize(q) != TV_OK) q[0] = 1, q[1] = q[2] = q[3] = 0;
}

static double dot3(const double* a, const double* b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static void cross3(const double* a, const double* b, double* o) {
  double x = a[1] * b[2] - a[2] * b[1], y = a[2] * b[0] - a[0] * b[2],
         z = a[0] * b[1] - a[1] * b[0];
  o[0] = x;
  o[1] = y;
  o[2] = z;
}

/* a wheel body's world velocity and angular velocity */
static void body_motion(const tvKin* k, int b, double* v, double* w) {
  const double* R = k->R[b];
  const double* sv = k->v[b];
  for (int r = 0; r < 3; r++) {
    w[r] = R[3 * r] * sv[0] + R[3 * r + 1] * sv[1] + R[3 * r + 2] * sv[2];
    v[r] = R[3 * r] * sv[3] + R[3 * r + 1] * sv[4] + R[3 * r + 2] * sv[5];
  }
}

/* the frozen contact's wrench on a wheel whose carcass centre is at c with velocity v, w */
static void frozen_wrench(const Sim* s, const Snap* sn, double radius, const double* R,
                          const double* c, const double* v, const double* w, double* F, double* M,
                          double* fn_out) {
  memset(F, 0, 3 * sizeof(double));
  memset(M, 0, 3 * sizeof(double));
  *fn_out = 0;
  if (!sn->contact) return;
  double d[3] = {c[0] - sn->c0[0], c[1] - sn->c0[1], c[2] - sn->c0[2]};
  double rise = dot3(d, sn->N);
  double fn = sn->fn0 - (rise > 0 ? sn->kunload : sn->kload) * rise;
  if (fn < 0) fn = 0;
  // Hunt-Crossley damping, the volumetric model's factor 1 + c_v v_n (v_n the hub's approach
  // speed along the normal), for both force models
  if (s->fp.cv > 0) {
    double vn = -dot3(v, sn->N);
    double f = 1.0 + s->fp.cv * vn;
    fn *= f > 0 ? f : 0;
  }
  *fn_out = fn;
  double cosn = dot3(sn->ncp, sn->N);
  if (cosn < 0.2) cosn = 0.2;
  double axle[3] = {R[1], R[4], R[7]}, x[3], y[3], slip, alpha;
  tv_tire_slip(axle, sn->N, v, w, radius, s->fp.v_eps, &slip, &alpha, x, y);
  double tmax = sn->cohesion + fn * sn->tanphi;
  double trac = (slip >= 0 ? 1.0 : -1.0) * tmax * tv_ref_janosi_factor(fabs(slip), sn->L, sn->K);
  double lat =
      -(alpha >= 0 ? 1.0 : -1.0) * s->fp.a_lat * fn * (1.0 - exp(-s->fp.b_lat * fabs(alpha)));
  for (int k = 0; k < 3; k++) F[k] = fn * sn->ncp[k] / cosn + trac * x[k] + lat * y[k];
  cross3(sn->rcop, F, M);
}

/* Every wheel's frozen contact wrench at the kinematic state k: added to the wheel bodies'
 * external loads (ext, may be NULL), the tyre carcass rates written to ydot (may be NULL), the
 * wrenches themselves to W (may be NULL). */
static void contact_wrenches(const Sim* s, double t, const tvKin* k, const double* y,
                             double (*ext)[6], double* ydot, double (*W)[6], double* FN) {
  const tvModel* m = s->m;
  double fac = 0.0;
  if (s->blend && s->dt_macro > 0) {
    fac = 1.0 - (t - s->t_macro) / s->dt_macro;
    fac = fac < 0 ? 0 : fac > 1 ? 1 : fac;
  }
  for (int wi = 0; wi < s->nw; wi++) {
    int b = m->wheel[wi].body;
    double v[3], w[3], c[3];
    body_motion(k, b, v, w);
    memcpy(c, k->p[b], sizeof c);
    const Snap* sn = &s->snap[wi];
    int ts = s->tyre_state[wi];
    double ft = ts >= 0 ? y[ts] : 0.0;
    // a tyre deflected by f flattens its bottom by f: the equivalent rigid carcass is centred f
    // above the hub along the contact normal (seed eq. 3.2, the tyre spring in series with the
    // soil), so a deeper deflection unloads the soil and the carcass state is stable
    if (ts >= 0)
      for (int d = 0; d < 3; d++) c[d] += ft * sn->N[d];
    double F[3], M[3], fn;
    double radius = s->fp.radius > 0 ? s->fp.radius : tv_wheel_radius(m->wheel[wi].shape);
    frozen_wrench(s, sn, radius, k->R[b], c, v, w, F, M, &fn);
    if (fac > 0) {
      for (int d = 0; d < 3; d++) {
        F[d] += fac * s->dW[wi][d];
        M[d] += fac * s->dW[wi][3 + d];
      }
      fn += fac * s->dW[wi][6];
    }
    if (FN) FN[wi] = fn;
    if (ts >= 0) {
      // massless carcass: c_T f' = F_soil - k_T f; the hub carries F_soil
      const tvWheelDef* wd = &m->wheel[wi];
      if (ydot) ydot[ts] = (fn - wd->kT * ft) / wd->cT;
      // the moment arm grows by the deflection
      double off[3] = {ft * sn->N[0], ft * sn->N[1], ft * sn->N[2]}, Mo[3];
      cross3(off, F, Mo);
      for (int d = 0; d < 3; d++) M[d] += Mo[d];
    }
    for (int d = 0; d < 3; d++) {
      if (ext) {
        ext[b][d] += F[d];
        ext[b][3 + d] += M[d];
      }
      if (W) {
        W[wi][d] = F[d];
        W[wi][3 + d] = M[d];
      }
    }
  }
}

/* the kinematics at (t, y) */
static void state_kin(const Sim* s, double t, const double* y, double* quat, double* q, double* u,
                      double* qp, tvKin* k) {
  unit_quat(y, quat);
  coords(s, t, y, q, u, qp);
  tv_dyn_kinematics(s->m, y + S_POS, quat, q, y + S_VEL, u, k);
}

/* The drivetrain's exchange at (t, y): wheel spins (relative to their mounts) and the path
 * follower's commanded rates in, motor torques out, applied as equal and opposite moments on
 * each wheel and its mount (ext, may be NULL); its state rates to ydot (may be NULL) and its
 * energy rates to edot (may be NULL). Returns tv_ev_rover_rhs's code. */
static int drivetrain(Sim* s, double t, const double* y, const tvKin* k, double (*ext)[6],
                      double* ydot, double* edot) {
  const tvModel* m = s->m;
  tvEvWheelIO* io = &s->io;
  io->n = s->nw;
  for (int wi = 0; wi < s->nw; wi++) {
    int c = s->spec->ctl[wi].spin_coord;
    io->wheel_speed[wi] = c >= 0 ? coord_rate(s, t, y, c) : 0.0;
    io->speed_command[wi] = c >= 0 ? s->ext_value[c] : 0.0;
  }
  double dummy[64];
  int rc = tv_ev_rover_rhs(s->spec->drivetrain, t, y + s->ev0, io, ydot ? ydot : dummy, edot);
  for (int wi = 0; wi < s->nw; wi++) {
    int c = s->spec->ctl[wi].spin_coord;
    if (c < 0) continue;
    s->tau[c] = io->wheel_torque[wi];
    if (!ext) continue;
    int b = m->wheel[wi].body, pb = m->body[b].parent;
    const double* R = k->R[b];
    const double* a = m->body[b].axis;
    double aw[3] = {R[0] * a[0] + R[1] * a[1] + R[2] * a[2],
                    R[3] * a[0] + R[4] * a[1] + R[5] * a[2],
                    R[6] * a[0] + R[7] * a[1] + R[8] * a[2]};
    double ratio = m->body[b].ratio != 0 ? m->body[b].ratio : 1.0;
    for (int d = 0; d < 3; d++) {
      ext[b][3 + d] += ratio * io->wheel_torque[wi] * aw[d];
      if (pb >= 0) ext[pb][3 + d] -= ratio * io->wheel_torque[wi] * aw[d];
    }
  }
  return rc;
}

static int rhs(double t, const double* y, double* ydot, void* user) {
  Sim* s = user;
  const tvModel* m = s->m;
  double quat[4], q[TV_MAX_COORDS], u[TV_MAX_COORDS], qp[TV_MAX_COORDS];
  tvKin k;
  state_kin(s, t, y, quat, q, u, qp, &k);
  double ext[TV_MAX_BODIES][6];
  memset(ext, 0, sizeof(double) * 6 * (size_t)m->nbodies);
  contact_wrenches(s, t, &k, y, ext, ydot, NULL, NULL);
  if (s->spec->drivetrain && drivetrain(s, t, y, &k, ext, ydot + s->ev0, NULL) != 0) {
    snprintf(s->fail_msg, sizeof s->fail_msg,
             "the battery cannot give the power asked at t = %.6g s", t);
    return 1; /* recoverable: CVODE retries with a smaller step */
  }
  double base_acc[6], qdd[TV_MAX_COORDS];
  if (tv_dyn_accelerations_kin(m, &k, q, u, qp, (const double(*)[6])ext, base_acc, qdd, s->tau) !=
      0) {
    snprintf(s->fail_msg, sizeof s->fail_msg, "singular mass matrix at t = %.6g s", t);
    s->rhs_fail = 1;
    return -1;
  }
  // the drive torques of free, motor-driven wheels (the dynamics reports prescribed ones)
  if (s->spec->drivetrain)
    for (int wi = 0; wi < s->nw; wi++)
      if (s->spec->ctl[wi].spin_coord >= 0)
        s->tau[s->spec->ctl[wi].spin_coord] = s->io.wheel_torque[wi];
  // base: position in the world, quaternion rate 1/2 q (0, w), body-frame accelerations
  double R0[9];
  tv_quat_to_mat(quat, R0);
  const double* vb = y + S_VEL;
  for (int r = 0; r < 3; r++)
    ydot[S_POS + r] =
        m->fixed_base ? 0.0 : R0[3 * r] * vb[3] + R0[3 * r + 1] * vb[4] + R0[3 * r + 2] * vb[5];
  double wq[4] = {0, vb[0], vb[1], vb[2]}, dq[4];
  tv_quat_mul(y + S_QUAT, wq, dq);
  for (int r = 0; r < 4; r++) ydot[S_QUAT + r] = m->fixed_base ? 0.0 : 0.5 * dq[r];
  for (int r = 0; r < 6; r++) ydot[S_VEL + r] = m->fixed_base ? 0.0 : base_acc[r];
  for (int c = 0; c < s->nc; c++) {
    int f = s->fidx[c];
    if (f < 0) continue;
    ydot[S_Q + f] = u[c];
    ydot[s_u(s) + f] = qdd[c];
  }
  for (int r = 0; r < s->n; r++)
    if (!isfinite(ydot[r])) {
      snprintf(s->fail_msg, sizeof s->fail_msg, "non-finite rate of state %d at t = %.6g s", r, t);
      return 1; /* recoverable: CVODE retries with a smaller step */
    }
  return 0;
}

static void free_sim(Sim* s) {
  for (int k = 0; k < TV_MAX_WHEELS; k++) {
    tv_contact_scratch_destroy(s->cs[k]);
    tv_force_scratch_destroy(s->fs[k]);
  }
  free(s->work);
  free(s->ysave);
}

/* contact queries and wrenches of every wheel at (t, y), in parallel; the columns stay in the
 * wheel's scratch for the commit */
typedef struct Query {
  tvPose pose;
  tvWheelMotion mo;
  tvVolumeMetrics m;
  const tvContactColumn* cols;
  size_t ncols;
  int rc;
  tvError err;
} Query;

/* wheel wi's wrench from its query Q (hub, or carcass, centre c) and what the integration
 * keeps of it (its snapshot) */
static void wheel_wrench_of(Sim* s, Query* Q, int wi, const double* c) {
  const tvModel* m = s->m;
  Snap* sn = &s->snap[wi];
  Q->rc = tv_wheel_wrench(s->t, &s->tab, m->wheel[wi].shape, &Q->pose, &Q->mo, &Q->m, Q->cols,
                          Q->ncols, &s->fp, s->fs[wi], &sn->w, &Q->err);
  sn->contact = Q->rc == TV_OK && Q->ncols > 0 && sn->w.normal > 0;
  memcpy(sn->c0, c, sizeof sn->c0);
  memcpy(sn->N, sn->w.frame + 6, 3 * sizeof(double));
  sn->fn0 = sn->w.normal;
  sn->kload = sn->w.stiffness;
  sn->kunload = sn->w.unload_stiffness;
  memcpy(sn->ncp, sn->w.cop_normal, sizeof sn->ncp);
  for (int d = 0; d < 3; d++) sn->rcop[d] = sn->w.cop[d] - c[d];
  sn->cohesion = sn->w.cohesion_force;
  sn->tanphi = sn->w.tan_phi;
  sn->K = sn->w.shear_modulus;
  sn->L = sn->w.length;
  // sinkage as terramechanics measures it: the carcass bottom below the undisturbed surface
  // (height0) under the hub, so a wheel in its own rut still reports the rut
  sn->sinkage = 0;
  int32_t ci, cj;
  if (sn->contact && s->h0 && tv_terrain_cell_of(s->t, c[0], c[1], &ci, &cj) == 0) {
    const tvGrid* g = tv_terrain_grid(s->t);
    double z0 = s->h0[(size_t)cj * (size_t)g->nx + (size_t)ci];
    double bottom = c[2] - tv_wheel_radius(m->wheel[wi].shape);
    sn->sinkage = z0 > bottom ? z0 - bottom : 0.0;
  }
  if (!sn->contact) sn->fn0 = 0;
}

static int query_all(Sim* s, double t, const double* y, Query* qr, tvKin* kin_out, tvError* err) {
  const tvModel* m = s->m;
  double quat[4], q[TV_MAX_COORDS], u[TV_MAX_COORDS], qp[TV_MAX_COORDS];
  unit_quat(y, quat);
  coords(s, t, y, q, u, qp);
  tvKin k;
  tv_dyn_kinematics(m, y + S_POS, quat, q, y + S_VEL, u, &k);
  if (kin_out) *kin_out = k;
  tvContactOptions o = tv_contact_options_default();
  o.want_columns = 1;
  // the hypervolume wrench sums each column's own pressure (its soil, its state): the engine's
  // V_n (a pow per column) is not needed, nor the penetration's centroid and inertia, nor its
  // normal (the force model's is the undisturbed surface's under the columns)
  o.exponent = 0.0;
  o.want_moments = 0;
  o.want_normal = 0;
  int threads = s->spec->threads > 1 ? s->spec->threads : 1;
  // the costliest wheels first (by the columns each visited last step): the threads then end
  // together; each wheel's result is its own whatever the order
  int order[TV_MAX_WHEELS];
  int64_t cost[TV_MAX_WHEELS];
  for (int wi = 0; wi < s->nw; wi++) cost[wi] = qr[wi].m.columns_visited;
  tv_order_by_cost(s->nw, cost, order);
  // the queries in that order, then their wrenches, as tasks handed out in turn (a wrench waits
  // for its query: 1 done, 2 failed): the shorter tasks last, so the threads end closer together
  int next = 0, queried[TV_MAX_WHEELS] = {0};
  double c_of[TV_MAX_WHEELS][3];
#pragma omp parallel num_threads(threads) if (threads > 1)
  for (;;) {
    int task;
#pragma omp atomic capture seq_cst
    task = next++;
    if (task >= 2 * s->nw) break;
    int wi = order[task % s->nw];
    Query* Q = &qr[wi];
    if (task >= s->nw) {
      if (tv_wait_flag(&queried[wi]) == 1) wheel_wrench_of(s, Q, wi, c_of[wi]);
      continue;
    }
    double* c = c_of[wi];
    int b = m->wheel[wi].body;
    body_motion(&k, b, Q->mo.vel, Q->mo.omega);
    int ts = s->tyre_state[wi];
    for (int d = 0; d < 3; d++) c[d] = k.p[b][d];
    // the carcass of a tyre: its deflection above the hub along the last contact normal (or
    // straight up before any contact)
    if (ts >= 0) {
      const double* N = s->snap[wi].contact ? s->snap[wi].N : (const double[3]){0, 0, 1};
      for (int d = 0; d < 3; d++) c[d] += y[ts] * N[d];
    }
    Q->pose.pos[0] = c[0];
    Q->pose.pos[1] = c[1];
    Q->pose.pos[2] = c[2];
    // the body's rotation as a quaternion (the wheel frame is the body frame)
    const double* R = k.R[b];
    double tr = R[0] + R[4] + R[8], qw, qx, qy, qz;
    if (tr > 0) {
      double S = sqrt(tr + 1.0) * 2;
      qw = 0.25 * S, qx = (R[7] - R[5]) / S, qy = (R[2] - R[6]) / S, qz = (R[3] - R[1]) / S;
    } else if (R[0] > R[4] && R[0] > R[8]) {
      double S = sqrt(1.0 + R[0] - R[4] - R[8]) * 2;
      qw = (R[7] - R[5]) / S, qx = 0.25 * S, qy = (R[1] + R[3]) / S, qz = (R[2] + R[6]) / S;
    } else if (R[4] > R[8]) {
      double S = sqrt(1.0 + R[4] - R[0] - R[8]) * 2;
      qw = (R[2] - R[6]) / S, qx = (R[1] + R[3]) / S, qy = 0.25 * S, qz = (R[5] + R[7]) / S;
    } else {
      double S = sqrt(1.0 + R[8] - R[0] - R[4]) * 2;
      qw = (R[3] - R[1]) / S, qx = (R[2] + R[6]) / S, qy = (R[5] + R[7]) / S, qz = 0.25 * S;
    }
    Q->pose.quat[0] = qw;
    Q->pose.quat[1] = qx;
    Q->pose.quat[2] = qy;
    Q->pose.quat[3] = qz;
    tv_error_clear(&Q->err);
    Q->rc = tv_contact_query(s->t, m->wheel[wi].shape, &Q->pose, &o, s->cs[wi], &Q->m, &Q->err);
    if (Q->rc == TV_OK) Q->cols = tv_contact_columns(s->cs[wi], &Q->ncols);
#pragma omp atomic write seq_cst
    queried[wi] = Q->rc == TV_OK ? 1 : 2;
  }
  for (int wi = 0; wi < s->nw; wi++)
    if (qr[wi].rc != TV_OK) {
      if (err) *err = qr[wi].err;
      return qr[wi].rc;
    }
  return TV_OK;
}

/* the soil deformation of the step that ends at these queries, wheel by wheel */
/* one step's commits as tv_wheel_commit_batch takes them */
typedef struct CommitIn {
  const tvWheel* ws[TV_MAX_WHEELS];
  tvPose poses[TV_MAX_WHEELS];
  tvWheelMotion mo[TV_MAX_WHEELS];
  tvVolumeMetrics m[TV_MAX_WHEELS];
  const tvContactColumn* cols[TV_MAX_WHEELS];
  size_t ncols[TV_MAX_WHEELS];
} CommitIn;

static void commit_inputs(const Sim* s, const Query* qr, CommitIn* ci) {
  for (int wi = 0; wi < s->nw; wi++) {
    const Query* Q = &qr[wi];
    ci->ws[wi] = s->m->wheel[wi].shape;
    ci->poses[wi] = Q->pose;
    ci->mo[wi] = Q->mo;
    ci->m[wi] = Q->m;
    ci->cols[wi] = Q->cols;
    ci->ncols[wi] = Q->ncols;
  }
}

static int commit_all(Sim* s, Query* qr, double dt, tvSoilBalance* bal, int threads, tvError* err) {
  // as one after another in wheel order, those far apart at once
  CommitIn ci;
  commit_inputs(s, qr, &ci);
  int rc =
      tv_wheel_commit_batch(s->t, &s->tab, s->nw, ci.ws, ci.poses, ci.mo, ci.m, ci.cols, ci.ncols,
                            &s->fp, dt, s->spec->bulldozing, s->fs, bal, threads, err);
  if (rc != TV_OK) return rc;
  tv_soil_step_end(s->t);
  return TV_OK;
}

/* ---- path following: pure pursuit on the chassis, Ackermann angles for steered wheels ---- */

static void controller(Sim* s, const tvKin* k, double t, double dt, double* speed_target) {
  const tvSimSpec* sp = s->spec;
  if (sp->npath < 2) return;
  const double* p = k->p[0];
  const double* R = k->R[0];
  double yaw = atan2(R[3], R[0]);
  // the nearest path point ahead, then the point a lookahead further along
  double best = INFINITY;
  int seg = 0;
  double segt = 0;
  for (int i = 0; i + 1 < sp->npath; i++) {
    double ax = sp->path[i][0], ay = sp->path[i][1], bx = sp->path[i + 1][0],
           by = sp->path[i + 1][1];
    double dx = bx - ax, dy = by - ay, l2 = dx * dx + dy * dy;
    double u = l2 > 0 ? ((p[0] - ax) * dx + (p[1] - ay) * dy) / l2 : 0;
    if (u < 0) u = 0;
    if (u > 1) u = 1;
    double ex = ax + u * dx - p[0], ey = ay + u * dy - p[1], d = ex * ex + ey * ey;
    if (d < best) best = d, seg = i, segt = u;
  }
  double la = sp->lookahead, rest = la;
  double gx = sp->path[sp->npath - 1][0], gy = sp->path[sp->npath - 1][1];
  for (int i = seg; i + 1 < sp->npath; i++) {
    double ax = sp->path[i][0], ay = sp->path[i][1], bx = sp->path[i + 1][0],
           by = sp->path[i + 1][1];
    double len = hypot(bx - ax, by - ay), from = i == seg ? segt * len : 0;
    if (len - from >= rest) {
      double u = (from + rest) / len;
      gx = ax + u * (bx - ax);
      gy = ay + u * (by - ay);
      break;
    }
    rest -= len - from;
  }
  double dxw = gx - p[0], dyw = gy - p[1];
  double lx = cos(yaw) * dxw + sin(yaw) * dyw, ly = -sin(yaw) * dxw + cos(yaw) * dyw;
  double dist = hypot(lx, ly);
  double kappa = dist > 1e-6 ? 2.0 * ly / (dist * dist) : 0.0;
  double end = hypot(sp->path[sp->npath - 1][0] - p[0], sp->path[sp->npath - 1][1] - p[1]);
  double v = sp->speed * (t < sp->ramp ? t / sp->ramp : 1.0);
  if (end < 0.5 && seg == sp->npath - 2) v *= end / 0.5; /* slow into the goal */
  *speed_target = v;
  for (int wi = 0; wi < s->nw; wi++) {
    const tvSimWheelCtl* wc = &sp->ctl[wi];
    double x = wc->x, y = wc->y;
    double steer = 0, ratio = 1;
    if (wc->steer_coord >= 0 && fabs(kappa) > 1e-9) {
      steer = atan2(kappa * x, 1 - kappa * y);
      ratio = hypot(1 - kappa * y, kappa * x);
    } else {
      ratio = 1 - kappa * y;
    }
    if (wc->steer_coord >= 0) {
      // steering rate limited, so the angles move smoothly from step to step
      double prev = s->ext_value[wc->steer_coord], lim = sp->steer_rate * dt;
      double d = steer - prev;
      if (d > lim) d = lim;
      if (d < -lim) d = -lim;
      s->ext_value[wc->steer_coord] = prev + d;
    }
    if (wc->spin_coord >= 0) s->ext_value[wc->spin_coord] = v * ratio / wc->radius;
  }
}

tvSimSpec tv_sim_spec_default(void) {
  tvSimSpec s;
  memset(&s, 0, sizeof s);
  s.force = tv_force_params_default();
  // Hunt-Crossley damping of the hub along the contact normal (frozen_wrench). The soil's
  // elastic branch (Ke) is stiff; undamped, a rover's wheels ring on it and CVODE follows the
  // ringing with 0.3 ms steps (3x slower). 50 s/m damps it; it also resists sinking at 2 % per
  // cm/s of sinking speed, which slows the proposal vehicle's drop from 0.6 m, so those
  // scenarios set 0 (the seed's tyre has its own damper).
  s.force.cv = 50.0;
  s.duration = 5.0;
  s.rtol = 1e-5;
  s.atol = 1e-7;
  // The rates' absolute tolerance, looser than the positions': an error in a position costs the
  // contact's elastic stiffness (Ke x patch, about 1e8 N/m for a rover wheel on dry sand) times
  // it, an error in a rate only the damping (force.cv x load, about 3e4 N s/m) times it, so
  // 1e-5 m/s (0.3 N) still holds the forces 30x tighter than atol 1e-7 m (10 N) does. With 1e-7
  // on the rates CVODE followed every rate's ringing to 0.1 um/s.
  s.atol_rate = 1e-5;
  s.max_step = 0.01;
  s.macro_step = 0.01;
  s.max_travel = 0.2;
  s.blend = 1;
  s.max_solver_steps = 100000;
  s.every = 0.05;
  s.threads = 1;
  s.lookahead = 1.0;
  s.ramp = 2.0;
  s.steer_rate = 0.5;
  for (int k = 0; k < TV_MAX_WHEELS; k++) s.ctl[k].steer_coord = s.ctl[k].spin_coord = -1;
  return s;
}

static void record(const Sim* s, const tvKin* k, double t, const double* y, tvSimRecord* r) {
  memset(r, 0, sizeof *r);
  r->t = t;
  memcpy(r->pos, k->p[0], sizeof r->pos);
  const double* R = k->R[0];
  r->rpy[2] = atan2(R[3], R[0]);
  r->rpy[1] = asin(fmax(-1.0, fmin(1.0, -R[6])));
  r->rpy[0] = atan2(R[7], R[8]);
  double v[3], w[3];
  body_motion(k, 0, v, w);
  memcpy(r->vel, v, sizeof v);
  memcpy(r->omega, w, sizeof w);
  tv_dyn_mass_centre(s->m, k, r->com);
  for (int wi = 0; wi < s->nw && wi < TV_MAX_WHEELS; wi++) {
    const Snap* sn = &s->snap[wi];
    // the mean over the step just done (the snapshot's own at the start)
    if (s->have_mean) {
      memcpy(r->wheel[wi].force, s->mean_w[wi], sizeof r->wheel[wi].force);
      memcpy(r->wheel[wi].moment, s->mean_w[wi] + 3, sizeof r->wheel[wi].moment);
    } else {
      memcpy(r->wheel[wi].force, sn->w.force, sizeof r->wheel[wi].force);
      memcpy(r->wheel[wi].moment, sn->w.moment, sizeof r->wheel[wi].moment);
    }
    r->wheel[wi].sinkage = sn->sinkage;
    r->wheel[wi].slip = sn->w.slip;
    r->wheel[wi].slip_angle = sn->w.slip_angle;
    int ts = s->tyre_state[wi];
    r->wheel[wi].deflection = ts >= 0 ? y[ts] : 0.0;
    const tvSimWheelCtl* wc = &s->spec->ctl[wi];
    r->wheel[wi].torque = wc->spin_coord >= 0 ? s->tau[wc->spin_coord] : 0.0;
    r->wheel[wi].motor_current = s->spec->drivetrain ? s->io.motor_current[wi] : 0.0;
  }
  if (s->spec->drivetrain) {
    r->has_drivetrain = 1;
    r->soc = s->io.soc;
    r->battery_voltage = s->io.battery_voltage;
    r->battery_current = s->io.battery_current;
    r->battery_energy =
        s->energy[TV_EV_RE_CHEM] - s->energy[TV_EV_RE_BATT_LOSS] - s->energy[TV_EV_RE_CP];
  }
}

/* CVODE over one macro step from (tcur, y) to tcur + dt (*treached), integrating the wheels'
 * wrenches (trapezoids over the solver's own steps) into qsum and the drivetrain's energies */
static int integrate_once(Sim* s, tvEvOde* ode, double tcur, double dt, double teps, double* y,
                          double* qsum, double* treached_out, int cold, tvError* err) {
  const tvSimSpec* spec = s->spec;
  if (cold && tv_ev_ode_restart(ode, tcur, y, err) != TV_OK) return TV_ERR_NUMERIC;
  s->started = 1;
  double treached = tcur, W0[TV_MAX_WHEELS][6], W1[TV_MAX_WHEELS][6];
  double E0[TV_EV_RE_COUNT] = {0}, E1[TV_EV_RE_COUNT] = {0};
  {
    double quat[4], q[TV_MAX_COORDS], u[TV_MAX_COORDS], qp[TV_MAX_COORDS];
    tvKin k0;
    state_kin(s, tcur, y, quat, q, u, qp, &k0);
    contact_wrenches(s, tcur, &k0, y, NULL, NULL, W0, NULL);
    if (spec->drivetrain) drivetrain(s, tcur, y, &k0, NULL, NULL, E0);
  }
  int rc = 0;
  long nsteps = 0;
  while (treached < tcur + dt - 0.5 * teps) {
    double tprev = treached;
    if (++nsteps > spec->max_solver_steps) {
      rc = tv_error_set(
          err, TV_ERR_NUMERIC,
          "CVODE took more than %ld steps between t = %.6g s and %.6g s, stopped at t = %.9g s",
          spec->max_solver_steps, tcur, tcur + dt, treached);
      break;
    }
    rc = tv_ev_ode_step(ode, tcur + dt, &treached, y, err);
    if (rc < 0) break;
    double quat[4], q[TV_MAX_COORDS], u[TV_MAX_COORDS], qp[TV_MAX_COORDS];
    tvKin k1;
    state_kin(s, treached, y, quat, q, u, qp, &k1);
    contact_wrenches(s, treached, &k1, y, NULL, NULL, W1, NULL);
    double h = treached - tprev;
    if (spec->drivetrain) {
      drivetrain(s, treached, y, &k1, NULL, NULL, E1);
      for (int e = 0; e < TV_EV_RE_COUNT; e++) s->energy[e] += 0.5 * h * (E0[e] + E1[e]);
      memcpy(E0, E1, sizeof E0);
    }
    for (int wi = 0; wi < s->nw; wi++)
      for (int d = 0; d < 6; d++) qsum[6 * wi + d] += 0.5 * h * (W0[wi][d] + W1[wi][d]);
    memcpy(W0, W1, sizeof W0);
  }
  *treached_out = treached;
  if (rc < 0) {
    // say where and in what state
    char why[300];
    snprintf(why, sizeof why, "%.299s", err ? err->msg : "");
    return tv_error_set(
        err, TV_ERR_NUMERIC,
        "sim: integration failed: %s; chassis at (%.4f, %.4f, %.4f) m moving (%.4f, %.4f, "
        "%.4f) m/s",
        why, y[0], y[1], y[2], y[S_VEL + 3], y[S_VEL + 4], y[S_VEL + 5]);
  }
  return TV_OK;
}

/* Held, the frozen contacts jump at each step: a cold restart, whose own first step fits the
 * jump. Blended, the contacts' wrenches are continuous across the step (only their slopes
 * change): CVODE goes on with its order, step and Jacobian. What the blend does not smooth (a
 * controller's new command to a drivetrain, a first touch under tight tolerances) can still
 * defeat the carried-over history: then the step again from where it began, cold. */
static int integrate_step(Sim* s, tvEvOde* ode, double tcur, double dt, double teps, double* y,
                          double* qsum, double* treached_out, tvError* err) {
  if (!s->blend || !s->started)
    return integrate_once(s, ode, tcur, dt, teps, y, qsum, treached_out, 1, err);
  double q0[6 * TV_MAX_WHEELS], e0[TV_EV_RE_COUNT];
  memcpy(s->ysave, y, (size_t)s->n * sizeof *y);
  memcpy(q0, qsum, sizeof q0);
  memcpy(e0, s->energy, sizeof e0);
  int rc = integrate_once(s, ode, tcur, dt, teps, y, qsum, treached_out, 0, err);
  if (rc >= 0) return rc;
  memcpy(y, s->ysave, (size_t)s->n * sizeof *y);
  memcpy(qsum, q0, sizeof q0);
  memcpy(s->energy, e0, sizeof e0);
  s->cold_retries++;
  if (err) tv_error_clear(err);
  return integrate_once(s, ode, tcur, dt, teps, y, qsum, treached_out, 1, err);
}

int tv_sim_run(const tvSimSpec* spec, tvModel* m, tvTerrain* t, tvSimCallback cb, void* user,
               tvSimSummary* sum, tvError* err) {
  memset(sum, 0, sizeof *sum);
  Sim s;
  memset(&s, 0, sizeof s);
  s.m = m;
  s.spec = spec;
  s.t = t;
  s.tab = spec->soils;
  s.fp = spec->force;
  s.blend = spec->blend;
  s.nc = m->ncoords;
  s.nw = m->nwheels;
  if (s.nw < 1) return tv_error_set(err, TV_ERR_INVALID, "sim: the vehicle has no wheels");
  for (int k = 0; k < s.tab.count; k++)
    if (tv_soil_check(&s.tab.soil[k], err) != TV_OK) return err ? err->code : TV_ERR_INVALID;
  if (!(spec->macro_step > 0) || !(spec->duration > 0) || !(spec->rtol > 0) || !(spec->atol > 0))
    return tv_error_set(
        err, TV_ERR_INVALID,
        "sim: duration %g s, macro step %g s, rtol %g, atol %g: all must be positive",
        spec->duration, spec->macro_step, spec->rtol, spec->atol);
  if (s.fp.model == TV_FORCE_DISTRIBUTED)
    return tv_error_set(err, TV_ERR_UNSUPPORTED,
                        "sim: force model distributed is for the wheel rig; the simulation takes "
                        "volumetric or hypervolume");
  int rc = tv_soil_prepare(t, err);
  if (rc != TV_OK) return rc;
  s.h0 = tv_terrain_layer_const(t, "height0", NULL);
  for (int c = 0; c < s.nc; c++) s.fidx[c] = m->coord[c].drive == TV_DRIVE_FREE ? s.nf++ : -1;
  s.n = S_Q + 2 * s.nf;
  if (spec->drivetrain) {
    s.ev0 = s.n;
    s.nev = tv_ev_rover_state_count(spec->drivetrain);
    s.n += s.nev;
    if (s.nev > 64 || s.nw > TV_EV_MAX_WHEELS)
      return tv_error_set(
          err, TV_ERR_INVALID,
          "sim: a drivetrain of %d states for %d wheels, expected at most 64 and %d", s.nev, s.nw,
          TV_EV_MAX_WHEELS);
  }
  for (int wi = 0; wi < s.nw; wi++) {
    s.tyre_state[wi] = m->wheel[wi].kT > 0 ? s.n++ : -1;
    s.cs[wi] = tv_contact_scratch_create();
    s.fs[wi] = tv_force_scratch_create();
  }
  double* y = calloc((size_t)s.n, sizeof(double));
  double* atol = calloc((size_t)s.n, sizeof(double));
  s.ysave = calloc((size_t)s.n, sizeof(double));
  if (!y || !atol || !s.ysave) {
    free(y);
    free(atol);
    free_sim(&s);
    return tv_error_set(err, TV_ERR_NOMEM, "sim: out of memory");
  }
  // initial state: the base pose and speed, coordinates at rest
  memcpy(y + S_POS, spec->start_pos, 3 * sizeof(double));
  tvPose p0 = tv_pose_from_euler(0, 0, 0, 0, 0, spec->start_yaw);
  memcpy(y + S_QUAT, p0.quat, 4 * sizeof(double));
  y[S_VEL + 3] = spec->start_speed;
  for (int c = 0; c < s.nc; c++) {
    if (s.fidx[c] >= 0) y[S_Q + s.fidx[c]] = spec->start_q[c];
    s.q_macro[c] = spec->start_q[c];
  }
  if (spec->drivetrain) tv_ev_rover_initial(spec->drivetrain, y + s.ev0);
  for (int r = 0; r < s.n; r++) atol[r] = spec->atol;
  double atol_rate = spec->atol_rate > 0 ? spec->atol_rate : spec->atol;
  for (int r = S_VEL; r < S_VEL + 6; r++) atol[r] = atol_rate;
  for (int r = s_u(&s); r < s_u(&s) + s.nf; r++) atol[r] = atol_rate;
  tvEvOdeOptions oo;
  memset(&oo, 0, sizeof oo);
  oo.rtol = spec->rtol;
  oo.atol = atol;
  oo.max_step = spec->max_step;
  oo.adams = spec->adams;
  oo.fixed_point = spec->fixed_point;
  oo.max_steps = 200000;

  tvEvOde* ode = tv_ev_ode_create(s.n, rhs, &s, &oo, 0.0, y, err);
  free(atol);
  if (!ode) {
    free(y);
    free_sim(&s);
    return err ? err->code : TV_ERR_NUMERIC;
  }
  Query qr[TV_MAX_WHEELS];
  memset(qr, 0, sizeof qr);
  double qsum[6 * TV_MAX_WHEELS] = {0}, t_out = 0.0;
  double tcur = 0.0, next_out = 0.0, dt_prev = 0.0, t0 = tv_now(), speed = 0.0;
  double last_xy[2] = {y[0], y[1]}, slip_sum = 0.0, slip_time = 0.0;
  tvKin kin;
  long macro = 0;
  // times closer than this are the same time (sums of steps drift by rounding: a run must not
  // end in a sliver of a step that no solver can take)
  const double teps = 1e-9 * fmax(1.0, spec->duration);
  rc = TV_OK;
  for (;;) {
    // contacts at the step's start, on the soil as it is
    double tq0 = tv_now();
    if (s.blend) memcpy(s.snap_prev, s.snap, sizeof s.snap);
    rc = query_all(&s, tcur, y, qr, &kin, err);
    sum->wall_contacts += tv_now() - tq0;
    if (rc != TV_OK) break;
    if (s.blend) {
      // the wrench the last step's contacts give here, against the new ones: the difference
      // fades out over the step, so the force is continuous in time
      double Wn[TV_MAX_WHEELS][6], Wo[TV_MAX_WHEELS][6], fnn[TV_MAX_WHEELS], fno[TV_MAX_WHEELS];
      s.blend = 0;
      contact_wrenches(&s, tcur, &kin, y, NULL, NULL, Wn, fnn);
      Snap keep[TV_MAX_WHEELS];
      memcpy(keep, s.snap, sizeof keep);
      memcpy(s.snap, s.snap_prev, sizeof keep);
      if (macro > 0) contact_wrenches(&s, tcur, &kin, y, NULL, NULL, Wo, fno);
      memcpy(s.snap, keep, sizeof keep);
      s.blend = 1;
      for (int wi = 0; wi < s.nw; wi++) {
        for (int d = 0; d < 6; d++) s.dW[wi][d] = macro > 0 ? Wo[wi][d] - Wn[wi][d] : 0.0;
        s.dW[wi][6] = macro > 0 ? fno[wi] - fnn[wi] : 0.0;
      }
    }
    // a wheel off the terrain has nothing under it: stop rather than fall
    for (int wi = 0; wi < s.nw && rc == TV_OK; wi++) {
      const double* p = kin.p[m->wheel[wi].body];
      int32_t ci, cj;
      if (tv_terrain_cell_of(t, p[0], p[1], &ci, &cj) != 0) {
        const tvGrid* g = tv_terrain_grid(t);
        rc = tv_error_set(err, TV_ERR_INVALID,
                          "sim: wheel %s left the terrain at t = %.4f s at (%.3f, %.3f) m (the "
                          "terrain covers x %.3f "
                          "to %.3f, y %.3f to %.3f m)",
                          m->wheel[wi].name, tcur, p[0], p[1], g->x0, g->x0 + g->nx * g->cell,
                          g->y0, g->y0 + g->ny * g->cell);
      }
    }
    if (rc != TV_OK) break;
    for (int wi = 0; wi < s.nw; wi++)
      if (s.snap[wi].sinkage > sum->peak_sinkage) sum->peak_sinkage = s.snap[wi].sinkage;
    // a right-hand side at the start fills the drive torques for the record
    if (rhs(tcur, y, s.work ? s.work : (s.work = calloc((size_t)s.n, sizeof(double))), &s) < 0) {
      rc = tv_error_set(err, TV_ERR_NUMERIC, "sim: %s", s.fail_msg);
      break;
    }
    if (tcur >= next_out - teps || tcur >= spec->duration - teps) {
      tvSimRecord rec;
      record(&s, &kin, tcur, y, &rec);
      if (cb && cb(user, &rec) != 0) {
        // the soil as it was when the output stopped the run
        if (dt_prev > 0)
          commit_all(&s, qr, dt_prev, &sum->soil, spec->threads > 1 ? spec->threads : 1, NULL);
        rc = tv_error_set(err, TV_ERR_IO, "sim: stopped by the output at t = %.4f s", tcur);
        break;
      }
      next_out += spec->every;
    }
    if (macro == 0 && spec->drivetrain) sum->soc_start = s.io.soc;
    // energy at the wheels: the drives' power over the step just done
    for (int wi = 0; wi < s.nw; wi++) {
      int c = spec->ctl[wi].spin_coord;
      if (c < 0) continue;
      sum->wheel_energy += s.tau[c] * coord_rate(&s, tcur, y, c) * dt_prev;
    }
    // distance and the mean slip of the wheels in contact
    sum->distance += hypot(y[0] - last_xy[0], y[1] - last_xy[1]);
    last_xy[0] = y[0];
    last_xy[1] = y[1];
    for (int wi = 0; wi < s.nw; wi++)
      if (s.snap[wi].contact) {
        slip_sum += fabs(s.snap[wi].w.slip) * dt_prev;
        slip_time += dt_prev;
      }
    if (tcur >= spec->duration - teps) {
      // the last step's deformation
      if (dt_prev > 0)
        rc = commit_all(&s, qr, dt_prev, &sum->soil, spec->threads > 1 ? spec->threads : 1, err);
      break;
    }
    double dt = spec->macro_step;
    // the soil is frozen over a step: a wheel should not cross more than max_travel cells of it
    // (the contact's slip velocity counts, a spinning wheel digs as it turns)
    if (spec->max_travel > 0) {
      double vmax = 0;
      for (int wi = 0; wi < s.nw; wi++) {
        if (!s.snap[wi].contact) continue;
        double v[3], w[3];
        body_motion(&kin, m->wheel[wi].body, v, w);
        double vr =
            sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]) * tv_wheel_radius(m->wheel[wi].shape);
        vmax = fmax(vmax, fmax(hypot(v[0], v[1]), vr));
      }
      double lim = spec->max_travel * tv_terrain_grid(t)->cell / fmax(vmax, 1e-9);
      if (dt > lim) dt = fmax(lim, 1e-5);
    }
    // and land on the output times in equal steps, each within 2 % of the limit (a sliver of a
    // step before each output would cost a query, a commit and a restart for nothing)
    if (next_out > tcur + teps) {
      double rem = next_out - tcur;
      double n = ceil(rem / (1.02 * dt) - 1e-9);
      dt = rem / (n > 1 ? n : 1);
    }
    if (tcur + dt > spec->duration) dt = spec->duration - tcur;
    // the previous step's deformation and this step's integration at once: the integration
    // reads only the frozen contacts, never the soil. The commits are handed out wheel by
    // wheel (tv_commit_batch_work, the bits of the serial order) to the second thread, and
    // to the first once its integration is done; with one thread, one after the other
    int crc = TV_OK;
    tvError cerr;
    tv_error_clear(&cerr);
    double treached = tcur;
    int threads = spec->threads > 1 ? spec->threads : 1;
    CommitIn ci;
    tvCommitBatch batch;
    memset(&batch, 0, sizeof batch);
    if (dt_prev > 0) {
      commit_inputs(&s, qr, &ci);
      crc = tv_commit_batch_begin(&batch, s.t, &s.tab, s.nw, ci.ws, ci.poses, ci.mo, ci.m, ci.cols,
                                  ci.ncols, &s.fp, dt_prev, spec->bulldozing, s.fs, &cerr);
    }
    if (crc != TV_OK) {
      if (err) *err = cerr;
      rc = crc;
      break;
    }
    double commit_time = 0.0;
#pragma omp parallel num_threads(2) if (threads > 1 && batch.n > 0)
    {
      if (omp_get_thread_num() == 0) {
        controller(&s, &kin, tcur, dt, &speed);
        s.dt_macro = dt;
        double ti0 = tv_now();
        rc = integrate_step(&s, ode, tcur, dt, teps, y, qsum, &treached, err);
        sum->wall_integration += tv_now() - ti0;
      }
      double tc0 = tv_now();
      tv_commit_batch_work(&batch);
      double tc = tv_now() - tc0;
#pragma omp atomic
      commit_time += tc;
    }
    sum->wall_commit += commit_time;
    if (batch.n > 0) {
      crc = tv_commit_batch_end(&batch, &sum->soil, &cerr);
      if (crc == TV_OK) tv_soil_step_end(s.t);
    }
    if (crc != TV_OK) {
      if (err) *err = cerr;
      rc = crc;
      break;
    }
    if (rc < 0) break;
    rc = TV_OK;
    // the mean wrenches since the last output: over a whole output interval, since a step cut
    // short to land on an output time would see only the stiff start of its frozen contact
    if (treached >= next_out - teps && treached > t_out) {
      for (int wi = 0; wi < s.nw; wi++)
        for (int d = 0; d < 6; d++) s.mean_w[wi][d] = qsum[6 * wi + d] / (treached - t_out);
      memset(qsum, 0, sizeof qsum);
      t_out = treached;
      s.have_mean = 1;
    }
    // keep the quaternion on the unit sphere between held steps (CVODE restarts from y); a
    // blended run goes on from CVODE's own state, whose quaternion keeps its norm to the
    // tolerance (its rate q (0, w) / 2 is tangent to the sphere), and every reader normalises
    if (!s.blend) tv_quat_normalize(y + S_QUAT);
    dt_prev = treached - tcur;
    tcur = treached;
    macro_start(&s, tcur);
    macro++;
    if (spec->progress) spec->progress(user, tcur, spec->duration, tv_now() - t0);
  }
  sum->sim_time = tcur;
  sum->mean_slip = slip_time > 0 ? slip_sum / slip_time : 0.0;
  sum->wall_time = tv_now() - t0;
  sum->real_time_factor = sum->wall_time > 0 ? tcur / sum->wall_time : 0;
  sum->steps = macro;
  sum->solver_steps = tv_ev_ode_steps(ode);
  sum->cold_retries = s.cold_retries;
  sum->rhs_evals = tv_ev_ode_rhs_evals(ode);
  memcpy(sum->final_position, y + S_POS, sizeof sum->final_position);
  sum->failed = rc != TV_OK;
  if (spec->drivetrain) {
    sum->has_drivetrain = 1;
    memcpy(sum->drive_energy, s.energy, sizeof s.energy);
    sum->battery_energy =
        s.energy[TV_EV_RE_CHEM] - s.energy[TV_EV_RE_BATT_LOSS] - s.energy[TV_EV_RE_CP];
    sum->battery_per_metre = sum->distance > 0 ? sum->battery_energy / sum->distance : 0.0;
    sum->motor_energy = sum->battery_energy + s.energy[TV_EV_RE_SOLAR] - s.energy[TV_EV_RE_AUX];
    sum->motor_per_metre = sum->distance > 0 ? sum->motor_energy / sum->distance : 0.0;
    sum->soc_end = s.io.soc;
  }
  tv_ev_ode_destroy(ode);
  free(y);
  free_sim(&s);
  return rc;
}
