/* ev_json.c: JSON loading of every drivetrain component, the road vehicle, the rover drive,
 * drive scenarios and linear graphs. The one file of ev/ that sees jansson. Fields carry their
 * unit in the name; unknown fields are errors (a typo must not silently become a default). */
#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "ev_internal.h"

#define WHERE_LEN 192

/* ------------------------------------------------------------------ helpers */

static int known(json_t* o, const char* where, const char* const* keys, tvError* err) {
  const char* k;
  json_t* v;
  json_object_foreach(o, k, v) {
    (void)v;
    if (k[0] == '_' || strcmp(k, "comment") == 0) continue;
    int ok = 0;
    for (int i = 0; keys[i]; i++)
      if (strcmp(k, keys[i]) == 0) ok = 1;
    if (!ok) {
      char list[256] = "";
      for (int i = 0; keys[i]; i++) {
        size_t l = strlen(list);
        if (l + strlen(keys[i]) + 3 < sizeof list)
          snprintf(list + l, sizeof list - l, "%s%s", i ? ", " : "", keys[i]);
      }
      return tv_error_set(err, TV_ERR_INVALID, "%s.%s: unknown field (known: %s)", where, k, list);
    }
  }
  return TV_OK;
}

static int num(json_t* o, const char* where, const char* key, double* out, tvError* err) {
  json_t* v = json_object_get(o, key);
  if (!v) return TV_OK;
  if (!json_is_number(v))
    return tv_error_set(err, TV_ERR_INVALID, "%s.%s: expected a number", where, key);
  double d = json_number_value(v);
  if (!isfinite(d)) return tv_error_set(err, TV_ERR_INVALID, "%s.%s: not finite", where, key);
  *out = d;
  return TV_OK;
}

static int integer(json_t* o, const char* where, const char* key, int* out, tvError* err) {
  json_t* v = json_object_get(o, key);
  if (!v) return TV_OK;
  if (!json_is_integer(v))
    return tv_error_set(err, TV_ERR_INVALID, "%s.%s: expected a whole number", where, key);
  json_int_t i = json_integer_value(v);
  if (i < -1000000 || i > 1000000)
    return tv_error_set(err, TV_ERR_INVALID, "%s.%s: %lld out of range", where, key, (long long)i);
  *out = (int)i;
  return TV_OK;
}

static int boolean(json_t* o, const char* where, const char* key, int* out, tvError* err) {
  json_t* v = json_object_get(o, key);
  if (!v) return TV_OK;
  if (!json_is_boolean(v))
    return tv_error_set(err, TV_ERR_INVALID, "%s.%s: expected true or false", where, key);
  *out = json_is_true(v);
  return TV_OK;
}

static int string(json_t* o, const char* where, const char* key, char* out, size_t n,
                  tvError* err) {
  json_t* v = json_object_get(o, key);
  if (!v) return TV_OK;
  if (!json_is_string(v))
    return tv_error_set(err, TV_ERR_INVALID, "%s.%s: expected a string", where, key);
  if (strlen(json_string_value(v)) >= n)
    return tv_error_set(err, TV_ERR_INVALID, "%s.%s: longer than %zu characters", where, key,
                        n - 1);
  snprintf(out, n, "%s", json_string_value(v));
  return TV_OK;
}

/* an array of numbers; *n gets the count */
static int numbers(json_t* a, const char* where, const char* key, double* out, int max, int* n,
                   tvError* err) {
  if (!json_is_array(a))
    return tv_error_set(err, TV_ERR_INVALID, "%s.%s: expected an array of numbers", where, key);
  size_t len = json_array_size(a);
  if ((int)len > max)
    return tv_error_set(err, TV_ERR_INVALID, "%s.%s: %zu values, expected at most %d", where, key,
                        len, max);
  for (size_t i = 0; i < len; i++) {
    json_t* v = json_array_get(a, i);
    if (!json_is_number(v) || !isfinite(json_number_value(v)))
      return tv_error_set(err, TV_ERR_INVALID, "%s.%s[%zu]: expected a finite number", where, key,
                          i);
    out[i] = json_number_value(v);
  }
  *n = (int)len;
  return TV_OK;
}

static int object(json_t* o, const char* where, const char* key, json_t** out, tvError* err) {
  json_t* v = json_object_get(o, key);
  *out = NULL;
  if (!v || json_is_null(v)) return TV_OK;
  if (!json_is_object(v))
    return tv_error_set(err, TV_ERR_INVALID, "%s.%s: expected an object", where, key);
  *out = v;
  return TV_OK;
}

static void sub(char* out, const char* where, const char* key) {
  snprintf(out, WHERE_LEN, "%.120s.%.60s", where, key);
}

static json_t* parse_text(const char* text, const char* where, tvError* err) {
  json_error_t je;
  json_t* j = json_loads(text, 0, &je);
  if (!j) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: line %d: %s", where, je.line, je.text);
    return NULL;
  }
  if (!json_is_object(j)) {
    json_decref(j);
    tv_error_set(err, TV_ERR_FORMAT, "%s: expected a JSON object", where);
    return NULL;
  }
  return j;
}

/* messages of a file's fields read "car.json: motor.k_e_V_s_rad: ..." */
static int file_where(tvError* err, const char* base, int rc) {
  if (!rc || !err) return rc;
  size_t n = strlen(base);
  if (strncmp(err->msg, base, n) == 0 && err->msg[n] == '.' &&
      strlen(err->msg) + 2 < sizeof err->msg) {
    memmove(err->msg + n + 2, err->msg + n + 1, strlen(err->msg + n + 1) + 1);
    err->msg[n] = ':';
    err->msg[n + 1] = ' ';
  }
  return rc;
}

static const char* base_name(const char* path) {
  const char* b = strrchr(path, '/');
  return b ? b + 1 : path;
}

static json_t* load_file(const char* path, tvError* err) {
  json_error_t je;
  json_t* j = json_load_file(path, 0, &je);
  if (!j) {
    if (je.line < 1)
      tv_error_set(err, TV_ERR_IO, "%s: %s", path, je.text);
    else
      tv_error_set(err, TV_ERR_FORMAT, "%s:%d: %s", path, je.line, je.text);
    return NULL;
  }
  if (!json_is_object(j)) {
    json_decref(j);
    tv_error_set(err, TV_ERR_FORMAT, "%s: expected a JSON object", path);
    return NULL;
  }
  return j;
}

/* ------------------------------------------------------------------ components */

