/* test_terrain_soil.c: soil sets, their checks and JSON, the column law, deposits
 * (terrain_soil.c). */
#include <string.h>

#include "test_util.h"
#include "tv_soil.h"

/* Wong's table in SI, and the seed's appendix B */
static void named_sets(void** state) {
  (void)state;
  tvSoilParams s;
  tvError err;
  assert_int_equal(tv_soil_named("dry_sand", &s, &err), TV_OK);
  assert_rel(s.n, 1.1, 1e-12);
  assert_rel(s.kc, 990.0, 1e-12);
  assert_rel(s.kphi, 1528430.0, 1e-12);
  assert_rel(s.c, 1040.0, 1e-12);
  assert_rel(s.phi, 28.0 * M_PI / 180, 1e-12);
  assert_int_equal(tv_soil_named("seed_b", &s, &err), TV_OK);
  assert_rel(s.kc, 5270.0, 1e-12);
  assert_rel(s.kphi, 1515040.0, 1e-12);
  assert_rel(s.phi, 0.722, 1e-12);
  assert_rel(s.K, 1.49, 1e-12);
  assert_true(s.c == 0.0);
  for (const char* const* n = tv_soil_names(); *n; n++) {
    assert_int_equal(tv_soil_named(*n, &s, &err), TV_OK);
    assert_int_equal(tv_soil_check(&s, &err), TV_OK);
  }
  assert_int_equal(tv_soil_named("quicksand", &s, &err), TV_ERR_INVALID);
  assert_non_null(strstr(err.msg, "quicksand"));
  assert_non_null(strstr(err.msg, "dry_sand"));
}

static void checks_and_json(void** state) {
  (void)state;
  tvSoilParams s, d;
  tvError err;
  tv_soil_named("dry_sand", &d, &err);
  s = d;
  s.kphi = 0;
  assert_int_equal(tv_soil_check(&s, &err), TV_ERR_INVALID);
  assert_non_null(strstr(err.msg, "kphi"));
  s = d;
  s.kc = -1;
  assert_int_equal(tv_soil_check(&s, &err), TV_ERR_INVALID);
  assert_non_null(strstr(err.msg, "kc"));
  s = d;
  s.phi = 95 * M_PI / 180;
  assert_int_equal(tv_soil_check(&s, &err), TV_ERR_INVALID);
  assert_non_null(strstr(err.msg, "phi"));
  s = d;
  s.phi = 0;
  assert_int_equal(tv_soil_check(&s, &err), TV_ERR_INVALID);
  assert_int_equal(
      tv_soil_from_json_text("{\"base\":\"dry_sand\",\"phi_deg\":30,\"name\":\"mine\"}", "my.json",
                             &s, &err),
      TV_OK);
  assert_string_equal(s.name, "mine");
  assert_rel(s.phi, 30 * M_PI / 180, 1e-12);
  assert_rel(s.kphi, d.kphi, 1e-12);
  assert_int_equal(
      tv_soil_from_json_text("{\"n\":0.8,\"kc_kN\":2,\"kphi_kN\":900,\"c_kPa\":1,\"phi_deg\":25}",
                             "a.json", &s, &err),
      TV_OK);
  assert_rel(s.kphi, 9e5, 1e-12);
  assert_int_equal(tv_soil_from_json_text("{\"base\":\"dry_sand\",\"phi\":30}", "b.json", &s, &err),
                   TV_ERR_INVALID);
  assert_non_null(strstr(err.msg, "'phi'"));
  assert_int_equal(
      tv_soil_from_json_text("{\"base\":\"dry_sand\",\"kphi_kN\":\"x\"}", "c.json", &s, &err),
      TV_ERR_INVALID);
  assert_non_null(strstr(err.msg, "kphi_kN"));
  assert_int_equal(
      tv_soil_from_json_text("{\"base\":\"dry_sand\",\"kphi_kN\":-3}", "d.json", &s, &err),
      TV_ERR_INVALID);
  assert_int_equal(tv_soil_from_json_text("{\"base\":", "e.json", &s, &err), TV_ERR_FORMAT);
  assert_non_null(strstr(err.msg, "e.json"));
}

/* the law in two parts (tv_soil_load_virgin, tv_soil_load_pow, as the force gather takes it):
 * the power is asked for exactly where Bekker's curve is read, and given pow's value the load is
 * tv_soil_load's bit for bit; elsewhere the power given is never read */
