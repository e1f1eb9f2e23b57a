/* vehicle_dynamics.c: equations of motion of a tree of rigid bodies on a floating chassis, in
 * minimal coordinates (Featherstone's spatial algebra):
 *   M(q) qdd + C(q, qd) = tau + J^T f_ext
 * the mass matrix M by the composite-rigid-body algorithm, the bias C (Coriolis, centrifugal,
 * gravity, external wrenches) by the recursive Newton-Euler algorithm with zero accelerations.
 * Joints may share a coordinate with a ratio (a rocker differential: q_left = -q_right), and
 * coordinates may be prescribed (motion drivers); the free block of M is then solved, the
 * prescribed accelerations moved to the right-hand side. */
#include <math.h>
#include <string.h>

#include "vehicle_internal.h"

/* ---- 3-vectors and 3x3 matrices (row-major) ---- */

static void cross3(const double* a, const double* b, double* o) {
  double x = a[1] * b[2] - a[2] * b[1], y = a[2] * b[0] - a[0] * b[2],
         z = a[0] * b[1] - a[1] * b[0];
  o[0] = x;
  o[1] = y;
  o[2] = z;
}

static void mat_vec(const double* M, const double* v, double* o) {
  double x = M[0] * v[0] + M[1] * v[1] + M[2] * v[2];
  double y = M[3] * v[0] + M[4] * v[1] + M[5] * v[2];
  double z = M[6] * v[0] + M[7] * v[1] + M[8] * v[2];
  o[0] = x;
  o[1] = y;
  o[2] = z;
}

static void mat_tvec(const double* M, const double* v, double* o) {
  double x = M[0] * v[0] + M[3] * v[1] + M[6] * v[2];
  double y = M[1] * v[0] + M[4] * v[1] + M[7] * v[2];
  double z = M[2] * v[0] + M[5] * v[1] + M[8] * v[2];
  o[0] = x;
  o[1] = y;
  o[2] = z;
}

static void mat_mul(const double* A, const double* B, double* o) {
  double t[9];
  for (int r = 0; r < 3; r++)
    for (int c = 0; c < 3; c++)
      t[3 * r + c] = A[3 * r] * B[c] + A[3 * r + 1] * B[3 + c] + A[3 * r + 2] * B[6 + c];
  memcpy(o, t, sizeof t);
}

/* rotation by angle about a unit axis (Rodrigues) */
static void axis_rot(const double* a, double q, double* R) {
  double c = cos(q), s = sin(q), t = 1 - c;
  R[0] = c + a[0] * a[0] * t;
  R[1] = a[0] * a[1] * t - a[2] * s;
  R[2] = a[0] * a[2] * t + a[1] * s;
  R[3] = a[1] * a[0] * t + a[2] * s;
  R[4] = c + a[1] * a[1] * t;
  R[5] = a[1] * a[2] * t - a[0] * s;
  R[6] = a[2] * a[0] * t - a[1] * s;
  R[7] = a[2] * a[1] * t + a[0] * s;
  R[8] = c + a[2] * a[2] * t;
}

/* ---- spatial algebra: motion (w, v), force (n, f), 6x6 matrices row-major ---- */

static void m6_vec(const double* X, const double* v, double* o) {
  double t[6];
  for (int i = 0; i < 6; i++) {
    double s = 0;
    for (int j = 0; j < 6; j++) s += X[6 * i + j] * v[j];
    t[i] = s;
  }
  memcpy(o, t, sizeof t);
}

/* motion cross motion */
static void crm(const double* a, const double* b, double* o) {
  double w[3], v[3], t[3];
  cross3(a, b, w);
  cross3(a, b + 3, v);
  cross3(a + 3, b, t);
  o[0] = w[0];
  o[1] = w[1];
  o[2] = w[2];
  o[3] = v[0] + t[0];
  o[4] = v[1] + t[1];
  o[5] = v[2] + t[2];
}