static int motor_obj(json_t* o, const char* where, tvEvMotorParams* p, tvError* err) {
  static const char* const keys[] = {"resistance_ohm",
                                     "inductance_H",
                                     "k_V_s_rad",
                                     "k_e_V_s_rad",
                                     "k_t_N_m_A",
                                     "inertia_kg_m2",
                                     "viscous_friction_N_m_s_rad",
                                     "coulomb_friction_N_m",
                                     "coulomb_speed_rad_s",
                                     "current_max_A",
                                     "voltage_max_V",
                                     "regen_torque_max_N_m",
                                     "regen_power_max_W",
                                     NULL};
  double k = NAN;
  if (known(o, where, keys, err) || num(o, where, "resistance_ohm", &p->resistance_ohm, err) ||
      num(o, where, "inductance_H", &p->inductance_H, err) || num(o, where, "k_V_s_rad", &k, err))
    return TV_ERR_INVALID;
  // one constant for both (SI: V s/rad = N m/A), or each on its own
  if (isfinite(k)) p->k_e = p->k_t = k;
  if (num(o, where, "k_e_V_s_rad", &p->k_e, err) || num(o, where, "k_t_N_m_A", &p->k_t, err) ||
      num(o, where, "inertia_kg_m2", &p->inertia_kg_m2, err) ||
      num(o, where, "viscous_friction_N_m_s_rad", &p->viscous_N_m_s, err) ||
      num(o, where, "coulomb_friction_N_m", &p->coulomb_N_m, err) ||
      num(o, where, "coulomb_speed_rad_s", &p->coulomb_speed_rad_s, err) ||
      num(o, where, "current_max_A", &p->current_max_A, err) ||
      num(o, where, "voltage_max_V", &p->voltage_max_V, err) ||
      num(o, where, "regen_torque_max_N_m", &p->regen_torque_max_N_m, err) ||
      num(o, where, "regen_power_max_W", &p->regen_power_max_W, err))
    return TV_ERR_INVALID;
  return tv_ev_motor_validate(p, where, err);
}

/* a number or an array of one per gear */
static int per_gear(json_t* o, const char* where, const char* key, double* out, tvError* err) {
  json_t* v = json_object_get(o, key);
  if (!v) return TV_OK;
  if (json_is_number(v)) {
    out[0] = out[1] = json_number_value(v);
    return TV_OK;
  }
  int n = 0;
  if (numbers(v, where, key, out, 2, &n, err)) return TV_ERR_INVALID;
  if (n == 1) out[1] = out[0];
  if (n < 1) return tv_error_set(err, TV_ERR_INVALID, "%s.%s: empty", where, key);
  return TV_OK;
}

static int gearbox_obj(json_t* o, const char* where, tvEvGearboxParams* p, tvError* err) {
  static const char* const keys[] = {"ratios",
                                     "efficiency_forward",
                                     "efficiency_reverse",
                                     "inertia_kg_m2",
                                     "upshift_speed_m_s",
                                     "downshift_speed_m_s",
                                     "layout",
                                     "front_share",
                                     "blend_power_W",
                                     NULL};
  if (known(o, where, keys, err)) return TV_ERR_INVALID;
  json_t* r = json_object_get(o, "ratios");
  if (r) {
    int n = 0;
    if (json_is_number(r)) {
      p->ratio[0] = p->ratio[1] = json_number_value(r);
      n = 1;
    } else if (numbers(r, where, "ratios", p->ratio, 2, &n, err)) {
      return TV_ERR_INVALID;
    }
    p->gears = n;
  }
  char layout[16] = "";
  if (per_gear(o, where, "efficiency_forward", p->efficiency_forward, err) ||
      per_gear(o, where, "efficiency_reverse", p->efficiency_reverse, err) ||
      num(o, where, "inertia_kg_m2", &p->inertia_kg_m2, err) ||
      num(o, where, "upshift_speed_m_s", &p->upshift_speed_m_s, err) ||
      num(o, where, "downshift_speed_m_s", &p->downshift_speed_m_s, err) ||
      num(o, where, "front_share", &p->front_share, err) ||
      num(o, where, "blend_power_W", &p->blend_power_W, err) ||
      string(o, where, "layout", layout, sizeof layout, err))
    return TV_ERR_INVALID;
  if (layout[0]) {
    if (strcmp(layout, "fwd") == 0)
      p->layout = TV_EV_FWD;
    else if (strcmp(layout, "rwd") == 0)
      p->layout = TV_EV_RWD;
    else if (strcmp(layout, "awd") == 0)
      p->layout = TV_EV_AWD;
    else
      return tv_error_set(err, TV_ERR_INVALID, "%s.layout: '%s', expected fwd, rwd or awd", where,
                          layout);
  }
  return tv_ev_gearbox_validate(p, where, err);
}

static int battery_obj(json_t* o, const char* where, tvEvBatteryParams* p, tvError* err) {
  static const char* const keys[] = {"ocv",
                                     "capacity_Ah",
                                     "r0_ohm",
                                     "rc_pairs",
                                     "n_series",
                                     "n_parallel",
                                     "soc_min",
                                     "soc_max",
                                     "current_discharge_max_A",
                                     "current_charge_max_A",
                                     "power_discharge_max_W",
                                     "power_charge_max_W",
                                     "voltage_min_V",
                                     "voltage_max_V",
                                     "efficiency_charge",
                                     "efficiency_discharge",
                                     NULL};
  if (known(o, where, keys, err)) return TV_ERR_INVALID;
  char w[WHERE_LEN];
  json_t* ocv;
  if (object(o, where, "ocv", &ocv, err)) return TV_ERR_INVALID;
  if (ocv) {
    static const char* const okeys[] = {"soc", "voltage_V", NULL};
    sub(w, where, "ocv");
    double x[TV_EV_TABLE_MAX], y[TV_EV_TABLE_MAX];
    int nx = 0, ny = 0;
    if (known(ocv, w, okeys, err)) return TV_ERR_INVALID;
    json_t* a = json_object_get(ocv, "soc");
    json_t* b = json_object_get(ocv, "voltage_V");
    if (!a || !b) return tv_error_set(err, TV_ERR_INVALID, "%s: needs soc and voltage_V arrays", w);
    if (numbers(a, w, "soc", x, TV_EV_TABLE_MAX, &nx, err) ||
        numbers(b, w, "voltage_V", y, TV_EV_TABLE_MAX, &ny, err))
      return TV_ERR_INVALID;
    if (nx != ny)
      return tv_error_set(err, TV_ERR_INVALID,
                          "%s: %d SOC values but %d voltages, expected as many", w, nx, ny);
    if (tv_ev_spline_init(&p->ocv, x, y, nx, w, err)) return TV_ERR_INVALID;
  }
  json_t* rc = json_object_get(o, "rc_pairs");
  if (rc) {
    if (!json_is_array(rc) || json_array_size(rc) > 2)
      return tv_error_set(err, TV_ERR_INVALID,
                          "%s.rc_pairs: expected an array of 0 to 2 {rp_ohm, cp_F}", where);
    p->rc_pairs = (int)json_array_size(rc);
    for (int k = 0; k < p->rc_pairs; k++) {
      static const char* const rkeys[] = {"rp_ohm", "cp_F", NULL};
      json_t* e = json_array_get(rc, (size_t)k);
      snprintf(w, sizeof w, "%.120s.rc_pairs[%d]", where, k);
      if (!json_is_object(e))
        return tv_error_set(err, TV_ERR_INVALID, "%s: expected {rp_ohm, cp_F}", w);
      p->rp_ohm[k] = p->cp_F[k] = NAN;
      if (known(e, w, rkeys, err) || num(e, w, "rp_ohm", &p->rp_ohm[k], err) ||
          num(e, w, "cp_F", &p->cp_F[k], err))
        return TV_ERR_INVALID;
    }
  }
  if (num(o, where, "capacity_Ah", &p->capacity_Ah, err) ||
      num(o, where, "r0_ohm", &p->r0_ohm, err) ||
      integer(o, where, "n_series", &p->n_series, err) ||
      integer(o, where, "n_parallel", &p->n_parallel, err) ||
      num(o, where, "soc_min", &p->soc_min, err) || num(o, where, "soc_max", &p->soc_max, err) ||
      num(o, where, "current_discharge_max_A", &p->current_discharge_max_A, err) ||
      num(o, where, "current_charge_max_A", &p->current_charge_max_A, err) ||
      num(o, where, "power_discharge_max_W", &p->power_discharge_max_W, err) ||
      num(o, where, "power_charge_max_W", &p->power_charge_max_W, err) ||
      num(o, where, "voltage_min_V", &p->voltage_min_V, err) ||
      num(o, where, "voltage_max_V", &p->voltage_max_V, err) ||
      num(o, where, "efficiency_charge", &p->efficiency_charge, err) ||
      num(o, where, "efficiency_discharge", &p->efficiency_discharge, err))
    return TV_ERR_INVALID;
  return tv_ev_battery_validate(p, where, err);
}

