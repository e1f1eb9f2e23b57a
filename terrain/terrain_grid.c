/* terrain_grid.c: the grid, its layers and metadata. */
#define _DEFAULT_SOURCE
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <unistd.h>

#include "terrain_internal.h"

size_t tv_layer_type_size(tvLayerType t) {
  switch (t) {
    case TV_LAYER_F32: return 4;
    case TV_LAYER_U8: return 1;
    case TV_LAYER_U16: return 2;
    case TV_LAYER_U32: return 4;
  }
  return 0;
}

const char* tv_layer_type_name(tvLayerType t) {
  switch (t) {
    case TV_LAYER_F32: return "float32";
    case TV_LAYER_U8: return "uint8";
    case TV_LAYER_U16: return "uint16";
    case TV_LAYER_U32: return "uint32";
  }
  return "unknown";
}

static double machine_memory_bytes(void) {
  long pages = sysconf(_SC_PHYS_PAGES), size = sysconf(_SC_PAGESIZE);
  if (pages <= 0 || size <= 0) return 16e9;
  return (double)pages * (double)size;
}

int tv_grid_check(const tvGrid* g, double bytes_per_cell, tvError* err) {
  if (!g) return tv_error_set(err, TV_ERR_INVALID, "grid: missing");
  if (!(g->cell > 0.0) || !isfinite(g->cell))
    return tv_error_set(err, TV_ERR_INVALID, "grid: cell size %g m, expected a positive finite value",
                        g->cell);
  if (g->nx < 1 || g->ny < 1)
    return tv_error_set(err, TV_ERR_INVALID, "grid: %d x %d cells, expected at least 1 x 1", g->nx,
                        g->ny);
  if (!isfinite(g->x0) || !isfinite(g->y0))
    return tv_error_set(err, TV_ERR_INVALID, "grid: origin (%g, %g) is not finite", g->x0, g->y0);
  double cells = (double)g->nx * (double)g->ny;
  double need = cells * bytes_per_cell, have = machine_memory_bytes();
  if (cells > (double)TV_GRID_MAX_CELLS || need > 0.8 * have)
    return tv_error_set(err, TV_ERR_NOMEM,
                        "grid: %d x %d cells at %g m would need %.1f GiB, more than the %.1f GiB "
                        "this machine has",
                        g->nx, g->ny, g->cell, need / 1073741824.0, have / 1073741824.0);
  return TV_OK;
}

tvTerrain* tv_terrain_alloc(const tvGrid* g, tvError* err) {
  if (tv_grid_check(g, 0.0, err) != TV_OK) return NULL;
  tvTerrain* t = calloc(1, sizeof *t);
  if (!t) {
    tv_error_set(err, TV_ERR_NOMEM, "terrain: out of memory");
    return NULL;
  }
  t->grid = *g;
  atomic_init(&t->edits, 0);
  return t;
}

tvTerrain* tv_terrain_create(const tvGrid* g, tvError* err) {
  if (tv_grid_check(g, 4.0, err) != TV_OK) return NULL;
  tvTerrain* t = tv_terrain_alloc(g, err);
  if (!t) return NULL;
  if (!tv_terrain_add_layer(t, "height", TV_LAYER_F32, err)) {
    tv_terrain_destroy(t);
    return NULL;
  }
  return t;
}

void tv_terrain_destroy(tvTerrain* t) {
  if (!t) return;
  for (int k = 0; k < t->nlayers; k++)
    if (t->layers[k].owned) free(t->layers[k].data);
  for (int k = 0; k < t->nmeta; k++) {
    free(t->meta_key[k]);
    free(t->meta_val[k]);
  }
  if (t->map_base) munmap(t->map_base, t->map_len);
  free(t->tile_max);
  free(t->tile_nodata);
  free(t);
}

static size_t cells_of(const tvTerrain* t) { return (size_t)t->grid.nx * (size_t)t->grid.ny; }

