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
#include "tv_import.h"
#include "tv_vehicle.h"

#define MAX_VARIANTS 8

static void usage(FILE* f) {
  fprintf(
      f,
      "usage: terravol sim [SCENARIO.json] [--out DIR] [--threads N] [--duration S]\n"
      "                    [--tolerance-scale F] [--json]\n"
      "  default scenario: %s/scenarios/rover_traverse.json\n"
      "  outputs in DIR (default sim_out): <variant>/timeseries.csv, summary.json, height.png,\n"
      "  speed.png, trajectory.png, sinkage.png, and the deformed terrain\n"
      "  --threads: default 2, or 1 where other work keeps a core busy (the same results)\n",
      TV_MESH_DIR);
}

/* series kept for the plots, and the CSV being written */
typedef struct Out {
  FILE* csv;
  char tmp[4096], path[4096];
  int nw;
  int drive; /* a drivetrain: its columns follow the wheels' */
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
  fprintf(f, "%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f", r->t,
          r->pos[0], r->pos[1], r->pos[2], r->rpy[0], r->rpy[1], r->rpy[2], r->vel[0], r->vel[1],
          r->vel[2], r->omega[0], r->omega[1], r->omega[2], r->com[2]);
  for (int w = 0; w < o->nw; w++)
    fprintf(f, ",%.5g,%.5g,%.5g,%.5g,%.5g,%.5g,%.6g,%.5g,%.5g,%.6g,%.5g", r->wheel[w].force[0],
            r->wheel[w].force[1], r->wheel[w].force[2], r->wheel[w].moment[0],
            r->wheel[w].moment[1], r->wheel[w].moment[2], r->wheel[w].sinkage, r->wheel[w].slip,
            r->wheel[w].slip_angle, r->wheel[w].deflection, r->wheel[w].torque);
  if (o->drive) {
    fprintf(f, ",%.6f,%.5g,%.5g,%.6g", r->soc, r->battery_voltage, r->battery_current,
            r->battery_energy);
    for (int w = 0; w < o->nw; w++) fprintf(f, ",%.5g", r->wheel[w].motor_current);
  }
  fputc('\n', f);
  return ferror(f) ? -1 : 0;
}

static void progress(void* user, double t, double T, double wall) {
  (void)user;
  if (!isatty(2)) return;
  int w = 30, f = T > 0 ? (int)(w * t / T) : w;
  if (f > w) f = w;
  fprintf(stderr, "\r[%.*s%*s] %7.2f / %.2f s  %6.1fx real time ", f,
          "##############################", w - f, "", t, T, wall > 0 ? t / wall : 0.0);
  if (t >= T) fputc('\n', stderr);
}

/* the terrain of a scenario: {"spec": "flat:..."} (made in code, or a .tvt path),
 * {"file": "x.tvt"}, or {"mesh": "yard.obj", "cell": 0.01, "crop": [x0, y0, x1, y1]} (a mesh,
 * a point cloud or a DEM, gridded as `terravol import` does) */
