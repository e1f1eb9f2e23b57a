/* serve_job_wheel.c: the job kind "wheel": the single-wheel test rig (tv_rig_run, as
 * `terravol wheel` does) over a list of slip ratios, one slip per unit of progress, leaving
 * wheel.csv and summary.json. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "serve_internal.h"
#include "tv_vehicle.h"

#define MAX_SLIPS 32

typedef struct WheelJob {
  tvServeEntry* wheel; /* a reference, held while the job lives */
  tvRigSpec spec;
  int n;
  double slip[MAX_SLIPS];
  int is_static[MAX_SLIPS];
} WheelJob;

static void wheel_release(tvServer* s, void* p) {
  WheelJob* wj = p;
  if (!wj) return;
  tv_serve_store_put(&s->store, wj->wheel);
  free(wj);
}

static int wheel_prepare(tvServer* s, const json_t* p, void** out, tvServeError* e) {
  static const char* const known[] = {"wheel",      "soil",   "model", "load",   "slips",
                                      "speed",      "length", "cell",  "passes", "step",
                                      "bulldozing", "tyre",   NULL};
  const char *wid, *model;
  if (tv_serve_keys(p, "params", known, e) ||
      tv_serve_str(p, "params", "wheel", 1, NULL, TV_SERVE_ID_MAX, &wid, e) ||
      tv_serve_str(p, "params", "model", 0, "hypervolume", 32, &model, e))
    return -1;
  WheelJob* wj = calloc(1, sizeof *wj);
  if (!wj) return tv_serve_fail(e, 507, NULL, "out of memory");
  tvRigSpec* r = &wj->spec;
  *r = tv_rig_spec_default();
  int64_t passes;
  int bull;
  tvSoilTable tab;
  if (tv_serve_num(p, "params", "load", 0, r->load, 1e-3, 1e7, &r->load, e) ||
      tv_serve_num(p, "params", "speed", 0, r->speed, 1e-4, 100, &r->speed, e) ||
      tv_serve_num(p, "params", "length", 0, r->length, 1e-3, 10, &r->length, e) ||
      tv_serve_num(p, "params", "cell", 0, r->cell, 1e-3, 0.1, &r->cell, e) ||
      tv_serve_num(p, "params", "step", 0, r->step, 0.05, 1, &r->step, e) ||
      tv_serve_int(p, "params", "passes", 0, r->passes, 1, 8, &passes, e) ||
      tv_serve_bool(p, "params", "bulldozing", 0, &bull, e) ||
      tv_serve_soil_table(json_object_get(p, "soil"), "params.soil", &tab, e)) {
    free(wj);
    return -1;
  }
  if (tab.count != 1) {
    free(wj);
    return tv_serve_fail(e, 400, "params.soil", "params.soil: the rig's bin holds one soil, got %d",
                         tab.count);
  }
  r->soil = tab.soil[0];
  r->passes = (int)passes;
  r->bulldozing = bull;
  if (json_object_get(p, "tyre")) {
    double kc[2];
    if (tv_serve_vec(p, "params", "tyre", 1, 2, NULL, 0, 1e9, kc, e)) {
      free(wj);
      return -1;
    }
    r->kT = kc[0];
    r->cT = kc[1];
  }
  int m = tv_force_model_parse(model);
  if (m < 0) {
    free(wj);
    return tv_serve_fail(e, 400, "params.model",
                         "params.model: '%.32s', expected volumetric, "
                         "hypervolume or distributed",
                         model);
  }
  r->force.model = (tvForceModel)m;
  const json_t* sl = json_object_get(p, "slips");
  if (!sl || !json_is_array(sl) || json_array_size(sl) < 1 || json_array_size(sl) > MAX_SLIPS) {
    free(wj);
    return tv_serve_fail(e, 400, "params.slips",
                         "params.slips: expected an array of 1 to %d slip "
                         "ratios in [-1, 1) or \"static\"",
                         MAX_SLIPS);
  }
  for (size_t k = 0; k < json_array_size(sl); k++) {
    const json_t* v = json_array_get(sl, k);
    char f[TV_SERVE_PATH_MAX];
    tv_serve_path_index(f, sizeof f, "params.slips", k);
    if (json_is_string(v) && strcmp(json_string_value(v), "static") == 0) {
      wj->is_static[k] = 1;
    } else if (json_is_number(v) && json_number_value(v) >= -1 && json_number_value(v) < 1) {
      wj->slip[k] = json_number_value(v);
    } else {
      free(wj);
      return tv_serve_fail(e, 400, f, "%s: expected a slip ratio in [-1, 1) or \"static\"", f);
    }
  }
  wj->n = (int)json_array_size(sl);
  wj->wheel = tv_serve_store_get(&s->store, TV_SERVE_WHEEL, wid, "params.wheel", e);
  if (!wj->wheel) {
    free(wj);
    return -1;
  }
  r->wheel = wj->wheel->obj;
  *out = wj;
  return 0;
}

