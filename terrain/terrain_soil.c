/* terrain_soil.c: Bekker soil sets, the column pressure-sinkage law, soil state layers and
 * the deposit of displaced soil with its angle of repose. */
#include <jansson.h>
#include <math.h>
#include <pthread.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "terrain_internal.h"
#include "tv_soil.h"

#define DEG (TV_PI / 180.0)

/* Wong, Theory of Ground Vehicles, table 2.3 (k_c kN/m^(n+1), k_phi kN/m^(n+2), c kPa, phi deg);
 * K is not in that table: typical shear moduli (sand 1.5-2.5 cm, loam 1-1.5 cm, clay 0.6-1 cm,
 * the lunar 1.8 cm of the Apollo roving-vehicle studies); densities and repose angles typical */
typedef struct Named {
  const char* name;
  double n, kc_kN, kphi_kN, c_kPa, phi_deg, K_m, density, repose_deg;
} Named;

static const Named named[] = {
    {"dry_sand", 1.1, 0.99, 1528.43, 1.04, 28.0, 0.025, 1600, 32},
    {"sandy_loam_15", 0.7, 5.27, 1515.04, 1.72, 29.0, 0.015, 1700, 35},
    {"sandy_loam_22", 0.2, 2.56, 43.12, 1.38, 38.0, 0.015, 1750, 38},
    {"clayey_soil", 0.5, 13.19, 692.15, 4.14, 13.0, 0.01, 1800, 30},
    {"heavy_clay", 0.13, 12.70, 1555.95, 68.95, 34.0, 0.006, 1900, 40},
    {"lete_sand", 0.79, 102.0, 5301.0, 1.3, 31.1, 0.0115, 1600, 33},
    {"snow", 1.6, 4.37, 196.72, 1.03, 19.7, 0.04, 400, 30},
    {"lunar_nominal", 1.0, 1.4, 820.0, 0.17, 35.0, 0.018, 1600, 38},
    /* the seed's appendix B: k_c 5 270, k_phi 1 515 040 (SI), c 0, phi 0.722 rad, K 1.49 as
     * printed (its unit is given as m: a very gradual shear curve) */
    {"seed_b", 0.7, 5.27, 1515.04, 0.0, 0.722 / DEG, 1.49, 1700, 35},
};

static const char* const names[] = {
    "dry_sand", "sandy_loam_15", "sandy_loam_22", "clayey_soil", "heavy_clay", "lete_sand",
    "snow",     "lunar_nominal", "seed_b",        "rock",        NULL};

const char* const* tv_soil_names(void) {
  return names;
}

/* defaults shared by every set */
static void defaults(tvSoilParams* s) {
  memset(s, 0, sizeof *s);
  s->Ke = 2e9;           /* Pa/m: near the rigid-plastic limit of Bekker's closed forms (README) */
  s->slip_sinkage = 1.0; /* Lyasko's slip sinkage in full (tv_soil_slip_factor) */
  s->bulldoze = 0.3;     /* used only when bulldozing is on */
}

int tv_soil_named(const char* name, tvSoilParams* out, tvError* err) {
  if (strcmp(name, "rock") == 0) {
    defaults(out);
    snprintf(out->name, sizeof out->name, "rock");
    out->n = 1.0;
    out->kc = 0.0;
    out->kphi = 1e9;
    out->c = 0.0;
    out->phi = 35 * DEG;
    out->K = 0.001;
    out->Ke = 1e9;
    out->density = 2700;
    out->repose = 45 * DEG;
    out->slip_sinkage = 0.0;
    out->rigid = 1;
    return TV_OK;
  }
  for (size_t k = 0; k < sizeof named / sizeof named[0]; k++) {
    const Named* m = &named[k];
    if (strcmp(m->name, name) != 0) continue;
    defaults(out);
    snprintf(out->name, sizeof out->name, "%s", m->name);
    out->n = m->n;
    out->kc = m->kc_kN * 1e3;
    out->kphi = m->kphi_kN * 1e3;
    out->c = m->c_kPa * 1e3;
    out->phi = m->phi_deg * DEG;
    out->K = m->K_m;
    out->density = m->density;
    out->repose = m->repose_deg * DEG;
    return TV_OK;
  }
  char list[512] = "";
  for (int k = 0; names[k]; k++) {
    strcat(list, k ? ", " : "");
    strcat(list, names[k]);
  }
  return tv_error_set(err, TV_ERR_INVALID, "soil '%s': unknown, expected one of %s", name, list);
}

