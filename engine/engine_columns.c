/* engine_columns.c: one vertical line per column (or per sub-column): closed forms for the
 * cylinder and the torus, Embree rays for meshes. */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "engine_internal.h"

/* intervals of one line through a shape, relative to the wheel centre */
typedef struct Lines {
  int n;
  double z0[4], z1[4];
} Lines;

/* cylinder x^2 + z^2 <= R^2, |y| <= hw in wheel coordinates, along q0 + z d */
static void cylinder_line(const double q0[3], const double d[3], double R, double hw, double zlo,
                          double zhi, Lines* L) {
  L->n = 0;
  double A = d[0] * d[0] + d[2] * d[2], B = q0[0] * d[0] + q0[2] * d[2];
  double C = q0[0] * q0[0] + q0[2] * q0[2] - R * R;
  double a = zlo, b = zhi;
  if (A < 1e-14) {
    if (C > 0) return;
  } else {
    double disc = B * B - A * C;
    if (disc <= 0) return;
    double sq = sqrt(disc);
    a = fmax(a, (-B - sq) / A);
    b = fmin(b, (-B + sq) / A);
  }
  if (fabs(d[1]) < 1e-14) {
    if (fabs(q0[1]) > hw) return;
  } else {
    double s0 = (-hw - q0[1]) / d[1], s1 = (hw - q0[1]) / d[1];
    a = fmax(a, fmin(s0, s1));
    b = fmin(b, fmax(s0, s1));
  }
  if (a < b) {
    L->z0[0] = a;
    L->z1[0] = b;
    L->n = 1;
  }
}

/* distribution function at t of u + v, u and v uniform on [-ex, ex] and [-ey, ey]: the share
 * of a cell whose points lie at most t past its centre along a horizontal direction */
static double trapezoid_cdf(double t, double ex, double ey) {
  double A = ex > ey ? ex : ey, B = ex > ey ? ey : ex; /* (not libm's fmax: a call) */
  if (t <= -(A + B)) return 0.0;
  if (t >= A + B) return 1.0;
  if (B < 1e-12 * A) return 0.5 + 0.5 * t / A;
  if (t <= B - A) return (t + A + B) * (t + A + B) / (8 * A * B);
  if (t >= A - B) return 1.0 - (A + B - t) * (A + B - t) / (8 * A * B);
  return (t + A) / (2 * A);
}

static void push(Lines* L, double a, double b) {
  if (a < b && L->n < 4) {
    L->z0[L->n] = a;
    L->z1[L->n] = b;
    L->n++;
  }
}

/* torus about the y axis, core radius Rm, tube r, with the line parallel to the mid-plane */
static void torus_line_upright(const double q0[3], const double d[3], double Rm, double r,
                               double zhi, Lines* L) {
  L->n = 0;
  double qy = q0[1];
  if (fabs(qy) >= r) return;
  double s = sqrt(r * r - qy * qy);
  double A = d[0] * d[0] + d[2] * d[2], B = q0[0] * d[0] + q0[2] * d[2];
  double C0 = q0[0] * q0[0] + q0[2] * q0[2];
  double ro = Rm + s, ri = Rm - s;
  double disc_o = B * B - A * (C0 - ro * ro);
  if (disc_o <= 0) return;
  double sqo = sqrt(disc_o);
  double o0 = (-B - sqo) / A, o1 = (-B + sqo) / A;
  double disc_i = B * B - A * (C0 - ri * ri);
  if (disc_i > 0) {
    double sqi = sqrt(disc_i);
    double i0 = (-B - sqi) / A, i1 = (-B + sqi) / A;
    push(L, o0, fmin(i0, zhi));
    push(L, i1, fmin(o1, zhi));
  } else {
    push(L, o0, fmin(o1, zhi));
  }
}

/* distance to the torus surface (negative inside) at z along the line q0 + z d */
static double torus_sdf(const double q0[3], const double d[3], double Rm, double r, double z) {
  double qx = q0[0] + z * d[0], qy = q0[1] + z * d[1], qz = q0[2] + z * d[2];
  double e = sqrt(qx * qx + qz * qz) - Rm;
  return sqrt(e * e + qy * qy) - r;
}

/* the torus along one line q0 + z d without a square root: with P = |q|^2 + Rm^2 - r^2 and
 * Q = qx^2 + qz^2 (the squared distance from the axle), F = P^2 - 4 Rm^2 Q equals f times
 * (rho + Rm)^2 + qy^2 - r^2, which is positive for a ring torus: F has f's sign and roots */
typedef struct TorusLine {
  double dd, b, c; /* P(z) = dd z^2 + 2 b z + c */
  double e, g, h;  /* Q(z) = e z^2 + 2 g z + h */
  double k;        /* 4 Rm^2 */
} TorusLine;

static TorusLine torus_line(const double q0[3], const double d[3], double Rm, double r) {
  TorusLine L;
  L.dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
  L.b = q0[0] * d[0] + q0[1] * d[1] + q0[2] * d[2];
  L.c = q0[0] * q0[0] + q0[1] * q0[1] + q0[2] * q0[2] + Rm * Rm - r * r;
  L.e = d[0] * d[0] + d[2] * d[2];
  L.g = q0[0] * d[0] + q0[2] * d[2];
  L.h = q0[0] * q0[0] + q0[2] * q0[2];
  L.k = 4.0 * Rm * Rm;
  return L;
}

static inline double torus_F(const TorusLine* L, double z, double* dF) {
  double P = (L->dd * z + 2.0 * L->b) * z + L->c;
  double Q = (L->e * z + 2.0 * L->g) * z + L->h;
  if (dF) *dF = 4.0 * P * (L->dd * z + L->b) - 2.0 * L->k * (L->e * z + L->g);
  return P * P - L->k * Q;
}