static tvTerrain* build_terrain(const char* json_text, int threads, tvError* err) {
  json_t* o = json_loads(json_text, 0, NULL);
  if (!json_is_object(o)) {
    json_decref(o);
    tv_error_set(err, TV_ERR_FORMAT, "terrain: expected an object");
    return NULL;
  }
  tvTerrain* t = NULL;
  json_t* spec = json_object_get(o, "spec");
  json_t* file = json_object_get(o, "file");
  json_t* mesh = json_object_get(o, "mesh");
  const char* key;
  json_t* val;
  json_object_foreach(o, key, val) {
    static const char* const known[] = {"spec", "file", "mesh", "cell", "crop", "fill", NULL};
    int ok = 0;
    for (int k = 0; known[k]; k++) ok |= strcmp(key, known[k]) == 0;
    if (!ok) {
      tv_error_set(err, TV_ERR_INVALID,
                   "terrain.%s: unknown field (spec, file, mesh, cell, crop, fill)", key);
      json_decref(o);
      return NULL;
    }
  }
  if (json_is_string(spec)) {
    t = tv_spec_terrain(json_string_value(spec), 0, err);
  } else if (json_is_string(file)) {
    t = tv_terrain_load(json_string_value(file), 0, err);
  } else if (json_is_string(mesh)) {
    tvImportOptions io = tv_terrain_import_options_default();
    json_t* cell = json_object_get(o, "cell");
    if (!json_is_number(cell) || !(json_number_value(cell) > 0)) {
      tv_error_set(err, TV_ERR_INVALID, "terrain.cell: expected a cell size > 0 in m for mesh %s",
                   json_string_value(mesh));
      json_decref(o);
      return NULL;
    }
    io.cell = json_number_value(cell);
    json_t* crop = json_object_get(o, "crop");
    if (crop) {
      if (!json_is_array(crop) || json_array_size(crop) != 4) {
        tv_error_set(err, TV_ERR_INVALID, "terrain.crop: expected [xmin, ymin, xmax, ymax] in m");
        json_decref(o);
        return NULL;
      }
      for (int k = 0; k < 4; k++) io.crop[k] = json_number_value(json_array_get(crop, (size_t)k));
      io.has_crop = 1;
    }
    json_t* fill = json_object_get(o, "fill");
    io.fill_max = json_is_number(fill) ? json_number_value(fill) : 4 * io.cell;
    io.origin_mode = TV_ORIGIN_ZERO;
    io.threads = threads;
    const char* paths[1] = {json_string_value(mesh)};
    t = tv_terrain_import(paths, 1, &io, NULL, err);
  } else {
    tv_error_set(err, TV_ERR_INVALID, "terrain: expected \"spec\", \"file\" or \"mesh\"");
  }
  json_decref(o);
  return t;
}

/* the ruts: how far each cell now lies below (or above) its undisturbed height, and whether
 * any rock moved */
typedef struct Ruts {
  double deepest, highest; /* m, below and above height0 */
  long cells_cut, cells_raised, rock_cells, rock_moved;
  double box[4]; /* cells that changed by more than 1 mm: xmin, ymin, xmax, ymax */
} Ruts;

static void rut_stats(const tvTerrain* t, Ruts* r) {
  memset(r, 0, sizeof *r);
  const tvGrid* g = tv_terrain_grid(t);
  const float* h = tv_terrain_heights_const(t);
  const float* h0 = tv_terrain_layer_const(t, "height0", NULL);
  const uint8_t* id = tv_terrain_layer_const(t, TV_LAYER_SOIL, NULL);
  r->box[0] = r->box[1] = INFINITY;
  r->box[2] = r->box[3] = -INFINITY;
  if (!h0) return;
  for (int32_t j = 0; j < g->ny; j++)
    for (int32_t i = 0; i < g->nx; i++) {
      size_t k = (size_t)j * (size_t)g->nx + (size_t)i;
      if (!isfinite(h[k]) || !isfinite(h0[k])) continue;
      double d = (double)h[k] - (double)h0[k];
      int rock = id && id[k] == TV_SOIL_ROCK;
      r->rock_cells += rock;
      if (rock && d != 0) r->rock_moved++;
      if (d < -1e-3) r->cells_cut++;
      if (d > 1e-3) r->cells_raised++;
      if (-d > r->deepest) r->deepest = -d;
      if (d > r->highest) r->highest = d;
      if (fabs(d) > 1e-3) {
        double x = g->x0 + (i + 0.5) * g->cell, y = g->y0 + (j + 0.5) * g->cell;
        r->box[0] = fmin(r->box[0], x), r->box[1] = fmin(r->box[1], y);
        r->box[2] = fmax(r->box[2], x), r->box[3] = fmax(r->box[3], y);
      }
    }
}

/* the part of the terrain around the ruts (a margin around box), heights only: for the mesh a
 * viewer opens, and the rut-depth image */
