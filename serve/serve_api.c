/* serve_api.c: the server core: its life cycle, the route table, authentication, error
 * bodies, and the small endpoints (health, metrics, soils). Handlers of terrains, wheels,
 * contact, sessions and jobs live in their own files. */
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "serve_internal.h"

#ifndef TV_VERSION
#define TV_VERSION "unknown"
#endif

tvServeConfig tv_serve_config_default(void) {
  tvServeConfig c;
  memset(&c, 0, sizeof c);
  c.max_body = (size_t)8 << 20;
  c.max_batch = 1024;
  c.max_depth = 32;
  c.max_cells = (int64_t)1 << 24;
  c.max_window = (int64_t)1 << 20;
  c.max_terrains = 64;
  c.max_wheels = 256;
  c.max_sessions = 64;
  c.max_jobs = 64;
  c.session_idle = 600.0;
  c.job_threads = 1;
  return c;
}

const tvServeConfig* tv_server_config(const tvServer* s) { return &s->cfg; }

tvServeWorker* tv_serve_worker_create(void) {
  tvServeWorker* w = calloc(1, sizeof *w);
  if (!w) return NULL;
  w->cs = tv_contact_scratch_create();
  w->fs = tv_force_scratch_create();
  if (!w->cs || !w->fs) {
    tv_serve_worker_destroy(w);
    return NULL;
  }
  return w;
}

void tv_serve_worker_destroy(tvServeWorker* w) {
  if (!w) return;
  tv_contact_scratch_destroy(w->cs);
  tv_force_scratch_destroy(w->fs);
  free(w);
}

static int check_config(const tvServeConfig* c, tvError* err) {
  if (c->max_body < 1024 || c->max_body > ((size_t)1 << 31))
    return tv_error_set(err, TV_ERR_INVALID, "max_body: %zu bytes, expected 1024 to 2^31", c->max_body);
  if (c->max_batch < 1 || c->max_batch > 1000000)
    return tv_error_set(err, TV_ERR_INVALID, "max_batch: %d, expected 1 to 1000000", c->max_batch);
  if (c->max_depth < 4 || c->max_depth > 1000)
    return tv_error_set(err, TV_ERR_INVALID, "max_depth: %d, expected 4 to 1000", c->max_depth);
  if (c->max_cells < 1 || c->max_cells > TV_GRID_MAX_CELLS || c->max_window < 1)
    return tv_error_set(err, TV_ERR_INVALID, "max_cells: %lld, max_window: %lld, expected 1 to 2^34",
                        (long long)c->max_cells, (long long)c->max_window);
  if (c->max_terrains < 1 || c->max_wheels < 1 || c->max_sessions < 0 || c->max_jobs < 0)
    return tv_error_set(err, TV_ERR_INVALID, "object limits: %d terrains, %d wheels, %d sessions, %d "
                        "jobs, expected >= 1, >= 1, >= 0, >= 0", c->max_terrains, c->max_wheels,
                        c->max_sessions, c->max_jobs);
  if (!(c->session_idle > 0) || !isfinite(c->session_idle))
    return tv_error_set(err, TV_ERR_INVALID, "session_idle: %g s, expected > 0", c->session_idle);
  if (c->job_threads < 1 || c->job_threads > 64)
    return tv_error_set(err, TV_ERR_INVALID, "job_threads: %d, expected 1 to 64", c->job_threads);
  return TV_OK;
}

