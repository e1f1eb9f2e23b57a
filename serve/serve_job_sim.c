/* serve_job_sim.c: the job kind "sim": a `terravol sim` scenario from the data folder, run by
 * the vehicle library (tv_sim_load, tv_sim_run) with progress in simulated time, leaving the
 * time series (timeseries.csv, the columns of `terravol sim`), summary.json and the deformed
 * terrain (terrain.tvt). A client names only the scenario; the files it refers to (vehicle,
 * terrain) must lie inside the data folder too, and are checked before the run. */
#include <errno.h>
#include <libgen.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "serve_internal.h"
#include "tv_import.h"
#include "tv_vehicle.h"

typedef struct SimJob {
  char path[PATH_MAX]; /* the scenario, resolved */
  char root[PATH_MAX]; /* the data folder */
  int variant;
  double duration; /* s; 0: the scenario's */
  int threads;
  tvTerrain* (*terrain_spec)(const char* spec, tvError* err);
} SimJob;

/* an absolute path (or one relative to base) must resolve inside root */
static int inside(const char* root, const char* base, const char* ref, const char* field,
                  tvServeError* e) {
  char joined[2 * PATH_MAX], real[PATH_MAX];
  if (ref[0] == '/')
    snprintf(joined, sizeof joined, "%s", ref);
  else
    snprintf(joined, sizeof joined, "%s/%s", base, ref);
  if (!realpath(joined, real))
    return tv_serve_fail(e, 404, field, "%s: '%.200s' not found (%s)", field, ref, strerror(errno));
  size_t rl = strlen(root);
  if (strncmp(real, root, rl) != 0 || real[rl] != '/')
    return tv_serve_fail(e, 403, field, "%s: '%.200s' lies outside the data folder, refused", field,
                         ref);
  return 0;
}

static void sim_release(tvServer* s, void* p) {
  (void)s;
  free(p);
}

static int sim_prepare(tvServer* s, const json_t* p, void** out, tvServeError* e) {
  static const char* const known[] = {"scenario", "variant", "duration", "threads", NULL};
  const char* name;
  if (tv_serve_keys(p, "params", known, e) ||
      tv_serve_str(p, "params", "scenario", 1, NULL, 255, &name, e))
    return -1;
  SimJob* sj = calloc(1, sizeof *sj);
  if (!sj) return tv_serve_fail(e, 507, NULL, "out of memory");
  int64_t th;
  if (tv_serve_resolve(s->data_real, name, "params.scenario", sj->path, sizeof sj->path, e) ||
      tv_serve_num(p, "params", "duration", 0, 0, 1e-6, 3600, &sj->duration, e) ||
      tv_serve_int(p, "params", "threads", 0, 1, 1, 16, &th, e)) {
    free(sj);
    return -1;
  }
  sj->threads = (int)th;
  snprintf(sj->root, sizeof sj->root, "%s", s->data_real);
  sj->terrain_spec = s->cfg.terrain_spec;
  // read the scenario now, so that a bad one is refused at submission
  json_error_t je;
  json_t* sc = json_load_file(sj->path, 0, &je);
  if (!json_is_object(sc)) {
    json_decref(sc);
    free(sj);
    return tv_serve_fail(e, 422, "params.scenario", "params.scenario: %s: line %d: %s", name,
                         je.line, sc ? "expected an object" : je.text);
  }
  char dir[PATH_MAX];
  snprintf(dir, sizeof dir, "%s", sj->path);
  const char* base = dirname(dir);
  int rc = 0;
  const json_t* vars = json_object_get(sc, "variants");
  int nvar = json_is_array(vars) && json_array_size(vars) > 0 ? (int)json_array_size(vars) : 1;
  // the variant: an index or a label
  const json_t* v = json_object_get(p, "variant");
  if (!v)
    sj->variant = 0;
  else if (json_is_integer(v) && json_integer_value(v) >= 0 && json_integer_value(v) < nvar)
    sj->variant = (int)json_integer_value(v);
  else if (json_is_string(v)) {
    sj->variant = -1;
    for (int k = 0; k < nvar && json_is_array(vars); k++) {
      const char* l = json_string_value(json_object_get(json_array_get(vars, (size_t)k), "label"));
      if (l && strcmp(l, json_string_value(v)) == 0) sj->variant = k;
    }
    if (sj->variant < 0)
      rc = tv_serve_fail(e, 400, "params.variant",
                         "params.variant: no variant labelled '%.64s' in %s", json_string_value(v),
                         name);
  } else {
    rc = tv_serve_fail(e, 400, "params.variant",
                       "params.variant: expected 0 to %d or a variant's label", nvar - 1);
  }
  // what the scenario names: vehicles and drivetrains (also per variant), the terrain's files
  const char* refs[2] = {"vehicle", "drivetrain"};
  for (int q = 0; q < 2; q++) {
    const json_t* r = json_object_get(sc, refs[q]);
    if (!rc && json_is_string(r))
      rc = inside(sj->root, base, json_string_value(r), "params.scenario", e);
    for (size_t k = 0; !rc && json_is_array(vars) && k < json_array_size(vars); k++) {
      const json_t* vv = json_object_get(json_array_get(vars, k), refs[q]);
      if (json_is_string(vv))
        rc = inside(sj->root, base, json_string_value(vv), "params.scenario", e);
    }
  }
  const json_t* te = json_object_get(sc, "terrain");
  const char* fkeys[2] = {"file", "mesh"};
  for (int q = 0; !rc && q < 2; q++) {
    const json_t* f = json_object_get(te, fkeys[q]);
    if (json_is_string(f)) rc = inside(sj->root, base, json_string_value(f), "params.scenario", e);
  }
  const json_t* spec = json_object_get(te, "spec");
  if (!rc && json_is_string(spec)) {
    // a spec without a kind is a file's path, relative to the working folder: not served
    if (!strchr(json_string_value(spec), ':'))
      rc = tv_serve_fail(e, 400, "params.scenario",
                         "params.scenario: terrain spec '%.64s' names a file; "
                         "give it as terrain.file (relative to the scenario)",
                         json_string_value(spec));
    else if (!sj->terrain_spec)
      rc = tv_serve_fail(e, 501, "params.scenario",
                         "params.scenario: terrain spec '%.64s': this server "
                         "makes no terrains from specs (run it as terravol serve)",
                         json_string_value(spec));
  }
  json_decref(sc);
  if (rc) {
    free(sj);
    return -1;
  }
  *out = sj;
  return 0;
}

