/*
 * sins_q_align.c - self-alignment at rest in integers (sins_q_align.h). The steps and their
 * order are sins_align.c's (docs/alignment.md); comments name the step there. Integer only.
 *
 * Formats: the SINS_QA_* of the header; in sins_q_align_finish every vector carries its format
 * in a comment: Q40 specific force (m/s^2), Q36 sums, Q70 rates per sample (rad), Q40 rad/s for
 * the tests against sigma, Q60 unit vectors and DCMs, Q60 rotation vectors (rad).
 */
#include "sins_q_align.h"

#include <stddef.h>
#include <string.h>

#include "sins_qmath.h"

#define AX_IN(i) (i)
#define AX_CR(i) (((i) + 1) % 3)
#define AX_GIMBAL(i) (((i) + 2) % 3)

#define Q60 (INT64_C(1) << 60)
#define QC(x, f) SINS_Q_CONST((x), (f))
/* x 2^n for a signed value (a left shift of a negative value is undefined) */
#define SHL(x, n) ((int64_t)(x) * (INT64_C(1) << (n)))

/* thresholds of the contract (sins_align.c), SI units in the named formats */
#define QA_FORCE_MAG_TOL QC(0.05, 40)          /* m/s^2, Q40 */
#define QA_BLOCK_TOL QC(0.02, 40)              /* m/s^2, Q40 */
#define QA_ROTATION_TOL QC(0.00872664625997164788, 30) /* 0.5 deg, Q30 */
#define QA_RATE_TOL QC(1.0e-5, 40)             /* rad/s, Q40 */
#define QA_STILL_ABS QC(1e-6, 40)              /* m/s^2, Q40 */
#define QA_AZ_UNCERTAIN QC(0.0872664625997164788, 40) /* 5 deg, Q40 */
#define QA_VERTICAL_X_SIN QC(0.999, 60)
#define QA_TWO_PI2 QC(19.739208802178717, 30)  /* 2 pi^2, Q30 */

/* ---- small integer helpers ---------------------------------------------------------------- */

static uint32_t rhe_div(uint64_t num, uint64_t den) /* round(num / den), half to even */
{
    const uint64_t q = num / den, r = num % den;
    uint64_t out = q;
    if (2u * r > den || (2u * r == den && (q & 1u) == 1u)) {
        out++;
    }
    return (uint32_t)out;
}

static int64_t abs64(int64_t x) { return x >= 0 ? x : -x; }

static void sat_add_u64(uint64_t *acc, uint64_t x)
{
    *acc = (*acc > UINT64_MAX - x) ? UINT64_MAX : *acc + x;
}

/* a + b saturated to +-INT64_MAX (*sat set): the end sums of terms that q_mul6464/q_muldiv
 * may already have saturated */
static int64_t sat_add_i64(int64_t a, int64_t b, int *sat)
{
    if ((b > 0 && a > INT64_MAX - b) || (b < 0 && a < -INT64_MAX - b)) {
        *sat = 1;
        return b > 0 ? INT64_MAX : -INT64_MAX;
    }
    return a + b;
}

/* ---- Earth: gravity at the launch point in int64 (the launch frame: sins_q_launch_frame) --- */

/* gravitational acceleration at P0 (SINS_Q_PC_FRAC), planetocentric, SINS_Q_GRAV_FRAC */
static void earth_gravity(const sins_q_earth_t *e, const int32_t P0[3], int64_t g0[3], int *sat)
{
    uint64_t r2 = 0u;
    for (int i = 0; i < 3; ++i) {
        r2 += (uint64_t)((int64_t)P0[i] * P0[i]);
    }
    const uint32_t rn = q_isqrt(r2);
    if (rn < (1u << 20)) {
        g0[0] = g0[1] = g0[2] = 0;
        *sat = 1;
        return;
    }
    int32_t u[3];
    for (int i = 0; i < 3; ++i) {
        u[i] = (int32_t)q_div((int64_t)P0[i] * Q_ONE30, (int64_t)rn);
    }
    const int64_t rn2 = q_mul((int32_t)rn, (int32_t)rn, 30);
    const int64_t g_r = q_div(e->GM * (INT64_C(1) << 24), rn2);
    const int64_t dB = q_div(e->dBA * (INT64_C(1) << 20), rn2);
    const int64_t dC = q_div(e->dCA * (INT64_C(1) << 20), rn2);
    const int32_t uy2 = (int32_t)q_mul(u[1], u[1], 30), uz2 = (int32_t)q_mul(u[2], u[2], 30);
    const int64_t common = (3 * (dB + dC) - 15 * (q_mul64(dB, uy2, 30) + q_mul64(dC, uz2, 30))) / 2;
    const int64_t d[3] = {0, dB, dC};
    const int32_t gr = q_sat32(g_r, sat);
    for (int j = 0; j < 3; ++j) {
        const int32_t fac = q_sat32(Q_ONE30 + q_rshr(common + 3 * d[j], 10), sat);
        g0[j] = -q_mul(q_sat32(q_mul(gr, u[j], 30), sat), fac, 30);
    }
}

/* ---- vectors in int64 --------------------------------------------------------------------- */

/* out = a x b / 2^sh (each component's difference saturated: derot_sum's x may be near the
 * int64 limit) */
static void vcross(const int64_t a[3], const int64_t b[3], unsigned sh, int64_t out[3], int *sat)
{
    int64_t o[3];
    for (int j = 0; j < 3; ++j) {
        const int j1 = (j + 1) % 3, j2 = (j + 2) % 3;
        o[j] = sat_add_i64(q_mul6464(a[j1], b[j2], sh, sat), -q_mul6464(a[j2], b[j1], sh, sat),
                           sat);
    }
    memcpy(out, o, sizeof o);
}

static int64_t vdot(const int64_t a[3], const int64_t b[3], unsigned sh, int *sat)
{
    return q_mul6464(a[0], b[0], sh, sat) + q_mul6464(a[1], b[1], sh, sat)
         + q_mul6464(a[2], b[2], sh, sat);
}

/* v / |v| in Q60 (0 stays 0) */
static void vunit(const int64_t v[3], int64_t out[3], int *sat)
{
    const uint64_t n = q_norm3(v);
    for (int j = 0; j < 3; ++j) {
        out[j] = (n == 0u) ? 0 : q_muldiv(v[j], Q60, (int64_t)n, sat);
    }
}

/* out = M v / 2^60 (M Q60) */
static void mvec(const int64_t M[3][3], const int64_t v[3], int64_t out[3], int *sat)
{
    int64_t o[3];
    for (int r = 0; r < 3; ++r) {
        o[r] = vdot(M[r], v, 60, sat);
    }
    memcpy(out, o, sizeof o);
}

static void mmul(const int64_t A[3][3], const int64_t B[3][3], int64_t out[3][3], int *sat)
{
    int64_t o[3][3];
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            o[r][c] = q_mul6464(A[r][0], B[0][c], 60, sat) + q_mul6464(A[r][1], B[1][c], 60, sat)
                    + q_mul6464(A[r][2], B[2][c], 60, sat);
        }
    }
    memcpy(out, o, sizeof o);
}

static void mtrans(const int64_t A[3][3], int64_t out[3][3])
{
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            out[r][c] = A[c][r];
        }
    }
}

/* TRIAD (sins_align.c triad): M r1 = b1 (directions), M r2 in the plane of b1, b2; Q60 */
static void triad(const int64_t b1[3], const int64_t b2[3], const int64_t r1[3],
                  const int64_t r2[3], int64_t M[3][3], int *sat)
{
    int64_t e1[3], e2[3], e3[3], f1[3], f2[3], f3[3], t[3], u2[3];
    vunit(b1, e1, sat);
    vunit(b2, u2, sat);
    vcross(e1, u2, 60, t, sat);
    vunit(t, e2, sat);
    vcross(e1, e2, 60, e3, sat);
    vunit(r1, f1, sat);
    vunit(r2, u2, sat);
    vcross(f1, u2, 60, t, sat);
    vunit(t, f2, sat);
    vcross(f1, f2, 60, f3, sat);
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            M[r][c] = q_mul6464(e1[r], f1[c], 60, sat) + q_mul6464(e2[r], f2[c], 60, sat)
                    + q_mul6464(e3[r], f3[c], 60, sat);
        }
    }
}

