/* engine_contact.c: the contact query: frame, footprint, row dispatch and the fixed-order sum. */
#include <math.h>
#include <omp.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "engine_internal.h"

tvContactOptions tv_contact_options_default(void) {
  tvContactOptions o;
  o.exponent = 0.0;
  o.want_columns = 0;
  o.want_moments = 1;
  o.want_normal = 1;
  o.method = TV_METHOD_AUTO;
  o.rays_per_cell = 1;
  o.threads = 1;
  return o;
}

int tv_grow(void** p, size_t* cap, size_t n, size_t sz) {
  if (n <= *cap) return 0;
  size_t nc = *cap ? *cap : 64;
  while (nc < n) nc *= 2;
  void* q = realloc(*p, nc * sz);
  if (!q) return -1;
  *p = q;
  *cap = nc;
  return 0;
}

tvContactScratch* tv_contact_scratch_create(void) {
  return calloc(1, sizeof(tvContactScratch));
}

void tv_contact_scratch_destroy(tvContactScratch* s) {
  if (!s) return;
  free(s->acc);
  free(s->cols);
  free(s->col_count);
  free(s->out_cols);
  free(s->cand);
  free(s->face);
  free(s->vert_uwz);
  free(s->vert_stamp);
  free(s->row_face_start);
  free(s->row_faces);
  free(s->plane_start);
  free(s->plane_w);
  free(s->row_share);
  free(s->seg);
  free(s->cellbuf);
  free(s->cell_u);
  free(s->env);
  free(s->lane_z0);
  free(s->lane_z1);
  free(s->lane_flag);
  free(s->lane_group);
  free(s->lane_sums);
  free(s->tmpl);
  free(s);
}

const tvContactColumn* tv_contact_columns(const tvContactScratch* s, size_t* n) {
  *n = s->nout;
  return s->out_cols;
}

void tv_terrain_gradient(const float* h, int32_t nx, int32_t ny, double cell, int32_t i, int32_t j,
                         double* gx, double* gy) {
  size_t k = (size_t)j * (size_t)nx + (size_t)i;
  double h0 = h[k];
  double hl = i > 0 ? h[k - 1] : NAN, hr = i + 1 < nx ? h[k + 1] : NAN;
  double hd = j > 0 ? h[k - (size_t)nx] : NAN, hu = j + 1 < ny ? h[k + (size_t)nx] : NAN;
  // central where both neighbours are known, one-sided next to the border or no-data
  if (isfinite(hl) && isfinite(hr))
    *gx = (hr - hl) / (2 * cell);
  else if (isfinite(hr))
    *gx = (hr - h0) / cell;
  else if (isfinite(hl))
    *gx = (h0 - hl) / cell;
  else
    *gx = 0.0;
  if (isfinite(hd) && isfinite(hu))
    *gy = (hu - hd) / (2 * cell);
  else if (isfinite(hu))
    *gy = (hu - h0) / cell;
  else if (isfinite(hd))
    *gy = (h0 - hd) / cell;
  else
    *gy = 0.0;
}

