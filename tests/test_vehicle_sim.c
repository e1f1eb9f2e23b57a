/* test_vehicle_sim.c: the simulation loop (vehicle_sim.c) and scenarios (vehicle_scenario.c)
 * on real terrains and real contact queries: a cart dropped on rock comes to rest at its wheel
 * radius; driving on soil leaves ruts while rock cells keep their heights to the bit; a 10x
 * tighter tolerance moves the end point by less than 1 cm; blending the contact's jump at a
 * macro step agrees with holding it, in fewer CVODE steps; an integrator failure names the
 * time and the state and keeps the samples sent before it; scenario fields are checked. */
#define _POSIX_C_SOURCE 200809L
#include <string.h>
#include <unistd.h>

#include "test_util.h"
#include "tv_vehicle.h"

/* a 440 kg cart: four cylinder wheels R 0.3 m, b 0.2 m, track 1.2 m, wheel base 1.6 m */
static const char* CART =
    "{\"name\": \"cart\", \"gravity\": [0, 0, -9.81], \"bodies\": ["
    "{\"name\": \"chassis\", \"mass\": 360, \"inertia\": [40, 80, 100]},"
    "{\"name\": \"w_fl\", \"parent\": \"chassis\", \"joint\": \"revolute\", \"pos\": [0.8, 0.6, 0],"
    " \"axis\": [0, 1, 0], \"coord\": \"spin_fl\", \"mass\": 20, \"inertia\": [0.5, 0.9, 0.5],"
    " \"wheel\": {\"shape\": \"cylinder:radius=0.3,width=0.2\"}},"
    "{\"name\": \"w_fr\", \"parent\": \"chassis\", \"joint\": \"revolute\", \"pos\": [0.8, -0.6, "
    "0],"
    " \"axis\": [0, 1, 0], \"coord\": \"spin_fr\", \"mass\": 20, \"inertia\": [0.5, 0.9, 0.5],"
    " \"wheel\": {\"shape\": \"cylinder:radius=0.3,width=0.2\"}},"
    "{\"name\": \"w_rl\", \"parent\": \"chassis\", \"joint\": \"revolute\", \"pos\": [-0.8, 0.6, "
    "0],"
    " \"axis\": [0, 1, 0], \"coord\": \"spin_rl\", \"mass\": 20, \"inertia\": [0.5, 0.9, 0.5],"
    " \"wheel\": {\"shape\": \"cylinder:radius=0.3,width=0.2\"}},"
    "{\"name\": \"w_rr\", \"parent\": \"chassis\", \"joint\": \"revolute\", \"pos\": [-0.8, -0.6, "
    "0],"
    " \"axis\": [0, 1, 0], \"coord\": \"spin_rr\", \"mass\": 20, \"inertia\": [0.5, 0.9, 0.5],"
    " \"wheel\": {\"shape\": \"cylinder:radius=0.3,width=0.2\"}}],"
    " \"drives\": {\"spin_*\": {\"type\": \"rate\", \"func\": \"constant\", \"a\": %g}}}";

static tvModel* cart(double spin_rate) {
  char text[4096];
  snprintf(text, sizeof text, CART, spin_rate);
  tvError err;
  tvModel* m = tv_model_from_json(text, "cart", &err);
  if (!m) print_error("%s\n", err.msg);
  assert_non_null(m);
  assert_int_equal(tv_model_resolve_wheels(m, ".", &err), TV_OK);
  return m;
}

static tvTerrain* ground(double length, double cell, int rock) {
  tvError err;
  tvGrid g = {(int32_t)(length / cell), (int32_t)(3.0 / cell), cell, -1.5, -1.5};
  tvTerrain* t = tv_terrain_make_flat(&g, 0.0, &err);
  assert_non_null(t);
  assert_int_equal(tv_soil_prepare(t, &err), TV_OK);
  if (rock)
    memset(tv_terrain_layer(t, TV_LAYER_SOIL, NULL), TV_SOIL_ROCK, (size_t)g.nx * (size_t)g.ny);
  return t;
}

