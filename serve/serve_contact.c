/* serve_contact.c: contact batches and soil sessions. A batch is a list of wheel states
 * against one terrain (or one session's soil); each state is answered by exactly the library
 * calls an in-process user makes — tv_contact_query with its columns, then tv_wheel_wrench —
 * so the numbers are the library's, bit for bit. A session holds its own copy of a terrain;
 * its queries share a read lock and its commits take the write lock, one at a time. */
#define _GNU_SOURCE /* pthread_rwlockattr_setkind_np: commits must not starve behind queries */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "serve_internal.h"

typedef struct Batch {
  int n;
  tvServeEntry** wheel; /* per state (references held in `held`) */
  tvPose* pose;
  tvWheelMotion* motion;
  int nheld;
  tvServeEntry** held; /* distinct wheels, one reference each */
  tvForceParams fp;
  tvContactOptions opt;
} Batch;

static void batch_free(tvServer* s, Batch* b) {
  for (int k = 0; k < b->nheld; k++) tv_serve_store_put(&s->store, b->held[k]);
  free(b->wheel);
  free(b->pose);
  free(b->motion);
  free(b->held);
  memset(b, 0, sizeof *b);
}

static int parse_force(const json_t* body, tvForceParams* fp, tvServeError* e) {
  *fp = tv_force_params_default();
  const json_t* f = json_object_get(body, "force");
  if (!f) return 0;
  if (tv_serve_want_object(f, "force", e)) return -1;
  static const char* const known[] = {"model", "kv", "cv", "a_lat", "b_lat", "radius", "v_eps", NULL};
  const char* model;
  if (tv_serve_keys(f, "force", known, e) ||
      tv_serve_str(f, "force", "model", 0, tv_force_model_name(fp->model), 32, &model, e) ||
      tv_serve_num(f, "force", "kv", 0, fp->kv, 0, 1e12, &fp->kv, e) ||
      tv_serve_num(f, "force", "cv", 0, fp->cv, 0, 1e3, &fp->cv, e) ||
      tv_serve_num(f, "force", "a_lat", 0, fp->a_lat, 0, 10, &fp->a_lat, e) ||
      tv_serve_num(f, "force", "b_lat", 0, fp->b_lat, 0, 1e3, &fp->b_lat, e) ||
      tv_serve_num(f, "force", "radius", 0, fp->radius, 0, 100, &fp->radius, e) ||
      tv_serve_num(f, "force", "v_eps", 0, fp->v_eps, 1e-9, 100, &fp->v_eps, e))
    return -1;
  int m = tv_force_model_parse(model);
  if (m < 0)
    return tv_serve_fail(e, 400, "force.model", "force.model: '%.32s', expected volumetric, "
                         "hypervolume or distributed", model);
  fp->model = (tvForceModel)m;
  return 0;
}

static int parse_options(const json_t* body, double dflt_exponent, tvContactOptions* o,
                         tvServeError* e) {
  *o = tv_contact_options_default();
  const char* method;
  int64_t rays;
  if (tv_serve_num(body, "", "exponent", 0, dflt_exponent, 0, 4, &o->exponent, e) ||
      tv_serve_str(body, "", "method", 0, "auto", 16, &method, e) ||
      tv_serve_int(body, "", "rays_per_cell", 0, 1, 1, 16, &rays, e))
    return -1;
  if (strcmp(method, "auto") == 0) o->method = TV_METHOD_AUTO;
  else if (strcmp(method, "slice") == 0) o->method = TV_METHOD_SLICE;
  else if (strcmp(method, "rays") == 0) o->method = TV_METHOD_RAYS;
  else return tv_serve_fail(e, 400, "method", "method: '%.16s', expected auto, slice or rays", method);
  o->rays_per_cell = (int)rays;
  // the wrench needs the penetrated columns; one request is one thread's work
  o->want_columns = 1;
  o->threads = 1;
  return 0;
}