int tv_soil_check(const tvSoilParams* s, tvError* err) {
  const char* nm = s->name[0] ? s->name : "soil";
  if (!(s->n > 0 && s->n < 3))
    return tv_error_set(err, TV_ERR_INVALID, "%s: n=%g, expected 0 < n < 3", nm, s->n);
  if (!(s->kc >= 0) || !isfinite(s->kc))
    return tv_error_set(err, TV_ERR_INVALID, "%s: kc=%g N/m^(n+1), expected >= 0", nm, s->kc);
  if (!(s->kphi > 0) || !isfinite(s->kphi))
    return tv_error_set(err, TV_ERR_INVALID, "%s: kphi=%g N/m^(n+2), expected > 0", nm, s->kphi);
  if (!(s->c >= 0) || !isfinite(s->c))
    return tv_error_set(err, TV_ERR_INVALID, "%s: c=%g Pa, expected >= 0", nm, s->c);
  if (!(s->phi > 0 && s->phi < 0.5 * TV_PI))
    return tv_error_set(err, TV_ERR_INVALID,
                        "%s: phi=%g rad (%g deg), expected a friction angle between 0 and 90 deg",
                        nm, s->phi, s->phi / DEG);
  if (!(s->K > 0) || !isfinite(s->K))
    return tv_error_set(err, TV_ERR_INVALID, "%s: K=%g m, expected > 0", nm, s->K);
  if (!(s->Ke > 0) || !isfinite(s->Ke))
    return tv_error_set(err, TV_ERR_INVALID, "%s: Ke=%g Pa/m, expected > 0", nm, s->Ke);
  if (!(s->density > 0) || !isfinite(s->density))
    return tv_error_set(err, TV_ERR_INVALID, "%s: density=%g kg/m^3, expected > 0", nm, s->density);
  if (!(s->repose > 0 && s->repose < 0.5 * TV_PI))
    return tv_error_set(err, TV_ERR_INVALID, "%s: repose=%g rad, expected between 0 and 90 deg", nm,
                        s->repose);
  if (!(s->slip_sinkage >= 0 && s->slip_sinkage <= 1))
    return tv_error_set(err, TV_ERR_INVALID, "%s: slip_sinkage=%g, expected 0 to 1", nm,
                        s->slip_sinkage);
  if (!(s->bulldoze >= 0 && s->bulldoze <= 1))
    return tv_error_set(err, TV_ERR_INVALID, "%s: bulldoze=%g, expected 0 to 1", nm, s->bulldoze);
  return TV_OK;
}

/* a number field: absent leaves *out; present must be a finite number */
static int num_field(json_t* o, const char* key, double scale, double* out, const char* where,
                     tvError* err) {
  json_t* v = json_object_get(o, key);
  if (!v) return TV_OK;
  if (!json_is_number(v))
    return tv_error_set(err, TV_ERR_INVALID, "%s: field '%s' must be a number", where, key);
  double x = json_number_value(v);
  if (!isfinite(x))
    return tv_error_set(err, TV_ERR_INVALID, "%s: field '%s' is not finite", where, key);
  *out = x * scale;
  return TV_OK;
}

int tv_soil_from_json_text(const char* text, const char* where, tvSoilParams* out, tvError* err) {
  json_error_t je;
  json_t* o = json_loads(text, 0, &je);
  if (!o) return tv_error_set(err, TV_ERR_FORMAT, "%s: line %d: %s", where, je.line, je.text);
  int rc = TV_OK;
  if (!json_is_object(o)) {
    rc = tv_error_set(err, TV_ERR_FORMAT, "%s: expected a JSON object", where);
    goto done;
  }
  static const char* const known[] = {"name",         "base",    "n",          "kc_kN",
                                      "kphi_kN",      "c_kPa",   "phi_deg",    "K_m",
                                      "Ke_MPa_per_m", "density", "repose_deg", "slip_sinkage",
                                      "bulldoze",     "rigid",   NULL};
  const char* key;
  json_t* val;
  json_object_foreach(o, key, val) {
    int ok = 0;
    for (int k = 0; known[k]; k++) ok |= strcmp(key, known[k]) == 0;
    if (!ok) {
      rc = tv_error_set(err, TV_ERR_INVALID, "%s: unknown field '%s'", where, key);
      goto done;
    }
  }
  json_t* base = json_object_get(o, "base");
  if (base) {
    if (!json_is_string(base)) {
      rc = tv_error_set(err, TV_ERR_INVALID, "%s: field 'base' must be a soil name", where);
      goto done;
    }
    if ((rc = tv_soil_named(json_string_value(base), out, err)) != TV_OK) goto done;
  } else {
    defaults(out);
    out->density = 1600;
    out->repose = 32 * DEG;
    out->K = 0.02;
  }
  json_t* name = json_object_get(o, "name");
  if (name && json_is_string(name))
    snprintf(out->name, sizeof out->name, "%s", json_string_value(name));
  if ((rc = num_field(o, "n", 1.0, &out->n, where, err)) ||
      (rc = num_field(o, "kc_kN", 1e3, &out->kc, where, err)) ||
      (rc = num_field(o, "kphi_kN", 1e3, &out->kphi, where, err)) ||
      (rc = num_field(o, "c_kPa", 1e3, &out->c, where, err)) ||
      (rc = num_field(o, "phi_deg", DEG, &out->phi, where, err)) ||
      (rc = num_field(o, "K_m", 1.0, &out->K, where, err)) ||
      (rc = num_field(o, "Ke_MPa_per_m", 1e6, &out->Ke, where, err)) ||
      (rc = num_field(o, "density", 1.0, &out->density, where, err)) ||
      (rc = num_field(o, "repose_deg", DEG, &out->repose, where, err)) ||
      (rc = num_field(o, "slip_sinkage", 1.0, &out->slip_sinkage, where, err)) ||
      (rc = num_field(o, "bulldoze", 1.0, &out->bulldoze, where, err)))
    goto done;
  json_t* rigid = json_object_get(o, "rigid");
  if (rigid) out->rigid = json_is_true(rigid);
  rc = tv_soil_check(out, err);
done:
  json_decref(o);
  return rc;
}

double tv_soil_modulus(const tvSoilParams* s, double b) {
  return s->kc / b + s->kphi;
}

