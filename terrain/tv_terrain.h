/* tv_terrain.h: the heightfield terrain and its layers.
 *
 * CONVENTIONS
 *   - A terrain is a regular grid of nx * ny square cells of size `cell` (m). Cell (i, j) covers
 *     [x0 + i*cell, x0 + (i+1)*cell] x [y0 + j*cell, y0 + (j+1)*cell] in the local world frame
 *     (z up) and its values describe the vertical column through its centre.
 *   - Every layer is an array of nx * ny values stored row by row: index j * nx + i.
 *   - The "height" layer (float32, m) always exists; NaN marks a no-data cell, which every
 *     consumer skips and counts.
 *   - Coordinates are local: geo_origin holds the world position (e.g. UTM easting, northing,
 *     elevation) of the local origin, in double precision.
 *   - The terrain owns its layers; tv_terrain_destroy frees them and accepts NULL. A committed
 *     terrain is read-only and may be read from many threads; writers (soil deformation,
 *     importers) must be alone.
 */
#ifndef TV_TERRAIN_H
#define TV_TERRAIN_H

#include "tv_base.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct tvTerrain tvTerrain;

typedef struct tvGrid {
  int32_t nx, ny; /* cells along x and y */
  double cell;    /* cell edge, m */
  double x0, y0;  /* local position of the lower-left corner of cell (0, 0), m */
} tvGrid;

typedef enum tvLayerType {
  TV_LAYER_F32 = 1,
  TV_LAYER_U8 = 2,
  TV_LAYER_U16 = 3,
  TV_LAYER_U32 = 4,
} tvLayerType;

/* Bytes of one value of a layer type (0 for an unknown type). */
size_t tv_layer_type_size(tvLayerType t);
const char* tv_layer_type_name(tvLayerType t);

#define TV_LAYER_NAME_MAX 31

/* Largest grid accepted, and the memory it would need; used to refuse impossible requests. */
#define TV_GRID_MAX_CELLS ((int64_t)1 << 34)

/* Check a grid (positive finite cell, 1 <= nx, ny, finite origin) and that `bytes_per_cell`
 * times its cells fits in this machine's memory; the message gives the estimate. */
int tv_grid_check(const tvGrid* g, double bytes_per_cell, tvError* err);

/* A terrain with a zero height layer. NULL on an invalid grid or when memory is short. */
tvTerrain* tv_terrain_create(const tvGrid* g, tvError* err);
void tv_terrain_destroy(tvTerrain* t);

/* A deep copy (all layers and metadata); NULL when memory is short. */
tvTerrain* tv_terrain_clone(const tvTerrain* t, tvError* err);

const tvGrid* tv_terrain_grid(const tvTerrain* t);
/* Heights for writing: marks the commit stale (see tv_terrain_commit). */
float* tv_terrain_heights(tvTerrain* t);
const float* tv_terrain_heights_const(const tvTerrain* t);

/* Add a zero-filled layer, or return the existing one of that name and type. NULL when the
 * name is too long or used with another type, or memory is short. */
void* tv_terrain_add_layer(tvTerrain* t, const char* name, tvLayerType type, tvError* err);
/* A layer's data by name, or NULL; *type (may be NULL) receives its type. */
void* tv_terrain_layer(tvTerrain* t, const char* name, tvLayerType* type);
const void* tv_terrain_layer_const(const tvTerrain* t, const char* name, tvLayerType* type);
int tv_terrain_remove_layer(tvTerrain* t, const char* name);
int tv_terrain_layer_count(const tvTerrain* t);

/* A count of the terrain's possible writes: every call that hands out heights or a layer for
 * writing (tv_terrain_heights, tv_terrain_layer, tv_terrain_add_layer), adds, attaches or
 * removes a layer, or writes heights itself (tv_soil_deposit) moves it on. A reader that finds
 * the same count after as before knows that nothing was written in between, provided writers
 * write only through pointers handed out after their reads. Safe to read from many threads. */