static int solar_obj(json_t* o, const char* where, tvEvSolarParams* p, tvError* err) {
  static const char* const keys[] = {
      "area_m2",   "efficiency", "profile", "irradiance_W_m2",    "incidence_rad",
      "sunrise_h", "sunset_h",   "start_h", "noon_elevation_rad", "tilt_rad",
      NULL};
  char prof[16] = "";
  if (known(o, where, keys, err) || num(o, where, "area_m2", &p->area_m2, err) ||
      num(o, where, "efficiency", &p->efficiency, err) ||
      string(o, where, "profile", prof, sizeof prof, err) ||
      num(o, where, "irradiance_W_m2", &p->irradiance_W_m2, err) ||
      num(o, where, "incidence_rad", &p->incidence_rad, err) ||
      num(o, where, "sunrise_h", &p->sunrise_h, err) ||
      num(o, where, "sunset_h", &p->sunset_h, err) || num(o, where, "start_h", &p->start_h, err) ||
      num(o, where, "noon_elevation_rad", &p->noon_elevation_rad, err) ||
      num(o, where, "tilt_rad", &p->tilt_rad, err))
    return TV_ERR_INVALID;
  if (prof[0]) {
    if (strcmp(prof, "constant") == 0)
      p->profile = TV_EV_SUN_CONSTANT;
    else if (strcmp(prof, "day") == 0)
      p->profile = TV_EV_SUN_DAY;
    else
      return tv_error_set(err, TV_ERR_INVALID, "%s.profile: '%s', expected constant or day", where,
                          prof);
  }
  return tv_ev_solar_validate(p, where, err);
}

static int aux_obj(json_t* o, const char* where, tvEvAuxParams* p, tvError* err) {
  static const char* const keys[] = {"base_W", "schedule", NULL};
  if (known(o, where, keys, err) || num(o, where, "base_W", &p->base_W, err)) return TV_ERR_INVALID;
  json_t* s = json_object_get(o, "schedule");
  if (s) {
    if (!json_is_array(s) || json_array_size(s) > TV_EV_SCHEDULE_MAX)
      return tv_error_set(err, TV_ERR_INVALID, "%s.schedule: expected an array of at most %d loads",
                          where, TV_EV_SCHEDULE_MAX);
    p->n = (int)json_array_size(s);
    for (int k = 0; k < p->n; k++) {
      static const char* const skeys[] = {"start_s", "end_s", "power_W", "period_s", NULL};
      char w[WHERE_LEN];
      snprintf(w, sizeof w, "%.120s.schedule[%d]", where, k);
      json_t* e = json_array_get(s, (size_t)k);
      if (!json_is_object(e)) return tv_error_set(err, TV_ERR_INVALID, "%s: expected an object", w);
      p->start_s[k] = p->end_s[k] = p->power_W[k] = NAN;
      p->period_s[k] = 0.0;
      if (known(e, w, skeys, err) || num(e, w, "start_s", &p->start_s[k], err) ||
          num(e, w, "end_s", &p->end_s[k], err) || num(e, w, "power_W", &p->power_W[k], err) ||
          num(e, w, "period_s", &p->period_s[k], err))
        return TV_ERR_INVALID;
    }
  }
  return tv_ev_aux_validate(p, where, err);
}

