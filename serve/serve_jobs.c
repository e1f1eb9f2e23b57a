/* serve_jobs.c: the job registry. A job is a long run of a registered kind (see
 * tv_serve_job_kinds): submitted with its parameters, checked at once, queued, run by the job
 * threads with progress and cancellation, and leaving a summary and output files in its own
 * folder. Files are written to a temporary name and renamed, so a client (or a crash, or
 * SIGTERM) never sees one half-written. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "serve_internal.h"

typedef enum JobState { QUEUED, RUNNING, DONE, FAILED, CANCELLED } JobState;
static const char* const state_name[] = {"queued", "running", "done", "failed", "cancelled"};

struct tvServeJob {
  char id[32];
  const tvServeJobKind* kind;
  void* spec;
  JobState state;
  double done, total;
  char note[128];
  char message[TV_ERROR_LEN];
  json_t* params;
  json_t* summary;
  json_t* files; /* names committed, in order */
  atomic_int cancel;
  int removed;   /* deleted while running: freed when the run ends */
  double submitted, started, finished;
  char dir[PATH_MAX + 48];
  char tmp[PATH_MAX + 160], target[PATH_MAX + 128], fname[64]; /* the file being written */
  FILE* open;
  tvServeJobs* owner;
  struct tvServeJob* next;
};

struct tvServeJobs {
  tvServer* s;
  pthread_mutex_t mu;
  pthread_cond_t cv;
  tvServeJob* head; /* newest first */
  int count, max, stopping, nthreads;
  pthread_t* threads;
  char dir[PATH_MAX];
  uint64_t serial;
};

tvServer* tv_serve_job_server(tvServeJob* job) { return job->owner->s; }

/* the kinds of this build; a new kind is one more entry (and one file like serve_job_sim.c) */
const tvServeJobKind* const tv_serve_job_kinds[] = {&tv_serve_job_sim, &tv_serve_job_wheel, NULL};

static void job_free(tvServeJobs* js, tvServeJob* j) {
  if (j->open) tv_file_abort(j->open, j->tmp);
  if (j->kind && j->kind->release) j->kind->release(js->s, j->spec);
  json_decref(j->params);
  json_decref(j->summary);
  json_decref(j->files);
  free(j);
}

/* remove a finished job's files and folder */
static void job_remove_files(tvServeJob* j) {
  size_t k;
  json_t* v;
  json_array_foreach(j->files, k, v) {
    char p[PATH_MAX + 128];
    snprintf(p, sizeof p, "%s/%s", j->dir, json_string_value(v));
    unlink(p);
  }
  rmdir(j->dir);
}

static void* runner(void* arg) {
  tvServeJobs* js = arg;
  pthread_mutex_lock(&js->mu);
  for (;;) {
    tvServeJob* pick = NULL;
    for (tvServeJob* j = js->head; j; j = j->next)
      if (j->state == QUEUED) pick = j; /* the oldest queued: the list is newest first */
    if (!pick) {
      if (js->stopping) break;
      pthread_cond_wait(&js->cv, &js->mu);
      continue;
    }
    pick->state = RUNNING;
    pick->started = tv_now();
    pthread_mutex_unlock(&js->mu);
    tvError err;
    tv_error_clear(&err);
    int rc = mkdir(pick->dir, 0777) == 0 || errno == EEXIST
                 ? pick->kind->run(pick, pick->spec, &err)
                 : tv_error_set(&err, TV_ERR_IO, "job folder %s: %s", pick->dir, strerror(errno));
    pthread_mutex_lock(&js->mu);
    if (pick->open) {
      tv_file_abort(pick->open, pick->tmp);
      pick->open = NULL;
    }
    pick->finished = tv_now();
    if (atomic_load(&pick->cancel)) pick->state = CANCELLED;
    else if (rc != TV_OK) pick->state = FAILED;
    else pick->state = DONE;
    if (rc != TV_OK) snprintf(pick->message, sizeof pick->message, "%s", err.msg);
    atomic_fetch_add(&js->s->metrics.jobs_run, 1);
    if (pick->removed) {
      job_remove_files(pick);
      job_free(js, pick);
    }
    pthread_cond_broadcast(&js->cv);
  }
  pthread_mutex_unlock(&js->mu);
  return NULL;
}

