/* terrain_make.c: flat, tilted and seeded rough terrains made in code. */
#include <math.h>
#include <stdlib.h>

#include "terrain_internal.h"

static double cell_x(const tvGrid* g, int32_t i) { return g->x0 + ((double)i + 0.5) * g->cell; }
static double cell_y(const tvGrid* g, int32_t j) { return g->y0 + ((double)j + 0.5) * g->cell; }

tvTerrain* tv_terrain_make_flat(const tvGrid* g, double z, tvError* err) {
  return tv_terrain_make_plane(g, z, 0.0, 0.0, err);
}

tvTerrain* tv_terrain_make_plane(const tvGrid* g, double z0, double sx, double sy, tvError* err) {
  if (!isfinite(z0) || !isfinite(sx) || !isfinite(sy)) {
    tv_error_set(err, TV_ERR_INVALID, "plane: z=%g slope=(%g, %g), expected finite values", z0, sx,
                 sy);
    return NULL;
  }
  tvTerrain* t = tv_terrain_create(g, err);
  if (!t) return NULL;
  float* h = tv_terrain_heights(t);
  for (int32_t j = 0; j < g->ny; j++) {
    double y = cell_y(g, j);
    float* row = h + (size_t)j * (size_t)g->nx;
    for (int32_t i = 0; i < g->nx; i++) row[i] = (float)(z0 + sx * cell_x(g, i) + sy * y);
  }
  if (tv_terrain_commit(t, err) != TV_OK) {
    tv_terrain_destroy(t);
    return NULL;
  }
  return t;
}

/* quintic smoothstep: C2 continuous interpolation weight */
static double fade(double t) { return t * t * t * (t * (t * 6.0 - 15.0) + 10.0); }

/* lattice value in [-1, 1) for octave o at integer point (ix, iy) */
static double lattice(uint64_t seed, int o, int64_t ix, int64_t iy) {
  uint64_t k = tv_hash64(seed ^ tv_hash64((uint64_t)o * 0x9E3779B97F4A7C15ull ^
                                          tv_hash64((uint64_t)ix ^ tv_hash64((uint64_t)iy))));
  return (double)(k >> 11) * 0x1.0p-52 - 1.0;
}

static double value_noise(uint64_t seed, int o, double x, double y) {
  double fx = floor(x), fy = floor(y);
  int64_t ix = (int64_t)fx, iy = (int64_t)fy;
  double u = fade(x - fx), v = fade(y - fy);
  double a = lattice(seed, o, ix, iy), b = lattice(seed, o, ix + 1, iy);
  double c = lattice(seed, o, ix, iy + 1), d = lattice(seed, o, ix + 1, iy + 1);
  return (a + (b - a) * u) * (1.0 - v) + (c + (d - c) * u) * v;
}

/* standard deviation of one octave of value noise with lattice values uniform in [-1, 1):
 * var = (1/3) * E1^2, E1 = mean over t of (1 - s)^2 + s^2 with s the fade weight */
static double octave_std(void) {
  const int n = 4096;
  double e1 = 0.0;
  for (int k = 0; k < n; k++) {
    double s = fade(((double)k + 0.5) / n);
    e1 += (1.0 - s) * (1.0 - s) + s * s;
  }
  e1 /= n;
  return sqrt(e1 * e1 / 3.0);
}

tvTerrain* tv_terrain_make_rough(const tvGrid* g, const tvRoughSpec* s, tvError* err) {
  if (!s || !isfinite(s->z0) || !(s->rms >= 0.0) || !isfinite(s->rms) || !(s->wavelength > 0.0) ||
      !isfinite(s->wavelength) || s->octaves < 1 || s->octaves > 16 || !(s->persistence > 0.0) ||
      s->persistence > 1.0) {
    tv_error_set(err, TV_ERR_INVALID,
                 "rough: rms=%g wavelength=%g octaves=%d persistence=%g, expected rms >= 0, "
                 "wavelength > 0, 1 <= octaves <= 16, 0 < persistence <= 1",
                 s ? s->rms : NAN, s ? s->wavelength : NAN, s ? s->octaves : 0,
                 s ? s->persistence : NAN);
    return NULL;
  }
  tvTerrain* t = tv_terrain_create(g, err);
  if (!t) return NULL;
  double amp[16], freq[16], sum2 = 0.0;
  for (int o = 0; o < s->octaves; o++) {
    amp[o] = pow(s->persistence, o);
    freq[o] = ldexp(1.0 / s->wavelength, o);
    sum2 += amp[o] * amp[o];
  }
  double scale = s->rms / (sqrt(sum2) * octave_std());
  float* h = tv_terrain_heights(t);
  // each cell depends only on its own position, so any split over threads gives the same bytes
#pragma omp parallel for schedule(static)
  for (int32_t j = 0; j < g->ny; j++) {
    double y = cell_y(g, j);
    float* row = h + (size_t)j * (size_t)g->nx;
    for (int32_t i = 0; i < g->nx; i++) {
      double x = cell_x(g, i), z = 0.0;
      for (int o = 0; o < s->octaves; o++) z += amp[o] * value_noise(s->seed, o, x * freq[o], y * freq[o]);
      row[i] = (float)(s->z0 + scale * z);
    }
  }
  if (tv_terrain_commit(t, err) != TV_OK) {
    tv_terrain_destroy(t);
    return NULL;
  }
  return t;
}