tvTerrain* tv_terrain_clone(const tvTerrain* t, tvError* err) {
  tvTerrain* c = tv_terrain_alloc(&t->grid, err);
  if (!c) return NULL;
  memcpy(c->geo_origin, t->geo_origin, sizeof c->geo_origin);
  for (int k = 0; k < t->nlayers; k++) {
    const tvLayer* l = &t->layers[k];
    void* d = tv_terrain_add_layer(c, l->name, l->type, err);
    if (!d) {
      tv_terrain_destroy(c);
      return NULL;
    }
    memcpy(d, l->data, cells_of(t) * tv_layer_type_size(l->type));
  }
  for (int k = 0; k < t->nmeta; k++) tv_terrain_set_meta(c, t->meta_key[k], t->meta_val[k]);
  if (t->tiles_valid && tv_terrain_commit(c, err) != TV_OK) {
    tv_terrain_destroy(c);
    return NULL;
  }
  return c;
}

const tvGrid* tv_terrain_grid(const tvTerrain* t) { return &t->grid; }
float* tv_terrain_heights(tvTerrain* t) {
  t->tiles_valid = 0;
  tv_terrain_touch(t);
  return (float*)t->layers[0].data;
}
const float* tv_terrain_heights_const(const tvTerrain* t) { return (const float*)t->layers[0].data; }

static int find_layer(const tvTerrain* t, const char* name) {
  for (int k = 0; k < t->nlayers; k++)
    if (strcmp(t->layers[k].name, name) == 0) return k;
  return -1;
}

int tv_terrain_attach_layer(tvTerrain* t, const char* name, tvLayerType type, void* data,
                            int owned, tvError* err) {
  if (strlen(name) > TV_LAYER_NAME_MAX || !name[0])
    return tv_error_set(err, TV_ERR_INVALID, "layer '%s': name must have 1 to %d characters", name,
                        TV_LAYER_NAME_MAX);
  if (tv_layer_type_size(type) == 0)
    return tv_error_set(err, TV_ERR_INVALID, "layer '%s': unknown type %d", name, (int)type);
  if (find_layer(t, name) >= 0)
    return tv_error_set(err, TV_ERR_INVALID, "layer '%s': already present", name);
  if (t->nlayers >= TV_MAX_LAYERS)
    return tv_error_set(err, TV_ERR_INVALID, "layer '%s': at most %d layers", name, TV_MAX_LAYERS);
  if (t->nlayers == 0 && (strcmp(name, "height") != 0 || type != TV_LAYER_F32))
    return tv_error_set(err, TV_ERR_INVALID, "layer '%s': the first layer must be float32 'height'",
                        name);
  tv_terrain_touch(t);
  tvLayer* l = &t->layers[t->nlayers++];
  memset(l, 0, sizeof *l);
  strcpy(l->name, name);
  l->type = type;
  l->data = data;
  l->owned = owned;
  return TV_OK;
}

void* tv_terrain_add_layer(tvTerrain* t, const char* name, tvLayerType type, tvError* err) {
  int k = find_layer(t, name);
  if (k >= 0) {
    if (t->layers[k].type != type) {
      tv_error_set(err, TV_ERR_INVALID, "layer '%s': exists as %s, asked for %s", name,
                   tv_layer_type_name(t->layers[k].type), tv_layer_type_name(type));
      return NULL;
    }
    tv_terrain_touch(t);
    return t->layers[k].data;
  }
  size_t sz = tv_layer_type_size(type);
  if (sz == 0) {
    tv_error_set(err, TV_ERR_INVALID, "layer '%s': unknown type %d", name, (int)type);
    return NULL;
  }
  void* d = calloc(cells_of(t), sz);
  if (!d) {
    tv_error_set(err, TV_ERR_NOMEM, "layer '%s': cannot allocate %.1f MiB", name,
                 (double)cells_of(t) * (double)sz / 1048576.0);
    return NULL;
  }
  if (tv_terrain_attach_layer(t, name, type, d, 1, err) != TV_OK) {
    free(d);
    return NULL;
  }
  return d;
}

void* tv_terrain_layer(tvTerrain* t, const char* name, tvLayerType* type) {
  int k = find_layer(t, name);
  if (k < 0) return NULL;
  if (type) *type = t->layers[k].type;
  tv_terrain_touch(t);
  return t->layers[k].data;
}

