/* ev_cycle.c: drive cycles (EPA text and CSV readers, interpolation, distance) and the road
 * grade as a function of distance. */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "ev_internal.h"

#define MPH 0.44704 /* m/s, exact */

void tv_ev_cycle_free(tvEvCycle* c) {
  if (!c) return;
  free(c->t);
  free(c->v);
  free(c->m);
  free(c->s);
  free(c);
}

static tvEvCycle* cycle_alloc(const char* name, int n, tvError* err) {
  tvEvCycle* c = calloc(1, sizeof *c);
  if (c) {
    c->n = n;
    c->t = malloc((size_t)n * sizeof(double));
    c->v = malloc((size_t)n * sizeof(double));
    c->m = malloc((size_t)n * sizeof(double));
    c->s = malloc((size_t)n * sizeof(double));
  }
  if (!c || !c->t || !c->v || !c->m || !c->s) {
    tv_ev_cycle_free(c);
    tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory for %d samples", name, n);
    return NULL;
  }
  snprintf(c->name, sizeof c->name, "%s", name);
  c->interp = TV_EV_INTERP_PCHIP;
  return c;
}

void tv_ev_cycle_set_interp(tvEvCycle* c, tvEvInterp interp) {
  c->interp = interp;
  if (interp == TV_EV_INTERP_PCHIP) {
    tv_ev_pchip_tangents(c->t, c->v, c->n, c->m);
  } else {
    for (int k = 0; k < c->n; k++) c->m[k] = 0.0;
  }
  c->s[0] = 0.0;
  for (int k = 0; k + 1 < c->n; k++) {
    double ds;
    if (interp == TV_EV_INTERP_PCHIP)
      ds = tv_ev_hermite_integral(c->t[k], c->t[k + 1], c->v[k], c->v[k + 1], c->m[k], c->m[k + 1],
                                  c->t[k + 1]);
    else
      ds = 0.5 * (c->v[k] + c->v[k + 1]) * (c->t[k + 1] - c->t[k]);
    c->s[k + 1] = c->s[k] + ds;
  }
}

tvEvCycle* tv_ev_cycle_create(const char* name, const double* t, const double* v, int n,
                              tvError* err) {
  if (n < 2) {
    tv_error_set(err, TV_ERR_INVALID, "%s: %d samples, expected at least 2", name, n);
    return NULL;
  }
  for (int k = 0; k < n; k++) {
    if (!isfinite(t[k]) || !isfinite(v[k])) {
      tv_error_set(err, TV_ERR_INVALID, "%s: sample %d is not finite", name, k);
      return NULL;
    }
    if (v[k] < 0) {
      tv_error_set(err, TV_ERR_INVALID, "%s: sample %d: speed %g m/s, expected >= 0", name, k,
                   v[k]);
      return NULL;
    }
    if (k > 0 && !(t[k] > t[k - 1])) {
      tv_error_set(err, TV_ERR_INVALID, "%s: sample %d: time %g s after %g s, expected increasing",
                   name, k, t[k], t[k - 1]);
      return NULL;
    }
  }
  tvEvCycle* c = cycle_alloc(name, n, err);
  if (!c) return NULL;
  memcpy(c->t, t, (size_t)n * sizeof *t);
  memcpy(c->v, v, (size_t)n * sizeof *v);
  tv_ev_cycle_set_interp(c, TV_EV_INTERP_PCHIP);
  return c;
}

/* ---- the readers: one growing pair of arrays, line numbers in every message ---- */

typedef struct Rows {
  double* t;
  double* v;
  int n, cap;
  int* line; /* file line of each row */
} Rows;

static int rows_push(Rows* r, double t, double v, int line) {
  if (r->n == r->cap) {
    int cap = r->cap ? 2 * r->cap : 1024;
    double* nt = realloc(r->t, (size_t)cap * sizeof *nt);
    if (nt) r->t = nt;
    double* nv = realloc(r->v, (size_t)cap * sizeof *nv);
    if (nv) r->v = nv;
    int* nl = realloc(r->line, (size_t)cap * sizeof *nl);
    if (nl) r->line = nl;
    if (!nt || !nv || !nl) return -1;
    r->cap = cap;
  }
  r->t[r->n] = t;
  r->v[r->n] = v;
  r->line[r->n] = line;
  r->n++;
  return 0;
}

static void rows_free(Rows* r) {
  free(r->t);
  free(r->v);
  free(r->line);
}

static const char* base_name(const char* path) {
  const char* b = strrchr(path, '/');
  return b ? b + 1 : path;
}

/* parse one number at *p (skipping blanks); returns 0 and advances, or -1 */
static int number(const char** p, double* out) {
  while (**p == ' ' || **p == '\t') (*p)++;
  if (**p == '"') (*p)++;
  char* end;
  errno = 0;
  double v = strtod(*p, &end);
  if (end == *p || errno == ERANGE || !isfinite(v)) return -1;
  *p = end;
  if (**p == '"') (*p)++;
  *out = v;
  return 0;
}

static int blank(const char* p) {
  while (*p && isspace((unsigned char)*p)) p++;
  return *p == '\0';
}

