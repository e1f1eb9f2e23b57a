/* terrain_import.c: the import pipeline: inputs of every kind become points, points become
 * cells, cells are cleaned up, and the choices go into the terrain's metadata.
 *
 * Passes over the inputs (each reads the files again, so memory stays with the grid):
 *   0 bounds    point files: sensor pose applied, non-finite / z-range / crop rejections
 *               counted, bounds of what is left -> local origin and grid
 *   F fuse      (--fuse octomap) the scans go into an OcTree from their sensor origins; the
 *               occupied voxels replace them
 *   1 stats     every input's points into per-cell statistics (terrain_gridding.c)
 *   2 outliers  (outlier_k > 0) twice more, rejecting points far from their neighbourhood
 *   3 median    (median statistic) again, storing each cell's heights
 * OctoMap voxels give one sample at the top of the voxel under every cell centre it covers (a
 * pruned leaf covers many cells), or at its centre when it covers none; meshes and DEMs give
 * one sample per cell centre (ray cast, or bilinear). A single mesh or DEM skips the point
 * passes and writes its samples directly. */
#include <math.h>
#include <omp.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "terrain_import_internal.h"
#include "terrain_reader.h"
#include "tv_octomap.h"

#ifndef TV_VERSION
#define TV_VERSION "unknown"
#endif

#define BATCH ((int64_t)1 << 18)

const char* tv_terrain_stat_name(tvStat s) {
  switch (s) {
    case TV_STAT_MIN:
      return "min";
    case TV_STAT_MAX:
      return "max";
    case TV_STAT_MEAN:
      return "mean";
    case TV_STAT_MEDIAN:
      return "median";
    case TV_STAT_LOWEST_CLUSTER:
      return "lowest-cluster";
    case TV_STAT_AUTO:
      break;
  }
  return "auto";
}

int tv_terrain_stat_parse(const char* name, tvStat* s) {
  for (int k = TV_STAT_AUTO; k <= TV_STAT_LOWEST_CLUSTER; k++)
    if (strcmp(name, tv_terrain_stat_name((tvStat)k)) == 0) {
      *s = (tvStat)k;
      return 0;
    }
  return -1;
}

tvImportOptions tv_terrain_import_options_default(void) {
  tvImportOptions o;
  memset(&o, 0, sizeof o);
  o.stat = TV_STAT_AUTO;
  o.min_points = 1;
  o.cluster_gap = 0.2;
  o.cluster_min = 3;
  o.outlier_floor = 0.05;
  o.use_pose_files = 1;
  return o;
}

typedef enum { SRC_POINTS, SRC_OCTOMAP, SRC_MESH, SRC_DEM } SrcKind;

typedef struct Source {
  SrcKind kind;
  const char* path;
  tvPointReader* pts;
  tvOctoMap* oct;
  tvVoxel* vox;
  int64_t nvox;
  int vox_local; /* voxels in the local frame (fused), else the file's (world) frame */
  tvTerrainMesh* mesh;
  tvDem* dem;
  int has_pose;
  double pose[16];
  int has_sensor;
  double sensor[3]; /* world */
  const char* sensor_from;
  int has_bounds;
  double bounds[6]; /* world */
  int fused;        /* went into the fused map: not gridded itself */
  int surface;      /* mesh or DEM: one sample per cell */
  /* samples of a surface over cells [ri0, ri1) x [rj0, rj1) */
  int32_t ri0, rj0, ri1, rj1;
  float* rh;
  uint8_t* rsoil;
  /* emission cursor */
  int64_t cur;
  int32_t ci, cj;
  char detail[128];
} Source;

typedef struct Ctx {
  const tvImportOptions* o;
  tvImportSummary* s;
  tvError* err;
  int threads;
  tvGrid g;
  int have_grid;
  double origin[3];
  double* xyz;
  uint8_t* cls;
  int64_t* cell;
  double *lx, *ly, *lz;
  Source* src;
  int nsrc;
  int pass, npasses;
  double t_report;
} Ctx;

static const char* ext_of(const char* path) {
  const char* slash = strrchr(path, '/');
  const char* dot = strrchr(slash ? slash : path, '.');
  return dot ? dot + 1 : "";
}

static int ext_in(const char* ext, const char* const* list) {
  for (; *list; list++)
    if (strcasecmp(ext, *list) == 0) return 1;
  return 0;
}

static void progress(Ctx* c, double within, const char* stage) {
  if (!c->o->progress) return;
  double now = tv_now();
  if (within < 1.0 && now - c->t_report < 0.1) return;
  c->t_report = now;
  double f = ((double)c->pass + (within < 0   ? 0
                                 : within > 1 ? 1
                                              : within)) /
             (c->npasses > 0 ? c->npasses : 1);
  c->o->progress(f > 1 ? 1 : f, stage, c->o->progress_user);
}

/* ---- opening the inputs ---- */

static int open_source(Ctx* c, Source* s, const char* path) {
  static const char* const octo[] = {"bt", "ot", NULL};
  static const char* const dem[] = {"tif", "tiff", "asc", "hgt", "dem", "img", "vrt", NULL};
  static const char* const mesh[] = {"obj", "stl", "gltf", "glb", "dae", "fbx", "3ds", "off", NULL};
  const tvImportOptions* o = c->o;
  tvError* err = c->err;
  s->path = path;
  const char* ext = ext_of(path);
  if (ext_in(ext, octo)) {
    s->kind = SRC_OCTOMAP;
    s->oct = tv_octomap_load(path, err);
    if (!s->oct) return err ? err->code : TV_ERR_FORMAT;
    s->nvox = tv_octomap_occupied(s->oct, &s->vox, err);
    if (s->nvox < 0) return (int)s->nvox;
    snprintf(s->detail, sizeof s->detail, "OcTree %.4g m, %lld nodes, %lld occupied leaves",
             tv_octomap_resolution(s->oct), (long long)tv_octomap_nodes(s->oct),
             (long long)s->nvox);
    return TV_OK;
  }
  if (ext_in(ext, dem)) {
    s->kind = SRC_DEM;
    s->surface = 1;
    s->dem = tv_terrain_dem_load(path, err);
    if (!s->dem) return err ? err->code : TV_ERR_FORMAT;
    snprintf(s->detail, sizeof s->detail, "%s", tv_terrain_dem_info(s->dem)->detail);
    return TV_OK;
  }
  int as_mesh = ext_in(ext, mesh);
  if (!as_mesh) {
    s->kind = SRC_POINTS;
    s->pts = tv_terrain_points_open(path, TV_POINTS_AUTO, err);
    if (!s->pts) return err ? err->code : TV_ERR_FORMAT;
    const tvPointInfo* in = tv_terrain_points_info(s->pts);
    if (in->format == TV_POINTS_PLY && in->mesh_faces > 0 && !o->points_only) {
      tv_terrain_points_close(s->pts);
      s->pts = NULL;
      as_mesh = 1;
    } else {
      snprintf(s->detail, sizeof s->detail, "%s", in->detail);
    }
  }
  if (as_mesh) {
    s->kind = SRC_MESH;
    s->surface = 1;
    s->mesh = tv_terrain_mesh_load(path, o->mesh_up_y, err);
    if (!s->mesh) return err ? err->code : TV_ERR_FORMAT;
    const tvTerrainMeshInfo* mi = tv_terrain_mesh_info(s->mesh);
    snprintf(s->detail, sizeof s->detail, "mesh, %lld triangles in %d objects (%d rock)",
             (long long)mi->triangles, mi->objects, mi->rock_objects);
    return TV_OK;
  }
  // the sensor of a scan: its pose file, else --sensor-origin, else a PCD viewpoint
  char pose_path[4096];
  if (o->use_pose_files && tv_terrain_pose_find(path, pose_path, sizeof pose_path)) {
    int rc = tv_terrain_pose_read(pose_path, s->pose, err);
    if (rc != TV_OK) return rc;
    s->has_pose = s->has_sensor = 1;
    for (int k = 0; k < 3; k++) s->sensor[k] = s->pose[4 * k + 3];
    s->sensor_from = "pose file";
  } else if (o->has_sensor_origin) {
    s->has_sensor = 1;
    memcpy(s->sensor, o->sensor_origin, sizeof s->sensor);
    s->sensor_from = "--sensor-origin";
  } else if (tv_terrain_points_info(s->pts)->has_viewpoint) {
    s->has_sensor = 1;
    memcpy(s->sensor, tv_terrain_points_info(s->pts)->viewpoint, sizeof s->sensor);
    s->sensor_from = "PCD viewpoint";
  }
  return TV_OK;
}