/* rotation, centre and the bounding cylinder of the wheel in this pose */
static int make_frame(const tvTerrain* t, const tvWheel* w, const tvPose* pose,
                      const tvContactOptions* o, tvFrame* f, tvError* err) {
  if (!tv_all_finite(pose->pos, 3) || !tv_all_finite(pose->quat, 4))
    return tv_error_set(err, TV_ERR_INVALID,
                        "pose: position (%g, %g, %g) quaternion (%g, %g, %g, %g), expected finite "
                        "values",
                        pose->pos[0], pose->pos[1], pose->pos[2], pose->quat[0], pose->quat[1],
                        pose->quat[2], pose->quat[3]);
  double q[4];
  memcpy(q, pose->quat, sizeof q);
  if (tv_quat_normalize(q) != TV_OK)
    return tv_error_set(err, TV_ERR_INVALID, "pose: zero quaternion, expected a rotation");
  if (!(o->exponent >= 0.0) || o->exponent > 4.0)
    return tv_error_set(err, TV_ERR_INVALID, "exponent n=%g, expected 0 (off) or 0 < n <= 4",
                        o->exponent);
  if (o->method == TV_METHOD_RAYS && (o->rays_per_cell < 1 || o->rays_per_cell > 16))
    return tv_error_set(err, TV_ERR_INVALID, "rays per cell %d, expected 1 to 16",
                        o->rays_per_cell);
  // (an analytic wheel's constants, arc samples and all, are set by tv_analytic_frame)
  memset(f, 0, offsetof(tvFrame, an));
  tv_quat_to_mat(q, f->R);
  memcpy(f->c, pose->pos, sizeof f->c);
  for (int k = 0; k < 3; k++) f->d[k] = f->R[6 + k];
  f->rout = tv_wheel_radius(w);
  f->halfw = tv_wheel_half_width(w);
  f->zlow = -tv_wheel_reach_below(w, f->R[7]); /* (R[7]: the world z of the axle) */
  f->cell = tv_terrain_grid(t)->cell;
  f->inv2h = 0.5 / f->cell;
  f->exponent = o->exponent;
  f->want_columns = o->want_columns;
  f->want_moments = o->want_moments != 0;
  f->want_normal = o->want_normal != 0;
  return TV_OK;
}

/* the axle a (world) and the wheel plane's directions f1, f2 with cg (tv_wheel_plane_dirs) */
typedef struct Plane {
  double a[3], f1[3], f2[3], cg;
} Plane;

static Plane wheel_plane(const tvFrame* f) {
  Plane pl = {{f->R[1], f->R[4], f->R[7]}, {0}, {0}, 0.0};
  pl.cg = tv_wheel_plane_dirs(pl.a, pl.f1, pl.f2);
  return pl;
}

/* world box (x, y) of the part of the bounding cylinder below relative height zc */
static void cap_box(const tvFrame* f, const Plane* pl, double zc, double lo[2], double hi[2]) {
  const double *a = pl->a, *f1 = pl->f1, *f2 = pl->f2;
  double cg = pl->cg;
  double srange[2], trange;
  if (cg < 1e-9) {
    // wheel lying flat: the whole disc
    srange[0] = -f->rout;
    srange[1] = f->rout;
    trange = f->rout;
  } else {
    // the lowest end of the axle holds the largest segment below the cut
    double vstar = a[2] > 0 ? -f->halfw : f->halfw;
    double D = (vstar * a[2] - zc) / cg;
    if (D < -f->rout) D = -f->rout;
    srange[0] = D;
    srange[1] = f->rout;
    trange = D > 0 ? tv_sqrt_pos(f->rout * f->rout - D * D) : f->rout;
  }
  for (int k = 0; k < 2; k++) {
    double s0 = srange[0] * f1[k], s1 = srange[1] * f1[k];
    double smin = s0 < s1 ? s0 : s1, smax = s0 < s1 ? s1 : s0;
    double lo_k = smin - trange * fabs(f2[k]) - f->halfw * fabs(a[k]);
    double hi_k = smax + trange * fabs(f2[k]) + f->halfw * fabs(a[k]);
    lo[k] = f->c[k] + lo_k;
    hi[k] = f->c[k] + hi_k;
  }
}

/* cells whose squares meet [lo, hi], clamped to the grid; 0 when empty. Whole squares count:
 * a cell cut by a wheel's flat end is weighted by its covered share. */
/* floor(x) within [lo, hi] (whole numbers; x not NaN): the clamp first, then floor by
 * truncation, one less where that rounded a negative up */
static inline int32_t floor_within(double x, double lo, double hi) {
  x = x < lo ? lo : x > hi ? hi : x;
  int32_t i = (int32_t)x;
  return i - ((double)i > x);
}

