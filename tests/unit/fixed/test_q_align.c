/*
 * test_q_align.c - the integer alignment (sins_q_align.h, issue 14) against the double one
 * (sins_align.h) on the same samples, against the closed form of levelling at a tilted pose,
 * on motion (refused with the double's reason), on pure quantisation (`uncertain`), with an
 * external heading and on bad input; and its wide integer helpers (sins_qmath.h) against
 * i128 and libm.
 *
 * The samples come from an independent forward model: at rest the body rate is M w_ie and the
 * specific force M f_plumb (double sins_earth), the angles the roots of the static balances
 * (eq. 1-2 with the derivatives zero) by Newton, quantised to 2^-18 rad, white noise added.
 */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "sins.h"
#include "sins_align.h"
#include "sins_earth.h"
#include "sins_q.h"
#include "sins_q_align.h"
#include "sins_qmath.h"
#include "test_q_util.h"

__extension__ typedef __int128 i128; /* the exact reference (host tests only) */

#define DEG (PI / 180.0)
#define QUANTUM 3.814697265625e-6

typedef struct {
    double lat_deg, lon_deg, az_deg;
    double pose_deg[3]; /* pitch, yaw, roll */
} pose_case_t;

static const pose_case_t KHARKIV = {50.0, 36.25, 0.0, {3.0, 0.0, -2.0}};
static const pose_case_t SOUTH = {-35.0, 150.0, -45.0, {5.0, 60.0, 2.5}};
static const pose_case_t EQUATOR = {0.5, -60.0, 90.0, {2.0, -40.0, 1.0}};

/* ---- the forward model at rest ------------------------------------------------------------ */

typedef struct {
    sins_config_t c;
    sins_q_config_t q;
    double f_L[3], w_L[3]; /* plumb-line specific force and Earth rate, launch axes */
    double w_b[3], f_b[3]; /* body rate and specific force at the pose */
    sins_m3_t M;
} rest_t;

static double rate_hz = 1000.0; /* the sample rate of the next make_rest */

static void make_rest(const pose_case_t *pc, rest_t *r)
{
    memset(r, 0, sizeof *r);
    sins_config_default(&r->c);
    r->c.dt_s = 1.0 / rate_hz;
    r->c.lat_rad = pc->lat_deg * DEG;
    r->c.lon_rad = pc->lon_deg * DEG;
    r->c.azimuth_rad = pc->az_deg * DEG;
    r->c.earth_rotation = 1;
    sins_q_config_default(&r->q);
    r->q.lat_rad = q28(r->c.lat_rad);
    r->q.lon_rad = q28(r->c.lon_rad);
    r->q.azimuth_rad = q28(r->c.azimuth_rad);
    r->q.earth_rotation = 1;
    r->q.dt_s = (int32_t)llround(ldexp(r->c.dt_s, SINS_Q_DT_FRAC));
    sins_m3_t M_CO;
    double P[3], g[3], w[3] = {0.0, 0.0, r->c.earth.omega_ie_radps};
    sins_earth_launch_axes(r->c.lat_rad, r->c.lon_rad, r->c.azimuth_rad, &M_CO);
    sins_earth_launch_origin(&r->c.earth, r->c.lat_rad, r->c.lon_rad, r->c.alt_m, P);
    sins_earth_gravity(&r->c.earth, P, g);
    const double wP[3] = {-w[2] * P[1], w[2] * P[0], 0.0};
    const double wwP[3] = {-w[2] * wP[1], w[2] * wP[0], 0.0};
    double f_pc[3];
    for (int j = 0; j < 3; ++j) {
        f_pc[j] = -(g[j] - wwP[j]);
    }
    sins_m3t_mul_v3(r->f_L, &M_CO, f_pc);
    sins_m3t_mul_v3(r->w_L, &M_CO, w);
    sins_M_from_euler(pc->pose_deg[0] * DEG, pc->pose_deg[1] * DEG, pc->pose_deg[2] * DEG, &r->M);
    sins_m3_mul_v3(r->w_b, &r->M, r->w_L);
    sins_m3_mul_v3(r->f_b, &r->M, r->f_L);
}

