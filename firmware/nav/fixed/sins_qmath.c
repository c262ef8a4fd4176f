/* sins_qmath.c - see sins_qmath.h. Integer only. */
#include "sins_qmath.h"

#include <stddef.h>

/* |a| as a uint64 without overflow for INT64_MIN. */
static uint64_t q_abs64(int64_t a) { return (a >= 0) ? (uint64_t)a : (uint64_t)0 - (uint64_t)a; }

/* |a| |b| as H 2^32 + L (L < 2^32): the 96-bit product from two 64-bit ones. */
static void q_mag_mul(int64_t a, int32_t b, uint64_t *H, uint32_t *L)
{
    const uint64_t ua = q_abs64(a);
    const uint64_t ub = (b >= 0) ? (uint64_t)b : (uint64_t)0 - (uint64_t)(int64_t)b;
    const uint64_t p_lo = (ua & 0xffffffffu) * ub; /* < 2^63 */
    const uint64_t p_hi = (ua >> 32) * ub;         /* < 2^62 for |a| < 2^62 */
    *H = p_hi + (p_lo >> 32);
    *L = (uint32_t)(p_lo & 0xffffffffu);
}

void q_acc_add(sins_qacc_t *acc, int64_t a, int32_t b, unsigned sh)
{
    uint64_t H;
    uint32_t L;
    q_mag_mul(a, b, &H, &L);
    /* X = |a b| 2^(32 - sh) as Xh 2^32 + Xl, in units of 2^-32 of the accumulator's LSB */
    uint64_t Xh;
    uint32_t Xl;
    if (sh <= 32u) {
        const unsigned s = 32u - sh;
        const uint64_t Ls = (uint64_t)L << s; /* < 2^63 */
        Xh = ((s == 0u) ? H : (H << s)) + (Ls >> 32);
        Xl = (uint32_t)(Ls & 0xffffffffu);
    } else { /* floor(M / 2^t): the bits below 2^-32 LSB are dropped */
        const unsigned t = sh - 32u;
        Xh = H >> t;
        Xl = (uint32_t)(((H & ((UINT64_C(1) << t) - 1u)) << (32u - t)) + ((uint64_t)L >> t));
    }
    int64_t hi;
    uint32_t lo;
    if ((a < 0) == (b < 0) || (Xh == 0u && Xl == 0u)) {
        hi = (int64_t)Xh;
        lo = Xl;
    } else if (Xl == 0u) { /* -(Xh 2^32) */
        hi = -(int64_t)Xh;
        lo = 0u;
    } else { /* -(Xh 2^32 + Xl) = (-Xh - 1) 2^32 + (2^32 - Xl) */
        hi = -(int64_t)Xh - 1;
        lo = (uint32_t)(UINT64_C(0x100000000) - Xl);
    }
    const uint64_t sum = (uint64_t)acc->rem + lo;
    acc->v += hi + (int64_t)(sum >> 32);
    acc->rem = (uint32_t)(sum & 0xffffffffu);
}

int64_t q_div(int64_t n, int64_t d)
{
    if (d <= 0) {
        return 0;
    }
    const uint64_t un = q_abs64(n), ud = (uint64_t)d;
    const uint64_t m = (un / ud) + (((un % ud) >= ud - (un % ud)) ? 1u : 0u);
    return (n < 0) ? -(int64_t)m : (int64_t)m;
}

/* ---- sine and cosine ---------------------------------------------------------------------- */

#define Q_HALF_PI_Q58 INT64_C(452751216129820160) /* pi/2 * 2^58 */
#define Q_TWO_OVER_PI_Q30 INT64_C(683565276)       /* 2/pi * 2^30 */

/* 1 - r2 t / d, the Horner step of the Taylor series; r2, t in [0, 1] in Q30, d a constant. */
static int32_t q_horner(int32_t r2, int32_t t, int32_t d)
{
    const int64_t m = q_mul(r2, t, 30); /* >= 0 */
    return Q_ONE30 - (int32_t)((m + d / 2) / d);
}