static void column_law_in_parts(void** state) {
  (void)state;
  tvSoilParams sand, rock;
  tvError err;
  tv_soil_named("dry_sand", &sand, &err);
  tv_soil_named("rock", &rock, &err);
  double k = tv_soil_modulus(&sand, 0.16);
  double el = sand.Ke * 0.002; /* the elastic pressure at 2 mm */
  struct {
    const tvSoilParams* s;
    double depth, plastic, yield;
    int virgin;
  } cases[] = {{&sand, 0.01, 0, 0, 1},
               {&sand, 0.002, 0.003, el, 0},
               {&sand, 0.002, 0.003, 0.5 * el, 1},
               {&sand, 0.002, 0.003, NAN, 1},
               {&sand, 0.0, 0.003, 0, 0},
               {&sand, -0.001, 0, 0, 0},
               {&sand, NAN, 0, 0, 0},
               {&rock, 0.001, 0, 0, 0},
               {&sand, 1e-9, 0, 0, 1},
               {&sand, 0.3, 0.05, 1e5, 1}};
  for (size_t q = 0; q < sizeof cases / sizeof cases[0]; q++) {
    const tvSoilParams* s = cases[q].s;
    double d = cases[q].depth, p = cases[q].plastic, y = cases[q].yield;
    assert_int_equal(tv_soil_load_virgin(s, d, y), cases[q].virgin);
    tvColumnLoad whole = tv_soil_load(s, k, d, p, y);
    double zn = cases[q].virgin ? pow(p + d, s->n) : NAN;
    tvColumnLoad parts = tv_soil_load_pow(s, k, d, p, y, zn);
    assert_memory_equal(&parts, &whole, sizeof whole);
  }
}

/* virgin loading follows Bekker; reloading is elastic up to the yield pressure; unloading
 * keeps the plastic part */
static void column_law(void** state) {
  (void)state;
  tvSoilParams s;
  tvError err;
  tv_soil_named("dry_sand", &s, &err);
  double k = tv_soil_modulus(&s, 0.16);
  assert_rel(k, 990 / 0.16 + 1528430, 1e-12);
  tvColumnLoad a = tv_soil_load(&s, k, 0.01, 0, 0);
  assert_rel(a.pressure, k * pow(0.01, 1.1), 1e-12);
  assert_rel(a.plastic, 0.01 - a.pressure / s.Ke, 1e-12);
  assert_rel(a.yield, a.pressure, 1e-12);
  // the column unloaded, its surface at the plastic level: pressing the elastic part back
  double el = a.pressure / s.Ke;
  tvColumnLoad b = tv_soil_load(&s, k, 0.5 * el, a.plastic, a.yield);
  assert_rel(b.pressure, 0.5 * a.pressure, 1e-9);
  assert_rel(b.plastic, a.plastic, 1e-15);
  // past the yield: back on the virgin curve at the total sinkage
  tvColumnLoad c = tv_soil_load(&s, k, el + 0.005, a.plastic, a.yield);
  assert_rel(c.pressure, k * pow(0.015, 1.1), 1e-9);
  assert_true(c.plastic > a.plastic);
  // rock is elastic and never yields
  tvSoilParams r;
  tv_soil_named("rock", &r, &err);
  tvColumnLoad d = tv_soil_load(&r, 1, 0.001, 0, 0);
  assert_rel(d.pressure, r.Ke * 0.001, 1e-12);
  assert_true(d.plastic == 0 && d.yield == 0);
  // slip sinkage after Lyasko: r = (1 + i) / (1 - i/2)
  assert_rel(tv_soil_slip_factor(&s, 0.6), 1.6 / 0.7, 1e-12);
  assert_rel(tv_soil_slip_factor(&s, -0.2), 1.2 / 0.9, 1e-12);
  s.slip_sinkage = 0;
  assert_rel(tv_soil_slip_factor(&s, 0.6), 1.0, 1e-15);
}

