/*
 * sins.c - configuration, the arithmetic of the sample pipeline (the angle window, the
 * differentiator, inversion dispatch; the window and fault policy and the step sequence are
 * sins_policy.c's) and the strapdown integration: Poisson attitude (7) as a quaternion,
 * velocity (14) and position in launch axes.
 */
#include "sins.h"

#include <stddef.h>
#include <string.h>

#include "sins_defaults.h"


/* ---- Defaults ------------------------------------------------------------------------------ */

SINS_COLD void sins_config_default(sins_config_t *cfg)
{
    sins_config_t c = {0};
#define GYRO_DEFAULT(i, Q, H, C, B, b) c.params.gyro[i] = (sins_gyro_param_t){SINS_R(Q), SINS_R(H), \
                                                                          SINS_R(C), SINS_R(B), SINS_R(b)};
#define ACCEL_DEFAULT(i, m, L, ky, I, kd, Qc) \
    c.params.accel[i] = (sins_accel_param_t){SINS_R(m), SINS_R(L), SINS_R(ky), SINS_R(I), SINS_R(kd), SINS_R(Qc)};
    SINS_T1_GYROS(GYRO_DEFAULT)
    SINS_T1_ACCELS(ACCEL_DEFAULT)
#undef GYRO_DEFAULT
#undef ACCEL_DEFAULT
    c.model = SINS_MODEL_DYNAMIC;
    c.gravity = SINS_GRAVITY_EARTH;
    c.earth_rotation = 1;
    sins_earth_default(&c.earth);
    c.dt_s = SINS_R(SINS_DEFAULT_DT_S);
    c.lat_rad = SINS_R(SINS_DEFAULT_LAT_RAD);
    c.lon_rad = SINS_R(SINS_DEFAULT_LON_RAD);
    c.newton_max_iter = SINS_DEFAULT_NEWTON_MAX_ITER;
    c.newton_tol_radps = SINS_R(16.0) * SINS_REAL_EPS;
    c.acc_det_min = SINS_R(SINS_DEFAULT_ACC_DET_MIN);
    c.angle_max_rad = SINS_R(SINS_DEFAULT_ANGLE_MAX_RAD);
    c.stick_rate_radps = SINS_R(SINS_DEFAULT_STICK_RATE_RADPS);
    sins_config_limits_from_params(&c);
    *cfg = c;
}

/* docs/equations.md "Implausible results": the linear reading at the angle limit, C/H theta_max
 * and ky/(m L) theta_max (17.7 rad/s and 65 m/s^2 by default), is the instruments' scale range;
 * the limits leave it 50 % headroom for the nonlinear and dynamic terms of the balances. A rate
 * within that range changing at the gyros' highest natural frequency sqrt(C/B) (42.6 Hz) has an
 * angular acceleration of at most omega_max sqrt(C/B): the Newton step bound. */
SINS_COLD void sins_config_limits_from_params(sins_config_t *cfg)
{
    sins_real_t kc = SINS_R(0.0), ky = SINS_R(0.0), wn = SINS_R(0.0);
    for (int i = 0; i < 3; ++i) {
        const sins_gyro_param_t *g = &cfg->params.gyro[i];
        const sins_accel_param_t *a = &cfg->params.accel[i];
        const sins_real_t kci = g->C / g->H, kyi = a->ky / (a->m * a->L);
        const sins_real_t wni = SINS_SQRT(g->C / g->B);
        kc = (kci > kc) ? kci : kc; /* NaN parameters leave 0: sins_init refuses them anyway */
        ky = (kyi > ky) ? kyi : ky;
        wn = (wni > wn) ? wni : wn;
    }
    cfg->omega_max_radps = SINS_R(SINS_LIMIT_HEADROOM) * kc * cfg->angle_max_rad;
    cfg->force_max_mps2 = SINS_R(SINS_LIMIT_HEADROOM) * ky * cfg->angle_max_rad;
    cfg->wdot_max_radps2 = cfg->omega_max_radps * wn;
}

/* ---- Attitude helpers ---------------------------------------------------------------------- */

/* eq. (8) with erratum 3 (M13 = -sin psi): M = Rx(roll) Ry(yaw) Rz(pitch). */
void sins_solution_geodetic(const sins_state_t *st, sins_solution_t *out)
{
#if defined(SINS_REAL_FLOAT) && SINS_REAL_FLOAT
    sins_acc_t lat, lon, h; /* P0 in float would be 0.5 m coarse: hi + lo (issue 18) */
    sins_earth_geocentric2(&st->geo, st->R_launch_m, &lat, &lon, &h);
    out->lat_rad = lat.hi;
    out->lat_lo_rad = lat.lo;
    out->lon_rad = lon.hi;
    out->lon_lo_rad = lon.lo;
    out->h_m = h.hi;
    out->h_lo_m = h.lo;
#else
    sins_real_t R[3], P0[3];
    for (int j = 0; j < 3; ++j) {
        R[j] = sins_acc_value(&st->R_launch_m[j]);
    }
    sins_earth_launch_to_pc(&st->M_CO, st->P_L_m, R, P0);
    sins_earth_geocentric(&st->cfg.earth, P0, &out->lat_rad, &out->lon_rad, &out->h_m);
    out->lat_lo_rad = SINS_R(0.0);
    out->lon_lo_rad = SINS_R(0.0);
    out->h_lo_m = SINS_R(0.0);
#endif
}

void sins_M_from_euler(sins_real_t pitch, sins_real_t yaw, sins_real_t roll, sins_m3_t *M)
{
    const sins_real_t st = SINS_SIN(pitch), ct = SINS_COS(pitch);
    const sins_real_t sp = SINS_SIN(yaw), cp = SINS_COS(yaw);
    const sins_real_t sg = SINS_SIN(roll), cg = SINS_COS(roll);
    M->m[0][0] = ct * cp;
    M->m[0][1] = st * cp;
    M->m[0][2] = -sp;
    M->m[1][0] = -st * cg + ct * sg * sp;
    M->m[1][1] = ct * cg + st * sg * sp;
    M->m[1][2] = cp * sg;
    M->m[2][0] = st * sg + ct * sp * cg;
    M->m[2][1] = -sg * ct + st * sp * cg;
    M->m[2][2] = cp * cg;
}

