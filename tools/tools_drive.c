/* tools_drive.c: `terravol drive`: the series-hybrid road vehicle over a drive cycle, with
 * CSV time series, a JSON summary and the proposal's figures 3.3-3.5 as PNG files. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "tools_cmds.h"
#include "tools_plot.h"
#include "tools_spec.h"
#include "tv_ev.h"

#define EPA_URL "https://www.epa.gov/vehicle-and-fuel-emissions-testing/dynamometer-drive-schedules"

static void usage(FILE* f) {
  fprintf(
      f,
      "usage: terravol drive [SCENARIO.json] [--cycle hwfet|nycc|udds|us06|FILE] [--vehicle FILE]\n"
      "                      [--repeat N] [--soc S] [--out DIR] [--no-plots] [--json]\n"
      "  the series-hybrid road vehicle of the proposal (section 3.1) follows a drive cycle;\n"
      "  default scenario %s/scenarios/hwfet.json. Cycle names are looked up in\n"
      "  $TERRAVOL_DATA/drive_cycles or %s/drive_cycles (EPA schedules: %s);\n"
      "  FILE is an EPA text schedule or a CSV of time_s,speed_m_s.\n"
      "  Writes DIR/timeseries.csv, DIR/summary.json and DIR/speed.png, speed_error.png,\n"
      "  battery.png (default DIR: drive_<cycle>).\n",
      TV_MESH_DIR, TV_DATA_DIR, EPA_URL);
}

/* ---- samples kept for the plots, written to the CSV as they come ---- */

typedef struct Collect {
  FILE* csv;
  double *t, *vd, *v, *e, *pb, *eo, *et, *er, *soc;
  long n, cap;
  double t_end;
  int progress; /* 1: draw a bar on stderr */
  int last_pct;
  int oom;
} Collect;

static int grow(Collect* c) {
  long cap = c->cap ? 2 * c->cap : 8192;
  double** arr[] = {&c->t, &c->vd, &c->v, &c->e, &c->pb, &c->eo, &c->et, &c->er, &c->soc};
  for (size_t k = 0; k < sizeof arr / sizeof arr[0]; k++) {
    double* p = realloc(*arr[k], (size_t)cap * sizeof(double));
    if (!p) return -1;
    *arr[k] = p;
  }
  c->cap = cap;
  return 0;
}

static void csv_header(FILE* f) {
  fprintf(f,
          "t_s,v_des_m_s,v_m_s,speed_error_m_s,distance_m,distance_des_m,grade,gear,mode,genset_on,"
          "pitch_rad,height_m,slip_front,slip_rear,fz_front_N,fz_rear_N,wheel_demand_N_m,"
          "wheel_drive_N_m,wheel_brake_N_m,motor_speed_rad_s,motor_torque_N_m,motor_current_A,"
          "motor_voltage_V,battery_voltage_V,battery_current_A,battery_power_W,soc,genset_power_W,"
          "fuel_kg,aux_power_W,energy_out_J,energy_traction_J,energy_regen_J\n");
}

static int on_sample(const tvEvRoadSample* s, void* user) {
  Collect* c = user;
  if (c->csv)
    fprintf(c->csv,
            "%.6f,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%d,%d,%d,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,"
            "%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g\n",
            s->t, s->v_des, s->v, s->v_des - s->v, s->distance, s->distance_des, s->grade, s->gear,
            s->mode, s->genset_on, s->pitch_rad, s->height_m, s->slip_front, s->slip_rear,
            s->fz_front_N, s->fz_rear_N, s->wheel_demand_N_m, s->wheel_drive_N_m,
            s->wheel_brake_N_m, s->motor_speed_rad_s, s->motor_torque_N_m, s->motor_current_A,
            s->motor_voltage_V, s->battery_voltage_V, s->battery_current_A, s->battery_power_W,
            s->soc, s->genset_power_W, s->fuel_kg, s->aux_power_W, s->energy_out_J,
            s->energy_traction_J, s->energy_regen_J);
  if (c->n == c->cap && grow(c)) {
    c->oom = 1;
    return 1;
  }
  long k = c->n++;
  c->t[k] = s->t;
  c->vd[k] = s->v_des;
  c->v[k] = s->v;
  c->e[k] = s->v_des - s->v;
  // the proposal's figure 3.5 sign: > 0 when the generator feeds the battery
  c->pb[k] = -(s->motor_voltage_V * s->motor_current_A) / 1e3;
  c->eo[k] = s->energy_out_J / 3.6e6;
  c->et[k] = s->energy_traction_J / 3.6e6;
  c->er[k] = s->energy_regen_J / 3.6e6;
  c->soc[k] = s->soc;
  if (c->progress) {
    int pct = c->t_end > 0 ? (int)(100.0 * s->t / c->t_end) : 100;
    if (pct != c->last_pct) {
      c->last_pct = pct;
      int bar = pct / 4;
      fprintf(stderr, "\r  [%.*s%*s] %3d %%  t %6.0f s  v %5.1f m/s  SOC %.3f", bar,
              "=========================", 25 - bar, "", pct, s->t, s->v, s->soc);
      fflush(stderr);
    }
  }
  return 0;
}

