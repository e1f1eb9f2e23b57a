/* terrain_points.c: the point-reader front: byte sources, the line reader, choosing a format
 * by extension or first bytes, and the calls every format shares. */
#define _DEFAULT_SOURCE
#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

#include "terrain_reader.h"

int tv_bytes_open_file(tvBytes* b, const char* path, tvError* err) {
  memset(b, 0, sizeof *b);
  b->fd = -1;
  b->name = path;
  int fd = open(path, O_RDONLY);
  if (fd < 0) return tv_error_set(err, TV_ERR_IO, "%s: cannot open: %s", path, strerror(errno));
  struct stat st;
  if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    close(fd);
    return tv_error_set(err, TV_ERR_IO, "%s: not a regular file", path);
  }
  b->fd = fd;
  b->size = (uint64_t)st.st_size;
  return TV_OK;
}

void tv_bytes_open_memory(tvBytes* b, const void* data, size_t size, const char* name) {
  memset(b, 0, sizeof *b);
  b->fd = -1;
  b->mem = data;
  b->size = size;
  b->name = name;
}

void tv_bytes_close(tvBytes* b) {
  if (b->fd >= 0) close(b->fd);
  b->fd = -1;
}

int tv_bytes_read_at(const tvBytes* b, uint64_t off, void* buf, size_t n, const char* what,
                     tvError* err) {
  if (off > b->size || n > b->size - off)
    return tv_error_set(err, TV_ERR_FORMAT,
                        "%s: byte %llu: %s needs %zu bytes, the file ends at %llu", b->name,
                        (unsigned long long)off, what, n, (unsigned long long)b->size);
  if (b->fd < 0) {
    memcpy(buf, b->mem + off, n);
    return TV_OK;
  }
  unsigned char* p = buf;
  while (n > 0) {
    ssize_t got = pread(b->fd, p, n, (off_t)off);
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0)
      return tv_error_set(err, TV_ERR_IO, "%s: byte %llu: read failed: %s", b->name,
                          (unsigned long long)off, got < 0 ? strerror(errno) : "file shrank");
    p += got;
    off += (uint64_t)got;
    n -= (size_t)got;
  }
  return TV_OK;
}

int tv_lines_init(tvLines* l, const tvBytes* src, uint64_t offset, size_t cap, tvError* err) {
  memset(l, 0, sizeof *l);
  l->src = src;
  l->pos = offset;
  l->cap = cap;
  l->buf = malloc(cap + 1);
  if (!l->buf)
    return tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory for a line buffer", src->name);
  return TV_OK;
}

void tv_lines_free(tvLines* l) {
  free(l->buf);
  l->buf = NULL;
}

static int lines_fill(tvLines* l, tvError* err) {
  // drop what was handed out, then read as much as fits
  if (l->start > 0) {
    memmove(l->buf, l->buf + l->start, l->len - l->start);
    l->pos += l->start;
    l->len -= l->start;
    l->start = 0;
  }
  uint64_t at = l->pos + l->len;
  uint64_t left = at < l->src->size ? l->src->size - at : 0;
  size_t want = l->cap - l->len;
  if ((uint64_t)want > left) want = (size_t)left;
  if (want == 0) {
    l->eof = 1;
    return TV_OK;
  }
  int rc = tv_bytes_read_at(l->src, at, l->buf + l->len, want, "text", err);
  if (rc != TV_OK) return rc;
  l->len += want;
  return TV_OK;
}

int tv_lines_next(tvLines* l, char** line, tvError* err) {
  for (;;) {
    char* s = l->buf + l->start;
    size_t avail = l->len - l->start;
    char* nl = memchr(s, '\n', avail);
    if (nl || (l->eof && avail > 0)) {
      size_t n = nl ? (size_t)(nl - s) : avail;
      s[n] = '\0'; /* buf has one spare byte beyond cap for the last line */
      if (n > 0 && s[n - 1] == '\r') s[n - 1] = '\0';
      l->start += nl ? n + 1 : n;
      l->line++;
      *line = s;
      return 1;
    }
    if (l->eof) return 0;
    if (l->start == 0 && l->len == l->cap)
      return tv_error_set(err, TV_ERR_FORMAT, "%s: line %lld: longer than %zu bytes", l->src->name,
                          (long long)l->line + 1, l->cap);
    int rc = lines_fill(l, err);
    if (rc != TV_OK) return rc;
  }
}

uint64_t tv_lines_offset(const tvLines* l) {
  return l->pos + l->start;
}

