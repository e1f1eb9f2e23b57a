/* test_ev_aux.c: auxiliary loads (ev_aux.c): base, windows, periodic windows, next change. */
#include "test_util.h"
#include "tv_ev.h"

static void schedule(void** state) {
  (void)state;
  tvEvAuxParams a = {.base_W = 300, .n = 2};
  a.start_s[0] = 10, a.end_s[0] = 20, a.power_W[0] = 1000, a.period_s[0] = 0;
  a.start_s[1] = 5, a.end_s[1] = 6, a.power_W[1] = 50, a.period_s[1] = 4;
  tvError err;
  assert_int_equal(tv_ev_aux_validate(&a, "aux", &err), TV_OK);
  assert_abs(tv_ev_aux_power(&a, 0), 300, 0);
  assert_abs(tv_ev_aux_power(&a, 5.5), 350, 0);
  assert_abs(tv_ev_aux_power(&a, 9.5), 350, 0); /* second period: 9..10 */
  assert_abs(tv_ev_aux_power(&a, 10.5), 1300, 0);
  assert_abs(tv_ev_aux_power(&a, 13.2), 1350, 0); /* 13..14 */
  assert_abs(tv_ev_aux_power(&a, 27), 300, 0);    /* 27: (27 - 5) mod 4 = 2, off */
  assert_abs(tv_ev_aux_next_change(&a, 0), 5, 1e-12);
  assert_abs(tv_ev_aux_next_change(&a, 5.5), 6, 1e-12);
  assert_abs(tv_ev_aux_next_change(&a, 6.5), 9, 1e-12);
  assert_abs(tv_ev_aux_next_change(&a, 19.5), 20, 1e-12);
  a.end_s[0] = 5;
  assert_int_equal(tv_ev_aux_validate(&a, "aux", &err), TV_ERR_INVALID);
}

int main(void) {
  const struct CMUnitTest tests[] = {cmocka_unit_test(schedule)};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
