/* tire_force.c: the wheel's wrench from its volume metrics, its penetrated columns and the
 * soil state; the commit of an accepted step's deformation. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "tire_internal.h"

/* what a gather reads of a column's soil (0 for a layer the terrain does not have) */
typedef struct ColState {
  float h, plastic, yield, jx, jy;
  uint32_t jstep;
  uint32_t soil;
} ColState;

static inline ColState col_state(const tvSoilState* st, const float* h, size_t k) {
  ColState c;
  c.h = h[k];
  if (st->plastic && st->yield && st->shear_x && st->shear_y && st->shear_step && st->soil) {
    c.plastic = st->plastic[k];
    c.yield = st->yield[k];
    c.jx = st->shear_x[k];
    c.jy = st->shear_y[k];
    c.jstep = st->shear_step[k];
    c.soil = st->soil[k];
    return c;
  }
  c.plastic = st->plastic ? st->plastic[k] : 0.0f;
  c.yield = st->yield ? st->yield[k] : 0.0f;
  c.jx = st->shear_x ? st->shear_x[k] : 0.0f;
  c.jy = st->shear_y ? st->shear_y[k] : 0.0f;
  c.jstep = st->shear_step ? st->shear_step[k] : 0u;
  c.soil = st->soil ? st->soil[k] : 0u;
  return c;
}

/* (== on the floats: a NaN never matches, so such a column is gathered again) */
static inline int same_state(const ColState* a, const ColState* b) {
  return a->h == b->h && a->plastic == b->plastic && a->yield == b->yield && a->jx == b->jx &&
         a->jy == b->jy && a->jstep == b->jstep && a->soil == b->soil;
}

/* per penetrated column, what both the wrench and the commit need besides its geometry and
 * load (ColGeo), one array per field: its cell and the state it was gathered from (the same state
 * may reuse it: gathered_again), whether its shear displacement is this step's */
typedef struct ColWas {
  size_t* idx; /* terrain cell index */
  float *h, *plastic, *yield, *jx, *jy;
  uint32_t *jstep, *soil;
  uint32_t* sheared; /* nonzero: (jx, jy) is this step's */
} ColWas;
#define WAS_WORDS 8 /* 4-byte arrays besides idx */

/* column q's state as gathered; and setting it */
static inline ColState was_state(const ColWas* c, size_t q) {
  return (ColState){c->h[q],  c->plastic[q], c->yield[q], c->jx[q],
                    c->jy[q], c->jstep[q],   c->soil[q]};
}

static inline void put_state(const ColWas* c, size_t q, ColState v) {
  c->h[q] = v.h, c->plastic[q] = v.plastic, c->yield[q] = v.yield;
  c->jx[q] = v.jx, c->jy[q] = v.jy, c->jstep[q] = v.jstep, c->soil[q] = v.soil;
}

/* a run of columns of one soil set: the set and its tan phi */
typedef struct RunSet {
  const tvSoilParams* soil;
  double tanphi;
} RunSet;

/* per penetrated column, its geometry and load, one array per component: the gather's loops
 * over them run two or four columns at a time */
typedef struct ColGeo {
  double* p[3];  /* contact point on the wheel surface (world) */
  double* n[3];  /* inward surface normal of the wheel there (world, unit) */
  double* vt[3]; /* slip velocity of the wheel surface over the soil, tangential (world) */
  double* cosn;  /* n . contact normal, clamped away from 0 */
  double* rn;    /* (the gather's work: the distance from the axle, then the powers) */
  double* along; /* (the gather's work: the point along the heading and across it, where the
                    extent is not taken in the tread's lanes) */
  double* across;
  double* depth;   /* mean penetration, m */
  double *pl, *yl; /* plastic sinkage (m) and yield pressure (Pa) it was gathered with */
  double* pr;      /* pressure, Pa */
  double *np, *ny; /* the plastic sinkage and yield pressure its load would leave */
  double* kl;      /* its loading stiffness for the wrench (load_lanes), N/m */
} ColGeo;
#define GEO_ARRAYS 20

/* (columns compared bit for bit as bytes: no padding in them) */
_Static_assert(sizeof(tvContactColumn) == 20, "tvContactColumn: five 4-byte fields");

/* |j| of a float displacement for the shear-work tally (a diagnostic): the squares of floats are
 * exact in double and cannot overflow, so one sum and one root do what hypot does, at most a
 * last bit apart */
static inline double shear_length(float jx, float jy) {
  return sqrt((double)jx * (double)jx + (double)jy * (double)jy);
}

/* Janosi-Hanamoto's share of the shear strength mobilised at displacement j (1 - e^0 is
 * exactly 0: no exp for a column not yet sheared) */
static double janosi(double j, double K) {
  return j == 0 ? 0.0 : 1.0 - exp(-j / K);
}

/* ISO frame and slip of the wheel against the contact normal N */
typedef struct Kin {
  double x[3], y[3], z[3];
  double vx, vy, wy, radius, slip, alpha;
} Kin;

/* what the last gather of a scratch was made from and what it found besides its columns */
typedef struct Gathered {
  int valid;
  const tvTerrain* t;
  const tvSoilTable* tab;
  const tvWheel* w;
  tvPose pose;
  tvWheelMotion mo;
  Kin kin;
  tvSoilState st;
  uint32_t step;
  uint64_t edits; /* the terrain's count of possible writes then (tv_terrain_edits) */
  size_t ncols;
  double length, width, b;
  double sink; /* the columns' sinkage below the undisturbed surface (the wrench's, with its
                  normal: contact_normal's) */
} Gathered;

struct tvForceScratch {
  ColWas col;
  void* col_mem; /* the arrays of col, col_cap columns each */
  size_t col_cap;
  ColGeo geo;
  double* geo_mem; /* the arrays of geo, geo_cap doubles each */
  size_t geo_cap;
  Gathered last;
  tvContactColumn* given; /* the last gather's columns as the query gave them */
  size_t given_cap;
  uint8_t* mark;
  size_t mark_cap;
  int64_t* rim;
  double* rimw;
  size_t rim_cap, rimw_cap;
  uint8_t* slide; /* the deposit's work mask (tv_soil_deposit) */
  size_t slide_cap;
  size_t* run; /* the last gather's runs of columns of one soil set: starts, then ncols */
  size_t run_cap, nrun;
  RunSet* set; /* the runs' sets */
  size_t set_cap;
  double* dist; /* the distributed wrench's work: DIST_ARRAYS arrays of dist_cap doubles */
  size_t dist_cap;
};

tvForceScratch* tv_force_scratch_create(void) {
  return calloc(1, sizeof(tvForceScratch));
}

void tv_force_scratch_destroy(tvForceScratch* s) {
  if (!s) return;
  free(s->col_mem);
  free(s->set);
  free(s->dist);
  free(s->given);
  free(s->geo_mem);
  free(s->mark);
  free(s->rim);
  free(s->rimw);
  free(s->slide);
  free(s->run);
  free(s);
}

static int grow(void** p, size_t* cap, size_t n, size_t sz) {
  if (n <= *cap) return 0;
  size_t nc = *cap ? *cap : 256;
  while (nc < n) nc *= 2;
  void* q = realloc(*p, nc * sz);
  if (!q) return -1;
  *p = q;
  *cap = nc;
  return 0;
}

/* room for n columns' geometry */
static int grow_geo(tvForceScratch* s, size_t n) {
  if (n <= s->geo_cap) return 0;
  size_t nc = s->geo_cap ? s->geo_cap : 256;
  while (nc < n) nc *= 2;
  double* q = realloc(s->geo_mem, nc * GEO_ARRAYS * sizeof(double));
  if (!q) return -1;
  s->geo_mem = q;
  s->geo_cap = nc;
  double** arr[GEO_ARRAYS] = {&s->geo.p[0],   &s->geo.p[1],  &s->geo.p[2],  &s->geo.n[0],
                              &s->geo.n[1],   &s->geo.n[2],  &s->geo.vt[0], &s->geo.vt[1],
                              &s->geo.vt[2],  &s->geo.cosn,  &s->geo.rn,    &s->geo.along,
                              &s->geo.across, &s->geo.depth, &s->geo.pl,    &s->geo.yl,
                              &s->geo.pr,     &s->geo.np,    &s->geo.ny,    &s->geo.kl};
  for (int k = 0; k < GEO_ARRAYS; k++) *arr[k] = q + (size_t)k * nc;
  return 0;
}

/* room for n columns' cells and states */
static int grow_col(tvForceScratch* s, size_t n) {
  if (n <= s->col_cap) return 0;
  size_t nc = s->col_cap ? s->col_cap : 256;
  while (nc < n) nc *= 2;
  void* q = realloc(s->col_mem, nc * (sizeof(size_t) + WAS_WORDS * sizeof(uint32_t)));
  if (!q) return -1;
  s->col_mem = q;
  s->col_cap = nc;
  ColWas* c = &s->col;
  // (idx first, aligned as the block is; the 4-byte arrays after it)
  c->idx = q;
  uint32_t* w = (uint32_t*)(void*)(c->idx + nc);
  float** f[5] = {&c->h, &c->plastic, &c->yield, &c->jx, &c->jy};
  for (int k = 0; k < 5; k++) *f[k] = (float*)(void*)(w + (size_t)k * nc);
  c->jstep = w + 5 * nc;
  c->soil = w + 6 * nc;
  c->sheared = w + 7 * nc;
  return 0;
}

const char* tv_force_model_name(tvForceModel m) {
  switch (m) {
    case TV_FORCE_VOLUMETRIC:
      return "volumetric";
    case TV_FORCE_HYPERVOLUME:
      return "hypervolume";
    case TV_FORCE_DISTRIBUTED:
      return "distributed";
  }
  return "unknown";
}

int tv_force_model_parse(const char* name) {
  if (strcmp(name, "volumetric") == 0) return TV_FORCE_VOLUMETRIC;
  if (strcmp(name, "hypervolume") == 0) return TV_FORCE_HYPERVOLUME;
  if (strcmp(name, "distributed") == 0) return TV_FORCE_DISTRIBUTED;
  return -1;
}

tvForceParams tv_force_params_default(void) {
  tvForceParams p;
  memset(&p, 0, sizeof p);
  p.model = TV_FORCE_HYPERVOLUME;
  p.a_lat = 0.88;
  p.b_lat = 0.85;
  p.v_eps = 0.01;
  return p;
}

