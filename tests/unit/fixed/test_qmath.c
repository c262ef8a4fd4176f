/*
 * test_qmath.c - the fixed-point core against independent references: the integer helpers
 * against 128-bit integer arithmetic and libm's double functions (the error bounds stated in
 * sins_qmath.h) and the 3x3 solve against the double solution. The whole core (defaults,
 * configuration, against the double core): test_q_core.c.
 */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "sins.h"
#include "sins_q.h"
#include "sins_qmath.h"
#include "test_q_util.h"

__extension__ typedef __int128 i128; /* the exact reference (host tests only) */
__extension__ typedef unsigned __int128 u128;


static uint64_t rng_state = 0x9e3779b97f4a7c15u;
static uint64_t rnd64(void) /* xorshift64*: reproducible, independent of libc's rand */
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * 0x2545f4914f6cdd1dULL;
}
static double urand(double lo, double hi) { return lo + (hi - lo) * (double)(rnd64() >> 11) * 0x1p-53; }
static int64_t srand_bits(unsigned bits) /* uniform in (-2^bits, 2^bits) */
{
    const int64_t m = (int64_t)(rnd64() >> (64u - bits));
    return (rnd64() & 1u) ? m : -m;
}


/* Exact reference: round(a b / 2^sh), ties away from zero, in 128-bit integers. */
static i128 ref_mul(int64_t a, int32_t b, unsigned sh)
{
    const i128 p = (i128)a * b;
    const i128 h = (i128)1 << (sh - 1u);
    return (p >= 0) ? (p + h) >> sh : -((-p + h) >> sh);
}

static void test_mul64_is_exactly_rounded(void **state)
{
    (void)state;
    for (int n = 0; n < 200000; ++n) {
        const int64_t a = srand_bits(1u + (unsigned)(rnd64() % 61u));
        const int32_t b = (int32_t)srand_bits(31u);
        const unsigned sh = 1u + (unsigned)(rnd64() % 62u);
        const i128 r = ref_mul(a, b, sh);
        if (r > INT64_MAX || r < -INT64_MAX) {
            continue; /* outside the helper's contract */
        }
        if ((i128)q_mul64(a, b, sh) != r) {
            fail_msg("q_mul64(%lld, %d, %u) = %lld, exact %lld", (long long)a, b, sh,
                     (long long)q_mul64(a, b, sh), (long long)r);
        }
    }
    assert_int_equal(q_rshr(3, 1), 2);   /* 1.5 -> 2 */
    assert_int_equal(q_rshr(-3, 1), -2); /* -1.5 -> -2: symmetric, no bias */
    assert_int_equal(q_rshr(INT64_MIN + 1, 62), -2);
}

static void test_accumulator_carries_every_bit(void **state)
{
    (void)state;
    /* The sum of 100000 products a b 2^-sh equals the accumulator's v + rem 2^-32 exactly. */
    for (unsigned sh = 1u; sh <= 32u; sh += 7u) {
        sins_qacc_t acc = {0, 0u};
        i128 exact = 0; /* in units of 2^-32 of the accumulator's LSB */
        for (int n = 0; n < 100000; ++n) {
            const int64_t a = srand_bits(20u); /* the sum stays inside int64 for sh = 1 */
            const int32_t b = (int32_t)srand_bits(24u);
            q_acc_add(&acc, a, b, sh);
            exact += ((i128)a * b) * ((i128)1 << (32u - sh));
        }
        const i128 got = (i128)acc.v * ((i128)1 << 32) + acc.rem;
        assert_true(got == exact);
    }
    /* Rounding each increment instead drifts: here by 1e4 LSB over 1e5 steps of 0.4 LSB... */
    sins_qacc_t acc = {0, 0u};
    int64_t rounded = 0;
    for (int n = 0; n < 100000; ++n) {
        q_acc_add(&acc, 2, 1, 3); /* 0.25 LSB each */
        rounded += q_rshr(2, 3);  /* rounds to 0 each time */
    }
    assert_int_equal(acc.v, 25000); /* ...while the accumulator has all of it */
    assert_int_equal(rounded, 0);
}

