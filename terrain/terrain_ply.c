/* terrain_ply.c: PLY (Stanford polygon files): the vertices of point clouds and meshes.
 *
 * Facts from the PLY description: a text header "ply", "format ascii|binary_little_endian|
 * binary_big_endian 1.0", "comment" and "obj_info" lines, "element NAME COUNT" followed by its
 * "property TYPE NAME" and "property list COUNTTYPE ITEMTYPE NAME" lines, "end_header". Types
 * have old and sized names: char/int8, uchar/uint8, short/int16, ushort/uint16, int/int32,
 * uint/uint32, float/float32, double/float64. Elements follow in header order, each record its
 * properties in order; ascii puts one record per line. */
#define _POSIX_C_SOURCE 200809L /* strtok_r */
#include <ctype.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "terrain_reader.h"

#define PLY_MAX_ELEMENTS 16
#define PLY_MAX_PROPS 64
#define PLY_BLOCK_BYTES (4u << 20) /* vertices read per block: about 4 MiB of them */

typedef enum { T_NONE, T_I8, T_U8, T_I16, T_U16, T_I32, T_U32, T_F32, T_F64 } PlyType;

typedef struct PlyProp {
  char name[32];
  PlyType type, count_type; /* count_type != T_NONE: a list */
} PlyProp;

typedef struct PlyElement {
  char name[32];
  uint64_t count;
  int nprops;
  PlyProp props[PLY_MAX_PROPS];
} PlyElement;

typedef enum { PLY_ASCII, PLY_LE, PLY_BE } PlyMode;

typedef struct Ply {
  PlyMode mode;
  uint64_t vertex_off, count, next, block;
  int xyz_prop[3];
  size_t xyz_off[3];
  PlyType xyz_type[3];
  size_t rec_size;
  unsigned char* buf;
  tvLines lines;
  int have_lines;
  int64_t vertex_line; /* line number before the first vertex line (ascii) */
  int skip_lines;      /* ascii: records of earlier elements, skipped on each rewind */
  uint64_t skip_records;
  int nprops;
} Ply;

static size_t type_size(PlyType t) {
  static const size_t s[] = {0, 1, 1, 2, 2, 4, 4, 4, 8};
  return s[t];
}

static PlyType parse_type(const char* s) {
  static const struct {
    const char* name;
    PlyType t;
  } names[] = {{"char", T_I8},   {"int8", T_I8},     {"uchar", T_U8},   {"uint8", T_U8},
               {"short", T_I16}, {"int16", T_I16},   {"ushort", T_U16}, {"uint16", T_U16},
               {"int", T_I32},   {"int32", T_I32},   {"uint", T_U32},   {"uint32", T_U32},
               {"float", T_F32}, {"float32", T_F32}, {"double", T_F64}, {"float64", T_F64}};
  for (size_t k = 0; k < sizeof names / sizeof names[0]; k++)
    if (strcmp(s, names[k].name) == 0) return names[k].t;
  return T_NONE;
}

/* a value of type t at p, in the file's byte order */
static double decode(const unsigned char* p, PlyType t, int big) {
  unsigned char q[8];
  size_t n = type_size(t);
  for (size_t k = 0; k < n; k++) q[k] = big ? p[n - 1 - k] : p[k];
  switch (t) {
    case T_I8:
      return (int8_t)q[0];
    case T_U8:
      return q[0];
    case T_I16: {
      int16_t v;
      memcpy(&v, q, 2);
      return v;
    }
    case T_U16: {
      uint16_t v;
      memcpy(&v, q, 2);
      return v;
    }
    case T_I32: {
      int32_t v;
      memcpy(&v, q, 4);
      return v;
    }
    case T_U32: {
      uint32_t v;
      memcpy(&v, q, 4);
      return v;
    }
    case T_F32: {
      float v;
      memcpy(&v, q, 4);
      return v;
    }
    case T_F64: {
      double v;
      memcpy(&v, q, 8);
      return v;
    }
    case T_NONE:
      break;
  }
  return NAN;
}