/* ---- points of a batch: pose, rejections, local frame, cell ---- */

typedef struct Rejects {
  int64_t nonfinite, zrange, crop, outside;
} Rejects;

/* n points of c->xyz (world after the pose) into local coordinates and cells; without a grid
 * only the checks. Returns the accepted count; the bounds (world) are widened by them. */
static int64_t classify(Ctx* c, const Source* s, int64_t n, Rejects* rj, double* bounds) {
  const tvImportOptions* o = c->o;
  const int has_pose = s->has_pose, has_grid = c->have_grid;
  const double* P = s->pose;
  const tvGrid g = c->g;
  const double ox = c->origin[0], oy = c->origin[1], oz = c->origin[2];
  int64_t nf = 0, zr = 0, cr = 0, out = 0, ok = 0;
  double x0 = INFINITY, y0 = INFINITY, z0 = INFINITY, x1 = -INFINITY, y1 = -INFINITY,
         z1 = -INFINITY;
#pragma omp parallel for num_threads(c->threads) schedule(static) reduction(+ : nf, zr, cr, out, ok) \
    reduction(min : x0, y0, z0) reduction(max : x1, y1, z1)
  for (int64_t k = 0; k < n; k++) {
    double* p = c->xyz + 3 * k;
    if (has_pose) {
      double q[3];
      for (int r = 0; r < 3; r++)
        q[r] = P[4 * r] * p[0] + P[4 * r + 1] * p[1] + P[4 * r + 2] * p[2] + P[4 * r + 3];
      p[0] = q[0], p[1] = q[1], p[2] = q[2];
    }
    c->cell[k] = -1;
    if (!isfinite(p[0]) || !isfinite(p[1]) || !isfinite(p[2])) {
      nf++;
      continue;
    }
    if (o->has_zrange && !(p[2] >= o->zmin && p[2] <= o->zmax)) {
      zr++;
      continue;
    }
    if (o->has_crop &&
        !(p[0] >= o->crop[0] && p[1] >= o->crop[1] && p[0] <= o->crop[2] && p[1] <= o->crop[3])) {
      cr++;
      continue;
    }
    if (has_grid) {
      double lx = p[0] - ox, ly = p[1] - oy;
      double fi = floor((lx - g.x0) / g.cell), fj = floor((ly - g.y0) / g.cell);
      if (!(fi >= 0 && fj >= 0 && fi < g.nx && fj < g.ny)) {
        out++;
        continue;
      }
      c->cell[k] = (int64_t)fj * g.nx + (int64_t)fi;
      c->lx[k] = lx;
      c->ly[k] = ly;
      c->lz[k] = p[2] - oz;
    } else {
      c->cell[k] = 0;
    }
    ok++;
    x0 = fmin(x0, p[0]), y0 = fmin(y0, p[1]), z0 = fmin(z0, p[2]);
    x1 = fmax(x1, p[0]), y1 = fmax(y1, p[1]), z1 = fmax(z1, p[2]);
  }
  rj->nonfinite += nf;
  rj->zrange += zr;
  rj->crop += cr;
  rj->outside += out;
  if (bounds && ok) {
    bounds[0] = fmin(bounds[0], x0), bounds[1] = fmin(bounds[1], y0),
    bounds[2] = fmin(bounds[2], z0);
    bounds[3] = fmax(bounds[3], x1), bounds[4] = fmax(bounds[4], y1),
    bounds[5] = fmax(bounds[5], z1);
  }
  return ok;
}

/* the next samples of a source in world coordinates (xyz, cls); 0 at its end */
static int64_t emit(Ctx* c, Source* s) {
  int64_t n = 0;
  if (s->kind == SRC_POINTS) {
    n = tv_terrain_points_read(s->pts, c->xyz, BATCH, c->err);
    if (n > 0) memset(c->cls, 0, (size_t)n);
    return n;
  }
  const tvGrid* g = &c->g;
  if (s->kind == SRC_OCTOMAP) {
    double sh[3] = {0, 0, 0};
    if (!s->vox_local) memcpy(sh, c->origin, sizeof sh);
    while (s->cur < s->nvox && n < BATCH) {
      const tvVoxel* v = &s->vox[s->cur];
      double cx = v->x - sh[0], cy = v->y - sh[1], half = 0.5 * v->size;
      double top = v->z + half - sh[2];
      // cells whose centres lie inside the voxel's square; none: its centre alone
      double a = (cx - half - g->x0) / g->cell - 0.5, b = (cx + half - g->x0) / g->cell - 0.5;
      double e = (cy - half - g->y0) / g->cell - 0.5, f = (cy + half - g->y0) / g->cell - 0.5;
      double ia = fmax(ceil(a), 0), ib = fmin(ceil(b) - 1, g->nx - 1);
      double ja = fmax(ceil(e), 0), jb = fmin(ceil(f) - 1, g->ny - 1);
      if (ia > ib || ja > jb) {
        if (s->ci == 0 && s->cj == 0) {
          double* p = c->xyz + 3 * n;
          p[0] = cx + c->origin[0], p[1] = cy + c->origin[1], p[2] = top + c->origin[2];
          c->cls[n++] = 0;
        }
        s->cur++;
        s->ci = s->cj = 0;
        continue;
      }
      int32_t wi = (int32_t)(ib - ia) + 1, wj = (int32_t)(jb - ja) + 1;
      while (s->cj < wj && n < BATCH) {
        double* p = c->xyz + 3 * n;
        p[0] = g->x0 + (ia + s->ci + 0.5) * g->cell + c->origin[0];
        p[1] = g->y0 + (ja + s->cj + 0.5) * g->cell + c->origin[1];
        p[2] = top + c->origin[2];
        c->cls[n++] = 0;
        if (++s->ci == wi) s->ci = 0, s->cj++;
      }
      if (s->cj == wj) {
        s->cur++;
        s->ci = s->cj = 0;
      }
    }
    return n;
  }
  // surfaces: the finite samples of the raster, row by row
  int32_t w = s->ri1 - s->ri0, hgt = s->rj1 - s->rj0;
  int64_t total = (int64_t)w * hgt;
  while (s->cur < total && n < BATCH) {
    float z = s->rh[s->cur];
    if (!isnan(z)) {
      int32_t i = s->ri0 + (int32_t)(s->cur % w), j = s->rj0 + (int32_t)(s->cur / w);
      double* p = c->xyz + 3 * n;
      p[0] = g->x0 + (i + 0.5) * g->cell + c->origin[0];
      p[1] = g->y0 + (j + 0.5) * g->cell + c->origin[1];
      p[2] = (double)z + c->origin[2];
      c->cls[n++] = s->rsoil ? s->rsoil[s->cur] : 0;
    }
    s->cur++;
  }
  return n;
}

