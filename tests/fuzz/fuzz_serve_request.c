/* fuzz_serve_request.c: libFuzzer target of the server's request handling: the JSON scan and
 * parse, every field reader, and the handlers behind them, through tv_server_handle without HTTP.
 * The first byte picks the route (and query arguments for the GET ones), the rest is the body.
 * Every answer must be a status from 200 to 599 with a JSON body. Built only with -DTV_FUZZ=ON
 * and clang; tools/fuzz_serve.sh builds and runs it (not part of CI).
 *
 * The server lives across inputs (libFuzzer's model: one process, many inputs), so this
 * harness keeps it in file-scope variables; it is remade every 2000 inputs so objects made by
 * inputs never pile up past the limits for good. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "serve_internal.h"

static tvServer* server;
static tvServeWorker* worker;
static unsigned inputs;

static void call(const char* method, const char* path, const char* body) {
  tvServeRequest q;
  memset(&q, 0, sizeof q);
  q.method = method;
  q.path = path;
  q.body = body;
  q.body_len = body ? strlen(body) : 0;
  tvServeResponse r;
  tv_server_handle(server, worker, &q, &r);
  tv_serve_response_clear(&r);
}

static void make_server(void) {
  tv_server_destroy(server);
  tvServeConfig cfg = tv_serve_config_default();
  // small limits: the fuzzer looks for crashes and leaks, not for slow giant terrains
  cfg.max_cells = 1 << 14;
  cfg.max_window = 1 << 12;
  cfg.max_batch = 8;
  cfg.max_terrains = 6;
  cfg.max_wheels = 6;
  cfg.max_sessions = 3;
  cfg.max_depth = 16;
  tvError err;
  server = tv_server_create(&cfg, &err);
  if (!server) abort();
  call("POST", "/v1/terrains", "{\"id\":\"t\",\"kind\":\"rough\",\"size\":[1,1],\"cell\":0.01,\"seed\":2}");
  call("POST", "/v1/wheels", "{\"id\":\"w\",\"kind\":\"cylinder\",\"radius\":0.125,\"width\":0.16}");
  call("POST", "/v1/wheels", "{\"id\":\"o\",\"kind\":\"torus\",\"outer\":0.125,\"tube\":0.05}");
}

int LLVMFuzzerInitialize(int* argc, char*** argv);
int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

int LLVMFuzzerInitialize(int* argc, char*** argv) {
  (void)argc;
  (void)argv;
  worker = tv_serve_worker_create();
  make_server();
  return 0;
}

static const char* const routes[][2] = {
    {"POST", "/v1/contact"},       {"POST", "/v1/terrains"},        {"POST", "/v1/wheels"},
    {"POST", "/v1/sessions"},      {"POST", "/v1/jobs"},            {"GET", "/v1/terrains/t/heights"},
    {"GET", "/v1/terrains/t"},     {"DELETE", "/v1/sessions/x"},    {"GET", "/v1/metrics"},
    {"GET", "/v1/sessions"},
};

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  if (++inputs % 2000 == 0) make_server();
  size_t nr = sizeof routes / sizeof routes[0];
  const char* const* r = routes[data[0] % nr];
  tvServeRequest q;
  memset(&q, 0, sizeof q);
  q.method = r[0];
  q.path = r[1];
  // the body as received: not NUL-terminated, any bytes
  q.body = size > 1 ? (const char*)data + 1 : NULL;
  q.body_len = size - 1;
  // GET routes read query arguments: cut the body into two "key=value" strings
  char args[4][64];
  if (strcmp(r[0], "GET") == 0 && size > 1) {
    size_t n = size - 1 < 255 ? size - 1 : 255;
    for (int k = 0; k < 4; k++) {
      size_t a = k * n / 4, b = (k + 1) * n / 4, l = b - a < 63 ? b - a : 63;
      memcpy(args[k], data + 1 + a, l);
      args[k][l] = 0;
    }
    q.nquery = 2;
    q.query_key[0] = args[0];
    q.query_value[0] = args[1];
    q.query_key[1] = args[2];
    q.query_value[1] = args[3];
  }
  tvServeResponse resp;
  tv_server_handle(server, worker, &q, &resp);
  if (resp.status < 200 || resp.status > 599 || !resp.body) abort();
  if (resp.content_type && strcmp(resp.content_type, "application/json") == 0) {
    json_error_t je;
    json_t* j = json_loadb(resp.body, resp.body_len, 0, &je);
    if (!j) abort();
    json_decref(j);
  }
  tv_serve_response_clear(&resp);
  // the path finder of error messages, at a position the input chooses
  if (size > 2) {
    char path[TV_SERVE_PATH_MAX];
    tv_serve_json_path_at((const char*)data + 1, size - 1, (size_t)data[1] * (size - 1) / 256, path,
                          sizeof path);
  }
  tv_server_tick(server);
  return 0;
}
