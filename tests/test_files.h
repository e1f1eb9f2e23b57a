/* test_files.h: scratch files for the terrain tests (header only): a private temporary folder,
 * writing and reading whole files, little-endian packing. Needs _DEFAULT_SOURCE defined before
 * the first system header (mkdtemp, popen). */
#ifndef TV_TEST_FILES_H
#define TV_TEST_FILES_H

#include <dirent.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

/* a fresh folder under $TMPDIR (or /tmp), removed with everything in it by scratch_remove */
static inline const char* scratch_dir(char* buf, size_t n) {
  const char* base = getenv("TMPDIR") ? getenv("TMPDIR") : "/tmp";
  snprintf(buf, n, "%s/tvtest-XXXXXX", base);
  return mkdtemp(buf);
}

static inline void scratch_remove(const char* dir) {
  DIR* d = opendir(dir);
  if (!d) return;
  struct dirent* e;
  char p[4096];
  while ((e = readdir(d)) != NULL) {
    if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0) continue;
    snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
    remove(p);
  }
  closedir(d);
  rmdir(dir);
}

static inline const char* scratch_path(const char* dir, const char* name, char* buf, size_t n) {
  snprintf(buf, n, "%s/%s", dir, name);
  return buf;
}

static inline int write_bytes(const char* path, const void* data, size_t n) {
  FILE* f = fopen(path, "wb");
  if (!f) return -1;
  size_t w = n ? fwrite(data, 1, n, f) : 0;
  fclose(f);
  return w == n ? 0 : -1;
}

static inline int write_text(const char* path, const char* text) {
  return write_bytes(path, text, strlen(text));
}

/* the whole file, malloc'd (NULL if unreadable); *n its size */
static inline unsigned char* read_bytes(const char* path, size_t* n) {
  *n = 0;
  FILE* f = fopen(path, "rb");
  if (!f) return NULL;
  fseek(f, 0, SEEK_END);
  long len = ftell(f);
  fseek(f, 0, SEEK_SET);
  unsigned char* b = malloc(len > 0 ? (size_t)len : 1);
  if (b && len > 0 && fread(b, 1, (size_t)len, f) != (size_t)len) {
    free(b);
    b = NULL;
  }
  fclose(f);
  *n = len > 0 ? (size_t)len : 0;
  return b;
}

/* 1 when two files hold the same bytes */
static inline int same_bytes(const char* a, const char* b) {
  size_t na, nb;
  unsigned char* x = read_bytes(a, &na);
  unsigned char* y = read_bytes(b, &nb);
  int same = x && y && na == nb && memcmp(x, y, na) == 0;
  free(x);
  free(y);
  return same;
}

static inline void le16(unsigned char* p, uint16_t v) {
  p[0] = (unsigned char)v, p[1] = (unsigned char)(v >> 8);
}
static inline void le32(unsigned char* p, uint32_t v) {
  for (int k = 0; k < 4; k++) p[k] = (unsigned char)(v >> (8 * k));
}
static inline void le64(unsigned char* p, uint64_t v) {
  for (int k = 0; k < 8; k++) p[k] = (unsigned char)(v >> (8 * k));
}
static inline void lef64(unsigned char* p, double v) {
  uint64_t u;
  memcpy(&u, &v, 8);
  le64(p, u);
}
static inline void lef32(unsigned char* p, float v) {
  uint32_t u;
  memcpy(&u, &v, 4);
  le32(p, u);
}
static inline void bef32(unsigned char* p, float v) {
  uint32_t u;
  memcpy(&u, &v, 4);
  for (int k = 0; k < 4; k++) p[k] = (unsigned char)(u >> (24 - 8 * k));
}

/* run a shell command, return its exit status and up to n bytes of its stdout */
static inline int run_capture(const char* cmd, char* out, size_t n) {
  FILE* p = popen(cmd, "r");
  if (!p) return -1;
  size_t got = fread(out, 1, n - 1, p);
  out[got] = '\0';
  int st = pclose(p);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

#endif
