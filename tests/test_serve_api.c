/* test_serve_api.c: `terravol serve` as clients meet it: the real server on an ephemeral
 * loopback port, driven by the C client (tv_client.h), the Python example and raw sockets.
 * A batch is compared with the in-process library calls bit for bit; soil sessions are
 * isolated and their commits serialised; every bad request gets its status and a message
 * naming the field, and the server serves on; paths stay inside the data folder; a slow client
 * is cut without stalling others; jobs run, report and clean up; SIGTERM lets a request in
 * flight finish and stops cleanly (serve/, client/). */
#define _POSIX_C_SOURCE 200809L
#include <arpa/inet.h>
#include <jansson.h>
#include <netinet/in.h>
#include <pthread.h>
#include <sys/socket.h>
#include <sys/time.h>

#include "test_util.h"
#include "test_serve_util.h"
#include "tv_vehicle.h"

typedef struct Fx {
  ServerProc sp;
  char data[256];
  tvClient* c;
  tvTerrain *rough, *flat;
  tvWheel *cyl, *torus, *mesh;
  tvContactScratch* cs;
  tvForceScratch* fs;
  tvSoilTable sand;
} Fx;

/* the grid rule the README gives: nx = ceil(w / cell - 1e-9), centred on the origin */
static tvGrid grid_rule(double w, double h, double cell) {
  tvGrid g;
  g.nx = (int32_t)ceil(w / cell - 1e-9);
  g.ny = (int32_t)ceil(h / cell - 1e-9);
  g.cell = cell;
  g.x0 = -0.5 * g.nx * cell;
  g.y0 = -0.5 * g.ny * cell;
  return g;
}

static json_t* call(Fx* f, const char* method, const char* path, const char* body, long* status) {
  char* ans = NULL;
  tvError err;
  assert_int_equal(tv_client_request(f->c, method, path, body, status, &ans, &err), TV_OK);
  json_error_t je;
  json_t* j = json_loads(ans ? ans : "", 0, &je);
  if (!j) print_error("not JSON (%ld): %s\n", *status, ans ? ans : "(none)");
  free(ans);
  return j;
}

static void must(Fx* f, const char* method, const char* path, const char* body, long want) {
  long st;
  json_t* j = call(f, method, path, body, &st);
  if (st != want) print_error("%s %s: %ld, expected %ld: %s\n", method, path, st, want, body ? body : "");
  assert_int_equal(st, want);
  json_decref(j);
}

static int group_setup(void** state) {
  Fx* f = calloc(1, sizeof *f);
  if (!f || scratch_dir(f->data, sizeof f->data, "api") != 0) return -1;
  char p[512], q[512];
  snprintf(p, sizeof p, "%s/grouser_wheel.obj", f->data);
  if (copy_file(TV_MESH_DIR "/grouser_wheel.obj", p) != 0) return -1;
  // a link inside the folder (allowed) and one leading out of it (refused)
  snprintf(q, sizeof q, "%s/inside.obj", f->data);
  if (symlink("grouser_wheel.obj", q) != 0) return -1;
  snprintf(q, sizeof q, "%s/escape.obj", f->data);
  if (symlink(TV_MESH_DIR "/grouser_wheel.obj", q) != 0) return -1;
  snprintf(q, sizeof q, "%s/sub", f->data);
  if (mkdir(q, 0777) != 0) return -1;
  // a simulation scenario and its vehicles, and one that names a file outside
  const char* sim_files[3] = {"scenarios/settling.json", "vehicles/proposal-4w-rigid.json",
                              "vehicles/proposal-4w-deformable.json"};
  for (int k = 0; k < 3; k++) {
    char from[512];
    snprintf(q, sizeof q, "%s/%.*s", f->data, (int)(strchr(sim_files[k], '/') - sim_files[k]), sim_files[k]);
    mkdir(q, 0777);
    snprintf(from, sizeof from, "%s/%s", TV_MESH_DIR, sim_files[k]);
    snprintf(q, sizeof q, "%s/%s", f->data, sim_files[k]);
    if (copy_file(from, q) != 0) return -1;
  }
  snprintf(q, sizeof q, "%s/scenarios/escape.json", f->data);
  FILE* ef = fopen(q, "w");
  if (!ef) return -1;
  fprintf(ef, "{\"vehicle\": \"%s/vehicles/proposal-4w-rigid.json\", \"terrain\": {\"spec\": \"flat:size=9x9,cell=0.1\"}}\n",
          TV_MESH_DIR);
  fclose(ef);
  char args[1024];
  snprintf(args, sizeof args, "--data %s --threads 2 --io-threads 1 --max-body 262144 --max-batch 64 "
           "--timeout 2 --session-idle 30", f->data);
  if (serve_start(&f->sp, args) != 0) return -1;
  tvError err;
  f->c = tv_client_create(f->sp.url, NULL, &err);
  if (!f->c) return -1;
  // the library's side of every comparison
  tvGrid g = grid_rule(1.5, 1.0, 0.005);
  tvRoughSpec rs = {0.0, 0.005, 0.5, 5, 0.5, 3};
  f->rough = tv_terrain_make_rough(&g, &rs, &err);
  tvGrid gf = grid_rule(1.0, 1.0, 0.005);
  f->flat = tv_terrain_make_flat(&gf, 0.0, &err);
  if (!f->rough || !f->flat || tv_soil_prepare(f->rough, &err) || tv_soil_prepare(f->flat, &err)) return -1;
  f->cyl = tv_wheel_create_cylinder(0.125, 0.16, &err);
  f->torus = tv_wheel_create_torus(0.125, 0.05, &err);
  tvMeshOptions mo = tv_mesh_options_default();
  f->mesh = tv_wheel_load_mesh(p, &mo, &err);
  f->cs = tv_contact_scratch_create();
  f->fs = tv_force_scratch_create();
  f->sand.count = 1;
  if (!f->cyl || !f->torus || !f->mesh || tv_soil_named("dry_sand", &f->sand.soil[0], &err)) return -1;
  *state = f;
  return 0;
}

static int group_teardown(void** state) {
  Fx* f = *state;
  if (f->sp.pid > 0) serve_stop(&f->sp, 10, NULL, 0);
  tv_client_destroy(f->c);
  tv_terrain_destroy(f->rough);
  tv_terrain_destroy(f->flat);
  tv_wheel_destroy(f->cyl);
  tv_wheel_destroy(f->torus);
  tv_wheel_destroy(f->mesh);
  tv_contact_scratch_destroy(f->cs);
  tv_force_scratch_destroy(f->fs);
  remove_tree(f->data);
  free(f);
  return 0;
}

static void create_objects(Fx* f) {
  static int made = 0;
  if (made) return;
  made = 1;
  must(f, "POST", "/v1/terrains", "{\"id\":\"rough\",\"kind\":\"rough\",\"size\":[1.5,1.0],\"cell\":0.005,"
       "\"rms\":0.005,\"wavelength\":0.5,\"octaves\":5,\"persistence\":0.5,\"seed\":3}", 201);
  must(f, "POST", "/v1/terrains", "{\"id\":\"flat\",\"kind\":\"flat\",\"size\":[1,1],\"cell\":0.005}", 201);
  must(f, "POST", "/v1/wheels", "{\"id\":\"cyl\",\"kind\":\"cylinder\",\"radius\":0.125,\"width\":0.16}", 201);
  must(f, "POST", "/v1/wheels", "{\"id\":\"torus\",\"kind\":\"torus\",\"outer\":0.125,\"tube\":0.05}", 201);
  must(f, "POST", "/v1/wheels", "{\"id\":\"mesh\",\"kind\":\"mesh\",\"file\":\"grouser_wheel.obj\"}", 201);
}

