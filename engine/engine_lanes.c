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
#include <stddef.h>
#include <string.h>

#include "engine_internal.h"

#if defined(__GNUC__) && !defined(__clang__)
// the helpers below pass vectors by value but are static: no ABI crosses this file
#pragma GCC diagnostic ignored "-Wpsabi"
#endif

/* every helper is inlined, even at -O0: an AVX2 variant calling a helper compiled for the base
 * target would pass its vectors by two conventions (ymm registers against memory), and crash */
#define LANE_INLINE __attribute__((always_inline)) static inline

typedef double v4d __attribute__((vector_size(32)));
typedef int64_t v4l __attribute__((vector_size(32)));
typedef int32_t v4i __attribute__((vector_size(16)));

LANE_INLINE v4d sel(v4l m, v4d x) {
  return (v4d)(m & (v4l)x);
}

LANE_INLINE v4d vmax(v4d a, v4d b) {
  v4l m = a > b;
  return (v4d)((m & (v4l)a) | (~m & (v4l)b));
}

LANE_INLINE v4d vabs(v4d x) {
  const v4l mag = {INT64_MAX, INT64_MAX, INT64_MAX, INT64_MAX};
  return (v4d)((v4l)x & mag);
}

LANE_INLINE v4d vmin(v4d a, v4d b) {
  v4l m = a < b;
  return (v4d)((m & (v4l)a) | (~m & (v4l)b));
}

/* square roots lane by lane: the compiler makes them one (or two) vector instructions */
LANE_INLINE v4d vsqrt(v4d x) {
  for (int l = 0; l < TV_LANES; l++) x[l] = sqrt(x[l]);
  return x;
}

/* four heights from p as doubles (element by element: GCC makes that one conversion from
 * memory, where __builtin_convertvector took two halves through the stack) */
LANE_INLINE v4d load4(const float* p) {
  return (v4d){p[0], p[1], p[2], p[3]};
}

LANE_INLINE double hsum(v4d x) {
  return ((x[0] + x[1]) + x[2]) + x[3];
}

LANE_INLINE v4d lanes_load(const double* p) {
  v4d x;
  memcpy(&x, p, sizeof x);
  return x;
}

LANE_INLINE void lanes_add(double* p, v4d x) {
  x += lanes_load(p);
  memcpy(p, &x, sizeof x);
}

/* a row group's running sums, lane by lane (len, xlen, z2 and special per row); the counts
 * as integers, less one per lane counted (a true mask is -1) */
typedef struct Acc {
  v4d len, xlen, xxlen, z2, xz2, z3, gx, gy, maxd;
  v4l n, nodata, special;
} Acc;

/* the constants of tvLaneRow the lanes read, each broadcast to a row of u->k
 * (tv_lanes_setup): the kernel takes them from memory as whole vectors */
enum {
  XB,
  CELL,
  CZ,
  AX,
  INV2H,
  R2,
  RM,
  HOLE,
  BIGR2,
  HWIN,
  HWOUT,
  RX0,
  RX1,
  RX2,
  D0,
  D1,
  D2,
  DD,
  E,
  INV_E,
  K4,
  PC,
  AZ,
  ZSAFE,
  ZLOW,
  ZLOW6,
  NK
};
_Static_assert(NK == TV_LANE_K, "tvLaneRow.k holds every broadcast constant");
#define K(u, name) lanes_load((u)->k[name])

/* the wheel's shape, as the variants know it */
enum { SHAPE_CYLINDER, SHAPE_TORUS, SHAPE_TILTED };

/* what a row adds to the constants: its dy^2, qyb = ay dy and q0's part dy Ry */
typedef struct RowK {
  double dy2, qyb, rc[3];
} RowK;

/* four columns: heights from pr (this row, with its neighbours at pr[-1] and pr[4]), pd and
 * pu (the rows below and above), lane indices (column numbers as doubles) ik; live marks the
 * lanes that count. clean: 1 no no-data can be near, so neither the heights nor the gradients
 * need a check; 2 besides, an upright torus whose ground lies below its hole and nothing to
 * store: no column can be left to the column code, so no flags either. Square roots of
 * negatives give NaN in lanes that the masks then drop (every comparison with NaN fails). */
