/* test_ev_graph.c: linear graphs (ev_graph.c): drivetrains described in JSON, assembled from
 * the topology, integrated by IDA and compared with their closed-form responses; topologies
 * that have no solution refused with the edges named. */
#include <string.h>

#include "test_util.h"
#include "tv_ev.h"

static tvEvGraph* load(const char* name) {
  char path[512];
  snprintf(path, sizeof path, "%s/graphs/%s", TV_MESH_DIR, name);
  tvError err;
  tv_error_clear(&err);
  tvEvGraph* g = tv_ev_graph_load(path, &err);
  if (!g) print_error("%s\n", err.msg);
  assert_non_null(g);
  return g;
}

static tvEvGraph* parse_fail(const char* json, tvError* err) {
  tv_error_clear(err);
  tvEvGraph* g = tv_ev_graph_parse(json, "test", err);
  if (g) tv_ev_graph_destroy(g);
  assert_null(g);
  printf("  refused: %s\n", err->msg);
  return g;
}

static int edge(const tvEvGraph* g, const char* name) {
  int e = tv_ev_graph_find(g, name);
  if (e < 0) print_error("no edge %s\n", name);
  assert_true(e >= 0);
  return e;
}

/* series RLC, 10 V step: i(t) = V/(L wd) e^(-a t) sin(wd t),
 * vC(t) = V [1 - e^(-a t) (cos wd t + a/wd sin wd t)] */
static void series_rlc(void** state) {
  (void)state;
  tvEvGraph* g = load("rlc_series.json");
  tvError err;
  // 4 edges on 4 nodes: one loop; the inductor's current and the capacitor's voltage are
  // the states, the resistor and the source algebraic
  assert_int_equal(tv_ev_graph_unknowns(g), 4);
  assert_int_equal(tv_ev_graph_tree_size(g), 3);
  assert_true(tv_ev_graph_in_tree(g, edge(g, "V1")));
  assert_true(tv_ev_graph_in_tree(g, edge(g, "C1")));
  assert_false(tv_ev_graph_in_tree(g, edge(g, "L1")));
  assert_true(tv_ev_graph_orthogonality(g) == 0.0);
  assert_int_equal(tv_ev_graph_start(g, 0.0, 1e-9, 1e-11, &err), TV_OK);
  const double V = 10, R = 2, L = 0.1, C = 1e-3;
  double a = R / (2 * L), w0 = 1 / sqrt(L * C), wd = sqrt(w0 * w0 - a * a);
  int eL = edge(g, "L1"), eC = edge(g, "C1"), eR = edge(g, "R1");
  double worst_i = 0, worst_v = 0, worst_p = 0;
  for (int k = 1; k <= 400; k++) {
    double t = k * 0.001;
    assert_int_equal(tv_ev_graph_advance(g, t, &err), TV_OK);
    double i = V / (L * wd) * exp(-a * t) * sin(wd * t);
    double vc = V * (1 - exp(-a * t) * (cos(wd * t) + a / wd * sin(wd * t)));
    worst_i = fmax(worst_i, fabs(tv_ev_graph_through(g, eL) - i));
    worst_v = fmax(worst_v, fabs(tv_ev_graph_across(g, eC) - vc));
    // Kirchhoff through the resistor as well; Tellegen over the whole graph
    assert_abs(tv_ev_graph_across(g, eR), R * tv_ev_graph_through(g, eL), 1e-9);
    worst_p = fmax(worst_p, fabs(tv_ev_graph_power_sum(g)));
  }
  printf(
      "  series RLC: max |i - closed form| %.2e A (peak %.3f A), max |vC - closed form| %.2e V, "
      "max |sum x y| %.2e W\n",
      worst_i, V / (L * wd), worst_v, worst_p);
  assert_true(worst_i < 1e-6 * V / (L * wd));
  assert_true(worst_v < 1e-6 * V);
  assert_true(worst_p < 1e-9);
  tv_ev_graph_destroy(g);
}

/* DC motor (R, L, k, rotor J_m) through a 10:1 gear into J_L, from rest at 12 V:
 * J = J_m + J_L/n^2 on the motor shaft; s^2 + (R/L) s + k^2/(L J) = 0, real roots s1, s2;
 * w_m(t) = (V/k) [1 + (s2 e^(s1 t) - s1 e^(s2 t)) / (s1 - s2)] */
