/* test_tire_force.c: the wheel's wrench from volume metrics and soil state (tire_force.c) and
 * the reference closed forms (tire_reference.c). */
#include <string.h>

#include "test_util.h"
#include "tv_engine.h"
#include "tv_tire.h"

typedef struct Setup {
  tvTerrain* t;
  tvSoilTable tab;
  tvWheel* w;
  tvContactScratch* cs;
  tvForceScratch* fs;
} Setup;

/* a table of the one named soil */
static void one_soil(tvSoilTable* tab, const char* name) {
  tvError err;
  memset(tab, 0, sizeof *tab);
  tab->count = 1;
  assert_int_equal(tv_soil_named(name, &tab->soil[0], &err), TV_OK);
}

/* a flat soil bin on grid g, its soil prepared and its state committed as the undisturbed one */
static tvTerrain* flat_bin(const tvGrid* g) {
  tvError err;
  tvTerrain* t = tv_terrain_make_flat(g, 0.0, &err);
  assert_non_null(t);
  assert_int_equal(tv_soil_prepare(t, &err), TV_OK);
  assert_int_equal(tv_terrain_commit(t, &err), TV_OK);
  return t;
}

static void setup(Setup* s, const char* soil, double sx) {
  tvError err;
  tvGrid g = {300, 300, 0.002, -0.3, -0.3};
  s->t = tv_terrain_make_plane(&g, 0.0, sx, 0.0, &err);
  assert_int_equal(tv_soil_prepare(s->t, &err), TV_OK);
  one_soil(&s->tab, soil);
  s->w = tv_wheel_create_cylinder(0.125, 0.16, &err);
  s->cs = tv_contact_scratch_create();
  s->fs = tv_force_scratch_create();
}

static void teardown_setup(Setup* s) {
  tv_terrain_destroy(s->t);
  tv_wheel_destroy(s->w);
  tv_contact_scratch_destroy(s->cs);
  tv_force_scratch_destroy(s->fs);
}

/* the wheel (R 0.125 m) at 5 cm/s driven at slip 0.3 */
static tvWheelMotion slipping_motion(void) {
  tvWheelMotion mo;
  memset(&mo, 0, sizeof mo);
  mo.vel[0] = 0.05;
  mo.omega[1] = 0.05 / 0.125 / 0.7;
  return mo;
}

/* two terrains' layers (4-byte cells) the same bytes */
static void assert_same_layers(const tvTerrain* a, const tvTerrain* b, const char* const* layers,
                               int n) {
  const tvGrid* g = tv_terrain_grid(a);
  size_t cells = (size_t)g->nx * (size_t)g->ny;
  for (int k = 0; k < n; k++)
    assert_memory_equal(tv_terrain_layer_const(a, layers[k], NULL),
                        tv_terrain_layer_const(b, layers[k], NULL), cells * 4);
}

/* the soil layers a commit writes */
static const char* const soil_layers[6] = {"height",  "plastic_sinkage", "yield_pressure",
                                           "shear_x", "shear_y",         "shear_step"};

/* wheel w's query at p on t with its columns (scratch cs) and its wrench (scratch fs); returns
 * the columns, their count in nc */
static const tvContactColumn* query_wrench(const tvTerrain* t, const tvSoilTable* tab,
                                           const tvWheel* w, const tvPose* p,
                                           const tvWheelMotion* mo, const tvForceParams* fp,
                                           tvContactScratch* cs, tvForceScratch* fs,
                                           tvVolumeMetrics* m, size_t* nc, tvWrench* wr) {
  tvContactOptions o = tv_contact_options_default();
  o.want_columns = 1;
  tvError err;
  assert_int_equal(tv_contact_query(t, w, p, &o, cs, m, &err), TV_OK);
  const tvContactColumn* c = tv_contact_columns(cs, nc);
  assert_int_equal(tv_wheel_wrench(t, tab, w, p, mo, m, c, *nc, fp, fs, wr, &err), TV_OK);
  return c;
}

static tvWrench wrench(Setup* s, tvPose p, tvWheelMotion mo, tvForceParams fp, double n,
                       tvVolumeMetrics* mo_out) {
  tvContactOptions o = tv_contact_options_default();
  o.want_columns = 1;
  o.exponent = n;
  tvVolumeMetrics m;
  tvError err;
  assert_int_equal(tv_contact_query(s->t, s->w, &p, &o, s->cs, &m, &err), TV_OK);
  size_t nc;
  const tvContactColumn* c = tv_contact_columns(s->cs, &nc);
  tvWrench wr;
  assert_int_equal(tv_wheel_wrench(s->t, &s->tab, s->w, &p, &mo, &m, c, nc, &fp, s->fs, &wr, &err),
                   TV_OK);
  if (mo_out) *mo_out = m;
  return wr;
}

/* on virgin soil the hypervolume force is (k_c / b + k_phi) V_n of the engine; for n = 1 it is
 * the volumetric force with k_v = k_c / b + k_phi; the distributed pressure has the same
 * vertical sum */
static void formulations_agree(void** state) {
  (void)state;
  Setup s;
  setup(&s, "lunar_nominal", 0.0);
  tvPose p = tv_pose_from_euler(0, 0, 0.11, 0, 0, 0);
  tvWheelMotion still;
  memset(&still, 0, sizeof still);
  tvForceParams fp = tv_force_params_default();
  tvVolumeMetrics m;
  tvWrench h = wrench(&s, p, still, fp, 1.0, &m);
  double k = tv_soil_modulus(&s.tab.soil[0], h.b);
  // (the depth buffer is float32: 1e-6)
  assert_rel(h.force_world[2], k * m.hypervolume, 1e-6);
  assert_rel(m.hypervolume, m.volume, 1e-12);
  fp.model = TV_FORCE_VOLUMETRIC;
  fp.kv = k;
  tvWrench v = wrench(&s, p, still, fp, 1.0, NULL);
  assert_rel(v.force_world[2], h.force_world[2], 1e-9);
  fp.model = TV_FORCE_DISTRIBUTED;
  tvWrench d = wrench(&s, p, still, fp, 1.0, NULL);
  assert_rel(d.force_world[2], h.force_world[2], 1e-9);
  teardown_setup(&s);
  // n = 1.1: hypervolume against the engine's V_n with the same exponent
  setup(&s, "dry_sand", 0.0);
  fp = tv_force_params_default();
  h = wrench(&s, p, still, fp, 1.1, &m);
  assert_rel(h.force_world[2], tv_soil_modulus(&s.tab.soil[0], h.b) * m.hypervolume, 1e-6);
  // a pressed wheel, still: no traction, no compaction resistance, no lateral force
  assert_abs(h.force[0], 0, 1e-9 * h.force[2]);
  assert_abs(h.force[1], 0, 1e-9 * h.force[2]);
  // the volumetric damping adds c_v v_n of the force when the wheel moves into the soil
  fp.model = TV_FORCE_VOLUMETRIC;
  fp.kv = 1e6;
  fp.cv = 0.5;
  tvWheelMotion down;
  memset(&down, 0, sizeof down);
  down.vel[2] = -0.2;
  tvWrench a = wrench(&s, p, still, fp, 0, NULL), b = wrench(&s, p, down, fp, 0, NULL);
  assert_rel(b.force_world[2], a.force_world[2] * 1.1, 1e-9);
  teardown_setup(&s);
}

/* slip and slip angle as documented, smooth at zero speed; the ISO frame */
static void kinematics(void** state) {
  (void)state;
  Setup s;
  setup(&s, "dry_sand", 0.0);
  tvForceParams fp = tv_force_params_default();
  double yaw = 0.4;
  tvPose p = tv_pose_from_euler(0, 0, 0.11, 0, 0, yaw);
  double R = 0.125, v = 0.2;
  struct {
    double w, vx, vy, slip;
  } cases[] = {
      {v / R / 0.8, v, 0, 0.2}, {v / R * 0.7, v, 0, -0.3}, {0, v, 0, -1.0}, {v / R, v, 0, 0.0}};
  for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
    tvWheelMotion mo;
    memset(&mo, 0, sizeof mo);
    mo.vel[0] = cases[k].vx * cos(yaw);
    mo.vel[1] = cases[k].vx * sin(yaw);
    mo.omega[0] = -sin(yaw) * cases[k].w; /* spin about the axle, which points along yaw + 90 deg */
    mo.omega[1] = cos(yaw) * cases[k].w;
    tvWrench w = wrench(&s, p, mo, fp, 0, NULL);
    assert_abs(w.slip, cases[k].slip, 2e-3);
    assert_abs(w.frame[0], cos(yaw), 1e-9);
    assert_abs(w.frame[1], sin(yaw), 1e-9);
    assert_abs(w.frame[8], 1.0, 1e-9);
    // driving slip pushes forward, braking back, rolling not at all (closed-form traction)
    if (cases[k].slip > 0) assert_true(w.traction > 0);
    if (cases[k].slip < 0) assert_true(w.traction < 0);
  }
  // at rest the slip is zero, not a division by zero
  tvWheelMotion rest;
  memset(&rest, 0, sizeof rest);
  tvWrench w0 = wrench(&s, p, rest, fp, 0, NULL);
  assert_true(w0.slip == 0.0 && w0.slip_angle == 0.0);
  // sideways motion: slip angle atan(v_y / |v_x|) and a lateral force against it
  tvWheelMotion side;
  memset(&side, 0, sizeof side);
  side.vel[0] = v * cos(yaw) - 0.05 * sin(yaw);
  side.vel[1] = v * sin(yaw) + 0.05 * cos(yaw);
  tvWrench ws = wrench(&s, p, side, fp, 0, NULL);
  assert_abs(ws.slip_angle, atan(0.05 / v), 1e-3);
  assert_true(ws.force[1] < 0);
  assert_rel(-ws.force[1], 0.88 * ws.normal * (1 - exp(-0.85 * ws.slip_angle)), 1e-6);
  teardown_setup(&s);
}

/* on a slope the ISO z axis is the slope's normal (of the undisturbed surface) */
static void slope_frame(void** state) {
  (void)state;
  Setup s;
  setup(&s, "dry_sand", 0.2);
  tvWheelMotion still;
  memset(&still, 0, sizeof still);
  tvWrench w = wrench(&s, tv_pose_from_euler(0, 0, 0.115, 0, 0, 0), still,
                      tv_force_params_default(), 0, NULL);
  double k = 1 / sqrt(1.04);
  assert_abs(w.frame[6], -0.2 * k, 1e-6);
  assert_abs(w.frame[8], k, 1e-6);
  assert_abs(w.frame[0], k, 1e-6);
  teardown_setup(&s);
}

/* the closed forms of DESIGN.md */
static void references(void** state) {
  (void)state;
  tvSoilParams s;
  tvError err;
  tv_soil_named("dry_sand", &s, &err);
  double z = tv_ref_rigid_sinkage(&s, 100, 0.25, 0.16);
  assert_abs(z, 0.015606, 5e-6);
  assert_rel(tv_ref_rigid_force(&s, z, 0.25, 0.16), 100, 1e-9);
  assert_abs(tv_ref_compaction_resistance(&s, z, 0.16), 18.786, 5e-3);
  assert_abs(tv_ref_janosi_factor(1e-6, 0.1, 0.02), 0.5 * 1e-6 * 5, 1e-9);
  double a = tv_ref_janosi_factor(0.99e-4 * 0.2, 0.1, 0.02),
         b = tv_ref_janosi_factor(1.01e-4 * 0.2, 0.1, 0.02);
  assert_rel(a, b, 0.03);
  assert_rel(tv_ref_janosi_factor(0.5, 0.1, 0.02), 1 - (1 - exp(-2.5)) / 2.5, 1e-12);
}

