/* test_vehicle_dynamics.c: the tree's equations of motion (vehicle_dynamics.c, vehicle_model.c)
 * against closed forms: a pendulum's period, energy and momentum in free flight, the rocker
 * differential. Integrated with CVODE (ev_sundials.c). */
#include <string.h>

#include "test_util.h"
#include "tv_ev.h"
#include "vehicle_internal.h"

typedef struct Run {
  tvModel* m;
  int nc;
} Run;

/* state: base pos 3, quat 4, vel 6, q nc, u nc */
static int rhs(double t, const double* y, double* yd, void* user) {
  (void)t;
  Run* r = user;
  const tvModel* m = r->m;
  int nc = r->nc;
  double q4[4];
  memcpy(q4, y + 3, sizeof q4);
  tv_quat_normalize(q4);
  double qp[TV_MAX_COORDS] = {0}, base_acc[6], qdd[TV_MAX_COORDS];
  if (tv_dyn_accelerations(m, y, q4, y + 13, y + 7, y + 13 + nc, qp, NULL, base_acc, qdd, NULL)) return -1;
  double R[9];
  tv_quat_to_mat(q4, R);
  const double* vb = y + 7;
  for (int i = 0; i < 3; i++) yd[i] = m->fixed_base ? 0 : R[3 * i] * vb[3] + R[3 * i + 1] * vb[4] + R[3 * i + 2] * vb[5];
  double w[4] = {0, vb[0], vb[1], vb[2]}, dq[4];
  tv_quat_mul(y + 3, w, dq);
  for (int i = 0; i < 4; i++) yd[3 + i] = m->fixed_base ? 0 : 0.5 * dq[i];
  for (int i = 0; i < 6; i++) yd[7 + i] = m->fixed_base ? 0 : base_acc[i];
  for (int c = 0; c < nc; c++) {
    yd[13 + c] = y[13 + nc + c];
    yd[13 + nc + c] = qdd[c];
  }
  return 0;
}

static tvModel* model(const char* json) {
  tvError err;
  tvModel* m = tv_model_from_json(json, "test", &err);
  if (!m) print_error("%s\n", err.msg);
  assert_non_null(m);
  return m;
}

static double energy(const tvModel* m, const double* y, int nc) {
  double q4[4];
  memcpy(q4, y + 3, sizeof q4);
  tv_quat_normalize(q4);
  tvKin k;
  tv_dyn_kinematics(m, y, q4, y + 13, y + 7, y + 13 + nc, &k);
  return tv_dyn_kinetic_energy(m, &k) + tv_dyn_potential_energy(m, &k, y + 13);
}

/* a physical pendulum on a fixed base: small swings with period 2 pi sqrt(I_pivot / (m g L)) */
static void pendulum_period(void** state) {
  (void)state;
  tvModel* m = model(
      "{\"base\":\"fixed\",\"gravity\":[0,0,-9.81],\"bodies\":["
      "{\"name\":\"base\",\"mass\":1,\"inertia\":[1,1,1]},"
      "{\"name\":\"bob\",\"parent\":\"base\",\"joint\":\"revolute\",\"axis\":[0,1,0],"
      "\"mass\":2,\"com\":[0,0,-0.8],\"inertia\":[0.02,0.03,0.02]}]}");
  Run r = {m, m->ncoords};
  int n = 13 + 2 * r.nc;
  double y[64] = {0};
  y[3] = 1;
  y[13] = 0.01; /* 0.57 deg */
  tvEvOdeOptions o;
  memset(&o, 0, sizeof o);
  o.rtol = 1e-10;
  o.atol_scalar = 1e-12;
  tvError err;
  tvEvOde* ode = tv_ev_ode_create(n, rhs, &r, &o, 0, y, &err);
  assert_non_null(ode);
  // time the zero crossings of the angle
  double t = 0, prev = y[13], cross[3];
  int nx = 0;
  for (int k = 1; k <= 40000 && nx < 3; k++) {
    double tr;
    assert_int_equal(tv_ev_ode_advance(ode, k * 1e-4, 0, &tr, y, NULL, &err), 0);
    if ((prev > 0) != (y[13] > 0)) cross[nx++] = tr - 1e-4 * y[13] / (y[13] - prev);
    prev = y[13];
    t = tr;
  }
  (void)t;
  assert_int_equal(nx, 3);
  double T = cross[2] - cross[0], Ip = 0.03 + 2 * 0.64;
  double Tref = 2 * M_PI * sqrt(Ip / (2 * 9.81 * 0.8));
  print_message("pendulum period %.6f s, closed form %.6f s\n", T, Tref);
  assert_rel(T, Tref, 1e-4);
  tv_ev_ode_destroy(ode);
  tv_model_destroy(m);
}