/* deposits conserve volume, respect the angle of repose, and spare rock and held cells */
static void deposits(void** state) {
  (void)state;
  tvError err;
  tvGrid g = {40, 40, 0.01, 0, 0};
  tvTerrain* t = tv_terrain_make_flat(&g, 0.0, &err);
  assert_int_equal(tv_soil_prepare(t, &err), TV_OK);
  tvSoilTable tab;
  memset(&tab, 0, sizeof tab);
  tab.count = 2;
  tv_soil_named("dry_sand", &tab.soil[0], &err);
  tv_soil_named("rock", &tab.soil[1], &err);
  uint8_t* ids = tv_terrain_layer(t, "soil_id", NULL);
  ids[20 * 40 + 21] = 1; /* a rock beside the pile */
  int64_t cells[2] = {20 * 40 + 20, 20 * 40 + 19};
  double wts[2] = {1, 1};
  int32_t box[4] = {19, 20, 20, 20};
  // preparing a prepared terrain writes nothing; a deposit counts as a write
  uint64_t edits = tv_terrain_edits(t);
  assert_int_equal(tv_soil_prepare(t, &err), TV_OK);
  assert_true(tv_terrain_edits(t) == edits);
  double placed = tv_soil_deposit(t, &tab, cells, wts, 2, 2e-5, box, NULL, NULL, NULL);
  assert_true(tv_terrain_edits(t) > edits);
  assert_rel(placed, 2e-5, 1e-12);
  const float* h = tv_terrain_heights_const(t);
  double vol = 0, steepest = 0;
  for (int k = 0; k < 1600; k++) vol += h[k] * 1e-4;
  assert_rel(vol, 2e-5, 1e-5);
  assert_true(h[20 * 40 + 21] == 0.0f);
  for (int32_t j = 1; j < 39; j++)
    for (int32_t i = 1; i < 39; i++) {
      double d = fabs((double)h[j * 40 + i] - h[j * 40 + i + 1]);
      if (ids[j * 40 + i] || ids[j * 40 + i + 1]) continue;
      if (d > steepest) steepest = d;
    }
  // one cell's step no steeper than the repose angle allows (8 sweeps reach far enough here)
  assert_true(steepest <= 0.01 * tan(tab.soil[0].repose) * 1.01);
  tv_terrain_destroy(t);
}

/* the slides' work mask only passes over settled cells: the same heights, bit for bit, as
 * checking every cell in every sweep, on rough ground with rock, held cells and a pile that
 * keeps sliding through all the sweeps */
static void deposit_work_mask_same_bits(void** state) {
  (void)state;
  tvError err;
  tvGrid g = {120, 100, 0.005, -0.3, -0.25};
  tvRoughSpec rs = {0.0, 0.004, 0.2, 4, 0.5, 11};
  tvSoilTable tab;
  memset(&tab, 0, sizeof tab);
  tab.count = 2;
  tv_soil_named("dry_sand", &tab.soil[0], &err);
  tv_soil_named("rock", &tab.soil[1], &err);
  tvTerrain* t[2];
  for (int q = 0; q < 2; q++) {
    t[q] = tv_terrain_make_rough(&g, &rs, &err);
    assert_non_null(t[q]);
    assert_int_equal(tv_soil_prepare(t[q], &err), TV_OK);
    uint8_t* ids = tv_terrain_layer(t[q], "soil_id", NULL);
    for (int i = 50; i < 56; i++) ids[44 * 120 + i] = 1; /* a rock ledge */
  }
  // a band of cells 2 deep, the rim deposit of a wheel, and a held patch beside it
  int64_t cells[160];
  double wts[160];
  int n = 0;
  for (int j = 40; j < 42; j++)
    for (int i = 20; i < 100; i++) {
      cells[n] = (int64_t)j * 120 + i;
      wts[n++] = 1.0 + 0.01 * (i % 7);
    }
  uint8_t held[20 * 10];
  memset(held, 0, sizeof held);
  for (int k = 0; k < 60; k++) held[k] = 1;
  int32_t hb[4] = {30, 30, 49, 39};
  size_t need = 0;
  for (int q = 0; q < 2; q++) {
    int32_t box[4] = {20, 40, 99, 41};
    need = tv_soil_deposit_work(t[q], box);
    uint8_t* work = q ? malloc(need) : NULL;
    double placed = tv_soil_deposit(t[q], &tab, cells, wts, n, 2e-4, box, held, hb, work);
    assert_rel(placed, 2e-4, 1e-12);
    free(work);
  }
  assert_true(need > 0);
  assert_memory_equal(tv_terrain_heights_const(t[0]), tv_terrain_heights_const(t[1]),
                      sizeof(float) * 120 * 100);
  tv_terrain_destroy(t[0]);
  tv_terrain_destroy(t[1]);
}

/* the slides as documented, plainly: every cell of the box grown by one in every sweep, in
 * row order, giving to +x, -x, +y, -y in turn half its excess over the repose step (held: the
 * cells marked 1) */
