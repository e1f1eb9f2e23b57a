/* tire_reference.c: closed forms of the rigid wheel on Bekker soil, for tests and comparison:
 * the seed's eq. 3.17 and 3.18 (parabolic rim, soil loaded ahead of the bottom point only) and
 * Wong's compaction resistance; the Janosi-Hanamoto traction factor of eq. 3.5. */
#include <math.h>

#include "tire_internal.h"

double tv_ref_rigid_sinkage(const tvSoilParams* s, double W, double D, double b) {
  double n = s->n;
  return pow(3.0 * W / ((3.0 - n) * (s->kc + b * s->kphi) * sqrt(D)), 2.0 / (2.0 * n + 1.0));
}

double tv_ref_rigid_force(const tvSoilParams* s, double z, double D, double b) {
  double n = s->n;
  return (3.0 - n) / 3.0 * sqrt(D * z) * b * tv_soil_modulus(s, b) * pow(z, n);
}

double tv_ref_compaction_resistance(const tvSoilParams* s, double z, double b) {
  return b * tv_soil_modulus(s, b) * pow(z, s->n + 1.0) / (s->n + 1.0);
}

double tv_ref_janosi_factor(double slip, double L, double K) {
  if (!(L > 0) || !(K > 0)) return 0.0;
  double x = slip * L / K;
  // 1 - (1 - e^-x) / x, by its series where the difference would cancel
  if (fabs(x) < 1e-4) return x / 2.0 - x * x / 6.0;
  return 1.0 - (1.0 - exp(-x)) / x;
}