static void health_and_metrics(void** state) {
  Fx* f = *state;
  long st;
  json_t* j = call(f, "GET", "/v1/health", NULL, &st);
  assert_int_equal(st, 200);
  assert_string_equal(json_string_value(json_object_get(j, "status")), "ok");
  assert_int_equal(json_integer_value(json_object_get(json_object_get(j, "limits"), "max_batch")), 64);
  json_decref(j);
  char* text = NULL;
  tvError err;
  assert_int_equal(tv_client_request(f->c, "GET", "/v1/metrics", NULL, &st, &text, &err), TV_OK);
  assert_int_equal(st, 200);
  assert_non_null(strstr(text, "terravol_requests_total{route=\"/v1/health\",status=\"200\"} 1"));
  assert_non_null(strstr(text, "# TYPE terravol_request_duration_seconds histogram"));
  assert_non_null(strstr(text, "terravol_request_duration_seconds_bucket{le=\"+Inf\"}"));
  assert_non_null(strstr(text, "terravol_contact_queries_total 0"));
  free(text);
}

/* the server's grid is the documented rule's, to the bit */
static void grid_as_documented(void** state) {
  Fx* f = *state;
  create_objects(f);
  long st;
  json_t* j = call(f, "GET", "/v1/terrains/rough", NULL, &st);
  assert_int_equal(st, 200);
  json_t* g = json_object_get(j, "grid");
  const tvGrid* mine = tv_terrain_grid(f->rough);
  assert_int_equal(json_integer_value(json_object_get(g, "nx")), mine->nx);
  assert_int_equal(json_integer_value(json_object_get(g, "ny")), mine->ny);
  double x0 = json_real_value(json_object_get(g, "x0")), cell = json_real_value(json_object_get(g, "cell"));
  assert_memory_equal(&x0, &mine->x0, sizeof x0);
  assert_memory_equal(&cell, &mine->cell, sizeof cell);
  assert_int_equal(json_array_size(json_object_get(j, "layers")), 8);
  json_decref(j);
  // the same heights, float for float
  j = call(f, "GET", "/v1/terrains/rough/heights?i0=17&j0=23&ni=40&nj=9", NULL, &st);
  assert_int_equal(st, 200);
  json_t* v = json_object_get(j, "values");
  assert_int_equal(json_array_size(v), 360);
  const float* h = tv_terrain_heights_const(f->rough);
  for (int jj = 0; jj < 9; jj++)
    for (int ii = 0; ii < 40; ii++) {
      double got = json_real_value(json_array_get(v, (size_t)(jj * 40 + ii)));
      double want = (double)h[(size_t)(23 + jj) * (size_t)mine->nx + (size_t)(17 + ii)];
      assert_memory_equal(&got, &want, sizeof got);
    }
  json_decref(j);
}

/* one state pressed `depth` below the ground under it */
static tvClientState state_at(const tvTerrain* t, const char* wheel, double R, double x, double y,
                              double depth, double roll, double pitch, double yaw) {
  tvClientState s;
  memset(&s, 0, sizeof s);
  s.wheel = wheel;
  double ground = tv_terrain_height_at(t, x, y); /* NaN off the terrain */
  s.pose = tv_pose_from_euler(x, y, (isfinite(ground) ? ground : 0.0) + R - depth, roll, pitch, yaw);
  s.motion.vel[0] = 0.1 * cos(yaw);
  s.motion.vel[1] = 0.1 * sin(yaw) + 0.01;
  s.motion.omega[1] = 0.1 / R / 0.8;
  s.motion.omega[2] = 0.03;
  return s;
}

static const tvWheel* wheel_of(Fx* f, const char* id) {
  return strcmp(id, "cyl") == 0 ? f->cyl : strcmp(id, "torus") == 0 ? f->torus : f->mesh;
}

/* the acceptance check of the issue: a batch through the server equals the library's calls */
static void batch_bit_identical(void** state) {
  Fx* f = *state;
  create_objects(f);
  tvClientState s[9];
  int n = 0;
  s[n++] = state_at(f->rough, "cyl", 0.125, 0.1, 0.05, 0.02, 0, 0.3, 0.1);
  s[n++] = state_at(f->rough, "cyl", 0.125, -0.4, -0.2, 0.01, 0.05, 1.1, -0.4);
  s[n++] = state_at(f->rough, "torus", 0.125, 0.3, 0.2, 0.012, 0, 2.0, 0.7);
  s[n++] = state_at(f->rough, "torus", 0.125, -0.2, 0.1, 0.008, 0.15, 0.4, 0.2);
  s[n++] = state_at(f->rough, "mesh", 0.25, 0.2, -0.15, 0.02, 0, 0.05, 0.0);
  s[n++] = state_at(f->rough, "mesh", 0.25, -0.3, 0.2, 0.015, 0.03, 2.9, 0.3);
  s[n++] = state_at(f->rough, "cyl", 0.125, 0.5, 0.3, -0.05, 0, 0, 0); /* in the air: no contact */
  s[n++] = state_at(f->rough, "cyl", 0.125, 5.0, 5.0, 0.02, 0, 0, 0);  /* off the terrain */
  s[n++] = state_at(f->rough, "mesh", 0.25, 0.0, 0.0, 0.025, 0, 1.0, 1.5);
  const char* soils[3] = {NULL, "{\"base\":\"dry_sand\",\"c_kPa\":2.5,\"phi_deg\":31}", "\"lete_sand\""};
  for (int model = 0; model < 3; model++)
    for (int so = 0; so < 3; so++) {
      tvForceParams fp = tv_force_params_default();
      fp.model = (tvForceModel)model;
      fp.cv = model == 0 ? 0.3 : 0.0;
      tvSoilTable tab;
      memset(&tab, 0, sizeof tab);
      tab.count = 1;
      tvError err;
      if (so == 0) tv_soil_named("dry_sand", &tab.soil[0], &err);
      else if (so == 1) assert_int_equal(tv_soil_from_json_text(soils[1], "soil", &tab.soil[0], &err), TV_OK);
      else tv_soil_named("lete_sand", &tab.soil[0], &err);
      tvClientBatch b = {"rough", NULL, soils[so], &fp, -1, n, s};
      tvClientResult got[9];
      if (tv_client_contact(f->c, &b, got, &err) != TV_OK) {
        print_error("%s\n", err.msg);
        fail();
      }
      for (int k = 0; k < n; k++) {
        tvVolumeMetrics m;
        tvWrench wr;
        assert_int_equal(reference_state(f->rough, &tab, wheel_of(f, s[k].wheel), &s[k].pose,
                                         &s[k].motion, tab.soil[0].n, &fp, f->cs, f->fs, &m, &wr), 0);
        char what[256];
        if (!same_bits(&got[k].metrics, &got[k].wrench, &m, &wr, what, sizeof what)) {
          print_error("model %d soil %d state %d: %s\n", model, so, k, what);
          fail();
        }
      }
      // the figures are real contact, not empty answers that agree trivially
      assert_true(got[0].metrics.volume > 1e-5 && got[0].wrench.force[2] > 10);
      assert_true(got[6].metrics.volume == 0 && got[7].metrics.columns_visited == 0);
    }
}

/* poses given as Euler angles and spin about the axle mean what the README says */
static void euler_and_spin(void** state) {
  Fx* f = *state;
  create_objects(f);
  const char* body = "{\"terrain\":\"rough\",\"states\":[{\"wheel\":\"cyl\",\"pose\":{\"pos\":[0.1,0.05,0.11],"
                     "\"euler\":[0.02,0.7,0.3]},\"vel\":[0.1,0,0],\"spin\":1.5}]}";
  long st;
  char* ans = NULL;
  tvError err;
  assert_int_equal(tv_client_request(f->c, "POST", "/v1/contact", body, &st, &ans, &err), TV_OK);
  assert_int_equal(st, 200);
  tvClientResult got;
  assert_int_equal(tv_client_parse_results(ans, 1, &got, &err), TV_OK);
  free(ans);
  tvPose p = tv_pose_from_euler(0.1, 0.05, 0.11, 0.02, 0.7, 0.3);
  double R[9];
  tv_quat_to_mat(p.quat, R);
  tvWheelMotion mo = {{0.1, 0, 0}, {1.5 * R[1], 1.5 * R[4], 1.5 * R[7]}};
  tvForceParams fp = tv_force_params_default();
  tvVolumeMetrics m;
  tvWrench wr;
  assert_int_equal(reference_state(f->rough, &f->sand, f->cyl, &p, &mo, f->sand.soil[0].n, &fp, f->cs,
                                   f->fs, &m, &wr), 0);
  char what[256];
  if (!same_bits(&got.metrics, &got.wrench, &m, &wr, what, sizeof what)) {
    print_error("%s\n", what);
    fail();
  }
  assert_true(m.volume > 0);
}

