/* test_serve_util.h: what the serve tests share (header only): starting the real `terravol
 * serve` on an ephemeral loopback port and stopping it with SIGTERM, a scratch data folder,
 * and the in-process reference of a contact batch (the library calls a user would make). */
#ifndef TV_TEST_SERVE_UTIL_H
#define TV_TEST_SERVE_UTIL_H

#include <errno.h>
#include <stddef.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "tv_client.h"
#include "tv_engine.h"

typedef struct ServerProc {
  pid_t pid;
  int port;
  char url[64];
  int out;          /* read end of the server's stdout */
  char banner[512]; /* its first line */
} ServerProc;

/* Start `terravol serve --listen 127.0.0.1:0 ARGS` and read the port from its first line.
 * Returns 0, or -1 with the server's output on stderr. */
static inline int serve_start(ServerProc* sp, const char* args) {
  memset(sp, 0, sizeof *sp);
  int fd[2];
  if (pipe(fd) != 0) return -1;
  char cmd[4096];
  snprintf(cmd, sizeof cmd, "exec %s serve --listen 127.0.0.1:0 %s", TV_TOOL, args ? args : "");
  pid_t pid = fork();
  if (pid < 0) return -1;
  if (pid == 0) {
    dup2(fd[1], 1);
    close(fd[0]);
    close(fd[1]);
    execl("/bin/sh", "sh", "-c", cmd, (char*)NULL);
    _exit(127);
  }
  close(fd[1]);
  sp->pid = pid;
  sp->out = fd[0];
  // the banner: "terravol serve: listening on http://127.0.0.1:PORT (...)"
  size_t n = 0;
  struct pollfd p = {fd[0], POLLIN, 0};
  while (n + 1 < sizeof sp->banner && !strchr(sp->banner, '\n')) {
    if (poll(&p, 1, 30000) <= 0) break;
    ssize_t r = read(fd[0], sp->banner + n, 1);
    if (r <= 0) break;
    n += (size_t)r;
    sp->banner[n] = 0;
  }
  const char* u = strstr(sp->banner, "http://127.0.0.1:");
  if (!u) {
    fprintf(stderr, "server did not start: '%s'\n", sp->banner);
    kill(pid, SIGKILL);
    waitpid(pid, NULL, 0);
    return -1;
  }
  sp->port = atoi(u + strlen("http://127.0.0.1:"));
  snprintf(sp->url, sizeof sp->url, "http://127.0.0.1:%d", sp->port);
  return 0;
}

/* SIGTERM, then wait up to `seconds` for the exit. Returns the exit status (128 + signal when
 * killed, -1 when it did not stop and had to be killed). rest (may be NULL) receives what the
 * server printed after its banner. */
static inline int serve_stop(ServerProc* sp, double seconds, char* rest, size_t nrest) {
  if (sp->pid <= 0) return -1;
  kill(sp->pid, SIGTERM);
  int st = 0, done = 0;
  struct timespec ts = {0, 10 * 1000000L};
  for (int k = 0; k < (int)(seconds * 100) && !done; k++) {
    pid_t r = waitpid(sp->pid, &st, WNOHANG);
    if (r == sp->pid) done = 1;
    else nanosleep(&ts, NULL);
  }
  if (!done) {
    kill(sp->pid, SIGKILL);
    waitpid(sp->pid, &st, 0);
  }
  if (rest) {
    size_t n = 0;
    fcntl(sp->out, F_SETFL, O_NONBLOCK);
    ssize_t r;
    while (n + 1 < nrest && (r = read(sp->out, rest + n, nrest - 1 - n)) > 0) n += (size_t)r;
    rest[n] = 0;
  }
  close(sp->out);
  sp->pid = 0;
  if (!done) return -1;
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

/* A fresh folder under /tmp; path receives it. */
static inline int scratch_dir(char* path, size_t n, const char* tag) {
  snprintf(path, n, "/tmp/tv_serve_%s_%d_XXXXXX", tag, (int)getpid());
  return mkdtemp(path) ? 0 : -1;
}

static inline int copy_file(const char* from, const char* to) {
  FILE* a = fopen(from, "rb");
  FILE* b = a ? fopen(to, "wb") : NULL;
  if (!a || !b) {
    if (a) fclose(a);
    return -1;
  }
  char buf[65536];
  size_t k;
  while ((k = fread(buf, 1, sizeof buf, a)) > 0) fwrite(buf, 1, k, b);
  fclose(a);
  return fclose(b) == 0 ? 0 : -1;
}

/* rm -r of a scratch folder (two levels: the jobs folder holds job folders) */
static inline void remove_tree(const char* path) {
  char cmd[1024];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", path);
  if (strncmp(path, "/tmp/tv_serve_", 14) == 0 && system(cmd) != 0) fprintf(stderr, "cannot remove %s\n", path);
}

/* The library's answer for one state, by the calls an in-process user makes. */
static inline int reference_state(const tvTerrain* t, const tvSoilTable* tab, const tvWheel* w,
                                  const tvPose* pose, const tvWheelMotion* mo, double exponent,
                                  const tvForceParams* fp, tvContactScratch* cs,
                                  tvForceScratch* fs, tvVolumeMetrics* m, tvWrench* wr) {
  tvContactOptions o = tv_contact_options_default();
  o.want_columns = 1;
  o.exponent = exponent;
  tvError err;
  if (tv_contact_query(t, w, pose, &o, cs, m, &err) != TV_OK) return -1;
  size_t n;
  const tvContactColumn* cols = tv_contact_columns(cs, &n);
  return tv_wheel_wrench(t, tab, w, pose, mo, m, cols, n, fp, fs, wr, &err) == TV_OK ? 0 : -1;
}

/* Bit-for-bit equality of every double (and count) of a result, naming the first difference. */
static inline int same_bits(const tvVolumeMetrics* a, const tvWrench* wa, const tvVolumeMetrics* b,
                            const tvWrench* wb, char* what, size_t n) {
  const double* x = &a->volume;
  const double* y = &b->volume;
  // tvVolumeMetrics: 23 doubles, then three counters
  _Static_assert(offsetof(tvVolumeMetrics, columns_visited) == 23 * sizeof(double),
                 "tvVolumeMetrics changed: update the comparison");
  for (int k = 0; k < 23; k++)
    if (memcmp(&x[k], &y[k], sizeof(double)) != 0) {
      snprintf(what, n, "metrics double %d: %.17g vs %.17g", k, x[k], y[k]);
      return 0;
    }
  if (a->columns_visited != b->columns_visited || a->columns_in_contact != b->columns_in_contact ||
      a->columns_nodata != b->columns_nodata) {
    snprintf(what, n, "column counts differ");
    return 0;
  }
  if (memcmp(wa, wb, sizeof *wa) != 0) {
    const double* p = wa->force;
    const double* q = wb->force;
    for (size_t k = 0; k < sizeof *wa / sizeof(double); k++)
      if (memcmp(&p[k], &q[k], sizeof(double)) != 0) {
        snprintf(what, n, "wrench double %zu: %.17g vs %.17g", k, p[k], q[k]);
        return 0;
      }
    snprintf(what, n, "wrench bytes differ");
    return 0;
  }
  return 1;
}

#endif