static void plain_deposit(float* h, const uint8_t* ids, int nx, int ny, double cell,
                          const tvSoilTable* tab, const int64_t* cells, const double* wts, int n,
                          double volume, const int32_t* box_in, const uint8_t* held,
                          const int32_t* hb) {
  double wsum = 0, area = cell * cell;
  int32_t box[4] = {box_in[0], box_in[1], box_in[2], box_in[3]};
  for (int q = 0; q < n; q++)
    if (isfinite(h[cells[q]]) && !tv_soil_lookup(tab, ids[cells[q]])->rigid) wsum += wts[q];
  for (int q = 0; q < n; q++) {
    int64_t k = cells[q];
    if (!isfinite(h[k]) || tv_soil_lookup(tab, ids[k])->rigid) continue;
    h[k] = (float)(h[k] + volume * wts[q] / wsum / area);
    int32_t i = (int32_t)(k % nx), j = (int32_t)(k / nx);
    box[0] = i < box[0] ? i : box[0], box[2] = i > box[2] ? i : box[2];
    box[1] = j < box[1] ? j : box[1], box[3] = j > box[3] ? j : box[3];
  }
  for (int sweep = 0; sweep < 8; sweep++) {
    int moved = 0;
    int32_t a0 = box[0] > 0 ? box[0] - 1 : 0, a1 = box[2] + 1 < nx ? box[2] + 1 : nx - 1;
    int32_t b0 = box[1] > 0 ? box[1] - 1 : 0, b1 = box[3] + 1 < ny ? box[3] + 1 : ny - 1;
    for (int32_t j = b0; j <= b1; j++)
      for (int32_t i = a0; i <= a1; i++) {
        int64_t k = (int64_t)j * nx + i;
        const tvSoilParams* sp = tv_soil_lookup(tab, ids[k]);
        int hk = held && i >= hb[0] && i <= hb[2] && j >= hb[1] && j <= hb[3] &&
                 held[(j - hb[1]) * (hb[2] - hb[0] + 1) + (i - hb[0])] == 1;
        if (!isfinite(h[k]) || sp->rigid || hk) continue;
        double limit = cell * tan(sp->repose);
        const int di[4] = {1, -1, 0, 0}, dj[4] = {0, 0, 1, -1};
        for (int e = 0; e < 4; e++) {
          int32_t ni = i + di[e], nj = j + dj[e];
          if (ni < 0 || nj < 0 || ni >= nx || nj >= ny) continue;
          int64_t m = (int64_t)nj * nx + ni;
          int hm = held && ni >= hb[0] && ni <= hb[2] && nj >= hb[1] && nj <= hb[3] &&
                   held[(nj - hb[1]) * (hb[2] - hb[0] + 1) + (ni - hb[0])] == 1;
          double step = (double)h[k] - (double)h[m];
          if (!(step > limit * 1.0001) || tv_soil_lookup(tab, ids[m])->rigid || hm) continue;
          float move = (float)(0.5 * (step - limit));
          h[k] -= move;
          h[m] += move;
          moved = 1;
          box[0] = ni < box[0] ? ni : box[0], box[2] = ni > box[2] ? ni : box[2];
          box[1] = nj < box[1] ? nj : box[1], box[3] = nj > box[3] ? nj : box[3];
        }
      }
    if (!moved) break;
  }
}

/* the deposit with its work mask gives the plain sweeps' heights bit for bit: a steep pile at
 * the grid's corner, rock, held cells, cells without data and a rut it slides into */