static int parse_state(tvServer* s, Batch* b, int k, const json_t* st, const char* path,
                       tvServeError* e) {
  if (tv_serve_want_object(st, path, e)) return -1;
  static const char* const known[] = {"wheel", "pose", "vel", "omega", "spin", NULL};
  const char* wid;
  if (tv_serve_keys(st, path, known, e) || tv_serve_str(st, path, "wheel", 1, NULL, TV_SERVE_ID_MAX, &wid, e))
    return -1;
  char f[TV_SERVE_PATH_MAX];
  // the batch's wheels are looked up once each
  tvServeEntry* w = NULL;
  for (int q = 0; q < b->nheld && !w; q++)
    if (strcmp(b->held[q]->id, wid) == 0) w = b->held[q];
  if (!w) {
    tv_serve_path_key(f, sizeof f, path, "wheel");
    w = tv_serve_store_get(&s->store, TV_SERVE_WHEEL, wid, f, e);
    if (!w) return -1;
    b->held[b->nheld++] = w;
  }
  b->wheel[k] = w;
  tv_serve_path_key(f, sizeof f, path, "pose");
  const json_t* pj = json_object_get(st, "pose");
  if (!pj) return tv_serve_fail(e, 400, f, "%s: missing, expected {\"pos\": [x, y, z], \"quat\": [w, x, "
                                "y, z]} or {\"pos\": [...], \"euler\": [roll, pitch, yaw]}", f);
  if (tv_serve_want_object(pj, f, e)) return -1;
  static const char* const pknown[] = {"pos", "quat", "euler", NULL};
  tvPose* p = &b->pose[k];
  if (tv_serve_keys(pj, f, pknown, e) || tv_serve_vec(pj, f, "pos", 1, 3, NULL, -1e7, 1e7, p->pos, e))
    return -1;
  int hq = json_object_get(pj, "quat") != NULL, he = json_object_get(pj, "euler") != NULL;
  if (hq == he)
    return tv_serve_fail(e, 400, f, "%s: give exactly one of quat [w, x, y, z] and euler [roll, pitch, "
                         "yaw]", f);
  if (hq) {
    if (tv_serve_vec(pj, f, "quat", 1, 4, NULL, -2, 2, p->quat, e)) return -1;
    double nq = sqrt(p->quat[0] * p->quat[0] + p->quat[1] * p->quat[1] + p->quat[2] * p->quat[2] +
                     p->quat[3] * p->quat[3]);
    // used as given (as the library would be), so it must already be a rotation
    if (!(fabs(nq - 1.0) <= 1e-6)) {
      char fq[TV_SERVE_PATH_MAX];
      tv_serve_path_key(fq, sizeof fq, f, "quat");
      return tv_serve_fail(e, 400, fq, "%s: norm %.17g, expected a unit quaternion (|q| = 1 within "
                           "1e-6)", fq, nq);
    }
  } else {
    double eu[3];
    if (tv_serve_vec(pj, f, "euler", 1, 3, NULL, -100, 100, eu, e)) return -1;
    *p = tv_pose_from_euler(p->pos[0], p->pos[1], p->pos[2], eu[0], eu[1], eu[2]);
  }
  tvWheelMotion* mo = &b->motion[k];
  if (tv_serve_vec(st, path, "vel", 0, 3, NULL, -1e4, 1e4, mo->vel, e)) return -1;
  int ho = json_object_get(st, "omega") != NULL, hs = json_object_get(st, "spin") != NULL;
  if (ho && hs)
    return tv_serve_fail(e, 400, path, "%s: give omega (world angular velocity) or spin (about the "
                         "axle), not both", path);
  if (hs) {
    double spin, R[9];
    if (tv_serve_num(st, path, "spin", 1, 0, -1e5, 1e5, &spin, e)) return -1;
    // the axle is the wheel frame's y axis: the second column of the rotation
    tv_quat_to_mat(p->quat, R);
    for (int q = 0; q < 3; q++) mo->omega[q] = spin * R[3 * q + 1];
  } else if (tv_serve_vec(st, path, "omega", 0, 3, NULL, -1e5, 1e5, mo->omega, e)) {
    return -1;
  }
  return 0;
}