static void motor_gear_inertia(void** state) {
  (void)state;
  tvEvGraph* g = load("motor_gear_inertia.json");
  tvError err;
  FILE* devnull = fopen("/dev/null", "w");
  tv_ev_graph_describe(g, devnull);
  fclose(devnull);
  assert_int_equal(tv_ev_graph_start(g, 0.0, 1e-9, 1e-11, &err), TV_OK);
  const double V = 12, R = 1, L = 0.01, k = 0.05, Jm = 1e-5, JL = 0.01, n = 10;
  double J = Jm + JL / (n * n), b = R / L, c = k * k / (L * J);
  double s1 = 0.5 * (-b + sqrt(b * b - 4 * c)), s2 = 0.5 * (-b - sqrt(b * b - 4 * c));
  double winf = V / k;
  int ew = edge(g, "JL"), es = edge(g, "M1.J"), ei = edge(g, "M1.L");
  double worst_w = 0, worst_i = 0;
  for (int j = 1; j <= 300; j++) {
    double t = j * 0.001;
    assert_int_equal(tv_ev_graph_advance(g, t, &err), TV_OK);
    double wm = winf * (1 + (s2 * exp(s1 * t) - s1 * exp(s2 * t)) / (s1 - s2));
    double i = J * winf / k * s1 * s2 * (exp(s1 * t) - exp(s2 * t)) / (s1 - s2);
    worst_w = fmax(worst_w, fabs(tv_ev_graph_across(g, es) - wm));
    worst_i = fmax(worst_i, fabs(tv_ev_graph_through(g, ei) - i));
    // the gear ties the load to the motor: one state for both inertias
    assert_abs(tv_ev_graph_across(g, ew) * n, tv_ev_graph_across(g, es), 1e-9 * winf);
  }
  printf(
      "  motor-gear-inertia: roots %.3f, %.3f /s; max |w_m - closed form| %.2e rad/s of %.0f, "
      "max |i - closed form| %.2e A\n",
      s1, s2, worst_w, winf, worst_i);
  assert_true(worst_w < 1e-6 * winf);
  assert_true(worst_i < 1e-6 * V / R);
  assert_true(fabs(tv_ev_graph_power_sum(g)) < 1e-8);
  tv_ev_graph_destroy(g);
}

/* the motor fed by a current source: no causality is fixed in the elements, so the graph
 * turns round and gives w_m(t) = k I t / J (with L = 0; with L the source forces the
 * inductor's current, which the commit refuses, naming both) */
static void motor_current_refused_or_run(void** state) {
  (void)state;
  // a current source in series with the armature inductance forces its current: the
  // inductor holds no state of its own, which the commit names
  const char* with_l =
      "{\"edges\": ["
      " {\"name\": \"I1\", \"type\": \"current_source\", \"from\": \"gnd\", \"to\": \"p\", "
      "\"current_A\": 2.0},"
      " {\"name\": \"M1\", \"type\": \"dc_motor\", \"terminals\": [\"p\", \"gnd\"], \"shaft\": "
      "[\"s\", \"ref\"],"
      "  \"motor\": {\"resistance_ohm\": 1.0, \"inductance_H\": 0.01, \"k_V_s_rad\": 0.05, "
      "\"inertia_kg_m2\": 1e-5}},"
      " {\"name\": \"JL\", \"type\": \"inertia\", \"from\": \"s\", \"to\": \"ref\", "
      "\"inertia_kg_m2\": 1e-4}]}";
  tvError err;
  parse_fail(with_l, &err);
  assert_non_null(strstr(err.msg, "M1.L"));
  assert_non_null(strstr(err.msg, "I1"));
  // without the inductance the same motor runs from the current source: w = k I t / J
  const char* no_l =
      "{\"edges\": ["
      " {\"name\": \"I1\", \"type\": \"current_source\", \"from\": \"gnd\", \"to\": \"p\", "
      "\"current_A\": 2.0},"
      " {\"name\": \"M1\", \"type\": \"dc_motor\", \"terminals\": [\"p\", \"gnd\"], \"shaft\": "
      "[\"s\", \"ref\"],"
      "  \"motor\": {\"resistance_ohm\": 1.0, \"inductance_H\": 0.0, \"k_V_s_rad\": 0.05, "
      "\"inertia_kg_m2\": 1e-5}},"
      " {\"name\": \"G1\", \"type\": \"gear\", \"input\": [\"s\", \"ref\"], \"output\": [\"w\", "
      "\"ref\"], \"ratio\": 10.0},"
      " {\"name\": \"JL\", \"type\": \"inertia\", \"from\": \"w\", \"to\": \"ref\", "
      "\"inertia_kg_m2\": 0.01}]}";
  tv_error_clear(&err);
  tvEvGraph* g = tv_ev_graph_parse(no_l, "current-driven", &err);
  if (!g) print_error("%s\n", err.msg);
  assert_non_null(g);
  assert_int_equal(tv_ev_graph_start(g, 0.0, 1e-9, 1e-11, &err), TV_OK);
  assert_int_equal(tv_ev_graph_advance(g, 0.5, &err), TV_OK);
  double J = 1e-5 + 0.01 / 100.0;
  assert_rel(tv_ev_graph_across(g, edge(g, "M1.J")), 0.05 * 2.0 * 0.5 / J, 1e-7);
  // the terminal voltage is R I + k w: the source's across, found by the graph
  double w = tv_ev_graph_across(g, edge(g, "M1.J"));
  assert_rel(-tv_ev_graph_across(g, edge(g, "I1")), 1.0 * 2.0 + 0.05 * w, 1e-7);
  tv_ev_graph_destroy(g);
}

