/* engine_slice.c: mesh wheels sliced along rows of cells.
 *
 * Each row of the footprint is cut by the vertical plane through its cell centres. The mesh
 * triangles that reach below the ground cut that plane in segments; the wheel's lower surface
 * along the row is piecewise linear, so the penetration of every cell along the row is
 * integrated exactly (in the rolling direction and in z), and only the direction across the
 * row takes the midpoint rule. Grousers thinner than a cell therefore count in full.
 *   solid mode: each segment adds +(h - z)+ where the surface faces down (an entry) and
 *     -(h - z)+ where it faces up (an exit): the divergence theorem along each vertical line.
 *   envelope mode: the lowest segment at each point is the wheel's surface; what lies above
 *     it is inside, whatever the mesh's shells and open edges.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "engine_internal.h"

/* per segment: u0, z0, u1, z1 (u0 < u1), the sign of its contribution, its slope dz/du */
#define SEG_STRIDE 6
#define SUBPLANES 2

/* envelope scratch per plane: up to 4 n + 8 pieces of PIECE doubles (u0, z0, u1, z1, slope) */
#define PIECE 5
#define ENV_PER_SEG (4 * PIECE)
#define ENV_PER_ROW (8 * PIECE)
/* per cell of a row: volume per unit width, penetrated length, lowest surface point, ground */
#define CELL_STRIDE 4

static double wrap(double a) {
  while (a >= TV_PI) a -= 2 * TV_PI;
  while (a < -TV_PI) a += 2 * TV_PI;
  return a;
}

/* lexicographic order of two points (u, w, z): a shared edge is then cut the same way, to the
 * bit, from both of its triangles */
static int before(const double* p, const double* q) {
  for (int k = 0; k < 3; k++) {
    if (p[k] < q[k]) return 1;
    if (p[k] > q[k]) return 0;
  }
  return 0;
}

/* an edge as u(W) = u0 + (W - w0) du, z(W) = z0 + (W - w0) dz, from its first endpoint */
typedef struct Edge {
  double u0, w0, z0, du, dz;
} Edge;

/* a face (triangle or flat convex quad) ready for slicing: its vertices' w in ascending order;
 * a plane between two consecutive ones (slab q) cuts the edges edge[cut[q][0]], edge[cut[q][1]] */
typedef struct tvSliceFace {
  double w[4];
  int32_t nslab; /* vertices - 1 */
  uint8_t cut[3][2];
  double zmin;
  double sign; /* +1 facing down (an entry), -1 facing up */
  Edge edge[4];
} tvSliceFace;

static Edge edge_of(const double* p, const double* q) {
  if (before(q, p)) {
    const double* t = p;
    p = q;
    q = t;
  }
  Edge e;
  e.u0 = p[0];
  e.w0 = p[1];
  e.z0 = p[2];
  double dw = q[1] - p[1];
  e.du = dw != 0 ? (q[0] - p[0]) / dw : 0;
  e.dz = dw != 0 ? (q[2] - p[2]) / dw : 0;
  return e;
}

static int32_t ifloor(double x) {
  int32_t k = (int32_t)x;
  return (double)k > x ? k - 1 : k;
}

/* the vertices of a face ordered by w (ties lexicographically) */
static void order_by_w(const double (*P)[3], int n, int* ord) {
  for (int i = 0; i < n; i++) ord[i] = i;
  for (int i = 1; i < n; i++)
    for (int j = i; j > 0; j--) {
      const double *a = P[ord[j - 1]], *b = P[ord[j]];
      if (!(a[1] > b[1] || (a[1] == b[1] && before(b, a)))) break;
      int t = ord[j - 1];
      ord[j - 1] = ord[j];
      ord[j] = t;
    }
}

/* a face's slabs: between consecutive vertex w the two edges (around the face) that span it;
 * a convex face has exactly two (an empty slab is never cut) */
static void face_slabs(const double (*P)[3], int n, tvSliceFace* F) {
  int ord[4];
  order_by_w(P, n, ord);
  for (int v = 0; v < n; v++) F->w[v] = P[ord[v]][1];
  F->nslab = n - 1;
  for (int e = 0; e < n; e++) F->edge[e] = edge_of(P[e], P[(e + 1) % n]);
  for (int q = 0; q < n - 1; q++) {
    int found = 0;
    F->cut[q][0] = F->cut[q][1] = 0;
    for (int e = 0; e < n && found < 2; e++) {
      double a = P[e][1], b = P[(e + 1) % n][1];
      double lo = a < b ? a : b, hi = a < b ? b : a;
      if (hi > lo && lo <= F->w[q] && hi >= F->w[q + 1]) F->cut[q][found++] = (uint8_t)e;
    }
  }
}

