/* tools_spec.c: parsing of option values and of wheel and terrain specs. */
#define _GNU_SOURCE /* sched_getaffinity: the cores this process may run on */
#include "tools_spec.h"

#include <errno.h>
#include <math.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

int tv_parse_number(const char* text, const char* what, int angle, double* out, tvError* err) {
  if (!text || !*text) return tv_error_set(err, TV_ERR_INVALID, "%s: empty value, expected a number", what);
  char* end;
  errno = 0;
  double v = strtod(text, &end);
  if (end == text) return tv_error_set(err, TV_ERR_INVALID, "%s: '%s' is not a number", what, text);
  if (angle && strcmp(end, "deg") == 0) {
    v *= TV_PI / 180.0;
    end += 3;
  }
  if (*end) return tv_error_set(err, TV_ERR_INVALID, "%s: '%s' is not a number", what, text);
  if (!isfinite(v) || errno == ERANGE)
    return tv_error_set(err, TV_ERR_INVALID, "%s: '%s' is not a finite number", what, text);
  *out = v;
  return 0;
}

int tv_parse_list(const char* text, const char* what, int angle, double* out, int min, int max,
                  tvError* err) {
  char buf[512];
  if (strlen(text) >= sizeof buf)
    return tv_error_set(err, TV_ERR_INVALID, "%s: value too long", what), -1;
  strcpy(buf, text);
  int n = 0;
  char* save = NULL;
  for (char* tok = strtok_r(buf, ",", &save); tok; tok = strtok_r(NULL, ",", &save)) {
    if (n >= max) {
      tv_error_set(err, TV_ERR_INVALID, "%s: '%s' has more than %d values", what, text, max);
      return -1;
    }
    if (tv_parse_number(tok, what, angle && n >= 3, &out[n], err) != 0) return -1;
    n++;
  }
  if (n < min) {
    tv_error_set(err, TV_ERR_INVALID, "%s: '%s' has %d values, expected at least %d", what, text, n, min);
    return -1;
  }
  return n;
}

int tv_parse_int(const char* text, const char* what, long lo, long hi, long* out, tvError* err) {
  char* end;
  errno = 0;
  long v = strtol(text ? text : "", &end, 10);
  if (!text || end == text || *end || errno)
    return tv_error_set(err, TV_ERR_INVALID, "%s: '%s' is not an integer", what, text ? text : "");
  if (v < lo || v > hi)
    return tv_error_set(err, TV_ERR_INVALID, "%s: %ld, expected %ld to %ld", what, v, lo, hi);
  *out = v;
  return 0;
}

tvWheel* tv_spec_wheel(const char* text, tvError* err) { return tv_wheel_from_spec(text, NULL, err); }

/* grid from size=WxH, cell and origin */
static int spec_grid(const tvSpec* s, double cell_override, tvGrid* g, tvError* err) {
  double cell;
  if (tv_spec_num(s, "terrain", "cell", cell_override > 0 ? 0 : 1, cell_override, &cell, err)) return -1;
  if (cell_override > 0) cell = cell_override;
  const char* size = tv_spec_get(s, "size");
  if (!size) return tv_error_set(err, TV_ERR_INVALID, "terrain %s: missing field 'size' (e.g. size=2x2)", s->kind);
  double w, h;
  char* end;
  w = strtod(size, &end);
  if (*end != 'x') return tv_error_set(err, TV_ERR_INVALID, "terrain %s: size '%s', expected WxH in m", s->kind, size);
  h = strtod(end + 1, &end);
  if (*end || !(w > 0) || !(h > 0) || !isfinite(w) || !isfinite(h))
    return tv_error_set(err, TV_ERR_INVALID, "terrain %s: size '%s', expected WxH with positive lengths in m",
                        s->kind, size);
  if (!(cell > 0) || !isfinite(cell))
    return tv_error_set(err, TV_ERR_INVALID, "terrain %s: cell %g, expected a positive length in m", s->kind, cell);
  double nx = ceil(w / cell - 1e-9), ny = ceil(h / cell - 1e-9);
  if (nx > 2e9 || ny > 2e9)
    return tv_error_set(err, TV_ERR_NOMEM,
                        "terrain %s: %g x %g m at %g m would need %.3g GiB of heights, more than "
                        "any machine has", s->kind, w, h, cell, nx * ny * 4.0 / 1073741824.0);
  g->nx = (int32_t)nx;
  g->ny = (int32_t)ny;
  g->cell = cell;
  g->x0 = -0.5 * nx * cell;
  g->y0 = -0.5 * ny * cell;
  const char* origin = tv_spec_get(s, "origin");
  if (origin) {
    double o[2];
    if (tv_parse_list(origin, "terrain origin", 0, o, 2, 2, err) < 0) return -1;
    g->x0 = o[0];
    g->y0 = o[1];
  }
  return 0;
}