/* The Euler angles from the five elements of M they read (m11, m12, m13, m23, m33). */
static void euler_of(sins_real_t m11, sins_real_t m12, sins_real_t m13, sins_real_t m23,
                     sins_real_t m33, sins_real_t *pitch, sins_real_t *yaw, sins_real_t *roll)
{
    /* yaw = asin(-m13), taken as atan2(-m13, cos yaw) with cos yaw = |row 1 in the m11, m12
     * plane|: exact for an orthonormal M and well conditioned near +-90 deg */
    const sins_real_t cy = SINS_SQRT(m11 * m11 + m12 * m12);
    *yaw = SINS_ATAN2(-m13, cy) + SINS_R(0.0); /* + 0: no -0 in the output */
    *pitch = SINS_ATAN2(m12, m11);
    *roll = SINS_ATAN2(m23, m33);
}

/* euler_of for a finite M (the navigation state's DCM, finite by commit's check): the same
 * angles through the atan2 without its tests for NaN and infinities, inline. */
static void euler_of_finite(sins_real_t m11, sins_real_t m12, sins_real_t m13, sins_real_t m23,
                            sins_real_t m33, sins_real_t *pitch, sins_real_t *yaw,
                            sins_real_t *roll)
{
    const sins_real_t cy = SINS_SQRT(m11 * m11 + m12 * m12);
    *yaw = SINS_ATAN2_FINITE(-m13, cy) + SINS_R(0.0);
    *pitch = SINS_ATAN2_FINITE(m12, m11);
    *roll = SINS_ATAN2_FINITE(m23, m33);
}

void sins_euler_from_M(const sins_m3_t *M, sins_real_t *pitch, sins_real_t *yaw,
                       sins_real_t *roll)
{
    euler_of(M->m[0][0], M->m[0][1], M->m[0][2], M->m[1][2], M->m[2][2], pitch, yaw, roll);
}

void sins_get_M_launch2body(const sins_state_t *st, sins_m3_t *M)
{
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            M->m[i][j] = st->C_body2launch.m[j][i];
        }
    }
}

static void quat_hi(const sins_state_t *st, sins_real_t q[4])
{
    for (int i = 0; i < 4; ++i) {
        q[i] = st->q_body2launch[i].hi;
    }
}

/* q_body2launch of C = M^T = Rz(pitch)^T Ry(yaw)^T Rx(roll)^T: active z, then y, then x. */
static void quat_from_euler(sins_real_t pitch, sins_real_t yaw, sins_real_t roll, sins_real_t q[4])
{
    const sins_real_t qz[4] = {SINS_COS(pitch / 2), SINS_R(0.0), SINS_R(0.0), SINS_SIN(pitch / 2)};
    const sins_real_t qy[4] = {SINS_COS(yaw / 2), SINS_R(0.0), SINS_SIN(yaw / 2), SINS_R(0.0)};
    const sins_real_t qx[4] = {SINS_COS(roll / 2), SINS_SIN(roll / 2), SINS_R(0.0), SINS_R(0.0)};
    sins_real_t qzy[4];
    sins_quat_mul(qzy, qz, qy);
    sins_quat_mul(q, qzy, qx);
}

SINS_COLD int sins_model_from_name(const char *name, sins_model_t *model)
{
    static const char *const names[] = {"linear", "static", "dynamic"};
    static const sins_model_t models[] = {SINS_MODEL_LINEAR, SINS_MODEL_STATIC,
                                          SINS_MODEL_DYNAMIC};
    for (size_t i = 0; name != NULL && i < sizeof names / sizeof names[0]; ++i) {
        if (strcmp(name, names[i]) == 0) {
            *model = models[i];
            return 1;
        }
    }
    return 0;
}

/* ---- Configuration check ------------------------------------------------------------------- */

static int positive_finite(sins_real_t x) { return SINS_ISFINITE(x) && x > SINS_R(0.0); }

