/* sins_qmath.c - see sins_qmath.h. Integer only. */
#include "sins_qmath.h"

/* |a| as a uint64 without overflow for INT64_MIN. */
static uint64_t q_abs64(int64_t a) { return (a >= 0) ? (uint64_t)a : (uint64_t)0 - (uint64_t)a; }

/* floor(x / 2^sh) for a signed x without shifting a negative value. */
static int64_t q_floor_shr(int64_t x, unsigned sh)
{
    if (x >= 0) {
        return (int64_t)((uint64_t)x >> sh);
    }
    return -(int64_t)((((uint64_t)0 - (uint64_t)x) + ((UINT64_C(1) << sh) - 1u)) >> sh);
}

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

int64_t q_mul64(int64_t a, int32_t b, unsigned sh)
{
    uint64_t H;
    uint32_t L;
    q_mag_mul(a, b, &H, &L);
    uint64_t m;
    if (sh <= 32u) { /* round(M / 2^sh) = H 2^(32-sh) + (L + 2^(sh-1)) >> sh */
        const uint64_t low = ((uint64_t)L + (UINT64_C(1) << (sh - 1u))) >> sh;
        m = ((sh == 32u) ? H : (H << (32u - sh))) + low;
    } else { /* adding half = 2^(sh-33) units of 2^32 to H; the low 32 bits cannot carry past */
        m = (H + (UINT64_C(1) << (sh - 33u))) >> (sh - 32u);
    }
    return ((a < 0) != (b < 0)) ? -(int64_t)m : (int64_t)m;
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

/* 1 - r2 t / d, the Horner step of the Taylor series; r2, t in [0, 1] in Q30, d a constant. */
static int32_t q_horner(int32_t r2, int32_t t, int32_t d)
{
    const int64_t m = q_mul(r2, t, 30); /* >= 0 */
    return Q_ONE30 - (int32_t)((m + d / 2) / d);
}

void q_sincos(int32_t x, int32_t *s, int32_t *c)
{
    /* x = n pi/2 + r, |r| <= pi/4, at 2^-58 rad (x is exact there) */
    const int64_t x58 = (int64_t)x * (INT64_C(1) << 30);
    const int64_t n = q_div(x58, Q_HALF_PI_Q58); /* |n| <= 6 for |x| < 8 rad */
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

/* ---- atan2: CORDIC vectoring -------------------------------------------------------------- */

#define Q_CORDIC_N 34
static const int64_t q_atan_tab[Q_CORDIC_N] = { /* atan(2^-i) * 2^34 */
    INT64_C(13493037705), INT64_C(7965405270), INT64_C(4208701385), INT64_C(2136402539),
    INT64_C(1072346990), INT64_C(536696252), INT64_C(268413614), INT64_C(134214997),
    INT64_C(67108523), INT64_C(33554389), INT64_C(16777211), INT64_C(8388607),
    INT64_C(4194304), INT64_C(2097152), INT64_C(1048576), INT64_C(524288), INT64_C(262144),
    INT64_C(131072), INT64_C(65536), INT64_C(32768), INT64_C(16384), INT64_C(8192),
    INT64_C(4096), INT64_C(2048), INT64_C(1024), INT64_C(512), INT64_C(256), INT64_C(128),
    INT64_C(64), INT64_C(32), INT64_C(16), INT64_C(8), INT64_C(4), INT64_C(2)};
#define Q_PI_Q34 INT64_C(53972150818)

int32_t q_atan2(int64_t y, int64_t x)
{
    uint64_t m = q_abs64(x) > q_abs64(y) ? q_abs64(x) : q_abs64(y);
    if (m == 0u) {
        return 0;
    }
    /* scale so that 2^59 <= max(|x|, |y|) < 2^61 (the CORDIC gain 1.65 sqrt 2 keeps it < 2^63) */
    unsigned up = 0u, down = 0u;
    for (int i = 0; i < 62 && m < (UINT64_C(1) << 59); ++i) {
        m <<= 1;
        ++up;
    }
    for (int i = 0; i < 4 && m >= (UINT64_C(1) << 61); ++i) {
        m >>= 1;
        ++down;
    }
    x = q_floor_shr(x * (INT64_C(1) << up), down);
    y = q_floor_shr(y * (INT64_C(1) << up), down);
    int64_t z = 0;
    if (x < 0) { /* rotate by pi into the right half plane */
        z = (y >= 0) ? Q_PI_Q34 : -Q_PI_Q34;
        x = -x;
        y = -y;
    }
    for (int i = 0; i < Q_CORDIC_N; ++i) {
        const int64_t xs = q_floor_shr(x, (unsigned)i), ys = q_floor_shr(y, (unsigned)i);
        if (y > 0) {
            x += ys;
            y -= xs;
            z += q_atan_tab[i];
        } else {
            x -= ys;
            y += xs;
            z -= q_atan_tab[i];
        }
    }
    return (int32_t)q_rshr(z, 34u - SINS_Q_ANGLE_FRAC);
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
    const int neg = det56 < 0;
    const int64_t d = neg ? -det56 : det56;
    for (int i = 0; i < 3; ++i) {
        int64_t num = 0; /* sum_j adj[i][j] r[j] = sum_j cof[j][i] r[j], units of r times 2^26 */
        for (int j = 0; j < 3; ++j) {
            num += q_mul64(cof[j][i], r[j], 4);
        }
        /* x = num 2^30 / det56: shift num up as far as it goes, the rest off det */
        unsigned k = 0u;
        const uint64_t un = q_abs64(num);
        for (int b = 0; b < 30 && (un << (k + 1u)) >> (k + 1u) == un && (un << (k + 1u)) < (UINT64_C(1) << 62); ++b) {
            ++k;
        }
        const int64_t dd = (k == 30u) ? d : q_rshr(d, 30u - k);
        const int64_t q = (dd > 0) ? q_div(num * (INT64_C(1) << k), dd) : 0;
        x[i] = q_sat32(neg ? -q : q, sat);
    }
    return (int32_t)(det30 > INT32_MAX ? INT32_MAX : (det30 < -INT32_MAX ? -INT32_MAX : det30));
}