static void test_div_rounds_to_nearest(void **state)
{
    (void)state;
    for (int n = 0; n < 100000; ++n) {
        const int64_t num = srand_bits(62u), den = 1 + (int64_t)(rnd64() >> (1u + rnd64() % 60u));
        const long double r = roundl((long double)num / (long double)den);
        const int64_t got = q_div(num, den);
        assert_true(fabsl((long double)got - r) <= 1.0L); /* long double: 64-bit mantissa */
        const i128 rem = (i128)num - (i128)got * den; /* |rem| <= den / 2 */
        assert_true(2 * (rem < 0 ? -rem : rem) <= (i128)den);
    }
    assert_int_equal(q_div(7, 2), 4);
    assert_int_equal(q_div(-7, 2), -4);
    assert_int_equal(q_div(5, 0), 0);
}

static void test_sincos_within_bound(void **state)
{
    (void)state;
    double worst = 0.0, worst_norm = 0.0;
    for (int n = 0; n <= 400000; ++n) {
        const double x = -7.99 + 15.98 * n / 400000.0;
        const int32_t xq = q28(x);
        int32_t s, c;
        q_sincos(xq, &s, &c);
        const double xr = qd(xq, SINS_Q_ANGLE_FRAC); /* the angle the core was given */
        worst = fmax(worst, fmax(fabs(qd(s, 30) - sin(xr)), fabs(qd(c, 30) - cos(xr))));
        worst_norm = fmax(worst_norm, fabs(qd(s, 30) * qd(s, 30) + qd(c, 30) * qd(c, 30) - 1.0));
    }
    print_message("q_sincos: max error %.3g, max |s^2 + c^2 - 1| %.3g\n", worst, worst_norm);
    ASSERT_LE(worst, 4e-9);
    ASSERT_LE(worst_norm, 8e-9);
    int32_t s, c;
    q_sincos(0, &s, &c);
    assert_int_equal(s, 0);
    assert_int_equal(c, Q_ONE30);
}

static void test_atan2_within_bound(void **state)
{
    (void)state;
    double worst = 0.0, worst_hyp = 0.0;
    for (int n = 0; n < 200000; ++n) {
        const unsigned bits = 1u + (unsigned)(rnd64() % 62u);
        const int64_t y = srand_bits(bits), x = srand_bits(bits);
        if (x == 0 && y == 0) {
            continue;
        }
        uint64_t hyp = 0u;
        const double got = qd(q_atan2(y, x, &hyp), SINS_Q_ANGLE_FRAC);
        double err = fabs(got - atan2((double)y, (double)x));
        err = fmin(err, fabs(err - 2.0 * PI)); /* +-pi are the same direction */
        worst = fmax(worst, err);
        const double h = hypot((double)x, (double)y);
        if (h > 1e9) { /* below that the integer result's own rounding (0.5 / h) dominates */
            worst_hyp = fmax(worst_hyp, fabs((double)hyp - h) / h);
        }
    }
    print_message("q_atan2: max error %.3g rad, hypot relative error %.3g\n", worst, worst_hyp);
    ASSERT_LE(worst, 3e-8);
    ASSERT_LE(worst_hyp, 3e-8);
    assert_int_equal(q_atan2(0, 0, NULL), 0);
    assert_int_equal(q_atan2(0, 5, NULL), 0);
    ASSERT_LE(fabs(qd(q_atan2(1, 0, NULL), SINS_Q_ANGLE_FRAC) - PI / 2), 3e-8);
    ASSERT_LE(fabs(qd(q_atan2(-1, 0, NULL), SINS_Q_ANGLE_FRAC) + PI / 2), 3e-8);
    ASSERT_LE(fabs(fabs(qd(q_atan2(0, -3, NULL), SINS_Q_ANGLE_FRAC)) - PI), 3e-8);
    ASSERT_LE(fabs(qd(q_atan2(INT64_MAX, -INT64_MAX, NULL), SINS_Q_ANGLE_FRAC) - 0.75 * PI), 3e-8);
    ASSERT_LE(fabs(qd(q_atan2(INT64_MIN, INT64_MIN, NULL), SINS_Q_ANGLE_FRAC) + 0.75 * PI), 3e-8);
}