/* a step of six wheels, two of them close enough to share soil: the batch commit on one and
 * two threads, with a balance and without (its work terms then left out, its bands those its
 * reaches found), and begun ahead of the wheels' evaluations (each commit once its wheel and
 * the wheels reading where it writes are evaluated, beside the other evaluations; without the
 * evaluations' tiles, once every wheel is), leaves the bytes the commits one after another
 * leave */
static void batch_commit_equals_serial(void** state) {
  (void)state;
  tvError err;
  tvGrid g = {300, 300, 0.01, -1.5, -1.5};
  tvRoughSpec rs = {0.0, 0.004, 0.4, 4, 0.5, 11};
  tvTerrain* base = tv_terrain_make_rough(&g, &rs, &err);
  assert_non_null(base);
  tvSoilTable tab;
  one_soil(&tab, "dry_sand");
  tvWheel* w = tv_wheel_create_cylinder(0.125, 0.16, &err);
  const double xy[6][2] = {{-1, -1}, {-0.9, -0.95}, {0, 0}, {1, 1}, {-1, 1}, {1, -1}};
  // (runs: serial, the batch on 1 and 2 threads, on 1 and 2 threads without a balance, and
  // begun ahead on 1 and 2 threads, the wheels evaluated beside the commits, and on 2 threads
  // without the evaluations' tiles)
  tvTerrain* t[8];
  tvSoilBalance bal[8];
  memset(bal, 0, sizeof bal);
  for (int run = 0; run < 8; run++) {
    t[run] = tv_terrain_clone(base, &err);
    tvContactScratch* cs[6];
    tvForceScratch* fs[6];
    for (int k = 0; k < 6; k++) {
      cs[k] = tv_contact_scratch_create();
      fs[k] = tv_force_scratch_create();
    }
    for (int step = 0; step < 3; step++) {
      tvPose poses[6];
      tvWheelMotion mo[6];
      tvVolumeMetrics m[6];
      const tvContactColumn* cols[6];
      size_t nc[6];
      const tvWheel* ws[6];
      tvForceParams fp = tv_force_params_default();
      int ahead = run >= 5, ready[6] = {0}, bad = 0;
      int32_t reads[6 * 4];
      tvCommitBatch cb;
      for (int k = 0; k < 6; k++) {
        double x = xy[k][0] + 0.01 * step;
        poses[k] = tv_pose_from_euler(x, xy[k][1], tv_terrain_height_at(base, x, xy[k][1]) + 0.11,
                                      0, 0, 0.2 * k);
        memset(&mo[k], 0, sizeof mo[k]);
        mo[k].vel[0] = 0.1 * cos(0.2 * k);
        mo[k].vel[1] = 0.1 * sin(0.2 * k);
        mo[k].omega[0] = -0.1 / 0.125 * 1.3 * sin(0.2 * k);
        mo[k].omega[1] = 0.1 / 0.125 * 1.3 * cos(0.2 * k);
        ws[k] = w;
        tv_wheel_read_tiles(t[run], w, &poses[k], reads + 4 * k);
        if (ahead) continue;
        tvWrench wr;
        cols[k] =
            query_wrench(t[run], &tab, w, &poses[k], &mo[k], &fp, cs[k], fs[k], &m[k], &nc[k], &wr);
        assert_true(nc[k] > 0);
      }
      if (ahead) {
        // each thread evaluates wheels while there are any, then commits: a commit may start
        // while the other thread still evaluates (not where that one reads). Of the close pair
        // wheel 0 goes first and wheel 1 last, and on two threads wheel 1's evaluation waits up
        // to 50 ms for wheel 0's commit, which the other thread takes meanwhile: a commit that
        // did not wait for the evaluations reading where it writes would be done by then, and
        // wheel 1 would read the soil it left
        const int order[6] = {0, 2, 3, 4, 5, 1};
        assert_int_equal(
            tv_commit_batch_begin_ahead(&cb, t[run], &tab, 6, ws, poses, mo, m, cols, nc, &fp, 0.05,
                                        1, fs, ready, run == 7 ? NULL : reads, &err),
            TV_OK);
        int next = 0;
#pragma omp parallel num_threads(run == 5 ? 1 : 2) reduction(+ : bad)
        {
          for (;;) {
            int k;
#pragma omp atomic capture seq_cst
            k = next++;
            if (k >= 6) break;
            k = order[k];
            for (double t0 = tv_now(); k == 1 && run >= 6 && tv_now() - t0 < 0.05;) {
              int d;
#pragma omp atomic read seq_cst
              d = cb.done[0];
              if (d) break;
            }
            tvError e;
            tvWrench wr;
            tvContactOptions o = tv_contact_options_default();
            o.want_columns = 1;
            bad += tv_contact_query(t[run], w, &poses[k], &o, cs[k], &m[k], &e) != TV_OK;
            cols[k] = tv_contact_columns(cs[k], &nc[k]);
            bad += tv_wheel_wrench(t[run], &tab, w, &poses[k], &mo[k], &m[k], cols[k], nc[k], &fp,
                                   fs[k], &wr, &e) != TV_OK;
            bad += nc[k] == 0;
#pragma omp atomic write seq_cst
            ready[k] = 1;
          }
          tv_commit_batch_work(&cb);
        }
        assert_int_equal(bad, 0);
        assert_int_equal(tv_commit_batch_end(&cb, &bal[run], &err), TV_OK);
      }
      if (run == 0) {
        for (int k = 0; k < 6; k++)
          assert_int_equal(tv_wheel_commit(t[run], &tab, w, &poses[k], &mo[k], &m[k], cols[k],
                                           nc[k], &fp, 0.05, 1, fs[k], &bal[run], &err),
                           TV_OK);
      } else if (!ahead) {
        assert_int_equal(
            tv_wheel_commit_batch(t[run], &tab, 6, ws, poses, mo, m, cols, nc, &fp, 0.05, 1, fs,
                                  run < 3 ? &bal[run] : NULL, run < 3 ? run : run - 2, &err),
            TV_OK);
      }
      tv_soil_step_end(t[run]);
    }
    for (int k = 0; k < 6; k++) {
      tv_contact_scratch_destroy(cs[k]);
      tv_force_scratch_destroy(fs[k]);
    }
  }
  assert_true(bal[0].transported > 0 && bal[0].deposited > 0);
  for (int run = 1; run < 8; run++) {
    assert_same_layers(t[0], t[run], soil_layers, 6);
    if (run < 3 || run >= 5) assert_memory_equal(&bal[0], &bal[run], sizeof bal[0]);
    assert_true(tv_terrain_max_over(t[run], 0, 0, g.nx - 1, g.ny - 1) ==
                tv_terrain_max_over(t[0], 0, 0, g.nx - 1, g.ny - 1));
  }
  for (int run = 0; run < 8; run++) tv_terrain_destroy(t[run]);
  tv_terrain_destroy(base);
  tv_wheel_destroy(w);
}

/* A commit batch takes a wheel's gather without comparing its columns' states only where
 * nothing can have written them since: here wheel 1's wrench is made, then wheel 0 (its reach
 * meeting wheel 1's) commits outside any batch, then wheel 1 commits in a batch of its own. The
 * soil must be what the serial commits leave (wheel 1 gathered again over wheel 0's rut), on
 * one and two threads, begun or begun ahead; a batch that trusted the gather would leave wheel
 * 1's commit made on the soil as it was before wheel 0's. */
static void batch_commit_after_outside_write(void** state) {
  (void)state;
  tvError err;
  tvGrid g = {200, 200, 0.01, -1.0, -1.0};
  tvRoughSpec rs = {0.0, 0.004, 0.4, 4, 0.5, 5};
  tvTerrain* base = tv_terrain_make_rough(&g, &rs, &err);
  assert_non_null(base);
  tvSoilTable tab;
  one_soil(&tab, "dry_sand");
  tvWheel* w = tv_wheel_create_cylinder(0.125, 0.16, &err);
  tvForceParams fp = tv_force_params_default();
  // (runs: serial; the batch on 1 and 2 threads; begun ahead)
  tvTerrain* t[4];
  for (int run = 0; run < 4; run++) {
    t[run] = tv_terrain_clone(base, &err);
    assert_int_equal(tv_soil_prepare(t[run], &err), TV_OK);
    tvContactScratch* cs[2] = {tv_contact_scratch_create(), tv_contact_scratch_create()};
    tvForceScratch* fs[2] = {tv_force_scratch_create(), tv_force_scratch_create()};
    tvPose poses[2];
    tvWheelMotion mo[2];
    tvVolumeMetrics m[2];
    const tvContactColumn* cols[2];
    size_t nc[2];
    tvWrench wr;
    for (int k = 0; k < 2; k++) {
      double x = -0.05 + 0.1 * k, y = 0.02 * k;
      poses[k] = tv_pose_from_euler(x, y, tv_terrain_height_at(base, x, y) + 0.11, 0, 0, 0);
      memset(&mo[k], 0, sizeof mo[k]);
      mo[k].vel[0] = 0.1;
      mo[k].omega[1] = 0.1 / 0.125 * 1.3;
      cols[k] =
          query_wrench(t[run], &tab, w, &poses[k], &mo[k], &fp, cs[k], fs[k], &m[k], &nc[k], &wr);
      assert_true(nc[k] > 0);
    }
    assert_int_equal(tv_wheel_commit(t[run], &tab, w, &poses[0], &mo[0], &m[0], cols[0], nc[0], &fp,
                                     0.05, 1, fs[0], NULL, &err),
                     TV_OK);
    const tvWheel* ws[1] = {w};
    if (run == 0) {
      assert_int_equal(tv_wheel_commit(t[run], &tab, w, &poses[1], &mo[1], &m[1], cols[1], nc[1],
                                       &fp, 0.05, 1, fs[1], NULL, &err),
                       TV_OK);
    } else if (run < 3) {
      assert_int_equal(
          tv_wheel_commit_batch(t[run], &tab, 1, ws, &poses[1], &mo[1], &m[1], &cols[1], &nc[1],
                                &fp, 0.05, 1, &fs[1], NULL, run, &err),
          TV_OK);
    } else {
      int ready[1] = {1};
      tvCommitBatch cb;
      assert_int_equal(
          tv_commit_batch_begin_ahead(&cb, t[run], &tab, 1, ws, &poses[1], &mo[1], &m[1], &cols[1],
                                      &nc[1], &fp, 0.05, 1, &fs[1], ready, NULL, &err),
          TV_OK);
      tv_commit_batch_work(&cb);
      assert_int_equal(tv_commit_batch_end(&cb, NULL, &err), TV_OK);
    }
    for (int k = 0; k < 2; k++) {
      tv_contact_scratch_destroy(cs[k]);
      tv_force_scratch_destroy(fs[k]);
    }
  }
  for (int run = 1; run < 4; run++) assert_same_layers(t[0], t[run], soil_layers, 6);
  for (int run = 0; run < 4; run++) tv_terrain_destroy(t[run]);
  tv_terrain_destroy(base);
  tv_wheel_destroy(w);
}

