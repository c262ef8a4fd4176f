/* test_q_util.h - what the fixed-point tests (test_qmath.c, test_q_core.c) share. */
#ifndef TEST_Q_UTIL_H
#define TEST_Q_UTIL_H

#include <math.h>
#include <stdint.h>

#include "sins_q.h"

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

#endif /* TEST_Q_UTIL_H */
