/* test_tools_sim.c: `terravol sim` end to end (tools_sim.c, vehicle_scenario.c, vehicle_sim.c):
 * the seed's settling manoeuvre, shortened, on the proposal presets: its files, its JSON, the
 * shape of figure 3.11 (rigid above deformable by about the tyre's deflection), the same bytes
 * for 1 and 2 threads, and one-line errors for a wrong field and a failed integration; the rover
 * with its electric drivetrain: energy closes, and soft soil and more slip cost more per metre;
 * a blended step that CVODE cannot go on from is done again cold; on a busy machine a run given
 * no thread count takes one. */
#define _GNU_SOURCE /* sched_setaffinity */
#include <jansson.h>
#include <sched.h>
#include <signal.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "test_util.h"

static int run(const char* args, char* out, size_t n) {
  return run_tool("sim", args, out, n);
}

static void write_file(const char* path, const char* text) {
  FILE* f = fopen(path, "w");
  assert_non_null(f);
  fputs(text, f);
  fclose(f);
}

/* the scenario: settling for `duration` s, rigid and deformable, 5 cm cells */
static void scenario(const char* path, double duration, const char* extra) {
  char text[4096];
  snprintf(
      text, sizeof text,
      "{\"name\": \"settling_short\", \"vehicle\": \"%s/vehicles/proposal-4w-deformable.json\","
      " \"variants\": [{\"label\": \"rigid\", \"vehicle\": \"%s/vehicles/proposal-4w-rigid.json\"},"
      " {\"label\": \"deformable\"}],"
      " \"terrain\": {\"spec\": \"flat:size=20x4,cell=0.05,origin=-12,-2\"},"
      " \"soil\": {\"base\": \"seed_b\", \"K_m\": 0.0149}, \"force\": {\"cv\": 0}, \"gravity\": "
      "9.81,"
      " \"start\": {\"position\": [-8, 0], \"z\": 0.6, \"speed\": 7.414}, \"duration\": %g,"
      " \"drives\": {\"spin_*\": {\"type\": \"rate\", \"func\": \"constant\", \"a\": 12.566}},"
      " \"integrator\": {\"rtol\": 1e-5, \"atol\": 1e-7, \"max_step\": 0.005, \"macro_step\": "
      "0.005},"
      " \"output\": {\"every\": 0.05}%s}",
      TV_MESH_DIR, TV_MESH_DIR, duration, extra);
  write_file(path, text);
}

/* the last row's column `col` (0-based) of a CSV */
static double last_value(const char* path, int col, int* rows) {
  FILE* f = fopen(path, "r");
  assert_non_null(f);
  static char line[1 << 16], last[1 << 16];
  *rows = 0;
  last[0] = 0;
  while (fgets(line, sizeof line, f)) {
    (*rows)++;
    strcpy(last, line);
  }
  fclose(f);
  char* p = last;
  for (int k = 0; k < col && p; k++) {
    p = strchr(p, ',');
    if (p) p++;
  }
  assert_non_null(p);
  return strtod(p, NULL);
}

