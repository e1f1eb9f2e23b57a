/* terrain_pcd.c: Point Cloud Library PCD v0.7 files: ascii, binary and binary_compressed.
 *
 * Facts from the PCD v0.7 description: a text header of VERSION, FIELDS, SIZE, TYPE (I, U, F),
 * COUNT (elements per field, default 1), WIDTH, HEIGHT, VIEWPOINT (tx ty tz qw qx qy qz),
 * POINTS (= WIDTH * HEIGHT) and DATA lines, '#' comments. ascii data is one point per line;
 * binary data is the records back to back (fields in header order); binary_compressed data is
 * a u32 compressed size and a u32 uncompressed size, then one LZF block whose content is field
 * major: all points' values of the first field, then of the second, and so on. Fields named
 * "_" are padding. */
#define _POSIX_C_SOURCE 200809L /* strtok_r */
#include <ctype.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "terrain_reader.h"

#define PCD_MAX_FIELDS 64
#define PCD_BLOCK 65536                /* points decoded per read at most */
#define PCD_BLOCK_BYTES (4u << 20)     /* and about 4 MiB of binary records */
#define PCD_MAX_POINT_BYTES (1u << 20) /* a point of more is not a point cloud */

typedef enum { PCD_ASCII, PCD_BINARY, PCD_COMPRESSED } PcdMode;

typedef struct Pcd {
  PcdMode mode;
  uint64_t data_off, points, next;
  int nfields;
  int size[PCD_MAX_FIELDS], count[PCD_MAX_FIELDS];
  char type[PCD_MAX_FIELDS];
  int xyz_field[3];
  size_t xyz_off[3]; /* byte offset inside a record */
  int xyz_token[3];  /* token index on an ascii line */
  int ntokens;
  size_t point_size;
  unsigned char* buf; /* binary: a block of records; compressed: the whole decompressed data */
  tvLines lines;
  int have_lines;
  int64_t first_line;
} Pcd;

/* one value of a field type, as double */
static double value_at(const unsigned char* p, char type, int size) {
  switch (type) {
    case 'F':
      if (size == 4) {
        float f;
        memcpy(&f, p, 4);
        return f;
      } else {
        double d;
        memcpy(&d, p, 8);
        return d;
      }
    case 'I':
      switch (size) {
        case 1:
          return (int8_t)p[0];
        case 2: {
          int16_t v;
          memcpy(&v, p, 2);
          return v;
        }
        case 4: {
          int32_t v;
          memcpy(&v, p, 4);
          return v;
        }
        default: {
          int64_t v;
          memcpy(&v, p, 8);
          return (double)v;
        }
      }
    default:
      switch (size) {
        case 1:
          return p[0];
        case 2: {
          uint16_t v;
          memcpy(&v, p, 2);
          return v;
        }
        case 4: {
          uint32_t v;
          memcpy(&v, p, 4);
          return v;
        }
        default: {
          uint64_t v = 0;
          memcpy(&v, p, 8);
          return (double)v;
        }
      }
  }
}

