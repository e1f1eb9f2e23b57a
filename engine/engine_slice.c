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
 *     it is inside, whatever the mesh's shells and open edges. A cell wholly below its ground
 *     (most of the patch) takes its depth from prefix integrals of that surface at its edges,
 *     a run of such cells its moments from prefix moments (add_envelope); the cells at the rim
 *     go part by part, as every cell does in solid mode and in the tests' reference.
 */
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "engine_internal.h"

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define TV_SLICE_AVX2 1
#include <immintrin.h>
#endif

/* per segment: u0, z0, u1, z1 (u0 < u1), the sign of its contribution, its slope dz/du */
#define SEG_STRIDE 6
#define SUBPLANES 2

/* an envelope's prepared sums, per piece boundary j (the start of piece j; j = n its end): the
 * piece's ends, slope and half slope, its z at its start, its z at its ends less the profile's
 * lowest z, whether the next piece starts where it ends (1 or 0) and then the lower and the higher
 * of its z there and the next one's, the integral of z less the lowest z over the pieces before
 * j, and the prefix moments over them: the length and the integrals of u, u^2, z, u z, u^2 z,
 * z^2, z^3, u z^2 */
enum {
  R_U0,
  R_U1,
  R_SL,
  R_HSL,
  R_Z0,
  R_ZR0,
  R_ZR1,
  R_TIGHT,
  R_JMIN,
  R_JMAX,
  R_S,
  P_L,
  P_U,
  P_UU,
  P_Z,
  P_UZ,
  P_UUZ,
  P_ZZ,
  P_ZZZ,
  P_UZZ,
  R_N
};

/* envelope scratch per plane: up to 4 n + 8 pieces of PIECE doubles (u0, z0, u1, z1, slope),
 * then their sums (R_N doubles per piece boundary) */
#define PIECE 5
#define ENV_PER_SEG (4 * (PIECE + R_N))
#define ENV_PER_ROW (8 * (PIECE + R_N) + R_N)
/* per cell of a row: volume, penetrated length, lowest surface point, ground */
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
  double ukey; /* the middle of its extent along the rows: faces are kept in this order */
  /* the lowest zmin of this face and all before it, of this one and all after it */
  double zmin_before, zmin_after;
  int32_t ra, rb; /* the rows whose planes it may meet */
  /* a tread face extruded along the axle: the planes in (alo, ahi) cut both of its edges along
   * the axle, so each in the same segment, shifted */
  int32_t prism;
  double alo, ahi;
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
static void order_by_w(const double* const* P, int n, int* ord) {
  ord[0] = 0;
  for (int i = 1; i < n; i++) {
    // insertion: the vertices after vertex i move up one place
    const double* b = P[i];
    int j = i;
    for (; j > 0; j--) {
      const double* a = P[ord[j - 1]];
      if (!(a[1] > b[1] || (a[1] == b[1] && before(b, a)))) break;
      ord[j] = ord[j - 1];
    }
    ord[j] = i;
  }
}

/* a face's slabs: between consecutive vertex w the two edges (around the face) that span it;
 * a convex face has exactly two (an empty slab is never cut). An edge spans slab q when its
 * ends' places in the w order lie on either side of it: for a slab of length, the same as
 * its w range holding the slab's. */
static void face_slabs(const double* const* P, int n, tvSliceFace* F) {
  int ord[4], place[4];
  order_by_w(P, n, ord);
  for (int v = 0; v < n; v++) {
    F->w[v] = P[ord[v]][1];
    place[ord[v]] = v;
  }
  F->nslab = n - 1;
  for (int e = 0; e < n; e++) F->edge[e] = edge_of(P[e], P[e + 1 < n ? e + 1 : 0]);
  // the first slab is spanned by the two edges at the lowest vertex, the last by those at the
  // highest (edges v - 1 and v, in ascending order)
  int v0 = ord[0], v1 = ord[n - 1];
  F->cut[0][0] = (uint8_t)(v0 > 0 ? v0 - 1 : v0);
  F->cut[0][1] = (uint8_t)(v0 > 0 ? v0 : n - 1);
  F->cut[n - 2][0] = (uint8_t)(v1 > 0 ? v1 - 1 : v1);
  F->cut[n - 2][1] = (uint8_t)(v1 > 0 ? v1 : n - 1);
  // a quad's middle slab: the edges whose ends lie on either side of it
  if (n == 4) {
    int found = 0;
    F->cut[1][0] = F->cut[1][1] = 0;
    for (int e = 0; e < 4 && found < 2; e++) {
      int a = place[e], b = place[(e + 1) & 3];
      if ((a <= 1) != (b <= 1)) F->cut[1][found++] = (uint8_t)e;
    }
  }
}

/* the rows [*ra, *rb] whose planes face F may meet (a row's planes lie within half a cell of
 * its centre; one row more on each side) */
static void face_rows(const tvSliceFace* F, double wrow0, double cell, int32_t nrows, int32_t* ra,
                      int32_t* rb) {
  double a = (F->w[0] - wrow0) / cell - 0.5, b = (F->w[F->nslab] - wrow0) / cell + 0.5;
  *ra = a < 0 ? 0 : (a > nrows ? nrows : ifloor(a));
  *rb = b < 0 ? -1 : (b > nrows - 1 ? nrows - 1 : ifloor(b) + 1);
  if (*rb > nrows - 1) *rb = nrows - 1;
}

/* a face is long when it may meet the planes of more than half the rows: every plane tries it */
static int face_is_long(int32_t ra, int32_t rb, int32_t nrows) {
  return 2 * (rb - ra + 1) > nrows;
}

/* the long faces by ukey (ties by index) into order; returns how many. Along that order, the
 * lowest zmin up to and from each face bound the faces a plane can cut. */
static size_t order_long_faces(tvSliceFace* face, size_t n, int32_t nrows, uint32_t* order) {
  size_t nw = 0;
  for (size_t k = 0; k < n; k++)
    if (face_is_long(face[k].ra, face[k].rb, nrows)) order[nw++] = (uint32_t)k;
  if (nw == 0) return 0;
  // candidates come by angle: ascending or descending along the rows, nearly
  if (face[order[0]].ukey > face[order[nw - 1]].ukey)
    for (size_t i = 0, j = nw - 1; i < j; i++, j--) {
      uint32_t t = order[i];
      order[i] = order[j];
      order[j] = t;
    }
  for (size_t i = 1; i < nw; i++) {
    uint32_t x = order[i];
    size_t j = i;
    while (j > 0 && (face[order[j - 1]].ukey > face[x].ukey ||
                     (face[order[j - 1]].ukey == face[x].ukey && order[j - 1] > x))) {
      order[j] = order[j - 1];
      j--;
    }
    order[j] = x;
  }
  double m = INFINITY;
  for (size_t k = 0; k < nw; k++) {
    tvSliceFace* F = &face[order[k]];
    m = F->zmin < m ? F->zmin : m;
    F->zmin_before = m;
  }
  m = INFINITY;
  for (size_t k = nw; k-- > 0;) {
    tvSliceFace* F = &face[order[k]];
    m = F->zmin < m ? F->zmin : m;
    F->zmin_after = m;
  }
  return nw;
}

/* for a prism face (code 1 + e from tvMeshView's face_prism, vertices P transformed), the range
 * of plane positions w that cut both of its edges along the axle inside */
static void prism_range(int e, const double* const* P, double* alo, double* ahi) {
  int a0 = e, a1 = e + 1, b0 = e + 2, b1 = (e + 3) & 3;
  double la = P[a0][1] < P[a1][1] ? P[a0][1] : P[a1][1];
  double ha = P[a0][1] > P[a1][1] ? P[a0][1] : P[a1][1];
  double lb = P[b0][1] < P[b1][1] ? P[b0][1] : P[b1][1];
  double hb = P[b0][1] > P[b1][1] ? P[b0][1] : P[b1][1];
  *alo = la > lb ? la : lb;
  *ahi = ha < hb ? ha : hb;
}

