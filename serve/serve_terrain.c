/* serve_terrain.c: terrains: made in code (flat, plane, rough) or loaded from a file in the
 * data folder; listed, inspected, read by height windows, deleted. Every terrain gets its soil
 * state layers when it is made (tv_soil_prepare), so that a fresh session on it answers
 * exactly as the terrain itself does. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "serve_internal.h"

tvTerrain* tv_serve_load_terrain_file(const char* path, tvError* err) {
#ifdef TV_TERRAIN_FILE_VERSION
  // the terrain module's file reader (.tvt): memory-mapped copy-on-write, checked, committed
  return tv_terrain_load(path, 0, err);
#else
  tv_error_set(err, TV_ERR_UNSUPPORTED,
               "%s: this build has no terrain-file reader yet (it comes with the terrain import "
               "module); make the terrain with kind flat, plane or rough", path);
  return NULL;
#endif
}

json_t* tv_serve_terrain_json(const tvTerrain* t) {
  const tvGrid* g = tv_terrain_grid(t);
  json_t* o = json_object();
  json_t* grid = json_object();
  json_object_set_new(grid, "nx", json_integer(g->nx));
  json_object_set_new(grid, "ny", json_integer(g->ny));
  json_object_set_new(grid, "cell", json_real(g->cell));
  json_object_set_new(grid, "x0", json_real(g->x0));
  json_object_set_new(grid, "y0", json_real(g->y0));
  json_object_set_new(o, "grid", grid);
  double zmin, zmax;
  tv_terrain_height_range(t, &zmin, &zmax);
  json_t* b = json_object();
  double x[2] = {g->x0, g->x0 + g->nx * g->cell}, y[2] = {g->y0, g->y0 + g->ny * g->cell};
  double z[2] = {zmin, zmax};
  json_object_set_new(b, "x", tv_serve_reals(x, 2));
  json_object_set_new(b, "y", tv_serve_reals(y, 2));
  json_object_set_new(b, "z", tv_serve_reals(z, 2));
  json_object_set_new(o, "bounds", b);
  json_object_set_new(o, "nodata", json_integer((json_int_t)tv_terrain_nodata_count(t)));
  json_t* layers = json_array();
  for (int k = 0; k < tv_terrain_layer_count(t); k++) {
    tvLayerType type;
    const char* name = tv_terrain_layer_info(t, k, &type);
    json_t* l = json_object();
    json_object_set_new(l, "name", tv_serve_string(name ? name : ""));
    json_object_set_new(l, "type", json_string(tv_layer_type_name(type)));
    json_array_append_new(layers, l);
  }
  json_object_set_new(o, "layers", layers);
  double geo[3];
  tv_terrain_geo_origin(t, geo);
  json_object_set_new(o, "geo_origin", tv_serve_reals(geo, 3));
  json_t* meta = json_object();
  for (int k = 0; k < tv_terrain_meta_count(t); k++) {
    const char *key, *val;
    tv_terrain_meta_at(t, k, &key, &val);
    if (key && val) {
      json_t* v = tv_serve_string(val);
      json_t* kk = tv_serve_string(key);
      json_object_set_new(meta, json_string_value(kk), v);
      json_decref(kk);
    }
  }
  json_object_set_new(o, "meta", meta);
  json_object_set_new(o, "soil_step", json_integer((json_int_t)tv_soil_step(t)));
  return o;
}

/* the grid of size (m) at cell (m), centred on the origin unless origin is given: the rule of
 * the command line's terrain specs, so `--terrain flat:size=2x2,cell=0.005` is the same grid */
