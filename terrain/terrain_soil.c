/* terrain_soil.c: Bekker soil sets, the column pressure-sinkage law, soil state layers and
 * the deposit of displaced soil with its angle of repose. */
#include <jansson.h>
#include <math.h>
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

/* the state layers a soil needs, with their types */
static const struct {
  const char* name;
  tvLayerType type;
} state_layers[] = {{"soil_id", TV_LAYER_U8},         {"plastic_sinkage", TV_LAYER_F32},
                    {"yield_pressure", TV_LAYER_F32}, {"shear_x", TV_LAYER_F32},
                    {"shear_y", TV_LAYER_F32},        {"shear_step", TV_LAYER_U32},
                    {"height0", TV_LAYER_F32}};

int tv_soil_prepare(tvTerrain* t, tvError* err) {
  // all there already: nothing is handed out for writing (tv_terrain_edits stays)
  int ready = 1;
  for (size_t k = 0; k < sizeof state_layers / sizeof state_layers[0] && ready; k++) {
    tvLayerType type;
    ready = tv_terrain_layer_const(t, state_layers[k].name, &type) != NULL &&
            type == state_layers[k].type;
  }
  if (ready) return TV_OK;
  if (!tv_terrain_add_layer(t, "soil_id", TV_LAYER_U8, err) ||
      !tv_terrain_add_layer(t, "plastic_sinkage", TV_LAYER_F32, err) ||
      !tv_terrain_add_layer(t, "yield_pressure", TV_LAYER_F32, err) ||
      !tv_terrain_add_layer(t, "shear_x", TV_LAYER_F32, err) ||
      !tv_terrain_add_layer(t, "shear_y", TV_LAYER_F32, err) ||
      !tv_terrain_add_layer(t, "shear_step", TV_LAYER_U32, err))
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
  st->soil = tv_terrain_layer_const(t, "soil_id", NULL);
  st->plastic = tv_terrain_layer_const(t, "plastic_sinkage", NULL);
  st->yield = tv_terrain_layer_const(t, "yield_pressure", NULL);
  st->shear_x = tv_terrain_layer_const(t, "shear_x", NULL);
  st->shear_y = tv_terrain_layer_const(t, "shear_y", NULL);
  st->shear_step = tv_terrain_layer_const(t, "shear_step", NULL);
  st->height0 = tv_terrain_layer_const(t, "height0", NULL);
}

uint32_t tv_soil_step(const tvTerrain* t) {
  return t->soil_step;
}
void tv_soil_step_end(tvTerrain* t) {
  t->soil_step++;
}

const tvSoilParams* tv_soil_lookup(const tvSoilTable* tab, int id) {
  static tvSoilParams rock;
  static int have_rock;
  if (id == TV_SOIL_ROCK) {
    if (tab->has_rock) return &tab->rock;
    if (!have_rock) {
      tv_soil_named("rock", &rock, NULL);
      have_rock = 1;
    }
    return &rock;
  }
  return &tab->soil[id < tab->count ? id : 0];
}

