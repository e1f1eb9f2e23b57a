/* terrain_fill.c: filling interior holes of a heightfield.
 *
 * A hole is a 4-connected region of no-data cells. Regions that touch the grid's border stay
 * no-data: nothing bounds them on that side, so any value would be invented. Inside the others,
 * cells within max_dist of data are filled from the nearest data along the 8 grid directions:
 * each pair of opposite directions that both reach data gives the linear interpolation along
 * that line, and the pairs are averaged with weight 1 / span^2. Every pair reproduces a plane
 * exactly, so the fill does too; where no pair closes (a bay of the hole), single directions
 * are weighted by 1 / distance^2, and failing those the nearest data cell (exact Euclidean
 * distance transform, Felzenszwalb and Huttenlocher's lower envelope of parabolas) gives the
 * value. All reads are of the original heights, so the result does not depend on the order in
 * which threads take the cells. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "terrain_import_internal.h"

enum { DATA = 0, HOLE = 1, BORDER = 2 };

/* mark no-data cells connected to the border */
static int mark_border_holes(const tvGrid* g, const float* h, uint8_t* state, tvError* err) {
  int32_t nx = g->nx, ny = g->ny;
  int64_t n = (int64_t)nx * ny;
  for (int64_t c = 0; c < n; c++) state[c] = isnan(h[c]) ? HOLE : DATA;
  int64_t* queue = malloc(sizeof(int64_t) * (size_t)n);
  if (!queue)
    return tv_error_set(err, TV_ERR_NOMEM, "fill: cannot allocate a queue of %lld cells",
                        (long long)n);
  int64_t qn = 0;
  for (int32_t i = 0; i < nx; i++) {
    int64_t a = i, b = (int64_t)(ny - 1) * nx + i;
    if (state[a] == HOLE) state[a] = BORDER, queue[qn++] = a;
    if (state[b] == HOLE) state[b] = BORDER, queue[qn++] = b;
  }
  for (int32_t j = 0; j < ny; j++) {
    int64_t a = (int64_t)j * nx, b = a + nx - 1;
    if (state[a] == HOLE) state[a] = BORDER, queue[qn++] = a;
    if (state[b] == HOLE) state[b] = BORDER, queue[qn++] = b;
  }
  for (int64_t q = 0; q < qn; q++) {
    int64_t c = queue[q];
    int32_t i = (int32_t)(c % nx), j = (int32_t)(c / nx);
    int64_t nb[4] = {i > 0 ? c - 1 : -1, i + 1 < nx ? c + 1 : -1, j > 0 ? c - nx : -1,
                     j + 1 < ny ? c + nx : -1};
    for (int k = 0; k < 4; k++)
      if (nb[k] >= 0 && state[nb[k]] == HOLE) {
        state[nb[k]] = BORDER;
        queue[qn++] = nb[k];
      }
  }
  free(queue);
  return TV_OK;
}

/* squared distance (in cells) to the nearest data cell and that cell, for every cell */
static int distance_transform(const tvGrid* g, const uint8_t* state, float* d2, int64_t* nearest,
                              int threads, tvError* err) {
  int32_t nx = g->nx, ny = g->ny;
  int32_t* near_row = malloc(sizeof(int32_t) * (size_t)nx * (size_t)ny);
  if (!near_row)
    return tv_error_set(err, TV_ERR_NOMEM, "fill: cannot allocate the distance transform");
    // columns: nearest data row above or below, by two sweeps
#pragma omp parallel for num_threads(threads) schedule(static)
  for (int32_t i = 0; i < nx; i++) {
    int32_t last = -1;
    for (int32_t j = 0; j < ny; j++) {
      if (state[(int64_t)j * nx + i] == DATA) last = j;
      near_row[(int64_t)j * nx + i] = last;
    }
    last = -1;
    for (int32_t j = ny - 1; j >= 0; j--) {
      int64_t c = (int64_t)j * nx + i;
      if (state[c] == DATA) last = j;
      int32_t up = near_row[c];
      if (last >= 0 && (up < 0 || last - j < j - up)) near_row[c] = last;
    }
  }
  // rows: lower envelope of the parabolas (i - q)^2 + f(q), f the column distance squared
  int ok = 1;
#pragma omp parallel num_threads(threads)
  {
    int32_t* v = malloc(sizeof(int32_t) * (size_t)nx);
    double* z = malloc(sizeof(double) * ((size_t)nx + 1));
    double* f = malloc(sizeof(double) * (size_t)nx);
    // every thread must meet the loop, so one that lacks memory skips its rows and says so
#pragma omp for schedule(static)
    for (int32_t j = 0; j < ny; j++) {
      if (!v || !z || !f) {
#pragma omp atomic write
        ok = 0;
        continue;
      }
      int64_t row = (int64_t)j * nx;
      int kcount = 0;
      for (int32_t q = 0; q < nx; q++) {
        int32_t r = near_row[row + q];
        f[q] = r < 0 ? INFINITY : (double)(r - j) * (r - j);
      }
      // parabolas of finite f only
      int k = -1;
      for (int32_t q = 0; q < nx; q++) {
        if (!isfinite(f[q])) continue;
        double s = -INFINITY;
        while (k >= 0) {
          s = ((f[q] + (double)q * q) - (f[v[k]] + (double)v[k] * v[k])) / (2.0 * q - 2.0 * v[k]);
          if (s <= z[k])
            k--;
          else
            break;
        }
        k++;
        v[k] = q;
        z[k] = k == 0 ? -INFINITY : s;
        z[k + 1] = INFINITY;
      }
      kcount = k + 1;
      int kk = 0;
      for (int32_t q = 0; q < nx; q++) {
        int64_t c = row + q;
        if (kcount == 0) {
          d2[c] = INFINITY;
          nearest[c] = -1;
          continue;
        }
        while (z[kk + 1] < q) kk++;
        int32_t p = v[kk];
        d2[c] = (float)((double)(q - p) * (q - p) + f[p]);
        nearest[c] = (int64_t)near_row[row + p] * nx + p;
      }
    }
    free(v);
    free(z);
    free(f);
  }
  free(near_row);
  if (!ok)
    return tv_error_set(err, TV_ERR_NOMEM, "fill: cannot allocate the distance transform rows");
  return TV_OK;
}