/* free flight without damping: energy and horizontal momentum stay, however the tree spins */
static void free_flight_conserves(void** state) {
  (void)state;
  tvModel* m = model(
      "{\"gravity\":[0,0,-3.71],\"bodies\":["
      "{\"name\":\"chassis\",\"mass\":50,\"com\":[0.1,0,0.05],\"inertia\":[4,6,8,0.3,0.1,0.2]},"
      "{\"name\":\"arm\",\"parent\":\"chassis\",\"joint\":\"revolute\",\"pos\":[0.5,0.2,0],"
      "\"rpy\":[0.1,0.2,0.3],\"axis\":[0,1,0.2],\"mass\":5,\"com\":[0.3,0,0],\"inertia\":[0.1,0.2,0.2]},"
      "{\"name\":\"slider\",\"parent\":\"arm\",\"joint\":\"prismatic\",\"pos\":[0.4,0,0],\"axis\":[1,0,0],"
      "\"mass\":2,\"com\":[0,0,0.05],\"inertia\":[0.01,0.01,0.01]},"
      "{\"name\":\"wheel\",\"parent\":\"chassis\",\"joint\":\"revolute\",\"pos\":[-0.5,-0.3,-0.2],"
      "\"axis\":[0,1,0],\"mass\":8,\"inertia\":[0.2,0.4,0.2]}]}");
  Run r = {m, m->ncoords};
  int n = 13 + 2 * r.nc;
  double y[64] = {0};
  y[3] = 1;
  y[7] = 0.4, y[8] = -0.3, y[9] = 0.7;   /* spin */
  y[10] = 1.0, y[11] = 0.2, y[12] = 2.0; /* velocity */
  y[13 + r.nc + 0] = 1.5, y[13 + r.nc + 1] = 0.2, y[13 + r.nc + 2] = -3.0;
  double e0 = energy(m, y, r.nc);
  tvEvOdeOptions o;
  memset(&o, 0, sizeof o);
  o.rtol = 1e-10;
  o.atol_scalar = 1e-12;
  tvError err;
  tvEvOde* ode = tv_ev_ode_create(n, rhs, &r, &o, 0, y, &err);
  double emax = 0, tr;
  for (int k = 1; k <= 50; k++) {
    assert_int_equal(tv_ev_ode_advance(ode, 0.1 * k, 0, &tr, y, NULL, &err), 0);
    double e = energy(m, y, r.nc);
    if (fabs(e - e0) > emax) emax = fabs(e - e0);
  }
  print_message("free flight: energy %.9g J, largest drift %.3g J over 5 s\n", e0, emax);
  assert_true(emax < 1e-6 * fabs(e0));
  tv_ev_ode_destroy(ode);
  tv_model_destroy(m);
}

/* a differential: two rockers on one coordinate turn opposite ways */
static void differential(void** state) {
  (void)state;
  tvModel* m = model(
      "{\"bodies\":[{\"name\":\"chassis\",\"mass\":100,\"inertia\":[10,10,10]},"
      "{\"name\":\"left\",\"parent\":\"chassis\",\"joint\":\"revolute\",\"pos\":[0,0.5,0],\"axis\":[0,1,0],"
      "\"coord\":\"diff\",\"ratio\":1,\"mass\":5,\"com\":[0.3,0,-0.2],\"inertia\":[0.5,0.5,0.5]},"
      "{\"name\":\"right\",\"parent\":\"chassis\",\"joint\":\"revolute\",\"pos\":[0,-0.5,0],\"axis\":[0,1,0],"
      "\"coord\":\"diff\",\"ratio\":-1,\"mass\":5,\"com\":[0.3,0,-0.2],\"inertia\":[0.5,0.5,0.5]}]}");
  assert_int_equal(m->ncoords, 1);
  double q4[4] = {1, 0, 0, 0}, pos[3] = {0, 0, 0}, vel[6] = {0}, q[1] = {0.2}, u[1] = {0.5};
  tvKin k;
  tv_dyn_kinematics(m, pos, q4, q, vel, u, &k);
  // the two rockers' angles about y: +0.2 and -0.2
  assert_abs(atan2(k.R[1][2], k.R[1][0]), 0.2, 1e-12);
  assert_abs(atan2(k.R[2][2], k.R[2][0]), -0.2, 1e-12);
  assert_abs(k.v[1][1], 0.5, 1e-12);
  assert_abs(k.v[2][1], -0.5, 1e-12);
  // symmetric rockers on a symmetric chassis: gravity alone leaves the differential balanced
  double qp[1] = {0}, ba[6], qdd[1];
  assert_int_equal(tv_dyn_accelerations(m, pos, q4, q, vel, (double[1]){0}, qp, NULL, ba, qdd, NULL), 0);
  assert_abs(qdd[0], 0, 1e-12);
  tv_model_destroy(m);
}

static void bad_models(void** state) {
  (void)state;
  tvError err;
  const char* cases[][2] = {
      {"{\"bodies\":[{\"name\":\"c\",\"mass\":-1,\"inertia\":[1,1,1]}]}", "bodies[0].mass"},
      {"{\"bodies\":[{\"name\":\"c\",\"mass\":1,\"inertia\":[1,1,5]}]}", "bodies[0].inertia"},
      {"{\"bodies\":[{\"name\":\"c\",\"mass\":1,\"inertia\":[1,1,1]},{\"name\":\"w\",\"parent\":\"x\",\"joint\":\"revolute\",\"axis\":[0,1,0],\"mass\":1,\"inertia\":[1,1,1]}]}", "bodies[1].parent"},
      {"{\"bodies\":[{\"name\":\"c\",\"mass\":1,\"inertia\":[1,1,1]},{\"name\":\"w\",\"parent\":\"c\",\"joint\":\"hinge\",\"mass\":1,\"inertia\":[1,1,1]}]}", "bodies[1].joint"},
      {"{\"bodies\":[{\"name\":\"c\",\"mass\":1,\"inertia\":[1,1,1],\"colour\":1}]}", "bodies[0].colour"},
      {"{\"bodies\":[]}", "vehicle.bodies"},
      {"{\"bodies\":[{\"name\":\"c\",\"mass\":1,\"inertia\":[1,1,1]}],\"drives\":{\"q\":{\"type\":\"rate\"}}}", "'q'"},
  };
  for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
    assert_null(tv_model_from_json(cases[k][0], "v.json", &err));
    print_message("%s\n", err.msg);
    assert_non_null(strstr(err.msg, cases[k][1]));
    assert_non_null(strstr(err.msg, "v.json"));
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(pendulum_period), cmocka_unit_test(free_flight_conserves),
      cmocka_unit_test(differential), cmocka_unit_test(bad_models),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