void q_sincos(int32_t x, int32_t *s, int32_t *c)
{
    /* x = n pi/2 + r, |r| <= pi/4: n = round(x 2/pi), r at 2^-58 rad (x is exact there) */
    const int64_t n = q_rshr((int64_t)x * Q_TWO_OVER_PI_Q30, 58); /* |n| <= 6 for |x| < 8 rad */
    const int64_t x58 = (int64_t)x * (INT64_C(1) << 30);
    const int32_t r = (int32_t)q_rshr(x58 - n * Q_HALF_PI_Q58, 28); /* Q30 */
    const int32_t r2 = (int32_t)q_mul(r, r, 30);
    /* sin r = r (1 - r2/(2 3) (1 - r2/(4 5) (... (1 - r2/(12 13))))), cos alike: to r^13 */
    int32_t ts = Q_ONE30, tc = Q_ONE30;
    static const int32_t ds[6] = {156, 110, 72, 42, 20, 6};
    static const int32_t dc[6] = {132, 90, 56, 30, 12, 2};
    for (int i = 0; i < 6; ++i) {
        ts = q_horner(r2, ts, ds[i]);
        tc = q_horner(r2, tc, dc[i]);
    }
    const int32_t sr = (int32_t)q_mul(r, ts, 30), cr = tc;
    switch ((int)(((n % 4) + 4) % 4)) {
    case 0:
        *s = sr;
        *c = cr;
        break;
    case 1:
        *s = cr;
        *c = -sr;
        break;
    case 2:
        *s = -sr;
        *c = -cr;
        break;
    default:
        *s = -cr;
        *c = sr;
        break;
    }
}

/* ---- atan2: CORDIC vectoring in 32-bit words --------------------------------------------- */

#define Q_CORDIC_N 30
static const int32_t q_atan_tab[Q_CORDIC_N] = { /* atan(2^-i) * 2^31 */
    1686629713, 995675659, 526087673, 267050317, 134043374, 67087031, 33551702, 16776875,
    8388565, 4194299, 2097151, 1048576, 524288, 262144, 131072, 65536, 32768, 16384, 8192,
    4096, 2048, 1024, 512, 256, 128, 64, 32, 16, 8, 4};
#define Q_PI_Q31 INT64_C(6746518852)      /* pi * 2^31 */
#define Q_HALF_PI_Q31 INT64_C(3373259426) /* pi/2 * 2^31 */
#define Q_INV_K_Q32 UINT64_C(2608131496)  /* 1 / prod sqrt(1 + 2^-2i), 30 iterations */

/* floor(y / 2^i) without shifting a negative value */
static int32_t q_asr32(int32_t y, int i) { return (y >= 0) ? (y >> i) : ~((~y) >> i); }

/* Number of significant bits of m (0 for 0): six halving steps. */
static unsigned q_bitlen64(uint64_t m)
{
    unsigned n = 0u;
    for (unsigned step = 32u; step > 0u; step >>= 1) {
        if ((m >> step) != 0u) {
            m >>= step;
            n += step;
        }
    }
    return n + (unsigned)m;
}

int32_t q_atan2(int64_t y, int64_t x, uint64_t *hyp)
{
    uint64_t ax = q_abs64(x), ay = q_abs64(y);
    const int swap = ay > ax;
    if (swap) {
        const uint64_t t = ax;
        ax = ay;
        ay = t;
    }
    if (ay == 0u) { /* on an axis (or 0, 0): exact */
        if (hyp != NULL) {
            *hyp = ax;
        }
        const int32_t half_pi = (int32_t)q_rshr(Q_HALF_PI_Q31, 31u - SINS_Q_ANGLE_FRAC);
        if (swap) {
            return (y < 0) ? -half_pi : half_pi;
        }
        return (x < 0) ? 2 * half_pi : 0;
    }
    /* scale ax into [2^29, 2^30): x grows by the CORDIC gain 1.65 to below 2^32 (unsigned) */
    const unsigned len = q_bitlen64(ax);
    const int down = (int)len - 30;
    uint32_t xc = (down >= 0) ? (uint32_t)(ax >> down) : (uint32_t)(ax << -down);
    int32_t yc = (int32_t)((down >= 0) ? (ay >> down) : (ay << -down));
    int64_t z = 0; /* Q31 */
    for (int i = 0; i < Q_CORDIC_N; ++i) { /* drive y to 0; z collects the angle in [0, pi/4] */
        const uint32_t xs = xc >> i;
        const int32_t ys = q_asr32(yc, i);
        if (yc > 0) {
            xc += (uint32_t)ys;
            yc -= (int32_t)xs;
            z += q_atan_tab[i];
        } else {
            xc += (uint32_t)(-(int64_t)ys);
            yc += (int32_t)xs;
            z -= q_atan_tab[i];
        }
    }
    if (hyp != NULL) { /* K |v| / K, back to the caller's units */
        const uint64_t mag = ((uint64_t)xc * Q_INV_K_Q32 + (UINT64_C(1) << 31)) >> 32;
        *hyp = (down >= 0) ? (mag << down) : (mag >> -down);
    }
    if (swap) {
        z = Q_HALF_PI_Q31 - z;
    }
    if (x < 0) {
        z = Q_PI_Q31 - z;
    }
    if (y < 0) {
        z = -z;
    }
    return (int32_t)q_rshr(z, 31u - SINS_Q_ANGLE_FRAC);
}

