/* serve_internal.h: what the server's files share: request errors, JSON field readers, the
 * store of terrains, wheels and sessions, metrics, jobs and the server itself. */
#ifndef TV_SERVE_INTERNAL_H
#define TV_SERVE_INTERNAL_H

#include <jansson.h>
#include <limits.h>
#include <pthread.h>
#include <stdatomic.h>

#include "tv_engine.h"
#include "tv_serve.h"

#ifndef PATH_MAX
#define PATH_MAX 4096
#endif

/* ---- request errors: an HTTP status, the field at fault and a one-line message ---- */

typedef struct tvServeError {
  int status;
  char field[160];
  char msg[TV_ERROR_LEN];
} tvServeError;

/* Fill e and return -1. field may be NULL or "" (the request as a whole). */
int tv_serve_fail(tvServeError* e, int status, const char* field, const char* fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* A library error (tvError) as a request error on field: 400 for invalid input, 404 for
 * files that are not there, 422 for files that cannot be read, 507 for memory. */
int tv_serve_fail_lib(tvServeError* e, const char* field, const tvError* err);

/* ---- JSON (serve_json.c): parsing with limits, typed field readers naming the field ---- */

#define TV_SERVE_PATH_MAX 160

/* Parse a body: at most max_depth levels, numbers finite and in range, then jansson's own
 * checks (syntax, duplicate keys, NUL in strings). A failure names the field it happened in
 * (e.g. states[3].pose.pos[2]). The root must be an object. */
int tv_serve_json_parse(const char* body, size_t len, int max_depth, json_t** out,
                        tvServeError* e);

/* The JSON path of the value at byte `pos` of text (a tolerant scan; for messages). */
void tv_serve_json_path_at(const char* text, size_t len, size_t pos, char* path, size_t n);

/* path.key ("key" at the root) and path[k]. */
void tv_serve_path_key(char* out, size_t n, const char* path, const char* key);
void tv_serve_path_index(char* out, size_t n, const char* path, size_t k);

/* The object at path must have only the listed keys (NULL-terminated). */
int tv_serve_keys(const json_t* obj, const char* path, const char* const* known, tvServeError* e);
/* obj must be an object. */
int tv_serve_want_object(const json_t* v, const char* path, tvServeError* e);

/* Field readers: return 0, or -1 with e naming path.key. A missing optional field takes dflt.
 * Numbers must be finite and within [lo, hi]. */
int tv_serve_num(const json_t* obj, const char* path, const char* key, int required, double dflt,
                 double lo, double hi, double* out, tvServeError* e);
int tv_serve_int(const json_t* obj, const char* path, const char* key, int required, int64_t dflt,
                 int64_t lo, int64_t hi, int64_t* out, tvServeError* e);
int tv_serve_bool(const json_t* obj, const char* path, const char* key, int dflt, int* out,
                  tvServeError* e);
/* A string of 1..maxlen bytes; *out points into obj. */
int tv_serve_str(const json_t* obj, const char* path, const char* key, int required,
                 const char* dflt, size_t maxlen, const char** out, tvServeError* e);
/* An array of exactly n finite numbers within [lo, hi]. */
int tv_serve_vec(const json_t* obj, const char* path, const char* key, int required, int n,
                 const double* dflt, double lo, double hi, double* out, tvServeError* e);

/* A JSON string of text, invalid UTF-8 bytes replaced by '?' (never NULL). */
json_t* tv_serve_string(const char* text);
/* A JSON number for a double: null when not finite (jansson refuses those). */
json_t* tv_serve_real(double v);
json_t* tv_serve_reals(const double* v, int n);
/* Dump compactly with 17 significant digits; malloc'd. */
char* tv_serve_dump(const json_t* j, size_t* len);

/* A name clients choose for an object: 1..63 of [A-Za-z0-9_.-], not starting with '.'. */
#define TV_SERVE_ID_MAX 63
int tv_serve_valid_id(const char* id);

/* ---- files clients name (serve_paths.c) ---- */

/* Resolve name (relative, no "..", no empty parts) inside the data folder root (a realpath);
 * symbolic links are followed, and where they lead must still be inside root. out receives
 * the resolved path of an existing regular file. */
int tv_serve_resolve(const char* root, const char* name, const char* field, char* out, size_t n,
                     tvServeError* e);

/* ---- the store: terrains, wheels and soil sessions by id, reference counted ---- */

typedef enum tvServeKind {
  TV_SERVE_TERRAIN = 0,
  TV_SERVE_WHEEL = 1,
  TV_SERVE_SESSION = 2,
  TV_SERVE_KINDS = 3,
} tvServeKind;

/* A session: its own copy of a terrain's soil; queries share the lock, commits take it
 * alone. */
typedef struct tvServeSession {
  tvTerrain* t;
  tvSoilTable tab;
  char terrain_id[TV_SERVE_ID_MAX + 1];
  json_t* soil; /* the soil as given, for inspection */
  pthread_rwlock_t lock;
  atomic_uint_fast64_t commits;
} tvServeSession;

typedef struct tvServeEntry {
  tvServeKind kind;
  char id[TV_SERVE_ID_MAX + 1];
  int refs;         /* one while listed, one per request using it */
  double created;   /* tv_now() */
  double last_used; /* sessions: for expiry */
  double idle;      /* sessions: seconds unused before expiry */
  void* obj;        /* tvTerrain*, tvWheel* or tvServeSession* */
  json_t* info;     /* a description fixed at creation (source, parameters) */
  struct tvServeEntry* next;
} tvServeEntry;

typedef struct tvServeStore {
  pthread_mutex_t mu;
  tvServeEntry* head[TV_SERVE_KINDS];
  int count[TV_SERVE_KINDS];
  int max[TV_SERVE_KINDS];
  uint64_t serial[TV_SERVE_KINDS];
} tvServeStore;

int tv_serve_store_init(tvServeStore* st, const tvServeConfig* cfg);
void tv_serve_store_free(tvServeStore* st);
/* Add obj under id (NULL: a generated one; sessions always get a random one). On success the
 * store owns obj and info, and id_out receives the id; on failure (409 taken, 503 full) the
 * caller keeps them. */
int tv_serve_store_add(tvServeStore* st, tvServeKind kind, const char* id, void* obj,
                       json_t* info, double idle, char* id_out, tvServeError* e);
/* The entry of id with a reference for the caller, or NULL (404 in e, naming field). */
tvServeEntry* tv_serve_store_get(tvServeStore* st, tvServeKind kind, const char* id,
                                 const char* field, tvServeError* e);
void tv_serve_store_put(tvServeStore* st, tvServeEntry* en);
/* Unlist id (freed once its last user is done); -1 when absent. */
int tv_serve_store_remove(tvServeStore* st, tvServeKind kind, const char* id);
/* A JSON array describing every entry of kind. */
json_t* tv_serve_store_list(tvServeStore* st, tvServeKind kind);
json_t* tv_serve_describe(const tvServeEntry* en, double now);
/* Close sessions idle past their time; returns how many. */
int tv_serve_store_expire(tvServeStore* st, double now);
int tv_serve_store_count(tvServeStore* st, tvServeKind kind);

/* ---- metrics (serve_metrics.c) ---- */

#define TV_SERVE_ROUTES 25   /* routes of serve_api.c, plus one for unmatched requests */
#define TV_SERVE_STATUSES 20 /* the statuses counted one by one, plus "other" */
#define TV_SERVE_BUCKETS 16  /* latency histogram bounds, plus +Inf */

typedef struct tvServeMetrics {
  atomic_uint_fast64_t requests[TV_SERVE_ROUTES][TV_SERVE_STATUSES + 1];
  atomic_uint_fast64_t latency[TV_SERVE_BUCKETS + 1]; /* per bucket (not cumulative) */
  atomic_uint_fast64_t latency_ns_sum;
  atomic_uint_fast64_t queries, columns_visited, columns_in_contact, commits, jobs_run;
} tvServeMetrics;

void tv_serve_metrics_init(tvServeMetrics* m);
void tv_serve_metrics_record(tvServeMetrics* m, int route, int status, double seconds);
/* The Prometheus text exposition; malloc'd. */
char* tv_serve_metrics_text(tvServer* s, size_t* len);

/* ---- jobs (serve_jobs.c): a registry of long runs with progress and output files ---- */

typedef struct tvServeJob tvServeJob;

/* What a job kind provides. prepare checks the parameters at submission (so a bad job is
 * refused with 400, not failed later) and keeps what run needs; run does the work, calling
 * tv_serve_job_progress between units and stopping early when it returns nonzero (cancelled);
 * release frees what prepare kept. */
typedef struct tvServeJobKind {
  const char* name;
  const char* about;
  int (*prepare)(tvServer* s, const json_t* params, void** spec, tvServeError* e);
  int (*run)(tvServeJob* job, void* spec, tvError* err);
  void (*release)(tvServer* s, void* spec);
} tvServeJobKind;

/* The job kinds this build has, NULL-terminated (serve_jobs.c): "sim" (serve_job_sim.c) and
 * "wheel" (serve_job_wheel.c). */
extern const tvServeJobKind* const tv_serve_job_kinds[];
extern const tvServeJobKind tv_serve_job_sim, tv_serve_job_wheel;

/* For job runs: report progress (done of total units, a short note); returns 1 when the job
 * has been cancelled (stop soon; files already committed stay). */
int tv_serve_job_progress(tvServeJob* job, double done, double total, const char* note);
/* 1 once the job has been cancelled. */
int tv_serve_job_cancelled(tvServeJob* job);
/* Open an output file of the job (a plain name: [A-Za-z0-9_.-]); written to a temporary file
 * and renamed into place by tv_serve_job_file_commit, so no reader sees it half-written. */
FILE* tv_serve_job_file_begin(tvServeJob* job, const char* name, tvError* err);
int tv_serve_job_file_commit(tvServeJob* job, FILE* f, tvError* err);
/* For writers that rename into place themselves (tv_terrain_save): the path of output `name`,
 * and, once it is whole, its listing among the job's files. */
int tv_serve_job_file_path(tvServeJob* job, const char* name, char* path, size_t n, tvError* err);
void tv_serve_job_file_add(tvServeJob* job, const char* name);
/* Set the summary the job's status shows (the job takes the reference). */
void tv_serve_job_summary(tvServeJob* job, json_t* summary);
tvServer* tv_serve_job_server(tvServeJob* job);

typedef struct tvServeJobs tvServeJobs;
tvServeJobs* tv_serve_jobs_create(tvServer* s, const char* dir, int threads, int max_jobs,
                                  tvError* err);
void tv_serve_jobs_destroy(tvServeJobs* j);
int tv_serve_jobs_count(tvServeJobs* j);

/* ---- worker threads for heavy requests (serve_pool.c) ---- */

/* A fixed set of threads, each with its own tvServeWorker, running submitted tasks in order. */
typedef struct tvServePool tvServePool;
typedef void (*tvServeTask)(tvServeWorker* w, void* arg);
tvServePool* tv_serve_pool_create(int threads, tvError* err);
/* Queue fn(worker, arg); 0, or -1 when memory is short (fn is then not run). */
int tv_serve_pool_submit(tvServePool* p, tvServeTask fn, void* arg);
/* Run what is queued, then stop the threads. Accepts NULL. */
void tv_serve_pool_destroy(tvServePool* p);

/* ---- the server ---- */

struct tvServer {
  tvServeConfig cfg;
  char data_real[PATH_MAX]; /* realpath of the data folder, "" when none */
  char jobs_real[PATH_MAX]; /* "" when jobs are off */
  char* token;              /* NULL when none */
  size_t token_len;
  double started;
  tvServeStore store;
  tvServeMetrics metrics;
  tvServeJobs* jobs;
};

struct tvServeWorker {
  tvContactScratch* cs;
  tvForceScratch* fs;
};

/* One request as the handlers see it. */
typedef struct tvServeCall {
  tvServer* s;
  tvServeWorker* w;
  const tvServeRequest* req;
  const char* id;   /* the {id} of the route, or NULL */
  const char* name; /* the {name} of the route, or NULL */
  json_t* body;     /* the parsed body for POST routes */
  /* a handler answering other than JSON sets these (malloc'd body) */
  char* raw;
  size_t raw_len;
  const char* raw_type;
} tvServeCall;

/* A handler returns the HTTP status of success with *out set (or raw set), or -1 with e. */
typedef int (*tvServeHandler)(tvServeCall* c, json_t** out, tvServeError* e);

/* The query argument key, or NULL. */
const char* tv_serve_query(const tvServeRequest* r, const char* key);

/* The soil of a request: a built-in name, an object of tvSoilParams fields, or an array of
 * those (the table, by soil id). NULL v gives dry_sand. */
int tv_serve_soil_table(const json_t* v, const char* path, tvSoilTable* tab, tvServeError* e);

/* handlers by file */
int tv_serve_h_terrains_list(tvServeCall* c, json_t** out, tvServeError* e);
int tv_serve_h_terrain_create(tvServeCall* c, json_t** out, tvServeError* e);
int tv_serve_h_terrain_get(tvServeCall* c, json_t** out, tvServeError* e);
int tv_serve_h_terrain_heights(tvServeCall* c, json_t** out, tvServeError* e);
int tv_serve_h_terrain_delete(tvServeCall* c, json_t** out, tvServeError* e);
int tv_serve_h_wheels_list(tvServeCall* c, json_t** out, tvServeError* e);
int tv_serve_h_wheel_create(tvServeCall* c, json_t** out, tvServeError* e);
int tv_serve_h_wheel_get(tvServeCall* c, json_t** out, tvServeError* e);
int tv_serve_h_wheel_delete(tvServeCall* c, json_t** out, tvServeError* e);
int tv_serve_h_contact(tvServeCall* c, json_t** out, tvServeError* e);
int tv_serve_h_sessions_list(tvServeCall* c, json_t** out, tvServeError* e);
int tv_serve_h_session_open(tvServeCall* c, json_t** out, tvServeError* e);
int tv_serve_h_session_get(tvServeCall* c, json_t** out, tvServeError* e);
int tv_serve_h_session_close(tvServeCall* c, json_t** out, tvServeError* e);
int tv_serve_h_session_commit(tvServeCall* c, json_t** out, tvServeError* e);
int tv_serve_h_session_heights(tvServeCall* c, json_t** out, tvServeError* e);
int tv_serve_h_jobs_list(tvServeCall* c, json_t** out, tvServeError* e);
int tv_serve_h_job_submit(tvServeCall* c, json_t** out, tvServeError* e);
int tv_serve_h_job_get(tvServeCall* c, json_t** out, tvServeError* e);
int tv_serve_h_job_delete(tvServeCall* c, json_t** out, tvServeError* e);
int tv_serve_h_job_file(tvServeCall* c, json_t** out, tvServeError* e);

/* A height window of terrain t from the query (i0, j0, ni, nj), as JSON. */
int tv_serve_heights_json(const tvTerrain* t, const tvServeCall* c, json_t** out,
                          tvServeError* e);
/* Terrain description: grid, bounds, layers, metadata. */
json_t* tv_serve_terrain_json(const tvTerrain* t);

/* A terrain file inside the data folder (path already resolved), read by the terrain module's
 * loader. The one place terrain files enter the server. */
tvTerrain* tv_serve_load_terrain_file(const char* path, tvError* err);

#endif