static void settling_outputs_and_shape(void** state) {
  (void)state;
  char dir[128], sc[160], args[512], path[256], path2[256];
  static char out[65536];
  snprintf(dir, sizeof dir, "/tmp/tv_sim_%d", (int)getpid());
  snprintf(sc, sizeof sc, "/tmp/tv_sim_%d.json", (int)getpid());
  scenario(sc, 1.5, "");
  snprintf(args, sizeof args, "%s --out %s --threads 2 --json", sc, dir);
  int rc = run(args, out, sizeof out);
  if (rc) print_error("%s\n", out);
  assert_int_equal(rc, 0);
  assert_true(out[0] == '{');
  const char* keys[] = {"\"sim_time\"",
                        "\"wall_time\"",
                        "\"real_time_factor\"",
                        "\"distance\"",
                        "\"final_position\"",
                        "\"peak_sinkage\"",
                        "\"steps\"",
                        "\"mean_slip\"",
                        "\"wheel_energy\"",
                        "\"variants\"",
                        "\"ruts\""};
  for (size_t k = 0; k < sizeof keys / sizeof keys[0]; k++) assert_non_null(strstr(out, keys[k]));
  const char* files[] = {"summary.json",        "height.png",
                         "speed.png",           "trajectory.png",
                         "sinkage.png",         "rigid/timeseries.csv",
                         "rigid/terrain.tvt",   "rigid/ruts.ply",
                         "rigid/rut_depth.png", "deformable/timeseries.csv"};
  for (size_t k = 0; k < sizeof files / sizeof files[0]; k++) {
    snprintf(path, sizeof path, "%s/%s", dir, files[k]);
    if (file_size(path) <= 100) print_error("%s missing or empty\n", path);
    assert_true(file_size(path) > 100);
  }
  // the time series: a header and a row every 0.05 s from 0 to 1.5; column 13 the mass-centre
  // height, columns 14 + 11 w the wheels (fl first), 14 + 9 its tyre deflection
  int rows;
  snprintf(path, sizeof path, "%s/rigid/timeseries.csv", dir);
  double z_rigid = last_value(path, 13, &rows);
  assert_int_equal(rows, 1 + 31);
  snprintf(path, sizeof path, "%s/deformable/timeseries.csv", dir);
  double z_def = last_value(path, 13, &rows), defl = last_value(path, 14 + 9, &rows);
  // figure 3.11: the rigid vehicle settles near 0.53 m, the deformable one lower by about the
  // tyre's static deflection W / kT = 11.25 kN / 375 kN/m = 3.0 cm (plus a little more sinkage)
  print_message("settled: rigid %.4f m, deformable %.4f m, tyre deflection %.4f m\n", z_rigid,
                z_def, defl);
  assert_true(z_rigid > 0.50 && z_rigid < 0.56);
  assert_abs(defl, 4587 * 9.81 / 4 / 375000, 0.15 * 0.030);
  assert_true(z_rigid - z_def > 0.8 * defl && z_rigid - z_def < 2.0 * defl);
  // the same bytes with one thread
  char dir1[128];
  snprintf(dir1, sizeof dir1, "/tmp/tv_sim_%d_1", (int)getpid());
  snprintf(args, sizeof args, "%s --out %s --threads 1", sc, dir1);
  assert_int_equal(run(args, out, sizeof out), 0);
  char cmd[1024];
  snprintf(path, sizeof path, "%s/rigid/timeseries.csv", dir);
  snprintf(path2, sizeof path2, "%s/rigid/timeseries.csv", dir1);
  snprintf(cmd, sizeof cmd, "cmp -s '%s' '%s'", path, path2);
  assert_int_equal(system(cmd), 0);
  snprintf(path, sizeof path, "%s/rigid/terrain.tvt", dir);
  snprintf(path2, sizeof path2, "%s/rigid/terrain.tvt", dir1);
  snprintf(cmd, sizeof cmd, "cmp -s '%s' '%s'", path, path2);
  assert_int_equal(system(cmd), 0);
  snprintf(cmd, sizeof cmd, "rm -rf '%s' '%s' '%s'", dir, dir1, sc);
  assert_int_equal(system(cmd), 0);
}

static void errors_are_one_line(void** state) {
  (void)state;
  char sc[160], args[512], dir[128];
  static char out[16384];
  snprintf(sc, sizeof sc, "/tmp/tv_sim_bad_%d.json", (int)getpid());
  snprintf(dir, sizeof dir, "/tmp/tv_sim_bad_%d", (int)getpid());
  // a misspelt field
  scenario(sc, 1.0, ", \"ouptut\": {}");
  snprintf(args, sizeof args, "%s --out %s", sc, dir);
  assert_int_not_equal(run(args, out, sizeof out), 0);
  assert_non_null(strstr(out, "ouptut"));
  assert_non_null(strstr(out, sc));
  assert_true(strchr(out, '\n') == out + strlen(out) - 1); /* one line */
  // a solver budget the landing cannot keep: fails at the landing with the time and state;
  // the rows written up to then stay in the time series
  scenario(sc, 1.0,
           ", \"variants\": [{\"label\": \"rigid\", \"vehicle\": \"" TV_MESH_DIR
           "/vehicles/proposal-4w-rigid.json\"}]");
  char text[4096];
  FILE* f = fopen(sc, "r");
  size_t n = fread(text, 1, sizeof text - 1, f);
  fclose(f);
  text[n] = 0;
  // keep one variant (the second "variants" key wins in jansson: replace the first instead)
  char* a = strstr(text, "\"variants\"");
  char* b = strstr(a, "],");
  memmove(a, b + 2, strlen(b + 2) + 1);
  char* in = strstr(text, "\"macro_step\": 0.005");
  assert_non_null(in);
  char fixed[4096];
  // (held steps: each starts cold, so the free fall's steps are few and the landing's many)
  snprintf(fixed, sizeof fixed,
           "%.*s\"macro_step\": 0.005, \"max_solver_steps\": 8, \"blend\": false%s",
           (int)(in - text), text, in + strlen("\"macro_step\": 0.005"));
  write_file(sc, fixed);
  assert_int_not_equal(run(args, out, sizeof out), 0);
  print_message("%s", out);
  assert_non_null(strstr(out, "t = "));
  assert_non_null(strstr(out, "chassis at"));
  char path[256];
  snprintf(path, sizeof path, "%s/rigid/timeseries.csv", dir);
  int rows;
  double t_last = last_value(path, 0, &rows);
  assert_true(rows >= 2);
  assert_true(t_last >= 0.0 && t_last < 1.0);
  char cmd[512];
  snprintf(cmd, sizeof cmd, "rm -rf '%s' '%s'", dir, sc);
  assert_int_equal(system(cmd), 0);
}