tvServer* tv_server_create(const tvServeConfig* cfg, tvError* err) {
  if (check_config(cfg, err) != TV_OK) return NULL;
  tvServer* s = calloc(1, sizeof *s);
  if (!s) {
    tv_error_set(err, TV_ERR_NOMEM, "server: out of memory");
    return NULL;
  }
  s->cfg = *cfg;
  s->started = tv_now();
  tv_serve_metrics_init(&s->metrics);
  if (tv_serve_store_init(&s->store, cfg) != 0) {
    free(s);
    tv_error_set(err, TV_ERR_NOMEM, "server: cannot make a mutex");
    return NULL;
  }
  if (cfg->data_dir && cfg->data_dir[0]) {
    struct stat st;
    if (!realpath(cfg->data_dir, s->data_real) || stat(s->data_real, &st) != 0 || !S_ISDIR(st.st_mode)) {
      tv_error_set(err, TV_ERR_IO, "--data %s: not a readable folder: %s", cfg->data_dir,
                   errno ? strerror(errno) : "not a folder");
      tv_server_destroy(s);
      return NULL;
    }
    if (strcmp(s->data_real, "/") == 0) {
      tv_error_set(err, TV_ERR_INVALID, "--data /: the root folder would expose every file, "
                   "expected a folder of terrains and wheels");
      tv_server_destroy(s);
      return NULL;
    }
  }
  char jobs[PATH_MAX + 16] = "";
  if (cfg->jobs_dir && cfg->jobs_dir[0]) snprintf(jobs, sizeof jobs, "%s", cfg->jobs_dir);
  else if (s->data_real[0]) snprintf(jobs, sizeof jobs, "%s/jobs", s->data_real);
  if (jobs[0] && cfg->max_jobs > 0) {
    if (mkdir(jobs, 0777) != 0 && errno != EEXIST) {
      tv_error_set(err, TV_ERR_IO, "jobs folder %s: cannot create: %s", jobs, strerror(errno));
      tv_server_destroy(s);
      return NULL;
    }
    if (!realpath(jobs, s->jobs_real)) {
      tv_error_set(err, TV_ERR_IO, "jobs folder %s: %s", jobs, strerror(errno));
      tv_server_destroy(s);
      return NULL;
    }
    s->jobs = tv_serve_jobs_create(s, s->jobs_real, cfg->job_threads, cfg->max_jobs, err);
    if (!s->jobs) {
      tv_server_destroy(s);
      return NULL;
    }
  }
  if (cfg->token && cfg->token[0]) {
    s->token_len = strlen(cfg->token);
    s->token = malloc(s->token_len + 1);
    if (!s->token) {
      tv_server_destroy(s);
      return NULL;
    }
    memcpy(s->token, cfg->token, s->token_len + 1);
  }
  // the copies stay; the caller's strings need not outlive this call
  s->cfg.data_dir = s->data_real[0] ? s->data_real : NULL;
  s->cfg.jobs_dir = s->jobs_real[0] ? s->jobs_real : NULL;
  s->cfg.token = s->token;
  return s;
}

void tv_server_destroy(tvServer* s) {
  if (!s) return;
  // jobs first: they hold references into the store
  tv_serve_jobs_destroy(s->jobs);
  tv_serve_store_free(&s->store);
  if (s->token) {
    volatile char* t = s->token;
    for (size_t k = 0; k < s->token_len; k++) t[k] = 0;
  }
  free(s->token);
  free(s);
}

int tv_server_tick(tvServer* s) { return tv_serve_store_expire(&s->store, tv_now()); }

void tv_server_record(tvServer* s, int route, int status, double seconds) {
  tv_serve_metrics_record(&s->metrics, route, status, seconds);
}

void tv_serve_response_clear(tvServeResponse* r) {
  free(r->body);
  r->body = NULL;
  r->body_len = 0;
}

const char* tv_serve_query(const tvServeRequest* r, const char* key) {
  for (int k = 0; k < r->nquery && k < TV_SERVE_MAX_QUERY; k++)
    if (r->query_key[k] && strcmp(r->query_key[k], key) == 0)
      return r->query_value[k] ? r->query_value[k] : "";
  return NULL;
}

/* ---- errors ---- */

static void error_body(tvServeResponse* resp, const tvServeError* e) {
  json_t* o = json_object();
  json_t* in = json_object();
  json_object_set_new(in, "status", json_integer(e->status));
  json_object_set_new(in, "field", e->field[0] ? tv_serve_string(e->field) : json_null());
  json_object_set_new(in, "message", tv_serve_string(e->msg));
  json_object_set_new(o, "error", in);
  free(resp->body);
  resp->status = e->status;
  resp->body = tv_serve_dump(o, &resp->body_len);
  resp->content_type = "application/json";
  json_decref(o);
}

void tv_server_error(tvServeResponse* resp, int status, const char* field, const char* fmt, ...) {
  tvServeError e;
  e.status = status;
  snprintf(e.field, sizeof e.field, "%s", field ? field : "");
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(e.msg, sizeof e.msg, fmt, ap);
  va_end(ap);
  error_body(resp, &e);
}

/* ---- soils ---- */

