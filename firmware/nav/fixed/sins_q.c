/*
 * sins_q.c - the fixed-point twin of sins.c, sins_inversion.c and sins_earth.c: the same
 * pipeline, the same equations, integer arithmetic in the formats of sins_q.h.
 */
#include "sins_q.h"

#include <stddef.h>
#include <string.h>

#include "sins_defaults.h"
#include "sins_q_gyro_jac_gen.h"
#include "sins_qmath.h"

_Static_assert(SINS_Q_KF_FRAC == SINS_Q_FORCE_FRAC, "the friction term is added as it is");
#define AX_IN(i) (i)
#define AX_CR(i) (((i) + 1) % 3)
#define AX_GIMBAL(i) (((i) + 2) % 3)

/* ---- Defaults: sins_config_default() converted at compile time ---------------------------- */

#define Q32C(x, f) ((int32_t)SINS_Q_CONST((x), (f)))
#define GYRO_Q(Q, H, C, B, b) {Q32C((B) / (H), SINS_Q_KB_FRAC), Q32C((C) / (H), SINS_Q_KC_FRAC), \
                               Q32C((Q) / (H), SINS_Q_KQ_FRAC), Q32C((b) / (H), SINS_Q_KD_FRAC)}
#define ACC_Q(m, L, ky, I, kd, Qco) {Q32C((ky) / ((m) * (L)), SINS_Q_KY_FRAC),   \
                                     Q32C((I) / ((m) * (L)), SINS_Q_KI_FRAC),    \
                                     Q32C((kd) / ((m) * (L)), SINS_Q_KK_FRAC),   \
                                     Q32C((Qco) / ((m) * (L)), SINS_Q_KF_FRAC)}
#define EARTH_L2 (8388608.0 * 8388608.0)

void sins_q_config_default(sins_q_config_t *cfg)
{
    static const sins_q_config_t d = {
#define GYRO_ROW(i, Q, H, C, B, b) [i] = GYRO_Q(Q, H, C, B, b),
#define ACCEL_ROW(i, m, L, ky, I, kd, Qc) [i] = ACC_Q(m, L, ky, I, kd, Qc),
        .gyro = {SINS_T1_GYROS(GYRO_ROW)},
        .accel = {SINS_T1_ACCELS(ACCEL_ROW)},
#undef GYRO_ROW
#undef ACCEL_ROW
        .model = SINS_MODEL_DYNAMIC,
        .gravity = SINS_GRAVITY_EARTH,
        .earth_rotation = 1,
        .earth = {Q32C(SINS_EARTH_A_M, SINS_Q_PC_FRAC), Q32C(SINS_EARTH_B_M, SINS_Q_PC_FRAC),
                  Q32C(SINS_EARTH_C_M, SINS_Q_PC_FRAC),
                  SINS_Q_CONST(SINS_EARTH_F * SINS_EARTH_MASS_KG / EARTH_L2, SINS_Q_GM_FRAC),
                  SINS_Q_CONST((SINS_EARTH_MOMENT_B - SINS_EARTH_MOMENT_A) / SINS_EARTH_MASS_KG
                               / EARTH_L2, SINS_Q_DJ_FRAC),
                  SINS_Q_CONST((SINS_EARTH_MOMENT_C - SINS_EARTH_MOMENT_A) / SINS_EARTH_MASS_KG
                               / EARTH_L2, SINS_Q_DJ_FRAC),
                  Q32C(SINS_EARTH_RATE_RADPS, SINS_Q_EARTH_RATE_FRAC)},
        .dt_s = Q32C(SINS_DEFAULT_DT_S, SINS_Q_DT_FRAC),
        .lat_rad = Q32C(SINS_DEFAULT_LAT_RAD, SINS_Q_ANGLE_FRAC),
        .lon_rad = Q32C(SINS_DEFAULT_LON_RAD, SINS_Q_ANGLE_FRAC),
        .newton_max_iter = SINS_DEFAULT_NEWTON_MAX_ITER,
        .newton_tol_radps = 16, /* 9.5e-7 rad/s: the step after it is below one LSB */
        .acc_det_min = Q32C(SINS_DEFAULT_ACC_DET_MIN, SINS_Q_UNIT_FRAC),
        .angle_max_rad = Q32C(SINS_DEFAULT_ANGLE_MAX_RAD, SINS_Q_ANGLE_FRAC),
        .stick_rate_radps = Q32C(SINS_DEFAULT_STICK_RATE_RADPS, SINS_Q_ANGLE_D_FRAC),
        /* sins_config_limits_from_params() of the defaults: 1.5 max(C/H) angle_max, 1.5
         * max(ky/(m L)) angle_max, omega_max max sqrt(C/B) (sqrt(2.8 / 3.9e-5) = 267.9457,
         * gyro 0's B; test_q_core checks these against the float defaults) */
        .omega_max_radps = Q32C(SINS_LIMIT_HEADROOM * SINS_DEFAULT_ANGLE_MAX_RAD * SINS_T1_GYRO_C
                                / SINS_T1_GYRO_H, SINS_Q_RATE_FRAC),
        .force_max_mps2 = Q32C(SINS_LIMIT_HEADROOM * SINS_DEFAULT_ANGLE_MAX_RAD * SINS_T1_ACC_KY
                               / (SINS_T1_ACC_M * SINS_T1_ACC_L), SINS_Q_FORCE_FRAC),
        .wdot_max_radps2 = Q32C(SINS_LIMIT_HEADROOM * SINS_DEFAULT_ANGLE_MAX_RAD * SINS_T1_GYRO_C
                                / SINS_T1_GYRO_H * 267.94565082283344, SINS_Q_WDOT_FRAC),
    };
    *cfg = d;
}

/* ---- Small vector helpers (Q30 operands) -------------------------------------------------- */

/* out = a x b for a in Q30 (int32) and b int64 in any format F: out in F. */
static void cross_q30_64(int64_t out[3], const int32_t a[3], const int64_t b[3])
{
    out[0] = q_mul64(b[2], a[1], 30) - q_mul64(b[1], a[2], 30);
    out[1] = q_mul64(b[0], a[2], 30) - q_mul64(b[2], a[0], 30);
    out[2] = q_mul64(b[1], a[0], 30) - q_mul64(b[0], a[1], 30);
}

/* out = a x b for a int32 in format Fa and b int64 in Fb: out in Fb + Fa - sh. */
static void cross_64(int64_t out[3], const int32_t a[3], const int64_t b[3], unsigned sh)
{
    out[0] = q_mul64(b[2], a[1], sh) - q_mul64(b[1], a[2], sh);
    out[1] = q_mul64(b[0], a[2], sh) - q_mul64(b[2], a[0], sh);
    out[2] = q_mul64(b[1], a[0], sh) - q_mul64(b[0], a[1], sh);
}

/* ---- Earth (sins_earth.c in integers) ----------------------------------------------------- */

/* Radius of the ellipsoid along the unit u (Q30), SINS_Q_PC_FRAC: 1/sqrt(sum (u_i/a_i)^2) with
 * a_i / 2^23 m, whose Q30 value is a_i's SINS_Q_PC_FRAC value (2^30 / 2^23 = 2^7). */
static int32_t earth_surface_radius(const sins_q_earth_t *e, const int32_t u[3])
{
    const int32_t ax[3] = {e->a, e->b, e->c};
    uint64_t S = 0u; /* Q60 */
    for (int i = 0; i < 3; ++i) {
        const int64_t s = q_div((int64_t)u[i] * Q_ONE30, ax[i]); /* Q30, |s| < 1.4 */
        S += (uint64_t)(s * s);
    }
    const uint32_t rs = q_isqrt(S); /* Q30 */
    return (rs == 0u) ? 0 : (int32_t)q_div(INT64_C(1) << 60, (int64_t)rs);
}

/* Gravitational acceleration (planetocentric, SINS_Q_GRAV_FRAC) at P0 (SINS_Q_PC_FRAC):
 * sins_earth_gravity() in units of L = 2^23 m. Returns 0 at the centre (g = 0 then). */