tvServeJobs* tv_serve_jobs_create(tvServer* s, const char* dir, int threads, int max_jobs,
                                  tvError* err) {
  tvServeJobs* js = calloc(1, sizeof *js);
  if (!js) {
    tv_error_set(err, TV_ERR_NOMEM, "jobs: out of memory");
    return NULL;
  }
  js->s = s;
  js->max = max_jobs;
  snprintf(js->dir, sizeof js->dir, "%s", dir);
  pthread_mutex_init(&js->mu, NULL);
  pthread_cond_init(&js->cv, NULL);
  js->threads = calloc((size_t)threads, sizeof *js->threads);
  for (int k = 0; js->threads && k < threads; k++) {
    if (pthread_create(&js->threads[k], NULL, runner, js) != 0) break;
    js->nthreads++;
  }
  if (js->nthreads == 0) {
    tv_error_set(err, TV_ERR_NOMEM, "jobs: cannot start a job thread");
    tv_serve_jobs_destroy(js);
    return NULL;
  }
  return js;
}

void tv_serve_jobs_destroy(tvServeJobs* js) {
  if (!js) return;
  pthread_mutex_lock(&js->mu);
  js->stopping = 1;
  // queued jobs never start; running ones stop at their next unit of work
  for (tvServeJob* j = js->head; j; j = j->next) {
    atomic_store(&j->cancel, 1);
    if (j->state == QUEUED) j->state = CANCELLED;
  }
  pthread_cond_broadcast(&js->cv);
  pthread_mutex_unlock(&js->mu);
  for (int k = 0; k < js->nthreads; k++) pthread_join(js->threads[k], NULL);
  tvServeJob* j = js->head;
  while (j) {
    tvServeJob* nx = j->next;
    job_free(js, j);
    j = nx;
  }
  free(js->threads);
  pthread_mutex_destroy(&js->mu);
  pthread_cond_destroy(&js->cv);
  free(js);
}

int tv_serve_jobs_count(tvServeJobs* js) {
  pthread_mutex_lock(&js->mu);
  int n = js->count;
  pthread_mutex_unlock(&js->mu);
  return n;
}

/* ---- what a running job calls ---- */

int tv_serve_job_progress(tvServeJob* job, double done, double total, const char* note) {
  tvServeJobs* js = job->owner;
  pthread_mutex_lock(&js->mu);
  job->done = done;
  job->total = total;
  if (note) snprintf(job->note, sizeof job->note, "%s", note);
  pthread_mutex_unlock(&js->mu);
  return atomic_load(&job->cancel) != 0;
}

int tv_serve_job_cancelled(tvServeJob* job) { return atomic_load(&job->cancel) != 0; }

static int plain_name(const char* n) {
  size_t l = strlen(n);
  if (l == 0 || l >= 64 || n[0] == '.') return 0;
  for (size_t k = 0; k < l; k++) {
    char c = n[k];
    if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
          c == '-' || c == '.'))
      return 0;
  }
  return 1;
}

FILE* tv_serve_job_file_begin(tvServeJob* job, const char* name, tvError* err) {
  if (!plain_name(name)) {
    tv_error_set(err, TV_ERR_INVALID, "job output '%s': expected a plain file name", name);
    return NULL;
  }
  if (job->open) {
    tv_error_set(err, TV_ERR_INVALID, "job output '%s': %s is still open", name, job->fname);
    return NULL;
  }
  snprintf(job->target, sizeof job->target, "%s/%s", job->dir, name);
  FILE* f = tv_file_begin(job->target, job->tmp, sizeof job->tmp, err);
  if (!f) return NULL;
  snprintf(job->fname, sizeof job->fname, "%s", name);
  job->open = f;
  return f;
}

int tv_serve_job_file_commit(tvServeJob* job, FILE* f, tvError* err) {
  if (!f || f != job->open) return tv_error_set(err, TV_ERR_INVALID, "job output: not the open file");
  job->open = NULL;
  int rc = tv_file_commit(f, job->tmp, job->target, err);
  if (rc != TV_OK) return rc;
  tvServeJobs* js = job->owner;
  pthread_mutex_lock(&js->mu);
  json_array_append_new(job->files, json_string(job->fname));
  pthread_mutex_unlock(&js->mu);
  return TV_OK;
}

int tv_serve_job_file_path(tvServeJob* job, const char* name, char* path, size_t n, tvError* err) {
  if (!plain_name(name))
    return tv_error_set(err, TV_ERR_INVALID, "job output '%s': expected a plain file name", name);
  if ((size_t)snprintf(path, n, "%s/%s", job->dir, name) >= n)
    return tv_error_set(err, TV_ERR_INVALID, "job output '%s': path too long", name);
  return TV_OK;
}

void tv_serve_job_file_add(tvServeJob* job, const char* name) {
  tvServeJobs* js = job->owner;
  pthread_mutex_lock(&js->mu);
  json_array_append_new(job->files, json_string(name));
  pthread_mutex_unlock(&js->mu);
}

void tv_serve_job_summary(tvServeJob* job, json_t* summary) {
  tvServeJobs* js = job->owner;
  pthread_mutex_lock(&js->mu);
  json_decref(job->summary);
  job->summary = summary;
  pthread_mutex_unlock(&js->mu);
}