typedef struct CommitArg {
  const char* url;
  const char* session;
  const tvClientState* s;
  int commits, failures;
} CommitArg;

static void* commit_thread(void* p) {
  CommitArg* a = p;
  tvError err;
  tvClient* c = tv_client_create(a->url, NULL, &err);
  tvClientBatch b = {NULL, a->session, NULL, NULL, -1, 1, a->s};
  for (int k = 0; k < a->commits; k++) {
    tvClientResult r;
    if (!c || tv_client_commit(c, &b, 0.01, 0, &r, NULL, &err) != TV_OK) a->failures++;
  }
  tv_client_destroy(c);
  return NULL;
}

/* sessions: each its own soil; commits serialised; the library's commit, bit for bit */
static void sessions(void** state) {
  Fx* f = *state;
  create_objects(f);
  tvError err;
  char a[80], b[80], cc[80];
  assert_int_equal(tv_client_create_object(f->c, "/v1/sessions", "{\"terrain\":\"flat\"}", a, sizeof a, &err), TV_OK);
  assert_int_equal(tv_client_create_object(f->c, "/v1/sessions", "{\"terrain\":\"flat\",\"soil\":\"dry_sand\"}", b,
                                           sizeof b, &err), TV_OK);
  assert_string_not_equal(a, b);
  tvClientState s = state_at(f->flat, "cyl", 0.125, 0.0, 0.0, 0.02, 0, 0.2, 0);
  tvForceParams fp = tv_force_params_default();
  // the library: a copy of the terrain, one committed step
  tvTerrain* ref = tv_terrain_clone(f->flat, &err);
  assert_non_null(ref);
  tvVolumeMetrics m0, m1;
  tvWrench w0, w1;
  assert_int_equal(reference_state(ref, &f->sand, f->cyl, &s.pose, &s.motion, 1.1, &fp, f->cs, f->fs, &m0, &w0), 0);
  size_t nc;
  const tvContactColumn* cols = tv_contact_columns(f->cs, &nc);
  tvSoilBalance bal;
  memset(&bal, 0, sizeof bal);
  assert_int_equal(tv_wheel_commit(ref, &f->sand, f->cyl, &s.pose, &s.motion, &m0, cols, nc, &fp, 0.01, 0,
                                   f->fs, &bal, &err), TV_OK);
  tv_soil_step_end(ref);
  assert_int_equal(reference_state(ref, &f->sand, f->cyl, &s.pose, &s.motion, 1.1, &fp, f->cs, f->fs, &m1, &w1), 0);
  assert_true(m1.volume < m0.volume); /* the rut: less of the wheel is below the surface */
  // the server: commit on a, then query a, b and the terrain itself
  tvClientBatch ba = {NULL, a, NULL, NULL, -1, 1, &s};
  tvClientResult r;
  long step = 0;
  assert_int_equal(tv_client_commit(f->c, &ba, 0.01, 0, &r, &step, &err), TV_OK);
  assert_int_equal(step, 1);
  char what[256];
  assert_true(same_bits(&r.metrics, &r.wrench, &m0, &w0, what, sizeof what));
  assert_memory_equal(&r.balance.removed, &bal.removed, sizeof bal.removed);
  assert_true(bal.removed > 0);
  assert_int_equal(tv_client_contact(f->c, &ba, &r, &err), TV_OK);
  if (!same_bits(&r.metrics, &r.wrench, &m1, &w1, what, sizeof what)) print_error("after commit: %s\n", what), fail();
  tvClientBatch bb = {NULL, b, NULL, NULL, -1, 1, &s};
  assert_int_equal(tv_client_contact(f->c, &bb, &r, &err), TV_OK);
  assert_true(same_bits(&r.metrics, &r.wrench, &m0, &w0, what, sizeof what));
  tvClientBatch bt = {"flat", NULL, NULL, NULL, -1, 1, &s};
  assert_int_equal(tv_client_contact(f->c, &bt, &r, &err), TV_OK);
  assert_true(same_bits(&r.metrics, &r.wrench, &m0, &w0, what, sizeof what));
  // the rut in a's heights, none in b's, float for float with the library's
  long st;
  json_t* j = call(f, "GET", "/v1/sessions/X/heights?i0=90&j0=100&ni=20&nj=1", NULL, &st);
  assert_int_equal(st, 404);
  json_decref(j);
  char path[200];
  snprintf(path, sizeof path, "/v1/sessions/%s/heights?i0=90&j0=100&ni=20&nj=1", a);
  j = call(f, "GET", path, NULL, &st);
  assert_int_equal(st, 200);
  const float* hr = tv_terrain_heights_const(ref);
  double deepest = 0;
  for (int i = 0; i < 20; i++) {
    double got = json_real_value(json_array_get(json_object_get(j, "values"), (size_t)i));
    double want = hr[100 * 200 + 90 + i];
    assert_memory_equal(&got, &want, sizeof got);
    deepest = fmin(deepest, got);
  }
  assert_true(deepest < -0.005);
  json_decref(j);
  snprintf(path, sizeof path, "/v1/sessions/%s/heights?i0=90&j0=100&ni=20&nj=1", b);
  j = call(f, "GET", path, NULL, &st);
  for (int i = 0; i < 20; i++) assert_true(json_real_value(json_array_get(json_object_get(j, "values"), (size_t)i)) == 0.0);
  json_decref(j);
  // 4 clients x 5 commits of one state on session c: the same soil as 20 commits in a row
  assert_int_equal(tv_client_create_object(f->c, "/v1/sessions", "{\"terrain\":\"flat\"}", cc, sizeof cc, &err), TV_OK);
  CommitArg ca[4];
  pthread_t th[4];
  for (int k = 0; k < 4; k++) {
    ca[k] = (CommitArg){f->sp.url, cc, &s, 5, 0};
    pthread_create(&th[k], NULL, commit_thread, &ca[k]);
  }
  for (int k = 0; k < 4; k++) {
    pthread_join(th[k], NULL);
    assert_int_equal(ca[k].failures, 0);
  }
  tvTerrain* ref2 = tv_terrain_clone(f->flat, &err);
  for (int k = 0; k < 20; k++) {
    tvVolumeMetrics m;
    tvWrench w;
    assert_int_equal(reference_state(ref2, &f->sand, f->cyl, &s.pose, &s.motion, 1.1, &fp, f->cs, f->fs, &m, &w), 0);
    cols = tv_contact_columns(f->cs, &nc);
    assert_int_equal(tv_wheel_commit(ref2, &f->sand, f->cyl, &s.pose, &s.motion, &m, cols, nc, &fp, 0.01, 0, f->fs,
                                     NULL, &err), TV_OK);
    tv_soil_step_end(ref2);
  }
  snprintf(path, sizeof path, "/v1/sessions/%s/heights?i0=60&j0=70&ni=80&nj=60", cc);
  j = call(f, "GET", path, NULL, &st);
  assert_int_equal(st, 200);
  const float* h2 = tv_terrain_heights_const(ref2);
  for (int jj = 0; jj < 60; jj++)
    for (int ii = 0; ii < 80; ii++) {
      double got = json_real_value(json_array_get(json_object_get(j, "values"), (size_t)(jj * 80 + ii)));
      double want = h2[(size_t)(70 + jj) * 200 + (size_t)(60 + ii)];
      assert_memory_equal(&got, &want, sizeof got);
    }
  json_decref(j);
  snprintf(path, sizeof path, "/v1/sessions/%s", cc);
  j = call(f, "GET", path, NULL, &st);
  assert_int_equal(json_integer_value(json_object_get(j, "commits")), 20);
  assert_int_equal(json_integer_value(json_object_get(j, "soil_step")), 20);
  json_decref(j);
  // closing: gone; deleting the terrain leaves an open session whole
  assert_int_equal(tv_client_delete(f->c, path, &err), TV_OK);
  must(f, "GET", path, NULL, 404);
  must(f, "POST", "/v1/terrains", "{\"id\":\"gone\",\"kind\":\"flat\",\"size\":[1,1],\"cell\":0.005}", 201);
  assert_int_equal(tv_client_create_object(f->c, "/v1/sessions", "{\"terrain\":\"gone\"}", cc, sizeof cc, &err), TV_OK);
  assert_int_equal(tv_client_delete(f->c, "/v1/terrains/gone", &err), TV_OK);
  tvClientBatch bg = {NULL, cc, NULL, NULL, -1, 1, &s};
  assert_int_equal(tv_client_contact(f->c, &bg, &r, &err), TV_OK);
  assert_true(same_bits(&r.metrics, &r.wrench, &m0, &w0, what, sizeof what));
  tv_terrain_destroy(ref);
  tv_terrain_destroy(ref2);
}

