/*
 * replay_core_q.c - replay_core.h on the fixed-point core: the double configuration and
 * samples of the tool are rounded to the core's formats here, its solutions scaled back.
 * A value that does not fit its format makes replay_core_init return SINS_E_CONFIG.
 */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "replay_core.h"
#include "sins_q.h"
#include "sins_q_align.h"

static sins_q_state_t st;
static sins_q_config_t qcfg;       /* the configuration in the core's formats (the alignment's) */
static sins_q_solution_t last_qs; /* the last solution, for replay_core_align_apply */
static sins_q_align_t qal;        /* the integer alignment (tens of kB: static) */
static sins_q_align_result_t qres;

const char *replay_core_name(void) { return "fixed point (sins_q)"; }

/* round(x 2^frac) into [lo, hi]; *ok = 0 when x is not finite or outside. */
static int64_t to_q(double x, int frac, double lo, double hi, int *ok)
{
    const double v = x * ldexp(1.0, frac);
    if (!(v >= lo && v <= hi)) {
        *ok = 0;
        return 0;
    }
    return (int64_t)llround(v);
}

static int32_t q32(double x, int frac, int *ok)
{
    return (int32_t)to_q(x, frac, -2147483647.0, 2147483647.0, ok);
}

static double from_q(int64_t v, int frac) { return ldexp((double)v, -frac); }

int replay_core_init(const sins_config_t *c)
{
    sins_q_config_t q;
    int ok = 1;
    sins_q_config_default(&q);
    for (int i = 0; i < 3; ++i) {
        const sins_gyro_param_t *g = &c->params.gyro[i];
        const sins_accel_param_t *a = &c->params.accel[i];
        const double mL = (double)a->m * (double)a->L;
        q.gyro[i].kB = q32(g->B / g->H, SINS_Q_KB_FRAC, &ok);
        q.gyro[i].kC = q32(g->C / g->H, SINS_Q_KC_FRAC, &ok);
        q.gyro[i].kQ = q32(g->Q / g->H, SINS_Q_KQ_FRAC, &ok);
        q.gyro[i].kD = q32(g->b / g->H, SINS_Q_KD_FRAC, &ok);
        q.accel[i].kY = q32(a->ky / mL, SINS_Q_KY_FRAC, &ok);
        q.accel[i].kI = q32(a->I / mL, SINS_Q_KI_FRAC, &ok);
        q.accel[i].kK = q32(a->kd / mL, SINS_Q_KK_FRAC, &ok);
        q.accel[i].kF = q32(a->Qco / mL, SINS_Q_KF_FRAC, &ok);
        q.vel_launch_mps[i] = to_q(c->vel_launch_mps[i], SINS_Q_VEL_FRAC, -9e18, 9e18, &ok);
        for (int n = 0; n < 2; ++n) { /* instrument terms: bias and mis in the angle format */
            const sins_instr_terms_t *t = n ? &c->params.accel_terms[i] : &c->params.gyro_terms[i];
            sins_q_terms_t *qt = n ? &q.accel_terms[i] : &q.gyro_terms[i];
            qt->bias_rad = q32(t->bias_rad, SINS_Q_ANGLE_FRAC, &ok);
            qt->scale = q32(t->scale, SINS_Q_UNIT_FRAC, &ok);
            for (int j = 0; j < 3; ++j) {
                qt->mis_rad[j] = q32(t->mis_rad[j], SINS_Q_ANGLE_FRAC, &ok);
            }
        }
    }
    const double L = ldexp(1.0, SINS_Q_EARTH_LEN_LOG2);
    q.model = c->model;
    q.gravity = c->gravity;
    q.earth_rotation = c->earth_rotation;
    q.earth.a = q32(c->earth.a_m, SINS_Q_PC_FRAC, &ok);
    q.earth.b = q32(c->earth.b_m, SINS_Q_PC_FRAC, &ok);
    q.earth.c = q32(c->earth.c_m, SINS_Q_PC_FRAC, &ok);
    q.earth.GM = to_q(c->earth.GM_m3ps2 / (L * L), SINS_Q_GM_FRAC, -9e18, 9e18, &ok);
    q.earth.dBA = to_q(c->earth.dBA_m2 / (L * L), SINS_Q_DJ_FRAC, -9e18, 9e18, &ok);
    q.earth.dCA = to_q(c->earth.dCA_m2 / (L * L), SINS_Q_DJ_FRAC, -9e18, 9e18, &ok);
    q.earth.omega_ie = q32(c->earth.omega_ie_radps, SINS_Q_EARTH_RATE_FRAC, &ok);
    q.dt_s = q32(c->dt_s, SINS_Q_DT_FRAC, &ok);
    q.lat_rad = q32(c->lat_rad, SINS_Q_ANGLE_FRAC, &ok);
    q.lon_rad = q32(c->lon_rad, SINS_Q_ANGLE_FRAC, &ok);
    q.alt_m = q32(c->alt_m, SINS_Q_PC_FRAC, &ok);
    q.azimuth_rad = q32(c->azimuth_rad, SINS_Q_ANGLE_FRAC, &ok);
    q.pitch_rad = q32(c->pitch_rad, SINS_Q_ANGLE_FRAC, &ok);
    q.yaw_rad = q32(c->yaw_rad, SINS_Q_ANGLE_FRAC, &ok);
    q.roll_rad = q32(c->roll_rad, SINS_Q_ANGLE_FRAC, &ok);
    q.newton_max_iter = c->newton_max_iter;
    q.acc_det_min = q32(c->acc_det_min, SINS_Q_UNIT_FRAC, &ok);
    q.angle_max_rad = q32(c->angle_max_rad, SINS_Q_ANGLE_FRAC, &ok);
    q.stick_rate_radps = q32(c->stick_rate_radps, SINS_Q_ANGLE_D_FRAC, &ok);
    /* the plausibility limits, clamped to the formats (a saturated value is beyond any limit) */
    q.omega_max_radps = (int32_t)to_q(fmin(c->omega_max_radps, 31.9), SINS_Q_RATE_FRAC, 1.0, 2147483647.0, &ok);
    q.force_max_mps2 = (int32_t)to_q(fmin(c->force_max_mps2, 127.9), SINS_Q_FORCE_FRAC, 1.0, 2147483647.0, &ok);
    q.wdot_max_radps2 = (int32_t)to_q(fmin(c->wdot_max_radps2, 32767.0), SINS_Q_WDOT_FRAC, 1.0, 2147483647.0, &ok);
    /* newton_tol_radps keeps the fixed build's default: the float one is relative to its eps */
    qcfg = q;
    return ok ? sins_q_init(&st, &q) : SINS_E_CONFIG;
}

