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

/* The lane kernel (engine_lanes.c): its constants for a query's rows. Offsets are from
 * the wheel centre along the world axes; the row's neighbours give the ground's gradient, so
 * the row must not lie on the grid's border nor its columns touch the border. */
#define TV_LANES 4
#define TV_LANE_K 26
typedef struct tvLaneRow {
  int32_t nx;             /* columns in a row of the grid */
  int clean;              /* 1: no no-data cell in the footprint nor next to it */
  int quiet;              /* 1: clean, an upright torus and the ground below its hole:
                             the kernel leaves no column to the column code */
  double xb;              /* dx of the grid's column 0 */
  double cell, cz;        /* cell size, wheel centre height */
  double ax, ay;          /* qy = ax dx + ay dy: position along the axle */
  double inv2h;           /* 1 / (2 cell), central differences */
  int torus;              /* 1 torus, 0 cylinder */
  int tilted;             /* 1: a torus whose axle is not horizontal */
  double r2, Rm, hole;    /* torus: tube^2, core radius, the hole's lowest height -Rm */
  double R2, hwin, hwout; /* cylinder: radius^2; |qy| up to hwin keeps whole cells,
                             from hwout on none */
  /* a tilted torus: the line through (dx, dy) is q0 + z d in wheel coordinates with
   * q0 = dx Rx + dy Ry; its entry solves P^2 = k4 Q (engine_columns.c, torus_line) */
  double Rx[3], Ry[3], d[3], dd, e, inv_e;
  double k4, pc, az;  /* 4 Rm^2, Rm^2 - r^2, the axle's world z */
  double zsafe, zlow; /* one entry below zsafe; the wheel's lowest height */
  /* a clean upright torus: |qy| < qmax, zm = min(zmax, 0) bound its shadow, to whose tangents
   * the kernel trims its rows where cuts is set (engine_lanes.c, tangent_cuts; 1 / cell) */
  double qmax, zm, inv_cell;
  int cuts;
  double cut_c[4], cut_d[4], cut_inv[4]; /* the tangents' bounds of dx (tangent_cuts) */
  /* an upright wheel's rows as row_columns (engine_columns.c) clips them (the kernel): the
   * grid's y0, the centre's y, the rows' reach yext, |p| < pmax; p and qy are a_k dx + lin_b[k]
   * dy with lin_inv[k] = 1 / a_k (0 where a_k vanishes); the footprint's columns i0 .. i1 */
  double y0, cy, yext, pmax, lin_b[2], lin_inv[2];
  int32_t i0, i1;
  const float* h; /* the grid's heights, ny rows */
  int32_t ny;
  /* a tilted torus's rows as arc_clip (engine_columns.c) clips them: its discs (tvAnalytic) */
  int narc;
  const double *arc_x, *arc_y, *arc_r2;
  double k[TV_LANE_K][TV_LANES]; /* the above, broadcast for the lanes (tv_lanes_setup) */
} tvLaneRow;

/* samples of a tilted torus's core arc for the rows' column ranges */
#define TV_ARC_SAMPLES 48

/* An analytic wheel's constants for one query (engine_columns.c). */
typedef struct tvAnalytic {
  tvWheelKind kind;
  int upright;    /* the axle horizontal */
  int lanes;      /* the lane kernel (upright wheels and tilted tori) unless switched off */
  double p0, p1;  /* cylinder radius and width; torus outer radius and tube */
  double Rm, hw;  /* torus core radius; cylinder half width */
  double zsafe;   /* torus: below this relative height a line meets no exit */
  double ax, ay;  /* the axle's world x and y */
  double az;      /* and z */
  double pc, k4;  /* torus: Rm^2 - r^2, 4 Rm^2 */
  double ex, ey;  /* half a cell's extent along the axle, from x and y */
  double pmax;    /* upright: the farthest a penetrated line lies from the axle's plane */
  double qmax;    /* upright: the farthest along the axle */
  double yext;    /* upright: the farthest a row holding such lines lies from the centre */
  int32_t ja, jb; /* the footprint's rows within yext (all of them unless upright) */
  double lin_b[2], lin_inv[2]; /* upright: p and qy are a_k dx + lin_b[k] dy with
                                  lin_inv[k] = 1 / a_k (0 where a_k vanishes) */
  double inv_cell;
  int clean;      /* no no-data cell in the footprint nor next to it */
  tvLaneRow lane; /* the lane kernel's constants, where lanes is set */
  /* a tilted torus: discs (centre offsets, squared radii) whose union covers the shadow of
   * the torus below zmax; narc < 0: no such cover (every column of the box is visited) */
  int narc;
  double arc_x[TV_ARC_SAMPLES], arc_y[TV_ARC_SAMPLES], arc_r2[TV_ARC_SAMPLES];
} tvAnalytic;

