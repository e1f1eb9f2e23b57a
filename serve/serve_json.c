/* serve_json.c: reading request bodies: a scan that bounds nesting and refuses non-finite or
 * out-of-range numbers while it still knows which field they are in, jansson for the rest, and
 * typed field readers whose messages name the field, its value and what was expected. */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "serve_internal.h"

int tv_serve_fail(tvServeError* e, int status, const char* field, const char* fmt, ...) {
  if (!e) return -1;
  e->status = status;
  snprintf(e->field, sizeof e->field, "%s", field ? field : "");
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(e->msg, sizeof e->msg, fmt, ap);
  va_end(ap);
  return -1;
}

int tv_serve_fail_lib(tvServeError* e, const char* field, const tvError* err) {
  int status = 400;
  if (err->code == TV_ERR_IO) status = 404;
  else if (err->code == TV_ERR_FORMAT) status = 422;
  else if (err->code == TV_ERR_NOMEM) status = 507;
  else if (err->code == TV_ERR_UNSUPPORTED) status = 501;
  return tv_serve_fail(e, status, field, "%s", err->msg[0] ? err->msg : tv_strerror(err->code));
}

/* a path cut to fit ends in "..." so a message never names a wrong, shorter field */
static void mark_cut(char* out, size_t n, int w) {
  if (w >= 0 && (size_t)w >= n && n > 4) memcpy(out + n - 4, "...", 4);
}

void tv_serve_path_key(char* out, size_t n, const char* path, const char* key) {
  int w = path && *path ? snprintf(out, n, "%s.%s", path, key) : snprintf(out, n, "%s", key);
  mark_cut(out, n, w);
}

void tv_serve_path_index(char* out, size_t n, const char* path, size_t k) {
  int w = snprintf(out, n, "%s[%zu]", path ? path : "", k);
  mark_cut(out, n, w);
}

/* ---- the scan ---- */

#define SCAN_KEY 48

typedef struct Frame {
  char type;  /* '{' or '[' */
  int state;  /* objects: 0 before a key, 1 after the key, 2 in the value, 3 after the value */
  size_t index;
  char key[SCAN_KEY];
} Frame;

typedef struct Scan {
  const char* p;
  size_t len, i;
  Frame* st;
  int depth, cap;
  int truncated; /* deeper than the stack: the path is cut there */
} Scan;

static void scan_path(const Scan* s, char* out, size_t n) {
  size_t k = 0;
  out[0] = 0;
  int depth = s->depth < s->cap ? s->depth : s->cap;
  for (int d = 0; d < depth && k + 1 < n; d++) {
    const Frame* f = &s->st[d];
    int w;
    if (f->type == '[') w = snprintf(out + k, n - k, "[%zu]", f->index);
    else if (f->state >= 1 && f->state <= 2) w = snprintf(out + k, n - k, "%s%s", k ? "." : "", f->key);
    else break;
    if (w < 0 || (size_t)w >= n - k) {
      // keep what fits and mark the cut
      if (n > 4) snprintf(out + n - 4, 4, "...");
      return;
    }
    k += (size_t)w;
  }
  if (s->truncated && k + 4 < n) snprintf(out + k, n - k, "...");
  if (!out[0]) snprintf(out, n, "body");
}

/* a value finished in the current frame */
static void scan_value_done(Scan* s) {
  if (s->depth > 0 && s->depth <= s->cap) {
    Frame* f = &s->st[s->depth - 1];
    if (f->type == '{' && f->state == 2) f->state = 3;
  }
}

/* the string starting at s->i (a quote); returns the index past its closing quote */
static size_t scan_string(const Scan* s, size_t i, char* copy, size_t n) {
  size_t k = 0;
  i++;
  while (i < s->len && s->p[i] != '"') {
    if (s->p[i] == '\\' && i + 1 < s->len) {
      if (copy && k + 2 < n) copy[k++] = s->p[i];
      i++;
    }
    if (copy && k + 1 < n) copy[k++] = s->p[i];
    i++;
  }
  if (copy && n) copy[k] = 0;
  return i < s->len ? i + 1 : i;
}