static int box_cells(const tvGrid* g, const double lo[2], const double hi[2], int32_t* i0,
                     int32_t* i1, int32_t* j0, int32_t* j1) {
  double x0 = (lo[0] - g->x0) / g->cell, x1 = (hi[0] - g->x0) / g->cell;
  double y0 = (lo[1] - g->y0) / g->cell, y1 = (hi[1] - g->y0) / g->cell;
  if (x0 != x0 || x1 != x1 || y0 != y0 || y1 != y1) return 0;
  // (a start past the last cell, or an end before the first, leaves the box empty as before)
  int32_t a0 = floor_within(x0, 0.0, g->nx), a1 = floor_within(x1, -1.0, g->nx - 1);
  int32_t b0 = floor_within(y0, 0.0, g->ny), b1 = floor_within(y1, -1.0, g->ny - 1);
  if (a0 > a1 || b0 > b1) return 0;
  *i0 = a0;
  *i1 = a1;
  *j0 = b0;
  *j1 = b1;
  return 1;
}

/* footprint: the box of the wheel below the highest ground under it; 0 when out of reach */
static int footprint(const tvTerrain* t, tvFrame* f) {
  const tvGrid* g = tv_terrain_grid(t);
  double lo[2], hi[2];
  Plane pl = wheel_plane(f);
  cap_box(f, &pl, 1e300, lo, hi);
  int32_t i0, i1, j0, j1;
  if (!box_cells(g, lo, hi, &i0, &i1, &j0, &j1)) return 0;
  // two rounds: the highest ground under the whole wheel, then under the part below it
  for (int round = 0; round < 2; round++) {
    double zmax = tv_terrain_max_over(t, i0, j0, i1, j1) - f->c[2];
    if (!(zmax > f->zlow)) return 0;
    f->zmax = zmax;
    cap_box(f, &pl, zmax, lo, hi);
    int32_t a0, a1, b0, b1;
    if (!box_cells(g, lo, hi, &a0, &a1, &b0, &b1)) return 0;
    i0 = a0 > i0 ? a0 : i0;
    i1 = a1 < i1 ? a1 : i1;
    j0 = b0 > j0 ? b0 : j0;
    j1 = b1 < j1 ? b1 : j1;
    if (i0 > i1 || j0 > j1) return 0;
  }
  f->i0 = i0;
  f->i1 = i1;
  f->j0 = j0;
  f->j1 = j1;
  return 1;
}

/* the metrics from the total sums */
static void finish(const tvFrame* f, const tvAcc* a, tvVolumeMetrics* out) {
  memset(out, 0, sizeof *out);
  out->exponent = f->exponent;
  out->columns_visited = a->visited;
  out->columns_in_contact = a->contact;
  out->columns_nodata = a->nodata;
  if (!(a->v > 0.0)) return;
  out->volume = a->v;
  if (f->want_moments) {
    double m[3] = {a->sx / a->v, a->sy / a->v, a->sz / a->v};
    for (int k = 0; k < 3; k++) out->centroid[k] = f->c[k] + m[k];
    // second moments about the centroid, then J = tr(S) I - S
    double S[9] = {a->sxx, a->sxy, a->sxz, a->sxy, a->syy, a->syz, a->sxz, a->syz, a->szz};
    for (int r = 0; r < 3; r++)
      for (int c = 0; c < 3; c++) S[3 * r + c] -= a->v * m[r] * m[c];
    double tr = S[0] + S[4] + S[8];
    for (int k = 0; k < 9; k++) out->inertia[k] = -S[k];
    for (int k = 0; k < 3; k++) out->inertia[4 * k] += tr;
  }
  out->area = a->area;
  double n[3] = {-a->gx, -a->gy, a->area};
  double nn = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  if (nn > 0 && f->want_normal)
    for (int k = 0; k < 3; k++) out->normal[k] = n[k] / nn;
  out->max_depth = a->maxd;
  if (f->exponent > 0.0 && a->hv > 0.0) {
    out->hypervolume = a->hv;
    out->hyper_centroid[0] = f->c[0] + a->hx / a->hv;
    out->hyper_centroid[1] = f->c[1] + a->hy / a->hv;
    out->hyper_centroid[2] = f->c[2] + a->hz / a->hv;
  }
}