static void to_real(const sins_q_solution_t *q, sins_solution_t *s)
{
    s->k = q->k;
    s->status = q->status;
    s->newton_iter = q->newton_iter;
    for (int j = 0; j < 3; ++j) {
        s->omega_body_radps[j] = from_q(q->omega_body_radps[j], SINS_Q_RATE_FRAC);
        s->W_body_mps2[j] = from_q(q->W_body_mps2[j], SINS_Q_FORCE_FRAC);
        s->V_launch_mps[j].hi = from_q(q->V_launch_mps[j], SINS_Q_VEL_FRAC);
        s->V_launch_mps[j].lo = 0.0;
        s->R_launch_m[j].hi = from_q(q->R_launch_m[j], SINS_Q_POS_FRAC);
        s->R_launch_m[j].lo = 0.0;
    }
    s->pitch_rad = from_q(q->pitch_rad, SINS_Q_ANGLE_FRAC);
    s->yaw_rad = from_q(q->yaw_rad, SINS_Q_ANGLE_FRAC);
    s->roll_rad = from_q(q->roll_rad, SINS_Q_ANGLE_FRAC);
    s->lat_rad = from_q(q->lat_rad, SINS_Q_ANGLE_FRAC);
    s->lon_rad = from_q(q->lon_rad, SINS_Q_ANGLE_FRAC);
    s->h_m = from_q(q->h_m, SINS_Q_PC_FRAC);
    s->lat_lo_rad = 0.0;
    s->lon_lo_rad = 0.0;
    s->h_lo_m = 0.0;
}

