/* terrain_internal.h: the layout of tvTerrain, shared by the terrain library's own files. */
#ifndef TV_TERRAIN_INTERNAL_H
#define TV_TERRAIN_INTERNAL_H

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
  int32_t tnx, tny;
  int tiles_valid;
  uint32_t soil_step; /* accepted steps of soil deformation so far */
  /* a read-only mapping that some layers point into (terrain files), released on destroy */
  void* map_base;
  size_t map_len;
};

/* Attach data as a layer without copying; owned says whether destroy frees it. */
int tv_terrain_attach_layer(tvTerrain* t, const char* name, tvLayerType type, void* data,
                            int owned, tvError* err);

/* An empty terrain (no layers at all), for loaders that attach their own. */
tvTerrain* tv_terrain_alloc(const tvGrid* g, tvError* err);

#endif