double tv_soil_slip_factor(const tvSoilParams* s, double slip) {
  double i = fabs(slip);
  if (i > 0.95) i = 0.95; /* the law runs away as i -> 2; real wheels stop there too */
  return 1.0 + s->slip_sinkage * ((1.0 + i) / (1.0 - 0.5 * i) - 1.0);
}

/* the state layers a soil needs, with their types (height0 last: the undisturbed surface, a copy
 * of the heights when it is made) */
enum { ST_SOIL, ST_PLASTIC, ST_YIELD, ST_SHEAR_X, ST_SHEAR_Y, ST_SHEAR_STEP, ST_HEIGHT0 };
static const struct {
  const char* name;
  tvLayerType type;
} state_layers[] = {{"soil_id", TV_LAYER_U8},         {"plastic_sinkage", TV_LAYER_F32},
                    {"yield_pressure", TV_LAYER_F32}, {"shear_x", TV_LAYER_F32},
                    {"shear_y", TV_LAYER_F32},        {"shear_step", TV_LAYER_U32},
                    {"height0", TV_LAYER_F32}};
#define STATE_LAYERS (sizeof state_layers / sizeof state_layers[0])

/* where each state layer is among the terrain's (-1: not there), in one pass over them (their
 * names are unique), a name compared only where its first letter matches */
static void find_state_layers(const tvTerrain* t, int* at) {
  for (size_t s = 0; s < STATE_LAYERS; s++) at[s] = -1;
  for (int k = 0; k < t->nlayers; k++) {
    const char* name = t->layers[k].name;
    for (size_t s = 0; s < STATE_LAYERS; s++)
      if (name[0] == state_layers[s].name[0] && strcmp(name, state_layers[s].name) == 0) {
        at[s] = k;
        break;
      }
  }
}

/* each state layer's data (NULL: not there), in state_layers' order */
static void state_data(const tvTerrain* t, void** d) {
  int at[STATE_LAYERS];
  find_state_layers(t, at);
  for (size_t s = 0; s < STATE_LAYERS; s++) d[s] = at[s] >= 0 ? t->layers[at[s]].data : NULL;
}

int tv_soil_prepare(tvTerrain* t, tvError* err) {
  // all there already: nothing is handed out for writing (tv_terrain_edits stays)
  int at[STATE_LAYERS];
  find_state_layers(t, at);
  int ready = 1;
  for (size_t k = 0; k < STATE_LAYERS; k++)
    ready &= at[k] >= 0 && t->layers[at[k]].type == state_layers[k].type;
  if (ready) return TV_OK;
  for (size_t k = 0; k < ST_HEIGHT0; k++)
    if (!tv_terrain_add_layer(t, state_layers[k].name, state_layers[k].type, err))
      return err ? err->code : TV_ERR_NOMEM;
  if (!tv_terrain_layer(t, "height0", NULL)) {
    float* h0 = tv_terrain_add_layer(t, "height0", TV_LAYER_F32, err);
    if (!h0) return err ? err->code : TV_ERR_NOMEM;
    memcpy(h0, tv_terrain_heights_const(t),
           sizeof(float) * (size_t)t->grid.nx * (size_t)t->grid.ny);
  }
  return TV_OK;
}

void tv_soil_state(const tvTerrain* t, tvSoilState* st) {
  void* d[STATE_LAYERS];
  state_data(t, d);
  st->soil = d[ST_SOIL];
  st->plastic = d[ST_PLASTIC];
  st->yield = d[ST_YIELD];
  st->shear_x = d[ST_SHEAR_X];
  st->shear_y = d[ST_SHEAR_Y];
  st->shear_step = d[ST_SHEAR_STEP];
  st->height0 = d[ST_HEIGHT0];
}

void tv_soil_layers(tvTerrain* t, tvSoilLayers* sl) {
  void* d[STATE_LAYERS];
  state_data(t, d);
  // handed out for writing, as tv_terrain_layer does (one count of writes for them all)
  tv_terrain_touch(t);
  sl->plastic = d[ST_PLASTIC];
  sl->yield = d[ST_YIELD];
  sl->shear_x = d[ST_SHEAR_X];
  sl->shear_y = d[ST_SHEAR_Y];
  sl->shear_step = d[ST_SHEAR_STEP];
}

uint32_t tv_soil_step(const tvTerrain* t) {
  return t->soil_step;
}
void tv_soil_step_end(tvTerrain* t) {
  t->soil_step++;
}

/* the named rock, for tables without a rock of their own: set once, whichever thread asks
 * first (a commit batch's threads may ask at once) */
static tvSoilParams named_rock;
static pthread_once_t named_rock_once = PTHREAD_ONCE_INIT;
static void make_named_rock(void) {
  tv_soil_named("rock", &named_rock, NULL);
}

const tvSoilParams* tv_soil_lookup(const tvSoilTable* tab, int id) {
  if (id == TV_SOIL_ROCK) {
    if (tab->has_rock) return &tab->rock;
    pthread_once(&named_rock_once, make_named_rock);
    return &named_rock;
  }
  return &tab->soil[id < tab->count ? id : 0];
}

static int held_at(const uint8_t* held, const int32_t* hb, int32_t i, int32_t j) {
  if (!held || i < hb[0] || i > hb[2] || j < hb[1] || j > hb[3]) return 0;
  return held[(size_t)(j - hb[1]) * (size_t)(hb[2] - hb[0] + 1) + (size_t)(i - hb[0])] == 1;
}

