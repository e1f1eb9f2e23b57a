/* client_http.c: the C client of `terravol serve`: libcurl for the transport (one easy handle
 * per client, so its connection is kept alive between requests) and jansson for the bodies,
 * numbers written with 17 significant digits so that they read back exactly. */
#include <curl/curl.h>
#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tv_client.h"

struct tvClient {
  CURL* curl;
  struct curl_slist* headers;
  char* base;
  long timeout_ms;
  char* buf; /* the answer being received */
  size_t len, cap;
  int overflow;
};

tvClient* tv_client_create(const char* base_url, const char* token, tvError* err) {
  if (!base_url || strncmp(base_url, "http://", 7) != 0) {
    tv_error_set(err, TV_ERR_INVALID, "client: url '%s', expected http://HOST:PORT",
                 base_url ? base_url : "");
    return NULL;
  }
  tvClient* c = calloc(1, sizeof *c);
  if (!c) {
    tv_error_set(err, TV_ERR_NOMEM, "client: out of memory");
    return NULL;
  }
  c->curl = curl_easy_init();
  size_t bl = strlen(base_url);
  c->base = malloc(bl + 1);
  if (!c->curl || !c->base) {
    tv_client_destroy(c);
    tv_error_set(err, TV_ERR_NOMEM, "client: cannot start libcurl");
    return NULL;
  }
  memcpy(c->base, base_url, bl + 1);
  while (bl > 7 && c->base[bl - 1] == '/') c->base[--bl] = 0;
  c->timeout_ms = 60000;
  c->headers = curl_slist_append(NULL, "Content-Type: application/json");
  // no "Expect: 100-continue" round trip before larger bodies
  c->headers = curl_slist_append(c->headers, "Expect:");
  if (token && *token) {
    size_t n = strlen(token) + 32;
    char* h = malloc(n);
    if (h) {
      snprintf(h, n, "Authorization: Bearer %s", token);
      c->headers = curl_slist_append(c->headers, h);
      memset(h, 0, n);
      free(h);
    }
  }
  return c;
}

void tv_client_destroy(tvClient* c) {
  if (!c) return;
  if (c->curl) curl_easy_cleanup(c->curl);
  curl_slist_free_all(c->headers);
  free(c->base);
  free(c->buf);
  free(c);
}

void tv_client_set_timeout(tvClient* c, double seconds) {
  c->timeout_ms = seconds > 0 ? (long)(seconds * 1000.0) : 0;
}

static size_t on_data(char* p, size_t size, size_t nmemb, void* arg) {
  tvClient* c = arg;
  size_t n = size * nmemb;
  if (c->len + n + 1 > c->cap) {
    size_t cap = c->cap ? c->cap : 16384;
    while (cap < c->len + n + 1) cap *= 2;
    char* b = realloc(c->buf, cap);
    if (!b) {
      c->overflow = 1;
      return 0;
    }
    c->buf = b;
    c->cap = cap;
  }
  memcpy(c->buf + c->len, p, n);
  c->len += n;
  c->buf[c->len] = 0;
  return n;
}

