/* engine_lanes.c: the lane kernel: the columns of an analytic wheel four at a time.
 *
 * Where the axle is horizontal, a vertical line meets a cylinder or a torus from below at a
 * closed-form height: with c0 the squared distance of the line from the axle and qy its
 * position along the axle, the cylinder's lower surface is at z0 = -sqrt(R^2 - c0) and the
 * torus's at -sqrt(so^2 - c0), so = Rm + sqrt(r^2 - qy^2) (relative to the wheel centre). A
 * tilted torus's entry below the ground comes from a closed-form guess and three Newton steps.
 * Most penetrated columns are then one interval [z0, z1], z1 the ground (or the cylinder's
 * top). The rest (a torus column whose ground reaches the hole's height, a cylinder's cell cut
 * by a flat end, no-data next to a column, a Newton lane that has not converged) are flagged
 * for the column code (engine_columns.c).
 *
 * Columns go in fixed lanes of TV_LANES, each lane with its own running sums, folded in lane
 * order at the end of a row group (tv_lanes_fold): the same bits whatever the machine's
 * vector width (no fused multiply-add: -ffp-contract=off for this file). The lanes are GCC
 * vector types; machines with AVX2 take a clone on whole registers. Split into SSE2 halves the
 * kernel measured twice as slow as the column code (11 against 5.4 us per upright torus
 * query), so elsewhere the engine keeps to the column code (tv_lanes_available). Forced on, the
 * portable clone gave the AVX2 clone's bits (terravol contact --json, torus and cylinder at
 * 5 mm, compared with cmp).
 */
#include <math.h>
#include <string.h>

#include "engine_internal.h"

#if defined(__GNUC__) && !defined(__clang__)
// the helpers below pass vectors by value but are static: no ABI crosses this file
#pragma GCC diagnostic ignored "-Wpsabi"
#endif

typedef double v4d __attribute__((vector_size(32)));
typedef int64_t v4l __attribute__((vector_size(32)));

typedef float v4f __attribute__((vector_size(16)));

static inline v4d sel(v4l m, v4d x) {
  return (v4d)(m & (v4l)x);
}

static inline v4d vmax(v4d a, v4d b) {
  v4l m = a > b;
  return (v4d)((m & (v4l)a) | (~m & (v4l)b));
}

static inline v4d vmin(v4d a, v4d b) {
  v4l m = a < b;
  return (v4d)((m & (v4l)a) | (~m & (v4l)b));
}

/* square roots lane by lane: the compiler makes them one (or two) vector instructions */
static inline v4d vsqrt(v4d x) {
  for (int l = 0; l < TV_LANES; l++) x[l] = sqrt(x[l]);
  return x;
}

/* four heights from p as doubles */
static inline v4d load4(const float* p) {
  v4f x;
  memcpy(&x, p, sizeof x);
  return __builtin_convertvector(x, v4d);
}

static inline double hsum(v4d x) {
  return ((x[0] + x[1]) + x[2]) + x[3];
}

static inline v4d lanes_load(const double* p) {
  v4d x;
  memcpy(&x, p, sizeof x);
  return x;
}

static inline void lanes_add(double* p, v4d x) {
  x += lanes_load(p);
  memcpy(p, &x, sizeof x);
}

/* a row group's running sums, lane by lane (len, xlen, z2 and special per row) */
typedef struct Acc {
  v4d len, xlen, xxlen, z2, xz2, z3, n, gx, gy, maxd, nodata, special;
} Acc;

/* what a row adds to the constants: its dy^2, qyb = ay dy and q0's part dy Ry */
typedef struct RowK {
  double dy2, qyb, rc[3];
} RowK;

/* four columns: heights from pr (this row, with its neighbours at pr[-1] and pr[4]), pd and
 * pu (the rows below and above), centres at dx; live marks the lanes that count. clean: 1 no
 * no-data can be near, so neither the heights nor the gradients need a check; 2 besides, an
 * upright torus whose ground lies below its hole and nothing to store: no column can be left
 * to the column code, so no flags either. */