SINS_COLD static int config_valid(const sins_config_t *c)
{
    for (int i = 0; i < 3; ++i) {
        const sins_gyro_param_t *g = &c->params.gyro[i];
        const sins_accel_param_t *a = &c->params.accel[i];
        if (!positive_finite(g->Q) || !positive_finite(g->H) || !positive_finite(g->C)
            || !positive_finite(g->B) || !positive_finite(g->b) || !positive_finite(a->m)
            || !positive_finite(a->L) || !positive_finite(a->ky) || !positive_finite(a->I)
            || !positive_finite(a->kd) || !SINS_ISFINITE(a->Qco) || a->Qco < SINS_R(0.0)) {
            return 0;
        }
        if (!SINS_ISFINITE(c->vel_launch_mps[i])) {
            return 0;
        }
    }
    const sins_earth_param_t *e = &c->earth;
    if (!positive_finite(e->a_m) || !positive_finite(e->b_m) || !positive_finite(e->c_m)
        || !positive_finite(e->GM_m3ps2) || !SINS_ISFINITE(e->dBA_m2) || !SINS_ISFINITE(e->dCA_m2)
        || !SINS_ISFINITE(e->omega_ie_radps) || SINS_FABS(e->omega_ie_radps) > SINS_R(1e-2)
        || (c->earth_rotation != 0 && c->earth_rotation != 1)) {
        return 0;
    }
    for (int i = 0; i < 6; ++i) { /* instrument terms (docs/calibration.md): ranges */
        sins_instr_cal_t cal;
        const sins_instr_terms_t *t = (i < 3) ? &c->params.gyro_terms[i] : &c->params.accel_terms[i - 3];
        if (!positive_finite(c->angle_max_rad) || !sins_instr_cal_from_terms(t, c->angle_max_rad, &cal)) {
            return 0;
        }
    }
    const sins_real_t half_pi = SINS_R(1.5707963267948966);
    return (c->model == SINS_MODEL_LINEAR || c->model == SINS_MODEL_STATIC
            || c->model == SINS_MODEL_DYNAMIC)
        && (c->gravity == SINS_GRAVITY_FLAT || c->gravity == SINS_GRAVITY_EARTH)
        && SINS_ISFINITE(c->dt_s) && c->dt_s >= SINS_R(1.0 / 4000.0) * SINS_R(0.999999)
        && c->dt_s <= SINS_R(1.0 / 50.0) * SINS_R(1.000001)
        && SINS_ISFINITE(c->lat_rad) && SINS_FABS(c->lat_rad) <= half_pi
        && SINS_ISFINITE(c->lon_rad) && SINS_FABS(c->lon_rad) <= SINS_R(6.283185307179586)
        && SINS_ISFINITE(c->alt_m) && c->alt_m >= SINS_R(-5e6) && c->alt_m <= SINS_R(1e7)
        && SINS_ISFINITE(c->azimuth_rad) && SINS_ISFINITE(c->pitch_rad)
        && SINS_ISFINITE(c->yaw_rad) && SINS_FABS(c->yaw_rad) <= half_pi
        && SINS_ISFINITE(c->roll_rad)
        && c->newton_max_iter >= 1u && c->newton_max_iter <= 32u
        && positive_finite(c->newton_tol_radps) && positive_finite(c->acc_det_min)
        && c->acc_det_min < SINS_R(1.0) && positive_finite(c->angle_max_rad)
        && c->angle_max_rad <= SINS_R(3.2) && positive_finite(c->stick_rate_radps)
        && positive_finite(c->omega_max_radps) && positive_finite(c->force_max_mps2)
        && positive_finite(c->wdot_max_radps2);
}

SINS_COLD int sins_config_check(const sins_config_t *cfg)
{
    if (cfg == NULL) {
        return SINS_E_ARG;
    }
    return config_valid(cfg) ? SINS_OK : SINS_E_CONFIG;
}

SINS_COLD int sins_init(sins_state_t *st, const sins_config_t *cfg)
{
    if (st == NULL || cfg == NULL) {
        return SINS_E_ARG;
    }
    memset(st, 0, sizeof *st); /* no zero temporary of the whole state on the stack */
    if (!config_valid(cfg)) {
        return SINS_E_CONFIG;
    }
    st->cfg = *cfg;
    st->h_s = cfg->dt_s;
    sins_policy_init(&st->pol, cfg->model);
    for (int i = 0; i < 3; ++i) { /* checked by config_valid */
        (void)sins_instr_cal_from_terms(&cfg->params.gyro_terms[i], cfg->angle_max_rad, &st->cal_gyro[i]);
        (void)sins_instr_cal_from_terms(&cfg->params.accel_terms[i], cfg->angle_max_rad, &st->cal_accel[i]);
        const sins_instr_terms_t *tg = &cfg->params.gyro_terms[i], *ta = &cfg->params.accel_terms[i];
        st->cal_pickoff |= (tg->bias_rad != SINS_R(0.0)) || (tg->scale != SINS_R(0.0))
                         || (ta->bias_rad != SINS_R(0.0)) || (ta->scale != SINS_R(0.0));
        st->cal_misaligned |= st->cal_gyro[i].misaligned || st->cal_accel[i].misaligned;
    }
    sins_real_t q[4];
    quat_from_euler(cfg->pitch_rad, cfg->yaw_rad, cfg->roll_rad, q);
    for (int i = 0; i < 4; ++i) {
        sins_acc_set(&st->q_body2launch[i], q[i]);
    }
    sins_quat_to_dcm(&st->C_body2launch, q);
    for (int i = 0; i < 3; ++i) {
        sins_acc_set(&st->V_launch_mps[i], cfg->vel_launch_mps[i]);
        sins_acc_set(&st->R_launch_m[i], SINS_R(0.0));
    }
    /* The launch frame (erratum 8) and the Earth rate in it: omega_ie_L = M_CO^T (0, 0, W). */
    sins_earth_launch_axes(cfg->lat_rad, cfg->lon_rad, cfg->azimuth_rad, &st->M_CO);
    sins_earth_launch_origin(&cfg->earth, cfg->lat_rad, cfg->lon_rad, cfg->alt_m, st->P_L_m);
    sins_m3t_mul_v3(st->R_L_launch_m, &st->M_CO, st->P_L_m);
    sins_earth_geo_init(&cfg->earth, cfg->lat_rad, cfg->lon_rad, cfg->alt_m, cfg->azimuth_rad,
                        &st->geo); /* the float build's lat/lon/h (commit) */
    const sins_real_t w_ie0[3] = {SINS_R(0.0), SINS_R(0.0),
                                  cfg->earth_rotation ? cfg->earth.omega_ie_radps : SINS_R(0.0)};
    sins_m3t_mul_v3(st->omega_ie_L_radps, &st->M_CO, w_ie0);
    return SINS_OK;
}

/* ---- Sample window (the policy: sins_policy.c) ---------------------------------------------- */

/* |x| <= angle_max (finite: config_valid) is false for a NaN and an infinity: no other test. */
static int angle_ok(const sins_state_t *st, sins_real_t x)
{
    return SINS_FABS(x) <= st->cfg.angle_max_rad;
}

/* Missing, or some angle out of range or non-finite (rejected), or 0. */
static uint32_t op_sample_check(const void *core, const void *in_v)
{
    const sins_state_t *st = core;
    const sins_sample_t *in = in_v;
    int ok = !in->missing;
    for (int j = 0; j < 3 && ok; ++j) {
        ok = angle_ok(st, in->beta_rad[j]) && angle_ok(st, in->phi_rad[j]);
    }
    return ok ? 0u : in->missing ? SINS_ST_SAMPLE_MISSING : SINS_ST_INPUT_REJECTED;
}

