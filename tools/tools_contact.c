/* tools_contact.c: `terravol contact`: the volume metrics of one wheel pose. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tools_cmds.h"
#include "tools_spec.h"

static void usage(FILE* f) {
  fprintf(
      f,
      "usage: terravol contact --wheel SPEC --terrain SPEC --pose x,y,z[,roll,pitch,yaw]\n"
      "                        [--cell H] [--n EXP] [--threads N] [--method slice|rays]\n"
      "                        [--rays K] [--columns FILE.csv] [--json]\n"
      "  wheel:   cylinder:radius=R,width=B | torus:outer=R,tube=r |\n"
      "           mesh:file=PATH[,mode=envelope|solid][,scale=S][,axle=x|y|z]\n"
      "  terrain: flat:z=Z,size=WxH,cell=C | plane:z=Z,sx=DZDX,sy=DZDY,size=..,cell=.. |\n"
      "           rough:rms=..,wavelength=..,octaves=..,persistence=..,seed=..,size=..,cell=.. |\n"
      "           FILE.tvt (a terrain file from terravol import)\n"
      "  angles in radians, or with a deg suffix (5deg); lengths in m\n");
}

static int write_columns(const char* path, const tvTerrain* t, const tvContactScratch* s,
                         tvError* err) {
  char tmp[4096];
  FILE* f = tv_file_begin(path, tmp, sizeof tmp, err);
  if (!f) return err->code;
  const tvGrid* g = tv_terrain_grid(t);
  size_t n;
  const tvContactColumn* c = tv_contact_columns(s, &n);
  fprintf(f, "i,j,x_m,y_m,depth_m,z_low_m,area_m2\n");
  for (size_t k = 0; k < n; k++)
    fprintf(f, "%d,%d,%.9g,%.9g,%.9g,%.9g,%.9g\n", c[k].i, c[k].j, g->x0 + (c[k].i + 0.5) * g->cell,
            g->y0 + (c[k].j + 0.5) * g->cell, (double)c[k].depth, (double)c[k].z_low,
            (double)c[k].area);
  return tv_file_commit(f, tmp, path, err);
}

int tv_cmd_contact(int argc, char** argv) {
  const char *wspec = NULL, *tspec = NULL, *pspec = NULL, *cols = NULL;
  double cell = 0.0, n = 0.0;
  long threads = 1, rays = 1;
  int as_json = 0;
  tvContactOptions o = tv_contact_options_default();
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
    } else if (!v) {
      fprintf(stderr, "terravol contact: option '%s' needs a value (or is unknown)\n", a);
      usage(stderr);
      return 2;
    } else if (strcmp(a, "--wheel") == 0)
      wspec = v;
    else if (strcmp(a, "--terrain") == 0)
      tspec = v;
    else if (strcmp(a, "--pose") == 0)
      pspec = v;
    else if (strcmp(a, "--columns") == 0)
      cols = v;
    else if (strcmp(a, "--cell") == 0)
      rc = tv_parse_number(v, "--cell", 0, &cell, &err);
    else if (strcmp(a, "--n") == 0)
      rc = tv_parse_number(v, "--n", 0, &n, &err);
    else if (strcmp(a, "--threads") == 0)
      rc = tv_parse_int(v, "--threads", 1, 256, &threads, &err);
    else if (strcmp(a, "--rays") == 0)
      rc = tv_parse_int(v, "--rays", 1, 16, &rays, &err);
    else if (strcmp(a, "--method") == 0) {
      if (strcmp(v, "slice") == 0)
        o.method = TV_METHOD_SLICE;
      else if (strcmp(v, "rays") == 0)
        o.method = TV_METHOD_RAYS;
      else
        rc = tv_error_set(&err, TV_ERR_INVALID, "--method: '%s', expected slice or rays", v);
    } else {
      fprintf(stderr, "terravol contact: unknown option '%s'\n", a);
      usage(stderr);
      return 2;
    }
    if (rc) return tv_fail("contact", &err);
    k++;
  }
  if (!wspec || !tspec || !pspec) {
    fprintf(stderr, "terravol contact: --wheel, --terrain and --pose are required\n");
    usage(stderr);
    return 2;
  }
  if (cell < 0 || (argc > 0 && cell == 0 && 0)) return 2;
  if (n < 0 || n > 4) {
    tv_error_set(&err, TV_ERR_INVALID, "--n: %g, expected 0 < n <= 4", n);
    return tv_fail("contact", &err);
  }
  tvPose pose;
  if (tv_spec_pose(pspec, &pose, &err)) return tv_fail("contact", &err);
  tvWheel* w = tv_spec_wheel(wspec, &err);
  if (!w) return tv_fail("contact", &err);
  tvTerrain* t = tv_spec_terrain(tspec, cell, &err);
  if (!t) {
    tv_wheel_destroy(w);
    return tv_fail("contact", &err);
  }
  o.exponent = n;
  o.threads = (int)threads;
  o.rays_per_cell = (int)rays;
  o.want_columns = cols != NULL;
  tvContactScratch* s = tv_contact_scratch_create();
  tvVolumeMetrics m;
  int rc = s ? tv_contact_query(t, w, &pose, &o, s, &m, &err) : TV_ERR_NOMEM;
  if (rc == TV_OK && cols) rc = write_columns(cols, t, s, &err);
  if (rc != TV_OK) {
    tv_contact_scratch_destroy(s);
    tv_terrain_destroy(t);
    tv_wheel_destroy(w);
    return tv_fail("contact", &err);
  }
  if (as_json) {
    json_t* j = json_object();
    json_object_set_new(j, "volume", json_real(m.volume));
    json_object_set_new(j, "centroid", tv_json_vec(m.centroid, 3));
    json_object_set_new(j, "inertia", tv_json_vec(m.inertia, 9));
    json_object_set_new(j, "area", json_real(m.area));
    json_object_set_new(j, "normal", tv_json_vec(m.normal, 3));
    json_object_set_new(j, "max_depth", json_real(m.max_depth));
    json_object_set_new(j, "exponent", json_real(m.exponent));
    json_object_set_new(j, "hypervolume", json_real(m.hypervolume));
    json_object_set_new(j, "hyper_centroid", tv_json_vec(m.hyper_centroid, 3));
    json_object_set_new(j, "columns_visited", json_integer(m.columns_visited));
    json_object_set_new(j, "columns_in_contact", json_integer(m.columns_in_contact));
    json_object_set_new(j, "columns_nodata", json_integer(m.columns_nodata));
    tv_json_print(j);
    json_decref(j);
  } else {
    printf("volume          %.9e m^3\n", m.volume);
    printf("centroid        %.6f %.6f %.6f m\n", m.centroid[0], m.centroid[1], m.centroid[2]);
    printf(
        "inertia         %.6e %.6e %.6e\n                %.6e %.6e %.6e\n"
        "                %.6e %.6e %.6e m^5\n",
        m.inertia[0], m.inertia[1], m.inertia[2], m.inertia[3], m.inertia[4], m.inertia[5],
        m.inertia[6], m.inertia[7], m.inertia[8]);
    printf("area            %.6e m^2\n", m.area);
    printf("normal          %.6f %.6f %.6f\n", m.normal[0], m.normal[1], m.normal[2]);
    printf("max depth       %.6f m\n", m.max_depth);
    if (m.exponent > 0)
      printf("hypervolume     %.9e m^%g  at %.6f %.6f %.6f m\n", m.hypervolume, m.exponent + 2,
             m.hyper_centroid[0], m.hyper_centroid[1], m.hyper_centroid[2]);
    printf("columns         %lld visited, %lld in contact, %lld no-data\n",
           (long long)m.columns_visited, (long long)m.columns_in_contact,
           (long long)m.columns_nodata);
  }
  tv_contact_scratch_destroy(s);
  tv_terrain_destroy(t);
  tv_wheel_destroy(w);
  return 0;
}
