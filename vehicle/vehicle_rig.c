/* vehicle_rig.c: the single-wheel test rig: a carriage holds the forward speed, the drive holds
 * the slip ratio, the load hangs on the hub whose height is free; each step the hub height that
 * carries the load on the frozen soil is found, then that step's deformation is committed. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "tv_vehicle.h"

tvRigSpec tv_rig_spec_default(void) {
  tvRigSpec s;
  memset(&s, 0, sizeof s);
  s.force = tv_force_params_default();
  s.load = 100.0;
  s.speed = 0.1;
  s.length = 1.0;
  s.cell = 0.005;
  s.passes = 1;
  s.step = 0.1;
  s.threads = 1;
  return s;
}

typedef struct Rig {
  const tvRigSpec* spec;
  tvTerrain* t;
  tvSoilTable tab;
  tvContactScratch* cs;
  tvForceScratch* fs;
  tvContactOptions opt;
  double R;  /* wheel radius */
  double fT; /* tyre deflection under the load */
} Rig;

typedef struct Eval {
  tvPose pose;
  tvWheelMotion mo;
  tvVolumeMetrics m;
  tvWrench w;
  const tvContactColumn* cols;
  size_t ncols;
} Eval;

/* the wrench with the wheel's carcass centre at height zc */
static int evaluate(Rig* r, double x, double zc, double spin, double omega, Eval* e, tvError* err) {
  e->pose = tv_pose_from_euler(x, 0.0, zc, 0.0, spin, 0.0);
  memset(&e->mo, 0, sizeof e->mo);
  e->mo.vel[0] = r->spec->is_static ? 0.0 : r->spec->speed;
  e->mo.omega[1] = omega;
  int rc = tv_contact_query(r->t, r->spec->wheel, &e->pose, &r->opt, r->cs, &e->m, err);
  if (rc != TV_OK) return rc;
  e->cols = tv_contact_columns(r->cs, &e->ncols);
  return tv_wheel_wrench(r->t, &r->tab, r->spec->wheel, &e->pose, &e->mo, &e->m, e->cols, e->ncols,
                         &r->spec->force, r->fs, &e->w, err);
}

/* the carcass height that carries the load: Illinois regula falsi on F(z) - W, F falling in z */
static int equilibrium(Rig* r, double x, double spin, double omega, double zguess, Eval* e,
                       tvError* err) {
  double W = r->spec->load;
  double zhi = zguess + 0.2 * r->R, zlo = zguess;
  int rc = evaluate(r, x, zhi, spin, omega, e, err);
  if (rc) return rc;
  double ghi = e->w.force_world[2] - W;
  while (ghi > 0) {
    zhi += 0.2 * r->R;
    if ((rc = evaluate(r, x, zhi, spin, omega, e, err))) return rc;
    ghi = e->w.force_world[2] - W;
  }
  double glo;
  for (;;) {
    if ((rc = evaluate(r, x, zlo, spin, omega, e, err))) return rc;
    glo = e->w.force_world[2] - W;
    if (glo >= 0) break;
    // the rim buries when the axle nears the ground: the soil cannot carry the load
    if (zlo < 0.1 * r->R)
      return tv_error_set(err, TV_ERR_NUMERIC,
                          "rig: the soil carries only %.4g N of the %.4g N load with the wheel "
                          "sunk %.3f m (radius %.3f m): the rim would be buried",
                          e->w.force_world[2], W, r->R - zlo, r->R);
    zhi = zlo;
    ghi = glo;
    zlo -= 0.05 * r->R;
  }
  // zlo carries the load (g >= 0), zhi does not (g < 0)
  int side = 0;
  for (int it = 0; it < 100; it++) {
    double z = zhi - ghi * (zhi - zlo) / (ghi - glo);
    if (!(z > zlo && z < zhi)) z = 0.5 * (zlo + zhi);
    if ((rc = evaluate(r, x, z, spin, omega, e, err))) return rc;
    double gz = e->w.force_world[2] - W;
    if (fabs(gz) <= 1e-7 * W || zhi - zlo < 1e-10) return TV_OK;
    if (gz >= 0) {
      zlo = z;
      glo = gz;
      if (side == -1) ghi *= 0.5;
      side = -1;
    } else {
      zhi = z;
      ghi = gz;
      if (side == 1) glo *= 0.5;
      side = 1;
    }
  }
  return TV_OK;
}

/* mean of the last 40 % of n values spaced `stride` apart */
/* per step: sinkage, drawbar pull, torque, fz, compaction, traction, power in, plastic power,
 * shear power */
#define NH 9

/* the power the shear of a closed-form model dissipates: its tangential force against the
 * sliding of the tread at the centre of pressure */