static void deposit_same_as_plain_sweeps(void** state) {
  (void)state;
  tvError err;
  tvGrid g = {64, 48, 0.01, 0, 0};
  tvRoughSpec rs = {0.0, 0.006, 0.1, 4, 0.5, 5};
  tvSoilTable tab;
  memset(&tab, 0, sizeof tab);
  tab.count = 2;
  tv_soil_named("dry_sand", &tab.soil[0], &err);
  tv_soil_named("lete_sand", &tab.soil[1], &err);
  tvTerrain* t = tv_terrain_make_rough(&g, &rs, &err);
  assert_non_null(t);
  assert_int_equal(tv_soil_prepare(t, &err), TV_OK);
  float* h = tv_terrain_heights(t);
  uint8_t* ids = tv_terrain_layer(t, "soil_id", NULL);
  for (int j = 0; j < 48; j++)
    for (int i = 0; i < 64; i++) {
      size_t k = (size_t)j * 64 + (size_t)i;
      if (i > 20 && i < 40 && j > 10 && j < 20) h[k] -= 0.03f; /* a rut */
      if ((i * 7 + j * 3) % 23 == 0) ids[k] = 1;
      if (i == 30 && j > 25 && j < 30) ids[k] = TV_SOIL_ROCK;
      if (i == 5 && j == 40) h[k] = NAN;
    }
  uint8_t held[10 * 6];
  for (int k = 0; k < 60; k++) held[k] = (uint8_t)(k % 3 != 0);
  int32_t hb[4] = {24, 12, 33, 17};
  int64_t cells[40];
  double wts[40];
  int n = 0;
  for (int j = 20; j < 22; j++)
    for (int i = 18; i < 38; i++) {
      cells[n] = (int64_t)j * 64 + i;
      wts[n++] = 1.0 + 0.1 * (i % 5);
    }
  int64_t corner[3] = {0, 1, 64};
  double cw[3] = {1, 1, 1};
  size_t nc = 64 * 48;
  float* ref = malloc(sizeof(float) * nc);
  float* was = malloc(sizeof(float) * nc);
  for (int pass = 0; pass < 6; pass++) {
    int c = pass % 2; /* the band, then a tall pile in the grid's corner */
    const int64_t* cl = c ? corner : cells;
    const double* wl = c ? cw : wts;
    int nl = c ? 3 : n;
    int32_t box[4] = {c ? 0 : 18, c ? 0 : 20, c ? 1 : 37, c ? 1 : 21};
    memcpy(ref, h, sizeof(float) * nc);
    memcpy(was, h, sizeof(float) * nc);
    plain_deposit(ref, ids, 64, 48, 0.01, &tab, cl, wl, nl, c ? 1e-5 : 2e-4, box, held, hb);
    uint8_t* work = malloc(tv_soil_deposit_work(t, box));
    tv_soil_deposit(t, &tab, cl, wl, nl, c ? 1e-5 : 2e-4, box, held, hb, work);
    free(work);
    assert_memory_equal(ref, tv_terrain_heights_const(t), sizeof(float) * nc);
    // the box given back and a cell around it hold every cell changed (the commit's tiles)
    for (int j = 0; j < 48; j++)
      for (int i = 0; i < 64; i++) {
        size_t k = (size_t)j * 64 + (size_t)i;
        if (memcmp(&was[k], &h[k], sizeof(float)) == 0) continue;
        assert_true(i >= box[0] - 1 && i <= box[2] + 1 && j >= box[1] - 1 && j <= box[3] + 1);
      }
  }
  free(was);
  free(ref);
  tv_terrain_destroy(t);
}

/* the same bit for bit where the sweeps' span widens past a row that nothing near gave in: a
 * tall pile at one end of a long deposit, a trace at its other end, and between them a steep
 * cell just past the first sweep's columns, which the plain sweeps reach at the second */
static void deposit_rows_same_as_plain_sweeps(void** state) {
  (void)state;
  tvError err;
  enum { NX = 60, NY = 40 };
  tvGrid g = {NX, NY, 0.01, 0, 0};
  tvSoilTable tab;
  memset(&tab, 0, sizeof tab);
  tab.count = 1;
  tv_soil_named("dry_sand", &tab.soil[0], &err);
  tvTerrain* t = tv_terrain_make_flat(&g, 0.0, &err);
  assert_non_null(t);
  assert_int_equal(tv_soil_prepare(t, &err), TV_OK);
  float* h = tv_terrain_heights(t);
  uint8_t* ids = tv_terrain_layer(t, "soil_id", NULL);
  h[25 * NX + 32] = 0.05f;
  int64_t cells[2] = {10 * NX + 30, 30 * NX + 30};
  double wts[2] = {1.0, 1e-6};
  int32_t box[4] = {30, 10, 30, 30};
  float* ref = malloc(sizeof(float) * NX * NY);
  memcpy(ref, h, sizeof(float) * NX * NY);
  plain_deposit(ref, ids, NX, NY, 0.01, &tab, cells, wts, 2, 1e-5, box, NULL, NULL);
  uint8_t* work = malloc(tv_soil_deposit_work(t, box));
  tv_soil_deposit(t, &tab, cells, wts, 2, 1e-5, box, NULL, NULL, work);
  free(work);
  // (the steep cell gave: the case is the one meant)
  assert_true(ref[25 * NX + 32] < 0.05f);
  assert_memory_equal(ref, tv_terrain_heights_const(t), sizeof(float) * NX * NY);
  free(ref);
  tv_terrain_destroy(t);
}

/* the same bit for bit on a grid three words of the work mask wide (64 cells a word): a band
 * across the words' boundaries, two soils of different repose (the steeper one's cells are
 * tested against the gentler one's step first), rock, cells without data, held cells beside
 * rim marks (2, not held), and piles on the grid's last column and last row */