static double dot(const double* a, const double* b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static void cross(const double* a, const double* b, double* o) {
  double x = a[1] * b[2] - a[2] * b[1], y = a[2] * b[0] - a[0] * b[2],
         z = a[0] * b[1] - a[1] * b[0];
  o[0] = x;
  o[1] = y;
  o[2] = z;
}

static inline double normalize(double* v) {
  double n = sqrt(dot(v, v));
  if (n > 0) {
    double inv = 1.0 / n;
    for (int k = 0; k < 3; k++) v[k] *= inv;
  }
  return n;
}

/* The gather's vector loops (GEO_LOOP: inlined into one variant per instruction set, below).
 * The inward normals of a tread (cylinder, mesh) at the columns' points p: towards the axle a
 * (world, unit) through c in the wheel's plane; (0, 0, 1) on the axle. In three loops: the
 * squared distances from the axle, their roots (roots_lanes: sqrt in a loop of its own, since
 * it may set errno), the normals (normals_base; AVX2's sqrt_pd lets tread_avx2 fuse them, with
 * the slips and the extent that follow). */
#define GEO_LOOP static inline __attribute__((always_inline))

/* a point's offset q = p - c less its part along the axle a: r = q - (q . a) a */
GEO_LOOP void off_axle(double q0, double q1, double q2, double a0, double a1, double a2,
                       double* r) {
  double qa = q0 * a0 + q1 * a1 + q2 * a2;
  r[0] = q0 - qa * a0;
  r[1] = q1 - qa * a1;
  r[2] = q2 - qa * a2;
}

GEO_LOOP void tread_dist2(size_t n, const double* restrict px, const double* restrict py,
                          const double* restrict pz, const double* c, const double* a,
                          double* restrict rr) {
  const double c0 = c[0], c1 = c[1], c2 = c[2], a0 = a[0], a1 = a[1], a2 = a[2];
  for (size_t q = 0; q < n; q++) {
    double r[3];
    off_axle(px[q] - c0, py[q] - c1, pz[q] - c2, a0, a1, a2, r);
    rr[q] = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
  }
}

GEO_LOOP void tread_dirs(size_t n, const double* restrict px, const double* restrict py,
                         const double* restrict pz, const double* c, const double* a,
                         const double* restrict rn, double* restrict nx, double* restrict ny,
                         double* restrict nz) {
  const double c0 = c[0], c1 = c[1], c2 = c[2], a0 = a[0], a1 = a[1], a2 = a[2];
  for (size_t q = 0; q < n; q++) {
    double r[3];
    off_axle(px[q] - c0, py[q] - c1, pz[q] - c2, a0, a1, a2, r);
    double inv = 1.0 / rn[q];
    nx[q] = -(r[0] * inv);
    ny[q] = -(r[1] * inv);
    nz[q] = -(r[2] * inv);
  }
}

/* Each column's slip velocity, the wheel surface's (centre c, velocity vel, angular velocity om)
 * less its part along the normal there, the normal's share of the contact normal kz (before its
 * clamp: cosn) and where the point lies along kx and ky. */
GEO_LOOP void col_slips(size_t n, const double* restrict px, const double* restrict py,
                        const double* restrict pz, const double* restrict nx,
                        const double* restrict ny, const double* restrict nz, const double* c,
                        const double* om, const double* vel, const Kin* kin, double* restrict vx,
                        double* restrict vy, double* restrict vz, double* restrict cz,
                        double* restrict along, double* restrict across) {
  const double c0 = c[0], c1 = c[1], c2 = c[2], o0 = om[0], o1 = om[1], o2 = om[2];
  const double v0 = vel[0], v1 = vel[1], v2 = vel[2];
  const double x0 = kin->x[0], x1 = kin->x[1], x2 = kin->x[2];
  const double y0 = kin->y[0], y1 = kin->y[1], y2 = kin->y[2];
  const double z0 = kin->z[0], z1 = kin->z[1], z2 = kin->z[2];
  for (size_t q = 0; q < n; q++) {
    double p0 = px[q], p1 = py[q], p2 = pz[q], n0 = nx[q], n1 = ny[q], n2 = nz[q];
    double r0 = p0 - c0, r1 = p1 - c1, r2 = p2 - c2;
    // the surface's velocity: vel + om x r
    double u0 = v0 + (o1 * r2 - o2 * r1), u1 = v1 + (o2 * r0 - o0 * r2),
           u2 = v2 + (o0 * r1 - o1 * r0);
    double vn = u0 * n0 + u1 * n1 + u2 * n2;
    vx[q] = u0 - vn * n0;
    vy[q] = u1 - vn * n1;
    vz[q] = u2 - vn * n2;
    cz[q] = n0 * z0 + n1 * z1 + n2 * z2;
    along[q] = p0 * x0 + p1 * x1 + p2 * x2;
    across[q] = p0 * y0 + p1 * y1 + p2 * y2;
  }
}

/* the bits of a double and back (memcpy: no aliasing questions; the loops keep it in registers) */
static inline __attribute__((always_inline)) uint64_t dbl_bits(double d) {
  uint64_t u;
  memcpy(&u, &d, sizeof u);
  return u;
}

static inline __attribute__((always_inline)) double bits_dbl(uint64_t u) {
  double d;
  memcpy(&d, &u, sizeof d);
  return d;
}

/* all ones where c holds, 0 elsewhere; and a where mask m is all ones, b where it is 0 (a select
 * by the bits: a ?: whose arm GCC can share with an earlier quotient leaves a branch in the loop
 * and keeps it from vectorising) */
static inline __attribute__((always_inline)) uint64_t lane_mask(int c) {
  return (uint64_t)0 - (uint64_t)c;
}

static inline __attribute__((always_inline)) double pick(uint64_t m, double a, double b) {
  return bits_dbl((dbl_bits(a) & m) | (dbl_bits(b) & ~m));
}

/* a = hi + lo, hi of 26 significant bits (Veltkamp): products of halves are exact */
#define SPLIT26(a, hi, lo)         \
  do {                             \
    double c_ = 134217729.0 * (a); \
    (hi) = c_ - (c_ - (a));        \
    (lo) = (a) - (hi);             \
  } while (0)

/* z^e for a column's total sinkage, as exp(e log z) carried in two doubles (no libm: a loop of
 * them vectorises, and without fused multiply-adds every machine gives the same bits). Within
 * about 1 ulp of pow for z in [2^-300, 2^300] and |e| <= 3, e != 1; NaN elsewhere (the caller
 * then asks pow). */
GEO_LOOP double pow_lane(double zq, double ev, int e_held) {
  const double ln2_hi = 0x1.62e42fefa3800p-1, ln2_lo = 0x1.ef35793c76730p-45; /* hi: 42 bits */
  // z = 2^k m with m in [sqrt(1/2), sqrt(2)) (from the bits; k exact as a double)
  uint64_t ix = dbl_bits(zq);
  uint64_t u = ix + (0x3ff0000000000000ull - 0x3fe6a09e667f3bcdull);
  double m = bits_dbl(ix - (u & 0xfff0000000000000ull) + 0x3ff0000000000000ull);
  double k = (bits_dbl((u >> 52) | 0x4330000000000000ull) - 0x1p52) - 1023.0;
  // f = (m - 1) / (m + 1) as fh + fl: m - 1 is exact, m + 1 = d + dl, fh d exactly p + pe
  double s = m - 1.0;
  double d = m + 1.0, dv = d - m, dl = (m - (d - dv)) + (1.0 - dv);
  double fh = s / d, fa, fb, da, db;
  SPLIT26(fh, fa, fb);
  SPLIT26(d, da, db);
  double p = fh * d, pe = ((fa * da - p) + fa * db + fb * da) + fb * db;
  double fl = (((s - p) - pe) - fh * dl) / d;
  // log m = 2 atanh f = 2 f + f w P(w), w = f^2 <= 0.0295 (the series to w^9: 2^-60)
  double w = fh * fh;
  double P = 2.0 / 21;
  P = P * w + 2.0 / 19, P = P * w + 2.0 / 17, P = P * w + 2.0 / 15;
  P = P * w + 2.0 / 13, P = P * w + 2.0 / 11, P = P * w + 2.0 / 9, P = P * w + 2.0 / 7;
  P = P * w + 2.0 / 5, P = P * w + 2.0 / 3;
  // log z = k ln2 + log m = yh + yl (k ln2_hi and 2 fh exact; their sum's error kept)
  double a = k * ln2_hi, b = 2.0 * fh;
  double sh = a + b, bv = sh - a, se = (a - (sh - bv)) + (b - bv);
  double lo = se + (k * ln2_lo + (2.0 * fl + fh * w * P));
  double yh = sh + lo, yl = lo - (yh - sh);
  // t = e log z = th + tl (e yh exactly th + te)
  double ea, eb, ya, yb;
  SPLIT26(ev, ea, eb);
  SPLIT26(yh, ya, yb);
  double th = ev * yh, te = ((ea * ya - th) + ea * yb + eb * ya) + eb * yb;
  double tl = te + ev * yl;
  // e^t = 2^j e^r, j the nearest integer to t / ln2 (th - j ln2_hi exact), |r| <= 0.35
  double jq = th * 0x1.71547652b82fep+0 + 0x1.8p52;
  double j = jq - 0x1.8p52;
  double rh = th - j * ln2_hi, rl = tl - j * ln2_lo;
  double r = rh + rl, rr = rl - (r - rh);
  // e^r by its series to r^13 (2^-57), the last bits rr to first order
  double Q = 1.0 / 6227020800.0;
  Q = Q * r + 1.0 / 479001600.0, Q = Q * r + 1.0 / 39916800.0;
  Q = Q * r + 1.0 / 3628800.0, Q = Q * r + 1.0 / 362880.0, Q = Q * r + 1.0 / 40320.0;
  Q = Q * r + 1.0 / 5040.0, Q = Q * r + 1.0 / 720.0, Q = Q * r + 1.0 / 120.0;
  Q = Q * r + 1.0 / 24.0, Q = Q * r + 1.0 / 6.0, Q = Q * r + 0.5;
  double er = 1.0 + (r + (r * r * Q + rr * (1.0 + r)));
  // 2^j from j's bits in jq (|j| <= 900 here); NaN where pow must answer
  // (e_held: the caller knows e in range, a constant that drops its tests)
  uint64_t held = (uint64_t)0 - (uint64_t)((zq >= 0x1p-300) & (zq <= 0x1p300) &
                                           (e_held | ((ev >= -3.0) & (ev <= 3.0) & (ev != 1.0))));
  uint64_t v = dbl_bits(er * bits_dbl((dbl_bits(jq) + 1023) << 52));
  return bits_dbl((v & held) | (0x7ff8000000000000ull & ~held));
}

GEO_LOOP void pow_lanes(size_t n, const double* restrict z, const double* restrict e,
                        double* restrict out) {
  for (size_t q = 0; q < n; q++) out[q] = pow_lane(z[q], e[q], 0);
}

#undef SPLIT26

/* what a run of columns of one soil set needs of it for their loads and the wrench's sums */
typedef struct SoilRun {
  double Ke;     /* elastic stiffness, Pa/m */
  double k;      /* Bekker modulus at this patch's b */
  double en;     /* exponent of the virgin curve (1 under the volumetric law) */
  double n;      /* the set's own exponent (the loading stiffness) */
  double dA;     /* cell area, m^2 */
  double kel;    /* Ke dA */
  double cdA;    /* cohesion on a cell, c dA, N */
  double K;      /* shear modulus, m */
  double tanphi; /* tan of the friction angle */
  int rigid, volumetric;
} SoilRun;

/* what the wrench adds up over the columns that carry load */
typedef struct LoadSums {
  double fn, cop[3], area, cw, tanphi, Kw, kload, kunload;
} LoadSums;

/* The wrench's sums over the columns [q, n) of one soil set's run, in column order: each column
 * that carries load adds its force, stiffnesses on loading and unloading (sinking further: the
 * virgin curve's slope where the column yields, elastic elsewhere; rising: elastic), centre of
 * pressure and shear parameters. */
GEO_LOOP void sum_lanes(size_t q, size_t n, const ColGeo* g, const SoilRun* sr, LoadSums* ls) {
  // (the run's constants and the sums as locals, in registers over the loop)
  const double dA = sr->dA, kel = sr->kel, cdA = sr->cdA, K = sr->K, tp = sr->tanphi;
  LoadSums a = *ls;
  for (; q < n; q++) {
    double f = g->pr[q] * dA;
    if (!(f > 0)) continue;
    a.kunload += kel;
    a.kload += g->kl[q];
    a.fn += f;
    for (int k = 0; k < 3; k++) a.cop[k] += f * g->p[k][q];
    a.area += dA;
    a.cw += cdA;
    a.tanphi += tp * f;
    a.Kw += K * f;
  }
  *ls = a;
}

/* Each column's point in the middle of its penetrated part, on the tread, and its depth and
 * state for the loads, from its cell (x0, y0, cell: the grid's) and the state it was gathered
 * from */
GEO_LOOP void cell_lanes(size_t q, size_t n, const tvContactColumn* restrict cols,
                         const ColWas* col, double x0, double y0, double cell, const ColGeo* g) {
  for (; q < n; q++) {
    double d = cols[q].depth;
    g->p[0][q] = x0 + (cols[q].i + 0.5) * cell;
    g->p[1][q] = y0 + (cols[q].j + 0.5) * cell;
    g->p[2][q] = col->h[q] - 0.5 * d;
    g->depth[q] = d;
    g->pl[q] = col->plastic[q];
    g->yl[q] = col->yield[q];
  }
}

/* A column's total sinkage and exponent where it loads the virgin curve (tv_soil_load_virgin;
 * a set that is not rigid), 1^0.5 elsewhere. (Chosen by masks of their bits: a sum only one
 * branch needs would not be taken in lanes.) */
GEO_LOOP void sink_of(double dq, double pl, double yl, const SoilRun* sr, double* z, double* e) {
  uint64_t virgin = lane_mask((dq > 0) & !(sr->Ke * dq <= yl));
  *z = pick(virgin, pl + dq, 1.0);
  *e = pick(virgin, sr->en, 0.5);
}

/* The run's powers zn = (plastic + depth)^en (sink_of's, pow_lane's); whether any is NaN,
 * left to pow */
GEO_LOOP int sink_pow_run(size_t n, const double* restrict d, const double* restrict pl,
                          const double* restrict yl, const SoilRun* sr, double* restrict zn,
                          int e_held) {
  uint64_t odd = 0;
  for (size_t q = 0; q < n; q++) {
    double z, e;
    sink_of(d[q], pl[q], yl[q], sr, &z, &e);
    double v = pow_lane(z, e_held ? sr->en : e, e_held);
    zn[q] = v;
    odd |= lane_mask(v != v);
  }
  return odd != 0;
}

/* (a loop of its own where the run's exponent is in pow_lane's range: then both of sink_of's,
 * 0.5 being one, are, and the lanes skip the exponent's tests; and they all take the run's, as
 * pow_lane gives 1^e exactly 1 for any e in range, as it does 1^0.5) */
GEO_LOOP int sink_pow_lanes(size_t n, const double* restrict d, const double* restrict pl,
                            const double* restrict yl, const SoilRun* sr, double* restrict zn) {
  if (sr->en >= -3.0 && sr->en <= 3.0 && sr->en != 1.0)
    return sink_pow_run(n, d, pl, yl, sr, zn, 1);
  return sink_pow_run(n, d, pl, yl, sr, zn, 0);
}

/* The run's loads given zn = (plastic + depth)^en (tv_soil_load_pow's, in lanes, for a set
 * that is not rigid): pressure pr, new plastic sinkage np and yield pressure ny; and each
 * column's loading stiffness for the wrench, kl (the virgin curve's slope n p / s, at most
 * K_e dA; NaN where it needs a power: the caller's load_stiffness). (Every lane's arithmetic
 * done whatever its conditions, only selects under them: the loop vectorises.) Returns whether
 * any kl is NaN. */
GEO_LOOP int load_lanes(size_t n, const double* restrict d, const double* restrict pl,
                        const double* restrict yl, const double* restrict zn, const SoilRun* sr,
                        double* restrict pr, double* restrict np, double* restrict ny,
                        double* restrict kl) {
  const double Ke = sr->Ke, k = sr->k, sn_ = sr->n, dA = sr->dA, kel = sr->kel;
  // (the virgin curve's slope n p / s needs p below K_e depth, never under the volumetric law,
  // and n > 0)
  const uint64_t below = lane_mask(!sr->volumetric && sr->n > 0);
  uint64_t odd = 0;
  for (size_t q = 0; q < n; q++) {
    double dq = d[q], p0 = pl[q], y = yl[q];
    double e = Ke * dq, v = k * zn[q];
    double pv = v < e ? v : e;
    double npv = p0 + dq - pv / Ke;
    npv = npv < p0 ? p0 : npv;
    uint64_t loaded = lane_mask(dq > 0), yields = loaded & lane_mask(!(e <= y));
    double p = pick(yields, pv, pick(loaded, e, 0.0));
    double nq = pick(yields, npv, p0), yq = pick(yields, pv, y);
    pr[q] = p;
    np[q] = nq;
    ny[q] = yq;
    double sk = sn_ * p / (nq + p / Ke) * dA;
    double kv = sk < kel ? sk : kel;
    uint64_t slope = lane_mask(yq == p), virgin = below & lane_mask(p < e);
    kl[q] = pick(slope, pick(virgin, kv, NAN), kel);
    odd |= slope & ~virgin;
  }
  return odd != 0;
}

/* a rigid set's run: elastic, no change of state (tv_soil_load_pow's), its stiffness K_e dA */
GEO_LOOP void rigid_lanes(size_t n, const double* restrict d, const double* restrict pl,
                          const double* restrict yl, const SoilRun* sr, double* restrict pr,
                          double* restrict np, double* restrict ny, double* restrict kl) {
  const double Ke = sr->Ke, kel = sr->kel;
  for (size_t q = 0; q < n; q++) {
    double dq = d[q];
    pr[q] = dq > 0 ? Ke * dq : 0.0;
    np[q] = pl[q];
    ny[q] = yl[q];
    kl[q] = kel;
  }
}

/* the distributed wrench's per-column terms (dist_lanes), one array each */
typedef struct DistCols {
  double* tau;  /* the shear stress, Pa (the caller's, 0 where the column carries no load) */
  double* f[3]; /* the force (world), N */
  double* m[3]; /* its moment about the wheel's centre (world), N m */
  double* t;    /* its shear's part along the heading (traction), N */
  double* cp;   /* its pressure's part along the heading (compaction, negated), N */
} DistCols;
#define DIST_ARRAYS 9

/* Each column's distributed force: its pressure pr along the tread's normal n over the tread
 * area dS whose plan view is the cell (dA / cosn), its shear tau against its slip velocity vt
 * (of magnitude smoothed by eps2 = v_eps^2); the force's moment about the centre c and its
 * parts along the heading x. The wrench's formulas in its order; every column, whatever its
 * load (the sums take those that carry one). */
GEO_LOOP void dist_lanes(size_t q, size_t n, const ColGeo* g, const double* c, const double* x,
                         double dA, double eps2, const DistCols* o) {
  const double c0 = c[0], c1 = c[1], c2 = c[2], x0 = x[0], x1 = x[1], x2 = x[2];
  for (; q < n; q++) {
    double pr = g->pr[q], tau = o->tau[q];
    double dS = dA / g->cosn[q];
    double v0 = g->vt[0][q], v1 = g->vt[1][q], v2 = g->vt[2][q];
    double n0 = g->n[0][q], n1 = g->n[1][q], n2 = g->n[2][q];
    double vmag = sqrt(v0 * v0 + v1 * v1 + v2 * v2 + eps2);
    double pn = pr * dS, ts = tau * dS;
    double f0 = pn * n0 - ts * v0 / vmag, f1 = pn * n1 - ts * v1 / vmag;
    double f2 = pn * n2 - ts * v2 / vmag;
    double r0 = g->p[0][q] - c0, r1 = g->p[1][q] - c1, r2 = g->p[2][q] - c2;
    o->f[0][q] = f0, o->f[1][q] = f1, o->f[2][q] = f2;
    o->m[0][q] = r1 * f2 - r2 * f1, o->m[1][q] = r2 * f0 - r0 * f2, o->m[2][q] = r0 * f1 - r1 * f0;
    o->t[q] = ts * (v0 * x0 + v1 * x1 + v2 * x2) / vmag;
    o->cp[q] = pn * (n0 * x0 + n1 * x1 + n2 * x2);
  }
}

/* the distributed wrench's sums s (F and M, world; traction, compaction) over the columns
 * [q, n) that carry load, in column order */
GEO_LOOP void dist_sums(size_t q, size_t n, const ColGeo* g, const DistCols* o, double* s) {
  for (; q < n; q++) {
    if (!(g->pr[q] > 0)) continue;
    for (int k = 0; k < 3; k++) {
      s[k] += o->f[k][q];
      s[3 + k] += o->m[k][q];
    }
    s[6] -= o->t[q];
    s[7] -= o->cp[q];
  }
}

/* A column's loading stiffness where load_lanes leaves it to a power: the virgin curve's slope
 * k n s^(n-1) where the elastic line capped the pressure (or the volumetric law gave it), at
 * most K_e dA; elastic where the column does not yield. */
static double load_stiffness(const SoilRun* sr, double depth, double pressure, double plastic,
                             double yield) {
  double kel = sr->kel;
  if (sr->rigid || yield != pressure || !(sr->n > 0)) return kel;
  double sn = plastic + pressure / sr->Ke;
  int virgin = !sr->volumetric && pressure < sr->Ke * depth;
  double slope = virgin ? sr->n * pressure / sn : sr->k * sr->n * pow(sn, sr->n - 1.0);
  double sk = slope * sr->dA;
  return sk < kel ? sk : kel;
}

/* the vector loops once per instruction set: machines with AVX2 take four columns at a time
 * (no fused multiply-add in either: the same bits) */
#define GEO_VARIANT(sfx, attr)                                                                    \
  attr static void slips_##sfx(size_t n, const ColGeo* g, const double* c, const double* om,      \
                               const double* vel, const Kin* kin) {                               \
    col_slips(n, g->p[0], g->p[1], g->p[2], g->n[0], g->n[1], g->n[2], c, om, vel, kin, g->vt[0], \
              g->vt[1], g->vt[2], g->cosn, g->along, g->across);                                  \
  }                                                                                               \
  attr static void pow_##sfx(size_t n, const double* z, const double* e, double* out) {           \
    pow_lanes(n, z, e, out);                                                                      \
  }                                                                                               \
  attr static void loads_##sfx(size_t q, size_t n, const ColGeo* g, const SoilRun* sr) {          \
    const double *d = g->depth + q, *pl = g->pl + q, *yl = g->yl + q;                             \
    double* zn = g->rn + q;                                                                       \
    if (sr->rigid) {                                                                              \
      rigid_lanes(n, d, pl, yl, sr, g->pr + q, g->np + q, g->ny + q, g->kl + q);                  \
      return;                                                                                     \
    }                                                                                             \
    if (sink_pow_lanes(n, d, pl, yl, sr, zn))                                                     \
      for (size_t e = 0; e < n; e++)                                                              \
        if (zn[e] != zn[e]) {                                                                     \
          double z, x;                                                                            \
          sink_of(d[e], pl[e], yl[e], sr, &z, &x);                                                \
          zn[e] = pow(z, x);                                                                      \
        }                                                                                         \
    double *pr = g->pr + q, *np = g->np + q, *ny = g->ny + q, *kl = g->kl + q;                    \
    if (load_lanes(n, d, pl, yl, zn, sr, pr, np, ny, kl))                                         \
      for (size_t e = 0; e < n; e++)                                                              \
        if (kl[e] != kl[e]) kl[e] = load_stiffness(sr, d[e], pr[e], np[e], ny[e]);                \
  }

/* the soil layers a commit writes */
typedef struct SoilLayers {
  float *h, *plastic, *yield, *jx, *jy;
  uint32_t* mark;
} SoilLayers;

/* what a commit's pass over its columns adds up */
typedef struct ColumnSums {
  tvSoilBalance b;
  double displaced, transported;
} ColumnSums;

typedef struct GeoLoops {
  void (*slips)(size_t n, const ColGeo* g, const double* c, const double* om, const double* vel,
                const Kin* kin);
  void (*pow)(size_t n, const double* z, const double* e, double* out);
  /* the loads of the run of columns [q, q + n) of one soil set (sink_lanes, pow_lanes with
   * column_pow's fix-up, load_lanes with load_stiffness's) */
  void (*loads)(size_t q, size_t n, const ColGeo* g, const SoilRun* sr);
  /* written with intrinsics where AVX2 has them (below): the columns' cells, states and points
   * (states_cells: a soil with every layer, cells of int32 indices), the tread's normals with
   * the slips and the extent (tread_base's), the patch's extent, the contact normal's slope sums,
   * the columns' box */
  int (*cells)(size_t n, const tvContactColumn* cols, tvContactColumn* given, const tvSoilState* st,
               const float* h, const ColWas* col, const ColGeo* g, const tvGrid* grid,
               uint32_t step);
  void (*tread)(size_t n, const ColGeo* g, const double* c, const double* a, const double* om,
                const double* vel, const Kin* kin, double* ext);
  void (*extent)(size_t n, const ColGeo* g, double* xlo, double* xhi, double* ylo, double* yhi);
  void (*slopes)(const float* h0, const tvGrid* g, const tvContactColumn* cols, size_t ncols,
                 double* gx, double* gy, double* sink);
  void (*box)(const tvContactColumn* cols, size_t n, int32_t* box);
  /* the wrench's sums over the run [q, n) (sum_lanes') */
  void (*sums)(size_t q, size_t n, const ColGeo* g, const SoilRun* sr, LoadSums* ls);
  /* the distributed wrench's per-column terms and their sums s (dist_lanes', dist_sums') */
  void (*dist)(size_t n, const ColGeo* g, const double* c, const double* x, double dA, double eps2,
               const DistCols* o, double* s);
  /* the commit's pass over its columns without a tally (commit_columns') */
  void (*commit)(const tvForceScratch* s, const SoilLayers* L, uint32_t step, double dt,
                 double dA, double slip, int bulldozing, ColumnSums* out);
  /* the cells that take slip transport (transport_base's) */
  int (*transport)(tvForceScratch* s, const tvGrid* g, const double* c, const Kin* kin, double d0,
                   double d1, double hw, const int32_t* bb, const int32_t* box, double reach,
                   double fall, int n, int32_t* dbox);
  /* whether the columns' states are those they were gathered from (unchanged_lanes') */
  int (*unchanged)(const ColWas* col, const tvSoilState* st, const float* h, size_t n);
} GeoLoops;

/* the table for this machine (defined below, once every loop is) */
static const GeoLoops* geo_loops(void);

GEO_VARIANT(base, )
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define TV_GEO_AVX2 1
#include <immintrin.h>
GEO_VARIANT(avx2, __attribute__((target("avx2"))))
#endif

/* z^e for n columns: pow_lanes where it holds, libm's pow elsewhere (and for e = 1, which pow
 * gives exactly) */
static void column_pow(const GeoLoops* gl, size_t n, const double* z, const double* e,
                       double* out) {
  gl->pow(n, z, e, out);
  for (size_t q = 0; q < n; q++)
    if (out[q] != out[q]) out[q] = pow(z[q], e[q]);
}

void tv_force_pow(size_t n, const double* z, const double* e, double* out) {
  column_pow(geo_loops(), n, z, e, out);
}

/* rn[q] = sqrt(rn[q]) for the squared distances from the axle (never negative: no errno); whether
 * any root is not above 0 */
static inline int roots_lanes(size_t q, size_t n, double* rn) {
  int on_axle = 0;
  for (; q < n; q++) {
    rn[q] = sqrt(rn[q]);
    on_axle |= !(rn[q] > 0);
  }
  return on_axle;
}

/* The tread's normals at the columns' points (tread_dist2, roots_lanes, tread_dirs); whether
 * any point is on the axle. */
