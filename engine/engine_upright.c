/* engine_upright.c: the columns of an upright wheel (its axle horizontal), four at a time.
 *
 * Where the axle is horizontal, a vertical line meets a cylinder or a torus from below at a
 * closed-form height: with c0 the squared distance of the line from the axle and qy its
 * position along the axle, the cylinder's lower surface is at z0 = -sqrt(R^2 - c0) and the
 * torus's at -sqrt(so^2 - c0), so = Rm + sqrt(r^2 - qy^2) (relative to the wheel centre). Most penetrated columns are then one interval [z0, z1], z1 the
 * ground (or the cylinder's top). The rest (a torus column whose ground reaches the hole's
 * height, a cylinder's cell cut by a flat end, no-data next to a column) are flagged for the
 * general column code.
 *
 * Columns go in fixed lanes of TV_LANES, each lane with its own running sums, folded in lane
 * order at the end of the row: the same bits whatever the machine's vector width (no fused
 * multiply-add: -ffp-contract=off for this file). The lanes are GCC vector types; machines with
 * AVX2 take a clone on whole registers. Split into SSE2 halves the kernel measured twice as slow
 * as the column code (11 against 5.4 us per upright torus query), so elsewhere the engine keeps
 * to the column code (tv_upright_lanes). Forced on, the portable clone gave the AVX2 clone's
 * bits (terravol contact --json, torus and cylinder at 5 mm, compared with cmp).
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

static inline v4d sel(v4l m, v4d x) { return (v4d)(m & (v4l)x); }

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

static inline double hsum(v4d x) { return ((x[0] + x[1]) + x[2]) + x[3]; }

static inline v4d lanes_load(const double* p) {
  v4d x;
  memcpy(&x, p, sizeof x);
  return x;
}

static inline void lanes_add(double* p, v4d x) {
  x += lanes_load(p);
  memcpy(p, &x, sizeof x);
}

/* a chunk's running sums, lane by lane */
typedef struct Acc {
  v4d len, xlen, xxlen, z2, xz2, z3, n, gx, gy, maxd, nodata, special;
} Acc;

/* four columns: heights from pr (this row, with its neighbours at pr[-1] and pr[4]), pd and
 * pu (the rows below and above), centres at dx; live marks the lanes that count. clean: no
 * no-data can be near, so neither the heights nor the gradients need a check. */