typedef enum ScanStop { SCAN_END = 0, SCAN_AT_POS = 1, SCAN_DEPTH = 2, SCAN_NUMBER = 3 } ScanStop;

/* Scan to the end (or to byte stop). Bare tokens are checked as numbers; the first problem
 * stops the scan with the token's text in tok. */
static ScanStop scan(Scan* s, size_t stop, int max_depth, char* tok, size_t ntok) {
  for (; s->i < s->len; s->i++) {
    if (s->i >= stop) return SCAN_AT_POS;
    char c = s->p[s->i];
    if (c == ' ' || c == '\t' || c == '\n' || c == '\r') continue;
    Frame* f = s->depth > 0 && s->depth <= s->cap ? &s->st[s->depth - 1] : NULL;
    if (c == '"') {
      // a string spanning `stop` is where the scan ends, its field still open
      size_t end;
      if (f && f->type == '{' && (f->state == 0 || f->state == 3)) {
        end = scan_string(s, s->i, f->key, sizeof f->key);
        f->state = 1;
        if (stop < end) return SCAN_AT_POS;
      } else {
        end = scan_string(s, s->i, NULL, 0);
        if (stop < end) return SCAN_AT_POS;
        scan_value_done(s);
      }
      s->i = end - 1;
      continue;
    }
    if (c == ':') {
      if (f && f->type == '{' && f->state == 1) f->state = 2;
      continue;
    }
    if (c == ',') {
      if (f && f->type == '[') f->index++;
      else if (f && f->type == '{') f->state = 0;
      continue;
    }
    if (c == '{' || c == '[') {
      if (s->depth + 1 > max_depth) return SCAN_DEPTH;
      if (s->depth < s->cap) {
        Frame* nf = &s->st[s->depth];
        nf->type = c;
        nf->state = 0;
        nf->index = 0;
        nf->key[0] = 0;
      } else {
        s->truncated = 1;
      }
      s->depth++;
      continue;
    }
    if (c == '}' || c == ']') {
      if (s->depth > 0) s->depth--;
      if (s->depth < s->cap) s->truncated = 0;
      scan_value_done(s);
      continue;
    }
    // a bare token: a number, true, false, null, or something jansson will refuse
    size_t a = s->i;
    while (s->i < s->len && (isalnum((unsigned char)s->p[s->i]) || s->p[s->i] == '+' ||
                             s->p[s->i] == '-' || s->p[s->i] == '.'))
      s->i++;
    size_t tl = s->i - a;
    if (tl == 0) continue; /* a stray byte: jansson reports it */
    s->i--;
    if (a <= stop && stop < a + tl) {
      s->i = a;
      return SCAN_AT_POS;
    }
    char buf[64];
    size_t cl = tl < sizeof buf - 1 ? tl : sizeof buf - 1;
    memcpy(buf, s->p + a, cl);
    buf[cl] = 0;
    if (strcmp(buf, "true") == 0 || strcmp(buf, "false") == 0 || strcmp(buf, "null") == 0) {
      scan_value_done(s);
      continue;
    }
    int numeric = buf[0] == '-' || isdigit((unsigned char)buf[0]);
    int word = 0;
    const char* w = buf[0] == '-' || buf[0] == '+' ? buf + 1 : buf;
    word = strncmp(w, "NaN", 3) == 0 || strncmp(w, "nan", 3) == 0 || strncmp(w, "Inf", 3) == 0 ||
           strncmp(w, "inf", 3) == 0;
    if (word || (numeric && tl >= sizeof buf)) {
      snprintf(tok, ntok, "%s%s", buf, tl >= sizeof buf ? "..." : "");
      s->i = a;
      return SCAN_NUMBER;
    }
    if (numeric) {
      errno = 0;
      char* end;
      double v = strtod(buf, &end);
      int integer = strpbrk(buf, ".eE") == NULL;
      // jansson keeps integer literals as int64: beyond it they are refused, not rounded
      int too_big = integer && (errno == ERANGE || fabs(v) > 9.2e18);
      if (*end == 0 && (!isfinite(v) || too_big)) {
        snprintf(tok, ntok, "%s", buf);
        s->i = a;
        return SCAN_NUMBER;
      }
    }
    scan_value_done(s);
  }
  return SCAN_END;
}

