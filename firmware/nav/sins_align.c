/*
 * sins_align.c - self-alignment at rest (sins_align.h; method and contract in docs/alignment.md).
 *
 * Per processed sample i (delayed by the smoothing's look-ahead):
 *   1. omega_ib, W by the dynamic inversion (sins_gyro_solve / sins_accel_solve) with the raw
 *      angles in the C beta, ky phi terms and the derivative terms from angles smoothed over
 *      20 ms (scipy uniform_filter1d, mode nearest; np.gradient one-sided at the ends), domega 0;
 *   2. C_b0_b by the trapezoidal quaternion increments exp(0.5 (w_{i-1} + w_i) dt);
 *   3. W0 = C_b0_b W; moment sums of u^m (W0 - W0_ref), u = t/T, over the window and its end
 *      segments, 1 s block means, the body-axis sums, the rotation vector's sums; per instrument
 *      the sums of D1 x^2, D2 x, D2 x^2 on the raw angles (scatter and dither).
 * sins_align_finish: the passes of sim/align.py on the sums, G = exp(-[w_e x] t) W0 applied as
 * sum_m (-[w_e T x])^m / m! sum u^m W0 (Horner).
 */
#include "sins_align.h"

#include <string.h>

#if defined(SINS_REAL_FLOAT) && SINS_REAL_FLOAT
#define AL_EXP sins_expf                 /* sins_math.c: no libm in the float build */
#define AL_ASIN(x) sins_atan2f((x), sqrtf((1.0f - (x)) * (1.0f + (x)))) /* |x| <= 1 */
#else
#define AL_EXP exp
#define AL_ASIN asin
#endif

#define AL_PI SINS_R(3.14159265358979323846)
#define AL_QUANTUM_RAD SINS_R(3.814697265625e-6)   /* 2^-18 */
#define AL_SMOOTH_S 0.02
#define AL_LEVEL_S 2.0
#define AL_STILL_K SINS_R(3.0)
#define AL_STILL_ABS_MPS2 SINS_R(1e-6)
#define AL_AZ_UNCERTAIN_RAD SINS_R(0.0872664625997164788)   /* 5 deg */
#define AL_END_FRACTION 0.1
#define AL_FORCE_MAG_TOL SINS_R(0.05)
#define AL_BLOCK_TOL SINS_R(0.02)
#define AL_ROTATION_TOL SINS_R(0.00872664625997164788)      /* 0.5 deg */
#define AL_RATE_TOL SINS_R(1.0e-5)
#define AL_VERTICAL_X_SIN SINS_R(0.999)

/* instrument i: input axis i, cross axis i+1, gimbal (output) axis i+2 (sins.h) */
#define AL_GIMBAL(i) (((i) + 2) % 3)

#define AL_BLK_W_LSB SINS_R(1e-5)   /* m/s^2 */
#define AL_BLK_A_LSB SINS_R(2e-6)   /* rad */

#if defined(__GNUC__)
#define AL_NOINLINE __attribute__((noinline))
#else
#define AL_NOINLINE
#endif

static int16_t enc16(sins_real_t x, sins_real_t lsb)
{
    const sins_real_t v = x / lsb;
    if (!(v < SINS_R(32767.0))) { /* NaN too: beyond every limit */
        return INT16_MAX;
    }
    if (v < SINS_R(-32767.0)) {
        return -INT16_MAX;
    }
    return (int16_t)(v + (v >= SINS_R(0.0) ? SINS_R(0.5) : SINS_R(-0.5)));
}

/* floor of a non-negative x, saturated at 2^32 - 1 (no libm: the MCU image links none) */
static double floor_pos(double x)
{
    return (x < 4294967295.0) ? (double)(uint32_t)x : 4294967295.0;
}

/* Python's round() of a non-negative value: half to even. */
static uint32_t round_half_even(double x)
{
    const double f = floor_pos(x);
    const double d = x - f;
    uint32_t r = (uint32_t)f;
    if (d > 0.5 || (d == 0.5 && (r % 2u) == 1u)) {
        r++;
    }
    return r;
}

static void v3_unit(sins_real_t v[3])
{
    const sins_real_t n = SINS_SQRT(sins_v3_dot(v, v));
    if (n > SINS_R(0.0)) {
        for (int j = 0; j < 3; ++j) {
            v[j] /= n;
        }
    }
}

static sins_real_t v3_norm(const sins_real_t v[3]) { return SINS_SQRT(sins_v3_dot(v, v)); }

/* q v q* for a unit quaternion (w, x, y, z): v + 2 u x (u x v + s v). */
static void quat_rot(const sins_real_t q[4], const sins_real_t v[3], sins_real_t out[3])
{
    const sins_real_t u[3] = {q[1], q[2], q[3]};
    sins_real_t t[3], c[3];
    sins_v3_cross(t, u, v);
    for (int j = 0; j < 3; ++j) {
        t[j] += q[0] * v[j];
    }
    sins_v3_cross(c, u, t);
    for (int j = 0; j < 3; ++j) {
        out[j] = v[j] + SINS_R(2.0) * c[j];
    }
}

/* exp of a rotation vector as a quaternion */
static void quat_exp(const sins_real_t rv[3], sins_real_t q[4])
{
    const sins_real_t ang = v3_norm(rv);
    sins_real_t k;
    if (ang > SINS_R(1e-12)) {
        k = SINS_SIN(SINS_R(0.5) * ang) / ang;
    } else {
        k = SINS_R(0.5) - ang * ang / SINS_R(48.0);
    }
    q[0] = SINS_COS(SINS_R(0.5) * ang);
    q[1] = k * rv[0];
    q[2] = k * rv[1];
    q[3] = k * rv[2];
}

/* DCM R with R v = q v q* */
static void quat_mat(const sins_real_t q[4], sins_m3_t *R) { sins_quat_to_dcm(R, q); }

static void m3_mul(sins_m3_t *out, const sins_m3_t *A, const sins_m3_t *B)
{
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            out->m[r][c] = A->m[r][0] * B->m[0][c] + A->m[r][1] * B->m[1][c]
                         + A->m[r][2] * B->m[2][c];
        }
    }
}