static int rewind_source(Ctx* c, Source* s) {
  s->cur = 0;
  s->ci = s->cj = 0;
  return s->kind == SRC_POINTS ? tv_terrain_points_rewind(s->pts, c->err) : TV_OK;
}

static double source_progress(const Source* s) {
  if (s->kind == SRC_POINTS) return tv_terrain_points_progress(s->pts);
  if (s->kind == SRC_OCTOMAP) return s->nvox ? (double)s->cur / (double)s->nvox : 1.0;
  int64_t total = (int64_t)(s->ri1 - s->ri0) * (s->rj1 - s->rj0);
  return total ? (double)s->cur / (double)total : 1.0;
}

static double overall_progress(const Ctx* c, int k) {
  return ((double)k + source_progress(&c->src[k])) / (double)c->nsrc;
}

/* ---- pass 0 and fusion ---- */

static int bounds_pass(Ctx* c) {
  tvImportSummary* sm = c->s;
  Rejects rj = {0, 0, 0, 0};
  for (int k = 0; k < c->nsrc; k++) {
    Source* s = &c->src[k];
    if (s->kind != SRC_POINTS) continue;
    int rc = rewind_source(c, s);
    if (rc != TV_OK) return rc;
    double b[6] = {INFINITY, INFINITY, INFINITY, -INFINITY, -INFINITY, -INFINITY};
    int64_t n;
    while ((n = emit(c, s)) > 0) {
      sm->points_read += n;
      classify(c, s, n, &rj, b);
      progress(c, overall_progress(c, k), "bounds");
    }
    if (n < 0) return (int)n;
    s->has_bounds = b[0] <= b[3];
    memcpy(s->bounds, b, sizeof b);
  }
  sm->rejected_nonfinite += rj.nonfinite;
  sm->rejected_zrange += rj.zrange;
  sm->rejected_crop += rj.crop;
  return TV_OK;
}

static int fuse_pass(Ctx* c, Source* fused, double resolution) {
  tvError* err = c->err;
  tvOctoMap* m = tv_octomap_create(resolution, err);
  if (!m) return err ? err->code : TV_ERR_INVALID;
  double* loc = malloc(sizeof(double) * 3 * (size_t)BATCH);
  if (!loc) {
    tv_octomap_destroy(m);
    return tv_error_set(err, TV_ERR_NOMEM, "fuse: out of memory");
  }
  int rc = TV_OK;
  // the z range is left to the voxels: rays to returns above it still carve free space
  tvImportOptions o2 = *c->o;
  o2.has_zrange = 0;
  const tvImportOptions* keep = c->o;
  c->o = &o2;
  int saved_grid = c->have_grid;
  c->have_grid = 0;
  for (int k = 0; k < c->nsrc && rc == TV_OK; k++) {
    Source* s = &c->src[k];
    if (s->kind != SRC_POINTS) continue;
    double so[3] = {s->sensor[0] - c->origin[0], s->sensor[1] - c->origin[1],
                    s->sensor[2] - c->origin[2]};
    rc = rewind_source(c, s);
    int64_t n = 0;
    Rejects rj = {0, 0, 0, 0};
    while (rc == TV_OK && (n = emit(c, s)) > 0) {
      classify(c, s, n, &rj, NULL);
      int64_t m2 = 0;
      for (int64_t q = 0; q < n; q++) {
        if (c->cell[q] < 0) continue;
        loc[3 * m2] = c->xyz[3 * q] - c->origin[0];
        loc[3 * m2 + 1] = c->xyz[3 * q + 1] - c->origin[1];
        loc[3 * m2 + 2] = c->xyz[3 * q + 2] - c->origin[2];
        m2++;
      }
      rc = tv_octomap_insert(m, loc, m2, so, -1.0, err);
      progress(c, overall_progress(c, k), "fusing");
    }
    if (rc == TV_OK && n < 0) rc = (int)n;
    s->fused = 1;
  }
  c->o = keep;
  c->have_grid = saved_grid;
  free(loc);
  if (rc == TV_OK) rc = tv_octomap_finish(m, err);
  if (rc == TV_OK) {
    fused->kind = SRC_OCTOMAP;
    fused->path = "fused scans";
    fused->oct = m;
    fused->vox_local = 1;
    fused->nvox = tv_octomap_occupied(m, &fused->vox, err);
    if (fused->nvox < 0) rc = (int)fused->nvox;
    snprintf(fused->detail, sizeof fused->detail, "fused OcTree %.4g m, %lld occupied leaves",
             resolution, (long long)fused->nvox);
  } else {
    tv_octomap_destroy(m);
  }
  return rc;
}