static void test_rsqrt_within_bound(void **state)
{
    (void)state;
    double worst = 0.0;
    for (int n = 0; n <= 100000; ++n) {
        const int32_t t = (int32_t)(0.3 * Q_ONE30 + (double)n / 100000.0 * (INT32_MAX - 0.3 * Q_ONE30));
        int sat = 0;
        const double y = qd(q_rsqrt(t, &sat), 30);
        worst = fmax(worst, fabs(y * sqrt(qd(t, 30)) - 1.0));
        assert_int_equal(sat, 0);
    }
    print_message("q_rsqrt: max relative error %.3g\n", worst);
    ASSERT_LE(worst, 4e-9);
    int sat = 0;
    (void)q_rsqrt(Q_ONE30 / 10, &sat); /* below the range: clamped and flagged */
    assert_int_equal(sat, 1);
}

static void test_isqrt_is_floor(void **state)
{
    (void)state;
    const uint64_t edge[] = {0u, 1u, 2u, 3u, 4u, 15u, 16u, UINT64_MAX, UINT64_MAX - 1u,
                             (uint64_t)UINT32_MAX * UINT32_MAX};
    for (int n = 0; n < 200010; ++n) {
        const uint64_t x = (n < 10) ? edge[n] : rnd64() >> (rnd64() % 64u);
        const uint64_t r = q_isqrt(x);
        assert_true((u128)r * r <= x);
        assert_true((u128)(r + 1u) * (r + 1u) > x);
    }
}

static void test_solve3_against_double(void **state)
{
    (void)state;
    double worst = 0.0, worst_det = 0.0;
    for (int n = 0; n < 20000; ++n) {
        int32_t A[3][3], r[3], x[3] = {0, 0, 0};
        double Ad[3][3], rd[3];
        for (int i = 0; i < 3; ++i) {
            for (int j = 0; j < 3; ++j) {
                Ad[i][j] = (i == j ? 1.0 : 0.0) + urand(-0.45, 0.45);
                A[i][j] = (int32_t)llround(ldexp(Ad[i][j], 30));
                Ad[i][j] = qd(A[i][j], 30);
            }
            r[i] = (int32_t)srand_bits(24u); /* x = r / det stays inside int32 */
            rd[i] = (double)r[i];
        }
        int sat = 0;
        const int32_t det = q_solve3((const int32_t (*)[3])A, r, 1 << 20, x, &sat);
        const double dd = Ad[0][0] * (Ad[1][1] * Ad[2][2] - Ad[1][2] * Ad[2][1])
                        - Ad[0][1] * (Ad[1][0] * Ad[2][2] - Ad[1][2] * Ad[2][0])
                        + Ad[0][2] * (Ad[1][0] * Ad[2][1] - Ad[1][1] * Ad[2][0]);
        if (fabs(dd) < 1.99) { /* the returned det is clamped to int32 (+-2) */
            worst_det = fmax(worst_det, fabs(qd(det, 30) - dd));
        }
        if (fabs(dd) < 0.05) {
            continue; /* ill-conditioned: the bound below is for det >= 0.05 */
        }
        for (int i = 0; i < 3; ++i) { /* residual of the double equations, in LSB of r */
            double res = -rd[i];
            for (int j = 0; j < 3; ++j) {
                res += Ad[i][j] * (double)x[j];
            }
            worst = fmax(worst, fabs(res));
        }
        assert_int_equal(sat, 0);
    }
    print_message("q_solve3: max residual %.3g LSB of r, det error %.3g\n", worst, worst_det);
    ASSERT_LE(worst, 3.0);
    ASSERT_LE(worst_det, 1e-8); /* three cofactors rounded to 2^-30, times |a| < 1.5 */
    /* singular: det below det_min, x untouched */
    const int32_t S[3][3] = {{Q_ONE30, 0, 0}, {Q_ONE30, 0, 0}, {0, 0, Q_ONE30}};
    const int32_t r[3] = {1, 2, 3};
    int32_t x[3] = {7, 7, 7};
    int sat = 0;
    assert_int_equal(q_solve3(S, r, 1 << 20, x, &sat), 0);
    assert_int_equal(x[0], 7);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_mul64_is_exactly_rounded),
        cmocka_unit_test(test_accumulator_carries_every_bit),
        cmocka_unit_test(test_div_rounds_to_nearest),
        cmocka_unit_test(test_sincos_within_bound),
        cmocka_unit_test(test_atan2_within_bound),
        cmocka_unit_test(test_rsqrt_within_bound),
        cmocka_unit_test(test_isqrt_is_floor),
        cmocka_unit_test(test_solve3_against_double),
    };
    return cmocka_run_group_tests_name("fixed point (sins_q)", tests, NULL, NULL);
}