/* The ring position of the current window's slot s (0..2), through its restart floor: a slot
 * one or two positions before the floor reads the floor's. Positions count modulo 2^32 and a
 * clean stream never moves the floor, so only that distance tells "before" (a signed p - f
 * read every slot as the floor's once 2^31 samples had passed). */
static uint32_t win_slot_pos(const sins_state_t *st, int s)
{
    const uint32_t p = st->win_pos[SINS_WIN_CUR] + (uint32_t)s, f = st->win_floor[SINS_WIN_CUR];
    return ((uint32_t)(f - p) - 1u < 2u) ? f : p;
}

static sins_window_slot_t *win_slot(sins_state_t *st, int s)
{
    return &st->win_ring[win_slot_pos(st, s) % SINS_WIN_RING];
}

/* Slots 0, 1 <- 1, 2: the window moves one position on; slot 2 is then the push's, a position
 * no other window reads (they span positions pos - 2 .. pos + 1 of the new one). */
static void op_window_shift(void *core)
{
    sins_state_t *st = core;
    const uint32_t p = ++st->win_pos[SINS_WIN_CUR];
    if ((uint32_t)(st->win_floor[SINS_WIN_CUR] - p) - 1u >= 2u) {
        st->win_floor[SINS_WIN_CUR] = p; /* reached: it follows, no 2^32 ambiguity later */
    }
}

/* The pickoff inverted: x = (y - bias) / (1 + scale); angle j is read by instrument (j + 1) mod 3
 * (sins.h); skipped when every bias and scale is 0. */
static uint32_t op_window_take(void *core, const void *in_v)
{
    sins_state_t *st = core;
    const sins_sample_t *in = in_v;
    sins_window_slot_t *w = &st->win_ring[(st->win_pos[SINS_WIN_CUR] + 2u) % SINS_WIN_RING];
    sins_v3_copy(w->beta, in->beta_rad);
    sins_v3_copy(w->phi, in->phi_rad);
    for (int j = 0; j < 3 && st->cal_pickoff; ++j) {
        const sins_instr_cal_t *cg = &st->cal_gyro[(j + 1) % 3], *ca = &st->cal_accel[(j + 1) % 3];
        w->beta[j] = (in->beta_rad[j] - cg->bias_rad) * cg->gain;
        w->phi[j] = (in->phi_rad[j] - ca->bias_rad) * ca->gain;
    }
    return 0u;
}

/* Slots 0, 1 <- slot 2: the positions before slot 2 read as it (nothing is written: other
 * windows may share those positions). */
static void op_window_restart(void *core)
{
    sins_state_t *st = core;
    st->win_floor[SINS_WIN_CUR] = st->win_pos[SINS_WIN_CUR] + 2u;
}

/* x2 = x1 + slope (x1 - x0), x1 = 0 before the first sample. */
static uint32_t op_window_extrapolate(void *core, int have1, int slope_on)
{
    sins_state_t *st = core;
    const sins_window_slot_t *w0 = win_slot(st, 0), *w1 = win_slot(st, 1);
    sins_window_slot_t *w2 = &st->win_ring[(st->win_pos[SINS_WIN_CUR] + 2u) % SINS_WIN_RING];
    const sins_real_t slope = slope_on ? SINS_R(1.0) : SINS_R(0.0);
    for (int j = 0; j < 3; ++j) {
        const sins_real_t b1 = have1 ? w1->beta[j] : SINS_R(0.0);
        const sins_real_t p1 = have1 ? w1->phi[j] : SINS_R(0.0);
        w2->beta[j] = b1 + slope * (b1 - w0->beta[j]);
        w2->phi[j] = p1 + slope * (p1 - w0->phi[j]);
    }
    return 0u;
}

/* Window `to` <- window `from`: its position and restart floor (the samples are shared). */
static void op_window_copy(void *core, sins_win_copy_t to, sins_win_copy_t from)
{
    sins_state_t *st = core;
    st->win_pos[to] = st->win_pos[from];
    st->win_floor[to] = st->win_floor[from];
}

/* Differentiator at window slot `at` (1: central, the steady state; 2: one-sided, at the end).
 * Central:  x' = (x[k+1] - x[k-1]) / 2h,  x'' = (x[k+1] - 2x[k] + x[k-1]) / h^2, error O(h^2).
 * End:      x' = (3x[k] - 4x[k-1] + x[k-2]) / 2h, x'' as central one slot back, error O(h).
 * With only two samples: x' = first difference, x'' = 0 (flagged SINS_ST_STARTUP). */
static void differentiate(const sins_state_t *st, int at, int have3, sins_angles_t *a)
{
    const sins_real_t h = st->h_s;
    const sins_real_t inv_2h = SINS_R(0.5) / h, inv_h2 = SINS_R(1.0) / (h * h);
    const sins_window_slot_t *s0 = &st->win_ring[win_slot_pos(st, 0) % SINS_WIN_RING];
    const sins_window_slot_t *s1 = &st->win_ring[win_slot_pos(st, 1) % SINS_WIN_RING];
    const sins_window_slot_t *s2 = &st->win_ring[win_slot_pos(st, 2) % SINS_WIN_RING];
    for (int j = 0; j < 3; ++j) {
        for (int m = 0; m < 2; ++m) {
            /* m = 0: the gyros' angles, 1: the accelerometers' */
            sins_real_t *const x_out = (m == 0) ? a->beta : a->phi;
            sins_real_t *const d_out = (m == 0) ? a->beta_d : a->phi_d;
            sins_real_t *const dd_out = (m == 0) ? a->beta_dd : a->phi_dd;
            /* slots k-1, k, k+1 */
            const sins_real_t x0 = (m == 0) ? s0->beta[j] : s0->phi[j];
            const sins_real_t x1 = (m == 0) ? s1->beta[j] : s1->phi[j];
            const sins_real_t x2 = (m == 0) ? s2->beta[j] : s2->phi[j];
            sins_real_t v, d, dd;
            if (!have3) {
                v = (at == 1) ? x1 : x2;
                d = (x2 - x1) / h;
                dd = SINS_R(0.0);
            } else if (at == 1) {
                v = x1;
                d = (x2 - x0) * inv_2h;
                dd = (x2 - SINS_R(2.0) * x1 + x0) * inv_h2;
            } else {
                v = x2;
                d = (SINS_R(3.0) * x2 - SINS_R(4.0) * x1 + x0) * inv_2h;
                dd = (x2 - SINS_R(2.0) * x1 + x0) * inv_h2;
            }
            x_out[j] = v;
            d_out[j] = d;
            dd_out[j] = dd;
        }
    }
}