tvTerrain* tv_spec_terrain(const char* text, double cell_override, tvError* err) {
  tvSpec s;
  if (tv_spec_split(text, "terrain", &s, err)) return NULL;
  tvGrid g;
  if (strcmp(s.kind, "flat") == 0) {
    static const char* const known[] = {"z", "size", "cell", "origin", NULL};
    double z;
    if (tv_spec_check(&s, "terrain", known, err) || tv_spec_num(&s, "terrain", "z", 0, 0.0, &z, err) ||
        spec_grid(&s, cell_override, &g, err))
      return NULL;
    return tv_terrain_make_flat(&g, z, err);
  }
  if (strcmp(s.kind, "plane") == 0) {
    static const char* const known[] = {"z", "sx", "sy", "size", "cell", "origin", NULL};
    double z, sx, sy;
    if (tv_spec_check(&s, "terrain", known, err) || tv_spec_num(&s, "terrain", "z", 0, 0.0, &z, err) ||
        tv_spec_num(&s, "terrain", "sx", 0, 0.0, &sx, err) || tv_spec_num(&s, "terrain", "sy", 0, 0.0, &sy, err) ||
        spec_grid(&s, cell_override, &g, err))
      return NULL;
    return tv_terrain_make_plane(&g, z, sx, sy, err);
  }
  if (strcmp(s.kind, "rough") == 0) {
    static const char* const known[] = {"z", "rms", "wavelength", "octaves", "persistence", "seed",
                                        "size", "cell", "origin", NULL};
    tvRoughSpec r;
    double oct, seed;
    if (tv_spec_check(&s, "terrain", known, err) || tv_spec_num(&s, "terrain", "z", 0, 0.0, &r.z0, err) ||
        tv_spec_num(&s, "terrain", "rms", 0, 0.01, &r.rms, err) ||
        tv_spec_num(&s, "terrain", "wavelength", 0, 1.0, &r.wavelength, err) ||
        tv_spec_num(&s, "terrain", "octaves", 0, 6, &oct, err) ||
        tv_spec_num(&s, "terrain", "persistence", 0, 0.5, &r.persistence, err) ||
        tv_spec_num(&s, "terrain", "seed", 0, 1, &seed, err) || spec_grid(&s, cell_override, &g, err))
      return NULL;
    if (oct != floor(oct) || seed != floor(seed) || seed < 0) {
      tv_error_set(err, TV_ERR_INVALID, "terrain rough: octaves=%g seed=%g, expected whole numbers", oct, seed);
      return NULL;
    }
    r.octaves = (int)oct;
    r.seed = (uint64_t)seed;
    return tv_terrain_make_rough(&g, &r, err);
  }
  if (s.kind[0] == '\0' || strchr(text, '/') || strchr(text, '.')) {
    // a terrain file (terravol import writes them): mapped, checked, with its own cell
    tvTerrain* t = tv_terrain_load(text, 0, err);
    if (t && cell_override > 0 && fabs(cell_override - tv_terrain_grid(t)->cell) > 1e-12 * cell_override) {
      tv_error_set(err, TV_ERR_INVALID, "terrain '%s': the file's cell is %g m; --cell %g applies to generated "
                   "terrains only", text, tv_terrain_grid(t)->cell, cell_override);
      tv_terrain_destroy(t);
      return NULL;
    }
    return t;
  }
  tv_error_set(err, TV_ERR_INVALID, "terrain '%s': unknown kind '%s', expected flat, plane or rough", text,
               s.kind);
  return NULL;
}

int tv_spec_pose(const char* text, tvPose* pose, tvError* err) {
  double v[6] = {0, 0, 0, 0, 0, 0};
  int n = tv_parse_list(text, "pose", 1, v, 3, 6, err);
  if (n < 0) return -1;
  if (n != 3 && n != 6)
    return tv_error_set(err, TV_ERR_INVALID, "pose: '%s' has %d values, expected x,y,z or x,y,z,roll,pitch,yaw",
                        text, n);
  *pose = tv_pose_from_euler(v[0], v[1], v[2], v[3], v[4], v[5]);
  return 0;
}

json_t* tv_json_vec(const double* v, int n) {
  json_t* a = json_array();
  for (int k = 0; k < n; k++) json_array_append_new(a, json_real(v[k]));
  return a;
}

int tv_json_print(json_t* obj) {
  char* s = json_dumps(obj, JSON_COMPACT | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(17));
  if (!s) return -1;
  puts(s);
  free(s);
  return 0;
}