static int64_t ply_read(tvPointReader* r, double* xyz, int64_t max, tvError* err) {
  Ply* P = r->impl;
  uint64_t n = P->count - P->next;
  if (n > (uint64_t)max) n = (uint64_t)max;
  if (n > P->block) n = P->block;
  if (n == 0) return 0;
  if (P->mode != PLY_ASCII) {
    int rc = tv_bytes_read_at(&r->src, P->vertex_off + P->next * P->rec_size, P->buf,
                              (size_t)(n * P->rec_size), "PLY vertices", err);
    if (rc != TV_OK) return rc;
    int big = P->mode == PLY_BE;
    const uint16_t one = 1;
    unsigned char host_le;
    memcpy(&host_le, &one, 1);
    if (!big && host_le && P->xyz_type[0] == T_F32 && P->xyz_type[1] == T_F32 &&
        P->xyz_type[2] == T_F32) {
      // the common case (float x y z, little-endian) without the general decoder
      const size_t ox = P->xyz_off[0], oy = P->xyz_off[1], oz = P->xyz_off[2];
      for (uint64_t k = 0; k < n; k++) {
        const unsigned char* rec = P->buf + k * P->rec_size;
        float f[3];
        memcpy(&f[0], rec + ox, 4);
        memcpy(&f[1], rec + oy, 4);
        memcpy(&f[2], rec + oz, 4);
        xyz[3 * k] = f[0], xyz[3 * k + 1] = f[1], xyz[3 * k + 2] = f[2];
      }
    } else {
      for (uint64_t k = 0; k < n; k++) {
        const unsigned char* rec = P->buf + k * P->rec_size;
        for (int a = 0; a < 3; a++)
          xyz[3 * k + a] = decode(rec + P->xyz_off[a], P->xyz_type[a], big);
      }
    }
  } else {
    for (uint64_t k = 0; k < n; k++) {
      char* line;
      int rc;
      do {
        rc = tv_lines_next(&P->lines, &line, err);
        if (rc < 0) return rc;
        if (rc == 0)
          return tv_error_set(err, TV_ERR_FORMAT,
                              "%s: line %lld: file ends after %llu of the %llu vertices the "
                              "header declares",
                              r->src.name, (long long)P->lines.line,
                              (unsigned long long)(P->next + k), (unsigned long long)P->count);
        while (isspace((unsigned char)*line)) line++;
      } while (*line == '\0');
      int tok = 0, got = 0;
      char* save = NULL;
      for (char* t = strtok_r(line, " \t", &save); t && got < 3;
           t = strtok_r(NULL, " \t", &save), tok++)
        for (int a = 0; a < 3; a++)
          if (P->xyz_prop[a] == tok) {
            if (tv_parse_double(t, &xyz[3 * k + a]) != 0)
              return tv_error_set(err, TV_ERR_FORMAT,
                                  "%s: line %lld: value %d '%.32s' is not a number", r->src.name,
                                  (long long)P->lines.line, tok + 1, t);
            got++;
          }
      if (got < 3)
        return tv_error_set(err, TV_ERR_FORMAT,
                            "%s: line %lld: %d values, expected %d vertex properties", r->src.name,
                            (long long)P->lines.line, tok, P->nprops);
    }
  }
  P->next += n;
  return (int64_t)n;
}

static int ascii_position(tvPointReader* r, tvError* err) {
  Ply* P = r->impl;
  if (P->have_lines) tv_lines_free(&P->lines);
  P->have_lines = 0;
  int rc = tv_lines_init(&P->lines, &r->src, P->vertex_off, 1 << 16, err);
  if (rc != TV_OK) return rc;
  P->have_lines = 1;
  P->lines.line = P->vertex_line;
  // records of the elements before the vertices, one per line
  for (uint64_t k = 0; k < P->skip_records; k++) {
    char* line;
    rc = tv_lines_next(&P->lines, &line, err);
    if (rc < 0) return rc;
    if (rc == 0)
      return tv_error_set(err, TV_ERR_FORMAT,
                          "%s: line %lld: file ends inside the elements before the vertices",
                          r->src.name, (long long)P->lines.line);
  }
  return TV_OK;
}