/* root of F in [a, b] with F(a) > 0 >= F(b): Newton kept inside a shrinking bracket. Newton
 * converges quadratically from the neighbouring columns' guess: once a step is below 1e-6 m
 * the iterate it gives is within |F''/2F'| 1e-12 m of the root, about 1e-11 m on a 0.1 m
 * tube (where the root is double, at a tube's silhouette, the column's depth is nil and the
 * error weighs nothing in the sums) */
static double torus_root(const TorusLine* L, double a, double b, double guess) {
  double x = (guess > a && guess < b) ? guess : 0.5 * (a + b);
  for (int it = 0; it < 64; it++) {
    double df, fx = torus_F(L, x, &df);
    if (fx > 0)
      a = x;
    else
      b = x;
    double xn = df != 0.0 ? x - fx / df : 0.5 * (a + b);
    if (!(xn > a && xn < b)) xn = 0.5 * (a + b);
    if (fabs(xn - x) < 1e-6 || b - a < 1e-13) return xn;
    x = xn;
  }
  return x;
}

/* a first guess of a line's entry into the torus: with qy held at its value at the ground, the
 * section is the circle of radius so = Rm + sqrt(r^2 - qy^2) about the axle, whose lower
 * crossing of Q(z) = so^2 has a closed form (good to a few micrometres under a small camber;
 * just below the ground where it does not exist) */
static double frozen_guess(const TorusLine* L, const double q0[3], const double d[3], double Rm,
                           double r, double hr) {
  double qy = q0[1] + hr * d[1], s2 = r * r - qy * qy;
  if (s2 <= 0.0 || L->e <= 0.0) return hr - 1e-6;
  double so = Rm + sqrt(s2), disc = L->g * L->g - L->e * (L->h - so * so);
  if (disc < 0.0) return hr - 1e-6;
  return (-L->g - sqrt(disc)) / L->e;
}

/* general case: isolate every crossing by marching with the distance bound, then bisect */
static void torus_line_general(const double q0[3], const double d[3], double Rm, double r, double a,
                               double b, Lines* L) {
  L->n = 0;
  double z = a, g = torus_sdf(q0, d, Rm, r, z), entry = a;
  int inside = g < 0;
  for (int it = 0; it < 20000 && z < b; it++) {
    double zn = fmin(b, z + fmax(fabs(g), 1e-7));
    double gn = torus_sdf(q0, d, Rm, r, zn);
    if ((gn < 0) != inside) {
      double lo = z, hi = zn;
      for (int k = 0; k < 60; k++) {
        double mid = 0.5 * (lo + hi);
        if ((torus_sdf(q0, d, Rm, r, mid) < 0) == inside)
          lo = mid;
        else
          hi = mid;
      }
      double root = 0.5 * (lo + hi);
      if (!inside)
        entry = root;
      else
        push(L, entry, root);
      inside = !inside;
    }
    z = zn;
    g = gn;
  }
  if (inside) push(L, entry, b);
}

/* running sums of one row, kept in registers while the row is walked */
typedef struct Sums {
  double v, sx, sy, sz, sxx, syy, szz, sxy, sxz, syz;
  double area, gx, gy, hv, hx, hy, hz, maxd;
  int64_t contact, nodata;
} Sums;

static inline void sums_line(Sums* a, double dx, double dy, double z0, double z1, double w) {
  double lw = (z1 - z0) * w;
  double iz = 0.5 * (z1 * z1 - z0 * z0) * w;
  double izz = (z1 * z1 * z1 - z0 * z0 * z0) * (w * (1.0 / 3.0));
  a->v += lw;
  a->sx += dx * lw;
  a->sy += dy * lw;
  a->sz += iz;
  a->sxx += dx * dx * lw;
  a->syy += dy * dy * lw;
  a->szz += izz;
  a->sxy += dx * dy * lw;
  a->sxz += dx * iz;
  a->syz += dy * iz;
}

/* the same along one row (every line at the same dy): the moments with dy are formed once per
 * row from these (sums_fold_dy) */
static inline void sums_line_x(Sums* a, double dx, double z0, double z1, double w) {
  double lw = (z1 - z0) * w;
  double iz = 0.5 * (z1 * z1 - z0 * z0) * w;
  double izz = (z1 * z1 * z1 - z0 * z0 * z0) * (w * (1.0 / 3.0));
  a->v += lw;
  a->sx += dx * lw;
  a->sz += iz;
  a->sxx += dx * dx * lw;
  a->szz += izz;
  a->sxz += dx * iz;
}

static void sums_fold_dy(Sums* a, double dy) {
  a->sy = dy * a->v;
  a->syy = dy * dy * a->v;
  a->sxy = dy * a->sx;
  a->syz = dy * a->sz;
}

/* the row's sums into its accumulator; spread is a cell's own second moment per volume */
static void sums_store(tvAcc* a, const Sums* s, double spread) {
  a->v += s->v;
  a->sx += s->sx;
  a->sy += s->sy;
  a->sz += s->sz;
  a->sxx += s->sxx + spread * s->v;
  a->syy += s->syy + spread * s->v;
  a->szz += s->szz;
  a->sxy += s->sxy;
  a->sxz += s->sxz;
  a->syz += s->syz;
  a->area += s->area;
  a->gx += s->gx;
  a->gy += s->gy;
  a->hv += s->hv;
  a->hx += s->hx;
  a->hy += s->hy;
  a->hz += s->hz;
  if (s->maxd > a->maxd) a->maxd = s->maxd;
  a->contact += s->contact;
  a->nodata += s->nodata;
}