static int64_t pcd_read(tvPointReader* r, double* xyz, int64_t max, tvError* err) {
  Pcd* P = r->impl;
  uint64_t n = P->points - P->next;
  if (n > (uint64_t)max) n = (uint64_t)max;
  if (n > PCD_BLOCK) n = PCD_BLOCK;
  if (P->mode == PCD_BINARY && n > PCD_BLOCK_BYTES / P->point_size + 1)
    n = PCD_BLOCK_BYTES / P->point_size + 1;
  if (n == 0) return 0;
  if (P->mode == PCD_BINARY) {
    int rc = tv_bytes_read_at(&r->src, P->data_off + P->next * P->point_size, P->buf,
                              (size_t)(n * P->point_size), "PCD binary records", err);
    if (rc != TV_OK) return rc;
    for (uint64_t k = 0; k < n; k++) {
      const unsigned char* rec = P->buf + k * P->point_size;
      for (int a = 0; a < 3; a++) {
        int f = P->xyz_field[a];
        xyz[3 * k + a] = value_at(rec + P->xyz_off[a], P->type[f], P->size[f]);
      }
    }
  } else if (P->mode == PCD_COMPRESSED) {
    for (uint64_t k = 0; k < n; k++)
      for (int a = 0; a < 3; a++) {
        int f = P->xyz_field[a];
        // field-major: the field's block, then this point's elements of it
        const unsigned char* v =
            P->buf + P->xyz_off[a] + (P->next + k) * (size_t)P->size[f] * P->count[f];
        xyz[3 * k + a] = value_at(v, P->type[f], P->size[f]);
      }
  } else {
    for (uint64_t k = 0; k < n; k++) {
      char* line;
      int rc;
      // skip blank lines and comments between points
      do {
        rc = tv_lines_next(&P->lines, &line, err);
        if (rc < 0) return rc;
        if (rc == 0)
          return tv_error_set(err, TV_ERR_FORMAT,
                              "%s: line %lld: file ends after %llu of the %llu points the "
                              "header declares",
                              r->src.name, (long long)P->lines.line,
                              (unsigned long long)(P->next + k), (unsigned long long)P->points);
        while (isspace((unsigned char)*line)) line++;
      } while (*line == '\0' || *line == '#');
      int tok = 0, got = 0;
      char* save = NULL;
      for (char* t = strtok_r(line, " \t", &save); t && got < 3;
           t = strtok_r(NULL, " \t", &save), tok++)
        for (int a = 0; a < 3; a++)
          if (P->xyz_token[a] == tok) {
            if (tv_parse_double(t, &xyz[3 * k + a]) != 0)
              return tv_error_set(err, TV_ERR_FORMAT,
                                  "%s: line %lld: token %d '%.32s' is not a number", r->src.name,
                                  (long long)P->lines.line, tok + 1, t);
            got++;
          }
      if (got < 3)
        return tv_error_set(err, TV_ERR_FORMAT,
                            "%s: line %lld: %d values, expected %d (the header's fields)",
                            r->src.name, (long long)P->lines.line, tok, P->ntokens);
    }
  }
  P->next += n;
  return (int64_t)n;
}

static int pcd_rewind(tvPointReader* r, tvError* err) {
  Pcd* P = r->impl;
  P->next = 0;
  if (P->mode == PCD_ASCII) {
    tv_lines_free(&P->lines);
    P->have_lines = 0;
    int rc = tv_lines_init(&P->lines, &r->src, P->data_off, 1 << 16, err);
    if (rc != TV_OK) return rc;
    P->have_lines = 1;
    P->lines.line = P->first_line;
  }
  return TV_OK;
}

static double pcd_progress(const tvPointReader* r) {
  const Pcd* P = r->impl;
  return P->points ? (double)P->next / (double)P->points : 1.0;
}

static void pcd_close(tvPointReader* r) {
  Pcd* P = r->impl;
  if (P) {
    free(P->buf);
    if (P->have_lines) tv_lines_free(&P->lines);
  }
  free(P);
  r->impl = NULL;
}

static const tvReaderOps pcd_ops = {pcd_read, pcd_rewind, pcd_progress, pcd_close};

/* split a header line's values after its keyword */
static int split(char* s, char** tok, int max) {
  int n = 0;
  char* save = NULL;
  for (char* t = strtok_r(s, " \t", &save); t; t = strtok_r(NULL, " \t", &save)) {
    if (n >= max) return -1;
    tok[n++] = t;
  }
  return n;
}

static int parse_u64(const char* s, uint64_t* v) {
  if (!isdigit((unsigned char)*s)) return -1;
  char* end;
  unsigned long long x = strtoull(s, &end, 10);
  if (*end) return -1;
  *v = x;
  return 0;
}