/* ---- Navigation update k-1 -> k ------------------------------------------------------------ */

/* q += q (x) dq_minus_1 and renormalise, all through the compensated accumulators. */
static void attitude_update(sins_state_t *st, const sins_real_t rotvec[3])
{
    const sins_real_t th2 = sins_v3_dot(rotvec, rotvec);
    sins_real_t dw, kv;
    if (th2 < SINS_R(1e-2)) { /* |theta| < 0.1 rad: series, next term < 3e-16 relative */
        dw = th2 * (SINS_R(-1.0 / 8.0) + th2 * (SINS_R(1.0 / 384.0) - th2 * SINS_R(1.0 / 46080.0)));
        kv = SINS_R(0.5) + th2 * (SINS_R(-1.0 / 48.0) + th2 * (SINS_R(1.0 / 3840.0)
                                                                - th2 * SINS_R(1.0 / 645120.0)));
    } else {
        const sins_real_t th = SINS_SQRT(th2);
        const sins_real_t s4 = SINS_SIN(th / SINS_R(4.0));
        dw = SINS_R(-2.0) * s4 * s4;          /* cos(th/2) - 1 without cancellation */
        kv = SINS_SIN(th / SINS_R(2.0)) / th;
    }
    const sins_real_t dq[4] = {dw, kv * rotvec[0], kv * rotvec[1], kv * rotvec[2]};
    sins_real_t q[4], inc[4], qn[4];
    quat_hi(st, q);
    sins_quat_mul(inc, q, dq); /* q (x) (1 + dq) = q + q (x) dq */
    for (int i = 0; i < 4; ++i) {
        qn[i] = q[i] + inc[i];
    }
    const sins_real_t e = (SINS_R(1.0) - (qn[0] * qn[0] + qn[1] * qn[1] + qn[2] * qn[2]
                                          + qn[3] * qn[3])) * SINS_R(0.5);
    for (int i = 0; i < 4; ++i) { /* and the first-order normalisation qn (1 + e), in one sum */
        sins_acc_add_fast(&st->q_body2launch[i], inc[i] + qn[i] * e);
    }
    quat_hi(st, q);
    sins_quat_to_dcm(&st->C_body2launch, q);
}

/* Gravity (gravitational attraction, eq. 15-19 corrected) in launch axes at R_launch_m. */
static void gravity_launch(const sins_state_t *st, const sins_real_t R_launch_m[3], sins_real_t g[3])
{
    if (st->cfg.gravity == SINS_GRAVITY_FLAT) {
        sins_v3_set(g, SINS_R(0.0), SINS_R(-SINS_G0_MPS2), SINS_R(0.0));
        return;
    }
    sins_real_t P0[3], g0[3];
    sins_earth_launch_to_pc(&st->M_CO, st->P_L_m, R_launch_m, P0);
    sins_earth_gravity(&st->cfg.earth, P0, g0);
    sins_m3t_mul_v3(g, &st->M_CO, g0);
}

/* q = exp(-omega_ie_L h / 2) (x) q: the launch frame turns with the Earth during the step; the
 * DCM from the new q. */
static void frame_rotation_update(sins_state_t *st)
{
    const sins_real_t *w = st->omega_ie_L_radps;
    const sins_real_t h = st->h_s;
    const sins_real_t th2 = sins_v3_dot(w, w) * h * h; /* (W h)^2 < 1e-9 at 50 Hz and above */
    const sins_real_t dq[4] = {th2 * SINS_R(-1.0 / 8.0), w[0] * (SINS_R(-0.5) * h),
                               w[1] * (SINS_R(-0.5) * h), w[2] * (SINS_R(-0.5) * h)};
    sins_real_t q[4], inc[4];
    quat_hi(st, q);
    sins_quat_mul(inc, dq, q);
    for (int i = 0; i < 4; ++i) {
        sins_acc_add_fast(&st->q_body2launch[i], inc[i]);
    }
    quat_hi(st, q);
    sins_quat_to_dcm(&st->C_body2launch, q);
}

/* Integral over [t_{k-1}, t_k] of a quantity sampled at t_{k-2}, t_{k-1}, t_k, exact for a
 * quadratic: the trapezoid minus a twelfth of the second difference (Adams-Moulton,
 * (5 x_k + 8 x_{k-1} - x_{k-2}) h / 12, written so that a constant or linear input is integrated
 * without rounding bias in float). Trapezoid alone when x_{k-2} is unknown. */
static void step_integral(const sins_real_t x2[3], const sins_real_t x1[3], const sins_real_t x0[3],
                          int have_x2, sins_real_t h, sins_real_t out[3])
{
    for (int j = 0; j < 3; ++j) {
        const sins_real_t curv = have_x2 ? (x0[j] - x1[j]) - (x1[j] - x2[j]) : SINS_R(0.0);
        out[j] = (SINS_R(0.5) * (x1[j] + x0[j]) - curv * SINS_R(1.0 / 12.0)) * h;
    }
}

/* Attitude, eq. (7): rotation vector over the step = int omega (quadratic in time through the
 * last three rate samples) + the two-sample coning term (1/12) A0 x A1, with the angle
 * increments A0, A1 = omega_{k-1} h, omega_k h: h^2/12 omega_{k-1} x omega_k. */
