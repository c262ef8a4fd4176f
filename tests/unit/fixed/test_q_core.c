/*
 * test_q_core.c - the whole fixed-point core: its compile-time defaults against
 * sins_config_default(), its configuration checks, and the core against the double core on the
 * same samples (tracking, bad samples, head of stream, gaps, implausible results, the 64-bit
 * sample index, the quaternion norm). The integer helpers: test_qmath.c.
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
#include "sins_q.h"
#include "sins_qmath.h"
#include "test_q_util.h"

/* The compile-time defaults are sins_config_default() in the fixed formats. */
static void test_defaults_match_the_float_defaults(void **state)
{
    (void)state;
    sins_config_t c;
    sins_q_config_t q;
    sins_config_default(&c);
    sins_q_config_default(&q);
    for (int i = 0; i < 3; ++i) {
        const sins_gyro_param_t *g = &c.params.gyro[i];
        const sins_accel_param_t *a = &c.params.accel[i];
        const double mL = a->m * a->L;
        assert_true(llabs(q.gyro[i].kB - llround(ldexp(g->B / g->H, SINS_Q_KB_FRAC))) <= 1);
        assert_true(llabs(q.gyro[i].kC - llround(ldexp(g->C / g->H, SINS_Q_KC_FRAC))) <= 1);
        assert_true(llabs(q.gyro[i].kQ - llround(ldexp(g->Q / g->H, SINS_Q_KQ_FRAC))) <= 1);
        assert_true(llabs(q.gyro[i].kD - llround(ldexp(g->b / g->H, SINS_Q_KD_FRAC))) <= 1);
        assert_true(llabs(q.accel[i].kY - llround(ldexp(a->ky / mL, SINS_Q_KY_FRAC))) <= 1);
        assert_true(llabs(q.accel[i].kI - llround(ldexp(a->I / mL, SINS_Q_KI_FRAC))) <= 1);
        assert_true(llabs(q.accel[i].kK - llround(ldexp(a->kd / mL, SINS_Q_KK_FRAC))) <= 1);
    }
    const double L = ldexp(1.0, SINS_Q_EARTH_LEN_LOG2);
    assert_true(llabs(q.earth.a - llround(ldexp(c.earth.a_m, SINS_Q_PC_FRAC))) <= 1);
    assert_true(llabs(q.earth.c - llround(ldexp(c.earth.c_m, SINS_Q_PC_FRAC))) <= 1);
    assert_true(fabs(qd(q.earth.GM, SINS_Q_GM_FRAC) * L * L / c.earth.GM_m3ps2 - 1.0) < 1e-9);
    assert_true(fabs(qd(q.earth.dCA, SINS_Q_DJ_FRAC) * L * L / c.earth.dCA_m2 - 1.0) < 2.5e-12); /* 5x */
    assert_true(fabs(qd(q.earth.dBA, SINS_Q_DJ_FRAC) * L * L / c.earth.dBA_m2 - 1.0) < 1.2e-10); /* 5x */
    assert_true(llabs(q.dt_s - llround(ldexp(c.dt_s, SINS_Q_DT_FRAC))) <= 1);
    assert_true(llabs(q.lat_rad - q28(c.lat_rad)) <= 1 && llabs(q.lon_rad - q28(c.lon_rad)) <= 1);
    assert_int_equal(q.model, c.model);
    assert_int_equal(q.gravity, c.gravity);
    assert_int_equal(q.earth_rotation, c.earth_rotation);
    /* the plausibility limits: sins_config_limits_from_params() of the same instruments */
    assert_true(llabs(q.omega_max_radps - llround(ldexp(c.omega_max_radps, SINS_Q_RATE_FRAC))) <= 1);
    assert_true(llabs(q.force_max_mps2 - llround(ldexp(c.force_max_mps2, SINS_Q_FORCE_FRAC))) <= 1);
    assert_true(fabs(qd(q.wdot_max_radps2, SINS_Q_WDOT_FRAC) / c.wdot_max_radps2 - 1.0) < 1e-9);
    /* below the formats' saturation (32 rad/s, 128 m/s^2): a clamped value is implausible */
    assert_true(q.omega_max_radps < INT32_MAX && q.force_max_mps2 < INT32_MAX);
}