static tvTerrain* crop_terrain(const tvTerrain* t, const double* box, double margin, int depth,
                               tvError* err) {
  const tvGrid* g = tv_terrain_grid(t);
  int32_t i0 = (int32_t)floor((box[0] - margin - g->x0) / g->cell),
          j0 = (int32_t)floor((box[1] - margin - g->y0) / g->cell);
  int32_t i1 = (int32_t)ceil((box[2] + margin - g->x0) / g->cell),
          j1 = (int32_t)ceil((box[3] + margin - g->y0) / g->cell);
  if (!(box[2] >= box[0])) i0 = 0, j0 = 0, i1 = g->nx - 1, j1 = g->ny - 1;
  if (i0 < 0) i0 = 0;
  if (j0 < 0) j0 = 0;
  if (i1 > g->nx - 1) i1 = g->nx - 1;
  if (j1 > g->ny - 1) j1 = g->ny - 1;
  tvGrid c = {i1 - i0 + 1, j1 - j0 + 1, g->cell, g->x0 + i0 * g->cell, g->y0 + j0 * g->cell};
  tvTerrain* out = tv_terrain_create(&c, err);
  if (!out) return NULL;
  const float* h = tv_terrain_heights_const(t);
  const float* h0 = tv_terrain_layer_const(t, "height0", NULL);
  float* o = tv_terrain_heights(out);
  for (int32_t j = 0; j < c.ny; j++)
    for (int32_t i = 0; i < c.nx; i++) {
      size_t k = (size_t)(j + j0) * (size_t)g->nx + (size_t)(i + i0);
      o[(size_t)j * (size_t)c.nx + (size_t)i] = depth ? (h0 ? h[k] - h0[k] : 0.0f) : h[k];
    }
  return out;
}

static int write_text(const char* path, const char* text, tvError* err) {
  char tmp[4200];
  FILE* f = tv_file_begin(path, tmp, sizeof tmp, err);
  if (!f) return err->code;
  fputs(text, f);
  return tv_file_commit(f, tmp, path, err);
}

static json_t* summary_json(const char* label, const tvSimSummary* s, double mass,
                            const char* status, const char* error) {
  json_t* o = tv_sim_summary_json(s);
  json_object_set_new(o, "label", json_string(label));
  json_object_set_new(o, "status", json_string(status));
  if (error) json_object_set_new(o, "error", json_string(error));
  json_object_set_new(o, "vehicle_mass", json_real(mass));
  return o;
}