/* motion cross force */
static void crf(const double* a, const double* f, double* o) {
  double n[3], t[3], g[3];
  cross3(a, f, n);
  cross3(a + 3, f + 3, t);
  cross3(a, f + 3, g);
  o[0] = n[0] + t[0];
  o[1] = n[1] + t[1];
  o[2] = n[2] + t[2];
  o[3] = g[0];
  o[4] = g[1];
  o[5] = g[2];
}

/* spatial inertia at the body origin from mass, com and the inertia about the com */
static void spatial_inertia(const tvBody* b, double* I) {
  const double* c = b->com;
  double m = b->mass;
  double cx[9] = {0, -c[2], c[1], c[2], 0, -c[0], -c[1], c[0], 0};
  double cc[9];
  // Ic + m [c]x [c]x^T
  double cxt[9] = {cx[0], cx[3], cx[6], cx[1], cx[4], cx[7], cx[2], cx[5], cx[8]};
  mat_mul(cx, cxt, cc);
  memset(I, 0, 36 * sizeof(double));
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 3; j++) {
      I[6 * i + j] = b->inertia[3 * i + j] + m * cc[3 * i + j];
      I[6 * i + j + 3] = m * cx[3 * i + j];
      I[6 * (i + 3) + j] = m * cxt[3 * i + j];
    }
  for (int i = 0; i < 3; i++) I[6 * (i + 3) + i + 3] = m;
}

/* the body's pose in its parent and its joint's motion subspace */
static void joint_pose(const tvBody* b, double qj, double* E, double* r, double* S) {
  memcpy(E, b->rot, 9 * sizeof(double));
  memcpy(r, b->pos, 3 * sizeof(double));
  memset(S, 0, 6 * sizeof(double));
  if (b->joint == TV_JOINT_REVOLUTE) {
    double Rq[9];
    axis_rot(b->axis, qj, Rq);
    mat_mul(b->rot, Rq, E);
    for (int k = 0; k < 3; k++) S[k] = b->axis[k];
  } else if (b->joint == TV_JOINT_PRISMATIC) {
    double d[3];
    mat_vec(b->rot, b->axis, d);
    for (int k = 0; k < 3; k++) r[k] += qj * d[k];
    for (int k = 0; k < 3; k++) S[3 + k] = b->axis[k];
  }
}

static double joint_value(const tvBody* b, const double* q) {
  return b->coord >= 0 ? b->ratio * q[b->coord] : 0.0;
}

/* ---- the same algebra without 6x6 matrices: a joint transform is its rotation E and offset r,
 * a rigid-body inertia its mass, first moment h = m c and rotational inertia about the origin ----
 */

typedef struct RbI {
  double m, h[3], I[9];
} RbI;

/* motion vector from the parent into the child: (E^T w, E^T (v - r x w)) */
static void x_motion(const double* E, const double* r, const double* a, double* o) {
  double rw[3], d[3];
  cross3(r, a, rw);
  for (int k = 0; k < 3; k++) d[k] = a[3 + k] - rw[k];
  double w[3];
  mat_tvec(E, a, w);
  mat_tvec(E, d, o + 3);
  o[0] = w[0];
  o[1] = w[1];
  o[2] = w[2];
}

/* force vector from the child into the parent: (E n + r x E f, E f) */
static void x_force(const double* E, const double* r, const double* f, double* o) {
  double n[3], g[3], rg[3];
  mat_vec(E, f, n);
  mat_vec(E, f + 3, g);
  cross3(r, g, rg);
  for (int k = 0; k < 3; k++) {
    o[k] = n[k] + rg[k];
    o[3 + k] = g[k];
  }
}

static void rbi_of_body(const tvBody* b, RbI* o) {
  const double* c = b->com;
  double m = b->mass;
  o->m = m;
  for (int k = 0; k < 3; k++) o->h[k] = m * c[k];
  // Ic + m ([c]x [c]x^T) = Ic + m (|c|^2 1 - c c^T)
  double cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 3; j++)
      o->I[3 * i + j] = b->inertia[3 * i + j] + m * ((i == j ? cc : 0.0) - c[i] * c[j]);
}