static int wheel_run(tvServeJob* job, void* p, tvError* err) {
  WheelJob* wj = p;
  tvRigResult res[MAX_SLIPS];
  int n = 0;
  for (int k = 0; k < wj->n; k++) {
    char note[64];
    snprintf(note, sizeof note, "slip %d of %d", k + 1, wj->n);
    if (tv_serve_job_progress(job, k, wj->n, note)) return TV_OK; /* cancelled */
    tvRigSpec spec = wj->spec;
    spec.slip = wj->slip[k];
    spec.is_static = wj->is_static[k];
    int rc = tv_rig_run(&spec, &res[k], NULL, err);
    if (rc != TV_OK) return rc;
    n++;
  }
  tv_serve_job_progress(job, n, wj->n, "writing outputs");
  const tvRigSpec* r = &wj->spec;
  double D = 2.0 * tv_wheel_radius(r->wheel), b = tv_wheel_width(r->wheel);
  double z_ref = tv_ref_rigid_sinkage(&r->soil, r->load, D, b);
  FILE* f = tv_serve_job_file_begin(job, "wheel.csv", err);
  if (!f) return err->code;
  fprintf(f,
          "slip,static,sinkage_m,drawbar_pull_n,torque_nm,fz_n,compaction_resistance_n,"
          "traction_n,hub_drop_m,steps\n");
  for (int k = 0; k < n; k++)
    fprintf(f, "%.17g,%d,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%d\n", res[k].slip,
            wj->is_static[k], res[k].sinkage, res[k].drawbar_pull, res[k].torque, res[k].fz,
            res[k].compaction, res[k].traction, res[k].hub_drop, res[k].steps);
  int rc = tv_serve_job_file_commit(job, f, err);
  if (rc != TV_OK) return rc;
  json_t* o = json_object();
  json_object_set_new(o, "soil", json_string(r->soil.name));
  json_object_set_new(o, "model", json_string(tv_force_model_name(r->force.model)));
  json_object_set_new(o, "load", json_real(r->load));
  json_object_set_new(o, "cell", json_real(r->cell));
  json_object_set_new(o, "closed_form_sinkage", tv_serve_real(z_ref));
  json_object_set_new(o, "closed_form_compaction_resistance",
                      tv_serve_real(tv_ref_compaction_resistance(&r->soil, z_ref, b)));
  json_t* list = json_array();
  for (int k = 0; k < n; k++)
    json_array_append_new(list, tv_rig_result_json(&res[k], wj->is_static[k]));
  json_object_set_new(o, "results", list);
  f = tv_serve_job_file_begin(job, "summary.json", err);
  if (!f) {
    json_decref(o);
    return err->code;
  }
  char* text = json_dumps(o, JSON_INDENT(1) | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(17));
  if (text) {
    fputs(text, f);
    fputc('\n', f);
    free(text);
  }
  rc = tv_serve_job_file_commit(job, f, err);
  tv_serve_job_summary(job, o);
  tv_serve_job_progress(job, n, wj->n, "done");
  return rc;
}

const tvServeJobKind tv_serve_job_wheel = {
    "wheel", "single-wheel test rig over slip ratios (terravol wheel): wheel.csv, summary.json",
    wheel_prepare, wheel_run, wheel_release};