/* TRIAD: M with M r1 = b1 (directions), M r2 in the plane of b1, b2 (sim/align.py triad). */
static void triad(const sins_real_t b1[3], const sins_real_t b2[3], const sins_real_t r1[3],
                  const sins_real_t r2[3], sins_m3_t *M)
{
    sins_real_t e1[3], e2[3], e3[3], f1[3], f2[3], f3[3];
    sins_v3_copy(e1, b1);
    v3_unit(e1);
    sins_v3_cross(e2, b1, b2);
    v3_unit(e2);
    sins_v3_cross(e3, e1, e2);
    sins_v3_copy(f1, r1);
    v3_unit(f1);
    sins_v3_cross(f2, r1, r2);
    v3_unit(f2);
    sins_v3_cross(f3, f1, f2);
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            M->m[r][c] = e1[r] * f1[c] + e2[r] * f2[c] + e3[r] * f3[c];
        }
    }
}

/* n: XC projected on the local horizontal, e = n x up */
static void horizontal_basis(const sins_real_t up_L[3], sins_real_t n[3], sins_real_t e[3])
{
    for (int j = 0; j < 3; ++j) {
        n[j] = (j == 0 ? SINS_R(1.0) : SINS_R(0.0)) - up_L[0] * up_L[j];
    }
    v3_unit(n);
    sins_v3_cross(e, n, up_L);
}

const char *sins_align_reason_name(sins_align_reason_t r)
{
    static const char *const names[] = {"ok", "bad_input", "acceleration", "rotation", "rate",
                                        "geometry"};
    const unsigned u = (unsigned)r;
    return u < 6u ? names[u] : "?";
}

int sins_align_init(sins_align_t *al, const sins_config_t *cfg, double window_s, int have_heading,
                    double heading_rad)
{
    if (al == NULL || cfg == NULL) {
        return SINS_E_ARG;
    }
    if (sins_config_check(cfg) != SINS_OK || !(window_s > 0.0)
        || window_s > (double)SINS_ALIGN_MAX_S) {
        return SINS_E_CONFIG;
    }
    memset(al, 0, sizeof *al);
    const double dt = (double)cfg->dt_s;
    const double nd = floor_pos(window_s / dt + 0.05) + 1.0;
    if (nd < (double)SINS_ALIGN_MIN_SAMPLES) {
        return SINS_E_CONFIG;
    }
    al->p = cfg->params;
    al->dt_s = cfg->dt_s;
    al->n = (uint32_t)nd;
    al->have_heading = have_heading ? 1 : 0;
    al->heading_rad = (sins_real_t)heading_rad;
    if (have_heading && !(heading_rad == heading_rad && heading_rad - heading_rad == 0.0)) {
        al->heading_bad = 1; /* geometry: a non-finite heading */
    }
    uint32_t ne = round_half_even(AL_END_FRACTION * nd);
    al->n_e = ne < 2u ? 2u : ne;
    const uint32_t nb = round_half_even(1.0 / dt);
    al->nb = nb < 1u ? 1u : nb;
    al->nblk = al->n / al->nb;
    if (al->nblk > SINS_ALIGN_MAX_BLOCKS) {
        al->nblk = SINS_ALIGN_MAX_BLOCKS;
    }
    /* rotation blocks: nb doubled until at most SINS_ALIGN_ROT_BLOCKS (n < 2^21: <= 21 times) */
    al->nb_r = al->nb;
    al->nblk_r = al->nblk;
    for (int k = 0; k < 32 && al->nblk_r > SINS_ALIGN_ROT_BLOCKS; ++k) {
        al->nb_r *= 2u;
        al->nblk_r = al->n / al->nb_r;
    }
    uint32_t nl = round_half_even(AL_LEVEL_S / dt);
    nl = nl < 2u ? 2u : nl;
    al->n_lev = nl > al->n ? al->n : nl;
    const uint32_t ks = round_half_even(AL_SMOOTH_S / dt);
    al->ks = ks < 1u ? 1u : ks;
    /* references at the launch point: the plumb line -(g - w x (w x P)) and the Earth rate */
    sins_m3_t M_CO;
    sins_real_t P[3], g[3], w[3] = {SINS_R(0.0), SINS_R(0.0), cfg->earth.omega_ie_radps};
    sins_real_t wp[3], wwp[3], f_pc[3];
    sins_earth_launch_axes(cfg->lat_rad, cfg->lon_rad, cfg->azimuth_rad, &M_CO);
    sins_earth_launch_origin(&cfg->earth, cfg->lat_rad, cfg->lon_rad, cfg->alt_m, P);
    sins_earth_gravity(&cfg->earth, P, g);
    sins_v3_cross(wp, w, P);
    sins_v3_cross(wwp, w, wp);
    for (int j = 0; j < 3; ++j) {
        f_pc[j] = -(g[j] - wwp[j]);
    }
    sins_m3t_mul_v3(al->f_L, &M_CO, f_pc);
    sins_m3t_mul_v3(al->w_L, &M_CO, w);
    al->q[0] = SINS_R(1.0);
    return SINS_OK;
}

uint32_t sins_align_window_samples(const sins_align_t *al) { return al != NULL ? al->n : 0u; }

/* raw channel c of sample r, clamped to the window (mode nearest) */
static sins_real_t raw_at(const sins_align_t *al, int64_t r, int c)
{
    if (r < 0) {
        r = 0;
    }
    if (r > (int64_t)al->j - 1) {
        r = (int64_t)al->j - 1;
    }
    return al->ring[(uint32_t)r % SINS_ALIGN_RING][c];
}

/* smoothed angles at sample s: mean of raw[s - ks/2 .. s - ks/2 + ks - 1] */
static void smooth_at(const sins_align_t *al, int64_t s, sins_real_t out[6])
{
    const int64_t lo = s - (int64_t)(al->ks / 2u);
    for (int c = 0; c < 6; ++c) {
        sins_real_t acc = SINS_R(0.0);
        for (uint32_t k = 0; k < al->ks; ++k) {
            acc += raw_at(al, lo + (int64_t)k, c);
        }
        out[c] = acc / (sins_real_t)al->ks;
    }
}

static void accv(sins_acc_t a[3], const sins_real_t v[3], sins_real_t s)
{
    for (int j = 0; j < 3; ++j) {
        sins_acc_add(&a[j], s * v[j]);
    }
}

static void accval(const sins_acc_t a[3], sins_real_t v[3])
{
    for (int j = 0; j < 3; ++j) {
        v[j] = sins_acc_value(&a[j]);
    }
}

