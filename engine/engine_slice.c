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

/* per segment: u0, z0, u1, z1 (u0 < u1) and the sign of its contribution */
#define SEG_STRIDE 5
/* envelope scratch per row: up to 4 n + 8 pieces of 4 doubles, then 2 n breakpoints */
#define ENV_PER_SEG 18
#define ENV_PER_ROW 32
/* per cell of a row: volume per unit width, penetrated length, u moment, z moment, min z */
#define CELL_STRIDE 5

static double wrap(double a) {
  while (a >= TV_PI) a -= 2 * TV_PI;
  while (a < -TV_PI) a += 2 * TV_PI;
  return a;
}

/* lexicographic order of two points, to cut a shared edge the same way from both sides */
static int before(const double* p, const double* q) {
  for (int k = 0; k < 3; k++) {
    if (p[k] < q[k]) return 1;
    if (p[k] > q[k]) return 0;
  }
  return 0;
}

/* where edge pq crosses the plane w = W (p, q as (u, w, z)) */
static void cut(const double* p, const double* q, double W, double* u, double* z) {
  if (before(q, p)) {
    const double* t = p;
    p = q;
    q = t;
  }
  double t = (W - p[1]) / (q[1] - p[1]);
  *u = p[0] + t * (q[0] - p[0]);
  *z = p[2] + t * (q[2] - p[2]);
}

