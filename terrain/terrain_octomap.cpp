// terrain_octomap.cpp: the one file that sees OctoMap's C++ classes, behind a C face.
#include <octomap/OcTree.h>

extern "C" {
#include "tv_octomap.h"
}

#ifndef TV_OCTOMAP_VERSION
#define TV_OCTOMAP_VERSION "unknown"
#endif

extern "C" const char* tv_octomap_version(void) {
  // a tree made and asked for its resolution proves the library is linked and working
  octomap::OcTree tree(0.125);
  return tree.getResolution() == 0.125 ? TV_OCTOMAP_VERSION : "broken";
}
