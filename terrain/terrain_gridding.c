/* terrain_gridding.c: per-cell statistics of the points falling in each cell.
 *
 * Memory is a fixed number of bytes per cell (count, Welford mean and squared deviations, one
 * extreme, and for lowest-cluster the TV_LOW_K lowest heights), so it is proportional to the
 * grid, not to the cloud; only the median stores every height (4 bytes a point).
 * Threads split the grid into bands of rows. Each thread walks the whole batch in order and
 * takes the points of its band, so a cell always receives its points in input order and the
 * floating-point sums are the same bytes for any number of threads. */
#include <math.h>
#include <omp.h>
#include <stdlib.h>
#include <string.h>

#include "terrain_import_internal.h"

static void* alloc_cells(int64_t n, size_t size) {
  return calloc((size_t)(n ? n : 1), size);
}

int tv_accum_init(tvAccum* a, const tvGrid* g, tvStat stat, uint32_t* count, uint8_t* cls,
                  int threads, tvError* err) {
  memset(a, 0, sizeof *a);
  a->grid = *g;
  a->ncell = (int64_t)g->nx * g->ny;
  a->stat = stat;
  a->threads = threads > 0 ? threads : 1;
  a->count = count;
  a->cls = cls;
  a->mean = alloc_cells(a->ncell, sizeof(double));
  a->m2 = alloc_cells(a->ncell, sizeof(double));
  int ok = a->mean && a->m2;
  if (ok && (stat == TV_STAT_MIN || stat == TV_STAT_MAX))
    ok = (a->ext = alloc_cells(a->ncell, sizeof(float))) != NULL;
  if (ok && stat == TV_STAT_LOWEST_CLUSTER)
    ok = (a->low = alloc_cells(a->ncell * TV_LOW_K, sizeof(float))) != NULL;
  if (!ok) {
    tv_accum_free(a);
    return tv_error_set(err, TV_ERR_NOMEM, "gridding: cannot allocate the statistics of %lld cells",
                        (long long)a->ncell);
  }
  tv_accum_reset(a);
  return TV_OK;
}

void tv_accum_free(tvAccum* a) {
  free(a->mean);
  free(a->m2);
  free(a->ext);
  free(a->low);
  free(a->start);
  free(a->fill);
  free(a->vals);
  a->mean = a->m2 = NULL;
  a->ext = a->low = a->vals = NULL;
  a->start = NULL;
  a->fill = NULL;
}

void tv_accum_reset(tvAccum* a) {
  size_t n = (size_t)a->ncell;
  memset(a->count, 0, n * sizeof *a->count);
  memset(a->cls, 0, n);
  memset(a->mean, 0, n * sizeof *a->mean);
  memset(a->m2, 0, n * sizeof *a->m2);
  if (a->ext) memset(a->ext, 0, n * sizeof *a->ext);
  for (int k = 0; k < 3; k++) {
    a->lo[k] = INFINITY;
    a->hi[k] = -INFINITY;
  }
  a->used = a->outliers = 0;
}

typedef struct BandResult {
  double lo[3], hi[3];
  int64_t used, outliers;
} BandResult;

/* the reference height at local (x, y): bilinear between the cell centres around it, over
 * those with a reference */
static double clip_ref_at(const tvAccum* a, int64_t c, double x, double y) {
  const tvGrid* g = &a->grid;
  double u = (x - g->x0) / g->cell - 0.5, v = (y - g->y0) / g->cell - 0.5;
  double fi = floor(u), fj = floor(v);
  double fu = u - fi, fv = v - fj;
  int32_t i0 = (int32_t)fi, j0 = (int32_t)fj;
  double s = 0, w = 0;
  for (int dj = 0; dj < 2; dj++)
    for (int di = 0; di < 2; di++) {
      int32_t i = i0 + di, j = j0 + dj;
      if (i < 0 || j < 0 || i >= g->nx || j >= g->ny) continue;
      float r = a->clip_ref[(int64_t)j * g->nx + i];
      if (isnan(r)) continue;
      double wt = (di ? fu : 1 - fu) * (dj ? fv : 1 - fv);
      s += wt * r;
      w += wt;
    }
  return w > 0 ? s / w : a->clip_ref[c];
}

/* points of cells [c0, c1) of the batch, in order; the tallies stay in locals until the end,
 * since the threads' results sit side by side in memory and would share cache lines */
