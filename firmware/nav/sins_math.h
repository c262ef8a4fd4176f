/*
 * sins_math.h - small fixed-size linear algebra for the navigation core (no heap, no library).
 *
 * Vectors are sins_real_t[3]; quaternions are sins_real_t[4] as (w, x, y, z), Hamilton product.
 * sins_acc_t is a compensated accumulator (value = hi + lo, Knuth's TwoSum), used for the
 * quantities that are summed over the whole flight (attitude quaternion, velocity, position),
 * so that the float build does not lose them to rounding.
 */
#ifndef SINS_MATH_H
#define SINS_MATH_H

#include "sins_real.h"

/* 3x3 matrix, row-major; a struct so that const-correct passing is valid C11. */
typedef struct {
    sins_real_t m[3][3];
} sins_m3_t;

typedef struct {
    sins_real_t hi; /* leading part */
    sins_real_t lo; /* rounding error of hi, |lo| <= ulp(hi)/2 */
} sins_acc_t;

/* acc += x with the rounding error carried in lo. 7 flops, branch-free. */
static inline void sins_acc_add(sins_acc_t *acc, sins_real_t x)
{
    const sins_real_t y = x + acc->lo;          /* fold the carried error in first */
    const sins_real_t s = acc->hi + y;
    const sins_real_t bb = s - acc->hi;
    const sins_real_t err = (acc->hi - (s - bb)) + (y - bb);   /* TwoSum(hi, y) */
    acc->hi = s;
    acc->lo = err;
}

/* acc += x for an accumulator that is normally the larger term (the navigation state: the
 * step's increment is small against the velocity, position and quaternion it adds to): Dekker's
 * Fast2Sum, exact when |hi| >= |y| (or hi = 0), 4 flops. When |y| > |hi| (a component crossing
 * zero) its error term is approximate, still far below the value's own rounding. */
static inline void sins_acc_add_fast(sins_acc_t *acc, sins_real_t x)
{
    const sins_real_t y = x + acc->lo;
    const sins_real_t s = acc->hi + y;
    acc->lo = y - (s - acc->hi);
    acc->hi = s;
}

static inline void sins_acc_set(sins_acc_t *acc, sins_real_t x)
{
    acc->hi = x;
    acc->lo = SINS_R(0.0);
}

static inline void sins_v3_set(sins_real_t out[3], sins_real_t x, sins_real_t y, sins_real_t z)
{
    out[0] = x;
    out[1] = y;
    out[2] = z;
}

static inline void sins_v3_copy(sins_real_t out[3], const sins_real_t a[3])
{
    out[0] = a[0];
    out[1] = a[1];
    out[2] = a[2];
}

static inline sins_real_t sins_v3_dot(const sins_real_t a[3], const sins_real_t b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* out = a x b; out may not alias a or b. */
static inline void sins_v3_cross(sins_real_t out[3], const sins_real_t a[3], const sins_real_t b[3])
{
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

/* out = a + s * b (out may alias a). */
static inline void sins_v3_axpy(sins_real_t out[3], const sins_real_t a[3], sins_real_t s,
                                const sins_real_t b[3])
{
    out[0] = a[0] + s * b[0];
    out[1] = a[1] + s * b[1];
    out[2] = a[2] + s * b[2];
}

/* x - x is 0 for a finite x and NaN for an infinite or NaN one, and a sum with a NaN term is
 * NaN: one test for the three (SINS_ISFINITE's two per value cost 8 instructions each). */
static inline int sins_v3_isfinite(const sins_real_t a[3])
{
    return ((a[0] - a[0]) + (a[1] - a[1]) + (a[2] - a[2])) == SINS_R(0.0);
}

/* Hamilton product out = p (x) q; out may not alias p or q. 16 mul, 12 add. */
static inline void sins_quat_mul(sins_real_t out[4], const sins_real_t p[4], const sins_real_t q[4])
{
    out[0] = p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3];
    out[1] = p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2];
    out[2] = p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1];
    out[3] = p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0];
}

/*
 * Direction cosine matrix of a unit quaternion q_body2launch:
 * C[i][j] such that v_launch = C v_body (so C = M^T, M = M_launch2body).
 */
