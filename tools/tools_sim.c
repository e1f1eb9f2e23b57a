/* tools_sim.c: `terravol sim [SCENARIO.json]`: a vehicle on deformable terrain, with a progress
 * bar, CSV time series, a JSON summary, plots and the deformed terrain. */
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
#include "tv_vehicle.h"

#define MAX_VARIANTS 8

static void usage(FILE* f) {
  fprintf(f,
          "usage: terravol sim [SCENARIO.json] [--out DIR] [--threads N] [--duration S]\n"
          "                    [--tolerance-scale F] [--json]\n"
          "  default scenario: %s/scenarios/rover_traverse.json\n"
          "  outputs in DIR (default sim_out): <variant>/timeseries.csv, summary.json, height.png,\n"
          "  speed.png, trajectory.png, sinkage.png, and the deformed terrain\n",
          TV_MESH_DIR);
}

/* series kept for the plots, and the CSV being written */
typedef struct Out {
  FILE* csv;
  char tmp[4096], path[4096];
  int nw;
  double* t;
  double* z;
  double* speed;
  double* x;
  double* y;
  double* sink;
  int n, cap;
} Out;

static int on_record(void* user, const tvSimRecord* r) {
  Out* o = user;
  if (o->n == o->cap) {
    int cap = o->cap ? 2 * o->cap : 1024;
    double** arrs[6] = {&o->t, &o->z, &o->speed, &o->x, &o->y, &o->sink};
    for (int k = 0; k < 6; k++) {
      double* p = realloc(*arrs[k], sizeof(double) * (size_t)cap);
      if (!p) return -1;
      *arrs[k] = p;
    }
    o->cap = cap;
  }
  double sp = hypot(r->vel[0], r->vel[1]), sk = 0;
  for (int w = 0; w < o->nw; w++)
    if (r->wheel[w].sinkage > sk) sk = r->wheel[w].sinkage;
  o->t[o->n] = r->t;
  o->z[o->n] = r->com[2];
  o->speed[o->n] = sp;
  o->x[o->n] = r->pos[0];
  o->y[o->n] = r->pos[1];
  o->sink[o->n] = 1000 * sk;
  o->n++;
  FILE* f = o->csv;
  fprintf(f, "%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f", r->t, r->pos[0], r->pos[1],
          r->pos[2], r->rpy[0], r->rpy[1], r->rpy[2], r->vel[0], r->vel[1], r->vel[2], r->omega[0], r->omega[1],
          r->omega[2], r->com[2]);
  for (int w = 0; w < o->nw; w++)
    fprintf(f, ",%.5g,%.5g,%.5g,%.5g,%.5g,%.5g,%.6g,%.5g,%.5g,%.6g,%.5g", r->wheel[w].force[0], r->wheel[w].force[1],
            r->wheel[w].force[2], r->wheel[w].moment[0], r->wheel[w].moment[1], r->wheel[w].moment[2],
            r->wheel[w].sinkage, r->wheel[w].slip, r->wheel[w].slip_angle, r->wheel[w].deflection, r->wheel[w].torque);
  fputc('\n', f);
  return ferror(f) ? -1 : 0;
}

static void progress(void* user, double t, double T, double wall) {
  (void)user;
  if (!isatty(2)) return;
  int w = 30, f = T > 0 ? (int)(w * t / T) : w;
  if (f > w) f = w;
  fprintf(stderr, "\r[%.*s%*s] %7.2f / %.2f s  %6.1fx real time ", f, "##############################", w - f, "", t,
          T, wall > 0 ? t / wall : 0.0);
  if (t >= T) fputc('\n', stderr);
}

/* the terrain of a scenario: {"spec": "..."} (made in code) */
static tvTerrain* build_terrain(const char* json_text, tvError* err) {
  json_t* o = json_loads(json_text, 0, NULL);
  if (!o) {
    tv_error_set(err, TV_ERR_FORMAT, "terrain: not JSON");
    return NULL;
  }
  tvTerrain* t = NULL;
  json_t* spec = json_object_get(o, "spec");
  if (json_is_string(spec)) t = tv_spec_terrain(json_string_value(spec), 0, err);
  else tv_error_set(err, TV_ERR_INVALID, "terrain: expected {\"spec\": \"flat:...\"}");
  json_decref(o);
  return t;
}

static int write_text(const char* path, const char* text, tvError* err) {
  char tmp[4200];
  FILE* f = tv_file_begin(path, tmp, sizeof tmp, err);
  if (!f) return err->code;
  fputs(text, f);
  return tv_file_commit(f, tmp, path, err);
}

