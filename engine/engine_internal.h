/* engine_internal.h: what the engine's files share: the frame of a query, per-row sums and
 * the scratch layout. */
#ifndef TV_ENGINE_INTERNAL_H
#define TV_ENGINE_INTERNAL_H

#include <math.h>

#include "tv_engine.h"

/* Sums of one row of the footprint. Positions are offsets from the wheel centre along the
 * world axes, so the sums keep their precision far from the terrain origin. */
typedef struct tvAcc {
  double v;                            /* volume */
  double sx, sy, sz;                   /* first moments */
  double sxx, syy, szz, sxy, sxz, syz; /* second moments */
  double area;
  double gx, gy;         /* area-weighted height gradient, for the normal */
  double hv, hx, hy, hz; /* hypervolume and its first moments */
  double maxd;
  int64_t visited, contact, nodata;
} tvAcc;

/* Geometry of one query, computed once. */
typedef struct tvFrame {
  double R[9];            /* wheel -> world rotation, row-major */
  double c[3];            /* wheel centre, world */
  double d[3];            /* world up (0,0,1) in wheel coordinates: the column direction */
  double rout;            /* bounding radius about the axle */
  double halfw;           /* bounding half width along the axle */
  double zlow;            /* lower bound of the wheel's z, relative to c */
  double cell;            /* terrain cell */
  double exponent;        /* hypervolume exponent, 0 when off */
  int32_t i0, i1, j0, j1; /* footprint box, cells (inclusive) */
  int want_columns;
} tvFrame;

struct tvContactScratch {
  /* per-row sums and columns */
  tvAcc* acc;
  size_t acc_cap;
  tvContactColumn* cols; /* row r owns slots [r * row_len, (r + 1) * row_len) */
  int32_t* col_count;    /* per row */
  size_t cols_cap, count_cap;
  tvContactColumn* out_cols; /* compacted, in row order */
  size_t out_cap, nout;
  /* slicing of mesh wheels (engine_slice.c) */
  uint32_t* cand;
  size_t cand_cap;
  struct tvSliceFace* face; /* the candidate faces reaching below the ground, prepared */
  size_t face_cap, nface;
  size_t nwide;            /* cand[0, nwide): the long faces (every plane tries them), by u */
  int32_t* row_face_start; /* per row: its range in row_faces */
  size_t row_face_start_cap;
  uint32_t* row_faces; /* the other faces, under each row whose planes they may cut */
  size_t row_faces_cap;
  int32_t* plane_start; /* per row: its slicing planes */
  size_t plane_start_cap;
  double* plane_w; /* per plane: its position across the rows, relative to the centre */
  size_t plane_w_cap;
  double* row_share; /* per row: the share of the row's width each of its planes stands for */
  size_t row_share_cap;
  int32_t nplanes;
  double* seg; /* per worker: the segments of one plane (u0, z0, u1, z1, sign, slope) */
  size_t seg_cap, seg_stride;
  double* cellbuf; /* per cell of the footprint: slice sums */
  size_t cellbuf_cap;
  double* env; /* per worker: the lower-envelope pieces of one plane */
  size_t env_cap, env_stride;
};

/* Grow a buffer to hold n elements of size sz; 0 on success. */
int tv_grow(void** p, size_t* cap, size_t n, size_t sz);

/* Add a column interval [z0, z1] (relative to the centre) at offset (dx, dy), weighted by the
 * column's area, to a row's sums. */
static inline void tv_acc_column(tvAcc* a, const tvFrame* f, double dx, double dy, double z0,
                                 double z1, double weight) {
  double l = z1 - z0;
  double iz = 0.5 * (z1 * z1 - z0 * z0) * weight;
  double izz = (z1 * z1 * z1 - z0 * z0 * z0) * (weight / 3.0);
  double spread = f->cell * f->cell / 12.0; /* a cell's own extent: its second moment */
  double lw = l * weight;
  a->v += lw;
  a->sx += dx * lw;
  a->sy += dy * lw;
  a->sz += iz;
  a->sxx += (dx * dx + spread) * lw;
  a->syy += (dy * dy + spread) * lw;
  a->szz += izz;
  a->sxy += dx * dy * lw;
  a->sxz += dx * iz;
  a->syz += dy * iz;
}

/* Gradient of the terrain at cell (i, j) by central differences (one-sided at borders and next
 * to no-data, zero where nothing is known). */
void tv_terrain_gradient(const float* h, int32_t nx, int32_t ny, double cell, int32_t i, int32_t j,
                         double* gx, double* gy);

/* central differences inside the grid where all four neighbours are known, else the careful
 * version */
static inline void tv_gradient_fast(const float* h, const tvGrid* g, int32_t i, int32_t j,
                                    double* gx, double* gy) {
  if (i > 0 && j > 0 && i + 1 < g->nx && j + 1 < g->ny) {
    size_t k = (size_t)j * (size_t)g->nx + (size_t)i;
    float l = h[k - 1], r = h[k + 1], d = h[k - (size_t)g->nx], u = h[k + (size_t)g->nx];
    if (isfinite(l + r + d + u)) {
      double inv = 0.5 / g->cell;
      *gx = ((double)r - (double)l) * inv;
      *gy = ((double)u - (double)d) * inv;
      return;
    }
  }
  tv_terrain_gradient(h, g->nx, g->ny, g->cell, i, j, gx, gy);
}

/* Row kernels: fill acc (and the row's columns) for footprint row r. */
void tv_rows_analytic(const tvTerrain* t, const tvWheel* w, const tvFrame* f, tvContactScratch* s,
                      int32_t r);
void tv_rows_rays(const tvTerrain* t, const tvWheel* w, const tvFrame* f, tvContactScratch* s,
                  int32_t r, int k);

/* Mesh slicing: prepare (serial: candidate triangles, planes), then rows, each on one of
 * `workers` workers (worker is the calling thread's number: it owns one plane's buffers). Returns
 * the number of rows along the slicing direction and sets *along_x. */
int tv_slice_prepare(const tvTerrain* t, const tvWheel* w, tvFrame* f, tvContactScratch* s,
                     int* along_x, int32_t* nrows, int workers, tvError* err);
void tv_slice_row(const tvTerrain* t, const tvFrame* f, tvContactScratch* s, int along_x, int32_t r,
                  tvMeshMode mode, int worker);

#endif