static int normals_base(size_t n, const ColGeo* g, const double* c, const double* a) {
  tread_dist2(n, g->p[0], g->p[1], g->p[2], c, a, g->rn);
  int on_axle = roots_lanes(0, n, g->rn);
  tread_dirs(n, g->p[0], g->p[1], g->p[2], c, a, g->rn, g->n[0], g->n[1], g->n[2]);
  return on_axle;
}

/* The columns [q, n): each one as given (into given), its cell and the state it is in (st has
 * every layer), whether its shear displacement is this step's, then its point, depth and state
 * for the loads (cell_lanes). Returns whether all are of soil id `id`. */
static inline int states_cells(size_t q, size_t n, const tvContactColumn* cols,
                               tvContactColumn* given, const tvSoilState* st, const float* h,
                               const ColWas* col, const ColGeo* g, const tvGrid* grid,
                               uint32_t step, uint32_t id) {
  const size_t nx = (size_t)grid->nx;
  int one_id = 1;
  for (size_t e = q; e < n; e++) {
    given[e] = cols[e];
    size_t k = (size_t)cols[e].j * nx + (size_t)cols[e].i;
    col->idx[e] = k;
    col->h[e] = h[k], col->plastic[e] = st->plastic[k], col->yield[e] = st->yield[k];
    col->jx[e] = st->shear_x[k], col->jy[e] = st->shear_y[k];
    col->jstep[e] = st->shear_step[k], col->soil[e] = st->soil[k];
    col->sheared[e] = step > 0 && st->shear_step[k] == step;
    one_id &= col->soil[e] == id;
  }
  cell_lanes(q, n, cols, col, grid->x0, grid->y0, grid->cell, g);
  return one_id;
}

static int cells_base(size_t n, const tvContactColumn* cols, tvContactColumn* given,
                      const tvSoilState* st, const float* h, const ColWas* col, const ColGeo* g,
                      const tvGrid* grid, uint32_t step) {
  if (n == 0) return 1;
  const size_t k0 = (size_t)cols[0].j * (size_t)grid->nx + (size_t)cols[0].i;
  return states_cells(0, n, cols, given, st, h, col, g, grid, step, st->soil[k0]);
}

#ifdef TV_GEO_AVX2
/* states_cells four columns at a time where the grid's cells have int32 indices: the columns'
 * cells and depths by their words, the layers' values by the cells' (the same operations in the
 * same order: the same bits; the soil ids, bytes, one by one) */
__attribute__((target("avx2"))) static int cells_avx2(size_t n, const tvContactColumn* cols,
                                                      tvContactColumn* given,
                                                      const tvSoilState* st_in, const float* h,
                                                      const ColWas* col_in, const ColGeo* g_in,
                                                      const tvGrid* grid, uint32_t step) {
  _Static_assert(sizeof(size_t) == 8, "size_t: 8 bytes on x86_64");
  if (n == 0) return 1;
  // (the arrays as locals: the stores of intrinsics may alias anything, the structs' pointers
  // would be loaded again after each)
  const tvSoilState st = *st_in;
  const ColWas col = *col_in;
  const ColGeo g = *g_in;
  const uint8_t* sid = st.soil;
  const uint32_t id0 = sid[(size_t)cols[0].j * (size_t)grid->nx + (size_t)cols[0].i];
  const __m128i first = _mm_set1_epi32((int)id0);
  __m128i one_id = _mm_set1_epi32(-1);
  const __m128i rec = _mm_setr_epi32(0, 5, 10, 15), nx = _mm_set1_epi32(grid->nx);
  const __m128i now = _mm_set1_epi32((int)step), keeps = _mm_set1_epi32(step > 0 ? -1 : 0);
  const __m256d x0 = _mm256_set1_pd(grid->x0), y0 = _mm256_set1_pd(grid->y0);
  const __m256d cell = _mm256_set1_pd(grid->cell), half = _mm256_set1_pd(0.5);
  const int* js = (const int*)(const void*)st.shear_step;
  size_t q = 0;
  for (; q + 4 <= n; q += 4) {
    const int* w = (const int*)(const void*)&cols[q];
    // (the four columns as given: 80 bytes)
    __m256i* to = (__m256i*)(void*)&given[q];
    const __m256i* from = (const __m256i*)(const void*)w;
    _mm256_storeu_si256(to, _mm256_loadu_si256(from));
    _mm256_storeu_si256(to + 1, _mm256_loadu_si256(from + 1));
    _mm_storeu_si128((__m128i*)(void*)(to + 2), _mm_loadu_si128((const __m128i*)(from + 2)));
    __m128i ci = _mm_i32gather_epi32(w, rec, 4), cj = _mm_i32gather_epi32(w + 1, rec, 4);
    __m128i k = _mm_add_epi32(_mm_mullo_epi32(cj, nx), ci);
    __m128 hk = _mm_i32gather_ps(h, k, 4), pl = _mm_i32gather_ps(st.plastic, k, 4);
    __m128 yl = _mm_i32gather_ps(st.yield, k, 4);
    __m128i jstep = _mm_i32gather_epi32(js, k, 4);
    _mm_storeu_ps(col.h + q, hk);
    _mm_storeu_ps(col.plastic + q, pl);
    _mm_storeu_ps(col.yield + q, yl);
    _mm_storeu_ps(col.jx + q, _mm_i32gather_ps(st.shear_x, k, 4));
    _mm_storeu_ps(col.jy + q, _mm_i32gather_ps(st.shear_y, k, 4));
    _mm_storeu_si128((__m128i*)(void*)(col.jstep + q), jstep);
    _mm_storeu_si128((__m128i*)(void*)(col.sheared + q),
                     _mm_and_si128(keeps, _mm_cmpeq_epi32(jstep, now)));
    _mm256_storeu_si256((__m256i*)(void*)(col.idx + q), _mm256_cvtepu32_epi64(k));
    __m128i ids = _mm_setr_epi32(
        sid[(uint32_t)_mm_extract_epi32(k, 0)], sid[(uint32_t)_mm_extract_epi32(k, 1)],
        sid[(uint32_t)_mm_extract_epi32(k, 2)], sid[(uint32_t)_mm_extract_epi32(k, 3)]);
    _mm_storeu_si128((__m128i*)(void*)(col.soil + q), ids);
    one_id = _mm_and_si128(one_id, _mm_cmpeq_epi32(ids, first));
    __m256d d = _mm256_cvtps_pd(_mm_i32gather_ps((const float*)(const void*)(w + 2), rec, 4));
    __m256d i = _mm256_cvtepi32_pd(ci), j = _mm256_cvtepi32_pd(cj);
    _mm256_storeu_pd(g.p[0] + q, _mm256_add_pd(x0, _mm256_mul_pd(_mm256_add_pd(i, half), cell)));
    _mm256_storeu_pd(g.p[1] + q, _mm256_add_pd(y0, _mm256_mul_pd(_mm256_add_pd(j, half), cell)));
    _mm256_storeu_pd(g.p[2] + q, _mm256_sub_pd(_mm256_cvtps_pd(hk), _mm256_mul_pd(half, d)));
    _mm256_storeu_pd(g.depth + q, d);
    _mm256_storeu_pd(g.pl + q, _mm256_cvtps_pd(pl));
    _mm256_storeu_pd(g.yl + q, _mm256_cvtps_pd(yl));
  }
  return states_cells(q, n, cols, given, st_in, h, col_in, g_in, grid, step, id0) &
         (_mm_movemask_epi8(one_id) == 0xffff);
}
#endif

/* (0, 0, 1) for the normals [q, n) of points on the axle */
static void on_axle_up(size_t q, size_t n, const ColGeo* g) {
  for (; q < n; q++)
    if (!(g->rn[q] > 0)) g->n[0][q] = 0, g->n[1][q] = 0, g->n[2][q] = 1;
}

/* the inward normal of the wheel surface at world point p: towards the axle in the wheel's
 * plane (cylinders and meshes: their treads), towards the core circle for a torus */
static inline void wheel_normal(const tvWheel* w, const double* R, const double* c, const double* p,
                                double* n) {
  double a[3] = {R[1], R[4], R[7]};
  double q[3] = {p[0] - c[0], p[1] - c[1], p[2] - c[2]};
  double qa = dot(q, a);
  double r[3] = {q[0] - qa * a[0], q[1] - qa * a[1], q[2] - qa * a[2]};
  double rn = normalize(r);
  if (w->kind == TV_WHEEL_TORUS && rn > 0) {
    double rm = w->p0 - w->p1; /* core radius */
    double d[3] = {q[0] - rm * r[0], q[1] - rm * r[1], q[2] - rm * r[2]};
    if (normalize(d) > 0) {
      for (int k = 0; k < 3; k++) n[k] = -d[k];
      return;
    }
  }
  if (rn > 0)
    for (int k = 0; k < 3; k++) n[k] = -r[k];
  else
    n[0] = 0, n[1] = 0, n[2] = 1;
}

/* the larger of sink and the depth of the column's lowest point below the undisturbed surface
 * h0 (sink where that is not a number) */
static inline double column_sink(const float* h0, const tvGrid* g, const tvContactColumn* c,
                                 double sink) {
  double z = (double)h0[(size_t)c->j * (size_t)g->nx + (size_t)c->i] - c->z_low;
  return z > sink ? z : sink;
}

/* one column's part of the undisturbed surface's slope sums: central differences inside the
 * grid, one-sided at its edges; a difference that is not finite left out */
static inline void column_slope(const float* h0, const tvGrid* g, int32_t i, int32_t j, double* gx,
                                double* gy) {
  const size_t nx = (size_t)g->nx;
  size_t k = (size_t)j * nx + (size_t)i;
  // (inside the grid: i - 1 < nx - 2 and j - 1 < ny - 2, unsigned; none on a grid that narrow)
  const uint32_t inx = g->nx > 2 ? (uint32_t)g->nx - 2 : 0;
  const uint32_t iny = g->ny > 2 ? (uint32_t)g->ny - 2 : 0;
  if ((uint32_t)i - 1u < inx && (uint32_t)j - 1u < iny) {
    // inside the grid: central differences (of two floats, finite exactly when both are)
    const double w2 = 2 * g->cell; /* a central difference's span */
    double dx = (double)h0[k + 1] - (double)h0[k - 1];
    double dy = (double)h0[k + nx] - (double)h0[k - nx];
    if (isfinite(dx)) *gx += dx / w2;
    if (isfinite(dy)) *gy += dy / w2;
    return;
  }
  int32_t il = i > 0 ? i - 1 : i, ir = i + 1 < g->nx ? i + 1 : i;
  int32_t jd = j > 0 ? j - 1 : j, ju = j + 1 < g->ny ? j + 1 : j;
  double l = h0[k - (size_t)(i - il)], r = h0[k + (size_t)(ir - i)];
  double d = h0[k - (size_t)(j - jd) * nx], u = h0[k + (size_t)(ju - j) * nx];
  if (isfinite(l) && isfinite(r) && ir > il) *gx += (r - l) / ((ir - il) * g->cell);
  if (isfinite(d) && isfinite(u) && ju > jd) *gy += (u - d) / ((ju - jd) * g->cell);
}

#ifdef TV_GEO_AVX2

/* column_slope's sums four columns at a time where all four are inside the grid (the cell
 * indices as int32: the caller checks the grid's size): the differences and quotients in
 * lanes, then added in the columns' order; a left-out difference adds +0, which leaves the
 * sums' bits alone (a sum from +0 is never -0). The sinkage as column_sink's, by lanes (a
 * largest value: the same whatever the order; max_pd keeps its second operand on NaN, as the
 * compare does). */
__attribute__((target("avx2"))) static void slope_sums_avx2(const float* h0, const tvGrid* g,
                                                            const tvContactColumn* cols,
                                                            size_t ncols, double* gx, double* gy,
                                                            double* sink) {
  __m128d sum = _mm_setr_pd(*gx, *gy);
  __m256d most = _mm256_set1_pd(*sink);
  const __m128i one = _mm_set1_epi32(1), nx = _mm_set1_epi32(g->nx);
  const __m128i ihi = _mm_set1_epi32(g->nx - 1), jhi = _mm_set1_epi32(g->ny - 1);
  const __m128i zero = _mm_setzero_si128();
  // (a column as five int32 words: i, j, depth, z_low, area)
  const __m128i rec = _mm_setr_epi32(0, 5, 10, 15);
  const __m256d w2 = _mm256_set1_pd(2 * g->cell), inf = _mm256_set1_pd(INFINITY);
  const __m256d sign = _mm256_set1_pd(-0.0);
  size_t q = 0;
  for (; q + 4 <= ncols; q += 4) {
    const int* w = (const int*)(const void*)&cols[q];
    __m128i i = _mm_i32gather_epi32(w, rec, 4), j = _mm_i32gather_epi32(w + 1, rec, 4);
    __m128i in = _mm_and_si128(_mm_and_si128(_mm_cmpgt_epi32(i, zero), _mm_cmpgt_epi32(ihi, i)),
                               _mm_and_si128(_mm_cmpgt_epi32(j, zero), _mm_cmpgt_epi32(jhi, j)));
    __m128i k = _mm_add_epi32(_mm_mullo_epi32(j, nx), i);
    __m256d zl = _mm256_cvtps_pd(_mm_i32gather_ps((const float*)(const void*)(w + 3), rec, 4));
    __m256d hk = _mm256_cvtps_pd(_mm_i32gather_ps(h0, k, 4));
    most = _mm256_max_pd(_mm256_sub_pd(hk, zl), most);
    if (_mm_movemask_epi8(in) != 0xffff) {
      double sxy[2];
      _mm_storeu_pd(sxy, sum);
      for (size_t e = q; e < q + 4; e++)
        column_slope(h0, g, cols[e].i, cols[e].j, &sxy[0], &sxy[1]);
      sum = _mm_loadu_pd(sxy);
      continue;
    }
    __m256d l = _mm256_cvtps_pd(_mm_i32gather_ps(h0, _mm_sub_epi32(k, one), 4));
    __m256d r = _mm256_cvtps_pd(_mm_i32gather_ps(h0, _mm_add_epi32(k, one), 4));
    __m256d d = _mm256_cvtps_pd(_mm_i32gather_ps(h0, _mm_sub_epi32(k, nx), 4));
    __m256d u = _mm256_cvtps_pd(_mm_i32gather_ps(h0, _mm_add_epi32(k, nx), 4));
    __m256d dx = _mm256_sub_pd(r, l), dy = _mm256_sub_pd(u, d);
    __m256d okx = _mm256_cmp_pd(_mm256_andnot_pd(sign, dx), inf, _CMP_LT_OQ);
    __m256d oky = _mm256_cmp_pd(_mm256_andnot_pd(sign, dy), inf, _CMP_LT_OQ);
    // (the pairs (x, y) of the four columns, added to the pair of sums column by column)
    __m256d tx = _mm256_and_pd(okx, _mm256_div_pd(dx, w2));
    __m256d ty = _mm256_and_pd(oky, _mm256_div_pd(dy, w2));
    __m256d u0 = _mm256_unpacklo_pd(tx, ty), u1 = _mm256_unpackhi_pd(tx, ty);
    sum = _mm_add_pd(sum, _mm256_castpd256_pd128(u0));
    sum = _mm_add_pd(sum, _mm256_castpd256_pd128(u1));
    sum = _mm_add_pd(sum, _mm256_extractf128_pd(u0, 1));
    sum = _mm_add_pd(sum, _mm256_extractf128_pd(u1, 1));
  }
  double sxy[2], m4[4];
  _mm_storeu_pd(sxy, sum);
  _mm256_storeu_pd(m4, most);
  double m = *sink;
  for (int l = 0; l < 4; l++) m = m4[l] > m ? m4[l] : m;
  for (; q < ncols; q++) {
    column_slope(h0, g, cols[q].i, cols[q].j, &sxy[0], &sxy[1]);
    m = column_sink(h0, g, &cols[q], m);
  }
  *gx = sxy[0], *gy = sxy[1];
  *sink = m;
}
#endif

static void slope_sums_base(const float* h0, const tvGrid* g, const tvContactColumn* cols,
                            size_t ncols, double* gx, double* gy, double* sink) {
  for (size_t q = 0; q < ncols; q++) {
    column_slope(h0, g, cols[q].i, cols[q].j, gx, gy);
    *sink = column_sink(h0, g, &cols[q], *sink);
  }
}

/* the slope sums over the columns (column_slope's, in their order) and, on the way, the columns'
 * sinkage: the largest depth of their lowest points below h0 (column_sink's, from 0); the lanes
 * index cells by int32, so larger grids take the plain loop */
static void slope_sums(const float* h0, const tvGrid* g, const tvContactColumn* cols, size_t ncols,
                       double* gx, double* gy, double* sink) {
  *sink = 0.0;
  if ((int64_t)g->nx * g->ny > INT32_MAX)
    slope_sums_base(h0, g, cols, ncols, gx, gy, sink);
  else
    geo_loops()->slopes(h0, g, cols, ncols, gx, gy, sink);
}

/* The contact normal: the area-weighted normal of the undisturbed surface h0 (the terrain's
 * "height0" layer) under the columns (the rut a wheel sits in must not tilt its own frame); the
 * engine's normal of the current surface when the soil has no undisturbed layer (h0 NULL).
 * Returns 0 when there is none. *sink (sink not NULL): the columns' sinkage below h0 (slope_sums';
 * 0 without h0). */
static int contact_normal(const tvTerrain* t, const float* h0, const tvVolumeMetrics* m,
                          const tvContactColumn* cols, size_t ncols, double* N, double* sink) {
  double sk = 0.0;
  if (h0 && ncols > 0) {
    double gx = 0, gy = 0;
    slope_sums(h0, tv_terrain_grid(t), cols, ncols, &gx, &gy, &sk);
    N[0] = -gx / (double)ncols;
    N[1] = -gy / (double)ncols;
    N[2] = 1.0;
  } else {
    memcpy(N, m->normal, 3 * sizeof(double));
  }
  if (sink) *sink = sk;
  double n = sqrt(N[0] * N[0] + N[1] * N[1] + N[2] * N[2]);
  if (!(n > 0)) return 0;
  for (int k = 0; k < 3; k++) N[k] /= n;
  return 1;
}

int tv_force_contact_normal(const tvTerrain* t, const tvVolumeMetrics* m,
                            const tvContactColumn* cols, size_t ncols, double N[3]) {
  return contact_normal(t, tv_terrain_layer_const(t, "height0", NULL), m, cols, ncols, N, NULL);
}

void tv_tire_slip(const double axle[3], const double N[3], const double v[3], const double w[3],
                  double radius, double v_eps, double* slip, double* alpha, double x[3],
                  double y[3]) {
  double xx[3], yy[3];
  cross(axle, N, xx);
  if (normalize(xx) == 0) {
    xx[0] = 1;
    xx[1] = xx[2] = 0;
  }
  cross(N, xx, yy);
  double vx = dot(v, xx), vy = dot(v, yy), rw = radius * dot(w, axle);
  double den = fmax(fabs(rw), fabs(vx));
  double s = (rw - vx) / sqrt(den * den + v_eps * v_eps);
  *slip = s > 1 ? 1 : s < -1 ? -1 : s;
  *alpha = atan(vy / sqrt(vx * vx + v_eps * v_eps));
  if (x) memcpy(x, xx, sizeof xx);
  if (y) memcpy(y, yy, sizeof yy);
}