__attribute__((always_inline)) static inline void block(const tvLaneRow* u, const RowK* rk, Acc* a,
                                                        const float* pr, const float* pd,
                                                        const float* pu, v4d dx, v4l live,
                                                        int clean, int store, double* z0o,
                                                        double* z1o, int64_t* flo) {
  const v4d zero = {0, 0, 0, 0}, one = {1, 1, 1, 1};
  v4d hz = load4(pr), hr = hz - u->cz;
  v4d qy = u->ax * dx + rk->qyb;
  v4d c0 = dx * dx + rk->dy2 - qy * qy;
  v4d z0, z1;
  v4l pen, simple;
  // (quiet: an upright torus, known when compiled)
  int tilted = clean == 2 ? 0 : u->tilted, torus = clean == 2 ? 1 : u->torus;
  if (tilted) {
    // the column code's test of the ground point, then the entry below it: the closed form
    // with qy held at the ground (engine_columns.c, frozen_guess) and three Newton steps on
    // P^2 - k4 Q; a lane whose last step is not below a nanometre goes to the column code
    v4d qx = u->Rx[0] * dx + rk->rc[0], q1 = u->Rx[1] * dx + rk->rc[1];
    v4d q2 = u->Rx[2] * dx + rk->rc[2];
    v4d s2 = dx * dx + rk->dy2 + hr * hr, qg = qy + u->az * hr, P = s2 + u->pc;
    v4l low = hr <= u->zsafe, in = low & (P * P <= u->k4 * (s2 - qg * qg));
    v4d b = qx * u->d[0] + q1 * u->d[1] + q2 * u->d[2];
    v4d c = qx * qx + q1 * q1 + q2 * q2 + u->pc;
    v4d g = qx * u->d[0] + q2 * u->d[2], h = qx * qx + q2 * q2;
    v4d qyg = q1 + hr * u->d[1], sq = u->r2 - qyg * qyg;
    v4d so = u->Rm + vsqrt(vmax(sq, zero)), disc = g * g - u->e * (h - so * so);
    v4d z = (-g - vsqrt(vmax(disc, zero))) * u->inv_e, step = zero;
    for (int it = 0; it < 3; it++) {
      v4d Pz = (u->dd * z + 2.0 * b) * z + c, Qz = (u->e * z + 2.0 * g) * z + h;
      v4d F = Pz * Pz - u->k4 * Qz;
      v4d dF = 4.0 * Pz * (u->dd * z + b) - 2.0 * u->k4 * (u->e * z + g);
      step = F / dF;
      z -= step;
    }
    v4l conv = (vmax(step, -step) < 1e-9) & (sq > zero) & (disc > zero) & (z > u->zlow - 1e-6);
    z0 = z;
    z1 = hr;
    // below zsafe and outside: dry; above zsafe (and above the wheel's lowest point): the
    // column code's marching
    pen = live & ((in & ((z < hr) | ~conv)) | (~low & (hr > u->zlow)));
    simple = pen & in & conv;
  } else if (torus) {
    v4d s2 = u->r2 - qy * qy;
    v4d so = u->Rm + vsqrt(vmax(s2, zero)), tt = so * so - c0;
    z0 = -vsqrt(vmax(tt, zero));
    z1 = hr;
    pen = live & (s2 > zero) & (tt > zero) & (z0 < hr);
    simple = clean == 2 ? pen : pen & (hr <= u->hole);
  } else {
    v4d tt = u->R2 - c0, zt = vsqrt(vmax(tt, zero)), aq = vmax(qy, -qy);
    z0 = -zt;
    z1 = vmin(hr, zt);
    pen = live & (aq < u->hwout) & (tt > zero) & (z0 < hr);
    simple = pen & (aq <= u->hwin);
  }
  v4d gx = (load4(pr + 1) - load4(pr - 1)) * u->inv2h, gy = (load4(pu) - load4(pd)) * u->inv2h;
  if (!clean) {
    v4d gs = gx + gy;
    simple &= (gs - gs) == zero;
    a->nodata += sel(live & (hz != hz), one);
  }
  v4d len = sel(simple, z1 - z0), z2 = sel(simple, z1 * z1 - z0 * z0);
  a->len += len;
  a->xlen += dx * len;
  a->xxlen += dx * dx * len;
  a->z2 += z2;
  a->xz2 += dx * z2;
  a->z3 += sel(simple, z1 * z1 * z1 - z0 * z0 * z0);
  a->n += sel(simple, one);
  a->gx += sel(simple, gx);
  a->gy += sel(simple, gy);
  a->maxd = vmax(a->maxd, sel(simple, hr - z0));
  if (clean < 2) {
    v4l special = pen & ~simple;
    a->special += sel(special, one);
    v4l fl = (simple & 1) | (special & 2);
    memcpy(flo, &fl, sizeof fl);
  }
  if (store) {
    memcpy(z0o, &z0, sizeof z0);
    memcpy(z1o, &z1, sizeof z1);
  }
}