/* the battery's equivalent circuit (figure 4.2) at a constant 5 A:
 * SOC(t) = SOC0 - I t/(3600 Q), V(t) = OCV(SOC(t)) - I R0 - I Rp (1 - e^(-t/(Rp Cp))) */
static void battery_circuit(void** state) {
  (void)state;
  tvEvGraph* g = load("battery_load.json");
  tvError err;
  assert_int_equal(tv_ev_graph_start(g, 0.0, 1e-10, 1e-12, &err), TV_OK);
  tvEvBatteryParams b = tv_ev_battery_default();
  const double I = 5, Q = 2.5, R0 = 0.03, Rp = 0.015, Cp = 2000, soc0 = 0.9;
  int eo = edge(g, "B1.ocv"), el = edge(g, "LOAD");
  double worst_v = 0, worst_s = 0;
  for (int k = 1; k <= 60; k++) {
    double t = k * 10.0;
    assert_int_equal(tv_ev_graph_advance(g, t, &err), TV_OK);
    double soc = soc0 - I * t / (3600 * Q);
    double v = tv_ev_spline_eval(&b.ocv, soc, NULL) - I * R0 - I * Rp * (1 - exp(-t / (Rp * Cp)));
    worst_s = fmax(worst_s, fabs(tv_ev_graph_internal(g, eo) - soc));
    worst_v = fmax(worst_v, fabs(tv_ev_graph_across(g, el) - v) / v);
  }
  printf("  battery circuit: max |SOC - closed form| %.2e, max relative voltage error %.2e\n",
         worst_s, worst_v);
  assert_true(worst_s < 1e-9);
  assert_true(worst_v < 1e-6);
  tv_ev_graph_destroy(g);
}