static json_t* summary_json(const char* label, const tvSimSummary* s, double mass, const char* status,
                            const char* error) {
  json_t* o = json_object();
  json_object_set_new(o, "label", json_string(label));
  json_object_set_new(o, "status", json_string(status));
  if (error) json_object_set_new(o, "error", json_string(error));
  json_object_set_new(o, "sim_time", json_real(s->sim_time));
  json_object_set_new(o, "wall_time", json_real(s->wall_time));
  json_object_set_new(o, "real_time_factor", json_real(s->real_time_factor));
  json_object_set_new(o, "distance", json_real(s->distance));
  json_object_set_new(o, "final_position", tv_json_vec(s->final_position, 3));
  json_object_set_new(o, "peak_sinkage", json_real(s->peak_sinkage));
  json_object_set_new(o, "mean_slip", json_real(s->mean_slip));
  json_object_set_new(o, "wheel_energy", json_real(s->wheel_energy));
  json_object_set_new(o, "steps", json_integer(s->steps));
  json_object_set_new(o, "solver_steps", json_integer(s->solver_steps));
  json_object_set_new(o, "rhs_evals", json_integer(s->rhs_evals));
  json_object_set_new(o, "vehicle_mass", json_real(mass));
  json_t* so = json_object();
  json_object_set_new(so, "removed", json_real(s->soil.removed));
  json_object_set_new(so, "compacted", json_real(s->soil.compacted));
  json_object_set_new(so, "deposited", json_real(s->soil.deposited));
  json_object_set_new(so, "plastic_work", json_real(s->soil.plastic_work));
  json_object_set_new(o, "soil", so);
  return o;
}