static void test_invalid_config_rejected(void **state)
{
    (void)state;
    static sins_q_state_t st;
    sins_q_config_t c;
    sins_q_config_default(&c);
    assert_int_equal(sins_q_init(&st, &c), SINS_OK);
    assert_int_equal(sins_q_init(NULL, &c), SINS_E_ARG);
    for (int n = 0; n < 17; ++n) {
        sins_q_config_default(&c);
        switch (n) {
        case 0: c.gyro[1].kC = 0; break;
        case 1: c.accel[2].kY = -5; break;
        case 2: c.accel[0].kF = -1; break;
        case 3: c.dt_s = (int32_t)llround(ldexp(1.0 / 5000.0, SINS_Q_DT_FRAC)); break;
        case 4: c.dt_s = (int32_t)llround(ldexp(1.0 / 40.0, SINS_Q_DT_FRAC)); break;
        case 5: c.lat_rad = q28(1.6); break;
        case 6: c.model = (sins_model_t)7; break;
        case 7: c.gravity = (sins_gravity_t)3; break;
        case 8: c.newton_max_iter = 0u; break;
        case 9: c.angle_max_rad = q28(3.3); break;
        case 10: c.acc_det_min = Q_ONE30; break;
        case 11: c.earth_rotation = 2; break;
        case 12: c.gyro[0].kB = INT32_MAX; break; /* B/(H dt) >= 1.5: Newton's Jacobian overflows */
        case 13: c.omega_max_radps = 0; break;
        case 14: c.force_max_mps2 = -1; break;
        case 15: c.wdot_max_radps2 = 0; break;
        default: c.yaw_rad = q28(1.6); break;
        }
        assert_int_equal(sins_q_init(&st, &c), SINS_E_CONFIG);
    }
}

/* ---- the whole core against the double core --------------------------------------------- */

/* Smooth angles quantised to 2^-18 rad (as on the bus), the same values to both cores. */
static double angle_at(int k, int ch, double amp)
{
    const double t = k * 1e-3;
    const double w = 2.0 + 1.3 * ch;
    return ldexp(nearbyint(ldexp(amp * sin(w * t + ch) + 0.02 * ch, 18)), -18);
}

static void run_both(sins_model_t model, sins_gravity_t grav, int rot, int steps, double amp,
                     double tol_w, double tol_f, double tol_att, double tol_pos)
{
    static sins_state_t sd;
    static sins_q_state_t sq;
    sins_config_t c;
    sins_q_config_t q;
    sins_config_default(&c);
    sins_q_config_default(&q);
    c.model = q.model = model;
    c.gravity = q.gravity = grav;
    c.earth_rotation = q.earth_rotation = rot;
    assert_int_equal(sins_init(&sd, &c), SINS_OK);
    assert_int_equal(sins_q_init(&sq, &q), SINS_OK);
    double ew = 0, ef = 0, ea = 0, ep = 0;
    for (int k = 0; k < steps; ++k) {
        sins_sample_t a = {{0}, {0}, 0};
        sins_q_sample_t b = {{0}, {0}, 0};
        for (int j = 0; j < 3; ++j) {
            a.beta_rad[j] = angle_at(k, j, amp);
            a.phi_rad[j] = angle_at(k, 3 + j, amp);
            b.beta_rad[j] = q28(a.beta_rad[j]);
            b.phi_rad[j] = q28(a.phi_rad[j]);
        }
        sins_solution_t o;
        sins_q_solution_t p;
        const int r1 = sins_step(&sd, &a, &o), r2 = sins_q_step(&sq, &b, &p);
        assert_int_equal(r1, r2);
        if (r1 != 1) {
            continue;
        }
        assert_int_equal(o.k, p.k);
        assert_int_equal(o.status & ~SINS_ST_NEWTON_NOCONV, p.status & ~SINS_ST_NEWTON_NOCONV);
        for (int j = 0; j < 3; ++j) {
            ew = fmax(ew, fabs(o.omega_body_radps[j] - qd(p.omega_body_radps[j], SINS_Q_RATE_FRAC)));
            ef = fmax(ef, fabs(o.W_body_mps2[j] - qd(p.W_body_mps2[j], SINS_Q_FORCE_FRAC)));
            ep = fmax(ep, fabs(sins_acc_value(&o.R_launch_m[j]) - qd(p.R_launch_m[j], SINS_Q_POS_FRAC)));
        }
        ea = fmax(ea, fabs(o.pitch_rad - qd(p.pitch_rad, SINS_Q_ANGLE_FRAC)));
        ea = fmax(ea, fabs(o.yaw_rad - qd(p.yaw_rad, SINS_Q_ANGLE_FRAC)));
        ea = fmax(ea, fabs(o.roll_rad - qd(p.roll_rad, SINS_Q_ANGLE_FRAC)));
        assert_int_equal(p.status & SINS_ST_SATURATED, 0u);
    }
    print_message("model %d gravity %d rotation %d: |d omega| %.3g rad/s, |d W| %.3g m/s^2, "
                  "|d angle| %.3g rad, |d R| %.3g m\n", model, grav, rot, ew, ef, ea, ep);
    ASSERT_LE(ew, tol_w);
    ASSERT_LE(ef, tol_f);
    ASSERT_LE(ea, tol_att);
    ASSERT_LE(ep, tol_pos);
}

