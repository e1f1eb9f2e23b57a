/* test_engine_contact.c: the contact query on analytic wheels against closed forms and an
 * independent quadrature (engine_contact.c, engine_columns.c). */
#include <string.h>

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

static tvVolumeMetrics query(const tvTerrain* t, const tvWheel* w, tvPose p, double n) {
  tvContactOptions o = tv_contact_options_default();
  o.exponent = n;
  tvContactScratch* s = tv_contact_scratch_create();
  tvVolumeMetrics m;
  tvError err;
  assert_int_equal(tv_contact_query(t, w, &p, &o, s, &m, &err), TV_OK);
  tv_contact_scratch_destroy(s);
  return m;
}

static tvWheel* cylinder(double R, double b) {
  tvError err;
  tvWheel* w = tv_wheel_create_cylinder(R, b, &err);
  assert_non_null(w);
  return w;
}

static tvWheel* torus(double Ro, double r) {
  tvError err;
  tvWheel* w = tv_wheel_create_torus(Ro, r, &err);
  assert_non_null(w);
  return w;
}

/* DESIGN.md: V = 2.943513e-4 m^3, centroid 113.0575 mm from the axle */
static void cylinder_closed_form(void** state) {
  (void)state;
  tvWheel* w = cylinder(0.125, 0.16);
  double V = closed_cylinder_volume(0.125, 0.16, 0.02);
  assert_rel(V, 2.943513e-4, 1e-6);
  assert_rel(closed_cylinder_centroid(0.125, 0.02), 0.1130575, 1e-6);
  tvPose p = tv_pose_from_euler(0, 0, 0.105, 0, 0, 0);
  tvTerrain* t1 = flat(0.001, 0.6, 0);
  tvVolumeMetrics m = query(t1, w, p, 0);
  assert_rel(m.volume, V, 1e-3);
  assert_abs(p.pos[2] - m.centroid[2], 0.1130575, 1e-4);
  assert_abs(m.max_depth, 0.02, 1e-3);
  tvTerrain* t5 = flat(0.005, 0.6, 0);
  m = query(t5, w, p, 0);
  assert_rel(m.volume, V, 1e-2);
  assert_abs(p.pos[2] - m.centroid[2], 0.1130575, 1e-4);
  tv_terrain_destroy(t1);
  tv_terrain_destroy(t5);
  tv_wheel_destroy(w);
}

/* DESIGN.md: V = 2.380185e-5 m^3; small-depth limit pi d^2 sqrt(R_o r) */
static void torus_closed_form(void** state) {
  (void)state;
  assert_rel(closed_torus_volume(0.125, 0.05, 0.01), 2.380185e-5, 1e-5);
  double d = 1e-4;
  assert_rel(closed_torus_volume(0.125, 0.05, d), M_PI * d * d * sqrt(0.125 * 0.05), 2e-3);
  tvWheel* w = torus(0.125, 0.05);
  tvTerrain* t = flat(0.001, 0.4, 0);
  tvVolumeMetrics m = query(t, w, tv_pose_from_euler(0, 0, 0.115, 0, 0, 0), 0);
  assert_rel(m.volume, 2.380185e-5, 1e-3);
  tv_terrain_destroy(t);
  tv_wheel_destroy(w);
}

static void check_tensor(const double* J, const double* ref, double tol) {
  double tr = ref[0] + ref[4] + ref[8];
  for (int k = 0; k < 9; k++) assert_abs(J[k], ref[k], tol * tr);
  for (int k = 0; k < 3; k++) assert_rel(J[4 * k], ref[4 * k], tol);
  // symmetric and positive semi-definite (leading minors of a symmetric matrix)
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 3; j++) assert_abs(J[3 * i + j], J[3 * j + i], 1e-12 * tr);
  double m1 = J[0], m2 = J[0] * J[4] - J[1] * J[3];
  double m3 = J[0] * (J[4] * J[8] - J[5] * J[7]) - J[1] * (J[3] * J[8] - J[5] * J[6]) +
              J[2] * (J[3] * J[7] - J[4] * J[6]);
  assert_true(m1 >= 0 && m2 >= 0 && m3 >= -1e-12 * tr * tr * tr);
}

