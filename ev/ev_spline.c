/* ev_spline.c: monotone cubic interpolation (Fritsch-Carlson) and bilinear maps. */
#include <math.h>
#include <string.h>

#include "ev_internal.h"

void tv_ev_pchip_tangents(const double* x, const double* y, int n, double* m) {
  if (n < 2) {
    if (n == 1) m[0] = 0.0;
    return;
  }
  // secants of the intervals; the first pass stores them in m[k] for interval k
  double prev = 0.0;
  for (int k = 0; k < n - 1; k++) {
    double d = (y[k + 1] - y[k]) / (x[k + 1] - x[k]);
    if (k == 0) {
      m[0] = d;
    } else {
      // three-point tangent, zero at a local extremum so the curve cannot overshoot there
      m[k] = (prev * d <= 0.0) ? 0.0 : 0.5 * (prev + d);
    }
    prev = d;
  }
  m[n - 1] = prev;
  // Fritsch-Carlson: keep (alpha, beta) of each interval inside the circle of radius 3, a
  // sufficient condition for the cubic piece to be monotone
  for (int k = 0; k < n - 1; k++) {
    double d = (y[k + 1] - y[k]) / (x[k + 1] - x[k]);
    if (d == 0.0) {
      m[k] = 0.0;
      m[k + 1] = 0.0;
      continue;
    }
    double a = m[k] / d, b = m[k + 1] / d;
    // a tangent against the data's direction would break monotonicity: flatten it
    if (a < 0.0) {
      m[k] = 0.0;
      a = 0.0;
    }
    if (b < 0.0) {
      m[k + 1] = 0.0;
      b = 0.0;
    }
    double r = a * a + b * b;
    if (r > 9.0) {
      double tau = 3.0 / sqrt(r);
      m[k] = tau * a * d;
      m[k + 1] = tau * b * d;
    }
  }
}

double tv_ev_hermite(double x0, double x1, double y0, double y1, double m0, double m1, double x,
                     double* d) {
  double h = x1 - x0, s = (x - x0) / h, s2 = s * s, s3 = s2 * s;
  double h00 = 2 * s3 - 3 * s2 + 1, h10 = s3 - 2 * s2 + s, h01 = -2 * s3 + 3 * s2, h11 = s3 - s2;
  if (d) {
    double d00 = 6 * s2 - 6 * s, d10 = 3 * s2 - 4 * s + 1, d01 = -6 * s2 + 6 * s,
           d11 = 3 * s2 - 2 * s;
    *d = (d00 * y0 + d01 * y1) / h + d10 * m0 + d11 * m1;
  }
  return h00 * y0 + h * h10 * m0 + h01 * y1 + h * h11 * m1;
}

double tv_ev_hermite_integral(double x0, double x1, double y0, double y1, double m0, double m1,
                              double x) {
  double h = x1 - x0, s = (x - x0) / h, s2 = s * s, s3 = s2 * s, s4 = s3 * s;
  // the basis functions integrated from 0 to s
  double H00 = 0.5 * s4 - s3 + s, H10 = 0.25 * s4 - 2.0 * s3 / 3.0 + 0.5 * s2;
  double H01 = -0.5 * s4 + s3, H11 = 0.25 * s4 - s3 / 3.0;
  return h * (H00 * y0 + h * H10 * m0 + H01 * y1 + h * H11 * m1);
}

int tv_ev_interval(const double* x, int n, double v) {
  if (n < 2 || v <= x[0]) return 0;
  if (v >= x[n - 1]) return n - 2;
  int lo = 0, hi = n - 1;
  while (hi - lo > 1) {
    int mid = (lo + hi) / 2;
    if (x[mid] <= v)
      lo = mid;
    else
      hi = mid;
  }
  return lo;
}

int tv_ev_spline_init(tvEvSpline* s, const double* x, const double* y, int n, const char* field,
                      tvError* err) {
  if (n < 2 || n > TV_EV_TABLE_MAX)
    return tv_error_set(err, TV_ERR_INVALID, "%s: %d points, expected 2 to %d", field, n,
                        TV_EV_TABLE_MAX);
  for (int k = 0; k < n; k++) {
    if (!isfinite(x[k]) || !isfinite(y[k]))
      return tv_error_set(err, TV_ERR_INVALID, "%s[%d]: (%g, %g), expected finite numbers", field,
                          k, x[k], y[k]);
    if (k > 0 && !(x[k] > x[k - 1]))
      return tv_error_set(err, TV_ERR_INVALID,
                          "%s[%d]: abscissa %g after %g, expected strictly increasing", field, k,
                          x[k], x[k - 1]);
  }
  memset(s, 0, sizeof *s);
  s->n = n;
  memcpy(s->x, x, (size_t)n * sizeof *x);
  memcpy(s->y, y, (size_t)n * sizeof *y);
  tv_ev_pchip_tangents(s->x, s->y, n, s->m);
  return TV_OK;
}