static void nav_rotation_vector(const sins_state_t *st, int have2, const sins_real_t w1[3],
                                sins_real_t rot[3])
{
    const sins_real_t h = st->h_s;
    sins_real_t t[3];
    step_integral(st->omega_prev2, st->omega_prev, w1, have2, h, rot);
    sins_v3_cross(t, st->omega_prev, w1);
    const sins_real_t k = h * h * SINS_R(1.0 / 12.0);
    for (int j = 0; j < 3; ++j) {
        rot[j] += t[j] * k;
    }
}

/* Velocity, eq. (14), without gravity: dV = C_{k-1} (int W + int alpha x W + 1/2 int alpha x
 * (alpha x W)) in launch axes; int W quadratic like int omega, the rotation and sculling terms
 * for omega and W linear over the step (docs/equations.md); with Earth rotation the launch frame
 * turns by -omega_ie h over the step: (I - h/2 [w_ie x]). With the increments A = omega h and
 * F = W h at k-1 (0) and k (1), the rotation and sculling terms (A0 x F0 + A1 x F1) / 8
 * + A0 x F1 5/24 + A1 x F0 / 24 are h^2 (omega0 x (W0 / 8 + W1 5/24) + omega1 x (W0 / 24
 * + W1 / 8)), and 1/6 abar x (abar x vbar) is h^3/6 of the mid-step rates'. */
static void nav_velocity_increment(const sins_state_t *st, int have2, const sins_real_t w1[3],
                                   const sins_real_t f1[3], sins_real_t dv_launch[3])
{
    const sins_real_t h = st->h_s;
    const sins_real_t *w0 = st->omega_prev, *f0 = st->W_prev;
    sins_real_t dv[3], u0[3], u1[3], x0[3], x1[3], wbar[3], fbar[3], av[3], aav[3];
    step_integral(st->W_prev2, st->W_prev, f1, have2, h, dv);
    for (int j = 0; j < 3; ++j) {
        u0[j] = f0[j] * SINS_R(1.0 / 8.0) + f1[j] * SINS_R(5.0 / 24.0);
        u1[j] = f0[j] * SINS_R(1.0 / 24.0) + f1[j] * SINS_R(1.0 / 8.0);
        wbar[j] = SINS_R(0.5) * (w0[j] + w1[j]);
        fbar[j] = SINS_R(0.5) * (f0[j] + f1[j]);
    }
    sins_v3_cross(x0, w0, u0);
    sins_v3_cross(x1, w1, u1);
    sins_v3_cross(av, wbar, fbar);
    sins_v3_cross(aav, wbar, av);
    const sins_real_t h2 = h * h, h3_6 = h * h * h * SINS_R(1.0 / 6.0);
    for (int j = 0; j < 3; ++j) {
        dv[j] += (x0[j] + x1[j]) * h2 + aav[j] * h3_6;
    }
    sins_m3_mul_v3(dv_launch, &st->C_body2launch, dv); /* C at k-1 */
    if (st->cfg.earth_rotation) {
        sins_real_t t2[3];
        sins_v3_cross(t2, st->omega_ie_L_radps, dv_launch);
        sins_v3_axpy(dv_launch, dv_launch, SINS_R(-0.5) * h, t2);
    }
}

/* Gravity over the step at the mid-step position Rmid: the attraction (eq. 15-19 corrected),
 * with Earth rotation plus the centrifugal -w x (w x R_geo) (the plumb line) and the Coriolis
 * -2 w x V at the mid-step velocity V0 + (dV + g h) / 2. */
#if defined(__GNUC__)
__attribute__((always_inline)) inline /* into nav_update: no call on the flat-gravity path */
#endif
static void nav_gravity(const sins_state_t *st, const sins_real_t V0[3], const sins_real_t Rmid[3],
                        const sins_real_t dv_launch[3], sins_real_t g[3])
{
    gravity_launch(st, Rmid, g);
    if (!st->cfg.earth_rotation) {
        return;
    }
    const sins_real_t *w_ie = st->omega_ie_L_radps;
    const sins_real_t h = st->h_s;
    sins_real_t Vmid[3], Rgeo[3], cor[3], wr[3], cen[3];
    for (int j = 0; j < 3; ++j) {
        Rgeo[j] = st->R_L_launch_m[j] + Rmid[j];
    }
    sins_v3_cross(wr, w_ie, Rgeo);
    sins_v3_cross(cen, w_ie, wr);
    for (int j = 0; j < 3; ++j) {
        g[j] -= cen[j]; /* gravity = gravitation + centrifugal (the plumb line) */
        Vmid[j] = V0[j] + SINS_R(0.5) * (dv_launch[j] + g[j] * h);
    }
    sins_v3_cross(cor, w_ie, Vmid);
    for (int j = 0; j < 3; ++j) {
        g[j] -= SINS_R(2.0) * cor[j];
    }
}

/* One step of the strapdown equations, each step its function: the increments, the rotation
 * vector (7), the velocity increment (14), gravity at the midpoint, V and R (trapezoid), the
 * attitude, the Earth's turn of the launch frame. Kept out of line: its frame then never stacks
 * on the sensor solve's (an MCU stack budget). */