static void test_fixed_core_tracks_double_core(void **state)
{
    (void)state;
    /* 10 s at 1 kHz of 0.2 rad swings (rates ~ 10 rad/s, forces ~ 10 m/s^2) */
    /* measured: 1.3e-8 / 4.8e-8 rad/s, 4e-8 / 9e-7 m/s^2, 7e-8 rad, 5e-6 m */
    run_both(SINS_MODEL_LINEAR, SINS_GRAVITY_FLAT, 0, 10000, 0.2, 5e-8, 2e-7, 3e-7, 2e-5);
    run_both(SINS_MODEL_STATIC, SINS_GRAVITY_FLAT, 0, 10000, 0.2, 2e-7, 3e-6, 3e-7, 2e-5);
    run_both(SINS_MODEL_DYNAMIC, SINS_GRAVITY_FLAT, 0, 10000, 0.2, 2e-7, 3e-6, 3e-7, 2e-5);
    run_both(SINS_MODEL_DYNAMIC, SINS_GRAVITY_EARTH, 1, 10000, 0.2, 2e-7, 3e-6, 3e-7, 2e-5);
}

static void test_bad_samples_flagged_like_the_float_core(void **state)
{
    (void)state;
    static sins_q_state_t st;
    sins_q_config_t c;
    sins_q_config_default(&c);
    assert_int_equal(sins_q_init(&st, &c), SINS_OK);
    sins_q_solution_t o;
    sins_q_sample_t s = {{0}, {0}, 0};
    uint32_t seen = 0u;
    for (int k = 0; k < 40; ++k) {
        s.missing = (k == 10);
        s.beta_rad[0] = (k == 20) ? INT32_MAX : q28(0.01);
        if (sins_q_step(&st, &s, &o) == 1) {
            seen |= o.status;
        }
    }
    assert_true(seen & SINS_ST_SAMPLE_MISSING);
    assert_true(seen & SINS_ST_INPUT_REJECTED);
    assert_int_equal(st.counters.samples_missing, 1u);
    assert_int_equal(st.counters.input_rejected, 1u);
    assert_int_equal(sins_q_finish(&st, &o), 1);
    assert_int_equal(sins_q_step(&st, &s, &o), SINS_E_STATE);
    /* angles at the edge of the range for long: saturation is flagged, nothing wraps */
    assert_int_equal(sins_q_init(&st, &c), SINS_OK);
    uint32_t sat = 0u;
    for (int k = 0; k < 2000; ++k) {
        for (int j = 0; j < 3; ++j) {
            s.beta_rad[j] = (k & 1) ? c.angle_max_rad : -c.angle_max_rad;
            s.phi_rad[j] = (k & 2) ? c.angle_max_rad : -c.angle_max_rad;
        }
        s.missing = 0;
        if (sins_q_step(&st, &s, &o) == 1) {
            sat |= o.status & SINS_ST_SATURATED;
            int32_t qn = 0;
            for (int i = 0; i < 4; ++i) {
                qn = (int32_t)(qn + (st.q_body2launch[i].v != 0));
            }
            assert_true(qn > 0); /* the quaternion never collapses to zero */
        }
    }
    assert_true(sat != 0u);
    assert_true(st.saturated > 0u);
}

/* The fixed twin of test_lost_head_of_stream_restarts_the_window (test_inversion.c): with the
 * first m samples lost the window starts at the first good one and the state is held until
 * then; with constant angles the run is the clean one m - 1 samples later, bit for bit. */