/* the scenario's terrain section (files made absolute by tv_sim_load), as `terravol sim`
 * builds it: a spec, a terrain file, or a mesh/cloud/DEM gridded at `cell` */
static tvTerrain* build_terrain(const SimJob* sj, const char* text, tvError* err) {
  json_t* o = json_loads(text, 0, NULL);
  tvTerrain* t = NULL;
  const char* spec = json_string_value(json_object_get(o, "spec"));
  const char* file = json_string_value(json_object_get(o, "file"));
  const char* mesh = json_string_value(json_object_get(o, "mesh"));
  // the files are checked again here: they may have changed since the submission
  tvServeError e;
  const char* path = file ? file : mesh;
  if (path && inside(sj->root, "/", path, "terrain", &e)) {
    tv_error_set(err, TV_ERR_INVALID, "%s", e.msg);
  } else if (spec) {
    if (!strchr(spec, ':') || !sj->terrain_spec)
      tv_error_set(err, TV_ERR_UNSUPPORTED, "terrain spec '%s': not served", spec);
    else
      t = sj->terrain_spec(spec, err);
  } else if (file) {
    t = tv_terrain_load(file, 0, err);
  } else if (mesh) {
    tvImportOptions io = tv_terrain_import_options_default();
    const json_t* cell = json_object_get(o, "cell");
    const json_t* crop = json_object_get(o, "crop");
    const json_t* fill = json_object_get(o, "fill");
    if (!json_is_number(cell) || !(json_number_value(cell) > 0)) {
      tv_error_set(err, TV_ERR_INVALID, "terrain.cell: expected a cell size > 0 in m for the mesh");
    } else {
      io.cell = json_number_value(cell);
      if (json_is_array(crop) && json_array_size(crop) == 4) {
        for (int k = 0; k < 4; k++) io.crop[k] = json_number_value(json_array_get(crop, (size_t)k));
        io.has_crop = 1;
      }
      io.fill_max = json_is_number(fill) ? json_number_value(fill) : 4 * io.cell;
      io.origin_mode = TV_ORIGIN_ZERO;
      io.threads = sj->threads;
      const char* paths[1] = {mesh};
      t = tv_terrain_import(paths, 1, &io, NULL, err);
    }
  } else {
    tv_error_set(err, TV_ERR_INVALID, "terrain: expected \"spec\", \"file\" or \"mesh\"");
  }
  json_decref(o);
  return t;
}