/* the static angles for body rate w and force f (instrument i reads axis i + 2) */
static void static_angles(const rest_t *r, const double w[3], const double f[3], double beta[3],
                          double phi[3])
{
    for (int i = 0; i < 3; ++i) {
        const sins_gyro_param_t *gp = &r->c.params.gyro[i];
        const sins_accel_param_t *ap = &r->c.params.accel[i];
        const double wi = w[i], wc = w[(i + 1) % 3], Wi = f[i], Wc = f[(i + 1) % 3];
        double b = 0.0, p = 0.0;
        for (int it = 0; it < 50; ++it) { /* C b + H (c wi + s wc) + Q (cs (wi^2 - wc^2) - c2 wc wi) */
            const double s = sin(b), c = cos(b);
            const double F = gp->C * b + gp->H * (c * wi + s * wc)
                           + gp->Q * (c * s * (wi * wi - wc * wc) - (c * c - s * s) * wc * wi);
            const double dF = gp->C + gp->H * (-s * wi + c * wc)
                            + gp->Q * ((c * c - s * s) * (wi * wi - wc * wc) + 4.0 * s * c * wc * wi);
            b -= F / dF;
        }
        for (int it = 0; it < 50; ++it) { /* ky p + mL (Wi cos p + Wc sin p) */
            const double mL = ap->m * ap->L;
            const double F = ap->ky * p + mL * (Wi * cos(p) + Wc * sin(p));
            const double dF = ap->ky + mL * (-Wi * sin(p) + Wc * cos(p));
            p -= F / dF;
        }
        beta[(i + 2) % 3] = b;
        phi[(i + 2) % 3] = p;
    }
}

static uint64_t rng_state;
static double gauss(void) /* Box-Muller on a 64-bit LCG: seeded, portable */
{
    double u[2];
    for (int k = 0; k < 2; ++k) {
        rng_state = rng_state * 6364136223846793005ULL + 1442695040888963407ULL;
        u[k] = ((double)(rng_state >> 11) + 0.5) * 0x1.0p-53;
    }
    return sqrt(-2.0 * log(u[0])) * cos(2.0 * PI * u[1]);
}

static double quantise(double x) { return ldexp(nearbyint(ldexp(x, 18)), -18); }

typedef struct {
    double noise;        /* rad, white, before quantisation */
    int quantised;
    double turn_radps;   /* about the plumb line (motion) */
    double push_mps2;    /* 0.25 Hz along body X (motion) */
    double turn_s;       /* the turn only for t < turn_s (0: throughout) */
} gen_t;

static const rest_t *cached = NULL; /* the rest whose constant angles c_beta, c_phi are */
static double c_beta[3], c_phi[3];

static void sample_at(const rest_t *r, const gen_t *g, int k, double dt, sins_sample_t *s)
{
    double w[3], f[3], beta[3], phi[3];
    const double t = k * dt;
    const double up[3] = {r->f_b[0], r->f_b[1], r->f_b[2]};
    const double nu = sqrt(up[0] * up[0] + up[1] * up[1] + up[2] * up[2]);
    const double turn = (g->turn_s <= 0.0 || t < g->turn_s) ? g->turn_radps : 0.0;
    for (int j = 0; j < 3; ++j) {
        w[j] = r->w_b[j] + turn * up[j] / nu;
        f[j] = r->f_b[j] + (j == 0 ? g->push_mps2 * sin(2.0 * PI * 0.25 * t) : 0.0);
    }
    if (turn == 0.0 && g->push_mps2 == 0.0) { /* at rest the exact angles are constant */
        if (cached != r || k == 0) {
            static_angles(r, w, f, c_beta, c_phi);
            cached = r;
        }
        memcpy(beta, c_beta, sizeof beta);
        memcpy(phi, c_phi, sizeof phi);
    } else {
        static_angles(r, w, f, beta, phi);
        cached = NULL;
    }
    memset(s, 0, sizeof *s);
    for (int j = 0; j < 3; ++j) {
        double b = beta[j] + g->noise * gauss(), p = phi[j] + g->noise * gauss();
        s->beta_rad[j] = g->quantised ? quantise(b) : b;
        s->phi_rad[j] = g->quantised ? quantise(p) : p;
    }
}

typedef struct {
    sins_align_result_t d;
    sins_q_align_result_t q;
} both_t;

static sins_align_t al_d;
static sins_q_align_t al_q;