int tv_slice_prepare(const tvTerrain* t, const tvWheel* w, tvFrame* f, tvContactScratch* s,
                     int* along_x, int32_t* nrows, int workers, tvError* err) {
  tvMeshView mv;
  tv_wheel_mesh_view(w, &mv);
  const tvGrid* g = tv_terrain_grid(t);
  const double* R = f->R;
  // rows run along the world axis closest to the wheel's heading
  *along_x = fabs(R[0]) >= fabs(R[3]);
  int ax = *along_x;
  int32_t r0 = ax ? f->j0 : f->i0, r1 = ax ? f->j1 : f->i1;
  *nrows = r1 - r0 + 1;
  double zcut = tv_terrain_max_over(t, f->i0, f->j0, f->i1, f->j1) - f->c[2];

  // the sector of angles about the axle that can reach below zcut
  const double* d = f->d;
  double m = sqrt(d[0] * d[0] + d[2] * d[2]);
  double phid = atan2(-d[0], d[2]);
  double window = 2 * TV_PI;
  if (m > 1e-9) {
    double kappa = (-zcut - f->halfw * fabs(d[1])) / (f->rout * m);
    if (kappa >= 1.0)
      window = -1.0;
    else if (kappa > -1.0)
      window = acos(kappa) + mv.bin_halfspan + 2 * TV_PI / mv.nbins;
  }
  // candidate triangles: the bins of that sector, and the wide ones
  size_t need = (size_t)mv.nfaces;
  if (tv_grow((void**)&s->cand, &s->cand_cap, need, sizeof(uint32_t)))
    return tv_error_set(err, TV_ERR_NOMEM, "contact: cannot grow mesh scratch");
  size_t nc = 0;
  if (window >= TV_PI) {
    for (uint32_t k = 0; k < mv.nfaces; k++) s->cand[nc++] = k;
  } else if (window > 0) {
    int32_t nb = (int32_t)mv.nbins;
    double bw = 2 * TV_PI / nb;
    int32_t b0 = (int32_t)floor((wrap(phid - window) + TV_PI) / bw);
    int32_t span = (int32_t)ceil(2 * window / bw) + 1;
    if (span > nb) span = nb;
    for (int32_t q = 0; q < span; q++) {
      int32_t b = ((b0 + q) % nb + nb) % nb;
      for (uint32_t k = mv.bin_start[b]; k < mv.bin_start[b + 1]; k++)
        s->cand[nc++] = mv.bin_faces[k];
    }
    for (uint32_t k = 0; k < mv.nwide; k++) s->cand[nc++] = mv.wide_faces[k];
  }
  if (tv_grow((void**)&s->face, &s->face_cap, nc ? nc : 1, sizeof(tvSliceFace)))
    return tv_error_set(err, TV_ERR_NOMEM, "contact: cannot grow mesh scratch");

  // transform the candidates and keep those reaching below zcut
  double wbase = (ax ? g->y0 - f->c[1] : g->x0 - f->c[0]) + 0.5 * g->cell;
  size_t nt = 0;
  double wlo = INFINITY, whi = -INFINITY;
  for (size_t k = 0; k < nc; k++) {
    const uint32_t* fv = mv.faces + 4 * (size_t)s->cand[k];
    int n = fv[3] == TV_MESH_NO_VERTEX ? 3 : 4;
    // each vertex is transformed by the same arithmetic wherever it appears, so faces sharing
    // it see the same bits
    double P[4][3];
    for (int v = 0; v < n; v++) {
      const double* p = mv.verts + 3 * (size_t)fv[v];
      double x = R[0] * p[0] + R[1] * p[1] + R[2] * p[2];
      double y = R[3] * p[0] + R[4] * p[1] + R[5] * p[2];
      P[v][0] = ax ? x : y; /* u: along the row */
      P[v][1] = ax ? y : x; /* w: across */
      P[v][2] = R[6] * p[0] + R[7] * p[1] + R[8] * p[2];
    }
    double zmin = P[0][2], wmin = P[0][1], wmax = P[0][1];
    for (int v = 1; v < n; v++) {
      zmin = fmin(zmin, P[v][2]);
      wmin = fmin(wmin, P[v][1]);
      wmax = fmax(wmax, P[v][1]);
    }
    if (zmin >= zcut) continue;
    // which way the face looks decides entry or exit (solid mode); swapping u and w mirrors
    double nz = 0.0;
    for (int v = 1; v + 1 < n; v++)
      nz += (P[v][0] - P[0][0]) * (P[v + 1][1] - P[0][1]) -
            (P[v][1] - P[0][1]) * (P[v + 1][0] - P[0][0]);
    if (!ax) nz = -nz;
    if (nz == 0.0) continue; /* vertical: no extent along any column */
    if (wmin < wlo) wlo = wmin;
    if (wmax > whi) whi = wmax;
    tvSliceFace* F = &s->face[nt++];
    face_slabs((const double(*)[3])P, n, F);
    F->zmin = zmin;
    F->sign = nz < 0 ? 1.0 : -1.0;
  }
  s->nface = nt;
  // planes: one through each row's centre, and SUBPLANES across the part of a row the wheel
  // covers where its side ends inside the row (a flat end between two row centres would
  // otherwise be taken at the midpoint; beyond it there is nothing to integrate)
  size_t maxp = (size_t)*nrows + 2 * SUBPLANES + 1;
  if (tv_grow((void**)&s->plane_start, &s->plane_start_cap, (size_t)*nrows + 1, sizeof(int32_t)) ||
      tv_grow((void**)&s->plane_w, &s->plane_w_cap, maxp, sizeof(double)) ||
      tv_grow((void**)&s->row_share, &s->row_share_cap, (size_t)*nrows, sizeof(double)))
    return tv_error_set(err, TV_ERR_NOMEM, "contact: cannot grow mesh scratch");
  int32_t np = 0;
  for (int32_t r = 0; r < *nrows; r++) {
    double W = wbase + (double)(r + r0) * g->cell;
    double lo = W - 0.5 * g->cell, hi = W + 0.5 * g->cell;
    // (a side within rounding of a row's edge, as a wheel side on a row boundary, is on it: a
    // sliver of it would give columns of nanometres that count as contact)
    double eps = 1e-6 * g->cell;
    int split = (wlo > lo + eps && wlo < hi - eps) || (whi > lo + eps && whi < hi - eps);
    s->plane_start[r] = np;
    if (split) {
      double a = wlo > lo ? wlo : lo, b = whi < hi ? whi : hi;
      for (int q = 0; q < SUBPLANES; q++) s->plane_w[np++] = a + (q + 0.5) * (b - a) / SUBPLANES;
      s->row_share[r] = (b - a) / (SUBPLANES * g->cell);
    } else {
      s->plane_w[np++] = W;
      s->row_share[r] = 1.0;
    }
  }
  s->plane_start[*nrows] = np;
  s->nplanes = np;
  // per-cell sums for every row; segments and envelope pieces of one plane per worker
  int32_t row_len = ax ? f->i1 - f->i0 + 1 : f->j1 - f->j0 + 1;
  size_t cells = (size_t)*nrows * (size_t)row_len;
  size_t per_worker = SEG_STRIDE * (nt ? nt : 1);
  size_t env_per_worker = ENV_PER_SEG * nt + ENV_PER_ROW;
  s->seg_stride = per_worker;
  s->env_stride = env_per_worker;
  if (tv_grow((void**)&s->cellbuf, &s->cellbuf_cap, CELL_STRIDE * cells, sizeof(double)) ||
      tv_grow((void**)&s->seg, &s->seg_cap, per_worker * (size_t)workers, sizeof(double)) ||
      tv_grow((void**)&s->env, &s->env_cap, env_per_worker * (size_t)workers, sizeof(double)))
    return tv_error_set(err, TV_ERR_NOMEM, "contact: cannot grow slice scratch");
  return TV_OK;
}