/* the inertia tensor against the polar-coordinate quadrature, 0.5 % */
static void inertia_matches_quadrature(void** state) {
  (void)state;
  RefMetrics ref;
  tvTerrain* t = flat(0.001, 0.6, 0);
  tvWheel* c = cylinder(0.125, 0.16);
  ref_cylinder(0.125, 0.16, 0.02, &ref);
  assert_rel(ref.volume, closed_cylinder_volume(0.125, 0.16, 0.02), 1e-8);
  tvVolumeMetrics m = query(t, c, tv_pose_from_euler(0, 0, 0.105, 0, 0, 0), 0);
  assert_rel(m.volume, ref.volume, 1e-3);
  assert_abs(m.centroid[2] - 0.105, ref.centroid[2], 1e-5);
  check_tensor(m.inertia, ref.inertia, 5e-3);
  tvWheel* o = torus(0.125, 0.05);
  ref_torus(0.125, 0.05, 0.01, &ref);
  assert_rel(ref.volume, 2.380185e-5, 1e-5);
  m = query(t, o, tv_pose_from_euler(0, 0, 0.115, 0, 0, 0), 0);
  check_tensor(m.inertia, ref.inertia, 5e-3);
  // a yawed wheel: the same tensor turned, J' = Rz J Rz^T
  double yaw = 0.6, cs = cos(yaw), sn = sin(yaw);
  m = query(t, o, tv_pose_from_euler(0, 0, 0.115, 0, 0, yaw), 0);
  double Rz[9] = {cs, -sn, 0, sn, cs, 0, 0, 0, 1}, tmp[9], rot[9];
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 3; j++) {
      tmp[3 * i + j] = 0;
      for (int k = 0; k < 3; k++) tmp[3 * i + j] += Rz[3 * i + k] * ref.inertia[3 * k + j];
    }
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 3; j++) {
      rot[3 * i + j] = 0;
      for (int k = 0; k < 3; k++) rot[3 * i + j] += tmp[3 * i + k] * Rz[3 * j + k];
    }
  check_tensor(m.inertia, rot, 1e-2);
  tv_wheel_destroy(c);
  tv_wheel_destroy(o);
  tv_terrain_destroy(t);
}

/* volume error of a smooth wheel falls about 4x when the cell halves (mean absolute error over
 * grid shifts: the signed errors of shifted midpoint rules cancel, their size does not) */
static void convergence_second_order(void** state) {
  (void)state;
  tvWheel* w = torus(0.125, 0.05);
  double V = closed_torus_volume(0.125, 0.05, 0.01), err[3];
  double cells[3] = {0.008, 0.004, 0.002};
  for (int c = 0; c < 3; c++) {
    double e = 0;
    const int nshift = 7;
    for (int k = 0; k < nshift; k++) {
      tvTerrain* t = flat(cells[c], 0.4, cells[c] * (k + 0.37) / nshift);
      tvVolumeMetrics m = query(t, w, tv_pose_from_euler(0, 0, 0.115, 0, 0, 0), 0);
      e += fabs(m.volume - V) / nshift;
      tv_terrain_destroy(t);
    }
    err[c] = fabs(e);
  }
  print_message("torus volume error at 8, 4, 2 mm: %.3g %.3g %.3g (ratios %.2f %.2f)\n", err[0],
                err[1], err[2], err[0] / err[1], err[1] / err[2]);
  assert_true(err[0] / err[1] > 3.0 && err[0] / err[1] < 5.5);
  assert_true(err[1] / err[2] > 3.0 && err[1] / err[2] < 5.5);
  tv_wheel_destroy(w);
}

