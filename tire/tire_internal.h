/* tire_internal.h: the layout of tvWheel, shared by the tire library's own files. */
#ifndef TV_TIRE_INTERNAL_H
#define TV_TIRE_INTERNAL_H

#include "tv_tire.h"

typedef struct tvEmbree tvEmbree; /* tire_embree.c: the BVH of a mesh wheel */

struct tvWheel {
  tvWheelKind kind;
  double radius, width, halfw;
  double p0, p1; /* cylinder: radius, width; torus: outer, tube */
  /* mesh */
  char name[256];
  tvMeshInfo info;
  double* verts;
  uint32_t* tris;
  uint32_t nfaces;
  uint32_t* faces; /* slicing faces: 4 vertices each (tv_wheel_mesh_view) */
  uint8_t* face_prism; /* per face (tv_wheel_mesh_view) */
  double* vert_phi;
  double* vert_rho;
  uint32_t nbins;
  uint32_t* bin_start;
  uint32_t* bin_tris; /* faces */
  double bin_halfspan;
  uint32_t nwide;
  uint32_t* wide_tris; /* faces */
  tvEmbree* bvh;
};

tvEmbree* tv_embree_build(const double* verts, uint32_t nverts, const uint32_t* tris,
                          uint32_t ntris, const char* name, tvError* err);
void tv_embree_release(tvEmbree* e);

#endif