static int soil_one(const json_t* v, const char* path, tvSoilParams* out, tvServeError* e) {
  tvError err;
  tv_error_clear(&err);
  if (json_is_string(v)) {
    if (tv_soil_named(json_string_value(v), out, &err) != TV_OK || tv_soil_check(out, &err) != TV_OK)
      return tv_serve_fail(e, 400, path, "%s: %s", path, err.msg);
    return 0;
  }
  if (json_is_object(v)) {
    char* text = json_dumps(v, JSON_COMPACT | JSON_REAL_PRECISION(17));
    if (!text) return tv_serve_fail(e, 507, path, "%s: out of memory", path);
    int rc = tv_soil_from_json_text(text, path, out, &err);
    free(text);
    if (rc != TV_OK) return tv_serve_fail(e, 400, path, "%s", err.msg);
    return 0;
  }
  return tv_serve_fail(e, 400, path, "%s: expected a soil name (e.g. \"dry_sand\") or an object of "
                       "soil fields", path);
}

int tv_serve_soil_table(const json_t* v, const char* path, tvSoilTable* tab, tvServeError* e) {
  memset(tab, 0, sizeof *tab);
  if (!v) {
    json_t* d = json_string("dry_sand");
    int rc = soil_one(d, path, &tab->soil[0], e);
    json_decref(d);
    tab->count = 1;
    return rc;
  }
  if (json_is_array(v)) {
    size_t n = json_array_size(v);
    if (n < 1 || n > TV_SOIL_MAX)
      return tv_serve_fail(e, 400, path, "%s: %zu soils, expected 1 to %d (one per soil id)", path, n,
                           TV_SOIL_MAX);
    char f[TV_SERVE_PATH_MAX];
    for (size_t k = 0; k < n; k++) {
      tv_serve_path_index(f, sizeof f, path, k);
      if (soil_one(json_array_get(v, k), f, &tab->soil[k], e)) return -1;
    }
    tab->count = (int)n;
    return 0;
  }
  tab->count = 1;
  return soil_one(v, path, &tab->soil[0], e);
}

/* ---- small endpoints ---- */

static int h_health(tvServeCall* c, json_t** out, tvServeError* e) {
  (void)e;
  tvServer* s = c->s;
  json_t* o = json_object();
  json_object_set_new(o, "status", json_string("ok"));
  json_object_set_new(o, "version", json_string(TV_VERSION));
  json_object_set_new(o, "uptime_s", json_real(tv_now() - s->started));
  json_object_set_new(o, "terrains", json_integer(tv_serve_store_count(&s->store, TV_SERVE_TERRAIN)));
  json_object_set_new(o, "wheels", json_integer(tv_serve_store_count(&s->store, TV_SERVE_WHEEL)));
  json_object_set_new(o, "sessions", json_integer(tv_serve_store_count(&s->store, TV_SERVE_SESSION)));
  json_object_set_new(o, "jobs", s->jobs ? json_integer(tv_serve_jobs_count(s->jobs)) : json_null());
  json_t* lim = json_object();
  json_object_set_new(lim, "max_body", json_integer((json_int_t)s->cfg.max_body));
  json_object_set_new(lim, "max_batch", json_integer(s->cfg.max_batch));
  json_object_set_new(lim, "max_depth", json_integer(s->cfg.max_depth));
  json_object_set_new(lim, "max_cells", json_integer((json_int_t)s->cfg.max_cells));
  json_object_set_new(lim, "max_window", json_integer((json_int_t)s->cfg.max_window));
  json_object_set_new(lim, "session_idle_s", json_real(s->cfg.session_idle));
  json_object_set_new(o, "limits", lim);
  json_object_set_new(o, "data", json_boolean(s->data_real[0] != 0));
  *out = o;
  return 200;
}

static int h_metrics(tvServeCall* c, json_t** out, tvServeError* e) {
  (void)out;
  c->raw = tv_serve_metrics_text(c->s, &c->raw_len);
  if (!c->raw) return tv_serve_fail(e, 500, NULL, "metrics: out of memory");
  c->raw_type = "text/plain; version=0.0.4; charset=utf-8";
  return 200;
}