typedef struct Run {
  tvServeJob* job;
  FILE* csv;
  int nw, drive;
  long rows;
  int cancelled;
} Run;

static int on_record(void* user, const tvSimRecord* r) {
  Run* run = user;
  // a cancelled job stops the integration at its next output sample
  if (tv_serve_job_cancelled(run->job)) {
    run->cancelled = 1;
    return -1;
  }
  FILE* f = run->csv;
  fprintf(f, "%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g",
          r->t, r->pos[0], r->pos[1], r->pos[2], r->rpy[0], r->rpy[1], r->rpy[2], r->vel[0],
          r->vel[1], r->vel[2], r->omega[0], r->omega[1], r->omega[2], r->com[2]);
  for (int w = 0; w < run->nw; w++)
    fprintf(f, ",%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g",
            r->wheel[w].force[0], r->wheel[w].force[1], r->wheel[w].force[2], r->wheel[w].moment[0],
            r->wheel[w].moment[1], r->wheel[w].moment[2], r->wheel[w].sinkage, r->wheel[w].slip,
            r->wheel[w].slip_angle, r->wheel[w].deflection, r->wheel[w].torque);
  if (run->drive) {
    fprintf(f, ",%.17g,%.17g,%.17g,%.17g", r->soc, r->battery_voltage, r->battery_current,
            r->battery_energy);
    for (int w = 0; w < run->nw; w++) fprintf(f, ",%.17g", r->wheel[w].motor_current);
  }
  fputc('\n', f);
  run->rows++;
  return ferror(f) ? -1 : 0;
}

static void on_progress(void* user, double t, double duration, double wall) {
  Run* run = user;
  char note[96];
  snprintf(note, sizeof note, "t = %.3f of %.3f s simulated, %.1f s wall", t, duration, wall);
  tv_serve_job_progress(run->job, t, duration, note);
}

static json_t* summary_json(const char* label, const tvSimSummary* s, double mass,
                            const char* status, const char* message, long rows) {
  json_t* o = tv_sim_summary_json(s);
  json_object_set_new(o, "label", tv_serve_string(label));
  json_object_set_new(o, "status", json_string(status));
  if (message) json_object_set_new(o, "message", tv_serve_string(message));
  json_object_set_new(o, "mass", tv_serve_real(mass));
  json_object_set_new(o, "rows", json_integer(rows));
  return o;
}

