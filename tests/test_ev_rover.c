/* test_ev_rover.c: the rover drivetrain's exchange with a vehicle (ev_rover.c). A stand-in
 * host integrator owns six wheel spins and appends the drivetrain's states to its own vector,
 * as the rover simulation will: it gives wheel speeds, gets wheel torques. Checked: the states
 * it reports, the PI speed tracking of the project's traverse profile, the voltage limit, and
 * the energy balance from battery and sun to the wheels. */
#include <string.h>

#include "test_util.h"
#include "tv_ev.h"

#define NW 6

typedef struct Host {
  tvEvRoverDrive* d;
  const tvEvCycle* cycle;
  double radius, inertia, resist; /* wheel radius, spin inertia (with the reflected one), load */
  int nd;
} Host;

/* the load a wheel feels: a constant resistance torque (rolling in soil) faded in at rest, and
 * a little viscous drag */
static double load(const Host* h, double w) {
  return h->resist * tanh(w / 0.01) + 2.0 * w;
}

static int host_rhs(double t, const double* y, double* f, void* u) {
  const Host* h = u;
  tvEvWheelIO io;
  memset(&io, 0, sizeof io);
  io.n = NW;
  double v, a;
  tv_ev_cycle_eval(h->cycle, t, &v, &a);
  for (int k = 0; k < NW; k++) {
    io.wheel_speed[k] = y[k];
    io.speed_command[k] = v / h->radius;
  }
  // the drivetrain's rates go after the host's states, its energy rates after those
  int rc = tv_ev_rover_rhs(h->d, t, y + NW, &io, f + NW, f + NW + h->nd);
  if (rc) return rc;
  for (int k = 0; k < NW; k++) f[k] = (io.wheel_torque[k] - load(h, y[k])) / h->inertia;
  // the host's own bookkeeping: work into the loads
  double pl = 0;
  for (int k = 0; k < NW; k++) pl += load(h, y[k]) * y[k];
  f[NW + h->nd + TV_EV_RE_COUNT] = pl;
  return 0;
}

typedef struct Run {
  double e[TV_EV_RE_COUNT + 1];
  double worst_track, final_w[NW], ke;
  double peak_current;
} Run;

static Run traverse(const tvEvRoverParams* p, double resist, const tvEvCycle* c) {
  tvError err;
  Host h = {tv_ev_rover_create(p, &err), c, 0.25, 0, resist, 0};
  if (!h.d) print_error("%s\n", err.msg);
  assert_non_null(h.d);
  h.nd = tv_ev_rover_state_count(h.d);
  h.inertia = 0.8 + tv_ev_rover_reflected_inertia(h.d);
  int n = NW + h.nd;
  double y[64];
  memset(y, 0, sizeof y);
  tv_ev_rover_initial(h.d, y + NW);
  tvEvOdeOptions o = {.rtol = 1e-8,
                      .atol_scalar = 1e-9,
                      .nquad = TV_EV_RE_COUNT + 1,
                      .quad = NULL,
                      .max_step = 0.5};
  tvEvOde* ode = tv_ev_ode_create(n, host_rhs, &h, &o, 0.0, y, &err);
  assert_non_null(ode);
  Run r;
  memset(&r, 0, sizeof r);
  double t;
  for (int k = 1; k <= 360; k++) {
    assert_int_equal(tv_ev_ode_advance(ode, k, 0.0, &t, y, NULL, &err), 0);
    double v, a;
    tv_ev_cycle_eval(c, t, &v, &a);
    // tracking in the cruise stretches, once the ramps are over
    if ((t > 30 && t < 118) || (t > 175 && t < 258) || (t > 280 && t < 328))
      for (int w = 0; w < NW; w++)
        r.worst_track = fmax(r.worst_track, fabs(y[w] - v / 0.25) / (v / 0.25));
    tvEvWheelIO io = {.n = NW};
    for (int w = 0; w < NW; w++) {
      io.wheel_speed[w] = y[w];
      io.speed_command[w] = v / 0.25;
    }
    double f[64], e[TV_EV_RE_COUNT];
    tv_ev_rover_rhs(h.d, t, y + NW, &io, f, e);
    for (int w = 0; w < NW; w++) r.peak_current = fmax(r.peak_current, fabs(io.motor_current[w]));
  }
  tv_ev_ode_quad(ode, r.e);
  for (int w = 0; w < NW; w++) {
    r.final_w[w] = y[w];
    r.ke += 0.5 * h.inertia * y[w] * y[w];
  }
  tv_ev_ode_destroy(ode);
  tv_ev_rover_destroy(h.d);
  return r;
}

