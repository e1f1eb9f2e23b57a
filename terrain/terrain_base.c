/* terrain_base.c: errors, rotations, random numbers and atomic files shared by all modules. */
#define _POSIX_C_SOURCE 200809L
#include "tv_base.h"

#include <ctype.h>
#include <errno.h>
#include <stdlib.h>
#include <math.h>
#include <sched.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

const char* tv_strerror(int code) {
  switch (code) {
    case TV_OK: return "ok";
    case TV_ERR_INVALID: return "invalid argument";
    case TV_ERR_IO: return "input/output error";
    case TV_ERR_FORMAT: return "bad file format";
    case TV_ERR_NOMEM: return "out of memory";
    case TV_ERR_UNSUPPORTED: return "not supported";
    case TV_ERR_NUMERIC: return "numerical failure";
    default: return "unknown error";
  }
}

int tv_error_set(tvError* err, int code, const char* fmt, ...) {
  if (err) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err->msg, sizeof err->msg, fmt, ap);
    va_end(ap);
    err->code = code;
    // keep the message on one line
    for (char* c = err->msg; *c; c++)
      if (*c == '\n' || *c == '\r') *c = ' ';
  }
  return code;
}

void tv_error_clear(tvError* err) {
  if (err) {
    err->code = TV_OK;
    err->msg[0] = '\0';
  }
}

void tv_quat_mul(const double a[4], const double b[4], double out[4]) {
  double w = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
  double x = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
  double y = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
  double z = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
  out[0] = w;
  out[1] = x;
  out[2] = y;
  out[3] = z;
}

int tv_quat_normalize(double q[4]) {
  double n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (!(n > 0.0) || !isfinite(n)) return TV_ERR_INVALID;
  for (int i = 0; i < 4; i++) q[i] /= n;
  return TV_OK;
}

void tv_quat_to_mat(const double q[4], double m[9]) {
  double w = q[0], x = q[1], y = q[2], z = q[3];
  m[0] = 1 - 2 * (y * y + z * z);
  m[1] = 2 * (x * y - w * z);
  m[2] = 2 * (x * z + w * y);
  m[3] = 2 * (x * y + w * z);
  m[4] = 1 - 2 * (x * x + z * z);
  m[5] = 2 * (y * z - w * x);
  m[6] = 2 * (x * z - w * y);
  m[7] = 2 * (y * z + w * x);
  m[8] = 1 - 2 * (x * x + y * y);
}

void tv_quat_from_axis_angle(const double axis[3], double angle, double q[4]) {
  double n = sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
  double s = n > 0 ? sin(0.5 * angle) / n : 0.0;
  q[0] = cos(0.5 * angle);
  q[1] = axis[0] * s;
  q[2] = axis[1] * s;
  q[3] = axis[2] * s;
}

tvPose tv_pose_from_euler(double x, double y, double z, double roll, double pitch, double yaw) {
  tvPose p;
  p.pos[0] = x;
  p.pos[1] = y;
  p.pos[2] = z;
  const double ex[3] = {1, 0, 0}, ey[3] = {0, 1, 0}, ez[3] = {0, 0, 1};
  double qr[4], qp[4], qy[4], t[4];
  tv_quat_from_axis_angle(ex, roll, qr);
  tv_quat_from_axis_angle(ey, pitch, qp);
  tv_quat_from_axis_angle(ez, yaw, qy);
  // world = yaw * pitch * roll * body
  tv_quat_mul(qy, qp, t);
  tv_quat_mul(t, qr, p.quat);
  tv_quat_normalize(p.quat);
  return p;
}

int tv_all_finite(const double* v, size_t n) {
  for (size_t i = 0; i < n; i++)
    if (!isfinite(v[i])) return 0;
  return 1;
}