/* everything of a penetrated line but its volume sums: area, normal, depth, hypervolume */
__attribute__((always_inline)) static inline void sums_extra(Sums* a, const tvFrame* f,
                                                             const float* h, const tvGrid* g,
                                                             int32_t i, int32_t j, double dx,
                                                             double dy, double len, double zmin,
                                                             double zmid, double hr, double w) {
  a->contact++;
  a->area += w;
  double gx, gy;
  tv_gradient_fast(h, g, f->inv2h, i, j, &gx, &gy);
  a->gx += gx * w;
  a->gy += gy * w;
  if (hr - zmin > a->maxd) a->maxd = hr - zmin;
  if (f->exponent > 0.0) {
    double p = (f->exponent == 1.0 ? len : pow(len, f->exponent)) * w;
    a->hv += p;
    a->hx += dx * p;
    a->hy += dy * p;
    a->hz += zmid * p;
  }
}

static void sums_lines_x(Sums* a, const Lines* L, double dx, double w, double* len, double* zmin,
                         double* zmid) {
  double l = 0.0, zl = INFINITY, zm = 0.0;
  for (int k = 0; k < L->n; k++) {
    sums_line_x(a, dx, L->z0[k], L->z1[k], w);
    double lk = L->z1[k] - L->z0[k];
    l += lk;
    zm += 0.5 * (L->z0[k] + L->z1[k]) * lk;
    if (L->z0[k] < zl) zl = L->z0[k];
  }
  *len = l;
  *zmin = zl;
  *zmid = l > 0 ? zm / l : 0.0;
}

/* all intervals of a line into the sums; returns the total length and the lowest point */
static void sums_lines(Sums* a, const Lines* L, double dx, double dy, double w, double* len,
                       double* zmin, double* zmid) {
  double l = 0.0, zl = INFINITY, zm = 0.0;
  for (int k = 0; k < L->n; k++) {
    sums_line(a, dx, dy, L->z0[k], L->z1[k], w);
    double lk = L->z1[k] - L->z0[k];
    l += lk;
    zm += 0.5 * (L->z0[k] + L->z1[k]) * lk;
    if (L->z0[k] < zl) zl = L->z0[k];
  }
  *len = l;
  *zmin = zl;
  *zmid = l > 0 ? zm / l : 0.0;
}

static void record(tvContactScratch* s, const tvFrame* f, int32_t r, int32_t i, int32_t j,
                   double depth, double zlow, double area) {
  int32_t row_len = f->i1 - f->i0 + 1;
  tvContactColumn* c = s->cols + (size_t)r * (size_t)row_len + (size_t)s->col_count[r]++;
  c->i = i;
  c->j = j;
  c->depth = (float)depth;
  c->z_low = (float)(f->c[2] + zlow);
  c->area = (float)area;
}

/* one row of an analytic wheel: where it lies, the columns it visits and the running state of
 * the cambered torus's root guesses */
typedef struct Row {
  const tvFrame* f;
  const tvAnalytic* an;
  const tvGrid* g;
  const float* h;
  tvContactScratch* s;
  int32_t r, j;
  int32_t ia, ib; /* the row's columns that may meet the wheel (ia > ib: none) */
  double xb, dy, dy2, qyb, cA, cz, zlow;
  // the entry depths of the last three columns solved along the row, newest first, and how
  // many of them are the columns just before this one
  int32_t last_i, run;
  double r1, r2, r3;
} Row;

/* the lines that can reach below ground height zm (relative to the centre) under an upright
 * wheel: the line through (dx, dy) lies at p = -ay dx + ax dy from the axle's vertical plane
 * and at qy = ax dx + ay dy along the axle. Below zm < 0 the wheel (radius rout) holds
 * |p| < sqrt(rout^2 - zm^2); a torus, whose section at qy reaches so = Rm + sqrt(r^2 - qy^2)
 * from the axle, also |qy| < sqrt(r^2 - (|zm| - Rm)^2); a cylinder |qy| < hw plus the half
 * diagonal of a cell it may cut */
static void upright_bounds(const tvAnalytic* an, double zm, double* pmax, double* qmax) {
  double rout = an->p0;
  *pmax = zm < 0.0 ? tv_sqrt_pos(rout * rout - zm * zm) : rout;
  *qmax = an->hw + an->ex + an->ey;
  if (an->kind == TV_WHEEL_TORUS) {
    double e = -zm - an->Rm;
    *qmax = e > 0.0 ? tv_sqrt_pos(an->p1 * an->p1 - e * e) : an->p1;
  }
}

/* A tilted torus's part below the ground's bound zmax, seen from above, as a union of discs.
 * Every point of the torus lies within r of a point of its core circle, c + Rm (cos t e1 +
 * sin t e2), with e1 the wheel plane's most downward direction and e2 horizontal; that core
 * point lies within delta = Rm dt / 2 of the nearest of core points sampled dt apart, so the
 * torus lies in the spheres of radius r + delta about the samples. A sphere's part below zmax
 * covers, seen from above, a disc of radius sqrt((r + delta)^2 - (z_k - zmax)^2) (all of
 * r + delta where its centre is below zmax). Only samples whose sphere reaches below zmax
 * count: cos t > -(zmax + r + delta) / (Rm cg), cg the cosine of the camber. */
static void arc_cover(tvAnalytic* an, const tvFrame* f) {
  const double a[3] = {an->ax, an->ay, an->az};
  double e1[3], e2[3], cg = tv_wheel_plane_dirs(a, e1, e2);
  if (cg < 1e-6 || an->Rm <= 0.0) return; /* lying flat: no short arc to sample */
  double Rm = an->Rm, r = an->p1, zm = f->zmax;
  // spacing: delta a cell (the bound's slack), fewer samples only where the arc is long
  double delta = f->cell;
  double kappa = -(zm + r + delta) / (Rm * cg);
  if (kappa >= 1.0) {
    an->narc = 0;
    return;
  }
  double tm = kappa <= -1.0 ? TV_PI : acos(kappa);
  double dt = 2.0 * delta / Rm;
  int n = (int)ceil(2.0 * tm / dt) + 1;
  if (n > TV_ARC_SAMPLES) {
    n = TV_ARC_SAMPLES;
    dt = 2.0 * tm / (n - 1);
    delta = 0.5 * Rm * dt;
  } else if (n > 1) {
    dt = 2.0 * tm / (n - 1);
  }
  double rr = r + delta;
  an->narc = 0;
  for (int k = 0; k < n; k++) {
    double t = n > 1 ? -tm + k * dt : 0.0, ct = cos(t), st = sin(t);
    double zk = Rm * ct * e1[2], up = zk - zm;
    double r2 = up > 0.0 ? rr * rr - up * up : rr * rr;
    if (!(r2 > 0.0)) continue;
    an->arc_x[an->narc] = Rm * (ct * e1[0] + st * e2[0]);
    an->arc_y[an->narc] = Rm * (ct * e1[1] + st * e2[1]);
    an->arc_r2[an->narc] = r2;
    an->narc++;
  }
}