static void exchange(void** state) {
  (void)state;
  tvError err;
  tvEvRoverParams p;
  int rc = tv_ev_rover_load(TV_MESH_DIR "/vehicles/rover_drive.json", &p, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, TV_OK);
  tvEvRoverDrive* d = tv_ev_rover_create(&p, &err);
  assert_non_null(d);
  // per wheel: a motor current and a PI integral; then SOC and one polarisation voltage
  assert_int_equal(tv_ev_rover_state_count(d), 2 * 6 + 2);
  assert_string_equal(tv_ev_rover_state_name(d, 0), "motor0_current_A");
  assert_string_equal(tv_ev_rover_state_name(d, 12), "battery_soc");
  assert_rel(tv_ev_rover_reflected_inertia(d), 1e4 * (2e-5 + 1e-6), 1e-12);
  // a wheel held still against a command: the PI saturates at its voltage limit
  double y[32], f[32];
  tv_ev_rover_initial(d, y);
  tvEvWheelIO io = {.n = 6};
  for (int k = 0; k < 6; k++) io.speed_command[k] = 2.0;
  assert_int_equal(tv_ev_rover_rhs(d, 0, y, &io, f, NULL), 0);
  assert_rel(io.motor_voltage[0], 28.0, 1e-12);
  assert_abs(f[6], 0.0, 0.0); /* integral frozen at the limit */
  assert_rel(io.soc, 0.9, 1e-15);
  tv_ev_rover_destroy(d);
}

static void traverse_energy(void** state) {
  (void)state;
  tvError err;
  tvEvRoverParams p;
  assert_int_equal(tv_ev_rover_load(TV_MESH_DIR "/vehicles/rover_drive.json", &p, &err), TV_OK);
  tvEvCycle* c = tv_ev_cycle_load(TV_MESH_DIR "/cycles/rover_traverse.csv", &err);
  assert_non_null(c);
  tv_ev_cycle_set_interp(c, TV_EV_INTERP_LINEAR);
  double dist = tv_ev_cycle_distance(c, 360);
  Run easy = traverse(&p, 6.0, c), hard = traverse(&p, 14.0, c);
  const double* e = hard.e;
  double losses = e[TV_EV_RE_BATT_LOSS] + e[TV_EV_RE_CP] + e[TV_EV_RE_COPPER] +
                  e[TV_EV_RE_FRICTION] + e[TV_EV_RE_CONVERSION] + e[TV_EV_RE_INDUCTANCE] +
                  e[TV_EV_RE_GEAR];
  // battery and sun pay for the wheels' work, the losses and the avionics
  double in = e[TV_EV_RE_CHEM] + e[TV_EV_RE_SOLAR];
  double out = e[TV_EV_RE_WHEEL] + losses + e[TV_EV_RE_AUX];
  // and the wheels' work went into the loads and the spin (the host's side)
  double host = e[TV_EV_RE_COUNT] + hard.ke;
  printf(
      "  traverse %.2f m: battery %.1f J + sun %.1f J = wheels %.1f J + losses %.1f J (copper "
      "%.1f) "
      "+ aux %.1f J  [closure %.2e]\n",
      dist, e[TV_EV_RE_CHEM], e[TV_EV_RE_SOLAR], e[TV_EV_RE_WHEEL], losses, e[TV_EV_RE_COPPER],
      e[TV_EV_RE_AUX], (in - out) / in);
  printf(
      "  wheel work %.2f J, load work + spin energy %.2f J; worst cruise tracking %.2e; peak "
      "current %.2f A\n",
      e[TV_EV_RE_WHEEL], host, hard.worst_track, hard.peak_current);
  printf(
      "  drive energy per metre (wheels + motor and gear losses): %.1f J/m at 6 N m per wheel, "
      "%.1f J/m at 14 N m\n",
      (easy.e[TV_EV_RE_WHEEL] + easy.e[TV_EV_RE_COPPER] + easy.e[TV_EV_RE_GEAR]) / dist,
      (e[TV_EV_RE_WHEEL] + e[TV_EV_RE_COPPER] + e[TV_EV_RE_GEAR]) / dist);
  assert_rel(in, out, 1e-9);
  assert_rel(e[TV_EV_RE_WHEEL], host, 1e-6);
  assert_true(hard.worst_track < 0.01);
  assert_true(hard.peak_current <= p.motor.current_max_A * 1.0001);
  // a heavier load costs more battery energy over the same traverse
  assert_true(hard.e[TV_EV_RE_CHEM] > easy.e[TV_EV_RE_CHEM]);
  // at rest at the end
  for (int w = 0; w < NW; w++) assert_abs(hard.final_w[w], 0.0, 1e-3);
  tv_ev_cycle_free(c);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(exchange),
      cmocka_unit_test(traverse_energy),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