/* rotation vector of a unit quaternion (sign of w taken positive) */
static void quat_rotvec(const sins_real_t q[4], sins_real_t rv[3])
{
    const sins_real_t sgn = q[0] < SINS_R(0.0) ? SINS_R(-1.0) : SINS_R(1.0);
    const sins_real_t u[3] = {q[1], q[2], q[3]};
    const sins_real_t s = v3_norm(u);
    if (!(s > SINS_R(0.0))) {
        sins_v3_set(rv, SINS_R(0.0), SINS_R(0.0), SINS_R(0.0));
        return;
    }
    const sins_real_t ang = SINS_R(2.0) * SINS_ATAN2(s, SINS_FABS(q[0]));
    for (int j = 0; j < 3; ++j) {
        rv[j] = sgn * ang * u[j] / s;
    }
}

/* Samples in rotation block b: nb_r, the last block also the window's rest (n - nblk_r nb_r <
 * nb_r: a motion there is judged too; the rest was left out, up to 7.75 s at 263.75 s). */
static uint32_t rot_len(const sins_align_t *al, uint32_t b)
{
    return (b + 1u < al->nblk_r) ? al->nb_r : al->n - b * al->nb_r;
}

/* Processes sample i = al->i (the smoothed window sm[] is current). Out of line: its frame never
 * stacks on sins_align_finish's (the MCU's stack budget). */
AL_NOINLINE static void process(sins_align_t *al)
{
    const uint32_t i = al->i;
    const uint32_t last = al->n - 1u;
    const sins_real_t dt = al->dt_s;
    /* smoothed values at i + 1 */
    if (i == 0u) {
        smooth_at(al, 0, al->sm[1]);
    }
    if (i < last) {
        smooth_at(al, (int64_t)i + 1, al->sm[2]);
    }
    sins_angles_t *ap = &al->angles; /* in the state, off the (budgeted) stack */
    for (int c = 0; c < 3; ++c) {
        for (int g = 0; g < 2; ++g) {
            const int ch = c + 3 * g;
            sins_real_t d1, d2;
            if (i == 0u) {
                d1 = (al->sm[2][ch] - al->sm[1][ch]) / dt;
                d2 = SINS_R(0.0);
            } else if (i == last) {
                d1 = (al->sm[1][ch] - al->sm[0][ch]) / dt;
                d2 = SINS_R(0.0);
            } else {
                d1 = (al->sm[2][ch] - al->sm[0][ch]) / (SINS_R(2.0) * dt);
                d2 = (al->sm[2][ch] - SINS_R(2.0) * al->sm[1][ch] + al->sm[0][ch]) / (dt * dt);
            }
            const sins_real_t x = raw_at(al, (int64_t)i, ch);
            if (g == 0) {
                ap->beta[c] = x;
                ap->beta_d[c] = d1;
                ap->beta_dd[c] = d2;
            } else {
                ap->phi[c] = x;
                ap->phi_d[c] = d1;
                ap->phi_dd[c] = d2;
            }
        }
    }
    static const sins_real_t zero3[3] = {SINS_R(0.0), SINS_R(0.0), SINS_R(0.0)};
    sins_real_t w[3], W[3];
    sins_v3_copy(w, al->omega);
    if (sins_gyro_solve(&al->p, SINS_MODEL_DYNAMIC, ap, SINS_R(0.0), zero3, 8u,
                        SINS_R(4.0) * SINS_REAL_EPS * SINS_R(10.0), w) == -2) { /* -1: bound hit,
                                                              * the last iterate converged far */
        al->bad = 1;
    }
    /* the I domega_g term of eq. (2) with the step's backward difference of the rate (its mean
     * over any range telescopes to the end values: no noise gain in the sums) */
    sins_real_t dw[3];
    for (int j = 0; j < 3; ++j) {
        dw[j] = (i > 0u) ? (w[j] - al->omega_prev[j]) / dt : SINS_R(0.0);
    }
    int stuck = 0;
    sins_v3_copy(W, zero3);
    if (sins_accel_solve(&al->p, SINS_MODEL_DYNAMIC, ap, dw, SINS_R(1e-30), SINS_R(0.0), W,
                         &stuck) != 0) {
        al->bad = 1;
    }
    if (!sins_v3_isfinite(w) || !sins_v3_isfinite(W)) {
        al->bad = 1;
        sins_v3_copy(w, zero3);
        sins_v3_copy(W, zero3);
    }
    /* C_b0_b: q_i = q_{i-1} exp(0.5 (w_{i-1} + w_i) dt) */
    if (i > 0u) {
        sins_real_t rv[3], inc[4], qn[4];
        for (int j = 0; j < 3; ++j) {
            /* the gimbal term B_j domega_g of eq. (1), integrated over the step: the rate was
             * solved with domega = 0; its integral is the change of omega_g (telescoping, so
             * the raw difference carries no noise into the attitude beyond one step's) */
            const int g = AL_GIMBAL(j);
            rv[j] = SINS_R(0.5) * (al->omega_prev[j] + w[j]) * dt
                  - al->p.gyro[j].B / al->p.gyro[j].H * (w[g] - al->omega_prev[g]);
        }
        quat_exp(rv, inc);
        sins_quat_mul(qn, al->q, inc);
        sins_real_t nn = SINS_SQRT(qn[0] * qn[0] + qn[1] * qn[1] + qn[2] * qn[2] + qn[3] * qn[3]);
        for (int j = 0; j < 4; ++j) {
            al->q[j] = qn[j] / nn;
        }
    }
    sins_v3_copy(al->omega_prev, w);
    sins_v3_copy(al->omega, w);
    sins_real_t W0[3], d[3], db[3], rvec[3];
    quat_rot(al->q, W, W0);
    if (i == 0u) {
        sins_v3_copy(al->W0_ref, W0);
        sins_v3_copy(al->Wb_ref, W);
    }
    for (int j = 0; j < 3; ++j) {
        d[j] = W0[j] - al->W0_ref[j];
        db[j] = W[j] - al->Wb_ref[j];
    }
    /* moments over the window, the end segments and the level tail */
    const sins_real_t u = (sins_real_t)i / (sins_real_t)last;
    sins_real_t um = SINS_R(1.0);
    const int first = (i < al->n_e), lastseg = (i >= al->n - al->n_e);
    for (int m = 0; m < SINS_ALIGN_MOM; ++m) {
        al->P_all[m] += um;
        accv(al->D_all[m], d, um);
        if (first) {
            al->P_first[m] += um;
            accv(al->D_first[m], d, um);
        }
        if (lastseg) {
            al->P_last[m] += um;
            accv(al->D_last[m], d, um);
        }
        um *= u;
    }
    if (i >= al->n - al->n_lev) {
        const sins_real_t s = (sins_real_t)(last - i) * dt;
        sins_real_t sm = SINS_R(1.0);
        for (int m = 0; m < 3; ++m) {
            al->P_lev[m] += sm;
            accv(al->D_lev[m], d, sm);
            sm *= s;
        }
    }
    accv(al->Wb_sum, db, SINS_R(1.0));
    quat_rotvec(al->q, rvec);
    accv(al->a_sum, rvec, SINS_R(1.0));
    accv(al->a_usum, rvec, u);
    /* rotation blocks: nblk_r of nb_r samples, the last one taking the window's rest */
    if (al->nblk_r > 0u) {
        const uint32_t b0 = i / al->nb_r;
        const uint32_t br = (b0 < al->nblk_r) ? b0 : al->nblk_r - 1u;
        if (al->blk_n_r == 0u) {
            sins_v3_copy(al->cur_a0, rvec);
            al->cur_dev = SINS_R(0.0);
        }
        sins_real_t da[3];
        for (int j = 0; j < 3; ++j) {
            al->cur_a[j] += rvec[j];
            da[j] = rvec[j] - al->cur_a0[j];
        }
        const sins_real_t dn = v3_norm(da);
        al->cur_dev = dn > al->cur_dev ? dn : al->cur_dev;
        if (++al->blk_n_r == rot_len(al, br)) {
            const sins_real_t inv = SINS_R(1.0) / (sins_real_t)al->blk_n_r;
            for (int j = 0; j < 3; ++j) {
                al->blk_a[br][j] = enc16(al->cur_a[j] * inv, AL_BLK_A_LSB);
            }
            al->blk_dev[br] = enc16(al->cur_dev, AL_BLK_A_LSB);
            sins_v3_set(al->cur_a, SINS_R(0.0), SINS_R(0.0), SINS_R(0.0));
            al->blk_n_r = 0u;
        }
    }
    /* 1 s blocks (the first nblk nb samples) */
    const uint32_t b = i / al->nb;
    if (b < al->nblk) {
        for (int j = 0; j < 3; ++j) {
            al->cur_W0[j] += d[j];
            al->cur_Wb[j] += db[j];
        }
        if (++al->blk_n == al->nb) {
            sins_real_t mb[3];
            const sins_real_t inv = SINS_R(1.0) / (sins_real_t)al->nb;
            for (int j = 0; j < 3; ++j) {
                al->blk_W0[b][j] = enc16(al->cur_W0[j] * inv, AL_BLK_W_LSB);
                mb[j] = al->cur_Wb[j] * inv;
            }
            if (b == 0u) {
                sins_v3_copy(al->Wb_blk0, mb);
            }
            for (int j = 0; j < 3; ++j) {
                mb[j] -= al->Wb_blk0[j];
            }
            accv(al->Wb_blk_sum, mb, SINS_R(1.0));
            sins_acc_add(&al->Wb_blk_sq, sins_v3_dot(mb, mb));
            sins_v3_set(al->cur_W0, SINS_R(0.0), SINS_R(0.0), SINS_R(0.0));
            sins_v3_set(al->cur_Wb, SINS_R(0.0), SINS_R(0.0), SINS_R(0.0));
            al->blk_n = 0u;
        }
    }
    /* roll the smoothed window */
    memcpy(al->sm[0], al->sm[1], sizeof al->sm[0]);
    memcpy(al->sm[1], al->sm[2], sizeof al->sm[1]);
    al->i++;
}

