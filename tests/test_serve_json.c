/* test_serve_json.c: the server core without HTTP: the request parser's limits and the fields
 * its messages name, the typed field readers, ids and the data-folder checks, routing and the
 * bearer check, and a seeded storm of mutated requests through tv_server_handle (every answer
 * a status and JSON, the server whole afterwards) (serve_json.c, serve_paths.c, serve_api.c). */
#define _XOPEN_SOURCE 700
#include <string.h>
#include <unistd.h>

#include "serve_internal.h"
#include "test_util.h"

static int parse(const char* text, int depth, tvServeError* e) {
  json_t* j = NULL;
  memset(e, 0, sizeof *e);
  int rc = tv_serve_json_parse(text, strlen(text), depth, &j, e);
  json_decref(j);
  return rc;
}

static void expect_fail(const char* text, int depth, int status, const char* field, const char* in_msg) {
  tvServeError e;
  if (parse(text, depth, &e) == 0) {
    print_error("'%s' parsed, expected a failure on %s\n", text, field);
    fail();
  }
  if (e.status != status || strcmp(e.field, field) != 0 || (in_msg && !strstr(e.msg, in_msg))) {
    print_error("'%s': %d '%s' '%s', expected %d '%s' with '%s'\n", text, e.status, e.field, e.msg,
                status, field, in_msg ? in_msg : "");
    fail();
  }
}

static void limits_and_fields(void** state) {
  (void)state;
  tvServeError e;
  // depth: 4 levels pass at a limit of 4, 5 do not
  assert_int_equal(parse("{\"a\":[{\"b\":[1]}]}", 4, &e), 0);
  expect_fail("{\"a\":[{\"b\":[[1]]}]}", 4, 400, "a[0].b[0]", "deeper than 4");
  expect_fail("{\"x\":[1,2,NaN]}", 32, 400, "x[2]", "NaN");
  expect_fail("{\"x\":{\"y\":-Infinity}}", 32, 400, "x.y", "-Infinity");
  expect_fail("{\"x\":{\"y\":[0, 1e999]}}", 32, 400, "x.y[1]", "1e999");
  expect_fail("{\"x\":99999999999999999999}", 32, 400, "x", "99999999999999999999");
  expect_fail("{\"x\":1,\"x\":2}", 32, 400, "x", "duplicate");
  expect_fail("{\"x\":[1,2", 32, 400, "x[1]", "invalid JSON");
  expect_fail("{\"k\":\"a\\u0000b\"}", 32, 400, "k", NULL);
  expect_fail("[1]", 32, 400, "body", "object");
  expect_fail("", 32, 400, "body", "empty");
  expect_fail("   ", 32, 400, "body", NULL);
  // strings may hold brackets and quotes without confusing the scan
  assert_int_equal(parse("{\"a\":\"[[[[[[\\\"{{{{\",\"b\":[1.5e300,-0.0,1e-320]}", 4, &e), 0);
  // a long key is cut in the path, never overflowing
  char big[600];
  snprintf(big, sizeof big, "{\"%0500d\":NaN}", 7);
  tvServeError e2;
  assert_int_equal(parse(big, 32, &e2), -1);
  assert_true(strlen(e2.field) < sizeof e2.field);
}

static void path_at_positions(void** state) {
  (void)state;
  const char* t = "{\"states\":[{\"pose\":{\"pos\":[1,2,3]}},{\"wheel\":\"w\"}]}";
  char p[160];
  tv_serve_json_path_at(t, strlen(t), (size_t)(strstr(t, "3]") - t), p, sizeof p);
  assert_string_equal(p, "states[0].pose.pos[2]");
  tv_serve_json_path_at(t, strlen(t), (size_t)(strstr(t, "\"w\"") - t), p, sizeof p);
  assert_string_equal(p, "states[1].wheel");
  tv_serve_json_path_at(t, strlen(t), 0, p, sizeof p);
  assert_string_equal(p, "body");
  // any position of any text: no crash, a NUL-terminated path
  const char* junk = "{[\"\\\"]}}]]]{{,:,:\"";
  for (size_t k = 0; k <= strlen(junk); k++) {
    tv_serve_json_path_at(junk, strlen(junk), k, p, sizeof p);
    assert_true(strlen(p) < sizeof p);
  }
}