/* clip columns ia .. ib of a row whose column 0 lies at xb to [dx lo, dx hi] (relative to the
 * centre): from the last column at or before lo to the first at or after hi (a millionth of a
 * cell wider against rounding) */
static inline void clip_dx(const tvAnalytic* an, double xb, double lo, double hi, int32_t* ia,
                           int32_t* ib) {
  if (!(lo <= hi)) {
    *ib = *ia - 1;
    return;
  }
  double x0 = (lo - xb) * an->inv_cell - 1e-6, x1 = (hi - xb) * an->inv_cell + 1e-6;
  double a0 = (double)*ia, b0 = (double)*ib;
  x0 = x0 < a0 ? a0 : x0 > b0 + 1.0 ? b0 + 1.0 : x0;
  x1 = x1 > b0 ? b0 : x1 < a0 - 1.0 ? a0 - 1.0 : x1;
  // floor and ceil by truncation: x0 >= a0 >= 0, and x1 >= -1 truncates up to its ceiling
  // where it is below 0
  int32_t i0 = (int32_t)x0, i1 = (int32_t)x1;
  i1 += (double)i1 < x1;
  *ia = i0 > *ia ? i0 : *ia;
  *ib = i1 < *ib ? i1 : *ib;
}

/* a tilted torus's row at dy: the chord of the discs' union along it (arc_cover) */
static void arc_clip(const tvAnalytic* an, double dy, double xb, int32_t* ia, int32_t* ib) {
  double lo = INFINITY, hi = -INFINITY;
  for (int k = 0; k < an->narc; k++) {
    double t = dy - an->arc_y[k], q = an->arc_r2[k] - t * t;
    if (q <= 0.0) continue;
    double h = sqrt(q);
    if (an->arc_x[k] - h < lo) lo = an->arc_x[k] - h;
    if (an->arc_x[k] + h > hi) hi = an->arc_x[k] + h;
  }
  clip_dx(an, xb, lo, hi, ia, ib);
}

/* the lane kernel's constants for a query's rows */
static void lane_setup(const tvGrid* g, const float* h, const tvFrame* f, tvLaneRow* u) {
  const tvAnalytic* an = &f->an;
  memset(u, 0, offsetof(tvLaneRow, k)); /* (k is tv_lanes_setup's) */
  u->nx = g->nx;
  u->clean = an->clean;
  u->xb = g->x0 + 0.5 * g->cell - f->c[0]; /* dx of column 0, as each row's */
  u->cell = g->cell;
  u->cz = f->c[2];
  u->ax = an->ax;
  u->ay = an->ay;
  u->inv2h = f->inv2h;
  u->torus = an->kind == TV_WHEEL_TORUS;
  u->r2 = an->p1 * an->p1;
  u->Rm = an->Rm;
  u->hole = -an->Rm;
  u->R2 = an->p0 * an->p0;
  u->hwin = an->hw - an->ex - an->ey;
  u->hwout = an->hw + an->ex + an->ey;
  u->tilted = !an->upright;
  u->quiet = u->clean && u->torus && !u->tilted && f->zmax <= u->hole;
  u->qmax = an->qmax;
  u->inv_cell = an->inv_cell;
  // a clean upright torus's rows trimmed to its shadow's tangents (four rows at a time in the
  // kernel's clip: cheaper than the blocks of lanes it saves, 1 cm cells or finer)
  u->cuts = u->clean && u->torus && !u->tilted;
  u->zm = f->zmax < 0.0 ? f->zmax : 0.0;
  u->y0 = g->y0;
  u->cy = f->c[1];
  u->yext = an->yext;
  u->pmax = an->pmax;
  for (int k = 0; k < 2; k++) {
    u->lin_b[k] = an->lin_b[k];
    u->lin_inv[k] = an->lin_inv[k];
  }
  u->i0 = f->i0;
  u->i1 = f->i1;
  u->h = h;
  u->ny = g->ny;
  u->narc = an->narc;
  u->arc_x = an->arc_x;
  u->arc_y = an->arc_y;
  u->arc_r2 = an->arc_r2;
  if (u->tilted) {
    const double* R = f->R;
    for (int k = 0; k < 3; k++) {
      u->Rx[k] = R[k];
      u->Ry[k] = R[3 + k];
      u->d[k] = f->d[k];
    }
    u->dd = f->d[0] * f->d[0] + f->d[1] * f->d[1] + f->d[2] * f->d[2];
    u->e = f->d[0] * f->d[0] + f->d[2] * f->d[2];
    u->inv_e = 1.0 / u->e;
    u->k4 = an->k4;
    u->pc = an->pc;
    u->az = an->az;
    u->zsafe = an->zsafe;
    u->zlow = f->zlow;
  }
  tv_lanes_setup(u);
}

/* the offset of row j from the wheel centre */
static inline double row_dy(const tvFrame* f, const tvGrid* g, int32_t j) {
  return g->y0 + ((double)j + 0.5) * g->cell - f->c[1];
}