static void session_expiry(void** state) {
  Fx* f = *state;
  create_objects(f);
  tvError err;
  char id[80], path[160];
  assert_int_equal(tv_client_create_object(f->c, "/v1/sessions", "{\"terrain\":\"flat\",\"idle_timeout\":0.3}",
                                           id, sizeof id, &err), TV_OK);
  snprintf(path, sizeof path, "/v1/sessions/%s", id);
  must(f, "GET", path, NULL, 200);
  sleep(2); /* the server sweeps once a second */
  must(f, "GET", path, NULL, 404);
  // a timeout above the server's cap is refused, naming the field
  long st;
  json_t* j = call(f, "POST", "/v1/sessions", "{\"terrain\":\"flat\",\"idle_timeout\":1e6}", &st);
  assert_int_equal(st, 400);
  assert_string_equal(json_string_value(json_object_get(json_object_get(j, "error"), "field")), "idle_timeout");
  json_decref(j);
}

typedef struct Bad {
  const char *method, *path, *body;
  long status;
  const char* field; /* expected "field", NULL: not checked */
} Bad;

static void bad_requests(void** state) {
  Fx* f = *state;
  create_objects(f);
  const char* st0 = "{\"wheel\":\"cyl\",\"pose\":{\"pos\":[0,0,0.11],\"quat\":[1,0,0,0]}}";
  char over_batch[8192], deep[512], big[300000];
  int k = snprintf(over_batch, sizeof over_batch, "{\"terrain\":\"flat\",\"states\":[");
  for (int q = 0; q < 65; q++) k += snprintf(over_batch + k, sizeof over_batch - (size_t)k, "%s%s", q ? "," : "", st0);
  snprintf(over_batch + k, sizeof over_batch - (size_t)k, "]}");
  k = snprintf(deep, sizeof deep, "{\"terrain\":\"flat\",\"states\":");
  for (int q = 0; q < 40; q++) deep[k++] = '[';
  for (int q = 0; q < 40; q++) deep[k++] = ']';
  snprintf(deep + k, sizeof deep - (size_t)k, "}");
  memset(big, ' ', sizeof big);
  memcpy(big, "{\"terrain\":\"flat\",\"states\":[]", 28);
  big[sizeof big - 2] = '}';
  big[sizeof big - 1] = 0;
  const Bad bad[] = {
      {"POST", "/v1/contact", big, 413, "body"},
      {"POST", "/v1/contact", over_batch, 413, "states"},
      {"POST", "/v1/contact", deep, 400, NULL},
      {"POST", "/v1/contact", "{\"terrain\":\"flat\",\"states\":[{\"wheel\":\"cyl\",\"pose\":{\"pos\":[0,0,NaN],\"quat\":[1,0,0,0]}}]}", 400, "states[0].pose.pos[2]"},
      {"POST", "/v1/contact", "{\"terrain\":\"flat\",\"states\":[{\"wheel\":\"cyl\",\"pose\":{\"pos\":[0,1e400,0],\"quat\":[1,0,0,0]}}]}", 400, "states[0].pose.pos[1]"},
      {"POST", "/v1/contact", "{\"terrain\":\"flat\",\"states\":[{\"wheel\":\"cyl\",\"pose\":{\"pos\":[0,0,0.1],\"quat\":[1,0,0,0]},\"vel\":-Infinity}]}", 400, "states[0].vel"},
      {"POST", "/v1/contact", "{\"terrain\":\"flat\",\"states\":[{\"wheel\":\"cyl\",\"pose\":{\"pos\":[0,0,0.1],\"quat\":[1,0,0,0]},\"vel\":\"fast\"}]}", 400, "states[0].vel"},
      {"POST", "/v1/contact", "{\"terrain\":\"flat\",\"states\":[{\"wheel\":\"cyl\",\"pose\":{\"pos\":[0,0],\"quat\":[1,0,0,0]}}]}", 400, "states[0].pose.pos"},
      {"POST", "/v1/contact", "{\"terrain\":\"flat\",\"states\":[{\"wheel\":\"cyl\",\"pose\":{\"pos\":[0,0,0.1],\"quat\":[2,0,0,0]}}]}", 400, "states[0].pose.quat"},
      {"POST", "/v1/contact", "{\"terrain\":\"flat\",\"states\":[{\"wheel\":\"cyl\",\"pose\":{\"pos\":[0,0,0.1]}}]}", 400, "states[0].pose"},
      {"POST", "/v1/contact", "{\"terrain\":\"flat\",\"states\":[{\"wheel\":\"nope\",\"pose\":{\"pos\":[0,0,0.1],\"quat\":[1,0,0,0]}}]}", 404, "states[0].wheel"},
      {"POST", "/v1/contact", "{\"terrain\":\"flat\",\"states\":[{\"wheel\":\"cyl\",\"pose\":{\"pos\":[0,0,0.1],\"quat\":[1,0,0,0]},\"speed\":3}]}", 400, "states[0].speed"},
      {"POST", "/v1/contact", "{\"terrain\":\"nope\",\"states\":[]}", 404, "terrain"},
      {"POST", "/v1/contact", "{\"terrain\":\"flat\",\"states\":[]}", 400, "states"},
      {"POST", "/v1/contact", "{\"terrain\":\"flat\",\"session\":\"x\",\"states\":[]}", 400, "terrain"},
      {"POST", "/v1/contact", "{\"terrain\":\"flat\",\"soil\":\"mud\",\"states\":[]}", 400, "soil"},
      {"POST", "/v1/contact", "{\"terrain\":\"flat\",\"soil\":{\"n\":9},\"states\":[]}", 400, "soil"},
      {"POST", "/v1/contact", "{\"terrain\":\"flat\",\"force\":{\"model\":\"magic\"},\"states\":[]}", 400, "force.model"},
      {"POST", "/v1/contact", "{\"terrain\":\"flat\",\"force\":{\"cv\":-1},\"states\":[]}", 400, "force.cv"},
      {"POST", "/v1/contact", "{\"terrain\":\"flat\",\"exponent\":true,\"states\":[]}", 400, "exponent"},
      {"POST", "/v1/contact", "{\"terrain\":\"flat\",\"terrain\":\"rough\",\"states\":[]}", 400, "terrain"},
      {"POST", "/v1/contact", "{\"terrain\":\"fl\\u0000at\"}", 400, "terrain"},
      {"POST", "/v1/contact", "{\"terrain\":\"\xff\xfe\"}", 400, NULL},
      {"POST", "/v1/contact", "{\"terrain\": \"flat\", \"states\": [", 400, NULL},
      {"POST", "/v1/contact", "[1,2,3]", 400, "body"},
      {"POST", "/v1/contact", "", 400, "body"},
      {"POST", "/v1/contact", "{\"terrain\":\"flat\",\"states\":[1]}", 400, "states[0]"},
      {"POST", "/v1/contact", "{\"terrain\":\"flat\",\"states\":[{\"wheel\":\"cyl\",\"pose\":{\"pos\":[0,0,0.1],\"quat\":[1,0,0,0]},\"omega\":[0,1,0],\"spin\":1}]}", 400, "states[0]"},
      {"POST", "/v1/contact", "{\"terrain\":\"flat\",\"states\":[{\"wheel\":\"cyl\",\"pose\":{\"pos\":[0,0,123456789012345678901234],\"quat\":[1,0,0,0]}}]}", 400, "states[0].pose.pos[2]"},
      {"POST", "/v1/terrains", "{\"kind\":\"flat\",\"size\":[100,100],\"cell\":0.001}", 400, "cell"},
      {"POST", "/v1/terrains", "{\"kind\":\"flat\",\"size\":[1,1],\"cell\":0}", 400, "cell"},
      {"POST", "/v1/terrains", "{\"kind\":\"volcano\",\"size\":[1,1],\"cell\":0.01}", 400, "kind"},
      {"POST", "/v1/terrains", "{\"kind\":\"rough\",\"size\":[1,1],\"cell\":0.01,\"octaves\":2.5}", 400, "octaves"},
      {"POST", "/v1/terrains", "{\"id\":\"flat\",\"kind\":\"flat\",\"size\":[1,1],\"cell\":0.01}", 409, "id"},
      {"POST", "/v1/terrains", "{\"id\":\"a/b\",\"kind\":\"flat\",\"size\":[1,1],\"cell\":0.01}", 400, "id"},
      {"POST", "/v1/wheels", "{\"kind\":\"cylinder\",\"radius\":-1,\"width\":0.1}", 400, "radius"},
      {"POST", "/v1/wheels", "{\"kind\":\"torus\",\"outer\":0.1,\"tube\":0.09}", 400, NULL},
      {"POST", "/v1/wheels", "{\"kind\":\"mesh\",\"file\":\"grouser_wheel.obj\",\"axle\":\"w\"}", 400, "axle"},
      {"GET", "/v1/terrains/rough/heights?i0=-1", NULL, 400, "i0"},
      {"GET", "/v1/terrains/rough/heights?ni=abc", NULL, 400, "ni"},
      {"GET", "/v1/terrains/rough/heights?layer=soil", NULL, 400, "layer"},
      {"GET", "/v1/terrains/rough/heights?evil=1", NULL, 400, "evil"},
      {"GET", "/v1/terrains/nope", NULL, 404, "id"},
      {"DELETE", "/v1/wheels/nope", NULL, 404, "id"},
      {"GET", "/v1/nothing", NULL, 404, NULL},
      {"PUT", "/v1/terrains", "{}", 405, NULL},
      {"POST", "/v1/sessions/nope/commit", "{\"dt\":0.01,\"states\":[]}", 404, "id"},
      {"POST", "/v1/sessions/nope/commit", "{\"states\":[]}", 400, "dt"},
      {"POST", "/v1/jobs", "{\"kind\":\"sim\"}", 400, "params.scenario"},
      {"POST", "/v1/jobs", "{\"kind\":\"sim\",\"params\":{\"scenario\":\"scenarios/settling.json\",\"variant\":9}}", 400, "params.variant"},
      {"POST", "/v1/jobs", "{\"kind\":\"sim\",\"params\":{\"scenario\":\"scenarios/escape.json\"}}", 403, "params.scenario"},
      {"POST", "/v1/jobs", "{\"kind\":\"sim\",\"params\":{\"scenario\":\"../settling.json\"}}", 400, "params.scenario"},
      {"POST", "/v1/jobs", "{\"kind\":\"bake\"}", 400, "kind"},
      {"POST", "/v1/jobs", "{\"kind\":\"wheel\",\"params\":{\"wheel\":\"cyl\",\"slips\":[2]}}", 400, "params.slips[0]"},
      {"POST", "/v1/jobs", "{\"kind\":\"wheel\",\"params\":{\"wheel\":\"nope\",\"slips\":[0]}}", 404, "params.wheel"},
      {"GET", "/v1/jobs/nope/files/x", NULL, 404, "id"},
  };
  for (size_t q = 0; q < sizeof bad / sizeof bad[0]; q++) {
    long st;
    json_t* j = call(f, bad[q].method, bad[q].path, bad[q].body, &st);
    const json_t* e = json_object_get(j, "error");
    const char* msg = json_string_value(json_object_get(e, "message"));
    const char* field = json_string_value(json_object_get(e, "field"));
    if (st != bad[q].status || !msg || !*msg || (bad[q].field && (!field || strcmp(field, bad[q].field)))) {
      print_error("case %zu %s %s: got %ld field '%s' message '%s', expected %ld field '%s'\n", q,
                  bad[q].method, bad[q].path, st, field ? field : "(none)", msg ? msg : "(none)",
                  bad[q].status, bad[q].field ? bad[q].field : "(any)");
      fail();
    }
    assert_int_equal(json_integer_value(json_object_get(e, "status")), st);
    json_decref(j);
  }
  // the deep one names where it went too deep
  long st;
  json_t* j = call(f, "POST", "/v1/contact", deep, &st);
  const char* field = json_string_value(json_object_get(json_object_get(j, "error"), "field"));
  assert_non_null(field);
  assert_true(strncmp(field, "states[0][0]", 12) == 0);
  json_decref(j);
  // the server still serves, and counted what it refused
  must(f, "GET", "/v1/health", NULL, 200);
  char* text = NULL;
  tvError err;
  assert_int_equal(tv_client_request(f->c, "GET", "/v1/metrics", NULL, &st, &text, &err), TV_OK);
  assert_non_null(strstr(text, "terravol_requests_total{route=\"/v1/contact\",status=\"413\"} 2"));
  free(text);
}

