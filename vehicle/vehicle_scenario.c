/* vehicle_scenario.c: simulation scenarios in JSON: the vehicle (a file), its variants, the
 * soil, the force model, the integrator, drives and the path to follow. The terrain section is
 * handed back as text for the caller to build (terrain files and importers live in tools). */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "vehicle_internal.h"

static char* read_text(const char* path, tvError* err) {
  FILE* f = fopen(path, "rb");
  if (!f) {
    tv_error_set(err, TV_ERR_IO, "%s: cannot open: %s", path, strerror(errno));
    return NULL;
  }
  fseek(f, 0, SEEK_END);
  long n = ftell(f);
  fseek(f, 0, SEEK_SET);
  if (n < 0 || n > (64 << 20)) {
    fclose(f);
    tv_error_set(err, TV_ERR_FORMAT, "%s: %ld bytes, expected a JSON file under 64 MiB", path, n);
    return NULL;
  }
  char* buf = malloc((size_t)n + 1);
  if (!buf || fread(buf, 1, (size_t)n, f) != (size_t)n) {
    free(buf);
    fclose(f);
    tv_error_set(err, TV_ERR_IO, "%s: read failed", path);
    return NULL;
  }
  buf[n] = 0;
  fclose(f);
  return buf;
}

/* a path given in a scenario: absolute, or relative to the scenario's folder */
static void resolve(const char* base, const char* given, char* out, size_t n) {
  if (given[0] == '/')
    snprintf(out, n, "%s", given);
  else
    snprintf(out, n, "%s/%s", base, given);
}

static void dir_of(const char* path, char* out, size_t n) {
  const char* s = strrchr(path, '/');
  if (!s)
    snprintf(out, n, ".");
  else
    snprintf(out, n, "%.*s", (int)(s - path), path);
}

static int num(json_t* o, const char* key, double* out, const char* where, const char* sect,
               tvError* err) {
  json_t* v = json_object_get(o, key);
  if (!v) return 0;
  if (!json_is_number(v) || !isfinite(json_number_value(v)))
    return tv_error_set(err, TV_ERR_INVALID, "%s: %s.%s: expected a finite number", where, sect,
                        key);
  *out = json_number_value(v);
  return 0;
}

static int keys(json_t* o, const char* const* known, const char* where, const char* sect,
                tvError* err) {
  if (!json_is_object(o))
    return tv_error_set(err, TV_ERR_INVALID, "%s: %s: expected an object", where, sect);
  const char* key;
  json_t* val;
  json_object_foreach(o, key, val) {
    int ok = 0;
    for (int k = 0; known[k]; k++) ok |= strcmp(key, known[k]) == 0;
    if (!ok) return tv_error_set(err, TV_ERR_INVALID, "%s: %s.%s: unknown field", where, sect, key);
  }
  return 0;
}

static int soil_of(json_t* v, const char* where, const char* field, tvSoilParams* out,
                   tvError* err) {
  if (json_is_string(v)) {
    tvError e;
    if (tv_soil_named(json_string_value(v), out, &e) != TV_OK)
      return tv_error_set(err, TV_ERR_INVALID, "%s: %s: %s", where, field, e.msg);
    return 0;
  }
  if (json_is_object(v)) {
    char* text = json_dumps(v, JSON_COMPACT);
    char w[256];
    snprintf(w, sizeof w, "%s: %s", where, field);
    tvError e;
    tv_error_clear(&e);
    int rc = tv_soil_from_json_text(text, w, out, &e);
    free(text);
    // name the file and the field whatever the soil check said
    if (rc)
      return tv_error_set(err, rc, "%s%s%s", strstr(e.msg, w) ? "" : w,
                          strstr(e.msg, w) ? "" : ": ", e.msg);
    return rc;
  }
  return tv_error_set(err, TV_ERR_INVALID, "%s: %s: expected a soil name or object", where, field);
}

int tv_sim_count_variants(const char* text) {
  json_t* root = json_loads(text, 0, NULL);
  int n = 1;
  json_t* v = root ? json_object_get(root, "variants") : NULL;
  if (json_is_array(v) && json_array_size(v) > 0) n = (int)json_array_size(v);
  json_decref(root);
  return n;
}

