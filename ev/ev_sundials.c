/* ev_sundials.c: the one adapter between ev/ and SUNDIALS (CVODE for ODEs, IDA for the DAEs
 * of linear graphs). N_Vector, SUNContext and the solver memories never leave this file. */
#include <cvode/cvode.h>
#include <ida/ida.h>
#include <math.h>
#include <nvector/nvector_serial.h>
#include <stdlib.h>
#include <string.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <sunnonlinsol/sunnonlinsol_fixedpoint.h>

#include "ev_internal.h"

/* ---------------------------------------------------------------------------- CVODE */

/* Quadratures ride along as extra components of CVODE's state (plain CVODE has no separate
 * quadrature module, and linking CVODES beside another module's CVODE would clash). Their
 * absolute tolerance is huge, which leaves them out of the error test, and the Jacobian is
 * formed by differences over the real states only: nothing depends on a quadrature. */
struct tvEvOde {
  SUNContext ctx;
  void* mem;
  N_Vector y, ewt;
  SUNMatrix A;
  SUNLinearSolver LS;
  SUNNonlinearSolver NLS; /* fixed-point iteration, or NULL for CVODE's Newton */
  int n, nquad, nroots;
  tvEvRhsFn rhs, quad;
  tvEvRootFn roots;
  void* user;
  int* rootsfound;
  double* f1;    /* work column of the Jacobian (n + nquad) */
  long evals;    /* right-hand-side evaluations, the Jacobian's included */
  long steps;    /* steps before the last restart (a restart zeroes CVODE's count) */
  char msg[256]; /* last message from the solver */
};

static void ode_errh(int code, const char* module, const char* function, char* msg, void* data) {
  (void)code;
  (void)module;
  tvEvOde* o = data;
  snprintf(o->msg, sizeof o->msg, "%s: %s", function, msg);
}

static int eval_all(tvEvOde* o, double t, double* y, double* f) {
  o->evals++;
  int rc = o->rhs(t, y, f, o->user);
  if (rc == 0 && o->nquad && o->quad) rc = o->quad(t, y, f + o->n, o->user);
  return rc;
}

static int ode_rhs(realtype t, N_Vector y, N_Vector ydot, void* data) {
  tvEvOde* o = data;
  return eval_all(o, t, N_VGetArrayPointer(y), N_VGetArrayPointer(ydot));
}

static int ode_jac(realtype t, N_Vector y, N_Vector fy, SUNMatrix J, void* data, N_Vector t1,
                   N_Vector t2, N_Vector t3) {
  (void)t1;
  (void)t2;
  (void)t3;
  tvEvOde* o = data;
  int nt = o->n + o->nquad;
  double* yy = N_VGetArrayPointer(y);
  double* f0 = N_VGetArrayPointer(fy);
  CVodeGetErrWeights(o->mem, o->ewt);
  double* w = N_VGetArrayPointer(o->ewt);
  const double srur = 1.4901161193847656e-08; /* sqrt of the unit roundoff */
  SUNMatZero(J);
  for (int j = 0; j < o->n; j++) {
    double keep = yy[j];
    double inc = srur * fmax(fabs(keep), 1.0 / w[j]);
    yy[j] = keep + inc;
    int rc = eval_all(o, t, yy, o->f1);
    yy[j] = keep;
    if (rc) return rc;
    double* col = SUNDenseMatrix_Column(J, j);
    for (int i = 0; i < nt; i++) col[i] = (o->f1[i] - f0[i]) / inc;
  }
  return 0;
}

static int ode_root(realtype t, N_Vector y, realtype* g, void* data) {
  tvEvOde* o = data;
  return o->roots(t, N_VGetArrayPointer(y), g, o->user);
}

void tv_ev_ode_destroy(tvEvOde* o) {
  if (!o) return;
  if (o->mem) CVodeFree(&o->mem);
  if (o->LS) SUNLinSolFree(o->LS);
  if (o->A) SUNMatDestroy(o->A);
  if (o->NLS) SUNNonlinSolFree(o->NLS);
  if (o->y) N_VDestroy(o->y);
  if (o->ewt) N_VDestroy(o->ewt);
  if (o->ctx) SUNContext_Free(&o->ctx);
  free(o->rootsfound);
  free(o->f1);
  free(o);
}