/* names never reach outside the data folder */
static void data_folder_confinement(void** state) {
  Fx* f = *state;
  const Bad cases[] = {
      {"POST", "/v1/wheels", "{\"kind\":\"mesh\",\"file\":\"../grouser_wheel.obj\"}", 400, "file"},
      {"POST", "/v1/wheels", "{\"kind\":\"mesh\",\"file\":\"sub/../../x.obj\"}", 400, "file"},
      {"POST", "/v1/wheels", "{\"kind\":\"mesh\",\"file\":\"/etc/passwd\"}", 400, "file"},
      {"POST", "/v1/wheels", "{\"kind\":\"mesh\",\"file\":\"escape.obj\"}", 403, "file"},
      {"POST", "/v1/wheels", "{\"kind\":\"mesh\",\"file\":\"missing.obj\"}", 404, "file"},
      {"POST", "/v1/wheels", "{\"kind\":\"mesh\",\"file\":\"sub\"}", 400, "file"},
      {"POST", "/v1/wheels", "{\"kind\":\"mesh\",\"file\":\"./grouser_wheel.obj\"}", 400, "file"},
      {"POST", "/v1/wheels", "{\"kind\":\"mesh\",\"file\":\"sub//x\"}", 400, "file"},
      {"POST", "/v1/terrains", "{\"kind\":\"file\",\"file\":\"../../../etc/passwd\"}", 400, "file"},
      {"POST", "/v1/terrains", "{\"kind\":\"file\",\"file\":\"escape.obj\"}", 403, "file"},
  };
  for (size_t q = 0; q < sizeof cases / sizeof cases[0]; q++) {
    long st;
    json_t* j = call(f, cases[q].method, cases[q].path, cases[q].body, &st);
    const char* field = json_string_value(json_object_get(json_object_get(j, "error"), "field"));
    if (st != cases[q].status || !field || strcmp(field, cases[q].field)) {
      print_error("case %zu: %ld field %s, expected %ld\n", q, st, field ? field : "-", cases[q].status);
      fail();
    }
    json_decref(j);
  }
  // a link that stays inside is followed
  must(f, "POST", "/v1/wheels", "{\"id\":\"via-link\",\"kind\":\"mesh\",\"file\":\"inside.obj\"}", 201);
  // a file inside the folder reaches the terrain reader: refused as not a terrain (or, on a
  // build without the reader, as not supported), never as a path problem
  long st;
  json_t* j = call(f, "POST", "/v1/terrains", "{\"kind\":\"file\",\"file\":\"grouser_wheel.obj\"}", &st);
  assert_true(st == 501 || st == 422);
  json_decref(j);
}