/* an upright wheel's rows within yext, ja .. jb: row_dy grows with j (its rounding is
 * monotone), so they run from the first with dy >= -yext to the last with dy <= yext; the
 * guesses from the closed form are stepped until each row's own dy agrees */
static void yext_rows(const tvGrid* g, tvFrame* f) {
  double e = f->an.yext, base = (f->c[1] - g->y0) * f->an.inv_cell - 0.5;
  double ga = ceil(base - e * f->an.inv_cell), gb = floor(base + e * f->an.inv_cell);
  int32_t ja = ga < f->j0 ? f->j0 : ga > f->j1 + 1 ? f->j1 + 1 : (int32_t)ga;
  int32_t jb = gb < f->j0 - 1 ? f->j0 - 1 : gb > f->j1 ? f->j1 : (int32_t)gb;
  while (ja > f->j0 && row_dy(f, g, ja - 1) >= -e) ja--;
  while (ja <= f->j1 && row_dy(f, g, ja) < -e) ja++;
  while (jb < f->j1 && row_dy(f, g, jb + 1) <= e) jb++;
  while (jb >= f->j0 && row_dy(f, g, jb) > e) jb--;
  f->an.ja = ja;
  f->an.jb = jb;
}

void tv_analytic_frame(const tvTerrain* t, const tvWheel* w, tvMeshMethod method, tvFrame* f) {
  tvAnalytic* an = &f->an;
  // (the lane kernel's constants are lane_setup's, the arc's arc_cover's)
  memset(an, 0, offsetof(tvAnalytic, lane));
  an->clean = !tv_terrain_nodata_near(t, f->i0 - 1, f->j0 - 1, f->i1 + 1, f->j1 + 1);
  const double* R = f->R;
  an->kind = tv_wheel_kind(w);
  if (an->kind == TV_WHEEL_CYLINDER)
    tv_wheel_cylinder_params(w, &an->p0, &an->p1);
  else
    tv_wheel_torus_params(w, &an->p0, &an->p1);
  an->Rm = an->p0 - an->p1;
  an->hw = 0.5 * an->p1;
  an->upright = fabs(f->d[1]) < 1e-12;
  an->zsafe = -an->Rm * tv_sqrt_pos(1.0 - f->d[1] * f->d[1]);
  // upright wheels: the line through (dx, dy) is at distance sqrt(dx^2 + dy^2 - qy^2) from the
  // axle, qy = ax dx + ay dy its position along it, and its intervals are symmetric about 0
  an->ax = R[1];
  an->ay = R[4];
  // torus columns below the hole: the ground point's inside test without square roots
  // (torus_F at the ground: |q|^2 is the world offset's, qy its component along the axle)
  an->az = R[7];
  an->pc = an->Rm * an->Rm - an->p1 * an->p1;
  an->k4 = 4.0 * an->Rm * an->Rm;
  an->ex = 0.5 * f->cell * fabs(an->ax);
  an->ey = 0.5 * f->cell * fabs(an->ay);
  // upright: the bounds of the lines that reach below the ground's bound zmax
  upright_bounds(an, f->zmax, &an->pmax, &an->qmax);
  // rows farther from the centre than the box |p| < pmax, |qy| < qmax reaches hold no column
  // (with a margin far above rounding)
  an->yext = fabs(an->ax) * an->pmax + fabs(an->ay) * an->qmax;
  an->yext += 1e-9 * an->yext + 1e-12;
  an->inv_cell = 1.0 / f->cell;
  an->ja = f->j0;
  an->jb = f->j1;
  if (an->upright) yext_rows(tv_terrain_grid(t), f);
  an->narc = -1;
  if (!an->upright && an->kind == TV_WHEEL_TORUS) arc_cover(an, f);
  // the two bounds as intervals of dx: |a_k dx + b_k dy| < m_k
  const double lin_a[2] = {-an->ay, an->ax};
  an->lin_b[0] = an->ax;
  an->lin_b[1] = an->ay;
  for (int k = 0; k < 2; k++) an->lin_inv[k] = fabs(lin_a[k]) > 1e-12 ? 1.0 / lin_a[k] : 0.0;
  // the lane kernel: upright wheels, and tori tilted by less than 60 degrees (the entry's
  // closed-form guess holds qy fixed, which a steeper tilt spoils)
  int tilted = !an->upright && an->kind == TV_WHEEL_TORUS && an->narc >= 0 && fabs(an->az) < 0.5;
  an->lanes = (an->upright || tilted) && method != TV_METHOD_RAYS && tv_lanes_available();
  if (an->lanes) lane_setup(tv_terrain_grid(t), tv_terrain_heights_const(t), f, &an->lane);
}

/* clip the row at dy to the lines within pmax of the axle's plane and qmax along the axle:
 * both p and qy are linear in dx, and every column outside is certainly dry */
static inline void upright_clip(const tvAnalytic* an, double dy, double xb, int32_t* ia,
                                int32_t* ib) {
  double lo = -INFINITY, hi = INFINITY;
  const double m[2] = {an->pmax, an->qmax};
  for (int k = 0; k < 2; k++) {
    double b = an->lin_b[k] * dy, inv = an->lin_inv[k];
    if (inv != 0.0) {
      // (the ends in order whatever the sign of inv)
      double u = (-m[k] - b) * inv, v = (m[k] - b) * inv;
      double a = u < v ? u : v, c = u < v ? v : u;
      lo = a > lo ? a : lo;
      hi = c < hi ? c : hi;
    } else if (!(fabs(b) < m[k])) {
      lo = INFINITY;
    }
  }
  clip_dx(an, xb, lo, hi, ia, ib);
}

/* the offset of row j from the centre, and its columns that may meet the wheel (ia > ib:
 * none) */