int sins_align_push(sins_align_t *al, const sins_sample_t *in)
{
    if (al == NULL || in == NULL) {
        return SINS_E_ARG;
    }
    if (al->n == 0u || al->j >= al->n) {
        return SINS_E_STATE;
    }
    sins_real_t x[6];
    for (int c = 0; c < 3; ++c) {
        x[c] = in->beta_rad[c];
        x[c + 3] = in->phi_rad[c];
    }
    int finite = !in->missing;
    for (int c = 0; c < 6; ++c) {
        finite = finite && SINS_ISFINITE(x[c]);
    }
    if (!finite) {
        al->bad = 1;
        for (int c = 0; c < 6; ++c) { /* keep the arithmetic finite: hold the last sample */
            x[c] = al->j > 0u ? al->ring[(al->j - 1u) % SINS_ALIGN_RING][c] : SINS_R(0.0);
        }
    }
    /* scatter on the raw angles (instrument order: the gimbal-axis channels) */
    for (int c = 0; c < 6; ++c) {
        if (al->j >= 1u) {
            const sins_real_t d1 = x[c] - al->prev1[c];
            sins_acc_add(&al->s_d1sq[c], d1 * d1);
        }
        if (al->j >= 2u) {
            const sins_real_t d2 = x[c] - SINS_R(2.0) * al->prev1[c] + al->prev2[c];
            sins_acc_add(&al->s_d2[c], d2);
            sins_acc_add(&al->s_d2sq[c], d2 * d2);
        }
        al->prev2[c] = al->prev1[c];
        al->prev1[c] = x[c];
    }
    memcpy(al->ring[al->j % SINS_ALIGN_RING], x, sizeof x);
    al->j++;
    const uint32_t delay = al->ks - al->ks / 2u; /* look-ahead of the smoothed difference */
    if (al->j > delay) {
        process(al);
    }
    if (al->j == al->n) { /* the look-ahead's tail, with the last sample repeated (nearest) */
        for (uint32_t k = 0; k < SINS_ALIGN_RING && al->i < al->n; ++k) {
            process(al);
        }
        return 1;
    }
    return 0;
}

/* sum over a range of exp(-[w T x] u) (W0_ref + d): Horner in the moments, orders 0..4,
 * moments offset by `shift` (1: the sums of u G) */
static void derot_sum(const sins_real_t wT[3], const sins_real_t ref[3], const sins_real_t *P,
                      sins_acc_t (*D)[3], int shift, sins_real_t out[3])
{
    sins_real_t x[3] = {SINS_R(0.0), SINS_R(0.0), SINS_R(0.0)};
    for (int m = 4; m >= 0; --m) {
        sins_real_t c[3], t[3];
        accval(D[m + shift], c);
        for (int j = 0; j < 3; ++j) {
            c[j] += P[m + shift] * ref[j];
        }
        /* x = c + (-wT) x x / (m + 1) */
        sins_v3_cross(t, wT, x);
        for (int j = 0; j < 3; ++j) {
            x[j] = c[j] - t[j] / (sins_real_t)(m + 1);
        }
    }
    sins_v3_copy(out, x);
}