static tvSimSpec spec_for(double duration) {
  tvSimSpec s = tv_sim_spec_default();
  s.soils.count = 1;
  tv_soil_named("dry_sand", &s.soils.soil[0], NULL);
  s.duration = duration;
  s.every = 0.05;
  return s;
}

typedef struct Trace {
  int n;
  double t_last, vz_last, vx_last, z_last;
  int complete; /* every sample had finite values */
} Trace;

static int on_sample(void* user, const tvSimRecord* r) {
  Trace* tr = user;
  tr->n++;
  tr->t_last = r->t;
  tr->vz_last = r->vel[2];
  tr->vx_last = r->vel[0];
  tr->z_last = r->pos[2];
  if (!isfinite(r->pos[2]) || !isfinite(r->vel[2])) tr->complete = 0;
  return 0;
}

/* dropped 5 cm onto rock with locked wheels: at rest after 2.5 s, the hubs at the wheel radius
 * less the rock's elastic give (rock Ke 1e12 Pa/m: well under 0.1 mm), the rock untouched */
static void drop_on_rock_comes_to_rest(void** state) {
  (void)state;
  tvModel* m = cart(0.0);
  tvTerrain* t = ground(3.0, 0.02, 1);
  const tvGrid* g = tv_terrain_grid(t);
  size_t bytes = (size_t)g->nx * (size_t)g->ny * sizeof(float);
  float* before = malloc(bytes);
  memcpy(before, tv_terrain_heights_const(t), bytes);
  tvSimSpec s = spec_for(2.5);
  s.start_pos[2] = 0.35;
  Trace tr = {0, 0, 0, 0, 0, 1};
  tvSimSummary sum;
  tvError err;
  int rc = tv_sim_run(&s, m, t, on_sample, &tr, &sum, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, TV_OK);
  assert_true(tr.complete);
  assert_abs(tr.t_last, 2.5, 1e-9);
  assert_abs(tr.vz_last, 0.0, 1e-3);
  assert_abs(tr.vx_last, 0.0, 1e-3);
  // rock: p = k z (n = 1, k = 1e9 Pa/m), so a cylinder carries W = (4/3) k b sqrt(2 R) z^(3/2)
  double W = 440 * 9.81 / 4, give = pow(3 * W / (4 * 1e9 * 0.2 * sqrt(0.6)), 2.0 / 3.0);
  print_message("at rest %.6f m above the rock, elastic give %.3f mm (closed form %.3f mm)\n",
                tr.z_last, 1000 * (0.3 - tr.z_last), 1000 * give);
  assert_abs(0.3 - tr.z_last, give, 0.1 * give);
  assert_memory_equal(tv_terrain_heights_const(t), before, bytes);
  free(before);
  tv_terrain_destroy(t);
  tv_model_destroy(m);
}

/* rolling at 0.5 m/s over dry sand with a rock slab across the path (x 1.0 to 1.5 m): ruts under
 * the wheels before and after it, not a bit of change on the rock, nothing away from the wheels */