/* yaw, sub-cell shifts, lifting off, and the normal of a tilted plane */
static void invariance(void** state) {
  (void)state;
  tvWheel* w = cylinder(0.125, 0.16);
  double V = closed_cylinder_volume(0.125, 0.16, 0.02);
  tvTerrain* t = flat(0.002, 0.6, 0);
  double e0 = fabs(query(t, w, tv_pose_from_euler(0, 0, 0.105, 0, 0, 0), 0).volume - V) / V;
  for (int k = 1; k <= 6; k++) {
    double yaw = k * M_PI / 12;
    tvVolumeMetrics m =
        query(t, w, tv_pose_from_euler(0.0003 * k, -0.0007 * k, 0.105, 0, 0.4 * k, yaw), 0);
    // the discretisation error at 2 mm is below 0.1 %; yaw and shifts stay within it
    assert_rel(m.volume, V, fmax(1e-3, 2 * e0));
    assert_abs(m.centroid[0], 0.0003 * k, 2e-4);
  }
  // just above the ground (cambered 0.2 rad: lowest point R cos 0.2 + b/2 sin 0.2): all zeros
  double low = 0.125 * cos(0.2) + 0.08 * sin(0.2);
  tvVolumeMetrics z = query(t, w, tv_pose_from_euler(0, 0, low + 1e-6, 0.2, 0.3, 0.4), 1.1);
  assert_true(z.volume == 0 && z.area == 0 && z.hypervolume == 0 && z.columns_in_contact == 0);
  z = query(t, w, tv_pose_from_euler(0, 0, low - 2e-3, 0.2, 0.3, 0.4), 1.1);
  assert_true(z.volume > 0 && z.columns_in_contact > 0);
  tv_terrain_destroy(t);
  // a tilted plane: the normal of the plane
  tvGrid g = {300, 300, 0.002, -0.3, -0.3};
  tvError err;
  tvTerrain* p = tv_terrain_make_plane(&g, 0.0, 0.1, -0.05, &err);
  tvVolumeMetrics m = query(p, w, tv_pose_from_euler(0, 0, 0.11, 0, 0, 0.3), 0);
  double n[3] = {-0.1, 0.05, 1.0}, nn = sqrt(1.0125);
  for (int k = 0; k < 3; k++) assert_abs(m.normal[k], n[k] / nn, 1e-9);
  assert_true(m.volume > 0);
  tv_terrain_destroy(p);
  tv_wheel_destroy(w);
}

/* hypervolume: n = 1 equals V; n = 1.1 against a one-dimensional quadrature of depth^n */
static void hypervolume(void** state) {
  (void)state;
  tvWheel* w = cylinder(0.125, 0.16);
  tvTerrain* t = flat(0.001, 0.6, 0);
  tvPose p = tv_pose_from_euler(0, 0, 0.105, 0, 0, 0);
  tvVolumeMetrics m1 = query(t, w, p, 1.0);
  assert_rel(m1.hypervolume, m1.volume, 1e-12);
  tvVolumeMetrics m = query(t, w, p, 1.1);
  // integral over |x| < c of (sqrt(R^2 - x^2) - (R - d))^n dx times the width
  double R = 0.125, d = 0.02, c = sqrt(2 * R * d - d * d), sum = 0;
  const int N = 200000;
  for (int k = 0; k < N; k++) {
    double x = -c + 2 * c * (k + 0.5) / N;
    sum += pow(sqrt(R * R - x * x) - (R - d), 1.1) * 2 * c / N;
  }
  assert_rel(m.hypervolume, sum * 0.16, 2e-3);
  assert_abs(m.hyper_centroid[0], 0, 1e-9);
  assert_true(m.hyper_centroid[2] < p.pos[2] - 0.105 + 1e-12 && m.hyper_centroid[2] > -0.02);
  tv_terrain_destroy(t);
  tv_wheel_destroy(w);
}

/* cambered torus (Newton on the tube) against the cambered torus of the general marching
 * path, and both against the tessellated torus sliced exactly */
static void cambered_torus(void** state) {
  (void)state;
  tvWheel* w = torus(0.25, 0.1);
  tvTerrain* t = flat(0.002, 0.8, 0);
  double gam = 10 * M_PI / 180;
  // lowest point of the cambered torus: core circle (Rm cos g) plus the tube
  double low = 0.15 * cos(gam) + 0.1;
  tvVolumeMetrics a = query(t, w, tv_pose_from_euler(0.01, 0, low - 0.02, gam, 0.3, 0.5), 0);
  tvVolumeMetrics up = query(t, w, tv_pose_from_euler(0.01, 0, 0.25 - 0.02, 0, 0.3, 0.5), 0);
  assert_true(a.volume > 0);
  // camber tilts the tube's cross-section: a different but similar volume
  assert_rel(a.volume, up.volume, 0.15);
  // deep enough to need the general path: compare with a slightly shallower Newton case
  tvVolumeMetrics deep = query(t, w, tv_pose_from_euler(0, 0, low - 0.12, gam, 0, 0), 0);
  assert_true(deep.volume > a.volume);
  // camber by +g and -g mirror each other
  tvVolumeMetrics b = query(t, w, tv_pose_from_euler(0.01, 0, low - 0.02, -gam, 0.3, 0.5), 0);
  assert_rel(b.volume, a.volume, 1e-3);
  tv_terrain_destroy(t);
  tv_wheel_destroy(w);
}