static void kinematics(const tvWheel* w, const double* R, const double* N, const tvWheelMotion* mo,
                       const tvForceParams* fp, Kin* k) {
  double a[3] = {R[1], R[4], R[7]};
  memcpy(k->z, N, sizeof k->z);
  cross(a, N, k->x);
  if (normalize(k->x) == 0) {
    // axle along the normal (wheel lying flat): take the wheel's own x
    k->x[0] = R[0], k->x[1] = R[3], k->x[2] = R[6];
  }
  cross(k->z, k->x, k->y);
  k->vx = dot(mo->vel, k->x);
  k->vy = dot(mo->vel, k->y);
  k->wy = dot(mo->omega, a);
  k->radius = fp->radius > 0 ? fp->radius : w->radius;
  // slip (R w - v_x) / max(|R w|, |v_x|) and slip angle, both smoothed below v_eps
  double rw = k->radius * k->wy, e = fp->v_eps;
  double den = fmax(fabs(rw), fabs(k->vx));
  k->slip = (rw - k->vx) / sqrt(den * den + e * e);
  if (k->slip > 1) k->slip = 1;
  if (k->slip < -1) k->slip = -1;
  k->alpha = atan(k->vy / sqrt(k->vx * k->vx + e * e));
}

/* the columns' cosines clamped to at least 0.2 (NaN gives 0.2 too), and the extent of their
 * points along the heading and across it (a NaN left out) */
static inline void extent_lanes(size_t q, size_t n, const ColGeo* g, double* xlo, double* xhi,
                                double* ylo, double* yhi) {
  for (; q < n; q++) {
    double cz = g->cosn[q], px = g->along[q], py = g->across[q];
    g->cosn[q] = cz > 0.2 ? cz : 0.2;
    if (px < *xlo) *xlo = px;
    if (px > *xhi) *xhi = px;
    if (py < *ylo) *ylo = py;
    if (py > *yhi) *yhi = py;
  }
}

#ifdef TV_GEO_AVX2
/* the extent's four lanes met with the extent so far */
__attribute__((target("avx2"))) static inline void extent_meet(__m256d xl, __m256d xh, __m256d yl,
                                                               __m256d yh, double* xlo, double* xhi,
                                                               double* ylo, double* yhi) {
  double l[4][4];
  _mm256_storeu_pd(l[0], xl), _mm256_storeu_pd(l[1], xh);
  _mm256_storeu_pd(l[2], yl), _mm256_storeu_pd(l[3], yh);
  for (int k = 0; k < 4; k++) {
    *xlo = l[0][k] < *xlo ? l[0][k] : *xlo, *xhi = l[1][k] > *xhi ? l[1][k] : *xhi;
    *ylo = l[2][k] < *ylo ? l[2][k] : *ylo, *yhi = l[3][k] > *yhi ? l[3][k] : *yhi;
  }
}

/* extent_lanes four columns at a time: max_pd(c, 0.2) and min_pd(x, lo) give their second
 * operand where either is NaN, as the compares do; the lanes' extremes then met in any order
 * (they differ at most in the sign of a zero, which the patch's length and width do not see) */
__attribute__((target("avx2"))) static void extent_avx2(size_t n, const ColGeo* g, double* xlo,
                                                        double* xhi, double* ylo, double* yhi) {
  const __m256d floor = _mm256_set1_pd(0.2);
  __m256d xl = _mm256_set1_pd(*xlo), xh = _mm256_set1_pd(*xhi);
  __m256d yl = _mm256_set1_pd(*ylo), yh = _mm256_set1_pd(*yhi);
  size_t q = 0;
  for (; q + 4 <= n; q += 4) {
    _mm256_storeu_pd(g->cosn + q, _mm256_max_pd(_mm256_loadu_pd(g->cosn + q), floor));
    __m256d px = _mm256_loadu_pd(g->along + q), py = _mm256_loadu_pd(g->across + q);
    xl = _mm256_min_pd(px, xl), xh = _mm256_max_pd(px, xh);
    yl = _mm256_min_pd(py, yl), yh = _mm256_max_pd(py, yh);
  }
  extent_meet(xl, xh, yl, yh, xlo, xhi, ylo, yhi);
  extent_lanes(q, n, g, xlo, xhi, ylo, yhi);
}

/* normals_base's three loops, col_slips and extent_lanes in one, four columns at a time: the
 * same operations in the same order (sqrt_pd rounds as sqrt does and sets no errno; a point on
 * the axle takes (0, 0, 1) in its lane), the extent's lanes met as extent_avx2 meets them */
__attribute__((target("avx2"))) static void tread_avx2(size_t n, const ColGeo* g_in,
                                                       const double* c, const double* a,
                                                       const double* om, const double* vel,
                                                       const Kin* kin, double* ext) {
  const __m256d c0 = _mm256_set1_pd(c[0]), c1 = _mm256_set1_pd(c[1]), c2 = _mm256_set1_pd(c[2]);
  const __m256d a0 = _mm256_set1_pd(a[0]), a1 = _mm256_set1_pd(a[1]), a2 = _mm256_set1_pd(a[2]);
  const __m256d o0 = _mm256_set1_pd(om[0]), o1 = _mm256_set1_pd(om[1]);
  const __m256d o2 = _mm256_set1_pd(om[2]);
  const __m256d v0 = _mm256_set1_pd(vel[0]), v1 = _mm256_set1_pd(vel[1]);
  const __m256d v2 = _mm256_set1_pd(vel[2]);
  const __m256d x0 = _mm256_set1_pd(kin->x[0]), x1 = _mm256_set1_pd(kin->x[1]);
  const __m256d x2 = _mm256_set1_pd(kin->x[2]), y0 = _mm256_set1_pd(kin->y[0]);
  const __m256d y1 = _mm256_set1_pd(kin->y[1]), y2 = _mm256_set1_pd(kin->y[2]);
  const __m256d z0 = _mm256_set1_pd(kin->z[0]), z1 = _mm256_set1_pd(kin->z[1]);
  const __m256d z2 = _mm256_set1_pd(kin->z[2]);
  const __m256d zero = _mm256_setzero_pd(), one = _mm256_set1_pd(1.0);
  const __m256d sign = _mm256_set1_pd(-0.0), floor = _mm256_set1_pd(0.2);
  __m256d xl = _mm256_set1_pd(ext[0]), xh = _mm256_set1_pd(ext[1]);
  __m256d yl = _mm256_set1_pd(ext[2]), yh = _mm256_set1_pd(ext[3]);
#define MUL _mm256_mul_pd
#define ADD _mm256_add_pd
#define SUB _mm256_sub_pd
  // (the arrays as locals: cells_avx2's reason)
  const ColGeo g = *g_in;
  size_t q = 0;
  for (; q + 4 <= n; q += 4) {
    __m256d p0 = _mm256_loadu_pd(g.p[0] + q), p1 = _mm256_loadu_pd(g.p[1] + q);
    __m256d p2 = _mm256_loadu_pd(g.p[2] + q);
    // the normal towards the axle (normals_base)
    __m256d q0 = SUB(p0, c0), q1 = SUB(p1, c1), q2 = SUB(p2, c2);
    __m256d qa = ADD(ADD(MUL(q0, a0), MUL(q1, a1)), MUL(q2, a2));
    __m256d r0 = SUB(q0, MUL(qa, a0)), r1 = SUB(q1, MUL(qa, a1)), r2 = SUB(q2, MUL(qa, a2));
    __m256d rn = _mm256_sqrt_pd(ADD(ADD(MUL(r0, r0), MUL(r1, r1)), MUL(r2, r2)));
    __m256d axis = _mm256_cmp_pd(rn, zero, _CMP_NGT_UQ), inv = _mm256_div_pd(one, rn);
    __m256d n0 = _mm256_andnot_pd(axis, _mm256_xor_pd(MUL(r0, inv), sign));
    __m256d n1 = _mm256_andnot_pd(axis, _mm256_xor_pd(MUL(r1, inv), sign));
    __m256d n2 = _mm256_blendv_pd(_mm256_xor_pd(MUL(r2, inv), sign), one, axis);
    _mm256_storeu_pd(g.n[0] + q, n0);
    _mm256_storeu_pd(g.n[1] + q, n1);
    _mm256_storeu_pd(g.n[2] + q, n2);
    // the slip velocity and the normal's share of the contact normal (col_slips)
    __m256d u0 = ADD(v0, SUB(MUL(o1, q2), MUL(o2, q1)));
    __m256d u1 = ADD(v1, SUB(MUL(o2, q0), MUL(o0, q2)));
    __m256d u2 = ADD(v2, SUB(MUL(o0, q1), MUL(o1, q0)));
    __m256d vn = ADD(ADD(MUL(u0, n0), MUL(u1, n1)), MUL(u2, n2));
    _mm256_storeu_pd(g.vt[0] + q, SUB(u0, MUL(vn, n0)));
    _mm256_storeu_pd(g.vt[1] + q, SUB(u1, MUL(vn, n1)));
    _mm256_storeu_pd(g.vt[2] + q, SUB(u2, MUL(vn, n2)));
    __m256d cz = ADD(ADD(MUL(n0, z0), MUL(n1, z1)), MUL(n2, z2));
    _mm256_storeu_pd(g.cosn + q, _mm256_max_pd(cz, floor));
    // the extent along the heading and across it (extent_avx2)
    __m256d px = ADD(ADD(MUL(p0, x0), MUL(p1, x1)), MUL(p2, x2));
    __m256d py = ADD(ADD(MUL(p0, y0), MUL(p1, y1)), MUL(p2, y2));
    xl = _mm256_min_pd(px, xl), xh = _mm256_max_pd(px, xh);
    yl = _mm256_min_pd(py, yl), yh = _mm256_max_pd(py, yh);
  }
#undef MUL
#undef ADD
#undef SUB
  extent_meet(xl, xh, yl, yh, &ext[0], &ext[1], &ext[2], &ext[3]);
  const size_t m = n - q;
  tread_dist2(m, g_in->p[0] + q, g_in->p[1] + q, g_in->p[2] + q, c, a, g_in->rn + q);
  roots_lanes(q, n, g_in->rn);
  tread_dirs(m, g_in->p[0] + q, g_in->p[1] + q, g_in->p[2] + q, c, a, g_in->rn + q, g_in->n[0] + q,
             g_in->n[1] + q, g_in->n[2] + q);
  on_axle_up(q, n, g_in);
  col_slips(m, g_in->p[0] + q, g_in->p[1] + q, g_in->p[2] + q, g_in->n[0] + q, g_in->n[1] + q,
            g_in->n[2] + q, c, om, vel, kin, g_in->vt[0] + q, g_in->vt[1] + q, g_in->vt[2] + q,
            g_in->cosn + q, g_in->along + q, g_in->across + q);
  extent_lanes(q, n, g_in, &ext[0], &ext[1], &ext[2], &ext[3]);
}
#endif

static void extent_base(size_t n, const ColGeo* g, double* xlo, double* xhi, double* ylo,
                        double* yhi) {
  extent_lanes(0, n, g, xlo, xhi, ylo, yhi);
}

/* a tread's normals (with points on the axle (0, 0, 1)), the slip velocities and the patch's
 * extent ext (xlo, xhi, ylo, yhi) */
static void tread_base(size_t n, const ColGeo* g, const double* c, const double* a,
                       const double* om, const double* vel, const Kin* kin, double* ext) {
  if (normals_base(n, g, c, a)) on_axle_up(0, n, g);
  slips_base(n, g, c, om, vel, kin);
  extent_base(n, g, &ext[0], &ext[1], &ext[2], &ext[3]);
}

static void sums_base(size_t q, size_t n, const ColGeo* g, const SoilRun* sr, LoadSums* ls) {
  sum_lanes(q, n, g, sr, ls);
}

#ifdef TV_GEO_AVX2
/* the four columns' terms (each a vector over the columns) as four vectors, one per column */
#define TRANSPOSE4(a, b, c, d, o)                                           \
  do {                                                                      \
    __m256d t0_ = _mm256_unpacklo_pd(a, b), t1_ = _mm256_unpackhi_pd(a, b); \
    __m256d t2_ = _mm256_unpacklo_pd(c, d), t3_ = _mm256_unpackhi_pd(c, d); \
    (o)[0] = _mm256_permute2f128_pd(t0_, t2_, 0x20);                        \
    (o)[1] = _mm256_permute2f128_pd(t1_, t3_, 0x20);                        \
    (o)[2] = _mm256_permute2f128_pd(t0_, t2_, 0x31);                        \
    (o)[3] = _mm256_permute2f128_pd(t1_, t3_, 0x31);                        \
  } while (0)

/* sum_lanes four columns at a time: the terms in lanes over the columns, then turned so that
 * the lanes are the sums (fn, cop; kunload, kload, area, cw; tanphi, Kw) and added column by
 * column, each sum in column order; a column without load adds +0, which leaves a sum's bits
 * alone (a sum from +0 is never -0) */
__attribute__((target("avx2"))) static void sums_avx2(size_t q, size_t n, const ColGeo* g_in,
                                                      const SoilRun* sr, LoadSums* ls) {
  const __m256d zero = _mm256_setzero_pd(), dA = _mm256_set1_pd(sr->dA);
  const __m256d kel = _mm256_set1_pd(sr->kel), cdA = _mm256_set1_pd(sr->cdA);
  const __m256d K = _mm256_set1_pd(sr->K), tp = _mm256_set1_pd(sr->tanphi);
  __m256d a = _mm256_setr_pd(ls->fn, ls->cop[0], ls->cop[1], ls->cop[2]);
  __m256d b = _mm256_setr_pd(ls->kunload, ls->kload, ls->area, ls->cw);
  __m128d c = _mm_setr_pd(ls->tanphi, ls->Kw);
  // (the arrays as locals: cells_avx2's reason)
  const ColGeo g = *g_in;
  for (; q + 4 <= n; q += 4) {
    __m256d f = _mm256_mul_pd(_mm256_loadu_pd(g.pr + q), dA);
    __m256d on = _mm256_cmp_pd(f, zero, _CMP_GT_OQ), o[4];
    TRANSPOSE4(_mm256_and_pd(on, f),
               _mm256_and_pd(on, _mm256_mul_pd(f, _mm256_loadu_pd(g.p[0] + q))),
               _mm256_and_pd(on, _mm256_mul_pd(f, _mm256_loadu_pd(g.p[1] + q))),
               _mm256_and_pd(on, _mm256_mul_pd(f, _mm256_loadu_pd(g.p[2] + q))), o);
    for (int k = 0; k < 4; k++) a = _mm256_add_pd(a, o[k]);
    TRANSPOSE4(_mm256_and_pd(on, kel), _mm256_and_pd(on, _mm256_loadu_pd(g.kl + q)),
               _mm256_and_pd(on, dA), _mm256_and_pd(on, cdA), o);
    for (int k = 0; k < 4; k++) b = _mm256_add_pd(b, o[k]);
    __m256d tf = _mm256_and_pd(on, _mm256_mul_pd(tp, f)),
            kf = _mm256_and_pd(on, _mm256_mul_pd(K, f));
    __m256d u0 = _mm256_unpacklo_pd(tf, kf), u1 = _mm256_unpackhi_pd(tf, kf);
    c = _mm_add_pd(c, _mm256_castpd256_pd128(u0));
    c = _mm_add_pd(c, _mm256_castpd256_pd128(u1));
    c = _mm_add_pd(c, _mm256_extractf128_pd(u0, 1));
    c = _mm_add_pd(c, _mm256_extractf128_pd(u1, 1));
  }
  double va[4], vb[4], vc[2];
  _mm256_storeu_pd(va, a), _mm256_storeu_pd(vb, b), _mm_storeu_pd(vc, c);
  ls->fn = va[0], ls->cop[0] = va[1], ls->cop[1] = va[2], ls->cop[2] = va[3];
  ls->kunload = vb[0], ls->kload = vb[1], ls->area = vb[2], ls->cw = vb[3];
  ls->tanphi = vc[0], ls->Kw = vc[1];
  sum_lanes(q, n, g_in, sr, ls);
}
#endif

static void dist_base(size_t n, const ColGeo* g, const double* c, const double* x, double dA,
                      double eps2, const DistCols* o, double* s) {
  dist_lanes(0, n, g, c, x, dA, eps2, o);
  dist_sums(0, n, g, o, s);
}

#ifdef TV_GEO_AVX2
/* dist_lanes and dist_sums four columns at a time: the terms in lanes (the same operations in
 * the same order; sqrt_pd rounds as sqrt does and sets no errno), turned so that the lanes are
 * the sums, (F, M_x) added and (traction, M_y, compaction, M_z) subtracted and added (addsub)
 * column by column; a column without load adds (subtracts) +0, which leaves a sum's bits alone
 * (from +0 a sum is never -0) */
__attribute__((target("avx2"))) static void dist_avx2(size_t n, const ColGeo* g_in, const double* c,
                                                      const double* x, double dA, double eps2,
                                                      const DistCols* o_in, double* s) {
  // (the arrays as locals: cells_avx2's reason)
  const ColGeo g = *g_in;
  const DistCols o = *o_in;
  const __m256d c0 = _mm256_set1_pd(c[0]), c1 = _mm256_set1_pd(c[1]), c2 = _mm256_set1_pd(c[2]);
  const __m256d x0 = _mm256_set1_pd(x[0]), x1 = _mm256_set1_pd(x[1]), x2 = _mm256_set1_pd(x[2]);
  const __m256d area = _mm256_set1_pd(dA), e2 = _mm256_set1_pd(eps2);
  const __m256d zero = _mm256_setzero_pd();
  __m256d a = _mm256_setr_pd(s[0], s[1], s[2], s[3]), b = _mm256_setr_pd(s[6], s[4], s[7], s[5]);
#define MUL _mm256_mul_pd
#define ADD _mm256_add_pd
#define SUB _mm256_sub_pd
#define DIV _mm256_div_pd
#define AND _mm256_and_pd
#define LD(a) _mm256_loadu_pd((a) + q)
  size_t q = 0;
  for (; q + 4 <= n; q += 4) {
    __m256d dS = DIV(area, LD(g.cosn));
    __m256d v0 = LD(g.vt[0]), v1 = LD(g.vt[1]), v2 = LD(g.vt[2]);
    __m256d n0 = LD(g.n[0]), n1 = LD(g.n[1]), n2 = LD(g.n[2]);
    __m256d vmag = _mm256_sqrt_pd(ADD(ADD(ADD(MUL(v0, v0), MUL(v1, v1)), MUL(v2, v2)), e2));
    __m256d pr = LD(g.pr), on = _mm256_cmp_pd(pr, zero, _CMP_GT_OQ);
    __m256d pn = MUL(pr, dS), ts = MUL(LD(o.tau), dS);
    __m256d f0 = SUB(MUL(pn, n0), DIV(MUL(ts, v0), vmag));
    __m256d f1 = SUB(MUL(pn, n1), DIV(MUL(ts, v1), vmag));
    __m256d f2 = SUB(MUL(pn, n2), DIV(MUL(ts, v2), vmag));
    __m256d r0 = SUB(LD(g.p[0]), c0), r1 = SUB(LD(g.p[1]), c1), r2 = SUB(LD(g.p[2]), c2);
    __m256d m0 = SUB(MUL(r1, f2), MUL(r2, f1)), m1 = SUB(MUL(r2, f0), MUL(r0, f2));
    __m256d m2 = SUB(MUL(r0, f1), MUL(r1, f0));
    __m256d vx = ADD(ADD(MUL(v0, x0), MUL(v1, x1)), MUL(v2, x2));
    __m256d nx = ADD(ADD(MUL(n0, x0), MUL(n1, x1)), MUL(n2, x2));
    __m256d t = DIV(MUL(ts, vx), vmag), cp = MUL(pn, nx), col[4];
    TRANSPOSE4(AND(on, f0), AND(on, f1), AND(on, f2), AND(on, m0), col);
    for (int k = 0; k < 4; k++) a = ADD(a, col[k]);
    TRANSPOSE4(AND(on, t), AND(on, m1), AND(on, cp), AND(on, m2), col);
    for (int k = 0; k < 4; k++) b = _mm256_addsub_pd(b, col[k]);
  }
  double va[4], vb[4];
  _mm256_storeu_pd(va, a), _mm256_storeu_pd(vb, b);
  s[0] = va[0], s[1] = va[1], s[2] = va[2], s[3] = va[3];
  s[6] = vb[0], s[4] = vb[1], s[7] = vb[2], s[5] = vb[3];
#undef MUL
#undef ADD
#undef SUB
#undef DIV
#undef AND
#undef LD
  dist_lanes(q, n, g_in, c, x, dA, eps2, o_in);
  dist_sums(q, n, g_in, o_in, s);
}
#undef TRANSPOSE4
#endif