static void add_band(tvAccum* a, const tvBatch* b, tvAccumMode mode, int64_t c0, int64_t c1,
                     BandResult* r) {
  double lo0 = INFINITY, lo1 = INFINITY, lo2 = INFINITY, hi0 = -INFINITY, hi1 = -INFINITY,
         hi2 = -INFINITY;
  int64_t used = 0, outliers = 0;
  const int64_t* cell = b->cell;
  for (int64_t k = 0; k < b->n; k++) {
    int64_t c = cell[k];
    if (c < c0 || c >= c1) continue;
    double z = b->z[k];
    float zf = (float)z;
    if (a->clip_ref && isfinite(a->clip_band[c]) && b->x) {
      double ref = clip_ref_at(a, c, b->x[k], b->y[k]);
      if (!(fabs(z - ref) <= a->clip_band[c])) {
        outliers++;
        continue;
      }
    }
    used++;
    if (b->x) {
      double x = b->x[k], y = b->y[k]; /* finite: rejected points never get here */
      lo0 = x < lo0 ? x : lo0, lo1 = y < lo1 ? y : lo1, lo2 = z < lo2 ? z : lo2;
      hi0 = x > hi0 ? x : hi0, hi1 = y > hi1 ? y : hi1, hi2 = z > hi2 ? z : hi2;
    }
    if (mode == TV_ACCUM_SCATTER) {
      a->vals[a->start[c] + a->fill[c]++] = zf;
      continue;
    }
    uint32_t n = ++a->count[c];
    if (n == 0) a->count[c] = n = UINT32_MAX; /* saturate: never wrap to an empty cell */
    double d = z - a->mean[c];
    a->mean[c] += d / (double)n;
    a->m2[c] += d * (z - a->mean[c]);
    if (b->cls && b->cls[k] > a->cls[c]) a->cls[c] = b->cls[k];
    if (a->ext) {
      if (n == 1 || (a->stat == TV_STAT_MIN ? zf < a->ext[c] : zf > a->ext[c])) a->ext[c] = zf;
    }
    if (a->low) {
      // keep the TV_LOW_K lowest, ascending: insertion from the top
      float* v = a->low + (size_t)c * TV_LOW_K;
      int m = n <= TV_LOW_K ? (int)n - 1 : TV_LOW_K;
      if (m == TV_LOW_K) {
        if (!(zf < v[TV_LOW_K - 1])) continue;
        m = TV_LOW_K - 1;
      }
      while (m > 0 && v[m - 1] > zf) {
        v[m] = v[m - 1];
        m--;
      }
      v[m] = zf;
    }
  }
  r->lo[0] = lo0, r->lo[1] = lo1, r->lo[2] = lo2;
  r->hi[0] = hi0, r->hi[1] = hi1, r->hi[2] = hi2;
  r->used = used;
  r->outliers = outliers;
}

void tv_accum_add(tvAccum* a, const tvBatch* b, tvAccumMode mode) {
  int nt = a->threads;
  int32_t ny = a->grid.ny;
  if (nt > ny) nt = ny;
  BandResult res[64];
  if (nt > 64) nt = 64;
#pragma omp parallel for num_threads(nt) schedule(static, 1)
  for (int t = 0; t < nt; t++) {
    int64_t r0 = (int64_t)ny * t / nt, r1 = (int64_t)ny * (t + 1) / nt;
    add_band(a, b, mode, r0 * a->grid.nx, r1 * a->grid.nx, &res[t]);
  }
  for (int t = 0; t < nt; t++) {
    for (int q = 0; q < 3; q++) {
      if (res[t].lo[q] < a->lo[q]) a->lo[q] = res[t].lo[q];
      if (res[t].hi[q] > a->hi[q]) a->hi[q] = res[t].hi[q];
    }
    a->used += res[t].used;
    a->outliers += res[t].outliers;
  }
}