static int earth_gravity(const sins_q_earth_t *e, const int32_t P0[3], int32_t g0[3], int *sat)
{
    uint64_t r2 = 0u;
    for (int i = 0; i < 3; ++i) {
        r2 += (uint64_t)((int64_t)P0[i] * P0[i]);
    }
    const uint32_t rn = q_isqrt(r2); /* |P0| in SINS_Q_PC_FRAC = |P0| / L in Q30 */
    if (rn < (1u << 20)) {           /* within 8 km of the centre: no model there */
        g0[0] = g0[1] = g0[2] = 0;
        return 0;
    }
    int32_t u[3];
    for (int i = 0; i < 3; ++i) {
        u[i] = (int32_t)q_div((int64_t)P0[i] * Q_ONE30, (int64_t)rn);
    }
    const int64_t rn2 = q_mul((int32_t)rn, (int32_t)rn, 30);            /* Q30 */
    const int64_t g_r = q_div(e->GM * (INT64_C(1) << 24), rn2);         /* GM / r^2, Q24 */
    const int64_t dB = q_div(e->dBA * (INT64_C(1) << 20), rn2);         /* Q40, ~8e-6 */
    const int64_t dC = q_div(e->dCA * (INT64_C(1) << 20), rn2);         /* Q40, ~1e-3 */
    const int32_t uy2 = (int32_t)q_mul(u[1], u[1], 30), uz2 = (int32_t)q_mul(u[2], u[2], 30);
    const int64_t common = (3 * (dB + dC) - 15 * (q_mul64(dB, uy2, 30) + q_mul64(dC, uz2, 30))) / 2;
    const int64_t d[3] = {0, dB, dC};
    const int32_t gr = q_sat32(g_r, sat);
    for (int j = 0; j < 3; ++j) {
        const int32_t fac = q_sat32(Q_ONE30 + q_rshr(common + 3 * d[j], 10), sat); /* Q30 */
        g0[j] = q_sat32(-q_mul(q_sat32(q_mul(gr, u[j], 30), sat), fac, 30), sat);
    }
    return 1;
}

/* P0 = P_L + M_CO R (eq. 16 corrected), R in SINS_Q_POS_FRAC, P0 in SINS_Q_PC_FRAC. */
static void launch_to_pc(const sins_q_state_t *st, const int64_t R[3], int32_t P0[3], int *sat)
{
    for (int i = 0; i < 3; ++i) {
        int64_t acc = st->P_L_m[i];
        for (int j = 0; j < 3; ++j) {
            acc += q_mul64(R[j], st->M_CO[i][j], 30 + SINS_Q_POS_FRAC - SINS_Q_PC_FRAC);
        }
        P0[i] = q_sat32(acc, sat);
    }
}

/* Gravity in launch axes at R (SINS_Q_POS_FRAC), SINS_Q_GRAV_FRAC. */
static void gravity_launch(const sins_q_state_t *st, const int64_t R[3], int32_t g[3], int *sat)
{
    if (st->cfg.gravity == SINS_GRAVITY_FLAT) {
        g[0] = 0;
        g[1] = -Q32C(9.80665, SINS_Q_GRAV_FRAC);
        g[2] = 0;
        return;
    }
    int32_t P0[3], g0[3];
    launch_to_pc(st, R, P0, sat);
    (void)earth_gravity(&st->cfg.earth, P0, g0, sat);
    for (int j = 0; j < 3; ++j) {
        int64_t acc = 0;
        for (int i = 0; i < 3; ++i) {
            acc += q_mul(st->M_CO[i][j], g0[i], 30);
        }
        g[j] = q_sat32(acc, sat);
    }
}

/* ---- Attitude helpers ---------------------------------------------------------------------- */

static void quat_v(const sins_q_state_t *st, int32_t q[4])
{
    for (int i = 0; i < 4; ++i) {
        q[i] = (int32_t)st->q_body2launch[i].v;
    }
}

/* Hamilton product p (x) q of Q30 p and Q60 q (int64), out in Q60. */
static void quat_mul_q30_q60(int64_t out[4], const int32_t p[4], const int64_t q[4])
{
    out[0] = q_mul64(q[0], p[0], 30) - q_mul64(q[1], p[1], 30) - q_mul64(q[2], p[2], 30)
           - q_mul64(q[3], p[3], 30);
    out[1] = q_mul64(q[1], p[0], 30) + q_mul64(q[0], p[1], 30) + q_mul64(q[3], p[2], 30)
           - q_mul64(q[2], p[3], 30);
    out[2] = q_mul64(q[2], p[0], 30) - q_mul64(q[3], p[1], 30) + q_mul64(q[0], p[2], 30)
           + q_mul64(q[1], p[3], 30);
    out[3] = q_mul64(q[3], p[0], 30) + q_mul64(q[2], p[1], 30) - q_mul64(q[1], p[2], 30)
           + q_mul64(q[0], p[3], 30);
}

/* Q60 p (x) Q30 q (the frame rotation multiplies from the left), as conj(conj q (x) conj p):
 * the same products, and the symmetric rounding commutes with the signs. */
static void quat_mul_q60_q30(int64_t out[4], const int64_t p[4], const int32_t q[4])
{
    const int32_t qc[4] = {q[0], -q[1], -q[2], -q[3]};
    const int64_t pc[4] = {p[0], -p[1], -p[2], -p[3]};
    quat_mul_q30_q60(out, qc, pc);
    for (int i = 1; i < 4; ++i) {
        out[i] = -out[i];
    }
}

static void quat_to_dcm(int32_t C[3][3], const int32_t q[4], int *sat)
{
    const int32_t w = q[0], x = q[1], y = q[2], z = q[3];
#define P2(a, b) ((int64_t)(a) * (b)) /* Q60 */
    C[0][0] = q_sat32(Q_ONE30 - q_rshr(P2(y, y) + P2(z, z), 29), sat);
    C[0][1] = q_sat32(q_rshr(P2(x, y) - P2(w, z), 29), sat);
    C[0][2] = q_sat32(q_rshr(P2(x, z) + P2(w, y), 29), sat);
    C[1][0] = q_sat32(q_rshr(P2(x, y) + P2(w, z), 29), sat);
    C[1][1] = q_sat32(Q_ONE30 - q_rshr(P2(x, x) + P2(z, z), 29), sat);
    C[1][2] = q_sat32(q_rshr(P2(y, z) - P2(w, x), 29), sat);
    C[2][0] = q_sat32(q_rshr(P2(x, z) - P2(w, y), 29), sat);
    C[2][1] = q_sat32(q_rshr(P2(y, z) + P2(w, x), 29), sat);
    C[2][2] = q_sat32(Q_ONE30 - q_rshr(P2(x, x) + P2(y, y), 29), sat);
#undef P2
}

static int32_t half_angle(int32_t a) { return (int32_t)q_rshr(a, 1); }

/* q_body2launch of C = Rz(pitch)^T Ry(yaw)^T Rx(roll)^T (sins.c quat_from_euler), Q30. */
static void quat_from_euler(int32_t pitch, int32_t yaw, int32_t roll, int32_t q[4])
{
    int32_t sz, cz, sy, cy, sx, cx;
    q_sincos(half_angle(pitch), &sz, &cz);
    q_sincos(half_angle(yaw), &sy, &cy);
    q_sincos(half_angle(roll), &sx, &cx);
    /* qz (x) qy = (cz cy, -sz sy, cz sy, sz cy), then (x) qx */
    const int32_t a[4] = {(int32_t)q_mul(cz, cy, 30), (int32_t)-q_mul(sz, sy, 30),
                          (int32_t)q_mul(cz, sy, 30), (int32_t)q_mul(sz, cy, 30)};
    q[0] = (int32_t)(q_mul(a[0], cx, 30) - q_mul(a[1], sx, 30));
    q[1] = (int32_t)(q_mul(a[0], sx, 30) + q_mul(a[1], cx, 30));
    q[2] = (int32_t)(q_mul(a[2], cx, 30) + q_mul(a[3], sx, 30));
    q[3] = (int32_t)(q_mul(a[3], cx, 30) - q_mul(a[2], sx, 30));
}

/* ---- Configuration ------------------------------------------------------------------------ */

