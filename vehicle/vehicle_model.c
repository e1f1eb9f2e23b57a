/* vehicle_model.c: vehicles described in JSON: bodies, joints, coordinates, wheels; checked on
 * load with messages that name the field. */
#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "vehicle_internal.h"

static int field_error(tvError* err, const char* where, const char* field, const char* what) {
  return tv_error_set(err, TV_ERR_INVALID, "%s: %s: %s", where, field, what);
}

/* a number array of length n (or 1..n when min < n) */
static int get_vec(json_t* o, const char* key, double* out, int min, int n, const char* where,
                   const char* path, tvError* err) {
  json_t* a = json_object_get(o, key);
  char field[160];
  snprintf(field, sizeof field, "%s.%s", path, key);
  if (!a) return 1; /* absent */
  if (!json_is_array(a) || (int)json_array_size(a) < min || (int)json_array_size(a) > n) {
    char what[96];
    snprintf(what, sizeof what, "expected an array of %d%s numbers", min, min < n ? " or more" : "");
    field_error(err, where, field, what);
    return -1;
  }
  for (size_t k = 0; k < json_array_size(a); k++) {
    json_t* v = json_array_get(a, k);
    if (!json_is_number(v) || !isfinite(json_number_value(v))) {
      field_error(err, where, field, "expected finite numbers");
      return -1;
    }
    out[k] = json_number_value(v);
  }
  return 0;
}

static int get_num(json_t* o, const char* key, double* out, const char* where, const char* path,
                   tvError* err) {
  json_t* v = json_object_get(o, key);
  if (!v) return 1;
  char field[160];
  snprintf(field, sizeof field, "%s.%s", path, key);
  if (!json_is_number(v) || !isfinite(json_number_value(v))) {
    field_error(err, where, field, "expected a finite number");
    return -1;
  }
  *out = json_number_value(v);
  return 0;
}

static int check_keys(json_t* o, const char* const* known, const char* where, const char* path,
                      tvError* err) {
  const char* key;
  json_t* val;
  json_object_foreach(o, key, val) {
    int ok = 0;
    for (int k = 0; known[k]; k++) ok |= strcmp(key, known[k]) == 0;
    if (!ok) {
      char field[160];
      snprintf(field, sizeof field, "%s.%s", path, key);
      return field_error(err, where, field, "unknown field");
    }
  }
  return TV_OK;
}

static void rpy_matrix(const double* rpy, double* R) {
  tvPose p = tv_pose_from_euler(0, 0, 0, rpy[0], rpy[1], rpy[2]);
  tv_quat_to_mat(p.quat, R);
}

static int find_body(const tvModel* m, const char* name) {
  for (int i = 0; i < m->nbodies; i++)
    if (strcmp(m->body[i].name, name) == 0) return i;
  return -1;
}

int tv_model_find_coord(const tvModel* m, const char* name) {
  for (int i = 0; i < m->ncoords; i++)
    if (strcmp(m->coord[i].name, name) == 0) return i;
  return -1;
}

static int add_coord(tvModel* m, const char* name) {
  int c = tv_model_find_coord(m, name);
  if (c >= 0 || m->ncoords >= TV_MAX_COORDS) return c;
  c = m->ncoords++;
  memset(&m->coord[c], 0, sizeof m->coord[c]);
  snprintf(m->coord[c].name, sizeof m->coord[c].name, "%s", name);
  return c;
}

static int set_drive_one(tvModel* m, int c, const char* coord, const char* type, const char* func, double a,
                         double b, const char* where, tvError* err);

/* A name ending in '*' drives every coordinate it prefixes (spin_* for all wheels). */
int tv_model_set_drive(tvModel* m, const char* coord, const char* type, const char* func,
                       double a, double b, const char* where, tvError* err) {
  size_t len = strlen(coord);
  if (len > 0 && coord[len - 1] == '*') {
    int matched = 0;
    for (int c = 0; c < m->ncoords; c++) {
      if (strncmp(m->coord[c].name, coord, len - 1) != 0) continue;
      matched++;
      int rc = set_drive_one(m, c, m->coord[c].name, type, func, a, b, where, err);
      if (rc) return rc;
    }
    if (!matched)
      return tv_error_set(err, TV_ERR_INVALID, "%s: drive '%s': no coordinate of %s matches", where, coord, m->name);
    return 0;
  }
  int c = tv_model_find_coord(m, coord);
  if (c < 0) return tv_error_set(err, TV_ERR_INVALID, "%s: drive '%s': no such coordinate", where, coord);
  return set_drive_one(m, c, coord, type, func, a, b, where, err);
}