/* a tall slip deposit (a cylinder R 0.25 m pressed 2 cm at slip 0.3 on 5 mm cells) is laid as a
 * ridge across the track: flat on the band 0.6 R behind the axle and falling on both sides at
 * 0.8 of the angle of repose, with the height of the continuous trapezoid that holds the
 * transported volume, A = H D + H^2 / s per metre of track; at rest where the track's middle
 * crosses it, and every bit of the transported soil deposited */
static void tall_transport_ridge(void** state) {
  (void)state;
  tvError err;
  const double cell = 0.005, R = 0.25, hw = 0.1;
  tvGrid g = {240, 160, cell, -0.6, -0.4};
  tvTerrain* t = flat_bin(&g);
  tvSoilTable tab;
  one_soil(&tab, "dry_sand");
  tvWheel* w = tv_wheel_create_cylinder(R, 2 * hw, &err);
  tvContactScratch* cs = tv_contact_scratch_create();
  tvForceScratch* fs = tv_force_scratch_create();
  tvForceParams fp = tv_force_params_default();
  tvPose p = tv_pose_from_euler(0, 0, R - 0.015, 0, 0, 0);
  tvWheelMotion mo;
  memset(&mo, 0, sizeof mo);
  mo.vel[0] = 0.05;
  mo.omega[1] = 0.05 / R / 0.7;
  tvVolumeMetrics m;
  size_t nc;
  tvWrench wr;
  const tvContactColumn* c = query_wrench(t, &tab, w, &p, &mo, &fp, cs, fs, &m, &nc, &wr);
  tvSoilBalance bal;
  memset(&bal, 0, sizeof bal);
  assert_int_equal(tv_wheel_commit(t, &tab, w, &p, &mo, &m, c, nc, &fp, 0.01, 0, fs, &bal, &err),
                   TV_OK);
  assert_true(bal.transported > 0);
  assert_rel(bal.deposited, bal.transported, 1e-9);
  // the cross-section where the track's middle (cell centres at y = 2.5 mm) crosses the ridge,
  // behind the axle: the band's cells from x = -0.17 to -0.15 m (0.6 R back, the tread there
  // 0.05 m above its bottom, clear of the 15 mm sinkage twice over; 0.08 R deep), four of them
  const float* h = tv_terrain_heights_const(t);
  const float* row = h + (size_t)80 * (size_t)g.nx;
  double s = 0.8 * tan(tab.soil[0].repose), top = 0.0;
  int nband = 0;
  for (int32_t i = 0; i < g.nx; i++) {
    double x = g.x0 + (i + 0.5) * cell;
    if (x >= -0.17 && x <= -0.15) top = nband++ ? top : row[i];
  }
  assert_int_equal(nband, 4);
  double a = bal.transported / (2 * hw), d = 0.02;
  double H = 0.5 * s * (sqrt(d * d + 4 * a / s) - d);
  print_message("ridge: top %.3f mm (trapezoid %.3f mm), slope %.3f\n", 1e3 * top, 1e3 * H, s);
  assert_true(top > s * cell);
  assert_rel(top, H, 0.03);
  for (int32_t i = 0; i < g.nx; i++) {
    double x = g.x0 + (i + 0.5) * cell;
    if (x > -0.1) break;
    // the flanks at the trapezoid's slope, nothing past them; no step beyond the repose
    double u = x < -0.17 ? -0.17 - x : x > -0.15 ? x + 0.15 : 0.0;
    double want = fmax(0.0, top * (1 - u * s / H));
    assert_abs(row[i], want, 0.03 * top);
    assert_true(fabs((double)row[i + 1] - row[i]) <= cell * tan(tab.soil[0].repose));
  }
  tv_contact_scratch_destroy(cs);
  tv_force_scratch_destroy(fs);
  tv_wheel_destroy(w);
  tv_terrain_destroy(t);
}

/* One commit's slip transport on flat sand against its cells written out here from their
 * definitions: the band across the track behind the axle (ahead when braking) as wide as the
 * wheel, from d0 = max(0.6 R, the chord where the tread has risen twice the sinkage) to d0 plus
 * 0.08 R, each cell of weight 1; a deposit taller than the ridge's slope over a cell laid as a
 * ridge, its flanks out to reach = min(0.2 R, H / slope) of weight 1 - u slope / H. A wide
 * cylinder at yaws all round, driving and braking: deep in sand that keeps any step (no slides:
 * every cell's height is its share), and shallow in sand of a low repose (a ridge; the cells
 * 20 from the band's sides and the rut, beyond the slides' reach, checked); and a band across
 * the grid's last column. A missed or extra cell anywhere changes every share by about 1/400. */
static void transport_cells_by_hand(void** state) {
  (void)state;
  tvError err;
  const double cell = 0.005, R = 0.25, hw = 0.2, area = cell * cell;
  const double yaws[] = {0.0, 0.37, 0.5 * TV_PI, 2.2, 3.3, 4.9, -0.8};
  tvGrid g = {240, 240, cell, -0.6, -0.6};
  for (int v = 0; v < 30; v++) {
    // (the last two: the band across the grid's last column, driving and braking)
    double yaw = v < 28 ? yaws[v % 7] : v == 28 ? TV_PI : 0.0, x = v < 28 ? 0.0013 : 0.41;
    int braking = v < 28 ? v / 7 & 1 : v == 29, ridge = v < 28 && v / 14;
    tvTerrain* t = flat_bin(&g);
    tvSoilTable tab;
    one_soil(&tab, "dry_sand");
    tab.soil[0].repose = (ridge ? 20.0 : 89.0) * TV_PI / 180;
    tvWheel* w = tv_wheel_create_cylinder(R, 2 * hw, &err);
    tvContactScratch* cs = tv_contact_scratch_create();
    tvForceScratch* fs = tv_force_scratch_create();
    tvForceParams fp = tv_force_params_default();
    tvPose p = tv_pose_from_euler(x, -0.0021, R - (ridge ? 0.005 : 0.035), 0, 0, yaw);
    double M[9];
    tv_quat_to_mat(p.quat, M);
    // heading x = axle x up, lateral y = up x heading (flat ground: the normal is up)
    double ax = M[1], ay = M[4], len = sqrt(ax * ax + ay * ay);
    double hx = ay / len, hy = -ax / len, yx = -hy, yy = hx;
    tvWheelMotion mo;
    memset(&mo, 0, sizeof mo);
    mo.vel[0] = 0.05 * hx, mo.vel[1] = 0.05 * hy;
    double wy = 0.05 / R / (braking ? 1.4 : 0.7);
    mo.omega[0] = wy * ax / len, mo.omega[1] = wy * ay / len;
    tvVolumeMetrics m;
    size_t nc;
    tvWrench wr;
    const tvContactColumn* c = query_wrench(t, &tab, w, &p, &mo, &fp, cs, fs, &m, &nc, &wr);
    double sink = 0.0;
    uint8_t* col = calloc((size_t)g.nx * (size_t)g.ny, 1);
    for (size_t q = 0; q < nc; q++) {
      sink = fmax(sink, -(double)c[q].z_low);
      col[(size_t)c[q].j * (size_t)g.nx + (size_t)c[q].i] = 1;
    }
    tvSoilBalance bal;
    memset(&bal, 0, sizeof bal);
    assert_int_equal(tv_wheel_commit(t, &tab, w, &p, &mo, &m, c, nc, &fp, 0.01, 0, fs, &bal, &err),
                     TV_OK);
    double V = bal.transported, rise = fmin(2 * sink, R);
    double d0 = fmax(0.6 * R, sqrt(rise * (2 * R - rise))), d1 = d0 + 0.08 * R;
    assert_true(V > 0);
    assert_rel(bal.deposited, V, 1e-9);
    // the cells' places along the track (behind the axle, or ahead when braking) and across it
    size_t nk = (size_t)g.nx * (size_t)g.ny;
    double* lx = malloc(nk * sizeof *lx);
    double* ly = malloc(nk * sizeof *ly);
    int n = 0, near_edge = 0;
    for (int32_t j = 0; j < g.ny; j++)
      for (int32_t i = 0; i < g.nx; i++) {
        size_t k = (size_t)j * (size_t)g.nx + (size_t)i;
        double px = g.x0 + (i + 0.5) * cell - p.pos[0], py = g.y0 + (j + 0.5) * cell - p.pos[1];
        lx[k] = (braking ? 1 : -1) * (px * hx + py * hy), ly[k] = px * yx + py * yy;
        near_edge +=
            fabs(fabs(ly[k]) - hw) < 1e-9 || fabs(lx[k] - d0) < 1e-9 || fabs(lx[k] - d1) < 1e-9;
        n += !col[k] && fabs(ly[k]) <= hw && lx[k] >= d0 && lx[k] <= d1;
      }
    assert_int_equal(near_edge, 0);
    assert_true(n > (v < 28 ? 300 : 100));
    double slope = 0.8 * tan(tab.soil[0].repose), H = 0.0, reach = 0.0;
    assert_int_equal(V / (n * area) > slope * cell, ridge);
    if (ridge) {
      double a = V / (2 * hw), depth = n * area / (2 * hw);
      H = 0.5 * slope * (sqrt(depth * depth + 4 * a / slope) - depth);
      reach = fmin(0.2 * R, H / slope);
    }
    // each cell's weight, their sum, and the heights that follow
    double* wt = calloc(nk, sizeof *wt);
    double wsum = 0.0;
    for (size_t k = 0; k < nk; k++) {
      if (col[k] || fabs(ly[k]) > hw) continue;
      double u = lx[k] < d0 ? d0 - lx[k] : lx[k] > d1 ? lx[k] - d1 : 0.0;
      wt[k] = u == 0.0 ? 1.0 : ridge && u <= reach ? fmax(0.0, 1.0 - u * slope / H) : 0.0;
      wsum += wt[k];
    }
    const float* h = tv_terrain_heights_const(t);
    int checked = 0;
    for (size_t k = 0; k < nk; k++) {
      if (col[k]) continue;
      if (ridge && !(fabs(ly[k]) < hw - 0.1 && lx[k] >= d0)) continue;
      assert_abs(h[k], V * wt[k] / wsum / area, 1e-6 * V / n / area);
      checked += wt[k] > 0;
    }
    assert_true(checked > (ridge ? 200 : 100));
    free(wt);
    free(lx);
    free(ly);
    free(col);
    tv_contact_scratch_destroy(cs);
    tv_force_scratch_destroy(fs);
    tv_wheel_destroy(w);
    tv_terrain_destroy(t);
  }
}

/* A rolling wheel's bulldozed soil against its cells written out here: each of its columns'
 * cells lowered by its own plastic sinkage and nothing more (held), the soil pushed aside
 * shared evenly over the rim (the cells beside a column's, not one, but those behind the axle
 * within the wheel's width), nothing elsewhere; in sand that keeps any step (no slides), at
 * yaws all round */