static void test_lost_head_of_stream_restarts_the_window(void **state)
{
    (void)state;
    static sins_q_state_t clean, head;
    enum { N = 60 };
    static sins_q_solution_t ref[N];
    sins_q_config_t c;
    sins_q_config_default(&c);
    const sins_q_sample_t s = {{q28(0.01), q28(-0.004), q28(0.002)},
                               {q28(0.03), q28(-0.2), q28(0.01)}, 0};
    assert_int_equal(sins_q_init(&clean, &c), SINS_OK);
    for (uint32_t k = 0; k <= N; ++k) {
        sins_q_solution_t o;
        if (sins_q_step(&clean, &s, &o) == 1) {
            ref[o.k] = o;
        }
    }
    const uint32_t heads[] = {1u, 2u, 5u};
    for (unsigned i = 0; i < sizeof heads / sizeof heads[0]; ++i) {
        const uint32_t m = heads[i];
        assert_int_equal(sins_q_init(&head, &c), SINS_OK);
        long long err_wf = 0, err_vr = 0, err_held = 0;
        for (uint32_t k = 0; k <= N; ++k) {
            sins_q_sample_t h = s;
            h.missing = (k < m);
            sins_q_solution_t b;
            if (sins_q_step(&head, &h, &b) != 1) {
                continue;
            }
            if (b.k < m) { /* held: the initial state */
                for (int j = 0; j < 3; ++j) {
                    err_held = llmax(err_held, llabs((long long)(b.V_launch_mps[j]
                                                                 - ref[0].V_launch_mps[j])));
                    err_held = llmax(err_held, llabs((long long)(b.R_launch_m[j]
                                                                 - ref[0].R_launch_m[j])));
                }
                continue;
            }
            const sins_q_solution_t *a = &ref[b.k], *a_nav = &ref[b.k + 1u - m];
            for (int j = 0; j < 3; ++j) {
                if (b.k >= m + 1u) {
                    err_wf = llmax(err_wf, llabs((long long)a->omega_body_radps[j]
                                                 - b.omega_body_radps[j]));
                    err_wf = llmax(err_wf, llabs((long long)a->W_body_mps2[j] - b.W_body_mps2[j]));
                }
                err_vr = llmax(err_vr, llabs((long long)(a_nav->V_launch_mps[j]
                                                         - b.V_launch_mps[j])));
                err_vr = llmax(err_vr, llabs((long long)(a_nav->R_launch_m[j] - b.R_launch_m[j])));
            }
        }
        assert_int_equal(head.counters.samples_missing, m);
        print_message("lost head of %u: omega/W %lld LSB, V/R %lld LSB, held %lld LSB\n",
                      (unsigned)m, err_wf, err_vr, err_held);
        assert_int_equal(err_wf, 0); /* the same operations on the same numbers */
        assert_int_equal(err_vr, 0);
        assert_int_equal(err_held, 0);
    }
}

/* ---- implausible results: the policy and bit of the float cores (issue 15, defect 6) ----- */

/* The smooth motion of test_inversion.c's smooth_sample, quantised to 2^-18 rad. */
static double smooth_angle(int k, int ch)
{
    const double t = 1e-3 * k;
    const int j = ch % 3;
    const double x = (ch < 3) ? 0.05 * sin(3.0 * t + j) + 0.01 * j
                              : 0.1 * cos(2.0 * t + 0.5 * j) - (j == 0 ? 0.2268 : 0.0);
    return ldexp(nearbyint(ldexp(x, 18)), -18);
}

/* A single in-range sample the instruments cannot have produced (the cases of
 * test_implausible_sample_is_rejected_like_an_out_of_range_one): the fixed core flags it
 * SINS_ST_IMPLAUSIBLE on the same solutions as the double core, rejects it (its solutions are
 * those of the same stream with the sample out of range, bit for bit) and stays within
 * 1e-6 rad/s and 1e-5 m/s^2 of the double core on every solution. Before, the fixed core only
 * saturated (rates clamped at 32 rad/s, flagged 0x102) and integrated the clamped values. */