#if defined(__GNUC__)
__attribute__((noinline))
#endif
static void nav_update(sins_state_t *st, uint64_t k, const sins_real_t w1[3], const sins_real_t f1[3])
{
    const sins_real_t h = st->h_s;
    const int have2 = (k >= 2u);
    sins_real_t rot[3], dv_launch[3], R0[3], V0[3], Rmid[3], g[3];
    nav_rotation_vector(st, have2, w1, rot);
    nav_velocity_increment(st, have2, w1, f1, dv_launch);
    for (int j = 0; j < 3; ++j) {
        R0[j] = sins_acc_value(&st->R_launch_m[j]);
        V0[j] = sins_acc_value(&st->V_launch_mps[j]);
        Rmid[j] = R0[j] + SINS_R(0.5) * h * V0[j];
    }
    nav_gravity(st, V0, Rmid, dv_launch, g);
    for (int j = 0; j < 3; ++j) {
        sins_acc_add_fast(&st->V_launch_mps[j], dv_launch[j] + g[j] * h);
    }
    for (int j = 0; j < 3; ++j) { /* R += (V_{k-1} + V_k) h / 2 */
        const sins_real_t Vnew = sins_acc_value(&st->V_launch_mps[j]);
        sins_acc_add_fast(&st->R_launch_m[j], SINS_R(0.5) * (V0[j] + Vnew) * h);
    }
    attitude_update(st, rot);
    if (st->cfg.earth_rotation) {
        frame_rotation_update(st);
    }
}

/* Every part of q, V, R finite: x - x is 0 for a finite x and NaN for an infinite or NaN one,
 * and a sum with a NaN term is NaN (one add per value instead of a test and branch each). The
 * hi parts suffice: the update adds finite increments to a finite state (its own invariant:
 * a non-finite one is never kept) through TwoSum, whose error term is finite whenever its sum
 * is, and a non-finite intermediate sum of q's three additions leaves its final hi non-finite. */
static int nav_state_finite(const sins_state_t *st)
{
    sins_real_t z = SINS_R(0.0);
    for (int i = 0; i < 4; ++i) {
        z += st->q_body2launch[i].hi - st->q_body2launch[i].hi;
    }
    for (int j = 0; j < 3; ++j) {
        z += (st->V_launch_mps[j].hi - st->V_launch_mps[j].hi)
           + (st->R_launch_m[j].hi - st->R_launch_m[j].hi);
    }
    return z == SINS_R(0.0);
}

/* ---- One solution -------------------------------------------------------------------------- */

typedef sins_inversion_t inversion_t; /* what the inversion read, before anything is committed */

/* Linear model with misaligned instruments: the readings u_i are the input-axis components
 * R_i,in . v of the body vector v; v solves the 3x3 system (rows R_i,in). Aligned: untouched. */
static void linear_solve_axes(const sins_instr_cal_t cal[3], sins_real_t v[3])
{
    if (!cal[0].misaligned && !cal[1].misaligned && !cal[2].misaligned) {
        return;
    }
    sins_m3_t M;
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            M.m[i][j] = cal[i].R.m[i][j]; /* input axis of instrument i is axis i */
        }
    }
    const sins_real_t u[3] = {v[0], v[1], v[2]};
    sins_real_t x[3];
    if (SINS_FABS(sins_solve3(&M, u, SINS_R(0.5), x)) > SINS_R(0.5)) { /* |det| ~ 1 (|mis| < 0.1) */
        sins_v3_copy(v, x);
    }
}

static void linear_misaligned(const sins_state_t *st, sins_real_t w[3], sins_real_t f[3])
{
    linear_solve_axes(st->cal_gyro, w);
    linear_solve_axes(st->cal_accel, f);
}

/* Rate and specific force of the window's sample `at` (state untouched). */
static void invert(const sins_state_t *st, int at, int have3, int first, inversion_t *r)
{
    SINS_ASSERT(st->pol.n_in >= 2u);        /* two samples in the window at least */
    SINS_ASSERT(at == 1 || at == 2);      /* slot 1 (central) or 2 (the end) */
    SINS_ASSERT(have3 == (st->pol.n_in >= 3u));
    const sins_config_t *cfg = &st->cfg;
    const sins_params_t *p = &cfg->params;
    sins_angles_t a;
    differentiate(st, at, have3, &a);
    sins_real_t *w = r->w, *f = r->f;
    r->status = 0u;
    r->iters = 0u;
    if (cfg->model == SINS_MODEL_LINEAR) {
        for (int i = 0; i < 3; ++i) {
            const int g = (i + 2) % 3;
            w[i] = -p->gyro[i].C * a.beta[g] / p->gyro[i].H;
            f[i] = -p->accel[i].ky * a.phi[g] / (p->accel[i].m * p->accel[i].L);
        }
        if (st->cal_misaligned) {
            linear_misaligned(st, w, f);
        }
        if (!sins_v3_isfinite(w)) { /* cannot happen for finite angles; belt and braces */
            sins_v3_copy(w, st->omega_prev);
            r->status |= SINS_ST_OMEGA_HELD;
        }
        if (!sins_v3_isfinite(f)) {
            sins_v3_copy(f, st->W_prev);
            r->status |= SINS_ST_ACC_SINGULAR;
        }
    } else { /* w: finite from the solve (rc >= 1 or -1 tested), or held; f: tested or held */
        /* domega by the implicit backward difference (omega_k - omega_{k-1}) / h, solved together
         * with omega_k (stable to 4 kHz, docs/equations.md). At k = 0 there is no omega_{k-1}:
         * domega is the linear reading's derivative -C beta' / H instead. */
        sins_real_t wdot_const[3] = {0};
        const sins_real_t coef = first ? SINS_R(0.0) : SINS_R(1.0) / st->h_s;
        for (int i = 0; i < 3; ++i) {
            const int g = (i + 2) % 3;
            w[i] = first ? -p->gyro[i].C * a.beta[g] / p->gyro[i].H : st->omega_prev[i];
            wdot_const[i] = first ? -p->gyro[i].C * a.beta_d[g] / p->gyro[i].H
                                  : -coef * st->omega_prev[i];
        }
        const sins_instr_cal_t *cg = st->cal_misaligned ? st->cal_gyro : NULL;
        const sins_instr_cal_t *ca = st->cal_misaligned ? st->cal_accel : NULL;
        const int rc = sins_gyro_solve_cal(p, cg, cfg->model, &a, coef, wdot_const,
                                           cfg->newton_max_iter, cfg->newton_tol_radps, w);
        if (rc == -1 && sins_v3_isfinite(w)) {
            r->status |= SINS_ST_NEWTON_NOCONV;
            r->iters = cfg->newton_max_iter;
        } else if (rc < 0) {
            r->status |= SINS_ST_OMEGA_HELD;
            sins_v3_copy(w, st->omega_prev);
            r->iters = cfg->newton_max_iter;
        } else {
            r->iters = (uint32_t)rc;
        }
        sins_real_t domega[3];
        for (int i = 0; i < 3; ++i) {
            domega[i] = coef * w[i] + wdot_const[i];
        }
        int stuck = 0;
        sins_v3_copy(f, st->W_prev);
        if (sins_accel_solve_cal(p, ca, cfg->model, &a, domega, cfg->acc_det_min,
                                 cfg->stick_rate_radps, f, &stuck) != 0 || !sins_v3_isfinite(f)) {
            r->status |= SINS_ST_ACC_SINGULAR;
            sins_v3_copy(f, st->W_prev);
        }
        if (stuck) {
            r->status |= SINS_ST_STICTION;
        }
    }
}

