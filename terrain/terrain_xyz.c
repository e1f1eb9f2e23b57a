/* terrain_xyz.c: XYZ and CSV text: `x y z [more columns]` per line, blank, tab, comma or
 * semicolon separated, '#' starting a comment. A first line of names (e.g. "X,Y,Z,intensity")
 * picks the x, y and z columns by name; without one they are the first three. */
#include <ctype.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "terrain_reader.h"

#define XYZ_MAX_COLS 256

typedef struct Xyz {
  tvLines lines;
  int have_lines;
  uint64_t data_off; /* after the header line, if any */
  int64_t data_line;
  int col[3];
  int need; /* columns a data line must have */
  uint64_t read;
} Xyz;

static int is_sep(char c) {
  return c == ' ' || c == '\t' || c == ',' || c == ';';
}

/* split a line in place into at most max fields; returns the count */
static int fields(char* s, char** f, int max) {
  char* hash = strchr(s, '#');
  if (hash) *hash = '\0';
  int n = 0;
  while (*s) {
    while (*s == ' ' || *s == '\t') s++;
    if (!*s) break;
    if (n < max) f[n] = s;
    n++;
    while (*s && !is_sep(*s)) s++;
    char* end = s;
    while (*s == ' ' || *s == '\t') s++;
    if (*s == ',' || *s == ';') s++;
    *end = '\0';
  }
  return n;
}

static int next_data_line(Xyz* X, char** line, tvError* err) {
  for (;;) {
    int rc = tv_lines_next(&X->lines, line, err);
    if (rc <= 0) return rc;
    char* s = *line;
    while (isspace((unsigned char)*s)) s++;
    if (*s && *s != '#') {
      *line = s;
      return 1;
    }
  }
}

static int64_t xyz_read(tvPointReader* r, double* xyz, int64_t max, tvError* err) {
  Xyz* X = r->impl;
  char* f[XYZ_MAX_COLS];
  int64_t k = 0;
  while (k < max) {
    char* line;
    int rc = next_data_line(X, &line, err);
    if (rc < 0) return rc;
    if (rc == 0) break;
    int n = fields(line, f, XYZ_MAX_COLS);
    if (n == 0) continue; /* only a comment after blanks */
    if (n < X->need)
      return tv_error_set(err, TV_ERR_FORMAT,
                          "%s: line %lld: %d values, expected at least %d (x y z)", r->src.name,
                          (long long)X->lines.line, n, X->need);
    for (int a = 0; a < 3; a++)
      if (tv_parse_double(f[X->col[a]], &xyz[3 * k + a]) != 0)
        return tv_error_set(err, TV_ERR_FORMAT, "%s: line %lld: column %d '%.32s' is not a number",
                            r->src.name, (long long)X->lines.line, X->col[a] + 1, f[X->col[a]]);
    k++;
  }
  X->read += (uint64_t)k;
  return k;
}

static int xyz_rewind(tvPointReader* r, tvError* err) {
  Xyz* X = r->impl;
  if (X->have_lines) tv_lines_free(&X->lines);
  X->have_lines = 0;
  int rc = tv_lines_init(&X->lines, &r->src, X->data_off, 1 << 16, err);
  if (rc != TV_OK) return rc;
  X->have_lines = 1;
  X->lines.line = X->data_line;
  X->read = 0;
  return TV_OK;
}

static double xyz_progress(const tvPointReader* r) {
  const Xyz* X = r->impl;
  return r->src.size ? (double)tv_lines_offset(&X->lines) / (double)r->src.size : 1.0;
}

static void xyz_close(tvPointReader* r) {
  Xyz* X = r->impl;
  if (X && X->have_lines) tv_lines_free(&X->lines);
  free(X);
  r->impl = NULL;
}

static const tvReaderOps xyz_ops = {xyz_read, xyz_rewind, xyz_progress, xyz_close};

int tv_terrain_points_open_xyz(tvPointReader* r, tvError* err) {
  const char* name = r->src.name;
  if (r->src.size == 0)
    return tv_error_set(err, TV_ERR_FORMAT, "%s: empty file (0 bytes), expected x y z lines", name);
  Xyz* X = calloc(1, sizeof *X);
  if (!X) return tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", name);
  r->impl = X;
  r->ops = &xyz_ops;
  X->col[0] = 0, X->col[1] = 1, X->col[2] = 2;
  X->need = 3;
  int rc = tv_lines_init(&X->lines, &r->src, 0, 1 << 16, err);
  if (rc != TV_OK) return rc;
  X->have_lines = 1;
  // the first data line: numbers, or the names of the columns
  char* line;
  rc = next_data_line(X, &line, err);
  if (rc < 0) return rc;
  if (rc == 0)
    return tv_error_set(err, TV_ERR_FORMAT, "%s: no data lines (only blanks and comments)", name);
  // binary content is not text: refuse it early rather than at some line
  for (const char* c = line; *c; c++)
    if ((unsigned char)*c < 32 && *c != '\t')
      return tv_error_set(err, TV_ERR_FORMAT,
                          "%s: line %lld: control byte 0x%02x: not an x y z text file", name,
                          (long long)X->lines.line, (unsigned char)*c);
  char copy[1024];
  snprintf(copy, sizeof copy, "%s", line);
  char* f[XYZ_MAX_COLS];
  int n = fields(copy, f, XYZ_MAX_COLS);
  double v;
  int numeric = n > 0 && tv_parse_double(f[0], &v) == 0;
  if (numeric) {
    // the first line is data: start reading from it again
    X->data_off = 0;
    X->data_line = 0;
  } else {
    const char* axis[3] = {"x", "y", "z"};
    for (int a = 0; a < 3; a++) {
      X->col[a] = -1;
      for (int c = 0; c < n && c < XYZ_MAX_COLS; c++) {
        const char* s = f[c];
        if (*s == '"') s++;
        size_t len = strlen(s);
        if (len > 0 && s[len - 1] == '"') len--;
        if (len == 1 && strncasecmp(s, axis[a], 1) == 0) {
          X->col[a] = c;
          break;
        }
      }
      if (X->col[a] < 0)
        return tv_error_set(err, TV_ERR_FORMAT,
                            "%s: line %lld: '%.40s' is neither numbers nor column names with "
                            "an '%s'",
                            name, (long long)X->lines.line, line, axis[a]);
      if (X->col[a] + 1 > X->need) X->need = X->col[a] + 1;
    }
    X->data_off = tv_lines_offset(&X->lines);
    X->data_line = X->lines.line;
  }
  rc = xyz_rewind(r, err);
  if (rc != TV_OK) return rc;
  snprintf(r->info.detail, sizeof r->info.detail, "text, x y z in columns %d %d %d", X->col[0] + 1,
           X->col[1] + 1, X->col[2] + 1);
  return TV_OK;
}
