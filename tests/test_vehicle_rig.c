/* test_vehicle_rig.c: the single-wheel rig on Bekker soil against the closed forms of DESIGN.md
 * and the soil's own balances (vehicle_rig.c, with tire_force.c and terrain_soil.c). */
#include <string.h>

#include "test_util.h"
#include "tv_vehicle.h"

static tvWheel* cyl;

static tvRigSpec spec_for(const char* soil, double slip, tvForceModel model) {
  tvRigSpec s = tv_rig_spec_default();
  tvError err;
  s.wheel = cyl;
  assert_int_equal(tv_soil_named(soil, &s.soil, &err), TV_OK);
  s.slip = slip;
  s.force.model = model;
  s.length = 0.3;
  return s;
}

static tvRigResult run(tvRigSpec* s, tvTerrain** bin) {
  tvRigResult r;
  tvError err;
  int rc = tv_rig_run(s, &r, bin, &err);
  if (rc != TV_OK) print_error("%s\n", err.msg);
  assert_int_equal(rc, TV_OK);
  return r;
}

/* rolling at zero slip, the case of the seed's eq. 3.18: 15.606 mm (15.55 on the true circle)
 * within 2 %, Wong's compaction resistance 18.786 N within 5 %; pressed in place: 10.04 mm */
static void closed_forms(void** state) {
  (void)state;
  tvRigSpec s = spec_for("dry_sand", 0.0, TV_FORCE_HYPERVOLUME);
  tvRigResult r = run(&s, NULL);
  print_message("rolling: sinkage %.3f mm, compaction %.3f N, drawbar pull %.3f N\n",
                1000 * r.sinkage, r.compaction, r.drawbar_pull);
  assert_rel(r.sinkage, 0.015606, 0.02);
  assert_rel(r.sinkage, 0.01555, 0.02);
  assert_rel(r.compaction, 18.786, 0.05);
  assert_rel(-r.drawbar_pull, r.compaction, 1e-6);
  s.is_static = 1;
  tvTerrain* bin = NULL;
  r = run(&s, &bin);
  print_message("pressed: sinkage %.3f mm\n", 1000 * r.sinkage);
  assert_rel(r.sinkage, 0.01004, 0.02);
  // lifted off, the rut keeps the plastic part: sinkage less the elastic k z^n / K_e
  const tvGrid* g = tv_terrain_grid(bin);
  int32_t i, j;
  // (the rig presses at x = 0: the cell's centre is 2.5 mm from the bottom point)
  assert_int_equal(tv_terrain_cell_of(bin, 0.001, 0.001, &i, &j), 0);
  double xc = g->x0 + (i + 0.5) * g->cell, R = 0.125;
  double depth = r.sinkage - (R - sqrt(R * R - xc * xc));
  double p = tv_soil_modulus(&s.soil, 0.16) * pow(depth, s.soil.n);
  double rut = -tv_terrain_heights_const(bin)[(size_t)j * (size_t)g->nx + (size_t)i];
  assert_abs(rut, depth - p / s.soil.Ke, 2e-7);
  tv_terrain_destroy(bin);
}

/* drawbar pull rises with slip and saturates towards A c + W tan(phi); braking pulls back;
 * a driven wheel digs in: 1.5 to 3.5 times the rolling sinkage at slip 0.6 */
static void slip_sweep(void** state) {
  (void)state;
  double slips[6] = {-0.3, 0.0, 0.2, 0.4, 0.6, 0.8};
  tvRigResult r[6];
  for (int k = 0; k < 6; k++) {
    tvRigSpec s = spec_for("dry_sand", slips[k], TV_FORCE_HYPERVOLUME);
    r[k] = run(&s, NULL);
    print_message("slip %+.1f: sinkage %.2f mm, drawbar pull %.2f N, torque %.3f N m\n", slips[k],
                  1000 * r[k].sinkage, r[k].drawbar_pull, r[k].torque);
  }
  assert_true(r[0].drawbar_pull < r[1].drawbar_pull && r[0].torque < 0);
  assert_true(r[1].drawbar_pull < 0 && r[1].drawbar_pull > -0.3 * 100);
  for (int k = 2; k < 6; k++) assert_true(r[k].drawbar_pull > r[k - 1].drawbar_pull);
  // the gain slows: saturation
  assert_true(r[5].drawbar_pull - r[4].drawbar_pull < r[3].drawbar_pull - r[2].drawbar_pull);
  double tmax = 100 * tan(28 * M_PI / 180) + 1040 * 0.16 * 0.2; /* A at most 0.16 x 0.2 m */
  assert_true(r[5].traction < tmax && r[5].traction > 0.6 * 100 * tan(28 * M_PI / 180));
  double ratio = r[4].sinkage / r[1].sinkage;
  assert_true(ratio >= 1.5 && ratio <= 3.5);
  for (int k = 2; k < 6; k++) assert_true(r[k].sinkage > r[k - 1].sinkage);
}

/* each pass over the rut sinks less than the one before: the rut's floor is compacted, but a
 * round wheel in a flat-floored rut must widen its patch, past the floor's yield pressure */