static void refuse(sins_align_result_t *res, sins_align_reason_t r, sins_real_t value,
                   sins_real_t limit)
{
    res->status = SINS_ALIGN_REFUSED;
    res->reason = r;
    res->value = (double)value;
    res->limit = (double)limit;
}

static sins_real_t quantum_bias(sins_real_t dither)
{
    const sins_real_t r = dither / AL_QUANTUM_RAD;
    return SINS_R(0.5) * AL_QUANTUM_RAD * AL_EXP(SINS_R(-2.0) * AL_PI * AL_PI * r * r);
}

typedef sins_align_fin_t al_fin_t; /* what the finish's phases share (sins_align.h) */

#if defined(__GNUC__)
#define AL_NOINLINE __attribute__((noinline))
#else
#define AL_NOINLINE
#endif

/* scatter and quantum per instrument: the rate's and the level's variances */
static AL_NOINLINE void fin_scatter(const sins_align_t *al, al_fin_t *f)
{
    const uint32_t n = al->n;
    const sins_real_t dt = f->dt, T = f->T, nr = f->nr, ner = f->ner, base = f->base;
    const sins_real_t g_plumb = f->g_plumb;
    /* scatter and quantum per instrument i (angle channel of its gimbal axis) */
    sins_real_t var_rate = SINS_R(0.0), var_lev_still = SINS_R(0.0), var_lev_sway = SINS_R(0.0);
    sins_real_t max_kf_sa = SINS_R(0.0), sum_kf_sa2 = SINS_R(0.0);
    const sins_real_t tau_e = ner * dt;
    const sins_real_t tau_l = (sins_real_t)al->n_lev * dt;
    sins_real_t rw = T - SINS_R(4.0) * tau_e / SINS_R(3.0);
    rw = rw > dt ? rw : dt;
    for (int i = 0; i < 3; ++i) {
        sins_real_t sig[2], bq[2];
        for (int g = 0; g < 2; ++g) {
            const int ch = AL_GIMBAL(i) + 3 * g;
            const sins_real_t n2 = (sins_real_t)(n - 2u), n1 = (sins_real_t)(n - 1u);
            const sins_real_t m2 = sins_acc_value(&al->s_d2[ch]) / n2;
            sins_real_t v2 = sins_acc_value(&al->s_d2sq[ch]) / n2 - m2 * m2;
            v2 = v2 > SINS_R(0.0) ? v2 : SINS_R(0.0);
            sig[g] = SINS_SQRT(v2 / SINS_R(6.0));
            const sins_real_t dith = SINS_SQRT(sins_acc_value(&al->s_d1sq[ch]) / n1 / SINS_R(2.0));
            bq[g] = quantum_bias(dith);
        }
        const sins_real_t kw = al->p.gyro[i].C / al->p.gyro[i].H;
        const sins_real_t kf = al->p.accel[i].ky / (al->p.accel[i].m * al->p.accel[i].L);
        const sins_real_t ka = kf * sig[1] / g_plumb;
        var_rate += kw * kw * (sig[0] * sig[0] * dt * rw / (base * base) + bq[0] * bq[0])
                  + SINS_R(2.0) * ka * ka / (ner * base * base);
        var_lev_still += kf * kf * (sig[1] * sig[1] / nr + bq[1] * bq[1]) / (g_plumb * g_plumb);
        var_lev_sway += kf * kf * (sig[1] * sig[1] / (sins_real_t)al->n_lev + bq[1] * bq[1])
                            / (g_plumb * g_plumb)
                      + kw * kw * (sig[0] * sig[0] * dt * tau_l / SINS_R(3.0)
                                   + (bq[0] * tau_l / SINS_R(2.0)) * (bq[0] * tau_l / SINS_R(2.0)));
        max_kf_sa = kf * sig[1] > max_kf_sa ? kf * sig[1] : max_kf_sa;
        sum_kf_sa2 += kf * sig[1] * kf * sig[1];
    }
    f->sigma_rate = SINS_SQRT(var_rate / SINS_R(3.0));
    f->var_lev_still = var_lev_still;
    f->var_lev_sway = var_lev_sway;
    f->max_kf_sa = max_kf_sa;
    f->sum_kf_sa2 = sum_kf_sa2;
}

/* pass 1 (inertial b0), passes 2-4 de-rotated by the Earth rate: f0, w_perp, mean, w_e */
static AL_NOINLINE void fin_passes(sins_align_t *al, al_fin_t *f)
{
    const sins_real_t T = f->T, nr = f->nr, ner = f->ner, tau_mean = f->tau_mean, base = f->base;
    sins_real_t *wT = f->wT, *f0 = f->f0, *w_perp = f->w_perp, *mean = f->mean;
    sins_m3_t M0;
    for (int j = 0; j < 3; ++j) {
        wT[j] = SINS_R(0.0);
    }
    for (int pass = 0; pass < 4; ++pass) {
        sins_real_t sa[3], sf[3], sl[3], v[3], c[3];
        derot_sum(wT, al->W0_ref, al->P_all, al->D_all, 0, sa);
        derot_sum(wT, al->W0_ref, al->P_first, al->D_first, 0, sf);
        derot_sum(wT, al->W0_ref, al->P_last, al->D_last, 0, sl);
        for (int j = 0; j < 3; ++j) {
            mean[j] = sa[j] / nr;
            v[j] = (sl[j] / ner - sf[j] / ner) / base;
            f0[j] = mean[j] - v[j] * tau_mean;
        }
        sins_v3_cross(c, mean, v);
        const sins_real_t mm = sins_v3_dot(mean, mean);
        if (pass == 0) {
            for (int j = 0; j < 3; ++j) {
                w_perp[j] = c[j] / mm;
            }
        } else if (!al->have_heading) {
            sins_real_t s[3], uf[3];
            for (int j = 0; j < 3; ++j) {
                s[j] = w_perp[j] + c[j] / mm;
            }
            sins_v3_copy(uf, f0);
            v3_unit(uf);
            const sins_real_t mag = v3_norm(s);
            const sins_real_t dp = sins_v3_dot(c, uf) / mm;
            for (int j = 0; j < 3; ++j) {
                w_perp[j] = s[j] - dp * uf[j];
            }
            v3_unit(w_perp);
            for (int j = 0; j < 3; ++j) {
                w_perp[j] *= mag;
            }
        }
        if (pass < 3) {
            sins_real_t we[3];
            triad(f0, w_perp, al->f_L, al->w_L, &M0);
            sins_m3_mul_v3(we, &M0, al->w_L);
            for (int j = 0; j < 3; ++j) {
                wT[j] = we[j] * T;
            }
        }
    }
    sins_v3_copy(f->up_b0, f0);
    v3_unit(f->up_b0);
    for (int j = 0; j < 3; ++j) {
        f->w_e[j] = wT[j] / T;
    }
}