void tv_serve_json_path_at(const char* text, size_t len, size_t pos, char* path, size_t n) {
  Frame st[32];
  Scan s = {text, len, 0, st, 0, 32, 0};
  char tok[80];
  scan(&s, pos, 1 << 30, tok, sizeof tok);
  scan_path(&s, path, n);
}

int tv_serve_json_parse(const char* body, size_t len, int max_depth, json_t** out,
                        tvServeError* e) {
  *out = NULL;
  if (!body || len == 0)
    return tv_serve_fail(e, 400, "body", "body: empty, expected a JSON object");
  Frame st[64];
  Scan s = {body, len, 0, st, 0, 64, 0};
  char tok[80], path[TV_SERVE_PATH_MAX];
  ScanStop r = scan(&s, (size_t)-1, max_depth, tok, sizeof tok);
  if (r == SCAN_DEPTH) {
    scan_path(&s, path, sizeof path);
    return tv_serve_fail(e, 400, path, "%s: JSON nested deeper than %d levels (at byte %zu)", path,
                         max_depth, s.i);
  }
  if (r == SCAN_NUMBER) {
    scan_path(&s, path, sizeof path);
    return tv_serve_fail(e, 400, path, "%s: '%s' is not a finite number in range, expected a number "
                         "within +-1.7e308 (integers within +-9.2e18)", path, tok);
  }
  json_error_t je;
  json_t* j = json_loadb(body, len, JSON_REJECT_DUPLICATES, &je);
  if (!j) {
    size_t pos = je.position > 0 ? (size_t)je.position - 1 : 0;
    tv_serve_json_path_at(body, len, pos, path, sizeof path);
    return tv_serve_fail(e, 400, path, "%s: invalid JSON at line %d column %d: %s", path, je.line,
                         je.column, je.text);
  }
  if (!json_is_object(j)) {
    json_decref(j);
    return tv_serve_fail(e, 400, "body", "body: expected a JSON object");
  }
  *out = j;
  return 0;
}

/* ---- typed readers ---- */

static const char* type_name(const json_t* v) {
  switch (json_typeof(v)) {
    case JSON_OBJECT: return "an object";
    case JSON_ARRAY: return "an array";
    case JSON_STRING: return "a string";
    case JSON_INTEGER:
    case JSON_REAL: return "a number";
    case JSON_TRUE:
    case JSON_FALSE: return "a boolean";
    default: return "null";
  }
}

int tv_serve_want_object(const json_t* v, const char* path, tvServeError* e) {
  if (json_is_object(v)) return 0;
  return tv_serve_fail(e, 400, path, "%s: %s, expected an object", path && *path ? path : "body",
                       v ? type_name(v) : "missing");
}

int tv_serve_keys(const json_t* obj, const char* path, const char* const* known, tvServeError* e) {
  const char* key;
  json_t* val;
  json_object_foreach((json_t*)obj, key, val) {
    int ok = 0;
    for (const char* const* q = known; *q && !ok; q++) ok = strcmp(*q, key) == 0;
    if (ok) continue;
    char list[512] = "", f[TV_SERVE_PATH_MAX];
    size_t k = 0;
    for (const char* const* q = known; *q && k + 1 < sizeof list; q++) {
      int w = snprintf(list + k, sizeof list - k, "%s%s", k ? ", " : "", *q);
      if (w < 0) break;
      k += (size_t)w;
    }
    char shown[48];
    snprintf(shown, sizeof shown, "%s", key);
    tv_serve_path_key(f, sizeof f, path, shown);
    return tv_serve_fail(e, 400, f, "%s: unknown field '%s', expected one of: %s", f, shown, list);
  }
  return 0;
}