static const int dirs[8][2] = {{1, 0}, {-1, 0},  {0, 1},  {0, -1},
                               {1, 1}, {-1, -1}, {1, -1}, {-1, 1}};

/* value of hole cell (i, j) from the original heights h0 */
static float interpolate(const tvGrid* g, const float* h0, const uint8_t* state, int32_t i,
                         int32_t j, int32_t reach, int64_t nearest) {
  double val[8], dist[8];
  for (int d = 0; d < 8; d++) {
    val[d] = NAN;
    dist[d] = 0;
    int32_t x = i, y = j;
    for (int32_t s = 1; s <= reach; s++) {
      x += dirs[d][0];
      y += dirs[d][1];
      if (x < 0 || y < 0 || x >= g->nx || y >= g->ny) break;
      int64_t c = (int64_t)y * g->nx + x;
      if (state[c] == DATA) {
        val[d] = h0[c];
        dist[d] = s * (d >= 4 ? sqrt(2.0) : 1.0);
        break;
      }
    }
  }
  double sw = 0, sv = 0;
  for (int p = 0; p < 8; p += 2) {
    if (isnan(val[p]) || isnan(val[p + 1])) continue;
    double span = dist[p] + dist[p + 1];
    double v = (val[p] * dist[p + 1] + val[p + 1] * dist[p]) / span;
    double w = 1.0 / (span * span);
    sv += w * v;
    sw += w;
  }
  if (sw > 0) return (float)(sv / sw);
  for (int d = 0; d < 8; d++) {
    if (isnan(val[d])) continue;
    double w = 1.0 / (dist[d] * dist[d]);
    sv += w * val[d];
    sw += w;
  }
  if (sw > 0) return (float)(sv / sw);
  return nearest >= 0 ? h0[nearest] : NAN;
}

int64_t tv_fill_holes(const tvGrid* g, float* h, uint8_t* filled, double max_dist, int threads,
                      tvError* err) {
  int64_t n = (int64_t)g->nx * g->ny;
  if (threads < 1) threads = 1;
  uint8_t* state = malloc((size_t)n);
  float* d2 = malloc(sizeof(float) * (size_t)n);
  int64_t* nearest = malloc(sizeof(int64_t) * (size_t)n);
  float* h0 = malloc(sizeof(float) * (size_t)n);
  int64_t count = 0;
  int rc = (state && d2 && nearest && h0) ? TV_OK
                                          : tv_error_set(err, TV_ERR_NOMEM, "fill: out of memory");
  if (rc == TV_OK) rc = mark_border_holes(g, h, state, err);
  if (rc == TV_OK) rc = distance_transform(g, state, d2, nearest, threads, err);
  if (rc == TV_OK) {
    memcpy(h0, h, sizeof(float) * (size_t)n);
    double lim = max_dist / g->cell;
    double lim2 = lim * lim;
    // directions may have to cross more of the hole than the nearest data is away
    int32_t reach = (int32_t)fmin(ceil(2.0 * lim) + 2.0, (double)(g->nx > g->ny ? g->nx : g->ny));
#pragma omp parallel for num_threads(threads) schedule(dynamic, 16) reduction(+ : count)
    for (int32_t j = 0; j < g->ny; j++)
      for (int32_t i = 0; i < g->nx; i++) {
        int64_t c = (int64_t)j * g->nx + i;
        if (state[c] != HOLE || !(d2[c] <= lim2 + 1e-9)) continue;
        float v = interpolate(g, h0, state, i, j, reach, nearest[c]);
        if (isnan(v)) continue;
        h[c] = v;
        filled[c] = 1;
        count++;
      }
  }
  free(state);
  free(d2);
  free(nearest);
  free(h0);
  return rc == TV_OK ? count : rc;
}