static void ruts_on_soil_rock_unchanged(void** state) {
  (void)state;
  tvModel* m = cart(0.5 / 0.3);
  tvTerrain* t = ground(5.0, 0.02, 0);
  const tvGrid* g = tv_terrain_grid(t);
  uint8_t* id = tv_terrain_layer(t, TV_LAYER_SOIL, NULL);
  for (int32_t j = 0; j < g->ny; j++)
    for (int32_t i = 0; i < g->nx; i++) {
      double x = g->x0 + (i + 0.5) * g->cell;
      if (x > 1.0 && x < 1.5) id[(size_t)j * (size_t)g->nx + (size_t)i] = TV_SOIL_ROCK;
    }
  tvError err;
  assert_int_equal(tv_terrain_commit(t, &err), TV_OK);
  size_t cells = (size_t)g->nx * (size_t)g->ny;
  float* before = malloc(cells * sizeof(float));
  memcpy(before, tv_terrain_heights_const(t), cells * sizeof(float));
  tvSimSpec s = spec_for(4.0);
  s.start_pos[0] = -0.5;
  s.start_pos[2] = 0.31;
  s.start_speed = 0.5;
  s.every = 0.1;
  Trace tr = {0, 0, 0, 0, 0, 1};
  tvSimSummary sum;
  int rc = tv_sim_run(&s, m, t, on_sample, &tr, &sum, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, TV_OK);
  assert_true(sum.distance > 1.5);
  const float* h = tv_terrain_heights_const(t);
  long rock_moved = 0, far_moved = 0, rut_cells = 0, rut_rows = 0;
  double deepest = 0;
  for (int32_t i = 0; i < g->nx; i++) {
    double x = g->x0 + (i + 0.5) * g->cell;
    int in_rut = 0;
    for (int32_t j = 0; j < g->ny; j++) {
      size_t k = (size_t)j * (size_t)g->nx + (size_t)i;
      double y = g->y0 + (j + 0.5) * g->cell, d = (double)before[k] - (double)h[k];
      if (id[k] == TV_SOIL_ROCK && h[k] != before[k] && rock_moved < 5)
        print_message("rock cell (%.3f, %.3f) moved %.3g m\n", x, y, (double)h[k] - before[k]);
      if (id[k] == TV_SOIL_ROCK)
        rock_moved += h[k] != before[k];
      else if (fabs(fabs(y) - 0.6) > 0.3) {
        if (fabs(d) > 1e-6 && far_moved < 5)
          print_message("far cell (%.3f, %.3f) moved %.3g m\n", x, y, -d);
        far_moved += fabs(d) > 1e-6;
      } else if (x > -1.2 && x < 0.2 + sum.distance && d > 5e-3)
        rut_cells++, in_rut = 1;
      if (id[k] != TV_SOIL_ROCK && d > deepest) deepest = d;
    }
    rut_rows += in_rut;
  }
  assert_int_equal(rock_moved, 0);
  assert_int_equal(far_moved, 0);
  // the ruts run along the whole path the wheels rolled over, off the rock: the rear wheels
  // from x -1.3 m, the front ones to 0.3 m plus the distance
  long soil_rows = (long)((0.2 + sum.distance + 1.2) / g->cell) - 25;
  print_message("%.3f m travelled, rut rows %ld of %ld, %ld rut cells, deepest %.1f mm\n",
                sum.distance, rut_rows, soil_rows, rut_cells, 1000 * deepest);
  assert_true(rut_rows > soil_rows - 5);
  assert_true(rut_cells > rut_rows * 10);
  // a 110 kg wheel load on dry sand: Bekker's rolling sinkage of a rigid wheel
  // z = (3 W / ((3 - n) b k sqrt(2 R)))^(2 / (2 n + 1)), the rear wheels a little deeper in the
  // front ones' ruts
  const tvSoilParams* sp = &s.soils.soil[0];
  double W = 440 * 9.81 / 4, k = sp->kc / 0.2 + sp->kphi;
  double z = pow(3 * W / ((3 - sp->n) * 0.2 * k * sqrt(0.6)), 2 / (2 * sp->n + 1));
  print_message("deepest rut %.1f mm, rolling sinkage (closed form) %.1f mm\n", 1000 * deepest,
                1000 * z);
  assert_true(deepest > 0.9 * z && deepest < 1.5 * z);
  free(before);
  tv_terrain_destroy(t);
  tv_model_destroy(m);
}

/* the cart rolling 2 s on dry sand from x = -0.5 m at 1 m/s: tolerances scaled by tol_scale;
 * dt > 0: macro steps of at most dt and `travel` cells, blended or held (else the defaults) */
static tvSimSummary cart_run(double tol_scale, double dt, int blend, double travel) {
  tvModel* m = cart(1.0 / 0.3);
  tvTerrain* t = ground(5.0, 0.02, 0);
  tvSimSpec s = spec_for(2.0);
  s.start_pos[0] = -0.5;
  s.start_pos[2] = 0.31;
  s.start_speed = 1.0;
  s.rtol *= tol_scale;
  s.atol *= tol_scale;
  s.atol_rate *= tol_scale;
  if (dt > 0) {
    s.macro_step = s.max_step = dt;
    s.max_travel = travel;
    s.blend = blend;
  }
  tvSimSummary sum;
  tvError err;
  int rc = tv_sim_run(&s, m, t, NULL, NULL, &sum, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, TV_OK);
  tv_terrain_destroy(t);
  tv_model_destroy(m);
  return sum;
}