/* the segments in which plane W cuts the prepared triangles, in their order; those wholly at or
 * above the row's highest ground zcut are left out (nothing of them is below any cell's ground,
 * and in envelope mode what lies above them is higher still) */
static int32_t cut_plane(const tvContactScratch* s, double W, double zcut, double* seg) {
  int32_t n = 0;
  for (size_t k = 0; k < s->nface; k++) {
    const tvSliceFace* F = &s->face[k];
    if (!(W > F->w[0] && W <= F->w[F->nslab]) || F->zmin >= zcut) continue;
    int32_t q = 0;
    while (q + 1 < F->nslab && W > F->w[q + 1]) q++;
    const Edge* ea = &F->edge[F->cut[q][0]];
    const Edge* eb = &F->edge[F->cut[q][1]];
    double ua = ea->u0 + (W - ea->w0) * ea->du, za = ea->z0 + (W - ea->w0) * ea->dz;
    double ub = eb->u0 + (W - eb->w0) * eb->du, zb = eb->z0 + (W - eb->w0) * eb->dz;
    if (ua == ub || (za >= zcut && zb >= zcut)) continue;
    double* sg = seg + SEG_STRIDE * (size_t)n++;
    if (ua < ub) {
      sg[0] = ua;
      sg[1] = za;
      sg[2] = ub;
      sg[3] = zb;
    } else {
      sg[0] = ub;
      sg[1] = zb;
      sg[2] = ua;
      sg[3] = za;
    }
    sg[4] = F->sign;
    sg[5] = (sg[3] - sg[1]) / (sg[2] - sg[0]);
  }
  return n;
}