int tv_sim_load(const char* path, int variant, tvSimSpec* spec, tvModel** model, char* label,
                size_t label_len, char* terrain, size_t terrain_len, tvError* err) {
  *model = NULL;
  char* text = read_text(path, err);
  if (!text) return err ? err->code : TV_ERR_IO;
  json_error_t je;
  json_t* root = json_loads(text, 0, &je);
  free(text);
  if (!root) return tv_error_set(err, TV_ERR_FORMAT, "%s: line %d: %s", path, je.line, je.text);
  char base[4096];
  dir_of(path, base, sizeof base);
  const char* where = path;
  int rc = 0;
  *spec = tv_sim_spec_default();
  static const char* const known[] = {"name",       "notes",      "vehicle", "variants", "terrain",
                                      "soil",       "rock",       "force",   "gravity",  "start",
                                      "duration",   "integrator", "drives",  "path",     "output",
                                      "bulldozing", "drivetrain", NULL};
  if ((rc = keys(root, known, where, "scenario", err))) goto done;
  // the variant's overrides: its own vehicle, tyre stiffness scale, force model
  json_t* var = NULL;
  json_t* vars = json_object_get(root, "variants");
  if (vars) {
    if (!json_is_array(vars) || variant < 0 || variant >= (int)json_array_size(vars)) {
      rc = tv_error_set(err, TV_ERR_INVALID, "%s: variants: expected an array with variant %d",
                        where, variant);
      goto done;
    }
    var = json_array_get(vars, (size_t)variant);
    static const char* const vk[] = {"label", "vehicle", "tyre_scale", "force",
                                     "soil",  "terrain", "drivetrain", NULL};
    char sect[32];
    snprintf(sect, sizeof sect, "variants[%d]", variant);
    if ((rc = keys(var, vk, where, sect, err))) goto done;
  }
  json_t* lab = var ? json_object_get(var, "label") : json_object_get(root, "name");
  snprintf(label, label_len, "%s", json_is_string(lab) ? json_string_value(lab) : "run");
  json_t* veh = var && json_object_get(var, "vehicle") ? json_object_get(var, "vehicle")
                                                       : json_object_get(root, "vehicle");
  if (!json_is_string(veh)) {
    rc = tv_error_set(err, TV_ERR_INVALID, "%s: vehicle: expected the path of a vehicle JSON file",
                      where);
    goto done;
  }
  char vpath[8192];
  resolve(base, json_string_value(veh), vpath, sizeof vpath);
  char* vtext = read_text(vpath, err);
  if (!vtext) {
    rc = err ? err->code : TV_ERR_IO;
    goto done;
  }
  *model = tv_model_from_json(vtext, vpath, err);
  free(vtext);
  if (!*model) {
    rc = err ? err->code : TV_ERR_INVALID;
    goto done;
  }
  char vbase[8192];
  dir_of(vpath, vbase, sizeof vbase);
  if ((rc = tv_model_resolve_wheels(*model, vbase, err))) goto done;
  double scale = 1.0;
  if (var && (rc = num(var, "tyre_scale", &scale, where, "variant", err))) goto done;
  if (!(scale > 0)) {
    rc =
        tv_error_set(err, TV_ERR_INVALID, "%s: variant.tyre_scale: %g, expected > 0", where, scale);
    goto done;
  }
  tv_model_scale_tyres(*model, scale, scale);
  // soils: id 0 the soil, id TV_SOIL_ROCK (255) the rock
  spec->soils.count = 1;
  json_t* so = var && json_object_get(var, "soil") ? json_object_get(var, "soil")
                                                   : json_object_get(root, "soil");
  if (so) {
    if ((rc = soil_of(so, where, "soil", &spec->soils.soil[0], err))) goto done;
  } else {
    tv_soil_named("dry_sand", &spec->soils.soil[0], NULL);
  }
  json_t* rk = json_object_get(root, "rock");
  if (rk) {
    if ((rc = soil_of(rk, where, "rock", &spec->soils.rock, err))) goto done;
    spec->soils.has_rock = 1;
  }
  // force model
  json_t* fo = var && json_object_get(var, "force") ? json_object_get(var, "force")
                                                    : json_object_get(root, "force");
  if (fo) {
    static const char* const fk[] = {"model", "kv",     "cv",    "a_lat",
                                     "b_lat", "radius", "v_eps", NULL};
    if ((rc = keys(fo, fk, where, "force", err))) goto done;
    json_t* md = json_object_get(fo, "model");
    if (md) {
      int mm = json_is_string(md) ? tv_force_model_parse(json_string_value(md)) : -1;
      if (mm < 0) {
        rc = tv_error_set(err, TV_ERR_INVALID,
                          "%s: force.model: expected volumetric or hypervolume", where);
        goto done;
      }
      spec->force.model = (tvForceModel)mm;
    }
    if ((rc = num(fo, "kv", &spec->force.kv, where, "force", err)) ||
        (rc = num(fo, "cv", &spec->force.cv, where, "force", err)) ||
        (rc = num(fo, "a_lat", &spec->force.a_lat, where, "force", err)) ||
        (rc = num(fo, "b_lat", &spec->force.b_lat, where, "force", err)) ||
        (rc = num(fo, "radius", &spec->force.radius, where, "force", err)) ||
        (rc = num(fo, "v_eps", &spec->force.v_eps, where, "force", err)))
      goto done;
  }
  // gravity: a magnitude (down) or a vector
  json_t* gv = json_object_get(root, "gravity");
  if (gv) {
    double g[3] = {0, 0, 0};
    if (json_is_number(gv))
      g[2] = -json_number_value(gv);
    else if (json_is_array(gv) && json_array_size(gv) == 3)
      for (int k = 0; k < 3; k++) g[k] = json_number_value(json_array_get(gv, (size_t)k));
    else {
      rc = tv_error_set(err, TV_ERR_INVALID, "%s: gravity: expected m/s^2 (down) or [gx, gy, gz]",
                        where);
      goto done;
    }
    tv_model_set_gravity(*model, g);
  }
  if ((rc = num(root, "duration", &spec->duration, where, "scenario", err))) goto done;
  json_t* bz = json_object_get(root, "bulldozing");
  if (bz && !json_is_boolean(bz)) {
    rc = tv_error_set(err, TV_ERR_INVALID, "%s: bulldozing: expected true or false", where);
    goto done;
  }
  spec->bulldozing = bz && json_is_true(bz);
  json_t* st = json_object_get(root, "start");
  if (st) {
    static const char* const sk[] = {"position", "z", "above_ground", "reach", "yaw_deg",
                                     "speed",    NULL};
    if ((rc = keys(st, sk, where, "start", err))) goto done;
    json_t* p = json_object_get(st, "position");
    if (p) {
      if (!json_is_array(p) || json_array_size(p) < 2 || json_array_size(p) > 3) {
        rc = tv_error_set(err, TV_ERR_INVALID,
                          "%s: start.position: expected [x, y] or [x, y, z] in m", where);
        goto done;
      }
      for (size_t k = 0; k < json_array_size(p); k++)
        spec->start_pos[k] = json_number_value(json_array_get(p, k));
    }
    double yaw = 0;
    if ((rc = num(st, "z", &spec->start_pos[2], where, "start", err)) ||
        (rc = num(st, "yaw_deg", &yaw, where, "start", err)) ||
        (rc = num(st, "speed", &spec->start_speed, where, "start", err)) ||
        (rc = num(st, "above_ground", &spec->start_above, where, "start", err)) ||
        (rc = num(st, "reach", &spec->start_reach, where, "start", err)))
      goto done;
    if (spec->start_above < 0 || spec->start_reach < 0) {
      rc = tv_error_set(err, TV_ERR_INVALID,
                        "%s: start.above_ground %g m, start.reach %g m: expected >= 0", where,
                        spec->start_above, spec->start_reach);
      goto done;
    }
    spec->start_yaw = yaw * TV_PI / 180.0;
  }
  json_t* in = json_object_get(root, "integrator");
  if (in) {
    static const char* const ik[] = {"method",
                                     "rtol",
                                     "atol",
                                     "atol_rate",
                                     "max_step",
                                     "macro_step",
                                     "max_travel_cells",
                                     "max_solver_steps",
                                     "blend",
                                     NULL};
    if ((rc = keys(in, ik, where, "integrator", err))) goto done;
    json_t* me = json_object_get(in, "method");
    if (me) {
      const char* mn = json_is_string(me) ? json_string_value(me) : "";
      if (strcmp(mn, "bdf") && strcmp(mn, "adams") && strcmp(mn, "adams-functional")) {
        rc = tv_error_set(err, TV_ERR_INVALID,
                          "%s: integrator.method: expected bdf, adams or adams-functional", where);
        goto done;
      }
      spec->adams = strncmp(mn, "adams", 5) == 0;
      spec->fixed_point = strcmp(mn, "adams-functional") == 0;
    }
    if ((rc = num(in, "rtol", &spec->rtol, where, "integrator", err)) ||
        (rc = num(in, "atol", &spec->atol, where, "integrator", err)) ||
        (rc = num(in, "atol_rate", &spec->atol_rate, where, "integrator", err)) ||
        (rc = num(in, "max_step", &spec->max_step, where, "integrator", err)) ||
        (rc = num(in, "macro_step", &spec->macro_step, where, "integrator", err)) ||
        (rc = num(in, "max_travel_cells", &spec->max_travel, where, "integrator", err)))
      goto done;
    json_t* bl = json_object_get(in, "blend");
    if (bl && !json_is_boolean(bl)) {
      rc = tv_error_set(err, TV_ERR_INVALID, "%s: integrator.blend: expected true or false", where);
      goto done;
    }
    if (bl) spec->blend = json_is_true(bl);
    double mss = (double)spec->max_solver_steps;
    if ((rc = num(in, "max_solver_steps", &mss, where, "integrator", err))) goto done;
    if (!(mss >= 1 && mss <= 1e9) || mss != floor(mss)) {
      rc = tv_error_set(err, TV_ERR_INVALID,
                        "%s: integrator.max_solver_steps: %g, expected a whole number >= 1", where,
                        mss);
      goto done;
    }
    spec->max_solver_steps = (long)mss;
    if (spec->max_travel < 0) {
      rc = tv_error_set(err, TV_ERR_INVALID, "%s: integrator.max_travel_cells: %g, expected >= 0",
                        where, spec->max_travel);
      goto done;
    }
    if (!(spec->rtol > 0) || !(spec->atol > 0) || !(spec->atol_rate > 0) || !(spec->max_step > 0) ||
        !(spec->macro_step > 0)) {
      rc = tv_error_set(
          err, TV_ERR_INVALID,
          "%s: integrator: rtol, atol, atol_rate, max_step and macro_step must be > 0", where);
      goto done;
    }
  }
  json_t* dr = json_object_get(root, "drives");
  if (dr) {
    if (!json_is_object(dr)) {
      rc =
          tv_error_set(err, TV_ERR_INVALID, "%s: drives: expected an object of coordinates", where);
      goto done;
    }
    const char* key;
    json_t* d;
    json_object_foreach(dr, key, d) {
      static const char* const dk[] = {"type", "func", "a", "b", NULL};
      char sect[96];
      snprintf(sect, sizeof sect, "drives.%s", key);
      if ((rc = keys(d, dk, where, sect, err))) goto done;
      double a = 0, b = 0;
      if ((rc = num(d, "a", &a, where, sect, err)) || (rc = num(d, "b", &b, where, sect, err)))
        goto done;
      json_t* ty = json_object_get(d, "type");
      json_t* fn = json_object_get(d, "func");
      if ((rc = tv_model_set_drive(*model, key, json_is_string(ty) ? json_string_value(ty) : "?",
                                   json_is_string(fn) ? json_string_value(fn) : NULL, a, b, where,
                                   err)))
        goto done;
    }
  }
  json_t* pa = json_object_get(root, "path");
  if (pa) {
    static const char* const pk[] = {"waypoints", "speed", "lookahead", "ramp", "steer_rate", NULL};
    if ((rc = keys(pa, pk, where, "path", err))) goto done;
    json_t* wp = json_object_get(pa, "waypoints");
    if (!json_is_array(wp) || json_array_size(wp) < 2 || json_array_size(wp) > TV_SIM_PATH) {
      rc = tv_error_set(err, TV_ERR_INVALID, "%s: path.waypoints: expected 2 to %d points [x, y]",
                        where, TV_SIM_PATH);
      goto done;
    }
    for (size_t k = 0; k < json_array_size(wp); k++) {
      json_t* p = json_array_get(wp, k);
      if (!json_is_array(p) || json_array_size(p) != 2) {
        rc =
            tv_error_set(err, TV_ERR_INVALID, "%s: path.waypoints[%zu]: expected [x, y]", where, k);
        goto done;
      }
      spec->path[k][0] = json_number_value(json_array_get(p, 0));
      spec->path[k][1] = json_number_value(json_array_get(p, 1));
    }
    spec->npath = (int)json_array_size(wp);
    if ((rc = num(pa, "speed", &spec->speed, where, "path", err)) ||
        (rc = num(pa, "lookahead", &spec->lookahead, where, "path", err)) ||
        (rc = num(pa, "ramp", &spec->ramp, where, "path", err)) ||
        (rc = num(pa, "steer_rate", &spec->steer_rate, where, "path", err)))
      goto done;
    if (!(spec->speed > 0) || !(spec->lookahead > 0) || !(spec->ramp > 0) ||
        !(spec->steer_rate > 0)) {
      rc = tv_error_set(err, TV_ERR_INVALID,
                        "%s: path: speed, lookahead, ramp and steer_rate must be > 0", where);
      goto done;
    }
  }
  json_t* ou = json_object_get(root, "output");
  if (ou) {
    static const char* const ok[] = {"every", NULL};
    if ((rc = keys(ou, ok, where, "output", err)) ||
        (rc = num(ou, "every", &spec->every, where, "output", err)))
      goto done;
    if (!(spec->every > 0)) {
      rc = tv_error_set(err, TV_ERR_INVALID, "%s: output.every: expected > 0 s", where);
      goto done;
    }
  }
  json_t* te = var && json_object_get(var, "terrain") ? json_object_get(var, "terrain")
                                                      : json_object_get(root, "terrain");
  if (!te) {
    rc =
        tv_error_set(err, TV_ERR_INVALID, "%s: terrain: missing (a spec, a file or a mesh)", where);
    goto done;
  }
  // the terrain section as compact JSON, with relative files made absolute against the scenario
  json_t* tcopy = json_deep_copy(te);
  const char* fkeys[2] = {"file", "mesh"};
  for (int q = 0; q < 2; q++) {
    json_t* f = json_object_get(tcopy, fkeys[q]);
    if (json_is_string(f) && json_string_value(f)[0] != '/') {
      char abs[8192];
      snprintf(abs, sizeof abs, "%s/%s", base, json_string_value(f));
      json_object_set_new(tcopy, fkeys[q], json_string(abs));
    }
  }
  char* tt = json_dumps(tcopy, JSON_COMPACT);
  json_decref(tcopy);
  if (!tt || strlen(tt) >= terrain_len) {
    free(tt);
    rc = tv_error_set(err, TV_ERR_INVALID, "%s: terrain: too long", where);
    goto done;
  }
  strcpy(terrain, tt);
  free(tt);
  tvModel* m = *model;
  // an electric drivetrain: the wheels' spins become free coordinates turned by its motors
  json_t* dt = var && json_object_get(var, "drivetrain") ? json_object_get(var, "drivetrain")
                                                         : json_object_get(root, "drivetrain");
  if (dt && !json_is_null(dt)) {
    if (!json_is_string(dt)) {
      rc = tv_error_set(err, TV_ERR_INVALID,
                        "%s: drivetrain: expected the path of a drivetrain JSON file", where);
      goto done;
    }
    char dpath[8192];
    resolve(base, json_string_value(dt), dpath, sizeof dpath);
    tvEvRoverParams rp;
    if ((rc = tv_ev_rover_load(dpath, &rp, err))) goto done;
    if (rp.n_wheels != m->nwheels) {
      rc = tv_error_set(err, TV_ERR_INVALID, "%s: n_wheels %d, but the vehicle %s has %d wheels",
                        dpath, rp.n_wheels, m->name, m->nwheels);
      goto done;
    }
    spec->drivetrain = tv_ev_rover_create(&rp, err);
    if (!spec->drivetrain) {
      rc = err ? err->code : TV_ERR_INVALID;
      goto done;
    }
    double J = tv_ev_rover_reflected_inertia(spec->drivetrain);
    for (int wi = 0; wi < m->nwheels; wi++) {
      tvBody* b = &m->body[m->wheel[wi].body];
      if (b->coord < 0 || b->joint != TV_JOINT_REVOLUTE) {
        rc =
            tv_error_set(err, TV_ERR_INVALID, "%s: drivetrain: wheel %s has no spin joint to drive",
                         where, m->wheel[wi].name);
        goto done;
      }
      // the rotor and gear turn with the wheel: their inertia about its axle
      for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++) b->inertia[3 * r + c] += J * b->axis[r] * b->axis[c];
      m->coord[b->coord].drive = TV_DRIVE_FREE;
      m->coord[b->coord].func = TV_FUNC_CONST;
    }
  }
  // the path follower's wheels: spin coordinates driven externally (or by the drivetrain),
  // steering ones above them
  double q4[4] = {1, 0, 0, 0}, zero[3] = {0, 0, 0}, v0[6] = {0};
  double q[TV_MAX_COORDS] = {0}, u[TV_MAX_COORDS] = {0};
  tvKin k;
  tv_dyn_kinematics(m, zero, q4, q, v0, u, &k);
  for (int wi = 0; wi < m->nwheels && wi < TV_SIM_WHEELS; wi++) {
    tvSimWheelCtl* c = &spec->ctl[wi];
    int b = m->wheel[wi].body;
    c->x = k.p[b][0];
    c->y = k.p[b][1];
    c->radius = tv_wheel_radius(m->wheel[wi].shape);
    int sc = m->body[b].coord;
    c->spin_coord =
        sc >= 0 && (m->coord[sc].func == TV_FUNC_EXTERNAL || spec->drivetrain) ? sc : -1;
    int pb = m->body[b].parent;
    int pc = pb > 0 ? m->body[pb].coord : -1;
    c->steer_coord = pc >= 0 && m->coord[pc].func == TV_FUNC_EXTERNAL &&
                             m->coord[pc].drive == TV_DRIVE_ANGLE && fabs(m->body[pb].axis[2]) > 0.9
                         ? pc
                         : -1;
    // wheel torques are reported for any driven spin
    if (c->spin_coord < 0 && sc >= 0 && m->coord[sc].drive != TV_DRIVE_FREE) c->spin_coord = sc;
  }