static void collect_free(Collect* c) {
  free(c->t);
  free(c->vd);
  free(c->v);
  free(c->e);
  free(c->pb);
  free(c->eo);
  free(c->et);
  free(c->er);
  free(c->soc);
}

/* ---- cycle lookup ---- */

static tvEvCycle* find_cycle(const char* spec, tvError* err) {
  if (strchr(spec, '/') || strchr(spec, '.')) return tv_ev_cycle_load(spec, err);
  char path[2048];
  const char* env = getenv("TERRAVOL_DATA");
  if (env && env[0]) {
    snprintf(path, sizeof path, "%s/drive_cycles/%s.txt", env, spec);
    if (access(path, R_OK) == 0) return tv_ev_cycle_load_epa(path, err);
  }
  snprintf(path, sizeof path, "%s/drive_cycles/%s.txt", TV_DATA_DIR, spec);
  if (access(path, R_OK) == 0) return tv_ev_cycle_load_epa(path, err);
  tv_error_set(err, TV_ERR_IO,
               "cycle '%s' not found (looked for %s%s%s); the EPA schedules are published at %s, "
               "or pass --cycle FILE",
               spec, path, env ? " and in $TERRAVOL_DATA=" : "", env ? env : "", EPA_URL);
  return NULL;
}

static int mkdir_p(const char* dir, tvError* err) {
  char buf[2048];
  snprintf(buf, sizeof buf, "%s", dir);
  for (char* p = buf + 1; *p; p++)
    if (*p == '/') {
      *p = '\0';
      if (mkdir(buf, 0777) != 0 && errno != EEXIST)
        return tv_error_set(err, TV_ERR_IO, "%s: cannot create: %s", buf, strerror(errno));
      *p = '/';
    }
  if (mkdir(buf, 0777) != 0 && errno != EEXIST)
    return tv_error_set(err, TV_ERR_IO, "%s: cannot create: %s", buf, strerror(errno));
  return TV_OK;
}

/* ---- the summary ---- */