static void run_both(const pose_case_t *pc, const gen_t *g, double window_s, int have_heading,
                     double heading_rad, uint64_t seed, both_t *out, rest_t *r)
{
    make_rest(pc, r);
    rng_state = seed;
    const int32_t win = (int32_t)llround(ldexp(window_s, SINS_QA_WIN_FRAC));
    assert_int_equal(sins_align_init(&al_d, &r->c, window_s, have_heading, heading_rad), SINS_OK);
    assert_int_equal(sins_q_align_init(&al_q, &r->q, win, have_heading, q28(heading_rad)), SINS_OK);
    assert_int_equal(sins_align_window_samples(&al_d), sins_q_align_window_samples(&al_q));
    const uint32_t n = sins_q_align_window_samples(&al_q);
    for (uint32_t k = 0; k < n; ++k) {
        sins_sample_t s;
        sample_at(r, g, (int)k, r->c.dt_s, &s);
        sins_q_sample_t qs = {{0}, {0}, 0};
        for (int j = 0; j < 3; ++j) {
            qs.beta_rad[j] = q28(s.beta_rad[j]);
            qs.phi_rad[j] = q28(s.phi_rad[j]);
        }
        const int rd = sins_align_push(&al_d, &s), rq = sins_q_align_push(&al_q, &qs);
        assert_int_equal(rd, rq);
        assert_int_equal(rq, k + 1 == n ? 1 : 0);
    }
    sins_align_finish(&al_d, &out->d);
    sins_q_align_finish(&al_q, &out->q);
}

static void M_of_q(const sins_q_align_result_t *q, double M[3][3])
{
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            M[r][c] = qd(q->M_end[r][c], SINS_QA_UNIT_FRAC);
        }
    }
}

static double wrap(double a) { return remainder(a, 2.0 * PI); }

/* ---- the cross-check ---------------------------------------------------------------------- */

static void cross_check(const pose_case_t *pc, double noise, double window_s, uint64_t seed)
{
    const gen_t g = {noise, 1, 0.0, 0.0, 0.0};
    both_t b;
    rest_t r;
    run_both(pc, &g, window_s, 0, 0.0, seed, &b, &r);
    assert_int_equal(b.q.status, b.d.status);
    assert_int_equal(b.q.reason, b.d.reason);
    assert_int_equal(b.q.still, b.d.still);
    const double dlp = fabs(qd(b.q.level_pitch_rad, SINS_Q_ANGLE_FRAC) - b.d.level_pitch_rad);
    const double dlr = fabs(qd(b.q.level_roll_rad, SINS_Q_ANGLE_FRAC) - b.d.level_roll_rad);
    const double sl = qd(b.q.sigma_level_rad, SINS_QA_SIGMA_LEVEL_FRAC);
    const double sa = qd(b.q.sigma_azimuth_rad, SINS_QA_SIGMA_AZ_FRAC);
    double dh = 0.0, dM = 0.0;
    if (b.d.status == SINS_ALIGN_OK) {
        double Mq[3][3];
        M_of_q(&b.q, Mq);
        for (int i = 0; i < 3; ++i) {
            for (int j = 0; j < 3; ++j) {
                dM = fmax(dM, fabs(Mq[i][j] - b.d.M_end.m[i][j]));
            }
        }
        dh = fabs(wrap(qd(b.q.heading_rad, SINS_Q_ANGLE_FRAC) - b.d.heading_rad));
        /* the quaternion handed to sins_q_align_apply is that of M_end */
        double qdbl[4];
        sins_align_quat_from_M(&b.d.M_end, qdbl);
        for (int k = 0; k < 4; ++k) {
            ASSERT_LE(fabs(qd(b.q.q_body2launch[k], 30) - qdbl[k]), 1e-6);
        }
    }
    print_message("lat %.1f noise %.0e T %.0f s: status %d, level %.2e / %.2e rad, heading %.2e "
                  "rad, |dM| %.2e; sigma level %.4e rad (%.1e rel.), azimuth %.6f deg (%.1e rel.)\n",
                  pc->lat_deg, noise, window_s, b.q.status, dlp, dlr, dh, dM, sl,
                  fabs(sl / b.d.sigma_level_rad - 1.0), sa / DEG,
                  fabs(sa / b.d.sigma_azimuth_rad - 1.0));
    /* Level: the CORDIC angles (3e-8 rad) over the Q26 forces' per-sample rounding, averaged.
     * Heading: 1e-9 rad/s of Earth rate is 2e-5 rad; the Q30 rates and Q26 forces round per
     * sample (unbiased), the Q36 sums and Q70 rates of the end passes are far finer. */
    ASSERT_LE(dlp, 1e-7);
    ASSERT_LE(dlr, 1e-7);
    ASSERT_LE(dh, 2e-6);
    ASSERT_LE(dM, 2e-6);
    ASSERT_LE(fabs(sl / b.d.sigma_level_rad - 1.0), 1e-5);
    ASSERT_LE(fabs(sa / b.d.sigma_azimuth_rad - 1.0), 1e-5);
}

static void test_agrees_with_the_double_alignment_noisy(void **state)
{
    (void)state;
    cross_check(&KHARKIV, 1e-5, 30.0, 1u);
    cross_check(&EQUATOR, 1e-5, 20.0, 2u);
    cross_check(&SOUTH, 1e-5, 20.0, 3u);
}