static void readers(void** state) {
  (void)state;
  json_error_t je;
  json_t* o = json_loads("{\"n\":5,\"s\":\"abc\",\"v\":[1,2],\"b\":true,\"r\":2.5,\"o\":{}}", 0, &je);
  tvServeError e;
  double x;
  int64_t i;
  assert_int_equal(tv_serve_num(o, "p", "n", 1, 0, 0, 10, &x, &e), 0);
  assert_true(x == 5);
  assert_int_equal(tv_serve_num(o, "p", "n", 1, 0, 6, 10, &x, &e), -1);
  assert_string_equal(e.field, "p.n");
  assert_non_null(strstr(e.msg, "5, expected 6 to 10"));
  assert_int_equal(tv_serve_num(o, "p", "s", 1, 0, 0, 10, &x, &e), -1);
  assert_non_null(strstr(e.msg, "a string, expected a number"));
  assert_int_equal(tv_serve_num(o, "", "missing", 1, 0, 0, 10, &x, &e), -1);
  assert_string_equal(e.field, "missing");
  assert_int_equal(tv_serve_num(o, "", "missing", 0, 3, 0, 10, &x, &e), 0);
  assert_true(x == 3);
  assert_int_equal(tv_serve_int(o, "", "r", 1, 0, 0, 10, &i, &e), -1);
  assert_non_null(strstr(e.msg, "expected an integer"));
  double v[3];
  assert_int_equal(tv_serve_vec(o, "", "v", 1, 3, NULL, -1, 1, v, &e), -1);
  assert_non_null(strstr(e.msg, "of another length"));
  assert_int_equal(tv_serve_vec(o, "", "v", 1, 2, NULL, -1, 1, v, &e), -1);
  assert_string_equal(e.field, "v[1]");
  const char* known[] = {"n", "s", "v", "b", "r", NULL};
  assert_int_equal(tv_serve_keys(o, "q", known, &e), -1);
  assert_string_equal(e.field, "q.o");
  assert_non_null(strstr(e.msg, "expected one of: n, s, v, b, r"));
  int bo;
  assert_int_equal(tv_serve_bool(o, "", "n", 0, &bo, &e), -1);
  json_decref(o);
  assert_true(tv_serve_valid_id("terrain-1") && tv_serve_valid_id("a.b_c"));
  assert_false(tv_serve_valid_id("") || tv_serve_valid_id(".hidden") || tv_serve_valid_id("a/b") ||
               tv_serve_valid_id("a b"));
  char long_id[80];
  memset(long_id, 'a', 64);
  long_id[64] = 0;
  assert_false(tv_serve_valid_id(long_id));
  // messages quoting invalid UTF-8 still make a JSON string
  json_t* s = tv_serve_string("bad \xff\xfe and cut \xe2\x82");
  assert_non_null(s);
  assert_string_equal(json_string_value(s), "bad ?? and cut ??");
  json_decref(s);
}

static void confinement(void** state) {
  (void)state;
  char dir[] = "/tmp/tv_serve_json_XXXXXX";
  assert_non_null(mkdtemp(dir));
  char real[PATH_MAX], p[PATH_MAX + 64], out[PATH_MAX];
  assert_non_null(realpath(dir, real));
  snprintf(p, sizeof p, "%s/a.txt", real);
  FILE* f = fopen(p, "w");
  fputs("x", f);
  fclose(f);
  snprintf(p, sizeof p, "%s/out", real);
  assert_int_equal(symlink("/etc/hostname", p), 0);
  snprintf(p, sizeof p, "%s/in", real);
  assert_int_equal(symlink("a.txt", p), 0);
  tvServeError e;
  assert_int_equal(tv_serve_resolve(real, "a.txt", "file", out, sizeof out, &e), 0);
  assert_int_equal(tv_serve_resolve(real, "in", "file", out, sizeof out, &e), 0);
  assert_non_null(strstr(out, "/a.txt"));
  const char* bad[] = {"../a.txt", "/etc/passwd", "x/../a.txt", ".", "a.txt/", "", "a\\b"};
  for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
    assert_int_equal(tv_serve_resolve(real, bad[k], "file", out, sizeof out, &e), -1);
    assert_int_equal(e.status, 400);
  }
  assert_int_equal(tv_serve_resolve(real, "out", "file", out, sizeof out, &e), -1);
  assert_int_equal(e.status, 403);
  assert_int_equal(tv_serve_resolve(real, "nope", "file", out, sizeof out, &e), -1);
  assert_int_equal(e.status, 404);
  assert_int_equal(tv_serve_resolve("", "a.txt", "file", out, sizeof out, &e), -1);
  assert_int_equal(e.status, 403);
  snprintf(p, sizeof p, "rm -rf '%s'", real);
  assert_int_equal(system(p), 0);
}