/* xoshiro256** seeded by splitmix64: fast, well tested and identical everywhere */
static uint64_t splitmix64(uint64_t* x) {
  uint64_t z = (*x += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

uint64_t tv_hash64(uint64_t x) { return splitmix64(&x); }

void tv_rng_seed(tvRng* r, uint64_t seed) {
  uint64_t x = seed;
  for (int i = 0; i < 4; i++) r->s[i] = splitmix64(&x);
}

static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

uint64_t tv_rng_next(tvRng* r) {
  uint64_t* s = r->s;
  uint64_t result = rotl(s[1] * 5, 7) * 9;
  uint64_t t = s[1] << 17;
  s[2] ^= s[0];
  s[3] ^= s[1];
  s[1] ^= s[2];
  s[0] ^= s[3];
  s[2] ^= t;
  s[3] = rotl(s[3], 45);
  return result;
}

double tv_rng_uniform(tvRng* r) { return (double)(tv_rng_next(r) >> 11) * 0x1.0p-53; }

double tv_rng_normal(tvRng* r) {
  double u1 = tv_rng_uniform(r), u2 = tv_rng_uniform(r);
  if (u1 < 1e-300) u1 = 1e-300;
  return sqrt(-2.0 * log(u1)) * cos(2.0 * TV_PI * u2);
}

FILE* tv_file_begin(const char* path, char* tmp, size_t tmplen, tvError* err) {
  int n = snprintf(tmp, tmplen, "%s.tmp.%ld", path, (long)getpid());
  if (n < 0 || (size_t)n >= tmplen) {
    tv_error_set(err, TV_ERR_INVALID, "%s: path too long", path);
    return NULL;
  }
  FILE* f = fopen(tmp, "wb");
  if (!f) tv_error_set(err, TV_ERR_IO, "%s: cannot create: %s", tmp, strerror(errno));
  return f;
}

int tv_file_commit(FILE* fp, const char* tmp, const char* path, tvError* err) {
  int bad = ferror(fp);
  if (fflush(fp) != 0) bad = 1;
  if (fsync(fileno(fp)) != 0 && errno != EINVAL) bad = 1;
  if (fclose(fp) != 0) bad = 1;
  if (bad) {
    remove(tmp);
    return tv_error_set(err, TV_ERR_IO, "%s: write failed: %s", path, strerror(errno));
  }
  if (rename(tmp, path) != 0) {
    int e = errno;
    remove(tmp);
    return tv_error_set(err, TV_ERR_IO, "%s: cannot rename from %s: %s", path, tmp, strerror(e));
  }
  return TV_OK;
}

void tv_file_abort(FILE* fp, const char* tmp) {
  if (fp) fclose(fp);
  if (tmp) remove(tmp);
}

double tv_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

void tv_order_by_cost(int n, const int64_t* cost, int* order) {
  for (int k = 0; k < n; k++) {
    int j = k;
    for (; j > 0 && cost[order[j - 1]] < cost[k]; j--) order[j] = order[j - 1];
    order[j] = k;
  }
}

int tv_wait_flag(const int* flag) {
  for (;;) {
    int d;
#pragma omp atomic read seq_cst
    d = *flag;
    if (d) return d;
    sched_yield();
  }
}

int tv_spec_split(const char* text, const char* what, tvSpec* s, tvError* err) {
  memset(s, 0, sizeof *s);
  const char* colon = strchr(text, ':');
  if (!colon) return TV_OK;
  size_t kl = (size_t)(colon - text);
  if (kl >= sizeof s->kind) return tv_error_set(err, TV_ERR_INVALID, "%s '%s': kind too long", what, text);
  memcpy(s->kind, text, kl);
  const char* p = colon + 1;
  while (*p) {
    const char* eq = strchr(p, '=');
    if (!eq) return tv_error_set(err, TV_ERR_INVALID, "%s '%s': '%s' is not key=value", what, text, p);
    // a value runs to the next ",key=" (values such as origin=1,2 hold commas)
    const char* q = eq + 1;
    const char* end = q + strlen(q);
    for (const char* c = q; *c; c++) {
      if (*c != ',') continue;
      const char* k = c + 1;
      while (isalpha((unsigned char)*k) || *k == '_') k++;
      if (*k == '=' && k > c + 1) {
        end = c;
        break;
      }
    }
    if (s->n >= TV_SPEC_MAX || (size_t)(eq - p) >= sizeof s->key[0] || (size_t)(end - q) >= sizeof s->val[0])
      return tv_error_set(err, TV_ERR_INVALID, "%s '%s': too many or too long fields", what, text);
    memcpy(s->key[s->n], p, (size_t)(eq - p));
    memcpy(s->val[s->n], q, (size_t)(end - q));
    s->n++;
    p = *end ? end + 1 : end;
  }
  return TV_OK;
}

const char* tv_spec_get(const tvSpec* s, const char* key) {
  for (int k = 0; k < s->n; k++)
    if (strcmp(s->key[k], key) == 0) return s->val[k];
  return NULL;
}

int tv_spec_check(const tvSpec* s, const char* what, const char* const* known, tvError* err) {
  for (int k = 0; k < s->n; k++) {
    int ok = 0;
    for (const char* const* q = known; *q; q++) ok |= strcmp(*q, s->key[k]) == 0;
    if (!ok) {
      char list[256] = "";
      for (const char* const* q = known; *q; q++) {
        if (strlen(list) + strlen(*q) + 3 >= sizeof list) break;
        strcat(list, list[0] ? ", " : "");
        strcat(list, *q);
      }
      return tv_error_set(err, TV_ERR_INVALID, "%s %s: unknown field '%s', expected %s", what, s->kind,
                          s->key[k], list);
    }
  }
  return TV_OK;
}

int tv_spec_num(const tvSpec* s, const char* what, const char* key, int required, double dflt,
                double* out, tvError* err) {
  const char* v = tv_spec_get(s, key);
  if (!v) {
    if (required) return tv_error_set(err, TV_ERR_INVALID, "%s %s: missing field '%s'", what, s->kind, key);
    *out = dflt;
    return TV_OK;
  }
  char* end;
  errno = 0;
  double x = strtod(v, &end);
  if (end == v || *end || !isfinite(x) || errno == ERANGE)
    return tv_error_set(err, TV_ERR_INVALID, "%s %s: %s: '%s' is not a finite number", what, s->kind, key, v);
  *out = x;
  return TV_OK;
}