/* The formats at the ends of their ranges: 300 s at 50 Hz and at 4 kHz (1.2e6 samples). */
static void test_agrees_at_the_rate_and_window_extremes(void **state)
{
    (void)state;
    rate_hz = 50.0;
    cross_check(&KHARKIV, 1e-5, 300.0, 11u);
    rate_hz = 4000.0;
    cross_check(&SOUTH, 1e-5, 300.0, 12u);
    rate_hz = 1000.0;
}

/* Pure quantisation: both `uncertain`, with the same level and sigmas; the level within its
 * sigma (3x) of the closed form, no attitude given. */
static void test_quantisation_only_is_uncertain(void **state)
{
    (void)state;
    cross_check(&KHARKIV, 0.0, 10.0, 1u);
    const gen_t g = {0.0, 1, 0.0, 0.0, 0.0};
    both_t b;
    rest_t r;
    run_both(&KHARKIV, &g, 10.0, 0, 0.0, 1u, &b, &r);
    assert_int_equal(b.q.status, SINS_ALIGN_UNCERTAIN);
    const double up_n = sqrt(r.f_b[0] * r.f_b[0] + r.f_b[1] * r.f_b[1] + r.f_b[2] * r.f_b[2]);
    const double lp = asin(r.f_b[0] / up_n), lr = atan2(-r.f_b[2], r.f_b[1]);
    const double sl = qd(b.q.sigma_level_rad, SINS_QA_SIGMA_LEVEL_FRAC);
    ASSERT_LE(fabs(qd(b.q.level_pitch_rad, SINS_Q_ANGLE_FRAC) - lp), 3.0 * sl);
    ASSERT_LE(fabs(qd(b.q.level_roll_rad, SINS_Q_ANGLE_FRAC) - lr), 3.0 * sl);
    /* the azimuth sigma is the quantum's bound (C/H)(q/2)/omega_h */
    const double kw = r.c.params.gyro[0].C / r.c.params.gyro[0].H;
    const double up[3] = {r.f_L[0] / up_n, r.f_L[1] / up_n, r.f_L[2] / up_n};
    const double wu = r.w_L[0] * up[0] + r.w_L[1] * up[1] + r.w_L[2] * up[2];
    double wh2 = 0.0;
    for (int j = 0; j < 3; ++j) {
        wh2 += (r.w_L[j] - wu * up[j]) * (r.w_L[j] - wu * up[j]);
    }
    const double floor_az = kw * QUANTUM / 2.0 / sqrt(wh2);
    const double sa = qd(b.q.sigma_azimuth_rad, SINS_QA_SIGMA_AZ_FRAC);
    print_message("quantised: sigma_az %.3f deg, floor %.3f deg\n", sa / DEG, floor_az / DEG);
    ASSERT_LE(fabs(sa / floor_az - 1.0), 0.02);
}

/* Exact angles at a tilted pose, the true heading given: the level is the closed form of the
 * plumb line in body axes and M_end the pose. */
