/*
 * sins_qmath.h - integer arithmetic of the fixed-point core: rounded shifts and products,
 * saturation, the carrying accumulator, sine/cosine, atan2, square roots, the 3x3 solve.
 * Integer only; every loop has a constant bound. Error bounds are measured by
 * tests/unit/fixed/test_qmath.c against libm's double functions.
 */
#ifndef SINS_QMATH_H
#define SINS_QMATH_H

#include <stdint.h>

#include "sins_q.h"

#define Q_ONE30 (INT32_C(1) << 30)

/* x / 2^sh rounded to nearest, ties away from zero (no bias for symmetric data); 1 <= sh <= 62.
 * Written on the magnitude so that no negative value is shifted. */
static inline int64_t q_rshr(int64_t x, unsigned sh)
{
    const uint64_t half = UINT64_C(1) << (sh - 1u);
    if (x >= 0) {
        return (int64_t)(((uint64_t)x + half) >> sh);
    }
    return -(int64_t)(((uint64_t)0 - (uint64_t)x + half) >> sh);
}

/* Clamps to int32; *sat is set when it had to. */
static inline int32_t q_sat32(int64_t x, int *sat)
{
    if (x > INT32_MAX) {
        *sat = 1;
        return INT32_MAX;
    }
    if (x < -INT32_MAX) {
        *sat = 1;
        return -INT32_MAX;
    }
    return (int32_t)x;
}

/* (a b) / 2^sh rounded, for int32 operands: the product is exact in 64 bits. */
static inline int64_t q_mul(int32_t a, int32_t b, unsigned sh)
{
    return q_rshr((int64_t)a * b, sh);
}

/* (a b) / 2^sh rounded, a int64 (|a| < 2^62), b int32, 1 <= sh <= 62: the 96-bit product in
 * two 64-bit halves. The result must fit in int64 (the callers' formats see to it). */
int64_t q_mul64(int64_t a, int32_t b, unsigned sh);

/* acc += a b / 2^sh exactly for sh <= 32 (the bits below the accumulator's unit are carried in
 * acc->rem); for 32 < sh <= 62 the part below 2^-32 of a unit is dropped (< 2^-32 unit a call). */
void q_acc_add(sins_qacc_t *acc, int64_t a, int32_t b, unsigned sh);

/* round(n / d) for d > 0 (d = 0 gives 0: callers check first). */
int64_t q_div(int64_t n, int64_t d);

/* sin and cos of x (rad, SINS_Q_ANGLE_FRAC, any value) in SINS_Q_UNIT_FRAC. Reduced to
 * |r| <= pi/4 by quadrant, then Taylor to r^13: |error| <= 4e-9 (test_qmath). 40 multiplies. */
void q_sincos(int32_t x, int32_t *s, int32_t *c);

/* atan2(y, x) in SINS_Q_ANGLE_FRAC for any int64 pair with |x|, |y| < 2^61 (0 for 0, 0): CORDIC
 * vectoring, 30 iterations after scaling to 2^60: |error| <= 2e-8 rad (test_qmath). */
int32_t q_atan2(int64_t y, int64_t x);

/* floor(sqrt(x)) of a uint64: bitwise, 32 iterations. */
uint32_t q_isqrt(uint64_t x);

/* Solves A x = r, A in SINS_Q_UNIT_FRAC, r and x in the same format as each other, by the
 * adjugate with 64-bit minors. Returns det(A) in SINS_Q_UNIT_FRAC (clamped to +-2); x is set only when
 * |det| >= det_min (> 0), else x is untouched. *sat set if x had to be clamped. */
int32_t q_solve3(const int32_t A[3][3], const int32_t r[3], int32_t det_min, int32_t x[3],
                 int *sat);

#endif /* SINS_QMATH_H */