static int h_soils(tvServeCall* c, json_t** out, tvServeError* e) {
  (void)c;
  (void)e;
  json_t* a = json_array();
  for (const char* const* n = tv_soil_names(); *n; n++) {
    tvSoilParams p;
    if (tv_soil_named(*n, &p, NULL) != TV_OK) continue;
    json_t* o = json_object();
    json_object_set_new(o, "name", json_string(p.name));
    json_object_set_new(o, "n", json_real(p.n));
    json_object_set_new(o, "kc_kN", json_real(p.kc / 1e3));
    json_object_set_new(o, "kphi_kN", json_real(p.kphi / 1e3));
    json_object_set_new(o, "c_kPa", json_real(p.c / 1e3));
    json_object_set_new(o, "phi_deg", json_real(p.phi * 180.0 / TV_PI));
    json_object_set_new(o, "K_m", json_real(p.K));
    json_object_set_new(o, "rigid", json_boolean(p.rigid));
    json_array_append_new(a, o);
  }
  json_t* o = json_object();
  json_object_set_new(o, "soils", a);
  *out = o;
  return 200;
}

/* ---- routes ---- */

typedef struct Route {
  const char* method;
  const char* pattern; /* "{id}" and "{name}" match one path segment */
  tvServeHandler handler;
  int heavy;           /* computes or allocates much: run off the network threads */
  int body;            /* takes a JSON body */
} Route;

static const Route routes[] = {
    {"GET", "/v1/health", h_health, 0, 0},
    {"GET", "/v1/metrics", h_metrics, 0, 0},
    {"GET", "/v1/soils", h_soils, 0, 0},
    {"GET", "/v1/terrains", tv_serve_h_terrains_list, 0, 0},
    {"POST", "/v1/terrains", tv_serve_h_terrain_create, 1, 1},
    {"GET", "/v1/terrains/{id}", tv_serve_h_terrain_get, 0, 0},
    {"DELETE", "/v1/terrains/{id}", tv_serve_h_terrain_delete, 0, 0},
    {"GET", "/v1/terrains/{id}/heights", tv_serve_h_terrain_heights, 1, 0},
    {"GET", "/v1/wheels", tv_serve_h_wheels_list, 0, 0},
    {"POST", "/v1/wheels", tv_serve_h_wheel_create, 1, 1},
    {"GET", "/v1/wheels/{id}", tv_serve_h_wheel_get, 0, 0},
    {"DELETE", "/v1/wheels/{id}", tv_serve_h_wheel_delete, 0, 0},
    {"POST", "/v1/contact", tv_serve_h_contact, 1, 1},
    {"GET", "/v1/sessions", tv_serve_h_sessions_list, 0, 0},
    {"POST", "/v1/sessions", tv_serve_h_session_open, 1, 1},
    {"GET", "/v1/sessions/{id}", tv_serve_h_session_get, 0, 0},
    {"DELETE", "/v1/sessions/{id}", tv_serve_h_session_close, 0, 0},
    {"POST", "/v1/sessions/{id}/commit", tv_serve_h_session_commit, 1, 1},
    {"GET", "/v1/sessions/{id}/heights", tv_serve_h_session_heights, 1, 0},
    {"GET", "/v1/jobs", tv_serve_h_jobs_list, 0, 0},
    {"POST", "/v1/jobs", tv_serve_h_job_submit, 1, 1},
    {"GET", "/v1/jobs/{id}", tv_serve_h_job_get, 0, 0},
    {"DELETE", "/v1/jobs/{id}", tv_serve_h_job_delete, 0, 0},
    {"GET", "/v1/jobs/{id}/files/{name}", tv_serve_h_job_file, 1, 0},
};

#define NROUTES ((int)(sizeof routes / sizeof routes[0]))
_Static_assert(sizeof routes / sizeof routes[0] + 1 == TV_SERVE_ROUTES,
               "TV_SERVE_ROUTES must count the routes plus one for unmatched requests");

/* match path against a pattern; the captured segments go to id and name (copied into buf) */
static int match(const char* pattern, const char* path, char* id, char* name, size_t n) {
  const char* p = pattern;
  const char* q = path;
  while (*p && *q) {
    if (*p == '{') {
      const char* pe = strchr(p, '}');
      const char* qe = strchr(q, '/');
      size_t ql = qe ? (size_t)(qe - q) : strlen(q);
      if (!pe || ql == 0) return 0;
      char* dst = strncmp(p, "{id}", 4) == 0 ? id : name;
      if (dst) {
        size_t c = ql < n - 1 ? ql : n - 1;
        memcpy(dst, q, c);
        dst[c] = 0;
        // an over-long segment is kept cut; ids are checked, so it cannot match anything
        if (ql >= n) dst[n - 2] = '~';
      }
      p = pe + 1;
      q += ql;
      continue;
    }
    if (*p != *q) return 0;
    p++;
    q++;
  }
  return *p == 0 && *q == 0;
}