static int set_drive_one(tvModel* m, int c, const char* coord, const char* type, const char* func, double a,
                         double b, const char* where, tvError* err) {
  tvCoord* k = &m->coord[c];
  if (strcmp(type, "free") == 0) k->drive = TV_DRIVE_FREE;
  else if (strcmp(type, "angle") == 0) k->drive = TV_DRIVE_ANGLE;
  else if (strcmp(type, "rate") == 0) k->drive = TV_DRIVE_RATE;
  else
    return tv_error_set(err, TV_ERR_INVALID, "%s: drive '%s': type '%s', expected free, angle or rate", where,
                        coord, type);
  if (!func || strcmp(func, "constant") == 0) k->func = TV_FUNC_CONST;
  else if (strcmp(func, "seed_spin") == 0) k->func = TV_FUNC_SEED_SPIN;
  else if (strcmp(func, "seed_steer") == 0) k->func = TV_FUNC_SEED_STEER;
  else if (strcmp(func, "ramp") == 0) k->func = TV_FUNC_RAMP;
  else if (strcmp(func, "external") == 0) k->func = TV_FUNC_EXTERNAL;
  else
    return tv_error_set(err, TV_ERR_INVALID,
                        "%s: drive '%s': function '%s', expected constant, ramp, seed_spin, seed_steer or external",
                        where, coord, func);
  if (k->func == TV_FUNC_SEED_SPIN && k->drive != TV_DRIVE_RATE && k->drive != TV_DRIVE_ANGLE)
    return tv_error_set(err, TV_ERR_INVALID, "%s: drive '%s': seed_spin needs type angle", where, coord);
  k->a = a;
  k->b = b;
  return TV_OK;
}