/* R = exp([rv x]) for a rotation vector rv (rad, Q60): Rodrigues with sin(t)/t, (1-cos t)/t^2
 * by series for |rv| < 2^-4 (to t^4: error < 1e-12), q_sincos beyond. Q60. */
static void rotvec_dcm(const int64_t rv[3], int64_t R[3][3], int *sat)
{
    const int64_t t2 = vdot(rv, rv, 60, sat); /* Q60 */
    int64_t a, b;                           /* sin t / t, (1 - cos t)/t^2, Q60 */
    if (t2 < (Q60 >> 8)) {
        const int64_t t4 = q_mul6464(t2, t2, 60, sat);
        a = Q60 - t2 / 6 + t4 / 120;
        b = Q60 / 2 - t2 / 24 + t4 / 720;
    } else {
        const int64_t t = (int64_t)q_isqrt((uint64_t)t2) << 30; /* Q60 */
        int32_t s, c;
        q_sincos((int32_t)q_rshr(t, 32), &s, &c);
        a = q_muldiv(SHL(s, 30), Q60, t, sat);
        b = q_muldiv(Q60 - SHL(c, 30), Q60, t2, sat);
    }
    const int64_t K[3][3] = {{0, -rv[2], rv[1]}, {rv[2], 0, -rv[0]}, {-rv[1], rv[0], 0}};
    int64_t K2[3][3];
    mmul(K, K, K2, sat);
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            R[r][c] = (r == c ? Q60 : 0) + q_mul6464(a, K[r][c], 60, sat)
                    + q_mul6464(b, K2[r][c], 60, sat);
        }
    }
}

/* R v = q v q* for the Q62 quaternion (w, x, y, z): Q60 */
static void quat62_dcm(const int64_t q[4], int64_t R[3][3], int *sat)
{
#define P2(a, b) q_mul6464(q[a], q[b], 63, sat) /* 2 q_a q_b / 2^64 ... in Q60 */
    R[0][0] = Q60 - P2(2, 2) - P2(3, 3);
    R[0][1] = P2(1, 2) - P2(0, 3);
    R[0][2] = P2(1, 3) + P2(0, 2);
    R[1][0] = P2(1, 2) + P2(0, 3);
    R[1][1] = Q60 - P2(1, 1) - P2(3, 3);
    R[1][2] = P2(2, 3) - P2(0, 1);
    R[2][0] = P2(1, 3) - P2(0, 2);
    R[2][1] = P2(2, 3) + P2(0, 1);
    R[2][2] = Q60 - P2(1, 1) - P2(2, 2);
#undef P2
}

/* ---- API ---------------------------------------------------------------------------------- */

const char *sins_q_align_reason_name(sins_align_reason_t r)
{
    static const char *const names[] = {"ok", "bad_input", "acceleration", "rotation", "rate",
                                        "geometry"};
    const unsigned u = (unsigned)r;
    return u < 6u ? names[u] : "?";
}

uint32_t sins_q_align_window_samples(const sins_q_align_t *al) { return al != NULL ? al->n : 0u; }

int sins_q_align_init(sins_q_align_t *al, const sins_q_config_t *cfg, int32_t window_s,
                      int have_heading, int32_t heading_rad)
{
    if (al == NULL || cfg == NULL) {
        return SINS_E_ARG;
    }
    const int32_t dt_min = (int32_t)QC(1.0 / 4000.0, SINS_Q_DT_FRAC) - 1;
    const int32_t dt_max = (int32_t)QC(1.0 / 50.0, SINS_Q_DT_FRAC) + 1;
    if (!cfg->earth_rotation || cfg->dt_s < dt_min || cfg->dt_s > dt_max || window_s <= 0
        || window_s > (SINS_QA_MAX_S << SINS_QA_WIN_FRAC) || cfg->earth.a <= 0
        || cfg->earth.b <= 0 || cfg->earth.c <= 0) {
        return SINS_E_CONFIG;
    }
    memset(al, 0, sizeof *al);
    const uint64_t dt = (uint64_t)cfg->dt_s;
    /* n = floor(T/dt + 0.05) + 1 */
    const uint64_t num = (uint64_t)window_s << (SINS_Q_DT_FRAC - SINS_QA_WIN_FRAC);
    al->n = (uint32_t)((20u * num + dt) / (20u * dt)) + 1u;
    if (al->n < SINS_QA_MIN_SAMPLES) {
        return SINS_E_CONFIG;
    }
    for (int i = 0; i < 3; ++i) {
        al->gyro[i] = cfg->gyro[i];
        al->accel[i] = cfg->accel[i];
    }
    al->dt_s = cfg->dt_s;
    al->acc_det_min = cfg->acc_det_min;
    al->stick_rate = cfg->stick_rate_radps;
    al->inv_h = q_muldiv(INT64_C(1) << 34, INT64_C(1) << 34, cfg->dt_s, NULL); /* Q32 */
    al->inv_h2 = q_mul6464(al->inv_h, al->inv_h, 48, NULL);                 /* Q16 */
    al->have_heading = have_heading ? 1 : 0;
    al->heading_rad = heading_rad;
    const uint32_t ne = rhe_div(al->n, 10u);
    al->n_e = ne < 2u ? 2u : ne;
    const uint32_t nb = rhe_div(UINT64_C(1) << SINS_Q_DT_FRAC, dt);
    al->nb = nb < 1u ? 1u : nb;
    al->nblk = al->n / al->nb;
    al->nblk = al->nblk > SINS_QA_MAX_BLOCKS ? SINS_QA_MAX_BLOCKS : al->nblk;
    al->nb_r = al->nb; /* rotation blocks: as sins_align_init */
    al->nblk_r = al->nblk;
    for (int k = 0; k < 32 && al->nblk_r > SINS_QA_ROT_BLOCKS; ++k) {
        al->nb_r *= 2u;
        al->nblk_r = al->n / al->nb_r;
    }
    uint32_t nl = rhe_div(UINT64_C(2) << SINS_Q_DT_FRAC, dt);
    nl = nl < 2u ? 2u : nl;
    al->n_lev = nl > al->n ? al->n : nl;
    const uint32_t ks = rhe_div(UINT64_C(1) << SINS_Q_DT_FRAC, 50u * dt);
    al->ks = ks < 1u ? 1u : (ks > SINS_QA_RING - 8u ? SINS_QA_RING - 8u : ks);
    /* launch axes, origin, plumb-line specific force -(g - w x (w x P)) and the Earth rate */
    int sat = 0;
    int32_t M_CO[3][3], P_L[3];
    sins_q_launch_frame(cfg, M_CO, P_L, &sat);
    int64_t g0[3], f_pc[3];
    earth_gravity(&cfg->earth, P_L, g0, &sat);
    const int64_t om2 = (int64_t)cfg->earth.omega_ie * cfg->earth.omega_ie; /* Q80 */
    for (int i = 0; i < 3; ++i) { /* w x (w x P) = -Omega^2 (Px, Py, 0), Q24 */
        const int64_t wwp = (i < 2) ? -q_mul6464(om2, P_L[i], 63, &sat) : 0;
        f_pc[i] = -(g0[i] - wwp);
    }
    for (int j = 0; j < 3; ++j) {
        int64_t f = 0, w = 0;
        for (int i = 0; i < 3; ++i) {
            f += (int64_t)M_CO[i][j] * f_pc[i]; /* Q54 */
        }
        w = (int64_t)M_CO[2][j] * cfg->earth.omega_ie; /* Q70 */
        al->f_L[j] = q_rshr(f, 14);
        al->w_L[j] = q_rshr(w, 14);
    }
    al->q[0] = INT64_C(1) << SINS_QA_QUAT_FRAC;
    return sat ? SINS_E_CONFIG : SINS_OK;
}

