/* tools_bench_import.c: `terravol bench-import`: gridding throughput from binary LAS and PLY.
 *
 * Writes a seeded synthetic airborne-like cloud (N points in scan lines over a 200 m x 200 m
 * site: smooth ground, 1 cm noise, 3 % vegetation returns up to 5 m) as LAS 1.2 point format 0
 * (20-byte records) and as binary little-endian PLY (float x y z), then times the whole import
 * of each (every pass: bounds, gridding; reading, decoding, binning, finishing the statistic;
 * the terrain is not saved) for each thread count. The files are read back from the page cache
 * right after being written, so the figure is the CPU path, not the disk's. Each figure is the
 * median of R runs; points_per_s = N / seconds. The terrains of every run are compared: the
 * same bytes for every thread count or the benchmark fails. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "tools_cmds.h"
#include "tools_spec.h"
#include "tv_import.h"

static void usage(FILE* f) {
  fprintf(f,
          "usage: terravol bench-import [--points N] [--threads 1,2] [--repeat R] [--cell H] "
          "[--stat S]\n"
          "                             [--formats las,ply] [--dir DIR] [--json]\n"
          "  defaults: 10000000 points, threads 1,2, 5 runs, cell 0.25 m, mean, both formats, "
          "$TMPDIR\n");
}

static void put32(unsigned char* p, uint32_t v) {
  for (int k = 0; k < 4; k++) p[k] = (unsigned char)(v >> (8 * k));
}
static void put64(unsigned char* p, uint64_t v) {
  for (int k = 0; k < 8; k++) p[k] = (unsigned char)(v >> (8 * k));
}
static void putf64(unsigned char* p, double v) {
  uint64_t u;
  memcpy(&u, &v, 8);
  put64(p, u);
}

/* point k of the synthetic site, in scan-line order */
static void site_point(tvRng* r, int64_t k, int64_t n, double p[3]) {
  int64_t lines = (int64_t)sqrt((double)n);
  int64_t per = (n + lines - 1) / lines;
  double y = 200.0 * (double)(k / per) / (double)lines + 0.02 * tv_rng_uniform(r);
  double x = 200.0 * (double)(k % per) / (double)per + 0.02 * tv_rng_uniform(r);
  double z = 100.0 + 2.0 * sin(x / 17.0) * cos(y / 23.0) + 0.01 * tv_rng_normal(r);
  if (tv_rng_uniform(r) < 0.03) z += 5.0 * tv_rng_uniform(r);
  p[0] = 500000.0 + x, p[1] = 4000000.0 + y, p[2] = z;
}

static int write_las(const char* path, int64_t n, tvError* err) {
  char tmp[4096 + 64];
  FILE* f = tv_file_begin(path, tmp, sizeof tmp, err);
  if (!f) return TV_ERR_IO;
  unsigned char h[227];
  memset(h, 0, sizeof h);
  memcpy(h, "LASF", 4);
  h[24] = 1, h[25] = 2;
  memcpy(h + 26, "terravol bench-import", 21);
  h[94] = 227 & 0xFF, h[95] = 0;
  put32(h + 96, 227);
  h[104] = 0;
  h[105] = 20, h[106] = 0;
  put32(h + 107, (uint32_t)n);
  put32(h + 111, (uint32_t)n);
  for (int k = 0; k < 3; k++) putf64(h + 131 + 8 * k, 0.001);
  putf64(h + 155, 500000.0);
  putf64(h + 163, 4000000.0);
  putf64(h + 171, 0.0);
  putf64(h + 179, 500200.0), putf64(h + 187, 500000.0);
  putf64(h + 195, 4000200.0), putf64(h + 203, 4000000.0);
  putf64(h + 211, 110.0), putf64(h + 219, 95.0);
  fwrite(h, 1, sizeof h, f);
  tvRng r;
  tv_rng_seed(&r, 42);
  unsigned char rec[20];
  memset(rec, 0, sizeof rec);
  for (int64_t k = 0; k < n; k++) {
    double p[3];
    site_point(&r, k, n, p);
    put32(rec, (uint32_t)(int32_t)lround((p[0] - 500000.0) / 0.001));
    put32(rec + 4, (uint32_t)(int32_t)lround((p[1] - 4000000.0) / 0.001));
    put32(rec + 8, (uint32_t)(int32_t)lround(p[2] / 0.001));
    fwrite(rec, 1, 20, f);
  }
  return tv_file_commit(f, tmp, path, err);
}

