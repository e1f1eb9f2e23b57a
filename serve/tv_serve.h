/* tv_serve.h: the contact engine as a service: terrains, wheels, soil sessions, contact
 * batches and jobs behind an HTTP/JSON API (README, "terravol serve").
 *
 * CONVENTIONS
 *   - The server core (tvServer) knows no HTTP library: a transport hands it a tvServeRequest
 *     and sends back the tvServeResponse it fills. serve_http.c is the libmicrohttpd transport;
 *     the fuzz target and tests call tv_server_handle directly.
 *   - Thread-safe: any number of threads may call tv_server_handle at once, each with its own
 *     tvServeWorker (the contact and force scratch of one thread). Queries on one terrain run
 *     in parallel; commits to one soil session are serialised.
 *   - Units and frames as in the library: SI, world frame z up, wrenches in the ISO 8855 wheel
 *     frame. Doubles are printed with 17 significant digits, so they read back bit for bit.
 *   - Ownership: tv_server_destroy accepts NULL; response bodies belong to the response until
 *     tv_serve_response_clear (or until a transport hands them on).
 */
#ifndef TV_SERVE_H
#define TV_SERVE_H

#include <stddef.h>
#include <stdint.h>

#include "tv_terrain.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct tvServeConfig {
  const char* data_dir; /* the folder clients may name files in; NULL: no files */
  const char* jobs_dir; /* job outputs; NULL: DATA/jobs (no jobs when there is no data dir) */
  const char* token;    /* bearer token every request must carry; NULL or "": none */
  size_t max_body;      /* bytes of a request body (the transport enforces it) */
  int max_batch;        /* wheel states in one contact or commit request */
  int max_depth;        /* nesting of a request's JSON */
  int64_t max_cells;    /* cells of one terrain (each costs about 30 bytes with its soil) */
  int64_t max_window;   /* cells of one height window */
  int max_terrains, max_wheels, max_sessions, max_jobs;
  double session_idle;     /* s: a session unused this long is closed (default, and the cap) */
  int job_threads;         /* threads running jobs, >= 1 */
  /* How a simulation scenario's terrain spec ("flat:size=60x5,cell=0.05") becomes a terrain:
   * the command line's parser lives in tools, so `terravol serve` passes it here. NULL: such
   * scenarios are refused (501). */
  tvTerrain* (*terrain_spec)(const char* spec, tvError* err);
} tvServeConfig;

/* Defaults: no data dir, no token, 8 MiB bodies, 1024 states, depth 32, 2^24 cells,
 * 2^20 window cells, 64 terrains, 256 wheels, 64 sessions, 64 jobs, 600 s idle, 1 job thread. */
tvServeConfig tv_serve_config_default(void);

typedef struct tvServer tvServer;

/* A server with cfg (copied). NULL with err filled when the data or jobs folder is unusable
 * or a limit is out of range. */
tvServer* tv_server_create(const tvServeConfig* cfg, tvError* err);

/* Cancel queued and running jobs (each stops at its next unit of work, its files whole),
 * wait for them, free everything. Callers must have finished every tv_server_handle. */
void tv_server_destroy(tvServer* s);

const tvServeConfig* tv_server_config(const tvServer* s);

/* Per-thread working memory of requests (contact and force scratch). */
typedef struct tvServeWorker tvServeWorker;
tvServeWorker* tv_serve_worker_create(void);
void tv_serve_worker_destroy(tvServeWorker* w);

#define TV_SERVE_MAX_QUERY 16

typedef struct tvServeRequest {
  const char* method;        /* "GET", "POST", "DELETE", ... */
  const char* path;          /* decoded, without the query string: "/v1/terrains/t1/heights" */
  int nquery;                /* query-string arguments (the first TV_SERVE_MAX_QUERY) */
  const char* query_key[TV_SERVE_MAX_QUERY];
  const char* query_value[TV_SERVE_MAX_QUERY]; /* NULL for a key without '=' */
  const char* authorization; /* the Authorization header, or NULL */
  const char* body;          /* may be NULL when body_len is 0; need not end in NUL */
  size_t body_len;
} tvServeRequest;

typedef struct tvServeResponse {
  int status;               /* HTTP status */
  char* body;               /* malloc'd */
  size_t body_len;
  const char* content_type; /* a static string */
  char allow[64];           /* for 405: the methods the path takes, e.g. "GET, DELETE" */
  int route;                /* route index for tv_server_record; -1 when none matched */
} tvServeResponse;

void tv_serve_response_clear(tvServeResponse* r);

/* The route of a request line: its index (>= 0) or -1, and whether it computes (heavy: a
 * transport should run it off its network threads). Used before the body has arrived. */
int tv_server_route(const char* method, const char* path, int* heavy);

/* Route template of an index ("/v1/terrains/{id}"), or "other". */
const char* tv_server_route_name(int route);

/* Answer one request. Never fails: errors become 4xx/5xx responses with a JSON body
 * {"error": {"status": ..., "field": ..., "message": ...}}. */
void tv_server_handle(tvServer* s, tvServeWorker* w, const tvServeRequest* req,
                      tvServeResponse* resp);

/* Fill resp with an error of that status naming field (may be NULL); for transports that
 * refuse a request themselves (body too large, shutting down). */
void tv_server_error(tvServeResponse* resp, int status, const char* field, const char* fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* Count one answered request in the metrics: its route, status and latency (s). */
void tv_server_record(tvServer* s, int route, int status, double seconds);

/* Housekeeping, about once a second: close idle sessions. Returns how many it closed. */
int tv_server_tick(tvServer* s);

/* ---- the HTTP transport (serve_http.c, libmicrohttpd) ---- */

typedef struct tvServeHttpConfig {
  const char* listen;      /* "127.0.0.1:8470", "[::1]:0", "0.0.0.0:8470"; port 0: any free one */
  int io_threads;          /* network threads (libmicrohttpd's pool), >= 1 */
  int workers;             /* threads running heavy requests, >= 1 */
  unsigned timeout;        /* s: a connection idle this long (mid-request too) is closed */
  unsigned max_connections;
  int log;                 /* 1: one line per request on stderr */
} tvServeHttpConfig;

tvServeHttpConfig tv_serve_http_config_default(void);

/* 1 when a listen address is on the loopback interface (127.0.0.0/8 or ::1). */
int tv_serve_is_loopback(const char* listen);

typedef struct tvServeHttp tvServeHttp;

/* Listen and serve s. *port receives the bound port. A non-loopback address is refused unless
 * s has a token. */
tvServeHttp* tv_serve_http_start(tvServer* s, const tvServeHttpConfig* cfg, int* port,
                                 tvError* err);

/* Stop accepting, let the requests in flight finish (up to drain_s seconds, then cut the
 * rest), stop. Returns the number of requests answered over the server's life. Accepts NULL. */
uint64_t tv_serve_http_stop(tvServeHttp* h, double drain_s);

#ifdef __cplusplus
}
#endif

#endif