static json_t* summary_json(const tvEvRoadSummary* s, const char* cycle, const char* vehicle,
                            int with_wall) {
  json_t* j = json_object();
  const tvEvRoadEnergy* E = &s->energy;
  json_object_set_new(j, "cycle", json_string(cycle));
  json_object_set_new(j, "vehicle", json_string(vehicle));
  json_object_set_new(j, "sim_time", json_real(s->sim_time));
  if (with_wall) {
    json_object_set_new(j, "wall_time", json_real(s->wall_time));
    json_object_set_new(j, "real_time_factor",
                        json_real(s->wall_time > 0 ? s->sim_time / s->wall_time : 0));
  }
  json_object_set_new(j, "steps", json_integer(s->steps));
  json_object_set_new(j, "rhs_evals", json_integer(s->rhs_evals));
  json_object_set_new(j, "distance", json_real(s->distance));
  json_object_set_new(j, "distance_desired", json_real(s->distance_des));
  json_object_set_new(j, "distance_error", json_real(s->distance_error));
  json_object_set_new(j, "peak_cycle_speed", json_real(s->peak_cycle_speed));
  json_object_set_new(j, "peak_speed_error", json_real(s->peak_speed_error));
  json_object_set_new(
      j, "peak_speed_error_relative",
      json_real(s->peak_cycle_speed > 0 ? s->peak_speed_error / s->peak_cycle_speed : 0));
  json_object_set_new(j, "peak_speed_error_time", json_real(s->peak_speed_error_time));
  json_object_set_new(j, "rms_speed_error", json_real(s->rms_speed_error));
  json_object_set_new(j, "soc_start", json_real(s->soc_start));
  json_object_set_new(j, "soc_end", json_real(s->soc_end));
  json_object_set_new(j, "soc_min", json_real(s->soc_min));
  json_object_set_new(j, "soc_max", json_real(s->soc_max));
  json_object_set_new(j, "gear_shifts", json_integer(s->shifts));
  json_object_set_new(j, "genset_switches", json_integer(s->genset_switches));
  json_t* ev = json_array();
  for (int k = 0; k < s->n_events; k++) {
    json_t* e = json_object();
    json_object_set_new(e, "t", json_real(s->event_t[k]));
    json_object_set_new(e, "soc", json_real(s->event_soc[k]));
    json_object_set_new(e, "on", json_boolean(s->event_on[k]));
    json_array_append_new(ev, e);
  }
  json_object_set_new(j, "genset_events", ev);
  json_object_set_new(j, "peak_motor_current", json_real(s->peak_motor_current));
  json_object_set_new(j, "peak_battery_power", json_real(s->peak_battery_power));
  json_object_set_new(j, "min_battery_voltage", json_real(s->min_battery_voltage));
  json_object_set_new(j, "limit_time", json_real(s->limit_time));
  double km = s->distance / 1000.0;
  json_object_set_new(j, "battery_Wh_per_km",
                      json_real(km > 0 ? E->battery_chem / 3600.0 / km : 0));
  json_t* en = json_object();
#define EJ(name) json_object_set_new(en, #name, json_real(E->name))
  EJ(battery_chem);
  EJ(battery_terminal);
  EJ(battery_loss);
  EJ(battery_cp);
  EJ(motor_copper);
  EJ(motor_friction);
  EJ(motor_conversion);
  EJ(motor_inductance);
  EJ(gear_loss);
  EJ(shift_loss);
  EJ(wheel_traction);
  EJ(wheel_regen);
  EJ(brake);
  EJ(braking_total);
  EJ(regen_electrical);
  EJ(traction_electrical);
  EJ(aux);
  EJ(genset_electrical);
  EJ(genset_fuel_kg);
  EJ(genset_fuel_J);
  EJ(genset_loss);
  EJ(aero);
  EJ(rolling);
  EJ(tyre_slip);
  EJ(tyre_vertical);
  EJ(gravity);
  EJ(kinetic_change);
#undef EJ
  json_object_set_new(j, "energy_J", en);
  json_t* cl = json_object();
  json_object_set_new(cl, "drivetrain", json_real(E->drivetrain_closure));
  json_object_set_new(cl, "vehicle", json_real(E->vehicle_closure));
  json_object_set_new(j, "energy_closure", cl);
  return j;
}

static int write_json(const char* path, json_t* j, tvError* err) {
  char tmp[4096];
  FILE* f = tv_file_begin(path, tmp, sizeof tmp, err);
  if (!f) return err->code;
  char* s = json_dumps(j, JSON_INDENT(2) | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(12));
  if (!s) {
    tv_file_abort(f, tmp);
    return tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", path);
  }
  fputs(s, f);
  fputc('\n', f);
  free(s);
  return tv_file_commit(f, tmp, path, err);
}

static int plots(const char* dir, const Collect* c, tvError* err) {
  char path[2300];
  int n = (int)c->n;
  tvPlotSeries sp[2] = {{c->t, c->vd, n, "Desired Speed", 3}, {c->t, c->v, n, "Actual Speed", 2}};
  tvPlotPanel p1 = {"Drive cycle and actual speed (fig. 3.3)", "Time t [s]", "Velocity [m/s]", sp,
                    2};
  snprintf(path, sizeof path, "%s/speed.png", dir);
  int rc = tv_plot_png(path, 1000, 560, &p1, 1, err);
  if (rc) return rc;
  tvPlotSeries se = {c->t, c->e, n, NULL, 2};
  tvPlotPanel p2 = {"Desired minus actual speed (fig. 3.4)", "Time t [s]",
                    "Velocity difference [m/s]", &se, 1};
  snprintf(path, sizeof path, "%s/speed_error.png", dir);
  if ((rc = tv_plot_png(path, 1000, 560, &p2, 1, err))) return rc;
  tvPlotSeries pb = {c->t, c->pb, n, NULL, 2};
  tvPlotSeries en[3] = {{c->t, c->et, n, "Motor Traction Mode", 3},
                        {c->t, c->er, n, "Regen Braking Mode", 4},
                        {c->t, c->eo, n, "Net from the battery", 1}};
  tvPlotPanel p3[2] = {{"Motor/Generator activity: > 0 feeds the battery (fig. 3.5)", "Time [s]",
                        "Power [kW]", &pb, 1},
                       {"Energy", "Time [s]", "Energy [kWh]", en, 3}};
  snprintf(path, sizeof path, "%s/battery.png", dir);
  return tv_plot_png(path, 1000, 800, p3, 2, err);
}

