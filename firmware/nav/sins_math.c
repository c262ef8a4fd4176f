/* sins_math.c - the non-inline parts of sins_math.h. */
#include "sins_math.h"

#include <stdint.h>
#include <string.h>

/* Cramer's rule through the adjugate (sins_adj3): x = adj(A) b / det(A). 27 products, 3
 * divisions: about 60 flops. */
sins_real_t sins_solve3(const sins_m3_t *A, const sins_real_t b[3], sins_real_t det_min,
                        sins_real_t x[3])
{
    sins_real_t adj[3][3];
    const sins_real_t det = sins_adj3(A, adj);
    if (!(SINS_FABS(det) > det_min)) { /* also catches a NaN determinant */
        return det;
    }
    for (int i = 0; i < 3; ++i) {
        x[i] = (adj[i][0] * b[0] + adj[i][1] * b[1] + adj[i][2] * b[2]) / det;
    }
    return det;
}

float sins_atan2f(float y, float x)
{
    float ax = fabsf(x), ay = fabsf(y);
    if (!(ax <= 3.4e38f) || !(ay <= 3.4e38f)) { /* NaN or infinite: C's atan2 (F.10.1.4) */
        if (ax != ax || ay != ay) {
            return x + y; /* NaN */
        }
        const int inf_x = !(ax <= 3.4e38f), inf_y = !(ay <= 3.4e38f);
        x = copysignf(inf_x ? 1.0f : 0.0f, x); /* both infinite: pi/4 per quadrant; one: 0, */
        y = copysignf(inf_y ? 1.0f : 0.0f, y); /* pi or pi/2 */
    }
    return sins_atan2f_finite(y, x);
}

/* 2/pi in binary: word i holds the fraction's bits 32 i + 1 .. 32 i + 32 (bit k weighs 2^-k). */
static const uint32_t pi_bits[6] = {0xA2F9836Eu, 0x4E441529u, 0xFC2757D1u,
                                        0xF534DDC0u, 0xDB629599u, 0x3C439041u};

/* Payne-Hanek reduction of a finite ax >= 8192: ax = m 2^e (m the 24-bit significand), and
 * ax 2/pi mod 4 = m F 2^-62 mod 4, F the 64 bits of 2/pi from bit s = e - 1 on (the bits
 * before s add multiples of 4; those after, less than m 2^-62 <= 2^-38 in all). Returns the
 * quadrant (0..3) and *z = ax - quadrant pi/2 in [-pi/4, pi/4] (absolute error < 1e-9).
 * No table of libm's size, no division, no double, a fixed frame. */
static uint32_t reduce_huge(float ax, float *z)
{
    uint32_t b;
    memcpy(&b, &ax, sizeof b);
    const int e = (int)((b >> 23) & 0xFFu) - 150; /* -10 .. 104 */
    const uint32_t m = (b & 0x7FFFFFu) | 0x800000u;
    const int s = e - 1;
    uint64_t F;
    if (s <= 0) { /* the bits before bit 1 are zero */
        F = (((uint64_t)pi_bits[0] << 32) | pi_bits[1]) >> (uint32_t)(1 - s);
    } else {
        const uint32_t w = (uint32_t)(s - 1) / 32u, o = (uint32_t)(s - 1) % 32u;
        F = ((uint64_t)pi_bits[w] << 32) | pi_bits[w + 1u];
        if (o != 0u) {
            F = (F << o) | (pi_bits[w + 2u] >> (32u - o));
        }
    }
    /* m F mod 2^64: quarter turns in units of 2^-62 */
    const uint64_t P = (((uint64_t)m * (uint32_t)(F >> 32)) << 32) + (uint64_t)m * (uint32_t)F;
    const uint32_t frac = (uint32_t)((P << 2) >> 32);   /* fraction of a quarter turn, 2^-32 */
    const uint32_t quadrant = ((uint32_t)(P >> 62) + (frac >> 31)) & 3u; /* nearest */
    /* |z| = |frac - 2^32 (beyond a half)| pi/2 in integers (one rounding, in the conversion):
     * a in units of 2^-32 quarter turns, pi/2 2^32 = 6746518852 = 2^32 + 2451551556 */
    const uint32_t a = (frac >= 0x80000000u) ? 0u - frac : frac; /* <= 2^31 */
    const uint64_t zq = (uint64_t)a + (((uint64_t)a * 2451551556u) >> 32); /* z 2^32 */
    const float az = (float)(uint32_t)zq * 2.3283064365386963e-10f; /* < 2^32; 2^-32 */
    *z = (frac >= 0x80000000u) ? -az : az;
    return quadrant;
}

void sins_sincosf(float x, float *s, float *c)
{
    const float ax = fabsf(x);
    float z;
    uint32_t quadrant;
    if (ax <= 8192.0f) {
        int32_t j = (int32_t)(ax * 1.27323954473516f); /* octant of ax, 4/pi */
        j += j & 1;                                     /* even: z in [-pi/4, pi/4] */
        const float y = (float)j;
        /* ax - j pi/4 with pi/4 in three parts (the first two exact in float for j < 2^16) */
        z = ((ax - y * 0.78515625f) - y * 2.4187564849853515625e-4f) -
            y * 3.77489497744594108e-8f;
        quadrant = (uint32_t)(j >> 1) & 3u;
    } else if (ax <= 3.4028235e38f) {
        quadrant = reduce_huge(ax, &z);
    } else { /* NaN or infinite: NaN, as C's sin and cos (F.10.1.6, F.10.1.5) */
        *s = x - x;
        *c = x - x;
        return;
    }
    float ps, pc;
    sins_sincosf_poly(z, &ps, &pc);
    float sv, cv;
    switch (quadrant) {
    case 0: sv = ps; cv = pc; break;
    case 1: sv = pc; cv = -ps; break;
    case 2: sv = -ps; cv = -pc; break;
    default: sv = -pc; cv = ps; break;
    }
    *s = signbit(x) ? -sv : sv;
    *c = cv;
}

float sins_sinf(float x)
{
    float s, c;
    sins_sincosf_inline(x, &s, &c);
    return s;
}

float sins_cosf(float x)
{
    float s, c;
    sins_sincosf_inline(x, &s, &c);
    return c;
}

float sins_expf(float x)
{
    if (!(x >= -87.0f)) { /* below FLT_MIN's exponent (and NaN): 0, or NaN */
        return (x != x) ? x : 0.0f;
    }
    if (x > 88.0f) {
        return 3.4028235e38f * 2.0f; /* +Inf */
    }
    /* x = k ln 2 + r, |r| <= ln 2 / 2 (ln 2 in two parts, Cody-Waite), exp(r) by Cephes' degree-7
     * polynomial, 2^k by the exponent bits */
    const float kf = (float)(int32_t)(x * 1.44269504088896341f + (x < 0.0f ? -0.5f : 0.5f));
    const float r = (x - kf * 0.693359375f) + kf * 2.12194440e-4f;
    const float rr = r * r;
    const float p = 1.0f + r + rr * (5.0000001201e-1f + r * (1.6666665459e-1f + r * (4.1665795894e-2f
                    + r * (8.3334519073e-3f + r * (1.3981999507e-3f + r * 1.9875691500e-4f)))));
    const int32_t k = (int32_t)kf; /* -126 .. 127 */
    const uint32_t b = (uint32_t)(k + 127) << 23;
    float two_k;
    memcpy(&two_k, &b, sizeof two_k);
    return p * two_k;
}
