/* test_engine_slice.c: mesh wheels sliced along rows (engine_slice.c), against the analytic
 * torus, against Embree rays at 1 mm, the grouser aliasing that slicing removes, and no
 * contact beyond a wheel's sides. */
#include <string.h>

#include "engine_internal.h"
#include "test_quadrature.h"
#include "test_util.h"
#include "tv_engine.h"

static tvTerrain* flat(double cell, double size, double shift) {
  int32_t n = (int32_t)ceil(size / cell);
  tvGrid g = {n, n, cell, -0.5 * n * cell + shift, -0.5 * n * cell + shift};
  tvError err;
  tvTerrain* t = tv_terrain_make_flat(&g, 0.0, &err);
  assert_non_null(t);
  return t;
}

static tvWheel* mesh(const char* path, tvMeshMode mode) {
  tvMeshOptions o = tv_mesh_options_default();
  o.mode = mode;
  tvError err;
  tvWheel* w = tv_wheel_load_mesh(path, &o, &err);
  if (!w) print_error("%s\n", err.msg);
  assert_non_null(w);
  return w;
}

/* a square of rough ground side across at cell, centred on the origin: RMS 4 mm, longest
 * wavelength 0.4 m, 5 octaves, seeded */
static tvTerrain* rough_square(double side, double cell, uint64_t seed) {
  int32_t n = (int32_t)ceil(side / cell);
  tvGrid g = {n, n, cell, -0.5 * side, -0.5 * side};
  tvRoughSpec rs = {0.0, 0.004, 0.4, 5, 0.5, seed};
  tvError err;
  tvTerrain* t = tv_terrain_make_rough(&g, &rs, &err);
  assert_non_null(t);
  return t;
}

static tvVolumeMetrics query(const tvTerrain* t, const tvWheel* w, tvPose p, tvMeshMethod method,
                             int rays, double n) {
  tvContactOptions o = tv_contact_options_default();
  o.method = method;
  o.rays_per_cell = rays;
  o.exponent = n;
  tvContactScratch* s = tv_contact_scratch_create();
  tvVolumeMetrics m;
  tvError err;
  assert_int_equal(tv_contact_query(t, w, &p, &o, s, &m, &err), TV_OK);
  tv_contact_scratch_destroy(s);
  return m;
}

#define TORUS TV_MESH_DIR "/torus_256x64.obj"
#define GROUSER TV_MESH_DIR "/grouser_wheel.obj"

/* the 256 x 64 tessellated torus converges to the analytic one, in both modes */
static void torus_mesh_matches_analytic(void** state) {
  (void)state;
  tvTerrain* t = flat(0.001, 0.4, 0.00037);
  RefMetrics ref;
  ref_torus(0.125, 0.05, 0.01, &ref);
  tvMeshMode modes[2] = {TV_MESH_SOLID, TV_MESH_ENVELOPE};
  for (int k = 0; k < 2; k++) {
    tvWheel* w = mesh(TORUS, modes[k]);
    tvVolumeMetrics m =
        query(t, w, tv_pose_from_euler(0, 0, 0.115, 0, 0.3, 0), TV_METHOD_SLICE, 1, 0);
    assert_rel(m.volume, 2.380185e-5, 5e-3);
    assert_abs(m.centroid[2] - 0.115, ref.centroid[2], 2e-5);
    for (int q = 0; q < 3; q++) assert_rel(m.inertia[4 * q], ref.inertia[4 * q], 2e-2);
    tv_wheel_destroy(w);
  }
  tv_terrain_destroy(t);
}

/* the cambered analytic torus (Newton, and the marching path when deep) equals the sliced
 * tessellation of the same torus: two unrelated computations */
static void cambered_torus_analytic_equals_mesh(void** state) {
  (void)state;
  tvTerrain* t = flat(0.001, 0.5, 0);
  tvError err;
  tvWheel* a = tv_wheel_create_torus(0.125, 0.05, &err);
  tvWheel* m = mesh(TORUS, TV_MESH_SOLID);
  double cambers[4] = {5, 15, 30, 60};
  for (int k = 0; k < 4; k++) {
    double g = cambers[k] * M_PI / 180;
    double low = 0.075 * cos(g) + 0.05;
    double depths[2] = {0.01, 0.06}; /* the second is deep enough for the marching path */
    for (int d = 0; d < 2; d++) {
      tvPose p = tv_pose_from_euler(0.003, -0.002, low - depths[d], g, 0.7, 0.4);
      tvVolumeMetrics va = query(t, a, p, TV_METHOD_AUTO, 1, 0);
      tvVolumeMetrics vm = query(t, m, p, TV_METHOD_SLICE, 1, 0);
      print_message("camber %2.0f deg depth %.2f: analytic %.6e mesh %.6e\n", cambers[k], depths[d],
                    va.volume, vm.volume);
      assert_rel(vm.volume, va.volume, 5e-3);
      for (int q = 0; q < 3; q++) assert_abs(vm.centroid[q], va.centroid[q], 2e-4);
    }
  }
  tv_wheel_destroy(a);
  tv_wheel_destroy(m);
  tv_terrain_destroy(t);
}

/* the grousered wheel, 2 cm deep: sliced 1 cm cells within 2 % of 1 mm rays for every grid
 * phase and yaw (V, centroid, hypervolume), and 1 mm rays agree with 1 mm slices (converged) */
