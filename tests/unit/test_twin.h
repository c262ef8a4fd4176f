/*
 * test_twin.h - the tests that both cores pass alike, written once: the sample-window policy
 * (sins_policy.c) seen through a core's step. A core comes as a twin_core_t (test_util.h:
 * twin_real, the double/float core; fixed/test_q_util.h: twin_q, the fixed-point core); its
 * angles are given in double on the bus's 2^-18 rad grid, exact in every core.
 */
#ifndef TEST_TWIN_H
#define TEST_TWIN_H

#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#include "sins_types.h"

/* One core under test, and two states of it. */
typedef struct {
    void *a, *b;
    int (*init)(void *st, sins_model_t model); /* the core's test configuration, with model */
    /* One sample: x[0..2] beta, x[3..5] phi (rad); missing: a missing sample (angles unused). */
    int (*step)(void *st, const double x[6], int missing, void *out);
    int (*finish)(void *st, void *out);
    int (*set_count)(void *st, uint64_t n_in); /* the core's test hook */
    uint32_t (*samples_missing)(const void *st);
    size_t sol_size, k_off, status_off; /* the core's solution type: size, offsets of k, status */
    uint32_t missing_bit;              /* SINS_ST_SAMPLE_MISSING */
} twin_core_t;

typedef struct {
    unsigned char bytes[256];
} twin_sol_t;

static inline uint64_t twin_k(const twin_core_t *c, const twin_sol_t *s)
{
    uint64_t k;
    memcpy(&k, s->bytes + c->k_off, sizeof k);
    return k;
}

static inline uint32_t twin_status(const twin_core_t *c, const twin_sol_t *s)
{
    uint32_t st;
    memcpy(&st, s->bytes + c->status_off, sizeof st);
    return st;
}

/* Every byte of two solutions but k and the status equal (rate, force, attitude, velocity,
 * position, geodetic position, Newton iterations): written over zeroed ones, no padding noise. */
static inline int twin_same_but_k_status(const twin_core_t *c, const twin_sol_t *x,
                                         const twin_sol_t *y)
{
    twin_sol_t u = *x, v = *y;
    memset(u.bytes + c->k_off, 0, sizeof(uint64_t));
    memset(v.bytes + c->k_off, 0, sizeof(uint64_t));
    memset(u.bytes + c->status_off, 0, sizeof(uint32_t));
    memset(v.bytes + c->status_off, 0, sizeof(uint32_t));
    return memcmp(u.bytes, v.bytes, c->sol_size) == 0;
}

static inline int twin_step(const twin_core_t *c, void *st, const double x[6], int missing,
                            twin_sol_t *out)
{
    assert_true(c->sol_size <= sizeof out->bytes);
    memset(out, 0, sizeof *out);
    return c->step(st, x, missing, out->bytes);
}

/* Channel ch (0-2 beta, 3-5 phi) of a ramp or a sinusoid at sample n, on the bus's 2^-18 rad
 * grid (so 2 x1 - x0 is exact in float and in Q28 too). */
static inline double twin_moving_angle(int sine, int n, int ch)
{
    const double x = sine ? 0.1 * sin(0.05 * n + ch) + (ch == 3 ? -0.2268 : 0.0)
                          : -0.05 + 1e-4 * (ch + 1) * n + (ch == 3 ? -0.2268 : 0.0);
    return ldexp(nearbyint(ldexp(x, 18)), -18);
}

/* The documented policy (docs/equations.md "Bad samples"), written out here: the r-th sample
 * of a gap is extrapolated, x_n = 2 x_{n-1} - x_{n-2} from the samples (or extrapolations)
 * before it, for r <= 2, and held, x_n = x_{n-1}, after. A ramp and a sinusoid with gaps of
 * 1, 2, 3 and 6 samples, in every model: the run with the gap is, solution by solution and bit
 * for bit (rate, force, attitude, velocity, position), the run fed the policy's angles as good
 * samples, with SINS_ST_SAMPLE_MISSING added on exactly the solutions whose window holds a gap
 * sample; up to the first good sample after a held gap, which restarts the differences (and
 * then to the end for gaps of 1 and 2, which need no restart). On moving angles extrapolation
 * and hold differ: an extrapolation count one off (1 or 3) or a restart after 2 fails here.
 * Returns the number of solutions compared. */
