/* test_serve_load.c: the load test of `terravol serve`: N concurrent clients (threads, each
 * with its own C client and connection) send M contact batches each to the real server on a
 * loopback port; every answer is compared with the library's bit for bit. It passes with zero
 * errors and zero mismatches and prints the latency p50 and p99 (figures, not limits).
 *   test_serve_load [--clients 64] [--batches 200] [--threads 2] */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <pthread.h>

#include "test_serve_util.h"

#define NBATCH 16 /* distinct batches, six wheel states each */

typedef struct Shared {
  const char* url;
  int batches;
  const tvClientBatch* batch;
  const tvVolumeMetrics (*ref_m)[6];
  const tvWrench (*ref_w)[6];
} Shared;

typedef struct Client {
  const Shared* sh;
  int index;
  int errors, mismatches;
  double* lat;
  char first_error[TV_ERROR_LEN + 16];
} Client;

static void* run_client(void* p) {
  Client* c = p;
  const Shared* sh = c->sh;
  tvError err;
  tvClient* cl = tv_client_create(sh->url, NULL, &err);
  if (!cl) {
    c->errors = sh->batches;
    return NULL;
  }
  tvClientResult res[6];
  for (int k = 0; k < sh->batches; k++) {
    int b = (k + 5 * c->index) % NBATCH;
    double t0 = tv_now();
    int rc = tv_client_contact(cl, &sh->batch[b], res, &err);
    c->lat[k] = tv_now() - t0;
    if (rc != TV_OK) {
      if (!c->errors++) snprintf(c->first_error, sizeof c->first_error, "%s", err.msg);
      continue;
    }
    for (int q = 0; q < 6; q++) {
      char what[200];
      if (!same_bits(&res[q].metrics, &res[q].wrench, &sh->ref_m[b][q], &sh->ref_w[b][q], what, sizeof what)) {
        if (!c->mismatches && !c->errors) snprintf(c->first_error, sizeof c->first_error, "mismatch: %s", what);
        c->mismatches++;
        break;
      }
    }
  }
  tv_client_destroy(cl);
  return NULL;
}

static int cmp_d(const void* a, const void* b) {
  double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}