const void* tv_terrain_layer_const(const tvTerrain* t, const char* name, tvLayerType* type) {
  int k = find_layer(t, name);
  if (k < 0) return NULL;
  if (type) *type = t->layers[k].type;
  return t->layers[k].data;
}

int tv_terrain_remove_layer(tvTerrain* t, const char* name) {
  int k = find_layer(t, name);
  if (k <= 0) return TV_ERR_INVALID; /* missing, or the height layer */
  tv_terrain_touch(t);
  if (t->layers[k].owned) free(t->layers[k].data);
  memmove(&t->layers[k], &t->layers[k + 1], (size_t)(t->nlayers - k - 1) * sizeof(tvLayer));
  t->nlayers--;
  return TV_OK;
}

int tv_terrain_layer_count(const tvTerrain* t) { return t->nlayers; }

uint64_t tv_terrain_edits(const tvTerrain* t) {
  return atomic_load_explicit(&((tvTerrain*)t)->edits, memory_order_relaxed);
}

const char* tv_terrain_layer_info(const tvTerrain* t, int k, tvLayerType* type) {
  if (k < 0 || k >= t->nlayers) return NULL;
  if (type) *type = t->layers[k].type;
  return t->layers[k].name;
}

int tv_terrain_set_meta(tvTerrain* t, const char* key, const char* value) {
  for (int k = 0; k < t->nmeta; k++)
    if (strcmp(t->meta_key[k], key) == 0) {
      char* v = strdup(value);
      if (!v) return TV_ERR_NOMEM;
      free(t->meta_val[k]);
      t->meta_val[k] = v;
      return TV_OK;
    }
  if (t->nmeta >= TV_MAX_META) return TV_ERR_INVALID;
  char* k2 = strdup(key);
  char* v2 = strdup(value);
  if (!k2 || !v2) {
    free(k2);
    free(v2);
    return TV_ERR_NOMEM;
  }
  t->meta_key[t->nmeta] = k2;
  t->meta_val[t->nmeta] = v2;
  t->nmeta++;
  return TV_OK;
}

const char* tv_terrain_get_meta(const tvTerrain* t, const char* key) {
  for (int k = 0; k < t->nmeta; k++)
    if (strcmp(t->meta_key[k], key) == 0) return t->meta_val[k];
  return NULL;
}

int tv_terrain_meta_count(const tvTerrain* t) { return t->nmeta; }

void tv_terrain_meta_at(const tvTerrain* t, int k, const char** key, const char** value) {
  *key = t->meta_key[k];
  *value = t->meta_val[k];
}

void tv_terrain_set_geo_origin(tvTerrain* t, const double origin[3]) {
  memcpy(t->geo_origin, origin, sizeof t->geo_origin);
}

void tv_terrain_geo_origin(const tvTerrain* t, double origin[3]) {
  memcpy(origin, t->geo_origin, sizeof t->geo_origin);
}

int tv_terrain_cell_of(const tvTerrain* t, double x, double y, int32_t* i, int32_t* j) {
  double fx = (x - t->grid.x0) / t->grid.cell, fy = (y - t->grid.y0) / t->grid.cell;
  if (!(fx >= 0.0) || !(fy >= 0.0) || fx >= t->grid.nx || fy >= t->grid.ny) return -1;
  *i = (int32_t)fx;
  *j = (int32_t)fy;
  return 0;
}

double tv_terrain_height_at(const tvTerrain* t, double x, double y) {
  int32_t i, j;
  if (tv_terrain_cell_of(t, x, y, &i, &j) != 0) return NAN;
  return tv_terrain_heights_const(t)[(size_t)j * (size_t)t->grid.nx + (size_t)i];
}