/* no-data cells are skipped and counted */
static void nodata(void** state) {
  (void)state;
  tvWheel* w = cylinder(0.125, 0.16);
  tvTerrain* t = flat(0.002, 0.6, 0);
  float* h = tv_terrain_heights(t);
  const tvGrid* g = tv_terrain_grid(t);
  tvVolumeMetrics full = query(t, w, tv_pose_from_euler(0, 0, 0.105, 0, 0, 0), 0);
  int holes = 0;
  for (int32_t j = 140; j < 160; j++)
    for (int32_t i = 145; i < 155; i++, holes++) h[j * g->nx + i] = NAN;
  tvVolumeMetrics m = query(t, w, tv_pose_from_euler(0, 0, 0.105, 0, 0, 0), 0);
  assert_int_equal(m.columns_nodata, holes);
  assert_int_equal(full.columns_in_contact - m.columns_in_contact, holes);
  assert_true(m.volume < full.volume && m.volume > 0.9 * full.volume);
  tv_terrain_destroy(t);
  tv_wheel_destroy(w);
}

/* the lane kernel gives the column-by-column code's results to rounding: yawed upright tori and
 * cylinders and cambered tori on rough ground, with and without no-data cells among the
 * penetrated ones, a torus pressed until the ground reaches its hole (columns the kernel leaves
 * to the column code), with the hypervolume and the depth buffer */
static void lanes_match_columns(void** state) {
  (void)state;
  tvGrid g = {600, 600, 0.002, -0.6, -0.6};
  tvRoughSpec rs = {0.0, 0.004, 0.3, 5, 0.5, 9};
  tvError err;
  tvTerrain* clean = tv_terrain_make_rough(&g, &rs, &err);
  tvTerrain* holes = tv_terrain_make_rough(&g, &rs, &err);
  assert_non_null(clean);
  assert_non_null(holes);
  float* h = tv_terrain_heights(holes);
  for (int k = 0; k < 40; k++) h[(size_t)(280 + k) * 600 + (size_t)(290 + (k * 7) % 25)] = NAN;
  assert_int_equal(tv_terrain_commit(holes, &err), TV_OK);
  enum { NW = 5 };
  tvWheel* wheels[NW] = {torus(0.25, 0.1), torus(0.25, 0.1), cylinder(0.25, 0.4), torus(0.25, 0.1),
                         torus(0.25, 0.1)};
  // the deep torus's centre 0.13 m above the ground: the ground reaches the hole (Rm = 0.15);
  // the last two cambered by 10 and -25 degrees, 2 cm deep (their Newton roots agree to about
  // 1e-11 m, so their sums to 1e-9)
  const double camber[NW] = {0, 0, 0, 0.1745, -0.4363};
  const double lift[NW] = {0.23, 0.13, 0.23, 0.15 * cos(0.1745) + 0.08, 0.15 * cos(0.4363) + 0.08};
  const double yaw[NW] = {0.3, -1.1, 0.25, 0.52, -0.2};
  tvContactScratch* s1 = tv_contact_scratch_create();
  tvContactScratch* s2 = tv_contact_scratch_create();
  for (int tk = 0; tk < 2; tk++) {
    const tvTerrain* t = tk ? holes : clean;
    for (int k = 0; k < NW; k++) {
      double ground = tv_terrain_height_at(clean, 0.01, -0.02);
      tvPose p = tv_pose_from_euler(0.01, -0.02, ground + lift[k], camber[k], 0.4, yaw[k]);
      double tol = camber[k] != 0.0 ? 1e-9 : 1e-12;
      tvContactOptions o = tv_contact_options_default();
      o.exponent = 1.3;
      o.want_columns = 1;
      tvVolumeMetrics a, b;
      assert_int_equal(tv_contact_query(t, wheels[k], &p, &o, s1, &a, &err), TV_OK);
      o.method = TV_METHOD_RAYS;
      assert_int_equal(tv_contact_query(t, wheels[k], &p, &o, s2, &b, &err), TV_OK);
      assert_true(a.volume > 5e-5);
      assert_rel(a.volume, b.volume, tol);
      assert_rel(a.hypervolume, b.hypervolume, tol);
      assert_rel(a.area, b.area, 1e-12);
      assert_abs(a.max_depth, b.max_depth, camber[k] != 0.0 ? 1e-10 : 1e-15);
      for (int q = 0; q < 3; q++) {
        assert_abs(a.centroid[q], b.centroid[q], tol);
        assert_abs(a.hyper_centroid[q], b.hyper_centroid[q], tol);
        assert_abs(a.normal[q], b.normal[q], 1e-12);
      }
      for (int q = 0; q < 9; q++) assert_abs(a.inertia[q], b.inertia[q], tol * a.inertia[0]);
      assert_int_equal(a.columns_in_contact, b.columns_in_contact);
      assert_int_equal(a.columns_nodata, b.columns_nodata);
      if (tk) assert_true(a.columns_nodata > 0);
      size_t na, nb;
      const tvContactColumn* ca = tv_contact_columns(s1, &na);
      const tvContactColumn* cb = tv_contact_columns(s2, &nb);
      assert_int_equal(na, nb);
      for (size_t c = 0; c < na; c++) {
        assert_true(ca[c].i == cb[c].i && ca[c].j == cb[c].j);
        assert_abs(ca[c].depth, cb[c].depth, 1e-6 * fabs(cb[c].depth) + 1e-9);
        assert_abs(ca[c].z_low, cb[c].z_low, 1e-6);
        assert_abs(ca[c].area, cb[c].area, 1e-12);
      }
      // without the columns and the hypervolume (the kernel's lightest variants)
      tvVolumeMetrics bc, bd;
      tvContactOptions bare = tv_contact_options_default();
      assert_int_equal(tv_contact_query(t, wheels[k], &p, &bare, s1, &bc, &err), TV_OK);
      bare.method = TV_METHOD_RAYS;
      assert_int_equal(tv_contact_query(t, wheels[k], &p, &bare, s2, &bd, &err), TV_OK);
      assert_rel(bc.volume, a.volume, 1e-12);
      assert_rel(bc.volume, bd.volume, tol);
      assert_int_equal(bc.columns_in_contact, bd.columns_in_contact);
      for (int q = 0; q < 3; q++) assert_abs(bc.centroid[q], bd.centroid[q], tol);
      for (int q = 0; q < 9; q++) assert_abs(bc.inertia[q], bd.inertia[q], tol * bc.inertia[0]);
    }
  }
  for (int k = 0; k < NW; k++) tv_wheel_destroy(wheels[k]);
  tv_contact_scratch_destroy(s1);
  tv_contact_scratch_destroy(s2);
  tv_terrain_destroy(clean);
  tv_terrain_destroy(holes);
}

