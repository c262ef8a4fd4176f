/* test_invariants.c - properties of the float/double core that its accuracy tests cannot see.
 *
 * The quaternion's renormalisation: the attitude update q + q (x) dq keeps |q| to rounding, so a
 * run whose accuracy is checked never shows a missing renormalisation; here |q| is put off by
 * delta = 1e-3 and one navigation step must bring it to 1 - (3/2) delta^2, the first-order
 * correction q (1 + e), e = (1 - |q|^2) / 2: |q|' = (1 + d)(1 - d - d^2/2) = 1 - 3d^2/2 - d^3/2. */
#include "test_util.h"

static double qnorm(const sins_state_t *st)
{
    double n2 = 0.0;
    for (int i = 0; i < 4; ++i) {
        const double v = (double)st->q_body2launch[i].hi + (double)st->q_body2launch[i].lo;
        n2 += v * v;
    }
    return sqrt(n2);
}

static void test_quaternion_is_renormalised(void **state)
{
    (void)state;
    sins_config_t cfg;
    test_config_flat(&cfg);
    cfg.pitch_rad = SINS_R(0.3);
    cfg.roll_rad = SINS_R(-0.2);
    static sins_state_t st;
    assert_int_equal(sins_init(&st, &cfg), SINS_OK);
    sins_sample_t smp = {{0}, {0}, 0}; /* zero angles: no rotation, the update leaves q as is */
    sins_solution_t sol;
    for (int k = 0; k < 3; ++k) {
        (void)sins_step(&st, &smp, &sol); /* solutions k = 0, 1: the navigation update runs */
    }
    const double d = 1e-3;
    for (int i = 0; i < 4; ++i) {
        st.q_body2launch[i].hi *= (sins_real_t)(1.0 + d);
        st.q_body2launch[i].lo *= (sins_real_t)(1.0 + d);
    }
    ASSERT_NEAR(qnorm(&st), 1.0 + d, TOL(1e-15, 2e-7));
    assert_int_equal(sins_step(&st, &smp, &sol), 1);
    /* the analytic value of one first-order step; float: 2 ulp of the norm */
    ASSERT_NEAR(qnorm(&st), 1.0 - 1.5 * d * d - 0.5 * d * d * d, TOL(1e-15, 2.4e-7));
    assert_int_equal(sins_step(&st, &smp, &sol), 1);
    const double d2 = -(1.5 * d * d + 0.5 * d * d * d); /* the error after the first step */
    ASSERT_NEAR(qnorm(&st), 1.0 - 1.5 * d2 * d2 - 0.5 * d2 * d2 * d2, TOL(1e-15, 2.4e-7));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_quaternion_is_renormalised),
    };
    return cmocka_run_group_tests_name("invariants_" SINS_REAL_NAME, tests, NULL, NULL);
}
