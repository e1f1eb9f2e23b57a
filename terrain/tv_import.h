/* tv_import.h: terrains from laser scans, meshes and DEMs: point readers and the gridding
 * pipeline behind `terravol import`.
 *
 * CONVENTIONS
 *   - Readers return points in the file's own frame, in double precision (LAS scale and offset
 *     applied); the import moves them by a sensor pose, then shifts them to a local origin so
 *     that UTM eastings and northings keep their centimetres in the float32 heights. That
 *     origin becomes the terrain's geo origin.
 *   - Every reader checks what a header claims against the file's size before reading, and
 *     reports trouble as one line: file, place, value found, value expected.
 *   - Readers stream: memory stays bounded by a block of points, except PCD
 *     binary_compressed, whose one LZF block holds the whole cloud.
 *   - Results are deterministic: the same inputs and options give the same terrain bytes for
 *     any number of threads.
 */
#ifndef TV_IMPORT_H
#define TV_IMPORT_H

#include "tv_terrain.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- point readers ---- */

typedef enum tvPointFormat {
  TV_POINTS_AUTO = 0, /* by the file's extension, then its first bytes */
  TV_POINTS_LAS,
  TV_POINTS_PCD,
  TV_POINTS_PLY,
  TV_POINTS_XYZ,
} tvPointFormat;

typedef struct tvPointReader tvPointReader;

/* What a reader learnt from its header. */
typedef struct tvPointInfo {
  tvPointFormat format;
  int64_t declared;    /* points the header declares (checked against the file), -1 unknown */
  int has_bounds;      /* LAS: the header's bounds (world, m) */
  double bounds[6];    /* xmin, ymin, zmin, xmax, ymax, zmax */
  int has_viewpoint;   /* PCD: a VIEWPOINT other than the identity */
  double viewpoint[7]; /* tx ty tz qw qx qy qz */
  int mesh_faces;      /* PLY: faces in a face element (0 for a point cloud) */
  char detail[96];     /* e.g. "LAS 1.4 point format 6 (30-byte records)" */
} tvPointInfo;

/* Open a point file (LAS 1.0-1.4 formats 0-10, PCD v0.7, PLY, XYZ/CSV text). NULL and err on
 * failure (a LAZ file is refused: it must be decompressed first). */
tvPointReader* tv_terrain_points_open(const char* path, tvPointFormat format, tvError* err);

/* The same over bytes in memory (not copied: they must outlive the reader); `name` labels
 * messages. Used by the fuzz targets. */
tvPointReader* tv_terrain_points_open_memory(const void* data, size_t size, tvPointFormat format,
                                             const char* name, tvError* err);

const tvPointInfo* tv_terrain_points_info(const tvPointReader* r);

/* Read up to max points into xyz (3 doubles each, x y z). Returns how many (0 at the end) or a
 * negative tvStatus with err set. Non-finite coordinates are passed on for the caller to count. */
int64_t tv_terrain_points_read(tvPointReader* r, double* xyz, int64_t max, tvError* err);

/* Start again from the first point. */
int tv_terrain_points_rewind(tvPointReader* r, tvError* err);

/* Fraction of the input consumed, 0..1, for progress bars. */
double tv_terrain_points_progress(const tvPointReader* r);

void tv_terrain_points_close(tvPointReader* r);

/* Name of a format ("las", "pcd", "ply", "xyz"). */
const char* tv_terrain_points_format_name(tvPointFormat f);

/* A sensor pose: 16 numbers, a row-major 4 x 4 matrix taking scan coordinates to the world
 * (last row 0 0 0 1, rotation orthonormal within 1e-6). Blank, comma and '#' comments allowed. */
int tv_terrain_pose_read(const char* path, double m[16], tvError* err);
int tv_terrain_pose_parse(const char* text, size_t len, const char* name, double m[16],
                          tvError* err);

/* The pose file beside a scan: "<scan>.pose" or, failing that, the scan's name with its
 * extension replaced by ".pose". Returns 1 and fills path_out when one exists, else 0. */
int tv_terrain_pose_find(const char* scan, char* path_out, size_t n);

/* ---- gridding ---- */

typedef enum tvStat {
  TV_STAT_AUTO = 0, /* mean for clouds, max for occupancy maps (voxel tops) */
  TV_STAT_MIN,
  TV_STAT_MAX,
  TV_STAT_MEAN,
  TV_STAT_MEDIAN,         /* memory grows with the points (4 bytes each) */
  TV_STAT_LOWEST_CLUSTER, /* ground under vegetation or dust: see tvImportOptions */
} tvStat;