LANE_INLINE void block(const tvLaneRow* u, const RowK* rk, Acc* a, const float* pr, const float* pd,
                       const float* pu, v4d ik, v4l live, int clean, int shape, int store,
                       double* z0o, double* z1o, int64_t* flo) {
  const v4d zero = {0, 0, 0, 0};
  // dx from the column number, not by steps: the bits of every column's dx as the column code's
  v4d dx = K(u, XB) + ik * K(u, CELL);
  v4d hz = load4(pr), hr = hz - K(u, CZ);
  v4d qy = K(u, AX) * dx + rk->qyb, dx2 = dx * dx;
  v4d c0 = dx2 + rk->dy2 - qy * qy;
  v4d z0, z1;
  v4l pen, simple;
  int tilted = shape == SHAPE_TILTED, torus = shape == SHAPE_TORUS;
  if (tilted) {
    // the column code's test of the ground point, then the entry below it: the closed form
    // with qy held at the ground (engine_columns.c, frozen_guess) and three Newton steps on
    // P^2 - k4 Q; a lane whose last step is not below a nanometre goes to the column code
    v4d qx = K(u, RX0) * dx + rk->rc[0], q1 = K(u, RX1) * dx + rk->rc[1];
    v4d q2 = K(u, RX2) * dx + rk->rc[2];
    v4d s2 = dx2 + rk->dy2 + hr * hr, qg = qy + K(u, AZ) * hr, P = s2 + K(u, PC);
    v4l low = hr <= K(u, ZSAFE), in = low & (P * P <= K(u, K4) * (s2 - qg * qg));
    v4d b = qx * K(u, D0) + q1 * K(u, D1) + q2 * K(u, D2);
    v4d c = qx * qx + q1 * q1 + q2 * q2 + K(u, PC);
    v4d g = qx * K(u, D0) + q2 * K(u, D2), h = qx * qx + q2 * q2;
    v4d qyg = q1 + hr * K(u, D1), sq = K(u, R2) - qyg * qyg;
    v4d so = K(u, RM) + vsqrt(sq), disc = g * g - K(u, E) * (h - so * so);
    v4d z = (-g - vsqrt(disc)) * K(u, INV_E), step = zero;
    for (int it = 0; it < 3; it++) {
      v4d Pz = (K(u, DD) * z + 2.0 * b) * z + c, Qz = (K(u, E) * z + 2.0 * g) * z + h;
      v4d F = Pz * Pz - K(u, K4) * Qz;
      v4d dF = 4.0 * Pz * (K(u, DD) * z + b) - 2.0 * K(u, K4) * (K(u, E) * z + g);
      step = F / dF;
      z -= step;
    }
    v4l conv = (vabs(step) < 1e-9) & (sq > zero) & (disc > zero) & (z > K(u, ZLOW6));
    z0 = z;
    z1 = hr;
    // below zsafe and outside: dry; above zsafe (and above the wheel's lowest point): the
    // column code's marching
    pen = live & ((in & ((z < hr) | ~conv)) | (~low & (hr > K(u, ZLOW))));
    simple = pen & in & conv;
  } else if (torus) {
    v4d s2 = K(u, R2) - qy * qy;
    v4d so = K(u, RM) + vsqrt(s2), tt = so * so - c0;
    z0 = -vsqrt(tt);
    z1 = hr;
    pen = live & (s2 > zero) & (z0 < hr);
    // (quiet: the ground below the hole, hr < 0, so tt = 0, z0 = -0, fails z0 < hr by itself;
    // tt < 0 gives NaN)
    if (clean < 2) pen &= tt > zero;
    simple = clean == 2 ? pen : pen & (hr <= K(u, HOLE));
  } else {
    v4d tt = K(u, BIGR2) - c0, zt = vsqrt(tt), aq = vabs(qy);
    z0 = -zt;
    z1 = vmin(hr, zt);
    pen = live & (aq < K(u, HWOUT)) & (tt > zero) & (z0 < hr);
    simple = pen & (aq <= K(u, HWIN));
  }
  v4d gx = (load4(pr + 1) - load4(pr - 1)) * K(u, INV2H);
  v4d gy = (load4(pu) - load4(pd)) * K(u, INV2H);
  if (!clean) {
    v4d gs = gx + gy;
    simple &= (gs - gs) == zero;
    a->nodata -= live & (hz != hz);
  }
  // the ends zeroed where not simple (their differences +0, as the differences zeroed)
  v4d s0 = sel(simple, z0), s1 = sel(simple, z1);
  v4d len = s1 - s0, z2 = s1 * s1 - s0 * s0;
  a->len += len;
  a->xlen += dx * len;
  a->xxlen += dx2 * len;
  a->z2 += z2;
  a->xz2 += dx * z2;
  a->z3 += s1 * s1 * s1 - s0 * s0 * s0;
  a->n -= simple;
  a->gx += sel(simple, gx);
  a->gy += sel(simple, gy);
  // (a torus's top is the ground: its depth hr - z0 is the length)
  a->maxd = vmax(a->maxd, shape == SHAPE_CYLINDER ? sel(simple, hr - z0) : len);
  if (clean < 2) {
    v4l special = pen & ~simple;
    a->special -= special;
    v4l fl = (simple & 1) | (special & 2);
    memcpy(flo, &fl, sizeof fl);
  }
  if (store) {
    memcpy(z0o, &z0, sizeof z0);
    memcpy(z1o, &z1, sizeof z1);
  }
}