int main(int argc, char** argv) {
  int nclients = 64, nbatches = 200, threads = 2;
  for (int k = 1; k + 1 < argc; k += 2) {
    if (strcmp(argv[k], "--clients") == 0) nclients = atoi(argv[k + 1]);
    else if (strcmp(argv[k], "--batches") == 0) nbatches = atoi(argv[k + 1]);
    else if (strcmp(argv[k], "--threads") == 0) threads = atoi(argv[k + 1]);
  }
  if (nclients < 1 || nbatches < 1 || threads < 1) {
    fprintf(stderr, "usage: test_serve_load [--clients N] [--batches M] [--threads T]\n");
    return 2;
  }
  ServerProc sp;
  char args[128];
  snprintf(args, sizeof args, "--threads %d --io-threads 2", threads);
  if (serve_start(&sp, args) != 0) return 1;
  tvError err;
  tvClient* c = tv_client_create(sp.url, NULL, &err);
  if (!c ||
      tv_client_create_object(c, "/v1/terrains", "{\"id\":\"ground\",\"kind\":\"rough\",\"size\":[3,3],"
                              "\"cell\":0.01,\"rms\":0.01,\"wavelength\":0.8,\"octaves\":4,\"seed\":5}",
                              NULL, 0, &err) ||
      tv_client_create_object(c, "/v1/wheels", "{\"id\":\"cyl\",\"kind\":\"cylinder\",\"radius\":0.125,"
                              "\"width\":0.16}", NULL, 0, &err) ||
      tv_client_create_object(c, "/v1/wheels", "{\"id\":\"torus\",\"kind\":\"torus\",\"outer\":0.125,"
                              "\"tube\":0.05}", NULL, 0, &err)) {
    fprintf(stderr, "setup: %s\n", err.msg);
    serve_stop(&sp, 10, NULL, 0);
    return 1;
  }
  // the library's side: the same terrain (the README's grid rule), wheels and calls
  tvGrid g;
  g.nx = g.ny = (int32_t)ceil(3.0 / 0.01 - 1e-9);
  g.cell = 0.01;
  g.x0 = g.y0 = -0.5 * g.nx * 0.01;
  tvRoughSpec rs = {0, 0.01, 0.8, 4, 0.5, 5};
  tvTerrain* t = tv_terrain_make_rough(&g, &rs, &err);
  tvWheel* w[2] = {tv_wheel_create_cylinder(0.125, 0.16, &err), tv_wheel_create_torus(0.125, 0.05, &err)};
  tvSoilTable tab;
  memset(&tab, 0, sizeof tab);
  tab.count = 1;
  tv_soil_named("dry_sand", &tab.soil[0], &err);
  if (!t || !w[0] || !w[1] || tv_soil_prepare(t, &err) != TV_OK) return 1;
  static tvClientState st[NBATCH][6];
  static tvClientBatch batch[NBATCH];
  static tvVolumeMetrics ref_m[NBATCH][6];
  static tvWrench ref_w[NBATCH][6];
  tvContactScratch* cs = tv_contact_scratch_create();
  tvForceScratch* fs = tv_force_scratch_create();
  tvForceParams fp = tv_force_params_default();
  tvRng rng;
  tv_rng_seed(&rng, 42);
  for (int b = 0; b < NBATCH; b++) {
    for (int q = 0; q < 6; q++) {
      tvClientState* s = &st[b][q];
      double x = -1.2 + 2.4 * tv_rng_uniform(&rng), y = -1.2 + 2.4 * tv_rng_uniform(&rng);
      double yaw = 2 * TV_PI * tv_rng_uniform(&rng), spin = 2 * TV_PI * tv_rng_uniform(&rng);
      s->wheel = q % 2 ? "torus" : "cyl";
      s->pose = tv_pose_from_euler(x, y, tv_terrain_height_at(t, x, y) + 0.125 - 0.015, 0, spin, yaw);
      s->motion.vel[0] = 0.2 * cos(yaw);
      s->motion.vel[1] = 0.2 * sin(yaw);
      s->motion.omega[2] = 0.1 * (tv_rng_uniform(&rng) - 0.5);
      if (reference_state(t, &tab, w[q % 2], &s->pose, &s->motion, tab.soil[0].n, &fp, cs, fs, &ref_m[b][q],
                          &ref_w[b][q]) != 0)
        return 1;
    }
    batch[b] = (tvClientBatch){"ground", NULL, NULL, NULL, -1, 6, st[b]};
  }
  Shared sh = {sp.url, nbatches, batch, (const tvVolumeMetrics(*)[6])ref_m, (const tvWrench(*)[6])ref_w};
  Client* cl = calloc((size_t)nclients, sizeof *cl);
  pthread_t* th = calloc((size_t)nclients, sizeof *th);
  double* lat = calloc((size_t)nclients * (size_t)nbatches, sizeof *lat);
  double t0 = tv_now();
  for (int k = 0; k < nclients; k++) {
    cl[k] = (Client){&sh, k, 0, 0, lat + (size_t)k * (size_t)nbatches, ""};
    pthread_create(&th[k], NULL, run_client, &cl[k]);
  }
  int errors = 0, mismatches = 0;
  for (int k = 0; k < nclients; k++) {
    pthread_join(th[k], NULL);
    errors += cl[k].errors;
    mismatches += cl[k].mismatches;
    if (cl[k].first_error[0]) fprintf(stderr, "client %d: %s\n", k, cl[k].first_error);
  }
  double wall = tv_now() - t0;
  size_t n = (size_t)nclients * (size_t)nbatches;
  qsort(lat, n, sizeof *lat, cmp_d);
  double mean = 0;
  for (size_t k = 0; k < n; k++) mean += lat[k] / (double)n;
  // the server counted every state it answered
  long status;
  char* text = NULL;
  long long queries = -1;
  if (tv_client_request(c, "GET", "/v1/metrics", NULL, &status, &text, &err) == TV_OK && text) {
    const char* q = strstr(text, "\nterravol_contact_queries_total ");
    if (q) queries = atoll(q + strlen("\nterravol_contact_queries_total "));
  }
  free(text);
  tv_client_destroy(c);
  int code = serve_stop(&sp, 20, NULL, 0);
  printf("load: %d clients x %d batches of 6 wheel states, %d server threads: %zu requests in %.2f s "
         "(%.0f requests/s)\n", nclients, nbatches, threads, n, wall, (double)n / wall);
  printf("latency: p50 %.3f ms, p99 %.3f ms, mean %.3f ms, max %.3f ms\n", 1e3 * lat[n / 2],
         1e3 * lat[(size_t)(0.99 * (double)(n - 1))], 1e3 * mean, 1e3 * lat[n - 1]);
  printf("errors %d, mismatches %d, server counted %lld states (expected %zu), exit status %d\n", errors,
         mismatches, queries, 6 * n, code);
  int ok = errors == 0 && mismatches == 0 && queries == (long long)(6 * n) && code == 0;
  tv_contact_scratch_destroy(cs);
  tv_force_scratch_destroy(fs);
  tv_wheel_destroy(w[0]);
  tv_wheel_destroy(w[1]);
  tv_terrain_destroy(t);
  free(cl);
  free(th);
  free(lat);
  return ok ? 0 : 1;
}
