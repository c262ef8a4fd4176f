/* test_q_invariants.c - properties of the fixed-point core that its accuracy tests cannot see:
 * the rounding of the sine/cosine series is unbiased (a truncating Horner step stays inside the
 * error bound of test_qmath.c but shifts every value by half an LSB), and the gyro Newton solve
 * converges quadratically (a Jacobian without its gimbal column still converges, linearly, to
 * the same rate within the tolerance: only the iteration count shows it). */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#include "sins_q.h"
#include "sins_qmath.h"

static double qd(int64_t v, int frac) { return ldexp((double)v, -frac); }
static int32_t q28(double x) { return (int32_t)llround(ldexp(x, SINS_Q_ANGLE_FRAC)); }

/* Mean signed error of q_sincos over 400001 angles in [0, pi/4] (the first octant: no
 * reduction, no symmetry to cancel a bias), in LSB of Q30. Measured on 7c53dfa: sin -0.032,
 * cos -0.246 LSB (a quarter-LSB bias of the cosine, within the 4e-9 bound of test_qmath.c);
 * a truncating Horner step moves them to +0.155 and +0.203. Bounds: sin 0.1 LSB (3x measured),
 * cos 0.3 LSB (1.2x: the bias is a property of the series' constants, deterministic). */
static void test_sincos_is_unbiased(void **state)
{
    (void)state;
    double sum_s = 0.0, sum_c = 0.0;
    const int n = 400000;
    for (int i = 0; i <= n; ++i) {
        const double x = 0.7853 * i / n;
        const int32_t xq = q28(x);
        int32_t s, c;
        q_sincos(xq, &s, &c);
        const double xr = qd(xq, SINS_Q_ANGLE_FRAC);
        sum_s += ldexp(qd(s, 30) - sin(xr), 30);
        sum_c += ldexp(qd(c, 30) - cos(xr), 30);
    }
    const double mean_s = sum_s / (n + 1), mean_c = sum_c / (n + 1);
    print_message("q_sincos mean error: sin %.3g LSB, cos %.3g LSB\n", mean_s, mean_c);
    assert_true(fabs(mean_s) <= 0.1);
    assert_true(fabs(mean_c) <= 0.3);
}

/* 2 s of a vehicle turning at up to 0.6 rad/s with 3 Hz content (dynamic model, 1 kHz): the
 * Newton solve from the last rate needs at most 2 iterations (measured on 7c53dfa: max 2, mean
 * 2.00); a Jacobian without its gimbal column (B/(H dt) = 0.17 of the diagonal) converges
 * linearly: 8 iterations, the bound. */
static void test_newton_converges_quadratically(void **state)
{
    (void)state;
    sins_q_config_t c;
    sins_q_config_default(&c);
    static sins_q_state_t st;
    assert_int_equal(sins_q_init(&st, &c), SINS_OK);
    uint32_t max_it = 0u, sum_it = 0u, n_sol = 0u;
    for (uint32_t k = 0; k < 2000u; ++k) {
        const double t = k * 1e-3;
        sins_q_sample_t smp;
        memset(&smp, 0, sizeof smp);
        for (int j = 0; j < 3; ++j) {
            smp.beta_rad[j] = q28(0.05 * sin(2.0 * 3.14159265358979 * (1.0 + j) * t + j));
            smp.phi_rad[j] = q28((j == 1 ? -0.22 : 0.0) + 0.01 * cos(2.0 * 3.14159265358979 * 0.7 * t * (j + 1)));
        }
        sins_q_solution_t sol;
        if (sins_q_step(&st, &smp, &sol) == 1 && sol.k >= 2u) {
            max_it = sol.newton_iter > max_it ? sol.newton_iter : max_it;
            sum_it += sol.newton_iter;
            n_sol++;
        }
    }
    print_message("fixed Newton: max %u, mean %.2f iterations\n", max_it, (double)sum_it / n_sol);
    assert_true(n_sol > 1900u);
    assert_true(max_it <= 2u);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sincos_is_unbiased),
        cmocka_unit_test(test_newton_converges_quadratically),
    };
    return cmocka_run_group_tests_name("q_invariants", tests, NULL, NULL);
}