/* bounds (world) of the inputs that are not point files */
static void other_bounds(Ctx* c, Source* s) {
  const tvImportOptions* o = c->o;
  double b[6] = {INFINITY, INFINITY, INFINITY, -INFINITY, -INFINITY, -INFINITY};
  if (s->kind == SRC_OCTOMAP) {
    double sh[3] = {0, 0, 0};
    if (s->vox_local) memcpy(sh, c->origin, sizeof sh);
    for (int64_t k = 0; k < s->nvox; k++) {
      const tvVoxel* v = &s->vox[k];
      double h = 0.5 * v->size, top = v->z + h + sh[2];
      if (o->has_zrange && !(top >= o->zmin && top <= o->zmax)) continue;
      b[0] = fmin(b[0], v->x - h + sh[0]), b[3] = fmax(b[3], v->x + h + sh[0]);
      b[1] = fmin(b[1], v->y - h + sh[1]), b[4] = fmax(b[4], v->y + h + sh[1]);
      b[2] = fmin(b[2], top), b[5] = fmax(b[5], top);
    }
  } else if (s->kind == SRC_MESH) {
    memcpy(b, tv_terrain_mesh_info(s->mesh)->bounds, sizeof b);
  } else if (s->kind == SRC_DEM) {
    const tvDemInfo* d = tv_terrain_dem_info(s->dem);
    b[0] = d->left, b[1] = d->bottom, b[2] = d->zmin;
    b[3] = d->left + d->nx * d->pixel_x, b[4] = d->bottom + d->ny * d->pixel_y, b[5] = d->zmax;
  }
  if (o->has_crop) {
    b[0] = fmax(b[0], o->crop[0]), b[1] = fmax(b[1], o->crop[1]);
    b[3] = fmin(b[3], o->crop[2]), b[4] = fmin(b[4], o->crop[3]);
  }
  s->has_bounds = b[0] <= b[3] && b[1] <= b[4];
  memcpy(s->bounds, b, sizeof b);
}

/* 1, 2 or 5 times a power of ten nearest to v */
static double nice_step(double v) {
  double p = pow(10.0, floor(log10(v)));
  double m = v / p;
  double best = 1;
  if (fabs(m - 2) < fabs(m - best)) best = 2;
  if (fabs(m - 5) < fabs(m - best)) best = 5;
  if (fabs(m - 10) < fabs(m - best)) best = 10;
  return best * p;
}

/* ---- the grid ---- */

static int make_grid(Ctx* c, double cell, double ax, double ay) {
  const tvImportOptions* o = c->o;
  double ilo = INFINITY, ihi = -INFINITY, jlo = INFINITY, jhi = -INFINITY;
  for (int k = 0; k < c->nsrc; k++) {
    const Source* s = &c->src[k];
    if (!s->has_bounds || s->fused) continue;
    double xa = (s->bounds[0] - c->origin[0] - ax) / cell,
           xb = (s->bounds[3] - c->origin[0] - ax) / cell;
    double ya = (s->bounds[1] - c->origin[1] - ay) / cell,
           yb = (s->bounds[4] - c->origin[1] - ay) / cell;
    double i0, i1, j0, j1;
    if (s->surface || s->kind == SRC_OCTOMAP) {
      // cells whose centres lie on the footprint of the surface or of the voxels
      i0 = floor(xa + 1e-6), i1 = fmax(i0, ceil(xb - 1e-6) - 1);
      j0 = floor(ya + 1e-6), j1 = fmax(j0, ceil(yb - 1e-6) - 1);
    } else {
      i0 = floor(xa), i1 = floor(xb), j0 = floor(ya), j1 = floor(yb);
    }
    ilo = fmin(ilo, i0), ihi = fmax(ihi, i1), jlo = fmin(jlo, j0), jhi = fmax(jhi, j1);
  }
  if (o->has_crop) {
    ilo = fmax(ilo, floor((o->crop[0] - c->origin[0] - ax) / cell));
    ihi = fmin(ihi, floor((o->crop[2] - c->origin[0] - ax) / cell));
    jlo = fmax(jlo, floor((o->crop[1] - c->origin[1] - ay) / cell));
    jhi = fmin(jhi, floor((o->crop[3] - c->origin[1] - ay) / cell));
  }
  if (!(ilo <= ihi && jlo <= jhi))
    return tv_error_set(c->err, TV_ERR_INVALID,
                        "grid: no data left (every point rejected or cropped)");
  double nx = ihi - ilo + 1, ny = jhi - jlo + 1;
  // bytes per cell: the five layers, the statistics, and the temporaries of the steps chosen
  double bpc = 14 + 16;
  tvStat st = o->stat;
  if (st == TV_STAT_MIN || st == TV_STAT_MAX) bpc += 4;
  if (st == TV_STAT_LOWEST_CLUSTER) bpc += 4 * TV_LOW_K;
  if (st == TV_STAT_MEDIAN) bpc += 12;
  if (o->outlier_k > 0) bpc += 12;
  if (o->fill_max > 0) bpc += 17;
  for (int k = 0; k < c->nsrc; k++) bpc += c->src[k].surface ? 5 : 0;
  if (nx > INT32_MAX || ny > INT32_MAX || nx * ny > (double)TV_GRID_MAX_CELLS)
    return tv_error_set(
        c->err, TV_ERR_NOMEM,
        "grid: %.0f x %.0f cells at %g m would need %.3g GiB, more than this machine has", nx, ny,
        cell, nx * ny * bpc / 1073741824.0);
  c->g.nx = (int32_t)nx;
  c->g.ny = (int32_t)ny;
  c->g.cell = cell;
  c->g.x0 = ax + ilo * cell;
  c->g.y0 = ay + jlo * cell;
  int rc = tv_grid_check(&c->g, bpc, c->err);
  if (rc != TV_OK) return rc;
  c->have_grid = 1;
  return TV_OK;
}

/* ---- surfaces ---- */

static int sample_surface(Ctx* c, Source* s) {
  const tvGrid* g = &c->g;
  const tvImportOptions* o = c->o;
  double x0 = (s->bounds[0] - c->origin[0] - g->x0) / g->cell,
         x1 = (s->bounds[3] - c->origin[0] - g->x0) / g->cell;
  double y0 = (s->bounds[1] - c->origin[1] - g->y0) / g->cell,
         y1 = (s->bounds[4] - c->origin[1] - g->y0) / g->cell;
  s->ri0 = (int32_t)fmax(0, floor(x0 + 1e-6));
  s->ri1 = (int32_t)fmin(g->nx, ceil(x1 - 1e-6));
  s->rj0 = (int32_t)fmax(0, floor(y0 + 1e-6));
  s->rj1 = (int32_t)fmin(g->ny, ceil(y1 - 1e-6));
  if (s->ri1 <= s->ri0 || s->rj1 <= s->rj0) {
    s->ri1 = s->ri0;
    s->rj1 = s->rj0;
    return TV_OK;
  }
  size_t n = (size_t)(s->ri1 - s->ri0) * (size_t)(s->rj1 - s->rj0);
  s->rh = malloc(sizeof(float) * n);
  s->rsoil = calloc(n, 1);
  if (!s->rh || !s->rsoil)
    return tv_error_set(c->err, TV_ERR_NOMEM, "%s: out of memory for %zu samples", s->path, n);
  progress(c, 0, s->kind == SRC_MESH ? "rasterising" : "sampling");
  if (s->kind == SRC_MESH) {
    const double* b = tv_terrain_mesh_info(s->mesh)->bounds;
    double top = b[5] + 1.0 + 1e-3 * (b[5] - b[2]), bottom = b[2] - 1.0;
    if (o->has_zrange) top = fmin(top, o->zmax), bottom = fmax(bottom, o->zmin);
    if (!(top > bottom)) {
      for (size_t k = 0; k < n; k++) s->rh[k] = NAN;
      return TV_OK;
    }
    return tv_terrain_mesh_raster(s->mesh, g, c->origin, s->ri0, s->rj0, s->ri1, s->rj1, top,
                                  bottom, s->rh, s->rsoil, c->threads, c->err);
  }
  return tv_terrain_dem_sample(s->dem, g, c->origin, s->ri0, s->rj0, s->ri1, s->rj1, s->rh,
                               c->threads, c->err);
}