static int genset_obj(json_t* o, const char* where, tvEvGensetParams* p, tvError* err) {
  static const char* const keys[] = {"power_W",    "speed_rad_s",          "torque_max",
                                     "bsfc_g_kWh", "generator_efficiency", "soc_on",
                                     "soc_off",    "fuel_lhv_J_kg",        NULL};
  if (known(o, where, keys, err) || num(o, where, "power_W", &p->power_W, err) ||
      num(o, where, "speed_rad_s", &p->speed_rad_s, err) ||
      num(o, where, "generator_efficiency", &p->generator_efficiency, err) ||
      num(o, where, "soc_on", &p->soc_on, err) || num(o, where, "soc_off", &p->soc_off, err) ||
      num(o, where, "fuel_lhv_J_kg", &p->fuel_lhv_J_kg, err))
    return TV_ERR_INVALID;
  char w[WHERE_LEN];
  json_t* t;
  if (object(o, where, "torque_max", &t, err)) return TV_ERR_INVALID;
  if (t) {
    static const char* const tkeys[] = {"speed_rad_s", "torque_N_m", NULL};
    sub(w, where, "torque_max");
    double x[TV_EV_TABLE_MAX], y[TV_EV_TABLE_MAX];
    int nx = 0, ny = 0;
    json_t* a = json_object_get(t, "speed_rad_s");
    json_t* b = json_object_get(t, "torque_N_m");
    if (known(t, w, tkeys, err)) return TV_ERR_INVALID;
    if (!a || !b)
      return tv_error_set(err, TV_ERR_INVALID, "%s: needs speed_rad_s and torque_N_m", w);
    if (numbers(a, w, "speed_rad_s", x, TV_EV_TABLE_MAX, &nx, err) ||
        numbers(b, w, "torque_N_m", y, TV_EV_TABLE_MAX, &ny, err))
      return TV_ERR_INVALID;
    if (nx != ny)
      return tv_error_set(err, TV_ERR_INVALID, "%s: %d speeds but %d torques", w, nx, ny);
    if (tv_ev_spline_init(&p->torque_max, x, y, nx, w, err)) return TV_ERR_INVALID;
  }
  json_t* m;
  if (object(o, where, "bsfc_g_kWh", &m, err)) return TV_ERR_INVALID;
  if (m) {
    static const char* const mkeys[] = {"speed_rad_s", "torque_N_m", "values", NULL};
    sub(w, where, "bsfc_g_kWh");
    double x[TV_EV_MAP_MAX], y[TV_EV_MAP_MAX], z[TV_EV_MAP_MAX * TV_EV_MAP_MAX];
    int nx = 0, ny = 0;
    json_t* a = json_object_get(m, "speed_rad_s");
    json_t* b = json_object_get(m, "torque_N_m");
    json_t* v = json_object_get(m, "values");
    if (known(m, w, mkeys, err)) return TV_ERR_INVALID;
    if (!a || !b || !v)
      return tv_error_set(err, TV_ERR_INVALID, "%s: needs speed_rad_s, torque_N_m, values", w);
    if (numbers(a, w, "speed_rad_s", x, TV_EV_MAP_MAX, &nx, err) ||
        numbers(b, w, "torque_N_m", y, TV_EV_MAP_MAX, &ny, err))
      return TV_ERR_INVALID;
    if (!json_is_array(v) || (int)json_array_size(v) != nx)
      return tv_error_set(err, TV_ERR_INVALID, "%s.values: expected %d rows (one per speed)", w,
                          nx);
    for (int i = 0; i < nx; i++) {
      int n = 0;
      char key[32];
      snprintf(key, sizeof key, "values[%d]", i);
      if (numbers(json_array_get(v, (size_t)i), w, key, z + i * ny, TV_EV_MAP_MAX, &n, err))
        return TV_ERR_INVALID;
      if (n != ny)
        return tv_error_set(err, TV_ERR_INVALID, "%s.%s: %d values, expected %d (one per torque)",
                            w, key, n, ny);
    }
    if (tv_ev_map_init(&p->bsfc, x, nx, y, ny, z, w, err)) return TV_ERR_INVALID;
  }
  return tv_ev_genset_validate(p, where, err);
}

/* the public text entry points: parse, check it is an object, read it */
#define FROM_JSON(fn, T, obj)                                       \
  int fn(const char* text, const char* where, T* p, tvError* err) { \
    json_t* j = parse_text(text, where, err);                       \
    if (!j) return TV_ERR_FORMAT;                                   \
    int rc = obj(j, where, p, err);                                 \
    json_decref(j);                                                 \
    return rc;                                                      \
  }

FROM_JSON(tv_ev_motor_from_json, tvEvMotorParams, motor_obj)
FROM_JSON(tv_ev_gearbox_from_json, tvEvGearboxParams, gearbox_obj)
FROM_JSON(tv_ev_battery_from_json, tvEvBatteryParams, battery_obj)
FROM_JSON(tv_ev_solar_from_json, tvEvSolarParams, solar_obj)
FROM_JSON(tv_ev_aux_from_json, tvEvAuxParams, aux_obj)
FROM_JSON(tv_ev_genset_from_json, tvEvGensetParams, genset_obj)

/* ------------------------------------------------------------------ road vehicle */

static int tyre_obj(json_t* o, const char* where, tvEvTyreParams* t, tvError* err) {
  static const char* const keys[] = {"radius_m",
                                     "spin_inertia_kg_m2",
                                     "vertical_stiffness_N_m",
                                     "vertical_damping_N_s_m",
                                     "slip_stiffness_N",
                                     "friction_static",
                                     "friction_sliding",
                                     "relaxation_length_m",
                                     "longitudinal_damping_N_s_m",
                                     "rolling_resistance",
                                     NULL};
  if (known(o, where, keys, err) || num(o, where, "radius_m", &t->radius_m, err) ||
      num(o, where, "spin_inertia_kg_m2", &t->spin_inertia_kg_m2, err) ||
      num(o, where, "vertical_stiffness_N_m", &t->vertical_stiffness_N_m, err) ||
      num(o, where, "vertical_damping_N_s_m", &t->vertical_damping_N_s_m, err) ||
      num(o, where, "slip_stiffness_N", &t->slip_stiffness_N, err) ||
      num(o, where, "friction_static", &t->friction_static, err) ||
      num(o, where, "friction_sliding", &t->friction_sliding, err) ||
      num(o, where, "relaxation_length_m", &t->relaxation_length_m, err) ||
      num(o, where, "longitudinal_damping_N_s_m", &t->longitudinal_damping_N_s_m, err) ||
      num(o, where, "rolling_resistance", &t->rolling_resistance, err))
    return TV_ERR_INVALID;
  return TV_OK;
}