static void deposit_same_as_plain_sweeps_wide(void** state) {
  (void)state;
  tvError err;
  enum { NX = 150, NY = 40 };
  tvGrid g = {NX, NY, 0.01, 0, 0};
  tvRoughSpec rs = {0.0, 0.006, 0.1, 4, 0.5, 7};
  tvSoilTable tab;
  memset(&tab, 0, sizeof tab);
  tab.count = 2;
  tv_soil_named("dry_sand", &tab.soil[0], &err);
  tv_soil_named("heavy_clay", &tab.soil[1], &err);
  tvTerrain* t = tv_terrain_make_rough(&g, &rs, &err);
  assert_non_null(t);
  assert_int_equal(tv_soil_prepare(t, &err), TV_OK);
  float* h = tv_terrain_heights(t);
  uint8_t* ids = tv_terrain_layer(t, "soil_id", NULL);
  for (int j = 0; j < NY; j++)
    for (int i = 0; i < NX; i++) {
      size_t k = (size_t)j * NX + (size_t)i;
      if ((i * 5 + j * 11) % 17 == 0) ids[k] = 1;
      if (i == 100 && j > 4 && j < 13) ids[k] = TV_SOIL_ROCK;
      if (i > 40 && i < 90 && j > 8 && j < 16) h[k] -= 0.025f; /* a rut */
    }
  h[30 * NX + 64] = NAN;
  h[25 * NX + 127] = NAN;
  uint8_t held[11 * 4];
  for (int k = 0; k < 44; k++) held[k] = (uint8_t)(k % 4 == 0 ? 2 : k % 4 != 3);
  int32_t hb[4] = {60, 14, 70, 17};
  int64_t band[2 * 140];
  double bw[2 * 140];
  int nb = 0;
  for (int j = 18; j < 20; j++)
    for (int i = 5; i < 145; i++) {
      band[nb] = (int64_t)j * NX + i;
      bw[nb++] = 1.0 + 0.1 * (i % 3);
    }
  int64_t side[3] = {NX - 1, NX - 2, 2 * NX - 1}, top[2] = {39 * NX + 75, 39 * NX + 76};
  double ones[3] = {1, 1, 1};
  const int64_t* cl[3] = {band, side, top};
  const double* wl[3] = {bw, ones, ones};
  int nl[3] = {nb, 3, 2};
  const int32_t boxes[3][4] = {{5, 18, 144, 19}, {NX - 2, 0, NX - 1, 1}, {75, 39, 76, 39}};
  double vol[3] = {5e-4, 2e-5, 2e-5};
  size_t nc = (size_t)NX * NY;
  float* ref = malloc(sizeof(float) * nc);
  for (int pass = 0; pass < 6; pass++) {
    int c = pass % 3;
    int32_t box[4];
    memcpy(box, boxes[c], sizeof box);
    memcpy(ref, h, sizeof(float) * nc);
    plain_deposit(ref, ids, NX, NY, 0.01, &tab, cl[c], wl[c], nl[c], vol[c], box, held, hb);
    uint8_t* work = malloc(tv_soil_deposit_work(t, box));
    tv_soil_deposit(t, &tab, cl[c], wl[c], nl[c], vol[c], box, held, hb, work);
    free(work);
    assert_memory_equal(ref, tv_terrain_heights_const(t), sizeof(float) * nc);
  }
  free(ref);
  tv_terrain_destroy(t);
}

/* the same bit for bit on random piles: cells of random heights with cliffs, three soils of
 * different repose (the least is not every cell's), rock, cells without data and a held patch,
 * the deposit's cells spread to all four edges of the grid (its first and last rows and
 * columns), over twenty draws */