static int number_of(const json_t* v, const char* f, double lo, double hi, double* out,
                     tvServeError* e) {
  if (!json_is_number(v))
    return tv_serve_fail(e, 400, f, "%s: %s, expected a number", f, type_name(v));
  double x = json_number_value(v);
  if (!isfinite(x)) return tv_serve_fail(e, 400, f, "%s: not a finite number", f);
  if (x < lo || x > hi)
    return tv_serve_fail(e, 400, f, "%s: %.17g, expected %.17g to %.17g", f, x, lo, hi);
  *out = x;
  return 0;
}

int tv_serve_num(const json_t* obj, const char* path, const char* key, int required, double dflt,
                 double lo, double hi, double* out, tvServeError* e) {
  char f[TV_SERVE_PATH_MAX];
  tv_serve_path_key(f, sizeof f, path, key);
  const json_t* v = json_object_get(obj, key);
  if (!v) {
    if (required) return tv_serve_fail(e, 400, f, "%s: missing, expected a number", f);
    *out = dflt;
    return 0;
  }
  return number_of(v, f, lo, hi, out, e);
}

int tv_serve_int(const json_t* obj, const char* path, const char* key, int required, int64_t dflt,
                 int64_t lo, int64_t hi, int64_t* out, tvServeError* e) {
  char f[TV_SERVE_PATH_MAX];
  tv_serve_path_key(f, sizeof f, path, key);
  const json_t* v = json_object_get(obj, key);
  if (!v) {
    if (required) return tv_serve_fail(e, 400, f, "%s: missing, expected an integer", f);
    *out = dflt;
    return 0;
  }
  int64_t x;
  if (json_is_integer(v)) x = (int64_t)json_integer_value(v);
  else if (json_is_real(v) && json_real_value(v) == floor(json_real_value(v)) &&
           fabs(json_real_value(v)) < 9e15)
    x = (int64_t)json_real_value(v);
  else if (json_is_real(v))
    return tv_serve_fail(e, 400, f, "%s: %.17g, expected an integer", f, json_real_value(v));
  else
    return tv_serve_fail(e, 400, f, "%s: %s, expected an integer", f, type_name(v));
  if (x < lo || x > hi)
    return tv_serve_fail(e, 400, f, "%s: %lld, expected %lld to %lld", f, (long long)x,
                         (long long)lo, (long long)hi);
  *out = x;
  return 0;
}

int tv_serve_bool(const json_t* obj, const char* path, const char* key, int dflt, int* out,
                  tvServeError* e) {
  char f[TV_SERVE_PATH_MAX];
  tv_serve_path_key(f, sizeof f, path, key);
  const json_t* v = json_object_get(obj, key);
  if (!v) {
    *out = dflt;
    return 0;
  }
  if (!json_is_boolean(v))
    return tv_serve_fail(e, 400, f, "%s: %s, expected true or false", f, type_name(v));
  *out = json_is_true(v);
  return 0;
}

int tv_serve_str(const json_t* obj, const char* path, const char* key, int required,
                 const char* dflt, size_t maxlen, const char** out, tvServeError* e) {
  char f[TV_SERVE_PATH_MAX];
  tv_serve_path_key(f, sizeof f, path, key);
  const json_t* v = json_object_get(obj, key);
  if (!v) {
    if (required) return tv_serve_fail(e, 400, f, "%s: missing, expected a string", f);
    *out = dflt;
    return 0;
  }
  if (!json_is_string(v))
    return tv_serve_fail(e, 400, f, "%s: %s, expected a string", f, type_name(v));
  size_t n = json_string_length(v);
  if (n == 0 || n > maxlen)
    return tv_serve_fail(e, 400, f, "%s: %zu bytes, expected 1 to %zu", f, n, maxlen);
  *out = json_string_value(v);
  return 0;
}