static inline int twin_gap_on_moving_angles(const twin_core_t *c)
{
    enum { N = 100, G = 40 };
    const int gaps[] = {1, 2, 3, 6};
    const sins_model_t models[] = {SINS_MODEL_LINEAR, SINS_MODEL_STATIC, SINS_MODEL_DYNAMIC};
    int compared = 0;
    for (int sine = 0; sine < 2; ++sine) {
        for (unsigned gi = 0; gi < sizeof gaps / sizeof gaps[0]; ++gi) {
            for (unsigned mi = 0; mi < sizeof models / sizeof models[0]; ++mi) {
                const int L = gaps[gi];
                assert_int_equal(c->init(c->a, models[mi]), SINS_OK);
                assert_int_equal(c->init(c->b, models[mi]), SINS_OK);
                double xf[N][6];
                for (int n = 0; n < N; ++n) {
                    for (int ch = 0; ch < 6; ++ch) {
                        const int r = n - G + 1; /* position in the gap, 1-based */
                        xf[n][ch] = (r < 1 || r > L) ? twin_moving_angle(sine, n, ch)
                                  : (r <= 2) ? 2.0 * xf[n - 1][ch] - xf[n - 2][ch]
                                             : xf[n - 1][ch];
                    }
                }
                /* solutions up to `last` are computed before the first good sample after the
                 * gap comes in when it restarts the differences (a held gap) */
                const uint64_t last = (L > 2) ? (uint64_t)(G + L - 2) : (uint64_t)N;
                for (int n = 0; n < N; ++n) {
                    twin_sol_t og, of;
                    const int gap = (n >= G && n < G + L);
                    const int rg = twin_step(c, c->a, xf[n], gap, &og);
                    const int rf = twin_step(c, c->b, xf[n], 0, &of);
                    assert_int_equal(rg, rf);
                    if (rg != 1 || twin_k(c, &og) > last) {
                        continue;
                    }
                    const uint64_t k = twin_k(c, &og);
                    const int touched = (k + 1u >= G) && (k <= (uint64_t)(G + L));
                    assert_int_equal(twin_status(c, &og),
                                     twin_status(c, &of) | (touched ? c->missing_bit : 0u));
                    assert_true(twin_k(c, &of) == k);
                    assert_true(twin_same_but_k_status(c, &og, &of));
                    ++compared;
                }
                assert_int_equal(c->samples_missing(c->a), (uint32_t)L);
            }
        }
    }
    print_message("gaps on a ramp and a sinusoid: %d solutions equal to the policy's\n", compared);
    return compared;
}

/* The sample count through 2^32 (49.7 days at 1 kHz; issue 15, defect 7), reached by the
 * documented test hook: the run goes on as if every sample had been pushed. Every push returns
 * its solution (none lost, no re-priming), the indices run on contiguously through 2^32 - 1,
 * 2^32, 2^32 + 1 in 64 bits, and every solution (rate, force, attitude, velocity, position,
 * status) is bit for bit that of the same samples without the jump. Before, the 32-bit count
 * wrapped: two pushes returned no solution (re-priming) and the index restarted at 0. The hook
 * refuses what it cannot mean. */
static inline void twin_index_through_2_pow_32(const twin_core_t *c)
{
    enum { N = 60, JUMP_AT = 20 };
    const uint64_t jump_to = (UINT64_C(1) << 32) - 10u; /* the count after JUMP_AT pushes */
    const uint64_t shift = jump_to - JUMP_AT;
    assert_int_equal(c->init(c->a, SINS_MODEL_DYNAMIC), SINS_OK);
    assert_int_equal(c->init(c->b, SINS_MODEL_DYNAMIC), SINS_OK);
    uint64_t next = 0;
    int solutions = 0, crossed = 0;
    twin_sol_t oa, ob;
    for (int k = 0; k < N; ++k) {
        double x[6];
        for (int j = 0; j < 3; ++j) {
            x[j] = 0.02 * sin(5.0e-3 * k + j);
            x[3 + j] = 0.05 * cos(3.0e-3 * k + j) - (j == 0 ? 0.2268 : 0.0);
        }
        if (k == JUMP_AT) {
            assert_int_equal(c->set_count(c->b, jump_to), SINS_OK);
            next = jump_to - 1u;
        }
        const int ra = twin_step(c, c->a, x, 0, &oa), rb = twin_step(c, c->b, x, 0, &ob);
        assert_int_equal(ra, rb);
        if (rb != 1) {
            continue;
        }
        ++solutions;
        const uint64_t kb = twin_k(c, &ob);
        assert_true(kb == next);
        /* from the jump on, the last sample pushed before it is sample jump_to - 1 */
        assert_true(kb == twin_k(c, &oa) + (k >= JUMP_AT ? shift : 0u));
        crossed += (kb == (UINT64_C(1) << 32));
        ++next;
        assert_int_equal(twin_status(c, &ob), twin_status(c, &oa));
        assert_true(twin_same_but_k_status(c, &ob, &oa));
    }
    print_message("through 2^32: %d solutions of %d pushes, last index %llu\n", solutions, N,
                  (unsigned long long)(next - 1u));
    assert_int_equal(solutions, N - 1);
    assert_int_equal(crossed, 1);
    assert_int_equal(c->finish(c->b, ob.bytes), 1);
    assert_true(twin_k(c, &ob) == next);
    /* refusals: NULL, a count going back, before three samples, a lost head, after finish */
    const double z[6] = {0};
    assert_int_equal(c->set_count(NULL, 5u), SINS_E_ARG);
    assert_int_equal(c->set_count(c->b, UINT64_MAX), SINS_E_STATE); /* finished */
    assert_int_equal(c->init(c->b, SINS_MODEL_DYNAMIC), SINS_OK);
    assert_int_equal(twin_step(c, c->b, z, 0, &ob), 0);
    assert_int_equal(twin_step(c, c->b, z, 0, &ob), 1);
    assert_int_equal(c->set_count(c->b, 1000u), SINS_E_STATE); /* 2 pushed */
    assert_int_equal(twin_step(c, c->b, z, 0, &ob), 1);
    assert_int_equal(c->set_count(c->b, 2u), SINS_E_ARG);
    assert_int_equal(c->set_count(c->b, 3u), SINS_OK);
    assert_int_equal(c->init(c->b, SINS_MODEL_DYNAMIC), SINS_OK);
    for (int k = 0; k < 4; ++k) {
        (void)twin_step(c, c->b, z, 1, &ob);
    }
    assert_int_equal(c->set_count(c->b, 1000u), SINS_E_STATE); /* head lost */
}

#endif /* TEST_TWIN_H */