int sins_q_cal_from_terms(const sins_q_terms_t *t, int32_t angle_max_rad, sins_q_cal_t *cal)
{
    const int32_t mis_max = Q32C(0.1, SINS_Q_ANGLE_FRAC);
    int ok = t->scale > -(Q_ONE30 / 2) && t->scale < Q_ONE30 / 2
          && t->bias_rad > -angle_max_rad && t->bias_rad < angle_max_rad;
    for (int j = 0; j < 3; ++j) {
        ok = ok && t->mis_rad[j] > -mis_max && t->mis_rad[j] < mis_max;
    }
    if (!ok) {
        return 0;
    }
    int sat = 0;
    cal->bias_rad = t->bias_rad;
    cal->gain_m1 = (int32_t)(q_div(INT64_C(1) << 60, (int64_t)Q_ONE30 + t->scale) - Q_ONE30);
    /* Rodrigues R = I + (sin th / th) K + ((1 - cos th) / th^2) K^2, K = [r x], the two
     * coefficients by their series in th^2 to th^4 (th < 0.18: the next terms < 1e-9) */
    const int32_t *r = t->mis_rad;
    cal->misaligned = (r[0] != 0 || r[1] != 0 || r[2] != 0);
    const unsigned sh = 2 * SINS_Q_ANGLE_FRAC - 30;
    const int32_t th2 = (int32_t)(q_mul(r[0], r[0], sh) + q_mul(r[1], r[1], sh)
                                  + q_mul(r[2], r[2], sh)); /* Q30, < 0.03 */
    const int32_t th4 = (int32_t)q_mul(th2, th2, 30);
    const int32_t sinc = (int32_t)(Q_ONE30 - q_div(th2, 6) + q_div(th4, 120));
    const int32_t cosc = (int32_t)(Q_ONE30 / 2 - q_div(th2, 24) + q_div(th4, 720));
    const int32_t k[3] = {r[0] * 4, r[1] * 4, r[2] * 4}; /* Q30, |.| < 0.1 */
    const int32_t K[3][3] = {{0, -k[2], k[1]}, {k[2], 0, -k[0]}, {-k[1], k[0], 0}};
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            const int64_t k2 = q_mul(K[i][0], K[0][j], 30) + q_mul(K[i][1], K[1][j], 30)
                             + q_mul(K[i][2], K[2][j], 30);
            cal->R[i][j] = q_sat32(((i == j) ? (int64_t)Q_ONE30 : 0) + q_mul(sinc, K[i][j], 30)
                                   + q_mul64(k2, cosc, 30), &sat);
        }
    }
    return !sat;
}

static int config_valid(const sins_q_config_t *c)
{
    for (int i = 0; i < 3; ++i) {
        const sins_q_gyro_t *g = &c->gyro[i];
        const sins_q_accel_t *a = &c->accel[i];
        if (g->kB <= 0 || g->kC <= 0 || g->kQ <= 0 || g->kD <= 0 || a->kY <= 0 || a->kI <= 0
            || a->kK <= 0 || a->kF < 0) {
            return 0;
        }
        const int64_t v = c->vel_launch_mps[i];
        if (v > (INT64_C(10000000) << SINS_Q_VEL_FRAC) || v < -(INT64_C(10000000) << SINS_Q_VEL_FRAC)) {
            return 0; /* beyond 1e7 m/s */
        }
    }
    for (int i = 0; i < 6; ++i) { /* instrument terms: ranges */
        sins_q_cal_t cal;
        const sins_q_terms_t *t = (i < 3) ? &c->gyro_terms[i] : &c->accel_terms[i - 3];
        if (c->angle_max_rad <= 0 || !sins_q_cal_from_terms(t, c->angle_max_rad, &cal)) {
            return 0;
        }
    }
    const sins_q_earth_t *e = &c->earth;
    const int32_t half_pi = Q32C(1.5707963267948966, SINS_Q_ANGLE_FRAC);
    const int32_t two_pi = Q32C(6.283185307179586, SINS_Q_ANGLE_FRAC);
    /* the gimbal column of the gyro Jacobian, B/(H dt), must stay below 1.5 in Q30 */
    int64_t jg_max = 0;
    for (int i = 0; i < 3 && c->dt_s > 0; ++i) {
        const int64_t jg = q_div((int64_t)c->gyro[i].kB << (30 - SINS_Q_KB_FRAC + SINS_Q_DT_FRAC),
                                 c->dt_s); /* Q30 */
        jg_max = (jg > jg_max) ? jg : jg_max;
    }
    return (c->model == SINS_MODEL_LINEAR || c->model == SINS_MODEL_STATIC
            || c->model == SINS_MODEL_DYNAMIC)
        && (c->gravity == SINS_GRAVITY_FLAT || c->gravity == SINS_GRAVITY_EARTH)
        && (c->earth_rotation == 0 || c->earth_rotation == 1)
        && e->a > Q32C(4.5e6, SINS_Q_PC_FRAC) && e->b > Q32C(4.5e6, SINS_Q_PC_FRAC)
        && e->c > Q32C(4.5e6, SINS_Q_PC_FRAC) && e->GM > 0 /* 2^60 / axis fits int32 */
        && e->omega_ie >= -Q32C(1e-3, SINS_Q_EARTH_RATE_FRAC)
        && e->omega_ie <= Q32C(1e-3, SINS_Q_EARTH_RATE_FRAC)
        && c->dt_s >= Q32C(1.0 / 4000.0 * 0.999999, SINS_Q_DT_FRAC)
        && c->dt_s <= Q32C(1.0 / 50.0 * 1.000001, SINS_Q_DT_FRAC)
        && jg_max < (INT64_C(3) << 29)
        && c->lat_rad >= -half_pi && c->lat_rad <= half_pi
        && c->lon_rad >= -two_pi && c->lon_rad <= two_pi
        && c->alt_m >= -Q32C(5e6, SINS_Q_PC_FRAC) && c->alt_m <= Q32C(1e7, SINS_Q_PC_FRAC)
        && c->yaw_rad >= -half_pi && c->yaw_rad <= half_pi
        && c->newton_max_iter >= 1u && c->newton_max_iter <= 32u && c->newton_tol_radps >= 1
        && c->acc_det_min > 0 && c->acc_det_min < Q_ONE30
        && c->angle_max_rad > 0 && c->angle_max_rad <= Q32C(3.2, SINS_Q_ANGLE_FRAC)
        && c->stick_rate_radps > 0
        && c->omega_max_radps > 0 && c->force_max_mps2 > 0 && c->wdot_max_radps2 > 0;
}

void sins_q_launch_frame(const sins_q_config_t *cfg, int32_t M_CO[3][3], int32_t P_L_m[3],
                         int *sat)
{
    /* launch axes (erratum 8): columns north/up/east turned by the azimuth, Q30 */
    int32_t sp, cp, sl, cl, sa, ca;
    q_sincos(cfg->lat_rad, &sp, &cp);
    q_sincos(cfg->lon_rad, &sl, &cl);
    q_sincos(cfg->azimuth_rad, &sa, &ca);
    const int32_t up[3] = {(int32_t)q_mul(cp, cl, 30), (int32_t)q_mul(cp, sl, 30), sp};
    const int32_t north[3] = {(int32_t)-q_mul(sp, cl, 30), (int32_t)-q_mul(sp, sl, 30), cp};
    const int32_t east[3] = {-sl, cl, 0};
    for (int i = 0; i < 3; ++i) {
        M_CO[i][0] = (int32_t)(q_mul(ca, north[i], 30) + q_mul(sa, east[i], 30));
        M_CO[i][1] = up[i];
        M_CO[i][2] = (int32_t)(q_mul(ca, east[i], 30) - q_mul(sa, north[i], 30));
    }
    /* origin on the ellipsoid's surface along the radial, plus the altitude (eq. 16) */
    const int64_t r = (int64_t)earth_surface_radius(&cfg->earth, up) + cfg->alt_m;
    for (int i = 0; i < 3; ++i) {
        P_L_m[i] = q_sat32(q_mul64(r, up[i], 30), sat);
    }
}

