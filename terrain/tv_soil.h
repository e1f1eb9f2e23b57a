/* tv_soil.h: Bekker soil: parameter sets, the elastic-plastic pressure-sinkage law of a column,
 * and the per-column soil state kept as terrain layers.
 *
 * CONVENTIONS
 *   - SI units: k_c in N/m^(n+1), k_phi in N/m^(n+2), c and pressures in Pa, angles in rad,
 *     lengths in m. (Wong's tables give kN/m^(n+1), kN/m^(n+2), kPa and degrees; the named sets
 *     below are converted.)
 *   - Each terrain cell has a soil id (layer "soil_id", uint8) choosing its set in a
 *     tvSoilTable; id TV_SOIL_ROCK (255, what the importers write for rocks) is the table's rock,
 *     and a set marked rigid never deforms.
 *   - Column state layers (float32): "plastic_sinkage" (m, permanent compaction so far),
 *     "yield_pressure" (Pa, the largest pressure the column has carried), "shear_x",
 *     "shear_y" (m, accumulated shear displacement, world axes, reset when contact ends),
 *     "shear_step" (uint32, the commit that last touched the column), and "height0" (m, the
 *     undisturbed surface: the contact normal is taken from it, not from the rut).
 */
#ifndef TV_SOIL_H
#define TV_SOIL_H

#include <math.h>

#include "tv_terrain.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TV_SOIL_NAME_MAX 31
#define TV_SOIL_MAX 32

typedef struct tvSoilParams {
  char name[TV_SOIL_NAME_MAX + 1];
  double n;            /* sinkage exponent */
  double kc;           /* cohesive modulus, N/m^(n+1) */
  double kphi;         /* frictional modulus, N/m^(n+2) */
  double c;            /* cohesion, Pa */
  double phi;          /* internal friction angle, rad, in (0, pi/2) */
  double K;            /* shear deformation modulus (Janosi-Hanamoto), m */
  double Ke;           /* elastic stiffness of unloading and reloading, Pa/m */
  double density;      /* bulk density, kg/m^3 */
  double repose;       /* angle of repose of loose soil, rad */
  double slip_sinkage; /* share of Lyasko's slip sinkage the soil shows, [0, 1]
                          (tv_soil_slip_factor) */
  double bulldoze;     /* share of plastic flow pushed aside rather than compacted, [0, 1] */
  int rigid;           /* 1: rock, never deforms; its contact is a stiff penalty */
} tvSoilParams;

/* A table of soil sets indexed by soil id. */
typedef struct tvSoilTable {
  int count;
  tvSoilParams soil[TV_SOIL_MAX];
  int has_rock;      /* 0: id TV_SOIL_ROCK is the built-in "rock" set */
  tvSoilParams rock; /* the set of id TV_SOIL_ROCK when has_rock */
} tvSoilTable;

/* The set of soil id `id`: TV_SOIL_ROCK the rock, ids beyond the table the default (0). */
const tvSoilParams* tv_soil_lookup(const tvSoilTable* tab, int id);

/* Named sets: "dry_sand", "sandy_loam_15", "sandy_loam_22", "clayey_soil", "heavy_clay",
 * "lete_sand", "snow", "lunar_nominal" (Wong, Theory of Ground Vehicles, table 2.3), "seed_b"
 * (the seed's appendix B), and "rock". Returns TV_OK or TV_ERR_INVALID naming the known ones. */
int tv_soil_named(const char* name, tvSoilParams* out, tvError* err);

/* Names of the built-in sets, NULL-terminated. */
const char* const* tv_soil_names(void);

/* Check a set: positive moduli, 0 < phi < pi/2, n in (0, 3), K > 0, ... The message names the
 * field, its value and the range. */
int tv_soil_check(const tvSoilParams* s, tvError* err);

/* A set from a JSON object (fields as in tvSoilParams, with units in the names:
 * {"name":..., "n":..., "kc_kN":..., "kphi_kN":..., "c_kPa":..., "phi_deg":..., "K_m":...,
 * "Ke_MPa_per_m":..., "density":..., "repose_deg":..., "slip_sinkage":..., "bulldoze":...,
 * "rigid":...}; "base" names a built-in set the others override. `where` prefixes messages. */
int tv_soil_from_json_text(const char* text, const char* where, tvSoilParams* out, tvError* err);

/* Bekker's modulus k = k_c / b + k_phi for a contact of smaller dimension b. */
double tv_soil_modulus(const tvSoilParams* s, double b);

/* Slip sinkage: a slipping tread transports soil rearward out of its rut, so the wheel sinks
 * deeper than the same load sinks it when rolling. After Lyasko (2010) the sinkage ratio is
 * r(i) = (1 + i) / (1 - i / 2) at slip i (2.29 at i = 0.6); a soil shows the share s of it:
 * r = 1 + s ((1 + |i|) / (1 - |i| / 2) - 1). Returns r (1 when s = 0). The modulus a column
 * meets is divided by r^((2n + 1) / 2), which turns the rigid wheel's sinkage into r times the
 * rolling one; the commit books the extra sinkage, a share 1 - 1 / r of each column's plastic
 * flow, as soil transported out of the rut and puts it behind the wheel. */