int32_t q_rsqrt(int32_t t, int *sat)
{
    const int32_t lo = (int32_t)(Q_ONE30 / 10 * 3); /* 0.3: 1/sqrt stays below 2 in Q30 */
    if (t < lo) {
        *sat = 1;
        t = lo;
    }
    int64_t yv = Q_ONE30;
    for (int i = 0; i < 6; ++i) { /* y <- y (3 - t y^2) / 2: quadratic convergence from 1 */
        const int64_t ty2 = q_mul64(q_mul(t, (int32_t)yv, 30), (int32_t)yv, 30);
        yv = q_rshr(yv * (3 * (int64_t)Q_ONE30 - ty2), 31);
    }
    return (int32_t)yv;
}

uint32_t q_isqrt(uint64_t x)
{
    uint64_t res = 0u, bit = UINT64_C(1) << 62;
    for (int i = 0; i < 32; ++i) {
        if (x >= res + bit) {
            x -= res + bit;
            res = (res >> 1) + bit;
        } else {
            res >>= 1;
        }
        bit >>= 2;
    }
    return (uint32_t)res;
}

/* ---- 3x3 solve ------------------------------------------------------------------------------ */

int32_t q_solve3(const int32_t A[3][3], const int32_t r[3], int32_t det_min, int32_t x[3],
                 int *sat)
{
    int64_t cof[3][3]; /* cofactors, Q30: |A| < 2 so |cof| < 2^33 */
    for (int i = 0; i < 3; ++i) {
        const int i1 = (i + 1) % 3, i2 = (i + 2) % 3;
        for (int j = 0; j < 3; ++j) {
            const int j1 = (j + 1) % 3, j2 = (j + 2) % 3;
            cof[i][j] = q_rshr((int64_t)A[i1][j1] * A[i2][j2] - (int64_t)A[i1][j2] * A[i2][j1], 30);
        }
    }
    int64_t det56 = 0; /* Q56 */
    for (int j = 0; j < 3; ++j) {
        det56 += q_mul64(cof[0][j], A[0][j], 4);
    }
    const int64_t det30 = q_rshr(det56, 26);
    if ((det30 >= 0 ? det30 : -det30) < det_min || det56 == 0) {
        return (int32_t)(det30 > INT32_MAX ? INT32_MAX : (det30 < -INT32_MAX ? -INT32_MAX : det30));
    }
    /* 1/det once: det = dn 2^(len-31) with dn in [2^30, 2^31), inv = 2^61 / dn (one division),
     * then x = num 2^30 / det56 = num inv / 2^len */
    const int neg = det56 < 0;
    const uint64_t d = q_abs64(det56);
    const unsigned len = q_bitlen64(d); /* >= 27: |det30| >= det_min >= 1 */
    const uint64_t dn = (len >= 31u) ? (d >> (len - 31u)) : (d << (31u - len));
    const uint64_t inv64 = (UINT64_C(1) << 61) / dn; /* (2^30, 2^31]; 2^31 -> 2^31 - 1 */
    const int32_t inv = (inv64 > (uint64_t)INT32_MAX) ? INT32_MAX : (int32_t)inv64;
    for (int i = 0; i < 3; ++i) {
        int64_t num = 0; /* sum_j adj[i][j] r[j] = sum_j cof[j][i] r[j], units of r times 2^26 */
        for (int j = 0; j < 3; ++j) {
            num += q_mul64(cof[j][i], r[j], 4);
        }
        const int64_t q = q_mul64(num, inv, len);
        x[i] = q_sat32(neg ? -q : q, sat);
    }
    return (int32_t)(det30 > INT32_MAX ? INT32_MAX : (det30 < -INT32_MAX ? -INT32_MAX : det30));
}

/* ---- Wide helpers for the alignment's end computations (sins_q_align.c, issue 14) --------- */

/* |a| |b| as a 128-bit (hi, lo) from four 32x32 products. */
static void q_mag_mul128(int64_t a, int64_t b, uint64_t *hi, uint64_t *lo)
{
    const uint64_t ua = q_abs64(a), ub = q_abs64(b);
    const uint64_t a0 = ua & 0xffffffffu, a1 = ua >> 32, b0 = ub & 0xffffffffu, b1 = ub >> 32;
    const uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
    const uint64_t mid = (p00 >> 32) + (p01 & 0xffffffffu) + (p10 & 0xffffffffu); /* < 3 2^32 */
    *lo = (p00 & 0xffffffffu) | (mid << 32);
    *hi = p11 + (p01 >> 32) + (p10 >> 32) + (mid >> 32);
}