int sins_q_init(sins_q_state_t *st, const sins_q_config_t *cfg)
{
    if (st == NULL || cfg == NULL) {
        return SINS_E_ARG;
    }
    memset(st, 0, sizeof *st);
    if (!config_valid(cfg)) {
        return SINS_E_CONFIG;
    }
    st->cfg = *cfg;
    sins_policy_init(&st->pol, cfg->model);
    for (int i = 0; i < 3; ++i) { /* checked by config_valid */
        (void)sins_q_cal_from_terms(&cfg->gyro_terms[i], cfg->angle_max_rad, &st->cal_gyro[i]);
        (void)sins_q_cal_from_terms(&cfg->accel_terms[i], cfg->angle_max_rad, &st->cal_accel[i]);
        st->cal_pickoff |= (cfg->gyro_terms[i].bias_rad != 0) || (cfg->gyro_terms[i].scale != 0)
                         || (cfg->accel_terms[i].bias_rad != 0) || (cfg->accel_terms[i].scale != 0);
        st->cal_misaligned |= st->cal_gyro[i].misaligned || st->cal_accel[i].misaligned;
    }
    st->inv_h_hz = (int32_t)q_div(INT64_C(1) << (SINS_Q_DT_FRAC + 16), cfg->dt_s);   /* Q16 */
    st->inv_h2 = (int32_t)q_div((int64_t)st->inv_h_hz * st->inv_h_hz, INT64_C(1) << 26); /* Q6 */
    st->h12 = (int32_t)q_div((int64_t)cfg->dt_s * 16, 12); /* h/12 at 2^-(DT+4) s */
    st->step_max = q_mul(cfg->wdot_max_radps2, cfg->dt_s,
                         SINS_Q_WDOT_FRAC + SINS_Q_DT_FRAC - SINS_Q_RATE_FRAC);
    for (int i = 0; i < 3; ++i) { /* B/(H h): below 1.5, config_valid checked it */
        st->jac_gimbal[i] = (int32_t)q_mul(cfg->gyro[i].kB, st->inv_h_hz, SINS_Q_KB_FRAC + 16 - 30);
    }
    const int32_t axes[3] = {cfg->earth.a, cfg->earth.b, cfg->earth.c};
    for (int i = 0; i < 3; ++i) {
        st->inv_axis[i] = (int32_t)q_div(INT64_C(1) << 60, axes[i]); /* 2^30 m / a_i in Q30 */
    }
    int sat = 0;
    int32_t q[4];
    quat_from_euler(cfg->pitch_rad, cfg->yaw_rad, cfg->roll_rad, q);
    for (int i = 0; i < 4; ++i) {
        st->q_body2launch[i].v = q[i];
    }
    quat_to_dcm(st->C_body2launch, q, &sat);
    for (int i = 0; i < 3; ++i) {
        st->V_launch_mps[i].v = cfg->vel_launch_mps[i];
    }
    /* launch axes, origin, Earth rate in launch axes: sins_earth.c */
    sins_q_launch_frame(cfg, st->M_CO, st->P_L_m, &sat);
    for (int j = 0; j < 3; ++j) {
        int64_t acc = 0;
        for (int i = 0; i < 3; ++i) {
            acc += q_mul(st->M_CO[i][j], st->P_L_m[i], 30);
        }
        st->R_L_launch_m[j] = q_sat32(acc, &sat);
        st->omega_ie_L[j] = cfg->earth_rotation
            ? (int32_t)q_mul(st->M_CO[2][j], cfg->earth.omega_ie, 30) : 0;
    }
    return sat ? SINS_E_CONFIG : SINS_OK;
}

/* ---- Sample window: the arithmetic of sins_policy.c window_push -------------------------- */

static int angle_ok(const sins_q_state_t *st, int32_t x)
{
    return x <= st->cfg.angle_max_rad && x >= -st->cfg.angle_max_rad;
}

/* Missing, or some angle beyond angle_max (rejected), or 0 (sins.c). */
static uint32_t op_sample_check(const void *core, const void *in_v)
{
    const sins_q_state_t *st = core;
    const sins_q_sample_t *in = in_v;
    if (in->missing) {
        return SINS_ST_SAMPLE_MISSING;
    }
    uint32_t flags = 0u;
    for (int j = 0; j < 3; ++j) {
        flags |= (angle_ok(st, in->beta_rad[j]) && angle_ok(st, in->phi_rad[j]))
               ? 0u : SINS_ST_INPUT_REJECTED;
    }
    return flags;
}

static void op_window_shift(void *core)
{
    sins_q_window_t *w = &((sins_q_state_t *)core)->win;
    memmove(w->beta[0], w->beta[1], 2 * sizeof w->beta[0]);
    memmove(w->phi[0], w->phi[1], 2 * sizeof w->phi[0]);
}

/* The pickoff inverted (sins.c): x = d + d gain_m1, d = y - bias; angle j is read by instrument
 * (j + 1) mod 3. Zero terms: x = y exactly. A result beyond the format is clamped and flagged. */
static uint32_t op_window_take(void *core, const void *in_v)
{
    sins_q_state_t *st = core;
    const sins_q_sample_t *in = in_v;
    int sat = 0;
    memcpy(st->win.beta[2], in->beta_rad, sizeof st->win.beta[2]);
    memcpy(st->win.phi[2], in->phi_rad, sizeof st->win.phi[2]);
    for (int j = 0; j < 3 && st->cal_pickoff; ++j) {
        const sins_q_cal_t *cg = &st->cal_gyro[(j + 1) % 3], *ca = &st->cal_accel[(j + 1) % 3];
        const int64_t db = (int64_t)in->beta_rad[j] - cg->bias_rad;
        const int64_t dp = (int64_t)in->phi_rad[j] - ca->bias_rad;
        st->win.beta[2][j] = q_sat32(db + q_mul64(db, cg->gain_m1, 30), &sat);
        st->win.phi[2][j] = q_sat32(dp + q_mul64(dp, ca->gain_m1, 30), &sat);
    }
    return sat ? SINS_ST_SATURATED : 0u;
}

static void op_window_restart(void *core)
{
    sins_q_window_t *w = &((sins_q_state_t *)core)->win;
    memcpy(w->beta[0], w->beta[2], sizeof w->beta[0]);
    memcpy(w->beta[1], w->beta[2], sizeof w->beta[1]);
    memcpy(w->phi[0], w->phi[2], sizeof w->phi[0]);
    memcpy(w->phi[1], w->phi[2], sizeof w->phi[1]);
}

/* x2 = 2 x1 - x0 (slope) or x1; an extrapolation of an extrapolation can leave the format:
 * clamped and flagged. */
static uint32_t op_window_extrapolate(void *core, int have1, int slope)
{
    sins_q_window_t *w = &((sins_q_state_t *)core)->win;
    uint32_t flags = 0u;
    for (int j = 0; j < 3; ++j) {
        const int32_t b1 = have1 ? w->beta[1][j] : 0;
        const int32_t p1 = have1 ? w->phi[1][j] : 0;
        int sat = 0;
        w->beta[2][j] = slope ? q_sat32(2 * (int64_t)b1 - w->beta[0][j], &sat) : b1;
        w->phi[2][j] = slope ? q_sat32(2 * (int64_t)p1 - w->phi[0][j], &sat) : p1;
        flags |= sat ? SINS_ST_SATURATED : 0u;
    }
    return flags;
}

static void op_window_copy(void *core, sins_win_copy_t to, sins_win_copy_t from)
{
    sins_q_state_t *st = core;
    sins_q_window_t *const w[3] = {&st->win, &st->win_now, &st->win_last}; /* sins_win_copy_t */
    *w[to] = *w[from];
}

typedef struct {
    int32_t beta[3], beta_d[3], beta_dd[3]; /* ANGLE, ANGLE_D, ANGLE_DD formats */
    int32_t phi[3], phi_d[3], phi_dd[3];
} q_angles_t;

/* sins.c differentiate(): the same three formulas, in integers. */
static void differentiate(const sins_q_state_t *st, int at, int have3, q_angles_t *a, int *sat)
{
    const unsigned sh_d = SINS_Q_ANGLE_FRAC + 16 - SINS_Q_ANGLE_D_FRAC;  /* Q28 * Q16 -> Q20 */
    const unsigned sh_dd = SINS_Q_ANGLE_FRAC + 6 - SINS_Q_ANGLE_DD_FRAC; /* Q28 * Q6 -> Q12 */
    for (int j = 0; j < 3; ++j) {
        for (int m = 0; m < 2; ++m) {
            const int32_t (*x)[3] = (m == 0) ? st->win.beta : st->win.phi;
            const int64_t x0 = x[0][j], x1 = x[1][j], x2 = x[2][j];
            int32_t v, d, dd;
            if (!have3) {
                v = (int32_t)((at == 1) ? x1 : x2);
                d = q_sat32(q_mul64(x2 - x1, st->inv_h_hz, sh_d), sat);
                dd = 0;
            } else if (at == 1) {
                v = (int32_t)x1;
                d = q_sat32(q_mul64(x2 - x0, st->inv_h_hz, sh_d + 1u), sat);
                dd = q_sat32(q_mul64(x2 - 2 * x1 + x0, st->inv_h2, sh_dd), sat);
            } else {
                v = (int32_t)x2;
                d = q_sat32(q_mul64(3 * x2 - 4 * x1 + x0, st->inv_h_hz, sh_d + 1u), sat);
                dd = q_sat32(q_mul64(x2 - 2 * x1 + x0, st->inv_h2, sh_dd), sat);
            }
            if (m == 0) {
                a->beta[j] = v;
                a->beta_d[j] = d;
                a->beta_dd[j] = dd;
            } else {
                a->phi[j] = v;
                a->phi_d[j] = d;
                a->phi_dd[j] = dd;
            }
        }
    }
}

/* ---- Inversion (sins_inversion.c) --------------------------------------------------------- */

/* domega_g for the gimbal axis of instrument i: (w_g - w_prev_g) / h, or at k = 0 the linear
 * reading's derivative -C beta'_g / H. SINS_Q_WDOT_FRAC. */