static void deposit_random_piles_same_as_plain_sweeps(void** state) {
  (void)state;
  tvError err;
  enum { NX = 26, NY = 21 };
  tvGrid g = {NX, NY, 0.005, 0, 0};
  tvSoilTable tab;
  memset(&tab, 0, sizeof tab);
  tab.count = 3;
  tv_soil_named("dry_sand", &tab.soil[0], &err);
  tv_soil_named("heavy_clay", &tab.soil[1], &err);
  tv_soil_named("snow", &tab.soil[2], &err);
  tvRng rng;
  tv_rng_seed(&rng, 20261213);
  size_t nc = (size_t)NX * NY;
  float* ref = malloc(sizeof(float) * nc);
  for (int draw = 0; draw < 20; draw++) {
    tvTerrain* t = tv_terrain_make_flat(&g, 0.0, &err);
    assert_int_equal(tv_soil_prepare(t, &err), TV_OK);
    float* h = tv_terrain_heights(t);
    uint8_t* ids = tv_terrain_layer(t, "soil_id", NULL);
    for (size_t k = 0; k < nc; k++) {
      double u = tv_rng_uniform(&rng);
      h[k] = (float)(0.004 * tv_rng_uniform(&rng) + (u < 0.1 ? 0.02 : u < 0.2 ? -0.015 : 0.0));
      double v = tv_rng_uniform(&rng);
      ids[k] = v < 0.5 ? 0 : v < 0.7 ? 1 : v < 0.85 ? 2 : v < 0.9 ? 7 : v < 0.95 ? TV_SOIL_ROCK : 0;
      if (tv_rng_uniform(&rng) < 0.02) h[k] = NAN;
    }
    uint8_t held[6 * 5];
    for (int k = 0; k < 30; k++) held[k] = (uint8_t)(tv_rng_uniform(&rng) < 0.6);
    int32_t hb[4] = {(int32_t)(tv_rng_uniform(&rng) * (NX - 6)),
                     (int32_t)(tv_rng_uniform(&rng) * (NY - 5)), 0, 0};
    hb[2] = hb[0] + 5, hb[3] = hb[1] + 4;
    int64_t cells[40];
    double wts[40];
    int n = 0;
    int32_t box[4] = {NX, NY, -1, -1};
    for (int q = 0; q < 40; q++) {
      // every fourth cell on one of the grid's edges
      int32_t i = (int32_t)(tv_rng_uniform(&rng) * NX), j = (int32_t)(tv_rng_uniform(&rng) * NY);
      if (q % 4 == 0) i = q % 8 ? 0 : NX - 1;
      if (q % 4 == 1) j = q % 8 == 1 ? 0 : NY - 1;
      cells[n] = (int64_t)j * NX + i;
      wts[n++] = 0.5 + tv_rng_uniform(&rng);
      box[0] = i < box[0] ? i : box[0], box[2] = i > box[2] ? i : box[2];
      box[1] = j < box[1] ? j : box[1], box[3] = j > box[3] ? j : box[3];
    }
    double volume = 2e-6 + 2e-5 * tv_rng_uniform(&rng);
    memcpy(ref, h, sizeof(float) * nc);
    plain_deposit(ref, ids, NX, NY, 0.005, &tab, cells, wts, n, volume, box, held, hb);
    uint8_t* work = malloc(tv_soil_deposit_work(t, box));
    tv_soil_deposit(t, &tab, cells, wts, n, volume, box, held, hb, work);
    free(work);
    assert_memory_equal(ref, tv_terrain_heights_const(t), sizeof(float) * nc);
    tv_terrain_destroy(t);
  }
  free(ref);
}

/* the same bit for bit on a terrain without soil ids (every cell the table's first soil): a
 * band and a pile on the grid's edge, held cells and a cell without data */
static void deposit_without_ids_same_as_plain_sweeps(void** state) {
  (void)state;
  tvError err;
  enum { NX = 90, NY = 50 };
  tvGrid g = {NX, NY, 0.005, 0, 0};
  tvRoughSpec rs = {0.0, 0.004, 0.1, 4, 0.5, 3};
  tvSoilTable tab;
  memset(&tab, 0, sizeof tab);
  tab.count = 1;
  tv_soil_named("sandy_loam_15", &tab.soil[0], &err);
  tvTerrain* t = tv_terrain_make_rough(&g, &rs, &err);
  assert_non_null(t);
  assert_null(tv_terrain_layer_const(t, "soil_id", NULL));
  float* h = tv_terrain_heights(t);
  h[20 * NX + 47] = NAN;
  uint8_t ids[NX * NY];
  memset(ids, 0, sizeof ids);
  uint8_t held[12 * 5];
  for (int k = 0; k < 60; k++) held[k] = (uint8_t)(k % 5 != 0);
  int32_t hb[4] = {40, 12, 51, 16};
  int64_t band[2 * 60], edge[2] = {NX * 30 - 1, NX * 31 - 1};
  double bw[2 * 60], ones[2] = {1, 1};
  int nb = 0;
  for (int j = 18; j < 20; j++)
    for (int i = 15; i < 75; i++) {
      band[nb] = (int64_t)j * NX + i;
      bw[nb++] = 1.0 + 0.05 * (i % 4);
    }
  size_t nc = (size_t)NX * NY;
  float* ref = malloc(sizeof(float) * nc);
  for (int pass = 0; pass < 4; pass++) {
    int c = pass % 2;
    int32_t box[4] = {c ? NX - 1 : 15, c ? 29 : 18, c ? NX - 1 : 74, c ? 30 : 19};
    memcpy(ref, h, sizeof(float) * nc);
    plain_deposit(ref, ids, NX, NY, 0.005, &tab, c ? edge : band, c ? ones : bw, c ? 2 : nb,
                  c ? 1e-6 : 4e-5, box, held, hb);
    uint8_t* work = malloc(tv_soil_deposit_work(t, box));
    tv_soil_deposit(t, &tab, c ? edge : band, c ? ones : bw, c ? 2 : nb, c ? 1e-6 : 4e-5, box, held,
                    hb, work);
    free(work);
    assert_memory_equal(ref, tv_terrain_heights_const(t), sizeof(float) * nc);
  }
  free(ref);
  tv_terrain_destroy(t);
}