int tv_ev_road_load(const char* path, tvEvRoadParams* p, tvError* err) {
  *p = tv_ev_road_default();
  json_t* j = load_file(path, err);
  if (!j) return TV_ERR_FORMAT;
  char where[WHERE_LEN], w[WHERE_LEN];
  snprintf(where, sizeof where, "%.150s", base_name(path));
  static const char* const keys[] = {"name",
                                     "mass_kg",
                                     "pitch_inertia_kg_m2",
                                     "cg_to_front_axle_m",
                                     "cg_to_rear_axle_m",
                                     "cg_height_m",
                                     "gravity_m_s2",
                                     "tyres",
                                     "aero",
                                     "motor",
                                     "transmission",
                                     "battery",
                                     "genset",
                                     "aux",
                                     "brakes",
                                     "controller",
                                     NULL};
  int rc = known(j, where, keys, err);
  if (!rc) rc = string(j, where, "name", p->name, sizeof p->name, err);
  if (!rc)
    rc = num(j, where, "mass_kg", &p->mass_kg, err) ||
         num(j, where, "pitch_inertia_kg_m2", &p->pitch_inertia_kg_m2, err) ||
         num(j, where, "cg_to_front_axle_m", &p->cg_to_front_m, err) ||
         num(j, where, "cg_to_rear_axle_m", &p->cg_to_rear_m, err) ||
         num(j, where, "cg_height_m", &p->cg_height_m, err) ||
         num(j, where, "gravity_m_s2", &p->gravity_m_s2, err);
  json_t* o = NULL;
  if (!rc && !(rc = object(j, where, "tyres", &o, err)) && o) {
    static const char* const tkeys[] = {"front", "rear", NULL};
    json_t *f = NULL, *r = NULL;
    sub(w, where, "tyres");
    rc = known(o, w, tkeys, err) || object(o, w, "front", &f, err) || object(o, w, "rear", &r, err);
    char w2[WHERE_LEN];
    if (!rc && f) {
      sub(w2, w, "front");
      rc = tyre_obj(f, w2, &p->front, err);
    }
    if (!rc && r) {
      sub(w2, w, "rear");
      rc = tyre_obj(r, w2, &p->rear, err);
    }
  }
  if (!rc && !(rc = object(j, where, "aero", &o, err)) && o) {
    static const char* const akeys[] = {"drag_coefficient", "frontal_area_m2", "air_density_kg_m3",
                                        "height_m", NULL};
    sub(w, where, "aero");
    rc = known(o, w, akeys, err) || num(o, w, "drag_coefficient", &p->drag_coefficient, err) ||
         num(o, w, "frontal_area_m2", &p->frontal_area_m2, err) ||
         num(o, w, "air_density_kg_m3", &p->air_density_kg_m3, err) ||
         num(o, w, "height_m", &p->drag_height_m, err);
  }
  if (!rc && !(rc = object(j, where, "motor", &o, err)) && o) {
    sub(w, where, "motor");
    rc = motor_obj(o, w, &p->motor, err);
  }
  if (!rc && !(rc = object(j, where, "transmission", &o, err)) && o) {
    sub(w, where, "transmission");
    rc = gearbox_obj(o, w, &p->gearbox, err);
  }
  if (!rc && !(rc = object(j, where, "battery", &o, err)) && o) {
    sub(w, where, "battery");
    rc = battery_obj(o, w, &p->battery, err);
  }
  if (!rc) {
    json_t* g = json_object_get(j, "genset");
    if (g && json_is_null(g)) {
      p->has_genset = 0;
    } else if (!(rc = object(j, where, "genset", &o, err)) && o) {
      sub(w, where, "genset");
      p->has_genset = 1;
      rc = genset_obj(o, w, &p->genset, err);
    }
  }
  if (!rc && !(rc = object(j, where, "aux", &o, err)) && o) {
    sub(w, where, "aux");
    rc = aux_obj(o, w, &p->aux, err);
  }
  if (!rc && !(rc = object(j, where, "brakes", &o, err)) && o) {
    static const char* const bkeys[] = {"max_torque_N_m", "front_share", "fade_speed_m_s", NULL};
    sub(w, where, "brakes");
    rc = known(o, w, bkeys, err) || num(o, w, "max_torque_N_m", &p->brake_torque_max_N_m, err) ||
         num(o, w, "front_share", &p->brake_front_share, err) ||
         num(o, w, "fade_speed_m_s", &p->brake_speed_m_s, err);
  }
  if (!rc && !(rc = object(j, where, "controller", &o, err)) && o) {
    static const char* const ckeys[] = {"kp_N_s_m",           "ki_N_m",
                                        "kd_N_s2_m",          "derivative_filter_s",
                                        "current_gain_ohm",   "regen_fade_speed_m_s",
                                        "speed_deadband_m_s", NULL};
    sub(w, where, "controller");
    rc = known(o, w, ckeys, err) || num(o, w, "kp_N_s_m", &p->control.kp_N_s_m, err) ||
         num(o, w, "ki_N_m", &p->control.ki_N_m, err) ||
         num(o, w, "kd_N_s2_m", &p->control.kd_N_s2_m, err) ||
         num(o, w, "derivative_filter_s", &p->control.derivative_filter_s, err) ||
         num(o, w, "current_gain_ohm", &p->current_gain_ohm, err) ||
         num(o, w, "regen_fade_speed_m_s", &p->regen_fade_speed_m_s, err) ||
         num(o, w, "speed_deadband_m_s", &p->control.speed_deadband_m_s, err);
  }
  json_decref(j);
  if (rc) return file_where(err, where, err && err->code ? err->code : TV_ERR_INVALID);
  tv_ev_road_feedforward(p, 0);
  // the checks that need the whole vehicle
  rc = tv_ev_road_validate(p, err);
  if (rc) {
    char m[TV_ERROR_LEN];
    snprintf(m, sizeof m, "%s", err ? err->msg : "");
    tv_error_set(err, rc, "%s: %s", where, m);
  }
  return rc;
}

/* ------------------------------------------------------------------ rover drive */

int tv_ev_rover_load(const char* path, tvEvRoverParams* p, tvError* err) {
  *p = tv_ev_rover_default();
  json_t* j = load_file(path, err);
  if (!j) return TV_ERR_FORMAT;
  char where[WHERE_LEN], w[WHERE_LEN];
  snprintf(where, sizeof where, "%.150s", base_name(path));
  static const char* const keys[] = {"n_wheels",         "motor",       "gear",
                                     "battery",          "solar",       "aux",
                                     "wheel_controller", "initial_soc", NULL};
  int rc = known(j, where, keys, err) || integer(j, where, "n_wheels", &p->n_wheels, err) ||
           num(j, where, "initial_soc", &p->soc0, err);
  json_t* o = NULL;
  if (!rc && !(rc = object(j, where, "motor", &o, err)) && o) {
    sub(w, where, "motor");
    rc = motor_obj(o, w, &p->motor, err);
  }
  if (!rc && !(rc = object(j, where, "gear", &o, err)) && o) {
    static const char* const gkeys[] = {"ratio", "efficiency", "inertia_kg_m2", "blend_power_W",
                                        NULL};
    sub(w, where, "gear");
    rc = known(o, w, gkeys, err) || num(o, w, "ratio", &p->gear_ratio, err) ||
         num(o, w, "efficiency", &p->gear_efficiency, err) ||
         num(o, w, "inertia_kg_m2", &p->gear_inertia_kg_m2, err) ||
         num(o, w, "blend_power_W", &p->gear_blend_power_W, err);
  }
  if (!rc && !(rc = object(j, where, "battery", &o, err)) && o) {
    sub(w, where, "battery");
    rc = battery_obj(o, w, &p->battery, err);
  }
  if (!rc && !(rc = object(j, where, "solar", &o, err)) && o) {
    sub(w, where, "solar");
    rc = solar_obj(o, w, &p->solar, err);
  }
  if (!rc && !(rc = object(j, where, "aux", &o, err)) && o) {
    sub(w, where, "aux");
    rc = aux_obj(o, w, &p->aux, err);
  }
  if (!rc && !(rc = object(j, where, "wheel_controller", &o, err)) && o) {
    static const char* const ckeys[] = {"kp_V_s_rad", "ki_V_rad", "voltage_max_V", "feedforward",
                                        NULL};
    sub(w, where, "wheel_controller");
    rc = known(o, w, ckeys, err) || num(o, w, "kp_V_s_rad", &p->pi.kp_V_s_rad, err) ||
         num(o, w, "ki_V_rad", &p->pi.ki_V_rad, err) ||
         num(o, w, "voltage_max_V", &p->pi.voltage_max_V, err) ||
         boolean(o, w, "feedforward", &p->pi.feedforward, err);
  }
  json_decref(j);
  if (rc) return file_where(err, where, err && err->code ? err->code : TV_ERR_INVALID);
  return file_where(err, where, tv_ev_rover_validate(p, where, err));
}

