/* serve_http.c: the HTTP transport, on libmicrohttpd; the only file that sees its types.
 *
 * Network threads (libmicrohttpd's internal polling pool, epoll where there is one) read
 * requests and write answers. Light requests are answered on them; heavy ones (tv_server_route)
 * suspend their connection and go to the worker pool (serve_pool.c), which resumes it with the
 * answer ready. So a slow client costs only a socket (it is cut after the idle timeout, even
 * mid-request, and a body still arriving 4 timeouts after its headers is cut too), and a long
 * batch never stalls other connections. Shutdown: stop accepting
 * (quiesce), let every request in flight finish and be sent, then stop. */
#include <arpa/inet.h>
#include <errno.h>
#include <microhttpd.h>
#include <netdb.h>
#include <netinet/in.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "serve_internal.h"

tvServeHttpConfig tv_serve_http_config_default(void) {
  tvServeHttpConfig c;
  memset(&c, 0, sizeof c);
  c.listen = "127.0.0.1:8470";
  c.io_threads = 2;
  c.workers = 2;
  c.timeout = 30;
  c.max_connections = 1024;
  return c;
}

/* "host:port", "[v6]:port" into an address; names go through getaddrinfo (numeric port) */
static int parse_listen(const char* listen, struct sockaddr_storage* ss, socklen_t* len,
                        tvError* err) {
  char host[256];
  const char* port;
  if (!listen || !*listen) return tv_error_set(err, TV_ERR_INVALID, "--listen: empty, expected HOST:PORT");
  if (listen[0] == '[') {
    const char* close = strchr(listen, ']');
    if (!close || close[1] != ':' || (size_t)(close - listen - 1) >= sizeof host)
      return tv_error_set(err, TV_ERR_INVALID, "--listen %s: expected [IPv6]:PORT", listen);
    memcpy(host, listen + 1, (size_t)(close - listen - 1));
    host[close - listen - 1] = 0;
    port = close + 2;
  } else {
    const char* colon = strrchr(listen, ':');
    if (!colon || (size_t)(colon - listen) >= sizeof host || colon == listen)
      return tv_error_set(err, TV_ERR_INVALID, "--listen %s: expected HOST:PORT (e.g. 127.0.0.1:8470)",
                          listen);
    memcpy(host, listen, (size_t)(colon - listen));
    host[colon - listen] = 0;
    port = colon + 1;
  }
  char* end;
  long p = strtol(port, &end, 10);
  if (!*port || *end || p < 0 || p > 65535)
    return tv_error_set(err, TV_ERR_INVALID, "--listen %s: port '%s', expected 0 to 65535", listen, port);
  struct addrinfo hints, *res = NULL;
  memset(&hints, 0, sizeof hints);
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  int rc = getaddrinfo(host, port, &hints, &res);
  if (rc != 0 || !res)
    return tv_error_set(err, TV_ERR_INVALID, "--listen %s: host '%s': %s", listen, host, gai_strerror(rc));
  memcpy(ss, res->ai_addr, res->ai_addrlen);
  *len = res->ai_addrlen;
  freeaddrinfo(res);
  return TV_OK;
}

static int addr_is_loopback(const struct sockaddr_storage* ss) {
  if (ss->ss_family == AF_INET) {
    const struct sockaddr_in* a = (const struct sockaddr_in*)ss;
    return (ntohl(a->sin_addr.s_addr) >> 24) == 127;
  }
  if (ss->ss_family == AF_INET6) {
    const struct sockaddr_in6* a = (const struct sockaddr_in6*)ss;
    return memcmp(&a->sin6_addr, &in6addr_loopback, sizeof a->sin6_addr) == 0;
  }
  return 0;
}

int tv_serve_is_loopback(const char* listen) {
  struct sockaddr_storage ss;
  socklen_t len;
  return parse_listen(listen, &ss, &len, NULL) == TV_OK && addr_is_loopback(&ss);
}

struct tvServeHttp {
  tvServer* s;
  struct MHD_Daemon* d;
  tvServePool* pool;
  tvServeHttpConfig cfg;
  pthread_mutex_t mu;
  pthread_cond_t cv;
  int inflight; /* requests from their headers to their completion */
  atomic_int draining;
  atomic_uint_fast64_t answered;
};