static int64_t wdot_of(const sins_q_state_t *st, int first, int i, const int32_t w[3],
                       const q_angles_t *a)
{
    const int g = AX_GIMBAL(i);
    if (first) {
        return -q_mul(st->cfg.gyro[g].kC, a->beta_d[AX_GIMBAL(g)],
                      SINS_Q_KC_FRAC + SINS_Q_ANGLE_D_FRAC - SINS_Q_WDOT_FRAC);
    }
    return q_mul64((int64_t)w[g] - st->omega_prev[g], st->inv_h_hz,
                   SINS_Q_RATE_FRAC + 16 - SINS_Q_WDOT_FRAC);
}

/* R_row . v in v's format (a row of a misalignment matrix, Q30). */
static int32_t mis_dot(const int32_t R_row[3], const int32_t v[3], int *sat)
{
    return q_sat32(q_mul(R_row[0], v[0], 30) + q_mul(R_row[1], v[1], 30) + q_mul(R_row[2], v[2], 30),
                   sat);
}

/* eq. (1) (or (3) for STATIC) divided by H, by Newton's method with the analytic Jacobian
 * (the SymPy derivation of sins_gyro_model_gen.h over H: sins_q_gyro_jac_gen.h). Returns iterations, -1 at the bound,
 * -2 singular. */
static int gyro_solve(const sins_q_state_t *st, int first, const q_angles_t *a, int32_t w[3],
                      int *sat)
{
    const sins_q_config_t *cfg = &st->cfg;
    const int dyn = (cfg->model == SINS_MODEL_DYNAMIC);
    int32_t s[3], c[3], cs[3], c2[3];
    for (int i = 0; i < 3; ++i) {
        q_sincos(a->beta[AX_GIMBAL(i)], &s[i], &c[i]);
        cs[i] = (int32_t)q_mul(c[i], s[i], 30);
        c2[i] = (int32_t)(q_mul(c[i], c[i], 30) - q_mul(s[i], s[i], 30));
    }
    for (uint32_t it = 1; it <= cfg->newton_max_iter; ++it) {
        int32_t J[3][3], r[3];
        for (int i = 0; i < 3; ++i) {
            const sins_q_gyro_t *p = &cfg->gyro[i];
            const int g = AX_GIMBAL(i);
            const sins_q_cal_t *cg = &st->cal_gyro[i];
            const int mis = st->cal_misaligned && cg->misaligned;
            int32_t wi = w[AX_IN(i)], wc = w[AX_CR(i)];
            int64_t wdot;                                                  /* Q16 */
            if (mis) { /* the gyro's own axes (sins_inversion.c gyro_row_misaligned) */
                wi = mis_dot(cg->R[AX_IN(i)], w, sat);
                wc = mis_dot(cg->R[AX_CR(i)], w, sat);
                wdot = 0;
                for (int j = 0; j < 3; ++j) { /* domega_j is read by instrument (j + 1) mod 3 */
                    wdot += q_mul64(wdot_of(st, first, (j + 1) % 3, w, a), cg->R[g][j], 30);
                }
            } else {
                wdot = wdot_of(st, first, i, w, a);
            }
            const int64_t acc = (dyn ? (int64_t)a->beta_dd[g] * 16 : 0) + wdot; /* Q16 */
            int64_t res = q_mul64(acc, p->kB, SINS_Q_KB_FRAC + 16 - SINS_Q_RATE_FRAC);
            res += q_mul(p->kC, a->beta[g], SINS_Q_KC_FRAC + SINS_Q_ANGLE_FRAC - SINS_Q_RATE_FRAC);
            res += q_mul(c[i], wi, 30) + q_mul(s[i], wc, 30);
            const unsigned R = SINS_Q_RATE_FRAC;
            const int64_t wi2 = q_mul(wi, wi, R), wc2 = q_mul(wc, wc, R), wic = q_mul(wi, wc, R);
            const int64_t tq = q_mul64(wi2 - wc2, cs[i], 30) - q_mul64(wic, c2[i], 30); /* rate format */
            res += q_mul64(tq, p->kQ, SINS_Q_KQ_FRAC);
            if (dyn) {
                res += q_mul(p->kD, a->beta_d[g], SINS_Q_KD_FRAC + SINS_Q_ANGLE_D_FRAC - SINS_Q_RATE_FRAC);
            }
            r[i] = q_sat32(-res, sat);
            /* dr/dw_in, dr/dw_cr: generated from the SymPy derivation (sins_q_gyro_jac_gen.h) */
            sins_q_gyro_jac(c[i], s[i], cs[i], c2[i], wi, wc, p->kQ, &J[i][AX_IN(i)],
                            &J[i][AX_CR(i)], sat);
            J[i][g] = first ? 0 : st->jac_gimbal[i];
            if (mis) { /* dr/dw_j = J_in R_in,j + J_cr R_cr,j + J_g R_g,j */
                const int32_t jin = J[i][AX_IN(i)], jcr = J[i][AX_CR(i)], jg = J[i][g];
                for (int j = 0; j < 3; ++j) {
                    J[i][j] = q_sat32(q_mul(jin, cg->R[AX_IN(i)][j], 30) + q_mul(jcr, cg->R[AX_CR(i)][j], 30)
                                      + q_mul(jg, cg->R[g][j], 30), sat);
                }
            }
        }
        int32_t delta[3];
        const int32_t det = q_solve3((const int32_t (*)[3])J, r, 1 << 10, delta, sat);
        if (det < (1 << 10) && det > -(1 << 10)) {
            return -2;
        }
        int32_t step = 0;
        for (int j = 0; j < 3; ++j) {
            w[j] = q_sat32((int64_t)w[j] + delta[j], sat);
            const int32_t ad = delta[j] >= 0 ? delta[j] : -delta[j];
            step = ad > step ? ad : step;
        }
        if (step <= cfg->newton_tol_radps) {
            return (int)it;
        }
    }
    return -1;
}

/* eq. (2) (or (4)) divided by m L: A W = rhs with A = [cos phi, sin phi, 0] rows. */
static int accel_solve(const sins_q_config_t *cfg, const sins_q_cal_t cal[3], const q_angles_t *a,
                       const int64_t domega[3], int32_t W[3], int *stuck, int *sat)
{
    int32_t A[3][3], rhs[3];
    *stuck = 0;
    for (int i = 0; i < 3; ++i) {
        const sins_q_accel_t *p = &cfg->accel[i];
        const int g = AX_GIMBAL(i);
        const int32_t phi = a->phi[g];
        int32_t sphi, cphi;
        q_sincos(phi, &sphi, &cphi);
        A[i][AX_IN(i)] = cphi;
        A[i][AX_CR(i)] = sphi;
        A[i][g] = 0;
        int64_t acc = domega[g]; /* Q16 */
        if (cal != NULL && cal[i].misaligned) { /* the pendulum's own axes (sins_inversion.c) */
            const int32_t (*R)[3] = cal[i].R;
            acc = 0;
            for (int j = 0; j < 3; ++j) {
                A[i][j] = q_sat32(q_mul(cphi, R[AX_IN(i)][j], 30) + q_mul(sphi, R[AX_CR(i)][j], 30), sat);
                acc += q_mul64(domega[j], R[g][j], 30);
            }
        }
        if (cfg->model == SINS_MODEL_DYNAMIC) {
            acc += (int64_t)a->phi_dd[g] * 16;
        }
        int64_t torque = q_mul(p->kY, phi, SINS_Q_KY_FRAC + SINS_Q_ANGLE_FRAC - SINS_Q_FORCE_FRAC)
                       + q_mul64(acc, p->kI, SINS_Q_KI_FRAC + 16 - SINS_Q_FORCE_FRAC);
        if (cfg->model == SINS_MODEL_DYNAMIC) {
            const int32_t phi_d = a->phi_d[g];
            torque += q_mul(p->kK, phi_d, SINS_Q_KK_FRAC + SINS_Q_ANGLE_D_FRAC - SINS_Q_FORCE_FRAC);
            if (p->kF > 0) {
                const int64_t f = p->kF; /* Qco/(m L) is kept in the force format */
                if (phi_d > cfg->stick_rate_radps) {
                    torque += f;
                } else if (phi_d < -cfg->stick_rate_radps) {
                    torque -= f;
                } else {
                    *stuck = 1;
                }
            }
        }
        rhs[i] = q_sat32(-torque, sat);
    }
    /* det(A) = cos cos cos + sin sin sin (erratum 2), already normalised by prod(m L) */
    const int32_t det = q_solve3((const int32_t (*)[3])A, rhs, cfg->acc_det_min, W, sat);
    return (det >= cfg->acc_det_min || det <= -cfg->acc_det_min) ? 0 : -1;
}