/* row sums per unit width: volume, u, u^2 moments, z moment, z^2 moment, u z moment */
enum { M_V, M_U, M_UU, M_Z, M_ZZ, M_UZ, M_N };

/* per cell: volume per unit width, penetrated length, lowest surface point, ground height
 * relative to the centre (NaN where unknown) */
enum { C_V, C_LEN, C_ZLOW, C_H };

/* integrals over [p, q] of a linear f (fp at p, fq at q) times 1, u and u^2, and of f^2, f^3
 * and u f^2: the two-point Gauss rule, exact for these cubics */
typedef struct LinMoments {
  double f, uf, uuf, ff, fff, uff;
} LinMoments;

static inline LinMoments linear_moments(double p, double q, double fp, double fq) {
  const double g = 0.28867513459481287; /* half of 1 / sqrt(3): the nodes from the middle */
  double hw = 0.5 * (q - p), um = 0.5 * (p + q), fm = 0.5 * (fp + fq);
  double du = (q - p) * g, df = (fq - fp) * g;
  double u1 = um - du, u2 = um + du, f1 = fm - df, f2 = fm + df;
  double ff1 = f1 * f1, ff2 = f2 * f2;
  LinMoments m;
  m.f = (q - p) * fm;
  m.uf = hw * (u1 * f1 + u2 * f2);
  m.uuf = hw * (u1 * u1 * f1 + u2 * u2 * f2);
  m.ff = hw * (ff1 + ff2);
  m.fff = hw * (ff1 * f1 + ff2 * f2);
  m.uff = hw * (u1 * ff1 + u2 * ff2);
  return m;
}

/* a plane's sums while its stretches are integrated: the ground part of the submerged cells,
 * unscaled (w h L, w h (q^2 - p^2), w h (q^3 - p^3), w h^2 L, w h^3 L, w h^2 (q^2 - p^2) over
 * each cell's part [p, q]), and the rest (surface parts, clipped cells) as the moments are */
typedef struct PlaneSums {
  double g[M_N];
  double m[M_N];
} PlaneSums;

/* the moments of a plane from its sums */
static void plane_moments(const PlaneSums* ps, double* mom) {
  mom[M_V] = ps->g[M_V] + ps->m[M_V];
  mom[M_U] = 0.5 * ps->g[M_U] + ps->m[M_U];
  mom[M_UU] = (1.0 / 3.0) * ps->g[M_UU] + ps->m[M_UU];
  mom[M_Z] = 0.5 * ps->g[M_Z] + ps->m[M_Z];
  mom[M_ZZ] = (1.0 / 3.0) * ps->g[M_ZZ] + ps->m[M_ZZ];
  mom[M_UZ] = 0.25 * ps->g[M_UZ] + ps->m[M_UZ];
}

/* exact integrals over [p, q] of a linear surface z, from zp to zq, under a ground at h that
 * it crosses: only the part below the ground counts (the depth d = h - z is linear too) */
static void clipped(double p, double q, double zp, double zq, double h, double wt, double frac,
                    double* cv, double* mom) {
  double dp = h - zp, dq = h - zq;
  if (dp <= 0 && dq <= 0) return;
  if (dp < 0 || dq < 0) {
    double x = p + (q - p) * dp / (dp - dq);
    if (dp < 0) {
      p = x;
      dp = 0;
    } else {
      q = x;
      dq = 0;
    }
  }
  double L = q - p;
  if (!(L > 0)) return;
  LinMoments d = linear_moments(p, q, dp, dq);
  cv[C_V] += wt * d.f;
  cv[C_LEN] += wt > 0 ? L * frac : 0.0;
  mom[M_V] += wt * d.f;
  mom[M_U] += wt * d.uf;
  mom[M_UU] += wt * d.uuf;
  mom[M_Z] += wt * (h * d.f - 0.5 * d.ff); /* integral of (h^2 - z^2) / 2 */
  mom[M_ZZ] += wt * (h * h * d.f - h * d.ff + d.fff * (1.0 / 3.0)); /* of (h^3 - z^3) / 3 */
  mom[M_UZ] += wt * (h * d.uf - 0.5 * d.uff);
}

typedef struct RowCtx {
  int32_t len;  /* cells along the row */
  double ubase; /* u of the lower edge of the row's first cell, relative to the centre */
  double uend;  /* u of the upper edge of its last cell */
  double cell, inv_cell;
  double frac;   /* the share of the row's width of the plane being added */
  double* cells; /* CELL_STRIDE per cell */
} RowCtx;