/* ---- handlers ---- */

static json_t* job_json(const tvServeJob* j, double now) {
  json_t* o = json_object();
  json_object_set_new(o, "id", json_string(j->id));
  json_object_set_new(o, "kind", json_string(j->kind->name));
  json_object_set_new(o, "state", json_string(state_name[j->state]));
  json_object_set_new(o, "progress", json_real(j->state == DONE ? 1.0 : j->total > 0 ? j->done / j->total : 0.0));
  json_object_set_new(o, "done", json_real(j->done));
  json_object_set_new(o, "total", json_real(j->total));
  json_object_set_new(o, "note", json_string(j->note));
  if (j->message[0]) json_object_set_new(o, "message", tv_serve_string(j->message));
  double end = j->state == QUEUED ? j->submitted : j->state == RUNNING ? now : j->finished;
  double start = j->state == QUEUED ? j->submitted : j->started;
  json_object_set_new(o, "elapsed_s", json_real(end - start));
  json_object_set_new(o, "params", json_deep_copy(j->params));
  json_object_set_new(o, "summary", j->summary ? json_deep_copy(j->summary) : json_null());
  json_object_set_new(o, "files", json_deep_copy(j->files));
  return o;
}

static tvServeJob* find(tvServeJobs* js, const char* id) {
  for (tvServeJob* j = js->head; j; j = j->next)
    if (!j->removed && strcmp(j->id, id) == 0) return j;
  return NULL;
}

static int jobs_on(tvServeCall* c, tvServeError* e) {
  if (c->s->jobs) return 0;
  return tv_serve_fail(e, 503, NULL, "jobs: off (the server has no jobs folder: start it with --data "
                       "DIR or --jobs DIR)");
}

static json_t* kinds_json(void) {
  json_t* a = json_array();
  for (int k = 0; tv_serve_job_kinds[k]; k++) {
    json_t* o = json_object();
    json_object_set_new(o, "name", json_string(tv_serve_job_kinds[k]->name));
    json_object_set_new(o, "about", json_string(tv_serve_job_kinds[k]->about));
    json_array_append_new(a, o);
  }
  return a;
}

int tv_serve_h_jobs_list(tvServeCall* c, json_t** out, tvServeError* e) {
  json_t* a = json_array();
  if (c->s->jobs) {
    tvServeJobs* js = c->s->jobs;
    double now = tv_now();
    pthread_mutex_lock(&js->mu);
    for (tvServeJob* j = js->head; j; j = j->next)
      if (!j->removed) json_array_append_new(a, job_json(j, now));
    pthread_mutex_unlock(&js->mu);
  }
  (void)e;
  json_t* o = json_object();
  json_object_set_new(o, "enabled", json_boolean(c->s->jobs != NULL));
  json_object_set_new(o, "kinds", kinds_json());
  json_object_set_new(o, "jobs", a);
  *out = o;
  return 200;
}

int tv_serve_h_job_submit(tvServeCall* c, json_t** out, tvServeError* e) {
  if (jobs_on(c, e)) return -1;
  tvServeJobs* js = c->s->jobs;
  static const char* const known[] = {"kind", "params", NULL};
  const char* kind;
  if (tv_serve_keys(c->body, "", known, e) || tv_serve_str(c->body, "", "kind", 1, NULL, 32, &kind, e))
    return -1;
  const tvServeJobKind* k = NULL;
  char names[256] = "";
  for (int q = 0; tv_serve_job_kinds[q]; q++) {
    if (strcmp(tv_serve_job_kinds[q]->name, kind) == 0) k = tv_serve_job_kinds[q];
    size_t l = strlen(names);
    snprintf(names + l, sizeof names - l, "%s%s", l ? ", " : "", tv_serve_job_kinds[q]->name);
  }
  if (!k) return tv_serve_fail(e, 400, "kind", "kind: '%.32s', expected one of: %s", kind, names);
  const json_t* params = json_object_get(c->body, "params");
  json_t* empty = NULL;
  if (!params) params = empty = json_object();
  if (tv_serve_want_object(params, "params", e)) return -1;
  void* spec = NULL;
  if (k->prepare(c->s, params, &spec, e)) {
    json_decref(empty);
    return -1;
  }
  tvServeJob* j = calloc(1, sizeof *j);
  if (!j) {
    k->release(c->s, spec);
    json_decref(empty);
    return tv_serve_fail(e, 507, NULL, "out of memory");
  }
  j->kind = k;
  j->spec = spec;
  j->params = json_deep_copy(params);
  json_decref(empty);
  j->files = json_array();
  j->owner = js;
  j->submitted = tv_now();
  atomic_init(&j->cancel, 0);
  pthread_mutex_lock(&js->mu);
  if (js->count >= js->max) {
    pthread_mutex_unlock(&js->mu);
    job_free(js, j);
    return tv_serve_fail(e, 503, NULL, "jobs: %d held, the server's limit; delete finished ones first",
                         js->max);
  }
  // a fresh folder: ids already on disk from an earlier run are skipped
  for (;;) {
    snprintf(j->id, sizeof j->id, "job-%llu", (unsigned long long)++js->serial);
    snprintf(j->dir, sizeof j->dir, "%s/%s", js->dir, j->id);
    struct stat st;
    if (stat(j->dir, &st) != 0 && !find(js, j->id)) break;
  }
  j->next = js->head;
  js->head = j;
  js->count++;
  json_t* o = job_json(j, tv_now());
  pthread_cond_broadcast(&js->cv);
  pthread_mutex_unlock(&js->mu);
  *out = o;
  return 202;
}