static int32_t raw_at(const sins_q_align_t *al, int64_t r, int c)
{
    if (r < 0) {
        r = 0;
    }
    if (r > (int64_t)al->j - 1) {
        r = (int64_t)al->j - 1;
    }
    return al->ring[(uint32_t)r % SINS_QA_RING][c];
}

/* sum of raw[s - ks/2 .. s - ks/2 + ks - 1] (the 20 ms moving average times ks), Q28 */
static void smooth_at(const sins_q_align_t *al, int64_t s, int64_t out[6])
{
    const int64_t lo = s - (int64_t)(al->ks / 2u);
    for (int c = 0; c < 6; ++c) {
        int64_t acc = 0;
        for (uint32_t k = 0; k < al->ks; ++k) {
            acc += raw_at(al, lo + (int64_t)k, c);
        }
        out[c] = acc;
    }
}

/* the rotation vector of a unit Q62 quaternion, SINS_QA_ROTV_FRAC (w taken positive) */
static void quat_rotvec(const int64_t q[4], int32_t rv[3], int *sat)
{
    const int64_t sg = q[0] < 0 ? -1 : 1;
    const int64_t w = sg * q[0], u[3] = {sg * q[1], sg * q[2], sg * q[3]};
    const uint64_t s = q_norm3(u); /* Q62 */
    if (s < (UINT64_C(1) << 58) && w > (INT64_C(1) << 61)) {
        /* 2 atan(x)/x u/w with x = s/w: 2 (u/w) (1 - x^2/3 + x^4/5), x < 2^-3 */
        const int64_t wq30 = q_rshr(w, 32);
        int64_t x[3];
        uint64_t x2 = 0u;
        for (int j = 0; j < 3; ++j) {
            x[j] = q_div(u[j], wq30); /* Q32 */
            x2 += (uint64_t)(x[j] * x[j]); /* Q64, < 2^58 */
        }
        const int64_t x2q = (int64_t)(x2 >> 34); /* Q30 */
        const int64_t x4q = q_rshr(x2q * x2q, 30);
        const int32_t f = (int32_t)(Q_ONE30 - x2q / 3 + x4q / 5);
        for (int j = 0; j < 3; ++j) {
            rv[j] = q_sat32(q_mul64(x[j], f, 31), sat);
        }
        return;
    }
    const int64_t ang = 2 * (int64_t)q_atan2((int64_t)s, w, NULL); /* SINS_Q_ANGLE_FRAC */
    for (int j = 0; j < 3; ++j) {
        const int64_t ratio = q_div(q_rshr(u[j], 2), (int64_t)(s >> 32)); /* Q30 */
        rv[j] = q_sat32(q_rshr(ang * ratio, 28), sat);
    }
}

/* Samples in rotation block b: as sins_align.c's rot_len (the last block takes the rest). */
static uint32_t rot_len(const sins_q_align_t *al, uint32_t b)
{
    return (b + 1u < al->nblk_r) ? al->nb_r : al->n - b * al->nb_r;
}