/* ---- Navigation update k-1 -> k (sins.c nav_update) --------------------------------------- */

/* (5 x_k + 8 x_{k-1} - x_{k-2}) h / 12 (the trapezoid alone without x_{k-2}); h12 = h/12 at
 * 2^-(DT+4) s, sh = frac(x) + DT - frac(out): a multiply, no division. */
static int64_t step_integral(int64_t x2, int64_t x1, int64_t x0, int have2, int32_t h12, unsigned sh)
{
    const int64_t curv = have2 ? (x0 - x1) - (x1 - x2) : 0;
    return q_mul64(6 * (x1 + x0) - curv, h12, sh + 4u);
}

#define Q_RECIP12_Q32 INT32_C(357913941) /* 2^32 / 12 */
#define Q_RECIP24_Q32 INT32_C(178956971) /* 2^32 / 24 */

/* The step's increments: A = omega h (Q30 rad), F = W h (SINS_Q_DV_FRAC m/s), at k-1 and k. */
typedef struct {
    int32_t A0[3], A1[3];
    int64_t F0[3], F1[3];
} q_increments_t;

static void nav_increments(const sins_q_state_t *st, const int32_t w1[3], const int32_t f1[3],
                           q_increments_t *inc, int *sat)
{
    const int32_t h = st->cfg.dt_s;
    for (int j = 0; j < 3; ++j) {
        inc->A0[j] = q_sat32(q_mul(st->omega_prev[j], h, SINS_Q_RATE_FRAC + SINS_Q_DT_FRAC - 30), sat);
        inc->A1[j] = q_sat32(q_mul(w1[j], h, SINS_Q_RATE_FRAC + SINS_Q_DT_FRAC - 30), sat);
        inc->F0[j] = q_mul(st->W_prev[j], h, SINS_Q_FORCE_FRAC + SINS_Q_DT_FRAC - SINS_Q_DV_FRAC);
        inc->F1[j] = q_mul(f1[j], h, SINS_Q_FORCE_FRAC + SINS_Q_DT_FRAC - SINS_Q_DV_FRAC);
    }
}

/* Attitude, eq. (7): rotation vector (Q40) = int omega + (1/12) A0 x A1 */
static void nav_rotation_vector(const sins_q_state_t *st, int have2, const int32_t w1[3],
                                const q_increments_t *inc, int64_t rot[3])
{
    const int32_t *A0 = inc->A0, *A1 = inc->A1;
    for (int j = 0; j < 3; ++j) {
        rot[j] = step_integral(st->omega_prev2[j], st->omega_prev[j], w1[j], have2, st->h12,
                               SINS_Q_RATE_FRAC + SINS_Q_DT_FRAC - 40);
    }
    const int64_t cx[3] = {(int64_t)A0[1] * A1[2] - (int64_t)A0[2] * A1[1],
                           (int64_t)A0[2] * A1[0] - (int64_t)A0[0] * A1[2],
                           (int64_t)A0[0] * A1[1] - (int64_t)A0[1] * A1[0]}; /* Q60 */
    for (int j = 0; j < 3; ++j) {
        rot[j] += q_mul64(q_rshr(cx[j], 20), Q_RECIP12_Q32, 32);
    }
}

/* Velocity, eq. (14), Q40 per step in launch axes: int W + rotation and sculling terms, as
 * sins.c, rotated by C_body2launch and, on a rotating Earth, by (I - h/2 [w_ie x]). */
static void nav_velocity_increment(const sins_q_state_t *st, int have2, const int32_t f1[3],
                                   const q_increments_t *inc, int64_t dvl[3])
{
    int64_t dv[3], x00[3], x01[3], x10[3], x11[3], vbar[3], av[3], aav[3];
    int32_t abar[3];
    for (int j = 0; j < 3; ++j) {
        dv[j] = step_integral(st->W_prev2[j], st->W_prev[j], f1[j], have2, st->h12,
                              SINS_Q_FORCE_FRAC + SINS_Q_DT_FRAC - SINS_Q_DV_FRAC);
        abar[j] = (int32_t)q_rshr((int64_t)inc->A0[j] + inc->A1[j], 1);
        vbar[j] = q_rshr(inc->F0[j] + inc->F1[j], 1);
    }
    cross_q30_64(x00, inc->A0, inc->F0);
    cross_q30_64(x01, inc->A0, inc->F1);
    cross_q30_64(x10, inc->A1, inc->F0);
    cross_q30_64(x11, inc->A1, inc->F1);
    cross_q30_64(av, abar, vbar);
    cross_q30_64(aav, abar, av);
    for (int j = 0; j < 3; ++j) { /* (x00 + x11)/8 + 5 x01/24 + x10/24 + aav/6 */
        dv[j] += q_mul64(3 * (x00[j] + x11[j]) + 5 * x01[j] + x10[j] + 4 * aav[j], Q_RECIP24_Q32, 32);
    }
    for (int i = 0; i < 3; ++i) {
        dvl[i] = 0;
        for (int j = 0; j < 3; ++j) {
            dvl[i] += q_mul64(dv[j], st->C_body2launch[i][j], 30);
        }
    }
    if (st->cfg.earth_rotation) { /* (I - h/2 [w_ie x]) */
        int64_t t2[3];
        cross_64(t2, st->omega_ie_L, dvl, SINS_Q_EARTH_RATE_FRAC);
        for (int j = 0; j < 3; ++j) {
            dvl[j] -= q_mul64(t2[j], st->cfg.dt_s, SINS_Q_DT_FRAC + 1);
        }
    }
}

/* Gravity at the step's midpoint Rmid (SINS_Q_GRAV_FRAC), on a rotating Earth less the
 * centrifugal w x (w x R_geo) and Coriolis 2 w x V terms (V at the midpoint). */
static void nav_gravity(const sins_q_state_t *st, const int64_t V0[3], const int64_t Rmid[3],
                        const int64_t dvl[3], int64_t g[3], int *sat)
{
    const int32_t h = st->cfg.dt_s;
    const int32_t *w_ie = st->omega_ie_L;
    int32_t g32[3];
    gravity_launch(st, Rmid, g32, sat);
    for (int j = 0; j < 3; ++j) {
        g[j] = g32[j];
    }
    if (!st->cfg.earth_rotation) {
        return;
    }
    int32_t Rgeo[3];
    for (int j = 0; j < 3; ++j) {
        Rgeo[j] = q_sat32((int64_t)st->R_L_launch_m[j]
                          + q_rshr(Rmid[j], SINS_Q_POS_FRAC - SINS_Q_PC_FRAC), sat);
    }
    /* centrifugal w x (w x R_geo): Q40 x Q7 -> Q24 m/s, then x Q40 -> Q24 m/s^2 */
    const int64_t wr[3] = {
        q_rshr((int64_t)w_ie[1] * Rgeo[2] - (int64_t)w_ie[2] * Rgeo[1], 23),
        q_rshr((int64_t)w_ie[2] * Rgeo[0] - (int64_t)w_ie[0] * Rgeo[2], 23),
        q_rshr((int64_t)w_ie[0] * Rgeo[1] - (int64_t)w_ie[1] * Rgeo[0], 23)};
    int64_t cen[3], Vmid[3], cor[3];
    cross_64(cen, w_ie, wr, SINS_Q_EARTH_RATE_FRAC);
    for (int j = 0; j < 3; ++j) {
        g[j] -= cen[j];
        Vmid[j] = V0[j] + q_rshr(q_rshr(dvl[j], SINS_Q_DV_FRAC - SINS_Q_VEL_FRAC)
                                 + q_mul64(g[j], h, SINS_Q_GRAV_FRAC + SINS_Q_DT_FRAC - SINS_Q_VEL_FRAC), 1);
    }
    cross_64(cor, w_ie, Vmid, SINS_Q_EARTH_RATE_FRAC + SINS_Q_VEL_FRAC - SINS_Q_GRAV_FRAC);
    for (int j = 0; j < 3; ++j) {
        g[j] -= 2 * cor[j];
    }
}