/* the blocks of G about their line: 0, or refused (acceleration) */
static AL_NOINLINE int fin_blocks(sins_align_t *al, const al_fin_t *f, sins_align_result_t *res)
{
    const sins_real_t dt = f->dt, T = f->T, nr = f->nr, tau_mean = f->tau_mean;
    const sins_real_t max_kf_sa = f->max_kf_sa;
    const sins_real_t *wT = f->wT, *mean = f->mean, *w_e = f->w_e;
    /* blocks of G about its least-squares line: slope = (tc . G)/(tc . tc) */
    {
        sins_real_t sa[3], su[3], slope[3];
        derot_sum(wT, al->W0_ref, al->P_all, al->D_all, 0, sa);
        derot_sum(wT, al->W0_ref, al->P_all, al->D_all, 1, su);
        const sins_real_t tctc = dt * dt * nr * (nr * nr - SINS_R(1.0)) / SINS_R(12.0);
        for (int j = 0; j < 3; ++j) {
            slope[j] = (T * su[j] - tau_mean * sa[j]) / tctc;
        }
        sins_real_t dev = SINS_R(0.0);
        for (uint32_t b = 0; b < al->nblk; ++b) {
            const sins_real_t tb = ((sins_real_t)(b * al->nb) + SINS_R(0.5)
                                    * (sins_real_t)(al->nb - 1u)) * dt;
            sins_real_t gb[3], x[3], q_d[4], rvd[3];
            for (int j = 0; j < 3; ++j) {
                x[j] = (sins_real_t)al->blk_W0[b][j] * AL_BLK_W_LSB + al->W0_ref[j];
                rvd[j] = -w_e[j] * tb;
            }
            quat_exp(rvd, q_d);
            quat_rot(q_d, x, gb);
            sins_real_t r[3];
            for (int j = 0; j < 3; ++j) {
                r[j] = gb[j] - mean[j] - (tb - tau_mean) * slope[j];
            }
            const sins_real_t rn = v3_norm(r);
            dev = rn > dev ? rn : dev;
        }
        const sins_real_t tol_b = AL_BLOCK_TOL + SINS_R(6.0) * max_kf_sa
                                                     / SINS_SQRT((sins_real_t)al->nb);
        if (dev > tol_b) {
            refuse(res, SINS_ALIGN_R_ACCELERATION, dev, tol_b);
            return 1;
        }
    }
    return 0;
}

/* the rotation against the Earth-fixed b0 and the rates: 0, or refused */
static AL_NOINLINE int fin_rotation(const sins_align_t *al, const al_fin_t *f,
                                    sins_align_result_t *res)
{
    const sins_real_t dt = f->dt, T = f->T, nr = f->nr, tau_mean = f->tau_mean;
    const sins_real_t sigma_rate = f->sigma_rate, w_h = f->w_h;
    const sins_real_t *w_e = f->w_e, *up_b0 = f->up_b0, *w_perp = f->w_perp;
    /* rotation against the Earth-fixed b0: rv = a - w_e t (first order), its line */
    sins_real_t slope_rv[3];
    {
        sins_real_t sa[3], su[3], slope_a[3], am[3];
        accval(al->a_sum, sa);
        accval(al->a_usum, su);
        const sins_real_t tctc = dt * dt * nr * (nr * nr - SINS_R(1.0)) / SINS_R(12.0);
        for (int j = 0; j < 3; ++j) {
            am[j] = sa[j] / nr;
            slope_a[j] = (T * su[j] - tau_mean * sa[j]) / tctc;
            slope_rv[j] = slope_a[j] - w_e[j];
        }
        sins_real_t exc = SINS_R(0.0);
        for (uint32_t b = 0; b < al->nblk_r; ++b) {
            const sins_real_t tb = ((sins_real_t)(b * al->nb_r) + SINS_R(0.5)
                                    * (sins_real_t)(rot_len(al, b) - 1u)) * dt;
            sins_real_t r[3];
            for (int j = 0; j < 3; ++j) {
                r[j] = (sins_real_t)al->blk_a[b][j] * AL_BLK_A_LSB - am[j]
                     - (tb - tau_mean) * slope_a[j];
            }
            const sins_real_t e = v3_norm(r) + (sins_real_t)al->blk_dev[b] * AL_BLK_A_LSB;
            exc = e > exc ? e : exc;
        }
        if (exc > AL_ROTATION_TOL) {
            refuse(res, SINS_ALIGN_R_ROTATION, exc, AL_ROTATION_TOL);
            return 1;
        }
    }
    const sins_real_t tol_r = AL_RATE_TOL + SINS_R(5.0) * sigma_rate;
    const sins_real_t w_v = sins_v3_dot(slope_rv, up_b0);
    if (SINS_FABS(w_v) > tol_r) {
        refuse(res, SINS_ALIGN_R_RATE, w_v, tol_r);
        return 1;
    }
    if (!al->have_heading && SINS_FABS(v3_norm(w_perp) - w_h) > tol_r) {
        refuse(res, SINS_ALIGN_R_RATE, SINS_FABS(v3_norm(w_perp) - w_h), tol_r);
        return 1;
    }
    return 0;
}

/* M_end = C_bT_b0 exp([w_e x] T) M0, and R_b^T (the body's turn over the window) */
static AL_NOINLINE void fin_M_end(const sins_align_t *al, const al_fin_t *f, sins_m3_t *M_end,
                                  sins_m3_t *R_bT)
{
    sins_m3_t *M0 = M_end, R_e, tmp; /* M0 first in M_end's place */
    triad(f->f0, f->w_perp, al->f_L, al->w_L, M0);
    sins_real_t we[3], q_e[4];
    sins_m3_mul_v3(we, M0, al->w_L);
    for (int j = 0; j < 3; ++j) {
        we[j] *= f->T;
    }
    quat_exp(we, q_e);
    quat_mat(q_e, &R_e);
    const sins_real_t q_conj[4] = {al->q[0], -al->q[1], -al->q[2], -al->q[3]};
    quat_mat(q_conj, R_bT); /* R_b^T exactly: the conjugate's products differ only in sign */
    m3_mul(&tmp, &R_e, M0);
    m3_mul(M_end, R_bT, &tmp);
}

