/* terrain_filter.c: cell-level clean-up of a gridded heightfield: neighbour outliers and
 * smoothing. Both read a copy of the heights and write each cell once, so threads cannot
 * change the result. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "terrain_import_internal.h"

static void sort_small(double* v, int n) {
  for (int i = 1; i < n; i++) {
    double x = v[i];
    int j = i - 1;
    while (j >= 0 && v[j] > x) {
      v[j + 1] = v[j];
      j--;
    }
    v[j + 1] = x;
  }
}

static double median_small(double* v, int n) {
  sort_small(v, n);
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

int64_t tv_filter_outlier_cells(const tvGrid* g, float* h, double k, double floor, int threads,
                                tvError* err) {
  int32_t nx = g->nx, ny = g->ny;
  size_t n = (size_t)nx * (size_t)ny;
  float* h0 = malloc(sizeof(float) * (n ? n : 1));
  if (!h0) return tv_error_set(err, TV_ERR_NOMEM, "outliers: out of memory");
  memcpy(h0, h, sizeof(float) * n);
  int64_t dropped = 0;
  // a cell is judged by its 8 neighbours only: its median (robust centre) and the median
  // absolute deviation around it (robust spread, 1.4826 MAD = sigma for normal noise)
#pragma omp parallel for num_threads(threads > 0 ? threads : 1) schedule(static) reduction(+ : dropped)
  for (int32_t j = 0; j < ny; j++)
    for (int32_t i = 0; i < nx; i++) {
      size_t c = (size_t)j * nx + i;
      if (isnan(h0[c])) continue;
      double v[8], dev[8];
      int m = 0;
      for (int dj = -1; dj <= 1; dj++)
        for (int di = -1; di <= 1; di++) {
          if (!di && !dj) continue;
          int32_t x = i + di, y = j + dj;
          if (x < 0 || y < 0 || x >= nx || y >= ny) continue;
          float q = h0[(size_t)y * nx + x];
          if (!isnan(q)) v[m++] = q;
        }
      if (m < 3) continue;
      double med = median_small(v, m);
      for (int q = 0; q < m; q++) dev[q] = fabs(v[q] - med);
      double sigma = 1.4826 * median_small(dev, m);
      double lim = k * sigma > floor ? k * sigma : floor;
      if (fabs(h0[c] - med) > lim) {
        h[c] = NAN;
        dropped++;
      }
    }
  free(h0);
  return dropped;
}

int tv_filter_smooth(const tvGrid* g, float* h, int passes, int threads, tvError* err) {
  int32_t nx = g->nx, ny = g->ny;
  size_t n = (size_t)nx * (size_t)ny;
  float* h0 = malloc(sizeof(float) * (n ? n : 1));
  if (!h0) return tv_error_set(err, TV_ERR_NOMEM, "smooth: out of memory");
  static const double w1[3] = {1, 2, 1};
  for (int p = 0; p < passes; p++) {
    memcpy(h0, h, sizeof(float) * n);
#pragma omp parallel for num_threads(threads > 0 ? threads : 1) schedule(static)
    for (int32_t j = 0; j < ny; j++)
      for (int32_t i = 0; i < nx; i++) {
        size_t c = (size_t)j * nx + i;
        if (isnan(h0[c])) continue;
        // binomial weights renormalised over the neighbours that have data
        double sw = 0, sv = 0;
        for (int dj = -1; dj <= 1; dj++)
          for (int di = -1; di <= 1; di++) {
            int32_t x = i + di, y = j + dj;
            if (x < 0 || y < 0 || x >= nx || y >= ny) continue;
            float q = h0[(size_t)y * nx + x];
            if (isnan(q)) continue;
            double w = w1[di + 1] * w1[dj + 1];
            sw += w;
            sv += w * q;
          }
        h[c] = (float)(sv / sw);
      }
  }
  free(h0);
  return TV_OK;
}