int tv_slice_prepare(const tvTerrain* t, const tvWheel* w, tvFrame* f, tvContactScratch* s,
                     int* along_x, int32_t* nrows, tvError* err) {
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
    if (kappa >= 1.0) window = -1.0;
    else if (kappa > -1.0) window = acos(kappa) + mv.bin_halfspan + 2 * TV_PI / mv.nbins;
  }
  // candidate triangles: the bins of that sector, and the wide ones
  size_t need = (size_t)mv.ntris;
  if (tv_grow((void**)&s->cand, &s->cand_cap, need, sizeof(uint32_t)) ||
      tv_grow((void**)&s->vstamp, &s->vcap, (size_t)mv.nverts, sizeof(uint32_t)))
    return tv_error_set(err, TV_ERR_NOMEM, "contact: cannot grow mesh scratch");
  if (tv_grow((void**)&s->vworld, &s->vworld_cap, 3 * (size_t)mv.nverts, sizeof(double)))
    return tv_error_set(err, TV_ERR_NOMEM, "contact: cannot grow mesh scratch");
  if (++s->stamp == 0) {
    memset(s->vstamp, 0, sizeof(uint32_t) * s->vcap);
    s->stamp = 1;
  }
  size_t nc = 0;
  if (window >= TV_PI) {
    for (uint32_t k = 0; k < mv.ntris; k++) s->cand[nc++] = k;
  } else if (window > 0) {
    int32_t nb = (int32_t)mv.nbins;
    double bw = 2 * TV_PI / nb;
    int32_t b0 = (int32_t)floor((wrap(phid - window) + TV_PI) / bw);
    int32_t span = (int32_t)ceil(2 * window / bw) + 1;
    if (span > nb) span = nb;
    for (int32_t q = 0; q < span; q++) {
      int32_t b = ((b0 + q) % nb + nb) % nb;
      for (uint32_t k = mv.bin_start[b]; k < mv.bin_start[b + 1]; k++) s->cand[nc++] = mv.bin_tris[k];
    }
    for (uint32_t k = 0; k < mv.nwide; k++) s->cand[nc++] = mv.wide_tris[k];
  }
  if (tv_grow((void**)&s->tri, &s->tri_cap, 10 * (nc ? nc : 1), sizeof(double)) ||
      tv_grow((void**)&s->seg_count, &s->seg_rows_cap, (size_t)*nrows + 1, sizeof(int32_t)) ||
      tv_grow((void**)&s->seg_start, &s->seg_start_cap, (size_t)*nrows + 1, sizeof(int32_t)))
    return tv_error_set(err, TV_ERR_NOMEM, "contact: cannot grow mesh scratch");

  // transform the candidates (each vertex once) and keep those reaching below zcut
  double wbase = (ax ? g->y0 - f->c[1] : g->x0 - f->c[0]) + 0.5 * g->cell;
  size_t nt = 0;
  memset(s->seg_count, 0, sizeof(int32_t) * ((size_t)*nrows + 1));
  for (size_t k = 0; k < nc; k++) {
    const uint32_t* tri = mv.tris + 3 * (size_t)s->cand[k];
    double P[3][3];
    for (int v = 0; v < 3; v++) {
      uint32_t id = tri[v];
      double* wv = s->vworld + 3 * (size_t)id;
      if (s->vstamp[id] != s->stamp) {
        const double* p = mv.verts + 3 * (size_t)id;
        double x = R[0] * p[0] + R[1] * p[1] + R[2] * p[2];
        double y = R[3] * p[0] + R[4] * p[1] + R[5] * p[2];
        double z = R[6] * p[0] + R[7] * p[1] + R[8] * p[2];
        wv[0] = ax ? x : y; /* u: along the row */
        wv[1] = ax ? y : x; /* w: across */
        wv[2] = z;
        s->vstamp[id] = s->stamp;
      }
      memcpy(P[v], wv, sizeof P[v]);
    }
    double zmin = fmin(P[0][2], fmin(P[1][2], P[2][2]));
    if (zmin >= zcut) continue;
    // which way the face looks decides entry or exit (solid mode); swapping u and w mirrors
    double nz = (P[1][0] - P[0][0]) * (P[2][1] - P[0][1]) - (P[1][1] - P[0][1]) * (P[2][0] - P[0][0]);
    if (!ax) nz = -nz;
    if (nz == 0.0) continue; /* vertical: no extent along any column */
    double wmin = fmin(P[0][1], fmin(P[1][1], P[2][1])), wmax = fmax(P[0][1], fmax(P[1][1], P[2][1]));
    int32_t ra = (int32_t)ceil((wmin - wbase) / g->cell) - r0;
    int32_t rb = (int32_t)floor((wmax - wbase) / g->cell) - r0;
    if (ra < 0) ra = 0;
    if (rb > *nrows - 1) rb = *nrows - 1;
    if (ra > rb) continue;
    double* out = s->tri + 10 * nt++;
    memcpy(out, P, 9 * sizeof(double));
    out[9] = nz < 0 ? 1.0 : -1.0;
    for (int32_t r = ra; r <= rb; r++) s->seg_count[r]++;
  }
  // one slot per (triangle, row) pair; rows fill their own range
  int32_t total = 0;
  for (int32_t r = 0; r < *nrows; r++) {
    s->seg_start[r] = total;
    total += s->seg_count[r];
  }
  s->seg_start[*nrows] = total;
  if (tv_grow((void**)&s->seg, &s->seg_cap, SEG_STRIDE * (size_t)(total ? total : 1), sizeof(double)))
    return tv_error_set(err, TV_ERR_NOMEM, "contact: cannot grow the segment buffer to %d", total);
  memset(s->seg_count, 0, sizeof(int32_t) * (size_t)*nrows);
  for (size_t k = 0; k < nt; k++) {
    const double* T = s->tri + 10 * k;
    const double* A = T;
    const double* B = T + 3;
    const double* C = T + 6;
    double wmin = fmin(A[1], fmin(B[1], C[1])), wmax = fmax(A[1], fmax(B[1], C[1]));
    int32_t ra = (int32_t)ceil((wmin - wbase) / g->cell) - r0;
    int32_t rb = (int32_t)floor((wmax - wbase) / g->cell) - r0;
    if (ra < 0) ra = 0;
    if (rb > *nrows - 1) rb = *nrows - 1;
    for (int32_t r = ra; r <= rb; r++) {
      double W = wbase + (double)(r + r0) * g->cell;
      int sa = A[1] >= W, sb = B[1] >= W, sc = C[1] >= W;
      if (sa == sb && sb == sc) continue;
      double u[2], z[2];
      int n = 0;
      if (sa != sb) cut(A, B, W, &u[n], &z[n]), n++;
      if (sb != sc) cut(B, C, W, &u[n], &z[n]), n++;
      if (sc != sa && n < 2) cut(C, A, W, &u[n], &z[n]), n++;
      if (n != 2 || u[0] == u[1]) continue;
      double* sg = s->seg + SEG_STRIDE * (size_t)(s->seg_start[r] + s->seg_count[r]++);
      int lo = u[0] < u[1] ? 0 : 1;
      sg[0] = u[lo];
      sg[1] = z[lo];
      sg[2] = u[1 - lo];
      sg[3] = z[1 - lo];
      sg[4] = T[9];
    }
  }
  // per-cell sums and envelope pieces for every row
  int32_t row_len = ax ? f->i1 - f->i0 + 1 : f->j1 - f->j0 + 1;
  size_t cells = (size_t)*nrows * (size_t)row_len;
  if (tv_grow((void**)&s->cellbuf, &s->cellbuf_cap, CELL_STRIDE * cells, sizeof(double)) ||
      tv_grow((void**)&s->env, &s->env_cap, ENV_PER_SEG * (size_t)total + ENV_PER_ROW * (size_t)*nrows,
              sizeof(double)))
    return tv_error_set(err, TV_ERR_NOMEM, "contact: cannot grow slice scratch");
  return TV_OK;
}