int tv_cmd_sim(int argc, char** argv) {
  const char* scenario = TV_MESH_DIR "/scenarios/rover_traverse.json";
  const char* outdir = "sim_out";
  int as_json = 0;
  long threads = 2;
  double duration = 0, tol_scale = 1;
  tvError err;
  tv_error_clear(&err);
  for (int k = 1; k < argc; k++) {
    const char* a = argv[k];
    const char* v = k + 1 < argc ? argv[k + 1] : NULL;
    int rc = 0;
    if (strcmp(a, "--help") == 0) {
      usage(stdout);
      return 0;
    } else if (strcmp(a, "--json") == 0) {
      as_json = 1;
      continue;
    } else if (a[0] != '-') {
      scenario = a;
      continue;
    } else if (!v) {
      fprintf(stderr, "terravol sim: option '%s' needs a value (or is unknown)\n", a);
      return 2;
    } else if (strcmp(a, "--out") == 0) outdir = v;
    else if (strcmp(a, "--threads") == 0) rc = tv_parse_int(v, "--threads", 1, 64, &threads, &err);
    else if (strcmp(a, "--duration") == 0) rc = tv_parse_number(v, "--duration", 0, &duration, &err);
    else if (strcmp(a, "--tolerance-scale") == 0) rc = tv_parse_number(v, "--tolerance-scale", 0, &tol_scale, &err);
    else {
      fprintf(stderr, "terravol sim: unknown option '%s'\n", a);
      usage(stderr);
      return 2;
    }
    if (rc) return tv_fail("sim", &err);
    k++;
  }
  if (!(tol_scale > 0)) {
    tv_error_set(&err, TV_ERR_INVALID, "--tolerance-scale: %g, expected > 0", tol_scale);
    return tv_fail("sim", &err);
  }
  FILE* sf = fopen(scenario, "rb");
  if (!sf) {
    tv_error_set(&err, TV_ERR_IO, "%s: cannot open: %s", scenario, strerror(errno));
    return tv_fail("sim", &err);
  }
  char* stext = malloc(1 << 20);
  size_t sn = fread(stext, 1, (1 << 20) - 1, sf);
  fclose(sf);
  stext[sn] = 0;
  int nvar = tv_sim_count_variants(stext);
  free(stext);
  if (nvar > MAX_VARIANTS) nvar = MAX_VARIANTS;
  if (mkdir(outdir, 0777) != 0 && errno != EEXIST) {
    tv_error_set(&err, TV_ERR_IO, "%s: cannot create the output folder: %s", outdir, strerror(errno));
    return tv_fail("sim", &err);
  }
  Out outs[MAX_VARIANTS];
  memset(outs, 0, sizeof outs);
  char labels[MAX_VARIANTS][64];
  json_t* variants = json_array();
  int failed = 0;
  tvError run_err;
  tv_error_clear(&run_err);
  tvSimSummary sums[MAX_VARIANTS];
  memset(sums, 0, sizeof sums);
  for (int vi = 0; vi < nvar; vi++) {
    tvSimSpec spec;
    tvModel* model = NULL;
    char terrain_json[16384];
    if (tv_sim_load(scenario, vi, &spec, &model, labels[vi], sizeof labels[vi], terrain_json, sizeof terrain_json,
                    &err) != TV_OK) {
      json_decref(variants);
      return tv_fail("sim", &err);
    }
    spec.threads = (int)threads;
    spec.rtol *= tol_scale;
    spec.atol *= tol_scale;
    if (duration > 0) spec.duration = duration;
    spec.progress = progress;
    tvTerrain* t = build_terrain(terrain_json, &err);
    if (!t) {
      tv_model_destroy(model);
      json_decref(variants);
      return tv_fail("sim", &err);
    }
    // the variant's folder and its time series, written as it goes and renamed at the end (so a
    // failed run leaves every complete row it reached)
    char dir[2048];
    snprintf(dir, sizeof dir, "%.1900s/%.60s", outdir, labels[vi]);
    mkdir(dir, 0777);
    Out* o = &outs[vi];
    o->nw = tv_model_wheel_count(model);
    snprintf(o->path, sizeof o->path, "%s/timeseries.csv", dir);
    o->csv = tv_file_begin(o->path, o->tmp, sizeof o->tmp, &err);
    if (!o->csv) {
      tv_terrain_destroy(t);
      tv_model_destroy(model);
      json_decref(variants);
      return tv_fail("sim", &err);
    }
    fprintf(o->csv, "t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad,vx_mps,vy_mps,vz_mps,wx_rps,wy_rps,wz_rps,com_z_m");
    for (int w = 0; w < o->nw; w++) {
      const char* nm = tv_model_wheel_name(model, w);
      fprintf(o->csv, ",%s_Fx_N,%s_Fy_N,%s_Fz_N,%s_Mx_Nm,%s_My_Nm,%s_Mz_Nm,%s_sinkage_m,%s_slip,%s_slip_angle_rad,"
                      "%s_tyre_deflection_m,%s_drive_torque_Nm",
              nm, nm, nm, nm, nm, nm, nm, nm, nm, nm, nm);
    }
    fputc('\n', o->csv);
    tvSimSummary sum;
    tvError e;
    tv_error_clear(&e);
    int rc = tv_sim_run(&spec, model, t, on_record, o, &sum, &e);
    tvError ce;
    tv_file_commit(o->csv, o->tmp, o->path, &ce);
    if (rc != TV_OK) {
      failed = 1;
      run_err = e;
    }
    sums[vi] = sum;
    json_array_append_new(variants, summary_json(labels[vi], &sum, tv_model_mass(model), rc ? "failed" : "ok",
                                                 rc ? e.msg : NULL));
    tv_terrain_destroy(t);
    tv_model_destroy(model);
    if (rc != TV_OK) break;
  }
  int nv = (int)json_array_size(variants);
  // plots over every variant run
  tvPlotSeries sz[MAX_VARIANTS], ss[MAX_VARIANTS], st[MAX_VARIANTS], sk[MAX_VARIANTS];
  for (int vi = 0; vi < nv; vi++) {
    Out* o = &outs[vi];
    int col = 2 + vi % 4;
    sz[vi] = (tvPlotSeries){o->t, o->z, o->n, labels[vi], col};
    ss[vi] = (tvPlotSeries){o->t, o->speed, o->n, labels[vi], col};
    st[vi] = (tvPlotSeries){o->x, o->y, o->n, labels[vi], col};
    sk[vi] = (tvPlotSeries){o->t, o->sink, o->n, labels[vi], col};
  }
  struct {
    const char* file;
    tvPlotPanel p;
  } plots[4] = {
      {"height.png", {"mass-centre height", "time (s)", "height (m)", sz, nv}},
      {"speed.png", {"forward speed", "time (s)", "speed (m/s)", ss, nv}},
      {"trajectory.png", {"trajectory", "x (m)", "y (m)", st, nv}},
      {"sinkage.png", {"deepest wheel sinkage", "time (s)", "sinkage (mm)", sk, nv}},
  };
  for (int k = 0; k < 4 && nv > 0; k++) {
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", outdir, plots[k].file);
    tvError pe;
    if (tv_plot_png(path, 1000, 600, &plots[k].p, 1, &pe) != TV_OK) fprintf(stderr, "terravol sim: %s\n", pe.msg);
  }
  // the summary: the first variant's figures at the top, every variant listed
  json_t* top = nv > 0 ? json_deep_copy(json_array_get(variants, 0)) : json_object();
  json_object_set_new(top, "scenario", json_string(scenario));
  json_object_set_new(top, "variants", variants);
  char* text = json_dumps(top, JSON_INDENT(1) | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(12));
  char path[4096];
  snprintf(path, sizeof path, "%s/summary.json", outdir);
  tvError we;
  if (write_text(path, text, &we) != TV_OK) fprintf(stderr, "terravol sim: %s\n", we.msg);
  free(text);
  if (as_json) tv_json_print(top);
  else
    for (int vi = 0; vi < nv; vi++) {
      const tvSimSummary* s = &sums[vi];
      printf("%s: %.2f s simulated in %.2f s (%.1fx real time), %.3f m travelled, final position (%.3f, %.3f, "
             "%.3f) m, peak sinkage %.1f mm, mean slip %.3f, wheel energy %.1f J, %ld steps\n",
             labels[vi], s->sim_time, s->wall_time, s->real_time_factor, s->distance, s->final_position[0],
             s->final_position[1], s->final_position[2], 1000 * s->peak_sinkage, s->mean_slip, s->wheel_energy,
             s->steps);
    }
  if (!as_json) printf("outputs in %s/\n", outdir);
  json_decref(top);
  for (int vi = 0; vi < MAX_VARIANTS; vi++) {
    free(outs[vi].t);
    free(outs[vi].z);
    free(outs[vi].speed);
    free(outs[vi].x);
    free(outs[vi].y);
    free(outs[vi].sink);
  }
  if (failed) return tv_fail("sim", &run_err);
  return 0;
}