/* slides reach at most two cells a sweep past the deposit's box, eight sweeps: the work mask
 * covers that much around it (and one more ring, the neighbours of what can change) */
#define SLIDE_SWEEPS 8
#define SLIDE_REACH (2 * SLIDE_SWEEPS + 2)

static void slide_region(const tvGrid* g, const int32_t* box, int32_t* rg) {
  rg[0] = box[0] - SLIDE_REACH > 0 ? box[0] - SLIDE_REACH : 0;
  rg[1] = box[1] - SLIDE_REACH > 0 ? box[1] - SLIDE_REACH : 0;
  rg[2] = box[2] + SLIDE_REACH < g->nx - 1 ? box[2] + SLIDE_REACH : g->nx - 1;
  rg[3] = box[3] + SLIDE_REACH < g->ny - 1 ? box[3] + SLIDE_REACH : g->ny - 1;
}

/* the work mask's cells per row: the slide region's and one more each side */
static size_t mask_row(const int32_t* rg) {
  return (size_t)(rg[2] - rg[0]) + 3;
}

size_t tv_soil_deposit_work(const tvTerrain* t, const int32_t* box) {
  int32_t rg[4];
  slide_region(&t->grid, box, rg);
  if (rg[0] > rg[2] || rg[1] > rg[3]) return 1;
  // a byte a cell over the region and a ring around it, the 8 bytes a row's scan reads ahead,
  // and a byte a row (its flag)
  size_t rows = (size_t)(rg[3] - rg[1] + 3);
  return mask_row(rg) * rows + 8 + rows;
}

/* per soil id, what the slides need: rigid, and the largest step a cell keeps */
typedef struct SlideSoil {
  uint8_t rigid[256];
  double limit[256], over[256]; /* over: the step that counts as steeper than the limit */
} SlideSoil;

static void slide_soil(SlideSoil* ss, const tvSoilTable* tab, double cell, int id) {
  const tvSoilParams* sp = tv_soil_lookup(tab, id);
  ss->rigid[id] = (uint8_t)(sp->rigid != 0);
  ss->limit[id] = cell * tan(sp->repose);
  ss->over[id] = ss->limit[id] * 1.0001;
}

/* the work mask: a state a cell over the slide region rg and a ring of fixed cells around it,
 * rows of `row` bytes (cell (rg[0], rg[1]) at at[row + 1]); and a flag a mask row, 0 where
 * none of its cells is open */
typedef struct SlideMask {
  uint8_t *at, *open;
  size_t row, rows;
  int32_t rg[4];
} SlideMask;

/* a cell's state: settled (it gave nothing at its last visit and no step from it has grown
 * since: it would give nothing), open (to be visited), fixed (it never gives nor takes: no
 * data, rigid or held, the held ones marked from the start; off the grid) */
enum { MASK_SETTLED = 0, MASK_OPEN = 1, MASK_FIXED = 2 };

/* what the slides of one deposit share */
typedef struct Slides {
  float* h;
  const uint8_t* ids;
  int32_t nx, ny;
  const uint8_t* held;
  const int32_t* hb;
  const SlideMask* mk; /* NULL: every cell is visited in every sweep */
  SlideSoil ss;
  double calm;    /* the least step any soil that gives counts as too steep */
  int32_t box[4]; /* what the slides changed so far */
} Slides;

/* every id's soil up front, as tv_soil_lookup has them: the table's own, its first for the
 * ids past it, the rock; and the least step any of them that is not rigid counts as too
 * steep: a cell none of whose steps down is deeper gives nothing, whatever its soil */
static void slide_soils(Slides* sl, const tvSoilTable* tab, double cell) {
  SlideSoil* ss = &sl->ss;
  int n = tab->count > 1 ? tab->count : 1;
  for (int id = 0; id < n; id++) slide_soil(ss, tab, cell, id);
  slide_soil(ss, tab, cell, TV_SOIL_ROCK);
  // (a loop each: the compiler fills them a vector at a time)
  memset(ss->rigid + n, ss->rigid[0], (size_t)(TV_SOIL_ROCK - n));
  for (int id = n; id < TV_SOIL_ROCK; id++) ss->limit[id] = ss->limit[0];
  for (int id = n; id < TV_SOIL_ROCK; id++) ss->over[id] = ss->over[0];
  sl->calm = INFINITY;
  for (int id = 0; id <= n; id++) {
    int s = id < n ? id : TV_SOIL_ROCK;
    if (!ss->rigid[s] && ss->over[s] < sl->calm) sl->calm = ss->over[s];
  }
}

/* the soil id of cell k */
static inline uint8_t slide_id(const Slides* sl, size_t k) {
  return sl->ids ? sl->ids[k] : 0;
}

/* the box of what the slides changed, grown to cell (i, j) */
static inline void grow_to(Slides* sl, int32_t i, int32_t j) {
  if (i < sl->box[0]) sl->box[0] = i;
  if (i > sl->box[2]) sl->box[2] = i;
  if (j < sl->box[1]) sl->box[1] = j;
  if (j > sl->box[3]) sl->box[3] = j;
}

/* the slide from cell k to its neighbour m at (ni, nj) when the step down to it is steeper
 * than `over` (no-data gives NaN and fails the test): half the excess over the repose step
 * `limit`, unless m is rigid or held. Returns whether it gave. */