double tv_soil_slip_factor(const tvSoilParams* s, double slip);

/* The pressure of a column pressed `depth` below its surface, given its state, and the state
 * it would take if this loading were committed. Elastic reloading K_e depth up to the column's
 * yield pressure; past it, Bekker's virgin curve k (sinkage + depth)^n on the total sinkage.
 * For a rigid set: K_e depth, no change. */
typedef struct tvColumnLoad {
  double pressure; /* Pa */
  double plastic;  /* new plastic sinkage, m */
  double yield;    /* new yield pressure, Pa */
} tvColumnLoad;

/* Whether a column's loading (tv_soil_load) reaches the virgin curve, so that its pressure
 * needs (plastic + depth)^n. */
static inline int tv_soil_load_virgin(const tvSoilParams* s, double depth, double yield) {
  return depth > 0 && !s->rigid && !(s->Ke * depth <= yield);
}

/* tv_soil_load given zn = (plastic + depth)^n where tv_soil_load_virgin holds (unread
 * elsewhere): the force gather takes the powers of many columns at once.
 * (inline: the force gather calls it for every penetrated column of every wheel) */
static inline tvColumnLoad tv_soil_load_pow(const tvSoilParams* s, double k, double depth,
                                            double plastic, double yield, double zn) {
  tvColumnLoad r = {0.0, plastic, yield};
  if (!(depth > 0)) return r;
  double elastic = s->Ke * depth;
  // rigid, or reloading below the largest pressure already carried: elastic
  if (s->rigid || elastic <= yield) {
    r.pressure = elastic;
    return r;
  }
  // the virgin curve on the total sinkage, never stiffer than the elastic line
  double virgin = k * zn;
  r.pressure = virgin < elastic ? virgin : elastic;
  r.yield = r.pressure;
  r.plastic = plastic + depth - r.pressure / s->Ke;
  if (r.plastic < plastic) r.plastic = plastic;
  return r;
}

static inline tvColumnLoad tv_soil_load(const tvSoilParams* s, double k, double depth,
                                        double plastic, double yield) {
  double zn = tv_soil_load_virgin(s, depth, yield) ? pow(plastic + depth, s->n) : 0.0;
  return tv_soil_load_pow(s, k, depth, plastic, yield, zn);
}

/* Make sure the soil state layers exist (zero state, soil id 0 where missing; height0 a copy of
 * the heights when it is first made). */
int tv_soil_prepare(tvTerrain* t, tvError* err);

/* Read-only views of the state layers (NULL when absent: virgin soil, id 0). */
typedef struct tvSoilState {
  const uint8_t* soil;
  const float* plastic;
  const float* yield;
  const float* shear_x;
  const float* shear_y;
  const uint32_t* shear_step;
  const float* height0;
} tvSoilState;

void tv_soil_state(const tvTerrain* t, tvSoilState* st);

/* The state layers a commit writes (NULL for one the terrain lacks), handed out for writing as
 * tv_terrain_layer hands them out. */
typedef struct tvSoilLayers {
  float* plastic;
  float* yield;
  float* shear_x;
  float* shear_y;
  uint32_t* shear_step;
} tvSoilLayers;

void tv_soil_layers(tvTerrain* t, tvSoilLayers* sl);

/* Accepted steps of soil deformation: every commit of a step marks the columns it touches
 * with tv_soil_step(t) + 1; tv_soil_step_end closes the step. A column's shear displacement
 * goes on accumulating only while it stays in contact from one step to the next. */
uint32_t tv_soil_step(const tvTerrain* t);
void tv_soil_step_end(tvTerrain* t);

/* Put `volume` (m^3) of loose soil on the cells (index list, weights summing to 1), then let
 * slopes steeper than each cell's angle of repose slide down (volume is conserved exactly up to
 * rounding; rigid cells take none). Returns the volume deposited. */
double tv_soil_deposit(tvTerrain* t, const tvSoilTable* tab, const int64_t* cells,
                       const double* weights, int n, double volume, int32_t* box,
                       const uint8_t* held, const int32_t* held_box, uint8_t* work);
/* held (may be NULL): a mask over held_box = {i0, j0, i1, j1}, row by row; cells where it is 1
 * (under a wheel) neither give nor take soil in the slides. box: the cells' box on entry, what
 * the deposit and its slides changed on return. work (may be NULL: every cell is checked in
 * every sweep): tv_soil_deposit_work(t, box) bytes of the caller's, where the slides keep which
 * cells are settled; the result is the same either way. */
size_t tv_soil_deposit_work(const tvTerrain* t, const int32_t* box);

#ifdef __cplusplus
}
#endif

#endif