/* the columns of one row: blocks of whole lanes, then a last one with its live lanes */
LANE_INLINE void row_body(const tvLaneRow* u, const RowK* rk, const float* row, int32_t i, int n,
                          int store, int clean, int shape, Acc* a, double* z0o, double* z1o,
                          int64_t* flago) {
  const v4d lane = {0, 1, 2, 3}, step = {TV_LANES, TV_LANES, TV_LANES, TV_LANES};
  const float *down = row - u->nx, *up = row + u->nx;
  int k = 0;
  const v4l all = {-1, -1, -1, -1};
  v4d ik = (double)i + lane; /* the lanes' columns i + k + l, counted in doubles (exact) */
  // clean ground under an upright wheel: the columns past the row's end are dry (outside the
  // clip's box, the tangents or the footprint, +0 in every sum, no no-data to count), so the
  // last block takes whole lanes where the grid holds them
  if (clean && shape != SHAPE_TILTED && i + ((n + TV_LANES - 1) & -TV_LANES) < u->nx)
    n = (n + TV_LANES - 1) & -TV_LANES;
  // (the rows below and above as offsets from this one's columns: one pointer stepped)
  ptrdiff_t nx = u->nx;
  __asm__("" : "+r"(nx));
  for (; k + TV_LANES <= n; k += TV_LANES, ik += step) {
    // (u opaque to the compiler here: the constants stay memory operands, not copies hoisted
    // out of the loop and spilled to the stack row by row)
    const tvLaneRow* uk = u;
    __asm__("" : "+r"(uk));
    const float* p = row + i + k;
    block(uk, rk, a, p, p - nx, p + nx, ik, all, clean, shape, store, z0o + k, z1o + k, flago + k);
  }
  if (k < n) {
    // the last lanes past the row's end count nothing; they read the grid's next columns, or
    // copies of the row's last column at the grid's end (a block of its own: the common one
    // keeps its loads whole)
    v4l live = lane < (double)(n - k);
    if (i + k + TV_LANES < u->nx) {
      block(u, rk, a, row + i + k, down + i + k, up + i + k, ik, live, clean, shape, store, z0o + k,
            z1o + k, flago + k);
      return;
    }
    float pad[3][TV_LANES + 2];
    for (int q = -1; q <= TV_LANES; q++) {
      int m = k + q < n ? k + q : n - 1;
      pad[0][q + 1] = row[i + m];
      pad[1][q + 1] = down[i + m];
      pad[2][q + 1] = up[i + m];
    }
    pad[0][n - k + 1] = row[i + n];
    block(u, rk, a, pad[0] + 1, pad[1] + 1, pad[2] + 1, ik, live, clean, shape, store, z0o + k,
          z1o + k, flago + k);
  }
}

/* x in every lane */
LANE_INLINE v4d bc(double x) {
  return (v4d){x, x, x, x};
}

/* a where m is set, else b */
LANE_INLINE v4d blend(v4l m, v4d a, v4d b) {
  return (v4d)((m & (v4l)a) | (~m & (v4l)b));
}

/* an upright wheel's rows as the kernel clips them */
typedef struct Clip {
  double dy[TV_ROW_GROUP];                    /* the row's offset from the centre */
  int32_t ia[TV_ROW_GROUP], ib[TV_ROW_GROUP]; /* the columns row_columns gives (ib < ia: none) */
  int32_t i[TV_ROW_GROUP], n[TV_ROW_GROUP];   /* those the kernel needs: i .. i + n - 1 */
} Clip;