static void bulldozed_rim_by_hand(void** state) {
  (void)state;
  const double yaws[] = {0.0, 0.4, 2.0, -1.1, 0.5 * TV_PI};
  for (int v = 0; v < 5; v++) {
    Setup s;
    setup(&s, "dry_sand", 0.0);
    s.tab.soil[0].repose = 89.0 * TV_PI / 180;
    tvPose p = tv_pose_from_euler(0.0011, 0.0007, 0.112, 0, 0, yaws[v]);
    double M[9];
    tv_quat_to_mat(p.quat, M);
    double ax = M[1], ay = M[4], len = sqrt(ax * ax + ay * ay);
    double hx = ay / len, hy = -ax / len;
    tvWheelMotion mo;
    memset(&mo, 0, sizeof mo);
    mo.vel[0] = 0.05 * hx, mo.vel[1] = 0.05 * hy;
    mo.omega[0] = 0.4 * ax / len, mo.omega[1] = 0.4 * ay / len;
    tvForceParams fp = tv_force_params_default();
    tvVolumeMetrics m;
    tvError err;
    size_t nc;
    tvWrench wr;
    const tvContactColumn* c =
        query_wrench(s.t, &s.tab, s.w, &p, &mo, &fp, s.cs, s.fs, &m, &nc, &wr);
    const tvGrid* g = tv_terrain_grid(s.t);
    size_t nk = (size_t)g->nx * (size_t)g->ny;
    uint8_t* col = calloc(nk, 1);
    for (size_t q = 0; q < nc; q++) col[(size_t)c[q].j * (size_t)g->nx + (size_t)c[q].i] = 1;
    tvSoilBalance bal;
    memset(&bal, 0, sizeof bal);
    assert_int_equal(
        tv_wheel_commit(s.t, &s.tab, s.w, &p, &mo, &m, c, nc, &fp, 0.01, 1, s.fs, &bal, &err),
        TV_OK);
    assert_true(bal.transported == 0 && bal.deposited > 0);
    // the rim's cells
    uint8_t* rim = calloc(nk, 1);
    int nrim = 0;
    for (int32_t j = 1; j + 1 < g->ny; j++)
      for (int32_t i = 1; i + 1 < g->nx; i++) {
        size_t k = (size_t)j * (size_t)g->nx + (size_t)i;
        if (col[k] || !(col[k - 1] || col[k + 1] || col[k - g->nx] || col[k + g->nx])) continue;
        double px = g->x0 + (i + 0.5) * g->cell - p.pos[0],
               py = g->y0 + (j + 0.5) * g->cell - p.pos[1];
        double lx = px * hx + py * hy, ly = -px * hy + py * hx;
        if (lx < 0 && fabs(ly) <= 0.08) continue;
        assert_true(fabs(fabs(ly) - 0.08) > 1e-9 && fabs(lx) > 1e-9);
        rim[k] = 1;
        nrim++;
      }
    assert_true(nrim > 50);
    const float* h = tv_terrain_heights_const(s.t);
    const float* pl = tv_terrain_layer_const(s.t, "plastic_sinkage", NULL);
    double share = bal.deposited / nrim / (g->cell * g->cell);
    for (size_t k = 0; k < nk; k++) {
      if (col[k])
        assert_true(h[k] == -pl[k]);
      else
        assert_abs(h[k], rim[k] ? share : 0.0, 1e-6 * share);
    }
    free(rim);
    free(col);
    teardown_setup(&s);
  }
}

/* tiles not at their cells' maximum: below it the footprint's pruning would miss ground; above
 * it a commit left a lowered cell's tile as it was, which a fresh build of the tiles would not */
static int stale_tiles(const tvTerrain* t) {
  const tvGrid* g = tv_terrain_grid(t);
  const float* h = tv_terrain_layer_const(t, "height", NULL);
  int stale = 0;
  for (int32_t j0 = 0; j0 < g->ny; j0 += TV_TILE)
    for (int32_t i0 = 0; i0 < g->nx; i0 += TV_TILE) {
      int32_t i1 = i0 + TV_TILE < g->nx ? i0 + TV_TILE - 1 : g->nx - 1;
      int32_t j1 = j0 + TV_TILE < g->ny ? j0 + TV_TILE - 1 : g->ny - 1;
      float m = -INFINITY;
      for (int32_t j = j0; j <= j1; j++)
        for (int32_t i = i0; i <= i1; i++) {
          float v = h[(size_t)j * (size_t)g->nx + (size_t)i];
          m = v > m ? v : m;
        }
      stale += tv_terrain_max_over(t, i0, j0, i1, j1) != (double)m;
    }
  return stale;
}

/* a deep, slipping wheel bulldozing: its pushed soil slides past the rim, and the tiles cover
 * what the slides raised and lowered */
static void bulldozed_tiles(void** state) {
  (void)state;
  tvError err;
  tvGrid g = {200, 200, 0.01, -1.0, -1.0};
  tvTerrain* t = flat_bin(&g);
  tvSoilTable tab;
  one_soil(&tab, "dry_sand");
  tab.soil[0].bulldoze = 1.0;
  tvWheel* w = tv_wheel_create_cylinder(0.125, 0.16, &err);
  tvContactScratch* cs = tv_contact_scratch_create();
  tvForceScratch* fs = tv_force_scratch_create();
  tvForceParams fp = tv_force_params_default();
  tvSoilBalance bal;
  memset(&bal, 0, sizeof bal);
  for (int step = 0; step < 12; step++) {
    tvPose p = tv_pose_from_euler(-0.3 + 0.02 * step, 0, 0.125 - 0.05, 0, 0, 0);
    tvWheelMotion mo;
    memset(&mo, 0, sizeof mo);
    mo.vel[0] = 0.1;
    mo.omega[1] = 0.1 / 0.125 / 0.4;
    tvVolumeMetrics m;
    size_t nc;
    tvWrench wr;
    const tvContactColumn* c = query_wrench(t, &tab, w, &p, &mo, &fp, cs, fs, &m, &nc, &wr);
    assert_int_equal(tv_wheel_commit(t, &tab, w, &p, &mo, &m, c, nc, &fp, 0.2, 1, fs, &bal, &err),
                     TV_OK);
    tv_soil_step_end(t);
    assert_int_equal(stale_tiles(t), 0);
  }
  assert_true(bal.deposited > 0);
  tv_contact_scratch_destroy(cs);
  tv_force_scratch_destroy(fs);
  tv_wheel_destroy(w);
  tv_terrain_destroy(t);
}

/* The columns' plan areas add up to the engine's contact area, less than whole cells at the
 * rim (a yawed cylinder's ends cut cells; the patch's edges end inside cells), and within 1 % of
 * the closed-form patch. Cohesion is put on whole cells: on a grousered wheel the soil between
 * the grousers shears as a block on the tips' envelope, which the column areas (where the
 * surface itself is below the ground) would leave out */
static void column_areas_and_cohesion(void** state) {
  (void)state;
  Setup s;
  setup(&s, "clayey_soil", 0.0);
  tvPose p = tv_pose_from_euler(0.0013, -0.0007, 0.11, 0, 0.3, 0.35);
  tvWheelMotion still;
  memset(&still, 0, sizeof still);
  tvForceParams fp = tv_force_params_default();
  tvVolumeMetrics m;
  tvWrench h = wrench(&s, p, still, fp, 0.0, &m);
  size_t nc;
  const tvContactColumn* c = tv_contact_columns(s.cs, &nc);
  double sum = 0, cells = 0, cell2 = 0.002 * 0.002;
  for (size_t k = 0; k < nc; k++) {
    assert_true(c[k].area > 0 && c[k].area <= cell2 * (1 + 1e-6));
    sum += c[k].area;
    cells += cell2;
  }
  double coh = s.tab.soil[0].c;
  print_message(
      "cohesion %.4f N = c %.0f Pa x whole cells %.6e m^2; area %.6e m^2 (columns %.6e)\n",
      h.cohesion_force, coh, cells, m.area, sum);
  assert_true(coh > 0);
  assert_rel(sum, m.area, 1e-6);
  assert_rel(h.cohesion_force, coh * cells, 1e-9);
  assert_true(sum < cells);
  // the patch of a cylinder R pressed d deep: 2 sqrt(2 R d - d^2) by its width, 1 %
  double d = m.max_depth, L = 2 * sqrt(2 * 0.125 * d - d * d);
  assert_rel(m.area, L * 0.16, 0.01);
  teardown_setup(&s);
}

/* one wheel's query, wrench and (dt > 0) commit on s */
static void wheel_step(Setup* s, tvPose p, tvWheelMotion mo, tvForceParams fp, double dt,
                       tvSoilBalance* bal, tvWrench* wr, const tvContactColumn** c, size_t* nc) {
  tvVolumeMetrics m;
  tvError err;
  *c = query_wrench(s->t, &s->tab, s->w, &p, &mo, &fp, s->cs, s->fs, &m, nc, wr);
  if (dt > 0)
    assert_int_equal(
        tv_wheel_commit(s->t, &s->tab, s->w, &p, &mo, &m, *c, *nc, &fp, dt, 0, s->fs, bal, &err),
        TV_OK);
}

/* The distributed wrench of a slipping cylinder on soil it has already sheared, against the
 * same sum written out here column by column from the columns and the soil layers: the point
 * on the tread, the normal towards the axle, the slip velocity less its normal part, the
 * column's load (tv_soil_load) and its Janosi shear (1e-9 of the force: the summation order) */