static int grid_of(const json_t* b, const tvServer* s, tvGrid* g, tvServeError* e) {
  double size[2], cell, origin[2];
  if (tv_serve_vec(b, "", "size", 1, 2, NULL, 1e-6, 1e7, size, e) ||
      tv_serve_num(b, "", "cell", 1, 0, 1e-5, 1e3, &cell, e))
    return -1;
  double nx = ceil(size[0] / cell - 1e-9), ny = ceil(size[1] / cell - 1e-9);
  if (nx * ny > (double)s->cfg.max_cells)
    return tv_serve_fail(e, 400, "cell", "size %g x %g m at cell %g m: %.0f cells, more than the "
                         "server's limit of %lld", size[0], size[1], cell, nx * ny,
                         (long long)s->cfg.max_cells);
  g->nx = (int32_t)nx;
  g->ny = (int32_t)ny;
  g->cell = cell;
  g->x0 = -0.5 * nx * cell;
  g->y0 = -0.5 * ny * cell;
  if (json_object_get(b, "origin")) {
    if (tv_serve_vec(b, "", "origin", 1, 2, NULL, -1e9, 1e9, origin, e)) return -1;
    g->x0 = origin[0];
    g->y0 = origin[1];
  }
  return 0;
}

int tv_serve_h_terrain_create(tvServeCall* c, json_t** out, tvServeError* e) {
  const json_t* b = c->body;
  const char *kind, *id = NULL;
  if (tv_serve_str(b, "", "kind", 1, NULL, 16, &kind, e) ||
      tv_serve_str(b, "", "id", 0, NULL, TV_SERVE_ID_MAX, &id, e))
    return -1;
  tvError err;
  tv_error_clear(&err);
  tvTerrain* t = NULL;
  json_t* info = json_object();
  json_object_set_new(info, "kind", json_string(kind));
  tvGrid g;
  if (strcmp(kind, "flat") == 0) {
    static const char* const known[] = {"id", "kind", "z", "size", "cell", "origin", NULL};
    double z;
    if (tv_serve_keys(b, "", known, e) || tv_serve_num(b, "", "z", 0, 0.0, -1e6, 1e6, &z, e) ||
        grid_of(b, c->s, &g, e))
      goto fail;
    json_object_set_new(info, "z", json_real(z));
    t = tv_terrain_make_flat(&g, z, &err);
  } else if (strcmp(kind, "plane") == 0) {
    static const char* const known[] = {"id", "kind", "z", "sx", "sy", "size", "cell", "origin", NULL};
    double z, sx, sy;
    if (tv_serve_keys(b, "", known, e) || tv_serve_num(b, "", "z", 0, 0.0, -1e6, 1e6, &z, e) ||
        tv_serve_num(b, "", "sx", 0, 0.0, -100, 100, &sx, e) ||
        tv_serve_num(b, "", "sy", 0, 0.0, -100, 100, &sy, e) || grid_of(b, c->s, &g, e))
      goto fail;
    json_object_set_new(info, "z", json_real(z));
    json_object_set_new(info, "sx", json_real(sx));
    json_object_set_new(info, "sy", json_real(sy));
    t = tv_terrain_make_plane(&g, z, sx, sy, &err);
  } else if (strcmp(kind, "rough") == 0) {
    static const char* const known[] = {"id", "kind", "z", "rms", "wavelength", "octaves",
                                        "persistence", "seed", "size", "cell", "origin", NULL};
    tvRoughSpec r;
    int64_t oct, seed;
    // defaults as the command line's rough spec
    if (tv_serve_keys(b, "", known, e) || tv_serve_num(b, "", "z", 0, 0.0, -1e6, 1e6, &r.z0, e) ||
        tv_serve_num(b, "", "rms", 0, 0.01, 0, 1e3, &r.rms, e) ||
        tv_serve_num(b, "", "wavelength", 0, 1.0, 1e-6, 1e7, &r.wavelength, e) ||
        tv_serve_int(b, "", "octaves", 0, 6, 1, 16, &oct, e) ||
        tv_serve_num(b, "", "persistence", 0, 0.5, 1e-9, 1, &r.persistence, e) ||
        tv_serve_int(b, "", "seed", 0, 1, 0, INT64_MAX, &seed, e) || grid_of(b, c->s, &g, e))
      goto fail;
    r.octaves = (int)oct;
    r.seed = (uint64_t)seed;
    json_object_set_new(info, "z", json_real(r.z0));
    json_object_set_new(info, "rms", json_real(r.rms));
    json_object_set_new(info, "wavelength", json_real(r.wavelength));
    json_object_set_new(info, "octaves", json_integer(oct));
    json_object_set_new(info, "persistence", json_real(r.persistence));
    json_object_set_new(info, "seed", json_integer(seed));
    t = tv_terrain_make_rough(&g, &r, &err);
  } else if (strcmp(kind, "file") == 0) {
    static const char* const known[] = {"id", "kind", "file", NULL};
    const char* file;
    char path[PATH_MAX];
    if (tv_serve_keys(b, "", known, e) || tv_serve_str(b, "", "file", 1, NULL, 255, &file, e) ||
        tv_serve_resolve(c->s->data_real, file, "file", path, sizeof path, e))
      goto fail;
    json_object_set_new(info, "file", tv_serve_string(file));
    t = tv_serve_load_terrain_file(path, &err);
    if (t) {
      const tvGrid* lg = tv_terrain_grid(t);
      if ((double)lg->nx * lg->ny > (double)c->s->cfg.max_cells) {
        tv_terrain_destroy(t);
        tv_serve_fail(e, 400, "file", "file: %d x %d cells, more than the server's limit of %lld",
                      lg->nx, lg->ny, (long long)c->s->cfg.max_cells);
        goto fail;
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
    tv_serve_fail(e, 400, "kind", "kind: '%.32s', expected flat, plane, rough or file", kind);
    goto fail;
  }
  if (!t) {
    tv_serve_fail_lib(e, "kind", &err);
    goto fail;
  }
  if (tv_soil_prepare(t, &err) != TV_OK) {
    tv_terrain_destroy(t);
    tv_serve_fail_lib(e, NULL, &err);
    goto fail;
  }
  const tvGrid* tg = tv_terrain_grid(t);
  json_object_set_new(info, "nx", json_integer(tg->nx));
  json_object_set_new(info, "ny", json_integer(tg->ny));
  json_object_set_new(info, "cell", json_real(tg->cell));
  char newid[TV_SERVE_ID_MAX + 1];
  json_t* desc = tv_serve_terrain_json(t);
  if (tv_serve_store_add(&c->s->store, TV_SERVE_TERRAIN, id, t, info, 0, newid, e)) {
    json_decref(desc);
    tv_terrain_destroy(t);
    json_decref(info);
    return -1;
  }
  json_object_set_new(desc, "id", json_string(newid));
  json_object_set_new(desc, "kind", json_string(kind));
  *out = desc;
  return 201;
fail:
  json_decref(info);
  return -1;
}

int tv_serve_h_terrains_list(tvServeCall* c, json_t** out, tvServeError* e) {
  (void)e;
  json_t* o = json_object();
  json_object_set_new(o, "terrains", tv_serve_store_list(&c->s->store, TV_SERVE_TERRAIN));
  *out = o;
  return 200;
}

int tv_serve_h_terrain_get(tvServeCall* c, json_t** out, tvServeError* e) {
  tvServeEntry* en = tv_serve_store_get(&c->s->store, TV_SERVE_TERRAIN, c->id, "id", e);
  if (!en) return -1;
  json_t* o = tv_serve_describe(en, tv_now());
  json_t* d = tv_serve_terrain_json(en->obj);
  json_object_update(o, d);
  json_decref(d);
  tv_serve_store_put(&c->s->store, en);
  *out = o;
  return 200;
}

int tv_serve_h_terrain_delete(tvServeCall* c, json_t** out, tvServeError* e) {
  if (tv_serve_store_remove(&c->s->store, TV_SERVE_TERRAIN, c->id) != 0)
    return tv_serve_fail(e, 404, "id", "id: no terrain '%.64s'", c->id);
  json_t* o = json_object();
  json_object_set_new(o, "deleted", json_string(c->id));
  *out = o;
  return 200;
}

/* a whole number from the query string */
static int query_int(const tvServeCall* c, const char* key, int64_t dflt, int64_t lo, int64_t hi,
                     int64_t* out, tvServeError* e) {
  const char* v = tv_serve_query(c->req, key);
  if (!v) {
    *out = dflt;
    return 0;
  }
  char* end;
  errno = 0;
  long long x = strtoll(v, &end, 10);
  if (!*v || *end || errno)
    return tv_serve_fail(e, 400, key, "%s: '%.32s' is not an integer", key, v);
  if (x < lo || x > hi)
    return tv_serve_fail(e, 400, key, "%s: %lld, expected %lld to %lld", key, x, (long long)lo,
                         (long long)hi);
  *out = x;
  return 0;
}

int tv_serve_heights_json(const tvTerrain* t, const tvServeCall* c, json_t** out,
                          tvServeError* e) {
  const tvGrid* g = tv_terrain_grid(t);
  int64_t i0, j0, ni, nj;
  if (query_int(c, "i0", 0, 0, g->nx - 1, &i0, e) || query_int(c, "j0", 0, 0, g->ny - 1, &j0, e) ||
      query_int(c, "ni", g->nx - i0, 1, g->nx - i0, &ni, e) ||
      query_int(c, "nj", g->ny - j0, 1, g->ny - j0, &nj, e))
    return -1;
  for (int k = 0; k < c->req->nquery && k < TV_SERVE_MAX_QUERY; k++) {
    const char* q = c->req->query_key[k];
    if (q && strcmp(q, "i0") && strcmp(q, "j0") && strcmp(q, "ni") && strcmp(q, "nj") &&
        strcmp(q, "layer"))
      return tv_serve_fail(e, 400, q, "%.32s: unknown query argument, expected i0, j0, ni, nj, layer", q);
  }
  if (ni * nj > c->s->cfg.max_window)
    return tv_serve_fail(e, 400, "ni", "window %lld x %lld cells: more than the server's limit of %lld; "
                         "read it in parts", (long long)ni, (long long)nj,
                         (long long)c->s->cfg.max_window);
  const char* layer = tv_serve_query(c->req, "layer");
  const float* v = tv_terrain_heights_const(t);
  if (layer && strcmp(layer, "height") != 0) {
    tvLayerType type;
    v = tv_terrain_layer_const(t, layer, &type);
    if (!v || type != TV_LAYER_F32)
      return tv_serve_fail(e, 400, "layer", "layer: '%.32s' is not a float layer of this terrain "
                           "(GET the terrain for its layers)", layer);
  }
  json_t* a = json_array();
  for (int64_t j = j0; j < j0 + nj; j++)
    for (int64_t i = i0; i < i0 + ni; i++)
      json_array_append_new(a, tv_serve_real((double)v[(size_t)j * (size_t)g->nx + (size_t)i]));
  json_t* o = json_object();
  json_object_set_new(o, "layer", json_string(layer ? layer : "height"));
  json_object_set_new(o, "i0", json_integer(i0));
  json_object_set_new(o, "j0", json_integer(j0));
  json_object_set_new(o, "ni", json_integer(ni));
  json_object_set_new(o, "nj", json_integer(nj));
  json_object_set_new(o, "cell", json_real(g->cell));
  json_object_set_new(o, "x0", json_real(g->x0 + (double)i0 * g->cell));
  json_object_set_new(o, "y0", json_real(g->y0 + (double)j0 * g->cell));
  json_object_set_new(o, "values", a);
  *out = o;
  return 200;
}

int tv_serve_h_terrain_heights(tvServeCall* c, json_t** out, tvServeError* e) {
  tvServeEntry* en = tv_serve_store_get(&c->s->store, TV_SERVE_TERRAIN, c->id, "id", e);
  if (!en) return -1;
  int rc = tv_serve_heights_json(en->obj, c, out, e);
  tv_serve_store_put(&c->s->store, en);
  return rc < 0 ? -1 : 200;
}