int tv_terrain_points_open_pcd(tvPointReader* r, tvError* err) {
  const tvBytes* b = &r->src;
  const char* name = b->name;
  if (b->size == 0)
    return tv_error_set(err, TV_ERR_FORMAT, "%s: empty file (0 bytes), expected a PCD header",
                        name);
  Pcd* P = calloc(1, sizeof *P);
  if (!P) return tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", name);
  r->impl = P;
  r->ops = &pcd_ops;
  tvLines L;
  int lrc0 = tv_lines_init(&L, b, 0, 1 << 16, err);
  if (lrc0 != TV_OK) return lrc0;
  char* names[PCD_MAX_FIELDS];
  char namebuf[PCD_MAX_FIELDS][32];
  int have_fields = 0, have_size = 0, have_type = 0, have_count = 0, have_data = 0;
  uint64_t width = 0, height = 0, points = 0;
  int have_width = 0, have_height = 0, have_points = 0;
  int rc = TV_OK;
  char* line;
  char* tok[PCD_MAX_FIELDS + 1];
  while (!have_data) {
    int got = tv_lines_next(&L, &line, err);
    if (got < 0) {
      rc = got;
      break;
    }
    if (got == 0) {
      rc = tv_error_set(err, TV_ERR_FORMAT, "%s: line %lld: header ends without a DATA line", name,
                        (long long)L.line);
      break;
    }
    while (isspace((unsigned char)*line)) line++;
    if (*line == '#' || *line == '\0') continue;
    char* key = line;
    char* rest = line;
    while (*rest && !isspace((unsigned char)*rest)) rest++;
    if (*rest) *rest++ = '\0';
    int n = split(rest, tok, PCD_MAX_FIELDS);
    long long ln = (long long)L.line;
    if (n < 0) {
      rc = tv_error_set(err, TV_ERR_FORMAT, "%s: line %lld: more than %d values", name, ln,
                        PCD_MAX_FIELDS);
      break;
    }
    if (strcmp(key, "VERSION") == 0) {
      if (n != 1 || (strcmp(tok[0], "0.7") != 0 && strcmp(tok[0], ".7") != 0)) {
        rc = tv_error_set(err, TV_ERR_UNSUPPORTED, "%s: line %lld: VERSION %s, expected 0.7", name,
                          ln, n ? tok[0] : "(none)");
        break;
      }
    } else if (strcmp(key, "FIELDS") == 0 || strcmp(key, "COLUMNS") == 0) {
      if (n < 1) {
        rc = tv_error_set(err, TV_ERR_FORMAT, "%s: line %lld: FIELDS without names", name, ln);
        break;
      }
      P->nfields = n;
      for (int k = 0; k < n; k++) {
        snprintf(namebuf[k], sizeof namebuf[k], "%s", tok[k]);
        names[k] = namebuf[k];
      }
      have_fields = 1;
    } else if (strcmp(key, "SIZE") == 0 || strcmp(key, "TYPE") == 0 || strcmp(key, "COUNT") == 0) {
      if (!have_fields || n != P->nfields) {
        rc = tv_error_set(err, TV_ERR_FORMAT,
                          "%s: line %lld: %s has %d values, expected %d (one per field)", name, ln,
                          key, n, P->nfields);
        break;
      }
      for (int k = 0; k < n && rc == TV_OK; k++) {
        if (key[0] == 'S') {
          uint64_t v = 0;
          if (parse_u64(tok[k], &v) || (v != 1 && v != 2 && v != 4 && v != 8))
            rc = tv_error_set(err, TV_ERR_FORMAT,
                              "%s: line %lld: SIZE '%s' of field %s, expected 1, 2, 4 or 8", name,
                              ln, tok[k], names[k]);
          P->size[k] = (int)v;
        } else if (key[0] == 'T') {
          if (strlen(tok[k]) != 1 || !strchr("IUF", tok[k][0]))
            rc = tv_error_set(err, TV_ERR_FORMAT,
                              "%s: line %lld: TYPE '%s' of field %s, expected I, U or F", name, ln,
                              tok[k], names[k]);
          P->type[k] = tok[k][0];
        } else {
          uint64_t v = 0;
          if (parse_u64(tok[k], &v) || v < 1 || v > 1000000)
            rc = tv_error_set(err, TV_ERR_FORMAT,
                              "%s: line %lld: COUNT '%s' of field %s, expected 1 to 1000000", name,
                              ln, tok[k], names[k]);
          P->count[k] = (int)v;
        }
      }
      if (rc != TV_OK) break;
      have_size |= key[0] == 'S';
      have_type |= key[0] == 'T';
      have_count |= key[0] == 'C';
    } else if (strcmp(key, "WIDTH") == 0 || strcmp(key, "HEIGHT") == 0 ||
               strcmp(key, "POINTS") == 0) {
      uint64_t v;
      if (n != 1 || parse_u64(tok[0], &v)) {
        rc = tv_error_set(err, TV_ERR_FORMAT, "%s: line %lld: %s '%s', expected a whole number",
                          name, ln, key, n ? tok[0] : "");
        break;
      }
      if (key[0] == 'W')
        width = v, have_width = 1;
      else if (key[0] == 'H')
        height = v, have_height = 1;
      else
        points = v, have_points = 1;
    } else if (strcmp(key, "VIEWPOINT") == 0) {
      double vp[7];
      int ok = n == 7;
      for (int k = 0; ok && k < 7; k++)
        ok = tv_parse_double(tok[k], &vp[k]) == 0 && isfinite(vp[k]);
      if (!ok) {
        rc = tv_error_set(err, TV_ERR_FORMAT, "%s: line %lld: VIEWPOINT needs 7 finite numbers",
                          name, ln);
        break;
      }
      const double id[7] = {0, 0, 0, 1, 0, 0, 0};
      memcpy(r->info.viewpoint, vp, sizeof vp);
      r->info.has_viewpoint = memcmp(vp, id, sizeof vp) != 0;
    } else if (strcmp(key, "DATA") == 0) {
      if (n != 1) {
        rc = tv_error_set(err, TV_ERR_FORMAT, "%s: line %lld: DATA without a mode", name, ln);
        break;
      }
      if (strcmp(tok[0], "ascii") == 0)
        P->mode = PCD_ASCII;
      else if (strcmp(tok[0], "binary") == 0)
        P->mode = PCD_BINARY;
      else if (strcmp(tok[0], "binary_compressed") == 0)
        P->mode = PCD_COMPRESSED;
      else {
        rc = tv_error_set(err, TV_ERR_FORMAT,
                          "%s: line %lld: DATA '%s', expected ascii, binary or "
                          "binary_compressed",
                          name, ln, tok[0]);
        break;
      }
      have_data = 1;
    } else {
      rc = tv_error_set(err, TV_ERR_FORMAT,
                        "%s: line %lld: unknown header keyword '%.32s' (not a PCD v0.7 file)", name,
                        ln, key);
      break;
    }
  }
  P->data_off = tv_lines_offset(&L);
  P->first_line = L.line;
  tv_lines_free(&L);
  if (rc != TV_OK) return rc;
  if (!have_fields || !have_size || !have_type)
    return tv_error_set(err, TV_ERR_FORMAT, "%s: header lacks %s", name,
                        !have_fields ? "FIELDS"
                        : !have_size ? "SIZE"
                                     : "TYPE");
  if (!have_count)
    for (int k = 0; k < P->nfields; k++) P->count[k] = 1;
  if (!have_points) {
    if (!have_width)
      return tv_error_set(err, TV_ERR_FORMAT, "%s: header lacks POINTS and WIDTH", name);
    points = width * (have_height ? height : 1);
  } else if (have_width && have_height &&
             (height == 0 || width > UINT64_MAX / height || width * height != points))
    return tv_error_set(err, TV_ERR_FORMAT, "%s: POINTS %llu, but WIDTH x HEIGHT = %llu x %llu",
                        name, (unsigned long long)points, (unsigned long long)width,
                        (unsigned long long)height);
  // x, y, z: their field, record offset and ascii token
  const char* axis[3] = {"x", "y", "z"};
  size_t off = 0;
  int token = 0;
  for (int a = 0; a < 3; a++) P->xyz_field[a] = -1;
  for (int k = 0; k < P->nfields; k++) {
    for (int a = 0; a < 3; a++)
      if (strcmp(names[k], axis[a]) == 0 && P->xyz_field[a] < 0) {
        P->xyz_field[a] = k;
        P->xyz_off[a] = off;
        P->xyz_token[a] = token;
      }
    off += (size_t)P->size[k] * (size_t)P->count[k];
    token += P->count[k];
  }
  P->point_size = off;
  P->ntokens = token;
  if (off > PCD_MAX_POINT_BYTES)
    return tv_error_set(err, TV_ERR_FORMAT, "%s: points of %zu bytes (SIZE x COUNT), at most %u",
                        name, off, PCD_MAX_POINT_BYTES);
  for (int a = 0; a < 3; a++) {
    int f = P->xyz_field[a];
    if (f < 0) return tv_error_set(err, TV_ERR_FORMAT, "%s: FIELDS has no '%s'", name, axis[a]);
    if (P->type[f] == 'F' && P->size[f] != 4 && P->size[f] != 8)
      return tv_error_set(err, TV_ERR_FORMAT, "%s: field %s is F with SIZE %d, expected 4 or 8",
                          name, axis[a], P->size[f]);
  }
  P->points = points;
  r->info.declared = (int64_t)points;
  uint64_t avail = b->size - P->data_off;
  if (P->mode == PCD_BINARY) {
    if (points > avail / P->point_size)
      return tv_error_set(err, TV_ERR_FORMAT,
                          "%s: header says %llu points of %zu bytes (%.0f bytes from byte "
                          "%llu), the file has only %llu bytes there",
                          name, (unsigned long long)points, P->point_size,
                          (double)points * (double)P->point_size, (unsigned long long)P->data_off,
                          (unsigned long long)avail);
    P->buf = malloc((PCD_BLOCK_BYTES / P->point_size + 1) * P->point_size);
    if (!P->buf) return tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory for a read block", name);
  } else if (P->mode == PCD_COMPRESSED) {
    unsigned char sz[8];
    int src = tv_bytes_read_at(b, P->data_off, sz, 8, "binary_compressed sizes", err);
    if (src != TV_OK) return src;
    uint64_t csize =
        (uint64_t)sz[0] | (uint64_t)sz[1] << 8 | (uint64_t)sz[2] << 16 | (uint64_t)sz[3] << 24;
    uint64_t usize =
        (uint64_t)sz[4] | (uint64_t)sz[5] << 8 | (uint64_t)sz[6] << 16 | (uint64_t)sz[7] << 24;
    if (points > UINT32_MAX / P->point_size || usize != points * P->point_size)
      return tv_error_set(err, TV_ERR_FORMAT,
                          "%s: byte %llu: uncompressed size %llu, expected %llu points x %zu "
                          "bytes = %.0f",
                          name, (unsigned long long)P->data_off + 4, (unsigned long long)usize,
                          (unsigned long long)points, P->point_size,
                          (double)points * (double)P->point_size);
    if (csize > avail - 8)
      return tv_error_set(err, TV_ERR_FORMAT,
                          "%s: byte %llu: compressed size %llu, the file has only %llu bytes "
                          "after it (cut file)",
                          name, (unsigned long long)P->data_off, (unsigned long long)csize,
                          (unsigned long long)(avail - 8));
    // LZF expands at most 264 bytes per 3 (a longest back reference): a bigger claim is a lie
    if (usize > csize / 3 * 264 + 264)
      return tv_error_set(
          err, TV_ERR_FORMAT, "%s: byte %llu: %llu compressed bytes cannot hold %llu bytes", name,
          (unsigned long long)P->data_off, (unsigned long long)csize, (unsigned long long)usize);
    unsigned char* cbuf = malloc(csize ? (size_t)csize : 1);
    P->buf = malloc(usize ? (size_t)usize : 1);
    if (!cbuf || !P->buf) {
      free(cbuf);
      return tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory for %llu bytes of points", name,
                          (unsigned long long)usize);
    }
    int rrc = tv_bytes_read_at(b, P->data_off + 8, cbuf, (size_t)csize, "compressed data", err);
    const char* why = NULL;
    size_t at = 0;
    if (rrc == TV_OK &&
        tv_lzf_decompress(cbuf, (size_t)csize, P->buf, (size_t)usize, &why, &at) != 0)
      rrc = tv_error_set(err, TV_ERR_FORMAT, "%s: byte %llu: LZF data corrupt: %s", name,
                         (unsigned long long)(P->data_off + 8 + at), why);
    free(cbuf);
    if (rrc != TV_OK) return rrc;
    // field-major layout: each axis's block starts after all points of the earlier fields
    size_t foff = 0;
    for (int k = 0; k < P->nfields; k++) {
      for (int a = 0; a < 3; a++)
        if (P->xyz_field[a] == k) P->xyz_off[a] = foff;
      foff += (size_t)points * P->size[k] * P->count[k];
    }
  } else {
    int lrc = tv_lines_init(&P->lines, b, P->data_off, 1 << 16, err);
    if (lrc != TV_OK) return lrc;
    P->have_lines = 1;
    P->lines.line = P->first_line;
  }
  snprintf(r->info.detail, sizeof r->info.detail, "PCD v0.7 %s, %d fields, %zu-byte points",
           P->mode == PCD_ASCII    ? "ascii"
           : P->mode == PCD_BINARY ? "binary"
                                   : "binary_compressed",
           P->nfields, P->point_size);
  return TV_OK;
}