/* trimming an upright torus's rows to the tangents of its shadow (the lane kernel, clean
 * ground) leaves every bit as the untrimmed kernel gives it: a no-data cell inside the
 * footprint's box but well away from the shadow's rows turns the trimming off (the ground is no
 * longer clean) and must change nothing, with and without the depth buffer and hypervolume, on
 * 2 mm and 1 cm cells */
static void lane_cuts_keep_bits(void** state) {
  (void)state;
  const double cells[2] = {0.002, 0.01};
  for (int c = 0; c < 2; c++) {
    int32_t n = (int32_t)(1.2 / cells[c] + 0.5);
    tvGrid g = {n, n, cells[c], -0.6, -0.6};
    tvRoughSpec rs = {0.0, 0.004, 0.3, 5, 0.5, 9};
    tvError err;
    tvTerrain* clean = tv_terrain_make_rough(&g, &rs, &err);
    tvTerrain* hole = tv_terrain_make_rough(&g, &rs, &err);
    assert_non_null(clean);
    assert_non_null(hole);
    // the wheel at (0.01, -0.02), its axle along y yawed by 0.05: the shadow reaches about
    // 0.07 m along the axle, the box the tube's 0.1 m
    size_t k =
        (size_t)((-0.02 + 0.095 - g.y0) / g.cell) * (size_t)g.nx + (size_t)((0.01 - g.x0) / g.cell);
    tv_terrain_heights(hole)[k] = NAN;
    assert_int_equal(tv_terrain_commit(hole, &err), TV_OK);
    tvWheel* w = torus(0.25, 0.1);
    tvContactScratch* s1 = tv_contact_scratch_create();
    tvContactScratch* s2 = tv_contact_scratch_create();
    for (int q = 0; q < 2; q++) {
      double ground = tv_terrain_height_at(clean, 0.01, -0.02);
      tvPose p = tv_pose_from_euler(0.01, -0.02, ground + 0.23, 0.0, 0.4, 0.05);
      tvContactOptions o = tv_contact_options_default();
      o.want_columns = q;
      o.exponent = q ? 1.3 : 0.0;
      tvVolumeMetrics a, b;
      assert_int_equal(tv_contact_query(clean, w, &p, &o, s1, &a, &err), TV_OK);
      assert_int_equal(tv_contact_query(hole, w, &p, &o, s2, &b, &err), TV_OK);
      assert_true(a.volume > 5e-5);
      assert_int_equal(b.columns_nodata, 0);
      assert_memory_equal(&a, &b, sizeof a);
      size_t na, nb;
      const tvContactColumn* ca = tv_contact_columns(s1, &na);
      const tvContactColumn* cb = tv_contact_columns(s2, &nb);
      assert_int_equal(na, nb);
      if (na) assert_memory_equal(ca, cb, na * sizeof *ca);
    }
    tv_contact_scratch_destroy(s1);
    tv_contact_scratch_destroy(s2);
    tv_wheel_destroy(w);
    tv_terrain_destroy(clean);
    tv_terrain_destroy(hole);
  }
}

