/* gen_marsyard.c: the project's default ground, a seeded Mars-yard terrain mesh for meshes/.
 *
 *   marsyard.obj   40 m x 40 m centred on the origin, z up, metres:
 *     ground    one object ("ground"), a 0.2 m vertex lattice carrying
 *               - gentle transverse dunes: 8 m wavelength, 0.2 m amplitude, crests 30 degrees
 *                 off the y axis, steeper lee than stoss (a second harmonic);
 *               - a 25 m swell of 0.3 m and 2 cm RMS fractal roughness (tv_terrain_make_rough);
 *               - craters with power-law sizes, cumulative N(>D) = N1 (D / 1 m)^-2 with
 *                 N1 = 0.005 per m^2, D from 0.5 m to 6 m; each a degraded bowl of depth
 *                 0.1 D and rim height 0.03 D, its ejecta falling as (r / R)^-3 out to 3 R;
 *     rocks     one object each ("rock_0001", ...), drawn from the Golombek-Rapp model of
 *               Mars rock populations: the fraction of area covered by rocks of diameter D or
 *               more is F(D) = k exp(-q D), q = 1.79 + 0.152 / k, here k = 0.05 (a rocky site);
 *               diameters 0.12 m to 1.0 m, so the count per m^2 with diameter >= D is
 *               N(D) = integral from D of (4 k q / (pi s^2)) exp(-q s) ds. Each rock is an
 *               irregular ellipsoid (icosphere, radii jittered 15 %), exposed height about half
 *               its diameter (as measured on Mars), the rest buried; rocks do not overlap.
 * usage: tv-gen-marsyard OUTDIR [--seed N]   (default seed 2024)
 * The output depends only on the seed: the same bytes on every machine. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tv_terrain.h"

#define SIZE 40.0
#define STEP 0.2
#define NV 201 /* SIZE / STEP + 1 vertices per side */

/* ---- ground ---- */

typedef struct Crater {
  double x, y, d;
} Crater;

static double crater_height(const Crater* c, double x, double y) {
  double R = 0.5 * c->d, depth = 0.1 * c->d, rim = 0.03 * c->d;
  double r = hypot(x - c->x, y - c->y) / R;
  if (r >= 3.0) return 0.0;
  if (r <= 1.0) return rim - (depth + rim) * (1.0 - r * r);
  // ejecta: continuous with the rim at r = 1, zero at r = 3
  return rim * (pow(r, -3.0) - 1.0 / 27.0) / (1.0 - 1.0 / 27.0);
}

static double dunes(double x, double y) {
  const double th = 30.0 * TV_PI / 180.0, lambda = 8.0, amp = 0.2;
  double s = 2.0 * TV_PI * (x * cos(th) + y * sin(th)) / lambda;
  double swell = 0.3 * sin(2.0 * TV_PI * x / 25.0 + 0.7) * cos(2.0 * TV_PI * y / 31.0);
  return amp * (sin(s) + 0.25 * sin(2.0 * s)) + swell;
}

/* ---- rocks ---- */

/* count per m^2 of rocks with diameter in [d, dmax], Golombek-Rapp, by Simpson's rule */
static double rock_density(double k, double d, double dmax) {
  double q = 1.79 + 0.152 / k;
  int n = 2000;
  double h = (dmax - d) / n, s = 0.0;
  for (int i = 0; i <= n; i++) {
    double x = d + i * h;
    double f = 4.0 * k * q / (TV_PI * x * x) * exp(-q * x);
    s += f * (i == 0 || i == n ? 1 : i % 2 ? 4 : 2);
  }
  return s * h / 3.0;
}

typedef struct Mesh {
  double v[42][3];
  int f[80][3];
  int nv, nf;
} Mesh;

static int midpoint(Mesh* m, int a, int b, int (*edges)[3], int* ne) {
  for (int k = 0; k < *ne; k++)
    if ((edges[k][0] == a && edges[k][1] == b) || (edges[k][0] == b && edges[k][1] == a))
      return edges[k][2];
  double* p = m->v[m->nv];
  double l = 0;
  for (int q = 0; q < 3; q++) p[q] = 0.5 * (m->v[a][q] + m->v[b][q]), l += p[q] * p[q];
  for (int q = 0; q < 3; q++) p[q] /= sqrt(l);
  edges[*ne][0] = a, edges[*ne][1] = b, edges[*ne][2] = m->nv;
  (*ne)++;
  return m->nv++;
}