static inline int slide_to(Slides* sl, size_t k, size_t m, int32_t ni, int32_t nj, double limit,
                           double over) {
  double step = (double)sl->h[k] - (double)sl->h[m];
  if (!(step > over) || sl->ss.rigid[slide_id(sl, m)] || held_at(sl->held, sl->hb, ni, nj))
    return 0;
  float move = (float)(0.5 * (step - limit));
  sl->h[k] -= move;
  sl->h[m] += move;
  grow_to(sl, ni, nj);
  return 1;
}

/* One visit of cell k at (i, j) without the work mask: its slides to each neighbour in turn
 * (+x, -x, +y, -y), each seeing the height the ones before left, unless it has no data or is
 * rigid or held. Returns whether it gave. */
static inline int visit(Slides* sl, int32_t i, int32_t j, size_t k) {
  if (!isfinite(sl->h[k])) return 0;
  uint8_t id = slide_id(sl, k);
  if (sl->ss.rigid[id] || held_at(sl->held, sl->hb, i, j)) return 0;
  double limit = sl->ss.limit[id], over = sl->ss.over[id];
  size_t nx = (size_t)sl->nx;
  int took = 0;
  if (i + 1 < sl->nx) took |= slide_to(sl, k, k + 1, i + 1, j, limit, over);
  if (i > 0) took |= slide_to(sl, k, k - 1, i - 1, j, limit, over);
  if (j + 1 < sl->ny) took |= slide_to(sl, k, k + nx, i, j + 1, limit, over);
  if (j > 0) took |= slide_to(sl, k, k - nx, i, j - 1, limit, over);
  return took;
}

/* whether no step down from cell k (of height hk, not on the grid's edge) is deeper than c:
 * none to its lowest neighbour (the step falls as the neighbour rises). No data among the
 * other neighbours is passed over here (it fails every test in the slides); where the cell or
 * its first neighbour has none, the test fails. */
static inline int calm_at(const float* h, size_t k, size_t nx, double hk, double c) {
  float lo = h[k + 1], n[3] = {h[k - 1], h[k + nx], h[k - nx]};
  for (int e = 0; e < 3; e++) lo = n[e] < lo ? n[e] : lo;
  return hk - lo <= c;
}

/* One visit of an open cell with the work mask: the cell at hp (its soil id at idp, NULL: no
 * ids; its state at sc), its neighbours hp[dh[e]] with states sc[dm[e]] in the slides' order
 * (+x, -x, +y, -y). Its slides as visit's, each seeing the height the ones before left (the
 * mask's ring stands for the grid's edges); then its neighbours' states when it gave, its own
 * when it did not. Returns the neighbours that took, a bit each. Edge (the grid's first or last
 * row): a neighbour is read only where its state lets it take; elsewhere every neighbour is
 * read, and the steps tested against the least any soil keeps first (most visited cells step
 * nowhere deeper; on the grid's first and last columns the test takes a cell of the row beside
 * for the missing neighbour, which can only make the lowest lower: a cell it finds calm is
 * calm; no data among the neighbours but the first is passed over, it fails every test in the
 * slides). */
__attribute__((always_inline)) static inline int visit_open(float* hp, uint8_t* sc,
                                                            const uint8_t* idp,
                                                            const ptrdiff_t* dh,
                                                            const ptrdiff_t* dm,
                                                            const SlideSoil* ss, double calm,
                                                            int edge, int tested) {
  float hk = hp[0];
  if (!edge && !tested) {
    float lo = hp[dh[0]];
    for (int e = 1; e < 4; e++) lo = hp[dh[e]] < lo ? hp[dh[e]] : lo;
    if ((double)hk - (double)lo <= calm) {
      *sc = MASK_SETTLED;
      return 0;
    }
  }
  uint8_t id = idp ? idp[0] : 0;
  if (!isfinite(hk) || ss->rigid[id]) {
    *sc = MASK_FIXED;
    return 0;
  }
  // the slides in turn: past a fixed neighbour (held, rigid as seen before, off the grid) and
  // a rigid one; half the excess over the repose step moves down
  double limit = ss->limit[id], over = ss->over[id], dk = hk;
  int took = 0;
  for (int e = 0; e < 4; e++) {
    if (edge && sc[dm[e]] == MASK_FIXED) continue;
    float hm = hp[dh[e]];
    double step = dk - (double)hm;
    if (!(step > over) || sc[dm[e]] == MASK_FIXED || ss->rigid[idp ? idp[dh[e]] : 0]) continue;
    float move = (float)(0.5 * (step - limit));
    hk -= move;
    dk = hk;
    hp[dh[e]] = hm + move;
    took |= 1 << e;
  }
  if (!took) {
    *sc = MASK_SETTLED;
    return 0;
  }
  hp[0] = hk;
  // a taker steps deeper to each of its neighbours: to be visited again; another neighbour
  // steps deeper only to this cell, and is to be visited again only when that step is now
  // deeper than any soil keeps
  for (int e = 0; e < 4; e++) {
    uint8_t* sm = sc + dm[e];
    if (took >> e & 1)
      *sm = MASK_OPEN;
    else if (*sm == MASK_SETTLED && (double)hp[dh[e]] - dk > calm)
      *sm = MASK_OPEN;
  }
  return took;
}

/* a sweep's cells of a row, from a0 to a1, and of them the ones off the grid's side edges,
 * from c0 to c1 (mask offsets from the region's first column; grid columns without a mask) */
typedef struct SweepSpan {
  int32_t a0, a1, c0, c1;
} SweepSpan;

