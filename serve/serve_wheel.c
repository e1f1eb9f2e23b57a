/* serve_wheel.c: wheels: analytic cylinders and tori, and triangle meshes read from the data
 * folder. A wheel is immutable once made, so any number of queries use it at once. */
#include <stdio.h>
#include <string.h>

#include "serve_internal.h"

int tv_serve_h_wheel_create(tvServeCall* c, json_t** out, tvServeError* e) {
  const json_t* b = c->body;
  const char *kind, *id = NULL;
  if (tv_serve_str(b, "", "kind", 1, NULL, 16, &kind, e) ||
      tv_serve_str(b, "", "id", 0, NULL, TV_SERVE_ID_MAX, &id, e))
    return -1;
  tvError err;
  tv_error_clear(&err);
  tvWheel* w = NULL;
  json_t* info = json_object();
  json_object_set_new(info, "kind", json_string(kind));
  if (strcmp(kind, "cylinder") == 0) {
    static const char* const known[] = {"id", "kind", "radius", "width", NULL};
    double r, wd;
    if (tv_serve_keys(b, "", known, e) || tv_serve_num(b, "", "radius", 1, 0, 1e-4, 100, &r, e) ||
        tv_serve_num(b, "", "width", 1, 0, 1e-4, 100, &wd, e))
      goto fail;
    json_object_set_new(info, "radius", json_real(r));
    json_object_set_new(info, "width", json_real(wd));
    w = tv_wheel_create_cylinder(r, wd, &err);
  } else if (strcmp(kind, "torus") == 0) {
    static const char* const known[] = {"id", "kind", "outer", "tube", NULL};
    double ro, rt;
    if (tv_serve_keys(b, "", known, e) || tv_serve_num(b, "", "outer", 1, 0, 1e-4, 100, &ro, e) ||
        tv_serve_num(b, "", "tube", 1, 0, 1e-5, 50, &rt, e))
      goto fail;
    json_object_set_new(info, "outer", json_real(ro));
    json_object_set_new(info, "tube", json_real(rt));
    w = tv_wheel_create_torus(ro, rt, &err);
  } else if (strcmp(kind, "mesh") == 0) {
    static const char* const known[] = {"id", "kind", "file", "mode", "scale", "axle", "keep_origin",
                                        NULL};
    const char *file, *mode, *axle;
    int keep;
    tvMeshOptions o = tv_mesh_options_default();
    char path[PATH_MAX];
    if (tv_serve_keys(b, "", known, e) || tv_serve_str(b, "", "file", 1, NULL, 255, &file, e) ||
        tv_serve_str(b, "", "mode", 0, "envelope", 16, &mode, e) ||
        tv_serve_str(b, "", "axle", 0, "y", 1, &axle, e) ||
        tv_serve_num(b, "", "scale", 0, 1.0, 1e-9, 1e9, &o.scale, e) ||
        tv_serve_bool(b, "", "keep_origin", 0, &keep, e))
      goto fail;
    if (strcmp(mode, "envelope") == 0) o.mode = TV_MESH_ENVELOPE;
    else if (strcmp(mode, "solid") == 0) o.mode = TV_MESH_SOLID;
    else {
      tv_serve_fail(e, 400, "mode", "mode: '%.16s', expected envelope or solid", mode);
      goto fail;
    }
    if (axle[0] < 'x' || axle[0] > 'z') {
      tv_serve_fail(e, 400, "axle", "axle: '%s', expected x, y or z", axle);
      goto fail;
    }
    o.axle_axis = axle[0] - 'x';
    o.keep_origin = keep;
    if (tv_serve_resolve(c->s->data_real, file, "file", path, sizeof path, e)) goto fail;
    json_object_set_new(info, "file", tv_serve_string(file));
    json_object_set_new(info, "mode", json_string(mode));
    json_object_set_new(info, "scale", json_real(o.scale));
    json_object_set_new(info, "axle", json_string(axle));
    w = tv_wheel_load_mesh(path, &o, &err);
    if (w) {
      tvMeshInfo mi;
      if (tv_wheel_mesh_info(w, &mi) == TV_OK) {
        json_t* m = json_object();
        json_object_set_new(m, "vertices", json_integer(mi.nverts));
        json_object_set_new(m, "triangles", json_integer(mi.ntris));
        json_object_set_new(m, "open_edges", json_integer(mi.open_edges));
        json_object_set_new(m, "nonmanifold_edges", json_integer(mi.nonmanifold_edges));
        json_object_set_new(m, "volume", tv_serve_real(mi.volume));
        json_object_set_new(info, "mesh", m);
      }
    } else {
      // the loader names the resolved path: show the client the name it gave instead
      size_t pl = strlen(path);
      if (strncmp(err.msg, path, pl) == 0) {
        char msg[TV_ERROR_LEN];
        snprintf(msg, sizeof msg, "file %.255s%s", file, err.msg + pl);
        snprintf(err.msg, sizeof err.msg, "%s", msg);
      }
      tv_serve_fail_lib(e, "file", &err);
      goto fail;
    }
  } else {
    tv_serve_fail(e, 400, "kind", "kind: '%.32s', expected cylinder, torus or mesh", kind);
    goto fail;
  }
  if (!w) {
    tv_serve_fail_lib(e, "kind", &err);
    goto fail;
  }
  json_object_set_new(info, "outer_radius", json_real(tv_wheel_radius(w)));
  json_object_set_new(info, "extent", json_real(tv_wheel_width(w)));
  char newid[TV_SERVE_ID_MAX + 1];
  json_t* desc = json_deep_copy(info);
  if (tv_serve_store_add(&c->s->store, TV_SERVE_WHEEL, id, w, info, 0, newid, e)) {
    json_decref(desc);
    tv_wheel_destroy(w);
    json_decref(info);
    return -1;
  }
  json_object_set_new(desc, "id", json_string(newid));
  *out = desc;
  return 201;
fail:
  json_decref(info);
  return -1;
}

int tv_serve_h_wheels_list(tvServeCall* c, json_t** out, tvServeError* e) {
  (void)e;
  json_t* o = json_object();
  json_object_set_new(o, "wheels", tv_serve_store_list(&c->s->store, TV_SERVE_WHEEL));
  *out = o;
  return 200;
}

int tv_serve_h_wheel_get(tvServeCall* c, json_t** out, tvServeError* e) {
  tvServeEntry* en = tv_serve_store_get(&c->s->store, TV_SERVE_WHEEL, c->id, "id", e);
  if (!en) return -1;
  *out = tv_serve_describe(en, tv_now());
  tv_serve_store_put(&c->s->store, en);
  return 200;
}

int tv_serve_h_wheel_delete(tvServeCall* c, json_t** out, tvServeError* e) {
  if (tv_serve_store_remove(&c->s->store, TV_SERVE_WHEEL, c->id) != 0)
    return tv_serve_fail(e, 404, "id", "id: no wheel '%.64s'", c->id);
  json_t* o = json_object();
  json_object_set_new(o, "deleted", json_string(c->id));
  *out = o;
  return 200;
}