static void test_levelling_closed_form_at_a_tilted_pose(void **state)
{
    (void)state;
    const pose_case_t *cases[2] = {&SOUTH, &KHARKIV};
    for (int c = 0; c < 2; ++c) {
        rest_t r;
        make_rest(cases[c], &r);
        /* the heading of body X about the local vertical (docs/alignment.md heading_deg) */
        const double un = sqrt(r.f_L[0] * r.f_L[0] + r.f_L[1] * r.f_L[1] + r.f_L[2] * r.f_L[2]);
        const double up[3] = {r.f_L[0] / un, r.f_L[1] / un, r.f_L[2] / un};
        double nh[3], eh[3];
        for (int j = 0; j < 3; ++j) {
            nh[j] = (j == 0 ? 1.0 : 0.0) - up[0] * up[j];
        }
        const double nn = sqrt(nh[0] * nh[0] + nh[1] * nh[1] + nh[2] * nh[2]);
        for (int j = 0; j < 3; ++j) {
            nh[j] /= nn;
        }
        sins_v3_cross(eh, nh, up);
        const double *xL = r.M.m[0];
        const double head = atan2(xL[0] * eh[0] + xL[1] * eh[1] + xL[2] * eh[2],
                                  xL[0] * nh[0] + xL[1] * nh[1] + xL[2] * nh[2]);
        const gen_t g = {0.0, 0, 0.0, 0.0, 0.0};
        both_t b;
        run_both(cases[c], &g, 5.0, 1, head, 1u, &b, &r);
        assert_int_equal(b.q.status, SINS_ALIGN_OK);
        assert_true(b.q.external_heading);
        assert_true(b.q.sigma_azimuth_rad < 0);
        const double fn = sqrt(r.f_b[0] * r.f_b[0] + r.f_b[1] * r.f_b[1] + r.f_b[2] * r.f_b[2]);
        const double lp = asin(r.f_b[0] / fn), lr = atan2(-r.f_b[2], r.f_b[1]);
        const double elp = fabs(qd(b.q.level_pitch_rad, SINS_Q_ANGLE_FRAC) - lp);
        const double elr = fabs(qd(b.q.level_roll_rad, SINS_Q_ANGLE_FRAC) - lr);
        double Mq[3][3], E = 0.0;
        M_of_q(&b.q, Mq);
        for (int i = 0; i < 3; ++i) {
            for (int j = 0; j < 3; ++j) {
                E = fmax(E, fabs(Mq[i][j] - r.M.m[i][j]));
            }
        }
        const double eh_ = fabs(wrap(qd(b.q.heading_rad, SINS_Q_ANGLE_FRAC) - head));
        print_message("closed form (lat %.0f): level %.2e / %.2e rad, |M - pose| %.2e, heading "
                      "%.2e rad\n", cases[c]->lat_deg, elp, elr, E, eh_);
        /* Q28 input angles (3.7e-9 rad, ky/mL 43 m/s^2 per rad: 1.6e-8 rad of level), the
         * CORDIC (3e-8 rad) and the Q30 output DCM */
        ASSERT_LE(elp, 1e-7);
        ASSERT_LE(elr, 1e-7);
        ASSERT_LE(E, 2e-7);
        ASSERT_LE(eh_, 2e-7);
    }
}

/* External heading on noisy angles: ok whatever sigma_az, the given heading back, the level
 * as the double's. */
static void test_external_heading_only_levels(void **state)
{
    (void)state;
    const gen_t g = {1e-5, 1, 0.0, 0.0, 0.0};
    both_t b;
    rest_t r;
    const double head = -120.0 * DEG;
    run_both(&KHARKIV, &g, 10.0, 1, head, 5u, &b, &r);
    assert_int_equal(b.d.status, SINS_ALIGN_OK);
    assert_int_equal(b.q.status, SINS_ALIGN_OK);
    assert_true(b.q.external_heading && b.q.sigma_azimuth_rad < 0);
    ASSERT_LE(fabs(wrap(qd(b.q.heading_rad, SINS_Q_ANGLE_FRAC) - head)), 1e-7);
    ASSERT_LE(fabs(qd(b.q.level_pitch_rad, SINS_Q_ANGLE_FRAC) - b.d.level_pitch_rad), 1e-7);
    ASSERT_LE(fabs(qd(b.q.level_roll_rad, SINS_Q_ANGLE_FRAC) - b.d.level_roll_rad), 1e-7);
    /* CONVENTIONS: yaw is the middle angle within +-90 deg */
    ASSERT_LE(fabs(qd(b.q.yaw_rad, SINS_Q_ANGLE_FRAC) - b.d.yaw_rad), 1e-7);
    ASSERT_LE(fabs(wrap(qd(b.q.pitch_rad, SINS_Q_ANGLE_FRAC) - b.d.pitch_rad)), 1e-7);
    ASSERT_LE(fabs(wrap(qd(b.q.roll_rad, SINS_Q_ANGLE_FRAC) - b.d.roll_rad)), 1e-7);
    /* a non-finite heading, as the tool passes it: geometry */
    make_rest(&KHARKIV, &r);
    assert_int_equal(sins_q_align_init(&al_q, &r.q, 5 << SINS_QA_WIN_FRAC, 1, 0), SINS_OK);
    al_q.heading_bad = 1;
    sins_q_sample_t s = {{0}, {0}, 0};
    sins_sample_t sd;
    const gen_t exact = {0.0, 0, 0.0, 0.0, 0.0};
    sample_at(&r, &exact, 0, r.c.dt_s, &sd);
    for (int j = 0; j < 3; ++j) {
        s.beta_rad[j] = q28(sd.beta_rad[j]);
        s.phi_rad[j] = q28(sd.phi_rad[j]);
    }
    for (uint32_t k = 0; k < sins_q_align_window_samples(&al_q); ++k) {
        (void)sins_q_align_push(&al_q, &s);
    }
    sins_q_align_finish(&al_q, &b.q);
    assert_int_equal(b.q.status, SINS_ALIGN_REFUSED);
    assert_int_equal(b.q.reason, SINS_ALIGN_R_GEOMETRY);
}