static SweepSpan sweep_span(const Slides* sl, int32_t a0, int32_t a1, int32_t base) {
  SweepSpan s = {a0 - base, a1 - base, a0 > 1 ? a0 : 1, a1 < sl->nx - 2 ? a1 : sl->nx - 2};
  s.c0 -= base;
  s.c1 -= base;
  return s;
}

/* One sweep's visits, rows b0 to b1 of the span, every cell. Returns whether any gave. */
static int sweep(Slides* sl, SweepSpan sp, int32_t b0, int32_t b1) {
  const float* h = sl->h;
  size_t nx = (size_t)sl->nx;
  int moved = 0;
  for (int32_t j = b0; j <= b1; j++) {
    int inner = j > 0 && j < sl->ny - 1;
    for (int32_t i = sp.a0; i <= sp.a1; i++) {
      size_t k = (size_t)j * nx + (size_t)i;
      if (inner && i >= sp.c0 && i <= sp.c1 && calm_at(h, k, nx, h[k], sl->calm)) continue;
      moved |= visit(sl, i, j, k);
    }
  }
  return moved;
}

/* the cells to pass over from a mask row's cell o (its states sr) that is not open: those
 * before the first open one of the 8 from it (the open ones' low bit set), 8 when none is
 * (1 where the bytes are not read lowest first) */
static inline uint32_t pass_over(const uint8_t* sr, uint32_t o) {
  uint64_t v;
  memcpy(&v, sr + o, sizeof v);
  v &= 0x0101010101010101ull;
  if (!v) return 8;
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
  return (uint32_t)__builtin_ctzll(v) / 8;
#else
  return 1;
#endif
}

#if defined(__SSE2__) && defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
#include <emmintrin.h>
#define CALM_FOUR 1
/* visit_open's first test for the four cells from hp at once (their states from sc, the first
 * open; not on the grid's first or last row): the open ones that pass it before the first that
 * does not are settled, as their visits one by one would leave them (they change no height).
 * Returns that first one's offset, 4 when there is none. (min_ps keeps its second operand on
 * NaN and ties, as the visit's compare does; the steps compared in double as there; the open
 * states' low bits, a bit a cell, read lowest byte first.) */
static inline uint32_t calm_four(const float* hp, uint8_t* sc, ptrdiff_t nx, double calm) {
  __m128 hk = _mm_loadu_ps(hp);
  __m128 lo = _mm_min_ps(_mm_loadu_ps(hp - 1), _mm_loadu_ps(hp + 1));
  lo = _mm_min_ps(_mm_loadu_ps(hp + nx), lo);
  lo = _mm_min_ps(_mm_loadu_ps(hp - nx), lo);
  __m128d c = _mm_set1_pd(calm);
  __m128d d01 = _mm_sub_pd(_mm_cvtps_pd(hk), _mm_cvtps_pd(lo));
  __m128d d23 = _mm_sub_pd(_mm_cvtps_pd(_mm_movehl_ps(hk, hk)), _mm_cvtps_pd(_mm_movehl_ps(lo, lo)));
  int quiet = _mm_movemask_pd(_mm_cmple_pd(d01, c)) | _mm_movemask_pd(_mm_cmple_pd(d23, c)) << 2;
  uint32_t w;
  memcpy(&w, sc, sizeof w);
  uint32_t x = w & 0x01010101u;
  int give = (int)((x | x >> 7 | x >> 14 | x >> 21) & 15u) & ~quiet;
  uint32_t e = give ? (uint32_t)__builtin_ctz((unsigned)give) : 4;
  w &= ~(e == 4 ? 0x01010101u : 0x01010101u & ((1u << (8 * e)) - 1));
  memcpy(sc, &w, sizeof w);
  return e;
}
#endif

/* One row's visits in a sweep with the work mask: the open cells of the span a0 to a1 (mask
 * offsets; its states sr, its heights hr and soil ids ir at offset 0), in order (a cell a visit
 * opens ahead of the next is visited too); *xlo, *xhi grown to the takers' columns; first: the
 * deposit's first sweep. Returns the neighbours that took, a bit each, over the row. */
__attribute__((always_inline)) static inline int sweep_row(float* hr, uint8_t* sr,
                                                           const uint8_t* ir, uint32_t a0,
                                                           uint32_t a1, const ptrdiff_t* dh,
                                                           const ptrdiff_t* dm,
                                                           const SlideSoil* ss, double calm,
                                                           int32_t* xlo, int32_t* xhi, int edge,
                                                           int first) {
  int row_took = 0;
  uint32_t fresh = a0; /* the first cell whose four lanes hold no height a give just stored */
  for (uint32_t o = a0; o <= a1;) {
    if (sr[o] != MASK_OPEN) {
      o += pass_over(sr, o);
      continue;
    }
    int tested = 0;
#ifdef CALM_FOUR
    // the first sweep, where most cells are open: four cells' first tests at once, up to the
    // first that fails it (visited without it); not over the two cells after a give, whose
    // heights it has just stored one by one (a wide load of them would wait for the stores)
    if (!edge && first && o + 3 <= a1 && o >= fresh) {
      uint32_t e = calm_four(hr + o, sr + o, dh[2], calm);
      o += e;
      if (e == 4) continue;
      tested = 1;
    }
#endif
    int took = visit_open(hr + o, sr + o, ir ? ir + o : NULL, dh, dm, ss, calm, edge, tested);
    int32_t x = (int32_t)o++;
    if (!took) continue;
    row_took |= took;
    fresh = o + 2;
    // the takers lie a column at most from the giver: only a giver within two columns of the
    // span's ends can reach past the box (which starts a column inside them)
    if (x > (int32_t)a0 + 1 && x + 1 < (int32_t)a1) continue;
    if (took & 1 && x + 1 > *xhi) *xhi = x + 1;
    if (took & 2 && x - 1 < *xlo) *xlo = x - 1;
    if (took & 12 && x > *xhi) *xhi = x;
    if (took & 12 && x < *xlo) *xlo = x;
  }
  return row_took;
}