static void grousers_at_1cm(void** state) {
  (void)state;
  tvWheel* w = mesh(GROUSER, TV_MESH_ENVELOPE);
  tvTerrain* fine = flat(0.001, 0.8, 0);
  double yaws[4] = {0, 20, 45, 90};
  double worst_v = 0, worst_h = 0;
  for (int y = 0; y < 4; y++)
    for (int ph = 0; ph < 5; ph++) {
      double off = 0.002 * ph + 0.0003;
      tvPose p = tv_pose_from_euler(off, 0.7 * off, 0.23, 0, 0.05 * ph, yaws[y] * M_PI / 180);
      tvVolumeMetrics ref = query(fine, w, p, TV_METHOD_RAYS, 1, 1.1);
      if (ph == 0) {
        tvVolumeMetrics sl = query(fine, w, p, TV_METHOD_SLICE, 1, 1.1);
        assert_rel(sl.volume, ref.volume, 3e-3);
      }
      tvTerrain* coarse = flat(0.01, 0.8, 0);
      tvVolumeMetrics m = query(coarse, w, p, TV_METHOD_SLICE, 1, 1.1);
      double ev = fabs(m.volume / ref.volume - 1), eh = fabs(m.hypervolume / ref.hypervolume - 1);
      if (ev > worst_v) worst_v = ev;
      if (eh > worst_h) worst_h = eh;
      assert_rel(m.volume, ref.volume, 2e-2);
      assert_rel(m.hypervolume, ref.hypervolume, 2e-2);
      // the centroid: 2 % of its depth below the axle, and of the patch half-length
      assert_rel(p.pos[2] - m.centroid[2], p.pos[2] - ref.centroid[2], 2e-2);
      assert_abs(m.centroid[0], ref.centroid[0], 2e-3);
      assert_abs(m.centroid[1], ref.centroid[1], 2e-3);
      tv_terrain_destroy(coarse);
    }
  print_message("grousered wheel at 1 cm: worst volume error %.3f %%, hypervolume %.3f %%\n",
                100 * worst_v, 100 * worst_h);
  tv_terrain_destroy(fine);
  tv_wheel_destroy(w);
}

/* pressed 6 mm, less than the grousers' 7.5 mm: only grousers touch. One plain ray per 1 cm
 * column sees a share that swings with the grid phase, 2 cm columns miss the grousers at some
 * phase; slicing stays within 2 % at every phase */
static void plain_rays_alias_grousers(void** state) {
  (void)state;
  tvWheel* w = mesh(GROUSER, TV_MESH_ENVELOPE);
  tvTerrain* fine = flat(0.001, 0.8, 0);
  double lo = INFINITY, hi = 0;
  int none_at_2cm = 0;
  for (int ph = 0; ph < 10; ph++) {
    double off = 0.001 * ph;
    tvPose p = tv_pose_from_euler(off, 0, 0.25 - 0.006, 0, 0, 0);
    tvVolumeMetrics ref = query(fine, w, p, TV_METHOD_RAYS, 1, 0);
    tvTerrain* c1 = flat(0.01, 0.8, 0);
    tvTerrain* c2 = flat(0.02, 0.8, 0);
    double r1 = query(c1, w, p, TV_METHOD_RAYS, 1, 0).volume / ref.volume;
    double r2 = query(c2, w, p, TV_METHOD_RAYS, 1, 0).volume / ref.volume;
    if (r1 < lo) lo = r1;
    if (r1 > hi) hi = r1;
    if (r2 == 0.0) none_at_2cm = 1;
    assert_rel(query(c1, w, p, TV_METHOD_SLICE, 1, 0).volume, ref.volume, 2e-2);
    tv_terrain_destroy(c1);
    tv_terrain_destroy(c2);
  }
  print_message("plain 1 cm rays see %.0f %% to %.0f %% of the grouser volume\n", 100 * lo,
                100 * hi);
  assert_true(hi - lo > 0.3);
  assert_true(none_at_2cm);
  tv_terrain_destroy(fine);
  tv_wheel_destroy(w);
}

/* the watertight grousered wheel in solid mode: slices against solid-mode rays (parity) */
static void solid_mode_matches_parity_rays(void** state) {
  (void)state;
  tvWheel* w = mesh(GROUSER, TV_MESH_SOLID);
  tvTerrain* fine = flat(0.001, 0.8, 0);
  tvTerrain* coarse = flat(0.01, 0.8, 0);
  tvPose p = tv_pose_from_euler(0.0031, 0.002, 0.23, 0, 0.1, 0.3);
  tvVolumeMetrics ref = query(fine, w, p, TV_METHOD_RAYS, 1, 0);
  tvVolumeMetrics m = query(coarse, w, p, TV_METHOD_SLICE, 1, 0);
  assert_rel(m.volume, ref.volume, 2e-2);
  // solid mode leaves the pockets beside the grousers empty; envelope mode fills them
  tvWheel* e = mesh(GROUSER, TV_MESH_ENVELOPE);
  assert_true(query(coarse, e, p, TV_METHOD_SLICE, 1, 0).volume > m.volume);
  tv_wheel_destroy(e);
  tv_terrain_destroy(fine);
  tv_terrain_destroy(coarse);
  tv_wheel_destroy(w);
}

/* the real CAD wheel of the shared data: open, non-manifold, envelope only */
static void viper_wheel(void** state) {
  (void)state;
  char buf[4096];
  const char* path = test_data("wheels/viper_wheel.obj", buf, sizeof buf);
  if (!path) skip();
  tvMeshOptions o = tv_mesh_options_default();
  o.mode = TV_MESH_SOLID;
  tvError err;
  assert_null(tv_wheel_load_mesh(path, &o, &err));
  print_message("%s\n", err.msg);
  assert_non_null(strstr(err.msg, "2 open"));
  assert_non_null(strstr(err.msg, "1 non-manifold"));
  tvWheel* w = mesh(path, TV_MESH_ENVELOPE);
  assert_rel(tv_wheel_radius(w), 0.25, 2e-3);
  tvTerrain* fine = flat(0.001, 0.8, 0);
  tvTerrain* coarse = flat(0.01, 0.8, 0);
  for (int ph = 0; ph < 3; ph++) {
    tvPose p = tv_pose_from_euler(0.003 * ph, 0, 0.23, 0, 0.1 * ph, 0.2 * ph);
    tvVolumeMetrics ref = query(fine, w, p, TV_METHOD_RAYS, 1, 0);
    assert_rel(query(coarse, w, p, TV_METHOD_SLICE, 1, 0).volume, ref.volume, 2e-2);
  }
  tv_terrain_destroy(fine);
  tv_terrain_destroy(coarse);
  tv_wheel_destroy(w);
}

