/* tv_tire.h: wheel geometry (cylinder, torus, triangle mesh) and, later, the tyre force laws.
 *
 * CONVENTIONS
 *   - Wheel frame (ISO 8855): x forward, y left along the axle, z up; origin at the wheel
 *     centre. A wheel's pose (tvPose) maps wheel-frame points into the world.
 *   - Spin is a rotation about the wheel-frame y axis, camber about x, yaw about world z.
 *   - Lengths in m. A tvWheel is immutable after creation and may be queried from many
 *     threads at once; tv_wheel_destroy accepts NULL.
 *   - Mesh wheels are moved into the wheel frame on load: scaled, the chosen axle axis turned
 *     onto y, and the centre of their bounding box put at the origin (unless told not to).
 */
#ifndef TV_TIRE_H
#define TV_TIRE_H

#include "tv_base.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct tvWheel tvWheel;

typedef enum tvWheelKind {
  TV_WHEEL_CYLINDER = 1,
  TV_WHEEL_TORUS = 2,
  TV_WHEEL_MESH = 3,
} tvWheelKind;

/* How a mesh's inside is decided. */
typedef enum tvMeshMode {
  TV_MESH_ENVELOPE = 0, /* soil cannot pass the lowest surface seen from below: any shell */
  TV_MESH_SOLID = 1,    /* crossing parity: watertight, manifold meshes only */
} tvMeshMode;

typedef struct tvMeshOptions {
  double scale;       /* multiplies file coordinates (e.g. 0.001 for mm); default 1 */
  int axle_axis;      /* file axis along the axle: 0 = x, 1 = y, 2 = z; default 1 */
  tvMeshMode mode;    /* default envelope */
  int keep_origin;    /* 1: keep the file's origin as the wheel centre; default 0 (bbox centre) */
} tvMeshOptions;

/* Options with their defaults. */
tvMeshOptions tv_mesh_options_default(void);

/* A solid cylinder of radius and width (along y). */
tvWheel* tv_wheel_create_cylinder(double radius, double width, tvError* err);

/* A torus with outer radius `outer` (centre to the tread) and tube radius `tube`
 * (0 < tube <= outer / 2, so the hole never closes). */
tvWheel* tv_wheel_create_torus(double outer, double tube, tvError* err);

/* A triangle mesh read with assimp (OBJ, STL, PLY, glTF and the other formats it knows). */
tvWheel* tv_wheel_load_mesh(const char* path, const tvMeshOptions* opt, tvError* err);

/* A triangle mesh from arrays (vertices in file coordinates, 3 per vertex; 3 indices per
 * triangle). `name` appears in messages. The arrays are copied. */
tvWheel* tv_wheel_create_mesh(const char* name, const double* verts, uint32_t nverts,
                              const uint32_t* tris, uint32_t ntris, const tvMeshOptions* opt,
                              tvError* err);

void tv_wheel_destroy(tvWheel* w);

tvWheelKind tv_wheel_kind(const tvWheel* w);
const char* tv_wheel_kind_name(tvWheelKind k);

/* Largest distance of the wheel from its axle (m) and its extent along the axle (m). */
double tv_wheel_radius(const tvWheel* w);
double tv_wheel_width(const tvWheel* w);
/* Largest distance of the wheel from its mid-plane (y = 0), m: width / 2 for centred wheels. */
double tv_wheel_half_width(const tvWheel* w);

/* Analytic parameters: cylinder (radius, width); torus (outer, tube). */
void tv_wheel_cylinder_params(const tvWheel* w, double* radius, double* width);
void tv_wheel_torus_params(const tvWheel* w, double* outer, double* tube);

/* ---- meshes ---- */

typedef struct tvMeshInfo {
  uint32_t nverts, ntris;     /* after welding coincident vertices */
  uint32_t open_edges;        /* edges used by one triangle */
  uint32_t nonmanifold_edges; /* edges used by three or more */
  uint32_t degenerate_tris;   /* zero-area triangles (dropped) */
  uint32_t misoriented_edges; /* edges two triangles run the same way (inconsistent winding) */
  double volume;              /* signed volume by the divergence theorem (solid meshes) */
  tvMeshMode mode;
} tvMeshInfo;

int tv_wheel_mesh_info(const tvWheel* w, tvMeshInfo* info);

/* Read-only view of a mesh wheel's triangles in the wheel frame, with the triangles grouped
 * by the angle about the axle (phi = atan2(x, -z): 0 at the bottom, positive forward) of
 * their centroid, so that a query can visit only the sector that can touch the ground. */
typedef struct tvMeshView {
  uint32_t nverts, ntris;
  const double* verts;       /* 3 per vertex, wheel frame, m */
  const uint32_t* tris;      /* 3 per triangle */
  const double* vert_phi;    /* angle of each vertex about the axle, rad */
  const double* vert_rho;    /* distance of each vertex from the axle, m */
  uint32_t nbins;            /* angular bins over [-pi, pi) */
  const uint32_t* bin_start; /* nbins + 1 offsets into bin_tris */
  const uint32_t* bin_tris;  /* triangles whose centroid angle falls in the bin */
  double bin_halfspan;       /* largest angle a binned triangle reaches from its centroid */
  uint32_t nwide;            /* triangles near the axle or spanning a large angle */
  const uint32_t* wide_tris; /* they are candidates in every query */
  tvMeshMode mode;
} tvMeshView;

int tv_wheel_mesh_view(const tvWheel* w, tvMeshView* view);

/* Cast n (<= 16) rays from wheel-frame origins org (3 per ray) along the unit wheel-frame
 * direction dir; t[k] receives the distance of the first hit within [0, tfar[k]], or
 * INFINITY. Thread-safe. */
void tv_wheel_mesh_first_hits(const tvWheel* w, int n, const float* org, const float dir[3],
                              const float* tfar, float* t);

/* All crossings of one ray within [0, tfar], sorted by distance: t[k] and enter[k] (1 when the
 * ray enters the solid there, judged by the triangle's outward orientation; 0 when it exits).
 * Hits at one distance on shared edges are merged. Returns the number found (at most max).
 * Thread-safe. */
int tv_wheel_mesh_crossings(const tvWheel* w, const float org[3], const float dir[3], float tfar,
                            float* t, uint8_t* enter, int max);

#ifdef __cplusplus
}
#endif

#endif