static inline double row_columns(const tvFrame* f, const tvGrid* g, int32_t j, int32_t* ia,
                                 int32_t* ib) {
  double dy = row_dy(f, g, j);
  double xb = g->x0 + 0.5 * g->cell - f->c[0]; /* dx of column 0 */
  *ia = f->i0;
  *ib = f->i1;
  if (f->an.upright && !(fabs(dy) <= f->an.yext))
    *ib = *ia - 1;
  else if (f->an.upright)
    upright_clip(&f->an, dy, xb, ia, ib);
  else if (f->an.narc >= 0)
    arc_clip(&f->an, dy, xb, ia, ib);
  return dy;
}

/* a row of the column code: where it lies, its columns, and its running state */
static void row_setup(Row* w, const tvTerrain* t, const tvFrame* f, tvContactScratch* s,
                      int32_t r) {
  const tvGrid* g = tv_terrain_grid(t);
  w->f = f;
  w->an = &f->an;
  w->g = g;
  w->r = r;
  w->j = f->j0 + r;
  w->dy = row_columns(f, g, w->j, &w->ia, &w->ib);
  w->xb = g->x0 + 0.5 * g->cell - f->c[0]; /* dx of column 0 */
  w->h = tv_terrain_heights_const(t);
  w->s = s;
  w->dy2 = w->dy * w->dy;
  w->qyb = f->an.ay * w->dy;
  w->cA = g->cell * g->cell;
  w->cz = f->c[2];
  w->zlow = f->zlow;
  w->last_i = INT32_MIN + 1;
  w->run = 0;
  w->r1 = w->r2 = w->r3 = 0.0;
}

/* one column of an analytic wheel, any pose: its intervals into the sums (and its record) */
static void column_general(Row* w, Sums* a, int32_t i, double hr) {
  const tvFrame* f = w->f;
  const tvAnalytic* an = w->an;
  const double* R = f->R;
  double dx = w->xb + (double)i * w->g->cell, dy = w->dy, p1 = an->p1, Rm = an->Rm;
  double len, zmin, zmid, wgt = w->cA;
  // below the hole a line meets no torus exit, so a column is penetrated exactly when its
  // ground point is inside
  if (!an->upright && an->kind == TV_WHEEL_TORUS && hr <= an->zsafe) {
    double s2 = dx * dx + w->dy2 + hr * hr, qg = an->ax * dx + w->qyb + an->az * hr;
    double P = s2 + an->pc;
    if (P * P > an->k4 * (s2 - qg * qg)) return;
  }
  if (an->upright && an->kind == TV_WHEEL_TORUS) {
    double qy = an->ax * dx + w->qyb;
    if (qy >= p1 || qy <= -p1) return;
    double c0 = dx * dx + dy * dy - qy * qy;
    double so = Rm + sqrt(p1 * p1 - qy * qy);
    double tt = so * so - c0;
    if (tt <= 0.0) return;
    double z0 = -sqrt(tt);
    if (z0 >= hr) return;
    if (hr <= -Rm) {
      // below the hole: one interval up to the ground
      sums_line_x(a, dx, z0, hr, wgt);
      len = hr - z0;
      zmin = z0;
      zmid = 0.5 * (z0 + hr);
    } else {
      double q0[3] = {R[0] * dx + R[3] * dy, qy, R[2] * dx + R[5] * dy};
      Lines L;
      torus_line_upright(q0, f->d, Rm, p1, hr, &L);
      if (L.n == 0) return;
      sums_lines_x(a, &L, dx, wgt, &len, &zmin, &zmid);
    }
  } else if (an->upright) {
    // upright cylinder; its flat ends cut cells at any yaw: weight those cells by the share
    // of their square between the ends (exact for a cell of uniform depth)
    double qy = an->ax * dx + w->qyb, hw = an->hw, ee = an->ex + an->ey;
    if (qy >= hw + ee || qy <= -hw - ee) return;
    double cov = 1.0;
    if (qy > hw - ee || qy < -hw + ee) {
      cov = trapezoid_cdf(hw - qy, an->ex, an->ey) - trapezoid_cdf(-hw - qy, an->ex, an->ey);
      // (an end within rounding of the cell's edge, as a wheel side on a cell boundary, is on
      // it: the sliver past it, a share of 1e-17, would count as a column in contact)
      if (!(cov > 1e-9)) return;
    }
    double c0 = dx * dx + dy * dy - qy * qy;
    double tt = an->p0 * an->p0 - c0;
    if (tt <= 0.0) return;
    double zt = sqrt(tt), z0 = -zt;
    if (z0 >= hr) return;
    double z1 = hr < zt ? hr : zt;
    wgt = w->cA * cov;
    sums_line_x(a, dx, z0, z1, wgt);
    len = z1 - z0;
    zmin = z0;
    zmid = 0.5 * (z0 + z1);
  } else if (an->kind == TV_WHEEL_TORUS && hr <= an->zsafe) {
    // a cambered torus, inside at the ground (the test above): one interval, from the entry
    // below found by Newton from the roots of the last columns extrapolated (a parabola
    // through three is within a few micrometres), or from just below the ground where a run
    // of penetrated columns starts (its edge is shallow)
    double q0[3] = {R[0] * dx + R[3] * dy, R[1] * dx + R[4] * dy, R[2] * dx + R[5] * dy};
    TorusLine tl = torus_line(q0, f->d, Rm, p1);
    if (i != w->last_i + 1) w->run = 0;
    double g0 = w->run >= 3   ? 3.0 * (w->r1 - w->r2) + w->r3
                : w->run == 2 ? 2.0 * w->r1 - w->r2
                              : frozen_guess(&tl, q0, f->d, Rm, p1, hr);
    double z0 = torus_root(&tl, w->zlow - 1e-6, hr, g0);
    w->r3 = w->r2, w->r2 = w->r1, w->r1 = z0;
    w->last_i = i;
    w->run++;
    if (!(z0 < hr)) return;
    sums_line_x(a, dx, z0, hr, wgt);
    len = hr - z0;
    zmin = z0;
    zmid = 0.5 * (z0 + hr);
  } else {
    double q0[3] = {R[0] * dx + R[3] * dy, R[1] * dx + R[4] * dy, R[2] * dx + R[5] * dy};
    Lines L;
    if (an->kind == TV_WHEEL_CYLINDER)
      cylinder_line(q0, f->d, an->p0, an->hw, -INFINITY, hr, &L);
    else
      torus_line_general(q0, f->d, Rm, p1, w->zlow - 1e-6, hr, &L);
    if (L.n == 0) return;
    sums_lines_x(a, &L, dx, wgt, &len, &zmin, &zmid);
  }
  sums_extra(a, f, w->h, w->g, i, w->j, dx, dy, len, zmin, zmid, hr, wgt);
  // (the midpoint rule: a column whose centre line meets the wheel counts its whole cell,
  // a cylinder's end cell its share)
  if (f->want_columns) record(w->s, f, w->r, i, w->j, len * (wgt / w->cA), zmin, wgt);
}

