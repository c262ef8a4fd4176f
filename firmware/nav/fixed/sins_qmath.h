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
 * two 64-bit halves (inline: the shifts are constants at every call). The result must fit in
 * int64 (the callers' formats see to it). About 12 instructions on a Cortex-M3. */
static inline int64_t q_mul64(int64_t a, int32_t b, unsigned sh)
{
    const uint64_t ua = (a >= 0) ? (uint64_t)a : (uint64_t)0 - (uint64_t)a;
    const uint64_t ub = (b >= 0) ? (uint64_t)b : (uint64_t)0 - (uint64_t)(int64_t)b;
    const uint64_t p_lo = (ua & 0xffffffffu) * ub; /* < 2^63 */
    const uint64_t H = (ua >> 32) * ub + (p_lo >> 32);
    const uint64_t L = p_lo & 0xffffffffu;
    uint64_t m;
    if (sh <= 32u) { /* round(M / 2^sh) = H 2^(32-sh) + (L + 2^(sh-1)) >> sh */
        m = ((sh == 32u) ? H : (H << (32u - sh))) + ((L + (UINT64_C(1) << (sh - 1u))) >> sh);
    } else { /* adding half = 2^(sh-33) units of 2^32 to H; the low 32 bits cannot carry past */
        m = (H + (UINT64_C(1) << (sh - 33u))) >> (sh - 32u);
    }
    return ((a < 0) != (b < 0)) ? -(int64_t)m : (int64_t)m;
}

/* acc += a b / 2^sh exactly for sh <= 32 (the bits below the accumulator's unit are carried in
 * acc->rem); for 32 < sh <= 62 the part below 2^-32 of a unit is dropped (< 2^-32 unit a call). */
void q_acc_add(sins_qacc_t *acc, int64_t a, int32_t b, unsigned sh);

/* round(n / d) for d > 0 (d = 0 gives 0: callers check first). */
int64_t q_div(int64_t n, int64_t d);

/* sin and cos of x (rad, SINS_Q_ANGLE_FRAC, any value) in SINS_Q_UNIT_FRAC. Reduced to
 * |r| <= pi/4 by quadrant (a multiply by 2/pi, no division), then Taylor to r^13:
 * |error| <= 4e-9 (test_qmath). 26 multiplies. */
void q_sincos(int32_t x, int32_t *s, int32_t *c);

/* atan2(y, x) in SINS_Q_ANGLE_FRAC for any int64 pair (0 for 0, 0): reduced to the first
 * octant, scaled to 2^29..2^30, CORDIC vectoring in 32-bit words, 30 iterations, no division:
 * |error| <= 3e-8 rad (test_qmath). If hyp is not NULL it gets sqrt(x^2 + y^2) in the units of
 * x and y (relative error <= 3e-8). */
int32_t q_atan2(int64_t y, int64_t x, uint64_t *hyp);

/* 1/sqrt(t) for t in Q30, 0.3 <= t < 2 (clamped to 0.3, *sat set), by 6 Newton steps from 1:
 * Q30, relative error <= 4e-9 (test_qmath). No division. */
int32_t q_rsqrt(int32_t t, int *sat);

/* floor(sqrt(x)) of a uint64: bitwise, 32 iterations. */
uint32_t q_isqrt(uint64_t x);

/* Solves A x = r, A in SINS_Q_UNIT_FRAC, r and x in the same format as each other, by the
 * adjugate with 64-bit minors. Returns det(A) in SINS_Q_UNIT_FRAC (clamped to +-2); x is set only when
 * |det| >= det_min (> 0), else x is untouched. *sat set if x had to be clamped. */
int32_t q_solve3(const int32_t A[3][3], const int32_t r[3], int32_t det_min, int32_t x[3],
                 int *sat);

/* ---- Wide helpers for the alignment's end computations (sins_q_align.c, issue 14) --------- */

/* round(a b / c) for c > 0 from the exact 128-bit product (four 32x32 products) and a bitwise
 * 128/64 long division (128 iterations); saturated to +-INT64_MAX (*sat set, if not NULL),
 * 0 for c <= 0 (*sat set). For the once-per-alignment arithmetic, not for a step. */
int64_t q_muldiv(int64_t a, int64_t b, int64_t c, int *sat);

/* round(a b / 2^sh), 0 <= sh <= 126, from the exact 128-bit product; saturated as q_muldiv. */
int64_t q_mul6464(int64_t a, int64_t b, unsigned sh, int *sat);

/* |v| of an int64 3-vector in its own units: the components scaled to below 2^31, the sum of
 * squares in 64 bits, q_isqrt (relative error <= 2^-30; exact below 2^31 per component). */
uint64_t q_norm3(const int64_t v[3]);

/* floor(sqrt(x 2^sh)) for even sh <= 62 without overflow: isqrt(x << sh) when that fits,
 * else isqrt(x) << sh/2 (then the low sh/2 bits are 0). */
uint64_t q_sqrt_shl(uint64_t x, unsigned sh);

/* exp(-x) in Q30 for x >= 0 in Q30 (0 beyond x = 22): Taylor to x^12 of exp(-x/32) in Q60,
 * squared five times; relative error <= 1e-8 (test_q_align). */
int32_t q_exp_neg(int64_t x);

#endif /* SINS_QMATH_H */