/* the parts of a contact or commit body every batch has */
static int parse_batch(tvServer* s, const json_t* body, double dflt_exponent, Batch* b,
                       tvServeError* e) {
  memset(b, 0, sizeof *b);
  if (parse_force(body, &b->fp, e) || parse_options(body, dflt_exponent, &b->opt, e)) return -1;
  const json_t* states = json_object_get(body, "states");
  if (!states || !json_is_array(states))
    return tv_serve_fail(e, 400, "states", "states: %s, expected an array of wheel states",
                         states ? "not an array" : "missing");
  size_t n = json_array_size(states);
  if (n == 0) return tv_serve_fail(e, 400, "states", "states: empty, expected 1 to %d wheel states",
                                   s->cfg.max_batch);
  if (n > (size_t)s->cfg.max_batch)
    return tv_serve_fail(e, 413, "states", "states: %zu wheel states, more than the server's limit "
                         "of %d per request; split the batch", n, s->cfg.max_batch);
  b->wheel = calloc(n, sizeof *b->wheel);
  b->pose = calloc(n, sizeof *b->pose);
  b->motion = calloc(n, sizeof *b->motion);
  b->held = calloc(n, sizeof *b->held);
  if (!b->wheel || !b->pose || !b->motion || !b->held)
    return tv_serve_fail(e, 507, "states", "states: out of memory for %zu states", n);
  b->n = (int)n;
  char f[TV_SERVE_PATH_MAX];
  for (size_t k = 0; k < n; k++) {
    tv_serve_path_index(f, sizeof f, "states", k);
    if (parse_state(s, b, (int)k, json_array_get(states, k), f, e)) return -1;
  }
  return 0;
}

static json_t* metrics_json(const tvVolumeMetrics* m) {
  json_t* o = json_object();
  json_object_set_new(o, "volume", tv_serve_real(m->volume));
  json_object_set_new(o, "centroid", tv_serve_reals(m->centroid, 3));
  json_object_set_new(o, "inertia", tv_serve_reals(m->inertia, 9));
  json_object_set_new(o, "area", tv_serve_real(m->area));
  json_object_set_new(o, "normal", tv_serve_reals(m->normal, 3));
  json_object_set_new(o, "max_depth", tv_serve_real(m->max_depth));
  json_object_set_new(o, "exponent", tv_serve_real(m->exponent));
  json_object_set_new(o, "hypervolume", tv_serve_real(m->hypervolume));
  json_object_set_new(o, "hyper_centroid", tv_serve_reals(m->hyper_centroid, 3));
  json_object_set_new(o, "columns_visited", json_integer((json_int_t)m->columns_visited));
  json_object_set_new(o, "columns_in_contact", json_integer((json_int_t)m->columns_in_contact));
  json_object_set_new(o, "columns_nodata", json_integer((json_int_t)m->columns_nodata));
  return o;
}