/* I a for a rigid-body inertia: (I w + h x v, m v - h x w) */
static void rbi_mul(const RbI* I, const double* a, double* o) {
  double hv[3], hw[3], Iw[3];
  cross3(I->h, a + 3, hv);
  cross3(I->h, a, hw);
  mat_vec(I->I, a, Iw);
  for (int k = 0; k < 3; k++) {
    o[k] = Iw[k] + hv[k];
    o[3 + k] = I->m * a[3 + k] - hw[k];
  }
}

/* the child's inertia I seen in its parent (X^T I X) added to P */
static void rbi_add_to_parent(const double* E, const double* r, const RbI* I, RbI* P) {
  // rotated: E I E^T, E h
  double h[3], T[9], Ir[9];
  mat_vec(E, I->h, h);
  mat_mul(E, I->I, T);
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 3; j++)
      Ir[3 * i + j] =
          T[3 * i] * E[3 * j] + T[3 * i + 1] * E[3 * j + 1] + T[3 * i + 2] * E[3 * j + 2];
  // shifted by r: I + 2 (h.r) 1 - r h^T - h r^T + m (|r|^2 1 - r r^T), h + m r
  double m = I->m, hr = h[0] * r[0] + h[1] * r[1] + h[2] * r[2],
         rr = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 3; j++)
      P->I[3 * i + j] += Ir[3 * i + j] + (i == j ? 2.0 * hr + m * rr : 0.0) - r[i] * h[j] -
                         h[i] * r[j] - m * r[i] * r[j];
  for (int k = 0; k < 3; k++) P->h[k] += h[k] + m * r[k];
  P->m += m;
}

void tv_dyn_kinematics(const tvModel* m, const double* base_pos, const double* base_quat,
                       const double* q, const double* base_vel, const double* u, tvKin* k) {
  tv_quat_to_mat(base_quat, k->R[0]);
  memcpy(k->p[0], base_pos, 3 * sizeof(double));
  for (int i = 0; i < 6; i++) k->v[0][i] = m->fixed_base ? 0.0 : base_vel[i];
  for (int i = 1; i < m->nbodies; i++) {
    const tvBody* b = &m->body[i];
    double *E = k->E[i], *r = k->r[i], *S = k->S[i];
    joint_pose(b, joint_value(b, q), E, r, S);
    int pa = b->parent;
    mat_mul(k->R[pa], E, k->R[i]);
    double off[3];
    mat_vec(k->R[pa], r, off);
    for (int c = 0; c < 3; c++) k->p[i][c] = k->p[pa][c] + off[c];
    x_motion(E, r, k->v[pa], k->v[i]);
    double qd = b->coord >= 0 ? b->ratio * u[b->coord] : 0.0;
    k->qd[i] = qd;
    for (int c = 0; c < 6; c++) k->v[i][c] += S[c] * qd;
  }
}

/* solve A x = b (n x n, row-major, overwritten) by Gaussian elimination with partial pivoting */
static int solve(double* A, double* b, int n) {
  for (int c = 0; c < n; c++) {
    int p = c;
    for (int r = c + 1; r < n; r++)
      if (fabs(A[r * n + c]) > fabs(A[p * n + c])) p = r;
    if (!(fabs(A[p * n + c]) > 1e-300)) return -1;
    if (p != c) {
      for (int k = 0; k < n; k++) {
        double t = A[c * n + k];
        A[c * n + k] = A[p * n + k];
        A[p * n + k] = t;
      }
      double t = b[c];
      b[c] = b[p];
      b[p] = t;
    }
    for (int r = c + 1; r < n; r++) {
      double f = A[r * n + c] / A[c * n + c];
      if (f == 0.0) continue;
      for (int k = c; k < n; k++) A[r * n + k] -= f * A[c * n + k];
      b[r] -= f * b[c];
    }
  }
  for (int c = n - 1; c >= 0; c--) {
    double s = b[c];
    for (int k = c + 1; k < n; k++) s -= A[c * n + k] * b[k];
    b[c] = s / A[c * n + c];
  }
  return 0;
}