int tv_accum_begin_scatter(tvAccum* a, tvError* err) {
  int64_t total = 0;
  a->start = malloc(sizeof(int64_t) * (size_t)(a->ncell ? a->ncell : 1));
  a->fill = calloc((size_t)(a->ncell ? a->ncell : 1), sizeof(uint32_t));
  if (!a->start || !a->fill)
    return tv_error_set(err, TV_ERR_NOMEM, "median: cannot allocate the slots of %lld cells",
                        (long long)a->ncell);
  for (int64_t c = 0; c < a->ncell; c++) {
    a->start[c] = total;
    total += a->count[c];
  }
  a->vals = malloc(sizeof(float) * (size_t)(total ? total : 1));
  if (!a->vals)
    return tv_error_set(err, TV_ERR_NOMEM, "median: cannot hold %lld heights (%.1f MiB)",
                        (long long)total, (double)total * 4 / 1048576.0);
  // a scatter pass counts again through fill[], and the stats it would redo stay as they are
  for (int q = 0; q < 3; q++) {
    a->lo[q] = INFINITY;
    a->hi[q] = -INFINITY;
  }
  a->used = a->outliers = 0;
  return TV_OK;
}

double tv_lowest_cluster(const float* v, int m, int64_t count, double gap, int min_points) {
  if (m <= 0) return NAN;
  // sparse cells (airborne scans: a handful of points, most of them canopy) cannot hold a
  // cluster of min_points ground returns: a quarter of the cell's points is enough there
  int64_t quarter = count / 4 > 1 ? count / 4 : 1;
  if (quarter < min_points) min_points = (int)quarter;
  int best_i = 0, best_n = 0;
  for (int i = 0; i < m;) {
    int j = i;
    while (j + 1 < m && (double)v[j + 1] - (double)v[j] <= gap) j++;
    int n = j - i + 1;
    if (n >= min_points) {
      best_i = i;
      best_n = n;
      break;
    }
    // remember the largest run in case none is big enough (the lowest wins ties)
    if (n > best_n) {
      best_i = i;
      best_n = n;
    }
    i = j + 1;
  }
  double s = 0.0;
  for (int k = best_i; k < best_i + best_n; k++) s += v[k];
  return s / best_n;
}

static void swapf(float* a, float* b) {
  float t = *a;
  *a = *b;
  *b = t;
}

/* k-th smallest (0-based) by quickselect with a median-of-three pivot: deterministic */
static float select_k(float* v, int64_t n, int64_t k) {
  int64_t lo = 0, hi = n - 1;
  while (hi > lo) {
    int64_t mid = lo + (hi - lo) / 2;
    if (v[mid] < v[lo]) swapf(&v[mid], &v[lo]);
    if (v[hi] < v[lo]) swapf(&v[hi], &v[lo]);
    if (v[hi] < v[mid]) swapf(&v[hi], &v[mid]);
    float p = v[mid];
    int64_t i = lo, j = hi;
    while (i <= j) {
      while (v[i] < p) i++;
      while (v[j] > p) j--;
      if (i <= j) {
        swapf(&v[i], &v[j]);
        i++;
        j--;
      }
    }
    if (k <= j)
      hi = j;
    else if (k >= i)
      lo = i;
    else
      return v[k];
  }
  return v[k];
}

double tv_median_inplace(float* v, int64_t n) {
  if (n <= 0) return NAN;
  int64_t h = n / 2;
  double upper = select_k(v, n, h);
  if (n % 2) return upper;
  // the lower middle is the largest of the values left below position h
  float lower = v[0];
  for (int64_t k = 1; k < h; k++)
    if (v[k] > lower) lower = v[k];
  return 0.5 * ((double)lower + upper);
}

void tv_accum_finish(const tvAccum* a, double cluster_gap, int cluster_min, float* height,
                     float* spread) {
  int64_t nc = a->ncell;
#pragma omp parallel for num_threads(a->threads) schedule(static)
  for (int64_t c = 0; c < nc; c++) {
    uint32_t n = a->count[c];
    if (n == 0) {
      height[c] = NAN;
      spread[c] = NAN;
      continue;
    }
    spread[c] = (float)sqrt(a->m2[c] / n);
    double h;
    switch (a->stat) {
      case TV_STAT_MIN:
      case TV_STAT_MAX:
        h = a->ext[c];
        break;
      case TV_STAT_LOWEST_CLUSTER:
        h = tv_lowest_cluster(a->low + (size_t)c * TV_LOW_K, n < TV_LOW_K ? (int)n : TV_LOW_K, n,
                              cluster_gap, cluster_min);
        break;
      case TV_STAT_MEDIAN:
        h = a->vals ? tv_median_inplace(a->vals + a->start[c], a->fill[c]) : a->mean[c];
        break;
      default:
        h = a->mean[c];
    }
    height[c] = (float)h;
  }
}
