/* terrain_pose.c: sensor pose files: the 4 x 4 matrix (row-major) that takes a scan's
 * coordinates into the world, so that several scans land in one frame. */
#include <ctype.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "terrain_reader.h"

int tv_terrain_pose_parse(const char* text, size_t len, const char* name, double m[16],
                          tvError* err) {
  int n = 0;
  size_t k = 0;
  int line = 1;
  while (k < len) {
    char c = text[k];
    if (c == '\n') line++;
    if (c == '#') {
      while (k < len && text[k] != '\n') k++;
      continue;
    }
    if (isspace((unsigned char)c) || c == ',' || c == ';') {
      k++;
      continue;
    }
    char tok[64];
    size_t t = 0;
    while (k < len && !isspace((unsigned char)text[k]) && text[k] != ',' && text[k] != ';' &&
           text[k] != '#') {
      if (t + 1 < sizeof tok) tok[t++] = text[k];
      k++;
    }
    tok[t] = '\0';
    double v;
    if (tv_parse_double(tok, &v) != 0 || !isfinite(v))
      return tv_error_set(err, TV_ERR_FORMAT, "%s: line %d: '%.32s' is not a finite number", name,
                          line, tok);
    if (n >= 16)
      return tv_error_set(err, TV_ERR_FORMAT,
                          "%s: line %d: more than 16 numbers, expected a 4 x 4 matrix", name, line);
    m[n++] = v;
  }
  if (n != 16)
    return tv_error_set(err, TV_ERR_FORMAT,
                        "%s: %d numbers, expected 16 (a 4 x 4 matrix, row by row)", name, n);
  if (fabs(m[12]) > 1e-9 || fabs(m[13]) > 1e-9 || fabs(m[14]) > 1e-9 || fabs(m[15] - 1) > 1e-9)
    return tv_error_set(err, TV_ERR_FORMAT, "%s: last row %g %g %g %g, expected 0 0 0 1", name,
                        m[12], m[13], m[14], m[15]);
  // the rotation block must be orthonormal: a pose, not a scaling or shear
  for (int a = 0; a < 3; a++)
    for (int b = 0; b < 3; b++) {
      double d = m[4 * a] * m[4 * b] + m[4 * a + 1] * m[4 * b + 1] + m[4 * a + 2] * m[4 * b + 2];
      if (fabs(d - (a == b)) > 1e-6)
        return tv_error_set(err, TV_ERR_FORMAT,
                            "%s: rows %d and %d of the rotation have dot product %.9g, expected "
                            "%d (not a rigid pose)",
                            name, a + 1, b + 1, d, a == b);
    }
  double det = m[0] * (m[5] * m[10] - m[6] * m[9]) - m[1] * (m[4] * m[10] - m[6] * m[8]) +
               m[2] * (m[4] * m[9] - m[5] * m[8]);
  if (det < 0)
    return tv_error_set(err, TV_ERR_FORMAT,
                        "%s: rotation has determinant %.6g, expected +1 (a mirror)", name, det);
  return TV_OK;
}

int tv_terrain_pose_read(const char* path, double m[16], tvError* err) {
  tvBytes b;
  int rc = tv_bytes_open_file(&b, path, err);
  if (rc != TV_OK) return rc;
  if (b.size > 65536) {
    tv_bytes_close(&b);
    return tv_error_set(err, TV_ERR_FORMAT, "%s: %llu bytes, a pose file holds 16 numbers", path,
                        (unsigned long long)b.size);
  }
  char buf[65536];
  rc = tv_bytes_read_at(&b, 0, buf, (size_t)b.size, "pose", err);
  tv_bytes_close(&b);
  if (rc != TV_OK) return rc;
  return tv_terrain_pose_parse(buf, (size_t)b.size, path, m, err);
}

int tv_terrain_pose_find(const char* scan, char* path_out, size_t n) {
  struct stat st;
  if ((size_t)snprintf(path_out, n, "%s.pose", scan) < n && stat(path_out, &st) == 0) return 1;
  const char* slash = strrchr(scan, '/');
  const char* dot = strrchr(slash ? slash : scan, '.');
  if (!dot) return 0;
  if ((size_t)snprintf(path_out, n, "%.*s.pose", (int)(dot - scan), scan) < n &&
      stat(path_out, &st) == 0)
    return 1;
  return 0;
}