/* every column's point, normal, slip velocity, soil and load; the patch extents; with sums
 * (not NULL) the wrench's sums over the columns */
static int gather(const tvTerrain* t, const tvSoilState* st_in, const tvSoilTable* tab,
                  const tvWheel* w, const tvPose* pose, const tvWheelMotion* mo,
                  const tvContactColumn* cols, size_t ncols, const tvForceParams* fp,
                  tvForceScratch* s, const Kin* kin, double* R, double* length, double* width,
                  double* b, LoadSums* sums, tvError* err) {
  if (grow_col(s, ncols ? ncols : 1) ||
      grow((void**)&s->given, &s->given_cap, ncols ? ncols : 1, sizeof(tvContactColumn)) ||
      grow((void**)&s->run, &s->run_cap, ncols + 1, sizeof(size_t)) ||
      grow((void**)&s->set, &s->set_cap, ncols + 1, sizeof(RunSet)) ||
      grow_geo(s, ncols ? ncols : 1))
    return tv_error_set(err, TV_ERR_NOMEM, "force: cannot grow scratch to %zu columns", ncols);
  const tvGrid* g = tv_terrain_grid(t);
  const float* h = tv_terrain_heights_const(t);
  const tvSoilState st = *st_in;
  uint32_t step = tv_soil_step(t);
  const uint64_t edits = tv_terrain_edits(t);
  tv_quat_to_mat(pose->quat, R);
  // (the loop's inputs as locals: its stores to the columns could alias them otherwise)
  const double c[3] = {pose->pos[0], pose->pos[1], pose->pos[2]};
  const size_t nx = (size_t)g->nx;
  const int full = st.plastic && st.yield && st.shear_x && st.shear_y && st.shear_step && st.soil;
  const int torus = w->kind == TV_WHEEL_TORUS;
  const double axle[3] = {R[1], R[4], R[7]};
  double ext[4] = {INFINITY, -INFINITY, INFINITY, -INFINITY}; /* xlo, xhi, ylo, yhi */
  // (the soil set of the last soil id met: a patch is mostly of one soil)
  int last_id = -1;
  const tvSoilParams* soil = NULL;
  const ColGeo* geo = &s->geo;
  // each column's cell, the state it was in and whether its shear is this step's, its point,
  // depth and state for the loads over the arrays (as a rule every layer is there: one load
  // each; the lanes index cells by int32)
  const GeoLoops* gl = geo_loops();
  const ColWas* col = &s->col;
  int one_id = 0;
  if (full && (int64_t)g->nx * g->ny <= INT32_MAX) {
    one_id = gl->cells(ncols, cols, s->given, &st, h, col, geo, g, step);
  } else if (full) {
    one_id = cells_base(ncols, cols, s->given, &st, h, col, geo, g, step);
  } else {
    const int keeps_shear = st.shear_x && st.shear_step && step > 0;
    if (ncols) memcpy(s->given, cols, ncols * sizeof *cols);
    for (size_t q = 0; q < ncols; q++) {
      size_t k = (size_t)cols[q].j * nx + (size_t)cols[q].i;
      ColState was = col_state(&st, h, k);
      col->idx[q] = k;
      put_state(col, q, was);
      col->sheared[q] = keeps_shear && was.jstep == step;
    }
    cell_lanes(0, ncols, cols, col, g->x0, g->y0, g->cell, geo);
  }
  // the runs of columns of one soil set (ids of one set, the table's default for those beyond
  // it, stay in one run); as a rule one soil id, one run
  s->nrun = 0;
  const size_t nscan = one_id && ncols ? 1 : ncols;
  for (size_t q = 0; q < nscan; q++) {
    if ((int)col->soil[q] == last_id) continue;
    last_id = (int)col->soil[q];
    soil = tv_soil_lookup(tab, last_id);
    if (s->nrun > 0 && soil == s->set[s->nrun - 1].soil) continue;
    s->set[s->nrun] = (RunSet){soil, tan(soil->phi)};
    s->run[s->nrun++] = q;
  }
  // the normals, the slip velocities and the patch's extent, over the arrays
  if (torus) {
    for (size_t q = 0; q < ncols; q++) {
      double p[3] = {geo->p[0][q], geo->p[1][q], geo->p[2][q]}, n[3];
      wheel_normal(w, R, c, p, n);
      for (int k = 0; k < 3; k++) geo->n[k][q] = n[k];
    }
    gl->slips(ncols, geo, c, mo->omega, mo->vel, kin);
    gl->extent(ncols, geo, &ext[0], &ext[1], &ext[2], &ext[3]);
  } else {
    gl->tread(ncols, geo, c, axle, mo->omega, mo->vel, kin, ext);
  }
  const double xlo = ext[0], xhi = ext[1], ylo = ext[2], yhi = ext[3];
  *length = ncols ? xhi - xlo + g->cell : 0;
  *width = ncols ? yhi - ylo + g->cell : 0;
  // Bekker's b: the smaller dimension of the patch
  *b = fmax(fmin(*length, *width), g->cell);
  // the loads run by run of one soil set (the powers in the gather's work arrays, read by now)
  const int volumetric = fp->model == TV_FORCE_VOLUMETRIC;
  if (sums) memset(sums, 0, sizeof *sums);
  s->run[s->nrun] = ncols;
  for (size_t u = 0; u < s->nrun; u++) {
    const size_t q0 = s->run[u], q1 = s->run[u + 1];
    const tvSoilParams* rs = s->set[u].soil;
    SoilRun sr = {.Ke = rs->Ke,
                  .n = rs->n,
                  .dA = g->cell * g->cell,
                  .K = rs->K,
                  .tanphi = s->set[u].tanphi,
                  .rigid = rs->rigid,
                  .volumetric = volumetric};
    sr.kel = rs->Ke * sr.dA;
    sr.cdA = rs->c * sr.dA;
    if (volumetric && !rs->rigid) {
      // the volumetric law is linear: a soil of exponent 1 and stiffness k_v
      sr.en = 1.0;
      sr.k = fp->kv > 0 ? fp->kv : tv_soil_modulus(rs, *b);
    } else {
      // slip sinkage: the slipping wheel meets a softer soil (tv_soil_slip_factor)
      double r = tv_soil_slip_factor(rs, kin->slip);
      sr.en = rs->n;
      sr.k = tv_soil_modulus(rs, *b) / pow(r, 0.5 * (2.0 * rs->n + 1.0));
    }
    gl->loads(q0, q1 - q0, geo, &sr);
    if (sums) gl->sums(q0, q1, geo, &sr, sums);
  }
  // the volumetric law's loads are not the soil's own: a commit cannot reuse them
  s->last = (Gathered){.valid = fp->model != TV_FORCE_VOLUMETRIC,
                       .t = t,
                       .tab = tab,
                       .w = w,
                       .pose = *pose,
                       .mo = *mo,
                       .kin = *kin,
                       .st = st,
                       .step = step,
                       .edits = edits,
                       .ncols = ncols,
                       .length = *length,
                       .width = *width,
                       .b = *b};
  return TV_OK;
}

/* whether the scratch's last gather (a wrench's, as a rule) was made from these inputs and the
 * same soil state in every column, so that a commit may take its columns as they are; another
 * wheel's commit in between changes the state of the columns it shares. clean: the caller knows
 * that nothing has written these columns since the gather (tv_commit_batch_work does), so
 * the states need no comparing */
static int gathered_again(const tvForceScratch* s, const tvTerrain* t, const tvSoilTable* tab,
                          const tvWheel* w, const tvPose* pose, const tvWheelMotion* mo,
                          const Kin* kin, const tvContactColumn* cols, size_t ncols, int clean) {
  const Gathered* last = &s->last;
  if (!last->valid || last->t != t || last->tab != tab || last->w != w || last->ncols != ncols ||
      last->step != tv_soil_step(t) || memcmp(&last->pose, pose, sizeof *pose) != 0 ||
      memcmp(&last->mo, mo, sizeof *mo) != 0 || memcmp(&last->kin, kin, sizeof *kin) != 0)
    return 0;
  // the same columns, bit for bit
  if (ncols && memcmp(s->given, cols, ncols * sizeof *cols) != 0) return 0;
  // nothing written since the gather (no layer made or handed out either): the same layers,
  // and every column's state the one it read
  if (tv_terrain_edits(t) == last->edits) return 1;
  tvSoilState st;
  tv_soil_state(t, &st);
  if (memcmp(&st, &last->st, sizeof st) != 0) return 0;
  if (clean) return 1;
  return geo_loops()->unchanged(&s->col, &st, tv_terrain_heights_const(t), ncols);
}

/* The contact normal of the scratch's last gather when it took these very columns from the
 * undisturbed surface h0 after the terrain's count of writes stood at `edits`, in a commit batch
 * that began then: contact_normal's, without its pass over the columns. Only the batch's commits
 * write after it begins, and no commit writes the undisturbed surface, so the gather's normal
 * holds whichever of them came before it. Returns 0 otherwise (a gather before the batch with
 * writes between). */
static int normal_of_gather(const tvForceScratch* s, const tvTerrain* t, const float* h0,
                            uint64_t edits, const tvContactColumn* cols, size_t ncols, double* N) {
  const Gathered* last = &s->last;
  if (!last->valid || last->t != t || last->ncols != ncols || !h0 || last->st.height0 != h0 ||
      last->edits < edits)
    return 0;
  if (ncols && memcmp(s->given, cols, ncols * sizeof *cols) != 0) return 0;
  memcpy(N, last->kin.z, 3 * sizeof(double));
  return 1;
}

int tv_wheel_wrench(const tvTerrain* t, const tvSoilTable* tab, const tvWheel* w,
                    const tvPose* pose, const tvWheelMotion* mo, const tvVolumeMetrics* m,
                    const tvContactColumn* cols, size_t ncols, const tvForceParams* fp_in,
                    tvForceScratch* s, tvWrench* out, tvError* err) {
  tvForceParams fp = fp_in ? *fp_in : tv_force_params_default();
  memset(out, 0, sizeof *out);
  s->last.valid = 0;
  double R[9];
  tv_quat_to_mat(pose->quat, R);
  double N[3];
  // the soil's layers, the undisturbed surface among them (one look-up for the normal and the
  // gather)
  tvSoilState st;
  tv_soil_state(t, &st);
  // without the undisturbed surface the normal is the query's, which it may have left out
  if (!st.height0 && ncols > 0 && m->volume > 0 && !(m->normal[2] > 0))
    return tv_error_set(err, TV_ERR_INVALID,
                        "wrench: the contact query left the normal out (want_normal = 0) and the "
                        "terrain has no undisturbed surface (height0) to take it from; prepare "
                        "the soil first (tv_soil_prepare) or ask the query for the normal");
  double sink;
  if (ncols == 0 || !(m->volume > 0) || !contact_normal(t, st.height0, m, cols, ncols, N, &sink)) {
    // no contact: an identity frame about the heading
    Kin k0;
    double up[3] = {0, 0, 1};
    kinematics(w, R, up, mo, &fp, &k0);
    memcpy(out->frame, k0.x, sizeof k0.x);
    memcpy(out->frame + 3, k0.y, sizeof k0.y);
    memcpy(out->frame + 6, k0.z, sizeof k0.z);
    out->slip = k0.slip;
    out->slip_angle = k0.alpha;
    return TV_OK;
  }
  Kin kin;
  kinematics(w, R, N, mo, &fp, &kin);
  double length, width, b;
  LoadSums ls;
  int rc =
      gather(t, &st, tab, w, pose, mo, cols, ncols, &fp, s, &kin, R, &length, &width, &b, &ls, err);
  if (rc != TV_OK) return rc;
  s->last.sink = sink;
  const tvGrid* g = tv_terrain_grid(t);
  double dA = g->cell * g->cell, c0[3] = {pose->pos[0], pose->pos[1], pose->pos[2]};
  const ColGeo* geo = &s->geo;
  double F[3] = {0, 0, 0}, M[3] = {0, 0, 0};
  double fn = ls.fn, cop[3] = {ls.cop[0], ls.cop[1], ls.cop[2]}, area = ls.area, cw = ls.cw;
  double tanphi = ls.tanphi, Kw = ls.Kw, kload = ls.kload, kunload = ls.kunload;
  if (!(fn > 0)) {
    memcpy(out->frame, kin.x, sizeof kin.x);
    memcpy(out->frame + 3, kin.y, sizeof kin.y);
    memcpy(out->frame + 6, kin.z, sizeof kin.z);
    out->slip = kin.slip;
    out->slip_angle = kin.alpha;
    out->sinkage = m->max_depth;
    return TV_OK;
  }
  for (int k = 0; k < 3; k++) cop[k] /= fn;
  tanphi /= fn;
  Kw /= fn;
  double traction = 0, compaction = 0;
  if (fp.model == TV_FORCE_DISTRIBUTED) {
    // every column: its pressure along the tread's normal, its shear against its slip; first
    // its shear stress (libm's hypot and exp, column by column), then its force, moment and
    // parts along the heading in lanes (dist_lanes), then their sums in column order over the
    // columns that carry load
    if (grow((void**)&s->dist, &s->dist_cap, ncols * DIST_ARRAYS, sizeof(double)))
      return tv_error_set(err, TV_ERR_NOMEM, "force: cannot grow scratch to %zu columns", ncols);
    double* d = s->dist;
    const DistCols o = {d,
                        {d + ncols, d + 2 * ncols, d + 3 * ncols},
                        {d + 4 * ncols, d + 5 * ncols, d + 6 * ncols},
                        d + 7 * ncols,
                        d + 8 * ncols};
    // (run by run: the set's constants and the arrays as locals, in registers over libm's calls)
    const double* prs = geo->pr;
    const float *jx = s->col.jx, *jy = s->col.jy;
    const uint32_t* sheared = s->col.sheared;
    for (size_t u = 0; u < s->nrun; u++) {
      const double coh = s->set[u].soil->c, tp = s->set[u].tanphi, K = s->set[u].soil->K;
      for (size_t q = s->run[u]; q < s->run[u + 1]; q++) {
        // (|j| valid for this step: 0 where the displacement is an earlier contact's)
        double pr = prs[q], j = sheared[q] ? hypot(jx[q], jy[q]) : 0.0;
        o.tau[q] = pr > 0 ? (coh + pr * tp) * janosi(j, K) : 0.0;
      }
    }
    double sums[8] = {0, 0, 0, 0, 0, 0, 0, 0}; /* F, M, traction, compaction */
    geo_loops()->dist(ncols, geo, c0, kin.x, dA, fp.v_eps * fp.v_eps, &o, sums);
    for (int k = 0; k < 3; k++) F[k] = sums[k], M[k] = sums[3 + k];
    traction = sums[6], compaction = sums[7];
    out->lateral = dot(F, kin.y);
  } else {
    // one resultant at the centre of pressure, normal to the tread there
    double vn = -dot(mo->vel, N);
    double fmag = fn * (fp.model == TV_FORCE_VOLUMETRIC ? fmax(0.0, 1.0 + fp.cv * vn) : 1.0);
    double ncp[3];
    wheel_normal(w, R, c0, cop, ncp);
    memcpy(out->cop_normal, ncp, sizeof ncp);
    double cosn = fmax(dot(ncp, N), 0.2);
    double fnorm[3];
    for (int k = 0; k < 3; k++) fnorm[k] = fmag * ncp[k] / cosn;
    compaction = -dot(fnorm, kin.x);
    // the seed's closed forms: traction (eq. 3.5) along x, lateral force (eq. 3.8) along y
    double tmax = cw + fmag * tanphi;
    traction =
        (kin.slip >= 0 ? 1.0 : -1.0) * tmax * tv_ref_janosi_factor(fabs(kin.slip), length, Kw);
    double lat =
        -(kin.alpha >= 0 ? 1.0 : -1.0) * fp.a_lat * fmag * (1.0 - exp(-fp.b_lat * fabs(kin.alpha)));
    out->lateral = lat;
    for (int k = 0; k < 3; k++) F[k] = fnorm[k] + traction * kin.x[k] + lat * kin.y[k];
    double r[3] = {cop[0] - c0[0], cop[1] - c0[1], cop[2] - c0[2]};
    cross(r, F, M);
  }
  memcpy(out->force_world, F, sizeof F);
  memcpy(out->moment_world, M, sizeof M);
  memcpy(out->frame, kin.x, sizeof kin.x);
  memcpy(out->frame + 3, kin.y, sizeof kin.y);
  memcpy(out->frame + 6, kin.z, sizeof kin.z);
  for (int r = 0; r < 3; r++) {
    out->force[r] = dot(out->frame + 3 * r, F);
    out->moment[r] = dot(out->frame + 3 * r, M);
  }
  out->slip = kin.slip;
  out->slip_angle = kin.alpha;
  out->normal = out->force[2];
  out->traction = traction;
  out->compaction = compaction;
  out->sinkage = m->max_depth;
  out->length = length;
  out->width = width;
  out->b = b;
  out->area = area;
  memcpy(out->cop, cop, sizeof cop);
  if (fp.model == TV_FORCE_DISTRIBUTED) wheel_normal(w, R, c0, cop, out->cop_normal);
  out->stiffness = kload;
  out->unload_stiffness = kunload;
  out->cohesion_force = cw;
  out->tan_phi = tanphi;
  out->shear_modulus = Kw;
  return TV_OK;
}

/* cells of the box [i0, i1] x [j0, j1] in the scratch mark grid */
static size_t box_index(const int32_t* box, int32_t i, int32_t j) {
  return (size_t)(j - box[1]) * (size_t)(box[2] - box[0] + 1) + (size_t)(i - box[0]);
}

