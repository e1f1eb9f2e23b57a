/* tools_wheel.c: `terravol wheel`: the single-wheel test bed over a sweep of slip ratios. */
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

static void usage(FILE* f) {
  fprintf(f,
          "usage: terravol wheel --wheel SPEC --load N --soil NAME|FILE.json --slip LIST\n"
          "                      [--cell H] [--model volumetric|hypervolume|distributed]\n"
          "                      [--speed V] [--length L] [--passes K] [--bulldozing]\n"
          "                      [--tyre kT[,cT]] [--step F] [--out DIR] [--threads N] [--json]\n"
          "  --slip: comma-separated slip ratios in [-1, 1) (negative: braking) and/or 'static'\n"
          "  soils: %s",
          "");
  for (const char* const* n = tv_soil_names(); *n; n++) fprintf(f, "%s%s", *n, n[1] ? ", " : "\n");
  fprintf(
      f, "  outputs in DIR (default wheel_out): wheel.csv, wheel.json, wheel.png, footprint.csv\n");
}

static int load_soil(const char* arg, tvSoilParams* s, tvError* err) {
  size_t n = strlen(arg);
  if (n > 5 && strcmp(arg + n - 5, ".json") == 0) {
    FILE* f = fopen(arg, "rb");
    if (!f) return tv_error_set(err, TV_ERR_IO, "%s: cannot open: %s", arg, strerror(errno));
    char buf[8192];
    size_t k = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[k] = 0;
    return tv_soil_from_json_text(buf, arg, s, err);
  }
  int rc = tv_soil_named(arg, s, err);
  return rc == TV_OK ? tv_soil_check(s, err) : rc;
}

/* one bar on stderr when it is a terminal */
static void progress(int done, int total, const char* what) {
  if (!isatty(2)) return;
  int w = 30, f = total ? done * w / total : w;
  fprintf(stderr, "\r[%.*s%*s] %d/%d %s   ", f, "##############################", w - f, "", done,
          total, what);
  if (done == total) fputc('\n', stderr);
}

static int write_footprint(const char* path, const tvTerrain* t, tvError* err) {
  char tmp[4096];
  FILE* f = tv_file_begin(path, tmp, sizeof tmp, err);
  if (!f) return err->code;
  const tvGrid* g = tv_terrain_grid(t);
  const float* h = tv_terrain_heights_const(t);
  tvSoilState st;
  tv_soil_state(t, &st);
  fprintf(f, "i,j,x_m,y_m,height_m,plastic_sinkage_m,yield_pressure_pa\n");
  for (int32_t j = 0; j < g->ny; j++)
    for (int32_t i = 0; i < g->nx; i++) {
      size_t k = (size_t)j * (size_t)g->nx + (size_t)i;
      if (h[k] == 0.0f && (!st.plastic || st.plastic[k] == 0.0f)) continue;
      fprintf(f, "%d,%d,%.6f,%.6f,%.7g,%.7g,%.7g\n", i, j, g->x0 + (i + 0.5) * g->cell,
              g->y0 + (j + 0.5) * g->cell, (double)h[k], st.plastic ? (double)st.plastic[k] : 0.0,
              st.yield ? (double)st.yield[k] : 0.0);
    }
  return tv_file_commit(f, tmp, path, err);
}