tvEvOde* tv_ev_ode_create(int n, tvEvRhsFn rhs, void* user, const tvEvOdeOptions* opt, double t0,
                          const double* y0, tvError* err) {
  if (n < 1 || !rhs || !opt || !(opt->rtol > 0)) {
    tv_error_set(err, TV_ERR_INVALID, "ode: %d states, expected >= 1 and rtol > 0", n);
    return NULL;
  }
  tvEvOde* o = calloc(1, sizeof *o);
  if (!o) {
    tv_error_set(err, TV_ERR_NOMEM, "ode: out of memory");
    return NULL;
  }
  o->n = n;
  o->rhs = rhs;
  o->user = user;
  o->nquad = opt->nquad > 0 ? opt->nquad : 0;
  o->quad = opt->quad;
  o->nroots = opt->nroots > 0 && opt->roots ? opt->nroots : 0;
  o->roots = opt->roots;
  int nt = n + o->nquad;
  int ok = SUNContext_Create(NULL, &o->ctx) == 0;
  if (ok)
    ok = (o->y = N_VNew_Serial(nt, o->ctx)) && (o->ewt = N_VNew_Serial(nt, o->ctx)) &&
         (o->f1 = malloc((size_t)nt * sizeof(double)));
  if (ok) {
    double* yy = N_VGetArrayPointer(o->y);
    memcpy(yy, y0, (size_t)n * sizeof *y0);
    for (int k = n; k < nt; k++) yy[k] = 0.0;
    ok = (o->mem = CVodeCreate(opt->adams ? CV_ADAMS : CV_BDF, o->ctx)) != NULL;
  }
  if (ok) ok = CVodeSetErrHandlerFn(o->mem, ode_errh, o) == CV_SUCCESS;
  if (ok) ok = CVodeInit(o->mem, ode_rhs, t0, o->y) == CV_SUCCESS;
  if (ok) ok = CVodeSetUserData(o->mem, o) == CV_SUCCESS;
  if (ok) {
    N_Vector a = N_VNew_Serial(nt, o->ctx);
    ok = a != NULL;
    if (ok) {
      double* av = N_VGetArrayPointer(a);
      for (int k = 0; k < n; k++)
        av[k] = opt->atol ? opt->atol[k] : (opt->atol_scalar > 0 ? opt->atol_scalar : 1e-10);
      for (int k = n; k < nt; k++) av[k] = 1e30;
      ok = CVodeSVtolerances(o->mem, opt->rtol, a) == CV_SUCCESS;
      N_VDestroy(a);
    }
  }
  if (opt->adams && opt->fixed_point) {
    if (ok) ok = (o->NLS = SUNNonlinSol_FixedPoint(o->y, 0, o->ctx)) != NULL;
    if (ok) ok = CVodeSetNonlinearSolver(o->mem, o->NLS) == CV_SUCCESS;
  } else {
    if (ok) ok = (o->A = SUNDenseMatrix(nt, nt, o->ctx)) != NULL;
    if (ok) ok = (o->LS = SUNLinSol_Dense(o->y, o->A, o->ctx)) != NULL;
    if (ok) ok = CVodeSetLinearSolver(o->mem, o->LS, o->A) == CV_SUCCESS;
    if (ok) ok = CVodeSetJacFn(o->mem, ode_jac) == CV_SUCCESS;
  }
  if (ok)
    ok = CVodeSetMaxNumSteps(o->mem, opt->max_steps > 0 ? opt->max_steps : 50000) == CV_SUCCESS;
  if (ok && opt->max_step > 0) ok = CVodeSetMaxStep(o->mem, opt->max_step) == CV_SUCCESS;
  if (ok && o->nroots) {
    ok = CVodeRootInit(o->mem, o->nroots, ode_root) == CV_SUCCESS;
    if (ok) ok = (o->rootsfound = calloc((size_t)o->nroots, sizeof(int))) != NULL;
  }
  if (!ok) {
    tv_error_set(err, TV_ERR_NUMERIC, "ode: setting up CVODE failed%s%s", o->msg[0] ? ": " : "",
                 o->msg);
    tv_ev_ode_destroy(o);
    return NULL;
  }
  return o;
}