/* the rim of the contact patch in the mark grid over box: 2 on cells next to a column (1) */
static void mark_rim(uint8_t* mark, const int32_t* box) {
  for (int32_t j = box[1]; j <= box[3]; j++)
    for (int32_t i = box[0]; i <= box[2]; i++) {
      if (mark[box_index(box, i, j)]) continue;
      int touch = 0;
      if (i > box[0] && mark[box_index(box, i - 1, j)] == 1) touch = 1;
      if (i < box[2] && mark[box_index(box, i + 1, j)] == 1) touch = 1;
      if (j > box[1] && mark[box_index(box, i, j - 1)] == 1) touch = 1;
      if (j < box[3] && mark[box_index(box, i, j + 1)] == 1) touch = 1;
      if (touch) mark[box_index(box, i, j)] = 2;
    }
}

/* Where a wheel's slip transport goes: a band across the track behind the axle (ahead when
 * braking), as wide as the wheel, from d[0] to d[1] along the track, and the farthest past
 * either end of it that the flanks of a tall deposit's ridge reach, d[2]. The band starts where
 * the tread has risen above the undisturbed surface by the wheel's sinkage below it (so the
 * soil's layer, up to about that thick, stays clear of the tread that threw it: riding on it
 * would carry part of the load and lengthen the patch), and at least 0.6 R back; it is 0.08 R
 * deep, at least two cells: a length of the wheel, not of the grid, so the pile converges as the
 * cells shrink. The sinkage comes from the columns and the undisturbed surface (the "height0"
 * layer; none: 0.6 R), which no commit changes (contact_normal finds it). */
static void band_extent(const tvGrid* g, const tvWheel* w, double sink, double* d) {
  double R = w->radius;
  double rise = fmin(2.0 * sink, R);
  d[0] = fmax(0.6 * R, sqrt(rise * (2.0 * R - rise)));
  d[1] = d[0] + fmax(2.0 * g->cell, 0.08 * R);
  d[2] = 0.2 * R;
}

/* The cells that can take a wheel's slip transport from d0 to d1 behind the axle (ahead when
 * braking) and as wide as the wheel, a parallelogram whose bounding box (in cells, clamped to
 * the grid) is bb = {i0, j0, i1, j1} */
static void band_box(const tvGrid* g, const double* c, const Kin* kin, double d0, double d1,
                     double hw, int32_t* bb) {
  double sgn = kin->slip >= 0 ? -1.0 : 1.0;
  double ext = d1 + hw + g->cell;
  int32_t a0 = (int32_t)floor((c[0] - ext - g->x0) / g->cell),
          a1 = (int32_t)floor((c[0] + ext - g->x0) / g->cell);
  int32_t b0 = (int32_t)floor((c[1] - ext - g->y0) / g->cell),
          b1 = (int32_t)floor((c[1] + ext - g->y0) / g->cell);
  // the band is a parallelogram: only the cells of its bounding box can qualify (the box
  // is walked in the same order, so the cells come in the same order)
  double det = kin->x[0] * kin->y[1] - kin->x[1] * kin->y[0];
  if (fabs(det) > 0.1) {
    double xlo = INFINITY, xhi = -INFINITY, ylo = INFINITY, yhi = -INFINITY;
    for (int e = 0; e < 4; e++) {
      double l = sgn * (e & 1 ? d1 : d0), q = e & 2 ? hw : -hw;
      double px = (l * kin->y[1] - q * kin->x[1]) / det, py = (q * kin->x[0] - l * kin->y[0]) / det;
      xlo = fmin(xlo, px), xhi = fmax(xhi, px), ylo = fmin(ylo, py), yhi = fmax(yhi, py);
    }
    int32_t e0 = (int32_t)floor((c[0] + xlo - g->x0) / g->cell - 0.5) - 1;
    int32_t e1 = (int32_t)ceil((c[0] + xhi - g->x0) / g->cell - 0.5) + 1;
    int32_t f0 = (int32_t)floor((c[1] + ylo - g->y0) / g->cell - 0.5) - 1;
    int32_t f1 = (int32_t)ceil((c[1] + yhi - g->y0) / g->cell - 0.5) + 1;
    if (e0 > a0) a0 = e0;
    if (e1 < a1) a1 = e1;
    if (f0 > b0) b0 = f0;
    if (f1 < b1) b1 = f1;
  }
  bb[0] = a0 < 0 ? 0 : a0;
  bb[1] = b0 < 0 ? 0 : b0;
  bb[2] = a1 > g->nx - 1 ? g->nx - 1 : a1;
  bb[3] = b1 > g->ny - 1 ? g->ny - 1 : b1;
}

/* a run's soil constants in the commit's pass: the share of the plastic flow that slip
 * transports out of the rut (tv_soil_slip_factor), cohesion, shear modulus, the share of the
 * rest bulldozed aside, tan phi */
typedef struct CommitSoil {
  double slip_share, coh, K, bulldoze, tp;
} CommitSoil;

static inline CommitSoil commit_soil(const tvForceScratch* s, size_t r, double slip) {
  const tvSoilParams* soil = s->set[r].soil;
  return (CommitSoil){1.0 - 1.0 / tv_soil_slip_factor(soil, slip), soil->c, soil->K,
                      soil->bulldoze, s->set[r].tanphi};
}

/* One column's commit (q, pressed or not): its plastic sinkage, yield pressure and shear
 * displacement, the volumes moved into the sums, and (tally) the work done. */
static inline __attribute__((always_inline)) void commit_column(
    const tvForceScratch* s, size_t q, float* h, float* plastic, float* yield, float* jx, float* jy,
    uint32_t* mark, uint32_t step, double dt, double dA, const CommitSoil* cs, int bulldozing,
    int tally, tvSoilBalance* sb, double* displaced, double* transported) {
  const ColGeo* geo = &s->geo;
  double pr = geo->pr[q];
  if (!(pr > 0)) return;
  size_t k = s->col.idx[q];
  // plastic sinkage: the column's surface follows the wheel down, less its elastic part
  double np = geo->np[q], ny = geo->ny[q];
  double old_p = plastic[k], old_y = yield[k];
  double dp = np - old_p;
  // shear displacement: accumulated while the column stays in contact (the stress before
  // and after, for the shear work, only when a balance is asked for)
  double tmax = 0.0, tau0 = 0.0;
  if (tally) {
    // (no shear yet: 1 - e^0 is exactly 0)
    tmax = cs->coh + pr * cs->tp;
    double j0 = s->col.sheared[q] ? shear_length(s->col.jx[q], s->col.jy[q]) : 0.0;
    tau0 = j0 > 0 ? tmax * janosi(j0, cs->K) : 0.0;
  }
  // (a column another wheel already moved this step keeps that step's displacement)
  if (mark[k] != step + 1) {
    if (mark[k] != step || step == 0) jx[k] = jy[k] = 0.0f;
    jx[k] += (float)(geo->vt[0][q] * dt);
    jy[k] += (float)(geo->vt[1][q] * dt);
    mark[k] = step + 1;
  }
  double moved = dp * cs->slip_share;
  h[k] = (float)(h[k] - dp);
  plastic[k] = (float)np;
  yield[k] = (float)ny;
  sb->removed += dp * dA;
  *transported += moved * dA;
  if (bulldozing) {
    double pushed = cs->bulldoze * (dp - moved);
    sb->compacted += (dp - moved - pushed) * dA;
    *displaced += pushed * dA;
  } else {
    sb->compacted += (dp - moved) * dA;
  }
  sb->columns++;
  if (tally) {
    double vt[3] = {geo->vt[0][q], geo->vt[1][q], geo->vt[2][q]};
    double dj = sqrt(dot(vt, vt)) * dt;
    double tau1 = tmax * janosi(shear_length(jx[k], jy[k]), cs->K);
    sb->plastic_work += 0.5 * (old_y + ny) * dp * dA;
    sb->shear_work += 0.5 * (tau0 + tau1) * (dA / geo->cosn[q]) * dj;
  }
}

/* One commit's pass over its columns (commit_column's), run by run of one soil set (the
 * gather's): a rigid set's columns never deform. Inlined into a loop for each tally and
 * bulldozing. */
static inline __attribute__((always_inline)) void commit_columns(const tvForceScratch* s,
                                                                 const SoilLayers* L, uint32_t step,
                                                                 double dt, double dA, double slip,
                                                                 int bulldozing, int tally,
                                                                 ColumnSums* out) {
  // (the layers and the sums as locals, in registers over the loop)
  float *h = L->h, *plastic = L->plastic, *yield = L->yield, *jx = L->jx, *jy = L->jy;
  uint32_t* mark = L->mark;
  tvSoilBalance sb = out->b;
  double displaced = out->displaced, transported = out->transported;
  for (size_t r = 0; r < s->nrun; r++) {
    if (s->set[r].soil->rigid) continue;
    const CommitSoil cs = commit_soil(s, r, slip);
    for (size_t q = s->run[r]; q < s->run[r + 1]; q++)
      commit_column(s, q, h, plastic, yield, jx, jy, mark, step, dt, dA, &cs, bulldozing, tally,
                    &sb, &displaced, &transported);
  }
  out->b = sb;
  out->displaced = displaced;
  out->transported = transported;
}

static void commit_base(const tvForceScratch* s, const SoilLayers* L, uint32_t step, double dt,
                        double dA, double slip, int bulldozing, ColumnSums* out) {
  if (bulldozing)
    commit_columns(s, L, step, dt, dA, slip, 1, 0, out);
  else
    commit_columns(s, L, step, dt, dA, slip, 0, 0, out);
}

#ifdef TV_GEO_AVX2
/* the columns' arrays commit_four reads, as locals (its stores could alias the scratch's
 * pointers otherwise), and the shear's step constants */
typedef struct FourCols {
  const size_t* idx;
  const double *pr, *np, *ny, *vx, *vy;
} FourCols;

/* commit_column without a tally for the first e of the four columns from q at once (e = 4, or
 * with part, 2 or 3: the lanes past them masked off, read and written nowhere, adding +0 to the
 * sums): each lane column_commit's operations, the sums added column by column. now: step + 1
 * in each lane; last: step, kept: all ones but at step 0 (no shear is kept from before the
 * first). */
__attribute__((target("avx2"), always_inline)) static inline void commit_lanes4(
    FourCols fc, size_t q, float* h, float* plastic, float* yield, float* jx, float* jy,
    uint32_t* mark, __m128i now, __m128i last, __m128i kept, __m256d dtv, __m256d area,
    __m256d share, __m256d bulldoze, int bulldozing, int part, int e, __m256d* sums) {
  size_t k = fc.idx[q];
  const __m128i lane = _mm_setr_epi32(0, 1, 2, 3);
  const __m128i m32 = _mm_cmpgt_epi32(_mm_set1_epi32(e), lane);
  const __m256d m64 = _mm256_castsi256_pd(_mm256_cvtepi32_epi64(m32));
#define LOAD4(p) (part ? _mm_maskload_ps((p), m32) : _mm_loadu_ps(p))
#define STORE4(p, v) (part ? _mm_maskstore_ps((p), m32, (v)) : _mm_storeu_ps((p), (v)))
  __m256d np = _mm256_loadu_pd(fc.np + q), ny = _mm256_loadu_pd(fc.ny + q);
  __m256d dp = _mm256_sub_pd(np, _mm256_cvtps_pd(LOAD4(plastic + k)));
  // the shear: left alone where already this step's, from the last step's (not at step 0)
  // or else from +0 (0.0f + x, as the column's code adds it)
  int* mk = (int*)(void*)(mark + k);
  __m128i m = part ? _mm_maskload_epi32(mk, m32) : _mm_loadu_si128((const __m128i*)(void*)mk);
  __m128 done = _mm_castsi128_ps(_mm_cmpeq_epi32(m, now));
  __m128 keep = _mm_castsi128_ps(_mm_and_si128(_mm_cmpeq_epi32(m, last), kept));
  __m128 fx = _mm256_cvtpd_ps(_mm256_mul_pd(_mm256_loadu_pd(fc.vx + q), dtv));
  __m128 fy = _mm256_cvtpd_ps(_mm256_mul_pd(_mm256_loadu_pd(fc.vy + q), dtv));
  __m128 jxo = LOAD4(jx + k), jyo = LOAD4(jy + k);
  STORE4(jx + k, _mm_blendv_ps(_mm_add_ps(_mm_and_ps(keep, jxo), fx), jxo, done));
  STORE4(jy + k, _mm_blendv_ps(_mm_add_ps(_mm_and_ps(keep, jyo), fy), jyo, done));
  __m128i mn = _mm_blendv_epi8(now, m, _mm_castps_si128(done));
  if (part)
    _mm_maskstore_epi32(mk, m32, mn);
  else
    _mm_storeu_si128((__m128i*)(void*)mk, mn);
  __m256d moved = _mm256_mul_pd(dp, share);
  __m256d hk = _mm256_sub_pd(_mm256_cvtps_pd(LOAD4(h + k)), dp);
  STORE4(h + k, _mm256_cvtpd_ps(hk));
  STORE4(plastic + k, _mm256_cvtpd_ps(np));
  STORE4(yield + k, _mm256_cvtpd_ps(ny));
#undef LOAD4
#undef STORE4
  // the terms of the sums (removed, transported, compacted, displaced: +0 without bulldozing
  // and in the lanes masked off, which leaves a sum from +0 as it is), turned column by column
  // and added in order
  __m256d rest = _mm256_sub_pd(dp, moved), tr = _mm256_mul_pd(dp, area);
  __m256d tt = _mm256_mul_pd(moved, area), tc, td = _mm256_setzero_pd();
  if (bulldozing) {
    __m256d pushed = _mm256_mul_pd(bulldoze, rest);
    tc = _mm256_mul_pd(_mm256_sub_pd(rest, pushed), area);
    td = _mm256_mul_pd(pushed, area);
  } else {
    tc = _mm256_mul_pd(rest, area);
  }
  if (part) {
    tr = _mm256_and_pd(tr, m64), tt = _mm256_and_pd(tt, m64);
    tc = _mm256_and_pd(tc, m64), td = _mm256_and_pd(td, m64);
  }
  __m256d a = _mm256_unpacklo_pd(tr, tt), b = _mm256_unpackhi_pd(tr, tt);
  __m256d c = _mm256_unpacklo_pd(tc, td), d = _mm256_unpackhi_pd(tc, td);
  __m256d acc = *sums;
  acc = _mm256_add_pd(acc, _mm256_permute2f128_pd(a, c, 0x20));
  acc = _mm256_add_pd(acc, _mm256_permute2f128_pd(b, d, 0x20));
  acc = _mm256_add_pd(acc, _mm256_permute2f128_pd(a, c, 0x31));
  *sums = _mm256_add_pd(acc, _mm256_permute2f128_pd(b, d, 0x31));
}

/* the columns from q (four of them there) commit_lanes4 takes at once: those before the first
 * whose cell does not follow the one before it in a row or that is not pressed; all four, or
 * at least two where the rest are masked off. Returns how many it committed (0: none, the
 * first left to the column's code). */
__attribute__((target("avx2"), always_inline)) static inline int commit_four(
    FourCols fc, size_t q, float* h, float* plastic, float* yield, float* jx, float* jy,
    uint32_t* mark, __m128i now, __m128i last, __m128i kept, __m256d dtv, __m256d area,
    __m256d share, __m256d bulldoze, int bulldozing, __m256d* sums, int64_t* columns) {
  const size_t* idx = fc.idx + q;
  __m256i row =
      _mm256_add_epi64(_mm256_set1_epi64x((long long)idx[0]), _mm256_setr_epi64x(0, 1, 2, 3));
  __m256i same = _mm256_cmpeq_epi64(_mm256_loadu_si256((const __m256i*)(const void*)idx), row);
  __m256d pr = _mm256_loadu_pd(fc.pr + q);
  int ok = _mm256_movemask_pd(_mm256_castsi256_pd(same)) &
           _mm256_movemask_pd(_mm256_cmp_pd(pr, _mm256_setzero_pd(), _CMP_GT_OQ));
  int e = __builtin_ctz((unsigned)~ok);
  if (e == 4)
    commit_lanes4(fc, q, h, plastic, yield, jx, jy, mark, now, last, kept, dtv, area, share,
                  bulldoze, bulldozing, 0, 4, sums);
  else if (e >= 2)
    commit_lanes4(fc, q, h, plastic, yield, jx, jy, mark, now, last, kept, dtv, area, share,
                  bulldoze, bulldozing, 1, e, sums);
  else
    return 0;
  *columns += e;
  return e;
}

/* commit_columns without a tally, up to four columns at a time where commit_four takes them */
__attribute__((target("avx2"), always_inline)) static inline void commit_lanes(
    const tvForceScratch* s, const SoilLayers* L, uint32_t step, double dt, double dA, double slip,
    int bulldozing, ColumnSums* out) {
  float *h = L->h, *plastic = L->plastic, *yield = L->yield, *jx = L->jx, *jy = L->jy;
  uint32_t* mark = L->mark;
  tvSoilBalance sb = out->b;
  double displaced = out->displaced, transported = out->transported;
  const FourCols fc = {s->col.idx, s->geo.pr, s->geo.np, s->geo.ny, s->geo.vt[0], s->geo.vt[1]};
  const __m128i now = _mm_set1_epi32((int)(step + 1)), last = _mm_set1_epi32((int)step);
  const __m128i kept = _mm_set1_epi32(step == 0 ? 0 : -1);
  const __m256d dtv = _mm256_set1_pd(dt), area = _mm256_set1_pd(dA);
  for (size_t r = 0; r < s->nrun; r++) {
    if (s->set[r].soil->rigid) continue;
    const CommitSoil cs = commit_soil(s, r, slip);
    const __m256d share = _mm256_set1_pd(cs.slip_share), bulldoze = _mm256_set1_pd(cs.bulldoze);
    const size_t q1 = s->run[r + 1];
    // (the sums in lanes over the four-column steps, in the scalars over a column's)
    __m256d sums = _mm256_setr_pd(sb.removed, transported, sb.compacted, displaced);
    for (size_t q = s->run[r]; q < q1;) {
      int took = q + 4 <= q1 ? commit_four(fc, q, h, plastic, yield, jx, jy, mark, now, last,
                                           kept, dtv, area, share, bulldoze, bulldozing, &sums,
                                           &sb.columns)
                             : 0;
      if (took) {
        q += (size_t)took;
        continue;
      }
      double v[4];
      _mm256_storeu_pd(v, sums);
      sb.removed = v[0], transported = v[1], sb.compacted = v[2], displaced = v[3];
      commit_column(s, q++, h, plastic, yield, jx, jy, mark, step, dt, dA, &cs, bulldozing, 0, &sb,
                    &displaced, &transported);
      sums = _mm256_setr_pd(sb.removed, transported, sb.compacted, displaced);
    }
    double v[4];
    _mm256_storeu_pd(v, sums);
    sb.removed = v[0], transported = v[1], sb.compacted = v[2], displaced = v[3];
  }
  out->b = sb;
  out->displaced = displaced;
  out->transported = transported;
}

__attribute__((target("avx2"))) static void commit_avx2(const tvForceScratch* s,
                                                        const SoilLayers* L, uint32_t step,
                                                        double dt, double dA, double slip,
                                                        int bulldozing, ColumnSums* out) {
  if (bulldozing)
    commit_lanes(s, L, step, dt, dA, slip, 1, out);
  else
    commit_lanes(s, L, step, dt, dA, slip, 0, out);
}
#endif

