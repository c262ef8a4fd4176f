/* test_q_util.h - what the fixed-point tests (test_qmath.c, test_q_core.c) share. */
#ifndef TEST_Q_UTIL_H
#define TEST_Q_UTIL_H

#include <math.h>
#include <stdint.h>

#include "sins_q.h"
#include "../test_twin.h"

#define PI 3.14159265358979323846

#define ASSERT_LE(a, b)                                                                        \
    do {                                                                                       \
        const double a_ = (double)(a), b_ = (double)(b);                                       \
        if (!(a_ <= b_)) {                                                                     \
            fail_msg("%s = %.6g > %s = %.6g", #a, a_, #b, b_);                                 \
        }                                                                                      \
    } while (0)

static inline double qd(int64_t v, int frac) { return ldexp((double)v, -frac); }
static inline long long llmax(long long a, long long b) { return (a > b) ? a : b; }
static inline int32_t q28(double x) { return (int32_t)llround(ldexp(x, SINS_Q_ANGLE_FRAC)); }

/* ---- The fixed-point core as a twin_core_t (test_twin.h): its default configuration ------- */

static inline int twin_q_step(void *st, const double x[6], int missing, void *out)
{
    sins_q_sample_t s = {{q28(x[0]), q28(x[1]), q28(x[2])}, {q28(x[3]), q28(x[4]), q28(x[5])},
                         missing};
    if (missing) {
        s.beta_rad[0] = INT32_MAX; /* never read */
    }
    return sins_q_step(st, &s, out);
}

static inline int twin_q_init(void *st, sins_model_t model)
{
    sins_q_config_t c;
    sins_q_config_default(&c);
    c.model = model;
    return sins_q_init(st, &c);
}

static inline int twin_q_finish(void *st, void *out) { return sins_q_finish(st, out); }

static inline int twin_q_set_count(void *st, uint64_t n)
{
    return sins_q_test_set_sample_count(st, n);
}

static inline uint32_t twin_q_missing(const void *st)
{
    const sins_q_state_t *q = st;
    return q->counters.samples_missing;
}

static inline twin_core_t twin_q(sins_q_state_t *a, sins_q_state_t *b)
{
    twin_core_t c = {0};
    c.a = a;
    c.b = b;
    c.init = twin_q_init;
    c.step = twin_q_step;
    c.finish = twin_q_finish;
    c.set_count = twin_q_set_count;
    c.samples_missing = twin_q_missing;
    c.sol_size = sizeof(sins_q_solution_t);
    c.k_off = offsetof(sins_q_solution_t, k);
    c.status_off = offsetof(sins_q_solution_t, status);
    c.missing_bit = SINS_ST_SAMPLE_MISSING;
    return c;
}

#endif /* TEST_Q_UTIL_H */
