/* tire_spec.c: wheels from text specs: cylinder:radius=R,width=B | torus:outer=R,tube=r |
 * mesh:file=PATH[,mode=envelope|solid][,scale=S][,axle=x|y|z]. */
#include <stdio.h>
#include <string.h>

#include "tire_internal.h"

tvWheel* tv_wheel_from_spec(const char* text, const char* base_dir, tvError* err) {
  tvSpec s;
  if (tv_spec_split(text, "wheel", &s, err)) return NULL;
  if (strcmp(s.kind, "cylinder") == 0) {
    static const char* const known[] = {"radius", "width", NULL};
    double r, b;
    if (tv_spec_check(&s, "wheel", known, err) || tv_spec_num(&s, "wheel", "radius", 1, 0, &r, err) ||
        tv_spec_num(&s, "wheel", "width", 1, 0, &b, err))
      return NULL;
    return tv_wheel_create_cylinder(r, b, err);
  }
  if (strcmp(s.kind, "torus") == 0) {
    static const char* const known[] = {"outer", "tube", NULL};
    double ro, rt;
    if (tv_spec_check(&s, "wheel", known, err) || tv_spec_num(&s, "wheel", "outer", 1, 0, &ro, err) ||
        tv_spec_num(&s, "wheel", "tube", 1, 0, &rt, err))
      return NULL;
    return tv_wheel_create_torus(ro, rt, err);
  }
  if (strcmp(s.kind, "mesh") == 0) {
    static const char* const known[] = {"file", "mode", "scale", "axle", NULL};
    if (tv_spec_check(&s, "wheel", known, err)) return NULL;
    tvMeshOptions o = tv_mesh_options_default();
    const char* file = tv_spec_get(&s, "file");
    if (!file) {
      tv_error_set(err, TV_ERR_INVALID, "wheel mesh: missing field 'file'");
      return NULL;
    }
    const char* mode = tv_spec_get(&s, "mode");
    if (mode && strcmp(mode, "solid") == 0) o.mode = TV_MESH_SOLID;
    else if (mode && strcmp(mode, "envelope") != 0) {
      tv_error_set(err, TV_ERR_INVALID, "wheel mesh: mode '%s', expected solid or envelope", mode);
      return NULL;
    }
    if (tv_spec_num(&s, "wheel", "scale", 0, 1.0, &o.scale, err)) return NULL;
    const char* axle = tv_spec_get(&s, "axle");
    if (axle) {
      if (strcmp(axle, "x") == 0) o.axle_axis = 0;
      else if (strcmp(axle, "y") == 0) o.axle_axis = 1;
      else if (strcmp(axle, "z") == 0) o.axle_axis = 2;
      else {
        tv_error_set(err, TV_ERR_INVALID, "wheel mesh: axle '%s', expected x, y or z", axle);
        return NULL;
      }
    }
    // a relative file is relative to the document that names it
    char path[4096];
    if (base_dir && base_dir[0] && file[0] != '/') snprintf(path, sizeof path, "%s/%s", base_dir, file);
    else snprintf(path, sizeof path, "%s", file);
    return tv_wheel_load_mesh(path, &o, err);
  }
  tv_error_set(err, TV_ERR_INVALID, "wheel '%s': unknown shape '%s', expected cylinder, torus or mesh",
               text, s.kind);
  return NULL;
}