/* slicing with one and two threads: the same bits */
static void slice_threads_bitwise(void** state) {
  (void)state;
  tvWheel* w = mesh(GROUSER, TV_MESH_ENVELOPE);
  tvGrid g = {1000, 1000, 0.001, -0.5, -0.5};
  tvRoughSpec rs = {0.0, 0.004, 0.3, 4, 0.5, 3};
  tvError err;
  tvTerrain* t = tv_terrain_make_rough(&g, &rs, &err);
  tvPose p = tv_pose_from_euler(0.01, 0.02, 0.235, 0.05, 0.4, 0.7);
  tvContactOptions o = tv_contact_options_default();
  o.exponent = 0.8;
  tvContactScratch* s = tv_contact_scratch_create();
  tvVolumeMetrics a, b;
  o.threads = 1;
  assert_int_equal(tv_contact_query(t, w, &p, &o, s, &a, &err), TV_OK);
  o.threads = 2;
  assert_int_equal(tv_contact_query(t, w, &p, &o, s, &b, &err), TV_OK);
  assert_true(a.volume > 0 && a.columns_visited > 20000);
  assert_memory_equal(&a, &b, sizeof a);
  tv_contact_scratch_destroy(s);
  tv_terrain_destroy(t);
  tv_wheel_destroy(w);
}

/* A wheel whose sides lie on row boundaries (the grousered wheel, 0.40 m wide, centred on a 1 cm
 * grid, heading along x, pitched and rolled by rounding's worth) has contact columns in the rows
 * it covers only: none in the rows beyond its sides, where a sliver of the side within
 * rounding of the boundary once gave columns of nanometres that the force model counted as
 * contact area (and cohesion) */
static void no_columns_beyond_the_sides(void** state) {
  (void)state;
  tvWheel* w = mesh(GROUSER, TV_MESH_ENVELOPE);
  tvTerrain* t = flat(0.01, 1.0, 0.0);
  double pitch[] = {0.0, 0.1, 0.3, 1.3}, roll[] = {0.0, 1e-12, -1e-12};
  tvContactOptions o = tv_contact_options_default();
  o.want_columns = 1;
  tvContactScratch* s = tv_contact_scratch_create();
  tvError err;
  for (int a = 0; a < 4; a++)
    for (int b = 0; b < 3; b++) {
      tvPose p = tv_pose_from_euler(0.0, 0.0, 0.23, roll[b], pitch[a], 0.0);
      tvVolumeMetrics m;
      assert_int_equal(tv_contact_query(t, w, &p, &o, s, &m, &err), TV_OK);
      size_t n = 0;
      const tvContactColumn* c = tv_contact_columns(s, &n);
      assert_true(n > 100);
      const tvGrid* g = tv_terrain_grid(t);
      double area = 0;
      for (size_t k = 0; k < n; k++) area += c[k].area;
      assert_rel(area, m.area, 1e-6); /* the columns' areas are the contact area */
      for (size_t k = 0; k < n; k++) {
        double y = g->y0 + (c[k].j + 0.5) * g->cell;
        if (fabs(y) > 0.2)
          print_error("pitch %g roll %g: column at y %.4f m, depth %.3g m\n", pitch[a], roll[b], y,
                      (double)c[k].depth);
        assert_true(fabs(y) < 0.2);
      }
    }
  tv_contact_scratch_destroy(s);
  tv_terrain_destroy(t);
  tv_wheel_destroy(w);
}

/* the largest difference between two results, relative to each quantity's scale: V, V_n and
 * the area to themselves, centroids to the wheel's radius, the inertia to its trace */
static double metrics_diff(const tvVolumeMetrics* a, const tvVolumeMetrics* b) {
  double d = fabs(a->volume - b->volume) / fabs(b->volume);
  d = fmax(d, fabs(a->hypervolume - b->hypervolume) / fabs(b->hypervolume));
  d = fmax(d, fabs(a->area - b->area) / fabs(b->area));
  double tr = fabs(b->inertia[0]) + fabs(b->inertia[4]) + fabs(b->inertia[8]);
  for (int q = 0; q < 3; q++) {
    d = fmax(d, fabs(a->centroid[q] - b->centroid[q]) / 0.25);
    d = fmax(d, fabs(a->hyper_centroid[q] - b->hyper_centroid[q]) / 0.25);
  }
  for (int q = 0; q < 9; q++) d = fmax(d, fabs(a->inertia[q] - b->inertia[q]) / tr);
  return d;
}

/* The planes in the middle of the grousered wheel's tread all see one cross-section, shifted:
 * a query takes them from one template plane. It must agree with every plane cut on its own
 * (the reference) to rounding, for yawed (rows along x and along y), cambered and spun wheels,
 * both modes, on rough ground at three cell sizes; a small yaw and camber use the template */
/* one scratch reused across meshes of different vertex counts and poses gives the bits a fresh
 * scratch gives each query (its per-query vertex transforms are never stale) */
static void reused_scratch_bitwise(void** state) {
  (void)state;
  tvTerrain* t = flat(0.005, 0.8, 0.0013);
  tvWheel* wheels[2] = {mesh(GROUSER, TV_MESH_ENVELOPE), mesh(TORUS, TV_MESH_SOLID)};
  double z[2] = {0.19, 0.11};
  tvContactOptions o = tv_contact_options_default();
  o.method = TV_METHOD_SLICE;
  tvContactScratch* s = tv_contact_scratch_create();
  tvError err;
  for (int q = 0; q < 8; q++) {
    int k = (q / 2) % 2; /* wheels 0 0 1 1 0 0 1 1: each pose after the same and the other */
    tvPose p = tv_pose_from_euler(0.003 * q, -0.002 * q, z[k], 0.05 * (q % 3), 0.4 * q, 0.3 * q);
    tvVolumeMetrics m, fresh;
    assert_int_equal(tv_contact_query(t, wheels[k], &p, &o, s, &m, &err), TV_OK);
    fresh = query(t, wheels[k], p, TV_METHOD_SLICE, 1, 0);
    assert_true(fresh.volume > 0);
    assert_memory_equal(&m, &fresh, sizeof m);
  }
  tv_contact_scratch_destroy(s);
  for (int k = 0; k < 2; k++) tv_wheel_destroy(wheels[k]);
  tv_terrain_destroy(t);
}