/* q += q (x) dq with dq = (cos(th/2) - 1, sin(th/2)/th rot), series to th^8 (|th| <= 1) */
static void nav_attitude(sins_q_state_t *st, const int64_t rot[3], int *sat)
{
    int32_t r30[3];
    int64_t th2 = 0;
    for (int j = 0; j < 3; ++j) {
        r30[j] = q_sat32(q_rshr(rot[j], 10), sat);
        th2 += q_mul(r30[j], r30[j], 30);
    }
    if (th2 > Q_ONE30) {
        th2 = Q_ONE30;
        *sat = 1;
    }
    const int32_t t2 = (int32_t)th2;
    int32_t dw = (int32_t)-Q32C(1.0 / 10321920.0, 30);
    dw = (int32_t)(Q32C(1.0 / 46080.0, 30) + q_mul(t2, dw, 30));
    dw = (int32_t)(-Q32C(1.0 / 384.0, 30) + q_mul(t2, dw, 30));
    dw = (int32_t)(Q32C(1.0 / 8.0, 30) + q_mul(t2, dw, 30));
    dw = (int32_t)-q_mul(t2, dw, 30); /* -(th2/8 - th2^2/384 + ...) */
    int32_t kv = Q32C(1.0 / 185794560.0, 30);
    kv = (int32_t)(-Q32C(1.0 / 645120.0, 30) + q_mul(t2, kv, 30));
    kv = (int32_t)(Q32C(1.0 / 3840.0, 30) + q_mul(t2, kv, 30));
    kv = (int32_t)(-Q32C(1.0 / 48.0, 30) + q_mul(t2, kv, 30));
    kv = (int32_t)(Q32C(0.5, 30) + q_mul(t2, kv, 30));
    const int64_t dq[4] = {(int64_t)dw * Q_ONE30, q_mul64(rot[0], kv, 10), q_mul64(rot[1], kv, 10),
                           q_mul64(rot[2], kv, 10)}; /* Q60 */
    int32_t q[4];
    int64_t inc[4];
    quat_v(st, q);
    quat_mul_q30_q60(inc, q, dq);
    for (int i = 0; i < 4; ++i) {
        q_acc_add(&st->q_body2launch[i], inc[i], 1, 30);
    }
}

/* On a rotating Earth: q = exp(-w_ie h / 2) (x) q (the launch axes turn with the Earth). */
static void nav_earth_turn(sins_q_state_t *st)
{
    if (!st->cfg.earth_rotation) {
        return;
    }
    int32_t q[4];
    int64_t inc[4];
    quat_v(st, q);
    int64_t e[4]; /* Q60; e[0] = -(W h)^2 / 8 is below 2^-60 at 50 Hz and above */
    e[0] = 0;
    for (int j = 0; j < 3; ++j) {
        e[1 + j] = -q_mul(st->omega_ie_L[j], st->cfg.dt_s,
                          SINS_Q_EARTH_RATE_FRAC + SINS_Q_DT_FRAC - 60 + 1);
    }
    quat_mul_q60_q30(inc, e, q);
    for (int i = 0; i < 4; ++i) {
        q_acc_add(&st->q_body2launch[i], inc[i], 1, 30);
    }
}

/* Renormalise to first order, q (1 + (1 - |q|^2) / 2), and the DCM from it. */
static void nav_renormalise(sins_q_state_t *st, int *sat)
{
    int32_t q[4];
    quat_v(st, q);
    int64_t n2 = 0;
    for (int i = 0; i < 4; ++i) {
        n2 += (int64_t)q[i] * q[i];
    }
    const int32_t e30 = q_sat32(q_rshr((INT64_C(1) << 60) - n2, 31), sat);
    for (int i = 0; i < 4; ++i) {
        q_acc_add(&st->q_body2launch[i], (int64_t)q[i] * e30, 1, 30);
    }
    quat_v(st, q);
    quat_to_dcm(st->C_body2launch, q, sat);
}

/* One step of the strapdown equations, each step its function: the increments, the rotation
 * vector (7), the velocity increment (14), gravity at the midpoint, V and R, the attitude, the
 * Earth's turn, the renormalisation. */
#if defined(__GNUC__)
__attribute__((noinline))
#endif
static void nav_update(sins_q_state_t *st, uint64_t k, const int32_t w1[3], const int32_t f1[3],
                       int *sat)
{
    const int32_t h = st->cfg.dt_s;
    const int have2 = (k >= 2u);
    q_increments_t inc;
    nav_increments(st, w1, f1, &inc, sat);
    int64_t rot[3], dvl[3];
    nav_rotation_vector(st, have2, w1, &inc, rot);
    nav_velocity_increment(st, have2, f1, &inc, dvl);
    int64_t R0[3], V0[3], Rmid[3], g[3];
    for (int j = 0; j < 3; ++j) {
        R0[j] = st->R_launch_m[j].v;
        V0[j] = st->V_launch_mps[j].v;
        Rmid[j] = R0[j] + q_mul64(V0[j], h, SINS_Q_DT_FRAC + 1); /* same formats */
    }
    nav_gravity(st, V0, Rmid, dvl, g, sat);
    for (int j = 0; j < 3; ++j) { /* exact: the bits below 2^-32 m/s are carried */
        q_acc_add(&st->V_launch_mps[j], dvl[j], 1, SINS_Q_DV_FRAC - SINS_Q_VEL_FRAC);
        q_acc_add(&st->V_launch_mps[j], g[j], h, SINS_Q_GRAV_FRAC + SINS_Q_DT_FRAC - SINS_Q_VEL_FRAC);
    }
    for (int j = 0; j < 3; ++j) { /* R += (V_{k-1} + V_k) h / 2, carried */
        q_acc_add(&st->R_launch_m[j], V0[j] + st->V_launch_mps[j].v, h,
                  SINS_Q_VEL_FRAC + SINS_Q_DT_FRAC - SINS_Q_POS_FRAC + 1);
    }
    nav_attitude(st, rot, sat);
    nav_earth_turn(st);
    nav_renormalise(st, sat);
}

/* ---- One solution ------------------------------------------------------------------------- */

static void euler_from_C(const int32_t C[3][3], int32_t *pitch, int32_t *yaw, int32_t *roll)
{
    /* M = C^T: m11 = C00, m12 = C10, m13 = C20, m23 = C21, m33 = C22; cos yaw = |(m11, m12)|,
     * the CORDIC's own magnitude */
    uint64_t cy;
    *pitch = q_atan2(C[1][0], C[0][0], &cy);
    *yaw = q_atan2(-(int64_t)C[2][0], (int64_t)cy, NULL);
    *roll = q_atan2(C[2][1], C[2][2], NULL);
}

static void geocentric(const sins_q_state_t *st, int32_t *lat, int32_t *lon, int32_t *h, int *sat)
{
    int64_t R[3];
    int32_t P0[3];
    for (int j = 0; j < 3; ++j) {
        R[j] = st->R_launch_m[j].v;
    }
    launch_to_pc(st, R, P0, sat);
    const uint64_t r2 = (uint64_t)((int64_t)P0[0] * P0[0]) + (uint64_t)((int64_t)P0[1] * P0[1])
                      + (uint64_t)((int64_t)P0[2] * P0[2]);
    const uint32_t r = q_isqrt(r2);
    if (r == 0u) {
        const int32_t z0[3] = {0, 0, Q_ONE30};
        *lat = *lon = 0;
        *h = -earth_surface_radius(&st->cfg.earth, z0);
        return;
    }
    uint64_t rxy;
    *lon = q_atan2(P0[1], P0[0], &rxy);
    *lat = q_atan2(P0[2], (int64_t)rxy, NULL);
    /* h = r - rho(u) = r (1 - 1/sqrt(T)), T = sum (P0_i / a_i)^2 = (r / rho)^2: no division */
    int64_t T = 0;
    for (int i = 0; i < 3; ++i) {
        const int32_t pn = q_sat32(q_mul(P0[i], st->inv_axis[i], 30), sat); /* Q30 */
        T += q_mul(pn, pn, 30);
    }
    const int32_t y = q_rsqrt(q_sat32(T, sat), sat);
    *h = q_sat32((int64_t)r - q_mul((int32_t)r, y, 30), sat);
}

typedef sins_q_inversion_t q_inversion_t; /* sins.c inversion_t */

/* Linear model, misaligned instruments (sins.c linear_solve_axes): v from R_i,in . v = u_i. */
static void linear_solve_axes(const sins_q_cal_t cal[3], int32_t v[3], int *sat)
{
    if (!cal[0].misaligned && !cal[1].misaligned && !cal[2].misaligned) {
        return;
    }
    int32_t M[3][3], x[3];
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            M[i][j] = cal[i].R[i][j];
        }
    }
    const int32_t u[3] = {v[0], v[1], v[2]};
    if (q_solve3((const int32_t (*)[3])M, u, Q_ONE30 / 2, x, sat) >= Q_ONE30 / 2) {
        memcpy(v, x, sizeof x);
    }
}