static json_t* wrench_json(const tvWrench* w) {
  json_t* o = json_object();
  json_object_set_new(o, "force", tv_serve_reals(w->force, 3));
  json_object_set_new(o, "moment", tv_serve_reals(w->moment, 3));
  json_object_set_new(o, "force_world", tv_serve_reals(w->force_world, 3));
  json_object_set_new(o, "moment_world", tv_serve_reals(w->moment_world, 3));
  json_object_set_new(o, "frame", tv_serve_reals(w->frame, 9));
  json_object_set_new(o, "slip", tv_serve_real(w->slip));
  json_object_set_new(o, "slip_angle", tv_serve_real(w->slip_angle));
  json_object_set_new(o, "normal", tv_serve_real(w->normal));
  json_object_set_new(o, "traction", tv_serve_real(w->traction));
  json_object_set_new(o, "compaction", tv_serve_real(w->compaction));
  json_object_set_new(o, "lateral", tv_serve_real(w->lateral));
  json_object_set_new(o, "sinkage", tv_serve_real(w->sinkage));
  json_object_set_new(o, "length", tv_serve_real(w->length));
  json_object_set_new(o, "width", tv_serve_real(w->width));
  json_object_set_new(o, "b", tv_serve_real(w->b));
  json_object_set_new(o, "area", tv_serve_real(w->area));
  json_object_set_new(o, "cop", tv_serve_reals(w->cop, 3));
  json_object_set_new(o, "cop_normal", tv_serve_reals(w->cop_normal, 3));
  // what an integrator that freezes the soil over a step needs (tv_vehicle.h)
  json_object_set_new(o, "stiffness", tv_serve_real(w->stiffness));
  json_object_set_new(o, "unload_stiffness", tv_serve_real(w->unload_stiffness));
  json_object_set_new(o, "cohesion_force", tv_serve_real(w->cohesion_force));
  json_object_set_new(o, "tan_phi", tv_serve_real(w->tan_phi));
  json_object_set_new(o, "shear_modulus", tv_serve_real(w->shear_modulus));
  return o;
}

/* One state: query and wrench. When keep is given, the columns are copied there (commits need
 * them after the scratch has moved on). */
static int evaluate(tvServeCall* c, const tvTerrain* t, const tvSoilTable* tab, const Batch* b,
                    int k, tvVolumeMetrics* m, tvWrench* wr, tvContactColumn** keep,
                    size_t* nkeep, tvServeError* e) {
  tvError err;
  tv_error_clear(&err);
  const tvWheel* w = b->wheel[k]->obj;
  char f[TV_SERVE_PATH_MAX];
  tv_serve_path_index(f, sizeof f, "states", (size_t)k);
  if (tv_contact_query(t, w, &b->pose[k], &b->opt, c->w->cs, m, &err) != TV_OK)
    return tv_serve_fail_lib(e, f, &err);
  size_t nc;
  const tvContactColumn* cols = tv_contact_columns(c->w->cs, &nc);
  if (tv_wheel_wrench(t, tab, w, &b->pose[k], &b->motion[k], m, cols, nc, &b->fp, c->w->fs, wr,
                      &err) != TV_OK)
    return tv_serve_fail_lib(e, f, &err);
  if (keep) {
    *keep = NULL;
    *nkeep = nc;
    if (nc) {
      *keep = malloc(nc * sizeof **keep);
      if (!*keep) return tv_serve_fail(e, 507, f, "%s: out of memory for %zu columns", f, nc);
      memcpy(*keep, cols, nc * sizeof **keep);
    }
  }
  atomic_fetch_add(&c->s->metrics.queries, 1);
  atomic_fetch_add(&c->s->metrics.columns_visited, (uint_fast64_t)m->columns_visited);
  atomic_fetch_add(&c->s->metrics.columns_in_contact, (uint_fast64_t)m->columns_in_contact);
  return 0;
}

static json_t* result_json(const tvVolumeMetrics* m, const tvWrench* wr) {
  json_t* r = metrics_json(m);
  json_object_set_new(r, "wrench", wrench_json(wr));
  return r;
}