static void add_acc(tvAcc* t, const tvAcc* a) {
  t->v += a->v;
  t->sx += a->sx;
  t->sy += a->sy;
  t->sz += a->sz;
  t->sxx += a->sxx;
  t->syy += a->syy;
  t->szz += a->szz;
  t->sxy += a->sxy;
  t->sxz += a->sxz;
  t->syz += a->syz;
  t->area += a->area;
  t->gx += a->gx;
  t->gy += a->gy;
  t->hv += a->hv;
  t->hx += a->hx;
  t->hy += a->hy;
  t->hz += a->hz;
  if (a->maxd > t->maxd) t->maxd = a->maxd;
  t->visited += a->visited;
  t->contact += a->contact;
  t->nodata += a->nodata;
}

typedef struct RowJob {
  const tvTerrain* t;
  const tvWheel* w;
  const tvFrame* f;
  tvContactScratch* s;
  int kind; /* 0 analytic, 1 rays, 2 slice */
  int rays;
  int along_x;
  tvMeshMode mode;
} RowJob;

static void run_row(const RowJob* j, int32_t r, int worker) {
  if (j->kind == 0) {
    tv_rows_analytic(j->t, j->f, j->s, r, 1, worker);
    return;
  }
  // each item clears its own sums: one wide memset of them all costs more
  memset(&j->s->acc[r], 0, sizeof(tvAcc));
  if (j->kind == 1)
    tv_rows_rays(j->t, j->w, j->f, j->s, r, j->rays);
  else
    tv_slice_row(j->t, j->f, j->s, j->along_x, r, j->mode, worker);
}

/* columns below this many stay on one thread: a team costs more than it saves */
#define TV_PARALLEL_MIN_COLUMNS 20000