static void invert(const sins_q_state_t *st, int at, int have3, int first, q_inversion_t *r)
{
    SINS_ASSERT(st->pol.n_in >= 2u);        /* two samples in the window at least */
    SINS_ASSERT(at == 1 || at == 2);      /* slot 1 (central) or 2 (the end) */
    SINS_ASSERT(have3 == (st->pol.n_in >= 3u));
    const sins_q_config_t *cfg = &st->cfg;
    int32_t *w = r->w, *f = r->f;
    r->sat = 0;
    r->status = 0u;
    r->iters = 0u;
    q_angles_t a;
    differentiate(st, at, have3, &a, &r->sat);
    if (cfg->model == SINS_MODEL_LINEAR) {
        for (int i = 0; i < 3; ++i) {
            const int g = AX_GIMBAL(i);
            w[i] = q_sat32(-q_mul(cfg->gyro[i].kC, a.beta[g],
                                  SINS_Q_KC_FRAC + SINS_Q_ANGLE_FRAC - SINS_Q_RATE_FRAC), &r->sat);
            f[i] = q_sat32(-q_mul(cfg->accel[i].kY, a.phi[g],
                                  SINS_Q_KY_FRAC + SINS_Q_ANGLE_FRAC - SINS_Q_FORCE_FRAC), &r->sat);
        }
        if (st->cal_misaligned) {
            linear_solve_axes(st->cal_gyro, w, &r->sat);
            linear_solve_axes(st->cal_accel, f, &r->sat);
        }
        return;
    }
    for (int i = 0; i < 3; ++i) {
        w[i] = first ? q_sat32(-q_mul(cfg->gyro[i].kC, a.beta[AX_GIMBAL(i)],
                                      SINS_Q_KC_FRAC + SINS_Q_ANGLE_FRAC - SINS_Q_RATE_FRAC), &r->sat)
                     : st->omega_prev[i];
    }
    const int rc = gyro_solve(st, first, &a, w, &r->sat);
    if (rc == -1) {
        r->status |= SINS_ST_NEWTON_NOCONV;
        r->iters = cfg->newton_max_iter;
    } else if (rc < 0) {
        r->status |= SINS_ST_OMEGA_HELD;
        memcpy(w, st->omega_good, sizeof r->w);
        r->iters = cfg->newton_max_iter;
    } else {
        r->iters = (uint32_t)rc;
    }
    int64_t domega[3];
    for (int i = 0; i < 3; ++i) { /* indexed by axis: instrument i's gimbal is axis g */
        domega[AX_GIMBAL(i)] = wdot_of(st, first, i, w, &a);
    }
    int stuck = 0;
    memcpy(f, st->W_good, sizeof r->f);
    if (accel_solve(cfg, st->cal_misaligned ? st->cal_accel : NULL, &a, domega, f, &stuck, &r->sat) != 0) {
        r->status |= SINS_ST_ACC_SINGULAR;
        memcpy(f, st->W_good, sizeof r->f);
    }
    if (stuck) {
        r->status |= SINS_ST_STICTION;
    }
}

/* sins.c plausible(): |w_i| <= omega_max, |f_i| <= force_max, |w_i - w_prev_i| <= wdot_max h. */
static int plausible(const void *core, const void *r_v, int first)
{
    const sins_q_state_t *st = core;
    const q_inversion_t *r = r_v;
    const sins_q_config_t *cfg = &st->cfg;
    int ok = 1;
    for (int i = 0; i < 3; ++i) {
        const int64_t w = r->w[i], f = r->f[i], dw = (int64_t)r->w[i] - st->omega_prev[i];
        ok = ok && w <= cfg->omega_max_radps && w >= -(int64_t)cfg->omega_max_radps
             && f <= cfg->force_max_mps2 && f >= -(int64_t)cfg->force_max_mps2
             && (first || (dw <= st->step_max && dw >= -st->step_max));
    }
    return ok;
}

static void hold_implausible(const void *core, void *r_v)
{
    const sins_q_state_t *st = core;
    q_inversion_t *r = r_v;
    memcpy(r->w, st->omega_good, sizeof r->w);
    memcpy(r->f, st->W_good, sizeof r->f);
    r->sat = 0; /* what saturated was not used */
}

/* sins.c commit(); returns SINS_ST_SATURATED when a quantity of it was clamped. */
static uint32_t commit(void *core, uint64_t k, int head, int first, uint32_t status,
                       const void *r_v, void *out_v)
{
    sins_q_state_t *st = core;
    const q_inversion_t *r = r_v;
    sins_q_solution_t *out = out_v;
    const int32_t *w = r->w, *f = r->f;
    int sat = r->sat;
    if (!first) {
        nav_update(st, k, w, f, &sat);
    }
    if (head) {
        memcpy(st->omega_prev, w, sizeof r->w);
        memcpy(st->W_prev, f, sizeof r->f);
    }
    memcpy(st->omega_prev2, st->omega_prev, sizeof r->w);
    memcpy(st->W_prev2, st->W_prev, sizeof r->f);
    memcpy(st->omega_prev, w, sizeof r->w);
    memcpy(st->W_prev, f, sizeof r->f);
    memcpy(st->omega_good, w, sizeof r->w);
    memcpy(st->W_good, f, sizeof r->f);

    out->k = k;
    out->newton_iter = r->iters;
    memcpy(out->omega_body_radps, w, sizeof r->w);
    memcpy(out->W_body_mps2, f, sizeof r->f);
    euler_from_C((const int32_t (*)[3])st->C_body2launch, &out->pitch_rad, &out->yaw_rad,
                 &out->roll_rad);
    for (int j = 0; j < 3; ++j) {
        out->V_launch_mps[j] = st->V_launch_mps[j].v;
        out->R_launch_m[j] = st->R_launch_m[j].v;
    }
    geocentric(st, &out->lat_rad, &out->lon_rad, &out->h_m, &sat);
    if (sat) {
        status |= SINS_ST_SATURATED;
        st->saturated++;
    }
    out->status = status;
    st->counters.solutions_out++;
    return sat ? SINS_ST_SATURATED : 0u;
}

static uint32_t op_invert(const void *core, int at, int have3, int fresh, void *r)
{
    invert(core, at, have3, fresh, r);
    return ((const q_inversion_t *)r)->status;
}

/* The arithmetic of this core as the policy (sins_policy.c) calls it. */
static const sins_core_ops_t k_ops = {
    .sample_check = op_sample_check, .window_shift = op_window_shift,
    .window_take = op_window_take, .window_restart = op_window_restart,
    .window_extrapolate = op_window_extrapolate, .window_copy = op_window_copy,
    .invert = op_invert, .plausible = plausible, .hold = hold_implausible, .commit = commit,
    .pol_offset = offsetof(sins_q_state_t, pol),
    .counters_offset = offsetof(sins_q_state_t, counters),
    .inv_offset = offsetof(sins_q_state_t, inv),
};

/* ---- API: the sequence of sins_policy.c ---------------------------------------------------- */

int sins_q_step(sins_q_state_t *st, const sins_q_sample_t *in, sins_q_solution_t *out)
{
    return sins_policy_step(&k_ops, st, in, out);
}

int sins_q_finish(sins_q_state_t *st, sins_q_solution_t *out)
{
    return sins_policy_finish(&k_ops, st, out);
}

/* ---- Alignment hook (issue 14, docs/alignment.md) ------------------------------------------- */

int sins_q_align_apply(sins_q_state_t *st, const int32_t q_body2launch[4], sins_q_solution_t *out)
{
    if (st == NULL || q_body2launch == NULL || out == NULL) {
        return SINS_E_ARG;
    }
    int sat = 0;
    for (int i = 0; i < 4; ++i) {
        st->q_body2launch[i].v = q_body2launch[i];
        st->q_body2launch[i].rem = 0u;
    }
    quat_to_dcm(st->C_body2launch, q_body2launch, &sat);
    for (int j = 0; j < 3; ++j) {
        st->V_launch_mps[j].v = 0;
        st->V_launch_mps[j].rem = 0u;
        st->R_launch_m[j].v = 0;
        st->R_launch_m[j].rem = 0u;
        out->V_launch_mps[j] = 0;
        out->R_launch_m[j] = 0;
    }
    euler_from_C((const int32_t (*)[3])st->C_body2launch, &out->pitch_rad, &out->yaw_rad,
                 &out->roll_rad);
    geocentric(st, &out->lat_rad, &out->lon_rad, &out->h_m, &sat);
    if (sat) {
        out->status |= SINS_ST_SATURATED;
    }
    return SINS_OK;
}

/* ---- Test hook ---------------------------------------------------------------------------- */

int sins_q_test_set_sample_count(sins_q_state_t *st, uint64_t n_in)
{
    return sins_policy_set_sample_count(&k_ops, st, n_in);
}