/* the columns of one row: blocks of whole lanes, then a last one with its live lanes */
__attribute__((always_inline)) static inline void row_body(const tvLaneRow* u, const RowK* rk,
                                                           const float* row, int32_t i, int n,
                                                           int store, int clean, Acc* a,
                                                           double* z0o, double* z1o,
                                                           int64_t* flago) {
  v4d lane = {0, 1, 2, 3};
  const float *down = row - u->nx, *up = row + u->nx;
  int k = 0;
  const v4l all = {-1, -1, -1, -1};
  // dx from i and the lane, not by steps: the bits of every column's dx as the column code's
  double ik = (double)i; /* i + k, counted in doubles (exact) */
  for (; k + TV_LANES <= n; k += TV_LANES, ik += TV_LANES) {
    v4d dx = u->xb + (ik + lane) * u->cell;
    block(u, rk, a, row + i + k, down + i + k, up + i + k, dx, all, clean, store, z0o + k, z1o + k,
          flago + k);
  }
  if (k < n) {
    // the last lanes past the row's end count nothing; they read the grid's next columns, or
    // copies of the row's last column at the grid's end
    const float *pr = row + i + k, *pd = down + i + k, *pu = up + i + k;
    float pad[3][TV_LANES + 2];
    if (i + k + TV_LANES >= u->nx) {
      for (int q = -1; q <= TV_LANES; q++) {
        int m = k + q < n ? k + q : n - 1;
        pad[0][q + 1] = row[i + m];
        pad[1][q + 1] = down[i + m];
        pad[2][q + 1] = up[i + m];
      }
      pad[0][n - k + 1] = row[i + n];
      pr = pad[0] + 1;
      pd = pad[1] + 1;
      pu = pad[2] + 1;
    }
    v4d dx = u->xb + ((double)(i + k) + lane) * u->cell;
    v4l live = lane < (double)(n - k);
    block(u, rk, a, pr, pd, pu, dx, live, clean, store, z0o + k, z1o + k, flago + k);
  }
}

/* the spans in turn: the sums that carry no row's dy run on across the rows; a row's lengths,
 * x moments of length and z^2 differences go, with their y moments, into ls at its end */
__attribute__((always_inline)) static inline void rows_body(const tvLaneRow* u, tvLaneSpan* spans,
                                                            int nspans, int store, int clean,
                                                            tvLaneSums* ls, double* z0o,
                                                            double* z1o, int64_t* flago) {
  const v4d zero = {0, 0, 0, 0};
  Acc a;
  a.xxlen = lanes_load(ls->xxlen);
  a.xz2 = lanes_load(ls->xz2);
  a.z3 = lanes_load(ls->z3);
  a.n = lanes_load(ls->n);
  a.gx = lanes_load(ls->gx);
  a.gy = lanes_load(ls->gy);
  a.maxd = lanes_load(ls->maxd);
  a.nodata = lanes_load(ls->nodata);
  for (int r = 0; r < nspans; r++) {
    tvLaneSpan* sp = &spans[r];
    double dy = sp->dy;
    RowK rk = {dy * dy, u->ay * dy, {u->Ry[0] * dy, u->Ry[1] * dy, u->Ry[2] * dy}};
    a.len = a.xlen = a.z2 = a.special = zero;
    row_body(u, &rk, sp->row, sp->i, sp->n, store, clean, &a, z0o + sp->off, z1o + sp->off,
             flago + sp->off);
    lanes_add(ls->len, a.len);
    lanes_add(ls->xlen, a.xlen);
    lanes_add(ls->ylen, dy * a.len);
    lanes_add(ls->yylen, (dy * dy) * a.len);
    lanes_add(ls->xylen, dy * a.xlen);
    lanes_add(ls->z2, a.z2);
    lanes_add(ls->yz2, dy * a.z2);
    sp->special = (int32_t)hsum(a.special);
  }
  memcpy(ls->xxlen, &a.xxlen, sizeof a.xxlen);
  memcpy(ls->xz2, &a.xz2, sizeof a.xz2);
  memcpy(ls->z3, &a.z3, sizeof a.z3);
  memcpy(ls->n, &a.n, sizeof a.n);
  memcpy(ls->gx, &a.gx, sizeof a.gx);
  memcpy(ls->gy, &a.gy, sizeof a.gy);
  memcpy(ls->maxd, &a.maxd, sizeof a.maxd);
  memcpy(ls->nodata, &a.nodata, sizeof a.nodata);
}