/* CVODE to tout in `task` mode, never past tstop when tstop lies ahead (a far one stands for
 * "none"): 0, 1 at a root (which: the roots that fired), or < 0 and err naming the time */
static int ode_run(tvEvOde* o, double tout, double tstop, int task, double* t, double* y, int* which,
                   tvError* err) {
  realtype tcur = 0.0;
  CVodeGetCurrentTime(o->mem, &tcur);
  CVodeSetStopTime(o->mem, tstop > tcur ? tstop : 1e300);
  realtype tret = tcur;
  int rc = CVode(o->mem, tout, o->y, &tret, task);
  *t = tret;
  memcpy(y, N_VGetArrayPointer(o->y), (size_t)o->n * sizeof *y);
  if (rc == CV_ROOT_RETURN) {
    if (which) {
      CVodeGetRootInfo(o->mem, o->rootsfound);
      *which = 0;
      for (int k = 0; k < o->nroots && k < 31; k++)
        if (o->rootsfound[k]) *which |= 1 << k;
    }
    return 1;
  }
  if (rc == CV_SUCCESS || rc == CV_TSTOP_RETURN) return 0;
  return tv_error_set(err, TV_ERR_NUMERIC, "CVODE failed at t = %.9g s (code %d): %s", (double)tret,
                      rc, o->msg[0] ? o->msg : "no message");
}

int tv_ev_ode_advance(tvEvOde* o, double tout, double tstop, double* t, double* y, int* which,
                      tvError* err) {
  return ode_run(o, tout, tstop, CV_NORMAL, t, y, which, err);
}

int tv_ev_ode_step(tvEvOde* o, double tstop, double* t, double* y, tvError* err) {
  return ode_run(o, tstop, tstop, CV_ONE_STEP, t, y, NULL, err);
}

int tv_ev_ode_restart_warm(tvEvOde* o, double t, const double* y, tvError* err) {
  realtype h = 0.0;
  CVodeGetLastStep(o->mem, &h);
  int rc = tv_ev_ode_restart(o, t, y, err);
  if (rc == TV_OK && h > 0) CVodeSetInitStep(o->mem, h);
  return rc;
}

int tv_ev_ode_restart(tvEvOde* o, double t, const double* y, tvError* err) {
  // the quadratures keep their sums: only the states are replaced
  long n = 0;
  CVodeGetNumSteps(o->mem, &n);
  o->steps += n;
  memcpy(N_VGetArrayPointer(o->y), y, (size_t)o->n * sizeof *y);
  if (CVodeReInit(o->mem, t, o->y) != CV_SUCCESS)
    return tv_error_set(err, TV_ERR_NUMERIC, "CVODE restart at t = %.9g s failed: %s", t, o->msg);
  return TV_OK;
}

void tv_ev_ode_quad(const tvEvOde* o, double* q) {
  if (o->nquad) memcpy(q, N_VGetArrayPointer(o->y) + o->n, (size_t)o->nquad * sizeof *q);
}

long tv_ev_ode_steps(const tvEvOde* o) {
  long n = 0;
  CVodeGetNumSteps(o->mem, &n);
  return o->steps + n;
}

long tv_ev_ode_rhs_evals(const tvEvOde* o) {
  return o->evals;
}

/* ------------------------------------------------------------------------------ IDA */

struct tvEvDae {
  SUNContext ctx;
  void* mem;
  N_Vector y, yp, id;
  SUNMatrix A;
  SUNLinearSolver LS;
  SUNNonlinearSolver NLS; /* fixed-point iteration, or NULL for CVODE's Newton */
  int n;
  tvEvResFn res;
  void* user;
  char msg[256];
};

static void dae_errh(int code, const char* module, const char* function, char* msg, void* data) {
  (void)code;
  (void)module;
  tvEvDae* d = data;
  snprintf(d->msg, sizeof d->msg, "%s: %s", function, msg);
}

static int dae_res(realtype t, N_Vector y, N_Vector yp, N_Vector r, void* data) {
  tvEvDae* d = data;
  return d->res(t, N_VGetArrayPointer(y), N_VGetArrayPointer(yp), N_VGetArrayPointer(r), d->user);
}

