/* tv_engine.h: the volumetric contact query of a wheel against a heightfield terrain.
 *
 * CONVENTIONS
 *   - World frame, z up, SI units. Results are in the world frame: the centroid is a point,
 *     the inertia tensor is taken about the centroid, per unit density (m^5).
 *   - Column method: each terrain cell is the vertical column through its centre. A wheel
 *     solid occupies intervals along that line; the part below the cell's height is its
 *     penetration. Analytic wheels are exact along z and take the cell centre in x and y
 *     (errors fall as the square of the cell size). Mesh wheels are sliced: exact along the
 *     rolling direction and along z, midpoint across, so grousers thinner than a cell count
 *     in full (see README, "Mesh wheels").
 *   - A query reads the terrain and the wheel and writes only its scratch and result, so
 *     queries with different scratches run in parallel. Sums are formed per row and combined
 *     in row order: the result is bit-identical for any thread count.
 *   - No allocation inside a query once the scratch has grown to fit the largest footprint.
 */
#ifndef TV_ENGINE_H
#define TV_ENGINE_H

#include "tv_terrain.h"
#include "tv_tire.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum tvMeshMethod {
  TV_METHOD_AUTO = 0,  /* slice for meshes */
  TV_METHOD_SLICE = 1, /* exact slicing of the triangles along rows of cells */
  TV_METHOD_RAYS = 2,  /* Embree rays: rays_per_cell^2 per column (1 = the plain centre ray);
                          for a cylinder or torus: each centre line on its own, the reference
                          that the lane kernel of upright wheels is tested against */
} tvMeshMethod;

typedef struct tvContactOptions {
  double exponent;  /* sinkage exponent n of the hypervolume; 0 skips it */
  int want_columns; /* 1: keep the per-column buffer (tv_contact_columns) */
  int want_moments; /* 1 (default): the centroid and the inertia tensor; 0: they stay zero,
                       which spares mesh wheels most of the integration (the force laws read
                       only the volume, the columns and the depth) */
  int want_normal;  /* 1 (default): the contact normal; 0: it stays zero, which spares mesh
                       wheels a slope per column (the force model takes the normal from the
                       undisturbed surface under the columns, the soil's height0 layer) */
  tvMeshMethod method;
  int rays_per_cell; /* for TV_METHOD_RAYS, 1..16 */
  int threads;       /* OpenMP threads for one large footprint; 0 or 1: serial */
} tvContactOptions;

tvContactOptions tv_contact_options_default(void);

/* tvContactColumn and tvVolumeMetrics, the query's results, are declared in tv_tire.h: the
 * force laws read them. */

typedef struct tvContactScratch tvContactScratch;

/* Per-thread working memory of queries; grows to the largest footprint seen, then stays. */
tvContactScratch* tv_contact_scratch_create(void);
void tv_contact_scratch_destroy(tvContactScratch* s);

/* The volume metrics of wheel w at pose against terrain t. opt may be NULL (defaults).
 * Returns TV_OK, or a negative code with err filled (non-finite pose, bad options, memory). */
int tv_contact_query(const tvTerrain* t, const tvWheel* w, const tvPose* pose,
                     const tvContactOptions* opt, tvContactScratch* s, tvVolumeMetrics* out,
                     tvError* err);

/* The penetrated columns of the last query made with s (when it asked for them), in row
 * order; valid until the next query with s. */
const tvContactColumn* tv_contact_columns(const tvContactScratch* s, size_t* n);

/* n queries at once (e.g. the wheels of a vehicle), spread over `threads` OpenMP threads, one
 * scratch each (scratch[k] for query k). Each result equals the single query's, bit for bit. */
int tv_contact_batch(const tvTerrain* t, int n, const tvWheel* const* wheels, const tvPose* poses,
                     const tvContactOptions* opt, tvContactScratch* const* scratch, int threads,
                     tvVolumeMetrics* out, tvError* err);

#ifdef __cplusplus
}
#endif

#endif