typedef enum ReqState { RECEIVING, WORKING, READY, SENT } ReqState;

typedef struct Req {
  tvServeHttp* h;
  struct MHD_Connection* conn;
  double t0;
  char method[16];
  char* path;
  int route, heavy;
  char* body;
  size_t len, cap, discarded;
  int too_big;
  ReqState state;
  int status;
  tvServeRequest req;
  tvServeResponse resp;
} Req;

static void req_free(Req* r) {
  tv_serve_response_clear(&r->resp);
  free(r->body);
  free(r->path);
  free(r);
}

static enum MHD_Result collect_arg(void* cls, enum MHD_ValueKind kind, const char* key,
                                   const char* value) {
  (void)kind;
  Req* r = cls;
  if (r->req.nquery >= TV_SERVE_MAX_QUERY) return MHD_NO;
  r->req.query_key[r->req.nquery] = key;
  r->req.query_value[r->req.nquery] = value;
  r->req.nquery++;
  return MHD_YES;
}

/* hand the prepared answer to libmicrohttpd */
static enum MHD_Result send_answer(Req* r) {
  tvServeResponse* a = &r->resp;
  struct MHD_Response* mr =
      a->body ? MHD_create_response_from_buffer(a->body_len, a->body, MHD_RESPMEM_MUST_FREE)
              : MHD_create_response_from_buffer(0, (void*)"", MHD_RESPMEM_PERSISTENT);
  if (!mr) return MHD_NO;
  a->body = NULL; /* libmicrohttpd frees it */
  if (a->content_type) MHD_add_response_header(mr, MHD_HTTP_HEADER_CONTENT_TYPE, a->content_type);
  if (a->status == 405 && a->allow[0]) MHD_add_response_header(mr, MHD_HTTP_HEADER_ALLOW, a->allow);
  if (a->status == 401) MHD_add_response_header(mr, MHD_HTTP_HEADER_WWW_AUTHENTICATE, "Bearer");
  if (atomic_load(&r->h->draining)) MHD_add_response_header(mr, MHD_HTTP_HEADER_CONNECTION, "close");
  r->status = a->status;
  if (a->route >= 0) r->route = a->route;
  r->state = SENT;
  enum MHD_Result ok = MHD_queue_response(r->conn, (unsigned)a->status, mr);
  MHD_destroy_response(mr);
  return ok;
}

static void work(tvServeWorker* w, void* arg) {
  Req* r = arg;
  tv_server_handle(r->h->s, w, &r->req, &r->resp);
  r->state = READY;
  // libmicrohttpd's resume takes its own lock: the answer is visible to the network thread
  MHD_resume_connection(r->conn);
}

static void prepare(Req* r) {
  r->req.method = r->method;
  r->req.path = r->path;
  r->req.nquery = 0;
  MHD_get_connection_values(r->conn, MHD_GET_ARGUMENT_KIND, collect_arg, r);
  r->req.authorization = MHD_lookup_connection_value(r->conn, MHD_HEADER_KIND,
                                                     MHD_HTTP_HEADER_AUTHORIZATION);
  r->req.body = r->body;
  r->req.body_len = r->len;
}