void tv_ev_dae_destroy(tvEvDae* d) {
  if (!d) return;
  if (d->mem) IDAFree(&d->mem);
  if (d->LS) SUNLinSolFree(d->LS);
  if (d->A) SUNMatDestroy(d->A);
  if (d->y) N_VDestroy(d->y);
  if (d->yp) N_VDestroy(d->yp);
  if (d->id) N_VDestroy(d->id);
  if (d->ctx) SUNContext_Free(&d->ctx);
  free(d);
}

tvEvDae* tv_ev_dae_create(int n, tvEvResFn res, void* user, double rtol, double atol,
                          const double* id, double t0, const double* y0, const double* yp0,
                          tvError* err) {
  tvEvDae* d = calloc(1, sizeof *d);
  if (!d) {
    tv_error_set(err, TV_ERR_NOMEM, "dae: out of memory");
    return NULL;
  }
  d->n = n;
  d->res = res;
  d->user = user;
  int ok = SUNContext_Create(NULL, &d->ctx) == 0;
  if (ok)
    ok = (d->y = N_VNew_Serial(n, d->ctx)) && (d->yp = N_VNew_Serial(n, d->ctx)) &&
         (d->id = N_VNew_Serial(n, d->ctx));
  if (ok) {
    memcpy(N_VGetArrayPointer(d->y), y0, (size_t)n * sizeof(double));
    memcpy(N_VGetArrayPointer(d->yp), yp0, (size_t)n * sizeof(double));
    memcpy(N_VGetArrayPointer(d->id), id, (size_t)n * sizeof(double));
    ok = (d->mem = IDACreate(d->ctx)) != NULL;
  }
  if (ok) ok = IDASetErrHandlerFn(d->mem, dae_errh, d) == IDA_SUCCESS;
  if (ok) ok = IDAInit(d->mem, dae_res, t0, d->y, d->yp) == IDA_SUCCESS;
  if (ok) ok = IDASetUserData(d->mem, d) == IDA_SUCCESS;
  if (ok) ok = IDASStolerances(d->mem, rtol, atol) == IDA_SUCCESS;
  if (ok) ok = IDASetId(d->mem, d->id) == IDA_SUCCESS;
  if (ok) ok = (d->A = SUNDenseMatrix(n, n, d->ctx)) != NULL;
  if (ok) ok = (d->LS = SUNLinSol_Dense(d->y, d->A, d->ctx)) != NULL;
  if (ok) ok = IDASetLinearSolver(d->mem, d->LS, d->A) == IDA_SUCCESS;
  if (ok) ok = IDASetMaxNumSteps(d->mem, 100000) == IDA_SUCCESS;
  if (!ok) {
    tv_error_set(err, TV_ERR_NUMERIC, "dae: setting up IDA failed%s%s", d->msg[0] ? ": " : "",
                 d->msg);
    tv_ev_dae_destroy(d);
    return NULL;
  }
  return d;
}

int tv_ev_dae_init(tvEvDae* d, double tout1, double* y, double* yp, tvError* err) {
  int rc = IDACalcIC(d->mem, IDA_YA_YDP_INIT, tout1);
  if (rc < 0)
    return tv_error_set(err, TV_ERR_NUMERIC,
                        "consistent initial values not found (IDACalcIC code %d): %s", rc,
                        d->msg[0] ? d->msg : "no message");
  IDAGetConsistentIC(d->mem, d->y, d->yp);
  memcpy(y, N_VGetArrayPointer(d->y), (size_t)d->n * sizeof *y);
  memcpy(yp, N_VGetArrayPointer(d->yp), (size_t)d->n * sizeof *yp);
  return TV_OK;
}

int tv_ev_dae_advance(tvEvDae* d, double tout, double* t, double* y, double* yp, tvError* err) {
  realtype tret = 0.0;
  int rc = IDASolve(d->mem, tout, &tret, d->y, d->yp, IDA_NORMAL);
  *t = tret;
  memcpy(y, N_VGetArrayPointer(d->y), (size_t)d->n * sizeof *y);
  memcpy(yp, N_VGetArrayPointer(d->yp), (size_t)d->n * sizeof *yp);
  if (rc < 0)
    return tv_error_set(err, TV_ERR_NUMERIC, "IDA failed at t = %.9g s (code %d): %s", (double)tret,
                        rc, d->msg[0] ? d->msg : "no message");
  return TV_OK;
}