/* row_columns (engine_columns.c) four rows at a time, step by step the same operations: the
 * row's dy; upright, outside yext no column, else the dx interval of |p| < pmax and
 * |qy| < qmax (upright_clip); tilted, the chord of the discs (arc_clip); then the columns from
 * the last at or before its start to the first at or after its end, within the footprint's
 * (clip_dx). Where cuts is set, the kernel's columns are
 * those trimmed to the tangent cuts: from the last column before the largest lower bound to
 * the first after the smallest upper one (a millionth of a cell wider), the start moved by
 * whole lanes only, so every column keeps its lane and each lane its sums' bits (the columns
 * left out are dry: +0 each) */
LANE_INLINE void clip_body(const tvLaneRow* u, int32_t j, int n, int shape, Clip* c) {
  const v4d lane = {0, 1, 2, 3}, inf = bc(INFINITY), one = bc(1.0);
  const v4d a0 = bc((double)u->i0), b0 = bc((double)u->i1), xb = bc(u->xb), ic = bc(u->inv_cell);
  // (an axle along a grid axis: one bound without a dx interval, |b| < m or no column)
  const int lin0 = u->lin_inv[0] != 0.0, lin1 = u->lin_inv[1] != 0.0;
  for (int r = 0; r < n; r += TV_LANES) {
    v4d dy = bc(u->y0) + ((double)(j + r) + lane + 0.5) * bc(u->cell) - bc(u->cy);
    v4d lo = -inf, hi = inf;
    v4l none = {0, 0, 0, 0};
    if (shape == SHAPE_TILTED) {
      // a tilted torus: the chord of its discs' union along the row (arc_clip)
      lo = inf;
      hi = -inf;
      for (int k = 0; k < u->narc; k++) {
        v4d t = dy - bc(u->arc_y[k]), q = bc(u->arc_r2[k]) - t * t;
        v4l in = q > bc(0.0);
        v4d h = vsqrt(q), x = bc(u->arc_x[k]);
        lo = blend(in & (x - h < lo), x - h, lo);
        hi = blend(in & (x + h > hi), x + h, hi);
      }
    } else {
      for (int k = 0; k < 2; k++) {
        v4d b = bc(u->lin_b[k]) * dy, m = bc(k ? u->qmax : u->pmax);
        if (k ? lin1 : lin0) {
          v4d inv = bc(u->lin_inv[k]);
          v4d p = (-m - b) * inv, q = (m - b) * inv;
          v4l pq = p < q;
          lo = vmax(blend(pq, p, q), lo);
          hi = vmin(blend(pq, q, p), hi);
        } else {
          lo = blend(vabs(b) < m, lo, inf);
        }
      }
      none = ~(vabs(dy) <= bc(u->yext));
    }
    none |= ~(lo <= hi);
    v4d x0 = (lo - xb) * ic - 1e-6, x1 = (hi - xb) * ic + 1e-6;
    x0 = blend(x0 < a0, a0, blend(x0 > b0 + one, b0 + one, x0));
    x1 = blend(x1 > b0, b0, blend(x1 < a0 - one, a0 - one, x1));
    // truncated (both within the grid's columns, give or take one), x1 then up where below
    v4d i0 = __builtin_convertvector(__builtin_convertvector(x0, v4i), v4d);
    v4d i1 = __builtin_convertvector(__builtin_convertvector(x1, v4i), v4d);
    i1 += sel(i1 < x1, one);
    v4d ia = blend(none, a0, vmax(i0, a0)), ib = blend(none, a0 - one, vmin(i1, b0));
    v4i ja = __builtin_convertvector(ia, v4i), jb = __builtin_convertvector(ib, v4i);
    v4i kn = jb - ja + 1, ks = ja;
    if (u->cuts) {
      // the largest lower bound (c + d dy) / g and the smallest upper one (c - d dy) / g, with
      // -1 / g the tangent's inv (one bound less where a tangent fails: -1e300)
      v4d w0 = -inf, w1 = -inf;
      for (int t = 0; t < 2 * 2; t++) {
        v4d cc = bc(u->cut_c[t]), dd = bc(u->cut_d[t]) * dy, iv = bc(u->cut_inv[t]);
        w0 = vmax(w0, (cc + dd) * iv);
        w1 = vmax(w1, (cc - dd) * iv);
      }
      v4d y0 = (w0 - xb) * ic - 1e-6, y1 = (-w1 - xb) * ic + 1e-6;
      y0 = blend(y0 < ia, ia, blend(y0 > ib + one, ib + one, y0));
      y1 = blend(y1 > ib, ib, blend(y1 < ia - one, ia - one, y1));
      // y0 up to its ceiling (it is at least ia >= 0), y1 down to its floor (at least -1)
      v4i t0 = __builtin_convertvector(y0, v4i), t1 = __builtin_convertvector(y1, v4i);
      v4d c0 = __builtin_convertvector(t0, v4d), c1 = __builtin_convertvector(t1, v4d);
      v4i k0 = (t0 - __builtin_convertvector(c0 < y0, v4i) - ja) & -TV_LANES;
      v4i nk = t1 + __builtin_convertvector(c1 > y1, v4i) - ja + 1 - k0;
      kn = nk & (nk > 0);
      ks = ja + k0;
    }
    memcpy(c->dy + r, &dy, sizeof dy);
    memcpy(c->ia + r, &ja, sizeof ja);
    memcpy(c->ib + r, &jb, sizeof jb);
    memcpy(c->i + r, &ks, sizeof ks);
    memcpy(c->n + r, &kn, sizeof kn);
  }
}