/* the first of the envelope pieces [j, hi) whose end (in its sums pre, seen shifted by du) lies
 * past u; hi when none does. The ends ascend, and shifted less they end no later. */
static int32_t first_past(const double* pre, int32_t j, int32_t hi, double du, double u) {
  while (j < hi) {
    int32_t mid = j + (hi - j) / 2;
    if (pre[R_N * mid + R_U1] + du > u)
      hi = mid;
    else
      j = mid + 1;
  }
  return j;
}

static int32_t cut_plane(const tvContactScratch* s, int32_t r, double W, double zcut, double* seg);
static void sort_segments(double* seg, int32_t n);
static int32_t envelope(const double* seg, int32_t n, double* env, int32_t max_pieces);
static int template_sums(tvContactScratch* s, int moments);

/* the template (see tvContactScratch): the plane of the middle row, cut without a height limit
 * (a plane shifted down by camber may reach ground the template's plane does not), if every
 * face it cuts is a tread face cut along the axle; the planes it stands for are those that cut
 * these faces the same way and no other face */
static int build_template(tvContactScratch* s, const double* R, int ax, int32_t nrows,
                          tvMeshMode mode, int moments, tvError* err) {
  s->tmpl_n = 0;
  s->tmpl_count = 0;
  s->tmpl_lo = s->tmpl_hi = 0.0;
  // the axle's direction in (u, w, z): a plane moved by dw meets it dw / a_w further along
  double au = ax ? R[1] : R[4], aw = ax ? R[4] : R[1], az = R[7];
  if (s->slice_reference || s->nface == 0 || fabs(aw) < 0.5) return TV_OK;
  int32_t rt = nrows / 2;
  double wt = s->plane_w[s->plane_start[rt]];
  double lo = -INFINITY, hi = INFINITY;
  for (size_t k = 0; k < s->nface; k++) {
    const tvSliceFace* F = &s->face[k];
    if (wt > F->w[0] && wt <= F->w[F->nslab]) {
      if (!F->prism) return TV_OK;
      lo = F->alo > lo ? F->alo : lo;
      hi = F->ahi < hi ? F->ahi : hi;
    } else if (F->w[F->nslab] < wt) {
      lo = F->w[F->nslab] > lo ? F->w[F->nslab] : lo;
    } else {
      hi = F->w[0] < hi ? F->w[0] : hi;
    }
  }
  if (!(lo < wt && wt < hi)) return TV_OK;
  size_t nt = s->nface;
  if (tv_grow((void**)&s->tmpl, &s->tmpl_cap, SEG_STRIDE * nt + ENV_PER_SEG * nt + ENV_PER_ROW,
              sizeof(double)))
    return tv_error_set(err, TV_ERR_NOMEM, "contact: cannot grow slice scratch");
  int32_t n = cut_plane(s, rt, wt, INFINITY, s->tmpl);
  if (mode != TV_MESH_SOLID && n > 0) {
    // the envelope goes after the segments, then to the front
    double* env = s->tmpl + SEG_STRIDE * nt;
    sort_segments(s->tmpl, n);
    n = envelope(s->tmpl, n, env, 4 * n + 8);
    memmove(s->tmpl, env, sizeof(double) * PIECE * (size_t)n);
  }
  s->tmpl_n = n;
  if (mode != TV_MESH_SOLID && template_sums(s, moments))
    return tv_error_set(err, TV_ERR_NOMEM, "contact: cannot grow slice scratch");
  s->tmpl_w = wt;
  s->tmpl_lo = lo;
  s->tmpl_hi = hi;
  s->tmpl_su = au / aw;
  s->tmpl_sz = az / aw;
  double dumin = INFINITY, dumax = -INFINITY;
  for (int32_t q = 0; q < s->nplanes; q++)
    if (s->plane_w[q] > lo && s->plane_w[q] < hi) {
      s->tmpl_count++;
      double du = (s->plane_w[q] - wt) * s->tmpl_su; /* as the row shifts it */
      dumin = du < dumin ? du : dumin;
      dumax = du > dumax ? du : dumax;
    }
  // every plane's first piece at the rows' start lies between those of the extreme shifts
  s->tmpl_j0 = 0;
  s->tmpl_j1 = n;
  if (mode != TV_MESH_SOLID && s->tmpl_count > 0) {
    const double* pre = s->tmpl + PIECE * (size_t)n;
    s->tmpl_j0 = first_past(pre, 0, n, dumax, s->cell_u[0]);
    s->tmpl_j1 = first_past(pre, s->tmpl_j0, n, dumin, s->cell_u[0]);
  }
  return TV_OK;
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

  // each vertex transformed once per query, where a face first uses it (stamped by query)
  size_t scap = s->vert_stamp_cap;
  if (tv_grow((void**)&s->vert_uwz, &s->vert_cap, 3 * (size_t)mv.nverts, sizeof(double)) ||
      tv_grow((void**)&s->vert_stamp, &s->vert_stamp_cap, mv.nverts, sizeof(uint32_t)))
    return tv_error_set(err, TV_ERR_NOMEM, "contact: cannot grow mesh scratch");
  if (scap != s->vert_stamp_cap || ++s->vert_gen == 0) {
    memset(s->vert_stamp, 0, sizeof(uint32_t) * s->vert_stamp_cap);
    s->vert_gen = 1;
  }
  uint32_t gen = s->vert_gen;
  // transform the candidates and keep those reaching below zcut
  double wbase = (ax ? g->y0 - f->c[1] : g->x0 - f->c[0]) + 0.5 * g->cell;
  double wrow0 = wbase + (double)r0 * g->cell; /* the first row's centre */
  size_t nt = 0;
  double wlo = INFINITY, whi = -INFINITY;
  for (size_t k = 0; k < nc; k++) {
    const uint32_t* fv = mv.faces + 4 * (size_t)s->cand[k];
    int n = fv[3] == TV_MESH_NO_VERTEX ? 3 : 4;
    // each vertex is transformed by the same arithmetic wherever it appears, so faces sharing
    // it see the same bits; a candidate wholly above zcut (about 1 in 6 on the grousered wheel)
    // goes by its lowest z
    double zmin = INFINITY;
    const double* P[4];
    for (int v = 0; v < n; v++) {
      double* c = s->vert_uwz + 3 * (size_t)fv[v];
      P[v] = c;
      if (s->vert_stamp[fv[v]] != gen) {
        const double* p = mv.verts + 3 * (size_t)fv[v];
        double x = R[0] * p[0] + R[1] * p[1] + R[2] * p[2];
        double y = R[3] * p[0] + R[4] * p[1] + R[5] * p[2];
        c[0] = ax ? x : y; /* u: along the row */
        c[1] = ax ? y : x; /* w: across */
        c[2] = R[6] * p[0] + R[7] * p[1] + R[8] * p[2];
        s->vert_stamp[fv[v]] = gen;
      }
      zmin = c[2] < zmin ? c[2] : zmin;
    }
    if (zmin >= zcut) continue;
    double umin = P[0][0], umax = P[0][0];
    for (int v = 1; v < n; v++) {
      umin = P[v][0] < umin ? P[v][0] : umin;
      umax = P[v][0] > umax ? P[v][0] : umax;
    }
    // which way the face looks decides entry or exit (solid mode); swapping u and w mirrors.
    // A face vertical but for rounding (a side wall or a grouser's end seen from a yawed axle:
    // its plan area a billionth of its edges' squares) has no extent along any column: its
    // cuts would be pieces of zero length
    double nz = 0.0, size = 0.0;
    for (int v = 1; v < n; v++) {
      double eu = P[v][0] - P[0][0], ew = P[v][1] - P[0][1], ez = P[v][2] - P[0][2];
      size += eu * eu + ew * ew + ez * ez;
      if (v + 1 < n) nz += eu * (P[v + 1][1] - P[0][1]) - ew * (P[v + 1][0] - P[0][0]);
    }
    if (!ax) nz = -nz;
    if (!(fabs(nz) > 1e-9 * size)) continue;
    tvSliceFace* F = &s->face[nt++];
    face_slabs(P, n, F);
    // the face's w range: its first and last vertex in the w order
    if (F->w[0] < wlo) wlo = F->w[0];
    if (F->w[F->nslab] > whi) whi = F->w[F->nslab];
    F->prism = mv.face_prism[s->cand[k]] != 0;
    if (F->prism) prism_range(mv.face_prism[s->cand[k]] - 1, P, &F->alo, &F->ahi);
    F->zmin = zmin;
    F->sign = nz < 0 ? 1.0 : -1.0;
    F->ukey = 0.5 * (umin + umax);
    face_rows(F, wrow0, g->cell, *nrows, &F->ra, &F->rb);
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
  // the long faces by ukey (in cand, free now), tried by every plane; the others listed under
  // the rows whose planes they may meet
  s->nwide = order_long_faces(s->face, nt, *nrows, s->cand);
  if (tv_grow((void**)&s->row_face_start, &s->row_face_start_cap, (size_t)*nrows + 1,
              sizeof(int32_t)))
    return tv_error_set(err, TV_ERR_NOMEM, "contact: cannot grow mesh scratch");
  int32_t* rfs = s->row_face_start;
  memset(rfs, 0, sizeof(int32_t) * ((size_t)*nrows + 1));
  for (int pass = 0; pass < 2; pass++) {
    for (size_t k = 0; k < nt; k++) {
      const tvSliceFace* F = &s->face[k];
      if (face_is_long(F->ra, F->rb, *nrows)) continue;
      for (int32_t r = F->ra; r <= F->rb; r++) {
        if (pass == 0)
          rfs[r + 1]++;
        else
          s->row_faces[rfs[r]++] = (uint32_t)k;
      }
    }
    if (pass == 0) {
      for (int32_t r = 0; r < *nrows; r++) rfs[r + 1] += rfs[r];
      if (tv_grow((void**)&s->row_faces, &s->row_faces_cap, (size_t)rfs[*nrows] + 1,
                  sizeof(uint32_t)))
        return tv_error_set(err, TV_ERR_NOMEM, "contact: cannot grow mesh scratch");
    } else {
      // the fill moved each start to the next row's: back by one row
      for (int32_t r = *nrows; r > 0; r--) rfs[r] = rfs[r - 1];
      rfs[0] = 0;
    }
  }
  // per-cell sums of one row, segments and envelope pieces of one plane, per worker (a row's
  // sums are done with when its columns are: one row's worth stays in the nearest cache)
  int32_t row_len = ax ? f->i1 - f->i0 + 1 : f->j1 - f->j0 + 1;
  size_t cells = (size_t)workers * (size_t)row_len;
  size_t per_worker = SEG_STRIDE * (nt ? nt : 1);
  size_t env_per_worker = ENV_PER_SEG * nt + ENV_PER_ROW;
  s->seg_stride = per_worker;
  s->env_stride = env_per_worker;
  if (tv_grow((void**)&s->cellbuf, &s->cellbuf_cap, CELL_STRIDE * cells, sizeof(double)) ||
      tv_grow((void**)&s->cell_u, &s->cell_u_cap, (size_t)row_len + 1, sizeof(double)) ||
      tv_grow((void**)&s->seg, &s->seg_cap, per_worker * (size_t)workers, sizeof(double)) ||
      tv_grow((void**)&s->env, &s->env_cap, env_per_worker * (size_t)workers, sizeof(double)))
    return tv_error_set(err, TV_ERR_NOMEM, "contact: cannot grow slice scratch");
  // the cells' edges along the rows, the same for every row
  int32_t k0 = ax ? f->i0 : f->j0;
  double ubase = (ax ? g->x0 - f->c[0] : g->y0 - f->c[1]) + (double)k0 * g->cell;
  for (int32_t k = 0; k <= row_len; k++) s->cell_u[k] = ubase + (double)k * g->cell;
  return build_template(s, R, ax, *nrows, mv.mode, f->want_moments, err);
}

/* the segment in which plane W cuts face F, appended at seg[n] unless there is none or it lies
 * wholly at or above zcut; returns the new count */
static inline int32_t cut_face(const tvSliceFace* F, double W, double zcut, double* seg,
                               int32_t n) {
  if (!(W > F->w[0] && W <= F->w[F->nslab]) || F->zmin >= zcut) return n;
  int32_t q = 0;
  while (q + 1 < F->nslab && W > F->w[q + 1]) q++;
  const Edge* ea = &F->edge[F->cut[q][0]];
  const Edge* eb = &F->edge[F->cut[q][1]];
  double ua = ea->u0 + (W - ea->w0) * ea->du, za = ea->z0 + (W - ea->w0) * ea->dz;
  double ub = eb->u0 + (W - eb->w0) * eb->du, zb = eb->z0 + (W - eb->w0) * eb->dz;
  if (ua == ub || (za >= zcut && zb >= zcut)) return n;
  double* sg = seg + SEG_STRIDE * (size_t)n;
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
  return n + 1;
}

/* the segments in which plane W of row r cuts the prepared faces; those wholly at or above the
 * row's highest ground zcut are left out (nothing of them is below any cell's ground, and in
 * envelope mode what lies above them is higher still) */
static int32_t cut_plane(const tvContactScratch* s, int32_t r, double W, double zcut, double* seg) {
  int32_t n = 0;
  // of the faces spanning every plane, those from the first with zmin below zcut to the last:
  // zmin_before falls along them, zmin_after rises
  const tvSliceFace* face = s->face;
  size_t lo = 0, hi = s->nwide;
  while (lo < hi) {
    size_t mid = lo + (hi - lo) / 2;
    if (face[s->cand[mid]].zmin_before < zcut)
      hi = mid;
    else
      lo = mid + 1;
  }
  size_t first = lo;
  hi = s->nwide;
  while (lo < hi) {
    size_t mid = lo + (hi - lo) / 2;
    if (face[s->cand[mid]].zmin_after < zcut)
      lo = mid + 1;
    else
      hi = mid;
  }
  for (size_t k = first; k < lo; k++) n = cut_face(&face[s->cand[k]], W, zcut, seg, n);
  for (int32_t k = s->row_face_start[r]; k < s->row_face_start[r + 1]; k++)
    n = cut_face(&face[s->row_faces[k]], W, zcut, seg, n);
  return n;
}

/* row sums per unit width: volume, u, u^2 moments, z moment, z^2 moment, u z moment */
enum { M_V, M_U, M_UU, M_Z, M_ZZ, M_UZ, M_N };

/* per cell: volume per unit width and penetrated length (both per unit of the planes' share),
 * lowest surface point, ground height relative to the centre (NaN where unknown) */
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

typedef struct RowCtx {
  int32_t len;  /* cells along the row */
  double ubase; /* u of the lower edge of the row's first cell, relative to the centre */
  double uend;  /* u of the upper edge of its last cell */
  double inv_cell;
  double frac;        /* the share of the row's width of the plane being added */
  double* cells;      /* CELL_STRIDE per cell */
  const double* edge; /* the cells' edges, len + 1 (s->cell_u) */
} RowCtx;

/* the edge between cells k - 1 and k: one table, so neighbours agree to the bit */
static inline double cell_edge(const RowCtx* c, int32_t k) {
  return c->edge[k];
}

/* the cell holding u (ubase <= u < uend), searched from cell k */
static int32_t cell_of(const RowCtx* c, int32_t k, double u) {
  if (u >= cell_edge(c, k) && u < cell_edge(c, k + 1)) return k;
  k = ifloor((u - c->ubase) * c->inv_cell);
  if (k < 0) k = 0;
  if (k > c->len - 1) k = c->len - 1;
  while (k > 0 && cell_edge(c, k) > u) k--;
  while (k + 1 < c->len && cell_edge(c, k + 1) <= u) k++;
  return k;
}

/* a plane's sums while its pieces are added, each term signed (an exit subtracts in solid mode)
 * and per unit of the plane's share: the ground part of the parts wholly below the ground (h L,
 * h (q^2 - p^2), h (q^3 - p^3), h^2 L, h^3 L, h^2 (q^2 - p^2) over each such part [p, q] of a
 * cell), the surface integrals of z, u z, u^2 z, z^2, z^3, u z^2 over them, and the moments of
 * the parts that cross the ground */
typedef struct PlaneSums {
  double ground[M_N];
  double surf[M_N];
  double cross[M_N];
} PlaneSums;

/* the part [p, q] in the cell cv of a piece that is not wholly below the cell's ground: what of
 * it lies below (clipped where it crosses; nothing over no data) goes to the cell and the plane */
static inline void part_crossing(double* cv, double p, double q, double zp, double zq, double sign,
                                 PlaneSums* ps, const int moments) {
  double h = cv[C_H];
  double dp = h - zp, dq = h - zq;
  if (!(dp > 0 || dq > 0)) return;
  double x = p + (q - p) * dp / (dp - dq);
  if (dp < 0) {
    p = x;
    dp = 0;
  } else {
    q = x;
    dq = 0;
  }
  if (!(q > p)) return;
  LinMoments d = linear_moments(p, q, dp, dq);
  cv[C_V] += sign * d.f;
  if (sign > 0) cv[C_LEN] += q - p;
  if (!moments) return;
  double* m = ps->cross;
  m[M_V] += sign * d.f;
  m[M_U] += sign * d.uf;
  m[M_UU] += sign * d.uuf;
  m[M_Z] += sign * (h * d.f - 0.5 * d.ff);
  m[M_ZZ] += sign * (h * (h * d.f - d.ff) + d.fff * (1.0 / 3.0));
  m[M_UZ] += sign * (h * d.uf - 0.5 * d.uff);
}

/* a cell's parts wholly below its ground, summed with their signs (their length a0, q^2 - p^2,
 * q^3 - p^3, L (zp + zq)) and the length of the entries among them: the cell gets its depth
 * h L - the integral of z, the plane the ground part (g; NULL without moments) */
static inline void flush_cell(double* cv, double a0, double a1, double a2, double a3, double len,
                              double* g) {
  double h = cv[C_H], ha0 = h * a0, ha1 = h * a1;
  cv[C_V] += ha0 - 0.5 * a3;
  cv[C_LEN] += len;
  if (!g) return;
  g[M_V] += ha0;
  g[M_U] += ha1;
  g[M_UU] += h * a2;
  g[M_Z] += h * ha0;
  g[M_ZZ] += h * h * ha0;
  g[M_UZ] += h * ha1;
}

/* a part's surface moments added into sf (M_* order) */
static inline void add_surface(double* sf, LinMoments m) {
  sf[M_V] += m.f;
  sf[M_U] += m.uf;
  sf[M_UU] += m.uuf;
  sf[M_Z] += m.ff;
  sf[M_ZZ] += m.fff;
  sf[M_UZ] += m.uff;
}

/* a plane's pieces z = z0 + s (u - u0), u0 <= u <= u1, added over the row's cells. Envelope
 * mode (the reference for add_envelope): the envelope's pieces (u0, z0, u1, z1, s), in order
 * along the row, not overlapping.
 * Solid mode: the segments (u0, z0, u1, z1, sign, s), each with its sign, in any order. Where a
 * piece lies wholly below a cell's ground, the cell's parts are summed and give the ground part
 * once per cell (flush_cell), and the surface part is integrated once per piece, less the parts
 * of it that are not wholly below; those (rare: the rim of the patch) are clipped one by one. */
static inline void add_pieces(const RowCtx* c, const double* pc, int32_t n, int solid,
                              PlaneSums* ps) {
  const int32_t stride = solid ? SEG_STRIDE : PIECE, at_slope = solid ? 5 : 4;
  int32_t k = 0;
  double* cv = c->cells;
  double e = cell_edge(c, 1);                     /* the upper edge of cell k */
  double a0 = 0, a1 = 0, a2 = 0, a3 = 0, len = 0; /* the sums of cell k */
  int held = 0;
  double* g = ps->ground;
  for (int32_t j = 0; j < n; j++) {
    const double* pj = pc + stride * j;
    double u0 = pj[0], z0 = pj[1], u1 = pj[2], sl = pj[at_slope], sign = solid ? pj[4] : 1.0;
    double p = u0 > c->ubase ? u0 : c->ubase, end = u1 < c->uend ? u1 : c->uend;
    if (!(end > p)) continue;
    if (!(p < e && p >= cell_edge(c, k))) {
      if (held) flush_cell(cv, a0, a1, a2, a3, len, g);
      a0 = a1 = a2 = a3 = len = 0;
      held = 0;
      k = cell_of(c, k, p);
      cv = c->cells + CELL_STRIDE * (size_t)k;
      e = cell_edge(c, k + 1);
    }
    double pstart = p, zp = z0 + sl * (p - u0), zstart = zp, p2 = p * p, p3 = p2 * p;
    // the surface integrals of the parts not wholly below
    double o[M_N];
    int below = 0, other = 0;
    for (;;) {
      int last = end <= e;
      double q = last ? end : e;
      double zq = z0 + sl * (q - u0);
      double h = cv[C_H];
      double zl = zp < zq ? zp : zq, zlow = cv[C_ZLOW];
      cv[C_ZLOW] = zl < h && zl < zlow ? zl : zlow;
      double q2 = q * q, q3 = q2 * q;
      if (zp <= h && zq <= h) {
        double L = q - p;
        if (solid) {
          a0 += sign * L;
          a1 += sign * (q2 - p2);
          a2 += sign * (q3 - p3);
          a3 += sign * L * (zp + zq);
          len += sign > 0 ? L : 0.0;
        } else {
          a0 += L;
          a1 += q2 - p2;
          a2 += q3 - p3;
          a3 += L * (zp + zq);
          len += L;
        }
        held = below = 1;
      } else {
        LinMoments z = linear_moments(p, q, zp, zq);
        if (!other) memset(o, 0, sizeof o);
        add_surface(o, z);
        other = 1;
        part_crossing(cv, p, q, zp, zq, sign, ps, 1);
      }
      if (last) break;
      // on to the next cell
      if (held) flush_cell(cv, a0, a1, a2, a3, len, g);
      a0 = a1 = a2 = a3 = len = 0;
      held = 0;
      k++;
      cv += CELL_STRIDE;
      e = cell_edge(c, k + 1);
      p = q;
      zp = zq;
      p2 = q2;
      p3 = q3;
    }
    // the surface part over the whole piece, less its parts that are not wholly below
    if (below) {
      LinMoments z = linear_moments(pstart, end, zstart, z0 + sl * (end - u0));
      double* sf = ps->surf;
      if (other) {
        z.f -= o[M_V];
        z.uf -= o[M_U];
        z.uuf -= o[M_UU];
        z.ff -= o[M_Z];
        z.fff -= o[M_ZZ];
        z.uff -= o[M_UZ];
      }
      sf[M_V] += sign * z.f;
      sf[M_U] += sign * z.uf;
      sf[M_UU] += sign * z.uuf;
      sf[M_Z] += sign * z.ff;
      sf[M_ZZ] += sign * z.fff;
      sf[M_UZ] += sign * z.uff;
    }
  }
  if (held) flush_cell(cv, a0, a1, a2, a3, len, g);
}

/* an envelope as add_envelope reads it: pieces (u0, z0, u1, z1, s) in order along the row, seen
 * shifted by (du, dz), with their sums pre (R_N per boundary) and lowest z zc */
typedef struct Profile {
  const double* pc;
  const double* pre;
  int32_t n;
  int32_t j0, j1; /* the pieces [j0, j1] hold the first one ending past the rows' start */
  double du, dz, zc;
} Profile;

/* a piece's line as a walk sees it: from its row of sums, shifted by (du, dz) */
typedef struct Line {
  double u0, z0, sl;
} Line;

static inline Line line_of(const double* r, double du, double dz) {
  Line l = {r[R_U0] + du, r[R_Z0] + dz, r[R_SL]};
  return l;
}

static inline double line_z(Line l, double u) {
  return l.z0 + l.sl * (u - l.u0);
}

/* whether a row's piece ends where the next one starts: its flag (0.0 or 1.0) read as bits, one
 * integer test */
static inline int tight(const double* r) {
  uint64_t t;
  memcpy(&t, r + R_TIGHT, sizeof t);
  return t != 0;
}

/* an envelope's sums (R_N per boundary, n + 1 of them) into pre, the prefix moments only where
 * the moments are asked for; returns its lowest z */
static double profile_sums(const double* pc, int32_t n, double* pre, int moments) {
  double zc = INFINITY;
  for (int32_t j = 0; j < n; j++) {
    const double* q = pc + PIECE * j;
    double z1 = q[1] + q[4] * (q[2] - q[0]);
    zc = q[1] < zc ? q[1] : zc;
    zc = z1 < zc ? z1 : zc;
  }
  memset(pre, 0, sizeof(double) * R_N);
  for (int32_t j = 0; j < n; j++) {
    const double* q = pc + PIECE * j;
    double u0 = q[0], z0 = q[1], u1 = q[2], L = u1 - u0;
    double* a = pre + R_N * (size_t)j;
    double* b = a + R_N;
    a[R_U0] = u0;
    a[R_U1] = u1;
    a[R_SL] = q[4];
    a[R_HSL] = 0.5 * q[4];
    a[R_Z0] = z0;
    a[R_ZR0] = z0 - zc;
    a[R_ZR1] = a[R_ZR0] + q[4] * L;
    // the joint with the next piece, where they meet (a walk steps over it without a check)
    a[R_TIGHT] = 0.0;
    if (j + 1 < n && q[PIECE] == u1) {
      double zn = q[PIECE + 1] - zc;
      a[R_TIGHT] = 1.0;
      a[R_JMIN] = zn < a[R_ZR1] ? zn : a[R_ZR1];
      a[R_JMAX] = zn > a[R_ZR1] ? zn : a[R_ZR1];
    }
    b[R_S] = a[R_S] + L * (a[R_ZR0] + 0.5 * q[4] * L);
    if (!moments) continue;
    double z1 = z0 + q[4] * L, u02 = u0 * u0, u12 = u1 * u1;
    LinMoments m = linear_moments(u0, u1, z0, z1);
    b[P_L] = a[P_L] + L;
    b[P_U] = a[P_U] + 0.5 * (u12 - u02);
    b[P_UU] = a[P_UU] + (1.0 / 3.0) * (u12 * u1 - u02 * u0);
    b[P_Z] = a[P_Z] + m.f;
    b[P_UZ] = a[P_UZ] + m.uf;
    b[P_UUZ] = a[P_UUZ] + m.uuf;
    b[P_ZZ] = a[P_ZZ] + m.ff;
    b[P_ZZZ] = a[P_ZZZ] + m.fff;
    b[P_UZZ] = a[P_UZZ] + m.uff;
  }
  return zc;
}

/* the template's sums after its pieces in s->tmpl (grown to hold them) */
static int template_sums(tvContactScratch* s, int moments) {
  size_t n = (size_t)s->tmpl_n;
  if (tv_grow((void**)&s->tmpl, &s->tmpl_cap, PIECE * n + R_N * (n + 1), sizeof(double))) return -1;
  s->tmpl_zc = profile_sums(s->tmpl, s->tmpl_n, s->tmpl + PIECE * n, moments);
  return 0;
}

/* the surface integrals of the profile's whole pieces between the rows ra and rb, from their
 * prefix moments moved by (du, dz) (u -> u + du, z -> z + dz) */
static void middle_surface(const Profile* pf, const double* ra, const double* rb, double* sf) {
  double du = pf->du, dz = pf->dz;
  const double *lo = ra + R_N, *hi = rb;
  double d[R_N];
  for (int i = P_L; i < R_N; i++) d[i] = hi[i] - lo[i];
  double f = d[P_Z] + dz * d[P_L], ff = d[P_ZZ] + dz * (2.0 * d[P_Z] + dz * d[P_L]);
  double uf = d[P_UZ] + dz * d[P_U];
  sf[M_V] += f;
  sf[M_U] += uf + du * f;
  sf[M_UU] += d[P_UUZ] + dz * d[P_UU] + du * (2.0 * uf + du * f);
  sf[M_Z] += ff;
  sf[M_ZZ] += d[P_ZZZ] + dz * (3.0 * d[P_ZZ] + dz * (3.0 * d[P_Z] + dz * d[P_L]));
  sf[M_UZ] += d[P_UZZ] + dz * (2.0 * d[P_UZ] + dz * d[P_U]) + du * ff;
}

/* the surface integrals over a run [A, B] of whole cells below the ground, A on the piece of row
 * ra, B on that of row rb; the pieces between are whole */
static void run_surface(const Profile* pf, const double* ra, double A, const double* rb, double B,
                        double* sf) {
  Line la = line_of(ra, pf->du, pf->dz), lb = line_of(rb, pf->du, pf->dz);
  double za = line_z(la, A), zb = line_z(lb, B);
  if (ra == rb) {
    add_surface(sf, linear_moments(A, B, za, zb));
    return;
  }
  double ua1 = ra[R_U1] + pf->du;
  add_surface(sf, linear_moments(A, ua1, za, line_z(la, ua1)));
  add_surface(sf, linear_moments(lb.u0, B, lb.z0, zb));
  middle_surface(pf, ra, rb, sf);
}

/* the cell cv's parts from p (on the piece of row r) up to b (its upper edge), over the pieces
 * of the rows r to rl, one by one: the cell is not wholly below its ground (the rim of the patch,
 * grouser tips, no data); what of each part lies below goes to the cell and (moments) the plane's
 * ground sums g and surface sums sf, or (crossing) its cross sums */
static inline __attribute__((always_inline)) void slow_cell(const RowCtx* c, const Profile* pf,
                                                            double* cv, const double* r,
                                                            const double* rl, double p, double b,
                                                            double* g, double* sf, PlaneSums* ps,
                                                            const int moments) {
  double h = cv[C_H], du = pf->du;
  double a0 = 0, a1 = 0, a2 = 0, a3 = 0;
  int held = 0;
  Line l = line_of(r, du, pf->dz);
  double zp = line_z(l, p), u1 = r[R_U1] + du, end = u1 < c->uend ? u1 : c->uend;
  double p2 = p * p, p3 = p2 * p;
  for (;;) {
    double q = end < b ? end : b;
    double zq = line_z(l, q);
    double zl = zp < zq ? zp : zq;
    if (zl < h && zl < cv[C_ZLOW]) cv[C_ZLOW] = zl;
    double q2 = q * q, q3 = q2 * q;
    if (zp <= h && zq <= h) {
      double L = q - p;
      a0 += L;
      a1 += q2 - p2;
      a2 += q3 - p3;
      a3 += L * (zp + zq);
      held = 1;
      if (moments) add_surface(sf, linear_moments(p, q, zp, zq));
    } else {
      part_crossing(cv, p, q, zp, zq, 1.0, ps, moments);
    }
    if (end > b) break;
    // on to the next piece with length in the row (the rows past rl start at b or later)
    do {
      if (r == rl) goto done;
      r += R_N;
      l = line_of(r, du, pf->dz);
      p = l.u0 > c->ubase ? l.u0 : c->ubase;
      if (p >= b) goto done;
      u1 = r[R_U1] + du;
      end = u1 < c->uend ? u1 : c->uend;
    } while (!(end > p));
    zp = line_z(l, p);
    p2 = p * p;
    p3 = p2 * p;
  }
done:
  if (held) flush_cell(cv, a0, a1, a2, a3, a0, moments ? g : NULL);
}

/* add_pieces for solid mode's segments, out of line: inlined into tv_slice_row it shares the
 * registers of the envelope walk, and both run slower */
__attribute__((noinline)) static void add_segments(const RowCtx* c, const double* seg, int32_t n,
                                                   PlaneSums* ps) {
  add_pieces(c, seg, n, 1, ps);
}

/* an envelope added over the row's cells, cell by cell: a step over the piece ends inside a
 * cell finds the lowest and highest point of the surface in it and whether the pieces cover it.
 * A covered cell whose surface lies wholly below its ground (the rule inside the patch) takes
 * its depth from the prefix integrals at its edges and its ground part in closed form, and a run
 * of such cells its surface integrals once, from the prefix moments; the other cells that reach
 * below go part by part (slow_cell). Without moments only the cells' sums are kept: the same
 * bits in them, without the plane's sums, the runs and the parts' moments. */
static inline __attribute__((always_inline)) void envelope_walk(const RowCtx* c, const Profile* pf,
                                                                PlaneSums* ps, const int moments) {
  const double* pre = pf->pre;
  int32_t n = pf->n, len = c->len;
  double du = pf->du, zc = pf->zc + pf->dz, ubase = c->ubase;
  const double* edge = c->edge;
  double* cells = c->cells;
  double *g = moments ? ps->ground : NULL, *sf = moments ? ps->surf : NULL; /* (zero at first) */
  // the first piece ending past the row's start (the pieces' ends ascend with their starts)
  int32_t j = first_past(pre, pf->j0, pf->j1, du, ubase);
  if (j == n) return;
  const double* r = pre + R_N * j; /* piece j's row */
  const double* rend = pre + R_N * (n - 1);
  double s = r[R_U0] + du;
  if (!(s < c->uend)) return;
  // the walk enters cell k at a, on piece j, the first ending past a: at the cell's lower edge
  // (cov: so far the pieces cover the cell), else where the piece starts in it; za: z - zc at a
  int cov = s <= ubase;
  int32_t k = cov ? 0 : cell_of(c, 0, s);
  double a = cov ? edge[0] : s, za = r[R_ZR0];
  if (cov) za = r[R_ZR0] + r[R_SL] * (a - s);
  // cell k's sums and its upper edge, and the row's last edge
  double* cv = cells + CELL_STRIDE * (size_t)k;
  const double *eb = edge + k + 1, *elast = edge + len;
  // the plane's ground sums over whole cells
  double g0 = 0, g1 = 0, g2 = 0, g3 = 0, g4 = 0, g5 = 0;
  // the open run of whole cells below: from A on piece ra to B on piece rb (their rows); in a
  // run, the prefix integral of z - zc at the cell's lower edge Sa
  int run = 0;
  const double *ra = r, *rb = r;
  double A = 0, B = 0, Sa = 0;
  // where the piece of row r starts (s) and ends (e), shifted (where a piece starts at the last
  // one's end, the two agree to the bit)
  double e = r[R_U1] + du;
  for (;;) {
    double b = *eb;
    const double* r0 = r;
    double zmin = za, zmax = zmin;
    // the pieces ending inside the cell: the lowest and highest z - zc over it
    int ends;
    double h, hr;
    for (;;) {
      // the joints where the next piece starts where this one ends (stepped on a pointer of
      // their own: gcc then steps one register, not three)
      const double* t = r;
      while (e < b && tight(t)) {
        zmin = t[R_JMIN] < zmin ? t[R_JMIN] : zmin;
        zmax = t[R_JMAX] > zmax ? t[R_JMAX] : zmax;
        t += R_N;
        s = e;
        e = t[R_U1] + du;
      }
      r = t;
      if (!(e < b)) break;
      zmin = r[R_ZR1] < zmin ? r[R_ZR1] : zmin;
      zmax = r[R_ZR1] > zmax ? r[R_ZR1] : zmax;
      // the profile ends or pauses inside the cell (ends: it does not go on)
      ends = r == rend;
      if (ends) goto partial;
      r += R_N;
      s = r[R_U0] + du;
      cov = cov && s == e;
      e = r[R_U1] + du;
      if (!(s < b)) goto partial;
      zmin = r[R_ZR0] < zmin ? r[R_ZR0] : zmin;
      zmax = r[R_ZR0] > zmax ? r[R_ZR0] : zmax;
    }
    // b on the piece of row r: the surface there
    double xb = b - s, zb = r[R_ZR0] + r[R_SL] * xb;
    zmin = zb < zmin ? zb : zmin;
    zmax = zb > zmax ? zb : zmax;
    h = cv[C_H];
    hr = h - zc;
    if (cov && zmax <= hr) {
      // the whole cell lies below its ground
      // the prefix integrals of z - zc at the cell's edges (only whole cells need them; with
      // moments, a run's next cell takes the last one's)
      if (!(moments && run)) {
        double xa = a - (r0[R_U0] + du);
        Sa = r0[R_S] + xa * (r0[R_ZR0] + r0[R_HSL] * xa);
      }
      double Sb = r[R_S] + xb * (r[R_ZR0] + r[R_HSL] * xb);
      double zl = zc + zmin, L = b - a;
      if (zl < h && zl < cv[C_ZLOW]) cv[C_ZLOW] = zl;
      cv[C_V] += hr * L - (Sb - Sa);
      cv[C_LEN] += L;
      if (moments) {
        if (!run) {
          run = 1;
          ra = r0;
          A = a;
        }
        rb = r;
        B = b;
        double a2 = a * a, b2 = b * b, d1 = b2 - a2, hL = h * L;
        g0 += hL;
        g1 += h * d1;
        g2 += h * (b2 * b - a2 * a);
        g3 += h * hL;
        g4 += h * h * hL;
        g5 += h * (h * d1);
        Sa = Sb;
      }
    } else {
      if (moments && run) run_surface(pf, ra, A, rb, B, sf);
      run = 0;
      if (zmin < hr) slow_cell(c, pf, cv, r0, r, a, b, g, sf, ps, moments);
    }
    if (eb == elast) break;
    // on to the next cell, on the same piece or the next one where this one ends on b; else
    // past the pause to the cell where the next piece starts
    if (e > b) {
      cov = 1;
      za = zb;
      eb++;
      cv += CELL_STRIDE;
      a = b;
      continue;
    }
    if (r == rend) break;
    r += R_N;
    s = r[R_U0] + du;
    e = r[R_U1] + du;
    if (s == b) {
      cov = 1;
      za = r[R_ZR0];
      Sa = r[R_S];
      eb++;
      cv += CELL_STRIDE;
      a = b;
      continue;
    }
    goto jump;
  partial:
    // a cell the pieces do not cover (not whole)
    if (moments && run) run_surface(pf, ra, A, rb, B, sf);
    run = 0;
    h = cv[C_H];
    hr = h - zc;
    if (zmin < hr) slow_cell(c, pf, cv, r0, r, a, b, g, sf, ps, moments);
    if (ends || eb == elast) break;
  jump:
    if (!(s < c->uend)) break;
    cov = 0;
    k = cell_of(c, (int32_t)(eb - edge), s);
    a = s;
    za = r[R_ZR0];
    cv = cells + CELL_STRIDE * (size_t)k;
    eb = edge + k + 1;
  }
  if (!moments) return;
  if (run) run_surface(pf, ra, A, rb, B, sf);
  g[M_V] += g0;
  g[M_U] += g1;
  g[M_UU] += g2;
  g[M_Z] += g3;
  g[M_ZZ] += g4;
  g[M_UZ] += g5;
}

/* the walk with the plane's moments, and with the cells' sums only (out of line each: inlined
 * into tv_slice_row they would share its registers) */
__attribute__((noinline)) static void add_envelope(const RowCtx* c, const Profile* pf,
                                                   PlaneSums* ps) {
  envelope_walk(c, pf, ps, 1);
}

__attribute__((noinline)) static void add_envelope_cells(const RowCtx* c, const Profile* pf) {
  envelope_walk(c, pf, NULL, 0);
}

/* a plane's moments (per unit width, times its share frac) from its sums */
static void plane_moments(const RowCtx* c, const PlaneSums* ps, double* mom) {
  const double *g = ps->ground, *sf = ps->surf, *x = ps->cross;
  double f = c->frac;
  mom[M_V] = f * (g[M_V] - sf[M_V] + x[M_V]);
  mom[M_U] = f * (0.5 * g[M_U] - sf[M_U] + x[M_U]);
  mom[M_UU] = f * ((1.0 / 3.0) * g[M_UU] - sf[M_UU] + x[M_UU]);
  mom[M_Z] = f * (0.5 * (g[M_Z] - sf[M_Z]) + x[M_Z]);
  mom[M_ZZ] = f * ((1.0 / 3.0) * (g[M_ZZ] - sf[M_ZZ]) + x[M_ZZ]);
  mom[M_UZ] = f * (0.25 * g[M_UZ] - 0.5 * sf[M_UZ] + x[M_UZ]);
}

/* sort segments by their start (insertion: they arrive nearly sorted, faces being tried in
 * order along the rows) */
static void sort_segments(double* seg, int32_t n) {
  int32_t i = 1;
  while (i < n && !(seg[SEG_STRIDE * (i - 1)] > seg[SEG_STRIDE * i])) i++;
  for (; i < n; i++) {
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
static inline int32_t emit(double* env, int32_t ne, const double* L, const double** last_line,
                           double a, double b) {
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

/* a row's cells from their ground heights (cell k's at hk[k * hstride]): empty sums, the ground
 * less the centre's height cz; returns the cells without data, and the highest ground in *zcut
 * (-inf when there is none) */
static int64_t row_cells(double* cells, const float* hk, size_t hstride, int32_t len, double cz,
                         double* zcut) {
  double top = -INFINITY;
  int64_t nodata = 0;
  for (int32_t k = 0; k < len; k++, hk += hstride) {
    double* cv = cells + CELL_STRIDE * (size_t)k;
    float hz = *hk;
    double hr = (double)hz - cz;
    cv[C_V] = cv[C_LEN] = 0.0;
    cv[C_ZLOW] = INFINITY;
    cv[C_H] = hr;
    if (hz != hz)
      nodata++;
    else if (hr > top)
      top = hr;
  }
  *zcut = top;
  return nodata;
}

#ifdef TV_SLICE_AVX2
/* row_cells four cells at a time: each cell's four doubles are one store; the highest ground
 * the same (a maximum in any order, no data passed over) */
__attribute__((target("avx2"))) static int64_t row_cells_avx2(double* cells, const float* hk,
                                                              size_t hstride, int32_t len,
                                                              double cz, double* zcut) {
  const __m256d empty = _mm256_set_pd(0.0, INFINITY, 0.0, 0.0); /* C_H, C_ZLOW, C_LEN, C_V */
  const __m256d czv = _mm256_set1_pd(cz);
  __m256d top = _mm256_set1_pd(-INFINITY);
  int64_t nodata = 0;
  int32_t k = 0;
  for (; k + 4 <= len; k += 4) {
    const float* hq = hk + (size_t)k * hstride;
    __m128 hz = hstride == 1 ? _mm_loadu_ps(hq)
                             : _mm_set_ps(hq[3 * hstride], hq[2 * hstride], hq[hstride], hq[0]);
    __m256d hr = _mm256_sub_pd(_mm256_cvtps_pd(hz), czv);
    nodata += __builtin_popcount((unsigned)_mm256_movemask_pd(_mm256_cmp_pd(hr, hr, _CMP_UNORD_Q)));
    // (a NaN in the first operand gives the second)
    top = _mm256_max_pd(hr, top);
    double* cv = cells + CELL_STRIDE * (size_t)k;
    _mm256_storeu_pd(cv, _mm256_blend_pd(empty, _mm256_permute4x64_pd(hr, 0x00), 8));
    _mm256_storeu_pd(cv + 4, _mm256_blend_pd(empty, _mm256_permute4x64_pd(hr, 0x55), 8));
    _mm256_storeu_pd(cv + 8, _mm256_blend_pd(empty, _mm256_permute4x64_pd(hr, 0xaa), 8));
    _mm256_storeu_pd(cv + 12, _mm256_blend_pd(empty, _mm256_permute4x64_pd(hr, 0xff), 8));
  }
  __m128d t2 = _mm_max_pd(_mm256_castpd256_pd128(top), _mm256_extractf128_pd(top, 1));
  double t = _mm_cvtsd_f64(_mm_max_sd(t2, _mm_unpackhi_pd(t2, t2))), rest;
  nodata += row_cells(cells + CELL_STRIDE * (size_t)k, hk + (size_t)k * hstride, hstride, len - k,
                      cz, &rest);
  *zcut = rest > t ? rest : t;
  return nodata;
}
#endif

/* the template's segments (solid mode) as plane W sees them, without those wholly at or above
 * zcut, into out; returns how many */
static int32_t shift_template(const tvContactScratch* s, double W, double zcut, double* out) {
  double dw = W - s->tmpl_w, du = dw * s->tmpl_su, dz = dw * s->tmpl_sz;
  int32_t n = 0;
  const double* t = s->tmpl;
  for (int32_t k = 0; k < s->tmpl_n; k++, t += SEG_STRIDE) {
    double z0 = t[1] + dz, z1 = t[3] + dz;
    if (z0 >= zcut && z1 >= zcut) continue;
    double* o = out + SEG_STRIDE * n++;
    o[0] = t[0] + du;
    o[1] = z0;
    o[2] = t[2] + du;
    o[3] = z1;
    o[4] = t[4];
    o[5] = t[5];
  }
  return n;
}

void tv_slice_row(const tvTerrain* t, const tvFrame* f, tvContactScratch* s, int along_x, int32_t r,
                  tvMeshMode mode, int worker) {
  const tvGrid* g = tv_terrain_grid(t);
  const float* h = tv_terrain_heights_const(t);
  tvAcc* a = &s->acc[r];
  RowCtx c;
  memset(&c, 0, sizeof c);
  c.inv_cell = 1.0 / g->cell;
  int32_t across = along_x ? f->j0 + r : f->i0 + r;
  int32_t k0 = along_x ? f->i0 : f->j0;
  c.len = along_x ? f->i1 - f->i0 + 1 : f->j1 - f->j0 + 1;
  c.edge = s->cell_u;
  c.ubase = cell_edge(&c, 0);
  c.uend = cell_edge(&c, c.len);
  // heights along the row: a base pointer and a stride
  const float* hrow = along_x ? h + (size_t)across * (size_t)g->nx : h + (size_t)across;
  size_t hstride = along_x ? 1 : (size_t)g->nx;
  c.cells = s->cellbuf + CELL_STRIDE * (size_t)worker * (size_t)c.len;
  a->visited += c.len;
  // the row's cells: empty sums and the ground (relative to the centre); zcut, the row's
  // highest ground
  // (the centre's height and the no-data count in locals: the cells' stores might alias them)
  double zcut, cz = f->c[2];
  const float* hk = hrow + (size_t)k0 * hstride; /* cell k's ground */
  int64_t nodata;
#ifdef TV_SLICE_AVX2
  if (__builtin_cpu_supports("avx2"))
    nodata = row_cells_avx2(c.cells, hk, hstride, c.len, cz, &zcut);
  else
#endif
    nodata = row_cells(c.cells, hk, hstride, c.len, cz, &zcut);
  a->nodata += nodata;
  double wc = g->cell;
  int32_t p0 = s->plane_start[r], p1 = s->plane_start[r + 1];
  // each plane stands for its share of the row's width: cell sums stay per unit of row width
  double frac = s->row_share[r];
  c.frac = frac;
  double* seg = s->seg + s->seg_stride * (size_t)worker;
  // without moments an envelope's planes fill the cells alone: the volume is then their sum
  int cells_only = !f->want_moments && mode != TV_MESH_SOLID && !s->slice_reference;
  for (int32_t q = p0; q < p1; q++) {
    double W = s->plane_w[q];
    int tmpl = s->tmpl_n > 0 && W > s->tmpl_lo && W < s->tmpl_hi;
    PlaneSums ps;
    if (mode == TV_MESH_SOLID) {
      int32_t n = tmpl ? shift_template(s, W, zcut, seg) : cut_plane(s, r, W, zcut, seg);
      if (n == 0) continue;
      memset(&ps, 0, sizeof ps);
      add_segments(&c, seg, n, &ps);
    } else {
      // the template's envelope read shifted, or this plane's own
      Profile pf;
      if (tmpl) {
        double dw = W - s->tmpl_w;
        pf.pc = s->tmpl;
        pf.n = s->tmpl_n;
        pf.du = dw * s->tmpl_su;
        pf.dz = dw * s->tmpl_sz;
        pf.pre = s->tmpl + PIECE * (size_t)s->tmpl_n;
        pf.zc = s->tmpl_zc;
        pf.j0 = s->tmpl_j0;
        pf.j1 = s->tmpl_j1;
      } else {
        int32_t n = cut_plane(s, r, W, zcut, seg);
        if (n == 0) continue;
        double* env = s->env + s->env_stride * (size_t)worker;
        sort_segments(seg, n);
        pf.pc = env;
        pf.n = envelope(seg, n, env, 4 * n + 8);
        pf.j0 = 0;
        pf.j1 = pf.n;
        pf.du = pf.dz = 0.0;
        pf.pre = env + PIECE * (size_t)pf.n;
        pf.zc = s->slice_reference
                    ? 0.0
                    : profile_sums(env, pf.n, env + PIECE * (size_t)pf.n, !cells_only);
      }
      // (the reference integrates part by part, pieces that continue one another on one line
      // one by one: the same sums)
      if (cells_only) {
        add_envelope_cells(&c, &pf);
        continue;
      }
      memset(&ps, 0, sizeof ps);
      if (s->slice_reference)
        add_pieces(&c, pf.pc, pf.n, 0, &ps);
      else
        add_envelope(&c, &pf, &ps);
    }
    double mom[M_N];
    plane_moments(&c, &ps, mom);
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
  // per cell: contact, area, normal, depth and the column record; then the hypervolume, which
  // takes each cell's mean depth at the cell's centre
  double wmid = (along_x ? g->y0 - f->c[1] : g->x0 - f->c[0]) + ((double)across + 0.5) * g->cell;
  double maxd = a->maxd, inv2h = f->inv2h;
  // a row inside the grid: its cells' neighbours across it are there, along it but at its ends
  int32_t nalong = along_x ? g->nx : g->ny, nacross = along_x ? g->ny : g->nx;
  // (cells idx in [1, nalong - 1): an unsigned idx - 1 below nin, none where the row is not inner)
  uint32_t nin = across > 0 && across + 1 < nacross && nalong > 2 ? (uint32_t)(nalong - 2) : 0;
  ptrdiff_t up = (ptrdiff_t)g->nx; /* the next row of the grid */
  // (what the loop reads of f and g in locals: the row's sums written in it might alias them)
  double tiny = 1e-15 * wc, exponent = f->exponent;
  int want_columns = f->want_columns, want_normal = f->want_normal;
  // (the row's sums and its columns' place in locals too: the loop's stores might alias them)
  int64_t contact = 0;
  double area = a->area, sgx = a->gx, sgy = a->gy, vsum = a->v;
  tvContactColumn* col =
      want_columns ? s->cols + (size_t)r * (size_t)c.len + s->col_count[r] : NULL;
  hk = hrow + (size_t)k0 * hstride;
  for (int32_t k = 0; k < c.len; k++, hk += hstride) {
    const double* cv = c.cells + CELL_STRIDE * (size_t)k;
    double vol = frac * cv[C_V];
    if (!(vol > tiny)) continue;
    int32_t idx = k0 + k;
    double hr = cv[C_H];
    contact++;
    if (cells_only) vsum += vol * wc;
    double len = frac * cv[C_LEN];
    len = len < wc ? len : wc;
    area += len * wc;
    if (want_normal) {
      // central differences where the four neighbours are known (the row's side checked once),
      // else the careful version
      double gx, gy;
      // (differences of floats are finite in double unless a neighbour is not: one test)
      int inner = (uint32_t)(idx - 1) < nin;
      double dx = 0.0, dy = 0.0;
      if (inner) {
        dx = (double)hk[1] - (double)hk[-1];
        dy = (double)hk[up] - (double)hk[-up];
        inner = isfinite(dx + dy);
      }
      if (inner) {
        gx = dx * inv2h;
        gy = dy * inv2h;
      } else {
        // (through locals of its own: gx, gy then stay in registers)
        double tx, ty;
        tv_gradient_fast(h, g, inv2h, along_x ? idx : across, along_x ? across : idx, &tx, &ty);
        gx = tx;
        gy = ty;
      }
      sgx += gx * len * wc;
      sgy += gy * len * wc;
    }
    double dmax = hr - cv[C_ZLOW];
    maxd = dmax > maxd ? dmax : maxd;
    if (want_columns) {
      col->i = along_x ? idx : across;
      col->j = along_x ? across : idx;
      col->depth = (float)(vol / wc); /* the mean depth over the cell */
      col->z_low = (float)(cz + cv[C_ZLOW]);
      col->area = (float)(len * wc);
      col++;
    }
  }
  a->contact += contact;
  a->v = vsum;
  a->area = area;
  a->gx = sgx;
  a->gy = sgy;
  if (want_columns) s->col_count[r] += (int32_t)contact;
  a->maxd = maxd;
  // the hypervolume over the same cells in the same order, in a loop of its own: the power's
  // call would otherwise spill the loop above's sums at every cell
  if (exponent > 0.0) {
    double hv = a->hv, hx = a->hx, hy = a->hy, hz = a->hz;
    for (int32_t k = 0; k < c.len; k++) {
      const double* cv = c.cells + CELL_STRIDE * (size_t)k;
      double vol = frac * cv[C_V];
      if (!(vol > tiny)) continue;
      double depth = vol / wc, hr = cv[C_H];
      double p = (exponent == 1.0 ? depth : pow(depth, exponent)) * wc * wc;
      double uc = c.ubase + ((double)k + 0.5) * wc;
      hv += p;
      hx += (along_x ? uc : wmid) * p;
      hy += (along_x ? wmid : uc) * p;
      hz += (hr - 0.5 * depth) * p;
    }
    a->hv = hv;
    a->hx = hx;
    a->hy = hy;
    a->hz = hz;
  }
}