static void distributed_by_hand(void** state) {
  (void)state;
  Setup s;
  setup(&s, "dry_sand", 0.0);
  tvWheelMotion mo;
  memset(&mo, 0, sizeof mo);
  mo.vel[0] = 0.05;
  mo.vel[1] = 0.004;
  mo.omega[1] = 0.05 / 0.125 / 0.8;
  tvForceParams fp = tv_force_params_default();
  tvWrench wr;
  const tvContactColumn* c;
  size_t nc;
  tvSoilBalance bal;
  memset(&bal, 0, sizeof bal);
  wheel_step(&s, tv_pose_from_euler(0, 0, 0.11, 0, 0, 0), mo, fp, 0.05, &bal, &wr, &c, &nc);
  tv_soil_step_end(s.t);
  fp.model = TV_FORCE_DISTRIBUTED;
  tvPose p = tv_pose_from_euler(0.004, 0.001, 0.108, 0, 0, 0.05);
  wheel_step(&s, p, mo, fp, 0, NULL, &wr, &c, &nc);
  const tvGrid* g = tv_terrain_grid(s.t);
  const float* h = tv_terrain_heights_const(s.t);
  const float* pl = tv_terrain_layer_const(s.t, "plastic_sinkage", NULL);
  const float* yi = tv_terrain_layer_const(s.t, "yield_pressure", NULL);
  const float* jx = tv_terrain_layer_const(s.t, "shear_x", NULL);
  const float* jy = tv_terrain_layer_const(s.t, "shear_y", NULL);
  const uint32_t* js = tv_terrain_layer_const(s.t, "shear_step", NULL);
  const tvSoilParams* soil = &s.tab.soil[0];
  double R[9];
  tv_quat_to_mat(p.quat, R);
  const double a[3] = {R[1], R[4], R[7]}, *N = wr.frame + 6, *cp = p.pos;
  // the plane is level: the contact normal is up
  assert_abs(N[2], 1.0, 1e-12);
  double k = tv_soil_modulus(soil, wr.b) /
             pow(tv_soil_slip_factor(soil, wr.slip), 0.5 * (2.0 * soil->n + 1.0));
  double F[3] = {0, 0, 0}, M[3] = {0, 0, 0}, dA = g->cell * g->cell;
  int sheared = 0;
  for (size_t q = 0; q < nc; q++) {
    size_t cell = (size_t)c[q].j * (size_t)g->nx + (size_t)c[q].i;
    double pt[3] = {g->x0 + (c[q].i + 0.5) * g->cell, g->y0 + (c[q].j + 0.5) * g->cell,
                    h[cell] - 0.5 * c[q].depth};
    double r[3] = {pt[0] - cp[0], pt[1] - cp[1], pt[2] - cp[2]};
    double ra = r[0] * a[0] + r[1] * a[1] + r[2] * a[2];
    double d[3] = {r[0] - ra * a[0], r[1] - ra * a[1], r[2] - ra * a[2]};
    double dn = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    double n[3] = {-d[0] / dn, -d[1] / dn, -d[2] / dn};
    double v[3] = {mo.vel[0] + mo.omega[1] * r[2] - mo.omega[2] * r[1],
                   mo.vel[1] + mo.omega[2] * r[0] - mo.omega[0] * r[2],
                   mo.vel[2] + mo.omega[0] * r[1] - mo.omega[1] * r[0]};
    double vn = v[0] * n[0] + v[1] * n[1] + v[2] * n[2];
    double vt[3] = {v[0] - vn * n[0], v[1] - vn * n[1], v[2] - vn * n[2]};
    double cosn = fmax(n[0] * N[0] + n[1] * N[1] + n[2] * N[2], 0.2);
    tvColumnLoad ld = tv_soil_load(soil, k, c[q].depth, pl[cell], yi[cell]);
    if (!(ld.pressure > 0)) continue;
    double j = js[cell] == tv_soil_step(s.t) ? hypot(jx[cell], jy[cell]) : 0.0;
    sheared += j > 0;
    double tau = (soil->c + ld.pressure * tan(soil->phi)) * (1.0 - exp(-j / soil->K));
    double dS = dA / cosn,
           vmag = sqrt(vt[0] * vt[0] + vt[1] * vt[1] + vt[2] * vt[2] + fp.v_eps * fp.v_eps);
    double f[3];
    for (int e = 0; e < 3; e++) f[e] = ld.pressure * dS * n[e] - tau * dS * vt[e] / vmag;
    double mq[3] = {r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2],
                    r[0] * f[1] - r[1] * f[0]};
    for (int e = 0; e < 3; e++) F[e] += f[e], M[e] += mq[e];
  }
  // most of the patch was sheared by the first step, and the wheel slips
  assert_true(sheared > (int)nc / 2);
  assert_true(wr.slip > 0.1);
  double fm = sqrt(F[0] * F[0] + F[1] * F[1] + F[2] * F[2]);
  print_message("distributed by hand: %zu columns (%d sheared), F %.6f %.6f %.6f N\n", nc, sheared,
                F[0], F[1], F[2]);
  for (int e = 0; e < 3; e++) {
    assert_abs(wr.force_world[e], F[e], 1e-9 * fm);
    assert_abs(wr.moment_world[e], M[e], 1e-9 * fm * 0.125);
  }
  teardown_setup(&s);
}

/* The hypervolume and volumetric wrenches' sums over a patch of three soil sets in stripes (two
 * sands and rock: many runs of one set) on soil an earlier step loaded, against the same sums
 * written out here column by column from tv_soil_load: centre of pressure, area, cohesion,
 * tan phi, shear modulus and the stiffnesses on loading and unloading (1e-9: the powers within
 * an ulp); then the commit's plastic sinkage and yield pressure in every column, rock's left
 * alone, and the volume it removed */
static void load_sums_by_hand(void** state) {
  (void)state;
  Setup s;
  setup(&s, "dry_sand", 0.0);
  tvError err;
  s.tab.count = 2;
  assert_int_equal(tv_soil_named("lunar_nominal", &s.tab.soil[1], &err), TV_OK);
  const tvGrid* g = tv_terrain_grid(s.t);
  uint8_t* ids = tv_terrain_layer(s.t, "soil_id", NULL);
  for (int j = 0; j < g->ny; j++)
    for (int i = 0; i < g->nx; i++) {
      int band = (i / 3 + j / 5) % 5;
      ids[(size_t)j * (size_t)g->nx + (size_t)i] = band < 2 ? 0 : band < 4 ? 1 : TV_SOIL_ROCK;
    }
  tvWheelMotion mo = slipping_motion();
  tvForceParams fp = tv_force_params_default();
  tvWrench wr;
  const tvContactColumn* c;
  size_t nc;
  wheel_step(&s, tv_pose_from_euler(0, 0, 0.11, 0, 0, 0), mo, fp, 0.05, NULL, &wr, &c, &nc);
  tv_soil_step_end(s.t);
  // a centimetre on and a little deeper: the patch's front on virgin soil, its back reloaded
  tvPose p = tv_pose_from_euler(0.01, 0.002, 0.108, 0, 0, 0.05);
  const float* pl = tv_terrain_layer_const(s.t, "plastic_sinkage", NULL);
  const float* yi = tv_terrain_layer_const(s.t, "yield_pressure", NULL);
  const double dA = g->cell * g->cell;
  double R[9];
  tv_quat_to_mat(p.quat, R);
  const tvForceModel models[2] = {TV_FORCE_VOLUMETRIC, TV_FORCE_HYPERVOLUME};
  double removed = 0;
  int rock = 0, yielding = 0;
  tvColumnLoad* loads = NULL;
  for (int e = 0; e < 2; e++) {
    fp.model = models[e];
    const int vol = fp.model == TV_FORCE_VOLUMETRIC;
    wheel_step(&s, p, mo, fp, 0, NULL, &wr, &c, &nc);
    loads = realloc(loads, nc * sizeof *loads);
    assert_non_null(loads);
    const float* h = tv_terrain_heights_const(s.t);
    double fn = 0, cop[3] = {0, 0, 0}, area = 0, cw = 0, tp = 0, Kw = 0, kload = 0, kunload = 0;
    removed = 0;
    for (size_t q = 0; q < nc; q++) {
      size_t cell = (size_t)c[q].j * (size_t)g->nx + (size_t)c[q].i;
      const tvSoilParams* soil = tv_soil_lookup(&s.tab, ids[cell]);
      double k = tv_soil_modulus(soil, wr.b);
      tvSoilParams law = *soil;
      if (vol && !soil->rigid)
        law.n = 1.0;
      else
        k /= pow(tv_soil_slip_factor(soil, wr.slip), 0.5 * (2.0 * soil->n + 1.0));
      tvColumnLoad ld = tv_soil_load(&law, k, c[q].depth, pl[cell], yi[cell]);
      loads[q] = ld;
      double f = ld.pressure * dA;
      if (!(f > 0)) continue;
      if (!soil->rigid) removed += (ld.plastic - pl[cell]) * dA;
      double kel = soil->Ke * dA, kl = kel;
      if (!soil->rigid && ld.yield == ld.pressure) {
        double sn = ld.plastic + ld.pressure / soil->Ke;
        double slope = !vol && ld.pressure < soil->Ke * c[q].depth
                           ? soil->n * ld.pressure / sn
                           : k * soil->n * pow(sn, soil->n - 1.0);
        kl = fmin(slope * dA, kel);
        yielding++;
      }
      rock += soil->rigid;
      double pt[3] = {g->x0 + (c[q].i + 0.5) * g->cell, g->y0 + (c[q].j + 0.5) * g->cell,
                      h[cell] - 0.5 * c[q].depth};
      fn += f;
      for (int a = 0; a < 3; a++) cop[a] += f * pt[a];
      area += dA;
      cw += soil->c * dA;
      tp += tan(soil->phi) * f;
      Kw += soil->K * f;
      kload += kl;
      kunload += kel;
    }
    print_message("load sums by hand (%s): %zu columns, stiffness %.6g of %.6g N/m\n",
                  tv_force_model_name(fp.model), nc, kload, kunload);
    for (int a = 0; a < 3; a++) assert_abs(wr.cop[a], cop[a] / fn, 1e-9);
    assert_rel(wr.area, area, 1e-12);
    assert_rel(wr.cohesion_force, cw, 1e-12);
    assert_rel(wr.tan_phi, tp / fn, 1e-9);
    assert_rel(wr.shear_modulus, Kw / fn, 1e-9);
    assert_rel(wr.stiffness, kload, 1e-9);
    assert_rel(wr.unload_stiffness, kunload, 1e-12);
    assert_true(kload < kunload);
  }
  // rock and yielding soil in the patch, under both laws
  assert_true(rock > 0 && yielding > 0);
  // the commit (of the soil's own law, the wrench's columns): every column's new state
  float* before = malloc(2 * nc * sizeof *before);
  assert_non_null(before);
  for (size_t q = 0; q < nc; q++) {
    size_t cell = (size_t)c[q].j * (size_t)g->nx + (size_t)c[q].i;
    before[2 * q] = pl[cell], before[2 * q + 1] = yi[cell];
  }
  tvSoilBalance bal;
  memset(&bal, 0, sizeof bal);
  wheel_step(&s, p, mo, fp, 0.05, &bal, &wr, &c, &nc);
  pl = tv_terrain_layer_const(s.t, "plastic_sinkage", NULL);
  yi = tv_terrain_layer_const(s.t, "yield_pressure", NULL);
  for (size_t q = 0; q < nc; q++) {
    size_t cell = (size_t)c[q].j * (size_t)g->nx + (size_t)c[q].i;
    const tvSoilParams* soil = tv_soil_lookup(&s.tab, ids[cell]);
    if (soil->rigid || !(loads[q].pressure > 0)) {
      assert_true(pl[cell] == before[2 * q] && yi[cell] == before[2 * q + 1]);
      continue;
    }
    assert_abs(pl[cell], loads[q].plastic, 1e-9);
    assert_rel(yi[cell], loads[q].yield, 1e-6);
  }
  assert_rel(bal.removed, removed, 1e-6);
  free(before);
  free(loads);
  teardown_setup(&s);
}

/* The wrench's sums over made-up columns (depths of every kind, 0 and below too; runs of three
 * soil sets, of odd lengths) on soil preloaded beyond their pressures, so that every column is
 * elastic (p = K_e depth, stiffness K_e dA): the sums as written out here, column by column in
 * their order, are the wrench's to the bit (the sums run four columns at a time in lanes) */
