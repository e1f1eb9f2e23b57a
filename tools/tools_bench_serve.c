/* tools_bench_serve.c: `terravol bench-serve`: what the service costs against the library.
 *
 * The workload is a rover's step: six wheels (the grousered mesh by default, or a cylinder)
 * pressed 2 cm into seeded rough ground (RMS 5 mm, 4 m x 4 m, 5 mm cells) at places spread
 * over it, each with its wrench on dry sand. The server runs in this process on a loopback
 * port (its own threads, the real HTTP transport) and clients use the C client library:
 *   in_process_us   one six-wheel batch by the library calls (query + wrench per wheel), median
 *   round_trip_us   the same batch through POST /v1/contact from one client, median and p99
 *   clients N       N clients, each sending batches back to back: requests/s, p50, p99
 * Before timing, the served results are compared with the library's bit for bit. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "tools_cmds.h"
#include "tools_spec.h"
#include "tv_client.h"
#include "tv_serve.h"

#define NPLACES 16

static void usage(FILE* f) {
  fprintf(f,
          "usage: terravol bench-serve [--clients 1,8,64] [--seconds S] [--threads N]\n"
          "                            [--wheel mesh|cylinder] [--meshes DIR] [--json]\n"
          "  --seconds: time per figure (default 2); --threads: server query threads (default:\n"
          "  the CPUs)\n");
}

typedef struct Load {
  const char* url;
  const tvClientBatch* batches;
  double until;
  int count;
  double* lat;
  size_t nlat, cap;
  int errors;
} Load;

static void* client_loop(void* arg) {
  Load* L = arg;
  tvError err;
  tvClient* c = tv_client_create(L->url, NULL, &err);
  if (!c) {
    L->errors++;
    return NULL;
  }
  tvClientResult res[6];
  for (int k = 0; tv_now() < L->until; k++) {
    double t0 = tv_now();
    if (tv_client_contact(c, &L->batches[k % NPLACES], res, &err) != TV_OK) L->errors++;
    double dt = tv_now() - t0;
    if (L->nlat < L->cap) L->lat[L->nlat++] = dt;
    L->count++;
  }
  tv_client_destroy(c);
  return NULL;
}

int tv_cmd_bench_serve(int argc, char** argv) {
  const char *clients_arg = "1,8,64", *meshes = TV_MESH_DIR, *wheel_kind = "mesh";
  double seconds = 2.0;
  long threads = sysconf(_SC_NPROCESSORS_ONLN);
  int as_json = 0;
  tvError err;
  tv_error_clear(&err);
  for (int k = 1; k < argc; k++) {
    const char* a = argv[k];
    const char* v = k + 1 < argc ? argv[k + 1] : NULL;
    int rc = 0;
    if (strcmp(a, "--help") == 0) {
      usage(stdout);
      return 0;
    } else if (strcmp(a, "--json") == 0) {
      as_json = 1;
      continue;
    } else if (!v) {
      fprintf(stderr, "terravol bench-serve: option '%s' needs a value (or is unknown)\n", a);
      return 2;
    } else if (strcmp(a, "--clients") == 0) clients_arg = v;
    else if (strcmp(a, "--meshes") == 0) meshes = v;
    else if (strcmp(a, "--wheel") == 0) wheel_kind = v;
    else if (strcmp(a, "--seconds") == 0) rc = tv_parse_number(v, "--seconds", 0, &seconds, &err);
    else if (strcmp(a, "--threads") == 0) rc = tv_parse_int(v, "--threads", 1, 256, &threads, &err);
    else {
      fprintf(stderr, "terravol bench-serve: unknown option '%s'\n", a);
      usage(stderr);
      return 2;
    }
    if (rc) return tv_fail("bench-serve", &err);
    k++;
  }
  double clist[16];
  int nc = tv_parse_list(clients_arg, "--clients", 0, clist, 1, 16, &err);
  if (nc < 0) return tv_fail("bench-serve", &err);
  for (int k = 0; k < nc; k++)
    if (clist[k] < 1 || clist[k] > 512 || clist[k] != floor(clist[k])) {
      tv_error_set(&err, TV_ERR_INVALID, "--clients: %g, expected whole numbers 1 to 512", clist[k]);
      return tv_fail("bench-serve", &err);
    }
  int mesh = strcmp(wheel_kind, "mesh") == 0;
  if (!mesh && strcmp(wheel_kind, "cylinder") != 0) {
    tv_error_set(&err, TV_ERR_INVALID, "--wheel: '%s', expected mesh or cylinder", wheel_kind);
    return tv_fail("bench-serve", &err);
  }
  if (!(seconds > 0)) seconds = 2.0;

  // the library side: terrain, wheel and batches exactly as the server will make them
  tvGrid g = {800, 800, 0.005, -2.0, -2.0};
  tvRoughSpec rs = {0.0, 0.005, 0.5, 5, 0.5, 7};
  tvTerrain* t = tv_terrain_make_rough(&g, &rs, &err);
  if (!t || tv_soil_prepare(t, &err) != TV_OK) return tv_fail("bench-serve", &err);
  char path[4096];
  snprintf(path, sizeof path, "%s/grouser_wheel.obj", meshes);
  tvMeshOptions mo = tv_mesh_options_default();
  tvWheel* w = mesh ? tv_wheel_load_mesh(path, &mo, &err) : tv_wheel_create_cylinder(0.25, 0.4, &err);
  if (!w) {
    tv_terrain_destroy(t);
    return tv_fail("bench-serve", &err);
  }
  tvSoilTable tab;
  memset(&tab, 0, sizeof tab);
  tab.count = 1;
  tv_soil_named("dry_sand", &tab.soil[0], NULL);
  tvClientState states[NPLACES][6];
  tvClientBatch batches[NPLACES];
  tvRng rng;
  tv_rng_seed(&rng, 20261213);
  double R = tv_wheel_radius(w);
  for (int b = 0; b < NPLACES; b++) {
    for (int q = 0; q < 6; q++) {
      double x = -1.4 + 2.8 * tv_rng_uniform(&rng), y = -1.4 + 2.8 * tv_rng_uniform(&rng);
      double yaw = 0.2 * (tv_rng_uniform(&rng) - 0.5), spin = 2 * TV_PI * tv_rng_uniform(&rng);
      tvClientState* s = &states[b][q];
      s->wheel = "bench-wheel";
      s->pose = tv_pose_from_euler(x, y, tv_terrain_height_at(t, x, y) + R - 0.02, 0, spin, yaw);
      double v[3] = {0.05 * cos(yaw), 0.05 * sin(yaw), 0};
      memcpy(s->motion.vel, v, sizeof v);
      double m[9];
      tv_quat_to_mat(s->pose.quat, m);
      for (int k = 0; k < 3; k++) s->motion.omega[k] = 0.25 * m[3 * k + 1];
    }
    memset(&batches[b], 0, sizeof batches[b]);
    batches[b].terrain = "bench";
    batches[b].exponent = -1;
    batches[b].n = 6;
    batches[b].states = states[b];
  }
  tvContactScratch* cs = tv_contact_scratch_create();
  tvForceScratch* fs = tv_force_scratch_create();
  tvContactOptions o = tv_contact_options_default();
  o.want_columns = 1;
  o.exponent = tab.soil[0].n;
  tvForceParams fp = tv_force_params_default();
  static tvVolumeMetrics ref_m[NPLACES][6];
  static tvWrench ref_w[NPLACES][6];
  size_t nin = 0, capin = 100000;
  double* tin = malloc(capin * sizeof *tin);
  double until = tv_now() + seconds;
  for (int k = 0; k == 0 || (tv_now() < until && nin < capin); k++) {
    int b = k % NPLACES;
    double t0 = tv_now();
    for (int q = 0; q < 6; q++) {
      const tvClientState* s = &states[b][q];
      size_t n;
      tv_contact_query(t, w, &s->pose, &o, cs, &ref_m[b][q], &err);
      const tvContactColumn* cols = tv_contact_columns(cs, &n);
      tv_wheel_wrench(t, &tab, w, &s->pose, &s->motion, &ref_m[b][q], cols, n, &fp, fs,
                      &ref_w[b][q], &err);
    }
    tin[nin++] = tv_now() - t0;
    if (k < NPLACES) until = tv_now() + seconds; /* time only once every batch has a reference */
  }
  double in_us = 1e6 * tv_quantile(tin, nin, 0.5);
  free(tin);
  tv_contact_scratch_destroy(cs);
  tv_force_scratch_destroy(fs);

  // the server, in this process, on a loopback port
  tvServeConfig sc = tv_serve_config_default();
  sc.data_dir = meshes;
  sc.max_jobs = 0;
  tvServeHttpConfig hc = tv_serve_http_config_default();
  hc.listen = "127.0.0.1:0";
  hc.workers = (int)threads;
  tvServer* s = tv_server_create(&sc, &err);
  int port = 0;
  tvServeHttp* h = s ? tv_serve_http_start(s, &hc, &port, &err) : NULL;
  char url[64];
  snprintf(url, sizeof url, "http://127.0.0.1:%d", port);
  tvClient* c = h ? tv_client_create(url, NULL, &err) : NULL;
  int rc = c ? TV_OK : -1;
  if (rc == TV_OK)
    rc = tv_client_create_object(c, "/v1/terrains",
                                 "{\"id\":\"bench\",\"kind\":\"rough\",\"size\":[4,4],\"cell\":0.005,"
                                 "\"rms\":0.005,\"wavelength\":0.5,\"octaves\":5,\"persistence\":0.5,"
                                 "\"seed\":7}", NULL, 0, &err);
  if (rc == TV_OK)
    rc = tv_client_create_object(c, "/v1/wheels", mesh ? "{\"id\":\"bench-wheel\",\"kind\":\"mesh\","
                                 "\"file\":\"grouser_wheel.obj\"}" : "{\"id\":\"bench-wheel\",\"kind\":"
                                 "\"cylinder\",\"radius\":0.25,\"width\":0.4}", NULL, 0, &err);
  int identical = 1;
  tvClientResult res[6];
  for (int b = 0; rc == TV_OK && b < NPLACES; b++) {
    rc = tv_client_contact(c, &batches[b], res, &err);
    for (int q = 0; rc == TV_OK && q < 6; q++)
      identical &= memcmp(&res[q].metrics, &ref_m[b][q], sizeof ref_m[b][q]) == 0 &&
                   memcmp(&res[q].wrench, &ref_w[b][q], sizeof ref_w[b][q]) == 0;
  }
  double rt50 = NAN, rt99 = NAN;
  if (rc == TV_OK) {
    size_t cap = 200000, n = 0;
    double* lat = malloc(cap * sizeof *lat);
    until = tv_now() + seconds;
    for (int k = 0; tv_now() < until && n < cap && rc == TV_OK; k++) {
      double t0 = tv_now();
      rc = tv_client_contact(c, &batches[k % NPLACES], res, &err);
      lat[n++] = tv_now() - t0;
    }
    rt99 = 1e6 * tv_quantile(lat, n, 0.99);
    rt50 = 1e6 * tv_quantile(lat, n, 0.5);
    free(lat);
  }
  double rps[16], p50[16], p99[16];
  int errors = 0;
  for (int k = 0; rc == TV_OK && k < nc; k++) {
    int n = (int)clist[k];
    Load* L = calloc((size_t)n, sizeof *L);
    pthread_t* th = calloc((size_t)n, sizeof *th);
    double t0 = tv_now();
    for (int q = 0; q < n; q++) {
      L[q].url = url;
      L[q].batches = batches;
      L[q].until = t0 + seconds;
      L[q].cap = 100000;
      L[q].lat = malloc(L[q].cap * sizeof(double));
      pthread_create(&th[q], NULL, client_loop, &L[q]);
    }
    size_t total = 0, nl = 0;
    for (int q = 0; q < n; q++) {
      pthread_join(th[q], NULL);
      total += (size_t)L[q].count;
      nl += L[q].nlat;
      errors += L[q].errors;
    }
    double wall = tv_now() - t0;
    double* all = malloc((nl ? nl : 1) * sizeof *all);
    size_t m = 0;
    for (int q = 0; q < n; q++) {
      memcpy(all + m, L[q].lat, L[q].nlat * sizeof *all);
      m += L[q].nlat;
      free(L[q].lat);
    }
    rps[k] = (double)total / wall;
    p50[k] = 1e6 * tv_quantile(all, m, 0.5);
    p99[k] = 1e6 * tv_quantile(all, m, 0.99);
    free(all);
    free(L);
    free(th);
  }
  tv_client_destroy(c);
  tv_serve_http_stop(h, 5.0);
  tv_server_destroy(s);
  tv_wheel_destroy(w);
  tv_terrain_destroy(t);
  if (rc != TV_OK) return tv_fail("bench-serve", &err);
  const char* wl = mesh ? "six_grouser_wheels_5mm" : "six_cylinders_5mm";
  if (as_json) {
    json_t* j = json_object();
    json_object_set_new(j, "workload", json_string(wl));
    json_object_set_new(j, "server_threads", json_integer(threads));
    json_object_set_new(j, "identical_to_library", json_boolean(identical));
    json_object_set_new(j, "in_process_us", json_real(in_us));
    json_object_set_new(j, "round_trip_us", json_real(rt50));
    json_object_set_new(j, "round_trip_p99_us", json_real(rt99));
    json_object_set_new(j, "overhead_us", json_real(rt50 - in_us));
    json_t* a = json_array();
    for (int k = 0; k < nc; k++) {
      json_t* e = json_object();
      json_object_set_new(e, "clients", json_integer((json_int_t)clist[k]));
      json_object_set_new(e, "requests_per_s", json_real(rps[k]));
      json_object_set_new(e, "p50_us", json_real(p50[k]));
      json_object_set_new(e, "p99_us", json_real(p99[k]));
      json_array_append_new(a, e);
    }
    json_object_set_new(j, "load", a);
    json_object_set_new(j, "errors", json_integer(errors));
    tv_json_print(j);
    json_decref(j);
  } else {
    printf("workload %s, server with %ld query threads; served results %s the library's\n", wl,
           threads, identical ? "bit-identical to" : "DIFFERENT from");
    printf("in-process call     %10.1f us per six-wheel batch (median)\n", in_us);
    printf("loopback round trip %10.1f us median, %.1f us p99 (overhead %.1f us)\n", rt50, rt99,
           rt50 - in_us);
    printf("%8s %14s %12s %12s\n", "clients", "requests/s", "p50_us", "p99_us");
    for (int k = 0; k < nc; k++)
      printf("%8d %14.1f %12.1f %12.1f\n", (int)clist[k], rps[k], p50[k], p99[k]);
    if (errors) printf("errors: %d\n", errors);
  }
  return identical && errors == 0 ? 0 : 1;
}