/* ---- gridding passes ---- */

static int grid_pass(Ctx* c, tvAccum* a, tvAccumMode mode, int first, const char* stage) {
  tvImportSummary* sm = c->s;
  Rejects rj = {0, 0, 0, 0};
  for (int k = 0; k < c->nsrc; k++) {
    Source* s = &c->src[k];
    if (s->fused) continue;
    int rc = rewind_source(c, s);
    if (rc != TV_OK) return rc;
    Rejects here = {0, 0, 0, 0};
    int64_t n;
    while ((n = emit(c, s)) > 0) {
      classify(c, s, n, &here, NULL);
      tvBatch b = {n, c->cell, c->lz, c->cls, c->lx, c->ly};
      tv_accum_add(a, &b, mode);
      if (first && s->kind != SRC_POINTS) sm->points_read += n;
      progress(c, overall_progress(c, k), stage);
    }
    if (n < 0) return (int)n;
    // point files were counted in the bounds pass; the others are counted on their first pass
    if (first && s->kind != SRC_POINTS) {
      rj.nonfinite += here.nonfinite;
      rj.zrange += here.zrange;
      rj.crop += here.crop;
    }
    if (first) rj.outside += here.outside;
  }
  sm->rejected_nonfinite += rj.nonfinite;
  sm->rejected_zrange += rj.zrange;
  sm->rejected_crop += rj.crop + rj.outside;
  return TV_OK;
}

/* the reference surface and band of the outlier pass, from the first pass's statistics of
 * each cell's 3 x 3 neighbourhood */
static int clip_bands(Ctx* c, const tvAccum* a, float** ref_out, float** band_out) {
  const tvGrid* g = &c->g;
  size_t n = (size_t)a->ncell;
  float* ref = malloc(sizeof(float) * n);
  float* band = malloc(sizeof(float) * n);
  if (!ref || !band) {
    free(ref);
    free(band);
    return tv_error_set(c->err, TV_ERR_NOMEM, "outliers: out of memory");
  }
  const double k = c->o->outlier_k, floor_m = c->o->outlier_floor;
#pragma omp parallel for num_threads(c->threads) schedule(static)
  for (int32_t j = 0; j < g->ny; j++)
    for (int32_t i = 0; i < g->nx; i++) {
      size_t cc = (size_t)j * g->nx + i;
      double m[9], sd[9];
      int nm = 0, ns = 0;
      for (int dj = -1; dj <= 1; dj++)
        for (int di = -1; di <= 1; di++) {
          int32_t x = i + di, y = j + dj;
          if (x < 0 || y < 0 || x >= g->nx || y >= g->ny) continue;
          size_t q = (size_t)y * g->nx + x;
          if (a->count[q] == 0) continue;
          m[nm++] = a->mean[q];
          if (a->count[q] >= 2) sd[ns++] = sqrt(a->m2[q] / a->count[q]);
        }
      if (nm < 3) {
        ref[cc] = NAN;
        band[cc] = INFINITY;
        continue;
      }
      // the median of the neighbourhood's means and the lower quartile of its spreads: robust
      // to cells spoilt by outliers (a third of them at 2 % outliers and 20 points a cell),
      // which a cell's own mean and spread are not; the spreads hold the slope across a cell
      // too, which keeps the band wide enough on steep ground
      for (int p = 1; p < nm; p++)
        for (int q = p; q > 0 && m[q - 1] > m[q]; q--) {
          double t = m[q];
          m[q] = m[q - 1];
          m[q - 1] = t;
        }
      for (int p = 1; p < ns; p++)
        for (int q = p; q > 0 && sd[q - 1] > sd[q]; q--) {
          double t = sd[q];
          sd[q] = sd[q - 1];
          sd[q - 1] = t;
        }
      double spread = ns ? sd[(ns - 1) / 4] : 0.0;
      double med = nm % 2 ? m[nm / 2] : 0.5 * (m[nm / 2 - 1] + m[nm / 2]);
      // where most neighbours are spoilt the median mean itself is off: their disagreement
      // (1.4826 MAD of the means) widens the band so that good points are not lost
      double dev[9];
      for (int p = 0; p < nm; p++) dev[p] = fabs(m[p] - med);
      for (int p = 1; p < nm; p++)
        for (int q = p; q > 0 && dev[q - 1] > dev[q]; q--) {
          double t = dev[q];
          dev[q] = dev[q - 1];
          dev[q - 1] = t;
        }
      double mad = 1.4826 * (nm % 2 ? dev[nm / 2] : 0.5 * (dev[nm / 2 - 1] + dev[nm / 2]));
      ref[cc] = (float)med;
      band[cc] = (float)fmax(k * fmax(spread, mad), floor_m);
    }
  *ref_out = ref;
  *band_out = band;
  return TV_OK;
}

/* ---- metadata ---- */

#if defined(__GNUC__)
__attribute__((format(printf, 3, 4)))
#endif
static void
meta(tvTerrain* t, const char* key, const char* fmt, ...) {
  char buf[2048];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(buf, sizeof buf, fmt, ap);
  va_end(ap);
  tv_terrain_set_meta(t, key, buf);
}

