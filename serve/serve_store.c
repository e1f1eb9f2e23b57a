/* serve_store.c: terrains, wheels and soil sessions by id. One mutex guards the lists and the
 * counts, held only to find, add or unlist an entry: the work on an entry is done outside it,
 * under a reference, so queries on one terrain run in parallel and a delete frees the object
 * only when its last user is done. */
#define _DEFAULT_SOURCE
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/random.h>
#include <unistd.h>

#include "serve_internal.h"

static const char* const kind_name[TV_SERVE_KINDS] = {"terrain", "wheel", "session"};

int tv_serve_store_init(tvServeStore* st, const tvServeConfig* cfg) {
  memset(st, 0, sizeof *st);
  st->max[TV_SERVE_TERRAIN] = cfg->max_terrains;
  st->max[TV_SERVE_WHEEL] = cfg->max_wheels;
  st->max[TV_SERVE_SESSION] = cfg->max_sessions;
  return pthread_mutex_init(&st->mu, NULL) == 0 ? 0 : -1;
}

static void destroy_obj(tvServeEntry* en) {
  switch (en->kind) {
    case TV_SERVE_TERRAIN: tv_terrain_destroy(en->obj); break;
    case TV_SERVE_WHEEL: tv_wheel_destroy(en->obj); break;
    case TV_SERVE_SESSION: {
      tvServeSession* ss = en->obj;
      if (ss) {
        tv_terrain_destroy(ss->t);
        json_decref(ss->soil);
        pthread_rwlock_destroy(&ss->lock);
        free(ss);
      }
      break;
    }
    default: break;
  }
  json_decref(en->info);
  free(en);
}

void tv_serve_store_free(tvServeStore* st) {
  for (int k = 0; k < TV_SERVE_KINDS; k++) {
    tvServeEntry* en = st->head[k];
    while (en) {
      tvServeEntry* nx = en->next;
      destroy_obj(en);
      en = nx;
    }
    st->head[k] = NULL;
  }
  pthread_mutex_destroy(&st->mu);
}

static tvServeEntry* find(tvServeStore* st, tvServeKind kind, const char* id) {
  for (tvServeEntry* en = st->head[kind]; en; en = en->next)
    if (strcmp(en->id, id) == 0) return en;
  return NULL;
}

/* 128 random bits as hex: session ids are capabilities, so they must not be guessable */
static void random_id(char* out, size_t n) {
  unsigned char b[16];
  ssize_t got = getrandom(b, sizeof b, 0);
  if (got != (ssize_t)sizeof b) {
    int fd = open("/dev/urandom", O_RDONLY | O_CLOEXEC);
    got = fd >= 0 ? read(fd, b, sizeof b) : -1;
    if (fd >= 0) close(fd);
    if (got != (ssize_t)sizeof b) {
      // no entropy source: still unique, though guessable
      uint64_t t = (uint64_t)(tv_now() * 1e9);
      memcpy(b, &t, sizeof t);
      memcpy(b + 8, &out, sizeof(void*) < 8 ? sizeof(void*) : 8);
    }
  }
  size_t k = 0;
  k += (size_t)snprintf(out, n, "s-");
  for (int q = 0; q < 16 && k + 2 < n; q++) k += (size_t)snprintf(out + k, n - k, "%02x", b[q]);
}

int tv_serve_store_add(tvServeStore* st, tvServeKind kind, const char* id, void* obj,
                       json_t* info, double idle, char* id_out, tvServeError* e) {
  if (id && !tv_serve_valid_id(id))
    return tv_serve_fail(e, 400, "id", "id: '%.64s', expected 1 to %d of A-Z a-z 0-9 _ . - (not "
                         "starting with '.')", id, TV_SERVE_ID_MAX);
  tvServeEntry* en = calloc(1, sizeof *en);
  if (!en) return tv_serve_fail(e, 507, NULL, "out of memory");
  en->kind = kind;
  en->obj = obj;
  en->info = info;
  en->idle = idle;
  en->refs = 1;
  en->created = en->last_used = tv_now();
  pthread_mutex_lock(&st->mu);
  if (st->count[kind] >= st->max[kind]) {
    pthread_mutex_unlock(&st->mu);
    free(en);
    return tv_serve_fail(e, 503, NULL, "%ss: %d held, the server's limit; delete one first",
                         kind_name[kind], st->max[kind]);
  }
  if (kind == TV_SERVE_SESSION) {
    do random_id(en->id, sizeof en->id);
    while (find(st, kind, en->id));
  } else if (id) {
    if (find(st, kind, id)) {
      pthread_mutex_unlock(&st->mu);
      free(en);
      return tv_serve_fail(e, 409, "id", "id: %s '%s' exists; delete it first or choose another id",
                           kind_name[kind], id);
    }
    snprintf(en->id, sizeof en->id, "%s", id);
  } else {
    do snprintf(en->id, sizeof en->id, "%s-%llu", kind_name[kind],
                (unsigned long long)++st->serial[kind]);
    while (find(st, kind, en->id));
  }
  en->next = st->head[kind];
  st->head[kind] = en;
  st->count[kind]++;
  snprintf(id_out, TV_SERVE_ID_MAX + 1, "%s", en->id);
  pthread_mutex_unlock(&st->mu);
  return 0;
}