/* The plausibility check (docs/equations.md "Implausible results"): every |omega_i| and |W_i|
 * within its limit, and the Newton step from the previous rate, |omega_k - omega_{k-1}| (the
 * angular acceleration of the implicit differencer times h), within wdot_max h. */
static int plausible(const void *core, const void *r_v, int first)
{
    const sins_state_t *st = core;
    const inversion_t *r = r_v;
    const sins_config_t *cfg = &st->cfg;
    const sins_real_t step_max = cfg->wdot_max_radps2 * st->h_s;
    int ok = 1;
    for (int i = 0; i < 3; ++i) {
        ok = ok && SINS_FABS(r->w[i]) <= cfg->omega_max_radps
             && SINS_FABS(r->f[i]) <= cfg->force_max_mps2
             && (first || SINS_FABS(r->w[i] - st->omega_prev[i]) <= step_max);
    }
    return ok;
}

/* Still implausible after the newest sample was rejected: the last good rate and force held
 * (the status: sins_policy.c). */
static void hold_implausible(const void *core, void *r_v)
{
    const sins_state_t *st = core;
    inversion_t *r = r_v;
    sins_v3_copy(r->w, st->omega_prev);
    sins_v3_copy(r->f, st->W_prev);
}

/* Commits the inversion r of sample k: navigation update, rate history, output (the status
 * counters: sins_policy.c). Returns SINS_ST_NONFINITE when the navigation state was held. */
static uint32_t commit(void *core, uint64_t k, int head, int first, uint32_t status,
                       const void *r_v, void *out_v)
{
    sins_state_t *st = core;
    const inversion_t *r = r_v;
    sins_solution_t *out = out_v;
    const sins_real_t *w = r->w, *f = r->f;
    uint32_t added = 0u;
    if (!first) {
        memcpy(st->saved_q, st->q_body2launch, sizeof st->saved_q); /* in the state, not on */
        memcpy(st->saved_V, st->V_launch_mps, sizeof st->saved_V);  /* the stack */
        memcpy(st->saved_R, st->R_launch_m, sizeof st->saved_R);
        nav_update(st, k, w, f);
        if (!nav_state_finite(st)) { /* keep the last finite navigation state */
            memcpy(st->q_body2launch, st->saved_q, sizeof st->saved_q);
            memcpy(st->V_launch_mps, st->saved_V, sizeof st->saved_V);
            memcpy(st->R_launch_m, st->saved_R, sizeof st->saved_R);
            sins_real_t q[4]; /* C is the DCM of q's hi parts everywhere: recomputed, not saved */
            quat_hi(st, q);
            sins_quat_to_dcm(&st->C_body2launch, q);
            added = SINS_ST_NONFINITE;
        }
    }
    if (head) { /* the integrals' history starts here, as at k = 0 */
        sins_v3_copy(st->omega_prev, w);
        sins_v3_copy(st->W_prev, f);
    }
    sins_v3_copy(st->omega_prev2, st->omega_prev);
    sins_v3_copy(st->W_prev2, st->W_prev);
    sins_v3_copy(st->omega_prev, w); /* and the last good rate and force (held) */
    sins_v3_copy(st->W_prev, f);

    out->k = k;
    out->status = status | added;
    out->newton_iter = r->iters;
    sins_v3_copy(out->omega_body_radps, w);
    sins_v3_copy(out->W_body_mps2, f);
    const sins_m3_t *C = &st->C_body2launch; /* M = C^T, read in place */
    euler_of_finite(C->m[0][0], C->m[1][0], C->m[2][0], C->m[2][1], C->m[2][2],
                    &out->pitch_rad, &out->yaw_rad, &out->roll_rad);
    for (int j = 0; j < 3; ++j) {
        out->V_launch_mps[j] = st->V_launch_mps[j];
        out->R_launch_m[j] = st->R_launch_m[j];
    }
    sins_solution_geodetic(st, out);
    st->counters.solutions_out++;
    return added;
}

static uint32_t op_invert(const void *core, int at, int have3, int fresh, void *r)
{
    invert(core, at, have3, fresh, r);
    return ((const inversion_t *)r)->status;
}

static const sins_core_ops_t k_ops = {
    op_sample_check, op_window_shift, op_window_take, op_window_restart, op_window_extrapolate,
    op_window_copy, op_invert, plausible, hold_implausible, commit,
    offsetof(sins_state_t, pol), offsetof(sins_state_t, counters), offsetof(sins_state_t, inv),
};

/* ---- API (the sequence: sins_policy.c) ------------------------------------------------------ */

int sins_step(sins_state_t *st, const sins_sample_t *in, sins_solution_t *out)
{
    return sins_policy_step(&k_ops, st, in, out);
}

int sins_finish(sins_state_t *st, sins_solution_t *out)
{
    return sins_policy_finish(&k_ops, st, out);
}

int sins_test_set_sample_count(sins_state_t *st, uint64_t n_in)
{
    return sins_policy_set_sample_count(&k_ops, st, n_in);
}