#define ROWS_VARIANT(name, attr, clean)                                               \
  attr static void name(const tvLaneRow* u, tvLaneSpan* spans, int nspans, int store, \
                        tvLaneSums* ls, double* z0, double* z1, int64_t* flag) {      \
    rows_body(u, spans, nspans, store, clean, ls, z0, z1, flag);                      \
  }

ROWS_VARIANT(rows_base, , 0)
ROWS_VARIANT(rows_base_clean, , 1)
ROWS_VARIANT(rows_base_quiet, , 2)
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define TV_AVX2 1
ROWS_VARIANT(rows_avx2, __attribute__((target("avx2"))), 0)
ROWS_VARIANT(rows_avx2_clean, __attribute__((target("avx2"))), 1)
ROWS_VARIANT(rows_avx2_quiet, __attribute__((target("avx2"))), 2)
#endif

int tv_lanes_available(void) {
#ifdef TV_AVX2
  return __builtin_cpu_supports("avx2") ? 1 : 0;
#else
  return 0;
#endif
}

typedef void RowsFn(const tvLaneRow* u, tvLaneSpan* spans, int nspans, int store, tvLaneSums* ls,
                    double* z0, double* z1, int64_t* flag);

void tv_lanes_rows(const tvLaneRow* u, tvLaneSpan* spans, int nspans, int store, tvLaneSums* ls,
                   double* z0, double* z1, int64_t* flag) {
  // the variant: no-data checks, clean, quiet (see block)
  int mode = u->quiet && !store ? 2 : u->clean ? 1 : 0;
  static RowsFn* const base[3] = {rows_base, rows_base_clean, rows_base_quiet};
#ifdef TV_AVX2
  static RowsFn* const avx2[3] = {rows_avx2, rows_avx2_clean, rows_avx2_quiet};
  if (__builtin_cpu_supports("avx2")) {
    avx2[mode](u, spans, nspans, store, ls, z0, z1, flag);
    return;
  }
#endif
  base[mode](u, spans, nspans, store, ls, z0, z1, flag);
}

void tv_lanes_fold(const tvLaneSums* ls, double cA, tvAcc* acc) {
  double v = cA * hsum(lanes_load(ls->len)), spread = cA / 12.0; /* a cell's own moment */
  acc->v += v;
  acc->sx += cA * hsum(lanes_load(ls->xlen));
  acc->sy += cA * hsum(lanes_load(ls->ylen));
  acc->sz += 0.5 * cA * hsum(lanes_load(ls->z2));
  acc->sxx += cA * hsum(lanes_load(ls->xxlen)) + spread * v;
  acc->syy += cA * hsum(lanes_load(ls->yylen)) + spread * v;
  acc->szz += (cA / 3.0) * hsum(lanes_load(ls->z3));
  acc->sxy += cA * hsum(lanes_load(ls->xylen));
  acc->sxz += 0.5 * cA * hsum(lanes_load(ls->xz2));
  acc->syz += 0.5 * cA * hsum(lanes_load(ls->yz2));
  double n = hsum(lanes_load(ls->n));
  acc->area += cA * n;
  acc->gx += cA * hsum(lanes_load(ls->gx));
  acc->gy += cA * hsum(lanes_load(ls->gy));
  acc->contact += (int64_t)n;
  acc->nodata += (int64_t)hsum(lanes_load(ls->nodata));
  for (int q = 0; q < TV_LANES; q++)
    if (ls->maxd[q] > acc->maxd) acc->maxd = ls->maxd[q];
}