static int ply_rewind(tvPointReader* r, tvError* err) {
  Ply* P = r->impl;
  P->next = 0;
  return P->mode == PLY_ASCII ? ascii_position(r, err) : TV_OK;
}

static double ply_progress(const tvPointReader* r) {
  const Ply* P = r->impl;
  return P->count ? (double)P->next / (double)P->count : 1.0;
}

static void ply_close(tvPointReader* r) {
  Ply* P = r->impl;
  if (P) {
    free(P->buf);
    if (P->have_lines) tv_lines_free(&P->lines);
  }
  free(P);
  r->impl = NULL;
}

static const tvReaderOps ply_ops = {ply_read, ply_rewind, ply_progress, ply_close};

/* skip the records of a binary element that holds lists, reading their counts */
static int skip_binary_element(const tvBytes* b, uint64_t* off, const PlyElement* e, int big,
                               tvError* err) {
  for (uint64_t k = 0; k < e->count; k++)
    for (int p = 0; p < e->nprops; p++) {
      const PlyProp* q = &e->props[p];
      if (q->count_type == T_NONE) {
        *off += type_size(q->type);
        continue;
      }
      unsigned char c[8];
      int rc = tv_bytes_read_at(b, *off, c, type_size(q->count_type), "PLY list count", err);
      if (rc != TV_OK) return rc;
      double n = decode(c, q->count_type, big);
      if (!(n >= 0) || n > 1e9)
        return tv_error_set(err, TV_ERR_FORMAT,
                            "%s: byte %llu: list length %g in element %s, expected 0 to 1e9",
                            b->name, (unsigned long long)*off, n, e->name);
      *off += type_size(q->count_type) + (uint64_t)n * type_size(q->type);
      if (*off > b->size)
        return tv_error_set(err, TV_ERR_FORMAT,
                            "%s: element %s runs past the end of the file (cut file)", b->name,
                            e->name);
    }
  return TV_OK;
}