static void multipass(void** state) {
  (void)state;
  tvRigSpec s = spec_for("dry_sand", 0.0, TV_FORCE_HYPERVOLUME);
  s.passes = 3;
  tvRigResult r = run(&s, NULL);
  for (int p = 0; p < 3; p++)
    print_message("pass %d: sinkage %.3f mm, rut %.3f mm\n", p + 1, 1000 * r.pass[p].sinkage,
                  1000 * r.pass[p].rut_depth);
  double first = r.pass[0].sinkage, second = r.pass[1].sinkage - r.pass[0].rut_depth;
  double third = r.pass[2].sinkage - r.pass[1].rut_depth;
  assert_true(second > 0 && second < 0.5 * first);
  assert_true(third > 0 && third < second);
}

/* a radial-spring tyre in series: the same soil sinkage, the hub lower by W / k_T */
static void deformable_tyre(void** state) {
  (void)state;
  tvRigSpec s = spec_for("dry_sand", 0.0, TV_FORCE_HYPERVOLUME);
  tvRigResult rigid = run(&s, NULL);
  s.kT = 20000;
  tvRigResult soft = run(&s, NULL);
  assert_rel(soft.sinkage, rigid.sinkage, 1e-9);
  assert_rel(soft.hub_drop - rigid.hub_drop, 100.0 / 20000, 1e-9);
}

/* the work the wheel does on the soil equals what the soil dissipates (compaction plus shear),
 * 3 %, in both the closed-form and the distributed formulations */
static void energy_balance(void** state) {
  (void)state;
  tvForceModel models[2] = {TV_FORCE_HYPERVOLUME, TV_FORCE_DISTRIBUTED};
  double slips[2] = {0.0, 0.2};
  for (int m = 0; m < 2; m++)
    for (int k = 0; k < 2; k++) {
      tvRigSpec s = spec_for("dry_sand", slips[k], models[m]);
      tvRigResult r = run(&s, NULL);
      double out = r.power_plastic + r.power_shear;
      print_message("%s slip %.1f: in %.4f W, dissipated %.4f W (compaction %.4f, shear %.4f)\n",
                    tv_force_model_name(models[m]), slips[k], r.power_in, out, r.power_plastic,
                    r.power_shear);
      assert_rel(out, r.power_in, 0.03);
    }
}

/* with bulldozing, the soil taken from under the wheel is what was compacted plus what lies on
 * the rims: checked on the terrain's own heights, 1 % */
static void volume_balance(void** state) {
  (void)state;
  tvRigSpec s = spec_for("dry_sand", 0.3, TV_FORCE_HYPERVOLUME);
  s.bulldozing = 1;
  tvTerrain* bin = NULL;
  tvRigResult r = run(&s, &bin);
  const tvGrid* g = tv_terrain_grid(bin);
  const float* h = tv_terrain_heights_const(bin);
  double dv = 0;
  for (size_t k = 0; k < (size_t)g->nx * (size_t)g->ny; k++) dv += h[k] * g->cell * g->cell;
  print_message("removed %.4e, compacted %.4e, deposited %.4e, terrain change %.4e m^3\n",
                r.soil.removed, r.soil.compacted, r.soil.deposited, dv);
  assert_true(r.soil.deposited > 0.2 * r.soil.removed);
  assert_abs(-dv, r.soil.compacted, 0.01 * r.soil.removed);
  assert_rel(r.soil.removed, r.soil.compacted + r.soil.deposited, 1e-9);
  tv_terrain_destroy(bin);
}

static void bad_input(void** state) {
  (void)state;
  tvRigSpec s = spec_for("dry_sand", 0.0, TV_FORCE_HYPERVOLUME);
  tvRigResult r;
  tvError err;
  s.load = 1e6;
  assert_int_equal(tv_rig_run(&s, &r, NULL, &err), TV_ERR_NUMERIC);
  print_message("%s\n", err.msg);
  assert_non_null(strstr(err.msg, "buried"));
  s = spec_for("dry_sand", 1.5, TV_FORCE_HYPERVOLUME);
  assert_int_equal(tv_rig_run(&s, &r, NULL, &err), TV_ERR_INVALID);
  assert_non_null(strstr(err.msg, "slip"));
  s = spec_for("dry_sand", 0.0, TV_FORCE_HYPERVOLUME);
  s.soil.kphi = -5;
  assert_int_equal(tv_rig_run(&s, &r, NULL, &err), TV_ERR_INVALID);
  assert_non_null(strstr(err.msg, "kphi"));
}

static int setup_wheel(void** state) {
  (void)state;
  tvError err;
  cyl = tv_wheel_create_cylinder(0.125, 0.16, &err);
  return cyl ? 0 : -1;
}

static int teardown_wheel(void** state) {
  (void)state;
  tv_wheel_destroy(cyl);
  return 0;
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(closed_forms),    cmocka_unit_test(slip_sweep),
      cmocka_unit_test(multipass),       cmocka_unit_test(deformable_tyre),
      cmocka_unit_test(energy_balance),  cmocka_unit_test(volume_balance),
      cmocka_unit_test(bad_input),
  };
  return cmocka_run_group_tests(tests, setup_wheel, teardown_wheel);
}