int tv_client_request(tvClient* c, const char* method, const char* path, const char* body,
                      long* status, char** answer, tvError* err) {
  if (answer) *answer = NULL;
  *status = 0;
  size_t ul = strlen(c->base) + strlen(path) + 1;
  char* url = malloc(ul);
  if (!url) return tv_error_set(err, TV_ERR_NOMEM, "client: out of memory");
  snprintf(url, ul, "%s%s", c->base, path);
  CURL* h = c->curl;
  curl_easy_reset(h);
  curl_easy_setopt(h, CURLOPT_URL, url);
  curl_easy_setopt(h, CURLOPT_HTTPHEADER, c->headers);
  curl_easy_setopt(h, CURLOPT_NOSIGNAL, 1L);
  curl_easy_setopt(h, CURLOPT_TIMEOUT_MS, c->timeout_ms);
  curl_easy_setopt(h, CURLOPT_WRITEFUNCTION, on_data);
  curl_easy_setopt(h, CURLOPT_WRITEDATA, c);
  curl_easy_setopt(h, CURLOPT_TCP_NODELAY, 1L);
  if (strcmp(method, "GET") != 0) curl_easy_setopt(h, CURLOPT_CUSTOMREQUEST, method);
  if (body) {
    curl_easy_setopt(h, CURLOPT_POSTFIELDS, body);
    curl_easy_setopt(h, CURLOPT_POSTFIELDSIZE_LARGE, (curl_off_t)strlen(body));
  }
  c->len = 0;
  c->overflow = 0;
  if (c->buf) c->buf[0] = 0;
  CURLcode rc = curl_easy_perform(h);
  free(url);
  if (rc != CURLE_OK)
    return tv_error_set(err, c->overflow ? TV_ERR_NOMEM : TV_ERR_IO, "client: %s %s: %s", method,
                        path, curl_easy_strerror(rc));
  curl_easy_getinfo(h, CURLINFO_RESPONSE_CODE, status);
  if (answer) {
    *answer = malloc(c->len + 1);
    if (!*answer) return tv_error_set(err, TV_ERR_NOMEM, "client: out of memory");
    if (c->len) memcpy(*answer, c->buf, c->len);
    (*answer)[c->len] = 0;
  }
  return TV_OK;
}

/* the answer as JSON; an error status becomes TV_ERR_INVALID with the server's message */
static json_t* call_json(tvClient* c, const char* method, const char* path, const char* body,
                         long ok_lo, long ok_hi, tvError* err) {
  long status;
  char* ans = NULL;
  if (tv_client_request(c, method, path, body, &status, &ans, err) != TV_OK) return NULL;
  json_error_t je;
  json_t* j = json_loads(ans, 0, &je);
  if (status < ok_lo || status > ok_hi) {
    json_t* e = j ? json_object_get(j, "error") : NULL;
    const char* msg = e ? json_string_value(json_object_get(e, "message")) : NULL;
    tv_error_set(err, TV_ERR_INVALID, "%s %s: HTTP %ld: %s", method, path, status,
                 msg ? msg : (ans && *ans ? ans : "no message"));
    json_decref(j);
    free(ans);
    return NULL;
  }
  if (!j) tv_error_set(err, TV_ERR_FORMAT, "%s %s: answer is not JSON: %s", method, path, je.text);
  free(ans);
  return j;
}

int tv_client_create_object(tvClient* c, const char* path, const char* body, char* id, size_t n,
                            tvError* err) {
  json_t* j = call_json(c, "POST", path, body, 200, 299, err);
  if (!j) return err ? err->code : TV_ERR_INVALID;
  const char* s = json_string_value(json_object_get(j, "id"));
  int rc = TV_OK;
  if (!s) rc = tv_error_set(err, TV_ERR_FORMAT, "POST %s: answer has no id", path);
  else if (id) snprintf(id, n, "%s", s);
  json_decref(j);
  return rc;
}

int tv_client_delete(tvClient* c, const char* path, tvError* err) {
  json_t* j = call_json(c, "DELETE", path, NULL, 200, 200, err);
  if (!j) return err ? err->code : TV_ERR_INVALID;
  json_decref(j);
  return TV_OK;
}

/* ---- typed batches ---- */

static json_t* reals(const double* v, int n) {
  json_t* a = json_array();
  for (int k = 0; k < n; k++) json_array_append_new(a, json_real(v[k]));
  return a;
}

/* the server's names of the force models (tv_force_model_name), kept here so that the client
 * needs the library's headers but not its code */
static const char* model_name(tvForceModel m) {
  switch (m) {
    case TV_FORCE_VOLUMETRIC: return "volumetric";
    case TV_FORCE_DISTRIBUTED: return "distributed";
    default: return "hypervolume";
  }
}