static void load_sums_in_column_order(void** state) {
  (void)state;
  Setup s;
  setup(&s, "dry_sand", 0.0);
  tvError err;
  s.tab.count = 2;
  assert_int_equal(tv_soil_named("lunar_nominal", &s.tab.soil[1], &err), TV_OK);
  const tvGrid* g = tv_terrain_grid(s.t);
  uint8_t* ids = tv_terrain_layer(s.t, "soil_id", NULL);
  float* yi = tv_terrain_layer(s.t, "yield_pressure", NULL);
  assert_non_null(ids);
  assert_non_null(yi);
  for (size_t k = 0; k < (size_t)g->nx * (size_t)g->ny; k++) yi[k] = 1e9f;
  enum { NC = 45 };
  tvContactColumn cols[NC];
  const uint8_t run_id[4] = {0, 1, TV_SOIL_ROCK, 0};
  const int run_end[4] = {11, 18, 31, NC};
  for (int q = 0, r = 0; q < NC; q++) {
    if (q == run_end[r]) r++;
    cols[q].i = 140 + q % 9;
    cols[q].j = 130 + q / 9;
    // mostly a few millimetres; every seventh column none, every eleventh above the ground
    cols[q].depth = q % 7 == 3 ? 0.0f : q % 11 == 5 ? -0.001f : 0.001f * (float)(1 + q % 5);
    cols[q].z_low = 0.0f;
    cols[q].area = (float)(g->cell * g->cell);
    ids[(size_t)cols[q].j * (size_t)g->nx + (size_t)cols[q].i] = run_id[r];
  }
  tvVolumeMetrics m;
  memset(&m, 0, sizeof m);
  m.volume = 1e-6;
  m.normal[2] = 1.0;
  m.max_depth = 0.005;
  tvPose p = tv_pose_from_euler(0.0, 0.0, 0.12, 0, 0, 0);
  tvWheelMotion mo = slipping_motion();
  tvForceParams fp = tv_force_params_default();
  tvWrench wr;
  assert_int_equal(tv_wheel_wrench(s.t, &s.tab, s.w, &p, &mo, &m, cols, NC, &fp, s.fs, &wr, &err),
                   TV_OK);
  const float* h = tv_terrain_heights_const(s.t);
  const double dA = g->cell * g->cell;
  double fn = 0, cop[3] = {0, 0, 0}, area = 0, cw = 0, tp = 0, Kw = 0, kload = 0, kunload = 0;
  int loaded = 0;
  for (int q = 0; q < NC; q++) {
    size_t cell = (size_t)cols[q].j * (size_t)g->nx + (size_t)cols[q].i;
    const tvSoilParams* soil = tv_soil_lookup(&s.tab, ids[cell]);
    double d = cols[q].depth;
    double f = (d > 0 ? soil->Ke * d : 0.0) * dA;
    if (!(f > 0)) continue;
    double pt[3] = {g->x0 + (cols[q].i + 0.5) * g->cell, g->y0 + (cols[q].j + 0.5) * g->cell,
                    h[cell] - 0.5 * d};
    kunload += soil->Ke * dA;
    kload += soil->Ke * dA;
    fn += f;
    for (int a = 0; a < 3; a++) cop[a] += f * pt[a];
    area += dA;
    cw += soil->c * dA;
    tp += tan(soil->phi) * f;
    Kw += soil->K * f;
    loaded++;
  }
  print_message("load sums in column order: %d of %d columns loaded\n", loaded, NC);
  assert_true(loaded > 20 && loaded < NC);
  for (int a = 0; a < 3; a++) assert_true(wr.cop[a] == cop[a] / fn);
  assert_true(wr.area == area);
  assert_true(wr.cohesion_force == cw);
  assert_true(wr.tan_phi == tp / fn);
  assert_true(wr.shear_modulus == Kw / fn);
  assert_true(wr.stiffness == kload);
  assert_true(wr.unload_stiffness == kunload);
  teardown_setup(&s);
}

/* The gather on a soil without its state layers (a plain terrain: each column's state read
 * layer by layer, col_state) against the same terrain with every layer there and fresh (the
 * state of a layer that is missing: the four columns at a time of the gather's lanes): the
 * same wrench to the bit, under each force model, for a wheel sunk at a few places */
static void gather_without_layers(void** state) {
  (void)state;
  _Static_assert(sizeof(tvWrench) % sizeof(double) == 0, "tvWrench: doubles");
  tvError err;
  tvGrid g = {300, 300, 0.002, -0.3, -0.3};
  tvTerrain* bare = tv_terrain_make_plane(&g, 0.0, 0.0, 0.0, &err);
  tvTerrain* soil = tv_terrain_make_plane(&g, 0.0, 0.0, 0.0, &err);
  assert_non_null(bare);
  assert_non_null(soil);
  assert_int_equal(tv_soil_prepare(soil, &err), TV_OK);
  tvSoilTable tab;
  one_soil(&tab, "dry_sand");
  tvWheel* w = tv_wheel_create_cylinder(0.125, 0.16, &err);
  tvContactScratch* cs = tv_contact_scratch_create();
  tvForceScratch* fa = tv_force_scratch_create();
  tvForceScratch* fb = tv_force_scratch_create();
  tvContactOptions o = tv_contact_options_default();
  o.want_columns = 1;
  const tvForceModel models[3] = {TV_FORCE_VOLUMETRIC, TV_FORCE_HYPERVOLUME, TV_FORCE_DISTRIBUTED};
  tvWheelMotion mo = slipping_motion();
  int compared = 0;
  for (int k = 0; k < 4; k++) {
    tvPose p = tv_pose_from_euler(-0.05 + 0.03 * k, 0.01 * k, 0.117 - 0.002 * k, 0.02 * k, 0.3 * k,
                                  0.1 * k);
    tvVolumeMetrics m;
    assert_int_equal(tv_contact_query(bare, w, &p, &o, cs, &m, &err), TV_OK);
    size_t nc;
    const tvContactColumn* c = tv_contact_columns(cs, &nc);
    assert_true(nc > 100);
    for (int e = 0; e < 3; e++) {
      tvForceParams fp = tv_force_params_default();
      fp.model = models[e];
      tvWrench a, b;
      assert_int_equal(tv_wheel_wrench(bare, &tab, w, &p, &mo, &m, c, nc, &fp, fa, &a, &err),
                       TV_OK);
      assert_int_equal(tv_wheel_wrench(soil, &tab, w, &p, &mo, &m, c, nc, &fp, fb, &b, &err),
                       TV_OK);
      double da[sizeof a / sizeof(double)], db[sizeof b / sizeof(double)];
      memcpy(da, &a, sizeof a);
      memcpy(db, &b, sizeof b);
      assert_true(a.normal > 0);
      for (size_t f = 0; f < sizeof da / sizeof da[0]; f++) assert_true(da[f] == db[f]);
      compared++;
    }
  }
  assert_int_equal(compared, 12);
  tv_force_scratch_destroy(fa);
  tv_force_scratch_destroy(fb);
  tv_contact_scratch_destroy(cs);
  tv_wheel_destroy(w);
  tv_terrain_destroy(bare);
  tv_terrain_destroy(soil);
}

/* The distributed wrench over made-up columns in every lane of the gather's four at a time and
 * its tail: columns on the axle (normal (0, 0, 1)), beside it at its height (a horizontal
 * normal, its cosine clamped to 0.2) and below it, on preloaded soil (elastic: p = K_e depth)
 * sheared this step, against the sums written out here column by column (force, moment,
 * traction and compaction to 1e-12 of the force: the quotients' order) */
static void distributed_on_the_axle(void** state) {
  (void)state;
  Setup s;
  setup(&s, "dry_sand", 0.0);
  tv_soil_step_end(s.t);
  const uint32_t step = tv_soil_step(s.t);
  const tvGrid* g = tv_terrain_grid(s.t);
  float* yi = tv_terrain_layer(s.t, "yield_pressure", NULL);
  float* jx = tv_terrain_layer(s.t, "shear_x", NULL);
  float* jy = tv_terrain_layer(s.t, "shear_y", NULL);
  uint32_t* js = tv_terrain_layer(s.t, "shear_step", NULL);
  assert_true(yi && jx && jy && js);
  enum { NC = 23 };
  tvContactColumn cols[NC];
  const int i0 = 150;
  const float d0 = 0.004f;
  for (int q = 0; q < NC; q++) {
    // every third column under the axle at its height, every fourth beside it, the rest below
    int kind = q % 3 == 0 ? 0 : q % 4 == 0 ? 1 : 2;
    cols[q].i = kind == 0 ? i0 : i0 - 20 + 2 * q;
    cols[q].j = 140 + q;
    cols[q].depth = kind == 2 ? 0.001f * (float)(1 + q % 5) : d0;
    cols[q].z_low = 0.0f;
    cols[q].area = (float)(g->cell * g->cell);
    size_t cell = (size_t)cols[q].j * (size_t)g->nx + (size_t)cols[q].i;
    yi[cell] = 1e9f;
    jx[cell] = 0.0005f * (float)(q % 4), jy[cell] = -0.0003f * (float)(q % 3);
    js[cell] = step;
  }
  const float* h = tv_terrain_heights_const(s.t);
  // the centre on the axle's columns' points: the plane's height less half their depth
  const double xa = g->x0 + (i0 + 0.5) * g->cell;
  const double za = h[(size_t)cols[0].j * (size_t)g->nx + (size_t)i0] - 0.5 * d0;
  tvPose p = tv_pose_from_euler(xa, 0.0, za, 0, 0, 0);
  tvVolumeMetrics m;
  memset(&m, 0, sizeof m);
  m.volume = 1e-6;
  m.normal[2] = 1.0;
  m.max_depth = 0.005;
  tvWheelMotion mo;
  memset(&mo, 0, sizeof mo);
  mo.vel[0] = 0.05, mo.vel[1] = 0.004, mo.omega[1] = 0.5;
  tvForceParams fp = tv_force_params_default();
  fp.model = TV_FORCE_DISTRIBUTED;
  tvWrench wr;
  tvError err;
  assert_int_equal(tv_wheel_wrench(s.t, &s.tab, s.w, &p, &mo, &m, cols, NC, &fp, s.fs, &wr, &err),
                   TV_OK);
  const tvSoilParams* soil = &s.tab.soil[0];
  const double* N = wr.frame + 6;
  assert_abs(N[2], 1.0, 1e-12);
  const double* x = wr.frame; /* the heading */
  double F[3] = {0, 0, 0}, M[3] = {0, 0, 0}, dA = g->cell * g->cell, traction = 0, compaction = 0;
  int on_axle = 0, steep = 0;
  for (int q = 0; q < NC; q++) {
    size_t cell = (size_t)cols[q].j * (size_t)g->nx + (size_t)cols[q].i;
    double pt[3] = {g->x0 + (cols[q].i + 0.5) * g->cell, g->y0 + (cols[q].j + 0.5) * g->cell,
                    h[cell] - 0.5 * cols[q].depth};
    double r[3] = {pt[0] - p.pos[0], pt[1] - p.pos[1], pt[2] - p.pos[2]};
    // the axle is y: the normal towards it in the x-z plane
    double dn = hypot(r[0], r[2]);
    double n[3] = {dn > 0 ? -r[0] / dn : 0, 0, dn > 0 ? -r[2] / dn : 1};
    on_axle += dn == 0;
    double v[3] = {mo.vel[0] + mo.omega[1] * r[2], mo.vel[1], -mo.omega[1] * r[0]};
    double vn = v[0] * n[0] + v[1] * n[1] + v[2] * n[2];
    double vt[3] = {v[0] - vn * n[0], v[1] - vn * n[1], v[2] - vn * n[2]};
    double cz = n[0] * N[0] + n[1] * N[1] + n[2] * N[2], cosn = fmax(cz, 0.2);
    steep += cz < 0.2;
    double pr = soil->Ke * cols[q].depth;
    double j = hypot(jx[cell], jy[cell]);
    double tau = (soil->c + pr * tan(soil->phi)) * (j > 0 ? 1.0 - exp(-j / soil->K) : 0.0);
    double dS = dA / cosn,
           vmag = sqrt(vt[0] * vt[0] + vt[1] * vt[1] + vt[2] * vt[2] + fp.v_eps * fp.v_eps);
    double f[3];
    for (int e = 0; e < 3; e++) f[e] = pr * dS * n[e] - tau * dS * vt[e] / vmag;
    double mq[3] = {r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2],
                    r[0] * f[1] - r[1] * f[0]};
    for (int e = 0; e < 3; e++) F[e] += f[e], M[e] += mq[e];
    traction -= tau * dS * (vt[0] * x[0] + vt[1] * x[1] + vt[2] * x[2]) / vmag;
    compaction -= pr * dS * (n[0] * x[0] + n[1] * x[1] + n[2] * x[2]);
  }
  print_message("distributed on the axle: %d columns, %d on the axle, %d steep\n", NC, on_axle,
                steep);
  assert_true(on_axle >= 6 && steep >= 3);
  double fm = sqrt(F[0] * F[0] + F[1] * F[1] + F[2] * F[2]);
  for (int e = 0; e < 3; e++) {
    assert_abs(wr.force_world[e], F[e], 1e-12 * fm);
    assert_abs(wr.moment_world[e], M[e], 1e-12 * fm * 0.125);
  }
  // the shear's and the pressure's parts along the heading
  assert_true(fabs(traction) > 1e-3 * fm && fabs(compaction) > 1e-3 * fm);
  assert_abs(wr.traction, traction, 1e-12 * fm);
  assert_abs(wr.compaction, compaction, 1e-12 * fm);
  teardown_setup(&s);
}