uint64_t tv_terrain_edits(const tvTerrain* t);
/* Name and type of layer k (0 <= k < count); the height layer is layer 0. */
const char* tv_terrain_layer_info(const tvTerrain* t, int k, tvLayerType* type);

/* Metadata: short key/value strings kept with the terrain (and in its file). Setting an
 * existing key replaces its value. */
int tv_terrain_set_meta(tvTerrain* t, const char* key, const char* value);
const char* tv_terrain_get_meta(const tvTerrain* t, const char* key);
int tv_terrain_meta_count(const tvTerrain* t);
void tv_terrain_meta_at(const tvTerrain* t, int k, const char** key, const char** value);

void tv_terrain_set_geo_origin(tvTerrain* t, const double origin[3]);
void tv_terrain_geo_origin(const tvTerrain* t, double origin[3]);

/* Cell holding local point (x, y); returns 0 and fills i, j, or -1 when outside the grid. */
int tv_terrain_cell_of(const tvTerrain* t, double x, double y, int32_t* i, int32_t* j);

/* Height of the cell holding (x, y), or NaN outside the grid or on no-data. */
double tv_terrain_height_at(const tvTerrain* t, double x, double y);

/* Unit upward normal of cell (i, j) from central differences of its neighbours (one-sided at
 * the border, (0,0,1) where neighbours are no-data). */
void tv_terrain_normal(const tvTerrain* t, int32_t i, int32_t j, double n[3]);

/* Number of no-data (NaN) cells; min and max of the finite heights (NaN if none). */
int64_t tv_terrain_nodata_count(const tvTerrain* t);
void tv_terrain_height_range(const tvTerrain* t, double* zmin, double* zmax);

/* ---- commit: the acceleration queries use ---- */

/* Side of the square tiles whose maximum height a committed terrain keeps. */
#define TV_TILE 8

/* Build the per-tile maximum heights that let contact queries skip ground far below a wheel.
 * Handing out the heights for writing (tv_terrain_heights) marks them stale; queries on a
 * stale terrain still work, scanning cells instead of tiles. */
int tv_terrain_commit(tvTerrain* t, tvError* err);

/* Refresh the tiles over cells [i0, i1] x [j0, j1] after only those heights changed, and mark
 * the tiles valid again. */
void tv_terrain_update_region(tvTerrain* t, int32_t i0, int32_t j0, int32_t i1, int32_t j1);

/* Refresh the tiles over cells [i0, i1] x [j0, j1] and leave whether they count as valid as it
 * is: for writers of disjoint regions at once (tv_wheel_commit_batch), whose caller marks them
 * valid after with tv_terrain_update_region. */
void tv_terrain_refresh_tiles(tvTerrain* t, int32_t i0, int32_t j0, int32_t i1, int32_t j1);

/* Highest finite height over cells [i0, i1] x [j0, j1] (clamped to the grid), from the tiles
 * when they are valid (then possibly a little higher than the cells, never lower), else by
 * scanning; -INFINITY when the region is empty or all no-data. */
double tv_terrain_max_over(const tvTerrain* t, int32_t i0, int32_t j0, int32_t i1, int32_t j1);

/* 0 when the tiles are valid and none over cells [i0, i1] x [j0, j1] (clamped to the grid)
 * holds a no-data cell; 1 otherwise (some may be no-data). */
int tv_terrain_nodata_near(const tvTerrain* t, int32_t i0, int32_t j0, int32_t i1, int32_t j1);

/* ---- terrains made in code ---- */

/* Flat at height z. */
tvTerrain* tv_terrain_make_flat(const tvGrid* g, double z, tvError* err);

/* A tilted plane z = z0 + sx * x + sy * y (sx, sy are slopes dz/dx, dz/dy). */
tvTerrain* tv_terrain_make_plane(const tvGrid* g, double z0, double sx, double sy, tvError* err);

/* Seeded random rough ground: fractal value noise with `octaves` octaves, the first of
 * wavelength `wavelength` (m), each next one half as long and `persistence` times as high,
 * scaled so that the standard deviation of the heights is about `rms` (m), around z0.
 * The same seed gives the same bytes on every machine and for any thread count. */