/* a group: its rows clipped, those off the grid's border its spans (each with its outputs
 * from off, whole lanes apart), the others the column code's */
LANE_INLINE void group_spans(const tvLaneRow* u, tvLaneGroup* gr, int shape) {
  Clip c;
  clip_body(u, gr->j, gr->nrows, shape, &c);
  int ns = 0, nb = 0;
  int32_t off = 0;
  int64_t visited = 0;
  // (the rows off the border, by the grid's rows; by its columns each row's own)
  int32_t r0 = gr->j < 1 ? 1 - gr->j : 0, r1 = u->ny - 1 - gr->j;
  for (int r = 0; r < gr->nrows; r++) {
    int32_t ia = c.ia[r], ib = c.ib[r];
    if (ib < ia) continue;
    visited += ib - ia + 1;
    if (r < r0 || r >= r1 || ia < 1 || ib + 1 >= u->nx) {
      gr->border_row[nb++] = r;
      continue;
    }
    // (a row trimmed to nothing adds +0 to every sum: left out)
    int32_t n = c.n[r];
    if (n == 0) continue;
    tvLaneSpan* sp = &gr->spans[ns];
    sp->row = u->h + (size_t)(gr->j + r) * (size_t)u->nx;
    sp->dy = c.dy[r];
    sp->i = c.i[r];
    sp->n = n;
    sp->off = off;
    off += (n + TV_LANES - 1) & -TV_LANES;
    gr->span_row[ns++] = r;
  }
  gr->nspans = ns;
  gr->nborder = nb;
  gr->visited = visited;
}

/* the spans in turn: the sums that carry no row's dy run on across the rows; a row's lengths,
 * x moments of length and z^2 differences go, with their y moments, into the group's at its
 * end; ls is set at the end */