int tv_serve_h_job_get(tvServeCall* c, json_t** out, tvServeError* e) {
  if (jobs_on(c, e)) return -1;
  tvServeJobs* js = c->s->jobs;
  pthread_mutex_lock(&js->mu);
  tvServeJob* j = find(js, c->id);
  json_t* o = j ? job_json(j, tv_now()) : NULL;
  pthread_mutex_unlock(&js->mu);
  if (!o) return tv_serve_fail(e, 404, "id", "id: no job '%.64s'", c->id);
  *out = o;
  return 200;
}

int tv_serve_h_job_delete(tvServeCall* c, json_t** out, tvServeError* e) {
  if (jobs_on(c, e)) return -1;
  tvServeJobs* js = c->s->jobs;
  pthread_mutex_lock(&js->mu);
  tvServeJob* j = find(js, c->id);
  if (!j) {
    pthread_mutex_unlock(&js->mu);
    return tv_serve_fail(e, 404, "id", "id: no job '%.64s'", c->id);
  }
  const char* was = state_name[j->state];
  // unlist it; a running job is cancelled and freed by its runner when it stops
  tvServeJob** pp = &js->head;
  while (*pp != j) pp = &(*pp)->next;
  *pp = j->next;
  js->count--;
  json_t* o = json_object();
  json_object_set_new(o, "deleted", json_string(c->id));
  json_object_set_new(o, "was", json_string(was));
  if (j->state == RUNNING) {
    atomic_store(&j->cancel, 1);
    j->removed = 1;
    j->next = NULL;
    // the runner still holds it: keep it reachable for nobody but the runner
  } else {
    job_remove_files(j);
    job_free(js, j);
  }
  pthread_mutex_unlock(&js->mu);
  *out = o;
  return 200;
}

int tv_serve_h_job_file(tvServeCall* c, json_t** out, tvServeError* e) {
  (void)out;
  if (jobs_on(c, e)) return -1;
  tvServeJobs* js = c->s->jobs;
  char path[PATH_MAX + 128];
  pthread_mutex_lock(&js->mu);
  tvServeJob* j = find(js, c->id);
  int listed = 0;
  if (j) {
    size_t k;
    json_t* v;
    json_array_foreach(j->files, k, v) listed |= strcmp(json_string_value(v), c->name) == 0;
    snprintf(path, sizeof path, "%s/%s", j->dir, c->name);
  }
  pthread_mutex_unlock(&js->mu);
  if (!j) return tv_serve_fail(e, 404, "id", "id: no job '%.64s'", c->id);
  // only files the job committed: the name never reaches the file system otherwise
  if (!listed) return tv_serve_fail(e, 404, "name", "name: job %s has no output '%.64s'", c->id, c->name);
  FILE* f = fopen(path, "rb");
  if (!f) return tv_serve_fail(e, 404, "name", "name: %s: %s", c->name, strerror(errno));
  fseek(f, 0, SEEK_END);
  long n = ftell(f);
  fseek(f, 0, SEEK_SET);
  if (n < 0 || n > (1L << 30)) {
    fclose(f);
    return tv_serve_fail(e, 500, "name", "name: %s: cannot read its size", c->name);
  }
  c->raw = malloc((size_t)n + 1);
  size_t got = c->raw ? fread(c->raw, 1, (size_t)n, f) : 0;
  fclose(f);
  if (!c->raw || got != (size_t)n) {
    free(c->raw);
    c->raw = NULL;
    return tv_serve_fail(e, 500, "name", "name: %s: read failed", c->name);
  }
  c->raw_len = (size_t)n;
  size_t l = strlen(c->name);
  c->raw_type = l > 5 && strcmp(c->name + l - 5, ".json") == 0 ? "application/json"
                : l > 4 && strcmp(c->name + l - 4, ".csv") == 0 ? "text/csv"
                                                                 : "application/octet-stream";
  return 200;
}