/* ------------------------------------------------------------------ drive scenario */

tvEvDriveScenario tv_ev_drive_scenario_default(void) {
  tvEvDriveScenario s;
  memset(&s, 0, sizeof s);
  s.repeat = 1;
  s.interp = TV_EV_INTERP_PCHIP;
  s.soc0 = 0.7;
  s.rtol = 1e-6;
  s.output_dt_s = 0.1;
  s.extra_time_s = 0.0;
  snprintf(s.cycle, sizeof s.cycle, "hwfet");
  return s;
}

/* path relative to the folder of `file` (absolute paths stay) */
static void relative_to(const char* file, const char* rel, char* out, size_t n) {
  const char* slash = strrchr(file, '/');
  if (rel[0] == '/' || !slash)
    snprintf(out, n, "%s", rel);
  else
    snprintf(out, n, "%.*s/%s", (int)(slash - file), file, rel);
}

int tv_ev_drive_scenario_load(const char* path, tvEvDriveScenario* s, tvError* err) {
  *s = tv_ev_drive_scenario_default();
  json_t* j = load_file(path, err);
  if (!j) return TV_ERR_FORMAT;
  char where[WHERE_LEN];
  snprintf(where, sizeof where, "%.150s", base_name(path));
  static const char* const keys[] = {"vehicle",      "cycle",     "repeat", "interpolation",
                                     "initial_soc",  "genset_on", "rtol",   "output_rate_hz",
                                     "extra_time_s", "grade",     NULL};
  char veh[1024] = "", cyc[1024] = "", interp[16] = "";
  double rate = 0;
  int rc = known(j, where, keys, err) || string(j, where, "vehicle", veh, sizeof veh, err) ||
           string(j, where, "cycle", cyc, sizeof cyc, err) ||
           integer(j, where, "repeat", &s->repeat, err) ||
           string(j, where, "interpolation", interp, sizeof interp, err) ||
           num(j, where, "initial_soc", &s->soc0, err) ||
           boolean(j, where, "genset_on", &s->genset_on0, err) ||
           num(j, where, "rtol", &s->rtol, err) || num(j, where, "output_rate_hz", &rate, err) ||
           num(j, where, "extra_time_s", &s->extra_time_s, err);
  if (!rc && veh[0]) relative_to(path, veh, s->vehicle_path, sizeof s->vehicle_path);
  if (!rc && cyc[0]) {
    // a bare name (no slash, no dot) is a standard cycle; anything else a file next to us
    if (strchr(cyc, '/') || strchr(cyc, '.'))
      relative_to(path, cyc, s->cycle, sizeof s->cycle);
    else
      snprintf(s->cycle, sizeof s->cycle, "%s", cyc);
  }
  if (!rc && interp[0]) {
    if (strcmp(interp, "pchip") == 0)
      s->interp = TV_EV_INTERP_PCHIP;
    else if (strcmp(interp, "linear") == 0)
      s->interp = TV_EV_INTERP_LINEAR;
    else
      rc = tv_error_set(err, TV_ERR_INVALID, "%s.interpolation: '%s', expected pchip or linear",
                        where, interp);
  }
  if (!rc && rate != 0) {
    if (!(rate > 0 && rate <= 1000))
      rc = tv_error_set(err, TV_ERR_INVALID, "%s.output_rate_hz: %g, expected 0 to 1000", where,
                        rate);
    else
      s->output_dt_s = 1.0 / rate;
  }
  if (!rc && (s->repeat < 1 || s->repeat > 1000))
    rc = tv_error_set(err, TV_ERR_INVALID, "%s.repeat: %d, expected 1 to 1000", where, s->repeat);
  if (!rc && !(s->soc0 >= 0 && s->soc0 <= 1))
    rc = tv_error_set(err, TV_ERR_INVALID, "%s.initial_soc: %g, expected 0 to 1", where, s->soc0);
  if (!rc && !(s->rtol >= 1e-12 && s->rtol <= 1e-2))
    rc = tv_error_set(err, TV_ERR_INVALID, "%s.rtol: %g, expected 1e-12 to 1e-2", where, s->rtol);
  if (!rc && !(s->extra_time_s >= 0))
    rc = tv_error_set(err, TV_ERR_INVALID, "%s.extra_time_s: %g, expected >= 0", where,
                      s->extra_time_s);
  json_t* g = NULL;
  if (!rc && !(rc = object(j, where, "grade", &g, err)) && g) {
    static const char* const gkeys[] = {"distance_m", "grade_percent", NULL};
    char w[WHERE_LEN];
    sub(w, where, "grade");
    json_t* a = json_object_get(g, "distance_m");
    json_t* b = json_object_get(g, "grade_percent");
    int na = 0, nb = 0;
    rc = known(g, w, gkeys, err);
    if (!rc && (!a || !b))
      rc = tv_error_set(err, TV_ERR_INVALID, "%s: needs distance_m and grade_percent", w);
    if (!rc)
      rc = numbers(a, w, "distance_m", s->grade.s, TV_EV_TABLE_MAX, &na, err) ||
           numbers(b, w, "grade_percent", s->grade.grade, TV_EV_TABLE_MAX, &nb, err);
    if (!rc && na != nb)
      rc = tv_error_set(err, TV_ERR_INVALID, "%s: %d distances but %d grades", w, na, nb);
    if (!rc) {
      s->grade.n = na;
      for (int k = 0; k < na; k++) s->grade.grade[k] *= 0.01;
      rc = tv_ev_grade_validate(&s->grade, w, err);
    }
  }
  json_decref(j);
  return rc ? file_where(err, where, err && err->code ? err->code : TV_ERR_INVALID) : TV_OK;
}

/* ------------------------------------------------------------------ linear graphs */