LANE_INLINE void rows_body(const tvLaneRow* u, tvLaneGroup* gr, int store, int clean, int shape,
                           tvLaneSums* ls, double* z0o, double* z1o, int64_t* flago) {
  group_spans(u, gr, shape);
  tvLaneSpan* spans = gr->spans;
  int nspans = gr->nspans;
  const v4d zero = {0, 0, 0, 0};
  const v4l none = {0, 0, 0, 0};
  Acc a;
  a.xxlen = a.xz2 = a.z3 = a.gx = a.gy = a.maxd = zero;
  a.n = a.nodata = none;
  v4d len = zero, xlen = zero, ylen = zero, yylen = zero, xylen = zero, z2 = zero, yz2 = zero;
  int32_t special = 0;
  for (int r = 0; r < nspans; r++) {
    tvLaneSpan* sp = &spans[r];
    double dy = sp->dy;
    int32_t i = sp->i, n = sp->n, off = sp->off;
    RowK rk = {dy * dy, u->ay * dy, {u->Ry[0] * dy, u->Ry[1] * dy, u->Ry[2] * dy}};
    a.len = a.xlen = a.z2 = zero;
    a.special = none;
    row_body(u, &rk, sp->row, i, n, store, clean, shape, &a, z0o + off, z1o + off, flago + off);
    len += a.len;
    xlen += a.xlen;
    ylen += dy * a.len;
    yylen += (dy * dy) * a.len;
    xylen += dy * a.xlen;
    z2 += a.z2;
    yz2 += dy * a.z2;
    sp->special = (int32_t)(a.special[0] + a.special[1] + a.special[2] + a.special[3]);
    special += sp->special;
  }
  ls->special = special;
  memcpy(ls->len, &len, sizeof len);
  memcpy(ls->xlen, &xlen, sizeof xlen);
  memcpy(ls->ylen, &ylen, sizeof ylen);
  memcpy(ls->yylen, &yylen, sizeof yylen);
  memcpy(ls->xylen, &xylen, sizeof xylen);
  memcpy(ls->z2, &z2, sizeof z2);
  memcpy(ls->yz2, &yz2, sizeof yz2);
  memcpy(ls->xxlen, &a.xxlen, sizeof a.xxlen);
  memcpy(ls->xz2, &a.xz2, sizeof a.xz2);
  memcpy(ls->z3, &a.z3, sizeof a.z3);
  memcpy(ls->gx, &a.gx, sizeof a.gx);
  memcpy(ls->gy, &a.gy, sizeof a.gy);
  memcpy(ls->maxd, &a.maxd, sizeof a.maxd);
  // (whole numbers: exact as doubles)
  v4d n = __builtin_convertvector(a.n, v4d), nodata = __builtin_convertvector(a.nodata, v4d);
  memcpy(ls->n, &n, sizeof n);
  memcpy(ls->nodata, &nodata, sizeof nodata);
}

// the variants: no-data checks (0), clean (1) or quiet (2, an upright torus with nothing to
// store), each shape known when compiled
#define ROWS_VARIANT(name, attr, clean, shape)                                          \
  attr static void name(const tvLaneRow* u, tvLaneGroup* gr, int ngroups, int store,    \
                        tvLaneSums* ls, double* z0, double* z1, int64_t* flag) {        \
    for (int g = 0; g < ngroups; g++)                                                   \
      rows_body(u, &gr[g], clean == 2 ? 0 : store, clean, shape, &ls[g], z0, z1, flag); \
  }