/* one sample through the inversion and into the sums (sins_align.c process) */
#if defined(__GNUC__)
__attribute__((noinline))
#endif
static void process(sins_q_align_t *al)
{
    const uint32_t i = al->i, last = al->n - 1u;
    if (i == 0u) {
        smooth_at(al, 0, al->sm[1]);
    }
    if (i < last) {
        smooth_at(al, (int64_t)i + 1, al->sm[2]);
    }
    /* derivative terms of the smoothed angles, Q44: d1 (rad/s), d2 (rad/s^2) */
    int64_t d1[6], d2[6];
    const int64_t ks = (int64_t)al->ks;
    for (int c = 0; c < 6; ++c) {
        int sat = 0;
        if (i == 0u || i == last) {
            const int64_t df = (i == 0u) ? al->sm[2][c] - al->sm[1][c] : al->sm[1][c] - al->sm[0][c];
            d1[c] = q_div(q_mul6464(df, al->inv_h, 16, &sat), ks);
            d2[c] = 0;
        } else {
            const int64_t df = al->sm[2][c] - al->sm[0][c];
            const int64_t dd = al->sm[2][c] - 2 * al->sm[1][c] + al->sm[0][c];
            d1[c] = q_div(q_mul6464(df, al->inv_h, 16, &sat), 2 * ks);
            d2[c] = q_div(q_mul6464(dd, al->inv_h2, 0, &sat), ks);
        }
        al->sat |= sat;
    }
    /* gyros: c w_in + s w_cr = -(kC beta + kD beta' + kB beta'' + kQ quad(w)), domega = 0 */
    int32_t J[3][3], cs[3], c2[3];
    int64_t rhs_g[3];
    int sat_w = 0, sat_f = 0;
    for (int k = 0; k < 3; ++k) {
        const int g = AX_GIMBAL(k);
        const int32_t beta = raw_at(al, (int64_t)i, g);
        int32_t s, c;
        q_sincos(beta, &s, &c);
        J[k][AX_IN(k)] = c;
        J[k][AX_CR(k)] = s;
        J[k][g] = 0;
        cs[k] = (int32_t)q_mul(c, s, 30);
        c2[k] = (int32_t)(q_mul(c, c, 30) - q_mul(s, s, 30));
        rhs_g[k] = -(q_rshr((int64_t)al->gyro[k].kC * beta, 22)
                     + q_mul64(d1[g], al->gyro[k].kD, 44) + q_mul64(d2[g], al->gyro[k].kB, 54));
    }
    int32_t w[3];
    memcpy(w, al->omega, sizeof w);
    for (int it = 0; it < 3; ++it) { /* the Q term: |dQ/dw| ~ 2e-6, a fixed point in 3 steps */
        int32_t r[3];
        for (int k = 0; k < 3; ++k) {
            const int32_t wi = w[AX_IN(k)], wc = w[AX_CR(k)];
            const int64_t quad = q_mul64(q_mul(wi, wi, 30) - q_mul(wc, wc, 30), cs[k], 30)
                               - q_mul64(q_mul(wc, wi, 30), c2[k], 30);
            r[k] = q_sat32(rhs_g[k] - q_mul64(quad, al->gyro[k].kQ, 40), &sat_w);
        }
        if (q_solve3((const int32_t (*)[3])J, r, 1, w, &sat_w) == 0) {
            al->bad = 1;
        }
    }
    /* accelerometers: c W_in + s W_cr = -(kY phi + kK phi' + kI (phi'' + domega_g) + kF sgn) */
    int32_t A[3][3], rf[3];
    for (int k = 0; k < 3; ++k) {
        const int g = AX_GIMBAL(k);
        const int32_t phi = raw_at(al, (int64_t)i, 3 + g);
        int32_t s, c;
        q_sincos(phi, &s, &c);
        A[k][AX_IN(k)] = c;
        A[k][AX_CR(k)] = s;
        A[k][g] = 0;
        const int64_t dw = (i > 0u) ? q_mul6464((int64_t)w[g] - al->omega_prev[g], al->inv_h, 18,
                                                &sat_f) : 0; /* Q44 */
        int64_t t = q_rshr((int64_t)al->accel[k].kY * phi, 24)
                  + q_mul64(d1[3 + g], al->accel[k].kK, 46)
                  + q_mul64(d2[3 + g] + dw, al->accel[k].kI, 52);
        if (al->accel[k].kF > 0) {
            const int64_t stick = SHL(al->stick_rate, 24);
            t += (d1[3 + g] > stick) ? 4 * (int64_t)al->accel[k].kF
               : (d1[3 + g] < -stick) ? -4 * (int64_t)al->accel[k].kF : 0;
        }
        rf[k] = q_sat32(-t, &sat_f);
    }
    int32_t W[3] = {0, 0, 0};
    const int32_t det_a = q_solve3((const int32_t (*)[3])A, rf, al->acc_det_min, W, &sat_f);
    if (det_a < al->acc_det_min && det_a > -al->acc_det_min) {
        al->bad = 1;
    }
    /* C_b0_b: q_i = q_{i-1} exp(0.5 (w_{i-1} + w_i) dt - kB (w_g - w_g,prev)) */
    if (i > 0u) {
        int32_t rv[3];
        for (int j = 0; j < 3; ++j) {
            const int g = AX_GIMBAL(j);
            const int64_t x = q_mul64((int64_t)al->omega_prev[j] + w[j], al->dt_s, 29)
                            - q_mul64((int64_t)w[g] - al->omega_prev[g], al->gyro[j].kB, 32);
            rv[j] = q_sat32(x, &sat_w);
        }
        uint64_t r2 = 0u;
        for (int j = 0; j < 3; ++j) {
            r2 += (uint64_t)((int64_t)rv[j] * rv[j]); /* Q76 */
        }
        const int32_t r2_8 = (int32_t)(r2 >> 34); /* |r|^2 / 8, Q45 */
        const int64_t *q = al->q;
        int64_t dq[4];
        /* q (x) (0, r/2) = (-u.v, w v + u x v) */
        dq[0] = -(q_mul64(q[1], rv[0], 39) + q_mul64(q[2], rv[1], 39) + q_mul64(q[3], rv[2], 39));
        dq[1] = q_mul64(q[0], rv[0], 39) + q_mul64(q[2], rv[2], 39) - q_mul64(q[3], rv[1], 39);
        dq[2] = q_mul64(q[0], rv[1], 39) + q_mul64(q[3], rv[0], 39) - q_mul64(q[1], rv[2], 39);
        dq[3] = q_mul64(q[0], rv[2], 39) + q_mul64(q[1], rv[1], 39) - q_mul64(q[2], rv[0], 39);
        int64_t n2 = 0;
        for (int j = 0; j < 4; ++j) {
            al->q[j] += dq[j] - q_mul64(q[j], r2_8, 45);
            n2 += q_mul6464(al->q[j], al->q[j], 62, NULL);
        }
        const int64_t corr = (INT64_C(1) << 62) + ((INT64_C(1) << 62) - n2) / 2; /* Q62 */
        for (int j = 0; j < 4; ++j) {
            al->q[j] = q_mul6464(al->q[j], corr, 62, NULL);
        }
    }
    memcpy(al->omega_prev, w, sizeof w);
    memcpy(al->omega, w, sizeof w);
    /* W0 = q W q* = W + 2 u x (u x W + w W) */
    int32_t W0[3], d[3], db[3], rvec[3];
    {
        const int64_t *q = al->q;
        int64_t t[3];
        int32_t t32[3];
        for (int j = 0; j < 3; ++j) {
            const int j1 = (j + 1) % 3, j2 = (j + 2) % 3;
            t[j] = q_mul64(q[1 + j1], W[j2], 62) - q_mul64(q[1 + j2], W[j1], 62)
                 + q_mul64(q[0], W[j], 62);
        }
        for (int j = 0; j < 3; ++j) {
            t32[j] = q_sat32(t[j], &sat_f);
        }
        for (int j = 0; j < 3; ++j) {
            const int j1 = (j + 1) % 3, j2 = (j + 2) % 3;
            const int64_t c = q_mul64(q[1 + j1], t32[j2], 62) - q_mul64(q[1 + j2], t32[j1], 62);
            W0[j] = q_sat32((int64_t)W[j] + 2 * c, &sat_f);
        }
    }
    if (i == 0u) {
        memcpy(al->W0_ref, W0, sizeof W0);
        memcpy(al->Wb_ref, W, sizeof W);
    }
    for (int j = 0; j < 3; ++j) {
        d[j] = q_sat32((int64_t)W0[j] - al->W0_ref[j], &sat_f);
        db[j] = q_sat32((int64_t)W[j] - al->Wb_ref[j], &sat_f);
    }
    al->sat |= sat_f ? 1 : 0;
    al->sat |= sat_w ? 2 : 0;
    /* moments over the window, its end segments and the level tail */
    const int32_t u = (int32_t)q_div((int64_t)i << SINS_QA_U_FRAC, (int64_t)last);
    int32_t um = Q_ONE30;
    const int first = (i < al->n_e), lastseg = (i >= al->n - al->n_e);
    for (int m = 0; m < SINS_QA_MOM; ++m) {
        al->P_all[m] += um;
        for (int j = 0; j < 3; ++j) {
            q_acc_add(&al->D_all[m][j], d[j], um, 20); /* Q26 Q30 -> Q36 */
        }
        if (first) {
            al->P_first[m] += um;
            for (int j = 0; j < 3; ++j) {
                q_acc_add(&al->D_first[m][j], d[j], um, 20);
            }
        }
        if (lastseg) {
            al->P_last[m] += um;
            for (int j = 0; j < 3; ++j) {
                q_acc_add(&al->D_last[m][j], d[j], um, 20);
            }
        }
        um = (int32_t)q_mul(um, u, 30);
    }
    if (i >= al->n - al->n_lev) {
        const int32_t s = (int32_t)q_rshr((int64_t)(last - i) * al->dt_s, 8); /* Q28 */
        const int32_t sm[3] = {INT32_C(1) << 28, s, (int32_t)q_mul(s, s, 28)};
        for (int m = 0; m < 3; ++m) {
            al->P_lev[m] += sm[m];
            for (int j = 0; j < 3; ++j) {
                q_acc_add(&al->D_lev[m][j], d[j], sm[m], 18); /* Q26 Q28 -> Q36 */
            }
        }
    }
    int sat_r = 0;
    quat_rotvec(al->q, rvec, &sat_r);
    al->sat |= sat_r ? 2 : 0;
    for (int j = 0; j < 3; ++j) {
        al->Wb_sum[j] += db[j];
        al->a_sum[j] += rvec[j];
        al->a_usum[j] += q_rshr((int64_t)rvec[j] * u, 20);
    }
    /* rotation blocks: nblk_r of nb_r samples, the last one taking the window's rest */
    if (al->nblk_r > 0u) {
        const uint32_t b0 = i / al->nb_r;
        const uint32_t br = (b0 < al->nblk_r) ? b0 : al->nblk_r - 1u;
        if (al->blk_n_r == 0u) {
            memcpy(al->cur_a0, rvec, sizeof rvec);
            al->cur_dev = 0u;
        }
        int64_t da[3];
        for (int j = 0; j < 3; ++j) {
            al->cur_a[j] += rvec[j];
            da[j] = (int64_t)rvec[j] - al->cur_a0[j];
        }
        const uint64_t dn = q_norm3(da);
        al->cur_dev = dn > al->cur_dev ? dn : al->cur_dev;
        if (++al->blk_n_r == rot_len(al, br)) {
            const int64_t nbk = (int64_t)al->blk_n_r;
            for (int j = 0; j < 3; ++j) {
                const int64_t a16 = q_div(al->cur_a[j], nbk << (SINS_QA_ROTV_FRAC - SINS_QA_BLK_A_FRAC));
                al->blk_a[br][j] = (int16_t)(a16 > 32767 ? 32767 : (a16 < -32767 ? -32767 : a16));
            }
            const uint64_t dv = (al->cur_dev + (1u << 10)) >> (SINS_QA_ROTV_FRAC - SINS_QA_BLK_A_FRAC);
            al->blk_dev[br] = (int16_t)(dv > 32767u ? 32767 : dv);
            memset(al->cur_a, 0, sizeof al->cur_a);
            al->blk_n_r = 0u;
        }
    }
    /* 1 s blocks */
    const uint32_t b = i / al->nb;
    if (b < al->nblk) {
        for (int j = 0; j < 3; ++j) {
            al->cur_W0[j] += d[j];
            al->cur_Wb[j] += db[j];
        }
        if (++al->blk_n == al->nb) {
            const int64_t nbk = (int64_t)al->nb;
            int64_t mb[3];
            for (int j = 0; j < 3; ++j) {
                const int64_t w16 = q_div(al->cur_W0[j], nbk << (SINS_QA_FORCE_FRAC - SINS_QA_BLK_W_FRAC));
                al->blk_W0[b][j] = (int16_t)(w16 > 32767 ? 32767 : (w16 < -32767 ? -32767 : w16));
                mb[j] = q_div(al->cur_Wb[j], nbk);
            }
            if (b == 0u) {
                memcpy(al->Wb_blk0, mb, sizeof mb);
            }
            uint64_t sq = 0u;
            for (int j = 0; j < 3; ++j) {
                mb[j] -= al->Wb_blk0[j];
                al->Wb_blk_sum[j] += mb[j];
                const uint64_t a = (uint64_t)abs64(mb[j]);
                sat_add_u64(&sq, a < (UINT64_C(1) << 31) ? a * a : UINT64_MAX);
            }
            sat_add_u64(&al->Wb_blk_sq, sq);
            memset(al->cur_W0, 0, sizeof al->cur_W0);
            memset(al->cur_Wb, 0, sizeof al->cur_Wb);
            al->blk_n = 0u;
        }
    }
    memcpy(al->sm[0], al->sm[1], sizeof al->sm[0]);
    memcpy(al->sm[1], al->sm[2], sizeof al->sm[1]);
    al->i++;
}