static void answer(tvServer* s, tvServeWorker* w, const char* method, const char* path,
                   const char* auth, const char* body, tvServeResponse* r) {
  tvServeRequest q;
  memset(&q, 0, sizeof q);
  q.method = method;
  q.path = path;
  q.authorization = auth;
  q.body = body;
  q.body_len = body ? strlen(body) : 0;
  tv_server_handle(s, w, &q, r);
}

static void routes_and_token(void** state) {
  (void)state;
  assert_int_equal(tv_server_route("GET", "/v1/health", NULL), 0);
  int heavy;
  assert_true(tv_server_route("POST", "/v1/contact", &heavy) >= 0 && heavy);
  assert_true(tv_server_route("GET", "/v1/terrains/x", &heavy) >= 0 && !heavy);
  assert_int_equal(tv_server_route("GET", "/v1/terrains/x/y", NULL), -1);
  assert_int_equal(tv_server_route("GET", "/v1/health/", NULL), -1);
  assert_string_equal(tv_server_route_name(tv_server_route("GET", "/v1/jobs/a/files/b", NULL)),
                      "/v1/jobs/{id}/files/{name}");
  assert_true(tv_serve_is_loopback("127.0.0.1:0") && tv_serve_is_loopback("127.9.9.9:1") &&
              tv_serve_is_loopback("[::1]:8470"));
  assert_false(tv_serve_is_loopback("0.0.0.0:8470") || tv_serve_is_loopback("10.1.2.3:80") ||
               tv_serve_is_loopback("nonsense"));
  tvServeConfig cfg = tv_serve_config_default();
  cfg.token = "0123456789abcdef-token";
  tvError err;
  tvServer* s = tv_server_create(&cfg, &err);
  assert_non_null(s);
  tvServeResponse r;
  const char* refused[] = {NULL, "", "Bearer", "Bearer ", "bearer 0123456789abcdef-token",
                           "Bearer 0123456789abcdef-toke", "Bearer 0123456789abcdef-tokenX",
                           "Basic 0123456789abcdef-token"};
  for (size_t k = 0; k < sizeof refused / sizeof refused[0]; k++) {
    answer(s, NULL, "GET", "/v1/health", refused[k], NULL, &r);
    assert_int_equal(r.status, 401);
    tv_serve_response_clear(&r);
  }
  answer(s, NULL, "GET", "/v1/health", "Bearer 0123456789abcdef-token", NULL, &r);
  assert_int_equal(r.status, 200);
  tv_serve_response_clear(&r);
  answer(s, NULL, "DELETE", "/v1/contact", "Bearer 0123456789abcdef-token", NULL, &r);
  assert_int_equal(r.status, 405);
  assert_string_equal(r.allow, "POST");
  tv_serve_response_clear(&r);
  tv_server_destroy(s);
  // limits are checked
  cfg = tv_serve_config_default();
  cfg.max_depth = 2;
  assert_null(tv_server_create(&cfg, &err));
  assert_non_null(strstr(err.msg, "max_depth"));
  cfg = tv_serve_config_default();
  cfg.data_dir = "/nonexistent/folder";
  assert_null(tv_server_create(&cfg, &err));
  cfg.data_dir = "/";
  assert_null(tv_server_create(&cfg, &err));
}