done:
  json_decref(root);
  if (rc) {
    tv_model_destroy(*model);
    *model = NULL;
    tv_sim_spec_release(spec);
  }
  return rc;
}

void tv_sim_spec_release(tvSimSpec* spec) {
  tv_ev_rover_destroy(spec->drivetrain);
  spec->drivetrain = NULL;
}

/* ---- the summary in JSON (the command line's and the service's) ---- */

static json_t* real_or_null(double v) {
  return isfinite(v) ? json_real(v) : json_null();
}

json_t* tv_sim_summary_json(const tvSimSummary* s) {
  json_t* o = json_object();
  json_object_set_new(o, "sim_time", real_or_null(s->sim_time));
  json_object_set_new(o, "wall_time", real_or_null(s->wall_time));
  json_object_set_new(o, "real_time_factor", real_or_null(s->real_time_factor));
  json_object_set_new(o, "distance", real_or_null(s->distance));
  json_t* p = json_array();
  for (int k = 0; k < 3; k++) json_array_append_new(p, real_or_null(s->final_position[k]));
  json_object_set_new(o, "final_position", p);
  json_object_set_new(o, "peak_sinkage", real_or_null(s->peak_sinkage));
  json_object_set_new(o, "mean_slip", real_or_null(s->mean_slip));
  json_object_set_new(o, "wheel_energy", real_or_null(s->wheel_energy));
  json_object_set_new(o, "steps", json_integer(s->steps));
  json_object_set_new(o, "solver_steps", json_integer(s->solver_steps));
  json_object_set_new(o, "rhs_evals", json_integer(s->rhs_evals));
  json_object_set_new(o, "cold_retries", json_integer(s->cold_retries));
  json_object_set_new(o, "wall_contacts", real_or_null(s->wall_contacts));
  json_object_set_new(o, "wall_commit", real_or_null(s->wall_commit));
  json_object_set_new(o, "wall_integration", real_or_null(s->wall_integration));
  json_t* b = json_object();
  json_object_set_new(b, "removed", real_or_null(s->soil.removed));
  json_object_set_new(b, "compacted", real_or_null(s->soil.compacted));
  json_object_set_new(b, "deposited", real_or_null(s->soil.deposited));
  json_object_set_new(b, "plastic_work", real_or_null(s->soil.plastic_work));
  json_object_set_new(b, "shear_work", real_or_null(s->soil.shear_work));
  json_object_set_new(o, "soil", b);
  if (s->has_drivetrain) {
    // the energy flows of the electric drivetrain, in tv_ev.h's order
    static const char* const names[TV_EV_RE_COUNT] = {
        "chemical",   "battery_loss", "into_cp",   "copper",     "motor_friction",
        "conversion", "inductance",   "gear_loss", "wheel_work", "wheel_regen",
        "regen",      "aux",          "solar"};
    json_t* d = json_object();
    json_object_set_new(d, "battery_energy", real_or_null(s->battery_energy));
    json_object_set_new(d, "battery_energy_per_metre", real_or_null(s->battery_per_metre));
    json_object_set_new(d, "motor_energy", real_or_null(s->motor_energy));
    json_object_set_new(d, "motor_energy_per_metre", real_or_null(s->motor_per_metre));
    json_object_set_new(d, "soc_start", real_or_null(s->soc_start));
    json_object_set_new(d, "soc_end", real_or_null(s->soc_end));
    json_t* en = json_object();
    for (int q = 0; q < TV_EV_RE_COUNT; q++)
      json_object_set_new(en, names[q], real_or_null(s->drive_energy[q]));
    json_object_set_new(d, "energies", en);
    json_object_set_new(o, "drivetrain", d);
  }
  return o;
}