/* the edge between cells k - 1 and k: one expression, so neighbours agree to the bit */
static inline double cell_edge(const RowCtx* c, int32_t k) {
  return c->ubase + (double)k * c->cell;
}

/* integrate the linear stretch z = z0 + s (u - u0), u0 <= u <= u1, over the row's cells with
 * weight wt (the plane's share, negative for an exit in solid mode). Where it lies wholly below
 * a cell's ground, the cell gets h - z and the plane's moments split into a ground part (per
 * cell, polynomial in the part's bounds) and a surface part integrated once over each submerged
 * run. The search for the first cell starts at k (stretches come in order along the envelope);
 * returns the cell where the stretch ends. */
static int32_t add_stretch(const RowCtx* c, PlaneSums* ps, int32_t k, double u0, double z0,
                           double u1, double s, double wt) {
  double p = u0 > c->ubase ? u0 : c->ubase, end = u1 < c->uend ? u1 : c->uend;
  if (!(end > p)) return k;
  if (!(p >= cell_edge(c, k) && p < cell_edge(c, k + 1))) {
    k = ifloor((p - c->ubase) * c->inv_cell);
    if (k < 0) k = 0;
    if (k > c->len - 1) k = c->len - 1;
    while (k > 0 && cell_edge(c, k) > p) k--;
    while (k + 1 < c->len && cell_edge(c, k + 1) <= p) k++;
  }
  double zp = z0 + s * (p - u0), p2 = p * p, p3 = p2 * p;
  // ground parts (h L, h (q^2 - p^2), ...) and surface integrals (of z, u z, u^2 z, z^2, z^3,
  // u z^2) of the submerged cells, unweighted
  double gv = 0, gu = 0, guu = 0, gz = 0, gzz = 0, guz = 0;
  double sv = 0, su = 0, suu = 0, sz = 0, szz = 0, suz = 0;
  double rp = 0, rzp = 0;
  int run = 0;
  for (;;) {
    double e = cell_edge(c, k + 1);
    double q = end < e ? end : e;
    double zq = z0 + s * (q - u0), q2 = q * q, q3 = q2 * q;
    double* cv = c->cells + CELL_STRIDE * (size_t)k;
    double h = cv[C_H];
    int sub = 0;
    if (h == h && q > p) {
      double zl = zp < zq ? zp : zq;
      if (zl < h && zl < cv[C_ZLOW]) cv[C_ZLOW] = zl;
      sub = zp <= h && zq <= h;
      if (sub) {
        double L = q - p, hh = h * h, d2 = q2 - p2;
        cv[C_V] += wt * L * (h - 0.5 * (zp + zq));
        if (wt > 0) cv[C_LEN] += L * c->frac;
        gv += h * L;
        gu += h * d2;
        guu += h * (q3 - p3);
        gz += hh * L;
        gzz += hh * h * L;
        guz += hh * d2;
        if (!run) {
          rp = p;
          rzp = zp;
          run = 1;
        }
      } else if (zl < h) {
        clipped(p, q, zp, zq, h, wt, c->frac, cv, ps->m);
      }
    } else if (h == h) {
      sub = run; /* an empty part does not end a run */
    }
    // a submerged run ends (at p) where the stretch leaves the ground or the known cells, or
    // at the stretch's end (at q): its surface part over [rp, p or q]
    int last = q >= end;
    if (run && (!sub || last)) {
      double b = sub ? q : p, zb = sub ? zq : zp;
      LinMoments z = linear_moments(rp, b, rzp, zb);
      sv += z.f;
      su += z.uf;
      suu += z.uuf;
      sz += z.ff;
      szz += z.fff;
      suz += z.uff;
      run = 0;
    }
    if (last) break;
    k++;
    p = q;
    zp = zq;
    p2 = q2;
    p3 = q3;
  }
  double* g = ps->g;
  double* m = ps->m;
  g[M_V] += wt * gv;
  g[M_U] += wt * gu;
  g[M_UU] += wt * guu;
  g[M_Z] += wt * gz;
  g[M_ZZ] += wt * gzz;
  g[M_UZ] += wt * guz;
  m[M_V] -= wt * sv;
  m[M_U] -= wt * su;
  m[M_UU] -= wt * suu;
  m[M_Z] -= 0.5 * wt * sz;
  m[M_ZZ] -= (1.0 / 3.0) * wt * szz;
  m[M_UZ] -= 0.5 * wt * suz;
  return k;
}