/* A turn (gen_t turn) and a 0.2 m/s^2 push in a window of window_s: both twins refuse, the
 * turn as rotation and the push as acceleration, with values within 1e-3 of each other. */
static void assert_motion_refused(const char *what, const gen_t *turn, double window_s,
                                  uint32_t seed)
{
    const gen_t push = {1e-5, 1, 0.0, 0.2, 0.0};
    const gen_t *gs[2] = {turn, &push};
    const sins_align_reason_t want[2] = {SINS_ALIGN_R_ROTATION, SINS_ALIGN_R_ACCELERATION};
    for (int k = 0; k < 2; ++k) {
        both_t b;
        rest_t r;
        run_both(&KHARKIV, gs[k], window_s, 0, 0.0, seed, &b, &r);
        print_message("%s %d: reason %s (double %s), value %.4g limit %.4g\n", what, k,
                      sins_q_align_reason_name(b.q.reason), sins_align_reason_name(b.d.reason),
                      qd(b.q.value, SINS_QA_VALUE_FRAC), qd(b.q.limit, SINS_QA_VALUE_FRAC));
        assert_int_equal(b.q.status, SINS_ALIGN_REFUSED);
        assert_int_equal(b.d.status, SINS_ALIGN_REFUSED);
        assert_int_equal(b.q.reason, want[k]);
        assert_int_equal((int)b.d.reason, (int)want[k]);
        ASSERT_LE(fabs(qd(b.q.value, SINS_QA_VALUE_FRAC) / b.d.value - 1.0), 1e-3);
    }
}

/* Not at rest: refused, with the double alignment's reason. */
static void test_motion_is_refused(void **state)
{
    (void)state;
    const gen_t turn = {1e-5, 1, 0.5 * DEG, 0.0, 0.0};
    assert_motion_refused("motion", &turn, 5.0, 7u);
}

/* The rotation test's blocks (SINS_ALIGN_ROT_BLOCKS, SINS_QA_ROT_BLOCKS), in both twins alike:
 * 1 s doubled (a power-of-two multiple) to the shortest length that leaves at most 64 whole
 * blocks, the last one also taking the window's rest, so that they cover every sample; the
 * acceleration test's stay 1 s. In a 200 s window (4 s rotation blocks) a 1 deg turn in its
 * first 5 s is still refused as rotation, and a push as acceleration, by both. */
static void test_rotation_blocks_bounded_and_long_windows_refuse(void **state)
{
    (void)state;
    const double rates[3] = {50.0, 1000.0, 4000.0};
    const double wins[7] = {30.0, 64.0, 65.0, 128.0, 129.0, 200.0, 300.0};
    for (int k = 0; k < 3; ++k) {
        for (int w = 0; w < 7; ++w) {
            rest_t r;
            rate_hz = rates[k];
            make_rest(&KHARKIV, &r);
            const int32_t win = (int32_t)llround(ldexp(wins[w], SINS_QA_WIN_FRAC));
            assert_int_equal(sins_align_init(&al_d, &r.c, wins[w], 0, 0.0), SINS_OK);
            assert_int_equal(sins_q_align_init(&al_q, &r.q, win, 0, 0), SINS_OK);
            const uint32_t nb1 = (uint32_t)llround(rates[k]), n = al_d.n, nb = al_d.nb_r;
            assert_int_equal(al_d.nb, nb1);
            assert_int_equal(al_q.nb, nb1);
            assert_int_equal(al_d.nblk, n / nb1); /* 1 s acceleration blocks */
            assert_int_equal(nb, al_q.nb_r);
            assert_int_equal(al_d.nblk_r, al_q.nblk_r);
            assert_true(nb % nb1 == 0u && ((nb / nb1) & (nb / nb1 - 1u)) == 0u);
            assert_int_equal(al_d.nblk_r, n / nb);
            assert_true(al_d.nblk_r >= 1u && al_d.nblk_r <= SINS_ALIGN_ROT_BLOCKS);
            assert_true(nb == nb1 || n / (nb / 2u) > SINS_ALIGN_ROT_BLOCKS); /* the shortest */
            const uint32_t last = n - (al_d.nblk_r - 1u) * nb; /* the last block, rest and all */
            assert_true(last >= nb && last < 2u * nb);
        }
    }
    rate_hz = 1000.0;
    const gen_t turn = {1e-5, 1, 0.2 * DEG, 0.0, 5.0};
    assert_motion_refused("200 s motion", &turn, 200.0, 11u);
    assert_int_equal(al_d.nb_r, 4000u); /* that window's rotation blocks: 4 s */
}

