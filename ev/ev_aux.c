/* ev_aux.c: auxiliary loads: a constant base load and scheduled ones. */
#include <math.h>

#include "ev_internal.h"

int tv_ev_aux_validate(const tvEvAuxParams* p, const char* where, tvError* err) {
  if (tv_ev_check_nonneg(p->base_W, where, "base_W", err)) return TV_ERR_INVALID;
  if (p->n < 0 || p->n > TV_EV_SCHEDULE_MAX)
    return tv_error_set(err, TV_ERR_INVALID, "%s.schedule: %d entries, expected at most %d", where,
                        p->n, TV_EV_SCHEDULE_MAX);
  for (int k = 0; k < p->n; k++) {
    if (!(p->end_s[k] > p->start_s[k]) || !isfinite(p->start_s[k]))
      return tv_error_set(err, TV_ERR_INVALID,
                          "%s.schedule[%d]: from %g s to %g s, expected end > start", where, k,
                          p->start_s[k], p->end_s[k]);
    if (!isfinite(p->power_W[k]) || !(p->period_s[k] >= 0))
      return tv_error_set(err, TV_ERR_INVALID,
                          "%s.schedule[%d]: power %g W period %g s, expected finite, period >= 0",
                          where, k, p->power_W[k], p->period_s[k]);
    if (p->period_s[k] > 0 && p->period_s[k] < p->end_s[k] - p->start_s[k])
      return tv_error_set(err, TV_ERR_INVALID,
                          "%s.schedule[%d].period_s: %g, expected 0 or at least the on time %g s",
                          where, k, p->period_s[k], p->end_s[k] - p->start_s[k]);
  }
  return TV_OK;
}

static int active(const tvEvAuxParams* p, int k, double t) {
  if (t < p->start_s[k]) return 0;
  double on = p->end_s[k] - p->start_s[k];
  if (p->period_s[k] > 0) return fmod(t - p->start_s[k], p->period_s[k]) < on;
  return t < p->end_s[k];
}

double tv_ev_aux_power(const tvEvAuxParams* p, double t) {
  double w = p->base_W;
  for (int k = 0; k < p->n; k++)
    if (active(p, k, t)) w += p->power_W[k];
  return w;
}

double tv_ev_aux_next_change(const tvEvAuxParams* p, double t) {
  double best = INFINITY;
  for (int k = 0; k < p->n; k++) {
    double s = p->start_s[k], on = p->end_s[k] - s, next;
    if (t < s) {
      next = s;
    } else if (p->period_s[k] > 0) {
      double per = p->period_s[k], base = s + floor((t - s) / per) * per;
      next = t < base + on ? base + on : base + per;
      if (next <= t) next += per;
    } else {
      next = t < p->end_s[k] ? p->end_s[k] : INFINITY;
    }
    if (next < best) best = next;
  }
  return best;
}