int tv_dyn_accelerations(const tvModel* m, const double* base_pos, const double* base_quat,
                         const double* q, const double* base_vel, const double* u,
                         const double* qdd_pres, const double (*ext)[6], double* base_acc,
                         double* qdd, double* tau_pres) {
  tvKin k;
  tv_dyn_kinematics(m, base_pos, base_quat, q, base_vel, u, &k);
  return tv_dyn_accelerations_kin(m, &k, q, u, qdd_pres, ext, base_acc, qdd, tau_pres);
}

int tv_dyn_accelerations_kin(const tvModel* m, const tvKin* k, const double* q, const double* u,
                             const double* qdd_pres, const double (*ext)[6], double* base_acc,
                             double* qdd, double* tau_pres) {
  int nb = m->nbodies, nc = m->ncoords;
  const double(*E)[9] = k->E, (*ro)[3] = k->r, (*S)[6] = k->S, (*v)[6] = k->v, (*Rw)[9] = k->R;
  double a[TV_MAX_BODIES][6], f[TV_MAX_BODIES][6];
  RbI I[TV_MAX_BODIES];
  // forward: bias accelerations (zero generalised accelerations but the prescribed ones, whose
  // effect is then on the right-hand side); the velocities are the kinematics'
  for (int i = 0; i < 6; i++) a[0][i] = 0.0;
  rbi_of_body(&m->body[0], &I[0]);
  for (int i = 1; i < nb; i++) {
    const tvBody* b = &m->body[i];
    rbi_of_body(b, &I[i]);
    int pa = b->parent;
    double vj[6];
    for (int c = 0; c < 6; c++) vj[c] = S[i][c] * k->qd[i];
    x_motion(E[i], ro[i], a[pa], a[i]);
    double cv[6];
    crm(v[i], vj, cv);
    double pres = 0.0;
    if (b->coord >= 0 && m->coord[b->coord].drive != TV_DRIVE_FREE)
      pres = b->ratio * qdd_pres[b->coord];
    for (int c = 0; c < 6; c++) a[i][c] += cv[c] + S[i][c] * pres;
  }
  // forces: inertia, gyroscopic, gravity and external wrenches, in body coordinates
  for (int i = 0; i < nb; i++) {
    double Ia[6], Iv[6], g[6];
    rbi_mul(&I[i], a[i], Ia);
    rbi_mul(&I[i], v[i], Iv);
    crf(v[i], Iv, g);
    const tvBody* b = &m->body[i];
    double gb[3], F[3], Mc[3];
    mat_tvec(Rw[i], m->gravity, gb);
    for (int c = 0; c < 3; c++) F[c] = b->mass * gb[c];
    cross3(b->com, F, Mc);
    double fe[6] = {Mc[0], Mc[1], Mc[2], F[0], F[1], F[2]};
    if (ext) {
      double Fw[3], Mw[3];
      mat_tvec(Rw[i], ext[i], Fw);
      mat_tvec(Rw[i], ext[i] + 3, Mw);
      for (int c = 0; c < 3; c++) {
        fe[c] += Mw[c];
        fe[3 + c] += Fw[c];
      }
    }
    for (int c = 0; c < 6; c++) f[i][c] = Ia[c] + g[c] - fe[c];
  }
  // backward: bias forces of every joint, and composite inertias
  RbI Ic[TV_MAX_BODIES];
  memcpy(Ic, I, sizeof(RbI) * (size_t)nb);
  double tau_j[TV_MAX_BODIES];
  for (int i = nb - 1; i >= 1; i--) {
    int pa = m->body[i].parent;
    tau_j[i] = 0;
    for (int c = 0; c < 6; c++) tau_j[i] += S[i][c] * f[i][c];
    double fp[6];
    x_force(E[i], ro[i], f[i], fp);
    for (int c = 0; c < 6; c++) f[pa][c] += fp[c];
    rbi_add_to_parent(E[i], ro[i], &Ic[i], &Ic[pa]);
  }
  // the mass matrix in joint space: rows/columns 0..5 the base, 6 + i joint of body i
  int nj = 6 + nb - 1;
  double Mj[(6 + TV_MAX_BODIES) * (6 + TV_MAX_BODIES)];
  memset(Mj, 0, sizeof(double) * (size_t)nj * (size_t)nj);
  {
    const RbI* B = &Ic[0];
    const double* h = B->h;
    double hx[9] = {0, -h[2], h[1], h[2], 0, -h[0], -h[1], h[0], 0};
    for (int i = 0; i < 3; i++)
      for (int j = 0; j < 3; j++) {
        Mj[i * nj + j] = B->I[3 * i + j];
        Mj[i * nj + 3 + j] = hx[3 * i + j];
        Mj[(3 + i) * nj + j] = hx[3 * j + i];
      }
    for (int i = 0; i < 3; i++) Mj[(3 + i) * nj + 3 + i] = B->m;
  }
  for (int i = 1; i < nb; i++) {
    double F[6];
    rbi_mul(&Ic[i], S[i], F);
    int ji = 6 + i - 1;
    double s = 0;
    for (int c = 0; c < 6; c++) s += S[i][c] * F[c];
    Mj[ji * nj + ji] = s;
    int j = i;
    while (m->body[j].parent >= 0) {
      double Fp[6];
      x_force(E[j], ro[j], F, Fp);
      memcpy(F, Fp, sizeof F);
      j = m->body[j].parent;
      if (j == 0) {
        for (int c = 0; c < 6; c++) {
          Mj[c * nj + ji] = F[c];
          Mj[ji * nj + c] = F[c];
        }
        break;
      }
      int jj = 6 + j - 1;
      double e = 0;
      for (int c = 0; c < 6; c++) e += S[j][c] * F[c];
      Mj[jj * nj + ji] = e;
      Mj[ji * nj + jj] = e;
    }
  }
  // joint torques: springs and dampers (on the joint's own value and rate)
  for (int i = 1; i < nb; i++) {
    const tvBody* b = &m->body[i];
    if (b->coord < 0) continue;
    double qj = joint_value(b, q), qdj = b->ratio * u[b->coord];
    tau_j[i] -= -b->k * (qj - b->q0) - b->c * qdj;
  }
  // to coordinates: unknowns are the base (unless fixed) and every coordinate; each has a
  // column of G over the joint space (a coordinate moves every joint that follows it)
  int idx[6 + TV_MAX_COORDS], nu = 0;
  if (!m->fixed_base)
    for (int c = 0; c < 6; c++) idx[nu++] = -1 - c;
  for (int c = 0; c < nc; c++) idx[nu++] = c;
  // G is sparse (a coordinate moves one joint, or two through a differential): keep each
  // column's non-zeros, so M_c = G^T M_j G costs a few products per entry
  int gn[6 + TV_MAX_COORDS], gx[6 + TV_MAX_COORDS][TV_MAX_BODIES];
  double gw[6 + TV_MAX_COORDS][TV_MAX_BODIES];
  int row_of[TV_MAX_COORDS];
  for (int r = 0; r < nu; r++) {
    gn[r] = 0;
    if (idx[r] < 0) {
      gx[r][0] = -1 - idx[r];
      gw[r][0] = 1.0;
      gn[r] = 1;
    } else {
      row_of[idx[r]] = r;
    }
  }
  for (int i = 1; i < nb; i++) {
    int c = m->body[i].coord;
    if (c < 0) continue;
    int r = row_of[c];
    gx[r][gn[r]] = 6 + i - 1;
    gw[r][gn[r]++] = m->body[i].ratio;
  }
  double Mc[(6 + TV_MAX_COORDS) * (6 + TV_MAX_COORDS)], bias[6 + TV_MAX_COORDS];
  for (int r = 0; r < nu; r++) {
    double bsum = 0;
    for (int e = 0; e < gn[r]; e++) {
      int x = gx[r][e];
      bsum += gw[r][e] * (x < 6 ? f[0][x] : tau_j[x - 6 + 1]);
    }
    bias[r] = bsum;
    for (int c = 0; c <= r; c++) {
      double s = 0;
      for (int e = 0; e < gn[r]; e++)
        for (int h = 0; h < gn[c]; h++) s += gw[r][e] * gw[c][h] * Mj[gx[r][e] * nj + gx[c][h]];
      Mc[r * nu + c] = Mc[c * nu + r] = s;
    }
  }
  // the free block: M_ff a_f = -bias_f - M_fp a_p
  int fr[6 + TV_MAX_COORDS], nf = 0;
  double ap[6 + TV_MAX_COORDS];
  for (int r = 0; r < nu; r++) {
    int free = idx[r] < 0 || m->coord[idx[r]].drive == TV_DRIVE_FREE;
    ap[r] = free ? 0.0 : qdd_pres[idx[r]];
    if (free) fr[nf++] = r;
  }
  double A[(6 + TV_MAX_COORDS) * (6 + TV_MAX_COORDS)], rhs[6 + TV_MAX_COORDS];
  for (int e = 0; e < nf; e++) {
    int r = fr[e];
    double s = -bias[r];
    for (int c = 0; c < nu; c++) s -= Mc[r * nu + c] * ap[c];
    rhs[e] = s;
    for (int g = 0; g < nf; g++) A[e * nf + g] = Mc[r * nu + fr[g]];
  }
  if (nf > 0 && solve(A, rhs, nf) != 0) return -1;
  double acc[6 + TV_MAX_COORDS];
  memcpy(acc, ap, sizeof(double) * (size_t)nu);
  for (int e = 0; e < nf; e++) acc[fr[e]] = rhs[e];
  for (int c = 0; c < 6; c++) base_acc[c] = 0.0;
  for (int r = 0; r < nu; r++) {
    if (idx[r] < 0)
      base_acc[-1 - idx[r]] = acc[r];
    else
      qdd[idx[r]] = acc[r];
  }
  // what the drivers must push: M_p a + bias_p
  if (tau_pres)
    for (int r = 0; r < nu; r++) {
      if (idx[r] < 0) continue;
      double s = 0;
      if (m->coord[idx[r]].drive != TV_DRIVE_FREE) {
        s = bias[r];
        for (int c = 0; c < nu; c++) s += Mc[r * nu + c] * acc[c];
      }
      tau_pres[idx[r]] = s;
    }
  return 0;
}

