/* test_quadrature.c: reference integrals by Gauss-Legendre quadrature in polar coordinates
 * about the axle (rho, theta, y), theta measured from straight down. */
#include "test_quadrature.h"

#include <math.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define NG 48

/* Gauss-Legendre nodes and weights on [-1, 1] by Newton on the Legendre polynomial */
static void gauss(double* x, double* w) {
  for (int i = 0; i < NG; i++) {
    double z = cos(M_PI * (i + 0.75) / (NG + 0.5)), pp = 0;
    for (int it = 0; it < 100; it++) {
      double p1 = 1, p2 = 0;
      for (int j = 0; j < NG; j++) {
        double p3 = p2;
        p2 = p1;
        p1 = ((2 * j + 1) * z * p2 - j * p3) / (j + 1);
      }
      pp = NG * (z * p1 - p2) / (z * z - 1);
      double z1 = z;
      z = z1 - p1 / pp;
      if (fabs(z - z1) < 1e-15) break;
    }
    x[i] = z;
    w[i] = 2 / ((1 - z * z) * pp * pp);
  }
}

typedef struct Acc {
  double m0, m1[3], m2[9];
} Acc;

static void add_point(Acc* a, double wgt, double x, double y, double z) {
  double p[3] = {x, y, z};
  a->m0 += wgt;
  for (int i = 0; i < 3; i++) {
    a->m1[i] += wgt * p[i];
    for (int j = 0; j < 3; j++) a->m2[3 * i + j] += wgt * p[i] * p[j];
  }
}

static void finish(const Acc* a, RefMetrics* out) {
  out->volume = a->m0;
  double c[3];
  for (int i = 0; i < 3; i++) c[i] = a->m1[i] / a->m0;
  memcpy(out->centroid, c, sizeof c);
  double S[9], tr = 0;
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 3; j++) S[3 * i + j] = a->m2[3 * i + j] - a->m0 * c[i] * c[j];
  tr = S[0] + S[4] + S[8];
  for (int k = 0; k < 9; k++) out->inertia[k] = -S[k];
  for (int i = 0; i < 3; i++) out->inertia[4 * i] += tr;
}

/* integrate over theta in [-T, T] with T = acos(h0 / rho): the points of radius rho below
 * the plane z = -h0; the substitution theta = T sin(s) smooths the ends */
static void ring(Acc* a, const double* gx, const double* gw, double rho, double h0, double y,
                 double wy) {
  if (rho <= h0) return;
  double T = acos(h0 / rho);
  for (int k = 0; k < NG; k++) {
    double s = 0.5 * M_PI * gx[k]; /* s in [-pi/2, pi/2] */
    double th = T * sin(s), jac = T * cos(s) * 0.5 * M_PI;
    add_point(a, wy * rho * gw[k] * jac, rho * sin(th), y, -rho * cos(th));
  }
}

void ref_cylinder(double R, double width, double depth, RefMetrics* out) {
  double gx[NG], gw[NG];
  gauss(gx, gw);
  Acc a;
  memset(&a, 0, sizeof a);
  double h0 = R - depth;
  // rho in [h0, R] (smooth), y in [-b/2, b/2]
  for (int iy = 0; iy < NG; iy++) {
    double y = 0.5 * width * gx[iy], wy = 0.5 * width * gw[iy];
    for (int ir = 0; ir < NG; ir++) {
      // rho = h0 + (R - h0) u^2 removes the sqrt end at rho = h0
      double u = 0.5 * (gx[ir] + 1), rho = h0 + (R - h0) * u * u;
      double wr = 0.5 * gw[ir] * 2 * (R - h0) * u;
      ring(&a, gx, gw, rho, h0, y, wy * wr);
    }
  }
  finish(&a, out);
}

void ref_torus(double outer, double tube, double depth, RefMetrics* out) {
  double gx[NG], gw[NG];
  gauss(gx, gw);
  Acc a;
  memset(&a, 0, sizeof a);
  double Rm = outer - tube, h0 = outer - depth;
  // y where the tube reaches below the plane: Rm + sqrt(r^2 - y^2) > h0
  double ymax = sqrt(tube * tube - (h0 - Rm) * (h0 - Rm));
  for (int iy = 0; iy < NG; iy++) {
    double s = 0.5 * M_PI * gx[iy];
    double y = ymax * sin(s), wy = ymax * cos(s) * 0.5 * M_PI * gw[iy];
    double ro = Rm + sqrt(tube * tube - y * y);
    for (int ir = 0; ir < NG; ir++) {
      double u = 0.5 * (gx[ir] + 1), rho = h0 + (ro - h0) * u * u;
      double wr = 0.5 * gw[ir] * 2 * (ro - h0) * u;
      ring(&a, gx, gw, rho, h0, y, wy * wr);
    }
  }
  finish(&a, out);
}

double closed_cylinder_volume(double R, double b, double d) {
  double al = acos((R - d) / R);
  return b * (R * R * al - (R - d) * sqrt(2 * R * d - d * d));
}

double closed_cylinder_centroid(double R, double d) {
  double al = acos((R - d) / R);
  return 4 * R * pow(sin(al), 3) / (3 * (2 * al - sin(2 * al)));
}

/* DESIGN.md: V = integral of A_seg(R_m + sqrt(r^2 - y^2), R_o - d) dy, by Gauss-Legendre */
double closed_torus_volume(double Ro, double r, double d) {
  double gx[NG], gw[NG];
  gauss(gx, gw);
  double Rm = Ro - r, h = Ro - d;
  double ymax = sqrt(2 * r * d - d * d), v = 0;
  for (int k = 0; k < NG; k++) {
    double s = 0.5 * M_PI * gx[k];
    double y = ymax * sin(s), wy = ymax * cos(s) * 0.5 * M_PI * gw[k];
    double rho = Rm + sqrt(r * r - y * y);
    if (rho > h) v += wy * (rho * rho * acos(h / rho) - h * sqrt(rho * rho - h * h));
  }
  return v;
}