static int sim_run(tvServeJob* job, void* p, tvError* err) {
  SimJob* sj = p;
  tvSimSpec spec;
  tvModel* model = NULL;
  char label[64];
  char* terrain_json = malloc(65536);
  if (!terrain_json) return tv_error_set(err, TV_ERR_NOMEM, "sim: out of memory");
  tv_serve_job_progress(job, 0, 1, "loading the scenario");
  int rc = tv_sim_load(sj->path, sj->variant, &spec, &model, label, sizeof label, terrain_json,
                       65536, err);
  tvTerrain* t = rc == TV_OK ? build_terrain(sj, terrain_json, err) : NULL;
  free(terrain_json);
  if (!t) {
    tv_model_destroy(model);
    if (rc == TV_OK) tv_sim_spec_release(&spec);
    return rc != TV_OK ? rc : err->code;
  }
  spec.threads = sj->threads;
  if (sj->duration > 0) spec.duration = sj->duration;
  spec.progress = on_progress;
  // a start given above the ground: over the highest ground within reach (as terravol sim)
  if (spec.start_above > 0) {
    const tvGrid* g = tv_terrain_grid(t);
    double r = spec.start_reach > 0 ? spec.start_reach : 1.5;
    double top = tv_terrain_max_over(t, (int32_t)floor((spec.start_pos[0] - r - g->x0) / g->cell),
                                     (int32_t)floor((spec.start_pos[1] - r - g->y0) / g->cell),
                                     (int32_t)floor((spec.start_pos[0] + r - g->x0) / g->cell),
                                     (int32_t)floor((spec.start_pos[1] + r - g->y0) / g->cell));
    if (!isfinite(top)) {
      tv_terrain_destroy(t);
      tv_model_destroy(model);
      tv_sim_spec_release(&spec);
      return tv_error_set(err, TV_ERR_INVALID, "start (%g, %g): no ground within %g m",
                          spec.start_pos[0], spec.start_pos[1], r);
    }
    spec.start_pos[2] = top + spec.start_above;
  }
  Run run = {job, NULL, tv_model_wheel_count(model), spec.drivetrain != NULL, 0, 0};
  run.csv = tv_serve_job_file_begin(job, "timeseries.csv", err);
  if (!run.csv) {
    tv_terrain_destroy(t);
    tv_model_destroy(model);
    tv_sim_spec_release(&spec);
    return err->code;
  }
  fprintf(run.csv,
          "t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad,vx_mps,vy_mps,vz_mps,wx_rps,wy_rps,wz_rps,"
          "com_z_m");
  for (int w = 0; w < run.nw; w++) {
    const char* nm = tv_model_wheel_name(model, w);
    fprintf(run.csv,
            ",%s_Fx_N,%s_Fy_N,%s_Fz_N,%s_Mx_Nm,%s_My_Nm,%s_Mz_Nm,%s_sinkage_m,%s_slip,"
            "%s_slip_angle_rad,%s_tyre_deflection_m,%s_drive_torque_Nm",
            nm, nm, nm, nm, nm, nm, nm, nm, nm, nm, nm);
  }
  if (run.drive) {
    fprintf(run.csv, ",soc,battery_V,battery_A,battery_energy_J");
    for (int w = 0; w < run.nw; w++)
      fprintf(run.csv, ",%s_motor_current_A", tv_model_wheel_name(model, w));
  }
  fputc('\n', run.csv);
  tvSimSummary sum;
  memset(&sum, 0, sizeof sum);
  tvError e;
  tv_error_clear(&e);
  rc = tv_sim_run(&spec, model, t, on_record, &run, &sum, &e);
  double mass = tv_model_mass(model);
  tv_model_destroy(model);
  // the drivetrain tv_sim_load made
  tv_sim_spec_release(&spec);
  if (run.cancelled) {
    // nothing of a cancelled run is kept half-done: its files go
    tv_terrain_destroy(t);
    return TV_OK;
  }
  // a failed run keeps the rows it reached: a whole file of whole rows, and says so
  int frc = tv_serve_job_file_commit(job, run.csv, err);
  json_t* s = summary_json(label, &sum, mass, rc == TV_OK ? "ok" : "failed",
                           rc == TV_OK ? NULL : e.msg, run.rows);
  if (frc == TV_OK) {
    FILE* f = tv_serve_job_file_begin(job, "summary.json", err);
    char* text = json_dumps(s, JSON_INDENT(1) | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(17));
    if (f && text) {
      fputs(text, f);
      fputc('\n', f);
    }
    free(text);
    frc = f ? tv_serve_job_file_commit(job, f, err) : err->code;
  }
  // the deformed terrain; tv_terrain_save writes a temporary file and renames it
  char path[PATH_MAX + 128];
  if (frc == TV_OK &&
      (frc = tv_serve_job_file_path(job, "terrain.tvt", path, sizeof path, err)) == TV_OK &&
      (frc = tv_terrain_save(t, path, err)) == TV_OK)
    tv_serve_job_file_add(job, "terrain.tvt");
  tv_terrain_destroy(t);
  tv_serve_job_summary(job, s);
  if (rc != TV_OK) {
    *err = e;
    return rc;
  }
  if (frc == TV_OK) tv_serve_job_progress(job, sum.sim_time, sum.sim_time, "done");
  return frc;
}

const tvServeJobKind tv_serve_job_sim = {
    "sim",
    "a terravol sim scenario from the data folder: timeseries.csv, summary.json, terrain.tvt",
    sim_prepare, sim_run, sim_release};