static void template_matches_plane_cuts(void** state) {
  (void)state;
  double cells[3] = {0.01, 0.005, 0.0137};
  double yaw[6] = {0.0, 0.07, -0.3, 0.75, 1.6, 2.9}, roll[3] = {0.0, 0.09, -0.25};
  tvMeshMode modes[2] = {TV_MESH_ENVELOPE, TV_MESH_SOLID};
  tvContactOptions o = tv_contact_options_default();
  o.method = TV_METHOD_SLICE;
  o.exponent = 0.8;
  tvContactScratch* s = tv_contact_scratch_create();
  tvContactScratch* ref = tv_contact_scratch_create();
  ref->slice_reference = 1;
  tvError err;
  int used = 0, cases = 0;
  for (int k = 0; k < 2; k++) {
    tvWheel* w = mesh(GROUSER, modes[k]);
    for (int c = 0; c < 3; c++) {
      int32_t n = (int32_t)ceil(1.2 / cells[c]);
      tvGrid g = {n, n, cells[c], -0.6, -0.6};
      tvRoughSpec rs = {0.0, 0.005, 0.5, 5, 0.5, 11 + (uint64_t)c};
      tvTerrain* t = tv_terrain_make_rough(&g, &rs, &err);
      assert_non_null(t);
      for (int a = 0; a < 6; a++)
        for (int b = 0; b < 3; b++) {
          double spin = 0.37 * (a + 3 * b + 7 * c), x = 0.013 * (a - b), y = 0.011 * (c - a);
          tvPose p = tv_pose_from_euler(x, y, tv_terrain_height_at(t, x, y) + 0.232, roll[b], spin,
                                        yaw[a]);
          tvVolumeMetrics m, mr;
          assert_int_equal(tv_contact_query(t, w, &p, &o, s, &m, &err), TV_OK);
          assert_int_equal(tv_contact_query(t, w, &p, &o, ref, &mr, &err), TV_OK);
          assert_int_equal(ref->tmpl_count, 0);
          assert_true(mr.volume > 0);
          double d = metrics_diff(&m, &mr);
          if (d > 1e-10)
            print_error("mode %d cell %g yaw %g roll %g: relative difference %.3g\n", k, cells[c],
                        yaw[a], roll[b], d);
          assert_true(d <= 1e-10);
          assert_true(m.columns_in_contact == mr.columns_in_contact);
          cases++;
          if (s->tmpl_count > 0) used++;
          // a small yaw and camber leave most of the tread's planes to the template
          if (fabs(roll[b]) < 0.1 && (a == 0 || a == 1)) assert_true(s->tmpl_count > 10);
        }
      tv_terrain_destroy(t);
    }
    tv_wheel_destroy(w);
  }
  assert_true(used > cases / 2);
  tv_contact_scratch_destroy(ref);
  tv_contact_scratch_destroy(s);
}

/* the columns of a query in s as those of the same query in ref, cell by cell (they hold
 * floats: a last bit may differ); returns their count */
static size_t columns_match(const tvContactScratch* s, const tvContactScratch* ref) {
  size_t nc = 0, nr = 0;
  const tvContactColumn* cc = tv_contact_columns(s, &nc);
  const tvContactColumn* cr = tv_contact_columns(ref, &nr);
  assert_int_equal(nc, nr);
  for (size_t k = 0; k < nc; k++) {
    assert_int_equal(cc[k].i, cr[k].i);
    assert_int_equal(cc[k].j, cr[k].j);
    assert_abs(cc[k].depth, cr[k].depth, 2e-7 * cr[k].depth + 1e-12);
    assert_abs(cc[k].z_low, cr[k].z_low, 1e-7);
    assert_abs(cc[k].area, cr[k].area, 2e-7 * cr[k].area);
  }
  return nc;
}

/* one query by the fast path (scratch s) against the part-by-part reference (ref): the metrics
 * within 1e-11 relative, the deepest point within 1e-12 m and every column (columns_match);
 * returns the columns' count */
static size_t matches_reference(const tvTerrain* t, const tvWheel* w, const tvPose* p,
                                const tvContactOptions* o, tvContactScratch* s,
                                tvContactScratch* ref) {
  tvError err;
  tvVolumeMetrics m, mr;
  int rc = tv_contact_query(t, w, p, o, s, &m, &err);
  if (rc != TV_OK) print_error("%s\n", err.msg);
  assert_int_equal(rc, TV_OK);
  assert_int_equal(tv_contact_query(t, w, p, o, ref, &mr, &err), TV_OK);
  assert_true(mr.volume > 0);
  double dm = metrics_diff(&m, &mr);
  if (dm > 1e-11)
    print_error("pose (%g, %g, %g) quat (%g, %g, %g, %g): relative difference %.3g\n", p->pos[0],
                p->pos[1], p->pos[2], p->quat[0], p->quat[1], p->quat[2], p->quat[3], dm);
  assert_true(dm <= 1e-11);
  assert_abs(m.max_depth, mr.max_depth, 1e-12);
  return columns_match(s, ref);
}

/* Inside the patch a plane's envelope is integrated cell by cell from prefix integrals, and runs
 * of such cells take their moments once; it must agree with integrating every part on its own
 * (the reference), column by column: the grousered wheel and the tessellated torus, yawed (rows
 * along x and y, planes from the template and cut on their own), cambered, shallow and deep, on
 * rough ground at three cell sizes, with and without no-data cells under the wheel */
static void envelope_cells_match_parts(void** state) {
  (void)state;
  double cells[3] = {0.01, 0.005, 0.0137};
  double yaw[5] = {0.0, 0.07, -0.4, 1.6, 2.6}, roll[3] = {0.0, 0.11, -0.2};
  double sink[2] = {0.005, 0.03};
  const char* paths[2] = {GROUSER, TORUS};
  tvContactOptions o = tv_contact_options_default();
  o.method = TV_METHOD_SLICE;
  o.exponent = 0.8;
  o.want_columns = 1;
  tvContactScratch* s = tv_contact_scratch_create();
  tvContactScratch* ref = tv_contact_scratch_create();
  ref->slice_reference = 1;
  tvError err;
  int columns = 0;
  for (int wi = 0; wi < 2; wi++) {
    tvWheel* w = mesh(paths[wi], TV_MESH_ENVELOPE);
    double radius = wi == 0 ? 0.25 : 0.125;
    for (int c = 0; c < 3; c++)
      for (int holes = 0; holes < 2; holes++) {
        tvTerrain* t = rough_square(1.2, cells[c], 5 + (uint64_t)c);
        if (holes) {
          // a few cells without data under the wheel
          float* h = tv_terrain_heights(t);
          int32_t n = tv_terrain_grid(t)->nx;
          for (int q = 0; q < 12; q++) {
            int32_t i = n / 2 - 6 + q, j = n / 2 - 3 + (q * 5) % 7;
            h[(size_t)j * (size_t)n + (size_t)i] = NAN;
          }
          assert_int_equal(tv_terrain_commit(t, &err), TV_OK);
        }
        for (int a = 0; a < 5; a++)
          for (int b = 0; b < 3; b++)
            for (int d = 0; d < 2; d++) {
              double x = 0.007 * (a - b), y = 0.009 * (c - a) + 0.003 * d;
              // (the ground beside the holes)
              double z = tv_terrain_height_at(t, x + 0.09, y) + radius - sink[d];
              tvPose p = tv_pose_from_euler(x, y, z, roll[b], 0.29 * (a + 2 * b + 5 * d), yaw[a]);
              columns += (int)matches_reference(t, w, &p, &o, s, ref);
            }
        tv_terrain_destroy(t);
      }
    tv_wheel_destroy(w);
  }
  assert_true(columns > 10000);
  tv_contact_scratch_destroy(ref);
  tv_contact_scratch_destroy(s);
}