/* A commit without a balance changes the soil exactly as one with a balance (the balance's
 * shear stresses are left out, nothing else; without one the columns go four at a time where
 * their cells lie four in a row, with one the column's code takes each): upright and yawed
 * (rows whose columns start and end anywhere), with and without bulldozing, over steps that
 * shear the same cells again (the first step's are fresh) */
static void commit_without_balance(void** state) {
  (void)state;
  for (int v = 0; v < 4; v++) {
    int bulldozing = v & 1;
    double yaw = v & 2 ? 0.3 : 0.0;
    Setup a, b;
    setup(&a, "dry_sand", 0.05);
    setup(&b, "dry_sand", 0.05);
    tvWheelMotion mo = slipping_motion();
    tvForceParams fp = tv_force_params_default();
    tvSoilBalance bal;
    memset(&bal, 0, sizeof bal);
    tvError err;
    for (int step = 0; step < 4; step++) {
      tvPose p = tv_pose_from_euler(0.003 * step, 0, 0.112 - 0.001 * step, 0, 0, yaw);
      Setup* ab[2] = {&a, &b};
      tvWrench wr[2];
      for (int e = 0; e < 2; e++) {
        tvVolumeMetrics m;
        size_t nc;
        const tvContactColumn* c = query_wrench(ab[e]->t, &ab[e]->tab, ab[e]->w, &p, &mo, &fp,
                                                ab[e]->cs, ab[e]->fs, &m, &nc, &wr[e]);
        assert_int_equal(tv_wheel_commit(ab[e]->t, &ab[e]->tab, ab[e]->w, &p, &mo, &m, c, nc, &fp,
                                         0.05, bulldozing, ab[e]->fs, e ? NULL : &bal, &err),
                         TV_OK);
        tv_soil_step_end(ab[e]->t);
      }
      assert_memory_equal(&wr[0], &wr[1], sizeof wr[0]);
    }
    assert_true(bal.shear_work > 0 && bal.plastic_work > 0);
    assert_same_layers(a.t, b.t, soil_layers, 6);
    teardown_setup(&a);
    teardown_setup(&b);
  }
}

/* A commit after another wheel's commit since its wrench: where that changed the soil under some
 * of its columns (their states no longer the gathered ones) the soil as it is now is gathered
 * again, where it changed none the wrench's gather stands; either way the soil ends as a commit
 * from a fresh scratch leaves it */
static void commit_after_another(void** state) {
  (void)state;
  for (int v = 0; v < 2; v++) {
    Setup a, b;
    setup(&a, "dry_sand", 0.05);
    setup(&b, "dry_sand", 0.05);
    tvWheelMotion mo = slipping_motion();
    tvForceParams fp = tv_force_params_default();
    tvError err;
    // (the second wheel's patch over the front half of the first's, or well away from it)
    tvPose p1 = tv_pose_from_euler(0, 0, 0.112, 0, 0, 0);
    tvPose p2 = tv_pose_from_euler(v ? 0.2 : -0.04, 0, 0.112, 0, 0, 0);
    Setup* ab[2] = {&a, &b};
    for (int e = 0; e < 2; e++) {
      Setup* x = ab[e];
      tvContactScratch* cs2 = tv_contact_scratch_create();
      tvForceScratch* fs2 = tv_force_scratch_create();
      tvVolumeMetrics m1, m2;
      tvWrench wr;
      size_t n1, n2;
      const tvContactColumn* c1 =
          query_wrench(x->t, &x->tab, x->w, &p1, &mo, &fp, x->cs, x->fs, &m1, &n1, &wr);
      const tvContactColumn* c2 =
          query_wrench(x->t, &x->tab, x->w, &p2, &mo, &fp, cs2, fs2, &m2, &n2, &wr);
      assert_int_equal(tv_wheel_commit(x->t, &x->tab, x->w, &p2, &mo, &m2, c2, n2, &fp, 0.05, 0,
                                       fs2, NULL, &err),
                       TV_OK);
      // the first wheel's commit: from its wrench's scratch, or from a fresh one
      tvForceScratch* fresh = tv_force_scratch_create();
      assert_int_equal(tv_wheel_commit(x->t, &x->tab, x->w, &p1, &mo, &m1, c1, n1, &fp, 0.05, 0,
                                       e ? fresh : x->fs, NULL, &err),
                       TV_OK);
      tv_force_scratch_destroy(fresh);
      tv_force_scratch_destroy(fs2);
      tv_contact_scratch_destroy(cs2);
    }
    assert_same_layers(a.t, b.t, soil_layers, 6);
    teardown_setup(&a);
    teardown_setup(&b);
  }
}

/* A commit handed other columns than its wrench's (the same count, one column deeper) takes
 * them, not the wrench's gather: the soil as a fresh scratch leaves it */
static void commit_of_other_columns(void** state) {
  (void)state;
  Setup a, b;
  setup(&a, "dry_sand", 0.05);
  setup(&b, "dry_sand", 0.05);
  tvWheelMotion mo = slipping_motion();
  tvForceParams fp = tv_force_params_default();
  tvPose p = tv_pose_from_euler(0, 0, 0.112, 0, 0, 0);
  tvContactOptions o = tv_contact_options_default();
  o.want_columns = 1;
  tvVolumeMetrics m;
  tvError err;
  assert_int_equal(tv_contact_query(a.t, a.w, &p, &o, a.cs, &m, &err), TV_OK);
  size_t nc;
  const tvContactColumn* c = tv_contact_columns(a.cs, &nc);
  assert_true(nc > 10);
  tvContactColumn* other = malloc(nc * sizeof *other);
  memcpy(other, c, nc * sizeof *other);
  other[nc / 2].depth *= 1.5f;
  tvWrench wr;
  assert_int_equal(tv_wheel_wrench(a.t, &a.tab, a.w, &p, &mo, &m, c, nc, &fp, a.fs, &wr, &err),
                   TV_OK);
  assert_int_equal(
      tv_wheel_commit(a.t, &a.tab, a.w, &p, &mo, &m, other, nc, &fp, 0.05, 0, a.fs, NULL, &err),
      TV_OK);
  assert_int_equal(
      tv_wheel_commit(b.t, &b.tab, b.w, &p, &mo, &m, other, nc, &fp, 0.05, 0, b.fs, NULL, &err),
      TV_OK);
  free(other);
  const char* layers[] = {"height", "plastic_sinkage", "yield_pressure"};
  assert_same_layers(a.t, b.t, layers, 3);
  teardown_setup(&a);
  teardown_setup(&b);
}

/* The patch's length and width against the extent of the columns' points along the heading and
 * across it, written out here (the point on the tread, as distributed_by_hand takes it), bit
 * for bit, for a yawed wheel at a few sinkages */
static void patch_extent_by_hand(void** state) {
  (void)state;
  Setup s;
  setup(&s, "dry_sand", 0.05);
  tvWheelMotion mo = slipping_motion();
  tvForceParams fp = tv_force_params_default();
  const tvGrid* g = tv_terrain_grid(s.t);
  const float* h = tv_terrain_heights_const(s.t);
  for (int step = 0; step < 5; step++) {
    tvPose p = tv_pose_from_euler(0.002 * step, 0.001, 0.113 - 0.0015 * step, 0, 0, 0.4);
    tvWrench wr;
    const tvContactColumn* c;
    size_t nc;
    wheel_step(&s, p, mo, fp, 0, NULL, &wr, &c, &nc);
    assert_true(nc > 8);
    double xlo = INFINITY, xhi = -INFINITY, ylo = INFINITY, yhi = -INFINITY;
    for (size_t q = 0; q < nc; q++) {
      size_t k = (size_t)c[q].j * (size_t)g->nx + (size_t)c[q].i;
      double p0 = g->x0 + (c[q].i + 0.5) * g->cell, p1 = g->y0 + (c[q].j + 0.5) * g->cell;
      double p2 = h[k] - 0.5 * c[q].depth;
      double along = p0 * wr.frame[0] + p1 * wr.frame[1] + p2 * wr.frame[2];
      double across = p0 * wr.frame[3] + p1 * wr.frame[4] + p2 * wr.frame[5];
      xlo = fmin(xlo, along), xhi = fmax(xhi, along);
      ylo = fmin(ylo, across), yhi = fmax(yhi, across);
    }
    double length = xhi - xlo + g->cell, width = yhi - ylo + g->cell;
    assert_memory_equal(&wr.length, &length, sizeof length);
    assert_memory_equal(&wr.width, &width, sizeof width);
  }
  teardown_setup(&s);
}

/* The gather's powers (tv_force_pow) against libm's pow: z log-uniform over 1e-9 .. 1 m and
 * 2^-300 .. 2^300, e uniform over 0.1 .. 2 and -3 .. 3, within 4.5e-16 relative (2 ulp; 2.2e-16
 * measured); pow's own answer, bit for bit, for e = 1 and outside the domain; each pair alone (the
 * loop's scalar tail) the same bits as in a block (its vector lanes). */
