/* test_util.h: small helpers shared by the tests (header only). */
#ifndef TV_TEST_UTIL_H
#define TV_TEST_UTIL_H

#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/stat.h>

#include <cmocka.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* assert |a - b| <= tol * |b| and print both on failure */
#define assert_rel(a, b, tol)                                                              \
  do {                                                                                     \
    double a_ = (a), b_ = (b);                                                             \
    if (!(fabs(a_ - b_) <= (tol) * fabs(b_))) {                                            \
      print_error("%s = %.12g vs %s = %.12g: relative error %.3g > %.3g\n", #a, a_, #b, b_, \
                  fabs(a_ - b_) / fabs(b_), (double)(tol));                                \
      fail();                                                                              \
    }                                                                                      \
  } while (0)

#define assert_abs(a, b, tol)                                                               \
  do {                                                                                      \
    double a_ = (a), b_ = (b);                                                              \
    if (!(fabs(a_ - b_) <= (tol))) {                                                        \
      print_error("%s = %.12g vs %s = %.12g: difference %.3g > %.3g\n", #a, a_, #b, b_,     \
                  fabs(a_ - b_), (double)(tol));                                            \
      fail();                                                                               \
    }                                                                                       \
  } while (0)

/* the shared test data folder, or NULL (and a message) when it is absent */
static inline const char* test_data(const char* rel, char* buf, size_t n) {
  snprintf(buf, n, "%s/%s", TV_DATA_DIR, rel);
  struct stat st;
  if (stat(buf, &st) != 0) {
    printf("SKIP: %s not found (the shared test data is absent)\n", buf);
    return NULL;
  }
  return buf;
}

#if defined(TV_TOOL) && defined(_POSIX_C_SOURCE) /* popen is POSIX */
/* run `terravol SUB ARGS`, stdout and stderr into out; returns pclose's status */
static inline int run_tool(const char* sub, const char* args, char* out, size_t n) {
  char cmd[4096];
  snprintf(cmd, sizeof cmd, "%s %s %s 2>&1", TV_TOOL, sub, args);
  FILE* p = popen(cmd, "r");
  if (!p) return -1;
  size_t len = fread(out, 1, n - 1, p);
  out[len] = '\0';
  return pclose(p);
}
#endif

/* a file's size in bytes, or -1 */
static inline long file_size(const char* path) {
  struct stat st;
  return stat(path, &st) == 0 ? (long)st.st_size : -1;
}

#endif