/* epa: 1 = EPA text (1 Hz, mph, tab), 0 = CSV (m/s, commas) */
static tvEvCycle* load_rows(const char* path, int epa, tvError* err) {
  const char* name = base_name(path);
  FILE* f = fopen(path, "r");
  if (!f) {
    tv_error_set(err, TV_ERR_IO, "%s: cannot open: %s", path, strerror(errno));
    return NULL;
  }
  Rows r = {0};
  char buf[512];
  int line = 0, rc = 0, header = epa ? 2 : 1;
  while (fgets(buf, sizeof buf, f)) {
    line++;
    if (line <= header) continue;
    if (blank(buf)) {
      // a blank line inside the data is a gap; blank lines at the end are harmless
      int more = 0;
      long pos = ftell(f);
      char rest[512];
      while (fgets(rest, sizeof rest, f))
        if (!blank(rest)) {
          more = 1;
          break;
        }
      fseek(f, pos, SEEK_SET);
      if (!more) break;
      rc = tv_error_set(err, TV_ERR_FORMAT, "%s:%d: empty line inside the data, expected a sample",
                        name, line);
      break;
    }
    const char* p = buf;
    double t, v;
    if (number(&p, &t)) {
      rc = tv_error_set(err, TV_ERR_FORMAT, "%s:%d: '%.40s' has no time, expected %s", name, line,
                        buf, epa ? "time_s<TAB>speed_mph" : "time_s,speed_m_s");
      break;
    }
    while (*p == ' ' || *p == '\t') p++;
    if (!epa) {
      if (*p != ',') {
        rc = tv_error_set(err, TV_ERR_FORMAT,
                          "%s:%d: no comma after the time, expected time_s,speed_m_s", name, line);
        break;
      }
      p++;
    }
    if (number(&p, &v)) {
      rc = tv_error_set(err, TV_ERR_FORMAT, "%s:%d: time %g has no speed, expected %s", name, line,
                        t, epa ? "time_s<TAB>speed_mph" : "time_s,speed_m_s");
      break;
    }
    if (v < 0) {
      rc = tv_error_set(err, TV_ERR_FORMAT, "%s:%d: speed %g %s at t = %g s, expected >= 0", name,
                        line, v, epa ? "mph" : "m/s", t);
      break;
    }
    if (r.n > 0 && !(t > r.t[r.n - 1])) {
      rc = tv_error_set(err, TV_ERR_FORMAT, "%s:%d: time %g s after %g s, expected increasing",
                        name, line, t, r.t[r.n - 1]);
      break;
    }
    // EPA schedules are sampled every second: anything else is a gap or a foreign file
    if (epa && r.n > 0 && fabs(t - r.t[r.n - 1] - 1.0) > 1e-9) {
      rc = tv_error_set(err, TV_ERR_FORMAT,
                        "%s:%d: time %g s after %g s, a gap (expected %g s, 1 Hz)", name, line, t,
                        r.t[r.n - 1], r.t[r.n - 1] + 1.0);
      break;
    }
    if (rows_push(&r, t, epa ? v * MPH : v, line)) {
      rc = tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", name);
      break;
    }
  }
  fclose(f);
  if (rc == 0 && r.n < 2)
    rc = tv_error_set(err, TV_ERR_FORMAT, "%s: %d samples after the header, expected at least 2",
                      name, r.n);
  if (rc == 0 && !epa) {
    // a gap in a CSV: a step over twice the median step
    double* steps = malloc((size_t)(r.n - 1) * sizeof *steps);
    if (!steps) {
      rc = tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", name);
    } else {
      for (int k = 0; k + 1 < r.n; k++) steps[k] = r.t[k + 1] - r.t[k];
      // median by insertion sort of a copy (cycles are small)
      double* s = malloc((size_t)(r.n - 1) * sizeof *s);
      if (!s) {
        rc = tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", name);
      } else {
        memcpy(s, steps, (size_t)(r.n - 1) * sizeof *s);
        for (int i = 1; i < r.n - 1; i++) {
          double x = s[i];
          int j = i - 1;
          while (j >= 0 && s[j] > x) {
            s[j + 1] = s[j];
            j--;
          }
          s[j + 1] = x;
        }
        double med = s[(r.n - 1) / 2];
        free(s);
        for (int k = 0; k + 1 < r.n; k++)
          if (steps[k] > 2.0 * med * (1 + 1e-9)) {
            rc = tv_error_set(err, TV_ERR_FORMAT,
                              "%s:%d: time %g s after %g s, a gap (the median step is %g s)", name,
                              r.line[k + 1], r.t[k + 1], r.t[k], med);
            break;
          }
      }
      free(steps);
    }
  }
  tvEvCycle* c = NULL;
  if (rc == 0) {
    char nm[64];
    snprintf(nm, sizeof nm, "%s", name);
    char* dot = strrchr(nm, '.');
    if (dot) *dot = '\0';
    c = tv_ev_cycle_create(nm, r.t, r.v, r.n, err);
  }
  rows_free(&r);
  return c;
}