static void end_point(double tol_scale, double* pos) {
  tvSimSummary sum = cart_run(tol_scale, 0, 1, 0);
  memcpy(pos, sum.final_position, 3 * sizeof(double));
}

/* tightening rtol, atol and atol_rate 10x moves the end of a 2 s run on soil by less than 1 cm */
static void tolerance_changes_end_under_1cm(void** state) {
  (void)state;
  double a[3], b[3];
  end_point(1.0, a);
  end_point(0.1, b);
  double d = sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                  (a[2] - b[2]) * (a[2] - b[2]));
  print_message("end point (%.5f, %.5f, %.5f) m; 10x tighter moves it %.3g m\n", a[0], a[1], a[2],
                d);
  assert_true(a[0] > 1.0);
  assert_true(d < 0.01);
}

static void rolling_run(double dt, int blend, double travel, double* x_end, long* steps) {
  tvSimSummary sum = cart_run(1.0, dt, blend, travel);
  *x_end = sum.final_position[0];
  *steps = sum.solver_steps;
}

/* Blending the wrench's jump at a macro step over the step (integrator.blend, CVODE going on
 * across steps) against holding it (a cold restart at each step): at the default 0.2 cells of
 * travel both end within 2 cm of a run at 0.025 cells (held) and within 1 cm of each other, and
 * blending takes fewer CVODE steps. (On 2 cm cells the cart's end point moves by a few mm with
 * the tolerance at fine macro steps, so the bounds leave room for that.) */
static void blend_agrees_with_held_in_fewer_steps(void** state) {
  (void)state;
  double ref, xb, xh;
  long sref, sb, sh;
  rolling_run(0.01, 0, 0.025, &ref, &sref);
  rolling_run(0.01, 1, 0.2, &xb, &sb);
  rolling_run(0.01, 0, 0.2, &xh, &sh);
  print_message(
      "end x after 2 s: 0.025 cells held %.5f m (%ld CVODE steps); 0.2 cells blended %.5f m (%ld), "
      "held %.5f m (%ld)\n",
      ref, sref, xb, sb, xh, sh);
  assert_true(fabs(xb - ref) < 0.02);
  assert_true(fabs(xh - ref) < 0.02);
  assert_true(fabs(xb - xh) < 0.01);
  assert_true(sb < sh);
}

/* a budget of CVODE steps per macro step that the free fall keeps and the landing on soil does
 * not: the run fails at the landing, the message gives the time and the chassis state, and the
 * samples before it were delivered */
static void integrator_failure_is_reported(void** state) {
  (void)state;
  tvModel* m = cart(0.0);
  tvTerrain* t = ground(3.0, 0.02, 0);
  tvSimSpec s = spec_for(1.0);
  s.start_pos[2] = 0.40;
  s.max_solver_steps = 12;
  s.every = 0.01;
  Trace tr = {0, 0, 0, 0, 0, 1};
  tvSimSummary sum;
  tvError err;
  tv_error_clear(&err);
  int rc = tv_sim_run(&s, m, t, on_sample, &tr, &sum, &err);
  print_message("%s\n", err.msg);
  assert_int_not_equal(rc, TV_OK);
  assert_true(sum.failed);
  assert_non_null(strstr(err.msg, "t = "));
  assert_non_null(strstr(err.msg, "chassis at"));
  assert_true(tr.n >= 1);
  assert_true(tr.complete);
  assert_true(sum.sim_time >= tr.t_last);
  // it fell 10 cm before the wheels touched: sqrt(2 h / g) = 0.143 s
  assert_true(tr.t_last > 0.12 && tr.t_last < 1.0);
  tv_terrain_destroy(t);
  tv_model_destroy(m);
}