#define ROWS_SET(p, attr)                                   \
  ROWS_VARIANT(p##_cylinder, attr, 0, SHAPE_CYLINDER)       \
  ROWS_VARIANT(p##_torus, attr, 0, SHAPE_TORUS)             \
  ROWS_VARIANT(p##_tilted, attr, 0, SHAPE_TILTED)           \
  ROWS_VARIANT(p##_clean_cylinder, attr, 1, SHAPE_CYLINDER) \
  ROWS_VARIANT(p##_clean_torus, attr, 1, SHAPE_TORUS)       \
  ROWS_VARIANT(p##_clean_tilted, attr, 1, SHAPE_TILTED)     \
  ROWS_VARIANT(p##_quiet, attr, 2, SHAPE_TORUS)

ROWS_SET(rows_base, )
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define TV_AVX2 1
ROWS_SET(rows_avx2, __attribute__((target("avx2"))))
#endif

/* An upright torus's lines that reach below zm, in the axle's coordinates p (from its
 * vertical plane) and q (along it): |q| < qmax and |p| < P(|q|), P(q) = sqrt(S(q)^2 - zm^2),
 * S(q) = Rm + sqrt(r^2 - q^2). S is concave and so is P (P P'' = S S'' - S'^2 zm^2 / P^2 < 0):
 * the shadow is convex and lies below each tangent, |p| + s |q| <= c with s = -P'(qt) and
 * c = P(qt) + s qt. With p = -ay dx + ax dy and q = ax dx + ay dy a tangent bounds a row's dx by
 * (c -+ del dy) / gam twice from below and twice from above: u->cut_* hold each sign's c, d and
 * -1 / g, so that (c + d dy) (-1 / g) bounds dx from below and (c - d dy) (-1 / g) from above,
 * negated (c = -1e300 where a tangent fails: no bound). */
static void tangent_cuts(tvLaneRow* u) {
  const double at[2] = {0.5, 0.85}; /* qt / qmax */
  for (int t = 0; t < 2; t++) {
    double qt = at[t] * u->qmax, s2 = u->r2 - qt * qt, S = u->Rm + sqrt(s2 > 0.0 ? s2 : 0.0);
    double P2 = S * S - u->zm * u->zm, P = sqrt(P2 > 0.0 ? P2 : 0.0);
    int ok = s2 > 0.0 && P2 > 0.0;
    double s = ok ? S * qt / (sqrt(s2) * P) : 0.0, c = P + s * qt + 1e-9; /* (1 nm wider) */
    for (int l = 0; l < 2; l++) {
      // p + sq s q <= c and its opposite: gam dx <= c - del dy and -gam dx <= c + del dy, one
      // bounding dx from above, the other from below
      double sq = l ? 1.0 : -1.0;
      double gam = -u->ay + sq * s * u->ax, del = u->ax + sq * s * u->ay;
      int use = ok && fabs(gam) > 1e-12;
      double g = gam > 0.0 ? gam : -gam, d = gam > 0.0 ? del : -del;
      u->cut_c[2 * t + l] = use ? c : -1e300;
      u->cut_d[2 * t + l] = use ? d : 0.0;
      u->cut_inv[2 * t + l] = use ? -1.0 / g : 1.0;
    }
  }
}

/* row q of u->k: x in every lane */
static void broadcast(tvLaneRow* u, int q, double x) {
  v4d v = {x, x, x, x};
  memcpy(u->k[q], &v, sizeof v);
}

void tv_lanes_setup(tvLaneRow* u) {
  broadcast(u, XB, u->xb);
  broadcast(u, CELL, u->cell);
  broadcast(u, CZ, u->cz);
  broadcast(u, AX, u->ax);
  broadcast(u, INV2H, u->inv2h);
  broadcast(u, R2, u->r2);
  broadcast(u, RM, u->Rm);
  broadcast(u, HOLE, u->hole);
  broadcast(u, BIGR2, u->R2);
  broadcast(u, HWIN, u->hwin);
  broadcast(u, HWOUT, u->hwout);
  // (the rest only a tilted torus reads)
  if (u->tilted) {
    const double rest[] = {u->Rx[0], u->Rx[1], u->Rx[2], u->d[0],  u->d[1],
                           u->d[2],  u->dd,    u->e,     u->inv_e, u->k4,
                           u->pc,    u->az,    u->zsafe, u->zlow,  u->zlow - 1e-6};
    _Static_assert(sizeof rest / sizeof rest[0] == NK - RX0, "every tilted constant");
    for (int q = RX0; q < NK; q++) broadcast(u, q, rest[q - RX0]);
  }
  if (u->cuts) tangent_cuts(u);
}

int tv_lanes_available(void) {
#ifdef TV_AVX2
  return __builtin_cpu_supports("avx2") ? 1 : 0;
#else
  return 0;
#endif
}

typedef void RowsFn(const tvLaneRow* u, tvLaneGroup* gr, int ngroups, int store, tvLaneSums* ls,
                    double* z0, double* z1, int64_t* flag);

void tv_lanes_rows(const tvLaneRow* u, tvLaneGroup* gr, int ngroups, int store, tvLaneSums* ls,
                   double* z0, double* z1, int64_t* flag) {
  int mode = u->quiet && !store ? 2 : u->clean ? 1 : 0;
  int shape = u->tilted ? SHAPE_TILTED : u->torus ? SHAPE_TORUS : SHAPE_CYLINDER;
  static RowsFn* const base[3][3] = {
      {rows_base_cylinder, rows_base_torus, rows_base_tilted},
      {rows_base_clean_cylinder, rows_base_clean_torus, rows_base_clean_tilted},
      {rows_base_quiet, rows_base_quiet, rows_base_quiet}};
  RowsFn* fn = base[mode][shape];
#ifdef TV_AVX2
  static RowsFn* const avx2[3][3] = {
      {rows_avx2_cylinder, rows_avx2_torus, rows_avx2_tilted},
      {rows_avx2_clean_cylinder, rows_avx2_clean_torus, rows_avx2_clean_tilted},
      {rows_avx2_quiet, rows_avx2_quiet, rows_avx2_quiet}};
  if (__builtin_cpu_supports("avx2")) fn = avx2[mode][shape];
#endif
  fn(u, gr, ngroups, store, ls, z0, z1, flag);
}

/* four vectors' sums, each ((x0 + x1) + x2) + x3 as hsum adds them, in the lanes of one */
LANE_INLINE v4d hsum4(v4d a, v4d b, v4d c, v4d d) {
  v4d ab0 = __builtin_shuffle(a, b, (v4l){0, 4, 2, 6}),
      ab1 = __builtin_shuffle(a, b, (v4l){1, 5, 3, 7});
  v4d cd0 = __builtin_shuffle(c, d, (v4l){0, 4, 2, 6}),
      cd1 = __builtin_shuffle(c, d, (v4l){1, 5, 3, 7});
  v4d x0 = __builtin_shuffle(ab0, cd0, (v4l){0, 1, 4, 5}),
      x2 = __builtin_shuffle(ab0, cd0, (v4l){2, 3, 6, 7});
  v4d x1 = __builtin_shuffle(ab1, cd1, (v4l){0, 1, 4, 5}),
      x3 = __builtin_shuffle(ab1, cd1, (v4l){2, 3, 6, 7});
  return ((x0 + x1) + x2) + x3;
}

/* x added to acc's four doubles from byte at (fields in a row) */
LANE_INLINE void acc_add4(tvAcc* acc, size_t at, v4d x) {
  char* p = (char*)acc + at;
  v4d y;
  memcpy(&y, p, sizeof y);
  y += x;
  memcpy(p, &y, sizeof y);
}

_Static_assert(offsetof(tvAcc, sz) == offsetof(tvAcc, v) + 3 * sizeof(double) &&
                   offsetof(tvAcc, sxy) == offsetof(tvAcc, sxx) + 3 * sizeof(double) &&
                   offsetof(tvAcc, gx) == offsetof(tvAcc, sxz) + 3 * sizeof(double) &&
                   offsetof(tvAcc, sxx) == offsetof(tvAcc, v) + 4 * sizeof(double) &&
                   offsetof(tvAcc, sxz) == offsetof(tvAcc, sxx) + 4 * sizeof(double),
               "the sums fold four fields at a time");

/* the fold four fields at a time: (v, sx, sy, sz), (sxx, syy, szz, sxy), (sxz, syz, area, gx),
 * each field's own operations in its lane */
LANE_INLINE void fold_body(const tvLaneSums* ls, double cA, tvAcc* acc) {
  double h = 0.5 * cA, third = cA / 3.0, spread = cA / 12.0; /* a cell's own moment */
  v4d s1 =
      hsum4(lanes_load(ls->len), lanes_load(ls->xlen), lanes_load(ls->ylen), lanes_load(ls->z2));
  v4d s2 = hsum4(lanes_load(ls->xxlen), lanes_load(ls->yylen), lanes_load(ls->z3),
                 lanes_load(ls->xylen));
  v4d s3 = hsum4(lanes_load(ls->xz2), lanes_load(ls->yz2), lanes_load(ls->n), lanes_load(ls->gx));
  v4d t1 = (v4d){cA, cA, cA, h} * s1;
  double v = t1[0];
  // (a zero added leaves a sum's bits: the second moments' spread in their lanes only)
  v4d t2 = (v4d){cA, cA, third, cA} * s2 + (v4d){spread * v, spread * v, 0.0, 0.0};
  v4d t3 = (v4d){h, h, cA, cA} * s3;
  acc_add4(acc, offsetof(tvAcc, v), t1);
  acc_add4(acc, offsetof(tvAcc, sxx), t2);
  acc_add4(acc, offsetof(tvAcc, sxz), t3);
  acc->gy += cA * hsum(lanes_load(ls->gy));
  acc->contact += (int64_t)s3[2];
  acc->nodata += (int64_t)hsum(lanes_load(ls->nodata));
  for (int q = 0; q < TV_LANES; q++)
    if (ls->maxd[q] > acc->maxd) acc->maxd = ls->maxd[q];
}

static void fold_base(const tvLaneSums* ls, double cA, tvAcc* acc) {
  fold_body(ls, cA, acc);
}

#ifdef TV_AVX2
__attribute__((target("avx2"))) static void fold_avx2(const tvLaneSums* ls, double cA, tvAcc* acc) {
  fold_body(ls, cA, acc);
}
#endif

void tv_lanes_fold(const tvLaneSums* ls, double cA, tvAcc* acc) {
#ifdef TV_AVX2
  if (__builtin_cpu_supports("avx2")) {
    fold_avx2(ls, cA, acc);
    return;
  }
#endif
  fold_base(ls, cA, acc);
}