/* seeded mutations of valid requests: every answer is a status with a JSON body */
static void mutation_storm(void** state) {
  (void)state;
  tvServeConfig cfg = tv_serve_config_default();
  cfg.max_cells = 1 << 16;
  cfg.max_batch = 16;
  cfg.max_sessions = 4;
  tvError err;
  tvServer* s = tv_server_create(&cfg, &err);
  tvServeWorker* w = tv_serve_worker_create();
  assert_non_null(s);
  tvServeResponse r;
  answer(s, w, "POST", "/v1/terrains", NULL, "{\"id\":\"t\",\"kind\":\"flat\",\"size\":[1,1],\"cell\":0.01}", &r);
  assert_int_equal(r.status, 201);
  tv_serve_response_clear(&r);
  answer(s, w, "POST", "/v1/wheels", NULL, "{\"id\":\"w\",\"kind\":\"cylinder\",\"radius\":0.125,\"width\":0.16}", &r);
  assert_int_equal(r.status, 201);
  tv_serve_response_clear(&r);
  static const char* const seeds[][3] = {
      {"POST", "/v1/contact", "{\"terrain\":\"t\",\"soil\":[\"dry_sand\",{\"base\":\"snow\",\"c_kPa\":1}],"
                              "\"force\":{\"model\":\"distributed\",\"cv\":0.1},\"states\":[{\"wheel\":\"w\","
                              "\"pose\":{\"pos\":[0,0,0.11],\"quat\":[1,0,0,0]},\"vel\":[0.1,0,0],\"spin\":1}]}"},
      {"POST", "/v1/terrains", "{\"kind\":\"rough\",\"size\":[1,1],\"cell\":0.02,\"rms\":0.01,\"seed\":4}"},
      {"POST", "/v1/wheels", "{\"kind\":\"torus\",\"outer\":0.2,\"tube\":0.05}"},
      {"POST", "/v1/sessions", "{\"terrain\":\"t\",\"soil\":\"lunar_nominal\",\"idle_timeout\":5}"},
      {"POST", "/v1/jobs", "{\"kind\":\"wheel\",\"params\":{\"wheel\":\"w\",\"slips\":[0]}}"},
      {"GET", "/v1/terrains/t/heights", NULL},
  };
  const char* tokens[] = {"NaN", "1e999", "[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[", "\"", "\\u0000", "-",
                          "{}", "null", "\xff", "99999999999999999999999", ",", ":", "}}}}", "0.0"};
  tvRng rng;
  tv_rng_seed(&rng, 7);
  int statuses[6] = {0};
  char buf[2048];
  for (int it = 0; it < 4000; it++) {
    int sd = (int)(tv_rng_next(&rng) % 6);
    const char* body = seeds[sd][2];
    size_t n = body ? strlen(body) : 0;
    if (body) {
      memcpy(buf, body, n + 1);
      int edits = 1 + (int)(tv_rng_next(&rng) % 4);
      for (int q = 0; q < edits; q++) {
        size_t at = n ? (size_t)(tv_rng_next(&rng) % n) : 0;
        switch (tv_rng_next(&rng) % 4) {
          case 0: buf[at] = (char)(tv_rng_next(&rng) & 0xff); break;        /* flip a byte */
          case 1: n = at; buf[n] = 0; break;                                  /* cut */
          case 2: {                                                           /* insert a token */
            const char* t = tokens[tv_rng_next(&rng) % (sizeof tokens / sizeof tokens[0])];
            size_t tl = strlen(t);
            if (n + tl + 1 < sizeof buf) {
              memmove(buf + at + tl, buf + at, n - at + 1);
              memcpy(buf + at, t, tl);
              n += tl;
            }
            break;
          }
          default: if (n > 1) { memmove(buf + at, buf + at + 1, n - at); n--; } /* drop a byte */
        }
      }
    }
    tvServeRequest q;
    memset(&q, 0, sizeof q);
    q.method = seeds[sd][0];
    q.path = seeds[sd][1];
    q.body = body ? buf : NULL;
    q.body_len = body ? n : 0;
    if (!body) {
      q.nquery = 2;
      q.query_key[0] = "ni";
      q.query_value[0] = (tv_rng_next(&rng) & 1) ? "5" : "-3";
      q.query_key[1] = "j0";
      q.query_value[1] = (tv_rng_next(&rng) & 1) ? "99" : NULL;
    }
    tv_server_handle(s, w, &q, &r);
    assert_true(r.status >= 200 && r.status < 600);
    json_error_t je;
    json_t* j = json_loadb(r.body, r.body_len, 0, &je);
    if (!j) print_error("answer is not JSON: %.*s\n", (int)r.body_len, r.body);
    assert_non_null(j);
    json_decref(j);
    statuses[r.status >= 500 ? 5 : r.status / 100]++;
    // the only server-side refusals are the limits and switched-off jobs, never a failure
    if (r.status >= 500 && r.status != 503) print_error("%d: %.*s\n", r.status, (int)r.body_len, r.body);
    assert_true(r.status < 500 || r.status == 503);
    tv_serve_response_clear(&r);
    tv_server_tick(s);
  }
  // refused far more than accepted, and never a server error but the limits (503) and 501
  printf("storm: %d 2xx, %d 4xx, %d 5xx\n", statuses[2], statuses[4], statuses[5]);
  assert_true(statuses[4] > statuses[2]);
  answer(s, w, "GET", "/v1/health", NULL, NULL, &r);
  assert_int_equal(r.status, 200);
  tv_serve_response_clear(&r);
  tv_serve_worker_destroy(w);
  tv_server_destroy(s);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(limits_and_fields), cmocka_unit_test(path_at_positions),
      cmocka_unit_test(readers),           cmocka_unit_test(confinement),
      cmocka_unit_test(routes_and_token),  cmocka_unit_test(mutation_storm),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