double tv_dyn_kinetic_energy(const tvModel* m, const tvKin* k) {
  double e = 0;
  for (int i = 0; i < m->nbodies; i++) {
    double I[36], Iv[6];
    spatial_inertia(&m->body[i], I);
    m6_vec(I, k->v[i], Iv);
    for (int c = 0; c < 6; c++) e += 0.5 * k->v[i][c] * Iv[c];
  }
  return e;
}

double tv_dyn_potential_energy(const tvModel* m, const tvKin* k, const double* q) {
  double e = 0;
  for (int i = 0; i < m->nbodies; i++) {
    double c[3];
    mat_vec(k->R[i], m->body[i].com, c);
    for (int d = 0; d < 3; d++) e -= m->body[i].mass * m->gravity[d] * (k->p[i][d] + c[d]);
    const tvBody* b = &m->body[i];
    if (i > 0 && b->coord >= 0 && b->k > 0) {
      double dq = joint_value(b, q) - b->q0;
      e += 0.5 * b->k * dq * dq;
    }
  }
  return e;
}

double tv_dyn_mass_centre(const tvModel* m, const tvKin* k, double* com) {
  double mt = 0;
  com[0] = com[1] = com[2] = 0;
  for (int i = 0; i < m->nbodies; i++) {
    double c[3];
    mat_vec(k->R[i], m->body[i].com, c);
    for (int d = 0; d < 3; d++) com[d] += m->body[i].mass * (k->p[i][d] + c[d]);
    mt += m->body[i].mass;
  }
  for (int d = 0; d < 3; d++) com[d] /= mt;
  return mt;
}