tvEvCycle* tv_ev_cycle_load_epa(const char* path, tvError* err) {
  return load_rows(path, 1, err);
}
tvEvCycle* tv_ev_cycle_load_csv(const char* path, tvError* err) {
  return load_rows(path, 0, err);
}

tvEvCycle* tv_ev_cycle_load(const char* path, tvError* err) {
  size_t n = strlen(path);
  if (n > 4 && strcmp(path + n - 4, ".csv") == 0) return tv_ev_cycle_load_csv(path, err);
  return tv_ev_cycle_load_epa(path, err);
}

tvEvCycle* tv_ev_cycle_repeat(const tvEvCycle* c, int times, tvError* err) {
  if (times < 1) {
    tv_error_set(err, TV_ERR_INVALID, "%s: repeat %d, expected >= 1", c->name, times);
    return NULL;
  }
  // the joins: the next copy starts where the last one ended (its first sample dropped)
  int n = c->n + (times - 1) * (c->n - 1);
  tvEvCycle* r = cycle_alloc(c->name, n, err);
  if (!r) return NULL;
  double span = c->t[c->n - 1] - c->t[0];
  int k = 0;
  for (int rep = 0; rep < times; rep++)
    for (int j = rep ? 1 : 0; j < c->n; j++, k++) {
      r->t[k] = c->t[j] + rep * span;
      r->v[k] = c->v[j];
    }
  if (times > 1) snprintf(r->name, sizeof r->name, "%.50s x%d", c->name, times);
  tv_ev_cycle_set_interp(r, c->interp);
  return r;
}

void tv_ev_cycle_eval(const tvEvCycle* c, double t, double* v, double* a) {
  if (t <= c->t[0] || t >= c->t[c->n - 1]) {
    // before or after the cycle the vehicle is asked to hold its end speed
    *v = t <= c->t[0] ? c->v[0] : c->v[c->n - 1];
    *a = 0.0;
    return;
  }
  int k = tv_ev_interval(c->t, c->n, t);
  if (c->interp == TV_EV_INTERP_LINEAR) {
    double h = c->t[k + 1] - c->t[k];
    *a = (c->v[k + 1] - c->v[k]) / h;
    *v = c->v[k] + *a * (t - c->t[k]);
    return;
  }
  *v = tv_ev_hermite(c->t[k], c->t[k + 1], c->v[k], c->v[k + 1], c->m[k], c->m[k + 1], t, a);
}

double tv_ev_cycle_distance(const tvEvCycle* c, double t) {
  if (t <= c->t[0]) return c->v[0] * (t - c->t[0]);
  if (t >= c->t[c->n - 1]) return c->s[c->n - 1] + c->v[c->n - 1] * (t - c->t[c->n - 1]);
  int k = tv_ev_interval(c->t, c->n, t);
  if (c->interp == TV_EV_INTERP_LINEAR) {
    double h = c->t[k + 1] - c->t[k], a = (c->v[k + 1] - c->v[k]) / h, dt = t - c->t[k];
    return c->s[k] + c->v[k] * dt + 0.5 * a * dt * dt;
  }
  return c->s[k] + tv_ev_hermite_integral(c->t[k], c->t[k + 1], c->v[k], c->v[k + 1], c->m[k],
                                          c->m[k + 1], t);
}

double tv_ev_cycle_duration(const tvEvCycle* c) {
  return c->t[c->n - 1] - c->t[0];
}

double tv_ev_cycle_peak_speed(const tvEvCycle* c) {
  double m = 0.0;
  for (int k = 0; k < c->n; k++)
    if (c->v[k] > m) m = c->v[k];
  return m;
}

/* ---- grade ---- */

int tv_ev_grade_validate(const tvEvGrade* g, const char* where, tvError* err) {
  if (g->n < 0 || g->n > TV_EV_TABLE_MAX)
    return tv_error_set(err, TV_ERR_INVALID, "%s.grade: %d points, expected 0 to %d", where, g->n,
                        TV_EV_TABLE_MAX);
  for (int k = 0; k < g->n; k++) {
    if (!isfinite(g->s[k]) || !isfinite(g->grade[k]) || fabs(g->grade[k]) > 1.0)
      return tv_error_set(err, TV_ERR_INVALID,
                          "%s.grade[%d]: %g at %g m, expected |grade| <= 1 (rise/run)", where, k,
                          g->grade[k], g->s[k]);
    if (k > 0 && !(g->s[k] > g->s[k - 1]))
      return tv_error_set(err, TV_ERR_INVALID,
                          "%s.grade[%d]: distance %g m after %g m, expected increasing", where, k,
                          g->s[k], g->s[k - 1]);
  }
  return TV_OK;
}

double tv_ev_grade_eval(const tvEvGrade* g, double s) {
  if (g->n == 0) return 0.0;
  if (g->n == 1 || s <= g->s[0]) return g->grade[0];
  if (s >= g->s[g->n - 1]) return g->grade[g->n - 1];
  int k = tv_ev_interval(g->s, g->n, s);
  double w = (s - g->s[k]) / (g->s[k + 1] - g->s[k]);
  return (1 - w) * g->grade[k] + w * g->grade[k + 1];
}
