/* ev_internal.h: helpers shared by the ev/ source files (not installed, not for other modules). */
#ifndef TV_EV_INTERNAL_H
#define TV_EV_INTERNAL_H

#include "tv_ev.h"

/* Fritsch-Carlson tangents of a monotone cubic through (x[k], y[k]), n >= 2. */
void tv_ev_pchip_tangents(const double* x, const double* y, int n, double* m);
/* Value (and slope, when d is not NULL) of the cubic Hermite piece on [x0, x1] at x. */
double tv_ev_hermite(double x0, double x1, double y0, double y1, double m0, double m1, double x,
                     double* d);
/* Integral of the same piece from x0 to x. */
double tv_ev_hermite_integral(double x0, double x1, double y0, double y1, double m0, double m1,
                              double x);
/* Index k of the interval [x[k], x[k+1]] holding v (clamped to 0..n-2), by bisection. */
int tv_ev_interval(const double* x, int n, double v);

/* Validation helpers: each returns 0, or TV_ERR_INVALID with a message "WHERE.FIELD: VALUE,
 * expected ...". */
int tv_ev_check_positive(double v, const char* where, const char* field, tvError* err);
int tv_ev_check_nonneg(double v, const char* where, const char* field, tvError* err);
int tv_ev_check_range(double v, double lo, double hi, const char* where, const char* field,
                      tvError* err);

/* Smooth sign: tanh(x / eps). */
double tv_ev_smooth_sign(double x, double eps);

/* ---- the DAE integrator (IDA, dense), used by the linear graphs; in ev_sundials.c ---- */
typedef int (*tvEvResFn)(double t, const double* y, const double* yp, double* res, void* user);
typedef struct tvEvDae tvEvDae;
/* id: 1 for differential components, 0 for algebraic ones. */
tvEvDae* tv_ev_dae_create(int n, tvEvResFn res, void* user, double rtol, double atol,
                          const double* id, double t0, const double* y0, const double* yp0,
                          tvError* err);
void tv_ev_dae_destroy(tvEvDae* d);
/* Consistent initial values: algebraic components and derivatives of the differential ones. */
int tv_ev_dae_init(tvEvDae* d, double tout1, double* y, double* yp, tvError* err);
/* Integrate to tout; y and yp receive the solution there. */
int tv_ev_dae_advance(tvEvDae* d, double tout, double* t, double* y, double* yp, tvError* err);

#endif