void tv_terrain_normal(const tvTerrain* t, int32_t i, int32_t j, double n[3]) {
  const float* h = tv_terrain_heights_const(t);
  int32_t nx = t->grid.nx, ny = t->grid.ny;
  double c = t->grid.cell;
  size_t k = (size_t)j * (size_t)nx + (size_t)i;
  double h0 = h[k];
  // slope along one axis from the finite neighbours, central where both exist
  double dx = 0.0, dy = 0.0;
  double hl = i > 0 ? h[k - 1] : NAN, hr = i + 1 < nx ? h[k + 1] : NAN;
  double hd = j > 0 ? h[k - (size_t)nx] : NAN, hu = j + 1 < ny ? h[k + (size_t)nx] : NAN;
  if (isfinite(hl) && isfinite(hr)) dx = (hr - hl) / (2 * c);
  else if (isfinite(hr) && isfinite(h0)) dx = (hr - h0) / c;
  else if (isfinite(hl) && isfinite(h0)) dx = (h0 - hl) / c;
  if (isfinite(hd) && isfinite(hu)) dy = (hu - hd) / (2 * c);
  else if (isfinite(hu) && isfinite(h0)) dy = (hu - h0) / c;
  else if (isfinite(hd) && isfinite(h0)) dy = (h0 - hd) / c;
  double inv = 1.0 / sqrt(dx * dx + dy * dy + 1.0);
  n[0] = -dx * inv;
  n[1] = -dy * inv;
  n[2] = inv;
}

int64_t tv_terrain_nodata_count(const tvTerrain* t) {
  const float* h = tv_terrain_heights_const(t);
  size_t n = cells_of(t);
  int64_t c = 0;
  for (size_t k = 0; k < n; k++) c += isnan(h[k]) ? 1 : 0;
  return c;
}

void tv_terrain_height_range(const tvTerrain* t, double* zmin, double* zmax) {
  const float* h = tv_terrain_heights_const(t);
  size_t n = cells_of(t);
  float lo = INFINITY, hi = -INFINITY;
  for (size_t k = 0; k < n; k++)
    if (isfinite(h[k])) {
      if (h[k] < lo) lo = h[k];
      if (h[k] > hi) hi = h[k];
    }
  *zmin = lo <= hi ? lo : NAN;
  *zmax = lo <= hi ? hi : NAN;
}

/* the running maxima and no-data flags of n cells, with one more row r of them (a loop the
 * compiler vectorises; NaN compares false, so no-data never raises a maximum) */
static inline __attribute__((always_inline)) void row_max_lanes(size_t n, const float* restrict r,
                                                                float* restrict cm,
                                                                int32_t* restrict cn) {
  for (size_t x = 0; x < n; x++) {
    float v = r[x];
    cm[x] = v > cm[x] ? v : cm[x];
    cn[x] |= v != v;
  }
}

/* the maxima and no-data flags of nt tiles from their columns' (TV_TILE each, the last tile
 * cut at w): the first of equal maxima kept, as each column is met in turn */
static inline __attribute__((always_inline)) void tile_max_lanes(size_t k, size_t nt, size_t w,
                                                                 const float* cm,
                                                                 const int32_t* cn, float* tm,
                                                                 uint8_t* tn) {
  for (; k < nt; k++) {
    float m = -INFINITY;
    int32_t nodata = 0;
    size_t x1 = (k + 1) * TV_TILE < w ? (k + 1) * TV_TILE : w;
    for (size_t x = k * TV_TILE; x < x1; x++) {
      if (cm[x] > m) m = cm[x];
      nodata |= cn[x];
    }
    tm[k] = m;
    tn[k] = (uint8_t)nodata;
  }
}

/* the tiles' loops for this machine */
typedef struct TileLoops {
  void (*row_max)(size_t n, const float* r, float* cm, int32_t* cn);
  void (*tile_max)(size_t nt, size_t w, const float* cm, const int32_t* cn, float* tm,
                   uint8_t* tn);
} TileLoops;

static void row_max_base(size_t n, const float* r, float* cm, int32_t* cn) {
  row_max_lanes(n, r, cm, cn);
}

static void tile_max_base(size_t nt, size_t w, const float* cm, const int32_t* cn, float* tm,
                          uint8_t* tn) {
  tile_max_lanes(0, nt, w, cm, cn, tm, tn);
}