int tv_cpu_sample(const char* path, const cpu_set_t* cpus, unsigned long long* busy,
                  unsigned long long* total) {
  FILE* f = fopen(path, "r");
  if (!f) return -1;
  // per line: user nice system idle iowait irq softirq steal (guest time is in user already)
  char line[512];
  int found = 0;
  *busy = *total = 0;
  while (fgets(line, sizeof line, f)) {
    if (strncmp(line, "cpu", 3) != 0) break; /* the cpu lines come first */
    char* p = line + 3;
    int all = *p == ' ';
    if (all != (cpus == NULL)) continue;
    if (!all) {
      char* end;
      long id = strtol(p, &end, 10);
      if (end == p || id < 0 || id >= CPU_SETSIZE || !CPU_ISSET((int)id, cpus)) continue;
      p = end;
    }
    unsigned long long v[8] = {0};
    int n = sscanf(p, "%llu %llu %llu %llu %llu %llu %llu %llu", &v[0], &v[1], &v[2], &v[3], &v[4],
                   &v[5], &v[6], &v[7]);
    if (n < 4) continue;
    unsigned long long sum = 0;
    for (int k = 0; k < 8; k++) sum += v[k];
    *total += sum;
    *busy += sum - v[3] - v[4];
    found++;
  }
  fclose(f);
  return found ? 0 : -1;
}

/* the CPU time of this process's threads so far, s */
static double process_seconds(void) {
  struct timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

double tv_busy_cores(double window, int* cores) {
  // the cores this process may run on (a container's or taskset's), else every online one
  cpu_set_t set, *cpus = &set;
  if (sched_getaffinity(0, sizeof set, &set) == 0 && CPU_COUNT(&set) > 0) {
    *cores = CPU_COUNT(&set);
  } else {
    long online = sysconf(_SC_NPROCESSORS_ONLN);
    *cores = online > 0 ? (int)online : 1;
    cpus = NULL;
  }
  unsigned long long b0, t0, b1, t1;
  if (tv_cpu_sample("/proc/stat", cpus, &b0, &t0) != 0) return -1;
  double c0 = process_seconds(), w0 = tv_now();
  struct timespec ts = {(time_t)window, (long)((window - floor(window)) * 1e9)};
  nanosleep(&ts, NULL);
  if (tv_cpu_sample("/proc/stat", cpus, &b1, &t1) != 0 || t1 <= t0 || b1 < b0) return -1;
  // less this process's own (its idle OpenMP threads may still spin a while)
  double own = (process_seconds() - c0) / (tv_now() - w0);
  double busy = *cores * (double)(b1 - b0) / (double)(t1 - t0) - own;
  return busy > 0 ? busy : 0.0;
}

int tv_threads_for(const char* cmd, int max, long asked) {
  // (notes for a person at a terminal: a script reads the count in the command's output)
  int tell = isatty(STDERR_FILENO);
  if (asked == 1 || (asked <= 0 && max <= 1) || (asked > 1 && !tell))
    return asked > 1 ? (int)asked : 1;
  int cores;
  // (a tenth of a second: ten of the kernel's ticks on each core)
  double busy = tv_busy_cores(0.1, &cores);
  if (busy < 0) return asked > 0 ? (int)asked : max;
  double left = cores - busy;
  if (asked > 0) {
    if (asked > left + 0.5)
      fprintf(stderr,
              "terravol %s: %.1f of %d cores busy with other work: %ld threads may run slower "
              "than 1\n",
              cmd, busy, cores, asked);
    return (int)asked;
  }
  int want = max < cores ? max : cores;
  int n = (int)floor(left + 0.5);
  n = n < 1 ? 1 : n > want ? want : n;
  if (tell && n < want)
    fprintf(stderr,
            "terravol %s: %.1f of %d cores busy with other work: %d thread%s (--threads %d "
            "to use %d)\n",
            cmd, busy, cores, n, n == 1 ? "" : "s", want, want);
  return n;
}

int tv_fail(const char* cmd, const tvError* err) {
  fprintf(stderr, "terravol %s: %s\n", cmd, err->msg[0] ? err->msg : tv_strerror(err->code));
  return 1;
}

static int cmp_doubles(const void* a, const void* b) {
  double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}

double tv_quantile(double* v, size_t n, double q) {
  if (!n) return NAN;
  qsort(v, n, sizeof *v, cmp_doubles);
  if (q == 0.5 && n % 2 == 0) return 0.5 * (v[n / 2 - 1] + v[n / 2]);
  size_t k = (size_t)floor(q * (double)(n - 1) + 0.5);
  return v[k < n ? k : n - 1];
}
