/* fuzz_pose.c: libFuzzer target of the sensor pose parser (terrain_pose.c). */
#include <stdint.h>

#include "tv_import.h"

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  double m[16];
  tvError err;
  tv_terrain_pose_parse((const char*)data, size, "fuzz.pose", m, &err);
  return 0;
}