static int parse_body(tvModel* m, json_t* o, int idx, const char* where, tvError* err) {
  char path[64];
  snprintf(path, sizeof path, "bodies[%d]", idx);
  static const char* const known[] = {"name", "parent", "joint", "pos", "rpy", "axis", "coord", "ratio",
                                      "mass", "com", "inertia", "spring", "wheel", NULL};
  if (!json_is_object(o)) return field_error(err, where, path, "expected an object");
  if (check_keys(o, known, where, path, err)) return TV_ERR_INVALID;
  if (m->nbodies >= TV_MAX_BODIES)
    return field_error(err, where, path, "too many bodies (at most 32)");
  tvBody* b = &m->body[m->nbodies];
  memset(b, 0, sizeof *b);
  b->parent = -1;
  b->coord = -1;
  b->ratio = 1.0;
  b->wheel = -1;
  b->rot[0] = b->rot[4] = b->rot[8] = 1.0;
  json_t* name = json_object_get(o, "name");
  char field[160];
  if (!json_is_string(name) || !json_string_value(name)[0] || strlen(json_string_value(name)) >= sizeof b->name) {
    snprintf(field, sizeof field, "%s.name", path);
    return field_error(err, where, field, "expected a name of 1 to 31 characters");
  }
  snprintf(b->name, sizeof b->name, "%s", json_string_value(name));
  if (find_body(m, b->name) >= 0) {
    snprintf(field, sizeof field, "%s.name", path);
    return field_error(err, where, field, "a body of that name exists already");
  }
  int rc;
  if ((rc = get_num(o, "mass", &b->mass, where, path, err)) < 0) return TV_ERR_INVALID;
  if (rc > 0 || !(b->mass > 0)) {
    snprintf(field, sizeof field, "%s.mass", path);
    return field_error(err, where, field, "expected a mass > 0 kg");
  }
  if (get_vec(o, "com", b->com, 3, 3, where, path, err) < 0) return TV_ERR_INVALID;
  double in[6] = {0, 0, 0, 0, 0, 0};
  rc = get_vec(o, "inertia", in, 3, 6, where, path, err);
  if (rc < 0) return TV_ERR_INVALID;
  if (rc > 0 || !(in[0] > 0 && in[1] > 0 && in[2] > 0) || in[0] + in[1] < in[2] || in[1] + in[2] < in[0] ||
      in[0] + in[2] < in[1]) {
    snprintf(field, sizeof field, "%s.inertia", path);
    return field_error(err, where, field,
                       "expected [Ixx, Iyy, Izz(, Ixy, Ixz, Iyz)] in kg m^2, positive and meeting the "
                       "triangle inequality");
  }
  double I[9] = {in[0], in[3], in[4], in[3], in[1], in[5], in[4], in[5], in[2]};
  memcpy(b->inertia, I, sizeof I);
  json_t* parent = json_object_get(o, "parent");
  if (m->nbodies == 0) {
    if (parent) {
      snprintf(field, sizeof field, "%s.parent", path);
      return field_error(err, where, field, "the first body is the chassis: it has no parent");
    }
  } else {
    if (!json_is_string(parent) || (b->parent = find_body(m, json_string_value(parent))) < 0) {
      snprintf(field, sizeof field, "%s.parent", path);
      return field_error(err, where, field, "expected the name of a body listed before it");
    }
    json_t* joint = json_object_get(o, "joint");
    const char* jt = json_is_string(joint) ? json_string_value(joint) : "";
    if (strcmp(jt, "fixed") == 0) b->joint = TV_JOINT_FIXED;
    else if (strcmp(jt, "revolute") == 0) b->joint = TV_JOINT_REVOLUTE;
    else if (strcmp(jt, "prismatic") == 0) b->joint = TV_JOINT_PRISMATIC;
    else {
      snprintf(field, sizeof field, "%s.joint", path);
      return field_error(err, where, field, "expected fixed, revolute or prismatic");
    }
    if (get_vec(o, "pos", b->pos, 3, 3, where, path, err) < 0) return TV_ERR_INVALID;
    double rpy[3] = {0, 0, 0};
    if (get_vec(o, "rpy", rpy, 3, 3, where, path, err) < 0) return TV_ERR_INVALID;
    rpy_matrix(rpy, b->rot);
    if (b->joint != TV_JOINT_FIXED) {
      double ax[3] = {0, 0, 0};
      rc = get_vec(o, "axis", ax, 3, 3, where, path, err);
      double n = sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2]);
      if (rc < 0) return TV_ERR_INVALID;
      if (rc > 0 || !(n > 0)) {
        snprintf(field, sizeof field, "%s.axis", path);
        return field_error(err, where, field, "expected a non-zero axis");
      }
      for (int k = 0; k < 3; k++) b->axis[k] = ax[k] / n;
      json_t* coord = json_object_get(o, "coord");
      const char* cn = json_is_string(coord) ? json_string_value(coord) : b->name;
      if (coord && !json_is_string(coord)) {
        snprintf(field, sizeof field, "%s.coord", path);
        return field_error(err, where, field, "expected a coordinate name");
      }
      b->coord = add_coord(m, cn);
      if (b->coord < 0) {
        snprintf(field, sizeof field, "%s.coord", path);
        return field_error(err, where, field, "too many coordinates (at most 40)");
      }
      if (get_num(o, "ratio", &b->ratio, where, path, err) < 0) return TV_ERR_INVALID;
      json_t* sp = json_object_get(o, "spring");
      if (sp) {
        char sp_path[96];
        snprintf(sp_path, sizeof sp_path, "%s.spring", path);
        static const char* const sk[] = {"k", "c", "q0", NULL};
        if (!json_is_object(sp) || check_keys(sp, sk, where, sp_path, err)) return TV_ERR_INVALID;
        if (get_num(sp, "k", &b->k, where, sp_path, err) < 0 || get_num(sp, "c", &b->c, where, sp_path, err) < 0 ||
            get_num(sp, "q0", &b->q0, where, sp_path, err) < 0)
          return TV_ERR_INVALID;
        if (b->k < 0 || b->c < 0) {
          snprintf(field, sizeof field, "%s.spring", path);
          return field_error(err, where, field, "expected k >= 0 and c >= 0");
        }
      }
    }
  }
  json_t* wh = json_object_get(o, "wheel");
  if (wh) {
    char wpath[96];
    snprintf(wpath, sizeof wpath, "%s.wheel", path);
    static const char* const wk[] = {"shape", "tyre", NULL};
    if (!json_is_object(wh) || check_keys(wh, wk, where, wpath, err)) return TV_ERR_INVALID;
    if (m->nwheels >= TV_MAX_WHEELS) return field_error(err, where, wpath, "too many wheels (at most 8)");
    json_t* shape = json_object_get(wh, "shape");
    if (!json_is_string(shape)) {
      snprintf(field, sizeof field, "%s.shape", wpath);
      return field_error(err, where, field, "expected a wheel spec such as cylinder:radius=0.25,width=0.4");
    }
    tvWheelDef* wd = &m->wheel[m->nwheels];
    memset(wd, 0, sizeof *wd);
    memcpy(wd->name, b->name, sizeof wd->name); /* both 32 chars, nul-terminated */
    snprintf(wd->spec, sizeof wd->spec, "%s", json_string_value(shape));
    wd->body = m->nbodies;
    json_t* ty = json_object_get(wh, "tyre");
    if (ty) {
      char tpath[128];
      snprintf(tpath, sizeof tpath, "%s.tyre", wpath);
      static const char* const tk[] = {"kT", "cT", NULL};
      if (!json_is_object(ty) || check_keys(ty, tk, where, tpath, err) ||
          get_num(ty, "kT", &wd->kT, where, tpath, err) < 0 || get_num(ty, "cT", &wd->cT, where, tpath, err) < 0)
        return TV_ERR_INVALID;
      if (!(wd->kT > 0) || !(wd->cT > 0)) return field_error(err, where, tpath, "expected kT > 0 N/m and cT > 0 N s/m");
    }
    b->wheel = m->nwheels++;
  }
  m->nbodies++;
  return TV_OK;
}

