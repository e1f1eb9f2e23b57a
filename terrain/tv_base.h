/* tv_base.h: foundations shared by every terravol module.
 *
 * CONVENTIONS
 *   - SI units and radians everywhere; world frame z up.
 *   - Functions that can fail return a negative tvStatus (or NULL) and fill a caller's tvError
 *     with one line naming the file or field, the value and what was expected.
 *   - A NULL tvError* is allowed wherever one is taken: the message is then dropped.
 *   - Quaternions are (w, x, y, z), unit length, and rotate body-frame vectors into the world.
 *
 * The terrain library sits at the bottom of the module stack, so these helpers live in it.
 */
#ifndef TV_BASE_H
#define TV_BASE_H

#include <stddef.h>
#include <stdio.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define TV_PI 3.14159265358979323846

typedef enum tvStatus {
  TV_OK = 0,
  TV_ERR_INVALID = -1, /* a parameter out of its range, NaN, a wrong type */
  TV_ERR_IO = -2,      /* a file cannot be opened, read or written */
  TV_ERR_FORMAT = -3,  /* a file's content is not what its format says */
  TV_ERR_NOMEM = -4,   /* an allocation failed or would exceed the limit */
  TV_ERR_UNSUPPORTED = -5,
  TV_ERR_NUMERIC = -6, /* a solver did not converge or a state is not physical */
} tvStatus;

#define TV_ERROR_LEN 512

typedef struct tvError {
  int code;                /* a tvStatus */
  char msg[TV_ERROR_LEN];  /* one line, no trailing newline */
} tvError;

/* Name of a status code, e.g. "invalid argument". */
const char* tv_strerror(int code);

/* Fill err (which may be NULL) with a code and a printf-style message; returns code. */
int tv_error_set(tvError* err, int code, const char* fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* Clear an error to TV_OK and an empty message. */
void tv_error_clear(tvError* err);

/* ---- small vector and rotation helpers (double precision) ---- */

typedef struct tvPose {
  double pos[3];  /* origin of the body frame in the world, m */
  double quat[4]; /* (w, x, y, z): body-to-world rotation */
} tvPose;

/* A pose from a position and roll (about x), pitch (about y), yaw (about z), applied in the
 * order yaw, then pitch, then roll (z-y-x intrinsic, the vehicle-dynamics convention). */
tvPose tv_pose_from_euler(double x, double y, double z, double roll, double pitch, double yaw);

/* Quaternion product a*b (apply b first, then a). */
void tv_quat_mul(const double a[4], const double b[4], double out[4]);

/* Normalise a quaternion in place; returns 0, or TV_ERR_INVALID when it is zero or not finite. */
int tv_quat_normalize(double q[4]);

/* Rotation matrix (row-major 3x3) of a unit quaternion. */
void tv_quat_to_mat(const double q[4], double m[9]);

/* Quaternion from an axis (need not be unit) and an angle. */
void tv_quat_from_axis_angle(const double axis[3], double angle, double q[4]);

/* 1 when every value is finite. */
int tv_all_finite(const double* v, size_t n);

/* ---- deterministic random numbers (same sequence on every platform) ---- */

typedef struct tvRng {
  uint64_t s[4];
} tvRng;

void tv_rng_seed(tvRng* r, uint64_t seed);
uint64_t tv_rng_next(tvRng* r);
/* Uniform in [0, 1). */
double tv_rng_uniform(tvRng* r);
/* Standard normal (Box-Muller, no cached second value). */
double tv_rng_normal(tvRng* r);

/* A 64-bit mix of an integer key, for hash-based noise. */
uint64_t tv_hash64(uint64_t x);

/* ---- specs: "kind:key=value,key=value" (values may hold commas: origin=1,2) ---- */

#define TV_SPEC_MAX 16

typedef struct tvSpec {
  char kind[32];
  int n;
  char key[TV_SPEC_MAX][32];
  char val[TV_SPEC_MAX][512];
} tvSpec;

/* Split a spec; `what` names it in messages ("wheel", "terrain"). A text without ':' has an
 * empty kind and no fields. */
int tv_spec_split(const char* text, const char* what, tvSpec* s, tvError* err);
/* The value of a key, or NULL. */
const char* tv_spec_get(const tvSpec* s, const char* key);
/* Every key must be one of `known` (NULL-terminated). */
int tv_spec_check(const tvSpec* s, const char* what, const char* const* known, tvError* err);
/* A finite number field; absent: dflt, or an error when required. */
int tv_spec_num(const tvSpec* s, const char* what, const char* key, int required, double dflt,
                double* out, tvError* err);

/* ---- files ---- */

/* Open path.tmp.<pid> for writing; tv_file_commit renames it onto path (atomic on POSIX), and
 * tv_file_abort removes it. tmp must hold at least strlen(path) + 32 bytes. */
FILE* tv_file_begin(const char* path, char* tmp, size_t tmplen, tvError* err);
int tv_file_commit(FILE* fp, const char* tmp, const char* path, tvError* err);
void tv_file_abort(FILE* fp, const char* tmp);

/* Monotonic wall clock in seconds. */
double tv_now(void);

/* order[0..n) the indices 0..n-1 by cost, the largest first, ties in index order (for handing
 * out work costliest first, so that threads end together). */
void tv_order_by_cost(int n, const int64_t* cost, int* order);

/* Wait, yielding the processor, until another thread sets *flag nonzero (with an OpenMP
 * atomic write, sequentially consistent); returns that value. What the setter wrote before it
 * is then visible. */
int tv_wait_flag(const int* flag);

#ifdef __cplusplus
}
#endif

#endif
