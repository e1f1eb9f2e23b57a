/* serve_paths.c: file names from requests, kept inside the data folder. A name is checked as
 * text first (relative, plain parts, no "..") so most attacks never touch the file system,
 * then resolved with realpath so that symbolic links are judged by where they lead. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "serve_internal.h"

int tv_serve_resolve(const char* root, const char* name, const char* field, char* out, size_t n,
                     tvServeError* e) {
  if (!root || !root[0])
    return tv_serve_fail(e, 403, field, "%s: the server has no data folder (start it with --data DIR)",
                         field);
  size_t len = strlen(name);
  if (len == 0 || len > 255)
    return tv_serve_fail(e, 400, field, "%s: %zu bytes, expected a name of 1 to 255", field, len);
  if (name[0] == '/')
    return tv_serve_fail(e, 400, field, "%s: '%s' is absolute, expected a name inside the data folder",
                         field, name);
  for (size_t k = 0; k < len; k++) {
    unsigned char c = (unsigned char)name[k];
    if (c < 0x20 || c == 0x7f || c == '\\')
      return tv_serve_fail(e, 400, field, "%s: control character or backslash at byte %zu, expected "
                           "a plain relative name", field, k);
  }
  // every part between slashes must be a plain name (a trailing slash makes an empty one)
  if (name[len - 1] == '/')
    return tv_serve_fail(e, 400, field, "%s: '%s' ends in '/', expected a file name", field, name);
  const char* p = name;
  while (*p) {
    const char* q = strchr(p, '/');
    size_t pl = q ? (size_t)(q - p) : strlen(p);
    if (pl == 0 || (pl == 1 && p[0] == '.') || (pl == 2 && p[0] == '.' && p[1] == '.'))
      return tv_serve_fail(e, 400, field, "%s: '%s' has an empty, '.' or '..' part, expected a plain "
                           "relative name", field, name);
    p = q ? q + 1 : p + pl;
  }
  char joined[PATH_MAX], real[PATH_MAX];
  if ((size_t)snprintf(joined, sizeof joined, "%s/%s", root, name) >= sizeof joined)
    return tv_serve_fail(e, 400, field, "%s: name too long", field);
  if (!realpath(joined, real)) {
    if (errno == ENOENT || errno == ENOTDIR)
      return tv_serve_fail(e, 404, field, "%s: '%s' not found in the data folder", field, name);
    return tv_serve_fail(e, 403, field, "%s: '%s': %s", field, name, strerror(errno));
  }
  size_t rl = strlen(root);
  if (strncmp(real, root, rl) != 0 || real[rl] != '/')
    return tv_serve_fail(e, 403, field, "%s: '%s' leads outside the data folder (a link), refused",
                         field, name);
  struct stat st;
  if (stat(real, &st) != 0 || !S_ISREG(st.st_mode))
    return tv_serve_fail(e, 400, field, "%s: '%s' is not a regular file", field, name);
  if (strlen(real) + 1 > n) return tv_serve_fail(e, 400, field, "%s: name too long", field);
  memcpy(out, real, strlen(real) + 1);
  return 0;
}
