/* serve_pool.c: the threads that run heavy requests (contact batches, commits, terrain
 * making) so that the network threads only move bytes: a long batch never holds up a health
 * check or a slow client's upload. Each thread owns one tvServeWorker (contact and force
 * scratch), so no request allocates its scratch. */
#include <stdlib.h>

#include "serve_internal.h"

typedef struct Task {
  tvServeTask fn;
  void* arg;
  struct Task* next;
} Task;

struct tvServePool {
  pthread_mutex_t mu;
  pthread_cond_t cv;
  Task *head, *tail;
  int stopping, n;
  pthread_t* threads;
  tvServeWorker** workers;
};

typedef struct Start {
  tvServePool* p;
  tvServeWorker* w;
} Start;

static void* run(void* arg) {
  Start* st = arg;
  tvServePool* p = st->p;
  tvServeWorker* w = st->w;
  free(st);
  pthread_mutex_lock(&p->mu);
  for (;;) {
    Task* t = p->head;
    if (!t) {
      if (p->stopping) break;
      pthread_cond_wait(&p->cv, &p->mu);
      continue;
    }
    p->head = t->next;
    if (!p->head) p->tail = NULL;
    pthread_mutex_unlock(&p->mu);
    t->fn(w, t->arg);
    free(t);
    pthread_mutex_lock(&p->mu);
  }
  pthread_mutex_unlock(&p->mu);
  return NULL;
}

tvServePool* tv_serve_pool_create(int threads, tvError* err) {
  tvServePool* p = calloc(1, sizeof *p);
  if (!p) {
    tv_error_set(err, TV_ERR_NOMEM, "workers: out of memory");
    return NULL;
  }
  pthread_mutex_init(&p->mu, NULL);
  pthread_cond_init(&p->cv, NULL);
  p->threads = calloc((size_t)threads, sizeof *p->threads);
  p->workers = calloc((size_t)threads, sizeof *p->workers);
  for (int k = 0; p->threads && p->workers && k < threads; k++) {
    tvServeWorker* w = tv_serve_worker_create();
    Start* st = malloc(sizeof *st);
    if (!w || !st) {
      tv_serve_worker_destroy(w);
      free(st);
      break;
    }
    st->p = p;
    st->w = w;
    if (pthread_create(&p->threads[k], NULL, run, st) != 0) {
      tv_serve_worker_destroy(w);
      free(st);
      break;
    }
    p->workers[k] = w;
    p->n++;
  }
  if (p->n < threads) {
    tv_error_set(err, TV_ERR_NOMEM, "workers: started %d of %d threads", p->n, threads);
    tv_serve_pool_destroy(p);
    return NULL;
  }
  return p;
}

int tv_serve_pool_submit(tvServePool* p, tvServeTask fn, void* arg) {
  Task* t = malloc(sizeof *t);
  if (!t) return -1;
  t->fn = fn;
  t->arg = arg;
  t->next = NULL;
  pthread_mutex_lock(&p->mu);
  if (p->tail) p->tail->next = t;
  else p->head = t;
  p->tail = t;
  pthread_cond_signal(&p->cv);
  pthread_mutex_unlock(&p->mu);
  return 0;
}

void tv_serve_pool_destroy(tvServePool* p) {
  if (!p) return;
  pthread_mutex_lock(&p->mu);
  p->stopping = 1;
  pthread_cond_broadcast(&p->cv);
  pthread_mutex_unlock(&p->mu);
  for (int k = 0; k < p->n; k++) pthread_join(p->threads[k], NULL);
  for (int k = 0; k < p->n; k++) tv_serve_worker_destroy(p->workers[k]);
  free(p->threads);
  free(p->workers);
  pthread_mutex_destroy(&p->mu);
  pthread_cond_destroy(&p->cv);
  free(p);
}