tvServeEntry* tv_serve_store_get(tvServeStore* st, tvServeKind kind, const char* id,
                                 const char* field, tvServeError* e) {
  pthread_mutex_lock(&st->mu);
  tvServeEntry* en = find(st, kind, id);
  if (en) {
    en->refs++;
    en->last_used = tv_now();
  }
  pthread_mutex_unlock(&st->mu);
  if (!en)
    tv_serve_fail(e, 404, field, "%s: no %s '%.64s'%s", field, kind_name[kind], id,
                  kind == TV_SERVE_SESSION ? " (closed, expired or never opened)" : "");
  return en;
}

void tv_serve_store_put(tvServeStore* st, tvServeEntry* en) {
  if (!en) return;
  pthread_mutex_lock(&st->mu);
  int last = --en->refs == 0;
  if (en->kind == TV_SERVE_SESSION) en->last_used = tv_now();
  pthread_mutex_unlock(&st->mu);
  if (last) destroy_obj(en);
}

/* unlink en (mutex held); returns 1 when the caller must destroy it */
static int unlist(tvServeStore* st, tvServeEntry* en) {
  tvServeEntry** pp = &st->head[en->kind];
  while (*pp && *pp != en) pp = &(*pp)->next;
  if (*pp) *pp = en->next;
  st->count[en->kind]--;
  return --en->refs == 0;
}

int tv_serve_store_remove(tvServeStore* st, tvServeKind kind, const char* id) {
  pthread_mutex_lock(&st->mu);
  tvServeEntry* en = find(st, kind, id);
  int last = en ? unlist(st, en) : 0;
  pthread_mutex_unlock(&st->mu);
  if (!en) return -1;
  if (last) destroy_obj(en);
  return 0;
}

json_t* tv_serve_describe(const tvServeEntry* en, double now) {
  json_t* o = json_object();
  json_object_set_new(o, "id", json_string(en->id));
  if (en->info) json_object_update(o, en->info);
  json_object_set_new(o, "age_s", json_real(now - en->created));
  if (en->kind == TV_SERVE_SESSION) {
    const tvServeSession* ss = en->obj;
    json_object_set_new(o, "terrain", json_string(ss->terrain_id));
    json_object_set_new(o, "commits", json_integer((json_int_t)atomic_load(&ss->commits)));
    json_object_set_new(o, "idle_timeout_s", json_real(en->idle));
    double left = en->idle - (now - en->last_used);
    json_object_set_new(o, "expires_in_s", json_real(left > 0 ? left : 0));
  }
  return o;
}

json_t* tv_serve_store_list(tvServeStore* st, tvServeKind kind) {
  json_t* a = json_array();
  double now = tv_now();
  pthread_mutex_lock(&st->mu);
  for (tvServeEntry* en = st->head[kind]; en; en = en->next)
    json_array_append_new(a, tv_serve_describe(en, now));
  pthread_mutex_unlock(&st->mu);
  return a;
}

int tv_serve_store_expire(tvServeStore* st, double now) {
  tvServeEntry* dead = NULL;
  int n = 0;
  pthread_mutex_lock(&st->mu);
  tvServeEntry* en = st->head[TV_SERVE_SESSION];
  while (en) {
    tvServeEntry* nx = en->next;
    // a session in use is not idle, however long its request takes
    if (en->refs == 1 && now - en->last_used > en->idle) {
      unlist(st, en);
      en->next = dead;
      dead = en;
      n++;
    }
    en = nx;
  }
  pthread_mutex_unlock(&st->mu);
  while (dead) {
    tvServeEntry* nx = dead->next;
    destroy_obj(dead);
    dead = nx;
  }
  return n;
}

int tv_serve_store_count(tvServeStore* st, tvServeKind kind) {
  pthread_mutex_lock(&st->mu);
  int n = st->count[kind];
  pthread_mutex_unlock(&st->mu);
  return n;
}