/* A prism wheel whose lower outline has its corners on the cell edges (all binary fractions, so
 * exactly): the envelope's pieces end on the edges, where a cell's walk hands over to the next
 * piece; it must agree with the part-by-part reference column by column, flat and rough, and
 * without moments give the same columns to the bit (a run's cell after an edge where a piece
 * starts takes the prefix integral there from the piece's row, as the walk without runs does) */
static void envelope_ends_on_cell_edges(void** state) {
  (void)state;
  enum { NA = 21, NV = 2 * (NA + 2) + 2 };
  const double h = 0.0078125, rad = 0.2, half = 0.09375;
  double v[3 * NV];
  // the outline in (x, z): the lower arc at x = -10 h ... 10 h (times 2), then two top corners
  double ox[NA + 2], oz[NA + 2];
  for (int q = 0; q < NA; q++) {
    ox[q] = (q - NA / 2) * 2 * h;
    oz[q] = -sqrt(rad * rad - ox[q] * ox[q]);
  }
  ox[NA] = ox[NA - 1], oz[NA] = 0.1;
  ox[NA + 1] = ox[0], oz[NA + 1] = 0.1;
  int m = NA + 2;
  for (int side = 0; side < 2; side++) {
    for (int q = 0; q < m; q++) {
      double* p = v + 3 * (side * m + q);
      p[0] = ox[q], p[1] = side ? half : -half, p[2] = oz[q];
    }
    double* c = v + 3 * (2 * m + side);
    c[0] = 0.0, c[1] = side ? half : -half, c[2] = -0.05;
  }
  uint32_t tri[3 * 4 * (NA + 2)];
  uint32_t nt = 0;
  for (int q = 0; q < m; q++) {
    uint32_t a = (uint32_t)q, b = (uint32_t)((q + 1) % m);
    // the tread between the two outlines, and each side's fan about its centre
    uint32_t t4[12] = {a,
                       b,
                       (uint32_t)m + b,
                       a,
                       (uint32_t)m + b,
                       (uint32_t)m + a,
                       (uint32_t)(2 * m),
                       b,
                       a,
                       (uint32_t)(2 * m + 1),
                       (uint32_t)m + a,
                       (uint32_t)m + b};
    memcpy(tri + 3 * nt, t4, sizeof t4);
    nt += 4;
  }
  tvMeshOptions mo = tv_mesh_options_default();
  mo.keep_origin = 1;
  tvError err;
  tvWheel* w = tv_wheel_create_mesh("prism", v, NV, tri, nt, &mo, &err);
  if (!w) print_error("%s\n", err.msg);
  assert_non_null(w);
  tvGrid g = {128, 128, h, -0.5, -0.5};
  tvRoughSpec rs = {0.0, 0.003, 0.3, 4, 0.5, 21};
  tvTerrain* ts[2] = {tv_terrain_make_flat(&g, 0.0, &err), tv_terrain_make_rough(&g, &rs, &err)};
  tvContactOptions o = tv_contact_options_default();
  o.method = TV_METHOD_SLICE;
  o.want_columns = 1;
  o.exponent = 1.1; /* (the hypervolume sums the cells' depths in double) */
  tvContactOptions ol = o;
  ol.want_moments = 0;
  tvContactScratch* s = tv_contact_scratch_create();
  tvContactScratch* sl = tv_contact_scratch_create();
  tvContactScratch* ref = tv_contact_scratch_create();
  ref->slice_reference = 1;
  for (int k = 0; k < 2; k++) {
    assert_non_null(ts[k]);
    for (int q = 0; q < 4; q++) {
      tvPose p = tv_pose_from_euler(q * h, 0.25 * q * h, 0.2 - 0.004 * (q + 1), 0.0, 0.0, 0.0);
      matches_reference(ts[k], w, &p, &o, s, ref);
      tvVolumeMetrics ml;
      assert_int_equal(tv_contact_query(ts[k], w, &p, &ol, sl, &ml, &err), TV_OK);
      tvVolumeMetrics mf;
      assert_int_equal(tv_contact_query(ts[k], w, &p, &o, s, &mf, &err), TV_OK);
      assert_true(ml.hypervolume == mf.hypervolume);
      size_t nc = 0, nl = 0;
      const tvContactColumn* cc = tv_contact_columns(s, &nc);
      const tvContactColumn* cl = tv_contact_columns(sl, &nl);
      assert_int_equal(nc, nl);
      assert_memory_equal(cc, cl, nc * sizeof *cc);
    }
    tv_terrain_destroy(ts[k]);
  }
  tv_contact_scratch_destroy(ref);
  tv_contact_scratch_destroy(sl);
  tv_contact_scratch_destroy(s);
  tv_wheel_destroy(w);
}

/* on a tilted plane the contact normal is the plane's, every cell's central difference being
 * its slope: inside the grid and on its border row (the careful version), with rows along x
 * (yaw 0) and along y (yaw 90) */