/* a ["from", "to"] pair */
static int pair(json_t* o, const char* where, const char* key, const char** a, const char** b,
                tvError* err) {
  json_t* v = json_object_get(o, key);
  if (!v || !json_is_array(v) || json_array_size(v) != 2 || !json_is_string(json_array_get(v, 0)) ||
      !json_is_string(json_array_get(v, 1)))
    return tv_error_set(err, TV_ERR_INVALID, "%s.%s: expected [\"node\", \"node\"]", where, key);
  *a = json_string_value(json_array_get(v, 0));
  *b = json_string_value(json_array_get(v, 1));
  return TV_OK;
}

typedef struct EdgeKind {
  const char* type;
  tvEvElementType el;
  tvEvDomain dom;
  const char* value_key;   /* the law's constant */
  const char* initial_key; /* a state's initial value */
  int inverse;             /* springs: the law takes 1 / stiffness */
  int source;              /* may take "input" instead of a value */
} EdgeKind;

static const EdgeKind kinds[] = {
    {"resistor", TV_EV_RESISTOR, TV_EV_ELECTRICAL, "resistance_ohm", NULL, 0, 0},
    {"capacitor", TV_EV_CAPACITOR, TV_EV_ELECTRICAL, "capacitance_F", "initial_voltage_V", 0, 0},
    {"inductor", TV_EV_INDUCTOR, TV_EV_ELECTRICAL, "inductance_H", "initial_current_A", 0, 0},
    {"voltage_source", TV_EV_ACROSS_SOURCE, TV_EV_ELECTRICAL, "voltage_V", NULL, 0, 1},
    {"current_source", TV_EV_THROUGH_SOURCE, TV_EV_ELECTRICAL, "current_A", NULL, 0, 1},
    {"inertia", TV_EV_CAPACITOR, TV_EV_ROTATIONAL, "inertia_kg_m2", "initial_speed_rad_s", 0, 0},
    {"damper", TV_EV_DAMPER, TV_EV_ROTATIONAL, "damping_N_m_s_rad", NULL, 0, 0},
    {"spring", TV_EV_INDUCTOR, TV_EV_ROTATIONAL, "stiffness_N_m_rad", "initial_torque_N_m", 1, 0},
    {"torque_source", TV_EV_THROUGH_SOURCE, TV_EV_ROTATIONAL, "torque_N_m", NULL, 0, 1},
    {"speed_source", TV_EV_ACROSS_SOURCE, TV_EV_ROTATIONAL, "speed_rad_s", NULL, 0, 1},
    {"mass", TV_EV_CAPACITOR, TV_EV_TRANSLATIONAL, "mass_kg", "initial_speed_m_s", 0, 0},
    {"translational_damper", TV_EV_DAMPER, TV_EV_TRANSLATIONAL, "damping_N_s_m", NULL, 0, 0},
    {"translational_spring", TV_EV_INDUCTOR, TV_EV_TRANSLATIONAL, "stiffness_N_m",
     "initial_force_N", 1, 0},
    {"force_source", TV_EV_THROUGH_SOURCE, TV_EV_TRANSLATIONAL, "force_N", NULL, 0, 1},
    {"velocity_source", TV_EV_ACROSS_SOURCE, TV_EV_TRANSLATIONAL, "speed_m_s", NULL, 0, 1},
};

static int domain_of(const char* s, tvEvDomain* d) {
  if (strcmp(s, "electrical") == 0)
    *d = TV_EV_ELECTRICAL;
  else if (strcmp(s, "rotational") == 0)
    *d = TV_EV_ROTATIONAL;
  else if (strcmp(s, "translational") == 0)
    *d = TV_EV_TRANSLATIONAL;
  else
    return -1;
  return 0;
}

