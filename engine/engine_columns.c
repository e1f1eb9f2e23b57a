/* engine_columns.c: one vertical line per column (or per sub-column): closed forms for the
 * cylinder and the torus, Embree rays for meshes. */
#include <math.h>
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
  double A = fmax(ex, ey), B = fmin(ex, ey);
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
  tv_gradient_fast(h, g, i, j, &gx, &gy);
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

void tv_rows_analytic(const tvTerrain* t, const tvWheel* w, const tvFrame* f, tvContactScratch* s,
                      int32_t r) {
  const tvGrid* g = tv_terrain_grid(t);
  const float* h = tv_terrain_heights_const(t);
  int32_t j = f->j0 + r;
  const float* row = h + (size_t)j * (size_t)g->nx;
  const double* R = f->R;
  double dy = g->y0 + ((double)j + 0.5) * g->cell - f->c[1];
  double xb = g->x0 + 0.5 * g->cell - f->c[0]; /* dx of column 0 */
  double cA = g->cell * g->cell, cz = f->c[2], zlow = f->zlow;
  tvWheelKind kind = tv_wheel_kind(w);
  double p0, p1;
  if (kind == TV_WHEEL_CYLINDER)
    tv_wheel_cylinder_params(w, &p0, &p1);
  else
    tv_wheel_torus_params(w, &p0, &p1);
  double Rm = p0 - p1; /* torus core radius */
  int upright = fabs(f->d[1]) < 1e-12;
  // below this relative height a line meets no torus exit: one entry is the whole interval
  double zsafe = -Rm * sqrt(fmax(0.0, 1.0 - f->d[1] * f->d[1]));
  // upright wheels: the line through (dx, dy) is at distance sqrt(dx^2 + dy^2 - qy^2) from the
  // axle, qy = ax dx + ay dy its position along it, and its intervals are symmetric about 0
  double ax = R[1], ay = R[4], qyb = ay * dy, hw = 0.5 * p1;
  // torus columns below the hole: the ground point's inside test without square roots
  // (torus_F at the ground: |q|^2 is the world offset's, qy its component along the axle)
  double az = R[7], dy2 = dy * dy, pc = Rm * Rm - p1 * p1, k4 = 4.0 * Rm * Rm;
  double ex = 0.5 * g->cell * fabs(ax), ey = 0.5 * g->cell * fabs(ay);
  Sums a;
  memset(&a, 0, sizeof a);
  a.maxd = s->acc[r].maxd;
  // the entry depths of the last three columns solved along the row, newest first, and how
  // many of them are the columns just before this one
  int32_t last_i = INT32_MIN + 1, run = 0;
  double r1 = 0.0, r2 = 0.0, r3 = 0.0;
  for (int32_t i = f->i0; i <= f->i1; i++) {
    float hz = row[i];
    if (hz != hz) {
      a.nodata++;
      continue;
    }
    double hr = (double)hz - cz;
    if (hr <= zlow) continue;
    double dx = xb + (double)i * g->cell;
    double len, zmin, zmid, wgt = cA;
    // below the hole a line meets no torus exit, so a column is penetrated exactly when its
    // ground point is inside
    if (!upright && kind == TV_WHEEL_TORUS && hr <= zsafe) {
      double s2 = dx * dx + dy2 + hr * hr, qg = ax * dx + qyb + az * hr, P = s2 + pc;
      if (P * P > k4 * (s2 - qg * qg)) continue;
    }
    if (upright && kind == TV_WHEEL_TORUS) {
      double qy = ax * dx + qyb;
      if (qy >= p1 || qy <= -p1) continue;
      double c0 = dx * dx + dy * dy - qy * qy;
      double so = Rm + sqrt(p1 * p1 - qy * qy);
      double tt = so * so - c0;
      if (tt <= 0.0) continue;
      double z0 = -sqrt(tt);
      if (z0 >= hr) continue;
      if (hr <= -Rm) {
        // below the hole: one interval up to the ground
        sums_line_x(&a, dx, z0, hr, wgt);
        len = hr - z0;
        zmin = z0;
        zmid = 0.5 * (z0 + hr);
      } else {
        double q0[3] = {R[0] * dx + R[3] * dy, qy, R[2] * dx + R[5] * dy};
        Lines L;
        torus_line_upright(q0, f->d, Rm, p1, hr, &L);
        if (L.n == 0) continue;
        sums_lines_x(&a, &L, dx, wgt, &len, &zmin, &zmid);
      }
    } else if (upright) {
      // upright cylinder; its flat ends cut cells at any yaw: weight those cells by the share
      // of their square between the ends (exact for a cell of uniform depth)
      double qy = ax * dx + qyb;
      if (qy >= hw + ex + ey || qy <= -hw - ex - ey) continue;
      double cov = 1.0;
      if (qy > hw - ex - ey || qy < -hw + ex + ey) {
        cov = trapezoid_cdf(hw - qy, ex, ey) - trapezoid_cdf(-hw - qy, ex, ey);
        if (!(cov > 0.0)) continue;
      }
      double c0 = dx * dx + dy * dy - qy * qy;
      double tt = p0 * p0 - c0;
      if (tt <= 0.0) continue;
      double zt = sqrt(tt), z0 = -zt;
      if (z0 >= hr) continue;
      double z1 = hr < zt ? hr : zt;
      wgt = cA * cov;
      sums_line_x(&a, dx, z0, z1, wgt);
      len = z1 - z0;
      zmin = z0;
      zmid = 0.5 * (z0 + z1);
    } else if (kind == TV_WHEEL_TORUS && hr <= zsafe) {
      // a cambered torus, inside at the ground (the test above): one interval, from the entry
      // below found by Newton from the roots of the last columns extrapolated (a parabola
      // through three is within a few micrometres), or from just below the ground where a run
      // of penetrated columns starts (its edge is shallow)
      double q0[3] = {R[0] * dx + R[3] * dy, R[1] * dx + R[4] * dy, R[2] * dx + R[5] * dy};
      TorusLine tl = torus_line(q0, f->d, Rm, p1);
      if (i != last_i + 1) run = 0;
      double g0 = run >= 3   ? 3.0 * (r1 - r2) + r3
                  : run == 2 ? 2.0 * r1 - r2
                  : run == 1 ? r1
                             : hr - 1e-6;
      double z0 = torus_root(&tl, zlow - 1e-6, hr, g0);
      r3 = r2, r2 = r1, r1 = z0;
      last_i = i;
      run++;
      if (!(z0 < hr)) continue;
      sums_line_x(&a, dx, z0, hr, wgt);
      len = hr - z0;
      zmin = z0;
      zmid = 0.5 * (z0 + hr);
    } else {
      double q0[3] = {R[0] * dx + R[3] * dy, R[1] * dx + R[4] * dy, R[2] * dx + R[5] * dy};
      Lines L;
      if (kind == TV_WHEEL_CYLINDER)
        cylinder_line(q0, f->d, p0, hw, -INFINITY, hr, &L);
      else
        torus_line_general(q0, f->d, Rm, p1, zlow - 1e-6, hr, &L);
      if (L.n == 0) continue;
      sums_lines_x(&a, &L, dx, wgt, &len, &zmin, &zmid);
    }
    sums_extra(&a, f, h, g, i, j, dx, dy, len, zmin, zmid, hr, wgt);
    // (the midpoint rule: a column whose centre line meets the wheel counts its whole cell,
    // a cylinder's end cell its share)
    if (f->want_columns) record(s, f, r, i, j, len * (wgt / cA), zmin, wgt);
  }
  tvAcc* acc = &s->acc[r];
  acc->visited += f->i1 - f->i0 + 1;
  sums_fold_dy(&a, dy);
  sums_store(acc, &a, g->cell * g->cell / 12.0);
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
