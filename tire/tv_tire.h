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
#include "tv_soil.h"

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
  double scale;    /* multiplies file coordinates (e.g. 0.001 for mm); default 1 */
  int axle_axis;   /* file axis along the axle: 0 = x, 1 = y, 2 = z; default 1 */
  tvMeshMode mode; /* default envelope */
  int keep_origin; /* 1: keep the file's origin as the wheel centre; default 0 (bbox centre) */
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

/* A wheel from a text spec: cylinder:radius=R,width=B | torus:outer=R,tube=r |
 * mesh:file=PATH[,mode=envelope|solid][,scale=S][,axle=x|y|z]; a relative mesh path is taken
 * from base_dir when given. */
tvWheel* tv_wheel_from_spec(const char* spec, const char* base_dir, tvError* err);

void tv_wheel_destroy(tvWheel* w);

tvWheelKind tv_wheel_kind(const tvWheel* w);
const char* tv_wheel_kind_name(tvWheelKind k);

/* Largest distance of the wheel from its axle (m) and its extent along the axle (m). */
double tv_wheel_radius(const tvWheel* w);
double tv_wheel_width(const tvWheel* w);
/* Largest distance of the wheel from its mid-plane (y = 0), m: width / 2 for centred wheels. */
double tv_wheel_half_width(const tvWheel* w);

/* How far below its centre a wheel reaches when its axle's world z component is az (spin
 * aside): a torus its inner circle's depth plus its tube, other wheels their bounding radius
 * and half width. */
double tv_wheel_reach_below(const tvWheel* w, double az);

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

/* Read-only view of a mesh wheel's triangles in the wheel frame, and of its faces for slicing:
 * the triangles, with pairs that form a flat convex quad joined (an extruded tread is all
 * quads). Faces are grouped by the angle about the axle (phi = atan2(x, -z): 0 at the bottom,
 * positive forward) of their centroid, so that a query can visit only the sector that can
 * touch the ground. */