int tv_parse_double(const char* s, double* v) {
  if (!*s) return -1;
  char* end;
  *v = strtod(s, &end);
  return (end == s || *end) ? -1 : 0;
}

const char* tv_terrain_points_format_name(tvPointFormat f) {
  switch (f) {
    case TV_POINTS_LAS:
      return "las";
    case TV_POINTS_PCD:
      return "pcd";
    case TV_POINTS_PLY:
      return "ply";
    case TV_POINTS_XYZ:
      return "xyz";
    case TV_POINTS_AUTO:
      break;
  }
  return "auto";
}

static const char* extension(const char* name) {
  const char* slash = strrchr(name, '/');
  const char* dot = strrchr(slash ? slash : name, '.');
  return dot ? dot + 1 : "";
}

/* the format from the first bytes, else from the extension */
static tvPointFormat sniff(const tvBytes* b) {
  unsigned char head[16] = {0};
  size_t n = b->size < sizeof head ? (size_t)b->size : sizeof head;
  if (n > 0 && tv_bytes_read_at(b, 0, head, n, "magic", NULL) != TV_OK) n = 0;
  if (n >= 4 && memcmp(head, "LASF", 4) == 0) return TV_POINTS_LAS;
  if (n >= 4 && memcmp(head, "ply", 3) == 0 && (head[3] == '\n' || head[3] == '\r'))
    return TV_POINTS_PLY;
  const char* ext = extension(b->name);
  if (strcasecmp(ext, "las") == 0 || strcasecmp(ext, "laz") == 0) return TV_POINTS_LAS;
  if (strcasecmp(ext, "pcd") == 0) return TV_POINTS_PCD;
  if (strcasecmp(ext, "ply") == 0) return TV_POINTS_PLY;
  if (n >= 2 && head[0] == '#' && memcmp(head, "# .PCD", n < 6 ? n : 6) == 0) return TV_POINTS_PCD;
  if (n >= 7 && memcmp(head, "VERSION", 7) == 0) return TV_POINTS_PCD;
  return TV_POINTS_XYZ;
}

static tvPointReader* open_on(tvBytes* b, tvPointFormat f, tvError* err) {
  tvPointReader* r = calloc(1, sizeof *r);
  if (!r) {
    tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", b->name);
    tv_bytes_close(b);
    return NULL;
  }
  r->src = *b;
  r->info.declared = -1;
  if (f == TV_POINTS_AUTO) f = sniff(&r->src);
  r->info.format = f;
  int rc;
  switch (f) {
    case TV_POINTS_LAS:
      rc = tv_terrain_points_open_las(r, err);
      break;
    case TV_POINTS_PCD:
      rc = tv_terrain_points_open_pcd(r, err);
      break;
    case TV_POINTS_PLY:
      rc = tv_terrain_points_open_ply(r, err);
      break;
    case TV_POINTS_XYZ:
      rc = tv_terrain_points_open_xyz(r, err);
      break;
    default:
      rc = tv_error_set(err, TV_ERR_INVALID, "%s: unknown point format %d", b->name, (int)f);
  }
  if (rc != TV_OK) {
    if (r->ops && r->ops->close) r->ops->close(r);
    tv_bytes_close(&r->src);
    free(r);
    return NULL;
  }
  return r;
}

tvPointReader* tv_terrain_points_open(const char* path, tvPointFormat format, tvError* err) {
  tvBytes b;
  if (tv_bytes_open_file(&b, path, err) != TV_OK) return NULL;
  return open_on(&b, format, err);
}

tvPointReader* tv_terrain_points_open_memory(const void* data, size_t size, tvPointFormat format,
                                             const char* name, tvError* err) {
  tvBytes b;
  tv_bytes_open_memory(&b, data, size, name);
  return open_on(&b, format, err);
}

const tvPointInfo* tv_terrain_points_info(const tvPointReader* r) {
  return &r->info;
}

int64_t tv_terrain_points_read(tvPointReader* r, double* xyz, int64_t max, tvError* err) {
  if (max <= 0) return 0;
  return r->ops->read(r, xyz, max, err);
}

int tv_terrain_points_rewind(tvPointReader* r, tvError* err) {
  return r->ops->rewind(r, err);
}

double tv_terrain_points_progress(const tvPointReader* r) {
  double f = r->ops->progress(r);
  return f < 0 ? 0 : f > 1 ? 1 : f;
}

void tv_terrain_points_close(tvPointReader* r) {
  if (!r) return;
  if (r->ops && r->ops->close) r->ops->close(r);
  tv_bytes_close(&r->src);
  free(r);
}