static double closed_form_shear_power(const Eval* e) {
  double r[3] = {e->w.cop[0] - e->pose.pos[0], e->w.cop[1] - e->pose.pos[1],
                 e->w.cop[2] - e->pose.pos[2]};
  const double* w = e->mo.omega;
  double v[3] = {e->mo.vel[0] + w[1] * r[2] - w[2] * r[1], e->mo.vel[1] + w[2] * r[0] - w[0] * r[2],
                 e->mo.vel[2] + w[0] * r[1] - w[1] * r[0]};
  const double* x = e->w.frame;
  const double* y = e->w.frame + 3;
  double vx = v[0] * x[0] + v[1] * x[1] + v[2] * x[2], vy = v[0] * y[0] + v[1] * y[1] + v[2] * y[2];
  return -(e->w.traction * vx + e->w.lateral * vy);
}

static double mean_tail(const double* v, int n, int stride) {
  int a = n - (2 * n) / 5;
  if (a >= n) a = n - 1;
  if (a < 0) a = 0;
  double s = 0;
  for (int k = a; k < n; k++) s += v[(size_t)k * (size_t)stride];
  return n > a ? s / (n - a) : 0.0;
}

int tv_rig_run(const tvRigSpec* spec, tvRigResult* out, tvTerrain** bin, tvError* err) {
  memset(out, 0, sizeof *out);
  if (bin) *bin = NULL;
  if (!spec->wheel) return tv_error_set(err, TV_ERR_INVALID, "rig: no wheel");
  if (tv_soil_check(&spec->soil, err) != TV_OK) return err ? err->code : TV_ERR_INVALID;
  if (!(spec->load > 0) || !isfinite(spec->load))
    return tv_error_set(err, TV_ERR_INVALID, "rig: load=%g N, expected > 0", spec->load);
  if (!spec->is_static && (!(spec->speed > 0) || !isfinite(spec->speed)))
    return tv_error_set(err, TV_ERR_INVALID, "rig: speed=%g m/s, expected > 0", spec->speed);
  if (!(spec->slip >= -1 && spec->slip < 1))
    return tv_error_set(err, TV_ERR_INVALID, "rig: slip=%g, expected -1 <= slip < 1", spec->slip);
  if (!(spec->cell > 0) || !(spec->length > 0) || spec->passes < 1 || spec->passes > 8 ||
      !(spec->step > 0 && spec->step <= 1))
    return tv_error_set(err, TV_ERR_INVALID,
                        "rig: cell=%g m length=%g m passes=%d step=%g, expected positive cell and "
                        "length, 1 to 8 passes, 0 < step <= 1",
                        spec->cell, spec->length, spec->passes, spec->step);
  if (spec->kT < 0 || spec->cT < 0)
    return tv_error_set(err, TV_ERR_INVALID, "rig: kT=%g cT=%g, expected >= 0", spec->kT, spec->cT);
  double t0 = tv_now();
  Rig r;
  memset(&r, 0, sizeof r);
  r.spec = spec;
  r.R = tv_wheel_radius(spec->wheel);
  r.tab.count = 1;
  r.tab.soil[0] = spec->soil;
  r.fT = spec->kT > 0 ? spec->load / spec->kT : 0.0;
  // the bin: the travel, a wheel radius and a margin at either end, the wheel's width and a
  // margin for the rims on either side
  double travel = spec->is_static ? 0.0 : spec->length;
  double lx = travel + 2.0 * r.R + 0.2, ly = tv_wheel_width(spec->wheel) + 0.3;
  tvGrid g = {(int32_t)ceil(lx / spec->cell), (int32_t)ceil(ly / spec->cell), spec->cell, 0, 0};
  g.x0 = -(r.R + 0.1);
  g.y0 = -0.5 * g.ny * spec->cell;
  r.t = tv_terrain_make_flat(&g, 0.0, err);
  if (!r.t) return err ? err->code : TV_ERR_NOMEM;
  int rc = tv_soil_prepare(r.t, err);
  r.cs = tv_contact_scratch_create();
  r.fs = tv_force_scratch_create();
  r.opt = tv_contact_options_default();
  r.opt.want_columns = 1;
  r.opt.want_moments = 0; /* (the force laws read the columns, the volume and the depth) */
  r.opt.want_normal = 0;  /* (and the undisturbed surface's normal under the columns) */
  r.opt.threads = spec->threads;
  double R = spec->force.radius > 0 ? spec->force.radius : r.R;
  double v = spec->speed, s = spec->slip;
  double omega = spec->is_static ? 0.0 : s >= 0 ? v / (R * (1.0 - s)) : v * (1.0 + s) / R;
  double dx = spec->step * spec->cell, dt = spec->is_static ? 0.0 : dx / v;
  int nsteps = spec->is_static ? 1 : (int)ceil(travel / dx);
  double* hist = malloc(sizeof(double) * NH * (size_t)(nsteps + 1));
  if (!hist || rc != TV_OK) {
    free(hist);
    tv_contact_scratch_destroy(r.cs);
    tv_force_scratch_destroy(r.fs);
    tv_terrain_destroy(r.t);
    return rc != TV_OK ? rc : tv_error_set(err, TV_ERR_NOMEM, "rig: out of memory");
  }
  Eval e;
  double zc = r.R, spin = 0.0;
  out->slip = spec->is_static ? 0.0 : s;
  out->passes = spec->passes;
  for (int pass = 0; pass < spec->passes && rc == TV_OK; pass++) {
    spin = 0.0;
    zc = r.R; /* start each pass unloaded above the surface */
    int n = 0;
    double zprev = zc;
    for (int k = 0; k < nsteps && rc == TV_OK; k++) {
      double x = spec->is_static ? 0.5 * travel : k * dx;
      rc = equilibrium(&r, x, spin, omega, zc - 0.05 * r.R, &e, err);
      if (rc != TV_OK) break;
      zc = e.pose.pos[2];
      tvSoilBalance sb;
      memset(&sb, 0, sizeof sb);
      rc = tv_wheel_commit(r.t, &r.tab, spec->wheel, &e.pose, &e.mo, &e.m, e.cols, e.ncols,
                           &spec->force, dt, spec->bulldozing, r.fs, &sb, err);
      tv_soil_step_end(r.t);
      out->soil.removed += sb.removed;
      out->soil.compacted += sb.compacted;
      out->soil.deposited += sb.deposited;
      out->soil.transported += sb.transported;
      out->soil.plastic_work += sb.plastic_work;
      out->soil.shear_work += sb.shear_work;
      out->soil.columns += sb.columns;
      double torque = -e.w.moment[1], dp = e.w.force[0];
      // the power into the soil: the drive's torque and the carriage's pull, and the load as the
      // hub sinks (zero in a steady state, not while the wheel digs in)
      double pin = torque * omega - dp * (spec->is_static ? 0.0 : v) +
                   (dt > 0 && n > 0 ? spec->load * (zprev - zc) / dt : 0.0);
      zprev = zc;
      out->energy_in += pin * dt;
      double* hk = hist + NH * (size_t)n++;
      hk[0] = -(zc - r.R);
      hk[1] = dp;
      hk[2] = torque;
      hk[3] = e.w.force[2];
      hk[4] = e.w.compaction;
      hk[5] = e.w.traction;
      hk[6] = pin;
      hk[7] = dt > 0 ? sb.plastic_work / dt : 0.0;
      hk[8] = spec->force.model == TV_FORCE_DISTRIBUTED ? (dt > 0 ? sb.shear_work / dt : 0.0)
                                                        : closed_form_shear_power(&e);
      spin += omega * dt;
      out->steps++;
    }
    if (rc != TV_OK) break;
    // steady state: the means over the last 40 % of the pass
    double col[NH];
    for (int q = 0; q < NH; q++) col[q] = mean_tail(hist + q, n, NH);
    tvRigPass* p = &out->pass[pass];
    p->sinkage = col[0];
    p->drawbar_pull = col[1];
    p->torque = col[2];
    p->fz = col[3];
    p->compaction = col[4];
    p->traction = col[5];
    out->power_in = col[6];
    out->power_plastic = col[7];
    out->power_shear = col[8];
    // the rut left behind: heights along the centre line over the middle of the travel
    const float* h = tv_terrain_heights_const(r.t);
    double xa = spec->is_static ? -0.25 * r.R : 0.3 * travel,
           xb = spec->is_static ? 0.25 * r.R : 0.6 * travel;
    if (spec->is_static) {
      xa += 0.5 * travel;
      xb += 0.5 * travel;
    }
    int32_t jc = (int32_t)floor((0.0 - g.y0) / g.cell), cnt = 0;
    double sum = 0;
    for (int32_t i = 0; i < g.nx; i++) {
      double xi = g.x0 + (i + 0.5) * g.cell;
      if (xi < xa || xi > xb) continue;
      sum += -h[(size_t)jc * (size_t)g.nx + (size_t)i];
      cnt++;
    }
    p->rut_depth = cnt ? sum / cnt : 0.0;
  }
  free(hist);
  if (rc == TV_OK) {
    tvRigPass* last = &out->pass[spec->passes - 1];
    out->sinkage = last->sinkage;
    out->drawbar_pull = last->drawbar_pull;
    out->torque = last->torque;
    out->fz = last->fz;
    out->compaction = last->compaction;
    out->traction = last->traction;
    out->tyre_deflection = r.fT;
    out->hub_drop = out->sinkage + r.fT;
  }
  out->seconds = tv_now() - t0;
  tv_contact_scratch_destroy(r.cs);
  tv_force_scratch_destroy(r.fs);
  if (bin && rc == TV_OK)
    *bin = r.t;
  else
    tv_terrain_destroy(r.t);
  return rc;
}