static char* batch_body(const tvClientBatch* b, int commit, double dt, int bulldozing,
                        tvError* err) {
  json_t* o = json_object();
  if (!commit) {
    if (b->terrain) json_object_set_new(o, "terrain", json_string(b->terrain));
    if (b->session) json_object_set_new(o, "session", json_string(b->session));
    if (b->soil) {
      json_error_t je;
      json_t* s = json_loads(b->soil, JSON_DECODE_ANY, &je);
      if (!s) {
        json_decref(o);
        tv_error_set(err, TV_ERR_INVALID, "client: soil is not JSON: %s", je.text);
        return NULL;
      }
      json_object_set_new(o, "soil", s);
    }
  } else {
    json_object_set_new(o, "dt", json_real(dt));
    json_object_set_new(o, "bulldozing", json_boolean(bulldozing));
  }
  if (b->force) {
    json_t* f = json_object();
    json_object_set_new(f, "model", json_string(model_name(b->force->model)));
    json_object_set_new(f, "kv", json_real(b->force->kv));
    json_object_set_new(f, "cv", json_real(b->force->cv));
    json_object_set_new(f, "a_lat", json_real(b->force->a_lat));
    json_object_set_new(f, "b_lat", json_real(b->force->b_lat));
    json_object_set_new(f, "radius", json_real(b->force->radius));
    json_object_set_new(f, "v_eps", json_real(b->force->v_eps));
    json_object_set_new(o, "force", f);
  }
  if (b->exponent >= 0) json_object_set_new(o, "exponent", json_real(b->exponent));
  json_t* st = json_array();
  for (int k = 0; k < b->n; k++) {
    const tvClientState* s = &b->states[k];
    // JSON has no NaN: say which state, rather than send an array the server cannot read
    if (!s->wheel || !tv_all_finite(s->pose.pos, 3) || !tv_all_finite(s->pose.quat, 4) ||
        !tv_all_finite(s->motion.vel, 3) || !tv_all_finite(s->motion.omega, 3)) {
      json_decref(st);
      json_decref(o);
      tv_error_set(err, TV_ERR_INVALID, "client: states[%d]: %s", k,
                   s->wheel ? "a pose or motion value is not finite" : "no wheel id");
      return NULL;
    }
    json_t* e = json_object();
    json_object_set_new(e, "wheel", json_string(s->wheel));
    json_t* p = json_object();
    json_object_set_new(p, "pos", reals(s->pose.pos, 3));
    json_object_set_new(p, "quat", reals(s->pose.quat, 4));
    json_object_set_new(e, "pose", p);
    json_object_set_new(e, "vel", reals(s->motion.vel, 3));
    json_object_set_new(e, "omega", reals(s->motion.omega, 3));
    json_array_append_new(st, e);
  }
  json_object_set_new(o, "states", st);
  char* text = json_dumps(o, JSON_COMPACT | JSON_REAL_PRECISION(17));
  json_decref(o);
  if (!text) tv_error_set(err, TV_ERR_INVALID, "client: cannot write the batch (a non-finite number?)");
  return text;
}

static double num(const json_t* o, const char* key) {
  const json_t* v = json_object_get(o, key);
  return json_is_number(v) ? json_number_value(v) : NAN;
}

static void nums(const json_t* o, const char* key, double* out, int n) {
  const json_t* a = json_object_get(o, key);
  for (int k = 0; k < n; k++) {
    const json_t* v = json_array_get(a, (size_t)k);
    out[k] = json_is_number(v) ? json_number_value(v) : NAN;
  }
}