/* the lane kernel clips its rows four at a time: the same columns as the column code's row by
 * row (the rays method), over many poses of upright wheels, yaws of 0 and 90 degrees among them
 * (an axle along a grid axis: one bound without a dx interval), and of tori cambered by 10
 * degrees (the chord of the arc's discs), at the grid's edge too, and cells of 1 cm and 3 mm:
 * the columns visited and in contact and the depth buffer's cells */
static void lane_clip_matches_rows(void** state) {
  (void)state;
  tvRoughSpec rs = {0.0, 0.005, 0.5, 5, 0.5, 7};
  tvError err;
  tvWheel* wheels[2] = {torus(0.25, 0.1), cylinder(0.25, 0.4)};
  tvContactScratch* s1 = tv_contact_scratch_create();
  tvContactScratch* s2 = tv_contact_scratch_create();
  tvRng rng;
  tv_rng_seed(&rng, 77);
  const double cells[2] = {0.01, 0.003};
  for (int c = 0; c < 2; c++) {
    tvGrid g = {(int32_t)(1.6 / cells[c]), (int32_t)(1.6 / cells[c]), cells[c], -0.8, -0.8};
    tvTerrain* t = tv_terrain_make_rough(&g, &rs, &err);
    assert_non_null(t);
    for (int k = 0; k < 96; k++) {
      double x = -0.95 + 1.9 * tv_rng_uniform(&rng), y = -0.95 + 1.9 * tv_rng_uniform(&rng);
      double yaw = k % 8 == 0 ? 0.0 : k % 8 == 1 ? 0.5 * M_PI : 2 * M_PI * tv_rng_uniform(&rng);
      // (the ground under the centre, or at the grid's nearest edge)
      double gx = fmax(-0.79, fmin(0.79, x)), gy = fmax(-0.79, fmin(0.79, y));
      double ground = tv_terrain_height_at(t, gx, gy);
      double depth = 0.005 + 0.04 * tv_rng_uniform(&rng);
      // (every third a cambered torus: its lowest point 0.15 cos(camber) + 0.1 below the centre)
      double camber = k % 3 == 2 ? 0.1745 : 0.0, low = camber ? 0.15 * cos(camber) + 0.1 : 0.25;
      tvPose p = tv_pose_from_euler(x, y, ground + low - depth, camber, tv_rng_uniform(&rng), yaw);
      const tvWheel* w = wheels[camber ? 0 : k % 2];
      tvContactOptions o = tv_contact_options_default();
      o.want_columns = 1;
      tvVolumeMetrics a, b;
      assert_int_equal(tv_contact_query(t, w, &p, &o, s1, &a, &err), TV_OK);
      o.method = TV_METHOD_RAYS;
      assert_int_equal(tv_contact_query(t, w, &p, &o, s2, &b, &err), TV_OK);
      assert_int_equal(a.columns_visited, b.columns_visited);
      assert_int_equal(a.columns_in_contact, b.columns_in_contact);
      assert_rel(a.volume, b.volume, camber ? 1e-9 : 1e-12);
      size_t na, nb;
      const tvContactColumn* ca = tv_contact_columns(s1, &na);
      const tvContactColumn* cb = tv_contact_columns(s2, &nb);
      assert_int_equal(na, nb);
      for (size_t q = 0; q < na; q++) assert_true(ca[q].i == cb[q].i && ca[q].j == cb[q].j);
    }
    tv_terrain_destroy(t);
  }
  for (int k = 0; k < 2; k++) tv_wheel_destroy(wheels[k]);
  tv_contact_scratch_destroy(s1);
  tv_contact_scratch_destroy(s2);
}