int tv_serve_h_contact(tvServeCall* c, json_t** out, tvServeError* e) {
  tvServer* s = c->s;
  const json_t* body = c->body;
  static const char* const known[] = {"terrain", "session", "soil", "force", "exponent", "method",
                                      "rays_per_cell", "states", NULL};
  const char *tid = NULL, *sid = NULL;
  if (tv_serve_keys(body, "", known, e) ||
      tv_serve_str(body, "", "terrain", 0, NULL, TV_SERVE_ID_MAX, &tid, e) ||
      tv_serve_str(body, "", "session", 0, NULL, TV_SERVE_ID_MAX, &sid, e))
    return -1;
  if ((tid != NULL) == (sid != NULL))
    return tv_serve_fail(e, 400, "terrain", "terrain: give exactly one of terrain (an id) and session "
                         "(an id)");
  tvServeEntry* en = tid ? tv_serve_store_get(&s->store, TV_SERVE_TERRAIN, tid, "terrain", e)
                         : tv_serve_store_get(&s->store, TV_SERVE_SESSION, sid, "session", e);
  if (!en) return -1;
  tvSoilTable tab;
  const tvSoilTable* tabp = &tab;
  const tvTerrain* t;
  tvServeSession* ss = NULL;
  if (sid) {
    ss = en->obj;
    if (json_object_get(body, "soil")) {
      tv_serve_store_put(&s->store, en);
      return tv_serve_fail(e, 400, "soil", "soil: a session's soil is fixed when it is opened; leave "
                           "soil out of its queries");
    }
    tabp = &ss->tab;
    t = ss->t;
  } else {
    t = en->obj;
    if (tv_serve_soil_table(json_object_get(body, "soil"), "soil", &tab, e)) {
      tv_serve_store_put(&s->store, en);
      return -1;
    }
  }
  Batch b;
  if (parse_batch(s, body, tabp->soil[0].n, &b, e)) {
    batch_free(s, &b);
    tv_serve_store_put(&s->store, en);
    return -1;
  }
  if (ss) pthread_rwlock_rdlock(&ss->lock);
  json_t* results = json_array();
  int rc = 0;
  for (int k = 0; k < b.n && rc == 0; k++) {
    tvVolumeMetrics m;
    tvWrench wr;
    rc = evaluate(c, t, tabp, &b, k, &m, &wr, NULL, NULL, e);
    if (rc == 0) json_array_append_new(results, result_json(&m, &wr));
  }
  uint32_t step = tv_soil_step(t);
  if (ss) pthread_rwlock_unlock(&ss->lock);
  batch_free(s, &b);
  tv_serve_store_put(&s->store, en);
  if (rc) {
    json_decref(results);
    return -1;
  }
  json_t* o = json_object();
  json_object_set_new(o, tid ? "terrain" : "session", json_string(tid ? tid : sid));
  json_object_set_new(o, "soil_step", json_integer(step));
  json_object_set_new(o, "results", results);
  *out = o;
  return 200;
}

/* ---- sessions ---- */

int tv_serve_h_session_open(tvServeCall* c, json_t** out, tvServeError* e) {
  tvServer* s = c->s;
  const json_t* body = c->body;
  static const char* const known[] = {"terrain", "soil", "idle_timeout", NULL};
  const char* tid;
  double idle;
  if (tv_serve_keys(body, "", known, e) ||
      tv_serve_str(body, "", "terrain", 1, NULL, TV_SERVE_ID_MAX, &tid, e) ||
      tv_serve_num(body, "", "idle_timeout", 0, s->cfg.session_idle, 0.001, s->cfg.session_idle,
                   &idle, e))
    return -1;
  tvServeSession* ss = calloc(1, sizeof *ss);
  if (!ss) return tv_serve_fail(e, 507, NULL, "out of memory");
  if (tv_serve_soil_table(json_object_get(body, "soil"), "soil", &ss->tab, e)) {
    free(ss);
    return -1;
  }
  tvServeEntry* en = tv_serve_store_get(&s->store, TV_SERVE_TERRAIN, tid, "terrain", e);
  if (!en) {
    free(ss);
    return -1;
  }
  tvError err;
  tv_error_clear(&err);
  // the copy is made under a reference: deleting the terrain later leaves the session whole
  ss->t = tv_terrain_clone(en->obj, &err);
  tv_serve_store_put(&s->store, en);
  if (!ss->t) {
    free(ss);
    return tv_serve_fail_lib(e, "terrain", &err);
  }
  // glibc's rwlocks favour readers by default: a steady stream of queries would hold a commit
  // (the co-simulation's step) off for ever, so writers go first
  pthread_rwlockattr_t ra;
  pthread_rwlockattr_init(&ra);
  pthread_rwlockattr_setkind_np(&ra, PTHREAD_RWLOCK_PREFER_WRITER_NONRECURSIVE_NP);
  pthread_rwlock_init(&ss->lock, &ra);
  pthread_rwlockattr_destroy(&ra);
  atomic_init(&ss->commits, 0);
  snprintf(ss->terrain_id, sizeof ss->terrain_id, "%s", tid);
  const json_t* soil = json_object_get(body, "soil");
  ss->soil = soil ? json_deep_copy(soil) : json_string("dry_sand");
  json_t* info = json_object();
  json_object_set_new(info, "soil", json_deep_copy(ss->soil));
  char id[TV_SERVE_ID_MAX + 1];
  if (tv_serve_store_add(&s->store, TV_SERVE_SESSION, NULL, ss, info, idle, id, e)) {
    tv_terrain_destroy(ss->t);
    json_decref(ss->soil);
    pthread_rwlock_destroy(&ss->lock);
    free(ss);
    json_decref(info);
    return -1;
  }
  json_t* o = json_object();
  json_object_set_new(o, "id", json_string(id));
  json_object_set_new(o, "terrain", json_string(tid));
  json_object_set_new(o, "idle_timeout_s", json_real(idle));
  json_object_set_new(o, "soil", json_deep_copy(ss->soil));
  json_object_set_new(o, "soil_step", json_integer(0));
  *out = o;
  return 201;
}

