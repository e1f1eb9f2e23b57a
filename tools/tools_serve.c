/* tools_serve.c: `terravol serve`: the contact engine as an HTTP/JSON service.
 *
 * Signals: SIGTERM, SIGINT and SIGHUP are blocked in every thread (the mask is set before any
 * thread starts, and threads inherit it) and taken synchronously by the main thread with
 * sigtimedwait, which also paces the housekeeping. So there is no handler and no global
 * state: on a signal the main thread stops accepting, lets the requests in flight finish and
 * be sent, cancels jobs at their next unit (their files are written whole or not at all), and
 * exits 0. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "tools_cmds.h"
#include "tools_spec.h"
#include "tv_serve.h"

static void usage(FILE* f) {
  fprintf(f,
          "usage: terravol serve [--listen 127.0.0.1:8470] [--data DIR] [--jobs DIR] [--threads N]\n"
          "                      [--io-threads N] [--token-file F] [--max-body BYTES]\n"
          "                      [--max-batch N] [--max-cells N] [--timeout S] [--session-idle S]\n"
          "                      [--drain S] [--log]\n"
          "  --listen      address and port (port 0: any free one, printed on start); an address\n"
          "                other than loopback needs --token-file\n"
          "  --data        folder of terrain and wheel files clients may name (none by default)\n"
          "  --jobs        folder of job outputs (default DATA/jobs; no jobs without either)\n"
          "  --threads     threads running queries (default: the CPUs), --io-threads network ones (2)\n"
          "  --token-file  file holding a bearer token (16+ printable characters) every request must\n"
          "                carry: 'Authorization: Bearer <token>'\n"
          "  --max-body    bytes of a request body (default 8388608); --max-batch wheel states of a\n"
          "                request (1024); --max-cells cells of a terrain (16777216)\n"
          "  --timeout     seconds a connection may idle, mid-request too (30); --session-idle\n"
          "                seconds before an unused soil session closes (600); --drain seconds to let\n"
          "                requests finish on SIGTERM (30)\n"
          "  --log         one line per request on stderr\n"
          "Endpoints: README, section \"terravol serve\".\n");
}

/* the token: the file's first line, trimmed; refused when short or not printable */
static int read_token(const char* path, char* out, size_t n, tvError* err) {
  FILE* f = fopen(path, "rb");
  if (!f) return tv_error_set(err, TV_ERR_IO, "--token-file %s: cannot open: %s", path, strerror(errno));
  size_t k = fread(out, 1, n - 1, f);
  fclose(f);
  out[k] = 0;
  char* nl = strpbrk(out, "\r\n");
  if (nl) *nl = 0;
  size_t l = strlen(out);
  while (l && (out[l - 1] == ' ' || out[l - 1] == '\t')) out[--l] = 0;
  if (l < 16) return tv_error_set(err, TV_ERR_INVALID, "--token-file %s: token of %zu characters, "
                                  "expected at least 16", path, l);
  for (size_t q = 0; q < l; q++)
    if (out[q] <= ' ' || out[q] > '~')
      return tv_error_set(err, TV_ERR_INVALID, "--token-file %s: character %zu is not printable "
                          "ASCII (no spaces)", path, q + 1);
  struct stat st;
  if (stat(path, &st) == 0 && (st.st_mode & 077))
    fprintf(stderr, "terravol serve: warning: %s is readable by other users (chmod 600 it)\n", path);
  return TV_OK;
}

/* scenario terrains given as command-line specs, for sim jobs */
static tvTerrain* terrain_from_spec(const char* spec, tvError* err) {
  return tv_spec_terrain(spec, 0, err);
}