static void test_implausible_sample_like_the_float_core(void **state)
{
    (void)state;
    static sins_state_t sd;
    static sins_q_state_t sq, sr;
    enum { N = 300, AT = 120 };
    const struct { sins_model_t model; int ch; double value; } cases[] = {
        {SINS_MODEL_DYNAMIC, 2, 1.0}, {SINS_MODEL_DYNAMIC, 4, 0.5}, {SINS_MODEL_DYNAMIC, 0, 0.1},
        {SINS_MODEL_STATIC, 2, 1.0}, {SINS_MODEL_LINEAR, 2, 1.0}};
    for (unsigned c = 0; c < sizeof cases / sizeof cases[0]; ++c) {
        sins_config_t dc;
        sins_q_config_t qc;
        sins_config_default(&dc);
        sins_q_config_default(&qc);
        dc.model = qc.model = cases[c].model;
        dc.gravity = qc.gravity = SINS_GRAVITY_FLAT;
        dc.earth_rotation = qc.earth_rotation = 0;
        assert_int_equal(sins_init(&sd, &dc), SINS_OK);
        assert_int_equal(sins_q_init(&sq, &qc), SINS_OK);
        assert_int_equal(sins_q_init(&sr, &qc), SINS_OK);
        uint32_t seen = 0u;
        double ew = 0.0, ef = 0.0;
        long long diff = 0;
        for (int k = 0; k < N; ++k) {
            sins_sample_t a = {{0}, {0}, 0};
            sins_q_sample_t b = {{0}, {0}, 0};
            for (int ch = 0; ch < 6; ++ch) {
                const double x = (k == AT && ch == cases[c].ch) ? cases[c].value : smooth_angle(k, ch);
                sins_real_t *pa = (ch < 3) ? &a.beta_rad[ch] : &a.phi_rad[ch - 3];
                int32_t *pb = (ch < 3) ? &b.beta_rad[ch] : &b.phi_rad[ch - 3];
                *pa = x;
                *pb = q28(x);
            }
            sins_q_sample_t r = b;
            if (k == AT) {
                int32_t *pr = (cases[c].ch < 3) ? &r.beta_rad[cases[c].ch] : &r.phi_rad[cases[c].ch - 3];
                *pr = q28(2.0);
            }
            sins_solution_t o;
            sins_q_solution_t p, pr;
            const int r1 = sins_step(&sd, &a, &o), r2 = sins_q_step(&sq, &b, &p);
            assert_int_equal(r1, r2);
            assert_int_equal(sins_q_step(&sr, &r, &pr), r2);
            if (r1 != 1) {
                continue;
            }
            seen |= p.status;
            const uint32_t mask = ~(SINS_ST_NEWTON_NOCONV | SINS_ST_SATURATED);
            assert_int_equal(o.status & mask, p.status & mask);
            if (p.k + 1u != AT || cases[c].model == SINS_MODEL_DYNAMIC) {
                assert_int_equal(p.status & ~SINS_ST_IMPLAUSIBLE, pr.status);
            }
            for (int j = 0; j < 3; ++j) {
                ew = fmax(ew, fabs(o.omega_body_radps[j] - qd(p.omega_body_radps[j], SINS_Q_RATE_FRAC)));
                ef = fmax(ef, fabs(o.W_body_mps2[j] - qd(p.W_body_mps2[j], SINS_Q_FORCE_FRAC)));
                diff = llmax(diff, llabs((long long)p.omega_body_radps[j] - pr.omega_body_radps[j]));
                diff = llmax(diff, llabs((long long)p.W_body_mps2[j] - pr.W_body_mps2[j]));
                diff = llmax(diff, llabs((long long)(p.V_launch_mps[j] - pr.V_launch_mps[j])));
                diff = llmax(diff, llabs((long long)(p.R_launch_m[j] - pr.R_launch_m[j])));
                assert_true(llabs(p.omega_body_radps[j]) <= qc.omega_max_radps);
                assert_true(llabs(p.W_body_mps2[j]) <= qc.force_max_mps2);
            }
        }
        print_message("model %d, implausible channel %d = %g rad: fixed vs double %.3g rad/s, "
                      "%.3g m/s^2; vs the rejected run %lld LSB\n", cases[c].model, cases[c].ch,
                      cases[c].value, ew, ef, diff);
        assert_true(seen & SINS_ST_IMPLAUSIBLE);
        assert_int_equal(sq.counters.implausible, 1u);
        assert_int_equal(sd.counters.implausible, 1u);
        assert_int_equal(diff, 0);
        ASSERT_LE(ew, 1e-6);
        ASSERT_LE(ef, 1e-5);
    }
}

/* The sample count through 2^32 and the hook's refusals, as test_nav.c (test_twin.h). */
static void test_sample_index_runs_through_2_pow_32(void **state)
{
    (void)state;
    static sins_q_state_t a, b;
    const twin_core_t core = twin_q(&a, &b);
    twin_index_through_2_pow_32(&core);
}

/* The gap policy on moving angles, every model, as test_inversion.c (test_twin.h), here with
 * Earth gravity and rotation (the default configuration). */