static double num(json_t* o, const char* path) {
  char buf[256];
  snprintf(buf, sizeof buf, "%s", path);
  json_t* v = o;
  for (char* tok = strtok(buf, "."); tok && v; tok = strtok(NULL, ".")) v = json_object_get(v, tok);
  if (!json_is_number(v)) print_error("%s: missing\n", path);
  assert_true(json_is_number(v));
  return json_number_value(v);
}

/* `terravol sim ARGS --out DIR --json` must succeed: its summary.json (the caller frees it) */
static json_t* sim_summary(const char* args, const char* dir) {
  char full[1024], path[256];
  static char out[65536];
  snprintf(full, sizeof full, "%s --out %s --json", args, dir);
  int rc = run(full, out, sizeof out);
  if (rc) print_error("%s\n", out);
  assert_int_equal(rc, 0);
  snprintf(path, sizeof path, "%s/summary.json", dir);
  json_error_t je;
  json_t* root = json_load_file(path, 0, &je);
  assert_non_null(root);
  return root;
}

/* Beside other work that keeps one of its two cores busy (a spinning child; the test and what it
 * runs pinned to two of the cores it may use, so that the machine's size and its other work do
 * not matter), a run given no --threads takes one thread, and its summary says so: two
 * lock-step threads beside a busy core run slower than one. */
static void busy_machine_takes_one_thread(void** state) {
  (void)state;
  cpu_set_t all, two;
  assert_int_equal(sched_getaffinity(0, sizeof all, &all), 0);
  if (CPU_COUNT(&all) < 2) skip();
  CPU_ZERO(&two);
  for (int c = 0, n = 0; c < CPU_SETSIZE && n < 2; c++)
    if (CPU_ISSET(c, &all)) CPU_SET(c, &two), n++;
  assert_int_equal(sched_setaffinity(0, sizeof two, &two), 0);
  pid_t kid = fork();
  assert_true(kid >= 0);
  if (kid == 0) {
    alarm(60); /* (never outlives a stuck test) */
    for (volatile unsigned long x = 0;; x++) {
    }
  }
  char dir[128], sc[160];
  snprintf(dir, sizeof dir, "/tmp/tv_sim_busy_%d", (int)getpid());
  snprintf(sc, sizeof sc, "/tmp/tv_sim_busy_%d.json", (int)getpid());
  scenario(sc, 0.2, "");
  json_t* root = sim_summary(sc, dir);
  kill(kid, SIGKILL);
  waitpid(kid, NULL, 0);
  assert_int_equal(sched_setaffinity(0, sizeof all, &all), 0);
  assert_true(num(root, "threads") == 1);
  json_decref(root);
  char cmd[512];
  snprintf(cmd, sizeof cmd, "rm -rf '%s' '%s'", dir, sc);
  assert_int_equal(system(cmd), 0);
}

/* rover_energy.json shortened to 8 s: the drivetrain's energy flows close, its wheel work is
 * the vehicle's, and the motors spend more per metre on sand than on rock, more on looser sand
 * (higher slip) than on dry sand */