/* a row column by column (the column code inlined: the cambered torus's hot loop) */
__attribute__((flatten)) static void row_general(Row* w, Sums* a) {
  const float* row = w->h + (size_t)w->j * (size_t)w->g->nx;
  for (int32_t i = w->ia; i <= w->ib; i++) {
    float hz = row[i];
    if (hz != hz) {
      a->nodata++;
      continue;
    }
    double hr = (double)hz - w->cz;
    if (hr <= w->zlow) continue;
    column_general(w, a, i, hr);
  }
}

/* after the lane kernel, a row's columns it left (and, where wanted, the records and
 * hypervolume of the simple ones) in column order, into a */
static void lane_row_rest(Row* w, const tvLaneSpan* sp, const double* z0, const double* z1,
                          const int64_t* flag, Sums* a) {
  const tvFrame* f = w->f;
  const float* row = sp->row;
  for (int k = 0; k < sp->n; k++) {
    int32_t i = sp->i + k;
    if (flag[k] == 2) {
      column_general(w, a, i, (double)row[i] - w->cz);
    } else if (flag[k] == 1) {
      double dx = w->xb + (double)i * w->g->cell, len = z1[k] - z0[k];
      if (f->exponent > 0.0) {
        double p = (f->exponent == 1.0 ? len : pow(len, f->exponent)) * w->cA;
        a->hv += p;
        a->hx += dx * p;
        a->hy += w->dy * p;
        a->hz += 0.5 * (z0[k] + z1[k]) * p;
      }
      if (f->want_columns) record(w->s, f, w->r, i, w->j, len, z0[k], w->cA);
    }
  }
}

size_t tv_lane_stride(const tvFrame* f) {
  return (size_t)TV_ROW_GROUP * ((size_t)(f->i1 - f->i0 + 1) + TV_LANES);
}

/* row r of the footprint column by column into acc */
static void row_columns_only(const tvTerrain* t, const tvFrame* f, tvContactScratch* s, int32_t r,
                             tvAcc* acc) {
  Row w;
  row_setup(&w, t, f, s, r);
  Sums a;
  memset(&a, 0, sizeof a);
  row_general(&w, &a);
  sums_fold_dy(&a, w.dy);
  sums_store(acc, &a, w.cA / 12.0);
}

/* item's rows r0 .. r1 - 1 within yext (none: r1 <= r0) */
static void item_rows(const tvFrame* f, int32_t item, int32_t* r0, int32_t* r1) {
  int32_t nrows = f->j1 - f->j0 + 1, a = item * TV_ROW_GROUP, b = a + TV_ROW_GROUP;
  if (b > nrows) b = nrows;
  // (rows beyond yext hold no column)
  if (a < f->an.ja - f->j0) a = f->an.ja - f->j0;
  if (b > f->an.jb - f->j0 + 1) b = f->an.jb - f->j0 + 1;
  *r0 = a;
  *r1 = b;
}

/* after the lane kernel, an item's rows on the border (column code), the columns it left and
 * the records and hypervolume of its simple ones, its sums, in that order into acc */
static void item_finish(const tvTerrain* t, const tvFrame* f, tvContactScratch* s, int32_t r0,
                        const tvLaneGroup* gr, const tvLaneSums* ls, int store, const double* z0,
                        const double* z1, const int64_t* flag, tvAcc* acc) {
  double cA = f->cell * f->cell;
  acc->visited += gr->visited;
  for (int k = 0; k < gr->nborder; k++) row_columns_only(t, f, s, r0 + gr->border_row[k], acc);
  if (gr->nspans == 0) return;
  for (int k = 0; k < gr->nspans && (store || ls->special > 0); k++) {
    const tvLaneSpan* sp = &gr->spans[k];
    if (!store && sp->special == 0) continue;
    Row w;
    row_setup(&w, t, f, s, r0 + gr->span_row[k]);
    Sums a;
    memset(&a, 0, sizeof a);
    lane_row_rest(&w, sp, z0 + sp->off, z1 + sp->off, flag + sp->off, &a);
    sums_fold_dy(&a, w.dy);
    sums_store(acc, &a, cA / 12.0);
  }
  tv_lanes_fold(ls, cA, acc);
}