typedef struct tvRoughSpec {
  double z0;
  double rms;         /* target RMS height, m */
  double wavelength;  /* longest wavelength, m */
  int octaves;        /* 1..16 */
  double persistence; /* amplitude ratio between octaves, (0, 1] */
  uint64_t seed;
} tvRoughSpec;

tvTerrain* tv_terrain_make_rough(const tvGrid* g, const tvRoughSpec* spec, tvError* err);


/* ---- standard layers ---- */

/* Names of the layers the importers write (besides "height"):
 *   soil_id  uint8    soil set of the cell: 0 the terrain's default soil, TV_SOIL_ROCK rigid rock
 *   count    uint32   points that went into the cell (after rejection)
 *   spread   float32  standard deviation of those points' heights, m (NaN without data)
 *   filled   uint8    1 where hole filling made the height up, else 0 */
#define TV_LAYER_SOIL "soil_id"
#define TV_LAYER_COUNT "count"
#define TV_LAYER_SPREAD "spread"
#define TV_LAYER_FILLED "filled"
#define TV_SOIL_DEFAULT 0
#define TV_SOIL_ROCK 255

/* ---- terrain files (.tvt) ----
 * A little-endian binary file laid out so that it can be memory-mapped: a 128-byte header
 * (magic, version, grid, origin, offsets, CRC-32C of header, layer table and metadata), a
 * table of 64-byte layer entries (name, type, offset, size, CRC-32C of the data), the
 * metadata as key NUL value NUL pairs, then each layer's raw values at a 64-byte aligned
 * offset. README.md ("The terrain file") documents every field. */

#define TV_TERRAIN_FILE_VERSION 1

/* Load flags. */
#define TV_LOAD_NO_VERIFY 1 /* skip the CRC of the layer data (header and table are checked) */

/* Write a terrain to path through a temporary file renamed into place. The bytes depend only
 * on the terrain's grid, origin, layers and metadata. */
int tv_terrain_save(const tvTerrain* t, const char* path, tvError* err);

/* Map a terrain file (private, copy-on-write: writes to the layers never reach the file) and
 * check it: magic, version, sizes against the file's length, checksums. The layers point into
 * the mapping, which tv_terrain_destroy releases. The terrain comes back committed. */
tvTerrain* tv_terrain_load(const char* path, int flags, tvError* err);

/* The same checks on a file held in memory (copied; `name` labels messages). */
tvTerrain* tv_terrain_load_memory(const void* data, size_t size, const char* name, tvError* err);

/* ---- export ---- */

/* Write the heightfield as a mesh (one vertex per cell centre with data, local coordinates,
 * two triangles per square of four such cells): binary little-endian PLY or OBJ text. */
int tv_terrain_export_ply(const tvTerrain* t, const char* path, tvError* err);
int tv_terrain_export_obj(const tvTerrain* t, const char* path, tvError* err);

/* Write the heights as a one-band float32 GeoTIFF (no-data NaN, north up, the geotransform in
 * the geo-origin frame): terrain_gdal.c. */
int tv_terrain_export_geotiff(const tvTerrain* t, const char* path, tvError* err);

/* Write a grey image of the heights for a quick look: 8-bit, lowest height 1, highest 255,
 * no-data 0, north up; PNG (terrain_png.c) or binary PGM. */
int tv_terrain_export_png(const tvTerrain* t, const char* path, tvError* err);
int tv_terrain_export_pgm(const tvTerrain* t, const char* path, tvError* err);

/* By the extension of path: .ply, .obj, .tif/.tiff, .png, .pgm. */
int tv_terrain_export(const tvTerrain* t, const char* path, tvError* err);

/* Minimum, maximum and mean of layer k over its finite values (float layers) or all cells
 * (integer layers); NaN when there is none. Returns the number of values counted. */
int64_t tv_terrain_layer_stats(const tvTerrain* t, int k, double* min, double* max, double* mean);

#ifdef __cplusplus
}
#endif

#endif