__attribute__((always_inline)) static inline void block(const tvUprightRow* u, Acc* a,
                                                       const float* pr, const float* pd,
                                                       const float* pu, v4d dx, v4l live,
                                                       int clean, int store, double* z0o,
                                                       double* z1o, int64_t* flo) {
  const v4d zero = {0, 0, 0, 0}, one = {1, 1, 1, 1};
  v4d hz = load4(pr), hr = hz - u->cz;
  v4d qy = u->ax * dx + u->qyb;
  v4d c0 = dx * dx + u->dy2 - qy * qy;
  v4d z0, z1;
  v4l pen, simple;
  if (u->tilted) {
    // the column code's test of the ground point, then the entry below it: the closed form
    // with qy held at the ground (engine_columns.c, frozen_guess) and three Newton steps on
    // P^2 - k4 Q; a lane whose last step is not below a nanometre goes to the column code
    v4d qx = u->Rx[0] * dx + u->rc[0], q1 = u->Rx[1] * dx + u->rc[1];
    v4d q2 = u->Rx[2] * dx + u->rc[2];
    v4d s2 = dx * dx + u->dy2 + hr * hr, qg = qy + u->az * hr, P = s2 + u->pc;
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
  } else if (u->torus) {
    v4d s2 = u->r2 - qy * qy;
    v4d so = u->Rm + vsqrt(vmax(s2, zero)), tt = so * so - c0;
    z0 = -vsqrt(vmax(tt, zero));
    z1 = hr;
    pen = live & (s2 > zero) & (tt > zero) & (z0 < hr);
    simple = pen & (hr <= u->hole);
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
  v4l special = pen & ~simple;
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
  a->special += sel(special, one);
  v4l fl = (simple & 1) | (special & 2);
  memcpy(flo, &fl, sizeof fl);
  if (store) {
    memcpy(z0o, &z0, sizeof z0);
    memcpy(z1o, &z1, sizeof z1);
  }
}

__attribute__((always_inline)) static inline int chunk_body(const tvUprightRow* u, double dy,
                                                            int32_t i, int n, int store,
                                                            int clean, tvLaneSums* ls,
                                                            double* z0o, double* z1o,
                                                            int64_t* flago) {
  const v4d zero = {0, 0, 0, 0}, lane = {0, 1, 2, 3};
  // the row's constants: a copy, as the stores could alias *u
  const tvUprightRow c = *u;
  Acc a;
  a.len = a.xlen = a.xxlen = a.z2 = a.xz2 = a.z3 = zero;
  a.n = a.gx = a.gy = a.nodata = a.special = zero;
  a.maxd = lanes_load(ls->maxd);
  int k = 0;
  const v4l all = {-1, -1, -1, -1};
  for (; k + TV_LANES <= n; k += TV_LANES) {
    v4d dx = c.xb + ((double)(i + k) + lane) * c.cell;
    block(&c, &a, c.row + i + k, c.down + i + k, c.up + i + k, dx, all, clean, store, z0o + k,
          z1o + k, flago + k);
  }
  if (k < n) {
    // the last lanes past the chunk's end count nothing; they read the grid's next columns, or
    // copies of the chunk's last column at the grid's end
    const float *pr = c.row + i + k, *pd = c.down + i + k, *pu = c.up + i + k;
    float pad[3][TV_LANES + 2];
    if (i + k + TV_LANES >= c.nx) {
      for (int q = -1; q <= TV_LANES; q++) {
        int m = k + q < n ? k + q : n - 1;
        pad[0][q + 1] = c.row[i + m];
        pad[1][q + 1] = c.down[i + m];
        pad[2][q + 1] = c.up[i + m];
      }
      pad[0][n - k + 1] = c.row[i + n];
      pr = pad[0] + 1;
      pd = pad[1] + 1;
      pu = pad[2] + 1;
    }
    v4d dx = c.xb + ((double)(i + k) + lane) * c.cell;
    v4l live = lane < (double)(n - k);
    block(&c, &a, pr, pd, pu, dx, live, clean, store, z0o + k, z1o + k, flago + k);
  }
  // the chunk's lanes into the running ones, the y moments through the row's dy
  lanes_add(ls->len, a.len);
  lanes_add(ls->xlen, a.xlen);
  lanes_add(ls->xxlen, a.xxlen);
  lanes_add(ls->ylen, dy * a.len);
  lanes_add(ls->yylen, (dy * dy) * a.len);
  lanes_add(ls->xylen, dy * a.xlen);
  lanes_add(ls->z2, a.z2);
  lanes_add(ls->xz2, a.xz2);
  lanes_add(ls->yz2, dy * a.z2);
  lanes_add(ls->z3, a.z3);
  lanes_add(ls->n, a.n);
  lanes_add(ls->gx, a.gx);
  lanes_add(ls->gy, a.gy);
  lanes_add(ls->nodata, a.nodata);
  memcpy(ls->maxd, &a.maxd, sizeof a.maxd);
  return (int)hsum(a.special);
}

#define CHUNK_VARIANT(name, attr, clean)                                                         \
  attr static int name(const tvUprightRow* u, double dy, int32_t i, int n, int store,           \
                       tvLaneSums* ls, double* z0, double* z1, int64_t* flag) {                 \
    return chunk_body(u, dy, i, n, store, clean, ls, z0, z1, flag);                             \
  }

CHUNK_VARIANT(chunk_base, , 0)
CHUNK_VARIANT(chunk_base_clean, , 1)
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define TV_AVX2 1
CHUNK_VARIANT(chunk_avx2, __attribute__((target("avx2"))), 0)
CHUNK_VARIANT(chunk_avx2_clean, __attribute__((target("avx2"))), 1)
#endif

int tv_upright_lanes(void) {
#ifdef TV_AVX2
  return __builtin_cpu_supports("avx2") ? 1 : 0;
#else
  return 0;
#endif
}

int tv_upright_chunk(const tvUprightRow* u, double dy, int32_t i, int n, int store, tvLaneSums* ls,
                     double* z0, double* z1, int64_t* flag) {
#ifdef TV_AVX2
  if (__builtin_cpu_supports("avx2"))
    return u->clean ? chunk_avx2_clean(u, dy, i, n, store, ls, z0, z1, flag)
                    : chunk_avx2(u, dy, i, n, store, ls, z0, z1, flag);
#endif
  return u->clean ? chunk_base_clean(u, dy, i, n, store, ls, z0, z1, flag)
                  : chunk_base(u, dy, i, n, store, ls, z0, z1, flag);
}

void tv_upright_fold(const tvLaneSums* ls, double cA, tvAcc* acc) {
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
