/* tv_octomap.h: the C face of the OctoMap adapter (terrain_octomap.cpp). */
#ifndef TV_OCTOMAP_H
#define TV_OCTOMAP_H

#ifdef __cplusplus
extern "C" {
#endif

/* Version of the linked OctoMap library, e.g. "1.9.7". */
const char* tv_octomap_version(void);

#ifdef __cplusplus
}
#endif

#endif