/* re-level: the smallest turn taking M_end up_L to up_b_end */
static AL_NOINLINE void fin_relevel(const sins_real_t up_L[3], const sins_real_t up_b_end[3],
                                    sins_m3_t *M_end)
{
    sins_real_t a[3], ax[3];
    sins_m3_mul_v3(a, M_end, up_L);
    sins_v3_cross(ax, a, up_b_end);
    const sins_real_t s_ax = v3_norm(ax);
    if (s_ax > SINS_R(0.0)) {
        const sins_real_t ang = SINS_ATAN2(s_ax, sins_v3_dot(a, up_b_end));
        sins_real_t rv[3], qr[4];
        sins_m3_t R, Mn;
        for (int j = 0; j < 3; ++j) {
            rv[j] = ax[j] / s_ax * ang;
        }
        quat_exp(rv, qr);
        quat_mat(qr, &R);
        m3_mul(&Mn, &R, M_end);
        *M_end = Mn;
    }
}

/* the attitude at the end of the window, its level and heading */
static AL_NOINLINE void fin_attitude(const sins_align_t *al, const al_fin_t *f,
                                     sins_align_result_t *res)
{
    const sins_real_t nr = f->nr, w_h = f->w_h, sigma_rate = f->sigma_rate;
    const sins_real_t var_lev_still = f->var_lev_still, var_lev_sway = f->var_lev_sway;
    const sins_real_t sum_kf_sa2 = f->sum_kf_sa2;
    const sins_real_t *up_L = f->up_L, *w_e = f->w_e;
    /* --- attitude: M_end = C_bT_b0 exp([w_e x] T) M0 --- */
    const sins_real_t sigma_az = sigma_rate / w_h;
    sins_m3_t R_bT, M_end;
    fin_M_end(al, f, &M_end, &R_bT);
    /* level at the end: the last n_lev of W rotated into the end body against the Earth,
     * R_b^T exp([w_e x] s) W0, s = T - t, to second order in w_e s */
    sins_real_t up_b_end[3];
    {
        sins_real_t s0[3], s1[3], s2[3], c1[3], c2[3], c21[3], v[3];
        accval(al->D_lev[0], s0);
        accval(al->D_lev[1], s1);
        accval(al->D_lev[2], s2);
        for (int j = 0; j < 3; ++j) {
            s0[j] += al->P_lev[0] * al->W0_ref[j];
            s1[j] += al->P_lev[1] * al->W0_ref[j];
            s2[j] += al->P_lev[2] * al->W0_ref[j];
        }
        sins_v3_cross(c1, w_e, s1);
        sins_v3_cross(c21, w_e, s2);
        sins_v3_cross(c2, w_e, c21);
        for (int j = 0; j < 3; ++j) {
            v[j] = s0[j] + c1[j] + SINS_R(0.5) * c2[j];
        }
        sins_m3_mul_v3(up_b_end, &R_bT, v);
        v3_unit(up_b_end);
    }
    sins_real_t var_lev = var_lev_sway;
    {
        int still = 0;
        if (al->nblk >= 2u) {
            sins_real_t sb[3];
            accval(al->Wb_blk_sum, sb);
            const sins_real_t nbk = (sins_real_t)al->nblk;
            sins_real_t spread2 = sins_acc_value(&al->Wb_blk_sq) / nbk
                                - sins_v3_dot(sb, sb) / (nbk * nbk);
            spread2 = spread2 > SINS_R(0.0) ? spread2 : SINS_R(0.0);
            const sins_real_t still_tol = AL_STILL_K * SINS_SQRT(sum_kf_sa2 / (sins_real_t)al->nb)
                                        + AL_STILL_ABS_MPS2;
            still = SINS_SQRT(spread2) <= still_tol;
        }
        res->still = still;
        if (still) {
            sins_real_t s[3];
            accval(al->Wb_sum, s);
            for (int j = 0; j < 3; ++j) {
                up_b_end[j] = s[j] / nr + al->Wb_ref[j];
            }
            v3_unit(up_b_end);
            var_lev = var_lev_still;
        }
    }
    const sins_real_t sigma_level = SINS_SQRT(var_lev / SINS_R(3.0));
    sins_real_t n_h[3], e_h[3];
    horizontal_basis(up_L, n_h, e_h);
    if (al->have_heading) {
        if (al->heading_bad || SINS_FABS(up_b_end[0]) > AL_VERTICAL_X_SIN) {
            refuse(res, SINS_ALIGN_R_GEOMETRY, SINS_FABS(up_b_end[0]), AL_VERTICAL_X_SIN);
            return;
        }
        /* level_from_heading: body X at the given heading, its elevation from up_b */
        sins_real_t sx = up_b_end[0];
        sx = sx > SINS_R(1.0) ? SINS_R(1.0) : (sx < SINS_R(-1.0) ? SINS_R(-1.0) : sx);
        const sins_real_t ch = SINS_SQRT(SINS_R(1.0) - sx * sx);
        const sins_real_t cs = SINS_COS(al->heading_rad), sn = SINS_SIN(al->heading_rad);
        sins_real_t x_L[3];
        static const sins_real_t ex[3] = {SINS_R(1.0), SINS_R(0.0), SINS_R(0.0)};
        for (int j = 0; j < 3; ++j) {
            x_L[j] = sx * up_L[j] + ch * (cs * n_h[j] + sn * e_h[j]);
        }
        triad(up_b_end, ex, up_L, x_L, &M_end);
        res->external_heading = 1;
        res->status = SINS_ALIGN_OK;
    } else {
        fin_relevel(up_L, up_b_end, &M_end);
        res->status = sigma_az > AL_AZ_UNCERTAIN_RAD ? SINS_ALIGN_UNCERTAIN : SINS_ALIGN_OK;
        res->sigma_azimuth_rad = (double)sigma_az;
    }
    sins_real_t upb[3];
    sins_m3_mul_v3(upb, &M_end, up_L);
    sins_real_t sx = upb[0];
    sx = sx > SINS_R(1.0) ? SINS_R(1.0) : (sx < SINS_R(-1.0) ? SINS_R(-1.0) : sx);
    res->level_pitch_rad = (double)AL_ASIN(sx);
    res->level_roll_rad = (double)SINS_ATAN2(-upb[2], upb[1]);
    res->sigma_level_rad = (double)sigma_level;
    if (res->status == SINS_ALIGN_UNCERTAIN) {
        return;
    }
    res->M_end = M_end;
    sins_real_t th, ps, ga;
    sins_euler_from_M(&M_end, &th, &ps, &ga);
    res->pitch_rad = (double)th;
    res->yaw_rad = (double)ps;
    res->roll_rad = (double)ga;
    const sins_real_t xL[3] = {M_end.m[0][0], M_end.m[0][1], M_end.m[0][2]};
    res->heading_rad = (double)SINS_ATAN2(sins_v3_dot(xL, e_h), sins_v3_dot(xL, n_h));
}