static void write_meta(Ctx* c, tvTerrain* t, tvStat stat, const char* cell_from) {
  const tvImportOptions* o = c->o;
  const tvImportSummary* s = c->s;
  char buf[2048] = "";
  size_t at = 0;
  for (int k = 0; k < c->nsrc; k++) {
    const Source* q = &c->src[k];
    int w = snprintf(buf + at, sizeof buf - at, "%s%s (%s)", k ? "; " : "", q->path, q->detail);
    if (w < 0 || (size_t)w >= sizeof buf - at) break;
    at += (size_t)w;
  }
  meta(t, "import.inputs", "%s", buf);
  meta(t, "import.software", "terravol %s", TV_VERSION);
  meta(t, "import.cell", "%.17g m (%s)", c->g.cell, cell_from);
  meta(t, "import.stat", "%s", tv_terrain_stat_name(stat));
  if (stat == TV_STAT_LOWEST_CLUSTER)
    meta(t, "import.lowest_cluster",
         "gap %.17g m, at least %d points, among the %d lowest of a cell", o->cluster_gap,
         o->cluster_min, TV_LOW_K);
  meta(t, "import.min_points", "%d", o->min_points);
  if (o->outlier_k > 0)
    meta(t, "import.outliers",
         "k %.17g, floor %.17g m: two rounds rejecting points beyond k x max(lower quartile "
         "of the 3 x 3 neighbourhood's spreads, 1.4826 MAD of its means) from the surface through "
         "the "
         "neighbourhoods' median means, then cells beyond k x 1.4826 MAD of their 8 neighbours",
         o->outlier_k, o->outlier_floor);
  else
    meta(t, "import.outliers", "off");
  if (o->fill_max > 0)
    meta(t, "import.fill", "interior holes up to %.17g m from data", o->fill_max);
  else
    meta(t, "import.fill", "off");
  meta(t, "import.smooth", "%d passes of the 3 x 3 binomial filter", o->smooth);
  if (o->has_zrange)
    meta(t, "import.zrange", "%.17g:%.17g m", o->zmin, o->zmax);
  else
    meta(t, "import.zrange", "off");
  if (o->has_crop)
    meta(t, "import.crop", "%.17g,%.17g,%.17g,%.17g", o->crop[0], o->crop[1], o->crop[2],
         o->crop[3]);
  meta(t, "import.origin", "%s: %.17g %.17g %.17g",
       o->origin_mode == TV_ORIGIN_GIVEN  ? "given"
       : o->origin_mode == TV_ORIGIN_ZERO ? "zero"
                                          : "auto",
       c->origin[0], c->origin[1], c->origin[2]);
  if (o->fuse_octomap)
    meta(t, "import.fuse", "octomap, %.17g m leaves",
         o->fuse_resolution > 0 ? o->fuse_resolution : c->g.cell);
  else
    meta(t, "import.fuse", "off");
  at = 0;
  buf[0] = '\0';
  for (int k = 0; k < c->nsrc; k++) {
    const Source* q = &c->src[k];
    if (q->kind != SRC_POINTS) continue;
    int w = q->has_sensor
                ? snprintf(buf + at, sizeof buf - at, "%s%s: %s %.17g %.17g %.17g", at ? "; " : "",
                           q->path, q->sensor_from, q->sensor[0], q->sensor[1], q->sensor[2])
                : snprintf(buf + at, sizeof buf - at, "%s%s: none", at ? "; " : "", q->path);
    if (w < 0 || (size_t)w >= sizeof buf - at) break;
    at += (size_t)w;
  }
  if (at) meta(t, "import.sensors", "%s", buf);
  meta(t, "import.points_read", "%lld", (long long)s->points_read);
  meta(t, "import.points_used", "%lld", (long long)s->points_used);
  meta(t, "import.rejected", "non_finite %lld, zrange %lld, crop %lld, outlier %lld",
       (long long)s->rejected_nonfinite, (long long)s->rejected_zrange, (long long)s->rejected_crop,
       (long long)s->rejected_outlier);
  meta(t, "import.cells",
       "%lld with data, %lld sparse dropped, %lld outlier dropped, %lld filled, %lld no-data",
       (long long)s->cells_with_data, (long long)s->cells_sparse, (long long)s->cells_outlier,
       (long long)s->cells_filled, (long long)s->cells_nodata);
  meta(t, "layer.height", "float32, m above the geo origin's z; NaN = no data; the cell's %s",
       tv_terrain_stat_name(stat));
  meta(t, "layer.soil_id",
       "uint8: 0 default soil, 255 rock (rigid): mesh objects or materials named *rock*");
  meta(t, "layer.count",
       "uint32: points behind the cell's height (0 for no-data and filled cells)");
  meta(t, "layer.spread",
       "float32, m: standard deviation of those points' heights (NaN without points)");
  meta(t, "layer.filled", "uint8: 1 where hole filling made the height up");
}

/* ---- the pipeline ---- */

static void free_sources(Ctx* c) {
  for (int k = 0; k <= c->nsrc; k++) {
    Source* s = &c->src[k];
    tv_terrain_points_close(s->pts);
    tv_octomap_destroy(s->oct);
    free(s->vox);
    tv_terrain_mesh_destroy(s->mesh);
    tv_terrain_dem_destroy(s->dem);
    free(s->rh);
    free(s->rsoil);
  }
  free(c->src);
}

static int check_options(const tvImportOptions* o, int npaths, tvError* err) {
  if (npaths < 1) return tv_error_set(err, TV_ERR_INVALID, "inputs: none given");
  if (!(o->cell >= 0) || !isfinite(o->cell))
    return tv_error_set(err, TV_ERR_INVALID, "options: cell %g m, expected a positive length",
                        o->cell);
  if (o->min_points < 1)
    return tv_error_set(err, TV_ERR_INVALID, "options: min points %d, expected >= 1",
                        o->min_points);
  if (!(o->cluster_gap > 0) || o->cluster_min < 1)
    return tv_error_set(err, TV_ERR_INVALID,
                        "options: cluster gap %g m and size %d, expected > 0 and >= 1",
                        o->cluster_gap, o->cluster_min);
  if (!(o->outlier_k >= 0) || !(o->outlier_floor >= 0) || !(o->fill_max >= 0) || o->smooth < 0 ||
      o->smooth > 1000)
    return tv_error_set(err, TV_ERR_INVALID,
                        "options: outlier k %g, floor %g, fill %g, smooth %d: expected >= 0",
                        o->outlier_k, o->outlier_floor, o->fill_max, o->smooth);
  if (o->has_zrange && !(o->zmin <= o->zmax))
    return tv_error_set(err, TV_ERR_INVALID, "options: z range %g:%g, expected A <= B", o->zmin,
                        o->zmax);
  if (o->has_crop && !(o->crop[0] < o->crop[2] && o->crop[1] < o->crop[3]))
    return tv_error_set(err, TV_ERR_INVALID,
                        "options: crop %g,%g,%g,%g, expected xmin < xmax and ymin < ymax",
                        o->crop[0], o->crop[1], o->crop[2], o->crop[3]);
  if (o->origin_mode == TV_ORIGIN_GIVEN && !tv_all_finite(o->origin, 3))
    return tv_error_set(err, TV_ERR_INVALID, "options: origin is not finite");
  if (!(o->fuse_resolution >= 0))
    return tv_error_set(err, TV_ERR_INVALID, "options: fuse resolution must be >= 0");
  return TV_OK;
}

