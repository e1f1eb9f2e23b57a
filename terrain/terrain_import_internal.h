/* terrain_import_internal.h: the pieces of the import pipeline (terrain_import.c) and the
 * adapters it reads through, shared inside the terrain library and with its tests. */
#ifndef TV_TERRAIN_IMPORT_INTERNAL_H
#define TV_TERRAIN_IMPORT_INTERNAL_H

#include "terrain_internal.h"
#include "tv_import.h"

/* ---- per-cell accumulation (terrain_gridding.c) ---- */

#define TV_LOW_K 8 /* lowest heights kept per cell for the lowest-cluster statistic */

/* A batch of points in local coordinates, already given their cell (-1: rejected). */
typedef struct tvBatch {
  int64_t n;
  const int64_t* cell;
  const double* z;    /* local height, m */
  const uint8_t* cls; /* soil id of each point (NULL: all default soil) */
  const double* x;    /* local x, y of each point for the bounds (may be NULL) */
  const double* y;
} tvBatch;

typedef enum tvAccumMode {
  TV_ACCUM_STATS = 0, /* count, mean, spread, min/max, lowest values */
  TV_ACCUM_SCATTER,   /* median: store every height in its cell's slot */
} tvAccumMode;

typedef struct tvAccum {
  tvGrid grid;
  int64_t ncell;
  tvStat stat;
  int threads;
  uint32_t* count; /* points per cell */
  double* mean;
  double* m2;   /* sum of squared deviations from the mean (Welford) */
  float* ext;   /* min (TV_STAT_MIN) or max (TV_STAT_MAX), else NULL */
  float* low;   /* TV_LOW_K lowest per cell, ascending (lowest-cluster), else NULL */
  uint8_t* cls; /* highest soil id of the cell's points */
  /* when set, a point farther than clip_band[c] from the reference surface (clip_ref at the
   * cell centres, interpolated bilinearly to the point) is an outlier; NaN references and
   * infinite bands accept everything */
  const float* clip_ref;
  const float* clip_band;
  /* median: slots per cell */
  int64_t* start;
  uint32_t* fill;
  float* vals;
  /* bounds of the points used, local */
  double lo[3], hi[3];
  int64_t used, outliers;
} tvAccum;

/* Allocate the arrays a statistic needs (count and cls are allocated by the caller, usually as
 * the terrain's own layers, and passed in). */
int tv_accum_init(tvAccum* a, const tvGrid* g, tvStat stat, uint32_t* count, uint8_t* cls,
                  int threads, tvError* err);
void tv_accum_free(tvAccum* a);
/* Zero the statistics for another pass (the clip band stays). */
void tv_accum_reset(tvAccum* a);
/* Add a batch, or scatter it in TV_ACCUM_SCATTER mode. Each thread owns a band of rows and
 * takes the batch's points of its rows in order, so every cell sees its points in input order
 * whatever the thread count: the sums are bit-identical. */
void tv_accum_add(tvAccum* a, const tvBatch* b, tvAccumMode mode);
/* Prepare the median slots from the counts (after a stats pass); memory grows with points. */
int tv_accum_begin_scatter(tvAccum* a, tvError* err);
/* The chosen statistic, the spread and the count into the layers (NaN where no data). */
void tv_accum_finish(const tvAccum* a, double cluster_gap, int cluster_min, float* height,
                     float* spread);
/* The ground estimate of a cell from its m lowest heights v (ascending) out of count: the
 * mean of the lowest run of heights with gaps <= gap holding at least min(min_points,
 * max(1, count / 4)) of them; when no run is that large, the largest run (the lowest of equals).
 * A run reaching the end of the window stops there: the estimate then leans low. */
double tv_lowest_cluster(const float* v, int m, int64_t count, double gap, int min_points);
/* Median of n values (reorders them). */
double tv_median_inplace(float* v, int64_t n);

/* ---- clean-up (terrain_fill.c, terrain_filter.c) ---- */

/* Fill interior holes (no-data regions not touching the border) whose cells lie within
 * max_dist (m) of data; marks filled[] and returns the number filled (< 0 on no memory). */
int64_t tv_fill_holes(const tvGrid* g, float* h, uint8_t* filled, double max_dist, int threads,
                      tvError* err);

/* Drop cells farther than k robust sigma (and floor m) from the median of their 3 x 3
 * neighbours; returns how many became no-data. */
int64_t tv_filter_outlier_cells(const tvGrid* g, float* h, double k, double floor, int threads,
                                tvError* err);

/* Passes of a 3 x 3 binomial filter over cells with data (no-data stays). */
int tv_filter_smooth(const tvGrid* g, float* h, int passes, int threads, tvError* err);

/* ---- meshes (terrain_mesh.c: assimp and Embree) ---- */

typedef struct tvTerrainMesh tvTerrainMesh;

typedef struct tvTerrainMeshInfo {
  int64_t triangles, rock_triangles;
  int objects, rock_objects;
  double bounds[6]; /* world xmin, ymin, zmin, xmax, ymax, zmax */
} tvTerrainMeshInfo;

tvTerrainMesh* tv_terrain_mesh_load(const char* path, int up_y, tvError* err);
tvTerrainMesh* tv_terrain_mesh_load_memory(const void* data, size_t size, const char* ext_hint,
                                           const char* name, int up_y, tvError* err);
const tvTerrainMeshInfo* tv_terrain_mesh_info(const tvTerrainMesh* m);
/* Cast one ray down through the centre of every cell of rows [j0, j1) and columns [i0, i1) of
 * grid g (local frame, origin = world position of local 0), from z_top down to z_bottom
 * (world): h (local heights, NaN where no hit) and soil (TV_SOIL_ROCK where the hit triangle
 * belongs to a rock object), both (j1 - j0) x (i1 - i0) row by row. */
int tv_terrain_mesh_raster(const tvTerrainMesh* m, const tvGrid* g, const double origin[3],
                           int32_t i0, int32_t j0, int32_t i1, int32_t j1, double z_top,
                           double z_bottom, float* h, uint8_t* soil, int threads, tvError* err);
void tv_terrain_mesh_destroy(tvTerrainMesh* m);

/* ---- DEM rasters (terrain_gdal.c) ---- */

typedef struct tvDem tvDem;

typedef struct tvDemInfo {
  int32_t nx, ny;
  double pixel_x, pixel_y; /* pixel size, m (both positive) */
  double left, bottom;     /* world position of the raster's lower-left corner */
  double zmin, zmax;
  int64_t nodata_pixels;
  char detail[128];
} tvDemInfo;

tvDem* tv_terrain_dem_load(const char* path, tvError* err);
tvDem* tv_terrain_dem_load_memory(const void* data, size_t size, const char* name, tvError* err);
const tvDemInfo* tv_terrain_dem_info(const tvDem* d);
/* Heights at the centres of cells [i0, i1) x [j0, j1) of g: bilinear between pixel centres,
 * exact where the centres coincide, NaN outside or next to no-data. Local heights. */
int tv_terrain_dem_sample(const tvDem* d, const tvGrid* g, const double origin[3], int32_t i0,
                          int32_t j0, int32_t i1, int32_t j1, float* h, int threads, tvError* err);
void tv_terrain_dem_destroy(tvDem* d);

#endif