double tv_ev_spline_eval(const tvEvSpline* s, double x, double* dydx) {
  int n = s->n;
  if (n == 1) {
    if (dydx) *dydx = 0.0;
    return s->y[0];
  }
  // outside the table: continue along the end tangent (C1 at the ends)
  if (x < s->x[0]) {
    if (dydx) *dydx = s->m[0];
    return s->y[0] + s->m[0] * (x - s->x[0]);
  }
  if (x > s->x[n - 1]) {
    if (dydx) *dydx = s->m[n - 1];
    return s->y[n - 1] + s->m[n - 1] * (x - s->x[n - 1]);
  }
  int k = tv_ev_interval(s->x, n, x);
  return tv_ev_hermite(s->x[k], s->x[k + 1], s->y[k], s->y[k + 1], s->m[k], s->m[k + 1], x, dydx);
}

double tv_ev_spline_integral(const tvEvSpline* s, double x) {
  double sum = 0.0;
  for (int k = 0; k < s->n - 1; k++) {
    if (x <= s->x[k]) break;
    double xe = x < s->x[k + 1] ? x : s->x[k + 1];
    sum += tv_ev_hermite_integral(s->x[k], s->x[k + 1], s->y[k], s->y[k + 1], s->m[k], s->m[k + 1],
                                  xe);
  }
  return sum;
}

int tv_ev_map_init(tvEvMap* m, const double* x, int nx, const double* y, int ny, const double* z,
                   const char* field, tvError* err) {
  if (nx < 1 || nx > TV_EV_MAP_MAX || ny < 1 || ny > TV_EV_MAP_MAX)
    return tv_error_set(err, TV_ERR_INVALID, "%s: %d x %d points, expected 1 to %d per axis", field,
                        nx, ny, TV_EV_MAP_MAX);
  for (int i = 1; i < nx; i++)
    if (!(x[i] > x[i - 1]))
      return tv_error_set(err, TV_ERR_INVALID,
                          "%s: first axis [%d] = %g after %g, expected increasing", field, i, x[i],
                          x[i - 1]);
  for (int j = 1; j < ny; j++)
    if (!(y[j] > y[j - 1]))
      return tv_error_set(err, TV_ERR_INVALID,
                          "%s: second axis [%d] = %g after %g, expected increasing", field, j, y[j],
                          y[j - 1]);
  for (int k = 0; k < nx * ny; k++)
    if (!isfinite(z[k]))
      return tv_error_set(err, TV_ERR_INVALID, "%s: value [%d][%d] is not finite", field, k / ny,
                          k % ny);
  memset(m, 0, sizeof *m);
  m->nx = nx;
  m->ny = ny;
  memcpy(m->x, x, (size_t)nx * sizeof *x);
  memcpy(m->y, y, (size_t)ny * sizeof *y);
  memcpy(m->z, z, (size_t)(nx * ny) * sizeof *z);
  return TV_OK;
}

static void axis_weight(const double* a, int n, double v, int* k, double* w) {
  if (n == 1 || v <= a[0]) {
    *k = 0;
    *w = 0.0;
    return;
  }
  if (v >= a[n - 1]) {
    *k = n - 2;
    *w = 1.0;
    return;
  }
  *k = tv_ev_interval(a, n, v);
  *w = (v - a[*k]) / (a[*k + 1] - a[*k]);
}

double tv_ev_map_eval(const tvEvMap* m, double x, double y) {
  int i, j;
  double wx, wy;
  axis_weight(m->x, m->nx, x, &i, &wx);
  axis_weight(m->y, m->ny, y, &j, &wy);
  int i1 = m->nx > 1 ? i + 1 : i, j1 = m->ny > 1 ? j + 1 : j;
  double z00 = m->z[i * m->ny + j], z01 = m->z[i * m->ny + j1];
  double z10 = m->z[i1 * m->ny + j], z11 = m->z[i1 * m->ny + j1];
  return (1 - wx) * ((1 - wy) * z00 + wy * z01) + wx * ((1 - wy) * z10 + wy * z11);
}

/* ---- validation helpers ---- */

int tv_ev_check_positive(double v, const char* where, const char* field, tvError* err) {
  if (isfinite(v) && v > 0.0) return TV_OK;
  return tv_error_set(err, TV_ERR_INVALID, "%s.%s: %g, expected > 0", where, field, v);
}

int tv_ev_check_nonneg(double v, const char* where, const char* field, tvError* err) {
  if (isfinite(v) && v >= 0.0) return TV_OK;
  return tv_error_set(err, TV_ERR_INVALID, "%s.%s: %g, expected >= 0", where, field, v);
}

int tv_ev_check_range(double v, double lo, double hi, const char* where, const char* field,
                      tvError* err) {
  if (isfinite(v) && v >= lo && v <= hi) return TV_OK;
  return tv_error_set(err, TV_ERR_INVALID, "%s.%s: %g, expected %g to %g", where, field, v, lo, hi);
}

double tv_ev_smooth_sign(double x, double eps) {
  return tanh(x / eps);
}