int tv_serve_vec(const json_t* obj, const char* path, const char* key, int required, int n,
                 const double* dflt, double lo, double hi, double* out, tvServeError* e) {
  char f[TV_SERVE_PATH_MAX], fk[TV_SERVE_PATH_MAX];
  tv_serve_path_key(f, sizeof f, path, key);
  const json_t* v = json_object_get(obj, key);
  if (!v) {
    if (required) return tv_serve_fail(e, 400, f, "%s: missing, expected an array of %d numbers", f, n);
    for (int k = 0; k < n; k++) out[k] = dflt ? dflt[k] : 0.0;
    return 0;
  }
  if (!json_is_array(v) || json_array_size(v) != (size_t)n)
    return tv_serve_fail(e, 400, f, "%s: %s%s, expected an array of %d numbers", f, type_name(v),
                         json_is_array(v) ? " of another length" : "", n);
  for (int k = 0; k < n; k++) {
    tv_serve_path_index(fk, sizeof fk, f, (size_t)k);
    if (number_of(json_array_get(v, (size_t)k), fk, lo, hi, &out[k], e)) return -1;
  }
  return 0;
}

/* a copy of text as valid UTF-8: messages quote a client's bytes, which may be anything (or
 * cut inside a character), and jansson refuses strings that are not UTF-8 */
json_t* tv_serve_string(const char* text) {
  size_t n = strlen(text), k = 0;
  char* b = malloc(n + 1);
  if (!b) return json_string("");
  for (size_t i = 0; i < n;) {
    unsigned char c = (unsigned char)text[i];
    size_t len = c < 0x80 ? 1 : (c >> 5) == 6 ? 2 : (c >> 4) == 14 ? 3 : (c >> 3) == 30 ? 4 : 0;
    int ok = len > 0 && i + len <= n;
    for (size_t q = 1; ok && q < len; q++) ok = ((unsigned char)text[i + q] >> 6) == 2;
    if (ok && len > 1) {
      // no overlong forms, surrogates or code points past U+10FFFF
      unsigned cp = c & (0x7f >> len);
      for (size_t q = 1; q < len; q++) cp = (cp << 6) | ((unsigned char)text[i + q] & 0x3f);
      static const unsigned lo[5] = {0, 0, 0x80, 0x800, 0x10000};
      ok = cp >= lo[len] && cp <= 0x10ffff && !(cp >= 0xd800 && cp <= 0xdfff);
    }
    if (!ok) {
      b[k++] = '?';
      i++;
      continue;
    }
    memcpy(b + k, text + i, len);
    k += len;
    i += len;
  }
  b[k] = 0;
  json_t* j = json_string(b);
  free(b);
  return j ? j : json_string("?");
}

json_t* tv_serve_real(double v) { return isfinite(v) ? json_real(v) : json_null(); }

json_t* tv_serve_reals(const double* v, int n) {
  json_t* a = json_array();
  for (int k = 0; k < n; k++) json_array_append_new(a, tv_serve_real(v[k]));
  return a;
}

char* tv_serve_dump(const json_t* j, size_t* len) {
  char* s = json_dumps(j, JSON_COMPACT | JSON_REAL_PRECISION(17));
  if (len) *len = s ? strlen(s) : 0;
  return s;
}

int tv_serve_valid_id(const char* id) {
  size_t n = strlen(id);
  if (n == 0 || n > TV_SERVE_ID_MAX || id[0] == '.') return 0;
  for (size_t k = 0; k < n; k++) {
    char c = id[k];
    if (!(isalnum((unsigned char)c) || c == '_' || c == '.' || c == '-')) return 0;
  }
  return 1;
}