static void test_bad_input_and_config(void **state)
{
    (void)state;
    rest_t r;
    make_rest(&KHARKIV, &r);
    /* windows: too short (< 200 samples), beyond 300 s, Earth rotation off */
    assert_int_equal(sins_q_align_init(&al_q, &r.q, (1 << SINS_QA_WIN_FRAC) / 10, 0, 0),
                     SINS_E_CONFIG);
    assert_int_equal(sins_q_align_init(&al_q, &r.q, 301 << SINS_QA_WIN_FRAC, 0, 0), SINS_E_CONFIG);
    r.q.earth_rotation = 0;
    assert_int_equal(sins_q_align_init(&al_q, &r.q, 5 << SINS_QA_WIN_FRAC, 0, 0), SINS_E_CONFIG);
    r.q.earth_rotation = 1;
    assert_int_equal(sins_q_align_init(NULL, &r.q, 5 << SINS_QA_WIN_FRAC, 0, 0), SINS_E_ARG);
    /* a missing sample: bad_input; a push after the window: SINS_E_STATE */
    assert_int_equal(sins_q_align_init(&al_q, &r.q, 1 << SINS_QA_WIN_FRAC, 0, 0), SINS_OK);
    assert_int_equal(sins_q_align_window_samples(&al_q), 1001u);
    const gen_t g = {1e-5, 1, 0.0, 0.0, 0.0};
    for (uint32_t k = 0; k < 1001u; ++k) {
        sins_sample_t sd;
        sample_at(&r, &g, (int)k, r.c.dt_s, &sd);
        sins_q_sample_t s = {{0}, {0}, k == 500u};
        for (int j = 0; j < 3; ++j) {
            s.beta_rad[j] = q28(sd.beta_rad[j]);
            s.phi_rad[j] = q28(sd.phi_rad[j]);
        }
        assert_int_equal(sins_q_align_push(&al_q, &s), k == 1000u ? 1 : 0);
    }
    const sins_q_sample_t s0 = {{0}, {0}, 0};
    assert_int_equal(sins_q_align_push(&al_q, &s0), SINS_E_STATE);
    sins_q_align_result_t res;
    sins_q_align_finish(&al_q, &res);
    assert_int_equal(res.status, SINS_ALIGN_REFUSED);
    assert_int_equal(res.reason, SINS_ALIGN_R_BAD_INPUT);
    /* finished early: bad_input too */
    assert_int_equal(sins_q_align_init(&al_q, &r.q, 1 << SINS_QA_WIN_FRAC, 0, 0), SINS_OK);
    sins_q_align_finish(&al_q, &res);
    assert_int_equal(res.reason, SINS_ALIGN_R_BAD_INPUT);
}

/* ---- the wide helpers --------------------------------------------------------------------- */

static void test_wide_helpers(void **state)
{
    (void)state;
    rng_state = 99u;
    double e_exp = 0.0;
    for (int k = 0; k < 20000; ++k) {
        rng_state = rng_state * 6364136223846793005ULL + 1442695040888963407ULL;
        const int64_t a = (int64_t)(rng_state >> (rng_state & 31u)) * ((k & 1) ? -1 : 1);
        rng_state = rng_state * 6364136223846793005ULL + 1442695040888963407ULL;
        const int64_t b = (int64_t)(rng_state >> (1u + (rng_state & 31u)));
        rng_state = rng_state * 6364136223846793005ULL + 1442695040888963407ULL;
        const int64_t c = (int64_t)(rng_state >> (1u + (rng_state & 61u))) + 1;
        const unsigned sh = (unsigned)(k % 127);
        const i128 p = (i128)a * b;
        /* references: exact 128-bit arithmetic, half away from zero */
        const i128 ap = p < 0 ? -p : p;
        i128 want_md = ((ap % c) * 2 >= c) ? ap / c + 1 : ap / c;
        want_md = p < 0 ? -want_md : want_md;
        const i128 want_m = sh == 0 ? p
                              : (p < 0 ? -((ap + ((i128)1 << (sh - 1))) >> sh)
                                       : ((ap + ((i128)1 << (sh - 1))) >> sh));
        int sat = 0;
        const int64_t md = q_muldiv(a, b, c, &sat);
        if (want_md > INT64_MAX || want_md < -INT64_MAX) {
            assert_true(sat);
        } else {
            if (sat || md != (int64_t)want_md) {
                fail_msg("q_muldiv(%lld, %lld, %lld) = %lld (sat %d)", (long long)a,
                         (long long)b, (long long)c, (long long)md, sat);
            }
        }
        sat = 0;
        const int64_t m = q_mul6464(a, b, sh, &sat);
        if (want_m > INT64_MAX || want_m < -INT64_MAX) {
            assert_true(sat);
        } else {
            assert_false(sat);
            assert_true(m == (int64_t)want_m);
        }
        if (k < 2000) {
            const double x = 22.0 * k / 2000.0;
            const double got = qd(q_exp_neg((int64_t)llround(ldexp(x, 30))), 30);
            /* beyond half an LSB of Q30, relative to exp(-x) */
            e_exp = fmax(e_exp, fmax(fabs(got - exp(-x)) - 0x1p-31, 0.0) / exp(-x));
        }
    }
    print_message("q_exp_neg: relative error %.2e beyond half an LSB\n", e_exp);
    ASSERT_LE(e_exp, 2e-8);
    const int64_t v[3] = {INT64_C(3) << 40, -(INT64_C(4) << 40), 0};
    ASSERT_LE(fabs(qd((int64_t)q_norm3(v), 40) - 5.0), 5.0 * 0x1p-30);
    assert_int_equal(q_sqrt_shl(2u, 60), (uint64_t)llround(floor(sqrt(2.0) * 0x1p30)));
}