int tv_serve_h_sessions_list(tvServeCall* c, json_t** out, tvServeError* e) {
  (void)e;
  json_t* o = json_object();
  json_object_set_new(o, "sessions", tv_serve_store_list(&c->s->store, TV_SERVE_SESSION));
  *out = o;
  return 200;
}

int tv_serve_h_session_get(tvServeCall* c, json_t** out, tvServeError* e) {
  tvServeEntry* en = tv_serve_store_get(&c->s->store, TV_SERVE_SESSION, c->id, "id", e);
  if (!en) return -1;
  tvServeSession* ss = en->obj;
  json_t* o = tv_serve_describe(en, tv_now());
  pthread_rwlock_rdlock(&ss->lock);
  json_t* d = tv_serve_terrain_json(ss->t);
  pthread_rwlock_unlock(&ss->lock);
  json_object_update(o, d);
  json_decref(d);
  tv_serve_store_put(&c->s->store, en);
  *out = o;
  return 200;
}

int tv_serve_h_session_close(tvServeCall* c, json_t** out, tvServeError* e) {
  if (tv_serve_store_remove(&c->s->store, TV_SERVE_SESSION, c->id) != 0)
    return tv_serve_fail(e, 404, "id", "id: no session '%.64s' (closed, expired or never opened)", c->id);
  json_t* o = json_object();
  json_object_set_new(o, "closed", json_string(c->id));
  *out = o;
  return 200;
}

int tv_serve_h_session_heights(tvServeCall* c, json_t** out, tvServeError* e) {
  tvServeEntry* en = tv_serve_store_get(&c->s->store, TV_SERVE_SESSION, c->id, "id", e);
  if (!en) return -1;
  tvServeSession* ss = en->obj;
  pthread_rwlock_rdlock(&ss->lock);
  int rc = tv_serve_heights_json(ss->t, c, out, e);
  pthread_rwlock_unlock(&ss->lock);
  tv_serve_store_put(&c->s->store, en);
  return rc < 0 ? -1 : 200;
}

static json_t* balance_json(const tvSoilBalance* b) {
  json_t* o = json_object();
  json_object_set_new(o, "removed", tv_serve_real(b->removed));
  json_object_set_new(o, "compacted", tv_serve_real(b->compacted));
  json_object_set_new(o, "deposited", tv_serve_real(b->deposited));
  json_object_set_new(o, "transported", tv_serve_real(b->transported));
  json_object_set_new(o, "plastic_work", tv_serve_real(b->plastic_work));
  json_object_set_new(o, "shear_work", tv_serve_real(b->shear_work));
  json_object_set_new(o, "columns", json_integer((json_int_t)b->columns));
  return o;
}

