/* terrain_internal.h: the layout of tvTerrain, shared by the terrain library's own files. */
#ifndef TV_TERRAIN_INTERNAL_H
#define TV_TERRAIN_INTERNAL_H

#include <stdatomic.h>

#include "tv_terrain.h"

#define TV_MAX_LAYERS 32
#define TV_MAX_META 64

typedef struct tvLayer {
  char name[TV_LAYER_NAME_MAX + 1];
  tvLayerType type;
  void* data;
  int owned; /* 1: malloc'd by the terrain; 0: inside a mapping or another owner's memory */
} tvLayer;

struct tvTerrain {
  tvGrid grid;
  double geo_origin[3];
  int nlayers;
  tvLayer layers[TV_MAX_LAYERS];
  int nmeta;
  char* meta_key[TV_MAX_META];
  char* meta_val[TV_MAX_META];
  /* maximum height of each TV_TILE x TV_TILE block of cells, valid after a commit until the
   * heights are next handed out for writing */
  float* tile_max;
  uint8_t* tile_nodata; /* per tile: 1 where any of its cells is no-data */
  int32_t tnx, tny;
  int tiles_valid;
  uint32_t soil_step; /* accepted steps of soil deformation so far */
  /* moved on by every possible write (tv_terrain_edits); atomic: commits of disjoint regions
   * hand out layers from several threads at once */
  atomic_uint_fast64_t edits;
  /* a read-only mapping that some layers point into (terrain files), released on destroy */
  void* map_base;
  size_t map_len;
};

/* Attach data as a layer without copying; owned says whether destroy frees it. */
int tv_terrain_attach_layer(tvTerrain* t, const char* name, tvLayerType type, void* data,
                            int owned, tvError* err);

/* Move the count of possible writes on (tv_terrain_edits). */
static inline void tv_terrain_touch(tvTerrain* t) {
  atomic_fetch_add_explicit(&t->edits, 1, memory_order_relaxed);
}

/* An empty terrain (no layers at all), for loaders that attach their own. */
tvTerrain* tv_terrain_alloc(const tvGrid* g, tvError* err);

/* CRC-32C (Castagnoli) of n bytes, continuing from crc (0 to start): terrain_crc.c. The _sw
 * variant is the portable table path that the hardware path must match. */
uint32_t tv_crc32c(uint32_t crc, const void* data, size_t n);
uint32_t tv_crc32c_sw(uint32_t crc, const void* data, size_t n);

/* Grey levels of the heights, north up (row 0 is j = ny - 1): 0 no-data, 1 the lowest height,
 * 255 the highest; malloc'd nx * ny bytes (terrain_export.c, used by the PNG writer too). */
uint8_t* tv_terrain_grey_image(const tvTerrain* t, tvError* err);

#endif