int tv_cmd_serve(int argc, char** argv) {
  tvServeConfig cfg = tv_serve_config_default();
  cfg.terrain_spec = terrain_from_spec;
  tvServeHttpConfig hc = tv_serve_http_config_default();
  long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
  hc.workers = ncpu > 0 ? (int)ncpu : 2;
  const char* token_file = NULL;
  double drain = 30.0;
  tvError err;
  tv_error_clear(&err);
  for (int k = 1; k < argc; k++) {
    const char* a = argv[k];
    const char* v = k + 1 < argc ? argv[k + 1] : NULL;
    long n = 0;
    double x = 0;
    int rc = 0;
    if (strcmp(a, "--help") == 0) {
      usage(stdout);
      return 0;
    } else if (strcmp(a, "--log") == 0) {
      hc.log = 1;
      continue;
    } else if (!v) {
      fprintf(stderr, "terravol serve: option '%s' needs a value (or is unknown)\n", a);
      usage(stderr);
      return 2;
    } else if (strcmp(a, "--listen") == 0) hc.listen = v;
    else if (strcmp(a, "--data") == 0) cfg.data_dir = v;
    else if (strcmp(a, "--jobs") == 0) cfg.jobs_dir = v;
    else if (strcmp(a, "--token-file") == 0) token_file = v;
    else if (strcmp(a, "--threads") == 0) {
      if (!(rc = tv_parse_int(v, "--threads", 1, 256, &n, &err))) hc.workers = (int)n;
    } else if (strcmp(a, "--io-threads") == 0) {
      if (!(rc = tv_parse_int(v, "--io-threads", 1, 64, &n, &err))) hc.io_threads = (int)n;
    } else if (strcmp(a, "--max-body") == 0) {
      if (!(rc = tv_parse_int(v, "--max-body", 1024, 1L << 31, &n, &err))) cfg.max_body = (size_t)n;
    } else if (strcmp(a, "--max-batch") == 0) {
      if (!(rc = tv_parse_int(v, "--max-batch", 1, 1000000, &n, &err))) cfg.max_batch = (int)n;
    } else if (strcmp(a, "--max-cells") == 0) {
      if (!(rc = tv_parse_int(v, "--max-cells", 1, 1L << 34, &n, &err))) cfg.max_cells = n;
    } else if (strcmp(a, "--timeout") == 0) {
      if (!(rc = tv_parse_int(v, "--timeout", 1, 3600, &n, &err))) hc.timeout = (unsigned)n;
    } else if (strcmp(a, "--session-idle") == 0) {
      rc = tv_parse_number(v, "--session-idle", 0, &x, &err);
      if (!rc && !(x > 0)) rc = tv_error_set(&err, TV_ERR_INVALID, "--session-idle: %g s, expected > 0", x);
      cfg.session_idle = x;
    } else if (strcmp(a, "--drain") == 0) {
      rc = tv_parse_number(v, "--drain", 0, &drain, &err);
      if (!rc && !(drain >= 0)) rc = tv_error_set(&err, TV_ERR_INVALID, "--drain: %g s, expected >= 0", drain);
    } else {
      fprintf(stderr, "terravol serve: unknown option '%s'\n", a);
      usage(stderr);
      return 2;
    }
    if (rc) return tv_fail("serve", &err);
    k++;
  }
  char token[4096] = "";
  if (token_file && read_token(token_file, token, sizeof token, &err) != TV_OK) return tv_fail("serve", &err);
  cfg.token = token[0] ? token : NULL;
  if (!cfg.token && !tv_serve_is_loopback(hc.listen)) {
    fprintf(stderr, "terravol serve: --listen %s is not a loopback address: serving other machines "
                    "needs --token-file\n", hc.listen);
    return 2;
  }
  // the signals are taken by sigtimedwait below, in this thread only
  sigset_t stop;
  sigemptyset(&stop);
  sigaddset(&stop, SIGTERM);
  sigaddset(&stop, SIGINT);
  sigaddset(&stop, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &stop, NULL);
  signal(SIGPIPE, SIG_IGN);
  tvServer* s = tv_server_create(&cfg, &err);
  memset(token, 0, sizeof token);
  if (!s) return tv_fail("serve", &err);
  int port = 0;
  tvServeHttp* h = tv_serve_http_start(s, &hc, &port, &err);
  if (!h) {
    tv_server_destroy(s);
    return tv_fail("serve", &err);
  }
  const tvServeConfig* sc = tv_server_config(s);
  char host[256];
  snprintf(host, sizeof host, "%s", hc.listen);
  char* colon = strrchr(host, ':');
  if (colon) *colon = 0;
  printf("terravol serve: listening on http://%s:%d (%d query threads, data %s, jobs %s%s)\n", host,
         port, hc.workers, sc->data_dir ? sc->data_dir : "none", sc->jobs_dir ? sc->jobs_dir : "off",
         sc->token ? ", token required" : "");
  fflush(stdout);
  int sig = 0;
  while (!sig) {
    struct timespec ts = {1, 0};
    int r = sigtimedwait(&stop, NULL, &ts);
    if (r > 0) sig = r;
    else tv_server_tick(s);
  }
  printf("terravol serve: %s: finishing the requests in flight\n", sig == SIGINT ? "SIGINT" : sig == SIGHUP ? "SIGHUP" : "SIGTERM");
  fflush(stdout);
  uint64_t n = tv_serve_http_stop(h, drain);
  tv_server_destroy(s);
  printf("terravol serve: stopped after %llu requests\n", (unsigned long long)n);
  fflush(stdout);
  return 0;
}