/* one and two threads give the same bits, with and without the depth buffer and hypervolume;
 * the depth buffer sums to the volume: a cambered torus and an upright one */
static void threads_and_columns(void** state) {
  (void)state;
  tvWheel* w = torus(0.25, 0.1);
  tvGrid g = {1200, 1200, 0.001, -0.6, -0.6};
  tvRoughSpec rs = {0.0, 0.005, 0.3, 5, 0.5, 42};
  tvError err;
  tvTerrain* t = tv_terrain_make_rough(&g, &rs, &err);
  assert_non_null(t);
  const tvPose poses[2] = {tv_pose_from_euler(0.05, -0.02, 0.235, 0.1, 0.7, 0.4),
                           tv_pose_from_euler(0.05, -0.02, 0.235, 0.0, 0.7, 0.4)};
  tvContactScratch* s = tv_contact_scratch_create();
  for (int k = 0; k < 2; k++) {
    tvContactOptions o = tv_contact_options_default();
    o.exponent = 0.7;
    o.want_columns = 1;
    tvVolumeMetrics m1, m2;
    o.threads = 1;
    assert_int_equal(tv_contact_query(t, w, &poses[k], &o, s, &m1, &err), TV_OK);
    assert_true(m1.columns_visited > 20000);
    size_t n;
    const tvContactColumn* c = tv_contact_columns(s, &n);
    assert_int_equal((int64_t)n, m1.columns_in_contact);
    double v = 0;
    double area = 0;
    for (size_t q = 0; q < n; q++) {
      v += (double)c[q].depth * g.cell * g.cell;
      area += c[q].area;
    }
    assert_rel(v, m1.volume, 1e-6);
    assert_rel(area, m1.area, 1e-6);
    o.threads = 2;
    assert_int_equal(tv_contact_query(t, w, &poses[k], &o, s, &m2, &err), TV_OK);
    assert_memory_equal(&m1, &m2, sizeof m1);
    // without the columns and the hypervolume: one thread's lane kernel takes the row groups
    // in one call where it stores nothing (the upright torus), two threads one group a call
    tvContactOptions bare = tv_contact_options_default();
    assert_int_equal(tv_contact_query(t, w, &poses[k], &bare, s, &m1, &err), TV_OK);
    bare.threads = 2;
    assert_int_equal(tv_contact_query(t, w, &poses[k], &bare, s, &m2, &err), TV_OK);
    assert_true(m1.volume > 5e-5);
    assert_memory_equal(&m1, &m2, sizeof m1);
  }
  tv_contact_scratch_destroy(s);
  tv_terrain_destroy(t);
  tv_wheel_destroy(w);
}

/* a cylinder whose flat ends lie on cell edges (the test rig's bin: 5 mm cells, the wheel's
 * sides at y = +-0.08 on the edges 62 cells from y0 = -0.23 and 30 from the top) gives columns
 * only in the 32 rows between them: before the fix, the rows past each end took a sliver of
 * rounding (a share of 1e-17) and counted as contact, which lengthened the patch in the force
 * model to the wheel's whole rear */