static void normal_on_tilted_plane(void** state) {
  (void)state;
  tvWheel* w = mesh(GROUSER, TV_MESH_ENVELOPE);
  const double sx = 0.08, sy = -0.05;
  tvGrid g = {80, 80, 0.01, -0.4, -0.4};
  tvError err;
  tvTerrain* t = tv_terrain_make_plane(&g, 0.0, sx, sy, &err);
  assert_non_null(t);
  double nn = sqrt(sx * sx + sy * sy + 1);
  // near the middle, and over the grid's lower border in y
  double places[2][2] = {{0.013, -0.021}, {0.02, -0.385}};
  double yaws[2] = {0, 90};
  for (int q = 0; q < 2; q++)
    for (int y = 0; y < 2; y++) {
      double x0 = places[q][0], y0 = places[q][1];
      tvPose p = tv_pose_from_euler(x0, y0, sx * x0 + sy * y0 + 0.23, 0, 0, yaws[y] * M_PI / 180);
      tvVolumeMetrics m = query(t, w, p, TV_METHOD_SLICE, 1, 0);
      assert_true(m.volume > 0);
      assert_abs(m.normal[0], -sx / nn, 1e-5);
      assert_abs(m.normal[1], -sy / nn, 1e-5);
      assert_abs(m.normal[2], 1 / nn, 1e-5);
    }
  tv_terrain_destroy(t);
  tv_wheel_destroy(w);
}

/* no-data cells under a mesh wheel, rows along x and along y: each is counted, and the volume
 * is the full one less the depth times the area of those cells in the full query's columns */
static void nodata_in_both_row_directions(void** state) {
  (void)state;
  tvWheel* w = mesh(TORUS, TV_MESH_ENVELOPE);
  tvTerrain* t = flat(0.002, 0.6, 0.0);
  tvTerrain* holes = flat(0.002, 0.6, 0.0);
  const tvGrid* g = tv_terrain_grid(t);
  float* h = tv_terrain_heights(holes);
  // every third cell of a block inside the patch (2 cm by 1.4 cm), so they fall at every place
  // of a row's groups of four
  int n = 0;
  for (int32_t j = g->ny / 2 - 5; j < g->ny / 2 + 2; j++)
    for (int32_t i = g->nx / 2 - 5; i < g->nx / 2 + 5; i++)
      if ((i + 2 * j) % 3 == 0) {
        h[(size_t)j * (size_t)g->nx + (size_t)i] = NAN;
        n++;
      }
  tvError err;
  assert_int_equal(tv_terrain_commit(holes, &err), TV_OK);
  tvContactOptions o = tv_contact_options_default();
  o.method = TV_METHOD_SLICE;
  o.want_columns = 1;
  tvContactScratch* s = tv_contact_scratch_create();
  for (int y = 0; y < 2; y++) {
    tvPose p = tv_pose_from_euler(0.0007, -0.0011, 0.115, 0, 0.2, y ? 0.5 * M_PI + 0.03 : 0.03);
    tvVolumeMetrics full, m;
    assert_int_equal(tv_contact_query(t, w, &p, &o, s, &full, &err), TV_OK);
    size_t nc = 0;
    const tvContactColumn* cols = tv_contact_columns(s, &nc);
    double lost = 0.0;
    int under = 0;
    for (size_t q = 0; q < nc; q++)
      if (isnan(h[(size_t)cols[q].j * (size_t)g->nx + (size_t)cols[q].i])) {
        lost += (double)cols[q].depth * (double)cols[q].area;
        under++;
      }
    assert_int_equal(under, n); /* (the block lies inside the patch) */
    assert_int_equal(full.columns_nodata, 0);
    assert_int_equal(tv_contact_query(holes, w, &p, &o, s, &m, &err), TV_OK);
    assert_int_equal(m.columns_nodata, n);
    assert_int_equal(full.columns_in_contact - m.columns_in_contact, n);
    assert_rel(m.volume, full.volume - lost, 1e-6); /* (the columns hold floats) */
  }
  tv_contact_scratch_destroy(s);
  tv_terrain_destroy(holes);
  tv_terrain_destroy(t);
  tv_wheel_destroy(w);
}

/* without moments (what the force laws ask): the same columns to the bit, the same area,
 * normal, depth, hypervolume and counts, the volume as the sum of the columns' to rounding, the
 * centroid and inertia zero; without the normal besides, the normal zero and the rest the same
 * bits. Mesh wheels in envelope mode (rows along x and y, shallow ones with most cells at the
 * patch's rim, deep ones, cambered), in solid mode, and a cylinder */
static void moments_off_keeps_the_columns(void** state) {
  (void)state;
  double cells[2] = {0.01, 0.005};
  double yaw[3] = {0.05, -0.4, 1.6}, sink[2] = {0.004, 0.03};
  tvError err;
  tvWheel* wheels[4] = {mesh(GROUSER, TV_MESH_ENVELOPE), mesh(TORUS, TV_MESH_ENVELOPE),
                        mesh(TORUS, TV_MESH_SOLID), tv_wheel_create_cylinder(0.25, 0.4, &err)};
  assert_non_null(wheels[3]);
  double low[4] = {0.25, 0.125, 0.125, 0.25};
  tvContactScratch* s = tv_contact_scratch_create();
  tvContactScratch* sl = tv_contact_scratch_create();
  int compared = 0;
  for (int c = 0; c < 2; c++) {
    tvTerrain* t = rough_square(1.2, cells[c], 21 + (uint64_t)c);
    for (int wi = 0; wi < 4; wi++)
      for (int a = 0; a < 3; a++)
        for (int d = 0; d < 2; d++) {
          double x = 0.011 * a, y = -0.007 * d, roll = a == 1 ? 0.12 : 0.0;
          tvPose p = tv_pose_from_euler(x, y, tv_terrain_height_at(t, x, y) + low[wi] - sink[d],
                                        roll, 0.3 + a + d, yaw[a]);
          tvContactOptions o = tv_contact_options_default();
          o.want_columns = 1;
          o.exponent = 1.1;
          tvVolumeMetrics m, ml, mn;
          assert_int_equal(tv_contact_query(t, wheels[wi], &p, &o, s, &m, &err), TV_OK);
          o.want_moments = 0;
          assert_int_equal(tv_contact_query(t, wheels[wi], &p, &o, sl, &ml, &err), TV_OK);
          size_t nc = 0, nl = 0;
          const tvContactColumn* cc = tv_contact_columns(s, &nc);
          const tvContactColumn* cl = tv_contact_columns(sl, &nl);
          assert_int_equal(nc, nl);
          assert_memory_equal(cc, cl, nc * sizeof *cc);
          // without the normal besides (the force path's query): the normal zero, every other
          // output the same bits as with it
          o.want_normal = 0;
          assert_int_equal(tv_contact_query(t, wheels[wi], &p, &o, sl, &mn, &err), TV_OK);
          for (int k = 0; k < 3; k++) assert_true(mn.normal[k] == 0.0);
          memcpy(mn.normal, ml.normal, sizeof mn.normal);
          assert_memory_equal(&mn, &ml, sizeof mn);
          cl = tv_contact_columns(sl, &nl);
          assert_int_equal(nc, nl);
          assert_memory_equal(cc, cl, nc * sizeof *cc);
          assert_true(m.volume > 0);
          assert_rel(ml.volume, m.volume, 1e-12);
          for (int k = 0; k < 3; k++) {
            assert_true(ml.centroid[k] == 0.0);
            assert_true(ml.normal[k] == m.normal[k]);
            assert_true(ml.hyper_centroid[k] == m.hyper_centroid[k]);
          }
          for (int k = 0; k < 9; k++) assert_true(ml.inertia[k] == 0.0);
          assert_true(ml.area == m.area && ml.max_depth == m.max_depth);
          assert_true(ml.hypervolume == m.hypervolume);
          assert_int_equal(ml.columns_in_contact, m.columns_in_contact);
          assert_int_equal(ml.columns_visited, m.columns_visited);
          compared++;
        }
    tv_terrain_destroy(t);
  }
  assert_int_equal(compared, 48);
  tv_contact_scratch_destroy(sl);
  tv_contact_scratch_destroy(s);
  for (int k = 0; k < 4; k++) tv_wheel_destroy(wheels[k]);
}