void sins_align_finish(sins_align_t *al, sins_align_result_t *res)
{
    if (res == NULL) {
        return;
    }
    memset(res, 0, sizeof *res);
    res->sigma_azimuth_rad = -1.0;
    if (al == NULL || al->n == 0u) {
        refuse(res, SINS_ALIGN_R_BAD_INPUT, SINS_R(0.0), SINS_R(0.0));
        return;
    }
    al_fin_t *f = &al->fin; /* in the state: the finish runs inside the node's step */
    const sins_real_t dt = al->dt_s;
    f->dt = dt;
    const uint32_t n = al->n;
    res->window_s = (double)(n - 1u) * (double)dt;
    if (al->j < n || al->i < n || al->j < SINS_ALIGN_MIN_SAMPLES || al->bad) {
        refuse(res, SINS_ALIGN_R_BAD_INPUT, (sins_real_t)al->j, (sins_real_t)n);
        return;
    }
    f->T = (sins_real_t)(n - 1u) * dt;
    f->nr = (sins_real_t)n;
    f->ner = (sins_real_t)al->n_e;
    f->tau_mean = SINS_R(0.5) * f->T;
    f->base = (sins_real_t)(n - al->n_e) * dt;
    const sins_real_t g_plumb = v3_norm(al->f_L);
    f->g_plumb = g_plumb;
    sins_real_t *up_L = f->up_L;
    for (int j = 0; j < 3; ++j) {
        up_L[j] = al->f_L[j] / g_plumb;
    }
    const sins_real_t wl_up = sins_v3_dot(al->w_L, up_L);
    sins_real_t w_hv[3];
    for (int j = 0; j < 3; ++j) {
        w_hv[j] = al->w_L[j] - wl_up * up_L[j];
    }
    f->w_h = v3_norm(w_hv);
    fin_scatter(al, f);
    fin_passes(al, f);

    /* --- stationarity --- */
    const sins_real_t fmag = v3_norm(f->f0);
    if (SINS_FABS(fmag - g_plumb) > AL_FORCE_MAG_TOL) {
        refuse(res, SINS_ALIGN_R_ACCELERATION, fmag, g_plumb);
        return;
    }
    if (fin_blocks(al, f, res) != 0 || fin_rotation(al, f, res) != 0) {
        return;
    }
    fin_attitude(al, f, res);
}

void sins_align_quat_from_M(const sins_m3_t *M, double q[4])
{
    /* C = M^T: C[i][j] = M[j][i] */
    const sins_real_t c00 = M->m[0][0], c11 = M->m[1][1], c22 = M->m[2][2];
    const sins_real_t c01 = M->m[1][0], c10 = M->m[0][1];
    const sins_real_t c02 = M->m[2][0], c20 = M->m[0][2];
    const sins_real_t c12 = M->m[2][1], c21 = M->m[1][2];
    const sins_real_t tr = c00 + c11 + c22;
    sins_real_t w, x, y, z; /* in the build's real: no double arithmetic in the float build */
    if (tr > c00 && tr > c11 && tr > c22) {
        const sins_real_t s = SINS_R(2.0) * SINS_SQRT(SINS_R(1.0) + tr);
        w = SINS_R(0.25) * s;
        x = (c21 - c12) / s;
        y = (c02 - c20) / s;
        z = (c10 - c01) / s;
    } else if (c00 >= c11 && c00 >= c22) {
        const sins_real_t s = SINS_R(2.0) * SINS_SQRT(SINS_R(1.0) + c00 - c11 - c22);
        w = (c21 - c12) / s;
        x = SINS_R(0.25) * s;
        y = (c01 + c10) / s;
        z = (c02 + c20) / s;
    } else if (c11 >= c22) {
        const sins_real_t s = SINS_R(2.0) * SINS_SQRT(SINS_R(1.0) + c11 - c00 - c22);
        w = (c02 - c20) / s;
        x = (c01 + c10) / s;
        y = SINS_R(0.25) * s;
        z = (c12 + c21) / s;
    } else {
        const sins_real_t s = SINS_R(2.0) * SINS_SQRT(SINS_R(1.0) + c22 - c00 - c11);
        w = (c10 - c01) / s;
        x = (c02 + c20) / s;
        y = (c12 + c21) / s;
        z = SINS_R(0.25) * s;
    }
    if (w < SINS_R(0.0)) {
        w = -w;
        x = -x;
        y = -y;
        z = -z;
    }
    const sins_real_t nn = SINS_SQRT(w * w + x * x + y * y + z * z);
    q[0] = (double)(w / nn);
    q[1] = (double)(x / nn);
    q[2] = (double)(y / nn);
    q[3] = (double)(z / nn);
}

int sins_align_apply(sins_state_t *st, const sins_align_result_t *res, sins_solution_t *out)
{
    if (st == NULL || res == NULL || out == NULL || res->status != SINS_ALIGN_OK) {
        return SINS_E_ARG;
    }
    double qd[4];
    sins_real_t q[4];
    sins_align_quat_from_M(&res->M_end, qd);
    for (int i = 0; i < 4; ++i) {
        q[i] = (sins_real_t)qd[i];
        sins_acc_set(&st->q_body2launch[i], q[i]);
    }
    sins_quat_to_dcm(&st->C_body2launch, q);
    for (int j = 0; j < 3; ++j) {
        sins_acc_set(&st->V_launch_mps[j], SINS_R(0.0));
        sins_acc_set(&st->R_launch_m[j], SINS_R(0.0));
        out->V_launch_mps[j] = st->V_launch_mps[j];
        out->R_launch_m[j] = st->R_launch_m[j];
    }
    sins_m3_t M;
    sins_get_M_launch2body(st, &M);
    sins_euler_from_M(&M, &out->pitch_rad, &out->yaw_rad, &out->roll_rad);
    sins_solution_geodetic(st, out); /* as the step's: hi + lo in the float build */
    return SINS_OK;
}