/* One sweep's visits with the work mask, rows b0 to b1: the cells of the span that it leaves
 * open, in order (first: the deposit's first sweep). Returns whether any gave. */
__attribute__((always_inline)) static inline int sweep_masked(Slides* sl, const uint8_t* ids,
                                                              SweepSpan sp, int32_t b0,
                                                              int32_t b1, int first) {
  const SlideMask* mk = sl->mk;
  const SlideSoil* ss = &sl->ss;
  ptrdiff_t nx = sl->nx, rw = (ptrdiff_t)mk->row;
  const ptrdiff_t dh[4] = {1, -1, nx, -nx}, dm[4] = {1, -1, rw, -rw};
  uint32_t a0 = (uint32_t)sp.a0, a1 = (uint32_t)sp.a1;
  int32_t last = sl->ny - 1;
  double calm = sl->calm;
  uint8_t* sr = mk->at + (size_t)(b0 - mk->rg[1] + 1) * (size_t)rw + 1;
  uint8_t* fl = mk->open + (b0 - mk->rg[1] + 1);
  size_t row = (size_t)b0 * (size_t)nx + (size_t)mk->rg[0];
  // the box grown to the takers: in x at each give, in y row by row (a taker at +x or +y lies
  // past the box's start, one at -x or -y before its end: the span is the box and a cell more)
  int32_t xlo = sl->box[0] - mk->rg[0], xhi = sl->box[2] - mk->rg[0];
  int32_t ylo = sl->box[1], yhi = sl->box[3];
  int moved = 0;
  for (int32_t j = b0; j <= b1; j++, sr += rw, row += (size_t)nx, fl++) {
    // a row none of whose cells is open is passed over: only a give in it or a row beside
    // opens its cells again
    if (!*fl) continue;
    *fl = 0;
    float* hr = sl->h + row;
    const uint8_t* ir = ids ? ids + row : NULL;
    int row_took = j > 0 && j < last
                       ? sweep_row(hr, sr, ir, a0, a1, dh, dm, ss, calm, &xlo, &xhi, 0, first)
                       : sweep_row(hr, sr, ir, a0, a1, dh, dm, ss, calm, &xlo, &xhi, 1, 0);
    if (!row_took) continue;
    fl[-1] = fl[0] = fl[1] = 1;
    moved = 1;
    if (row_took & 3 && j < ylo) ylo = j;
    if (row_took & 3 && j > yhi) yhi = j;
    if (row_took & 4 && j + 1 > yhi) yhi = j + 1;
    if (row_took & 8 && j - 1 < ylo) ylo = j - 1;
  }
  if (xlo + mk->rg[0] < sl->box[0]) sl->box[0] = xlo + mk->rg[0];
  if (xhi + mk->rg[0] > sl->box[2]) sl->box[2] = xhi + mk->rg[0];
  sl->box[1] = ylo;
  sl->box[3] = yhi;
  return moved;
}

/* the states of n cells from their held marks: fixed where 1, open elsewhere; eight at a time
 * where there are eight (a word's bytes equal to 1 found exactly, no carry crossing a byte; the
 * last eight overlapping the ones before) */
_Static_assert(MASK_FIXED == MASK_OPEN + 1, "held_states adds 1 to the open state");
static void held_states(uint8_t* sr, const uint8_t* hrow, size_t n) {
  const uint64_t ones = 0x0101010101010101ull, low7 = 0x7f7f7f7f7f7f7f7full;
  if (n < 8) {
    for (size_t e = 0; e < n; e++) sr[e] = hrow[e] == 1 ? MASK_FIXED : MASK_OPEN;
    return;
  }
  for (size_t e = 0;; e += 8) {
    if (e + 8 > n) e = n - 8;
    uint64_t x;
    memcpy(&x, hrow + e, sizeof x);
    x ^= ones;
    uint64_t zero = ~(((x & low7) + low7) | x) & ~low7;
    uint64_t st = MASK_OPEN * ones + (zero >> 7);
    memcpy(sr + e, &st, sizeof st);
    if (e + 8 == n) break;
  }
}

/* the work mask over region rg in the caller's work bytes: every cell open but the held ones,
 * fixed from the start, as is the ring around */