static const tvSoilParams* soil_of(const tvSoilTable* tab, const uint8_t* ids, size_t k) {
  return tv_soil_lookup(tab, ids ? ids[k] : 0);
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

size_t tv_soil_deposit_work(const tvTerrain* t, const int32_t* box) {
  int32_t rg[4];
  slide_region(&t->grid, box, rg);
  if (rg[0] > rg[2] || rg[1] > rg[3]) return 1;
  return (size_t)(rg[2] - rg[0] + 1) * (size_t)(rg[3] - rg[1] + 1);
}

/* per soil id, what the slides need: rigid, and the largest step a cell keeps */
typedef struct SlideSoil {
  uint8_t known[256], rigid[256];
  double limit[256], over[256]; /* over: the step that counts as steeper than the limit */
} SlideSoil;

static void slide_soil(SlideSoil* ss, const tvSoilTable* tab, double cell, uint8_t id) {
  const tvSoilParams* sp = tv_soil_lookup(tab, id);
  ss->rigid[id] = (uint8_t)(sp->rigid != 0);
  ss->limit[id] = cell * tan(sp->repose);
  ss->over[id] = ss->limit[id] * 1.0001;
  ss->known[id] = 1;
}

/* what the slides of one deposit share */
typedef struct Slides {
  float* h;
  const uint8_t* ids;
  int32_t nx, ny;
  const uint8_t* held;
  const int32_t* hb;
  const tvSoilTable* tab;
  double cell;
  SlideSoil ss;
  int32_t box[4]; /* what the slides changed so far */
} Slides;

/* whether cell k at (i, j) of height hk steps down to any neighbour by more than `over` (the
 * slide's own test, before anything moves: when none does, the cell gives nothing) */
static int any_steep(const Slides* sl, int32_t i, int32_t j, size_t k, double hk, double over) {
  const float* h = sl->h;
  size_t nx = (size_t)sl->nx;
  if (i > 0 && i < sl->nx - 1 && j > 0 && j < sl->ny - 1)
    return hk - h[k + 1] > over || hk - h[k - 1] > over || hk - h[k + nx] > over ||
           hk - h[k - nx] > over;
  return (i + 1 < sl->nx && hk - h[k + 1] > over) || (i > 0 && hk - h[k - 1] > over) ||
         (j + 1 < sl->ny && hk - h[k + nx] > over) || (j > 0 && hk - h[k - nx] > over);
}

/* One cell's slides: to each neighbour in turn (+x, -x, +y, -y) whose step down from it is
 * steeper than its repose and that is neither rigid nor held, half the excess. Returns whether
 * it gave. */
static int slide_cell(Slides* sl, int32_t i, int32_t j, size_t k, uint8_t id) {
  float* h = sl->h;
  double limit = sl->ss.limit[id], over = sl->ss.over[id];
  int gave = 0;
  int inner = i > 0 && i < sl->nx - 1 && j > 0 && j < sl->ny - 1;
  const int di[4] = {1, -1, 0, 0}, dj[4] = {0, 0, 1, -1};
  const ptrdiff_t dk[4] = {1, -1, sl->nx, -(ptrdiff_t)sl->nx};
  for (int e = 0; e < 4; e++) {
    int32_t ni = i + di[e], nj = j + dj[e];
    if (!inner && (ni < 0 || nj < 0 || ni >= sl->nx || nj >= sl->ny)) continue;
    size_t m = (size_t)((ptrdiff_t)k + dk[e]);
    // the step first (no-data gives NaN and fails it): most neighbours are not too steep
    double step = (double)h[k] - (double)h[m];
    if (!(step > over)) continue;
    uint8_t idm = sl->ids ? sl->ids[m] : 0;
    if (!sl->ss.known[idm]) slide_soil(&sl->ss, sl->tab, sl->cell, idm);
    if (sl->ss.rigid[idm] || held_at(sl->held, sl->hb, ni, nj)) continue;
    float move = (float)(0.5 * (step - limit));
    h[k] -= move;
    h[m] += move;
    gave = 1;
    if (ni < sl->box[0]) sl->box[0] = ni;
    if (ni > sl->box[2]) sl->box[2] = ni;
    if (nj < sl->box[1]) sl->box[1] = nj;
    if (nj > sl->box[3]) sl->box[3] = nj;
  }
  return gave;
}

/* the work mask's marks: a settled cell (cleared when a neighbour gives) and a fixed one
 * (no data, rigid or held: it never gives nor takes, whatever its neighbours do) */
#define SETTLED 1u
#define FIXED 2u

/* the first offset from o to o1 whose cell the mask row leaves open (o1 + 1 when none):
 * eight marks at a time while all are set */
static int32_t next_open(const uint8_t* row, int32_t o, int32_t o1) {
  while (o + 8 <= o1 + 1) {
    uint64_t v;
    memcpy(&v, row + o, sizeof v);
    if ((v - 0x0101010101010101ull) & ~v & 0x8080808080808080ull) break; /* a zero byte */
    o += 8;
  }
  while (o <= o1 && row[o]) o++;
  return o;
}

/* the work mask: SETTLED where a cell is known to give nothing to any neighbour (it gave
 * nothing at its last visit, and no step from it has grown since), FIXED where it never gives;
 * a cell that gives clears the SETTLED marks of itself and its neighbours (c: its own mark, in
 * rows of w marks over rg) */
static void unsettle(uint8_t* c, size_t w, const int32_t* rg, int32_t i, int32_t j) {
  c[0] &= FIXED;
  if (i > rg[0]) c[-1] &= FIXED;
  if (i < rg[2]) c[1] &= FIXED;
  if (j > rg[1]) c[-(ptrdiff_t)w] &= FIXED;
  if (j < rg[3]) c[w] &= FIXED;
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
  int32_t rg[4];
  slide_region(g, box, rg);
  // place the soil where asked, on cells that are not rock and have data
  double wsum = 0.0;
  for (int q = 0; q < n; q++) {
    int64_t k = cells[q];
    if (isfinite(h[k]) && !soil_of(tab, ids, (size_t)k)->rigid) wsum += weights[q];
  }
  if (!(wsum > 0)) return 0.0;
  for (int q = 0; q < n; q++) {
    int64_t k = cells[q];
    if (!isfinite(h[k]) || soil_of(tab, ids, (size_t)k)->rigid) continue;
    double dv = volume * weights[q] / wsum;
    h[k] = (float)(h[k] + dv / area);
    placed += dv;
    int32_t j = (int32_t)(k / g->nx), i = (int32_t)(k - (int64_t)j * g->nx);
    if (i < i0) i0 = i;
    if (i > i1) i1 = i;
    if (j < j0) j0 = j;
    if (j > j1) j1 = j;
  }
  // the deposit's cells may lie outside the box given: the mask then is not used
  uint8_t* settled = work;
  if (i0 < box[0] || j0 < box[1] || i1 > box[2] || j1 > box[3]) settled = NULL;
  size_t rw = (size_t)(rg[2] - rg[0] + 1);
  if (settled) memset(settled, 0, tv_soil_deposit_work(t, box));
  // a few sweeps of slides: where the step to a neighbour is steeper than the giving cell's
  // angle of repose, half the excess moves down (exactly what one loses the other gains).
  // A cell that gave nothing at its last visit, with it and its neighbours unchanged since,
  // would give nothing again: it is passed over; so is a cell that never gives (no data, rigid,
  // held), whatever its neighbours do
  Slides sl = {.h = h, .ids = ids, .nx = g->nx, .ny = g->ny, .held = held, .hb = held_box,
               .tab = tab, .cell = g->cell, .box = {i0, j0, i1, j1}};
  memset(sl.ss.known, 0, sizeof sl.ss.known);
  size_t hw = held ? (size_t)(held_box[2] - held_box[0] + 1) : 0;
  for (int sweep = 0; sweep < SLIDE_SWEEPS; sweep++) {
    int moved = 0;
    int32_t a0 = sl.box[0] > 0 ? sl.box[0] - 1 : 0;
    int32_t a1 = sl.box[2] + 1 < g->nx ? sl.box[2] + 1 : g->nx - 1;
    int32_t b0 = sl.box[1] > 0 ? sl.box[1] - 1 : 0;
    int32_t b1 = sl.box[3] + 1 < g->ny ? sl.box[3] + 1 : g->ny - 1;
    for (int32_t j = b0; j <= b1; j++) {
      size_t row = (size_t)j * (size_t)g->nx;
      uint8_t* srow = settled ? settled + (size_t)(j - rg[1]) * rw : NULL;
      const uint8_t* hrow =
          held && j >= held_box[1] && j <= held_box[3] ? held + (size_t)(j - held_box[1]) * hw : NULL;
      for (int32_t i = a0; i <= a1; i++) {
        if (srow) {
          i = rg[0] + next_open(srow, i - rg[0], a1 - rg[0]);
          if (i > a1) break;
        }
        size_t k = row + (size_t)i;
        float hk = h[k];
        int fixed = !isfinite(hk), gave = 0;
        if (!fixed) {
          uint8_t id = ids ? ids[k] : 0;
          if (!sl.ss.known[id]) slide_soil(&sl.ss, tab, g->cell, id);
          fixed = sl.ss.rigid[id] ||
                  (hrow && i >= held_box[0] && i <= held_box[2] && hrow[i - held_box[0]] == 1);
          if (!fixed && any_steep(&sl, i, j, k, hk, sl.ss.over[id]))
            gave = slide_cell(&sl, i, j, k, id);
        }
        moved |= gave;
        // the giver's neighbours now see a deeper step to it, the takers a deeper step to
        // their own neighbours (they are the giver's); the rest only shallower ones
        if (srow) {
          if (gave)
            unsettle(srow + (i - rg[0]), rw, rg, i, j);
          else
            srow[i - rg[0]] = fixed ? FIXED : SETTLED;
        }
      }
    }
    if (!moved) break;
  }
  memcpy(box, sl.box, sizeof sl.box);
  return placed;
}