static int write_ply(const char* path, int64_t n, tvError* err) {
  char tmp[4096 + 64];
  FILE* f = tv_file_begin(path, tmp, sizeof tmp, err);
  if (!f) return TV_ERR_IO;
  fprintf(
      f,
      "ply\nformat binary_little_endian 1.0\ncomment terravol bench-import, x y shifted by 500000 "
      "4000000\nelement vertex %lld\nproperty float x\nproperty float y\nproperty float "
      "z\nend_header\n",
      (long long)n);
  tvRng r;
  tv_rng_seed(&r, 42);
  unsigned char rec[12];
  for (int64_t k = 0; k < n; k++) {
    double p[3];
    site_point(&r, k, n, p);
    // float keeps millimetres only near zero: the PLY holds the site shifted to its corner
    float v[3] = {(float)(p[0] - 500000.0), (float)(p[1] - 4000000.0), (float)p[2]};
    for (int a = 0; a < 3; a++) {
      uint32_t u;
      memcpy(&u, &v[a], 4);
      put32(rec + 4 * a, u);
    }
    fwrite(rec, 1, 12, f);
  }
  return tv_file_commit(f, tmp, path, err);
}

static uint64_t terrain_hash(const tvTerrain* t) {
  const tvGrid* g = tv_terrain_grid(t);
  const float* h = tv_terrain_heights_const(t);
  uint64_t x = 1469598103934665603ull;
  const unsigned char* p = (const unsigned char*)h;
  for (size_t k = 0; k < (size_t)g->nx * (size_t)g->ny * sizeof(float); k++)
    x = (x ^ p[k]) * 1099511628211ull;
  return x;
}