static void mask_init(SlideMask* mk, uint8_t* work, const int32_t* rg, const uint8_t* held,
                      const int32_t* hb) {
  memcpy(mk->rg, rg, sizeof mk->rg);
  mk->row = mask_row(rg);
  mk->at = work;
  size_t r = mk->row, rows = (size_t)(rg[3] - rg[1] + 3);
  memset(work, MASK_FIXED, r);
  memset(work + (rows - 1) * r, MASK_FIXED, r + 8);
  mk->open = work + rows * r + 8;
  mk->rows = rows;
  for (size_t q = 1; q + 1 < rows; q++) {
    uint8_t* sr = work + q * r;
    sr[0] = MASK_FIXED;
    memset(sr + 1, MASK_OPEN, r - 2);
    sr[r - 1] = MASK_FIXED;
  }
  if (!held) return;
  int32_t i0 = hb[0] > rg[0] ? hb[0] : rg[0], i1 = hb[2] < rg[2] ? hb[2] : rg[2];
  int32_t j0 = hb[1] > rg[1] ? hb[1] : rg[1], j1 = hb[3] < rg[3] ? hb[3] : rg[3];
  size_t hw = (size_t)(hb[2] - hb[0] + 1);
  if (i1 < i0) return;
  for (int32_t j = j0; j <= j1; j++) {
    const uint8_t* hrow = held + (size_t)(j - hb[1]) * hw + (i0 - hb[0]);
    uint8_t* sr = work + (size_t)(j - rg[1] + 1) * r + 1 + (i0 - rg[0]);
    held_states(sr, hrow, (size_t)(i1 - i0 + 1));
  }
}

double tv_soil_deposit(tvTerrain* t, const tvSoilTable* tab, const int64_t* cells,
                       const double* weights, int n, double volume, int32_t* box,
                       const uint8_t* held, const int32_t* held_box, uint8_t* work) {
  if (n <= 0 || !(volume > 0)) return 0.0;
  const tvGrid* g = tv_terrain_grid(t);
  float* h = (float*)t->layers[0].data;
  tv_terrain_touch(t);
  const uint8_t* ids = tv_terrain_layer_const(t, "soil_id", NULL);
  double area = g->cell * g->cell, placed = 0.0;
  int32_t i0 = box[0], j0 = box[1], i1 = box[2], j1 = box[3];
  // (field by field: slide_soils fills the soils' tables whole, which an initialiser would
  // clear first)
  Slides sl;
  sl.h = h, sl.ids = ids, sl.nx = g->nx, sl.ny = g->ny, sl.held = held, sl.hb = held_box;
  sl.mk = NULL;
  slide_soils(&sl, tab, g->cell);
  // place the soil where asked, on cells that are not rock and have data
  double wsum = 0.0;
  for (int q = 0; q < n; q++) {
    size_t k = (size_t)cells[q];
    if (isfinite(h[k]) && !sl.ss.rigid[slide_id(&sl, k)]) wsum += weights[q];
  }
  if (!(wsum > 0)) return 0.0;
  for (int q = 0; q < n; q++) {
    int64_t k = cells[q];
    if (!isfinite(h[k]) || sl.ss.rigid[slide_id(&sl, (size_t)k)]) continue;
    double dv = volume * weights[q] / wsum;
    h[k] = (float)(h[k] + dv / area);
    placed += dv;
    int32_t j = (int32_t)(k / g->nx), i = (int32_t)(k - (int64_t)j * g->nx);
    if (i < i0) i0 = i;
    if (i > i1) i1 = i;
    if (j < j0) j0 = j;
    if (j > j1) j1 = j;
  }
  int32_t dbox[4] = {i0, j0, i1, j1};
  memcpy(sl.box, dbox, sizeof dbox);
  // the deposit's cells may lie outside the box given: the mask then is not used
  SlideMask mask;
  if (work && i0 >= box[0] && j0 >= box[1] && i1 <= box[2] && j1 <= box[3]) {
    int32_t rg[4];
    slide_region(g, box, rg);
    mask_init(&mask, work, rg, held, held_box);
    sl.mk = &mask;
  }
  // a few sweeps of slides: where the step to a neighbour is steeper than the giving cell's
  // angle of repose, half the excess moves down (exactly what one loses the other gains).
  // A cell that gave nothing at its last visit, with it and its neighbours unchanged since,
  // would give nothing again: it is passed over; so is a cell that never gives (no data, rigid,
  // held), whatever its neighbours do
  int32_t was[2] = {-1, -1};
  for (int s = 0; s < SLIDE_SWEEPS; s++) {
    int32_t a0 = sl.box[0] > 0 ? sl.box[0] - 1 : 0;
    int32_t a1 = sl.box[2] + 1 < g->nx ? sl.box[2] + 1 : g->nx - 1;
    int32_t b0 = sl.box[1] > 0 ? sl.box[1] - 1 : 0;
    int32_t b1 = sl.box[3] + 1 < g->ny ? sl.box[3] + 1 : g->ny - 1;
    SweepSpan sp = sweep_span(&sl, a0, a1, sl.mk ? sl.mk->rg[0] : 0);
    // a row's flag speaks for the span's columns it was scanned over: a wider span takes in
    // columns whose cells may be open, every row then flagged again
    if (sl.mk && (a0 != was[0] || a1 != was[1])) memset(sl.mk->open, 1, sl.mk->rows);
    was[0] = a0, was[1] = a1;
    // (the masked sweep made four times: with the soil ids and for a terrain without them, the
    // first sweep and the others)
    int moved = !sl.mk ? sweep(&sl, sp, b0, b1)
                : s == 0 && ids ? sweep_masked(&sl, ids, sp, b0, b1, 1)
                : s == 0        ? sweep_masked(&sl, NULL, sp, b0, b1, 1)
                : ids           ? sweep_masked(&sl, ids, sp, b0, b1, 0)
                                : sweep_masked(&sl, NULL, sp, b0, b1, 0);
    if (!moved) break;
  }
  memcpy(box, sl.box, sizeof sl.box);
  return placed;
}