static void refused_topologies(void** state) {
  (void)state;
  tvError err;
  // two voltage sources and a third closing a loop with them
  parse_fail(
      "{\"edges\": ["
      "{\"name\": \"Va\", \"type\": \"voltage_source\", \"from\": \"a\", \"to\": \"g\", "
      "\"voltage_V\": 1},"
      "{\"name\": \"Vb\", \"type\": \"voltage_source\", \"from\": \"b\", \"to\": \"a\", "
      "\"voltage_V\": 1},"
      "{\"name\": \"R\", \"type\": \"resistor\", \"from\": \"b\", \"to\": \"g\", "
      "\"resistance_ohm\": 1},"
      "{\"name\": \"Vc\", \"type\": \"voltage_source\", \"from\": \"b\", \"to\": \"g\", "
      "\"voltage_V\": 2}]}",
      &err);
  assert_non_null(strstr(err.msg, "loop of voltage sources"));
  assert_non_null(strstr(err.msg, "Va"));
  assert_non_null(strstr(err.msg, "Vb"));
  assert_non_null(strstr(err.msg, "Vc"));
  assert_null(strstr(err.msg, "R,"));
  // a dangling node: the resistor's far end reaches nothing else
  parse_fail(
      "{\"edges\": ["
      "{\"name\": \"V1\", \"type\": \"voltage_source\", \"from\": \"a\", \"to\": \"g\", "
      "\"voltage_V\": 1},"
      "{\"name\": \"R1\", \"type\": \"resistor\", \"from\": \"a\", \"to\": \"g\", "
      "\"resistance_ohm\": 1},"
      "{\"name\": \"R2\", \"type\": \"resistor\", \"from\": \"a\", \"to\": \"x\", "
      "\"resistance_ohm\": 1}]}",
      &err);
  assert_non_null(strstr(err.msg, "dangling"));
  assert_non_null(strstr(err.msg, "'x'"));
  assert_non_null(strstr(err.msg, "R2"));
  // a cutset of torque sources: two sources alone on a shaft
  parse_fail(
      "{\"edges\": ["
      "{\"name\": \"T1\", \"type\": \"torque_source\", \"from\": \"ref\", \"to\": \"s\", "
      "\"torque_N_m\": 1},"
      "{\"name\": \"T2\", \"type\": \"torque_source\", \"from\": \"s\", \"to\": \"ref\", "
      "\"torque_N_m\": 1}]}",
      &err);
  assert_non_null(strstr(err.msg, "cutset of torque sources"));
  assert_non_null(strstr(err.msg, "T1"));
  assert_non_null(strstr(err.msg, "T2"));
  // a capacitor straight across a voltage source has no state
  parse_fail(
      "{\"edges\": ["
      "{\"name\": \"V1\", \"type\": \"voltage_source\", \"from\": \"a\", \"to\": \"g\", "
      "\"voltage_V\": 1},"
      "{\"name\": \"C1\", \"type\": \"capacitor\", \"from\": \"a\", \"to\": \"g\", "
      "\"capacitance_F\": 1}]}",
      &err);
  assert_non_null(strstr(err.msg, "C1"));
  assert_non_null(strstr(err.msg, "V1"));
  // an edge joining two domains
  parse_fail(
      "{\"edges\": ["
      "{\"name\": \"V1\", \"type\": \"voltage_source\", \"from\": \"a\", \"to\": \"g\", "
      "\"voltage_V\": 1},"
      "{\"name\": \"J1\", \"type\": \"inertia\", \"from\": \"a\", \"to\": \"g\", "
      "\"inertia_kg_m2\": 1}]}",
      &err);
  assert_non_null(strstr(err.msg, "different domains"));
  // an unknown element type and a missing value
  parse_fail(
      "{\"edges\": [{\"name\": \"X\", \"type\": \"flux_capacitor\", \"from\": \"a\", \"to\": "
      "\"g\"}]}",
      &err);
  assert_non_null(strstr(err.msg, "flux_capacitor"));
  parse_fail(
      "{\"edges\": [{\"name\": \"R\", \"type\": \"resistor\", \"from\": \"a\", \"to\": \"g\"}]}",
      &err);
  assert_non_null(strstr(err.msg, "resistance_ohm"));
  parse_fail(
      "{\"edges\": [{\"name\": \"R\", \"type\": \"resistor\", \"from\": \"a\", \"to\": \"g\", "
      "\"resistance_ohm\": 1, \"colour\": \"red\"}]}",
      &err);
  assert_non_null(strstr(err.msg, "colour"));
}

/* inputs: a source fed by the host at run time, here a speed source on a damper, the kind of
 * port through which a vehicle's wheel speed enters a drivetrain graph */
static void inputs_and_host_residual(void** state) {
  (void)state;
  const char* json =
      "{\"edges\": ["
      " {\"name\": \"W\", \"type\": \"speed_source\", \"from\": \"w\", \"to\": \"ref\", \"input\": "
      "0},"
      " {\"name\": \"B\", \"type\": \"damper\", \"from\": \"w\", \"to\": \"ref\", "
      "\"damping_N_m_s_rad\": 0.5}]}";
  tvError err;
  tv_error_clear(&err);
  tvEvGraph* g = tv_ev_graph_parse(json, "port", &err);
  assert_non_null(g);
  assert_int_equal(tv_ev_graph_set_input(g, 0, 4.0), TV_OK);
  assert_int_equal(tv_ev_graph_start(g, 0.0, 1e-9, 1e-12, &err), TV_OK);
  assert_int_equal(tv_ev_graph_advance(g, 1.0, &err), TV_OK);
  // the source carries the damper's torque back: y_W = -b w
  assert_rel(tv_ev_graph_through(g, edge(g, "W")), -2.0, 1e-9);
  // the residual a host integrator would call: zero at the solution
  int n = tv_ev_graph_unknowns(g);
  assert_int_equal(n, 2);
  double u[2], up[2] = {0, 0}, res[2], id[2];
  tv_ev_graph_initial(g, u);
  tv_ev_graph_ids(g, id);
  assert_true(id[0] == 0.0 && id[1] == 0.0);
  u[0] = 4.0; /* x(W) */
  u[1] = 2.0; /* y(B) */
  assert_int_equal(tv_ev_graph_residual(g, 0.0, u, up, res), 0);
  assert_abs(res[0], 0.0, 1e-12);
  assert_abs(res[1], 0.0, 1e-12);
  tv_ev_graph_destroy(g);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(series_rlc),
      cmocka_unit_test(motor_gear_inertia),
      cmocka_unit_test(motor_current_refused_or_run),
      cmocka_unit_test(battery_circuit),
      cmocka_unit_test(refused_topologies),
      cmocka_unit_test(inputs_and_host_residual),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