/* driving off the edge of the terrain stops the run there, with the wheel, time and place */
static void leaving_the_terrain_is_reported(void** state) {
  (void)state;
  tvModel* m = cart(1.0 / 0.3);
  tvTerrain* t = ground(3.0, 0.02, 1);
  tvSimSpec s = spec_for(3.0);
  s.start_pos[2] = 0.3;
  s.start_speed = 1.0;
  Trace tr = {0, 0, 0, 0, 0, 1};
  tvSimSummary sum;
  tvError err;
  int rc = tv_sim_run(&s, m, t, on_sample, &tr, &sum, &err);
  print_message("%s\n", err.msg);
  assert_int_not_equal(rc, TV_OK);
  assert_non_null(strstr(err.msg, "left the terrain"));
  assert_non_null(strstr(err.msg, "w_f"));
  // the front hubs start 0.8 m from the edge at 1.5 m and roll at 1 m/s on rock
  assert_abs(sum.sim_time, 0.7, 0.05);
  tv_terrain_destroy(t);
  tv_model_destroy(m);
}

static int load_text(const char* text, char* msg, size_t n) {
  char path[] = "/tmp/tv_scenario_XXXXXX";
  int fd = mkstemp(path);
  assert_true(fd >= 0);
  FILE* f = fdopen(fd, "w");
  fputs(text, f);
  fclose(f);
  tvSimSpec s;
  tvModel* m = NULL;
  char label[64], terrain[1024];
  tvError err;
  tv_error_clear(&err);
  int rc = tv_sim_load(path, 0, &s, &m, label, sizeof label, terrain, sizeof terrain, &err);
  snprintf(msg, n, "%s", err.msg);
  tv_model_destroy(m);
  unlink(path);
  return rc;
}

/* scenario fields: a misspelt one, a wrong type, an impossible value, each named */
static void scenario_fields_are_checked(void** state) {
  (void)state;
  // each: what follows the vehicle and terrain, and what the message must name
  static const char* const bad[][2] = {
      {"\"duraton\": 3", "duraton"},
      {"\"integrator\": {\"rtol\": \"tight\"}", "integrator.rtol"},
      {"\"path\": {\"waypoints\": [[0, 0], [1, 0]], \"speed\": -1}", "path"},
      {"\"drives\": {\"spin_zz\": {\"type\": \"rate\"}}", "spin_zz"},
      {"\"soil\": {\"base\": \"dry_sand\", \"n\": -2}", "soil"},
      {"\"integrator\": {\"blend\": \"yes\"}", "integrator.blend"},
      {"\"bulldozing\": 1", "bulldozing"},
  };
  char veh[256], msg[512], text[2048];
  snprintf(veh, sizeof veh, "%s/vehicles/proposal-4w-rigid.json", TV_MESH_DIR);
  for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
    snprintf(text, sizeof text,
             "{\"vehicle\": \"%s\", \"terrain\": {\"spec\": \"flat:size=4x4,cell=0.05\"}, %s}", veh,
             bad[k][0]);
    assert_int_not_equal(load_text(text, msg, sizeof msg), TV_OK);
    print_message("%s\n", msg);
    assert_non_null(strstr(msg, bad[k][1]));
  }
  snprintf(text, sizeof text,
           "{\"vehicle\": \"%s\", \"terrain\": {\"spec\": \"flat:size=4x4,cell=0.05\"}}", veh);
  assert_int_equal(load_text(text, msg, sizeof msg), TV_OK);
}

int main(void) {
  const struct CMUnitTest tests[] = {cmocka_unit_test(drop_on_rock_comes_to_rest),
                                     cmocka_unit_test(ruts_on_soil_rock_unchanged),
                                     cmocka_unit_test(tolerance_changes_end_under_1cm),
                                     cmocka_unit_test(integrator_failure_is_reported),
                                     cmocka_unit_test(scenario_fields_are_checked),
                                     cmocka_unit_test(blend_agrees_with_held_in_fewer_steps),
                                     cmocka_unit_test(leaving_the_terrain_is_reported)};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