static enum MHD_Result on_request(void* cls, struct MHD_Connection* conn, const char* url,
                                  const char* method, const char* version, const char* upload,
                                  size_t* upload_size, void** con_cls) {
  (void)version;
  tvServeHttp* h = cls;
  Req* r = *con_cls;
  if (!r) {
    r = calloc(1, sizeof *r);
    if (!r) return MHD_NO;
    r->h = h;
    r->conn = conn;
    r->t0 = tv_now();
    snprintf(r->method, sizeof r->method, "%s", method);
    r->path = strdup(url);
    r->route = tv_server_route(method, url, &r->heavy);
    r->resp.route = r->route;
    *con_cls = r;
    pthread_mutex_lock(&h->mu);
    h->inflight++;
    pthread_mutex_unlock(&h->mu);
    if (!r->path) return MHD_NO;
    if (atomic_load(&h->draining)) {
      tv_server_error(&r->resp, 503, NULL, "the server is shutting down");
      return send_answer(r);
    }
    // refuse an announced oversized body before reading a byte of it
    const char* cl = MHD_lookup_connection_value(conn, MHD_HEADER_KIND, MHD_HTTP_HEADER_CONTENT_LENGTH);
    size_t max = tv_server_config(h->s)->max_body;
    if (cl && strtoull(cl, NULL, 10) > max) {
      tv_server_error(&r->resp, 413, "body", "body: %s bytes, more than the server's limit of %zu "
                      "(--max-body)", cl, max);
      return send_answer(r);
    }
    return MHD_YES;
  }
  if (r->state == READY) return send_answer(r);
  if (r->state != RECEIVING) {
    *upload_size = 0;
    return MHD_YES;
  }
  if (*upload_size) {
    size_t n = *upload_size, max = tv_server_config(h->s)->max_body;
    *upload_size = 0;
    // the idle timeout cuts a silent client; this cuts one that trickles a byte at a time
    if (tv_now() - r->t0 > 4.0 * h->cfg.timeout) return MHD_NO;
    if (!r->too_big && r->len + n > max) {
      r->too_big = 1;
      free(r->body);
      r->body = NULL;
      r->len = r->cap = 0;
    }
    if (r->too_big) {
      // a body without a length that runs past the limit: read it away, within reason
      r->discarded += n;
      return r->discarded > 4 * max + ((size_t)1 << 20) ? MHD_NO : MHD_YES;
    }
    if (r->len + n + 1 > r->cap) {
      size_t cap = r->cap ? r->cap : 4096;
      while (cap < r->len + n + 1) cap *= 2;
      char* b = realloc(r->body, cap);
      if (!b) return MHD_NO;
      r->body = b;
      r->cap = cap;
    }
    memcpy(r->body + r->len, upload, n);
    r->len += n;
    r->body[r->len] = 0;
    return MHD_YES;
  }
  // the whole request is in
  if (r->too_big) {
    tv_server_error(&r->resp, 413, "body", "body: more than the server's limit of %zu bytes "
                    "(--max-body)", tv_server_config(h->s)->max_body);
    return send_answer(r);
  }
  prepare(r);
  if (r->heavy) {
    r->state = WORKING;
    MHD_suspend_connection(conn);
    if (tv_serve_pool_submit(h->pool, work, r) != 0) {
      tv_server_error(&r->resp, 503, NULL, "the server is out of memory");
      r->state = READY;
      MHD_resume_connection(conn);
    }
    return MHD_YES;
  }
  tv_server_handle(h->s, NULL, &r->req, &r->resp);
  return send_answer(r);
}

static void on_completed(void* cls, struct MHD_Connection* conn, void** con_cls,
                         enum MHD_RequestTerminationCode toe) {
  (void)conn;
  tvServeHttp* h = cls;
  Req* r = *con_cls;
  if (!r) return;
  *con_cls = NULL;
  double dt = tv_now() - r->t0;
  // a request cut before its answer counts as 408 (timed out) or as "other"
  int status = r->state == SENT ? r->status : toe == MHD_REQUEST_TERMINATED_TIMEOUT_REACHED ? 408 : 0;
  tv_server_record(h->s, r->route, status, dt);
  if (r->state == SENT) atomic_fetch_add(&h->answered, 1);
  if (h->cfg.log)
    fprintf(stderr, "serve: %s %s %d %.3f ms%s\n", r->method, r->path ? r->path : "?", status,
            dt * 1e3, toe == MHD_REQUEST_TERMINATED_COMPLETED_OK ? "" : " (cut)");
  req_free(r);
  pthread_mutex_lock(&h->mu);
  h->inflight--;
  pthread_cond_broadcast(&h->cv);
  pthread_mutex_unlock(&h->mu);
}

static void on_log(void* cls, const char* fmt, va_list ap) {
  (void)cls;
  char line[512];
  vsnprintf(line, sizeof line, fmt, ap);
  size_t n = strlen(line);
  while (n && (line[n - 1] == '\n' || line[n - 1] == '\r')) line[--n] = 0;
  fprintf(stderr, "serve: http: %s\n", line);
}

