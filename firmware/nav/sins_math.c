/* sins_math.c - the non-inline parts of sins_math.h. */
#include "sins_math.h"

#include <stdint.h>

/* Cramer's rule through the adjugate: x = adj(A) b / det(A); the nine cofactors once, det(A)
 * from the first column's three. 27 products, 3 divisions: about 60 flops. */
sins_real_t sins_solve3(const sins_m3_t *A, const sins_real_t b[3], sins_real_t det_min,
                        sins_real_t x[3])
{
    const sins_real_t(*m)[3] = A->m;
    const sins_real_t c00 = m[1][1] * m[2][2] - m[1][2] * m[2][1];
    const sins_real_t c10 = m[0][2] * m[2][1] - m[0][1] * m[2][2];
    const sins_real_t c20 = m[0][1] * m[1][2] - m[0][2] * m[1][1];
    const sins_real_t det = m[0][0] * c00 + m[1][0] * c10 + m[2][0] * c20;
    if (!(SINS_FABS(det) > det_min)) { /* also catches a NaN determinant */
        return det;
    }
    const sins_real_t c01 = m[1][2] * m[2][0] - m[1][0] * m[2][2];
    const sins_real_t c11 = m[0][0] * m[2][2] - m[0][2] * m[2][0];
    const sins_real_t c21 = m[0][2] * m[1][0] - m[0][0] * m[1][2];
    const sins_real_t c02 = m[1][0] * m[2][1] - m[1][1] * m[2][0];
    const sins_real_t c12 = m[0][1] * m[2][0] - m[0][0] * m[2][1];
    const sins_real_t c22 = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    x[0] = (c00 * b[0] + c10 * b[1] + c20 * b[2]) / det;
    x[1] = (c01 * b[0] + c11 * b[1] + c21 * b[2]) / det;
    x[2] = (c02 * b[0] + c12 * b[1] + c22 * b[2]) / det;
    return det;
}

float sins_atan2f(float y, float x)
{
    const float ax = fabsf(x), ay = fabsf(y);
    if (!(ax <= 3.4e38f) || !(ay <= 3.4e38f)) { /* NaN or infinite: the library's rules */
        return atan2f(y, x);
    }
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

void sins_sincosf(float x, float *s, float *c)
{
    const float ax = fabsf(x);
    if (!(ax <= 8192.0f)) { /* NaN, infinite or huge: the library's reduction */
        *s = sinf(x);
        *c = cosf(x);
        return;
    }
    int32_t j = (int32_t)(ax * 1.27323954473516f); /* octant of ax, 4/pi */
    j += j & 1;                                     /* even: z in [-pi/4, pi/4] */
    const float y = (float)j;
    /* ax - j pi/4 with pi/4 in three parts (the first two exact in float for j < 2^16) */
    const float z = ((ax - y * 0.78515625f) - y * 2.4187564849853515625e-4f) -
                    y * 3.77489497744594108e-8f;
    const float zz = z * z;
    const float ps = z + z * zz * (-1.6666654611e-1f + zz * (8.3321608736e-3f +
                                                              zz * -1.9515295891e-4f));
    const float pc = 1.0f - 0.5f * zz + zz * zz * (4.166664568298827e-2f +
                     zz * (-1.388731625493765e-3f + zz * 2.443315711809948e-5f));
    float sv, cv;
    switch ((j >> 1) & 3) { /* quadrant */
    case 0: sv = ps; cv = pc; break;
    case 1: sv = pc; cv = -ps; break;
    case 2: sv = -ps; cv = -pc; break;
    default: sv = -pc; cv = ps; break;
    }
    *s = signbit(x) ? -sv : sv;
    *c = cv;
}