/* the sample in the core's format (beyond it: past angle_max, so rejected and flagged) */
static void to_q_sample(const sins_sample_t *in, sins_q_sample_t *q)
{
    int ok = 1;
    for (int j = 0; j < 3; ++j) {
        q->beta_rad[j] = q32(in->beta_rad[j], SINS_Q_ANGLE_FRAC, &ok);
        q->phi_rad[j] = q32(in->phi_rad[j], SINS_Q_ANGLE_FRAC, &ok);
        if (!ok) {
            q->beta_rad[j] = INT32_MAX;
            ok = 1;
        }
    }
    q->missing = in->missing;
}

int replay_core_step(const sins_sample_t *in, sins_solution_t *out)
{
    sins_q_sample_t q;
    to_q_sample(in, &q);
    sins_q_solution_t qs;
    const int rc = sins_q_step(&st, &q, &qs);
    if (rc == 1) {
        last_qs = qs;
        to_real(&qs, out);
    }
    return rc;
}

int replay_core_finish(sins_solution_t *out)
{
    sins_q_solution_t qs;
    const int rc = sins_q_finish(&st, &qs);
    if (rc == 1) {
        last_qs = qs;
        to_real(&qs, out);
    }
    return rc;
}

int replay_core_align_init(const sins_config_t *cfg, double window_s, int have_heading,
                           double heading_rad)
{
    int ok = 1;
    (void)cfg; /* replay_core_init converted it into qcfg */
    const int32_t w = q32(window_s, SINS_QA_WIN_FRAC, &ok);
    /* the option parser takes finite headings only; wrapped into the angle format's range */
    const int32_t h = have_heading
                    ? q32(remainder(heading_rad, 6.283185307179586), SINS_Q_ANGLE_FRAC, &ok) : 0;
    return ok ? sins_q_align_init(&qal, &qcfg, w, have_heading, h) : SINS_E_CONFIG;
}

int replay_core_align_push(const sins_sample_t *in)
{
    sins_q_sample_t q;
    to_q_sample(in, &q);
    return sins_q_align_push(&qal, &q);
}

uint32_t replay_core_align_window_samples(void) { return sins_q_align_window_samples(&qal); }

/* the integer result in the double fields, for the report line */
void replay_core_align_finish(sins_align_result_t *res)
{
    sins_q_align_finish(&qal, &qres);
    memset(res, 0, sizeof *res);
    res->status = (sins_align_status_t)qres.status;
    res->reason = (sins_align_reason_t)qres.reason;
    res->value = from_q(qres.value, SINS_QA_VALUE_FRAC);
    res->limit = from_q(qres.limit, SINS_QA_VALUE_FRAC);
    res->window_s = from_q(qres.window_s, SINS_Q_DT_FRAC);
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            res->M_end.m[r][c] = from_q(qres.M_end[r][c], SINS_QA_UNIT_FRAC);
        }
    }
    res->pitch_rad = from_q(qres.pitch_rad, SINS_Q_ANGLE_FRAC);
    res->yaw_rad = from_q(qres.yaw_rad, SINS_Q_ANGLE_FRAC);
    res->roll_rad = from_q(qres.roll_rad, SINS_Q_ANGLE_FRAC);
    res->heading_rad = from_q(qres.heading_rad, SINS_Q_ANGLE_FRAC);
    res->level_pitch_rad = from_q(qres.level_pitch_rad, SINS_Q_ANGLE_FRAC);
    res->level_roll_rad = from_q(qres.level_roll_rad, SINS_Q_ANGLE_FRAC);
    res->sigma_level_rad = from_q(qres.sigma_level_rad, SINS_QA_SIGMA_LEVEL_FRAC);
    res->sigma_azimuth_rad = qres.sigma_azimuth_rad < 0
                           ? -1.0 : from_q(qres.sigma_azimuth_rad, SINS_QA_SIGMA_AZ_FRAC);
    res->external_heading = qres.external_heading;
    res->still = qres.still;
}

const char *replay_core_align_reason_name(sins_align_reason_t r)
{
    return sins_q_align_reason_name((sins_align_reason_t)r);
}

int replay_core_align_apply(const sins_align_result_t *res, sins_solution_t *out)
{
    if (res == NULL || out == NULL || qres.status != SINS_ALIGN_OK || last_qs.k != out->k) {
        return SINS_E_ARG;
    }
    last_qs.status = out->status;
    const int rc = sins_q_align_apply(&st, qres.q_body2launch, &last_qs);
    to_real(&last_qs, out);
    return rc;
}