/* exact integrals of one linear piece of the surface over [p, q] inside a cell of height h:
 * only where the surface is below the ground */
static void piece(double p, double q, double zp, double zq, double h, double sign, double* cellv,
                  double* mom) {
  double dp = h - zp, dq = h - zq;
  if (dp <= 0 && dq <= 0) return;
  if (dp < 0 || dq < 0) {
    // clip at the point where the surface crosses the ground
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
  double i0 = 0.5 * L * (dp + dq);
  double i1 = L * (p * (2 * dp + dq) + q * (dp + 2 * dq)) / 6.0;
  double i2 = L * (p * p * dp / 4 + (p * p * dq + 2 * p * q * dp) / 12 + (2 * p * q * dq + q * q * dp) / 12 +
                   q * q * dq / 4);
  double d2 = L * (dp * dp + dp * dq + dq * dq) / 3.0;
  double d3 = L * (dp * dp * dp + dp * dp * dq + dp * dq * dq + dq * dq * dq) / 4.0;
  double ud2 = L * (p * dp * dp / 4 + (2 * p * dp * dq + q * dp * dp) / 12 +
                    (p * dq * dq + 2 * q * dp * dq) / 12 + q * dq * dq / 4);
  double iz = h * i0 - 0.5 * d2;               /* integral of (h^2 - z^2) / 2 */
  double izz = h * h * i0 - h * d2 + d3 / 3.0; /* integral of (h^3 - z^3) / 3 */
  double iuz = h * i1 - 0.5 * ud2;
  cellv[0] += sign * i0;
  cellv[1] += sign > 0 ? L : 0.0;
  cellv[2] += sign * i1;
  cellv[3] += sign * iz;
  if (fmin(zp, zq) < cellv[4]) cellv[4] = fmin(zp, zq);
  mom[0] += sign * i0;
  mom[1] += sign * i1;
  mom[2] += sign * i2;
  mom[3] += sign * iz;
  mom[4] += sign * izz;
  mom[5] += sign * iuz;
}

typedef struct RowCtx {
  const float* h;
  int32_t nx;
  int ax;
  int32_t r;     /* footprint row */
  int32_t k0;    /* first cell index along the row (i0 or j0) */
  int32_t len;   /* cells along the row */
  double ubase;  /* u of the lower edge of the row's first cell, relative to the centre */
  double cell, cz;
  double* cells; /* CELL_STRIDE per cell */
  double mom[6]; /* row sums per unit width: i0, i1, i2, iz, izz, iuz */
} RowCtx;

/* spread a linear piece [u0, u1] over the cells it crosses */
static void add_piece(RowCtx* c, const float* hrow, size_t hstride, double u0, double z0,
                      double u1, double z1, double sign) {
  double s = (z1 - z0) / (u1 - u0);
  int32_t ka = (int32_t)floor((u0 - c->ubase) / c->cell);
  int32_t kb = (int32_t)floor((u1 - c->ubase) / c->cell);
  if (ka < 0) ka = 0;
  if (kb > c->len - 1) kb = c->len - 1;
  for (int32_t k = ka; k <= kb; k++) {
    double lo = c->ubase + k * c->cell, hi = lo + c->cell;
    double p = u0 > lo ? u0 : lo, q = u1 < hi ? u1 : hi;
    if (!(q > p)) continue;
    double hz = hrow[(size_t)(c->k0 + k) * hstride];
    if (hz != hz) continue;
    double zp = z0 + s * (p - u0), zq = z0 + s * (q - u0);
    piece(p, q, zp, zq, hz - c->cz, sign, c->cells + CELL_STRIDE * (size_t)k, c->mom);
  }
}

/* sort a few nearly sorted values in place */
static void sort_small(double* v, int32_t n) {
  for (int32_t i = 1; i < n; i++) {
    double x = v[i];
    int32_t j = i - 1;
    while (j >= 0 && v[j] > x) {
      v[j + 1] = v[j];
      j--;
    }
    v[j + 1] = x;
  }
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

#define MAX_ACTIVE 64

/* lower envelope of the row's segments (sorted by start), as pieces (u0, z0, u1, z1) */
static int32_t envelope(const double* seg, int32_t n, double* bp, double* env, int32_t max_pieces) {
  int32_t nb = 0;
  for (int32_t k = 0; k < n; k++) {
    bp[nb++] = seg[SEG_STRIDE * k];
    bp[nb++] = seg[SEG_STRIDE * k + 2];
  }
  sort_small(bp, nb);
  int32_t active[MAX_ACTIVE], na = 0, next = 0, ne = 0;
  for (int32_t e = 0; e + 1 < nb; e++) {
    double a = bp[e], b = bp[e + 1];
    if (!(b > a)) continue;
    // active: segments with start <= a < end; each then covers all of [a, b]
    int32_t m = 0;
    for (int32_t q = 0; q < na; q++)
      if (seg[SEG_STRIDE * active[q] + 2] > a) active[m++] = active[q];
    na = m;
    while (next < n && seg[SEG_STRIDE * next] <= a) {
      if (seg[SEG_STRIDE * next + 2] > a && na < MAX_ACTIVE) active[na++] = next;
      next++;
    }
    if (na == 0) continue;
    // follow the lowest active segment across [a, b], switching where another dips below
    double x = a;
    for (int guard = 0; x < b && guard <= na; guard++) {
      int32_t best = -1;
      double bz = INFINITY, bs = 0;
      for (int32_t q = 0; q < na; q++) {
        const double* sg = seg + SEG_STRIDE * active[q];
        double sl = (sg[3] - sg[1]) / (sg[2] - sg[0]);
        double zx = sg[1] + sl * (x - sg[0]);
        if (zx < bz || (zx == bz && sl < bs)) {
          bz = zx;
          bs = sl;
          best = active[q];
        }
      }
      double xn = b;
      for (int32_t q = 0; q < na; q++) {
        if (active[q] == best) continue;
        const double* sg = seg + SEG_STRIDE * active[q];
        double sl = (sg[3] - sg[1]) / (sg[2] - sg[0]);
        if (sl >= bs) continue;
        double xc = x + (sg[1] + sl * (x - sg[0]) - bz) / (bs - sl);
        if (xc > x && xc < xn) xn = xc;
      }
      if (ne >= max_pieces) return ne;
      double* pc = env + 4 * ne++;
      pc[0] = x;
      pc[1] = bz;
      pc[2] = xn;
      pc[3] = bz + bs * (xn - x);
      x = xn;
    }
  }
  return ne;
}

void tv_slice_row(const tvTerrain* t, const tvFrame* f, tvContactScratch* s, int along_x,
                  int32_t r, tvMeshMode mode) {
  const tvGrid* g = tv_terrain_grid(t);
  const float* h = tv_terrain_heights_const(t);
  tvAcc* a = &s->acc[r];
  RowCtx c;
  memset(&c, 0, sizeof c);
  c.ax = along_x;
  c.r = r;
  c.nx = g->nx;
  c.cell = g->cell;
  c.cz = f->c[2];
  int32_t across = along_x ? f->j0 + r : f->i0 + r;
  c.k0 = along_x ? f->i0 : f->j0;
  c.len = along_x ? f->i1 - f->i0 + 1 : f->j1 - f->j0 + 1;
  c.ubase = (along_x ? g->x0 - f->c[0] : g->y0 - f->c[1]) + (double)c.k0 * g->cell;
  double wr = (along_x ? g->y0 - f->c[1] : g->x0 - f->c[0]) + ((double)across + 0.5) * g->cell;
  // heights along the row: a base pointer and a stride
  const float* hrow = along_x ? h + (size_t)across * (size_t)g->nx : h + (size_t)across;
  size_t hstride = along_x ? 1 : (size_t)g->nx;
  c.cells = s->cellbuf + CELL_STRIDE * (size_t)r * (size_t)c.len;
  for (int32_t k = 0; k < c.len; k++) {
    double* cv = c.cells + CELL_STRIDE * (size_t)k;
    cv[0] = cv[1] = cv[2] = cv[3] = 0.0;
    cv[4] = INFINITY;
  }
  double* seg = s->seg + SEG_STRIDE * (size_t)s->seg_start[r];
  int32_t n = s->seg_count[r];
  a->visited += c.len;
  for (int32_t k = 0; k < c.len; k++) {
    float hz = hrow[(size_t)(c.k0 + k) * hstride];
    if (hz != hz) a->nodata++;
  }
  if (mode == TV_MESH_SOLID) {
    for (int32_t k = 0; k < n; k++) {
      const double* sg = seg + SEG_STRIDE * k;
      add_piece(&c, hrow, hstride, sg[0], sg[1], sg[2], sg[3], sg[4]);
    }
  } else if (n > 0) {
    double* env = s->env + ENV_PER_SEG * (size_t)s->seg_start[r] + ENV_PER_ROW * (size_t)r;
    int32_t max_pieces = 4 * n + 8;
    double* bp = env + 4 * (size_t)max_pieces;
    sort_segments(seg, n);
    int32_t ne = envelope(seg, n, bp, env, max_pieces);
    for (int32_t k = 0; k < ne; k++) {
      const double* pc = env + 4 * k;
      add_piece(&c, hrow, hstride, pc[0], pc[1], pc[2], pc[3], 1.0);
    }
  }
  // row sums (per unit width) times the row's width, mapped back onto x and y
  double wc = g->cell;
  double V = wc * c.mom[0], U1 = wc * c.mom[1], U2 = wc * c.mom[2], Z1 = wc * c.mom[3];
  double Z2 = wc * c.mom[4], UZ = wc * c.mom[5];
  double W1 = wr * V, W2 = (wr * wr + wc * wc / 12.0) * V, UW = wr * U1, WZ = wr * Z1;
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
  // per cell: contact, area, normal, depth, hypervolume and the column record
  int32_t row_len = c.len;
  for (int32_t k = 0; k < c.len; k++) {
    const double* cv = c.cells + CELL_STRIDE * (size_t)k;
    if (!(cv[0] > 1e-15 * g->cell)) continue;
    int32_t idx = c.k0 + k;
    int32_t i = along_x ? idx : across, j = along_x ? across : idx;
    double hr = (double)hrow[(size_t)idx * hstride] - f->c[2];
    a->contact++;
    double len = cv[1] < g->cell ? cv[1] : g->cell;
    a->area += len * wc;
    double gx, gy;
    tv_terrain_gradient(h, g->nx, g->ny, g->cell, i, j, &gx, &gy);
    a->gx += gx * len * wc;
    a->gy += gy * len * wc;
    if (hr - cv[4] > a->maxd) a->maxd = hr - cv[4];
    double depth = cv[0] / g->cell; /* mean over the cell */
    if (f->exponent > 0.0) {
      double p = (f->exponent == 1.0 ? depth : pow(depth, f->exponent)) * g->cell * wc;
      double uc = cv[2] / cv[0], zc = cv[3] / cv[0];
      a->hv += p;
      a->hx += (along_x ? uc : wr) * p;
      a->hy += (along_x ? wr : uc) * p;
      a->hz += zc * p;
    }
    if (f->want_columns) {
      tvContactColumn* col = s->cols + (size_t)r * (size_t)row_len + (size_t)s->col_count[r]++;
      col->i = i;
      col->j = j;
      col->depth = (float)depth;
      col->z_low = (float)(f->c[2] + cv[4]);
    }
  }
}