static int64_t q_signed_sat(uint64_t m, int over, int neg, int *sat)
{
    if (over || m > (uint64_t)INT64_MAX) {
        if (sat != NULL) {
            *sat = 1;
        }
        return neg ? -INT64_MAX : INT64_MAX;
    }
    return neg ? -(int64_t)m : (int64_t)m;
}

int64_t q_muldiv(int64_t a, int64_t b, int64_t c, int *sat)
{
    if (c <= 0) {
        if (sat != NULL) {
            *sat = 1;
        }
        return 0;
    }
    uint64_t hi, lo;
    q_mag_mul128(a, b, &hi, &lo);
    const uint64_t d = (uint64_t)c; /* < 2^63: the remainder below fits after a shift */
    uint64_t r = 0u, q = 0u;
    int over = 0;
    for (int i = 127; i >= 0; --i) {
        const uint64_t bit = (i >= 64) ? ((hi >> (i - 64)) & 1u) : ((lo >> i) & 1u);
        r = (r << 1) | bit;
        over |= (q >> 63) != 0u;
        q <<= 1;
        if (r >= d) {
            r -= d;
            q |= 1u;
        }
    }
    if (r >= d - r) { /* round half away from zero */
        over |= (q == UINT64_MAX);
        q++;
    }
    return q_signed_sat(q, over, (a < 0) != (b < 0), sat);
}

int64_t q_mul6464(int64_t a, int64_t b, unsigned sh, int *sat)
{
    uint64_t hi, lo;
    q_mag_mul128(a, b, &hi, &lo);
    if (sh > 0u) { /* add half, then shift the 128-bit value right by sh */
        const unsigned h = sh - 1u;
        const uint64_t add_lo = (h < 64u) ? (UINT64_C(1) << h) : 0u;
        const uint64_t add_hi = (h >= 64u) ? (UINT64_C(1) << (h - 64u)) : 0u;
        const uint64_t nlo = lo + add_lo;
        hi += add_hi + (nlo < lo ? 1u : 0u);
        lo = nlo;
        if (sh >= 64u) {
            lo = hi >> (sh - 64u);
            hi = 0u;
        } else {
            lo = (lo >> sh) | (hi << (64u - sh));
            hi >>= sh;
        }
    }
    return q_signed_sat(lo, hi != 0u, (a < 0) != (b < 0), sat);
}

uint64_t q_norm3(const int64_t v[3])
{
    uint64_t m = 0u;
    for (int j = 0; j < 3; ++j) {
        const uint64_t a = q_abs64(v[j]);
        m = a > m ? a : m;
    }
    const unsigned len = q_bitlen64(m);
    const unsigned s = (len > 31u) ? len - 31u : 0u;
    uint64_t S = 0u;
    for (int j = 0; j < 3; ++j) {
        const uint64_t a = (s > 0u) ? ((q_abs64(v[j]) + (UINT64_C(1) << (s - 1u))) >> s)
                                    : q_abs64(v[j]);
        S += a * a; /* a <= 2^31: 3 a^2 < 2^64 */
    }
    return (uint64_t)q_isqrt(S) << s;
}

uint64_t q_sqrt_shl(uint64_t x, unsigned sh)
{
    if (sh == 0u || q_bitlen64(x) + sh <= 64u) {
        return (uint64_t)q_isqrt(x << sh);
    }
    return (uint64_t)q_isqrt(x) << (sh / 2u);
}

int32_t q_exp_neg(int64_t x)
{
    if (x <= 0) {
        return Q_ONE30;
    }
    if (x >= (INT64_C(22) << 30)) {
        return 0;
    }
    const int64_t y = x << 25; /* x / 32 in Q60: < 0.69 */
    int64_t t = INT64_C(1) << 60;
    for (int k = 12; k >= 1; --k) { /* exp(-y) = 1 - y/1 (1 - y/2 (1 - ... (1 - y/12))) */
        t = (INT64_C(1) << 60) - q_mul6464(y, t, 60, NULL) / k;
    }
    for (int k = 0; k < 5; ++k) {
        t = q_mul6464(t, t, 60, NULL);
    }
    return (int32_t)q_rshr(t, 30);
}
