/* tire_wheel.c: analytic wheels and the accessors common to every wheel kind. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "tire_internal.h"

static tvWheel* wheel_new(tvWheelKind kind, tvError* err) {
  tvWheel* w = calloc(1, sizeof *w);
  if (!w)
    tv_error_set(err, TV_ERR_NOMEM, "wheel: out of memory");
  else
    w->kind = kind;
  return w;
}

tvWheel* tv_wheel_create_cylinder(double radius, double width, tvError* err) {
  if (!(radius > 0.0) || !isfinite(radius)) {
    tv_error_set(err, TV_ERR_INVALID, "cylinder: radius=%g, expected a positive finite length (m)",
                 radius);
    return NULL;
  }
  if (!(width > 0.0) || !isfinite(width)) {
    tv_error_set(err, TV_ERR_INVALID, "cylinder: width=%g, expected a positive finite length (m)",
                 width);
    return NULL;
  }
  tvWheel* w = wheel_new(TV_WHEEL_CYLINDER, err);
  if (!w) return NULL;
  w->radius = w->p0 = radius;
  w->width = w->p1 = width;
  w->halfw = 0.5 * width;
  snprintf(w->name, sizeof w->name, "cylinder");
  return w;
}

tvWheel* tv_wheel_create_torus(double outer, double tube, tvError* err) {
  if (!(outer > 0.0) || !isfinite(outer)) {
    tv_error_set(err, TV_ERR_INVALID, "torus: outer=%g, expected a positive finite length (m)",
                 outer);
    return NULL;
  }
  if (!(tube > 0.0) || !isfinite(tube) || tube > 0.5 * outer) {
    tv_error_set(err, TV_ERR_INVALID,
                 "torus: tube=%g, expected 0 < tube <= outer/2 = %g (m) so the hole stays open",
                 tube, 0.5 * outer);
    return NULL;
  }
  tvWheel* w = wheel_new(TV_WHEEL_TORUS, err);
  if (!w) return NULL;
  w->radius = w->p0 = outer;
  w->p1 = tube;
  w->width = 2.0 * tube;
  w->halfw = tube;
  snprintf(w->name, sizeof w->name, "torus");
  return w;
}

void tv_wheel_destroy(tvWheel* w) {
  if (!w) return;
  tv_embree_release(w->bvh);
  free(w->verts);
  free(w->tris);
  free(w->faces);
  free(w->face_prism);
  free(w->vert_phi);
  free(w->vert_rho);
  free(w->bin_start);
  free(w->bin_tris);
  free(w->wide_tris);
  free(w);
}

tvWheelKind tv_wheel_kind(const tvWheel* w) {
  return w->kind;
}

const char* tv_wheel_kind_name(tvWheelKind k) {
  switch (k) {
    case TV_WHEEL_CYLINDER:
      return "cylinder";
    case TV_WHEEL_TORUS:
      return "torus";
    case TV_WHEEL_MESH:
      return "mesh";
  }
  return "unknown";
}

double tv_wheel_radius(const tvWheel* w) {
  return w->radius;
}
double tv_wheel_width(const tvWheel* w) {
  return w->width;
}
double tv_wheel_half_width(const tvWheel* w) {
  return w->halfw;
}

double tv_wheel_reach_below(const tvWheel* w, double az) {
  double c = 1.0 - az * az, cg = sqrt(c > 0.0 ? c : 0.0); /* the cosine of the camber */
  if (w->kind == TV_WHEEL_TORUS) return (w->p0 - w->p1) * cg + w->p1;
  return w->radius * cg + w->halfw * fabs(az);
}

void tv_wheel_cylinder_params(const tvWheel* w, double* radius, double* width) {
  *radius = w->kind == TV_WHEEL_CYLINDER ? w->p0 : NAN;
  *width = w->kind == TV_WHEEL_CYLINDER ? w->p1 : NAN;
}

void tv_wheel_torus_params(const tvWheel* w, double* outer, double* tube) {
  *outer = w->kind == TV_WHEEL_TORUS ? w->p0 : NAN;
  *tube = w->kind == TV_WHEEL_TORUS ? w->p1 : NAN;
}