void tv_rows_analytic(const tvTerrain* t, const tvFrame* f, tvContactScratch* s, int32_t item,
                      int nitems, int worker) {
  const tvGrid* g = tv_terrain_grid(t);
  int store = f->want_columns || f->exponent > 0.0;
  size_t base = s->lane_stride * (size_t)worker;
  double *z0 = s->lane_z0 + base, *z1 = s->lane_z1 + base;
  int64_t* flag = s->lane_flag + base;
  // where the kernel leaves no column and stores nothing, one call runs every item's group
  if (f->an.lanes && nitems > 1 && f->an.lane.quiet && !store) {
    int ng = 0;
    for (int32_t k = item; k < item + nitems; k++) {
      int32_t r0, r1;
      memset(&s->acc[k], 0, sizeof(tvAcc));
      item_rows(f, k, &r0, &r1);
      if (r1 <= r0) continue;
      s->lane_group[ng].j = f->j0 + r0;
      s->lane_group[ng++].nrows = r1 - r0;
    }
    tv_lanes_rows(&f->an.lane, s->lane_group, ng, 0, s->lane_sums, z0, z1, flag);
    ng = 0;
    for (int32_t k = item; k < item + nitems; k++) {
      int32_t r0, r1;
      item_rows(f, k, &r0, &r1);
      if (r1 <= r0) continue;
      item_finish(t, f, s, r0, &s->lane_group[ng], &s->lane_sums[ng], 0, z0, z1, flag, &s->acc[k]);
      ng++;
    }
    return;
  }
  for (int32_t k = item; k < item + nitems; k++) {
    // each item clears its own sums: one wide memset of them all costs more
    tvAcc* acc = &s->acc[k];
    memset(acc, 0, sizeof *acc);
    int32_t r0, r1;
    item_rows(f, k, &r0, &r1);
    if (r1 <= r0) continue;
    if (f->an.lanes) {
      // the group's rows: those off the border through the lane kernel (it clips them itself),
      // the others column by column after it; each row's own sums folded with its dy and stored
      // in row order
      tvLaneGroup gr;
      tvLaneSums ls;
      gr.j = f->j0 + r0;
      gr.nrows = r1 - r0;
      tv_lanes_rows(&f->an.lane, &gr, 1, store, &ls, z0, z1, flag);
      item_finish(t, f, s, r0, &gr, &ls, store, z0, z1, flag, acc);
    } else {
      for (int32_t r = r0; r < r1; r++) {
        int32_t ia, ib;
        row_columns(f, g, f->j0 + r, &ia, &ib);
        if (ib < ia) continue;
        acc->visited += ib - ia + 1;
        row_columns_only(t, f, s, r, acc);
      }
    }
  }
}

/* mesh lines from Embree: k x k sub-columns per column, each exact along z */
void tv_rows_rays(const tvTerrain* t, const tvWheel* w, const tvFrame* f, tvContactScratch* s,
                  int32_t r, int k) {
  const tvGrid* g = tv_terrain_grid(t);
  const float* h = tv_terrain_heights_const(t);
  int32_t j = f->j0 + r;
  const float* row = h + (size_t)j * (size_t)g->nx;
  const double* R = f->R;
  tvMeshInfo info;
  tv_wheel_mesh_info(w, &info);
  int solid = info.mode == TV_MESH_SOLID;
  double weight = g->cell * g->cell / ((double)k * (double)k);
  float dir[3] = {(float)f->d[0], (float)f->d[1], (float)f->d[2]};
  // rays start just below the wheel's lowest possible point and stop at the ground
  double zstart = f->zlow - 1e-3;
  Sums a;
  memset(&a, 0, sizeof a);
  for (int32_t i = f->i0; i <= f->i1; i++) {
    float hz = row[i];
    if (hz != hz) {
      a.nodata++;
      continue;
    }
    double hr = (double)hz - f->c[2];
    if (hr <= f->zlow) continue;
    double vcol = 0.0, zl = INFINITY, hits = 0.0;
    int64_t before = a.contact;
    for (int sy = 0; sy < k; sy++) {
      float org[16 * 3], tfar[16], th[16];
      double sdx[16], sdy[16];
      int n = 0;
      for (int sx = 0; sx < k; sx++) {
        double dx = g->x0 + ((double)i + ((double)sx + 0.5) / k) * g->cell - f->c[0];
        double dy = g->y0 + ((double)j + ((double)sy + 0.5) / k) * g->cell - f->c[1];
        for (int m = 0; m < 3; m++)
          org[3 * n + m] = (float)(R[m] * dx + R[3 + m] * dy + zstart * f->d[m]);
        tfar[n] = (float)(hr - zstart);
        sdx[n] = dx;
        sdy[n] = dy;
        n++;
      }
      if (!solid) tv_wheel_mesh_first_hits(w, n, org, dir, tfar, th);
      for (int m = 0; m < n; m++) {
        Lines L;
        L.n = 0;
        if (!solid) {
          if (isfinite(th[m])) push(&L, zstart + th[m], hr);
        } else {
          float tt[64];
          uint8_t en[64];
          int nh = tv_wheel_mesh_crossings(w, org + 3 * m, dir, tfar[m], tt, en, 64);
          double entry = 0;
          int inside = 0;
          for (int q = 0; q < nh; q++) {
            if (en[q] && !inside) {
              entry = zstart + tt[q];
              inside = 1;
            } else if (!en[q] && inside) {
              push(&L, entry, zstart + tt[q]);
              inside = 0;
            }
          }
          if (inside) push(&L, entry, hr);
        }
        if (L.n == 0) continue;
        double len, zmin, zmid;
        sums_lines(&a, &L, sdx[m], sdy[m], weight, &len, &zmin, &zmid);
        sums_extra(&a, f, h, g, i, j, sdx[m], sdy[m], len, zmin, zmid, hr, weight);
        vcol += len / ((double)k * (double)k);
        hits += weight;
        if (zmin < zl) zl = zmin;
      }
    }
    if (a.contact == before) continue;
    // a column counts once however many of its sub-rays hit
    a.contact = before + 1;
    if (f->want_columns) record(s, f, r, i, j, vcol, zl, hits);
  }
  tvAcc* acc = &s->acc[r];
  acc->visited += f->i1 - f->i0 + 1;
  double sub = g->cell / k;
  sums_store(acc, &a, sub * sub / 12.0);
}