/* a unit icosphere: the icosahedron, subdivided once when fine (42 vertices, 80 faces) */
static void icosphere(Mesh* m, int fine) {
  const double t = (1.0 + sqrt(5.0)) / 2.0;
  const double v[12][3] = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                           {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                           {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  static const int f[20][3] = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                               {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                               {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                               {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  m->nv = 12;
  for (int k = 0; k < 12; k++) {
    double l = sqrt(v[k][0] * v[k][0] + v[k][1] * v[k][1] + v[k][2] * v[k][2]);
    for (int q = 0; q < 3; q++) m->v[k][q] = v[k][q] / l;
  }
  if (!fine) {
    m->nf = 20;
    memcpy(m->f, f, sizeof f);
    return;
  }
  int edges[30][3], ne = 0;
  m->nf = 0;
  for (int k = 0; k < 20; k++) {
    int a = f[k][0], b = f[k][1], c = f[k][2];
    int ab = midpoint(m, a, b, edges, &ne), bc = midpoint(m, b, c, edges, &ne),
        ca = midpoint(m, c, a, edges, &ne);
    int g[4][3] = {{a, ab, ca}, {b, bc, ab}, {c, ca, bc}, {ab, bc, ca}};
    memcpy(m->f[m->nf], g, sizeof g);
    m->nf += 4;
  }
}

typedef struct Rock {
  double x, y, d;
} Rock;

int main(int argc, char** argv) {
  if (argc < 2) {
    fprintf(stderr, "usage: tv-gen-marsyard OUTDIR [--seed N]\n");
    return 2;
  }
  uint64_t seed = 2024;
  if (argc >= 4 && strcmp(argv[2], "--seed") == 0) seed = strtoull(argv[3], NULL, 10);
  char path[4096];
  snprintf(path, sizeof path, "%s/marsyard.obj", argv[1]);
  tvRng rng;
  tv_rng_seed(&rng, seed);

  // craters: inverse transform sampling of the truncated power law
  const double cmin = 0.5, cmax = 6.0, n1 = 0.005, b = 2.0;
  double ncrater = n1 * (pow(cmin, -b) - pow(cmax, -b)) * SIZE * SIZE;
  int nc = (int)lround(ncrater);
  Crater* cr = malloc(sizeof(Crater) * (size_t)(nc ? nc : 1));
  for (int k = 0; k < nc; k++) {
    double u = tv_rng_uniform(&rng);
    double a = pow(cmin, -b), z = pow(cmax, -b);
    cr[k].d = pow(a - u * (a - z), -1.0 / b);
    cr[k].x = (tv_rng_uniform(&rng) - 0.5) * (SIZE - 2.0);
    cr[k].y = (tv_rng_uniform(&rng) - 0.5) * (SIZE - 2.0);
  }

  // the ground lattice: dunes, swell, roughness (cell centres on the vertices) and craters
  tvGrid g = {NV, NV, STEP, -0.5 * SIZE - 0.5 * STEP, -0.5 * SIZE - 0.5 * STEP};
  tvRoughSpec rs = {0.0, 0.02, 2.0, 4, 0.5, seed};
  tvError err;
  tvTerrain* rough = tv_terrain_make_rough(&g, &rs, &err);
  if (!rough) {
    fprintf(stderr, "tv-gen-marsyard: %s\n", err.msg);
    return 1;
  }
  const float* rh = tv_terrain_heights_const(rough);
  double* zg = malloc(sizeof(double) * NV * NV);
  for (int j = 0; j < NV; j++)
    for (int i = 0; i < NV; i++) {
      double x = -0.5 * SIZE + i * STEP, y = -0.5 * SIZE + j * STEP;
      double z = dunes(x, y) + rh[j * NV + i];
      for (int k = 0; k < nc; k++) z += crater_height(&cr[k], x, y);
      zg[j * NV + i] = z;
    }
  tv_terrain_destroy(rough);

  // rocks: diameters by inverse transform of N(D), places by rejection of overlaps
  const double k_rock = 0.05, dmin = 0.12, dmax = 1.0;
  double dens = rock_density(k_rock, dmin, dmax);
  int nr_target = (int)lround(dens * SIZE * SIZE);
  // a table of N(D) to invert
  enum { TAB = 512 };
  double tab_d[TAB], tab_n[TAB];
  for (int k = 0; k < TAB; k++) {
    tab_d[k] = dmin + (dmax - dmin) * k / (TAB - 1);
    tab_n[k] = rock_density(k_rock, tab_d[k], dmax) / dens; /* 1 at dmin, 0 at dmax */
  }
  Rock* rocks = malloc(sizeof(Rock) * (size_t)(nr_target ? nr_target : 1));
  int nr = 0;
  for (int k = 0; k < nr_target; k++) {
    double u = tv_rng_uniform(&rng);
    int q = 1;
    while (q < TAB - 1 && tab_n[q] > u) q++;
    double f = (tab_n[q - 1] - u) / (tab_n[q - 1] - tab_n[q]);
    double d = tab_d[q - 1] + f * (tab_d[q] - tab_d[q - 1]);
    for (int tries = 0; tries < 20; tries++) {
      double x = (tv_rng_uniform(&rng) - 0.5) * (SIZE - 2 * d),
             y = (tv_rng_uniform(&rng) - 0.5) * (SIZE - 2 * d);
      int clear = 1;
      for (int r = 0; r < nr && clear; r++)
        clear = hypot(x - rocks[r].x, y - rocks[r].y) > 0.55 * (d + rocks[r].d);
      if (clear) {
        rocks[nr].x = x, rocks[nr].y = y, rocks[nr].d = d;
        nr++;
        break;
      }
    }
  }

  char tmp[4096 + 64];
  FILE* out = tv_file_begin(path, tmp, sizeof tmp, &err);
  if (!out) {
    fprintf(stderr, "tv-gen-marsyard: %s\n", err.msg);
    return 1;
  }
  fprintf(out,
          "# terravol Mars yard, generated by tools/gen_marsyard.c (seed %llu): 40 m x 40 m, z up, "
          "metres\n",
          (unsigned long long)seed);
  fprintf(out,
          "# %d craters (N(>D) = 0.005 D^-2 per m^2, 0.5-6 m), %d rocks (Golombek-Rapp k = 0.05, "
          "0.12-1 m)\n",
          nc, nr);
  fprintf(out, "o ground\n");
  for (int j = 0; j < NV; j++)
    for (int i = 0; i < NV; i++)
      fprintf(out, "v %.1f %.1f %.4f\n", -0.5 * SIZE + i * STEP, -0.5 * SIZE + j * STEP,
              zg[j * NV + i]);
  for (int j = 0; j + 1 < NV; j++)
    for (int i = 0; i + 1 < NV; i++) {
      int a = j * NV + i + 1; /* OBJ counts from 1 */
      fprintf(out, "f %d %d %d %d\n", a, a + 1, a + 1 + NV, a + NV);
    }
  int base = NV * NV;
  Mesh coarse, fine;
  icosphere(&coarse, 0);
  icosphere(&fine, 1);
  for (int r = 0; r < nr; r++) {
    const Rock* rk = &rocks[r];
    const Mesh* m = rk->d >= 0.3 ? &fine : &coarse;
    double ax = 0.5 * rk->d, ay = ax * (0.7 + 0.3 * tv_rng_uniform(&rng));
    double exposed = 0.5 * rk->d * (0.8 + 0.4 * tv_rng_uniform(&rng));
    double cz = 0.6 * exposed; /* vertical semi-axis: the centre sits below ground by the rest */
    double yaw = 2 * TV_PI * tv_rng_uniform(&rng), cy = cos(yaw), sy = sin(yaw);
    // ground under the rock's centre, by bilinear lookup in the lattice
    double fx = (rk->x + 0.5 * SIZE) / STEP, fy = (rk->y + 0.5 * SIZE) / STEP;
    int i0 = (int)floor(fx), j0 = (int)floor(fy);
    double tx = fx - i0, ty = fy - j0;
    double zb = (1 - tx) * (1 - ty) * zg[j0 * NV + i0] + tx * (1 - ty) * zg[j0 * NV + i0 + 1] +
                (1 - tx) * ty * zg[(j0 + 1) * NV + i0] + tx * ty * zg[(j0 + 1) * NV + i0 + 1];
    double zc = zb + exposed - cz;
    fprintf(out, "o rock_%04d\n", r + 1);
    for (int v = 0; v < m->nv; v++) {
      double s = 1.0 + 0.15 * (2 * tv_rng_uniform(&rng) - 1);
      double px = m->v[v][0] * ax * s, py = m->v[v][1] * ay * s, pz = m->v[v][2] * cz * s;
      fprintf(out, "v %.4f %.4f %.4f\n", rk->x + cy * px - sy * py, rk->y + sy * px + cy * py,
              zc + pz);
    }
    for (int f = 0; f < m->nf; f++)
      fprintf(out, "f %d %d %d\n", base + m->f[f][0] + 1, base + m->f[f][1] + 1,
              base + m->f[f][2] + 1);
    base += m->nv;
  }
  if (tv_file_commit(out, tmp, path, &err) != TV_OK) {
    fprintf(stderr, "tv-gen-marsyard: %s\n", err.msg);
    return 1;
  }
  double dsum = 0;
  int big = 0;
  for (int r = 0; r < nr; r++) dsum += rocks[r].d, big += rocks[r].d >= 0.3;
  printf(
      "tv-gen-marsyard: %s: %d x %d ground lattice, %d craters, %d rocks (of %d drawn; %d >= 0.3 "
      "m, mean %.3f m)\n",
      path, NV, NV, nc, nr, nr_target, big, nr ? dsum / nr : 0.0);
  free(cr);
  free(zg);
  free(rocks);
  return 0;
}