/* Geometry of one query, computed once. */
typedef struct tvFrame {
  double R[9];            /* wheel -> world rotation, row-major */
  double c[3];            /* wheel centre, world */
  double d[3];            /* world up (0,0,1) in wheel coordinates: the column direction */
  double rout;            /* bounding radius about the axle */
  double halfw;           /* bounding half width along the axle */
  double zlow;            /* lower bound of the wheel's z, relative to c */
  double zmax;            /* upper bound of the ground's z over the footprint, relative to c */
  double cell;            /* terrain cell */
  double inv2h;           /* 0.5 / cell: central differences */
  double exponent;        /* hypervolume exponent, 0 when off */
  int32_t i0, i1, j0, j1; /* footprint box, cells (inclusive) */
  int want_columns;
  int want_moments; /* 0: the centroid and inertia are not asked for (finish leaves them zero) */
  int want_normal;  /* 0: nor is the normal (mesh rows leave out the slopes; finish, the normal) */
  tvAnalytic an;    /* cylinder and torus wheels: tv_analytic_frame */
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
  double* vert_uwz;     /* per mesh vertex: its (u, w, z) this query, valid where stamped */
  uint32_t* vert_stamp; /* per mesh vertex: the query (vert_gen) that transformed it */
  size_t vert_cap, vert_stamp_cap;
  uint32_t vert_gen;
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
  double* cellbuf; /* per cell of a row, per worker: slice sums */
  size_t cellbuf_cap;
  double* cell_u; /* the cells' edges along the rows (the same for every row), relative to the
                     centre */
  size_t cell_u_cap;
  double* env; /* per worker: the lower-envelope pieces of one plane */
  size_t env_cap, env_stride;
  /* lane kernel of analytic wheels: per worker, one row group's column outputs */
  double *lane_z0, *lane_z1;
  int64_t* lane_flag;
  size_t lane_z0_cap, lane_z1_cap, lane_flag_cap, lane_stride;
  /* the lane kernel's groups and their sums, where one call runs a query's items at once */
  struct tvLaneGroup* lane_group;
  struct tvLaneSums* lane_sums;
  size_t lane_group_cap, lane_sums_cap;
  /* the template: one plane's segments (solid) or envelope (envelope mode), which every plane
   * w in (tmpl_lo, tmpl_hi) sees shifted by (w - tmpl_w) (tmpl_su, tmpl_sz) in (u, z) */
  double* tmpl;
  size_t tmpl_cap;
  int32_t tmpl_n;     /* its segments or pieces; 0: no template this query */
  int32_t tmpl_count; /* the planes of the last query taken from it (tests read it) */
  double tmpl_w, tmpl_lo, tmpl_hi, tmpl_su, tmpl_sz;
  double tmpl_zc;           /* envelope mode: the template's lowest z; its sums follow its pieces */
  int32_t tmpl_j0, tmpl_j1; /* envelope mode: its pieces [j0, j1] hold every plane's first one
                               ending past the rows' start */
  int slice_reference;      /* tests: 1 cuts every plane itself (no template), part by part */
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

/* The square root of x where x > 0, else 0 (NaN too): sqrt(fmax(0, x)) without libm's fmax,
 * a call. */
static inline double tv_sqrt_pos(double x) {
  return sqrt(x > 0.0 ? x : 0.0);
}

/* The wheel plane's directions for axle a (world): f1 the most downward, f2 = a x f1
 * horizontal; returns cg = sqrt(1 - a_z^2), the cosine of the camber. Below 1e-9 the wheel
 * lies flat and has no most downward direction: f1, f2 are then the world x and y. */
static inline double tv_wheel_plane_dirs(const double a[3], double f1[3], double f2[3]) {
  double cg = tv_sqrt_pos(1.0 - a[2] * a[2]);
  if (cg < 1e-9) {
    f1[0] = 1.0, f1[1] = 0.0, f1[2] = 0.0;
    f2[0] = 0.0, f2[1] = 1.0, f2[2] = 0.0;
    return cg;
  }
  f1[0] = (a[2] * a[0]) / cg;
  f1[1] = (a[2] * a[1]) / cg;
  f1[2] = (-1.0 + a[2] * a[2]) / cg;
  f2[0] = a[1] * f1[2] - a[2] * f1[1];
  f2[1] = a[2] * f1[0] - a[0] * f1[2];
  f2[2] = a[0] * f1[1] - a[1] * f1[0];
  return cg;
}

/* Gradient of the terrain at cell (i, j) by central differences (one-sided at borders and next
 * to no-data, zero where nothing is known). */
void tv_terrain_gradient(const float* h, int32_t nx, int32_t ny, double cell, int32_t i, int32_t j,
                         double* gx, double* gy);

/* central differences inside the grid where all four neighbours are known, else the careful
 * version; inv2h is 0.5 / cell, formed once by the caller */
static inline void tv_gradient_fast(const float* h, const tvGrid* g, double inv2h, int32_t i,
                                    int32_t j, double* gx, double* gy) {
  if (i > 0 && j > 0 && i + 1 < g->nx && j + 1 < g->ny) {
    size_t k = (size_t)j * (size_t)g->nx + (size_t)i;
    float l = h[k - 1], r = h[k + 1], d = h[k - (size_t)g->nx], u = h[k + (size_t)g->nx];
    if (isfinite(l + r + d + u)) {
      double inv = inv2h;
      *gx = ((double)r - (double)l) * inv;
      *gy = ((double)u - (double)d) * inv;
      return;
    }
  }
  tv_terrain_gradient(h, g->nx, g->ny, g->cell, i, j, gx, gy);
}

/* one row's columns for the lane kernel: off the grid's border (the kernel reads every
 * column's four neighbours) */
typedef struct tvLaneSpan {
  const float* row; /* the row's heights; the rows below and above are nx away */
  double dy;        /* the row's offset from the wheel centre */
  int32_t i, n;     /* columns i .. i + n - 1 */
  int32_t off;      /* where the row's outputs start in the buffers, a multiple of TV_LANES */
  int32_t special;  /* out: its columns flagged 2 */
} tvLaneSpan;

/* running sums of the simple columns, lane by lane (TV_LANES each), unweighted: times the cell
 * area they make the metrics. Lengths and their moments (y moments through each row's dy), the
 * z^2 and z^3 differences and their moments, the count, the gradients, the largest depth, the
 * no-data columns. */
typedef struct tvLaneSums {
  double len[TV_LANES], xlen[TV_LANES], xxlen[TV_LANES];
  double ylen[TV_LANES], yylen[TV_LANES], xylen[TV_LANES];
  double z2[TV_LANES], xz2[TV_LANES], yz2[TV_LANES], z3[TV_LANES];
  double n[TV_LANES], gx[TV_LANES], gy[TV_LANES], maxd[TV_LANES], nodata[TV_LANES];
  int32_t special; /* the spans' columns flagged 2, all told */
} tvLaneSums;

/* analytic wheels go in groups of rows: item k is rows k TV_ROW_GROUP ... into acc[k] */
#define TV_ROW_GROUP 8

/* One row group for the lane kernel: the caller sets rows j .. j + nrows - 1, the kernel clips
 * them (the bits of row_columns, engine_columns.c, four rows at a time; where cuts is set, the
 * columns it runs trimmed to the shadow's tangents) and sets the rest. */
typedef struct tvLaneGroup {
  int32_t j, nrows;
  tvLaneSpan spans[TV_ROW_GROUP]; /* the rows off the grid's border the kernel runs */
  int32_t span_row[TV_ROW_GROUP]; /* each span's row, from j */
  int nspans;
  int32_t border_row[TV_ROW_GROUP]; /* rows on the grid's border: the column code's */
  int nborder;
  int64_t visited; /* the columns row_columns gives */
} tvLaneGroup;

/* The groups gr[0 .. ngroups - 1] in turn, each's spans in turn: sets ls[g] to the sums of
 * group g's simple columns and writes per column, from the span's off, a flag (1 simple, 2 for
 * the general code, 0 not penetrated) and, where store is set, its interval (z0, z1). The
 * buffers hold one group's spans, each's n rounded up to TV_LANES: more than one group only
 * where the kernel leaves no column and stores nothing (tvLaneRow.quiet, store 0). */
void tv_lanes_rows(const tvLaneRow* u, tvLaneGroup* gr, int ngroups, int store, tvLaneSums* ls,
                   double* z0, double* z1, int64_t* flag);

/* Fill u->k from the constants above it: once a query's constants are set. */
void tv_lanes_setup(tvLaneRow* u);

/* 1 where the lane kernel runs on whole vector registers (x86-64 with AVX2), else 0: then the
 * engine keeps to the column code. */
int tv_lanes_available(void);

/* The lanes' sums, weighted by the cell area cA, added to an accumulator in lane order. */
void tv_lanes_fold(const tvLaneSums* ls, double cA, tvAcc* acc);

/* The analytic constants of a cylinder or torus wheel for a frame whose footprint is set. */
void tv_analytic_frame(const tvTerrain* t, const tvWheel* w, tvMeshMethod method, tvFrame* f);

/* Row kernels: fill acc (and the row's columns) for footprint row r. */
void tv_rows_analytic(const tvTerrain* t, const tvFrame* f, tvContactScratch* s, int32_t item,
                      int nitems, int worker);
/* doubles (and flags) per worker that tv_rows_analytic's lane buffers need for this frame */
size_t tv_lane_stride(const tvFrame* f);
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