static inline void sins_quat_to_dcm(sins_m3_t *C, const sins_real_t q[4])
{
    const sins_real_t w = q[0], x = q[1], y = q[2], z = q[3];
    C->m[0][0] = SINS_R(1.0) - SINS_R(2.0) * (y * y + z * z);
    C->m[0][1] = SINS_R(2.0) * (x * y - w * z);
    C->m[0][2] = SINS_R(2.0) * (x * z + w * y);
    C->m[1][0] = SINS_R(2.0) * (x * y + w * z);
    C->m[1][1] = SINS_R(1.0) - SINS_R(2.0) * (x * x + z * z);
    C->m[1][2] = SINS_R(2.0) * (y * z - w * x);
    C->m[2][0] = SINS_R(2.0) * (x * z - w * y);
    C->m[2][1] = SINS_R(2.0) * (y * z + w * x);
    C->m[2][2] = SINS_R(1.0) - SINS_R(2.0) * (x * x + y * y);
}

/* out = C v (out may not alias v). */
static inline void sins_m3_mul_v3(sins_real_t out[3], const sins_m3_t *C, const sins_real_t v[3])
{
    out[0] = C->m[0][0] * v[0] + C->m[0][1] * v[1] + C->m[0][2] * v[2];
    out[1] = C->m[1][0] * v[0] + C->m[1][1] * v[1] + C->m[1][2] * v[2];
    out[2] = C->m[2][0] * v[0] + C->m[2][1] * v[1] + C->m[2][2] * v[2];
}

/* out = C^T v (out may not alias v). */
static inline void sins_m3t_mul_v3(sins_real_t out[3], const sins_m3_t *C, const sins_real_t v[3])
{
    out[0] = C->m[0][0] * v[0] + C->m[1][0] * v[1] + C->m[2][0] * v[2];
    out[1] = C->m[0][1] * v[0] + C->m[1][1] * v[1] + C->m[2][1] * v[2];
    out[2] = C->m[0][2] * v[0] + C->m[1][2] * v[1] + C->m[2][2] * v[2];
}

/*
 * atan2 in float, for the float build's SINS_ATAN2: octant reduction to |t| <= tan(pi/8), then a
 * degree-9 odd polynomial (fitted minimax-style by weighted least squares; approximation error
 * 3.5e-9 rad). Total error against the exact atan2 <= 3e-7 rad, tested on a grid of 10^6 points
 * (tests/unit/test_inversion.c). Non-finite arguments go to libm's atan2f. Cost: 2 divisions,
 * about 30 instructions on a Cortex-M4F (newlib's atan2f: about 100).
 */
float sins_atan2f(float y, float x);

/* sins_atan2f for finite arguments (the Euler angles of a finite DCM), inline: the same
 * operations, without the tests for NaN and infinities and the call. */
static inline float sins_atan2f_finite(float y, float x)
{
    const float ax = fabsf(x), ay = fabsf(y);
    const float pi = 3.14159265358979f;
    float r;
    if (ax == 0.0f && ay == 0.0f) {
        r = signbit(x) ? pi : 0.0f;
    } else {
        const int swap = ay > ax;
        const float a = swap ? ax / ay : ay / ax; /* 0 .. 1 */
        const float tan_pi_8 = 0.414213562f;
        const int shift = a > tan_pi_8;
        const float t = shift ? (a - 1.0f) / (a + 1.0f) : a; /* |t| <= tan(pi/8) */
        const float t2 = t * t;
        const float p = 0.9999999056f + t2 * (-0.3333220426f + t2 * (0.1996196854f +
                        t2 * (-0.1375483104f + t2 * 0.0773460184f)));
        r = t * p + (shift ? 0.785398163f : 0.0f);
        if (swap) {
            r = 1.570796327f - r;
        }
        if (signbit(x)) {
            r = pi - r;
        }
    }
    return signbit(y) ? -r : r;
}

/* SINS_ATAN2 for finite arguments: the float build's inline one, the double build's libm. */
#if defined(SINS_REAL_FLOAT) && SINS_REAL_FLOAT
#define SINS_ATAN2_FINITE sins_atan2f_finite
#else
#define SINS_ATAN2_FINITE atan2
#endif

/* Cephes' degree-7 sine and degree-8 cosine polynomials on |z| <= pi/4 (sins_sincosf). */
static inline void sins_sincosf_poly(float z, float *s, float *c)
{
    const float zz = z * z;
    *s = z + z * zz * (-1.6666654611e-1f + zz * (8.3321608736e-3f + zz * -1.9515295891e-4f));
    /* 1 - (zz/2 - zz^2 Q): one rounding at the order of 1 (the last step) */
    *c = 1.0f - (0.5f * zz - zz * zz * (4.166664568298827e-2f +
                 zz * (-1.388731625493765e-3f + zz * 2.443315711809948e-5f)));
}