json_t* tv_rig_result_json(const tvRigResult* r, int is_static) {
  json_t* e = json_object();
  json_object_set_new(e, "slip", is_static ? json_string("static") : real_or_null(r->slip));
  json_object_set_new(e, "sinkage", real_or_null(r->sinkage));
  json_object_set_new(e, "drawbar_pull", real_or_null(r->drawbar_pull));
  json_object_set_new(e, "torque", real_or_null(r->torque));
  json_object_set_new(e, "fz", real_or_null(r->fz));
  json_object_set_new(e, "compaction_resistance", real_or_null(r->compaction));
  json_object_set_new(e, "traction", real_or_null(r->traction));
  json_object_set_new(e, "hub_drop", real_or_null(r->hub_drop));
  json_object_set_new(e, "tyre_deflection", real_or_null(r->tyre_deflection));
  json_t* ps = json_array();
  for (int q = 0; q < r->passes; q++) {
    json_t* p = json_object();
    json_object_set_new(p, "sinkage", real_or_null(r->pass[q].sinkage));
    json_object_set_new(p, "rut_depth", real_or_null(r->pass[q].rut_depth));
    json_object_set_new(p, "drawbar_pull", real_or_null(r->pass[q].drawbar_pull));
    json_array_append_new(ps, p);
  }
  json_object_set_new(e, "passes", ps);
  json_t* en = json_object();
  json_object_set_new(en, "energy_in", real_or_null(r->energy_in));
  json_object_set_new(en, "power_in", real_or_null(r->power_in));
  json_object_set_new(en, "power_plastic", real_or_null(r->power_plastic));
  json_object_set_new(en, "power_shear", real_or_null(r->power_shear));
  json_object_set_new(en, "plastic_work", real_or_null(r->soil.plastic_work));
  json_object_set_new(en, "shear_work", real_or_null(r->soil.shear_work));
  json_object_set_new(en, "removed", real_or_null(r->soil.removed));
  json_object_set_new(en, "compacted", real_or_null(r->soil.compacted));
  json_object_set_new(en, "deposited", real_or_null(r->soil.deposited));
  json_object_set_new(en, "transported", real_or_null(r->soil.transported));
  json_object_set_new(e, "balance", en);
  json_object_set_new(e, "steps", json_integer(r->steps));
  json_object_set_new(e, "seconds", real_or_null(r->seconds));
  return e;
}