int sins_q_align_push(sins_q_align_t *al, const sins_q_sample_t *in)
{
    if (al == NULL || in == NULL) {
        return SINS_E_ARG;
    }
    if (al->n == 0u || al->j >= al->n) {
        return SINS_E_STATE;
    }
    int32_t x[6];
    for (int c = 0; c < 3; ++c) {
        x[c] = in->beta_rad[c];
        x[c + 3] = in->phi_rad[c];
    }
    /* |angle| >= 2^30 (4 rad): no instrument reads that; as a missing sample */
    int ok = !in->missing;
    for (int c = 0; c < 6; ++c) {
        ok = ok && x[c] < (INT32_C(1) << 30) && x[c] > -(INT32_C(1) << 30);
    }
    if (!ok) {
        al->bad = 1;
        for (int c = 0; c < 6; ++c) {
            x[c] = al->j > 0u ? al->ring[(al->j - 1u) % SINS_QA_RING][c] : 0;
        }
    }
    for (int c = 0; c < 6; ++c) { /* scatter on the raw angles */
        if (al->j >= 1u) {
            const int64_t d1 = (int64_t)x[c] - al->prev1[c];
            sat_add_u64(&al->s_d1sq[c], (uint64_t)(d1 * d1));
        }
        if (al->j >= 2u) {
            const int64_t d2 = (int64_t)x[c] - 2 * (int64_t)al->prev1[c] + al->prev2[c];
            al->s_d2[c] += d2;
            const uint64_t a2 = (uint64_t)abs64(d2); /* < 2^32: a2^2 < 2^64 */
            sat_add_u64(&al->s_d2sq[c], a2 * a2);
        }
        al->prev2[c] = al->prev1[c];
        al->prev1[c] = x[c];
    }
    memcpy(al->ring[al->j % SINS_QA_RING], x, sizeof x);
    al->j++;
    const uint32_t delay = al->ks - al->ks / 2u;
    if (al->j > delay) {
        process(al);
    }
    if (al->j == al->n) {
        for (uint32_t k = 0; k < SINS_QA_RING && al->i < al->n; ++k) {
            process(al);
        }
        return 1;
    }
    return 0;
}

/* ---- finish ------------------------------------------------------------------------------- */

/* sum over a range of exp(-[wT x] u) (W0_ref + d): Horner in the moments, orders 0..4 (Q36);
 * wT rad Q60 */
static void derot_sum(const int64_t wT[3], const int32_t ref[3], const int64_t *P,
                      const sins_qacc_t (*D)[3], int shift, int64_t out[3], int *sat)
{
    /* Bound: c = sum of u^m W0 (u^m <= 1 in Q30, |W0| < 2^31 in Q26, n <= 1.2e6 < 2^20.2
     * samples: 300 s at 4 kHz), so |c| < 2^61.2 per axis; |t| <= |wT| |x| with |wT| <= omega_ie T
     * (int32 Q40: < 2e-3 rad/s, so < 0.59 rad) gives |x| < 1.8 |c| (Horner, m = 4..0), within
     * int64 only by a small margin: both sums are saturated (*sat set), as the finish's others
     * (sat_add_i64 is the plain sum below the limit: bit-identical on every in-range input).
     * The bound is not reached: a force near the format's limit or a turn beyond 2 rad is
     * refused before this (al->sat), and at rest |W0| is g (the largest sums seen: |c| 2^59.5,
     * |t| 2^52.6); so no test drives the saturation. */
    int64_t x[3] = {0, 0, 0};
    for (int m = 4; m >= 0; --m) {
        int64_t t[3];
        vcross(wT, x, 60, t, sat);
        for (int j = 0; j < 3; ++j) {
            const int64_t c = sat_add_i64(D[m + shift][j].v, q_mul64(P[m + shift], ref[j], 20),
                                          sat); /* Q36 */
            x[j] = sat_add_i64(c, -(t[j] / (m + 1)), sat);
        }
    }
    memcpy(out, x, sizeof x);
}

static void refuse(sins_q_align_result_t *res, sins_align_reason_t r, int64_t value,
                   int64_t limit)
{
    res->status = SINS_ALIGN_REFUSED;
    res->reason = r;
    res->value = value;
    res->limit = limit;
}

/* per sample (rad, Q70) to per second (rad/s, Q40) */
static int64_t per_s(const sins_q_align_t *al, int64_t x, int *sat)
{
    return q_mul6464(x, al->inv_h, 62, sat);
}

/* Shepperd: q_body2launch of C = M^T, Q30, w >= 0 */
static void quat_from_M(const int64_t M[3][3], int32_t q[4], int *sat)
{
    const int64_t c00 = M[0][0], c11 = M[1][1], c22 = M[2][2];
    const int64_t c01 = M[1][0], c10 = M[0][1], c02 = M[2][0], c20 = M[0][2];
    const int64_t c12 = M[2][1], c21 = M[1][2];
    const int64_t tr = c00 + c11 + c22;
    int64_t v[4];
    int64_t s;
    if (tr > c00 && tr > c11 && tr > c22) {
        s = 2 * ((int64_t)q_isqrt((uint64_t)(Q60 + tr)) << 30);
        v[0] = s / 4;
        v[1] = q_muldiv(c21 - c12, Q60, s, sat);
        v[2] = q_muldiv(c02 - c20, Q60, s, sat);
        v[3] = q_muldiv(c10 - c01, Q60, s, sat);
    } else if (c00 >= c11 && c00 >= c22) {
        s = 2 * ((int64_t)q_isqrt((uint64_t)(Q60 + c00 - c11 - c22)) << 30);
        v[0] = q_muldiv(c21 - c12, Q60, s, sat);
        v[1] = s / 4;
        v[2] = q_muldiv(c01 + c10, Q60, s, sat);
        v[3] = q_muldiv(c02 + c20, Q60, s, sat);
    } else if (c11 >= c22) {
        s = 2 * ((int64_t)q_isqrt((uint64_t)(Q60 + c11 - c00 - c22)) << 30);
        v[0] = q_muldiv(c02 - c20, Q60, s, sat);
        v[1] = q_muldiv(c01 + c10, Q60, s, sat);
        v[2] = s / 4;
        v[3] = q_muldiv(c12 + c21, Q60, s, sat);
    } else {
        s = 2 * ((int64_t)q_isqrt((uint64_t)(Q60 + c22 - c00 - c11)) << 30);
        v[0] = q_muldiv(c10 - c01, Q60, s, sat);
        v[1] = q_muldiv(c02 + c20, Q60, s, sat);
        v[2] = q_muldiv(c12 + c21, Q60, s, sat);
        v[3] = s / 4;
    }
    const int64_t sg = v[0] < 0 ? -1 : 1;
    int64_t n2 = 0;
    for (int k = 0; k < 4; ++k) {
        n2 += q_mul6464(v[k], v[k], 60, sat);
    }
    const uint64_t nn = (uint64_t)q_isqrt((uint64_t)n2) << 30; /* Q60 */
    for (int k = 0; k < 4; ++k) {
        q[k] = q_sat32(q_muldiv(sg * v[k], INT64_C(1) << 30, (int64_t)nn, sat), sat);
    }
}

