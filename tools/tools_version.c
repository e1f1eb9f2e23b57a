/* tools_version.c: `terravol version`: the versions of everything linked, each asked of the
 * library itself, so the command also proves the build links them all. */
#include <assimp/version.h>
#include <embree3/rtcore.h>
#include <jansson.h>
#include <omp.h>
#include <stdio.h>
#include <string.h>
#include <sundials/sundials_version.h>

#include "tools_cmds.h"
#include "tools_spec.h"
#include "tv_octomap.h"

int tv_cmd_version(int argc, char** argv) {
  int as_json = argc > 1 && strcmp(argv[1], "--json") == 0;
  char sun[64];
  SUNDIALSGetVersion(sun, sizeof sun);
  RTCDevice dev = rtcNewDevice("threads=1");
  long emb = dev ? (long)rtcGetDeviceProperty(dev, RTC_DEVICE_PROPERTY_VERSION) : 0;
  if (dev) rtcReleaseDevice(dev);
  char embree[32], assimp[32];
  snprintf(embree, sizeof embree, "%ld.%ld.%ld", emb / 10000, emb / 100 % 100, emb % 100);
  snprintf(assimp, sizeof assimp, "%u.%u.%u", aiGetVersionMajor(), aiGetVersionMinor(),
           aiGetVersionPatch());
  if (as_json) {
    json_t* o = json_object();
    json_object_set_new(o, "terravol", json_string(TV_VERSION));
    json_object_set_new(o, "embree", json_string(embree));
    json_object_set_new(o, "assimp", json_string(assimp));
    json_object_set_new(o, "octomap", json_string(tv_octomap_version()));
    json_object_set_new(o, "sundials", json_string(sun));
    json_object_set_new(o, "jansson", json_string(jansson_version_str()));
    json_object_set_new(o, "openmp_threads", json_integer(omp_get_max_threads()));
    tv_json_print(o);
    json_decref(o);
    return 0;
  }
  printf("terravol %s\n", TV_VERSION);
  printf("  embree   %s\n  assimp   %s\n  octomap  %s\n  sundials %s\n  jansson  %s\n", embree,
         assimp, tv_octomap_version(), sun, jansson_version_str());
  printf("  openmp   %d threads available\n", omp_get_max_threads());
  return 0;
}