tvTerrain* tv_terrain_import(const char* const* paths, int npaths, const tvImportOptions* o,
                             tvImportSummary* summary, tvError* err) {
  tvImportSummary local_summary;
  tvImportSummary* sm = summary ? summary : &local_summary;
  memset(sm, 0, sizeof *sm);
  for (int k = 0; k < 3; k++) sm->bounds[k] = NAN, sm->bounds[k + 3] = NAN;
  double t0 = tv_now();
  if (check_options(o, npaths, err) != TV_OK) return NULL;
  Ctx c;
  memset(&c, 0, sizeof c);
  c.o = o;
  c.s = sm;
  c.err = err;
  c.threads = o->threads > 0 ? o->threads : omp_get_max_threads();
  sm->inputs = npaths;
  // one spare source for the fused map
  c.src = calloc((size_t)npaths + 1, sizeof(Source));
  c.xyz = malloc(sizeof(double) * 3 * (size_t)BATCH);
  c.cls = malloc((size_t)BATCH);
  c.cell = malloc(sizeof(int64_t) * (size_t)BATCH);
  c.lx = malloc(sizeof(double) * (size_t)BATCH);
  c.ly = malloc(sizeof(double) * (size_t)BATCH);
  c.lz = malloc(sizeof(double) * (size_t)BATCH);
  tvTerrain* t = NULL;
  tvAccum acc;
  memset(&acc, 0, sizeof acc);
  float *clip_ref = NULL, *clip_band = NULL;
  int rc = TV_OK;
  if (!c.src || !c.xyz || !c.cls || !c.cell || !c.lx || !c.ly || !c.lz) {
    rc = tv_error_set(err, TV_ERR_NOMEM, "inputs: out of memory for the point buffers");
    c.nsrc = -1;
    goto done;
  }
  c.nsrc = npaths;
  for (int k = 0; k < npaths && rc == TV_OK; k++) rc = open_source(&c, &c.src[k], paths[k]);
  if (rc != TV_OK) goto done;

  int npoint = 0, nsurface = 0, noct = 0;
  const Source* first_dem = NULL;
  const Source* first_oct = NULL;
  for (int k = 0; k < npaths; k++) {
    npoint += c.src[k].kind == SRC_POINTS;
    nsurface += c.src[k].surface;
    noct += c.src[k].kind == SRC_OCTOMAP;
    if (c.src[k].kind == SRC_OCTOMAP && !first_oct) first_oct = &c.src[k];
    if (c.src[k].kind == SRC_DEM && !first_dem) first_dem = &c.src[k];
  }
  tvStat stat = o->stat;
  if (stat == TV_STAT_AUTO)
    stat = (o->fuse_octomap || (noct && !npoint)) ? TV_STAT_MAX : TV_STAT_MEAN;
  int direct = npaths == 1 && nsurface == 1;
  c.npasses = (npoint ? 1 : 0) + (o->fuse_octomap ? 1 : 0) +
              (direct ? 1 : 1 + 2 * (o->outlier_k > 0) + (stat == TV_STAT_MEDIAN));
  if (o->fuse_octomap) {
    if (npoint == 0) {
      rc = tv_error_set(err, TV_ERR_INVALID,
                        "inputs: --fuse octomap needs point-cloud scans among the inputs");
      goto done;
    }
    for (int k = 0; k < npaths; k++)
      if (c.src[k].kind == SRC_POINTS && !c.src[k].has_sensor) {
        rc = tv_error_set(err, TV_ERR_INVALID,
                          "%s: --fuse octomap needs the scan's sensor origin: a pose file beside "
                          "it (%s.pose) or --sensor-origin X,Y,Z",
                          c.src[k].path, c.src[k].path);
        goto done;
      }
  }

  // pass 0: the point files' bounds, then every other input's
  if (npoint) {
    rc = bounds_pass(&c);
    if (rc != TV_OK) goto done;
    c.pass++;
  }
  for (int k = 0; k < npaths; k++)
    if (c.src[k].kind != SRC_POINTS) other_bounds(&c, &c.src[k]);

  // the local origin
  double ub[6] = {INFINITY, INFINITY, INFINITY, -INFINITY, -INFINITY, -INFINITY};
  for (int k = 0; k < npaths; k++)
    if (c.src[k].has_bounds)
      for (int q = 0; q < 3; q++)
        ub[q] = fmin(ub[q], c.src[k].bounds[q]),
        ub[q + 3] = fmax(ub[q + 3], c.src[k].bounds[q + 3]);
  if (!(ub[0] <= ub[3])) {
    rc = tv_error_set(err, TV_ERR_INVALID,
                      "inputs: no data to grid: %lld points read, %lld non-finite, %lld outside "
                      "the z range, %lld "
                      "cropped",
                      (long long)sm->points_read, (long long)sm->rejected_nonfinite,
                      (long long)sm->rejected_zrange, (long long)sm->rejected_crop);
    goto done;
  }
  if (o->origin_mode == TV_ORIGIN_GIVEN)
    memcpy(c.origin, o->origin, sizeof c.origin);
  else if (o->origin_mode == TV_ORIGIN_AUTO) {
    // local data (meshes, indoor and rover scans) keep their frame; data far out (UTM) move to
    // their centre in whole metres, so that floats downstream keep millimetres; z stays absolute
    double cx = 0.5 * (ub[0] + ub[3]), cy = 0.5 * (ub[1] + ub[4]);
    if (fabs(cx) > TV_ORIGIN_AUTO_FAR || fabs(cy) > TV_ORIGIN_AUTO_FAR) {
      c.origin[0] = floor(cx + 0.5);
      c.origin[1] = floor(cy + 0.5);
    }
  }

  // the cell: given, else the DEM's pixel, the OctoMap's leaf, or the data's density
  double cell = o->cell;
  const char* cell_from = "option";
  if (!(cell > 0)) {
    if (first_dem) {
      const tvDemInfo* d = tv_terrain_dem_info(first_dem->dem);
      if (fabs(d->pixel_x - d->pixel_y) > 1e-9 * d->pixel_x) {
        rc =
            tv_error_set(err, TV_ERR_INVALID, "%s: pixels of %g x %g m are not square: give --cell",
                         first_dem->path, d->pixel_x, d->pixel_y);
        goto done;
      }
      cell = d->pixel_x, cell_from = "the DEM's pixel";
    } else if (first_oct) {
      cell = tv_octomap_resolution(first_oct->oct), cell_from = "the OctoMap's resolution";
    } else {
      double area = (ub[3] - ub[0]) * (ub[4] - ub[1]), count = 0;
      for (int k = 0; k < npaths; k++)
        count += c.src[k].kind == SRC_MESH ? (double)tv_terrain_mesh_info(c.src[k].mesh)->triangles
                                           : (double)sm->points_read;
      // about four points (or one triangle) per cell
      double raw = c.src[0].kind == SRC_MESH ? sqrt(area / fmax(count, 1))
                                             : 2.0 * sqrt(area / fmax(count, 1));
      cell = nice_step(raw > 0 ? raw : 1.0), cell_from = "from the data's density";
    }
  }
  if (o->fuse_octomap) {
    double res = o->fuse_resolution > 0 ? o->fuse_resolution : cell;
    Source* f = &c.src[npaths];
    rc = fuse_pass(&c, f, res);
    c.nsrc = npaths + 1;
    c.pass++;
    if (rc != TV_OK) goto done;
    other_bounds(&c, f);
  }
  // cells line up with a DEM's pixels when the cell is its pixel, else with the local origin
  double ax = 0, ay = 0;
  if (first_dem) {
    const tvDemInfo* d = tv_terrain_dem_info(first_dem->dem);
    if (fabs(cell - d->pixel_x) <= 1e-9 * cell) {
      // the pixel edge nearest the local origin (rounding, not floor: never a cell off)
      ax = d->left - c.origin[0] - round((d->left - c.origin[0]) / cell) * cell;
      ay = d->bottom - c.origin[1] - round((d->bottom - c.origin[1]) / cell) * cell;
    }
  }
  rc = make_grid(&c, cell, ax, ay);
  if (rc != TV_OK) goto done;
  sm->cells = (int64_t)c.g.nx * c.g.ny;

  t = tv_terrain_create(&c.g, err);
  if (!t) {
    rc = err ? err->code : TV_ERR_NOMEM;
    goto done;
  }
  tv_terrain_set_geo_origin(t, c.origin);
  uint8_t* soil = tv_terrain_add_layer(t, TV_LAYER_SOIL, TV_LAYER_U8, err);
  uint32_t* count = tv_terrain_add_layer(t, TV_LAYER_COUNT, TV_LAYER_U32, err);
  float* spread = tv_terrain_add_layer(t, TV_LAYER_SPREAD, TV_LAYER_F32, err);
  uint8_t* filled = tv_terrain_add_layer(t, TV_LAYER_FILLED, TV_LAYER_U8, err);
  float* h = tv_terrain_heights(t);
  if (!soil || !count || !spread || !filled) {
    rc = err ? err->code : TV_ERR_NOMEM;
    goto done;
  }
  for (int k = 0; k < c.nsrc && rc == TV_OK; k++)
    if (c.src[k].surface) rc = sample_surface(&c, &c.src[k]);
  if (rc != TV_OK) goto done;
  size_t ncell = (size_t)sm->cells;

  if (direct) {
    // one mesh or DEM: its samples are the cells
    Source* s = &c.src[0];
    for (size_t q = 0; q < ncell; q++) h[q] = NAN, spread[q] = NAN;
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    int32_t w = s->ri1 - s->ri0;
    for (int32_t j = s->rj0; j < s->rj1; j++)
      for (int32_t i = s->ri0; i < s->ri1; i++) {
        size_t r = (size_t)(j - s->rj0) * (size_t)w + (size_t)(i - s->ri0);
        float z = s->rh[r];
        if (isnan(z)) continue;
        sm->points_read++;
        double wz = (double)z + c.origin[2];
        if (o->has_zrange && !(wz >= o->zmin && wz <= o->zmax)) {
          sm->rejected_zrange++;
          continue;
        }
        size_t q = (size_t)j * c.g.nx + i;
        h[q] = z;
        spread[q] = 0;
        count[q] = 1;
        soil[q] = s->rsoil[r];
        double p[3] = {c.g.x0 + (i + 0.5) * c.g.cell, c.g.y0 + (j + 0.5) * c.g.cell, z};
        for (int a = 0; a < 3; a++) lo[a] = fmin(lo[a], p[a]), hi[a] = fmax(hi[a], p[a]);
        sm->points_used++;
      }
    for (int a = 0; a < 3; a++)
      sm->bounds[a] = lo[a] + c.origin[a], sm->bounds[a + 3] = hi[a] + c.origin[a];
    c.pass++;
  } else {
    rc = tv_accum_init(&acc, &c.g, stat, count, soil, c.threads, err);
    if (rc != TV_OK) goto done;
    rc = grid_pass(&c, &acc, TV_ACCUM_STATS, 1, "gridding");
    c.pass++;
    // two rounds: the first, from statistics that the outliers spoil, removes the gross ones;
    // the second, from the cleaned statistics, is sharp
    for (int round = 0; rc == TV_OK && o->outlier_k > 0 && round < 2; round++) {
      free(clip_ref);
      free(clip_band);
      clip_ref = clip_band = NULL;
      acc.clip_ref = acc.clip_band = NULL;
      rc = clip_bands(&c, &acc, &clip_ref, &clip_band);
      if (rc == TV_OK) {
        tv_accum_reset(&acc);
        acc.clip_ref = clip_ref;
        acc.clip_band = clip_band;
        rc = grid_pass(&c, &acc, TV_ACCUM_STATS, 0, "outliers");
        sm->rejected_outlier = acc.outliers;
        c.pass++;
      }
    }
    if (rc != TV_OK) goto done;
    sm->points_used = acc.used;
    double lo[3], hi[3];
    memcpy(lo, acc.lo, sizeof lo);
    memcpy(hi, acc.hi, sizeof hi);
    if (stat == TV_STAT_MEDIAN) {
      rc = tv_accum_begin_scatter(&acc, err);
      if (rc == TV_OK) rc = grid_pass(&c, &acc, TV_ACCUM_SCATTER, 0, "median");
      c.pass++;
      if (rc != TV_OK) goto done;
    }
    if (lo[0] <= hi[0])
      for (int a = 0; a < 3; a++)
        sm->bounds[a] = lo[a] + c.origin[a], sm->bounds[a + 3] = hi[a] + c.origin[a];
    tv_accum_finish(&acc, o->cluster_gap, o->cluster_min, h, spread);
  }

  // clean-up of cells
  for (size_t q = 0; q < ncell; q++) {
    if (count[q] > 0 && count[q] < (uint32_t)o->min_points) {
      h[q] = NAN;
      sm->cells_sparse++;
    }
  }
  for (size_t q = 0; q < ncell; q++) sm->cells_with_data += !isnan(h[q]);
  if (o->outlier_k > 0) {
    int64_t d = tv_filter_outlier_cells(&c.g, h, o->outlier_k, o->outlier_floor, c.threads, err);
    if (d < 0) {
      rc = (int)d;
      goto done;
    }
    sm->cells_outlier = d;
  }
  if (o->fill_max > 0) {
    progress(&c, 1.0, "filling");
    int64_t f = tv_fill_holes(&c.g, h, filled, o->fill_max, c.threads, err);
    if (f < 0) {
      rc = (int)f;
      goto done;
    }
    sm->cells_filled = f;
  }
  if (o->smooth > 0) {
    rc = tv_filter_smooth(&c.g, h, o->smooth, c.threads, err);
    if (rc != TV_OK) goto done;
  }
  for (size_t q = 0; q < ncell; q++) {
    if (isnan(h[q]) || filled[q]) {
      count[q] = 0;
      spread[q] = NAN;
      if (isnan(h[q])) soil[q] = TV_SOIL_DEFAULT;
    }
    sm->cells_nodata += isnan(h[q]);
    sm->cells_rock += soil[q] == TV_SOIL_ROCK;
  }
  write_meta(&c, t, stat, cell_from);
  rc = tv_terrain_commit(t, err);
  progress(&c, 1.0, "done");

done:
  tv_accum_free(&acc);
  free(clip_ref);
  free(clip_band);
  if (c.src) {
    c.nsrc = npaths; /* free_sources visits the spare one for the fused map too */
    free_sources(&c);
  }
  free(c.xyz);
  free(c.cls);
  free(c.cell);
  free(c.lx);
  free(c.ly);
  free(c.lz);
  sm->passes = c.pass;
  sm->seconds = tv_now() - t0;
  if (rc != TV_OK) {
    tv_terrain_destroy(t);
    return NULL;
  }
  return t;
}