int tv_cmd_sim(int argc, char** argv) {
  const char* scenario = TV_MESH_DIR "/scenarios/rover_traverse.json";
  const char* outdir = "sim_out";
  int as_json = 0;
  long threads = 0; /* none given: up to 2, as the machine's other work allows */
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
    } else if (strcmp(a, "--out") == 0)
      outdir = v;
    else if (strcmp(a, "--threads") == 0)
      rc = tv_parse_int(v, "--threads", 1, 64, &threads, &err);
    else if (strcmp(a, "--duration") == 0)
      rc = tv_parse_number(v, "--duration", 0, &duration, &err);
    else if (strcmp(a, "--tolerance-scale") == 0)
      rc = tv_parse_number(v, "--tolerance-scale", 0, &tol_scale, &err);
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
  threads = tv_threads_for("sim", 2, threads);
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
    tv_error_set(&err, TV_ERR_IO, "%s: cannot create the output folder: %s", outdir,
                 strerror(errno));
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
  Ruts ruts[MAX_VARIANTS];
  memset(sums, 0, sizeof sums);
  for (int vi = 0; vi < nvar; vi++) {
    tvSimSpec spec;
    tvModel* model = NULL;
    char terrain_json[16384];
    if (tv_sim_load(scenario, vi, &spec, &model, labels[vi], sizeof labels[vi], terrain_json,
                    sizeof terrain_json, &err) != TV_OK) {
      json_decref(variants);
      return tv_fail("sim", &err);
    }
    spec.threads = (int)threads;
    spec.rtol *= tol_scale;
    spec.atol *= tol_scale;
    spec.atol_rate *= tol_scale;
    if (duration > 0) spec.duration = duration;
    spec.progress = progress;
    tvTerrain* t = build_terrain(terrain_json, (int)threads, &err);
    if (!t) {
      tv_model_destroy(model);
      tv_sim_spec_release(&spec);
      json_decref(variants);
      return tv_fail("sim", &err);
    }
    // a start given above the ground: over the highest ground within reach of the start
    if (spec.start_above > 0) {
      const tvGrid* g = tv_terrain_grid(t);
      double r = spec.start_reach > 0 ? spec.start_reach : 1.5;
      int32_t i0 = (int32_t)floor((spec.start_pos[0] - r - g->x0) / g->cell);
      int32_t j0 = (int32_t)floor((spec.start_pos[1] - r - g->y0) / g->cell);
      int32_t i1 = (int32_t)floor((spec.start_pos[0] + r - g->x0) / g->cell);
      int32_t j1 = (int32_t)floor((spec.start_pos[1] + r - g->y0) / g->cell);
      double top = tv_terrain_max_over(t, i0, j0, i1, j1);
      if (!isfinite(top)) {
        tv_error_set(&err, TV_ERR_INVALID, "%s: start (%g, %g): no ground within %g m", scenario,
                     spec.start_pos[0], spec.start_pos[1], r);
        tv_terrain_destroy(t);
        tv_model_destroy(model);
        tv_sim_spec_release(&spec);
        json_decref(variants);
        return tv_fail("sim", &err);
      }
      spec.start_pos[2] = top + spec.start_above;
    }
    // the variant's folder and its time series, written as it goes and renamed at the end (so a
    // failed run leaves every complete row it reached)
    char dir[2048];
    Ruts ru;
    snprintf(dir, sizeof dir, "%.1900s/%.60s", outdir, labels[vi]);
    mkdir(dir, 0777);
    Out* o = &outs[vi];
    o->nw = tv_model_wheel_count(model);
    snprintf(o->path, sizeof o->path, "%s/timeseries.csv", dir);
    o->csv = tv_file_begin(o->path, o->tmp, sizeof o->tmp, &err);
    if (!o->csv) {
      tv_terrain_destroy(t);
      tv_model_destroy(model);
      tv_sim_spec_release(&spec);
      json_decref(variants);
      return tv_fail("sim", &err);
    }
    fprintf(o->csv,
            "t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad,vx_mps,vy_mps,vz_mps,wx_rps,wy_rps,wz_rps,"
            "com_z_m");
    for (int w = 0; w < o->nw; w++) {
      const char* nm = tv_model_wheel_name(model, w);
      fprintf(o->csv,
              ",%s_Fx_N,%s_Fy_N,%s_Fz_N,%s_Mx_Nm,%s_My_Nm,%s_Mz_Nm,%s_sinkage_m,%s_slip,%s_slip_"
              "angle_rad,"
              "%s_tyre_deflection_m,%s_drive_torque_Nm",
              nm, nm, nm, nm, nm, nm, nm, nm, nm, nm, nm);
    }
    o->drive = spec.drivetrain != NULL;
    if (o->drive) {
      fprintf(o->csv, ",soc,battery_V,battery_A,battery_energy_J");
      for (int w = 0; w < o->nw; w++)
        fprintf(o->csv, ",%s_motor_current_A", tv_model_wheel_name(model, w));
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
    // the deformed terrain: the whole file, a mesh of the part the vehicle touched, and an
    // image of the rut depth
    rut_stats(t, &ru);
    ruts[vi] = ru;
    char tp[2300];
    tvError te;
    snprintf(tp, sizeof tp, "%s/terrain.tvt", dir);
    if (tv_terrain_save(t, tp, &te) != TV_OK) fprintf(stderr, "terravol sim: %s\n", te.msg);
    tvTerrain* cut = crop_terrain(t, ru.box, 0.5, 0, &te);
    snprintf(tp, sizeof tp, "%s/ruts.ply", dir);
    if (!cut || tv_terrain_export_ply(cut, tp, &te) != TV_OK)
      fprintf(stderr, "terravol sim: %s\n", te.msg);
    tv_terrain_destroy(cut);
    cut = crop_terrain(t, ru.box, 0.5, 1, &te);
    snprintf(tp, sizeof tp, "%s/rut_depth.png", dir);
    if (!cut || tv_terrain_export_png(cut, tp, &te) != TV_OK)
      fprintf(stderr, "terravol sim: %s\n", te.msg);
    tv_terrain_destroy(cut);
    json_t* sj = summary_json(labels[vi], &sum, tv_model_mass(model), rc ? "failed" : "ok",
                              rc ? e.msg : NULL);
    json_t* rj = json_object();
    json_object_set_new(rj, "deepest", json_real(ru.deepest));
    json_object_set_new(rj, "highest", json_real(ru.highest));
    json_object_set_new(rj, "cells_cut", json_integer(ru.cells_cut));
    json_object_set_new(rj, "cells_raised", json_integer(ru.cells_raised));
    json_object_set_new(rj, "rock_cells", json_integer(ru.rock_cells));
    json_object_set_new(rj, "rock_cells_moved", json_integer(ru.rock_moved));
    json_object_set_new(sj, "ruts", rj);
    json_array_append_new(variants, sj);
    tv_terrain_destroy(t);
    tv_model_destroy(model);
    tv_sim_spec_release(&spec);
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
    if (tv_plot_png(path, 1000, 600, &plots[k].p, 1, &pe) != TV_OK)
      fprintf(stderr, "terravol sim: %s\n", pe.msg);
  }
  // the summary: the first variant's figures at the top, every variant listed
  json_t* top = nv > 0 ? json_deep_copy(json_array_get(variants, 0)) : json_object();
  json_object_set_new(top, "scenario", json_string(scenario));
  json_object_set_new(top, "threads", json_integer(threads));
  json_object_set_new(top, "variants", variants);
  char* text = json_dumps(top, JSON_INDENT(1) | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(12));
  char path[4096];
  snprintf(path, sizeof path, "%s/summary.json", outdir);
  tvError we;
  if (write_text(path, text, &we) != TV_OK) fprintf(stderr, "terravol sim: %s\n", we.msg);
  free(text);
  if (as_json)
    tv_json_print(top);
  else
    for (int vi = 0; vi < nv; vi++) {
      const tvSimSummary* s = &sums[vi];
      printf(
          "%s: %.2f s simulated in %.2f s (%.1fx real time, %ld thread%s), %.3f m travelled, "
          "final position (%.3f, %.3f, %.3f) m, peak sinkage %.1f mm, mean slip %.3f, wheel "
          "energy %.1f J, %ld steps; ruts to %.1f mm over %ld cells, %ld of %ld rock cells "
          "moved\n",
          labels[vi], s->sim_time, s->wall_time, s->real_time_factor, threads,
          threads == 1 ? "" : "s", s->distance, s->final_position[0], s->final_position[1],
          s->final_position[2], 1000 * s->peak_sinkage, s->mean_slip, s->wheel_energy, s->steps,
          1000 * ruts[vi].deepest, ruts[vi].cells_cut, ruts[vi].rock_moved, ruts[vi].rock_cells);
      if (s->has_drivetrain)
        printf(
            "%s: motors %.1f J (%.1f J/m), battery %.1f J net of %.1f J solar (%.1f J/m), copper "
            "losses %.1f J, "
            "wheel work %.1f J, SOC %.4f -> %.4f\n",
            labels[vi], s->motor_energy, s->motor_per_metre, s->battery_energy,
            s->drive_energy[TV_EV_RE_SOLAR], s->battery_per_metre, s->drive_energy[TV_EV_RE_COPPER],
            s->drive_energy[TV_EV_RE_WHEEL], s->soc_start, s->soc_end);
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