static void column_power_against_pow(void** state) {
  (void)state;
  enum { N = 4000 };
  static double z[N], e[N], out[N];
  uint64_t r = 0x9e3779b97f4a7c15ull;
  for (int q = 0; q < N; q++) {
    r = r * 6364136223846793005ull + 1442695040888963407ull;
    double u = (double)(r >> 11) * 0x1p-53;
    r = r * 6364136223846793005ull + 1442695040888963407ull;
    double v = (double)(r >> 11) * 0x1p-53;
    int wide = q % 4 == 3;
    z[q] = wide ? exp2(-300.0 + 600.0 * u) : pow(10.0, -9.0 + 9.0 * u);
    e[q] = wide ? -3.0 + 6.0 * v : 0.1 + 1.9 * v;
  }
  tv_force_pow(N, z, e, out);
  double worst = 0.0;
  for (int q = 0; q < N; q++) {
    double ref = pow(z[q], e[q]);
    double rel = fabs(out[q] - ref) / ref;
    if (rel > worst) worst = rel;
    assert_rel(out[q], ref, 4.5e-16);
    double one;
    tv_force_pow(1, &z[q], &e[q], &one);
    assert_memory_equal(&one, &out[q], sizeof one);
  }
  assert_true(worst > 0.0); /* (not pow itself) */
  print_message("tv_force_pow: worst relative error %.3g against pow\n", worst);
  // pow's answers where the loop does not hold, and the exact ones
  double zs[] = {0.0, 1e-200, 1e200, INFINITY, NAN, 0.3, 0.3, 0.3, -0.3};
  double es[] = {1.1, 1.1, 1.1, 1.1, 1.1, 1.0, 4.0, NAN, 2.0};
  double o[9];
  tv_force_pow(9, zs, es, o);
  for (int q = 0; q < 9; q++) {
    double ref = pow(zs[q], es[q]);
    assert_memory_equal(&o[q], &ref, sizeof ref);
  }
  // 1^e exactly 1 for every exponent in range (the gather's lanes take a run's exponent for
  // the columns that do not load the virgin curve, whose base is 1)
  double ones[8] = {1, 1, 1, 1, 1, 1, 1, 1}, ex[8] = {-3.0, -1.7, -0.5, 0.3, 0.5, 0.7, 1.4, 3.0};
  double pw[8];
  tv_force_pow(8, ones, ex, pw);
  for (int q = 0; q < 8; q++) assert_true(pw[q] == 1.0);
}

/* the slope of a float surface at cell (i, j) as a contact normal takes it, written out plainly:
 * central differences inside the grid, one-sided at its edges, a non-finite one left out */
static void plain_slope(const float* h0, int nx, int ny, double cell, int i, int j, double* gx,
                        double* gy) {
  int il = i > 0 ? i - 1 : i, ir = i + 1 < nx ? i + 1 : i;
  int jd = j > 0 ? j - 1 : j, ju = j + 1 < ny ? j + 1 : j;
  double l = h0[j * nx + il], r = h0[j * nx + ir], d = h0[jd * nx + i], u = h0[ju * nx + i];
  double sx = (ir - il) * cell, sy = (ju - jd) * cell;
  if (isfinite(r - l) && ir > il) *gx += (r - l) / sx;
  if (isfinite(u - d) && ju > jd) *gy += (u - d) / sy;
}

/* tv_force_contact_normal (four columns at a time inside the grid) against the plain sums in
 * the columns' order, bit for bit: a rough surface with holes (NaN, infinities) and signed
 * zeros, columns anywhere (edges and corners among them), every count 0 .. 9 and a long run */
static void contact_normal_same_as_plain(void** state) {
  (void)state;
  enum { NX = 23, NY = 17, NC = 1003 };
  tvError err;
  tvGrid g = {NX, NY, 0.01, 0, 0};
  tvTerrain* t = tv_terrain_make_flat(&g, 0.0, &err);
  float* h0 = tv_terrain_add_layer(t, "height0", TV_LAYER_F32, &err);
  assert_non_null(h0);
  uint64_t r = 0x2545f4914f6cdd1dull;
  for (int k = 0; k < NX * NY; k++) {
    r = r * 6364136223846793005ull + 1442695040888963407ull;
    int pick = (int)(r >> 58);
    double u = (double)(r >> 11) * 0x1p-53;
    h0[k] = pick == 0   ? NAN
            : pick == 1 ? INFINITY
            : pick < 5  ? -0.0f
            : pick < 8  ? 0.0f
                        : (float)(0.05 * u);
  }
  static tvContactColumn cols[NC];
  for (int q = 0; q < NC; q++) {
    r = r * 6364136223846793005ull + 1442695040888963407ull;
    // (mostly a patch inside the grid, a fifth anywhere)
    int any = (r >> 60) < 3;
    int i = (int)((r >> 20) % NX), j = (int)((r >> 40) % NY);
    cols[q] = (tvContactColumn){.i = any ? i : 1 + i % (NX - 2), .j = any ? j : 1 + j % (NY - 2)};
  }
  tvVolumeMetrics m;
  memset(&m, 0, sizeof m);
  size_t counts[] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, NC};
  for (size_t c = 0; c < sizeof counts / sizeof counts[0]; c++) {
    size_t n = counts[c];
    double gx = 0, gy = 0;
    for (size_t q = 0; q < n; q++) plain_slope(h0, NX, NY, 0.01, cols[q].i, cols[q].j, &gx, &gy);
    double ref[3] = {-gx / (double)n, -gy / (double)n, 1.0}, N[3];
    double len = sqrt(ref[0] * ref[0] + ref[1] * ref[1] + ref[2] * ref[2]);
    for (int k = 0; k < 3; k++) ref[k] /= len;
    m.normal[0] = 0, m.normal[1] = 0, m.normal[2] = 2; /* (n = 0: the engine's normal) */
    assert_int_equal(tv_force_contact_normal(t, &m, cols, n, N), 1);
    if (n == 0) ref[0] = 0, ref[1] = 0, ref[2] = 1;
    assert_memory_equal(N, ref, sizeof N);
  }
  tv_terrain_destroy(t);
}

/* the wrench of a query without the normal (the force path's: the force model takes the normal
 * from the undisturbed surface under the columns) is the same bits as with it, for a cylinder and
 * the grousered mesh on a tilted plane; on a terrain without that surface (no soil prepared) the
 * wrench refuses such a query with a message that names the option, and takes one with it */
static void wrench_without_the_query_normal(void** state) {
  (void)state;
  Setup s;
  setup(&s, "dry_sand", 0.1);
  tvError err;
  tvMeshOptions mo_mesh = tv_mesh_options_default();
  mo_mesh.mode = TV_MESH_ENVELOPE;
  tvWheel* mesh = tv_wheel_load_mesh(TV_MESH_DIR "/grouser_wheel.obj", &mo_mesh, &err);
  assert_non_null(mesh);
  tvWheel* wheels[2] = {s.w, mesh};
  double low[2] = {0.125, 0.25};
  tvWheelMotion mo = slipping_motion();
  tvForceParams fp = tv_force_params_default();
  tvForceScratch* fs2 = tv_force_scratch_create();
  tvContactScratch* cs2 = tv_contact_scratch_create();
  for (int wi = 0; wi < 2; wi++)
    for (int a = 0; a < 3; a++) {
      double x = 0.013 * a - 0.01, y = 0.004 * a;
      tvPose p = tv_pose_from_euler(x, y, 0.1 * x + low[wi] - 0.012, 0.0, 0.4 * a, 0.2 * a - 0.1);
      tvContactOptions o = tv_contact_options_default();
      o.want_columns = 1;
      o.want_moments = 0;
      tvVolumeMetrics m, mn;
      tvWrench with, without;
      size_t nc, nn;
      assert_int_equal(tv_contact_query(s.t, wheels[wi], &p, &o, s.cs, &m, &err), TV_OK);
      const tvContactColumn* c = tv_contact_columns(s.cs, &nc);
      assert_true(m.volume > 0 && m.normal[2] > 0.99);
      assert_int_equal(
          tv_wheel_wrench(s.t, &s.tab, wheels[wi], &p, &mo, &m, c, nc, &fp, s.fs, &with, &err),
          TV_OK);
      o.want_normal = 0;
      assert_int_equal(tv_contact_query(s.t, wheels[wi], &p, &o, cs2, &mn, &err), TV_OK);
      const tvContactColumn* cn = tv_contact_columns(cs2, &nn);
      assert_true(mn.normal[2] == 0.0);
      assert_int_equal(
          tv_wheel_wrench(s.t, &s.tab, wheels[wi], &p, &mo, &mn, cn, nn, &fp, fs2, &without, &err),
          TV_OK);
      assert_true(with.normal > 0);
      assert_memory_equal(&with, &without, sizeof with);
    }
  // a terrain without the undisturbed surface: the query's normal or a clear refusal
  tvGrid g = {300, 300, 0.002, -0.3, -0.3};
  tvTerrain* bare = tv_terrain_make_plane(&g, 0.0, 0.1, 0.0, &err);
  tvPose p = tv_pose_from_euler(0, 0, 0.125 - 0.012, 0, 0, 0);
  tvContactOptions o = tv_contact_options_default();
  o.want_columns = 1;
  o.want_normal = 0;
  tvVolumeMetrics m;
  tvWrench wr;
  size_t nc;
  assert_int_equal(tv_contact_query(bare, s.w, &p, &o, s.cs, &m, &err), TV_OK);
  const tvContactColumn* c = tv_contact_columns(s.cs, &nc);
  assert_int_equal(tv_wheel_wrench(bare, &s.tab, s.w, &p, &mo, &m, c, nc, &fp, fs2, &wr, &err),
                   TV_ERR_INVALID);
  assert_non_null(strstr(err.msg, "want_normal"));
  o.want_normal = 1;
  assert_int_equal(tv_contact_query(bare, s.w, &p, &o, s.cs, &m, &err), TV_OK);
  c = tv_contact_columns(s.cs, &nc);
  assert_int_equal(tv_wheel_wrench(bare, &s.tab, s.w, &p, &mo, &m, c, nc, &fp, fs2, &wr, &err),
                   TV_OK);
  assert_true(wr.normal > 0);
  tv_terrain_destroy(bare);
  tv_contact_scratch_destroy(cs2);
  tv_force_scratch_destroy(fs2);
  tv_wheel_destroy(mesh);
  teardown_setup(&s);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(formulations_agree),
      cmocka_unit_test(kinematics),
      cmocka_unit_test(slope_frame),
      cmocka_unit_test(references),
      cmocka_unit_test(batch_commit_equals_serial),
      cmocka_unit_test(batch_commit_after_outside_write),
      cmocka_unit_test(bulldozed_tiles),
      cmocka_unit_test(tall_transport_ridge),
      cmocka_unit_test(transport_cells_by_hand),
      cmocka_unit_test(bulldozed_rim_by_hand),
      cmocka_unit_test(column_areas_and_cohesion),
      cmocka_unit_test(distributed_by_hand),
      cmocka_unit_test(load_sums_by_hand),
      cmocka_unit_test(load_sums_in_column_order),
      cmocka_unit_test(gather_without_layers),
      cmocka_unit_test(distributed_on_the_axle),
      cmocka_unit_test(commit_without_balance),
      cmocka_unit_test(commit_of_other_columns),
      cmocka_unit_test(commit_after_another),
      cmocka_unit_test(patch_extent_by_hand),
      cmocka_unit_test(column_power_against_pow),
      cmocka_unit_test(contact_normal_same_as_plain),
      cmocka_unit_test(wrench_without_the_query_normal),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