/* the columns' cells' box (i0, j0, i1, j1) grown from box */
static inline void box_lanes(const tvContactColumn* cols, size_t q, size_t n, int32_t* box) {
  for (; q < n; q++) {
    int32_t ci = cols[q].i, cj = cols[q].j;
    box[0] = ci < box[0] ? ci : box[0];
    box[1] = cj < box[1] ? cj : box[1];
    box[2] = ci > box[2] ? ci : box[2];
    box[3] = cj > box[3] ? cj : box[3];
  }
}

#ifdef TV_GEO_AVX2
/* box_lanes four columns at a time (integers: the lanes' extremes met in any order) */
__attribute__((target("avx2"))) static void box_avx2(const tvContactColumn* cols, size_t n,
                                                     int32_t* box) {
  const __m128i rec = _mm_setr_epi32(0, 5, 10, 15); /* (a column: five int32 words, i, j first) */
  __m128i il = _mm_set1_epi32(box[0]), jl = _mm_set1_epi32(box[1]);
  __m128i ih = _mm_set1_epi32(box[2]), jh = _mm_set1_epi32(box[3]);
  size_t q = 0;
  for (; q + 4 <= n; q += 4) {
    const int* w = (const int*)(const void*)&cols[q];
    __m128i i = _mm_i32gather_epi32(w, rec, 4), j = _mm_i32gather_epi32(w + 1, rec, 4);
    il = _mm_min_epi32(il, i), ih = _mm_max_epi32(ih, i);
    jl = _mm_min_epi32(jl, j), jh = _mm_max_epi32(jh, j);
  }
  int32_t l[4][4];
  _mm_storeu_si128((__m128i*)(void*)l[0], il), _mm_storeu_si128((__m128i*)(void*)l[1], jl);
  _mm_storeu_si128((__m128i*)(void*)l[2], ih), _mm_storeu_si128((__m128i*)(void*)l[3], jh);
  for (int k = 0; k < 4; k++) {
    box[0] = l[0][k] < box[0] ? l[0][k] : box[0], box[1] = l[1][k] < box[1] ? l[1][k] : box[1];
    box[2] = l[2][k] > box[2] ? l[2][k] : box[2], box[3] = l[3][k] > box[3] ? l[3][k] : box[3];
  }
  box_lanes(cols, q, n, box);
}
#endif

static void box_base(const tvContactColumn* cols, size_t n, int32_t* box) {
  box_lanes(cols, 0, n, box);
}

/* whether each of the columns from q has the state it was gathered from (col) in the soil
 * state st and heights h now */
static inline int unchanged_lanes(const ColWas* col, const tvSoilState* st, const float* h,
                                  size_t q, size_t n) {
  for (; q < n; q++) {
    ColState was = was_state(col, q), now = col_state(st, h, col->idx[q]);
    if (!same_state(&was, &now)) return 0;
  }
  return 1;
}

#ifdef TV_GEO_AVX2
/* unchanged_lanes four columns at a time where their cells are four in a row and the soil has
 * every layer (== on the floats as same_state's: NaN never matches, -0 matches +0) */
__attribute__((target("avx2"))) static int unchanged_avx2(const ColWas* col, const tvSoilState* st,
                                                          const float* h, size_t n) {
  if (!(st->plastic && st->yield && st->shear_x && st->shear_y && st->shear_step && st->soil))
    return unchanged_lanes(col, st, h, 0, n);
  const __m256i step = _mm256_setr_epi64x(0, 1, 2, 3);
  for (size_t q = 0; q < n;) {
    size_t k = col->idx[q];
    __m256i row = _mm256_add_epi64(_mm256_set1_epi64x((long long)k), step);
    if (q + 4 > n ||
        _mm256_movemask_epi8(_mm256_cmpeq_epi64(
            _mm256_loadu_si256((const __m256i*)(const void*)(col->idx + q)), row)) != -1) {
      if (!unchanged_lanes(col, st, h, q, q + 1)) return 0;
      q++;
      continue;
    }
    __m128 same = _mm_cmpeq_ps(_mm_loadu_ps(col->h + q), _mm_loadu_ps(h + k));
    same = _mm_and_ps(same, _mm_cmpeq_ps(_mm_loadu_ps(col->plastic + q), _mm_loadu_ps(st->plastic + k)));
    same = _mm_and_ps(same, _mm_cmpeq_ps(_mm_loadu_ps(col->yield + q), _mm_loadu_ps(st->yield + k)));
    same = _mm_and_ps(same, _mm_cmpeq_ps(_mm_loadu_ps(col->jx + q), _mm_loadu_ps(st->shear_x + k)));
    same = _mm_and_ps(same, _mm_cmpeq_ps(_mm_loadu_ps(col->jy + q), _mm_loadu_ps(st->shear_y + k)));
    __m128i ids;
    int32_t w4;
    memcpy(&w4, st->soil + k, sizeof w4);
    ids = _mm_cvtepu8_epi32(_mm_cvtsi32_si128(w4));
    __m128i ints = _mm_and_si128(
        _mm_cmpeq_epi32(_mm_loadu_si128((const __m128i*)(const void*)(col->jstep + q)),
                        _mm_loadu_si128((const __m128i*)(const void*)(st->shear_step + k))),
        _mm_cmpeq_epi32(_mm_loadu_si128((const __m128i*)(const void*)(col->soil + q)), ids));
    if (_mm_movemask_ps(_mm_and_ps(same, _mm_castsi128_ps(ints))) != 15) return 0;
    q += 4;
  }
  return 1;
}
#endif

static int unchanged_base(const ColWas* col, const tvSoilState* st, const float* h, size_t n) {
  return unchanged_lanes(col, st, h, 0, n);
}


/* cell (i, j) appended to the scratch's lists of transport cells at n with weight wt, dbox
 * grown to it, unless it is one of the wheel's columns (1 in the marks over box); returns the
 * new count */
static inline __attribute__((always_inline)) int take_cell(tvForceScratch* s, const tvGrid* g,
                                                           const int32_t* box, int32_t i,
                                                           int32_t j, double wt, int n,
                                                           int32_t* dbox) {
  if (i >= box[0] && i <= box[2] && j >= box[1] && j <= box[3] &&
      s->mark[box_index(box, i, j)] == 1)
    return n;
  s->rim[n] = (int64_t)j * g->nx + i;
  s->rimw[n] = wt;
  if (i < dbox[0]) dbox[0] = i;
  if (j < dbox[1]) dbox[1] = j;
  if (i > dbox[2]) dbox[2] = i;
  if (j > dbox[3]) dbox[3] = j;
  return n + 1;
}

/* The cells over box bb that take slip transport, but the wheel's columns (take_cell), appended
 * in order to the scratch's lists from n, dbox grown to them; returns the new count. With reach
 * 0 the band's cells (lx from d0 to d1 behind the axle, as wide as the wheel), each of weight 1;
 * otherwise its ridge's flanks' out to reach past it, u past it of weight 1 - u fall, those of a
 * positive weight. */
static int transport_base(tvForceScratch* s, const tvGrid* g, const double* c, const Kin* kin,
                          double d0, double d1, double hw, const int32_t* bb, const int32_t* box,
                          double reach, double fall, int n, int32_t* dbox) {
  // (the frame as locals: the stores to the cell lists could alias it otherwise)
  const double gx0 = g->x0, gy0 = g->y0, cell = g->cell, cx = c[0], cy = c[1];
  const double kx0 = kin->x[0], kx1 = kin->x[1], ky0 = kin->y[0], ky1 = kin->y[1];
  const double sgn = kin->slip >= 0 ? -1.0 : 1.0;
  const int flank = reach > 0;
  for (int32_t j = bb[1]; j <= bb[3]; j++)
    for (int32_t i = bb[0]; i <= bb[2]; i++) {
      double px = gx0 + (i + 0.5) * cell - cx, py = gy0 + (j + 0.5) * cell - cy;
      double lx = sgn * (px * kx0 + py * kx1), ly = px * ky0 + py * ky1;
      if (fabs(ly) > hw) continue;
      double u = lx < d0 ? d0 - lx : lx > d1 ? lx - d1 : 0.0, wt = flank ? 1.0 - u * fall : 1.0;
      if (flank ? !(u > 0.0 && u <= reach && wt > 0.0) : u != 0.0) continue;
      n = take_cell(s, g, box, i, j, wt, n, dbox);
    }
  return n;
}

#ifdef TV_GEO_AVX2
/* transport_base's tests four cells of a row at a time (each lane its cell's operations, the
 * ordered compares as C's; the lanes past the row's end left out), the cells taken in order */
__attribute__((target("avx2"))) static int transport_avx2(tvForceScratch* s, const tvGrid* g,
                                                          const double* c, const Kin* kin,
                                                          double d0, double d1, double hw,
                                                          const int32_t* bb, const int32_t* box,
                                                          double reach, double fall, int n,
                                                          int32_t* dbox) {
  const double gy0 = g->y0, cell = g->cell, cy = c[1], kx1 = kin->x[1], ky1 = kin->y[1];
  const __m256d gx0 = _mm256_set1_pd(g->x0), vcell = _mm256_set1_pd(cell);
  const __m256d cx = _mm256_set1_pd(c[0]), kx0 = _mm256_set1_pd(kin->x[0]);
  const __m256d ky0 = _mm256_set1_pd(kin->y[0]), sgn = _mm256_set1_pd(kin->slip >= 0 ? -1.0 : 1.0);
  const __m256d vd0 = _mm256_set1_pd(d0), vd1 = _mm256_set1_pd(d1), vhw = _mm256_set1_pd(hw);
  const __m256d vreach = _mm256_set1_pd(reach), vfall = _mm256_set1_pd(fall);
  const __m256d one = _mm256_set1_pd(1.0), zero = _mm256_setzero_pd(), sign = _mm256_set1_pd(-0.0);
  const __m256d half = _mm256_setr_pd(0.5, 1.5, 2.5, 3.5);
  const int flank = reach > 0;
  for (int32_t j = bb[1]; j <= bb[3]; j++) {
    double py = gy0 + (j + 0.5) * cell - cy;
    const __m256d pyx = _mm256_set1_pd(py * kx1), pyy = _mm256_set1_pd(py * ky1);
    for (int32_t i = bb[0]; i <= bb[2]; i += 4) {
      __m256d ih = _mm256_add_pd(_mm256_set1_pd((double)i), half);
      __m256d px = _mm256_sub_pd(_mm256_add_pd(gx0, _mm256_mul_pd(ih, vcell)), cx);
      __m256d lx = _mm256_mul_pd(sgn, _mm256_add_pd(_mm256_mul_pd(px, kx0), pyx));
      __m256d ly = _mm256_add_pd(_mm256_mul_pd(px, ky0), pyy);
      __m256d wide = _mm256_cmp_pd(_mm256_andnot_pd(sign, ly), vhw, _CMP_GT_OQ);
      __m256d lt = _mm256_cmp_pd(lx, vd0, _CMP_LT_OQ), gt = _mm256_cmp_pd(lx, vd1, _CMP_GT_OQ);
      __m256d u = _mm256_blendv_pd(_mm256_and_pd(gt, _mm256_sub_pd(lx, vd1)),
                                   _mm256_sub_pd(vd0, lx), lt);
      __m256d wt = flank ? _mm256_sub_pd(one, _mm256_mul_pd(u, vfall)) : one;
      __m256d ok = flank ? _mm256_and_pd(_mm256_and_pd(_mm256_cmp_pd(u, zero, _CMP_GT_OQ),
                                                       _mm256_cmp_pd(u, vreach, _CMP_LE_OQ)),
                                         _mm256_cmp_pd(wt, zero, _CMP_GT_OQ))
                         : _mm256_cmp_pd(u, zero, _CMP_EQ_OQ);
      int take = _mm256_movemask_pd(_mm256_andnot_pd(wide, ok));
      if (bb[2] - i < 3) take &= (1 << (bb[2] - i + 1)) - 1;
      if (!take) continue;
      double w[4];
      _mm256_storeu_pd(w, wt);
      for (; take; take &= take - 1) {
        int e = __builtin_ctz((unsigned)take);
        n = take_cell(s, g, box, i + e, j, w[e], n, dbox);
      }
    }
  }
  return n;
}
#endif

static const GeoLoops geo_base = {slips_base,  pow_base,    loads_base,     cells_base,
                                  tread_base,  extent_base, slope_sums_base, box_base,
                                  sums_base,   dist_base,   commit_base,    transport_base,
                                  unchanged_base};
#ifdef TV_GEO_AVX2
static const GeoLoops geo_avx2 = {slips_avx2,  pow_avx2,    loads_avx2,     cells_avx2,
                                  tread_avx2,  extent_avx2, slope_sums_avx2, box_avx2,
                                  sums_avx2,   dist_avx2,   commit_avx2,    transport_avx2,
                                  unchanged_avx2};
#endif

static const GeoLoops* geo_loops(void) {
#ifdef TV_GEO_AVX2
  if (__builtin_cpu_supports("avx2")) return &geo_avx2;
#endif
  return &geo_base;
}

/* grow box a = {i0, j0, i1, j1} to hold box b */
static void grow_box(int32_t* a, const int32_t* b) {
  if (b[0] < a[0]) a[0] = b[0];
  if (b[1] < a[1]) a[1] = b[1];
  if (b[2] > a[2]) a[2] = b[2];
  if (b[3] > a[3]) a[3] = b[3];
}

/* the cells of box b = {i0, j0, i1, j1} (0 when it is empty) */
static size_t box_cells(const int32_t* b) {
  return b[2] >= b[0] && b[3] >= b[1] ? (size_t)(b[2] - b[0] + 1) * (size_t)(b[3] - b[1] + 1) : 0;
}

/* the slope a tall deposit's ridge is laid at: 0.8 of the angle of repose of the soil the wheel
 * moved (its columns' first that deforms), so that the ground's own slope seldom tips a flank
 * past the repose and the slides have little left to do */
static double ridge_slope(const tvForceScratch* s) {
  for (size_t r = 0; r < s->nrun; r++) {
    const tvSoilParams* soil = s->set[r].soil;
    if (!soil->rigid) return 0.8 * tan(soil->repose);
  }
  return 0.0;
}

/* One wheel's commit. Alone (shared 0) it marks the terrain's tiles stale while it writes and
 * valid again after; beside other commits of disjoint regions (shared 1) it leaves that flag to
 * its caller and only refreshes its own tiles, and *touched says whether it wrote at all. clean:
 * nothing has written its columns since its wrench gathered them (gathered_again's). */