/* tv_soil_state's one pass over the layers against a lookup by name for each, with layers of
 * the same first letters as the state's and some of the state's missing */
static void state_same_as_lookups(void** state) {
  (void)state;
  tvError err;
  tvGrid g = {8, 8, 0.01, 0, 0};
  tvTerrain* t = tv_terrain_make_flat(&g, 0.0, &err);
  static const char* const names[] = {"soil_id", "plastic_sinkage", "yield_pressure", "shear_x",
                                      "shear_y", "shear_step",      "height0"};
  for (int round = 0; round < 2; round++) {
    tvSoilState st;
    tv_soil_state(t, &st);
    const void* got[] = {st.soil,    st.plastic,    st.yield,  st.shear_x,
                         st.shear_y, st.shear_step, st.height0};
    for (int k = 0; k < 7; k++) assert_ptr_equal(got[k], tv_terrain_layer_const(t, names[k], NULL));
    // the second round: decoys first, then a few of the state's layers
    assert_non_null(tv_terrain_add_layer(t, "shear", TV_LAYER_F32, &err));
    assert_non_null(tv_terrain_add_layer(t, "shear_x2", TV_LAYER_F32, &err));
    assert_non_null(tv_terrain_add_layer(t, "soil", TV_LAYER_U8, &err));
    assert_non_null(tv_terrain_add_layer(t, "shear_y", TV_LAYER_F32, &err));
    assert_non_null(tv_terrain_add_layer(t, "height0", TV_LAYER_F32, &err));
    assert_non_null(tv_terrain_add_layer(t, "soil_id", TV_LAYER_U8, &err));
  }
  tvSoilState st;
  tv_soil_state(t, &st);
  assert_null(st.plastic);
  assert_non_null(st.soil);
  assert_non_null(st.shear_y);
  assert_non_null(st.height0);
  // the writable set: the same layers, handed out for writing
  uint64_t before = tv_terrain_edits(t);
  tvSoilLayers sl;
  tv_soil_layers(t, &sl);
  assert_true(tv_terrain_edits(t) > before);
  assert_null(sl.plastic);
  assert_ptr_equal(sl.shear_y, st.shear_y);
  assert_ptr_equal(sl.shear_x, tv_terrain_layer_const(t, "shear_x", NULL));
  assert_int_equal(tv_soil_prepare(t, &err), TV_OK);
  tv_soil_layers(t, &sl);
  void* want[] = {sl.plastic, sl.yield, sl.shear_x, sl.shear_y, sl.shear_step};
  for (int k = 0; k < 5; k++) {
    assert_non_null(want[k]);
    assert_ptr_equal(want[k], tv_terrain_layer_const(t, names[k + 1], NULL));
  }
  // the full set, of the right types: prepared already
  assert_int_equal(tv_soil_prepare(t, &err), TV_OK);
  uint64_t edits = tv_terrain_edits(t);
  assert_int_equal(tv_soil_prepare(t, &err), TV_OK);
  assert_true(tv_terrain_edits(t) == edits);
  tv_terrain_destroy(t);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(named_sets),
      cmocka_unit_test(checks_and_json),
      cmocka_unit_test(column_law),
      cmocka_unit_test(column_law_in_parts),
      cmocka_unit_test(deposits),
      cmocka_unit_test(deposit_work_mask_same_bits),
      cmocka_unit_test(deposit_same_as_plain_sweeps),
      cmocka_unit_test(deposit_same_as_plain_sweeps_wide),
      cmocka_unit_test(deposit_rows_same_as_plain_sweeps),
      cmocka_unit_test(deposit_without_ids_same_as_plain_sweeps),
      cmocka_unit_test(deposit_random_piles_same_as_plain_sweeps),
      cmocka_unit_test(state_same_as_lookups),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