int tv_contact_query(const tvTerrain* t, const tvWheel* w, const tvPose* pose,
                     const tvContactOptions* opt, tvContactScratch* s, tvVolumeMetrics* out,
                     tvError* err) {
  tvContactOptions o = opt ? *opt : tv_contact_options_default();
  tvFrame f;
  int rc = make_frame(t, w, pose, &o, &f, err);
  if (rc != TV_OK) return rc;
  s->nout = 0;
  tvAcc total;
  memset(&total, 0, sizeof total);
  if (!footprint(t, &f)) {
    finish(&f, &total, out);
    return TV_OK;
  }
  int threads = o.threads > 1 ? o.threads : 1;
  RowJob job = {t, w, &f, s, 0, o.rays_per_cell, 1, TV_MESH_ENVELOPE};
  int32_t nrows = f.j1 - f.j0 + 1, row_len = f.i1 - f.i0 + 1;
  if (tv_wheel_kind(w) != TV_WHEEL_MESH) tv_analytic_frame(t, w, o.method, &f);
  if (tv_wheel_kind(w) == TV_WHEEL_MESH) {
    tvMeshInfo info;
    tv_wheel_mesh_info(w, &info);
    job.mode = info.mode;
    if (o.method == TV_METHOD_RAYS) {
      job.kind = 1;
    } else {
      job.kind = 2;
      rc = tv_slice_prepare(t, w, &f, s, &job.along_x, &nrows, threads, err);
      if (rc != TV_OK) return rc;
      row_len = job.along_x ? f.i1 - f.i0 + 1 : f.j1 - f.j0 + 1;
    }
  }
  if (nrows <= 0) {
    finish(&f, &total, out);
    return TV_OK;
  }
  // analytic wheels: work items of TV_ROW_GROUP rows, one accumulator each
  int32_t items = job.kind == 0 ? (nrows + TV_ROW_GROUP - 1) / TV_ROW_GROUP : nrows;
  size_t ncols = (size_t)nrows * (size_t)row_len;
  if (tv_grow((void**)&s->acc, &s->acc_cap, (size_t)items, sizeof(tvAcc)) ||
      tv_grow((void**)&s->col_count, &s->count_cap, (size_t)nrows, sizeof(int32_t)) ||
      (o.want_columns && tv_grow((void**)&s->cols, &s->cols_cap, ncols, sizeof(tvContactColumn))))
    return tv_error_set(err, TV_ERR_NOMEM, "contact: cannot grow scratch to %zu columns", ncols);
  int parallel = threads > 1 && ncols >= TV_PARALLEL_MIN_COLUMNS;
  if (job.kind == 0 && f.an.lanes) {
    // the lane kernel's outputs: one row group's per worker
    size_t stride = tv_lane_stride(&f), need = stride * (size_t)(parallel ? threads : 1);
    if (tv_grow((void**)&s->lane_z0, &s->lane_z0_cap, need, sizeof(double)) ||
        tv_grow((void**)&s->lane_z1, &s->lane_z1_cap, need, sizeof(double)) ||
        tv_grow((void**)&s->lane_flag, &s->lane_flag_cap, need, sizeof(int64_t)) ||
        tv_grow((void**)&s->lane_group, &s->lane_group_cap, (size_t)items, sizeof(tvLaneGroup)) ||
        tv_grow((void**)&s->lane_sums, &s->lane_sums_cap, (size_t)items, sizeof(tvLaneSums)))
      return tv_error_set(err, TV_ERR_NOMEM, "contact: cannot grow the lane buffers to %zu", need);
    s->lane_stride = stride;
  }
  memset(s->col_count, 0, sizeof(int32_t) * (size_t)nrows);
  if (parallel) {
#pragma omp parallel for schedule(dynamic, job.kind == 0 ? 1 : 4) num_threads(threads)
    for (int32_t r = 0; r < items; r++) run_row(&job, r, omp_get_thread_num());
  } else if (job.kind == 0) {
    // (one call: the lane kernel may take the items at once)
    tv_rows_analytic(t, &f, s, 0, items, 0);
  } else {
    for (int32_t r = 0; r < items; r++) run_row(&job, r, 0);
  }
  // combine in row order: the same bits for any thread count
  for (int32_t r = 0; r < items; r++) add_acc(&total, &s->acc[r]);
  finish(&f, &total, out);
  if (o.want_columns) {
    size_t n = 0;
    for (int32_t r = 0; r < nrows; r++) n += (size_t)s->col_count[r];
    if (tv_grow((void**)&s->out_cols, &s->out_cap, n ? n : 1, sizeof(tvContactColumn)))
      return tv_error_set(err, TV_ERR_NOMEM, "contact: cannot grow the column buffer to %zu", n);
    n = 0;
    for (int32_t r = 0; r < nrows; r++) {
      memcpy(s->out_cols + n, s->cols + (size_t)r * (size_t)row_len,
             sizeof(tvContactColumn) * (size_t)s->col_count[r]);
      n += (size_t)s->col_count[r];
    }
    s->nout = n;
  }
  return TV_OK;
}

int tv_contact_batch(const tvTerrain* t, int n, const tvWheel* const* wheels, const tvPose* poses,
                     const tvContactOptions* opt, tvContactScratch* const* scratch, int threads,
                     tvVolumeMetrics* out, tvError* err) {
  tvContactOptions o = opt ? *opt : tv_contact_options_default();
  o.threads = 1; /* each query serial: the wheels are the parallel work */
  int rc_all = TV_OK, first_k = n;
  tvError first;
  tv_error_clear(&first);
  if (threads < 1) threads = 1;
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads) if (threads > 1 && n > 1)
  for (int k = 0; k < n; k++) {
    tvError e;
    tv_error_clear(&e);
    int rc = tv_contact_query(t, wheels[k], &poses[k], &o, scratch[k], &out[k], &e);
    if (rc != TV_OK) {
#pragma omp critical(tv_batch_error)
      {
        if (k < first_k) {
          first_k = k;
          rc_all = rc;
          tv_error_set(&first, rc, "wheel %d: %s", k, e.msg);
        }
      }
    }
  }
  if (rc_all != TV_OK && err) *err = first;
  return rc_all;
}