static void read_result(const json_t* r, tvClientResult* out) {
  memset(out, 0, sizeof *out);
  tvVolumeMetrics* m = &out->metrics;
  m->volume = num(r, "volume");
  nums(r, "centroid", m->centroid, 3);
  nums(r, "inertia", m->inertia, 9);
  m->area = num(r, "area");
  nums(r, "normal", m->normal, 3);
  m->max_depth = num(r, "max_depth");
  m->exponent = num(r, "exponent");
  m->hypervolume = num(r, "hypervolume");
  nums(r, "hyper_centroid", m->hyper_centroid, 3);
  m->columns_visited = (int64_t)json_integer_value(json_object_get(r, "columns_visited"));
  m->columns_in_contact = (int64_t)json_integer_value(json_object_get(r, "columns_in_contact"));
  m->columns_nodata = (int64_t)json_integer_value(json_object_get(r, "columns_nodata"));
  const json_t* w = json_object_get(r, "wrench");
  tvWrench* x = &out->wrench;
  nums(w, "force", x->force, 3);
  nums(w, "moment", x->moment, 3);
  nums(w, "force_world", x->force_world, 3);
  nums(w, "moment_world", x->moment_world, 3);
  nums(w, "frame", x->frame, 9);
  x->slip = num(w, "slip");
  x->slip_angle = num(w, "slip_angle");
  x->normal = num(w, "normal");
  x->traction = num(w, "traction");
  x->compaction = num(w, "compaction");
  x->lateral = num(w, "lateral");
  x->sinkage = num(w, "sinkage");
  x->length = num(w, "length");
  x->width = num(w, "width");
  x->b = num(w, "b");
  x->area = num(w, "area");
  nums(w, "cop", x->cop, 3);
  nums(w, "cop_normal", x->cop_normal, 3);
  x->stiffness = num(w, "stiffness");
  x->unload_stiffness = num(w, "unload_stiffness");
  x->cohesion_force = num(w, "cohesion_force");
  x->tan_phi = num(w, "tan_phi");
  x->shear_modulus = num(w, "shear_modulus");
  const json_t* b = json_object_get(r, "balance");
  if (b) {
    tvSoilBalance* s = &out->balance;
    s->removed = num(b, "removed");
    s->compacted = num(b, "compacted");
    s->deposited = num(b, "deposited");
    s->transported = num(b, "transported");
    s->plastic_work = num(b, "plastic_work");
    s->shear_work = num(b, "shear_work");
    s->columns = (int64_t)json_integer_value(json_object_get(b, "columns"));
  }
}

static int run_batch(tvClient* c, const char* path, const char* body, int n, tvClientResult* out,
                     long* step, tvError* err) {
  json_t* j = call_json(c, "POST", path, body, 200, 200, err);
  if (!j) return err ? err->code : TV_ERR_INVALID;
  const json_t* res = json_object_get(j, "results");
  int rc = TV_OK;
  if (!json_is_array(res) || json_array_size(res) != (size_t)n)
    rc = tv_error_set(err, TV_ERR_FORMAT, "POST %s: %zu results for %d states", path,
                      json_is_array(res) ? json_array_size(res) : 0, n);
  else
    for (int k = 0; k < n; k++) read_result(json_array_get(res, (size_t)k), &out[k]);
  if (step) *step = (long)json_integer_value(json_object_get(j, "soil_step"));
  json_decref(j);
  return rc;
}

int tv_client_parse_results(const char* answer, int n, tvClientResult* out, tvError* err) {
  json_error_t je;
  json_t* j = json_loads(answer ? answer : "", 0, &je);
  if (!j) return tv_error_set(err, TV_ERR_FORMAT, "client: answer is not JSON: %s", je.text);
  const json_t* res = json_object_get(j, "results");
  int rc = TV_OK;
  if (!json_is_array(res) || json_array_size(res) != (size_t)n)
    rc = tv_error_set(err, TV_ERR_FORMAT, "client: %zu results, expected %d",
                      json_is_array(res) ? json_array_size(res) : 0, n);
  else
    for (int k = 0; k < n; k++) read_result(json_array_get(res, (size_t)k), &out[k]);
  json_decref(j);
  return rc;
}

int tv_client_contact(tvClient* c, const tvClientBatch* b, tvClientResult* out, tvError* err) {
  char* body = batch_body(b, 0, 0, 0, err);
  if (!body) return err ? err->code : TV_ERR_INVALID;
  int rc = run_batch(c, "/v1/contact", body, b->n, out, NULL, err);
  free(body);
  return rc;
}

int tv_client_commit(tvClient* c, const tvClientBatch* b, double dt, int bulldozing,
                     tvClientResult* out, long* step, tvError* err) {
  if (!b->session) return tv_error_set(err, TV_ERR_INVALID, "client: commit needs a session id");
  char* body = batch_body(b, 1, dt, bulldozing, err);
  if (!body) return err ? err->code : TV_ERR_INVALID;
  char path[160];
  snprintf(path, sizeof path, "/v1/sessions/%s/commit", b->session);
  int rc = run_batch(c, path, body, b->n, out, step, err);
  free(body);
  return rc;
}