void sins_q_align_finish(sins_q_align_t *al, sins_q_align_result_t *res)
{
    if (res == NULL) {
        return;
    }
    memset(res, 0, sizeof *res);
    res->sigma_azimuth_rad = -1;
    if (al == NULL || al->n == 0u) {
        refuse(res, SINS_ALIGN_R_BAD_INPUT, 0, 0);
        return;
    }
    int sat = 0;
    const uint32_t n = al->n, last = n - 1u, ne = al->n_e;
    res->window_s = (int64_t)last * al->dt_s;
    if (al->j < n || al->i < n || al->bad) {
        refuse(res, SINS_ALIGN_R_BAD_INPUT, SHL(al->j, 40), SHL(n, 40));
        return;
    }
    if (al->sat & 1) { /* a force beyond +-32 m/s^2 or a block beyond its store: moving */
        refuse(res, SINS_ALIGN_R_ACCELERATION, INT64_MAX, QA_FORCE_MAG_TOL);
        return;
    }
    if (al->sat & 2) { /* a rate beyond 2 rad/s or a turn beyond 2 rad */
        refuse(res, SINS_ALIGN_R_ROTATION, INT64_MAX, SHL(QA_ROTATION_TOL, 10));
        return;
    }
    const int64_t g_plumb = (int64_t)q_norm3(al->f_L); /* Q40 */
    int64_t up_L[3], w_hv[3];
    vunit(al->f_L, up_L, &sat);
    const int64_t wl_up = vdot(al->w_L, up_L, 60, &sat); /* Q56 */
    for (int j = 0; j < 3; ++j) {
        w_hv[j] = al->w_L[j] - q_mul6464(wl_up, up_L[j], 60, &sat);
    }
    const int64_t w_h = (int64_t)q_norm3(w_hv); /* rad/s, Q56 */
    /* per-sample Earth rate in launch axes, rad, Q70 */
    int64_t w_Ls[3];
    for (int j = 0; j < 3; ++j) {
        w_Ls[j] = q_mul64(al->w_L[j], al->dt_s, 22);
    }

    /* scatter and quantum per instrument (Uncertainties in docs/alignment.md) */
    int64_t var_rate = 0;        /* (rad/s)^2, Q80 */
    int64_t var_still = 0, var_sway = 0; /* rad^2, Q90 */
    int64_t max_kf_sa = 0;       /* m/s^2, Q40 */
    int64_t sum_kf_sa2 = 0;      /* (m/s^2)^2, Q80 */
    const int64_t n_b = (int64_t)(n - ne);
    const int64_t rw3 = 3 * (int64_t)last - 4 * (int64_t)ne; /* 3 rw / dt */
    const int64_t fA = q_muldiv(rw3 > 3 ? rw3 : 3, Q60, 3 * n_b * n_b, &sat); /* dt rw/base^2 */
    const int64_t fC = q_muldiv(2 * al->inv_h2, INT64_C(1) << 44, (int64_t)ne * n_b * n_b, &sat);
    const int64_t dt2 = (int64_t)al->dt_s * al->dt_s; /* s^2, Q72 */
    const int64_t tau_l = (int64_t)al->n_lev * al->dt_s; /* s, Q36 */
    for (int k = 0; k < 3; ++k) {
        int64_t sig[2], bq[2]; /* rad, Q40 */
        for (int g = 0; g < 2; ++g) {
            const int ch = AX_GIMBAL(k) + 3 * g;
            const int64_t m2 = q_muldiv(al->s_d2[ch], INT64_C(1) << 28, (int64_t)(n - 2u), &sat);
            int64_t v2 = (int64_t)((al->s_d2sq[ch] > (uint64_t)INT64_MAX ? (uint64_t)INT64_MAX
                                                                          : al->s_d2sq[ch])
                                   / (n - 2u))
                       - q_mul6464(m2, m2, 56, &sat); /* Q56 */
            v2 = v2 > 0 ? v2 : 0;
            sig[g] = (int64_t)q_sqrt_shl((uint64_t)v2 / 6u, 24);
            const uint64_t d1 = al->s_d1sq[ch] / (n - 1u) / 2u;
            const int64_t dith = (int64_t)q_sqrt_shl(d1, 24); /* Q40 */
            /* b = (q/2) exp(-2 pi^2 (d/q)^2), q = 2^-18: d/q in Q30 is dith << 8 */
            if (dith >= (INT64_C(1) << 25)) { /* d > 4 q: exp(-316) */
                bq[g] = 0;
            } else {
                const int64_t r30 = dith << 8;
                const int64_t x = q_mul6464(q_mul6464(r30, r30, 30, &sat), QA_TWO_PI2, 30, &sat);
                bq[g] = q_rshr((int64_t)q_exp_neg(x) << 21, 30); /* 2^-19 rad in Q40 = 2^21 */
            }
        }
        const int32_t kw = al->gyro[k].kC;  /* Q24 */
        const int32_t kf = al->accel[k].kY; /* Q22 */
        const int64_t a0 = q_mul64(sig[0], kw, 14); /* kw sigma, rad/s Q50 */
        const int64_t b0 = q_mul64(bq[0], kw, 14);
        const int64_t kfs = q_mul64(sig[1], kf, 22); /* kf sigma_a, m/s^2 Q40 */
        const int64_t ka = q_muldiv(kfs, INT64_C(1) << 50, g_plumb, &sat); /* rad, Q50 */
        var_rate = sat_add_i64(var_rate, q_mul6464(q_mul6464(a0, a0, 20, &sat), fA, 60, &sat),
                               &sat);
        var_rate = sat_add_i64(var_rate, q_mul6464(b0, b0, 20, &sat), &sat);
        var_rate = sat_add_i64(var_rate, q_mul6464(q_mul6464(ka, ka, 20, &sat), fC, 60, &sat),
                               &sat);
        const int64_t la = q_muldiv(kfs, INT64_C(1) << 45, g_plumb, &sat);          /* Q45 */
        const int64_t lb = q_muldiv(q_mul64(bq[1], kf, 22), INT64_C(1) << 45, g_plumb, &sat);
        const int64_t lb2 = q_mul6464(lb, lb, 0, &sat);                            /* Q90 */
        const int64_t la2 = q_mul6464(la, la, 0, &sat);
        var_still = sat_add_i64(var_still, sat_add_i64(la2 / (int64_t)n, lb2, &sat), &sat);
        const int64_t g_rw = q_mul6464(q_mul6464(a0, a0, 20, &sat), /* Q80 x Q60 -> Q90 */
                                       q_muldiv(dt2, (int64_t)al->n_lev, INT64_C(3) << 12, &sat),
                                       50, &sat);
        const int64_t g_q = q_mul6464(b0, tau_l, 42, &sat); /* kw b tau_l / 2, Q45 */
        int64_t sway = sat_add_i64(la2 / (int64_t)al->n_lev, lb2, &sat);
        sway = sat_add_i64(sway, g_rw, &sat);
        sway = sat_add_i64(sway, q_mul6464(g_q, g_q, 0, &sat), &sat);
        var_sway = sat_add_i64(var_sway, sway, &sat);
        max_kf_sa = kfs > max_kf_sa ? kfs : max_kf_sa;
        sum_kf_sa2 = sat_add_i64(sum_kf_sa2, q_mul6464(kfs, kfs, 0, &sat), &sat);
    }
    const int64_t sigma_rate = (int64_t)q_isqrt((uint64_t)(var_rate / 3)); /* rad/s, Q40 */

    /* pass 1 (inertial b0), passes 2-4 de-rotated by the Earth rate */
    int64_t wT[3] = {0, 0, 0}, we_s[3] = {0, 0, 0}; /* rad Q60; rad per sample Q70 */
    int64_t f0[3], w_perp[3], mean[3];             /* Q40; Q70; Q40 */
    int64_t M0[3][3];
    for (int pass = 0; pass < 4; ++pass) {
        int64_t sa[3], sf[3], sl[3], v[3], c[3];
        derot_sum(wT, al->W0_ref, al->P_all, (const sins_qacc_t (*)[3])al->D_all, 0, sa, &sat);
        derot_sum(wT, al->W0_ref, al->P_first, (const sins_qacc_t (*)[3])al->D_first, 0, sf, &sat);
        derot_sum(wT, al->W0_ref, al->P_last, (const sins_qacc_t (*)[3])al->D_last, 0, sl, &sat);
        for (int j = 0; j < 3; ++j) {
            mean[j] = q_muldiv(sa[j], INT64_C(1) << 4, (int64_t)n, &sat);
            v[j] = q_muldiv(sl[j] - sf[j], INT64_C(1) << 24, (int64_t)ne * n_b, &sat); /* Q60 /sample */
            f0[j] = mean[j] - q_mul64(v[j], (int32_t)last, 21);
        }
        vcross(mean, v, 40, c, &sat); /* Q60 */
        const int64_t mm = vdot(mean, mean, 40, &sat); /* Q40 */
        if (pass == 0) {
            for (int j = 0; j < 3; ++j) {
                w_perp[j] = q_muldiv(c[j], INT64_C(1) << 50, mm, &sat);
            }
        } else if (!al->have_heading) {
            int64_t s[3], uf[3];
            for (int j = 0; j < 3; ++j) {
                s[j] = sat_add_i64(w_perp[j], q_muldiv(c[j], INT64_C(1) << 50, mm, &sat), &sat);
            }
            vunit(f0, uf, &sat);
            const int64_t mag = (int64_t)q_norm3(s);
            const int64_t dp = q_muldiv(vdot(c, uf, 60, &sat), INT64_C(1) << 50, mm, &sat);
            for (int j = 0; j < 3; ++j) {
                s[j] = sat_add_i64(s[j], -q_mul6464(dp, uf[j], 60, &sat), &sat);
            }
            vunit(s, w_perp, &sat);
            for (int j = 0; j < 3; ++j) {
                w_perp[j] = q_mul6464(w_perp[j], mag, 60, &sat);
            }
        }
        if (pass < 3) {
            triad(f0, w_perp, al->f_L, w_Ls, M0, &sat);
            mvec((const int64_t (*)[3])M0, w_Ls, we_s, &sat);
            for (int j = 0; j < 3; ++j) {
                wT[j] = q_mul64(we_s[j], (int32_t)last, 10);
            }
        }
    }
    int64_t up_b0[3];
    vunit(f0, up_b0, &sat);
    /* --- stationarity --- */
    const int64_t fmag = (int64_t)q_norm3(f0);
    if (abs64(fmag - g_plumb) > QA_FORCE_MAG_TOL) {
        refuse(res, SINS_ALIGN_R_ACCELERATION, fmag, g_plumb);
        return;
    }
    const int64_t nn3 = (int64_t)n * ((int64_t)n * n - 1); /* n (n^2 - 1) */
    {
        int64_t sa[3], su[3], slope[3]; /* Q36 sums; Q60 per sample */
        derot_sum(wT, al->W0_ref, al->P_all, (const sins_qacc_t (*)[3])al->D_all, 0, sa, &sat);
        derot_sum(wT, al->W0_ref, al->P_all, (const sins_qacc_t (*)[3])al->D_all, 1, su, &sat);
        for (int j = 0; j < 3; ++j) { /* 6 last (2 su - sa) / (n (n^2 - 1)) */
            slope[j] = q_muldiv(2 * su[j] - sa[j], (6 * (int64_t)last) << 24, nn3, &sat);
        }
        int64_t dev = 0;
        for (uint32_t b = 0; b < al->nblk; ++b) {
            const int64_t tb2 = 2 * (int64_t)(b * al->nb) + (int64_t)al->nb - 1; /* 2 tb, samples */
            int64_t x[3], rvd[3], t1[3], t2[3], r[3];
            for (int j = 0; j < 3; ++j) {
                x[j] = SHL(al->blk_W0[b][j], 40 - SINS_QA_BLK_W_FRAC)
                     + SHL(al->W0_ref[j], 14);
                rvd[j] = -q_mul6464(we_s[j], tb2, 11, &sat); /* rad Q60 */
            }
            vcross(rvd, x, 60, t1, &sat); /* exp([rvd x]) x to second order */
            vcross(rvd, t1, 60, t2, &sat);
            for (int j = 0; j < 3; ++j) {
                r[j] = x[j] + t1[j] + t2[j] / 2 - mean[j]
                     - q_mul6464(slope[j], tb2 - (int64_t)last, 21, &sat);
            }
            const int64_t rn = (int64_t)q_norm3(r);
            dev = rn > dev ? rn : dev;
        }
        const int64_t tol_b = QA_BLOCK_TOL
                            + q_muldiv(6 * max_kf_sa, INT64_C(1) << 16,
                                       (int64_t)q_sqrt_shl(al->nb, 32), &sat);
        if (dev > tol_b) {
            refuse(res, SINS_ALIGN_R_ACCELERATION, dev, tol_b);
            return;
        }
    }
    int64_t slope_rv[3]; /* rad per sample, Q70 */
    {
        int64_t slope_a[3], am[3];
        for (int j = 0; j < 3; ++j) {
            am[j] = q_muldiv(al->a_sum[j], 1, (int64_t)n, &sat); /* Q30 */
            const int64_t x = 2 * al->a_usum[j] - SHL(al->a_sum[j], 10); /* Q40 */
            slope_a[j] = q_muldiv(x, (6 * (int64_t)last) << 30, nn3, &sat); /* Q70 */
            slope_rv[j] = slope_a[j] - we_s[j];
        }
        int64_t exc = 0;
        for (uint32_t b = 0; b < al->nblk_r; ++b) {
            const int64_t tb2 = 2 * (int64_t)(b * al->nb_r) + (int64_t)rot_len(al, b) - 1;
            int64_t r[3];
            for (int j = 0; j < 3; ++j) {
                r[j] = SHL(al->blk_a[b][j], 30 - SINS_QA_BLK_A_FRAC) - am[j]
                     - q_mul6464(slope_a[j], tb2 - (int64_t)last, 41, &sat);
            }
            const int64_t e = (int64_t)q_norm3(r) + SHL(al->blk_dev[b], 30 - SINS_QA_BLK_A_FRAC);
            exc = e > exc ? e : exc;
        }
        if (exc > QA_ROTATION_TOL) {
            refuse(res, SINS_ALIGN_R_ROTATION, SHL(exc, 10), SHL(QA_ROTATION_TOL, 10));
            return;
        }
    }
    const int64_t tol_r = QA_RATE_TOL + 5 * sigma_rate; /* rad/s, Q40 */
    const int64_t w_v = per_s(al, vdot(slope_rv, up_b0, 60, &sat), &sat);
    if (abs64(w_v) > tol_r) {
        refuse(res, SINS_ALIGN_R_RATE, w_v, tol_r);
        return;
    }
    if (!al->have_heading) {
        const int64_t dwh = abs64(per_s(al, (int64_t)q_norm3(w_perp), &sat) - q_rshr(w_h, 16));
        if (dwh > tol_r) {
            refuse(res, SINS_ALIGN_R_RATE, dwh, tol_r);
            return;
        }
    }
    /* --- attitude: M_end = C_bT_b0 exp([w_e x] T) M0 --- */
    const int64_t sigma_az = q_muldiv(sigma_rate, INT64_C(1) << 56, w_h, &sat); /* rad, Q40 */
    triad(f0, w_perp, al->f_L, w_Ls, M0, &sat);
    int64_t we[3], R_e[3][3], R_b[3][3], R_bT[3][3], tmp[3][3], M_end[3][3];
    mvec((const int64_t (*)[3])M0, w_Ls, we, &sat);
    for (int j = 0; j < 3; ++j) {
        we[j] = q_mul64(we[j], (int32_t)last, 10); /* rad, Q60 */
    }
    rotvec_dcm(we, R_e, &sat);
    quat62_dcm(al->q, R_b, &sat);
    mtrans((const int64_t (*)[3])R_b, R_bT);
    mmul((const int64_t (*)[3])R_e, (const int64_t (*)[3])M0, tmp, &sat);
    mmul((const int64_t (*)[3])R_bT, (const int64_t (*)[3])tmp, M_end, &sat);
    /* level at the end from the tail: R_b^T (s0 + w_e x s1 + 1/2 w_e x (w_e x s2)) */
    int64_t up_b_end[3];
    {
        int64_t s[3][3], c1[3], c21[3], c2[3], v[3], w_e[3];
        for (int j = 0; j < 3; ++j) {
            w_e[j] = q_mul6464(we_s[j], al->inv_h, 46, &sat); /* rad/s, Q56 */
        }
        for (int m = 0; m < 3; ++m) {
            for (int j = 0; j < 3; ++j) {
                s[m][j] = al->D_lev[m][j].v + q_mul64(al->P_lev[m], al->W0_ref[j], 18); /* Q36 */
            }
        }
        vcross(w_e, s[1], 56, c1, &sat);
        vcross(w_e, s[2], 56, c21, &sat);
        vcross(w_e, c21, 56, c2, &sat);
        for (int j = 0; j < 3; ++j) {
            v[j] = s[0][j] + c1[j] + c2[j] / 2;
        }
        int64_t t[3];
        mvec((const int64_t (*)[3])R_bT, v, t, &sat);
        vunit(t, up_b_end, &sat);
    }
    int64_t var_lev = var_sway;
    {
        int still = 0;
        if (al->nblk >= 2u) {
            const int64_t nbk = (int64_t)al->nblk;
            const uint64_t sq = al->Wb_blk_sq / (uint64_t)nbk; /* Q52 */
            int64_t m[3];
            for (int j = 0; j < 3; ++j) {
                m[j] = q_muldiv(al->Wb_blk_sum[j], 1, nbk, &sat); /* Q26 */
            }
            const int64_t mm2 = q_mul6464(m[0], m[0], 0, &sat) + q_mul6464(m[1], m[1], 0, &sat)
                              + q_mul6464(m[2], m[2], 0, &sat);
            const int64_t spread2 = (int64_t)(sq > (uint64_t)INT64_MAX ? (uint64_t)INT64_MAX : sq)
                                  - mm2; /* Q52 */
            const int64_t still_tol = 3 * (int64_t)q_isqrt((uint64_t)(sum_kf_sa2 / (int64_t)al->nb))
                                    + QA_STILL_ABS; /* Q40 */
            const int64_t tol2 = q_mul6464(still_tol, still_tol, 28, &sat); /* Q52 */
            still = spread2 <= tol2;
        }
        res->still = still;
        if (still) {
            int64_t t[3];
            for (int j = 0; j < 3; ++j) {
                t[j] = q_muldiv(al->Wb_sum[j], INT64_C(1) << 14, (int64_t)n, &sat)
                     + SHL(al->Wb_ref[j], 14); /* Q40 */
            }
            vunit(t, up_b_end, &sat);
            var_lev = var_still;
        }
    }
    const int64_t sigma_level = (int64_t)q_isqrt((uint64_t)(var_lev / 3)); /* rad, Q45 */
    int64_t n_h[3], e_h[3];
    {
        int64_t t[3];
        for (int j = 0; j < 3; ++j) {
            t[j] = (j == 0 ? Q60 : 0) - q_mul6464(up_L[0], up_L[j], 60, &sat);
        }
        vunit(t, n_h, &sat);
        vcross(n_h, up_L, 60, e_h, &sat);
    }
    if (al->have_heading) {
        if (al->heading_bad || abs64(up_b_end[0]) > QA_VERTICAL_X_SIN) {
            refuse(res, SINS_ALIGN_R_GEOMETRY, q_rshr(abs64(up_b_end[0]), 20), QA_VERTICAL_X_SIN >> 20);
            return;
        }
        const int64_t sx = up_b_end[0];
        const int64_t ch = (int64_t)q_isqrt((uint64_t)(Q60 - q_mul6464(sx, sx, 60, &sat))) << 30;
        int32_t sn32, cs32;
        q_sincos(al->heading_rad, &sn32, &cs32);
        const int64_t cs = SHL(cs32, 30), sn = SHL(sn32, 30);
        int64_t x_L[3];
        const int64_t ex[3] = {Q60, 0, 0};
        for (int j = 0; j < 3; ++j) {
            x_L[j] = q_mul6464(sx, up_L[j], 60, &sat)
                   + q_mul6464(ch, q_mul6464(cs, n_h[j], 60, &sat) + q_mul6464(sn, e_h[j], 60, &sat),
                               60, &sat);
        }
        triad(up_b_end, ex, up_L, x_L, M_end, &sat);
        res->external_heading = 1;
        res->status = SINS_ALIGN_OK;
    } else {
        /* re-level: the smallest turn taking M_end up_L to up_b_end */
        int64_t a[3], ax[3];
        mvec((const int64_t (*)[3])M_end, up_L, a, &sat);
        vcross(a, up_b_end, 60, ax, &sat);
        const int64_t s_ax = (int64_t)q_norm3(ax);
        if (s_ax > 0) {
            const int64_t cth = vdot(a, up_b_end, 60, &sat);
            int64_t k; /* angle / s_ax, Q60 */
            if (s_ax < (Q60 >> 10) && cth > 0) { /* asin(s)/s = 1 + s^2/6 + 3 s^4/40 */
                const int64_t s2 = q_mul6464(s_ax, s_ax, 60, &sat);
                k = Q60 + s2 / 6 + 3 * q_mul6464(s2, s2, 60, &sat) / 40;
            } else {
                const int64_t ang = q_atan2(s_ax, cth, NULL); /* Q28 */
                k = q_muldiv(SHL(ang, 32), Q60, s_ax, &sat);
            }
            int64_t rv[3], R[3][3], Mn[3][3];
            for (int j = 0; j < 3; ++j) {
                rv[j] = q_mul6464(ax[j], k, 60, &sat);
            }
            rotvec_dcm(rv, R, &sat);
            mmul((const int64_t (*)[3])R, (const int64_t (*)[3])M_end, Mn, &sat);
            memcpy(M_end, Mn, sizeof Mn);
        }
        res->status = sigma_az > QA_AZ_UNCERTAIN ? SINS_ALIGN_UNCERTAIN : SINS_ALIGN_OK;
        res->sigma_azimuth_rad = sigma_az;
    }
    int64_t upb[3];
    mvec((const int64_t (*)[3])M_end, up_L, upb, &sat);
    {
        const int64_t yz[3] = {0, upb[1], upb[2]};
        res->level_pitch_rad = q_atan2(upb[0], (int64_t)q_norm3(yz), NULL);
        res->level_roll_rad = q_atan2(-upb[2], upb[1], NULL);
    }
    res->sigma_level_rad = sigma_level;
    if (sat) { /* an intermediate beyond its format: no attitude can be trusted */
        refuse(res, SINS_ALIGN_R_BAD_INPUT, 0, 0);
        return;
    }
    if (res->status == SINS_ALIGN_UNCERTAIN) {
        return;
    }
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            res->M_end[r][c] = q_sat32(q_rshr(M_end[r][c], 30), &sat);
        }
    }
    quat_from_M((const int64_t (*)[3])M_end, res->q_body2launch, &sat);
    {
        const int64_t m12[3] = {M_end[0][0], M_end[0][1], 0};
        res->pitch_rad = q_atan2(M_end[0][1], M_end[0][0], NULL);
        res->yaw_rad = q_atan2(-M_end[0][2], (int64_t)q_norm3(m12), NULL);
        res->roll_rad = q_atan2(M_end[1][2], M_end[2][2], NULL);
    }
    const int64_t xL[3] = {M_end[0][0], M_end[0][1], M_end[0][2]};
    res->heading_rad = q_atan2(vdot(xL, e_h, 60, &sat), vdot(xL, n_h, 60, &sat), NULL);
}