static const TileLoops tile_base = {row_max_base, tile_max_base};

/* machines with AVX2 take eight cells at a time (maxima and flags: the same bits) */
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>

__attribute__((target("avx2"))) static void row_max_avx2(size_t n, const float* r, float* cm,
                                                         int32_t* cn) {
  row_max_lanes(n, r, cm, cn);
}

/* tile_max_lanes a whole tile (eight columns) at a time: maxima of pairs, of pairs of pairs
 * and of the halves, each max_ps(later, earlier), which keeps the earlier of equal ones as
 * the plain loop does (the same bits, signed zeros too) */
__attribute__((target("avx2"))) static void tile_max_avx2(size_t nt, size_t w, const float* cm,
                                                          const int32_t* cn, float* tm,
                                                          uint8_t* tn) {
  _Static_assert(TV_TILE == 8, "a tile's columns: one AVX2 register");
  size_t k = 0;
  for (; k < nt && (k + 1) * TV_TILE <= w; k++) {
    __m256 v = _mm256_loadu_ps(cm + k * TV_TILE);
    __m256 m1 = _mm256_max_ps(_mm256_permute_ps(v, 0xB1), v);
    __m256 m2 = _mm256_max_ps(_mm256_permute_ps(m1, 0x4E), m1);
    __m128 m3 = _mm_max_ss(_mm256_extractf128_ps(m2, 1), _mm256_castps256_ps128(m2));
    __m256i f = _mm256_loadu_si256((const __m256i*)(const void*)(cn + k * TV_TILE));
    tm[k] = _mm_cvtss_f32(m3);
    tn[k] = (uint8_t)!_mm256_testz_si256(f, f);
  }
  tile_max_lanes(k, nt, w, cm, cn, tm, tn);
}

static const TileLoops tile_avx2 = {row_max_avx2, tile_max_avx2};

static const TileLoops* tile_loops(void) {
  return __builtin_cpu_supports("avx2") ? &tile_avx2 : &tile_base;
}
#else
static const TileLoops* tile_loops(void) { return &tile_base; }
#endif

/* (columns of tiles scanned at once: the column maxima on the stack) */
#define TILE_SPAN (32 * TV_TILE)

static void refresh_tiles(tvTerrain* t, int32_t ti0, int32_t tj0, int32_t ti1, int32_t tj1) {
  const float* h = (const float*)t->layers[0].data;
  int32_t nx = t->grid.nx, ny = t->grid.ny;
  float cm[TILE_SPAN];
  int32_t cn[TILE_SPAN];
  const TileLoops* tl = tile_loops();
  for (int32_t tj = tj0; tj <= tj1; tj++) {
    int32_t j1 = (tj + 1) * TV_TILE < ny ? (tj + 1) * TV_TILE : ny;
    for (int32_t ta = ti0; ta <= ti1; ta += TILE_SPAN / TV_TILE) {
      // each column's maximum over the tile row, then each tile's over its columns (a tile's
      // maximum the same but that +0 and -0 may swap)
      int32_t tb = ta + TILE_SPAN / TV_TILE - 1 < ti1 ? ta + TILE_SPAN / TV_TILE - 1 : ti1;
      int32_t i0 = ta * TV_TILE, i1 = (tb + 1) * TV_TILE < nx ? (tb + 1) * TV_TILE : nx;
      size_t w = (size_t)(i1 - i0);
      for (size_t x = 0; x < w; x++) cm[x] = -INFINITY, cn[x] = 0;
      for (int32_t j = tj * TV_TILE; j < j1; j++)
        tl->row_max(w, h + (size_t)j * (size_t)nx + (size_t)i0, cm, cn);
      size_t t0 = (size_t)tj * (size_t)t->tnx + (size_t)ta;
      tl->tile_max((size_t)(tb - ta + 1), w, cm, cn, t->tile_max + t0, t->tile_nodata + t0);
    }
  }
}