int tv_cmd_drive(int argc, char** argv) {
  const char *scen_path = NULL, *cycle_opt = NULL, *vehicle_opt = NULL, *out_opt = NULL;
  int as_json = 0, no_plots = 0;
  long repeat = 0;
  double soc = -1;
  tvError err;
  tv_error_clear(&err);
  for (int k = 1; k < argc; k++) {
    const char* a = argv[k];
    const char* v = k + 1 < argc ? argv[k + 1] : NULL;
    int rc = 0;
    if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
      usage(stdout);
      return 0;
    } else if (strcmp(a, "--json") == 0) {
      as_json = 1;
      continue;
    } else if (strcmp(a, "--no-plots") == 0) {
      no_plots = 1;
      continue;
    } else if (a[0] != '-') {
      if (scen_path) {
        fprintf(stderr, "terravol drive: one scenario only ('%s' and '%s')\n", scen_path, a);
        return 2;
      }
      scen_path = a;
      continue;
    } else if (!v) {
      fprintf(stderr, "terravol drive: option '%s' needs a value (or is unknown)\n", a);
      usage(stderr);
      return 2;
    } else if (strcmp(a, "--cycle") == 0)
      cycle_opt = v;
    else if (strcmp(a, "--vehicle") == 0)
      vehicle_opt = v;
    else if (strcmp(a, "--out") == 0)
      out_opt = v;
    else if (strcmp(a, "--repeat") == 0)
      rc = tv_parse_int(v, "--repeat", 1, 1000, &repeat, &err);
    else if (strcmp(a, "--soc") == 0) {
      rc = tv_parse_number(v, "--soc", 0, &soc, &err);
      if (!rc && !(soc >= 0 && soc <= 1))
        rc = tv_error_set(&err, TV_ERR_INVALID, "--soc: %g, expected 0 to 1", soc);
    } else {
      fprintf(stderr, "terravol drive: unknown option '%s'\n", a);
      usage(stderr);
      return 2;
    }
    if (rc) return tv_fail("drive", &err);
    k++;
  }
  // the scenario, then what the command line overrides
  tvEvDriveScenario sc;
  char default_scen[1024];
  snprintf(default_scen, sizeof default_scen, "%s/scenarios/hwfet.json", TV_MESH_DIR);
  if (!scen_path) scen_path = default_scen;
  if (tv_ev_drive_scenario_load(scen_path, &sc, &err)) return tv_fail("drive", &err);
  if (cycle_opt) snprintf(sc.cycle, sizeof sc.cycle, "%s", cycle_opt);
  if (vehicle_opt) snprintf(sc.vehicle_path, sizeof sc.vehicle_path, "%s", vehicle_opt);
  if (repeat > 0) sc.repeat = (int)repeat;
  if (soc >= 0) sc.soc0 = soc;
  if (!sc.vehicle_path[0])
    snprintf(sc.vehicle_path, sizeof sc.vehicle_path, "%s/vehicles/series_hybrid.json",
             TV_MESH_DIR);
  tvEvRoadParams veh;
  if (tv_ev_road_load(sc.vehicle_path, &veh, &err)) return tv_fail("drive", &err);
  tvEvCycle* one = find_cycle(sc.cycle, &err);
  if (!one) return tv_fail("drive", &err);
  tvEvCycle* cycle = sc.repeat > 1 ? tv_ev_cycle_repeat(one, sc.repeat, &err) : one;
  if (!cycle) {
    tv_ev_cycle_free(one);
    return tv_fail("drive", &err);
  }
  if (cycle != one) tv_ev_cycle_free(one);
  tv_ev_cycle_set_interp(cycle, sc.interp);
  // outputs
  char dir[1024], path[2048];
  if (out_opt)
    snprintf(dir, sizeof dir, "%s", out_opt);
  else
    snprintf(dir, sizeof dir, "drive_%s", cycle->name[0] ? cycle->name : "cycle");
  for (char* p = dir; *p; p++)
    if (*p == ' ') *p = '_';
  int rc = mkdir_p(dir, &err);
  Collect col;
  memset(&col, 0, sizeof col);
  col.t_end = tv_ev_cycle_duration(cycle) + sc.extra_time_s;
  col.progress = isatty(STDERR_FILENO);
  col.last_pct = -1;
  char tmp[4096];
  snprintf(path, sizeof path, "%s/timeseries.csv", dir);
  if (!rc) {
    col.csv = tv_file_begin(path, tmp, sizeof tmp, &err);
    if (!col.csv) rc = err.code;
  }
  tvEvRoadSummary sum;
  if (!rc) {
    csv_header(col.csv);
    tvEvRoadScenario rs = {.cycle = cycle,
                           .grade = sc.grade,
                           .soc0 = sc.soc0,
                           .genset_on0 = sc.genset_on0,
                           .rtol = sc.rtol,
                           .output_dt_s = sc.output_dt_s,
                           .extra_time_s = sc.extra_time_s};
    rc = tv_ev_road_run(&veh, &rs, on_sample, &col, &sum, &err);
    if (col.progress) fprintf(stderr, "\r%*s\r", 80, "");
    if (rc) {
      // what was written so far stays readable for the time it covers
      tv_file_commit(col.csv, tmp, path, NULL);
    } else {
      rc = tv_file_commit(col.csv, tmp, path, &err);
    }
    col.csv = NULL;
  }
  if (!rc) {
    json_t* j = summary_json(&sum, cycle->name, sc.vehicle_path, 0);
    snprintf(path, sizeof path, "%s/summary.json", dir);
    rc = write_json(path, j, &err);
    json_decref(j);
  }
  int plotted = 0;
  if (!rc && !no_plots) {
    tvError perr;
    if (plots(dir, &col, &perr))
      fprintf(stderr, "terravol drive: plots skipped: %s\n", perr.msg);
    else
      plotted = 1;
  }
  if (rc) {
    collect_free(&col);
    tv_ev_cycle_free(cycle);
    return tv_fail("drive", &err);
  }
  const tvEvRoadEnergy* E = &sum.energy;
  if (as_json) {
    json_t* j = summary_json(&sum, cycle->name, sc.vehicle_path, 1);
    json_object_set_new(j, "output_dir", json_string(dir));
    json_object_set_new(j, "plots", json_boolean(plotted));
    tv_json_print(j);
    json_decref(j);
  } else {
    printf("drive: %s, %s (%.0f s)\n", cycle->name, veh.name, sum.sim_time);
    printf("  speed error      peak %.4f m/s (%.3f %% of %.3f m/s) at %.1f s, rms %.4f m/s\n",
           sum.peak_speed_error, 100 * sum.peak_speed_error / sum.peak_cycle_speed,
           sum.peak_cycle_speed, sum.peak_speed_error_time, sum.rms_speed_error);
    printf("  distance         %.1f m of %.1f m desired (%+.4f %%)\n", sum.distance,
           sum.distance_des, 100 * sum.distance_error);
    printf(
        "  battery          %.3f kWh out (%.1f Wh/km), SOC %.3f -> %.3f, regen %.3f kWh of %.3f "
        "kWh braking\n",
        E->battery_chem / 3.6e6, E->battery_chem / 3.6 / sum.distance, sum.soc_start, sum.soc_end,
        E->regen_electrical / 3.6e6, E->braking_total / 3.6e6);
    printf(
        "  losses (kWh)     motor %.3f, gearbox %.3f, battery %.3f, aero %.3f, rolling %.3f, "
        "tyres %.3f, brakes %.3f, aux %.3f\n",
        (E->motor_copper + E->motor_friction + E->motor_conversion) / 3.6e6, E->gear_loss / 3.6e6,
        E->battery_loss / 3.6e6, E->aero / 3.6e6, E->rolling / 3.6e6, E->tyre_slip / 3.6e6,
        E->brake / 3.6e6, E->aux / 3.6e6);
    if (veh.has_genset)
      printf("  genset           %d switches, %.3f kWh, %.3f kg fuel\n", sum.genset_switches,
             E->genset_electrical / 3.6e6, E->genset_fuel_kg);
    printf("  energy closure   drivetrain %.1e, vehicle %.1e (relative)\n", E->drivetrain_closure,
           E->vehicle_closure);
    printf("  run              %ld steps, %.2f s wall (%.0fx real time)\n", sum.steps,
           sum.wall_time, sum.wall_time > 0 ? sum.sim_time / sum.wall_time : 0);
    printf("  outputs          %s/timeseries.csv, summary.json%s\n", dir,
           plotted ? ", speed.png, speed_error.png, battery.png" : "");
  }
  collect_free(&col);
  tv_ev_cycle_free(cycle);
  return 0;
}