/* a client that sends half a request costs a socket until the timeout, nothing more */
static void slow_client(void** state) {
  Fx* f = *state;
  int fd[2];
  for (int k = 0; k < 2; k++) {
    fd[k] = socket(AF_INET, SOCK_STREAM, 0);
    struct sockaddr_in a;
    memset(&a, 0, sizeof a);
    a.sin_family = AF_INET;
    a.sin_port = htons((uint16_t)f->sp.port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    assert_int_equal(connect(fd[k], (struct sockaddr*)&a, sizeof a), 0);
  }
  // one stops inside its headers, the other inside its body
  const char* h1 = "POST /v1/contact HTTP/1.1\r\nHost: x\r\nContent-Le";
  const char* h2 = "POST /v1/contact HTTP/1.1\r\nHost: x\r\nContent-Length: 100\r\n\r\n{\"terr";
  assert_true(send(fd[0], h1, strlen(h1), 0) > 0);
  assert_true(send(fd[1], h2, strlen(h2), 0) > 0);
  double t0 = tv_now();
  for (int k = 0; k < 20; k++) must(f, "GET", "/v1/health", NULL, 200);
  assert_true(tv_now() - t0 < 1.0);
  // both are cut after the server's 2 s timeout
  for (int k = 0; k < 2; k++) {
    struct timeval tv = {6, 0};
    setsockopt(fd[k], SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    char buf[256];
    ssize_t r;
    while ((r = recv(fd[k], buf, sizeof buf, 0)) > 0) {
    }
    assert_true(r == 0 || (r < 0 && errno == ECONNRESET));
    close(fd[k]);
  }
  double waited = tv_now() - t0;
  assert_true(waited > 1.5 && waited < 6.0);
  must(f, "GET", "/v1/health", NULL, 200);
}

static json_t* wait_job(Fx* f, const char* path, double seconds) {
  double until = tv_now() + seconds;
  for (;;) {
    long st;
    json_t* j = call(f, "GET", path, NULL, &st);
    const char* s = json_string_value(json_object_get(j, "state"));
    if (s && strcmp(s, "queued") != 0 && strcmp(s, "running") != 0) return j;
    json_decref(j);
    if (tv_now() > until) return NULL;
    struct timespec ts = {0, 50 * 1000000L};
    nanosleep(&ts, NULL);
  }
}

/* a job: submitted, followed, its summary the library's run, its files whole; then deleted */
static void jobs(void** state) {
  Fx* f = *state;
  create_objects(f);
  tvError err;
  char id[64], path[160];
  assert_int_equal(tv_client_create_object(f->c, "/v1/jobs", "{\"kind\":\"wheel\",\"params\":{\"wheel\":\"cyl\","
                   "\"soil\":\"dry_sand\",\"slips\":[0,0.3,\"static\"],\"length\":0.2,\"cell\":0.01}}",
                   id, sizeof id, &err), TV_OK);
  snprintf(path, sizeof path, "/v1/jobs/%s", id);
  json_t* j = wait_job(f, path, 120);
  assert_non_null(j);
  assert_string_equal(json_string_value(json_object_get(j, "state")), "done");
  assert_true(json_real_value(json_object_get(j, "progress")) == 1.0);
  json_t* files = json_object_get(j, "files");
  assert_int_equal(json_array_size(files), 2);
  // the same rig runs in process
  tvRigSpec spec = tv_rig_spec_default();
  spec.wheel = f->cyl;
  spec.soil = f->sand.soil[0];
  spec.length = 0.2;
  spec.cell = 0.01;
  json_t* res = json_object_get(json_object_get(j, "summary"), "results");
  assert_int_equal(json_array_size(res), 3);
  double slips[3] = {0, 0.3, 0};
  for (int k = 0; k < 3; k++) {
    spec.slip = slips[k];
    spec.is_static = k == 2;
    tvRigResult rr;
    assert_int_equal(tv_rig_run(&spec, &rr, NULL, &err), TV_OK);
    json_t* e = json_array_get(res, (size_t)k);
    double sink = json_real_value(json_object_get(e, "sinkage"));
    double dp = json_real_value(json_object_get(e, "drawbar_pull"));
    assert_memory_equal(&sink, &rr.sinkage, sizeof sink);
    assert_memory_equal(&dp, &rr.drawbar_pull, sizeof dp);
  }
  // near the closed form of DESIGN.md (rigid wheel rolling on dry sand, 15.6 mm) at 1 cm cells
  assert_rel(json_real_value(json_object_get(json_array_get(res, 0), "sinkage")), 0.015606, 0.1);
  json_decref(j);
  char* text = NULL;
  long st;
  snprintf(path, sizeof path, "/v1/jobs/%s/files/wheel.csv", id);
  assert_int_equal(tv_client_request(f->c, "GET", path, NULL, &st, &text, &err), TV_OK);
  assert_int_equal(st, 200);
  assert_true(strncmp(text, "slip,static,sinkage_m", 21) == 0);
  int lines = 0;
  for (char* p = text; *p; p++) lines += *p == '\n';
  assert_int_equal(lines, 4);
  free(text);
  snprintf(path, sizeof path, "/v1/jobs/%s/files/..%%2Fwheel.csv", id);
  must(f, "GET", path, NULL, 404);
  char dir[512];
  snprintf(dir, sizeof dir, "%s/jobs/%s/summary.json", f->data, id);
  struct stat sb;
  assert_int_equal(stat(dir, &sb), 0);
  snprintf(path, sizeof path, "/v1/jobs/%s", id);
  assert_int_equal(tv_client_delete(f->c, path, &err), TV_OK);
  assert_int_not_equal(stat(dir, &sb), 0);
  must(f, "GET", path, NULL, 404);
}

typedef struct SimTally {
  long rows;
  tvSimRecord last;
} SimTally;

static int tally(void* user, const tvSimRecord* r) {
  SimTally* t = user;
  t->rows++;
  t->last = *r;
  return 0;
}

/* a terravol sim scenario as a job: followed to the end, its summary the library's own run */
static void sim_job(void** state) {
  Fx* f = *state;
  tvError err;
  char id[64], path[160];
  assert_int_equal(tv_client_create_object(f->c, "/v1/jobs", "{\"kind\":\"sim\",\"params\":{\"scenario\":"
                   "\"scenarios/settling.json\",\"variant\":\"rigid\",\"duration\":0.1}}", id, sizeof id, &err),
                   TV_OK);
  snprintf(path, sizeof path, "/v1/jobs/%s", id);
  json_t* j = wait_job(f, path, 120);
  assert_non_null(j);
  if (strcmp(json_string_value(json_object_get(j, "state")), "done") != 0)
    print_error("%s\n", json_string_value(json_object_get(j, "message"))), fail();
  json_t* files = json_object_get(j, "files");
  assert_int_equal(json_array_size(files), 3);
  assert_string_equal(json_string_value(json_array_get(files, 2)), "terrain.tvt");
  json_t* sum = json_object_get(j, "summary");
  assert_string_equal(json_string_value(json_object_get(sum, "status")), "ok");
  // the library: the same scenario, variant and duration, on the spec's flat ground
  char scen[512];
  snprintf(scen, sizeof scen, "%s/scenarios/settling.json", f->data);
  tvSimSpec spec;
  tvModel* model = NULL;
  char label[64], terrain[4096];
  assert_int_equal(tv_sim_load(scen, 0, &spec, &model, label, sizeof label, terrain, sizeof terrain, &err), TV_OK);
  assert_string_equal(label, "rigid");
  assert_non_null(strstr(terrain, "flat:size=60x5,cell=0.05,origin=-15,-2.5"));
  tvGrid g = grid_rule(60, 5, 0.05);
  g.x0 = -15;
  g.y0 = -2.5;
  tvTerrain* t = tv_terrain_make_flat(&g, 0.0, &err);
  spec.duration = 0.1;
  spec.threads = 1;
  SimTally tl;
  memset(&tl, 0, sizeof tl);
  tvSimSummary ref;
  assert_int_equal(tv_sim_run(&spec, model, t, tally, &tl, &ref, &err), TV_OK);
  for (int k = 0; k < 3; k++) {
    double got = json_real_value(json_array_get(json_object_get(sum, "final_position"), (size_t)k));
    assert_memory_equal(&got, &ref.final_position[k], sizeof got);
  }
  double dist = json_real_value(json_object_get(sum, "distance"));
  assert_memory_equal(&dist, &ref.distance, sizeof dist);
  assert_true(ref.distance > 0.5); /* it rolled at 7.4 m/s */
  assert_int_equal(json_integer_value(json_object_get(sum, "rows")), tl.rows);
  json_decref(j);
  // the time series: a header and one row per sample, the last one the library's last sample
  char* text = NULL;
  long st;
  snprintf(path, sizeof path, "/v1/jobs/%s/files/timeseries.csv", id);
  assert_int_equal(tv_client_request(f->c, "GET", path, NULL, &st, &text, &err), TV_OK);
  assert_int_equal(st, 200);
  long lines = 0;
  for (char* p = text; *p; p++) lines += *p == '\n';
  assert_int_equal(lines, tl.rows + 1);
  char* last = text + strlen(text) - 1;
  while (last > text && last[-1] != '\n') last--;
  double t_last = strtod(last, &last), x_last = strtod(last + 1, NULL);
  assert_memory_equal(&t_last, &tl.last.t, sizeof t_last);
  assert_memory_equal(&x_last, &tl.last.pos[0], sizeof x_last);
  free(text);
  tv_terrain_destroy(t);
  tv_model_destroy(model);
  tv_sim_spec_release(&spec);
  // a long run, cancelled: its folder goes once the run has stopped
  assert_int_equal(tv_client_create_object(f->c, "/v1/jobs", "{\"kind\":\"sim\",\"params\":{\"scenario\":"
                   "\"scenarios/settling.json\",\"duration\":30}}", id, sizeof id, &err), TV_OK);
  snprintf(path, sizeof path, "/v1/jobs/%s", id);
  for (int k = 0; k < 200; k++) {
    j = call(f, "GET", path, NULL, &st);
    int running = json_real_value(json_object_get(j, "done")) > 0;
    json_decref(j);
    if (running) break;
    struct timespec ts = {0, 50 * 1000000L};
    nanosleep(&ts, NULL);
  }
  assert_int_equal(tv_client_delete(f->c, path, &err), TV_OK);
  char dir[512];
  snprintf(dir, sizeof dir, "%s/jobs/%s", f->data, id);
  struct stat sb;
  int gone = 0;
  for (int k = 0; k < 200 && !gone; k++) {
    gone = stat(dir, &sb) != 0;
    struct timespec ts = {0, 50 * 1000000L};
    nanosleep(&ts, NULL);
  }
  assert_true(gone);
}

/* the Python example (standard library only) against this server, checked bit for bit */
static void python_example(void** state) {
  Fx* f = *state;
  char cmd[1024], out[65536];
  snprintf(cmd, sizeof cmd, "%s %s/client/terravol_client.py --url %s --demo", TV_PYTHON, TV_SOURCE_DIR,
           f->sp.url);
  FILE* p = popen(cmd, "r");
  assert_non_null(p);
  size_t n = fread(out, 1, sizeof out - 1, p);
  out[n] = 0;
  assert_int_equal(pclose(p), 0);
  json_error_t je;
  json_t* j = json_loads(out, 0, &je);
  assert_non_null(j);
  json_t* ts = json_object_get(j, "terrain_spec");
  json_t* size = json_object_get(ts, "size");
  tvGrid g = grid_rule(json_real_value(json_array_get(size, 0)), json_real_value(json_array_get(size, 1)),
                       json_real_value(json_object_get(ts, "cell")));
  tvRoughSpec rs = {0, json_real_value(json_object_get(ts, "rms")), json_real_value(json_object_get(ts, "wavelength")),
                    (int)json_integer_value(json_object_get(ts, "octaves")),
                    json_real_value(json_object_get(ts, "persistence")),
                    (uint64_t)json_integer_value(json_object_get(ts, "seed"))};
  tvError err;
  tvTerrain* t = tv_terrain_make_rough(&g, &rs, &err);
  assert_non_null(t);
  assert_int_equal(tv_soil_prepare(t, &err), TV_OK);
  json_t* states = json_object_get(json_object_get(j, "request"), "states");
  json_t* results = json_object_get(json_object_get(j, "response"), "results");
  assert_int_equal(json_array_size(states), json_array_size(results));
  tvForceParams fp = tv_force_params_default();
  for (size_t k = 0; k < json_array_size(states); k++) {
    json_t* s = json_array_get(states, k);
    const char* wid = json_string_value(json_object_get(s, "wheel"));
    json_t* ws = json_object_get(json_object_get(j, "wheels"), wid);
    const char* kind = json_string_value(json_object_get(ws, "kind"));
    tvWheel* w = strcmp(kind, "cylinder") == 0
                     ? tv_wheel_create_cylinder(json_real_value(json_object_get(ws, "radius")),
                                                json_real_value(json_object_get(ws, "width")), &err)
                     : tv_wheel_create_torus(json_real_value(json_object_get(ws, "outer")),
                                             json_real_value(json_object_get(ws, "tube")), &err);
    assert_non_null(w);
    tvPose pose;
    tvWheelMotion mo;
    json_t* pj = json_object_get(s, "pose");
    for (int q = 0; q < 3; q++) {
      pose.pos[q] = json_number_value(json_array_get(json_object_get(pj, "pos"), (size_t)q));
      mo.vel[q] = json_number_value(json_array_get(json_object_get(s, "vel"), (size_t)q));
      mo.omega[q] = json_number_value(json_array_get(json_object_get(s, "omega"), (size_t)q));
    }
    for (int q = 0; q < 4; q++) pose.quat[q] = json_number_value(json_array_get(json_object_get(pj, "quat"), (size_t)q));
    tvVolumeMetrics m;
    tvWrench wr;
    assert_int_equal(reference_state(t, &f->sand, w, &pose, &mo, f->sand.soil[0].n, &fp, f->cs, f->fs, &m, &wr), 0);
    json_t* wrap = json_pack("{s:[O]}", "results", json_array_get(results, k));
    char* one = json_dumps(wrap, JSON_REAL_PRECISION(17));
    json_decref(wrap);
    tvClientResult got;
    assert_int_equal(tv_client_parse_results(one, 1, &got, &err), TV_OK);
    free(one);
    char what[256];
    if (!same_bits(&got.metrics, &got.wrench, &m, &wr, what, sizeof what)) print_error("python state %zu: %s\n", k, what), fail();
    if (k == 0) assert_true(m.volume > 0);
    tv_wheel_destroy(w);
  }
  // the commit left a rut that the session's next query sees
  assert_int_equal(json_integer_value(json_object_get(j, "session_step")), 1);
  assert_true(json_real_value(json_object_get(j, "volume_after_commit")) <
              json_real_value(json_object_get(j, "volume_before")));
  json_decref(j);
  tv_terrain_destroy(t);
}

/* a token: every request must carry it; a non-loopback address needs one */
static void token_required(void** state) {
  Fx* f = *state;
  char tok[512], cmd[1024];
  snprintf(tok, sizeof tok, "%s/token", f->data);
  FILE* tf = fopen(tok, "w");
  assert_non_null(tf);
  fputs("s3cret-token-0123456789\n", tf);
  fclose(tf);
  chmod(tok, 0600);
  ServerProc sp;
  char args[600];
  snprintf(args, sizeof args, "--token-file %s --threads 1", tok);
  assert_int_equal(serve_start(&sp, args), 0);
  tvError err;
  tvClient* none = tv_client_create(sp.url, NULL, &err);
  tvClient* wrong = tv_client_create(sp.url, "s3cret-token-0123456780", &err);
  tvClient* shorter = tv_client_create(sp.url, "s3cret-token", &err);
  tvClient* right = tv_client_create(sp.url, "s3cret-token-0123456789", &err);
  long st;
  char* ans;
  tvClient* refused[3] = {none, wrong, shorter};
  for (int k = 0; k < 3; k++) {
    assert_int_equal(tv_client_request(refused[k], "GET", "/v1/health", NULL, &st, &ans, &err), TV_OK);
    assert_int_equal(st, 401);
    assert_non_null(strstr(ans, "Authorization"));
    free(ans);
  }
  assert_int_equal(tv_client_request(right, "GET", "/v1/health", NULL, &st, &ans, &err), TV_OK);
  assert_int_equal(st, 200);
  free(ans);
  // the Python example with the token file
  snprintf(cmd, sizeof cmd, "%s %s/client/terravol_client.py --url %s --token-file %s >/dev/null", TV_PYTHON,
           TV_SOURCE_DIR, sp.url, tok);
  assert_int_equal(system(cmd), 0);
  tv_client_destroy(none);
  tv_client_destroy(wrong);
  tv_client_destroy(shorter);
  tv_client_destroy(right);
  assert_int_equal(serve_stop(&sp, 10, NULL, 0), 0);
  // other machines only with a token; a short token is refused
  snprintf(cmd, sizeof cmd, "%s serve --listen 0.0.0.0:0 2>/dev/null", TV_TOOL);
  int rc = system(cmd);
  assert_true(WIFEXITED(rc) && WEXITSTATUS(rc) == 2);
  tf = fopen(tok, "w");
  fputs("short\n", tf);
  fclose(tf);
  snprintf(cmd, sizeof cmd, "%s serve --listen 127.0.0.1:0 --token-file %s 2>/dev/null", TV_TOOL, tok);
  rc = system(cmd);
  assert_true(WIFEXITED(rc) && WEXITSTATUS(rc) != 0);
}

typedef struct Flight {
  const char* url;
  const char* body;
  long status;
  size_t len;
  int complete;
} Flight;

static void* flight(void* p) {
  Flight* fl = p;
  tvError err;
  tvClient* c = tv_client_create(fl->url, NULL, &err);
  char* ans = NULL;
  if (c && tv_client_request(c, "POST", "/v1/contact", fl->body, &fl->status, &ans, &err) == TV_OK && ans) {
    fl->len = strlen(ans);
    json_error_t je;
    json_t* j = json_loads(ans, 0, &je);
    fl->complete = j && json_array_size(json_object_get(j, "results")) == 64;
    json_decref(j);
  }
  free(ans);
  tv_client_destroy(c);
  return NULL;
}

/* SIGTERM while a long batch runs: it is answered in full, then the server exits 0 */
static void sigterm_in_flight(void** state) {
  (void)state;
  char dir[256], args[600];
  assert_int_equal(scratch_dir(dir, sizeof dir, "term"), 0);
  char p[512];
  snprintf(p, sizeof p, "%s/grouser_wheel.obj", dir);
  assert_int_equal(copy_file(TV_MESH_DIR "/grouser_wheel.obj", p), 0);
  snprintf(args, sizeof args, "--data %s --threads 1 --io-threads 1", dir);
  ServerProc sp;
  assert_int_equal(serve_start(&sp, args), 0);
  tvError err;
  tvClient* c = tv_client_create(sp.url, NULL, &err);
  assert_int_equal(tv_client_create_object(c, "/v1/terrains", "{\"id\":\"t\",\"kind\":\"flat\",\"size\":[1,1],\"cell\":0.001}",
                                           NULL, 0, &err), TV_OK);
  assert_int_equal(tv_client_create_object(c, "/v1/wheels", "{\"id\":\"g\",\"kind\":\"mesh\",\"file\":\"grouser_wheel.obj\"}",
                                           NULL, 0, &err), TV_OK);
  // a job that is still running at the signal
  char job[64];
  assert_int_equal(tv_client_create_object(c, "/v1/jobs", "{\"kind\":\"wheel\",\"params\":{\"wheel\":\"g\",\"slips\":"
                   "[0,0.1,0.2,0.3,0.4,0.5],\"length\":1.0,\"cell\":0.005}}", job, sizeof job, &err), TV_OK);
  static char body[64 * 160 + 64];
  int k = snprintf(body, sizeof body, "{\"terrain\":\"t\",\"states\":[");
  for (int q = 0; q < 64; q++)
    k += snprintf(body + k, sizeof body - (size_t)k, "%s{\"wheel\":\"g\",\"pose\":{\"pos\":[%g,0,0.23],\"euler\":[0,%g,0]},"
                  "\"vel\":[0.1,0,0],\"spin\":0.5}", q ? "," : "", -0.3 + 0.01 * q, 0.1 * q);
  snprintf(body + k, sizeof body - (size_t)k, "]}");
  // how long the batch takes, to send the signal inside it
  double t0 = tv_now();
  long st;
  char* ans = NULL;
  assert_int_equal(tv_client_request(c, "POST", "/v1/contact", body, &st, &ans, &err), TV_OK);
  assert_int_equal(st, 200);
  free(ans);
  double dur = tv_now() - t0;
  Flight fl = {sp.url, body, 0, 0, 0};
  pthread_t th;
  pthread_create(&th, NULL, flight, &fl);
  struct timespec ts = {0, (long)(fmin(0.4, 0.3 * dur) * 1e9)};
  nanosleep(&ts, NULL);
  char rest[4096];
  int code = serve_stop(&sp, 60, rest, sizeof rest);
  pthread_join(th, NULL);
  printf("batch of 64 took %.3f s; signal %.3f s into it\n", dur, fmin(0.4, 0.3 * dur));
  assert_int_equal(code, 0);
  assert_int_equal(fl.status, 200);
  assert_true(fl.complete);
  assert_non_null(strstr(rest, "stopped after"));
  // after the stop: nothing listens, and the job left no half-written file
  assert_int_equal(tv_client_request(c, "GET", "/v1/health", NULL, &st, &ans, &err), TV_ERR_IO);
  tv_client_destroy(c);
  char cmd[700];
  snprintf(cmd, sizeof cmd, "test -z \"$(find %s/jobs -name '*.tmp.*')\"", dir);
  assert_int_equal(system(cmd), 0);
  remove_tree(dir);
}

/* the main server stops on SIGTERM with status 0 */
static void stops_cleanly(void** state) {
  Fx* f = *state;
  char rest[4096];
  assert_int_equal(serve_stop(&f->sp, 20, rest, sizeof rest), 0);
  assert_non_null(strstr(rest, "SIGTERM: finishing the requests in flight"));
  assert_non_null(strstr(rest, "stopped after"));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(health_and_metrics),   cmocka_unit_test(grid_as_documented),
      cmocka_unit_test(batch_bit_identical),  cmocka_unit_test(euler_and_spin),
      cmocka_unit_test(sessions),             cmocka_unit_test(session_expiry),
      cmocka_unit_test(bad_requests),         cmocka_unit_test(data_folder_confinement),
      cmocka_unit_test(slow_client),          cmocka_unit_test(jobs),
      cmocka_unit_test(sim_job),
      cmocka_unit_test(python_example),       cmocka_unit_test(token_required),
      cmocka_unit_test(sigterm_in_flight),    cmocka_unit_test(stops_cleanly),
  };
  return cmocka_run_group_tests(tests, group_setup, group_teardown);
}