const char* tv_terrain_stat_name(tvStat s);
/* "min", "max", "mean", "median", "lowest-cluster" (or "auto"); -1 when unknown. */
int tv_terrain_stat_parse(const char* name, tvStat* s);

/* Data whose centre lies farther than this from the input frame's origin (m) get a local
 * origin of their own under TV_ORIGIN_AUTO. */
#define TV_ORIGIN_AUTO_FAR 10000.0

typedef enum tvOriginMode {
  TV_ORIGIN_AUTO = 0, /* data within TV_ORIGIN_AUTO_FAR keep their frame; farther ones move to
                         their centre rounded to a whole metre; z: 0 */
  TV_ORIGIN_ZERO,     /* keep the input coordinates */
  TV_ORIGIN_GIVEN,    /* origin[] below */
} tvOriginMode;

/* Progress callback: fraction done 0..1 and the name of the current stage. */
typedef void (*tvProgressFn)(double fraction, const char* stage, void* user);

typedef struct tvImportOptions {
  double cell; /* m; 0: the DEM's own pixel, else required */
  tvStat stat;
  int min_points;       /* cells with fewer points become no-data (>= 1) */
  double cluster_gap;   /* lowest-cluster: largest height gap inside a cluster, m */
  int cluster_min;      /* lowest-cluster: fewest points a ground cluster has */
  double outlier_k;     /* > 0: reject points beyond k sigma of their cell (one re-pass)
                           and cells beyond k robust sigma of their 3 x 3 neighbours */
  double outlier_floor; /* m: a cell's deviation below this is never an outlier */
  double fill_max;      /* m; > 0: fill interior holes up to this distance from data */
  int smooth;           /* passes of a 3 x 3 binomial filter over the heights */
  int has_zrange;
  double zmin, zmax; /* world z range kept, m: drops ceilings and overhangs */
  int has_crop;
  double crop[4]; /* world xmin, ymin, xmax, ymax kept */
  tvOriginMode origin_mode;
  double origin[3]; /* world position of the local origin for TV_ORIGIN_GIVEN */
  int has_sensor_origin;
  double sensor_origin[3]; /* world position of the sensor of scans without a pose file */
  int use_pose_files;      /* look for "<scan>.pose" beside each scan (default 1) */
  int fuse_octomap;        /* insert scans into an OcTree with their sensor origins, carve
                              free space and grid the occupied voxels */
  double fuse_resolution;  /* OcTree leaf size, m; 0: the cell */
  int mesh_up_y;           /* meshes are y-up (glTF): turn them z-up */
  int points_only;         /* read PLY meshes as vertex clouds instead of rasterising them */
  int threads;             /* 0: OpenMP's default */
  tvProgressFn progress;
  void* progress_user;
} tvImportOptions;

tvImportOptions tv_terrain_import_options_default(void);

typedef struct tvImportSummary {
  int inputs;
  int64_t points_read;        /* points (or voxel tops, mesh and DEM samples) seen */
  int64_t rejected_nonfinite; /* NaN or infinite coordinates */
  int64_t rejected_zrange;    /* outside the z range */
  int64_t rejected_crop;      /* outside the crop rectangle */
  int64_t rejected_outlier;   /* beyond k sigma of their cell */
  int64_t points_used;
  int64_t cells;
  int64_t cells_with_data; /* before filling */
  int64_t cells_sparse;    /* dropped for fewer than min_points */
  int64_t cells_outlier;   /* dropped by the neighbour test */
  int64_t cells_filled;
  int64_t cells_nodata; /* at the end */
  int64_t cells_rock;
  double bounds[6]; /* world xmin, ymin, zmin, xmax, ymax, zmax of the points used */
  double seconds;
  int passes; /* reads of the inputs */
} tvImportSummary;

/* Grid the inputs (point files, OctoMap .bt/.ot, meshes, GeoTIFF DEMs; the kind is chosen by
 * extension) into one terrain with layers height, soil_id, count, spread and filled and
 * metadata recording every choice. NULL and err on failure; summary (may be NULL) is filled
 * either way as far as the import got. */
tvTerrain* tv_terrain_import(const char* const* paths, int npaths, const tvImportOptions* o,
                             tvImportSummary* summary, tvError* err);

#ifdef __cplusplus
}
#endif

#endif