/* sort segments by their start (insertion: they arrive nearly sorted by angle) */
static void sort_segments(double* seg, int32_t n) {
  for (int32_t i = 1; i < n; i++) {
    double x[SEG_STRIDE];
    memcpy(x, seg + SEG_STRIDE * i, sizeof x);
    int32_t j = i - 1;
    while (j >= 0 && seg[SEG_STRIDE * j] > x[0]) {
      memcpy(seg + SEG_STRIDE * (j + 1), seg + SEG_STRIDE * j, sizeof x);
      j--;
    }
    memcpy(seg + SEG_STRIDE * (j + 1), x, sizeof x);
  }
}

#define MAX_LOCAL 16

/* lower envelope of a few pieces by their breakpoints, appended to out */
static int32_t envelope_local(const double* pc, int32_t n, double* out, int32_t nout,
                              int32_t max_out) {
  double bp[2 * MAX_LOCAL];
  int32_t nb = 0;
  for (int32_t k = 0; k < n; k++) {
    bp[nb++] = pc[PIECE * k];
    bp[nb++] = pc[PIECE * k + 2];
  }
  for (int32_t i = 1; i < nb; i++) {
    double x = bp[i];
    int32_t j = i - 1;
    while (j >= 0 && bp[j] > x) {
      bp[j + 1] = bp[j];
      j--;
    }
    bp[j + 1] = x;
  }
  for (int32_t e = 0; e + 1 < nb; e++) {
    double a = bp[e], b = bp[e + 1];
    if (!(b > a)) continue;
    // follow the lowest piece covering [a, b], switching where another dips below it
    double x = a;
    for (int guard = 0; x < b && guard <= n; guard++) {
      int32_t best = -1;
      double bz = INFINITY, bs = 0;
      for (int32_t k = 0; k < n; k++) {
        const double* q = pc + PIECE * k;
        if (q[0] > a || q[2] < b) continue;
        double zx = q[1] + q[4] * (x - q[0]);
        if (zx < bz || (zx == bz && q[4] < bs)) {
          bz = zx;
          bs = q[4];
          best = k;
        }
      }
      if (best < 0) break;
      double xn = b;
      for (int32_t k = 0; k < n; k++) {
        const double* q = pc + PIECE * k;
        if (k == best || q[0] > a || q[2] < b || q[4] >= bs) continue;
        double xc = x + (q[1] + q[4] * (x - q[0]) - bz) / (bs - q[4]);
        if (xc > x && xc < xn) xn = xc;
      }
      if (nout >= max_out) return nout;
      double* o = out + PIECE * nout++;
      o[0] = x;
      o[1] = bz;
      o[2] = xn;
      o[3] = bz + bs * (xn - x);
      o[4] = bs;
      x = xn;
    }
  }
  return nout;
}

/* a line z(u) = z0 + s (u - u0) of the envelope: (u0, z0, s) */
static double line_at(const double* L, double u) {
  return L[1] + L[2] * (u - L[0]);
}

/* append the piece of line L over [a, b] to the envelope, continuing the last piece when that
 * one is the same line */
static int32_t emit(double* env, int32_t ne, const double* L, const double** last_line, double a,
                    double b) {
  if (!(b > a)) return ne;
  if (ne > 0 && *last_line == L && env[PIECE * (ne - 1) + 2] == a) {
    double* o = env + PIECE * (ne - 1);
    o[2] = b;
    o[3] = line_at(L, b);
    return ne;
  }
  double* o = env + PIECE * ne;
  o[0] = a;
  o[1] = line_at(L, a);
  o[2] = b;
  o[3] = line_at(L, b);
  o[4] = L[2];
  *last_line = L;
  return ne + 1;
}

/* the common merge: a segment overlapping only the envelope's last piece, which starts no later
 * than it. Two lines cross at most once, so the stretch is the piece, the segment, or one then
 * the other; before the segment the piece, after the shorter one the longer. */
static int32_t merge_last(double* env, int32_t ne, const double* sg) {
  const double* pc = env + PIECE * (ne - 1);
  double P[3] = {pc[0], pc[1], pc[4]}, S[3] = {sg[0], sg[1], sg[5]};
  double p1 = pc[2], a = sg[0], b = sg[2], x1 = p1 < b ? p1 : b;
  const double* last = NULL;
  ne--;
  ne = emit(env, ne, P, &last, P[0], a);
  double d0 = line_at(S, a) - line_at(P, a), d1 = line_at(S, x1) - line_at(P, x1);
  if (d0 >= 0 && d1 >= 0) {
    ne = emit(env, ne, P, &last, a, x1);
  } else if (d0 <= 0 && d1 <= 0) {
    ne = emit(env, ne, S, &last, a, x1);
  } else {
    double xc = a + (x1 - a) * (d0 / (d0 - d1));
    ne = emit(env, ne, d0 < 0 ? S : P, &last, a, xc);
    ne = emit(env, ne, d0 < 0 ? P : S, &last, xc, x1);
  }
  if (p1 > b)
    ne = emit(env, ne, P, &last, b, p1);
  else
    ne = emit(env, ne, S, &last, p1, b);
  return ne;
}

