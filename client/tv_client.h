/* tv_client.h: a small C client of `terravol serve` (over libcurl): raw JSON requests and a
 * typed call for contact batches and session commits.
 *
 * CONVENTIONS
 *   - One tvClient per thread (it keeps one connection open and reuses it); clients on
 *     different threads are independent. libcurl 7.84 or newer initialises itself safely from
 *     any thread; with older ones call curl_global_init once before starting threads.
 *   - Numbers go out with 17 significant digits and come back parsed exactly, so a result
 *     equals the server's double for double — and the library's (see README, "terravol serve").
 *   - Units, frames and result structs are the library's (tv_tire.h, tv_base.h): world frame
 *     poses and motions in, volume metrics and ISO-frame wrenches out.
 *   - Errors: functions return TV_OK or a negative tvStatus with err filled: TV_ERR_IO when
 *     no answer came (connection refused, timeout), TV_ERR_INVALID when the server answered
 *     with an error (its message, with the HTTP status and the field, is in err).
 */
#ifndef TV_CLIENT_H
#define TV_CLIENT_H

#include <stddef.h>

#include "tv_tire.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct tvClient tvClient;

/* A client of the server at base_url ("http://127.0.0.1:8470"); token (may be NULL) is sent as
 * "Authorization: Bearer <token>". */
tvClient* tv_client_create(const char* base_url, const char* token, tvError* err);
void tv_client_destroy(tvClient* c);

/* Give up on a request after this many seconds (default 60). */
void tv_client_set_timeout(tvClient* c, double seconds);

/* One request: method ("GET", "POST", "DELETE"), path ("/v1/health"), body (JSON text or
 * NULL). *status receives the HTTP status and *answer (may be NULL) the body, malloc'd and
 * NUL-terminated. TV_OK whenever an answer came, whatever its status. */
int tv_client_request(tvClient* c, const char* method, const char* path, const char* body,
                      long* status, char** answer, tvError* err);

/* POST body to path and copy the "id" of the object made (terrain, wheel, session, job) into
 * id (n bytes). An error status becomes TV_ERR_INVALID with the server's message. */
int tv_client_create_object(tvClient* c, const char* path, const char* body, char* id, size_t n,
                            tvError* err);

/* DELETE path; TV_OK on 200. */
int tv_client_delete(tvClient* c, const char* path, tvError* err);

/* One wheel state of a batch. */
typedef struct tvClientState {
  const char* wheel;     /* id of a wheel on the server */
  tvPose pose;           /* world; the quaternion must be unit (sent as given) */
  tvWheelMotion motion;  /* world velocity of the centre and angular velocity */
} tvClientState;

typedef struct tvClientBatch {
  const char* terrain;        /* a terrain id, or NULL when session is given */
  const char* session;        /* a session id, or NULL */
  const char* soil;           /* JSON text of the soil ("\"dry_sand\"", an object or an array);
                                 NULL: the server's default (dry_sand) or the session's */
  const tvForceParams* force; /* NULL: the library's defaults */
  double exponent;            /* hypervolume exponent; < 0: the soil's n */
  int n;
  const tvClientState* states;
} tvClientBatch;

typedef struct tvClientResult {
  tvVolumeMetrics metrics;
  tvWrench wrench;
  tvSoilBalance balance; /* commits only */
} tvClientResult;

/* POST /v1/contact: out[k] receives state k's metrics and wrench (b->n of them). */
int tv_client_contact(tvClient* c, const tvClientBatch* b, tvClientResult* out, tvError* err);

/* POST /v1/sessions/{session}/commit: apply one accepted step of length dt (s) for the
 * states of b (b->session names the session); out[k] receives what each wheel saw before the
 * step and its soil balance. *step (may be NULL) receives the session's step count after. */
int tv_client_commit(tvClient* c, const tvClientBatch* b, double dt, int bulldozing,
                     tvClientResult* out, long* step, tvError* err);

/* Read the "results" of a contact or commit answer (JSON text, e.g. from tv_client_request)
 * into out (n of them); for requests written by hand, with euler poses or spin. */
int tv_client_parse_results(const char* answer, int n, tvClientResult* out, tvError* err);

#ifdef __cplusplus
}
#endif

#endif