/*
 * sine and cosine together in float, for the float build's SINS_SINCOS, SINS_SIN and SINS_COS:
 * reduction by pi/4 in three parts (Cody-Waite) for |x| <= 8192, beyond by the bits of 2/pi
 * (Payne-Hanek, 64 bits of them, integer arithmetic), then Cephes' degree-7/8 polynomials on
 * [-pi/4, pi/4]. Error against the exact values <= 1.2e-7 for every finite x (measured 7.7e-8,
 * tests/unit/test_nav.c); NaN for NaN and +-Inf. No libm (the MCU image links none of its
 * reduction: 3.5 kB and a 400-byte frame). Cost: about 30 instructions for the pair on a
 * Cortex-M4F (newlib's sinf + cosf: about 60 plus two calls).
 */
void sins_sincosf(float x, float *s, float *c);

/* exp in float without libm (the alignment's quantization term): Cody-Waite by ln 2 and
 * Cephes' polynomial; relative error <= 2e-7 on [-87, 88] (tests/unit/test_nav.c), 0 below
 * (no subnormals), +Inf above, NaN for NaN. */
float sins_expf(float x);

/* SINS_SIN, SINS_COS of the float build: one of sins_sincosf's pair. */
float sins_sinf(float x);
float sins_cosf(float x);

/* sins_sincosf with |x| < pi/4 (the instruments' angles) inline: the polynomials, bit for bit
 * sins_sincosf's octant 0 (its reduction leaves such an x as it is). */
static inline void sins_sincosf_inline(float x, float *s, float *c)
{
    if (fabsf(x) * 1.27323954473516f < 1.0f) { /* sins_sincosf's octant j = 0 (NaN: not) */
        sins_sincosf_poly(x, s, c);
    } else { /* through locals: the caller's s and c need no address (they stay in registers) */
        float ts, tc;
        sins_sincosf(x, &ts, &tc);
        *s = ts;
        *c = tc;
    }
}

/* SINS_SINCOS: the float build's own pair, the double build's libm. */
static inline void sins_sincos(sins_real_t x, sins_real_t *s, sins_real_t *c)
{
#if defined(SINS_REAL_FLOAT) && SINS_REAL_FLOAT
    sins_sincosf_inline(x, s, c);
#else
    *s = sin(x);
    *c = cos(x);
#endif
}
#define SINS_SINCOS(x, s, c) sins_sincos((x), (s), (c))

/*
 * Solve A x = b (3x3) by Cramer's rule. Returns the determinant; when |det| <= det_min the
 * system is treated as singular and x is left untouched.
 */
sins_real_t sins_solve3(const sins_m3_t *A, const sins_real_t b[3], sins_real_t det_min,
                        sins_real_t x[3]);

/*
 * The adjugate of A (adj[i]: row i of adj(A), so A^-1 = adj / det) and det(A) from the first
 * column's three cofactors: 9 cofactors, 21 flops. The one source of sins_inv3 and sins_solve3.
 */
static inline sins_real_t sins_adj3(const sins_m3_t *A, sins_real_t adj[3][3])
{
    const sins_real_t(*m)[3] = A->m;
    adj[0][0] = m[1][1] * m[2][2] - m[1][2] * m[2][1];
    adj[0][1] = m[0][2] * m[2][1] - m[0][1] * m[2][2];
    adj[0][2] = m[0][1] * m[1][2] - m[0][2] * m[1][1];
    adj[1][0] = m[1][2] * m[2][0] - m[1][0] * m[2][2];
    adj[1][1] = m[0][0] * m[2][2] - m[0][2] * m[2][0];
    adj[1][2] = m[0][2] * m[1][0] - m[0][0] * m[1][2];
    adj[2][0] = m[1][0] * m[2][1] - m[1][1] * m[2][0];
    adj[2][1] = m[0][1] * m[2][0] - m[0][0] * m[2][1];
    adj[2][2] = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    return m[0][0] * adj[0][0] + m[1][0] * adj[0][1] + m[2][0] * adj[0][2];
}

/*
 * Inverse of a 3x3 matrix through the adjugate, adj(A) / det(A) (sins_adj3), one division.
 * Returns 1, or 0 when |det| <= det_min (or det is NaN): the matrix is treated as singular and
 * Ainv is left untouched. Inline: its one caller (the gyro solve) keeps A and the inverse in
 * registers.
 */
static inline int sins_inv3(const sins_m3_t *A, sins_real_t det_min, sins_m3_t *Ainv)
{
    sins_real_t adj[3][3];
    const sins_real_t det = sins_adj3(A, adj);
    if (!(SINS_FABS(det) > det_min)) { /* also catches a NaN determinant */
        return 0;
    }
    const sins_real_t k = SINS_R(1.0) / det;
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            Ainv->m[i][j] = adj[i][j] * k;
        }
    }
    return 1;
}

#endif /* SINS_MATH_H */