static int graph_edge(tvEvGraph* g, json_t* e, const char* w, tvError* err) {
  char type[32] = "", name[64] = "";
  if (string(e, w, "type", type, sizeof type, err) || string(e, w, "name", name, sizeof name, err))
    return TV_ERR_INVALID;
  if (!type[0]) return tv_error_set(err, TV_ERR_INVALID, "%s.type: missing", w);
  if (!name[0]) return tv_error_set(err, TV_ERR_INVALID, "%s.name: missing", w);
  // one-port elements
  for (size_t k = 0; k < sizeof kinds / sizeof kinds[0]; k++) {
    const EdgeKind* K = &kinds[k];
    if (strcmp(type, K->type) != 0) continue;
    const char* keys[8] = {"type", "name", "from", "to", K->value_key, NULL, NULL, NULL};
    int nk = 5;
    if (K->initial_key) keys[nk++] = K->initial_key;
    if (K->source) keys[nk++] = "input";
    if (K->el == TV_EV_DAMPER) {
      keys[nk++] = "coulomb_N_m";
      keys[nk++] = "coulomb_speed_rad_s";
    }
    if (known(e, w, keys, err)) return TV_ERR_INVALID;
    json_t* f = json_object_get(e, "from");
    json_t* t = json_object_get(e, "to");
    if (!json_is_string(f) || !json_is_string(t))
      return tv_error_set(err, TV_ERR_INVALID, "%s: '%s' needs from and to (node names)", w, name);
    tvEvElement el =
        tv_ev_element(K->el, name, K->dom, json_string_value(f), json_string_value(t), NAN);
    if (num(e, w, K->value_key, &el.value, err)) return TV_ERR_INVALID;
    if (K->initial_key && num(e, w, K->initial_key, &el.initial, err)) return TV_ERR_INVALID;
    if (K->source && integer(e, w, "input", &el.input, err)) return TV_ERR_INVALID;
    if (K->el == TV_EV_DAMPER) {
      if (num(e, w, "coulomb_N_m", &el.coulomb, err) ||
          num(e, w, "coulomb_speed_rad_s", &el.coulomb_speed, err))
        return TV_ERR_INVALID;
      if (isnan(el.value)) el.value = 0.0;
    }
    if (el.input >= 0 && isnan(el.value)) el.value = 0.0;
    if (isnan(el.value))
      return tv_error_set(err, TV_ERR_INVALID, "%s.%s: missing", w, K->value_key);
    if (K->inverse) {
      if (!(el.value > 0))
        return tv_error_set(err, TV_ERR_INVALID, "%s.%s: %g, expected > 0", w, K->value_key,
                            el.value);
      el.value = 1.0 / el.value;
    }
    int rc = tv_ev_graph_add(g, &el, err);
    return rc < 0 ? rc : TV_OK;
  }
  // two-ports and subgraphs
  if (strcmp(type, "gear") == 0 || strcmp(type, "transformer") == 0 || strcmp(type, "wheel") == 0 ||
      strcmp(type, "transducer") == 0 || strcmp(type, "gyrator") == 0) {
    int gear = strcmp(type, "gear") == 0, tr = strcmp(type, "transformer") == 0,
        wheel = strcmp(type, "wheel") == 0;
    const char* ka = gear ? "input" : tr ? "primary" : wheel ? "axle" : "a";
    const char* kb = gear ? "output" : tr ? "secondary" : wheel ? "ground" : "b";
    const char* kv = wheel ? "radius_m" : "ratio";
    const char* keys[] = {"type", "name", ka, kb, kv, "domain_a", "domain_b", NULL};
    if (known(e, w, keys, err)) return TV_ERR_INVALID;
    tvEvElement el = tv_ev_element(strcmp(type, "gyrator") == 0 ? TV_EV_GYRATOR : TV_EV_TRANSDUCER,
                                   name, TV_EV_ROTATIONAL, NULL, NULL, NAN);
    if (pair(e, w, ka, &el.from, &el.to, err) || pair(e, w, kb, &el.from_b, &el.to_b, err) ||
        num(e, w, kv, &el.value, err))
      return TV_ERR_INVALID;
    if (isnan(el.value)) return tv_error_set(err, TV_ERR_INVALID, "%s.%s: missing", w, kv);
    char na[80], nb[80];
    if (gear || tr || wheel) {
      snprintf(na, sizeof na, "%s.%s", name, gear ? "in" : tr ? "primary" : "axle");
      snprintf(nb, sizeof nb, "%s.%s", name, gear ? "out" : tr ? "secondary" : "ground");
      el.name = na;
      el.name_b = nb;
    }
    if (tr) el.domain = el.domain_b = TV_EV_ELECTRICAL;
    if (wheel) {
      // omega = v / r: across x_a = (1/r) x_b, force = torque / r
      if (!(el.value > 0))
        return tv_error_set(err, TV_ERR_INVALID, "%s.radius_m: %g, expected > 0", w, el.value);
      el.value = 1.0 / el.value;
      el.domain_b = TV_EV_TRANSLATIONAL;
    }
    char da[32] = "", db[32] = "";
    if (string(e, w, "domain_a", da, sizeof da, err) ||
        string(e, w, "domain_b", db, sizeof db, err))
      return TV_ERR_INVALID;
    if (da[0] && domain_of(da, &el.domain))
      return tv_error_set(err, TV_ERR_INVALID,
                          "%s.domain_a: '%s', expected electrical, rotational or translational", w,
                          da);
    if (db[0] && domain_of(db, &el.domain_b))
      return tv_error_set(err, TV_ERR_INVALID,
                          "%s.domain_b: '%s', expected electrical, rotational or translational", w,
                          db);
    int rc = tv_ev_graph_add(g, &el, err);
    return rc < 0 ? rc : TV_OK;
  }
  if (strcmp(type, "dc_motor") == 0) {
    static const char* const keys[] = {"type", "name", "terminals", "shaft", "motor", NULL};
    const char *p, *n, *s, *r;
    json_t* m;
    if (known(e, w, keys, err) || pair(e, w, "terminals", &p, &n, err) ||
        pair(e, w, "shaft", &s, &r, err) || object(e, w, "motor", &m, err))
      return TV_ERR_INVALID;
    if (!m) return tv_error_set(err, TV_ERR_INVALID, "%s.motor: missing", w);
    tvEvMotorParams mp = tv_ev_motor_default();
    mp.inertia_kg_m2 = 0.0;
    char w2[WHERE_LEN];
    sub(w2, w, "motor");
    if (motor_obj(m, w2, &mp, err)) return TV_ERR_INVALID;
    return tv_ev_graph_add_motor(g, name, p, n, s, r, &mp, err);
  }
  if (strcmp(type, "battery") == 0) {
    static const char* const keys[] = {"type", "name", "terminals", "battery", "initial_soc", NULL};
    const char *p, *n;
    json_t* b;
    double soc0 = 1.0;
    if (known(e, w, keys, err) || pair(e, w, "terminals", &p, &n, err) ||
        object(e, w, "battery", &b, err) || num(e, w, "initial_soc", &soc0, err))
      return TV_ERR_INVALID;
    tvEvBatteryParams bp = tv_ev_battery_default();
    if (b) {
      char w2[WHERE_LEN];
      sub(w2, w, "battery");
      if (battery_obj(b, w2, &bp, err)) return TV_ERR_INVALID;
    }
    return tv_ev_graph_add_battery(g, name, p, n, &bp, soc0, err);
  }
  return tv_error_set(err, TV_ERR_INVALID,
                      "%s.type: '%s', expected resistor, capacitor, inductor, voltage_source, "
                      "current_source, inertia, damper, spring, torque_source, speed_source, mass, "
                      "gear, transformer, wheel, transducer, gyrator, dc_motor or battery",
                      w, type);
}

static tvEvGraph* graph_from(json_t* j, const char* where, tvError* err) {
  static const char* const keys[] = {"name", "edges", NULL};
  char name[64] = "";
  if (known(j, where, keys, err) || string(j, where, "name", name, sizeof name, err)) return NULL;
  json_t* edges = json_object_get(j, "edges");
  if (!json_is_array(edges) || json_array_size(edges) == 0) {
    tv_error_set(err, TV_ERR_INVALID, "%s.edges: expected a non-empty array", where);
    return NULL;
  }
  tvEvGraph* g = tv_ev_graph_create(name[0] ? name : where);
  if (!g) {
    tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", where);
    return NULL;
  }
  for (size_t k = 0; k < json_array_size(edges); k++) {
    char w[WHERE_LEN];
    snprintf(w, sizeof w, "%.120s.edges[%zu]", where, k);
    json_t* e = json_array_get(edges, k);
    int rc = json_is_object(e) ? graph_edge(g, e, w, err)
                               : tv_error_set(err, TV_ERR_INVALID, "%s: expected an object", w);
    if (rc) {
      tv_ev_graph_destroy(g);
      return NULL;
    }
  }
  if (tv_ev_graph_commit(g, err)) {
    tv_ev_graph_destroy(g);
    return NULL;
  }
  return g;
}

tvEvGraph* tv_ev_graph_parse(const char* json_text, const char* where, tvError* err) {
  json_t* j = parse_text(json_text, where, err);
  if (!j) return NULL;
  tvEvGraph* g = graph_from(j, where, err);
  json_decref(j);
  return g;
}

tvEvGraph* tv_ev_graph_load(const char* path, tvError* err) {
  json_t* j = load_file(path, err);
  if (!j) return NULL;
  tvEvGraph* g = graph_from(j, base_name(path), err);
  if (!g) file_where(err, base_name(path), TV_ERR_INVALID);
  json_decref(j);
  return g;
}