#define TV_MESH_NO_VERTEX UINT32_MAX /* the fourth vertex of a triangular face */
typedef struct tvMeshView {
  uint32_t nverts, ntris;
  const double* verts;  /* 3 per vertex, wheel frame, m */
  const uint32_t* tris; /* 3 per triangle */
  uint32_t nfaces;
  const uint32_t* faces;      /* 4 vertices per face, around it in the triangles' winding */
  const uint8_t* face_prism;  /* per face: 1 + e when its edges e, e + 1 and e + 2, e + 3 (mod 4)
                                 run along the axle over one span (an extruded tread's face), else 0 */
  const double* vert_phi;     /* angle of each vertex about the axle, rad */
  const double* vert_rho;     /* distance of each vertex from the axle, m */
  uint32_t nbins;             /* angular bins over [-pi, pi) */
  const uint32_t* bin_start;  /* nbins + 1 offsets into bin_faces */
  const uint32_t* bin_faces;  /* faces whose centroid angle falls in the bin */
  double bin_halfspan;        /* largest angle a binned face reaches from its centroid */
  uint32_t nwide;             /* faces near the axle or spanning a large angle */
  const uint32_t* wide_faces; /* they are candidates in every query */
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

/* ---- contact quantities: what a contact query (tv_engine.h) reports ---- */

/* One penetrated column of the footprint. */
typedef struct tvContactColumn {
  int32_t i, j; /* cell */
  float depth;  /* mean penetrated length over the cell (penetration volume / cell area), m */
  float z_low;  /* lowest point of the wheel in the column, world z, m */
  float area;   /* plan area of the cell under the wheel, m^2: the cell's where the wheel covers
                   it whole, less at the patch's rim and where the wheel's side ends in it */
} tvContactColumn;

typedef struct tvVolumeMetrics {
  double volume;            /* penetration volume V, m^3 */
  double centroid[3];       /* of the penetration volume, world, m */
  double inertia[9];        /* J = integral of (|r|^2 I - r r^T) dV about the centroid, m^5 */
  double area;              /* projected contact area, m^2 */
  double normal[3];         /* area-weighted terrain normal under the patch, unit */
  double max_depth;         /* deepest column: terrain height minus the wheel's lowest point, m */
  double exponent;          /* n used for the hypervolume (0 when not asked) */
  double hypervolume;       /* V_n = sum of depth^n * cell area, m^(n+2) */
  double hyper_centroid[3]; /* depth^n-weighted centroid of the penetration, world, m */
  int64_t columns_visited;  /* columns of the footprint examined */
  int64_t columns_in_contact;
  int64_t columns_nodata; /* no-data cells met in the footprint and skipped */
} tvVolumeMetrics;

/* ---- force laws: volume metrics and soil state into the wheel's wrench ---- */

/* How the normal force is formed (README, "Wheel force model"):
 *   VOLUMETRIC   F = k_v V_eff (1 + c_v v_n): Gonthier and McPhee's volumetric law, V_eff the
 *                penetration volume after each column's loading history (V on virgin soil)
 *   HYPERVOLUME  F = sum of column pressures = (k_c/b + k_phi) V_n on virgin soil: Bekker's law
 *                for any n, equal to VOLUMETRIC with k_v = k_c/b + k_phi when n = 1
 *   DISTRIBUTED  each column's pressure along the wheel's surface normal and its Janosi-Hanamoto
 *                shear against its slip velocity, summed into the wrench
 * VOLUMETRIC and HYPERVOLUME put the normal force at the centre of pressure, normal to the
 * wheel surface there (so its horizontal part is the compaction resistance), and add the seed's
 * closed-form traction (eq. 3.5) and lateral force (eq. 3.8). */
typedef enum tvForceModel {
  TV_FORCE_VOLUMETRIC = 0,
  TV_FORCE_HYPERVOLUME = 1,
  TV_FORCE_DISTRIBUTED = 2,
} tvForceModel;

const char* tv_force_model_name(tvForceModel m);
/* "volumetric", "hypervolume" or "distributed"; -1 when unknown. */
int tv_force_model_parse(const char* name);

typedef struct tvForceParams {
  tvForceModel model;
  double kv;     /* volumetric stiffness, Pa/m; 0 takes k_c/b + k_phi of the soil under the patch */
  double cv;     /* volumetric damping, s/m (the 1 + c_v v_n factor) */
  double a_lat;  /* seed eq. 3.8 Fy = -a_lat Fz (1 - exp(-b_lat |alpha|)): a fraction of Fz */
  double b_lat;  /* per rad */
  double radius; /* rolling radius in the slip ratio, m; 0 takes the wheel's radius */
  double v_eps;  /* m/s: speeds below it are smoothed in slip and slip angle */
} tvForceParams;

/* Defaults: hypervolume, c_v 0, a_lat 0.88 and b_lat 0.85 (seed appendix B), v_eps 0.01 m/s. */
tvForceParams tv_force_params_default(void);

/* Rigid-body motion of a wheel: velocity of its centre and its angular velocity (spin
 * included), both world frame. */
typedef struct tvWheelMotion {
  double vel[3];   /* m/s */
  double omega[3]; /* rad/s */
} tvWheelMotion;

/* The wrench at the wheel centre, in the ISO 8855 wheel frame: z the contact normal, x the
 * heading in the ground plane (axle x normal), y = z x x (left). Moments about the centre:
 * Mx overturning, My rolling resistance / drive, Mz aligning. */
typedef struct tvWrench {
  double force[3], moment[3];             /* ISO wheel frame, N and N m */
  double force_world[3], moment_world[3]; /* the same in world axes */
  double frame[9];                        /* rows: the ISO x, y, z axes in world coordinates */
  double slip;                            /* longitudinal slip: (R w - v_x) / max(|R w|, |v_x|) */
  double slip_angle;                      /* atan(v_y / |v_x|), rad */
  double normal;                          /* normal force along the contact normal, N */
  double traction;                        /* gross tractive force (shear), N */
  double compaction;                      /* compaction resistance (resisting, >= 0), N */
  double lateral;                         /* lateral force, N */
  double sinkage;                         /* deepest column below the ground, m */
  double length, width, b;                /* contact patch extents and Bekker's b, m */
  double area;                            /* loaded area, m^2 */
  double cop[3];                          /* centre of pressure, world */
  double cop_normal[3];                   /* inward tread normal at the centre of pressure */
  /* for integrators that keep the soil frozen over a step (tv_vehicle.h): the growth of the
   * normal force as the wheel sinks further (N/m) and as it rises (N/m: elastic unloading),
   * and the closed-form traction's parameters (A c in N, tan phi, K in m) */
  double stiffness, unload_stiffness;
  double cohesion_force, tan_phi, shear_modulus;
} tvWrench;

/* Slip ratio and slip angle of a wheel moving with centre velocity v and angular velocity w
 * (world) on ground of normal N, its axle along `axle`: as documented for tvWrench, smoothed
 * below v_eps. x and y (may be NULL) receive the ISO heading and lateral axes. */
void tv_tire_slip(const double axle[3], const double N[3], const double v[3], const double w[3],
                  double radius, double v_eps, double* slip, double* alpha, double x[3],
                  double y[3]);

/* out[q] = z[q]^e[q] for n pairs as the force gather takes a column's Bekker power: the same
 * bits on every machine, within about 1 ulp of libm's pow (pow itself outside z in
 * [2^-300, 2^300], |e| <= 3, and for e = 1). */
void tv_force_pow(size_t n, const double* z, const double* e, double* out);

/* The contact normal a wrench takes for these columns (unit, into N): the mean slope of the
 * undisturbed surface (layer height0) under them, m's normal where there is no such layer.
 * Returns 0 when there is none. */
int tv_force_contact_normal(const tvTerrain* t, const tvVolumeMetrics* m,
                            const tvContactColumn* cols, size_t ncols, double N[3]);

/* Working memory of force evaluations and commits; grows to fit, then stays. */
typedef struct tvForceScratch tvForceScratch;
tvForceScratch* tv_force_scratch_create(void);
void tv_force_scratch_destroy(tvForceScratch* s);

/* The wrench of a wheel whose contact query gave m and cols (the penetrated columns, asked with
 * want_columns), on terrain t whose soil ids index tab. Reads the soil state, changes nothing:
 * safe inside an integrator's right-hand side. */
int tv_wheel_wrench(const tvTerrain* t, const tvSoilTable* tab, const tvWheel* w,
                    const tvPose* pose, const tvWheelMotion* mo, const tvVolumeMetrics* m,
                    const tvContactColumn* cols, size_t ncols, const tvForceParams* fp,
                    tvForceScratch* s, tvWrench* out, tvError* err);

/* What one commit did to the soil. Volumes in m^3, energies in J. */
typedef struct tvSoilBalance {
  double removed;      /* soil taken from under the wheel: its plastic sinkage */
  double compacted;    /* of it, densified in place */
  double deposited;    /* put back on the rim of the rut and behind the wheel */
  double transported;  /* moved out of the rut by slip (part of removed) */
  double plastic_work; /* pressure times plastic sinkage: energy lost to compaction */
  double shear_work;   /* shear stress times shear displacement: energy lost to shearing */
  int64_t columns;     /* columns deformed */
} tvSoilBalance;

/* Apply the deformation of an accepted step dt (s) of one wheel: plastic sinkage, yield
 * pressure and shear displacement of its columns, slip transport (behind the wheel), and
 * (bulldozing) the
 * displaced soil on the rim. Call once per wheel per accepted step, never inside a force
 * evaluation; call tv_soil_step_end once all wheels of the step are committed. The balance
 * (may be NULL) is added to. */
int tv_wheel_commit(tvTerrain* t, const tvSoilTable* tab, const tvWheel* w, const tvPose* pose,
                    const tvWheelMotion* mo, const tvVolumeMetrics* m, const tvContactColumn* cols,
                    size_t ncols, const tvForceParams* fp, double dt, int bulldozing,
                    tvForceScratch* s, tvSoilBalance* bal, tvError* err);

/* The wheels of one step committed as tv_wheel_commit would commit them one after another, in
 * order, with the same bits: wheels whose reach on the terrain (columns, rim, slip deposit and
 * the slides from them, in whole tiles) lies apart commit at once on up to `threads` OpenMP
 * threads. Per wheel k: w[k], poses[k], mo[k], m[k], cols[k] with ncols[k] and its own scratch
 * s[k] (the one of its wrench); fp, dt and bulldozing apply to all. At most
 * TV_COMMIT_BATCH_MAX wheels. On an error (the first wheel's in order) other wheels may have
 * been committed already. */
#define TV_COMMIT_BATCH_MAX 16
int tv_wheel_commit_batch(tvTerrain* t, const tvSoilTable* tab, int n, const tvWheel* const* w,
                          const tvPose* poses, const tvWheelMotion* mo, const tvVolumeMetrics* m,
                          const tvContactColumn* const* cols, const size_t* ncols,
                          const tvForceParams* fp, double dt, int bulldozing,
                          tvForceScratch* const* s, tvSoilBalance* bal, int threads, tvError* err);

/* The same batch for threads that join it one by one (one may have other work first, as the
 * simulation's integration): tv_commit_batch_begin checks it and readies the soil;
 * tv_commit_batch_work takes the wheels in order until none are left, finding each one's reach
 * and the earlier wheels it must wait for (call it from any number of threads, each when it is
 * free; the bits are those of the serial commits); tv_commit_batch_end, once every worker has
 * returned, adds the balances in wheel order and gives the first error. The inputs must stay
 * valid until the end. */
typedef struct tvCommitBatch {
  tvTerrain* t;
  const tvSoilTable* tab;
  int n;
  const tvWheel* const* w;
  const tvPose* poses;
  const tvWheelMotion* mo;
  const tvVolumeMetrics* m;
  const tvContactColumn* const* cols;
  const size_t* ncols;
  const tvForceParams* fp;
  double dt;
  int bulldozing;
  tvForceScratch* const* s;
  const float* h0;                     /* the undisturbed surface */
  uint64_t edits;                      /* the terrain's count of writes when the batch began */
  int next;                            /* the next wheel to hand out */
  int planned[TV_COMMIT_BATCH_MAX];    /* its reach found (by the worker that took it) */
  int32_t tb[TV_COMMIT_BATCH_MAX][4];  /* the reach: first and last tile in x, y */
  int done[TV_COMMIT_BATCH_MAX];
  int rcs[TV_COMMIT_BATCH_MAX], touched[TV_COMMIT_BATCH_MAX];
  tvSoilBalance part[TV_COMMIT_BATCH_MAX];
  tvError errs[TV_COMMIT_BATCH_MAX];
  const int* ready;     /* tv_commit_batch_begin_ahead's: per wheel, set once its inputs are */
  const int32_t* reads; /* and the tiles its evaluation reads, 4 a wheel (tv_wheel_read_tiles) */
  double band[TV_COMMIT_BATCH_MAX][3]; /* each wheel's slip-transport band, found with its reach */
  int banded[TV_COMMIT_BATCH_MAX];     /* whether it has one (a commit that writes) */
  int tally; /* 1 (begin's): the balances' work terms too; 0 where no balance is wanted */
  double waited; /* seconds the workers spent waiting for other wheels (their evaluations, or
                    the commits before theirs) */
} tvCommitBatch;
int tv_commit_batch_begin(tvCommitBatch* b, tvTerrain* t, const tvSoilTable* tab, int n,
                          const tvWheel* const* w, const tvPose* poses, const tvWheelMotion* mo,
                          const tvVolumeMetrics* m, const tvContactColumn* const* cols,
                          const size_t* ncols, const tvForceParams* fp, double dt, int bulldozing,
                          tvForceScratch* const* s, tvError* err);
void tv_commit_batch_work(tvCommitBatch* b);
int tv_commit_batch_end(tvCommitBatch* b, tvSoilBalance* bal, tvError* err);

/* The batch begun before its wheels are evaluated, so that the commits of the wheels done can
 * run while others are still evaluated (the same bits): the queries and wrenches fill m[k],
 * cols[k] and ncols[k] and then set ready[k] nonzero (an OpenMP atomic write); a wheel's commit
 * waits for its own, and for every evaluation whose tiles, reads[4 j] to reads[4 j + 3]
 * (tv_wheel_read_tiles of its pose), meet the tiles it writes (reads NULL: for every
 * evaluation). The soil is readied here, whether or not a wheel commits. Every evaluation must
 * be under way or done, and none may wait for a commit, before a thread calls
 * tv_commit_batch_work. */
int tv_commit_batch_begin_ahead(tvCommitBatch* b, tvTerrain* t, const tvSoilTable* tab, int n,
                                const tvWheel* const* w, const tvPose* poses,
                                const tvWheelMotion* mo, const tvVolumeMetrics* m,
                                const tvContactColumn* const* cols, const size_t* ncols,
                                const tvForceParams* fp, double dt, int bulldozing,
                                tvForceScratch* const* s, const int* ready, const int32_t* reads,
                                tvError* err);

/* The tiles (first and last in x, then in y) that a contact query of wheel w at pose p and its
 * wrench may read: the wheel's box in plan and two cells around (the ground's slopes), in whole
 * tiles of the terrain, clamped to the grid. */
void tv_wheel_read_tiles(const tvTerrain* t, const tvWheel* w, const tvPose* p, int32_t tiles[4]);

/* ---- reference closed forms (seed eq. 3.17, 3.18; Wong's compaction resistance) ---- */

/* Sinkage of a rigid wheel of diameter D and width b rolling under load W (eq. 3.18). */
double tv_ref_rigid_sinkage(const tvSoilParams* s, double W, double D, double b);
/* Vertical force of a rigid wheel at sinkage z (eq. 3.17). */
double tv_ref_rigid_force(const tvSoilParams* s, double z, double D, double b);
/* Compaction resistance b k z^(n+1) / (n + 1) (Wong), k = k_c / b + k_phi. */
double tv_ref_compaction_resistance(const tvSoilParams* s, double z, double b);
/* The seed's eq. 3.5 bracket 1 - K / (S L) (1 - exp(-S L / K)), safe at S -> 0. */
double tv_ref_janosi_factor(double slip, double L, double K);

#ifdef __cplusplus
}
#endif

#endif
