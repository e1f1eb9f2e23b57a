/* serve_metrics.c: counters of the server in the Prometheus text format (version 0.0.4).
 * Counters are C11 atomics so that recording a request never takes a lock. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "serve_internal.h"

static const int statuses[TV_SERVE_STATUSES] = {200, 201, 202, 204, 400, 401, 403, 404, 405, 409,
                                                413, 414, 415, 422, 429, 431, 500, 501, 503, 507};

/* upper bounds of the latency buckets, s */
static const double bounds[TV_SERVE_BUCKETS] = {0.0001, 0.00025, 0.0005, 0.001, 0.0025, 0.005,
                                                0.01,   0.025,   0.05,   0.1,   0.25,   0.5,
                                                1.0,    2.5,     5.0,    10.0};

void tv_serve_metrics_init(tvServeMetrics* m) {
  for (int r = 0; r < TV_SERVE_ROUTES; r++)
    for (int k = 0; k <= TV_SERVE_STATUSES; k++) atomic_init(&m->requests[r][k], 0);
  for (int k = 0; k <= TV_SERVE_BUCKETS; k++) atomic_init(&m->latency[k], 0);
  atomic_init(&m->latency_ns_sum, 0);
  atomic_init(&m->queries, 0);
  atomic_init(&m->columns_visited, 0);
  atomic_init(&m->columns_in_contact, 0);
  atomic_init(&m->commits, 0);
  atomic_init(&m->jobs_run, 0);
}

void tv_serve_metrics_record(tvServeMetrics* m, int route, int status, double seconds) {
  // unmatched requests share the last row
  int r = route >= 0 && route < TV_SERVE_ROUTES - 1 ? route : TV_SERVE_ROUTES - 1;
  int k = 0;
  while (k < TV_SERVE_STATUSES && statuses[k] != status) k++;
  atomic_fetch_add(&m->requests[r][k], 1);
  int b = 0;
  while (b < TV_SERVE_BUCKETS && seconds > bounds[b]) b++;
  atomic_fetch_add(&m->latency[b], 1);
  if (seconds > 0) atomic_fetch_add(&m->latency_ns_sum, (uint_fast64_t)(seconds * 1e9));
}

typedef struct Buf {
  char* p;
  size_t n, cap;
  int failed;
} Buf;

static void put(Buf* b, const char* fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

static void put(Buf* b, const char* fmt, ...) {
  if (b->failed) return;
  for (;;) {
    va_list ap;
    va_start(ap, fmt);
    int w = vsnprintf(b->p + b->n, b->cap - b->n, fmt, ap);
    va_end(ap);
    if (w < 0) {
      b->failed = 1;
      return;
    }
    if ((size_t)w < b->cap - b->n) {
      b->n += (size_t)w;
      return;
    }
    size_t cap = 2 * b->cap + (size_t)w;
    char* q = realloc(b->p, cap);
    if (!q) {
      b->failed = 1;
      return;
    }
    b->p = q;
    b->cap = cap;
  }
}

char* tv_serve_metrics_text(tvServer* s, size_t* len) {
  tvServeMetrics* m = &s->metrics;
  Buf b = {malloc(8192), 0, 8192, 0};
  if (!b.p) return NULL;
  b.p[0] = 0;
  put(&b, "# HELP terravol_requests_total Requests answered, by route and HTTP status.\n"
          "# TYPE terravol_requests_total counter\n");
  for (int r = 0; r < TV_SERVE_ROUTES; r++)
    for (int k = 0; k <= TV_SERVE_STATUSES; k++) {
      uint64_t v = atomic_load(&m->requests[r][k]);
      if (!v) continue;
      char st[16];
      if (k < TV_SERVE_STATUSES) snprintf(st, sizeof st, "%d", statuses[k]);
      else snprintf(st, sizeof st, "other");
      put(&b, "terravol_requests_total{route=\"%s\",status=\"%s\"} %llu\n",
          tv_server_route_name(r < TV_SERVE_ROUTES - 1 ? r : -1), st, (unsigned long long)v);
    }
  put(&b, "# HELP terravol_request_duration_seconds Time from a request's headers to its answer "
          "sent.\n# TYPE terravol_request_duration_seconds histogram\n");
  uint64_t cum = 0;
  for (int k = 0; k <= TV_SERVE_BUCKETS; k++) {
    cum += atomic_load(&m->latency[k]);
    if (k < TV_SERVE_BUCKETS)
      put(&b, "terravol_request_duration_seconds_bucket{le=\"%g\"} %llu\n", bounds[k],
          (unsigned long long)cum);
    else
      put(&b, "terravol_request_duration_seconds_bucket{le=\"+Inf\"} %llu\n", (unsigned long long)cum);
  }
  put(&b, "terravol_request_duration_seconds_sum %.9f\n",
      (double)atomic_load(&m->latency_ns_sum) * 1e-9);
  put(&b, "terravol_request_duration_seconds_count %llu\n", (unsigned long long)cum);
  put(&b, "# HELP terravol_contact_queries_total Wheel states answered (contact query and wrench).\n"
          "# TYPE terravol_contact_queries_total counter\nterravol_contact_queries_total %llu\n",
      (unsigned long long)atomic_load(&m->queries));
  put(&b, "# HELP terravol_contact_columns_total Terrain columns examined by the queries.\n"
          "# TYPE terravol_contact_columns_total counter\nterravol_contact_columns_total %llu\n",
      (unsigned long long)atomic_load(&m->columns_visited));
  put(&b, "# HELP terravol_contact_columns_in_contact_total Columns found penetrated.\n"
          "# TYPE terravol_contact_columns_in_contact_total counter\n"
          "terravol_contact_columns_in_contact_total %llu\n",
      (unsigned long long)atomic_load(&m->columns_in_contact));
  put(&b, "# HELP terravol_session_commits_total Accepted steps applied to soil sessions.\n"
          "# TYPE terravol_session_commits_total counter\nterravol_session_commits_total %llu\n",
      (unsigned long long)atomic_load(&m->commits));
  put(&b, "# HELP terravol_jobs_finished_total Jobs that ran to an end (done, failed or "
          "cancelled).\n# TYPE terravol_jobs_finished_total counter\n"
          "terravol_jobs_finished_total %llu\n",
      (unsigned long long)atomic_load(&m->jobs_run));
  put(&b, "# HELP terravol_objects Objects held, by kind.\n# TYPE terravol_objects gauge\n");
  put(&b, "terravol_objects{kind=\"terrain\"} %d\n", tv_serve_store_count(&s->store, TV_SERVE_TERRAIN));
  put(&b, "terravol_objects{kind=\"wheel\"} %d\n", tv_serve_store_count(&s->store, TV_SERVE_WHEEL));
  put(&b, "terravol_objects{kind=\"session\"} %d\n", tv_serve_store_count(&s->store, TV_SERVE_SESSION));
  put(&b, "terravol_objects{kind=\"job\"} %d\n", s->jobs ? tv_serve_jobs_count(s->jobs) : 0);
  put(&b, "# HELP terravol_uptime_seconds Seconds since the server started.\n"
          "# TYPE terravol_uptime_seconds gauge\nterravol_uptime_seconds %.3f\n",
      tv_now() - s->started);
  if (b.failed) {
    free(b.p);
    return NULL;
  }
  *len = b.n;
  return b.p;
}