static int commit_one(tvTerrain* t, const tvSoilTable* tab, const tvWheel* w, const tvPose* pose,
                      const tvWheelMotion* mo, const tvVolumeMetrics* m,
                      const tvContactColumn* cols, size_t ncols, const tvForceParams* fp_in,
                      double dt, int bulldozing, tvForceScratch* s, tvSoilBalance* bal, int shared,
                      const double* band, int clean, int* touched, tvError* err) {
  tvForceParams fp = fp_in ? *fp_in : tv_force_params_default();
  *touched = 0;
  if (!(dt >= 0) || !isfinite(dt))
    return tv_error_set(err, TV_ERR_INVALID, "commit: dt=%g s, expected >= 0", dt);
  if (ncols == 0 || !(m->volume > 0)) return TV_OK;
  int rc = tv_soil_prepare(t, err);
  if (rc != TV_OK) return rc;
  double R[9];
  tv_quat_to_mat(pose->quat, R);
  double N[3];
  Kin kin;
  // the contact normal depends only on the columns and the undisturbed surface, which no commit
  // changes: when the wrench's gather took these very columns (checked below with everything
  // else it was made from), its normal is this one
  const float* h0 = tv_terrain_layer_const(t, "height0", NULL);
  int reuse = s->last.valid && s->last.t == t && s->last.ncols == ncols && h0 != NULL;
  double sink = 0.0; /* the columns' sinkage below h0, found with the normal */
  if (reuse) {
    memcpy(N, s->last.kin.z, sizeof N);
    kinematics(w, R, N, mo, &fp, &kin);
    reuse = gathered_again(s, t, tab, w, pose, mo, &kin, cols, ncols, clean);
    sink = s->last.sink;
  }
  if (!reuse) {
    if (!contact_normal(t, h0, m, cols, ncols, N, &sink)) return TV_OK;
    kinematics(w, R, N, mo, &fp, &kin);
  }
  double length, width, b;
  // pressures follow the soil's own law whatever the force model: the commit is soil physics;
  // the wrench of this step has mostly gathered them already
  if (reuse || gathered_again(s, t, tab, w, pose, mo, &kin, cols, ncols, clean)) {
    length = s->last.length;
    width = s->last.width;
    b = s->last.b;
  } else {
    tvForceParams soilp = fp;
    soilp.model = TV_FORCE_HYPERVOLUME;
    tvSoilState st;
    tv_soil_state(t, &st);
    rc = gather(t, &st, tab, w, pose, mo, cols, ncols, &soilp, s, &kin, R, &length, &width, &b,
                NULL, err);
    if (rc != TV_OK) return rc;
  }
  s->last.valid = 0; /* the commit changes the state it was gathered from */
  const tvGrid* g = tv_terrain_grid(t);
  float* h = shared ? tv_terrain_layer(t, "height", NULL) : tv_terrain_heights(t);
  *touched = 1;
  tvSoilLayers sl;
  tv_soil_layers(t, &sl);
  float *plastic = sl.plastic, *yield = sl.yield, *jx = sl.shear_x, *jy = sl.shear_y;
  uint32_t* mark = sl.shear_step;
  uint32_t step = tv_soil_step(t);
  double dA = g->cell * g->cell;
  tvSoilBalance b0;
  double displaced, transported;
  int32_t box[4] = {INT32_MAX, INT32_MAX, INT32_MIN, INT32_MIN};
  geo_loops()->box(cols, ncols, box);
  // (a loop of its own for each: without a balance the shear work is left out, without
  // bulldozing the soil pushed aside)
  SoilLayers layers = {h, plastic, yield, jx, jy, mark};
  ColumnSums sums;
  memset(&sums, 0, sizeof sums);
  if (bal && bulldozing)
    commit_columns(s, &layers, step, dt, dA, kin.slip, 1, 1, &sums);
  else if (bal)
    commit_columns(s, &layers, step, dt, dA, kin.slip, 0, 1, &sums);
  else
    geo_loops()->commit(s, &layers, step, dt, dA, kin.slip, bulldozing, &sums);
  b0 = sums.b;
  displaced = sums.displaced;
  transported = sums.transported;
  b0.transported = transported;
  int32_t changed[4];
  memcpy(changed, box, sizeof changed);
  // the rim: cells next to the contact patch, not in it
  if (displaced > 0 || transported > 0) {
    for (int e = 0; e < 2; e++) box[e] = box[e] - 2 < 0 ? 0 : box[e] - 2;
    box[2] = box[2] + 2 > g->nx - 1 ? g->nx - 1 : box[2] + 2;
    box[3] = box[3] + 2 > g->ny - 1 ? g->ny - 1 : box[3] + 2;
    size_t nb = box_cells(box);
    if (grow((void**)&s->mark, &s->mark_cap, nb, 1) ||
        grow((void**)&s->rim, &s->rim_cap, nb, sizeof(int64_t)) ||
        grow((void**)&s->rimw, &s->rimw_cap, nb, sizeof(double)))
      return tv_error_set(err, TV_ERR_NOMEM, "commit: cannot grow the rim scratch to %zu", nb);
    memset(s->mark, 0, nb);
    // (the box and the mask as locals: the byte stores could alias them otherwise)
    uint8_t* mk = s->mark;
    const size_t bw = (size_t)(box[2] - box[0] + 1);
    // (the box's corner taken off once: unsigned sums wrap back into the box)
    const size_t corner = (size_t)box[1] * bw + (size_t)box[0];
    for (size_t q = 0; q < ncols; q++) mk[(size_t)cols[q].j * bw + (size_t)cols[q].i - corner] = 1;
    // what the deposits and their slides change, for the tiles (box stays the marks' frame)
    for (int e = 0; e < 4; e++) changed[e] = box[e];
    // (the rim, 2, only where a deposit goes there)
    int rim_marked = 0;
    const double* c = pose->pos;
    double hw = w->halfw;
    // displaced soil (bulldozing) on the rim ahead of the axle and beside the wheel, where it
    // meets the wheel again as a bow wave or stays as the rut's lips; never behind the axle,
    // where the patch's elastic tail would take it back in
    if (displaced > 0) {
      mark_rim(s->mark, box);
      rim_marked = 1;
      int n = 0;
      for (int32_t j = box[1]; j <= box[3]; j++)
        for (int32_t i = box[0]; i <= box[2]; i++) {
          if (s->mark[box_index(box, i, j)] != 2) continue;
          double px = g->x0 + (i + 0.5) * g->cell - c[0], py = g->y0 + (j + 0.5) * g->cell - c[1];
          double lx = px * kin.x[0] + py * kin.x[1], ly = px * kin.y[0] + py * kin.y[1];
          if (lx < 0 && fabs(ly) <= hw) continue;
          s->rim[n] = (int64_t)j * g->nx + i;
          s->rimw[n] = 1.0;
          n++;
        }
      if (n > 0) {
        int32_t dbox[4] = {box[0], box[1], box[2], box[3]};
        if (grow((void**)&s->slide, &s->slide_cap, tv_soil_deposit_work(t, dbox), 1))
          return tv_error_set(err, TV_ERR_NOMEM, "commit: cannot grow the slide scratch");
        b0.deposited +=
            tv_soil_deposit(t, tab, s->rim, s->rimw, n, displaced, dbox, s->mark, box, s->slide);
        grow_box(changed, dbox);
      }
    }
    // transported soil (slip) in a band across the track behind the axle (ahead when
    // braking), where the tread clears it (band_extent)
    if (transported > 0) {
      double d[3];
      if (band)
        memcpy(d, band, sizeof d);
      else
        band_extent(g, w, sink, d);
      double d0 = d[0], d1 = d[1];
      double ext = d1 + hw + g->cell;
      int32_t a0 = (int32_t)floor((c[0] - ext - g->x0) / g->cell),
              a1 = (int32_t)floor((c[0] + ext - g->x0) / g->cell);
      int32_t b0i = (int32_t)floor((c[1] - ext - g->y0) / g->cell),
              b1 = (int32_t)floor((c[1] + ext - g->y0) / g->cell);
      // (the rim below takes at most this many cells when the band has none)
      int64_t na = (int64_t)(a1 < g->nx - 1 ? a1 : g->nx - 1) - (a0 > 0 ? a0 : 0) + 1;
      int64_t nb_ = (int64_t)(b1 < g->ny - 1 ? b1 : g->ny - 1) - (b0i > 0 ? b0i : 0) + 1;
      size_t rim_max = na > 0 && nb_ > 0 ? (size_t)na * (size_t)nb_ : 0;
      int32_t bb[4];
      band_box(g, c, &kin, d0, d1, hw, bb);
      size_t need = box_cells(bb);
      if (grow((void**)&s->rim, &s->rim_cap, need, sizeof(int64_t)) ||
          grow((void**)&s->rimw, &s->rimw_cap, need, sizeof(double)))
        return tv_error_set(err, TV_ERR_NOMEM, "commit: cannot grow the deposit scratch to %zu",
                            need);
      int32_t dbox[4] = {INT32_MAX, INT32_MAX, INT32_MIN, INT32_MIN};
      int n = geo_loops()->transport(s, g, c, &kin, d0, d1, hw, bb, box, 0.0, 0.0, 0, dbox);
      // a deposit taller than a cell's step at the ridge's slope is laid as a ridge across the
      // track: flat on the band at height H, its flanks falling at the slope on either side, H
      // from the cross-section that holds it, V / 2hw = H D + H^2 / slope (D the band's area
      // over 2hw); the flanks cut off at d[2] past the band, the slides left to carry the rest
      double slope = ridge_slope(s), area = g->cell * g->cell;
      if (n > 0 && slope > 0 && transported / (n * area) > slope * g->cell) {
        double a = transported / (2.0 * hw), depth = n * area / (2.0 * hw);
        double H = 0.5 * slope * (sqrt(depth * depth + 4.0 * a / slope) - depth);
        double reach = fmin(d[2], H / slope);
        int32_t fb[4];
        band_box(g, c, &kin, d0 - reach, d1 + reach, hw, fb);
        need = (size_t)n + box_cells(fb);
        if (grow((void**)&s->rim, &s->rim_cap, need, sizeof(int64_t)) ||
            grow((void**)&s->rimw, &s->rimw_cap, need, sizeof(double)))
          return tv_error_set(err, TV_ERR_NOMEM, "commit: cannot grow the deposit scratch to %zu",
                              need);
        n = geo_loops()->transport(s, g, c, &kin, d0, d1, hw, fb, box, reach, slope / H, n, dbox);
      }
      if (n == 0) {
        // no room behind (the bin's edge): the rim then takes it
        if (!rim_marked) mark_rim(s->mark, box);
        for (int32_t j = box[1]; j <= box[3]; j++)
          for (int32_t i = box[0]; i <= box[2]; i++)
            if (s->mark[box_index(box, i, j)] == 2 && (size_t)n < rim_max) {
              s->rim[n] = (int64_t)j * g->nx + i;
              s->rimw[n] = 1.0;
              n++;
            }
        dbox[0] = box[0];
        dbox[1] = box[1];
        dbox[2] = box[2];
        dbox[3] = box[3];
      }
      if (n > 0) {
        if (grow((void**)&s->slide, &s->slide_cap, tv_soil_deposit_work(t, dbox), 1))
          return tv_error_set(err, TV_ERR_NOMEM, "commit: cannot grow the slide scratch");
        b0.deposited +=
            tv_soil_deposit(t, tab, s->rim, s->rimw, n, transported, dbox, s->mark, box, s->slide);
        grow_box(changed, dbox);
      }
    }
  }
  // (the slides' box holds their takers; a cell that gave lies in it or one cell outside)
  int32_t i0 = changed[0] - 1, j0 = changed[1] - 1, i1 = changed[2] + 1, j1 = changed[3] + 1;
  if (shared)
    tv_terrain_refresh_tiles(t, i0, j0, i1, j1);
  else
    tv_terrain_update_region(t, i0, j0, i1, j1);
  if (bal) {
    bal->removed += b0.removed;
    bal->compacted += b0.compacted;
    bal->deposited += b0.deposited;
    bal->transported += b0.transported;
    bal->plastic_work += b0.plastic_work;
    bal->shear_work += b0.shear_work;
    bal->columns += b0.columns;
  }
  return TV_OK;
}

int tv_wheel_commit(tvTerrain* t, const tvSoilTable* tab, const tvWheel* w, const tvPose* pose,
                    const tvWheelMotion* mo, const tvVolumeMetrics* m, const tvContactColumn* cols,
                    size_t ncols, const tvForceParams* fp, double dt, int bulldozing,
                    tvForceScratch* s, tvSoilBalance* bal, tvError* err) {
  int touched;
  return commit_one(t, tab, w, pose, mo, m, cols, ncols, fp, dt, bulldozing, s, bal, 0, NULL, 0,
                    &touched, err);
}

/* The tiles a commit can read or write: its columns, their rim, the band behind (or ahead of)
 * the wheel that takes slip transport (from the contact frame the commit itself will find),
 * and how far slides carry soil from those (two cells a sweep, eight sweeps), with the tile
 * refresh around them. tb: first and last tile in x, y; d: the band (band_extent's, which the
 * commit takes as it is: nothing a commit writes changes it); 0 when the commit writes nothing
 * (tb and d then unset). The terrain as the batch found it: its undisturbed surface h0 and its
 * count of writes then, `edits` (other wheels of the batch may be writing already). */
static int commit_reach(const tvTerrain* t, const float* h0, uint64_t edits, const tvWheel* w,
                        const tvPose* pose, const tvWheelMotion* mo, const tvVolumeMetrics* m,
                        const tvContactColumn* cols, size_t ncols, const tvForceParams* fp,
                        const tvForceScratch* s, int32_t* tb, double* d) {
  const tvGrid* g = tv_terrain_grid(t);
  double R[9], N[3];
  if (ncols == 0 || !(m->volume > 0)) return 0;
  tv_quat_to_mat(pose->quat, R);
  double sink;
  if (normal_of_gather(s, t, h0, edits, cols, ncols, N))
    sink = s->last.sink;
  else if (!contact_normal(t, h0, m, cols, ncols, N, &sink))
    return 0;
  tvForceParams p = fp ? *fp : tv_force_params_default();
  Kin kin;
  kinematics(w, R, N, mo, &p, &kin);
  int32_t box[4];
  band_extent(g, w, sink, d);
  band_box(g, pose->pos, &kin, d[0] - d[2], d[1] + d[2], w->halfw, box);
  geo_loops()->box(cols, ncols, box);
  const int32_t margin = 2 + 2 * 8 + 2 + 2 + 1; /* rim, slides, their neighbours, tile refresh */
  for (int k = 0; k < 4; k++) {
    int64_t v = k < 2 ? (int64_t)box[k] - margin : (int64_t)box[k] + margin;
    int64_t lim = k % 2 ? g->ny - 1 : g->nx - 1;
    v = v < 0 ? 0 : v > lim ? lim : v;
    tb[k] = (int32_t)v / TV_TILE;
  }
  return 1;
}

/* begin's and begin_ahead's checks and set-up; the soil readied where `any` */
static int batch_open(tvCommitBatch* b, tvTerrain* t, const tvSoilTable* tab, int n,
                      const tvWheel* const* w, const tvPose* poses, const tvWheelMotion* mo,
                      const tvVolumeMetrics* m, const tvContactColumn* const* cols,
                      const size_t* ncols, const tvForceParams* fp, double dt, int bulldozing,
                      tvForceScratch* const* s, int any, tvError* err) {
  // (no wheels to hand out until the batch is planned)
  *b = (tvCommitBatch){.t = t,
                       .tab = tab,
                       .w = w,
                       .poses = poses,
                       .mo = mo,
                       .m = m,
                       .cols = cols,
                       .ncols = ncols,
                       .fp = fp,
                       .dt = dt,
                       .bulldozing = bulldozing,
                       .s = s,
                       .tally = 1};
  if (n > TV_COMMIT_BATCH_MAX)
    return tv_error_set(err, TV_ERR_INVALID, "commit: %d wheels, at most %d in one batch", n,
                        TV_COMMIT_BATCH_MAX);
  if (!(dt >= 0) || !isfinite(dt))
    return tv_error_set(err, TV_ERR_INVALID, "commit: dt=%g s, expected >= 0", dt);
  if (!any) return TV_OK;
  int rc = tv_soil_prepare(t, err);
  if (rc != TV_OK) return rc;
  // the terrain as the reaches see it, whichever wheel's worker finds them and when
  b->h0 = tv_terrain_layer_const(t, "height0", NULL);
  b->edits = tv_terrain_edits(t);
  b->n = n;
  return TV_OK;
}

int tv_commit_batch_begin(tvCommitBatch* b, tvTerrain* t, const tvSoilTable* tab, int n,
                          const tvWheel* const* w, const tvPose* poses, const tvWheelMotion* mo,
                          const tvVolumeMetrics* m, const tvContactColumn* const* cols,
                          const size_t* ncols, const tvForceParams* fp, double dt, int bulldozing,
                          tvForceScratch* const* s, tvError* err) {
  // the layers first (what the first committing wheel would do), so that commits only read
  // the terrain's layer table; nothing to hand out when no wheel has anything to commit
  int any = 0;
  for (int k = 0; k < n; k++) any |= ncols[k] > 0 && m[k].volume > 0;
  return batch_open(b, t, tab, n, w, poses, mo, m, cols, ncols, fp, dt, bulldozing, s, any, err);
}

int tv_commit_batch_begin_ahead(tvCommitBatch* b, tvTerrain* t, const tvSoilTable* tab, int n,
                                const tvWheel* const* w, const tvPose* poses,
                                const tvWheelMotion* mo, const tvVolumeMetrics* m,
                                const tvContactColumn* const* cols, const size_t* ncols,
                                const tvForceParams* fp, double dt, int bulldozing,
                                tvForceScratch* const* s, const int* ready, const int32_t* reads,
                                tvError* err) {
  int rc =
      batch_open(b, t, tab, n, w, poses, mo, m, cols, ncols, fp, dt, bulldozing, s, n > 0, err);
  b->ready = ready;
  b->reads = reads;
  return rc;
}

void tv_wheel_read_tiles(const tvTerrain* t, const tvWheel* w, const tvPose* p, int32_t tiles[4]) {
  const tvGrid* g = tv_terrain_grid(t);
  // (every point of the wheel lies within its radius of the axle and its half width along it)
  double e = tv_wheel_radius(w) + tv_wheel_half_width(w);
  double lo[2] = {(p->pos[0] - e - g->x0) / g->cell - 2, (p->pos[1] - e - g->y0) / g->cell - 2};
  double hi[2] = {(p->pos[0] + e - g->x0) / g->cell + 2, (p->pos[1] + e - g->y0) / g->cell + 2};
  for (int k = 0; k < 2; k++) {
    double lim = k ? g->ny - 1 : g->nx - 1;
    double a = floor(lo[k]), b = floor(hi[k]);
    a = a > 0 ? a : 0, b = b < lim ? b : lim;
    // (a pose off the grid, or not a number: every tile, the safe side)
    if (!(a <= b)) a = 0, b = lim;
    tiles[k] = (int32_t)a / TV_TILE;
    tiles[2 + k] = (int32_t)b / TV_TILE;
  }
}

/* wait for a flag another worker (or the evaluations) sets, the time it takes added up */
static void batch_wait(tvCommitBatch* b, const int* flag) {
  int d;
#pragma omp atomic read seq_cst
  d = *flag;
  if (d) return;
  double t0 = tv_now();
  tv_wait_flag(flag);
  double dt = tv_now() - t0;
#pragma omp atomic
  b->waited += dt;
}

/* whether two tile boxes (first and last tile in x, y) share a tile */
static inline int tiles_meet(const int32_t* p, const int32_t* q) {
  return p[0] <= q[2] && q[0] <= p[2] && p[1] <= q[3] && q[1] <= p[3];
}

void tv_commit_batch_work(tvCommitBatch* b) {
  // wheels are handed out in order, so a wheel waited for is already a working thread's and
  // never waits for a later one. Each worker finds its wheel's reach first; the wheel then waits
  // for the earlier wheels whose reach meets its own: every pair that could interact keeps its
  // order and the result is the serial one; the others commit at once
  for (;;) {
    int k;
#pragma omp atomic capture seq_cst
    k = b->next++;
    if (k >= b->n) return;
    if (b->ready) batch_wait(b, &b->ready[k]);
    b->banded[k] = commit_reach(b->t, b->h0, b->edits, b->w[k], &b->poses[k], &b->mo[k], &b->m[k],
                                b->cols[k], b->ncols[k], b->fp, b->s[k], b->tb[k], b->band[k]);
#pragma omp atomic write seq_cst
    b->planned[k] = 1;
    // clean: no earlier wheel writes where this one does, so nothing has written its columns
    // since its wrench gathered them, if the gather came after the batch began or nothing was
    // written in between (the later wheels that write there wait for this one, the others
    // write elsewhere): the commit takes the gather without comparing the columns' states
    const Gathered* gat = &b->s[k]->last;
    int clean = b->banded[k] && gat->valid && gat->edits >= b->edits;
    for (int j = 0; j < k && b->banded[k]; j++) {
      batch_wait(b, &b->planned[j]);
      if (b->banded[j] && tiles_meet(b->tb[j], b->tb[k])) {
        batch_wait(b, &b->done[j]);
        clean = 0;
      }
    }
    // (begun ahead) the evaluations still reading where this commit writes go first
    // (no tiles given: every evaluation may read anywhere)
    for (int j = 0; b->ready && j < b->n && b->banded[k]; j++) {
      const int32_t* p = b->reads ? b->reads + 4 * (size_t)j : NULL;
      if (j != k && (!p || tiles_meet(p, b->tb[k]))) batch_wait(b, &b->ready[j]);
    }
    tv_error_clear(&b->errs[k]);
    b->rcs[k] =
        commit_one(b->t, b->tab, b->w[k], &b->poses[k], &b->mo[k], &b->m[k], b->cols[k],
                   b->ncols[k], b->fp, b->dt, b->bulldozing, b->s[k], b->tally ? &b->part[k] : NULL,
                   1, b->banded[k] ? b->band[k] : NULL, clean, &b->touched[k], &b->errs[k]);
#pragma omp atomic write seq_cst
    b->done[k] = 1;
  }
}

int tv_commit_batch_end(tvCommitBatch* b, tvSoilBalance* bal, tvError* err) {
  // what the serial commits would leave: balances added in wheel order, the first error, the
  // tiles valid once any wheel wrote
  int wrote = 0;
  for (int k = 0; k < b->n; k++) {
    if (b->rcs[k] != TV_OK) {
      if (err) *err = b->errs[k];
      return b->rcs[k];
    }
    wrote |= b->touched[k];
    if (bal) {
      bal->removed += b->part[k].removed;
      bal->compacted += b->part[k].compacted;
      bal->deposited += b->part[k].deposited;
      bal->transported += b->part[k].transported;
      bal->plastic_work += b->part[k].plastic_work;
      bal->shear_work += b->part[k].shear_work;
      bal->columns += b->part[k].columns;
    }
  }
  // (every wheel refreshed its own tiles: one more tile marks them all valid)
  if (wrote) tv_terrain_update_region(b->t, 0, 0, 0, 0);
  return TV_OK;
}

int tv_wheel_commit_batch(tvTerrain* t, const tvSoilTable* tab, int n, const tvWheel* const* w,
                          const tvPose* poses, const tvWheelMotion* mo, const tvVolumeMetrics* m,
                          const tvContactColumn* const* cols, const size_t* ncols,
                          const tvForceParams* fp, double dt, int bulldozing,
                          tvForceScratch* const* s, tvSoilBalance* bal, int threads, tvError* err) {
  tvCommitBatch b;
  int rc = tv_commit_batch_begin(&b, t, tab, n, w, poses, mo, m, cols, ncols, fp, dt, bulldozing, s,
                                 err);
  if (rc != TV_OK) return rc;
  // (no balance asked for: the commits leave the work done out)
  b.tally = bal != NULL;
  if (threads < 1) threads = 1;
#pragma omp parallel num_threads(threads) if (threads > 1 && b.n > 1)
  tv_commit_batch_work(&b);
  return tv_commit_batch_end(&b, bal, err);
}