tvModel* tv_model_from_json(const char* text, const char* where, tvError* err) {
  json_error_t je;
  json_t* root = json_loads(text, 0, &je);
  if (!root) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: line %d: %s", where, je.line, je.text);
    return NULL;
  }
  tvModel* m = calloc(1, sizeof *m);
  int rc = TV_OK;
  static const char* const known[] = {"name", "base", "gravity", "bodies", "drives", "notes", NULL};
  if (!json_is_object(root)) rc = tv_error_set(err, TV_ERR_FORMAT, "%s: expected a JSON object", where);
  if (!rc) rc = check_keys(root, known, where, "vehicle", err);
  if (!rc) {
    json_t* nm = json_object_get(root, "name");
    const char* name = json_is_string(nm) ? json_string_value(nm) : "vehicle";
    size_t ln = strlen(name) < sizeof m->name - 1 ? strlen(name) : sizeof m->name - 1;
    memcpy(m->name, name, ln);
    m->name[ln] = '\0';
    m->gravity[2] = -9.81;
    if (get_vec(root, "gravity", m->gravity, 3, 3, where, "vehicle", err) < 0) rc = TV_ERR_INVALID;
    json_t* base = json_object_get(root, "base");
    if (base && (!json_is_string(base) || (strcmp(json_string_value(base), "floating") != 0 &&
                                           strcmp(json_string_value(base), "fixed") != 0)))
      rc = field_error(err, where, "vehicle.base", "expected floating or fixed");
    m->fixed_base = base && strcmp(json_string_value(base), "fixed") == 0;
  }
  json_t* bodies = json_object_get(root, "bodies");
  if (!rc && (!json_is_array(bodies) || json_array_size(bodies) == 0))
    rc = field_error(err, where, "vehicle.bodies", "expected a non-empty array of bodies");
  for (size_t k = 0; !rc && k < json_array_size(bodies); k++)
    rc = parse_body(m, json_array_get(bodies, k), (int)k, where, err);
  json_t* drives = json_object_get(root, "drives");
  if (!rc && drives) {
    if (!json_is_object(drives)) rc = field_error(err, where, "vehicle.drives", "expected an object");
    const char* key;
    json_t* d;
    json_object_foreach(drives, key, d) {
      if (rc) break;
      json_t* ty = json_object_get(d, "type");
      json_t* fn = json_object_get(d, "func");
      double a = 0, b = 0;
      json_t* av = json_object_get(d, "a");
      json_t* bv = json_object_get(d, "b");
      if (av) a = json_number_value(av);
      if (bv) b = json_number_value(bv);
      rc = tv_model_set_drive(m, key, json_is_string(ty) ? json_string_value(ty) : "?",
                              json_is_string(fn) ? json_string_value(fn) : NULL, a, b, where, err);
    }
  }
  json_decref(root);
  if (rc) {
    free(m);
    return NULL;
  }
  return m;
}

void tv_model_destroy(tvModel* m) {
  if (!m) return;
  for (int k = 0; k < m->nwheels; k++) tv_wheel_destroy(m->wheel[k].shape);
  free(m);
}

int tv_model_resolve_wheels(tvModel* m, const char* base_dir, tvError* err) {
  for (int k = 0; k < m->nwheels; k++) {
    if (m->wheel[k].shape) continue;
    tvError e;
    m->wheel[k].shape = tv_wheel_from_spec(m->wheel[k].spec, base_dir, &e);
    if (!m->wheel[k].shape)
      return tv_error_set(err, e.code, "%s: wheel %s: %s", m->name, m->wheel[k].name, e.msg);
  }
  return TV_OK;
}

void tv_model_scale_tyres(tvModel* m, double k_scale, double c_scale) {
  for (int k = 0; k < m->nwheels; k++) {
    m->wheel[k].kT *= k_scale;
    m->wheel[k].cT *= c_scale;
  }
}

void tv_model_set_gravity(tvModel* m, const double g[3]) { memcpy(m->gravity, g, 3 * sizeof(double)); }
int tv_model_wheel_count(const tvModel* m) { return m->nwheels; }
const char* tv_model_wheel_name(const tvModel* m, int k) { return m->wheel[k].name; }

double tv_model_mass(const tvModel* m) {
  double s = 0;
  for (int i = 0; i < m->nbodies; i++) s += m->body[i].mass;
  return s;
}