/* Angles inside the push's accept range (|x| < 2^30) but far from any rest (a reviewer's
 * UBSan reproducers): second differences up to 4 (2^30 - 1), whose square exceeds INT64_MAX,
 * and near-zero forces whose scatter terms saturate to INT64_MAX before they are summed. Both
 * must end in a clean refusal; under `make sanitize` (build/san, -fno-sanitize-recover) the
 * old signed overflows abort this test. */
static int32_t lcg_amp(unsigned *s, int32_t amp)
{
    *s = *s * 1103515245u + 12345u;
    return (int32_t)((*s >> 8) % (2u * (unsigned)amp)) - amp;
}

static void run_extreme(int kind, int32_t amp, sins_q_align_result_t *res)
{
    sins_q_config_t cfg;
    sins_q_config_default(&cfg);
    assert_int_equal(sins_q_align_init(&al_q, &cfg, 1 << SINS_QA_WIN_FRAC, 0, 0), SINS_OK);
    const uint32_t n = sins_q_align_window_samples(&al_q);
    const int32_t big = (INT32_C(1) << 30) - 1; /* the largest accepted angle */
    unsigned s = 1u;
    for (uint32_t i = 0; i < n; ++i) {
        sins_q_sample_t in;
        memset(&in, 0, sizeof in);
        const int32_t alt = (i & 1u) ? big : -big;
        if (kind == 0) {
            in.beta_rad[0] = alt; /* d2 = +-4 (2^30 - 1) */
        } else if (kind == 1) {
            in.phi_rad[0] = (i % 7u < 3u) ? alt : 0;
        } else {
            for (int c = 0; c < 3; ++c) {
                in.phi_rad[c] = lcg_amp(&s, amp); /* forces near zero, noisy angles */
            }
        }
        assert_int_equal(sins_q_align_push(&al_q, &in), i + 1u == n ? 1 : 0);
    }
    sins_q_align_finish(&al_q, res);
}

static void test_extreme_angles_refused_without_overflow(void **state)
{
    (void)state;
    const int kinds[5] = {0, 1, 2, 2, 2};
    const int32_t amps[5] = {0, 0, 1000, 65536, (INT32_C(1) << 29)};
    for (int k = 0; k < 5; ++k) {
        sins_q_align_result_t res;
        run_extreme(kinds[k], amps[k], &res);
        print_message("extreme %d (amp %d): status %d reason %s\n", kinds[k], (int)amps[k],
                      (int)res.status, sins_q_align_reason_name(res.reason));
        assert_int_equal(res.status, SINS_ALIGN_REFUSED);
        assert_true(res.reason != SINS_ALIGN_R_NONE);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_wide_helpers),
        cmocka_unit_test(test_agrees_with_the_double_alignment_noisy),
        cmocka_unit_test(test_agrees_at_the_rate_and_window_extremes),
        cmocka_unit_test(test_quantisation_only_is_uncertain),
        cmocka_unit_test(test_levelling_closed_form_at_a_tilted_pose),
        cmocka_unit_test(test_external_heading_only_levels),
        cmocka_unit_test(test_motion_is_refused),
        cmocka_unit_test(test_rotation_blocks_bounded_and_long_windows_refuse),
        cmocka_unit_test(test_bad_input_and_config),
        cmocka_unit_test(test_extreme_angles_refused_without_overflow),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