/* lower envelope of the row's segments (sorted by start), built left to right: a segment that
 * starts past the envelope's end is appended; one that overlaps it is merged with the few
 * envelope pieces it overlaps */
static int32_t envelope(const double* seg, int32_t n, double* env, int32_t max_pieces) {
  int32_t ne = 0;
  double end = -INFINITY;
  for (int32_t k = 0; k < n; k++) {
    const double* sg = seg + SEG_STRIDE * k;
    if (sg[0] >= end) {
      if (ne >= max_pieces) return ne;
      double* o = env + PIECE * ne++;
      o[0] = sg[0];
      o[1] = sg[1];
      o[2] = sg[2];
      o[3] = sg[3];
      o[4] = sg[5];
      end = sg[2];
      continue;
    }
    // one piece overlapped (the rule): its two lines directly
    const double* lastp = env + PIECE * (ne - 1);
    if ((ne == 1 || env[PIECE * (ne - 2) + 2] <= sg[0]) && lastp[0] <= sg[0]) {
      if (ne + 3 > max_pieces) return ne;
      ne = merge_last(env, ne, sg);
      if (sg[2] > end) end = sg[2];
      continue;
    }
    // else pop the pieces that end after this segment starts, then rebuild that stretch
    double local[PIECE * MAX_LOCAL];
    int32_t nl = 0;
    while (ne > 0 && env[PIECE * (ne - 1) + 2] > sg[0] && nl < MAX_LOCAL - 1) {
      ne--;
      memcpy(local + PIECE * nl++, env + PIECE * ne, PIECE * sizeof(double));
    }
    double* o = local + PIECE * nl++;
    o[0] = sg[0];
    o[1] = sg[1];
    o[2] = sg[2];
    o[3] = sg[3];
    o[4] = sg[5];
    ne = envelope_local(local, nl, env, ne, max_pieces);
    if (sg[2] > end) end = sg[2];
  }
  return ne;
}