tvServeHttp* tv_serve_http_start(tvServer* s, const tvServeHttpConfig* cfg, int* port,
                                 tvError* err) {
  struct sockaddr_storage ss;
  socklen_t sl;
  if (parse_listen(cfg->listen, &ss, &sl, err) != TV_OK) return NULL;
  if (!addr_is_loopback(&ss) && !tv_server_config(s)->token) {
    tv_error_set(err, TV_ERR_INVALID, "--listen %s: not a loopback address; serving other machines "
                 "needs --token-file (every request must then carry the token)", cfg->listen);
    return NULL;
  }
  if (cfg->io_threads < 1 || cfg->io_threads > 64 || cfg->workers < 1 || cfg->workers > 256 ||
      cfg->timeout < 1) {
    tv_error_set(err, TV_ERR_INVALID, "io threads %d, workers %d, timeout %u s: expected 1 to 64, 1 to "
                 "256, >= 1", cfg->io_threads, cfg->workers, cfg->timeout);
    return NULL;
  }
  tvServeHttp* h = calloc(1, sizeof *h);
  if (!h) {
    tv_error_set(err, TV_ERR_NOMEM, "http: out of memory");
    return NULL;
  }
  h->s = s;
  h->cfg = *cfg;
  pthread_mutex_init(&h->mu, NULL);
  pthread_cond_init(&h->cv, NULL);
  atomic_init(&h->draining, 0);
  atomic_init(&h->answered, 0);
  h->pool = tv_serve_pool_create(cfg->workers, err);
  if (!h->pool) {
    free(h);
    return NULL;
  }
  unsigned flags = MHD_USE_INTERNAL_POLLING_THREAD | MHD_USE_AUTO | MHD_USE_ITC |
                   MHD_ALLOW_SUSPEND_RESUME | MHD_USE_ERROR_LOG;
  if (ss.ss_family == AF_INET6) flags |= MHD_USE_IPv6;
  unsigned pool = cfg->io_threads > 1 ? (unsigned)cfg->io_threads : 0;
  // the logger first, so that even option errors come through it
  h->d = MHD_start_daemon(flags, 0, NULL, NULL, on_request, h,
                          MHD_OPTION_EXTERNAL_LOGGER, on_log, NULL,
                          MHD_OPTION_SOCK_ADDR, (struct sockaddr*)&ss,
                          MHD_OPTION_CONNECTION_TIMEOUT, cfg->timeout,
                          MHD_OPTION_CONNECTION_LIMIT, cfg->max_connections,
                          MHD_OPTION_CONNECTION_MEMORY_LIMIT, (size_t)64 << 10,
                          MHD_OPTION_NOTIFY_COMPLETED, on_completed, h,
                          MHD_OPTION_LISTENING_ADDRESS_REUSE, 1u,
                          pool ? MHD_OPTION_THREAD_POOL_SIZE : MHD_OPTION_END, pool,
                          MHD_OPTION_END);
  if (!h->d) {
    tv_error_set(err, TV_ERR_IO, "--listen %s: cannot listen: %s", cfg->listen,
                 errno ? strerror(errno) : "libmicrohttpd refused the options");
    tv_serve_pool_destroy(h->pool);
    free(h);
    return NULL;
  }
  const union MHD_DaemonInfo* di = MHD_get_daemon_info(h->d, MHD_DAEMON_INFO_BIND_PORT);
  if (port) *port = di ? (int)di->port : 0;
  return h;
}

uint64_t tv_serve_http_stop(tvServeHttp* h, double drain_s) {
  if (!h) return 0;
  atomic_store(&h->draining, 1);
  // no new connections; the listening socket is ours to close
  MHD_socket fd = MHD_quiesce_daemon(h->d);
  if (fd != MHD_INVALID_SOCKET) close(fd);
  double until = tv_now() + drain_s;
  pthread_mutex_lock(&h->mu);
  while (h->inflight > 0 && tv_now() < until) {
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    ts.tv_nsec += 50 * 1000000L;
    if (ts.tv_nsec >= 1000000000L) {
      ts.tv_sec++;
      ts.tv_nsec -= 1000000000L;
    }
    pthread_cond_timedwait(&h->cv, &h->mu, &ts);
  }
  pthread_mutex_unlock(&h->mu);
  // heavy requests still running finish and resume their connections before the stop
  tv_serve_pool_destroy(h->pool);
  MHD_stop_daemon(h->d);
  uint64_t n = atomic_load(&h->answered);
  pthread_mutex_destroy(&h->mu);
  pthread_cond_destroy(&h->cv);
  free(h);
  return n;
}