/* a wheel over the terrain's border, rolling across it: the rows start inside the wheel, so each
 * plane's envelope begins before them (the template's first piece at the rows' start is searched
 * in a narrowed range); the fast path matches the part-by-part reference */
static void envelope_over_the_border(void** state) {
  (void)state;
  double yaw[6] = {0.0, 0.05, -0.3, 3.1, 1.57, -1.5};
  tvContactOptions o = tv_contact_options_default();
  o.method = TV_METHOD_SLICE;
  o.want_columns = 1;
  tvContactScratch* s = tv_contact_scratch_create();
  tvContactScratch* ref = tv_contact_scratch_create();
  ref->slice_reference = 1;
  tvError err;
  tvWheel* w = mesh(GROUSER, TV_MESH_ENVELOPE);
  tvGrid g = {120, 120, 0.01, -0.6, -0.6};
  tvRoughSpec rs = {0.0, 0.004, 0.4, 5, 0.5, 11};
  tvTerrain* t = tv_terrain_make_rough(&g, &rs, &err);
  assert_non_null(t);
  int templated = 0;
  for (int a = 0; a < 6; a++)
    for (int side = 0; side < 2; side++) {
      // the axle 0.12 m inside the border the wheel rolls across (x, or y for |yaw| near pi / 2)
      int across_y = fabs(fabs(yaw[a]) - 1.57) < 0.2;
      double e = side ? 0.48 : -0.48;
      double x = across_y ? 0.01 * a : e, y = across_y ? e : -0.01 * a;
      double z = tv_terrain_height_at(t, x, y) + 0.25 - 0.02;
      tvPose p = tv_pose_from_euler(x, y, z, 0.05 * (a - 2), 0.3 * a, yaw[a]);
      assert_true(matches_reference(t, w, &p, &o, s, ref) > 0);
      templated += s->tmpl_count > 0;
    }
  assert_true(templated >= 10);
  tv_terrain_destroy(t);
  tv_wheel_destroy(w);
  tv_contact_scratch_destroy(ref);
  tv_contact_scratch_destroy(s);
}

/* a batch of mixed wheels (grousered mesh in both modes, cylinder, torus), one of them above
 * the ground, on rough ground with columns and the hypervolume asked for: on 1, 2 and 3 threads
 * every result and every column equals the single query's, to the bit; a bad pose fails the
 * batch naming its wheel */
static void batch_of_mixed_wheels(void** state) {
  (void)state;
  tvGrid g = {400, 400, 0.005, -1.0, -1.0};
  tvRoughSpec rs = {0.0, 0.005, 0.5, 4, 0.5, 11};
  tvError err;
  tvTerrain* t = tv_terrain_make_rough(&g, &rs, &err);
  assert_non_null(t);
  tvWheel* env = mesh(GROUSER, TV_MESH_ENVELOPE);
  tvWheel* sol = mesh(GROUSER, TV_MESH_SOLID);
  tvWheel* cyl = tv_wheel_create_cylinder(0.25, 0.4, &err);
  tvWheel* tor = tv_wheel_create_torus(0.25, 0.1, &err);
  assert_non_null(cyl);
  assert_non_null(tor);
  const tvWheel* ws[6] = {env, cyl, sol, tor, env, env};
  tvPose poses[6];
  for (int k = 0; k < 6; k++)
    poses[k] =
        tv_pose_from_euler(-0.6 + 0.24 * k, 0.1 * (k % 3) - 0.1, 0.23, 0.02 * k, 0.3 * k, 0.05 * k);
  poses[4].pos[2] = 0.4; /* above the ground */
  tvContactOptions o = tv_contact_options_default();
  o.want_columns = 1;
  o.exponent = 1.1;
  tvContactScratch* one = tv_contact_scratch_create();
  tvContactScratch* sc[6];
  for (int k = 0; k < 6; k++) sc[k] = tv_contact_scratch_create();
  for (int threads = 1; threads <= 3; threads++) {
    tvVolumeMetrics out[6];
    assert_int_equal(tv_contact_batch(t, 6, ws, poses, &o, sc, threads, out, &err), TV_OK);
    for (int k = 0; k < 6; k++) {
      tvVolumeMetrics m;
      assert_int_equal(tv_contact_query(t, ws[k], &poses[k], &o, one, &m, &err), TV_OK);
      assert_memory_equal(&m, &out[k], sizeof m);
      assert_true(k == 4 ? m.volume == 0 : m.volume > 1e-4);
      size_t n1, n2;
      const tvContactColumn* c1 = tv_contact_columns(one, &n1);
      const tvContactColumn* c2 = tv_contact_columns(sc[k], &n2);
      assert_int_equal(n1, n2);
      if (n1) assert_memory_equal(c1, c2, n1 * sizeof *c1);
    }
  }
  tvPose bad[6];
  memcpy(bad, poses, sizeof bad);
  bad[3].pos[0] = NAN;
  tvVolumeMetrics out[6];
  assert_true(tv_contact_batch(t, 6, ws, bad, &o, sc, 2, out, &err) != TV_OK);
  assert_non_null(strstr(err.msg, "wheel 3"));
  for (int k = 0; k < 6; k++) tv_contact_scratch_destroy(sc[k]);
  tv_contact_scratch_destroy(one);
  tv_wheel_destroy(env);
  tv_wheel_destroy(sol);
  tv_wheel_destroy(cyl);
  tv_wheel_destroy(tor);
  tv_terrain_destroy(t);
}