int tv_server_route(const char* method, const char* path, int* heavy) {
  if (heavy) *heavy = 0;
  if (!method || !path) return -1;
  for (int k = 0; k < NROUTES; k++)
    if (strcmp(routes[k].method, method) == 0 && match(routes[k].pattern, path, NULL, NULL, 0)) {
      if (heavy) *heavy = routes[k].heavy;
      return k;
    }
  return -1;
}

const char* tv_server_route_name(int route) {
  return route >= 0 && route < NROUTES ? routes[route].pattern : "other";
}

/* the Authorization header must be "Bearer <token>"; compared in time independent of where
 * the bytes differ, so the token cannot be found byte by byte */
static int authorised(const tvServer* s, const char* header) {
  if (!s->token) return 1;
  const char* given = "";
  int ok = 1;
  if (header && strncmp(header, "Bearer ", 7) == 0) given = header + 7;
  else ok = 0;
  size_t gl = strlen(given);
  unsigned diff = gl != s->token_len;
  for (size_t k = 0; k < s->token_len; k++) {
    unsigned char g = k < gl ? (unsigned char)given[k] : 0;
    diff |= (unsigned)(g ^ (unsigned char)s->token[k]);
  }
  return ok && diff == 0;
}

void tv_server_handle(tvServer* s, tvServeWorker* w, const tvServeRequest* req,
                      tvServeResponse* resp) {
  memset(resp, 0, sizeof *resp);
  resp->route = -1;
  tvServeError e;
  memset(&e, 0, sizeof e);
  if (!authorised(s, req->authorization)) {
    tv_serve_fail(&e, 401, "Authorization", "Authorization: missing or wrong, expected 'Bearer "
                  "<token>' with the server's token");
    error_body(resp, &e);
    return;
  }
  char id[TV_SERVE_ID_MAX + 2], name[TV_SERVE_ID_MAX + 2];
  int route = -1, path_known = 0;
  size_t al = 0;
  for (int k = 0; k < NROUTES; k++) {
    if (!match(routes[k].pattern, req->path ? req->path : "", id, name, sizeof id)) continue;
    path_known = 1;
    if (strcmp(routes[k].method, req->method ? req->method : "") == 0) {
      route = k;
      break;
    }
    int w2 = snprintf(resp->allow + al, sizeof resp->allow - al, "%s%s", al ? ", " : "",
                      routes[k].method);
    if (w2 > 0 && (size_t)w2 < sizeof resp->allow - al) al += (size_t)w2;
  }
  if (route < 0) {
    if (path_known)
      tv_serve_fail(&e, 405, NULL, "%.16s %.200s: method not allowed, expected %s",
                    req->method ? req->method : "?", req->path, resp->allow);
    else
      tv_serve_fail(&e, 404, NULL, "%.16s %.200s: no such route (see GET /v1/health and the README)",
                    req->method ? req->method : "?", req->path ? req->path : "");
    error_body(resp, &e);
    return;
  }
  resp->allow[0] = 0;
  resp->route = route;
  const Route* r = &routes[route];
  tvServeCall c;
  memset(&c, 0, sizeof c);
  c.s = s;
  c.w = w;
  c.req = req;
  c.id = strstr(r->pattern, "{id}") ? id : NULL;
  c.name = strstr(r->pattern, "{name}") ? name : NULL;
  if (r->body && tv_serve_json_parse(req->body, req->body_len, s->cfg.max_depth, &c.body, &e)) {
    error_body(resp, &e);
    return;
  }
  json_t* out = NULL;
  int status = r->handler(&c, &out, &e);
  json_decref(c.body);
  if (status < 0) {
    json_decref(out);
    free(c.raw);
    error_body(resp, &e);
    return;
  }
  resp->status = status;
  if (c.raw) {
    resp->body = c.raw;
    resp->body_len = c.raw_len;
    resp->content_type = c.raw_type ? c.raw_type : "application/octet-stream";
    json_decref(out);
    return;
  }
  resp->content_type = "application/json";
  resp->body = out ? tv_serve_dump(out, &resp->body_len) : NULL;
  json_decref(out);
  if (out && !resp->body) tv_server_error(resp, 507, NULL, "out of memory writing the answer");
}