int tv_terrain_commit(tvTerrain* t, tvError* err) {
  int32_t tnx = (t->grid.nx + TV_TILE - 1) / TV_TILE, tny = (t->grid.ny + TV_TILE - 1) / TV_TILE;
  if (!t->tile_max) {
    t->tile_max = malloc(sizeof(float) * (size_t)tnx * (size_t)tny);
    t->tile_nodata = malloc((size_t)tnx * (size_t)tny);
    if (!t->tile_max || !t->tile_nodata) {
      free(t->tile_max);
      free(t->tile_nodata);
      t->tile_max = NULL;
      t->tile_nodata = NULL;
      return tv_error_set(err, TV_ERR_NOMEM, "terrain: cannot allocate %d x %d tiles", tnx, tny);
    }
    t->tnx = tnx;
    t->tny = tny;
  }
  refresh_tiles(t, 0, 0, tnx - 1, tny - 1);
  t->tiles_valid = 1;
  return TV_OK;
}

static int32_t clampi(int32_t v, int32_t lo, int32_t hi) { return v < lo ? lo : v > hi ? hi : v; }

void tv_terrain_refresh_tiles(tvTerrain* t, int32_t i0, int32_t j0, int32_t i1, int32_t j1) {
  if (!t->tile_max) return;
  i0 = clampi(i0, 0, t->grid.nx - 1);
  i1 = clampi(i1, 0, t->grid.nx - 1);
  j0 = clampi(j0, 0, t->grid.ny - 1);
  j1 = clampi(j1, 0, t->grid.ny - 1);
  if (i0 <= i1 && j0 <= j1) refresh_tiles(t, i0 / TV_TILE, j0 / TV_TILE, i1 / TV_TILE, j1 / TV_TILE);
}

void tv_terrain_update_region(tvTerrain* t, int32_t i0, int32_t j0, int32_t i1, int32_t j1) {
  if (!t->tile_max) {
    tv_terrain_commit(t, NULL);
    return;
  }
  tv_terrain_refresh_tiles(t, i0, j0, i1, j1);
  t->tiles_valid = 1;
}

int tv_terrain_nodata_near(const tvTerrain* t, int32_t i0, int32_t j0, int32_t i1, int32_t j1) {
  if (!t->tiles_valid || !t->tile_nodata) return 1;
  i0 = clampi(i0, 0, t->grid.nx - 1);
  i1 = clampi(i1, 0, t->grid.nx - 1);
  j0 = clampi(j0, 0, t->grid.ny - 1);
  j1 = clampi(j1, 0, t->grid.ny - 1);
  for (int32_t tj = j0 / TV_TILE; tj <= j1 / TV_TILE; tj++)
    for (int32_t ti = i0 / TV_TILE; ti <= i1 / TV_TILE; ti++)
      if (t->tile_nodata[(size_t)tj * (size_t)t->tnx + (size_t)ti]) return 1;
  return 0;
}

double tv_terrain_max_over(const tvTerrain* t, int32_t i0, int32_t j0, int32_t i1, int32_t j1) {
  int32_t nx = t->grid.nx, ny = t->grid.ny;
  if (i1 < 0 || j1 < 0 || i0 >= nx || j0 >= ny || i0 > i1 || j0 > j1) return -INFINITY;
  i0 = clampi(i0, 0, nx - 1);
  i1 = clampi(i1, 0, nx - 1);
  j0 = clampi(j0, 0, ny - 1);
  j1 = clampi(j1, 0, ny - 1);
  float m = -INFINITY;
  if (t->tiles_valid && t->tile_max) {
    for (int32_t tj = j0 / TV_TILE; tj <= j1 / TV_TILE; tj++)
      for (int32_t ti = i0 / TV_TILE; ti <= i1 / TV_TILE; ti++) {
        float v = t->tile_max[(size_t)tj * (size_t)t->tnx + (size_t)ti];
        if (v > m) m = v;
      }
    return m;
  }
  const float* h = (const float*)t->layers[0].data;
  for (int32_t j = j0; j <= j1; j++)
    for (int32_t i = i0; i <= i1; i++) {
      float v = h[(size_t)j * (size_t)nx + (size_t)i];
      if (v > m) m = v;
    }
  return m;
}