int tv_cmd_bench_import(int argc, char** argv) {
  long npoints = 10000000, repeat = 5;
  double cell = 0.25;
  double threads[16] = {1, 2};
  int nthreads = 2, as_json = 0, do_las = 1, do_ply = 1;
  tvStat stat = TV_STAT_MEAN;
  const char* dir = getenv("TMPDIR") ? getenv("TMPDIR") : "/tmp";
  tvError err;
  tv_error_clear(&err);
  for (int k = 1; k < argc; k++) {
    const char* a = argv[k];
    const char* v = k + 1 < argc ? argv[k + 1] : NULL;
    int bad = 0;
    if (strcmp(a, "--json") == 0) {
      as_json = 1;
      continue;
    }
    if (strcmp(a, "--help") == 0) {
      usage(stdout);
      return 0;
    }
    if (!v) {
      usage(stderr);
      return 2;
    }
    k++;
    if (strcmp(a, "--points") == 0)
      bad = tv_parse_int(v, "--points", 1000, 400000000, &npoints, &err);
    else if (strcmp(a, "--repeat") == 0)
      bad = tv_parse_int(v, "--repeat", 1, 100, &repeat, &err);
    else if (strcmp(a, "--cell") == 0)
      bad = tv_parse_number(v, "--cell", 0, &cell, &err) || !(cell > 0);
    else if (strcmp(a, "--threads") == 0)
      bad = (nthreads = tv_parse_list(v, "--threads", 0, threads, 1, 16, &err)) < 0;
    else if (strcmp(a, "--stat") == 0)
      bad = tv_terrain_stat_parse(v, &stat);
    else if (strcmp(a, "--dir") == 0)
      dir = v;
    else if (strcmp(a, "--formats") == 0)
      do_las = strstr(v, "las") != NULL, do_ply = strstr(v, "ply") != NULL;
    else
      bad = 1;
    if (bad) {
      if (!err.msg[0]) tv_error_set(&err, TV_ERR_INVALID, "bad option '%s %s'", a, v);
      return tv_fail("bench-import", &err), 2;
    }
  }
  char las[4096], ply[4096];
  snprintf(las, sizeof las, "%s/tv-bench-%ld.las", dir, (long)getpid());
  snprintf(ply, sizeof ply, "%s/tv-bench-%ld.ply", dir, (long)getpid());
  if ((do_las && write_las(las, npoints, &err) != TV_OK) ||
      (do_ply && write_ply(ply, npoints, &err) != TV_OK)) {
    remove(las);
    remove(ply);
    return tv_fail("bench-import", &err);
  }
  json_t* results = json_array();
  int ok = 1;
  const char* fmts[2] = {"las", "ply"};
  const char* files[2] = {las, ply};
  for (int f = 0; f < 2 && ok; f++) {
    if ((f == 0 && !do_las) || (f == 1 && !do_ply)) continue;
    uint64_t first_hash = 0;
    for (int ti = 0; ti < nthreads && ok; ti++) {
      double* secs = malloc(sizeof(double) * (size_t)repeat);
      tvImportOptions o = tv_terrain_import_options_default();
      o.cell = cell;
      o.stat = stat;
      o.threads = (int)threads[ti];
      int identical = 1;
      int64_t cells = 0;
      for (long r = 0; r < repeat && ok; r++) {
        tvImportSummary s;
        tvTerrain* t = tv_terrain_import(&files[f], 1, &o, &s, &err);
        if (!t) {
          ok = 0;
          break;
        }
        secs[r] = s.seconds;
        cells = s.cells;
        uint64_t hsh = terrain_hash(t);
        if (ti == 0 && r == 0) first_hash = hsh;
        identical &= hsh == first_hash;
        tv_terrain_destroy(t);
      }
      if (!ok) {
        free(secs);
        break;
      }
      double med = tv_quantile(secs, (size_t)repeat, 0.5); /* (sorts secs) */
      json_t* j = json_object();
      json_object_set_new(j, "format", json_string(fmts[f]));
      json_object_set_new(j, "threads", json_integer((json_int_t)threads[ti]));
      json_object_set_new(j, "points", json_integer(npoints));
      json_object_set_new(j, "cells", json_integer(cells));
      json_object_set_new(j, "seconds_median", json_real(med));
      json_object_set_new(j, "seconds_min", json_real(secs[0]));
      json_object_set_new(j, "seconds_max", json_real(secs[repeat - 1]));
      json_object_set_new(j, "points_per_s", json_real((double)npoints / med));
      json_object_set_new(j, "identical_to_first", json_boolean(identical));
      json_array_append_new(results, j);
      if (!as_json)
        printf(
            "%-4s %2d threads: %8.3f s median of %ld (%.3f..%.3f), %6.2f M points/s, %lld cells, "
            "%s\n",
            fmts[f], (int)threads[ti], med, repeat, secs[0], secs[repeat - 1],
            (double)npoints / med / 1e6, (long long)cells,
            identical ? "same bytes as 1 thread" : "DIFFERENT BYTES");
      if (!identical)
        ok = 0, tv_error_set(&err, TV_ERR_NUMERIC, "terrain differs between thread counts");
      free(secs);
    }
  }
  remove(las);
  remove(ply);
  if (!ok) {
    json_decref(results);
    return tv_fail("bench-import", &err);
  }
  if (as_json) {
    json_t* j = json_object();
    json_object_set_new(j, "benchmark", json_string("import gridding"));
    json_object_set_new(j, "stat", json_string(tv_terrain_stat_name(stat)));
    json_object_set_new(j, "cell", json_real(cell));
    json_object_set_new(j, "results", results);
    tv_json_print(j);
    json_decref(j);
  } else {
    json_decref(results);
  }
  return 0;
}