/* a face vertical but for rounding (here a wheel's flat sides seen from a yawed, upright axle)
 * adds nothing: a polygonal wheel with its two side fans and the same wheel's tread alone give
 * the same columns to the bit and the same volume, at yaws that put the sides at every angle to
 * the rows, on rough ground at 1 cm and 5 mm (envelope mode: the tread alone is open) */
static void vertical_faces_add_nothing(void** state) {
  (void)state;
  enum { NA = 90, NV = 2 * NA + 2 };
  const double rad = 0.2, half = 0.1;
  double v[3 * NV];
  for (int side = 0; side < 2; side++) {
    for (int q = 0; q < NA; q++) {
      double a = 2 * M_PI * q / NA;
      double* p = v + 3 * (side * NA + q);
      p[0] = rad * cos(a), p[1] = side ? half : -half, p[2] = rad * sin(a);
    }
    double* c = v + 3 * (2 * NA + side);
    c[0] = 0.0, c[1] = side ? half : -half, c[2] = 0.0;
  }
  uint32_t tri[3 * 4 * NA];
  uint32_t nt = 0;
  // the tread first, then the two fans (left out of the second wheel)
  for (int q = 0; q < NA; q++) {
    uint32_t a = (uint32_t)q, b = (uint32_t)((q + 1) % NA);
    uint32_t t2[6] = {a, b, NA + b, a, NA + b, NA + a};
    memcpy(tri + 3 * nt, t2, sizeof t2);
    nt += 2;
  }
  uint32_t ntread = nt;
  for (int q = 0; q < NA; q++) {
    uint32_t a = (uint32_t)q, b = (uint32_t)((q + 1) % NA);
    uint32_t t2[6] = {2 * NA, b, a, 2 * NA + 1, NA + a, NA + b};
    memcpy(tri + 3 * nt, t2, sizeof t2);
    nt += 2;
  }
  tvMeshOptions mo = tv_mesh_options_default();
  mo.mode = TV_MESH_ENVELOPE;
  mo.keep_origin = 1;
  tvError err;
  tvWheel* whole = tv_wheel_create_mesh("sided", v, NV, tri, nt, &mo, &err);
  tvWheel* tread = tv_wheel_create_mesh("tread", v, NV, tri, ntread, &mo, &err);
  assert_non_null(whole);
  assert_non_null(tread);
  tvContactOptions o = tv_contact_options_default();
  o.method = TV_METHOD_SLICE;
  o.want_columns = 1;
  o.exponent = 1.3;
  tvContactScratch* sa = tv_contact_scratch_create();
  tvContactScratch* sb = tv_contact_scratch_create();
  double cells[2] = {0.01, 0.005}, yaws[5] = {0.0, 0.1, 0.37, 1.2, -0.8};
  int compared = 0;
  for (int c = 0; c < 2; c++) {
    tvTerrain* t = rough_square(1.0, cells[c], 5 + (uint64_t)c);
    for (int y = 0; y < 5; y++) {
      double x0 = 0.013 * y - 0.02, y0 = 0.007 * y;
      tvPose p = tv_pose_from_euler(x0, y0, tv_terrain_height_at(t, x0, y0) + rad - 0.015, 0.0,
                                    0.3 * y, yaws[y]);
      tvVolumeMetrics ma, mb;
      assert_int_equal(tv_contact_query(t, whole, &p, &o, sa, &ma, &err), TV_OK);
      assert_int_equal(tv_contact_query(t, tread, &p, &o, sb, &mb, &err), TV_OK);
      assert_true(ma.volume > 0);
      assert_true(ma.volume == mb.volume && ma.hypervolume == mb.hypervolume);
      size_t na = 0, nb = 0;
      const tvContactColumn* ca = tv_contact_columns(sa, &na);
      const tvContactColumn* cb = tv_contact_columns(sb, &nb);
      assert_int_equal(na, nb);
      assert_memory_equal(ca, cb, na * sizeof *ca);
      compared++;
    }
    tv_terrain_destroy(t);
  }
  assert_int_equal(compared, 10);
  tv_contact_scratch_destroy(sb);
  tv_contact_scratch_destroy(sa);
  tv_wheel_destroy(tread);
  tv_wheel_destroy(whole);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(torus_mesh_matches_analytic),
      cmocka_unit_test(cambered_torus_analytic_equals_mesh),
      cmocka_unit_test(grousers_at_1cm),
      cmocka_unit_test(plain_rays_alias_grousers),
      cmocka_unit_test(solid_mode_matches_parity_rays),
      cmocka_unit_test(viper_wheel),
      cmocka_unit_test(slice_threads_bitwise),
      cmocka_unit_test(no_columns_beyond_the_sides),
      cmocka_unit_test(reused_scratch_bitwise),
      cmocka_unit_test(template_matches_plane_cuts),
      cmocka_unit_test(envelope_cells_match_parts),
      cmocka_unit_test(envelope_over_the_border),
      cmocka_unit_test(envelope_ends_on_cell_edges),
      cmocka_unit_test(normal_on_tilted_plane),
      cmocka_unit_test(nodata_in_both_row_directions),
      cmocka_unit_test(moments_off_keeps_the_columns),
      cmocka_unit_test(batch_of_mixed_wheels),
      cmocka_unit_test(vertical_faces_add_nothing),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