int tv_terrain_points_open_ply(tvPointReader* r, tvError* err) {
  const tvBytes* b = &r->src;
  const char* name = b->name;
  if (b->size == 0)
    return tv_error_set(err, TV_ERR_FORMAT, "%s: empty file (0 bytes), expected a PLY header",
                        name);
  Ply* P = calloc(1, sizeof *P);
  PlyElement* el = calloc(PLY_MAX_ELEMENTS, sizeof *el);
  if (!P || !el) {
    free(P);
    free(el);
    return tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", name);
  }
  r->impl = P;
  r->ops = &ply_ops;
  tvLines L;
  int rc = tv_lines_init(&L, b, 0, 1 << 14, err);
  if (rc != TV_OK) {
    free(el);
    return rc;
  }
  int nel = 0, have_format = 0, done = 0;
  char* line;
  while (rc == TV_OK && !done) {
    int got = tv_lines_next(&L, &line, err);
    if (got < 0) {
      rc = got;
      break;
    }
    long long ln = (long long)L.line;
    if (got == 0) {
      rc = tv_error_set(err, TV_ERR_FORMAT, "%s: line %lld: header ends without end_header", name,
                        ln);
      break;
    }
    if (ln == 1) {
      if (strcmp(line, "ply") != 0)
        rc = tv_error_set(err, TV_ERR_FORMAT,
                          "%s: line 1: '%.16s', expected 'ply' (not a PLY file)", name, line);
      continue;
    }
    char* tok[8];
    int n = 0;
    char* save = NULL;
    for (char* t = strtok_r(line, " \t", &save); t && n < 8; t = strtok_r(NULL, " \t", &save))
      tok[n++] = t;
    if (n == 0 || strcmp(tok[0], "comment") == 0 || strcmp(tok[0], "obj_info") == 0) continue;
    if (strcmp(tok[0], "format") == 0) {
      if (n < 2 || (n >= 3 && strcmp(tok[2], "1.0") != 0)) {
        rc = tv_error_set(err, TV_ERR_UNSUPPORTED,
                          "%s: line %lld: format %s %s, expected version 1.0", name, ln,
                          n > 1 ? tok[1] : "", n > 2 ? tok[2] : "");
        break;
      }
      if (strcmp(tok[1], "ascii") == 0)
        P->mode = PLY_ASCII;
      else if (strcmp(tok[1], "binary_little_endian") == 0)
        P->mode = PLY_LE;
      else if (strcmp(tok[1], "binary_big_endian") == 0)
        P->mode = PLY_BE;
      else {
        rc = tv_error_set(err, TV_ERR_FORMAT,
                          "%s: line %lld: format '%.32s', expected ascii, "
                          "binary_little_endian or binary_big_endian",
                          name, ln, tok[1]);
        break;
      }
      have_format = 1;
    } else if (strcmp(tok[0], "element") == 0) {
      uint64_t cnt;
      char* end = NULL;
      if (n != 3 || !isdigit((unsigned char)tok[2][0]) ||
          (cnt = strtoull(tok[2], &end, 10), *end)) {
        rc = tv_error_set(err, TV_ERR_FORMAT, "%s: line %lld: expected 'element NAME COUNT'", name,
                          ln);
        break;
      }
      if (nel >= PLY_MAX_ELEMENTS) {
        rc = tv_error_set(err, TV_ERR_UNSUPPORTED, "%s: line %lld: more than %d elements", name, ln,
                          PLY_MAX_ELEMENTS);
        break;
      }
      snprintf(el[nel].name, sizeof el[nel].name, "%s", tok[1]);
      el[nel].count = cnt;
      nel++;
    } else if (strcmp(tok[0], "property") == 0) {
      if (nel == 0) {
        rc = tv_error_set(err, TV_ERR_FORMAT, "%s: line %lld: property before any element", name,
                          ln);
        break;
      }
      PlyElement* e = &el[nel - 1];
      if (e->nprops >= PLY_MAX_PROPS) {
        rc = tv_error_set(err, TV_ERR_UNSUPPORTED, "%s: line %lld: more than %d properties", name,
                          ln, PLY_MAX_PROPS);
        break;
      }
      PlyProp* p = &e->props[e->nprops];
      int list = n >= 2 && strcmp(tok[1], "list") == 0;
      if ((list && n != 5) || (!list && n != 3)) {
        rc = tv_error_set(err, TV_ERR_FORMAT,
                          "%s: line %lld: expected 'property TYPE NAME' or 'property list "
                          "COUNTTYPE TYPE NAME'",
                          name, ln);
        break;
      }
      p->count_type = list ? parse_type(tok[2]) : T_NONE;
      p->type = parse_type(tok[list ? 3 : 1]);
      snprintf(p->name, sizeof p->name, "%s", tok[list ? 4 : 2]);
      if (p->type == T_NONE ||
          (list && (p->count_type == T_NONE || p->count_type == T_F32 || p->count_type == T_F64))) {
        rc = tv_error_set(err, TV_ERR_FORMAT, "%s: line %lld: unknown property type '%s'", name, ln,
                          tok[list ? (p->count_type == T_NONE ? 2 : 3) : 1]);
        break;
      }
      e->nprops++;
    } else if (strcmp(tok[0], "end_header") == 0) {
      done = 1;
    } else {
      rc = tv_error_set(err, TV_ERR_FORMAT, "%s: line %lld: unknown header keyword '%.32s'", name,
                        ln, tok[0]);
    }
  }
  uint64_t data_off = tv_lines_offset(&L);
  int64_t header_lines = L.line;
  tv_lines_free(&L);
  if (rc == TV_OK && !have_format)
    rc = tv_error_set(err, TV_ERR_FORMAT, "%s: header has no format line", name);
  int vi = -1;
  for (int k = 0; rc == TV_OK && k < nel; k++) {
    if (strcmp(el[k].name, "vertex") == 0 && vi < 0) vi = k;
    if (strcmp(el[k].name, "face") == 0)
      r->info.mesh_faces = el[k].count > INT32_MAX ? INT32_MAX : (int)el[k].count;
  }
  if (rc == TV_OK && vi < 0)
    rc = tv_error_set(err, TV_ERR_FORMAT, "%s: header has no vertex element", name);
  if (rc != TV_OK) {
    free(el);
    return rc;
  }
  const PlyElement* v = &el[vi];
  const char* axis[3] = {"x", "y", "z"};
  size_t off = 0;
  int has_list = 0, list_before_xyz = 0;
  for (int a = 0; a < 3; a++) P->xyz_prop[a] = -1;
  for (int p = 0; p < v->nprops; p++) {
    for (int a = 0; a < 3; a++)
      if (strcmp(v->props[p].name, axis[a]) == 0 && P->xyz_prop[a] < 0) {
        P->xyz_prop[a] = p;
        P->xyz_off[a] = off;
        P->xyz_type[a] = v->props[p].type;
        if (has_list || v->props[p].count_type != T_NONE) list_before_xyz = 1;
      }
    if (v->props[p].count_type != T_NONE) has_list = 1;
    off += type_size(v->props[p].type);
  }
  P->rec_size = off;
  P->nprops = v->nprops;
  P->count = v->count;
  P->block = PLY_BLOCK_BYTES / (P->rec_size ? P->rec_size : 1) + 1;
  for (int a = 0; a < 3; a++)
    if (P->xyz_prop[a] < 0) {
      free(el);
      return tv_error_set(err, TV_ERR_FORMAT, "%s: vertex element has no property '%s'", name,
                          axis[a]);
    }
  r->info.declared = (int64_t)(v->count > INT64_MAX ? INT64_MAX : v->count);
  if (P->mode == PLY_ASCII && list_before_xyz) {
    free(el);
    return tv_error_set(err, TV_ERR_UNSUPPORTED,
                        "%s: vertex element has a list property before x, y or z", name);
  }
  if (P->mode == PLY_ASCII) {
    P->vertex_off = data_off;
    P->vertex_line = header_lines;
    for (int k = 0; k < vi; k++) P->skip_records += el[k].count;
    free(el);
    rc = ascii_position(r, err);
  } else {
    if (has_list) {
      free(el);
      return tv_error_set(err, TV_ERR_UNSUPPORTED,
                          "%s: vertex element has list properties; binary vertices must "
                          "have fixed-size records",
                          name);
    }
    // the vertices start after the earlier elements
    uint64_t at = data_off;
    for (int k = 0; k < vi && rc == TV_OK; k++) {
      int fixed = 1;
      size_t rs = 0;
      for (int p = 0; p < el[k].nprops; p++) {
        fixed &= el[k].props[p].count_type == T_NONE;
        rs += type_size(el[k].props[p].type);
      }
      if (fixed) {
        if (el[k].count > (b->size - (at < b->size ? at : b->size)) / (rs ? rs : 1))
          rc = tv_error_set(err, TV_ERR_FORMAT,
                            "%s: element %s: %llu records of %zu bytes run past the end of the "
                            "file",
                            name, el[k].name, (unsigned long long)el[k].count, rs);
        else
          at += el[k].count * rs;
      } else {
        rc = skip_binary_element(b, &at, &el[k], P->mode == PLY_BE, err);
      }
    }
    free(el);
    if (rc != TV_OK) return rc;
    P->vertex_off = at;
    uint64_t avail = b->size > at ? b->size - at : 0;
    if (P->rec_size == 0 || P->count > avail / P->rec_size)
      return tv_error_set(err, TV_ERR_FORMAT,
                          "%s: header says %llu vertices of %zu bytes (%.0f bytes from byte "
                          "%llu), the file has only %llu bytes there",
                          name, (unsigned long long)P->count, P->rec_size,
                          (double)P->count * (double)P->rec_size, (unsigned long long)at,
                          (unsigned long long)avail);
    P->block = PLY_BLOCK_BYTES / P->rec_size + 1;
    P->buf = malloc((size_t)P->block * P->rec_size);
    if (!P->buf) return tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory for a read block", name);
  }
  snprintf(r->info.detail, sizeof r->info.detail, "PLY %s, %llu vertices, %d faces",
           P->mode == PLY_ASCII ? "ascii"
           : P->mode == PLY_LE  ? "binary little-endian"
                                : "binary big-endian",
           (unsigned long long)P->count, r->info.mesh_faces);
  return rc;
}
