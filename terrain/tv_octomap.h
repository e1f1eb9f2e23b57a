/* tv_octomap.h: the C face of the OctoMap adapter (terrain_octomap.cpp).
 *
 * CONVENTIONS
 *   - Coordinates in the map's own frame, metres, double on this side (OctoMap keeps floats).
 *   - Only OcTree (occupancy with log-odds) maps are read; .bt (binary occupancy bits) and .ot
 *     (full node values) files. Every file is walked and checked before OctoMap parses it,
 *     because OctoMap's own reader trusts the stream (a cut or forged file would recurse
 *     without end or read garbage).
 *   - Handles are created here and released with tv_octomap_destroy (NULL accepted).
 */
#ifndef TV_OCTOMAP_H
#define TV_OCTOMAP_H

#include <stddef.h>
#include <stdint.h>

#include "tv_base.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Version of the linked OctoMap library, e.g. "1.9.7". */
const char* tv_octomap_version(void);

typedef struct tvOctoMap tvOctoMap;

/* An occupied leaf: centre and edge, m. */
typedef struct tvVoxel {
  double x, y, z, size;
} tvVoxel;

/* Read a .bt or .ot file (chosen by its first line). NULL and err on failure, e.g. a tree of
 * another type ("ColorOcTree"), a node count that disagrees with the header, a cut file. */
tvOctoMap* tv_octomap_load(const char* path, tvError* err);
tvOctoMap* tv_octomap_load_memory(const void* data, size_t size, const char* name, tvError* err);

/* An empty OcTree with leaves of `resolution` m, for fusing scans. */
tvOctoMap* tv_octomap_create(double resolution, tvError* err);

/* Insert one scan's points (n x 3 doubles, finite) seen from sensor origin `origin`: the rays
 * from the origin to each point mark free space, the end points occupied. max_range <= 0:
 * unlimited. Call tv_octomap_finish after the last scan. */
int tv_octomap_insert(tvOctoMap* m, const double* xyz, int64_t n, const double origin[3],
                      double max_range, tvError* err);
/* Set the leaf holding point p (finest resolution) to occupied or free, fully sure (clamped
 * log-odds): builds exact maps for tests and tools. */
int tv_octomap_mark(tvOctoMap* m, const double p[3], int occupied, tvError* err);

/* Bring inner nodes up to date and prune, after inserting. */
int tv_octomap_finish(tvOctoMap* m, tvError* err);

double tv_octomap_resolution(const tvOctoMap* m);
/* Number of nodes (as a file's header counts them). */
int64_t tv_octomap_nodes(const tvOctoMap* m);

/* The occupied leaves (pruned leaves are larger than the resolution): *out is malloc'd, the
 * caller frees it. Returns the count, or a negative status. */
int64_t tv_octomap_occupied(const tvOctoMap* m, tvVoxel** out, tvError* err);

/* Write the map as .bt (binary = 1) or .ot, through a temporary file renamed into place. */
int tv_octomap_save(const tvOctoMap* m, const char* path, int binary, tvError* err);

void tv_octomap_destroy(tvOctoMap* m);

#ifdef __cplusplus
}
#endif

#endif
