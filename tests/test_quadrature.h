/* test_quadrature.h: independent reference integrals for the engine tests: Gauss-Legendre
 * quadrature in the wheel's own polar coordinates, with no columns and no grid. */
#ifndef TV_TEST_QUADRATURE_H
#define TV_TEST_QUADRATURE_H

/* Metrics of the part of an upright wheel centred at the origin below the plane z = -(R - d),
 * R the outer radius: volume, centroid (x, y, z) and inertia about the centroid (row-major). */
typedef struct RefMetrics {
  double volume;
  double centroid[3];
  double inertia[9];
} RefMetrics;

void ref_cylinder(double R, double width, double depth, RefMetrics* out);
void ref_torus(double outer, double tube, double depth, RefMetrics* out);

/* closed forms of DESIGN.md */
double closed_cylinder_volume(double R, double width, double depth);
double closed_cylinder_centroid(double R, double depth); /* distance from the axle */
double closed_torus_volume(double outer, double tube, double depth);

#endif