static void test_gap_on_moving_angles_follows_the_policy(void **state)
{
    (void)state;
    static sins_q_state_t sg, sf;
    const twin_core_t fixed = twin_q(&sg, &sf);
    assert_true(twin_gap_on_moving_angles(&fixed) > 0);
}

/* The fixed twin of test_a_lasting_change_is_read_after_the_gap (test_inversion.c): a gyro
 * angle that steps to 0.8 rad and stays, with or without a 10-sample gap over the step, is read
 * after the held gap (rates started afresh there), every solution from 20 samples on unflagged
 * and bit for bit the run with the new angle throughout (not locked out). */
static void test_a_lasting_change_is_read_after_the_gap(void **state)
{
    (void)state;
    static sins_q_state_t st, ref;
    for (int gap = 0; gap < 2; ++gap) {
        sins_q_config_t c;
        sins_q_config_default(&c);
        c.gravity = SINS_GRAVITY_FLAT;
        c.earth_rotation = 0;
        assert_int_equal(sins_q_init(&st, &c), SINS_OK);
        assert_int_equal(sins_q_init(&ref, &c), SINS_OK);
        int bad_after = 0, n_ok = 0;
        long long err = 0;
        for (int k = 0; k < 100; ++k) {
            sins_q_sample_t s = {{q28(0.01), 0, 0}, {q28(-0.2268), 0, 0}, 0};
            if (k >= 40) {
                s.beta_rad[2] = q28(0.8);
            }
            sins_q_sample_t r = s;
            r.beta_rad[2] = q28(0.8);
            s.missing = gap && (k >= 40 && k < 50);
            sins_q_solution_t o, p;
            const int got = sins_q_step(&st, &s, &o);
            (void)sins_q_step(&ref, &r, &p);
            if (got != 1 || o.k < 60u) {
                continue;
            }
            bad_after |= (o.status != 0u);
            for (int j = 0; j < 3; ++j) {
                err = llmax(err, llabs((long long)o.omega_body_radps[j] - p.omega_body_radps[j]));
                err = llmax(err, llabs((long long)o.W_body_mps2[j] - p.W_body_mps2[j]));
            }
            ++n_ok;
        }
        print_message("a lasting step (gap %d): %lld LSB from the run with the new angle, "
                      "flags after %d\n", gap, err, bad_after);
        assert_int_equal(bad_after, 0);
        assert_int_equal(n_ok, 39);
        assert_int_equal(err, 0); /* measured: bit for bit */
    }
}

static void test_quaternion_stays_unit(void **state)
{
    (void)state;
    static sins_q_state_t st;
    sins_q_config_t c;
    sins_q_config_default(&c);
    c.model = SINS_MODEL_LINEAR;
    c.gravity = SINS_GRAVITY_FLAT;
    c.earth_rotation = 0;
    assert_int_equal(sins_q_init(&st, &c), SINS_OK);
    sins_q_solution_t o;
    double worst = 0.0;
    for (int k = 0; k < 60000; ++k) { /* a coning motion for 60 s */
        sins_q_sample_t s = {{0}, {0}, 0};
        s.beta_rad[0] = q28(0.05 * sin(k * 0.01));
        s.beta_rad[1] = q28(0.05 * cos(k * 0.01));
        s.beta_rad[2] = q28(0.02);
        if (sins_q_step(&st, &s, &o) == 1) {
            double n2 = 0.0;
            for (int i = 0; i < 4; ++i) {
                n2 += qd(st.q_body2launch[i].v, 30) * qd(st.q_body2launch[i].v, 30);
            }
            worst = fmax(worst, fabs(n2 - 1.0));
        }
    }
    print_message("quaternion: max ||q|^2 - 1| over 60000 steps %.3g\n", worst);
    ASSERT_LE(worst, 1e-8);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults_match_the_float_defaults),
        cmocka_unit_test(test_invalid_config_rejected),
        cmocka_unit_test(test_fixed_core_tracks_double_core),
        cmocka_unit_test(test_bad_samples_flagged_like_the_float_core),
        cmocka_unit_test(test_lost_head_of_stream_restarts_the_window),
        cmocka_unit_test(test_quaternion_stays_unit),
        cmocka_unit_test(test_implausible_sample_like_the_float_core),
        cmocka_unit_test(test_sample_index_runs_through_2_pow_32),
        cmocka_unit_test(test_gap_on_moving_angles_follows_the_policy),
        cmocka_unit_test(test_a_lasting_change_is_read_after_the_gap),
    };
    return cmocka_run_group_tests_name("fixed point core (sins_q)", tests, NULL, NULL);
}