static void rover_drivetrain_energy(void** state) {
  (void)state;
  char dir[128], args[512];
  snprintf(dir, sizeof dir, "/tmp/tv_sim_energy_%d", (int)getpid());
  snprintf(args, sizeof args, "%s/scenarios/rover_energy.json --duration 8", TV_MESH_DIR);
  json_t* root = sim_summary(args, dir);
  json_t* vars = json_object_get(root, "variants");
  assert_int_equal(json_array_size(vars), 3);
  double per_m[3], slip[3];
  for (int k = 0; k < 3; k++) {
    json_t* v = json_array_get(vars, (size_t)k);
    double in = num(v, "drivetrain.energies.chemical") + num(v, "drivetrain.energies.solar");
    double losses =
        num(v, "drivetrain.energies.battery_loss") + num(v, "drivetrain.energies.into_cp") +
        num(v, "drivetrain.energies.copper") + num(v, "drivetrain.energies.motor_friction") +
        num(v, "drivetrain.energies.conversion") + num(v, "drivetrain.energies.inductance") +
        num(v, "drivetrain.energies.gear_loss");
    double outE =
        num(v, "drivetrain.energies.wheel_work") + losses + num(v, "drivetrain.energies.aux");
    print_message(
        "%s: in %.2f J, out %.2f J, closure %.2e; wheel work %.2f J (vehicle %.2f J); %.1f J/m at "
        "slip "
        "%.3f\n",
        json_string_value(json_object_get(v, "label")), in, outE, (in - outE) / in,
        num(v, "drivetrain.energies.wheel_work"), num(v, "wheel_energy"),
        num(v, "drivetrain.motor_energy_per_metre"), num(v, "mean_slip"));
    assert_rel(outE, in, 1e-6);
    per_m[k] = num(v, "drivetrain.motor_energy_per_metre");
    slip[k] = num(v, "mean_slip");
    if (k > 0) assert_rel(num(v, "drivetrain.energies.wheel_work"), num(v, "wheel_energy"), 0.02);
    assert_true(num(v, "drivetrain.soc_end") < num(v, "drivetrain.soc_start") + 1e-3);
  }
  assert_true(per_m[1] > 1.5 * per_m[0]);
  assert_true(slip[2] > slip[1] && per_m[2] > per_m[1]);
  json_decref(root);
  char cmd[512];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
  assert_int_equal(system(cmd), 0);
}

/* The rover with its drivetrain dropped onto sand under 10x tighter tolerances: at the first
 * touch CVODE cannot go on from the blended history (the motors' commands jump with the
 * contact) and that step is done again from a cold restart; the run completes, and every
 * variant lands where the held (always cold) run lands, to 1 mm */
static void blended_step_retried_cold(void** state) {
  (void)state;
  char dir[128], args[512], sc[128];
  double z[2][3];
  long retries = 0;
  for (int held = 0; held < 2; held++) {
    snprintf(dir, sizeof dir, "/tmp/tv_sim_retry_%d_%d", (int)getpid(), held);
    const char* scen = TV_MESH_DIR "/scenarios/rover_energy.json";
    if (held) {
      // the same scenario, held: its integrator block with blend off
      FILE* f = fopen(scen, "r");
      assert_non_null(f);
      static char text[65536];
      size_t n = fread(text, 1, sizeof text - 1, f);
      fclose(f);
      text[n] = 0;
      char* in = strstr(text, "\"integrator\": {");
      assert_non_null(in);
      static char fixed[65536], placed[65536];
      snprintf(fixed, sizeof fixed, "%.*s\"integrator\": {\"blend\": false, %s", (int)(in - text),
               text, in + strlen("\"integrator\": {"));
      // written in /tmp: its paths "../vehicles/..." made absolute
      size_t o = 0;
      for (const char* p = fixed; *p && o + 512 < sizeof placed;) {
        if (strncmp(p, "\"../", 4) == 0) {
          o += (size_t)snprintf(placed + o, sizeof placed - o, "\"%s/", TV_MESH_DIR);
          p += 4;
        } else {
          placed[o++] = *p++;
        }
      }
      placed[o] = 0;
      snprintf(sc, sizeof sc, "/tmp/tv_sim_held_%d.json", (int)getpid());
      write_file(sc, placed);
      scen = sc;
    }
    snprintf(args, sizeof args, "%s --duration 0.2 --tolerance-scale 0.1", scen);
    json_t* root = sim_summary(args, dir);
    if (held) unlink(sc);
    json_t* vars = json_object_get(root, "variants");
    assert_int_equal(json_array_size(vars), 3);
    for (int k = 0; k < 3; k++) {
      json_t* v = json_array_get(vars, (size_t)k);
      assert_string_equal(json_string_value(json_object_get(v, "status")), "ok");
      z[held][k] = json_real_value(json_array_get(json_object_get(v, "final_position"), 2));
      if (!held) retries += (long)num(v, "cold_retries");
    }
    json_decref(root);
  }
  print_message("cold retries %ld; chassis z blended %.5f %.5f %.5f m, held %.5f %.5f %.5f m\n",
                retries, z[0][0], z[0][1], z[0][2], z[1][0], z[1][1], z[1][2]);
  assert_true(retries >= 1);
  for (int k = 0; k < 3; k++) assert_abs(z[0][k], z[1][k], 1e-3);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(settling_outputs_and_shape), cmocka_unit_test(errors_are_one_line),
      cmocka_unit_test(rover_drivetrain_energy), cmocka_unit_test(blended_step_retried_cold),
      cmocka_unit_test(busy_machine_takes_one_thread)};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