int tv_cmd_wheel(int argc, char** argv) {
  const char *wspec = NULL, *soil = NULL, *slips = NULL, *outdir = "wheel_out";
  tvRigSpec spec = tv_rig_spec_default();
  int as_json = 0;
  long passes = 1, threads = 1;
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
    } else if (strcmp(a, "--bulldozing") == 0) {
      spec.bulldozing = 1;
      continue;
    } else if (!v) {
      fprintf(stderr, "terravol wheel: option '%s' needs a value (or is unknown)\n", a);
      return 2;
    } else if (strcmp(a, "--wheel") == 0)
      wspec = v;
    else if (strcmp(a, "--soil") == 0)
      soil = v;
    else if (strcmp(a, "--slip") == 0)
      slips = v;
    else if (strcmp(a, "--out") == 0)
      outdir = v;
    else if (strcmp(a, "--load") == 0)
      rc = tv_parse_number(v, "--load", 0, &spec.load, &err);
    else if (strcmp(a, "--cell") == 0)
      rc = tv_parse_number(v, "--cell", 0, &spec.cell, &err);
    else if (strcmp(a, "--speed") == 0)
      rc = tv_parse_number(v, "--speed", 0, &spec.speed, &err);
    else if (strcmp(a, "--length") == 0)
      rc = tv_parse_number(v, "--length", 0, &spec.length, &err);
    else if (strcmp(a, "--step") == 0)
      rc = tv_parse_number(v, "--step", 0, &spec.step, &err);
    else if (strcmp(a, "--passes") == 0)
      rc = tv_parse_int(v, "--passes", 1, 8, &passes, &err);
    else if (strcmp(a, "--threads") == 0)
      rc = tv_parse_int(v, "--threads", 1, 256, &threads, &err);
    else if (strcmp(a, "--tyre") == 0) {
      double kc[2] = {0, 0};
      rc = tv_parse_list(v, "--tyre", 0, kc, 1, 2, &err) < 0;
      spec.kT = kc[0];
      spec.cT = kc[1];
    } else if (strcmp(a, "--model") == 0) {
      int m = tv_force_model_parse(v);
      if (m < 0)
        rc = tv_error_set(&err, TV_ERR_INVALID,
                          "--model: '%s', expected volumetric, hypervolume or distributed", v);
      else
        spec.force.model = (tvForceModel)m;
    } else {
      fprintf(stderr, "terravol wheel: unknown option '%s'\n", a);
      usage(stderr);
      return 2;
    }
    if (rc) return tv_fail("wheel", &err);
    k++;
  }
  if (!wspec || !soil || !slips) {
    fprintf(stderr, "terravol wheel: --wheel, --soil and --slip are required\n");
    usage(stderr);
    return 2;
  }
  spec.passes = (int)passes;
  spec.threads = (int)threads;
  if (load_soil(soil, &spec.soil, &err)) return tv_fail("wheel", &err);
  // the sweep: numbers and the word static
  double slip[64];
  int is_static[64], n = 0;
  char buf[1024];
  snprintf(buf, sizeof buf, "%s", slips);
  char* save = NULL;
  for (char* tok = strtok_r(buf, ",", &save); tok; tok = strtok_r(NULL, ",", &save)) {
    if (n >= 64) {
      tv_error_set(&err, TV_ERR_INVALID, "--slip: more than 64 values");
      return tv_fail("wheel", &err);
    }
    is_static[n] = strcmp(tok, "static") == 0;
    slip[n] = 0;
    if (!is_static[n] && tv_parse_number(tok, "--slip", 0, &slip[n], &err))
      return tv_fail("wheel", &err);
    if (!is_static[n] && !(slip[n] >= -1 && slip[n] < 1)) {
      tv_error_set(&err, TV_ERR_INVALID, "--slip: %g, expected -1 <= slip < 1 (or 'static')",
                   slip[n]);
      return tv_fail("wheel", &err);
    }
    n++;
  }
  tvWheel* w = tv_spec_wheel(wspec, &err);
  if (!w) return tv_fail("wheel", &err);
  spec.wheel = w;
  if (mkdir(outdir, 0777) != 0 && errno != EEXIST) {
    tv_error_set(&err, TV_ERR_IO, "%s: cannot create the output folder: %s", outdir,
                 strerror(errno));
    tv_wheel_destroy(w);
    return tv_fail("wheel", &err);
  }
  tvRigResult res[64];
  tvTerrain* last = NULL;
  for (int k = 0; k < n; k++) {
    progress(k, n, "slip points");
    spec.slip = slip[k];
    spec.is_static = is_static[k];
    tvTerrain* bin = NULL;
    if (tv_rig_run(&spec, &res[k], &bin, &err) != TV_OK) {
      tv_terrain_destroy(last);
      tv_wheel_destroy(w);
      return tv_fail("wheel", &err);
    }
    tv_terrain_destroy(last);
    last = bin;
  }
  progress(n, n, "slip points");
  // closed forms for this wheel and soil, where they apply (a rigid wheel of the tyre's size)
  double D = 2.0 * tv_wheel_radius(w), b = tv_wheel_width(w);
  double z_ref = tv_ref_rigid_sinkage(&spec.soil, spec.load, D, b);
  double rc_ref = tv_ref_compaction_resistance(&spec.soil, z_ref, b);
  // outputs
  char path[4096];
  snprintf(path, sizeof path, "%s/wheel.csv", outdir);
  char tmp[4200];
  FILE* f = tv_file_begin(path, tmp, sizeof tmp, &err);
  int rc = f ? TV_OK : err.code;
  if (f) {
    fprintf(
        f,
        "slip,static,sinkage_m,drawbar_pull_n,torque_nm,fz_n,compaction_resistance_n,traction_n,"
        "hub_drop_m,rut_depth_m,energy_in_j,plastic_work_j,shear_work_j,removed_m3,compacted_m3,"
        "deposited_m3,steps\n");
    for (int k = 0; k < n; k++)
      fprintf(f,
              "%.6g,%d,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%d\n",
              res[k].slip, is_static[k], res[k].sinkage, res[k].drawbar_pull, res[k].torque,
              res[k].fz, res[k].compaction, res[k].traction, res[k].hub_drop,
              res[k].pass[res[k].passes - 1].rut_depth, res[k].energy_in, res[k].soil.plastic_work,
              res[k].soil.shear_work, res[k].soil.removed, res[k].soil.compacted,
              res[k].soil.deposited, res[k].steps);
    rc = tv_file_commit(f, tmp, path, &err);
  }
  json_t* o = json_object();
  json_object_set_new(o, "wheel", json_string(wspec));
  json_object_set_new(o, "soil", json_string(spec.soil.name));
  json_object_set_new(o, "model", json_string(tv_force_model_name(spec.force.model)));
  json_object_set_new(o, "load", json_real(spec.load));
  json_object_set_new(o, "cell", json_real(spec.cell));
  json_object_set_new(o, "closed_form_sinkage", json_real(z_ref));
  json_object_set_new(o, "closed_form_compaction_resistance", json_real(rc_ref));
  json_t* list = json_array();
  for (int k = 0; k < n; k++)
    json_array_append_new(list, tv_rig_result_json(&res[k], is_static[k]));
  json_object_set_new(o, "results", list);
  if (rc == TV_OK) {
    snprintf(path, sizeof path, "%s/wheel.json", outdir);
    f = tv_file_begin(path, tmp, sizeof tmp, &err);
    if (!f)
      rc = err.code;
    else {
      char* s = json_dumps(o, JSON_INDENT(1) | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(12));
      fputs(s, f);
      fputc('\n', f);
      free(s);
      rc = tv_file_commit(f, tmp, path, &err);
    }
  }
  if (rc == TV_OK && last) {
    snprintf(path, sizeof path, "%s/footprint.csv", outdir);
    rc = write_footprint(path, last, &err);
  }
  // the plot: drawbar pull and sinkage against slip (rolling points only)
  if (rc == TV_OK) {
    double xs[64], dp[64], zk[64];
    int m = 0;
    for (int k = 0; k < n; k++)
      if (!is_static[k]) {
        xs[m] = res[k].slip;
        dp[m] = res[k].drawbar_pull;
        zk[m] = 1000.0 * res[k].sinkage;
        m++;
      }
    if (m > 0) {
      tvPlotSeries s1 = {xs, dp, m, "drawbar pull", 2}, s2 = {xs, zk, m, "sinkage", 3};
      char t1[256];
      snprintf(t1, sizeof t1, "%s on %s, %.0f N", tv_force_model_name(spec.force.model),
               spec.soil.name, spec.load);
      tvPlotPanel pn[2] = {{t1, "slip ratio", "drawbar pull (N)", &s1, 1},
                           {"", "slip ratio", "sinkage (mm)", &s2, 1}};
      snprintf(path, sizeof path, "%s/wheel.png", outdir);
      rc = tv_plot_png(path, 900, 900, pn, 2, &err);
    }
  }
  tv_terrain_destroy(last);
  tv_wheel_destroy(w);
  if (rc != TV_OK) {
    json_decref(o);
    return tv_fail("wheel", &err);
  }
  if (as_json)
    tv_json_print(o);
  else {
    printf(
        "%s, %s soil, %g N, %g m cells; closed form (rigid, rolling): sinkage %.3f mm, compaction "
        "resistance %.3f N\n",
        tv_force_model_name(spec.force.model), spec.soil.name, spec.load, spec.cell, 1000 * z_ref,
        rc_ref);
    printf("%8s %11s %12s %11s %10s %12s\n", "slip", "sinkage_mm", "drawbar_N", "torque_Nm", "fz_N",
           "compaction_N");
    for (int k = 0; k < n; k++) {
      char sl[16];
      if (is_static[k])
        snprintf(sl, sizeof sl, "static");
      else
        snprintf(sl, sizeof sl, "%.3f", res[k].slip);
      printf("%8s %11.3f %12.3f %11.4f %10.2f %12.3f\n", sl, 1000 * res[k].sinkage,
             res[k].drawbar_pull, res[k].torque, res[k].fz, res[k].compaction);
    }
    printf("outputs in %s/\n", outdir);
  }
  json_decref(o);
  return 0;
}