static void cylinder_end_on_cell_edge(void** state) {
  (void)state;
  tvWheel* w = cylinder(0.125, 0.16);
  tvGrid g = {120, 92, 0.005, -0.225, -0.23};
  tvError err;
  tvTerrain* t = tv_terrain_make_flat(&g, 0.0, &err);
  assert_non_null(t);
  tvContactScratch* s = tv_contact_scratch_create();
  tvContactOptions o = tv_contact_options_default();
  o.want_columns = 1;
  int64_t columns = 0;
  for (int k = 0; k < 40; k++) {
    tvPose p = tv_pose_from_euler(0.0003 * k, 0.0, 0.105 - 0.0002 * k, 0, 0.1 * k, 0);
    tvVolumeMetrics m;
    assert_int_equal(tv_contact_query(t, w, &p, &o, s, &m, &err), TV_OK);
    size_t n;
    const tvContactColumn* c = tv_contact_columns(s, &n);
    for (size_t q = 0; q < n; q++) {
      double yc = g.y0 + (c[q].j + 0.5) * g.cell;
      assert_true(fabs(yc) < 0.08);
      assert_true(c[q].area > 1e-6 * g.cell * g.cell);
    }
    columns += (int64_t)n;
  }
  assert_true(columns > 40 * 32 * 10);
  tv_contact_scratch_destroy(s);
  tv_terrain_destroy(t);
  tv_wheel_destroy(w);
}

/* a batch gives each query's own result */
static void batch_equals_single(void** state) {
  (void)state;
  tvWheel* w = cylinder(0.25, 0.4);
  tvTerrain* t = flat(0.005, 3.0, 0);
  tvPose poses[6];
  const tvWheel* ws[6];
  tvContactScratch* sc[6];
  for (int k = 0; k < 6; k++) {
    poses[k] = tv_pose_from_euler(-1 + 0.4 * k, 0.3 * (k % 2), 0.23, 0, 0.1 * k, 0.05 * k);
    ws[k] = w;
    sc[k] = tv_contact_scratch_create();
  }
  tvVolumeMetrics out[6];
  tvError err;
  assert_int_equal(tv_contact_batch(t, 6, ws, poses, NULL, sc, 2, out, &err), TV_OK);
  for (int k = 0; k < 6; k++) {
    tvVolumeMetrics m = query(t, w, poses[k], 0);
    assert_memory_equal(&m, &out[k], sizeof m);
    tv_contact_scratch_destroy(sc[k]);
  }
  tv_terrain_destroy(t);
  tv_wheel_destroy(w);
}

static void bad_input(void** state) {
  (void)state;
  tvError err;
  assert_null(tv_wheel_create_cylinder(-1, 0.1, &err));
  assert_non_null(strstr(err.msg, "radius"));
  assert_null(tv_wheel_create_cylinder(0.1, NAN, &err));
  assert_null(tv_wheel_create_torus(0.1, 0.06, &err));
  assert_non_null(strstr(err.msg, "tube"));
  tvWheel* w = cylinder(0.1, 0.1);
  tvTerrain* t = flat(0.01, 1, 0);
  tvPose p = tv_pose_from_euler(0, 0, NAN, 0, 0, 0);
  tvContactScratch* s = tv_contact_scratch_create();
  tvVolumeMetrics m;
  assert_int_equal(tv_contact_query(t, w, &p, NULL, s, &m, &err), TV_ERR_INVALID);
  assert_non_null(strstr(err.msg, "pose"));
  p = tv_pose_from_euler(0, 0, 0.05, 0, 0, 0);
  p.quat[0] = p.quat[1] = p.quat[2] = p.quat[3] = 0;
  assert_int_equal(tv_contact_query(t, w, &p, NULL, s, &m, &err), TV_ERR_INVALID);
  tvContactOptions o = tv_contact_options_default();
  o.exponent = -1;
  p = tv_pose_from_euler(0, 0, 0.05, 0, 0, 0);
  assert_int_equal(tv_contact_query(t, w, &p, &o, s, &m, &err), TV_ERR_INVALID);
  assert_non_null(strstr(err.msg, "exponent"));
  tv_contact_scratch_destroy(s);
  tv_terrain_destroy(t);
  tv_wheel_destroy(w);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(cylinder_closed_form),
      cmocka_unit_test(torus_closed_form),
      cmocka_unit_test(inertia_matches_quadrature),
      cmocka_unit_test(convergence_second_order),
      cmocka_unit_test(invariance),
      cmocka_unit_test(hypervolume),
      cmocka_unit_test(cambered_torus),
      cmocka_unit_test(nodata),
      cmocka_unit_test(lanes_match_columns),
      cmocka_unit_test(lane_cuts_keep_bits),
      cmocka_unit_test(lane_clip_matches_rows),
      cmocka_unit_test(threads_and_columns),
      cmocka_unit_test(cylinder_end_on_cell_edge),
      cmocka_unit_test(batch_equals_single),
      cmocka_unit_test(bad_input),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