int tv_serve_h_session_commit(tvServeCall* c, json_t** out, tvServeError* e) {
  tvServer* s = c->s;
  const json_t* body = c->body;
  static const char* const known[] = {"dt", "bulldozing", "force", "exponent", "method",
                                      "rays_per_cell", "states", NULL};
  double dt;
  int bulldoze;
  if (tv_serve_keys(body, "", known, e) || tv_serve_num(body, "", "dt", 1, 0, 0, 1e3, &dt, e) ||
      tv_serve_bool(body, "", "bulldozing", 0, &bulldoze, e))
    return -1;
  tvServeEntry* en = tv_serve_store_get(&s->store, TV_SERVE_SESSION, c->id, "id", e);
  if (!en) return -1;
  tvServeSession* ss = en->obj;
  Batch b;
  if (parse_batch(s, body, ss->tab.soil[0].n, &b, e)) {
    batch_free(s, &b);
    tv_serve_store_put(&s->store, en);
    return -1;
  }
  tvVolumeMetrics* m = calloc((size_t)b.n, sizeof *m);
  tvWrench* wr = calloc((size_t)b.n, sizeof *wr);
  tvContactColumn** cols = calloc((size_t)b.n, sizeof *cols);
  size_t* ncols = calloc((size_t)b.n, sizeof *ncols);
  int rc = m && wr && cols && ncols ? 0 : tv_serve_fail(e, 507, NULL, "out of memory");
  json_t* results = json_array();
  // one commit at a time per session, and no query sees a step half-applied
  pthread_rwlock_wrlock(&ss->lock);
  // every wheel of the step is evaluated on the soil as the step found it, then committed
  for (int k = 0; k < b.n && rc == 0; k++)
    rc = evaluate(c, ss->t, &ss->tab, &b, k, &m[k], &wr[k], &cols[k], &ncols[k], e);
  int applied = 0;
  for (int k = 0; k < b.n && rc == 0; k++) {
    tvSoilBalance bal;
    memset(&bal, 0, sizeof bal);
    tvError err;
    tv_error_clear(&err);
    if (tv_wheel_commit(ss->t, &ss->tab, b.wheel[k]->obj, &b.pose[k], &b.motion[k], &m[k], cols[k],
                        ncols[k], &b.fp, dt, bulldoze, c->w->fs, &bal, &err) != TV_OK) {
      char f[TV_SERVE_PATH_MAX];
      tv_serve_path_index(f, sizeof f, "states", (size_t)k);
      rc = tv_serve_fail(e, 500, f, "%s: commit failed after %d of %d wheels were applied: %s", f,
                         applied, b.n, err.msg);
      break;
    }
    applied++;
    json_t* r = result_json(&m[k], &wr[k]);
    json_object_set_new(r, "balance", balance_json(&bal));
    json_array_append_new(results, r);
  }
  if (applied > 0) {
    tv_soil_step_end(ss->t);
    atomic_fetch_add(&ss->commits, 1);
    atomic_fetch_add(&s->metrics.commits, 1);
  }
  uint32_t step = tv_soil_step(ss->t);
  pthread_rwlock_unlock(&ss->lock);
  for (int k = 0; cols && k < b.n; k++) free(cols[k]);
  free(cols);
  free(ncols);
  free(m);
  free(wr);
  batch_free(s, &b);
  tv_serve_store_put(&s->store, en);
  if (rc) {
    json_decref(results);
    return -1;
  }
  json_t* o = json_object();
  json_object_set_new(o, "session", json_string(c->id));
  json_object_set_new(o, "soil_step", json_integer(step));
  json_object_set_new(o, "results", results);
  *out = o;
  return 200;
}