void tv_slice_row(const tvTerrain* t, const tvFrame* f, tvContactScratch* s, int along_x, int32_t r,
                  tvMeshMode mode, int worker) {
  const tvGrid* g = tv_terrain_grid(t);
  const float* h = tv_terrain_heights_const(t);
  tvAcc* a = &s->acc[r];
  RowCtx c;
  memset(&c, 0, sizeof c);
  c.cell = g->cell;
  c.inv_cell = 1.0 / g->cell;
  int32_t across = along_x ? f->j0 + r : f->i0 + r;
  int32_t k0 = along_x ? f->i0 : f->j0;
  c.len = along_x ? f->i1 - f->i0 + 1 : f->j1 - f->j0 + 1;
  c.ubase = (along_x ? g->x0 - f->c[0] : g->y0 - f->c[1]) + (double)k0 * g->cell;
  c.uend = cell_edge(&c, c.len);
  // heights along the row: a base pointer and a stride
  const float* hrow = along_x ? h + (size_t)across * (size_t)g->nx : h + (size_t)across;
  size_t hstride = along_x ? 1 : (size_t)g->nx;
  c.cells = s->cellbuf + CELL_STRIDE * (size_t)r * (size_t)c.len;
  a->visited += c.len;
  // the row's cells: empty sums and the ground (relative to the centre); zcut, the row's
  // highest ground
  double zcut = -INFINITY;
  for (int32_t k = 0; k < c.len; k++) {
    double* cv = c.cells + CELL_STRIDE * (size_t)k;
    float hz = hrow[(size_t)(k0 + k) * hstride];
    cv[C_V] = cv[C_LEN] = 0.0;
    cv[C_ZLOW] = INFINITY;
    cv[C_H] = (double)hz - f->c[2];
    if (hz != hz)
      a->nodata++;
    else if (cv[C_H] > zcut)
      zcut = cv[C_H];
  }
  double wc = g->cell;
  int32_t p0 = s->plane_start[r], p1 = s->plane_start[r + 1];
  // each plane stands for its share of the row's width: cell sums stay per unit of row width
  double frac = s->row_share[r];
  c.frac = frac;
  double* seg = s->seg + s->seg_stride * (size_t)worker;
  for (int32_t q = p0; q < p1; q++) {
    int32_t n = cut_plane(s, s->plane_w[q], zcut, seg);
    if (n == 0) continue;
    PlaneSums ps;
    memset(&ps, 0, sizeof ps);
    if (mode == TV_MESH_SOLID) {
      int32_t k = 0;
      for (int32_t j = 0; j < n; j++) {
        const double* sg = seg + SEG_STRIDE * j;
        k = add_stretch(&c, &ps, k, sg[0], sg[1], sg[2], sg[5], sg[4] * frac);
      }
    } else {
      double* env = s->env + s->env_stride * (size_t)worker;
      int32_t max_pieces = 4 * n + 8;
      sort_segments(seg, n);
      int32_t ne = envelope(seg, n, env, max_pieces);
      // pieces that continue one another on one line (a planar quad's two triangles) merge
      int32_t m = 0;
      for (int32_t k = 0; k < ne; k++) {
        const double* pc = env + PIECE * k;
        if (!(pc[2] > pc[0])) continue;
        if (m > 0) {
          double* last = env + PIECE * (m - 1);
          if (last[2] == pc[0] && last[3] == pc[1] &&
              fabs(last[4] - pc[4]) <= 1e-12 * (1.0 + fabs(last[4]))) {
            last[2] = pc[2];
            last[3] = pc[3];
            continue;
          }
        }
        if (m != k) memcpy(env + PIECE * m, pc, PIECE * sizeof(double));
        m++;
      }
      int32_t k = 0;
      for (int32_t j = 0; j < m; j++) {
        const double* pc = env + PIECE * j;
        k = add_stretch(&c, &ps, k, pc[0], pc[1], pc[2], pc[4], frac);
      }
    }
    double mom[M_N];
    plane_moments(&ps, mom);
    // the plane's sums (per unit width, times its share) times the row's width, mapped back
    // onto x and y
    double wr = s->plane_w[q], wq = wc * frac;
    double V = wc * mom[M_V], U1 = wc * mom[M_U], U2 = wc * mom[M_UU], Z1 = wc * mom[M_Z];
    double Z2 = wc * mom[M_ZZ], UZ = wc * mom[M_UZ];
    double W1 = wr * V, W2 = (wr * wr + wq * wq / 12.0) * V, UW = wr * U1, WZ = wr * Z1;
    a->v += V;
    a->sz += Z1;
    a->szz += Z2;
    if (along_x) {
      a->sx += U1;
      a->sy += W1;
      a->sxx += U2;
      a->syy += W2;
      a->sxz += UZ;
      a->syz += WZ;
    } else {
      a->sx += W1;
      a->sy += U1;
      a->sxx += W2;
      a->syy += U2;
      a->sxz += WZ;
      a->syz += UZ;
    }
    a->sxy += UW;
  }
  // per cell: contact, area, normal, depth, hypervolume and the column record; the
  // hypervolume takes each cell's mean depth at the cell's centre
  double wmid = (along_x ? g->y0 - f->c[1] : g->x0 - f->c[0]) + ((double)across + 0.5) * g->cell;
  for (int32_t k = 0; k < c.len; k++) {
    const double* cv = c.cells + CELL_STRIDE * (size_t)k;
    if (!(cv[C_V] > 1e-15 * g->cell)) continue;
    int32_t idx = k0 + k;
    int32_t i = along_x ? idx : across, j = along_x ? across : idx;
    double hr = cv[C_H];
    a->contact++;
    double len = cv[C_LEN] < g->cell ? cv[C_LEN] : g->cell;
    a->area += len * wc;
    double gx, gy;
    tv_gradient_fast(h, g, i, j, &gx, &gy);
    a->gx += gx * len * wc;
    a->gy += gy * len * wc;
    if (hr - cv[C_ZLOW] > a->maxd) a->maxd = hr - cv[C_ZLOW];
    double depth = cv[C_V] / g->cell; /* mean over the cell */
    if (f->exponent > 0.0) {
      double p = (f->exponent == 1.0 ? depth : pow(depth, f->exponent)) * g->cell * wc;
      double uc = c.ubase + ((double)k + 0.5) * g->cell;
      a->hv += p;
      a->hx += (along_x ? uc : wmid) * p;
      a->hy += (along_x ? wmid : uc) * p;
      a->hz += (hr - 0.5 * depth) * p;
    }
    if (f->want_columns) {
      tvContactColumn* col = s->cols + (size_t)r * (size_t)c.len + (size_t)s->col_count[r]++;
      col->i = i;
      col->j = j;
      col->depth = (float)depth;
      col->z_low = (float)(f->c[2] + cv[C_ZLOW]);
      col->area = (float)(len * wc);
    }
  }
}
