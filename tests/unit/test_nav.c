/*
 * test_nav.c - attitude and navigation integration against closed forms. The linear model reads
 * omega_i = -C beta / H and W_i = -ky phi / (m L) exactly, so feeding it beta = -H omega / C and
 * phi = -m L W / ky drives the integrator with a known rate and specific force.
 */
#include "test_util.h"

#include <float.h>
#include <stdio.h>
#include <string.h>

static sins_config_t linear_config(void)
{
    sins_config_t c;
    test_config_flat(&c);
    c.model = SINS_MODEL_LINEAR;
    return c;
}

static sins_sample_t sample_from(const sins_params_t *p, const double w[3], const double f[3])
{
    sins_sample_t s = {{0}, {0}, 0};
    for (int i = 0; i < 3; ++i) {
        s.beta_rad[ax_g(i)] = (sins_real_t)(-(double)p->gyro[i].H * w[i] / (double)p->gyro[i].C);
        s.phi_rad[ax_g(i)] = (sins_real_t)(-(double)p->accel[i].m * (double)p->accel[i].L * f[i]
                                           / (double)p->accel[i].ky);
    }
    return s;
}

typedef struct {
    double m[3][3];
} m3d_t;

static m3d_t m3d_mul(const m3d_t *a, const m3d_t *b)
{
    m3d_t r;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            r.m[i][j] = a->m[i][0] * b->m[0][j] + a->m[i][1] * b->m[1][j] + a->m[i][2] * b->m[2][j];
    return r;
}

static m3d_t m3d_T(const m3d_t *a)
{
    m3d_t r;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) r.m[i][j] = a->m[j][i];
    return r;
}

static m3d_t m3d_from(const sins_m3_t *a)
{
    m3d_t r;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) r.m[i][j] = (double)a->m[i][j];
    return r;
}

/* Active rotation by angle about a unit axis (Rodrigues). */
static m3d_t rot(const double axis[3], double angle)
{
    const double c = cos(angle), s = sin(angle), v = 1.0 - c;
    const double x = axis[0], y = axis[1], z = axis[2];
    const m3d_t r = {{{c + x * x * v, x * y * v - z * s, x * z * v + y * s},
                      {y * x * v + z * s, c + y * y * v, y * z * v - x * s},
                      {z * x * v - y * s, z * y * v + x * s, c + z * z * v}}};
    return r;
}

/* Angle of the rotation a b^T (rad). */
static double rot_angle_between(const m3d_t *a, const m3d_t *b)
{
    const m3d_t bt = m3d_T(b);
    const m3d_t d = m3d_mul(a, &bt);
    const double sx = d.m[2][1] - d.m[1][2], sy = d.m[0][2] - d.m[2][0], sz = d.m[1][0] - d.m[0][1];
    return atan2(0.5 * sqrt(sx * sx + sy * sy + sz * sz), 0.5 * (d.m[0][0] + d.m[1][1] + d.m[2][2] - 1.0));
}

static double orthonormality_error(const sins_m3_t *M)
{
    const m3d_t a = m3d_from(M), at = m3d_T(&a);
    const m3d_t p = m3d_mul(&a, &at);
    double e = 0;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) e = fmax(e, fabs(p.m[i][j] - (i == j ? 1.0 : 0.0)));
    return e;
}

/* The float build's own atan2 against the double library's over 10^6 directions (every octant,
 * radii 1e-30 .. 1e30) and the special cases: within 3e-7 rad, signs of zero as atan2's. */
static void test_atan2f_error_bound(void **state)
{
    (void)state;
    double worst = 0.0;
    uint32_t seed = 12345u;
    for (int i = 0; i < 1000000; ++i) {
        seed = seed * 1664525u + 1013904223u;
        const double ang = ((double)seed / 4294967296.0 - 0.5) * 6.283185307179586;
        seed = seed * 1664525u + 1013904223u;
        const double rad = pow(10.0, ((double)seed / 4294967296.0 - 0.5) * 60.0);
        const float y = (float)(rad * sin(ang)), x = (float)(rad * cos(ang));
        const double err = fabs((double)sins_atan2f(y, x) - atan2((double)y, (double)x));
        worst = (err > worst) ? err : worst;
    }
    printf("sins_atan2f: worst error %.3g rad over 10^6 points\n", worst);
    assert_true(worst <= 3e-7);
    assert_true(sins_atan2f(0.0f, 1.0f) == 0.0f && !signbit(sins_atan2f(0.0f, 1.0f)));
    assert_true(signbit(sins_atan2f(-0.0f, 1.0f)));
    assert_true(fabs((double)sins_atan2f(0.0f, -1.0f) - 3.141592653589793) < 3e-7);
    assert_true(fabs((double)sins_atan2f(-0.0f, -1.0f) + 3.141592653589793) < 3e-7);
    assert_true(fabs((double)sins_atan2f(1.0f, 0.0f) - 1.5707963267948966) < 3e-7);
    assert_true(fabs((double)sins_atan2f(1.0f, 1.0f) - 0.7853981633974483) < 1e-7);
    assert_true(sins_atan2f(NAN, 1.0f) != sins_atan2f(NAN, 1.0f)); /* NaN passes through */
    assert_true(fabs((double)sins_atan2f(INFINITY, INFINITY) - 0.7853981633974483) < 1e-7);
    /* C's atan2 at infinities (F.10.1.4), without libm's atan2f */
    assert_true(fabs((double)sins_atan2f(-INFINITY, -INFINITY) + 2.356194490192345) < 3e-7);
    assert_true(fabs((double)sins_atan2f(INFINITY, 1.0f) - 1.5707963267948966) < 3e-7);
    assert_true(sins_atan2f(1.0f, INFINITY) == 0.0f);
    assert_true(fabs((double)sins_atan2f(-1.0f, -INFINITY) + 3.141592653589793) < 3e-7);
    assert_true(sins_atan2f(INFINITY, NAN) != sins_atan2f(INFINITY, NAN));
}

/* The float build's own sine/cosine pair against the double library's: 10^6 points with
 * |x| <= 100 and 10^5 with |x| <= 8192, within 1.2e-7; tiny, signed and huge arguments. */
static void test_sincosf_error_bound(void **state)
{
    (void)state;
    double worst[2] = {0.0, 0.0};
    uint32_t seed = 777u;
    for (int i = 0; i < 1100000; ++i) {
        seed = seed * 1664525u + 1013904223u;
        const int wide = (i >= 1000000);
        const double u = (double)seed / 4294967296.0 - 0.5;
        const float x = (float)(u * (wide ? 16384.0 : 200.0));
        float sv, cv;
        sins_sincosf(x, &sv, &cv);
        const double e = fmax(fabs((double)sv - sin((double)x)), fabs((double)cv - cos((double)x)));
        worst[wide] = (e > worst[wide]) ? e : worst[wide];
    }
    printf("sins_sincosf: worst error %.3g (|x| <= 100), %.3g (|x| <= 8192)\n", worst[0], worst[1]);
    assert_true(worst[0] <= 1.2e-7);
    assert_true(worst[1] <= 1.2e-7);
    float sv, cv;
    sins_sincosf(1e-30f, &sv, &cv);
    assert_true(sv == 1e-30f && cv == 1.0f);
    sins_sincosf(-0.0f, &sv, &cv);
    assert_true(signbit(sv) && cv == 1.0f);
    sins_sincosf(1e6f, &sv, &cv); /* beyond the Cody-Waite range: the 2/pi bits */
    assert_true(fabs((double)sv - sin(1e6)) < 1.2e-7 && fabs((double)cv - cos(1e6)) < 1.2e-7);
    /* every finite float: 10^6 random bit patterns (all exponents), and the largest */
    double worst_any = 0.0;
    for (int i = 0; i <= 1000000; ++i) {
        seed = seed * 1664525u + 1013904223u;
        uint32_t b = (i == 1000000) ? 0x7F7FFFFFu : (seed & 0x7FFFFFFFu) | ((seed & 1u) << 31);
        float x;
        memcpy(&x, &b, sizeof x);
        if (!isfinite(x)) {
            continue;
        }
        sins_sincosf(x, &sv, &cv);
        const double e = fmax(fabs((double)sv - sin((double)x)), fabs((double)cv - cos((double)x)));
        worst_any = (e > worst_any) ? e : worst_any;
    }
    printf("sins_sincosf: worst error %.3g (any finite x)\n", worst_any);
    assert_true(worst_any <= 1.2e-7);
    sins_sincosf(NAN, &sv, &cv);
    assert_true(sv != sv && cv != cv);
    sins_sincosf(-INFINITY, &sv, &cv);
    assert_true(sv != sv && cv != cv);
}

/* The float build's exp (no libm) against the double library's: relative error <= 2e-7 on
 * [-87, 88], 0 below, +Inf above, NaN through. */
static void test_expf_error_bound(void **state)
{
    (void)state;
    double worst = 0.0;
    for (int i = 0; i <= 1000000; ++i) {
        const float x = (float)(-87.0 + 175.0 * (double)i / 1000000.0);
        const double e = fabs((double)sins_expf(x) / exp((double)x) - 1.0);
        worst = (e > worst) ? e : worst;
    }
    printf("sins_expf: worst relative error %.3g on [-87, 88]\n", worst);
    assert_true(worst <= 2e-7);
    assert_true(sins_expf(0.0f) == 1.0f);
    assert_true(sins_expf(-100.0f) == 0.0f && sins_expf(-INFINITY) == 0.0f);
    assert_true(isinf(sins_expf(100.0f)) && sins_expf(NAN) != sins_expf(NAN));
}

static void test_dcm_orthonormal_after_1e6_tumbling_steps(void **state)
{
    (void)state;
    sins_config_t cfg = linear_config();
    static sins_state_t st;
    assert_int_equal(sins_init(&st, &cfg), SINS_OK);
    sins_solution_t sol;
    const double f[3] = {0, 9.8, 0};
    for (long k = 0; k < 1000000; ++k) {
        const double t = (double)k * 1e-3;
        const double w[3] = {3.0 * sin(1.1 * t), 2.5 * cos(0.7 * t + 0.3), 1.5 + sin(2.3 * t)};
        const sins_sample_t s = sample_from(&cfg.params, w, f);
        (void)sins_step(&st, &s, &sol);
    }
    sins_m3_t M;
    sins_get_M_launch2body(&st, &M);
    const double e = orthonormality_error(&M);
    double qn = 0;
    for (int i = 0; i < 4; ++i) qn += (double)sins_acc_value(&st.q_body2launch[i]) * (double)sins_acc_value(&st.q_body2launch[i]);
    print_message("after 1e6 steps: max |M M^T - I| = %.3g, |q|^2 - 1 = %.3g\n", e, qn - 1.0);
    assert_true(e < TOL(1e-14, 1e-6));
    assert_true(fabs(qn - 1.0) < TOL(1e-14, 1e-6));
}

/* Constant body rate and constant body specific force: closed forms for C(t), V(t), R(t).
 * C(t) = C0 E(t), E = exp([w x] t); V = V0 + C0 Phi W + g t; R = V0 t + C0 Psi W + g t^2 / 2 with
 * Phi = int E, Psi = int Phi (Rodrigues series in K = [w x]). */
static void test_constant_rate_and_specific_force_closed_form(void **state)
{
    (void)state;
    sins_config_t cfg = linear_config();
    cfg.pitch_rad = SINS_R(0.3);
    cfg.yaw_rad = SINS_R(-0.2);
    cfg.roll_rad = SINS_R(0.5);
    cfg.vel_launch_mps[0] = SINS_R(100.0);
    cfg.vel_launch_mps[2] = SINS_R(-20.0);
    static sins_state_t st;
    assert_int_equal(sins_init(&st, &cfg), SINS_OK);
    sins_m3_t M0;
    sins_get_M_launch2body(&st, &M0);
    const m3d_t m0 = m3d_from(&M0), C0 = m3d_T(&m0);
    const double w[3] = {0.3, -0.2, 0.5}, f[3] = {2.0, 9.0, -1.0};
    const sins_sample_t s = sample_from(&cfg.params, w, f);
    sins_solution_t sol;
    const long n = 100000; /* 100 s */
    for (long k = 0; k <= n; ++k) {
        (void)sins_step(&st, &s, &sol);
    }
    assert_int_equal(sol.k, (uint32_t)(n - 1));
    /* The inversion reads back omega and W from rounded angles; use what it read. */
    double wr[3], fr[3];
    for (int j = 0; j < 3; ++j) {
        wr[j] = (double)sol.omega_body_radps[j];
        fr[j] = (double)sol.W_body_mps2[j];
    }
    const double T = (double)(n - 1) * (double)cfg.dt_s;
    const double th = sqrt(wr[0] * wr[0] + wr[1] * wr[1] + wr[2] * wr[2]);
    const double ax[3] = {wr[0] / th, wr[1] / th, wr[2] / th};
    const m3d_t E = rot(ax, th * T);
    const m3d_t C_true = m3d_mul(&C0, &E);
    sins_m3_t M;
    sins_get_M_launch2body(&st, &M);
    const m3d_t mm = m3d_from(&M), C_est = m3d_T(&mm);
    const double att_err = rot_angle_between(&C_est, &C_true);
    /* K W and K^2 W */
    const double KW[3] = {wr[1] * fr[2] - wr[2] * fr[1], wr[2] * fr[0] - wr[0] * fr[2],
                          wr[0] * fr[1] - wr[1] * fr[0]};
    const double KKW[3] = {wr[1] * KW[2] - wr[2] * KW[1], wr[2] * KW[0] - wr[0] * KW[2],
                           wr[0] * KW[1] - wr[1] * KW[0]};
    const double t2 = th * th, c1 = (1.0 - cos(th * T)) / t2, s1 = (T - sin(th * T) / th) / t2;
    const double p1 = s1, p2 = (0.5 * T * T - c1) / t2;
    double vb[3], rb[3];
    for (int j = 0; j < 3; ++j) {
        vb[j] = T * fr[j] + c1 * KW[j] + s1 * KKW[j];
        rb[j] = 0.5 * T * T * fr[j] + p1 * KW[j] + p2 * KKW[j];
    }
    const double g[3] = {0, -SINS_G0_MPS2, 0};
    const double V0[3] = {100.0, 0.0, -20.0};
    double verr = 0, rerr = 0, rmag = 0;
    for (int i = 0; i < 3; ++i) {
        double cv = 0, cr = 0;
        for (int j = 0; j < 3; ++j) {
            cv += C0.m[i][j] * vb[j];
            cr += C0.m[i][j] * rb[j];
        }
        const double v_true = V0[i] + cv + g[i] * T;
        const double r_true = V0[i] * T + cr + 0.5 * g[i] * T * T;
        verr = fmax(verr, fabs((double)sins_acc_value(&sol.V_launch_mps[i]) - v_true));
        rerr = fmax(rerr, fabs((double)sins_acc_value(&sol.R_launch_m[i]) - r_true));
        rmag = fmax(rmag, fabs(r_true));
    }
    print_message("constant rate, 100 s: attitude %.3g rad, velocity %.3g m/s, position %.3g m "
                  "(|R| %.3g m)\n", att_err, verr, rerr, rmag);
    assert_true(att_err < TOL(1e-14, 2e-5)); /* double: 5x 2.0e-15 measured on 7c53dfa */
    /* the solution's Euler angles (docs/conventions.md: M = M_launch2body = C^T, pitch =
     * atan2(M12, M11), yaw = -asin(M13), roll = atan2(M23, M33)) are the true attitude's */
    const double M11 = C_true.m[0][0], M12 = C_true.m[1][0], M13 = C_true.m[2][0];
    const double M23 = C_true.m[2][1], M33 = C_true.m[2][2];
    ASSERT_NEAR(sol.pitch_rad, atan2(M12, M11), TOL(1e-13, 1e-4));
    ASSERT_NEAR(sol.yaw_rad, -asin(M13), TOL(1e-13, 1e-4));
    ASSERT_NEAR(sol.roll_rad, atan2(M23, M33), TOL(1e-13, 1e-4));
    assert_true(fabs(C_true.m[2][1] - C_true.m[1][2]) > 0.1); /* a roll from M32 would show */
    assert_true(verr < TOL(6e-10, 2e-3)); /* double: 5x 1.1e-10 measured on 7c53dfa */
    assert_true(rerr < TOL(3e-6, 0.1)); /* double: 5x 6.0e-7 measured on 7c53dfa */
}

/* Classical coning: C(t) = Rz(W t) Rx(a) Rz(-W t) has body rate
 * omega = W (-sin a sin W t, sin a cos W t, cos a - 1); start attitude roll = a. */
static void test_coning_against_analytic_attitude(void **state)
{
    (void)state;
    const double a = 0.1, Wc = 2.0 * 3.14159265358979323846 * 5.0; /* 5 Hz cone, 0.1 rad */
    sins_config_t cfg = linear_config();
    cfg.roll_rad = (sins_real_t)a;
    static sins_state_t st;
    assert_int_equal(sins_init(&st, &cfg), SINS_OK);
    sins_solution_t sol;
    const double f[3] = {0, 9.8, 0};
    const long n = 20000; /* 20 s */
    for (long k = 0; k <= n; ++k) {
        const double t = (double)k * 1e-3;
        const double w[3] = {-Wc * sin(a) * sin(Wc * t), Wc * sin(a) * cos(Wc * t),
                             Wc * (cos(a) - 1.0)};
        const sins_sample_t s = sample_from(&cfg.params, w, f);
        (void)sins_step(&st, &s, &sol);
    }
    const double T = (double)(n - 1) * 1e-3;
    const double ez[3] = {0, 0, 1}, ex[3] = {1, 0, 0};
    const m3d_t A = rot(ez, Wc * T), B = rot(ex, a), Ai = rot(ez, -Wc * T);
    const m3d_t AB = m3d_mul(&A, &B);
    const m3d_t C_true = m3d_mul(&AB, &Ai);
    sins_m3_t M;
    sins_get_M_launch2body(&st, &M);
    const m3d_t mm = m3d_from(&M), C_est = m3d_T(&mm);
    const double err = rot_angle_between(&C_est, &C_true);
    /* Measured: 3.1e-7 rad. With the rate integrated by the trapezoid instead of the quadratic
     * rule the same cone drifted 5.2e-4 rad (the chord of the rotating rate vector is short by
     * (W h)^2 / 12 of its length, which biases the coning rate). */
    print_message("coning 5 Hz x 0.1 rad, 20 s at 1 kHz: attitude error %.3g rad\n", err);
    assert_true(err < TOL(2e-6, 2e-5));
}

/* Constant specific force at rest attitude: V = V0 + (C W + g) t, R = V0 t + a t^2 / 2, over
 * 200 s; the float build must hold this through its compensated accumulators. */
static void test_constant_acceleration_closed_form(void **state)
{
    (void)state;
    sins_config_t cfg = linear_config();
    cfg.vel_launch_mps[0] = SINS_R(250.0);
    static sins_state_t st;
    assert_int_equal(sins_init(&st, &cfg), SINS_OK);
    const double f[3] = {3.0, 9.80665 + 1.0, -2.0};
    const sins_sample_t s = sample_from(&cfg.params, f[0] == 0 ? f : (const double[3]){0, 0, 0}, f);
    sins_solution_t sol;
    const long n = 200000;
    for (long k = 0; k <= n; ++k) {
        (void)sins_step(&st, &s, &sol);
    }
    const double T = (double)(n - 1) * (double)cfg.dt_s;
    double rerr = 0, verr = 0, rmag = 0;
    const double V0[3] = {250.0, 0, 0};
    for (int j = 0; j < 3; ++j) {
        const double acc = (double)sol.W_body_mps2[j] + (j == 1 ? -SINS_G0_MPS2 : 0.0);
        const double v_true = V0[j] + acc * T, r_true = V0[j] * T + 0.5 * acc * T * T;
        verr = fmax(verr, fabs((double)sins_acc_value(&sol.V_launch_mps[j]) - v_true));
        rerr = fmax(rerr, fabs((double)sins_acc_value(&sol.R_launch_m[j]) - r_true));
        rmag = fmax(rmag, fabs(r_true));
    }
    print_message("constant acceleration, 200 s: velocity %.3g m/s, position %.3g m of %.3g m\n",
                  verr, rerr, rmag);
    assert_true(verr < TOL(1e-12, 1e-4)); /* double: 6x 1.7e-13 measured on 7c53dfa */
    assert_true(rerr < TOL(1e-10, 2e-3)); /* double: 7x 1.5e-11 measured on 7c53dfa */
}

/* eq. (8) with erratum 3 against the quaternion path of sins_init, angle extraction round trip,
 * and the printed M13 = -sin(theta) shown not orthogonal. */
static void test_euler_dcm_and_erratum3(void **state)
{
    (void)state;
    double worst_printed = 0;
    for (int k = 0; k < 300; ++k) {
        const double th = -3.0 + 0.02 * k, ps = -1.5 + 0.01 * k, ga = 2.9 - 0.019 * k;
        sins_config_t cfg = linear_config();
        cfg.pitch_rad = (sins_real_t)th;
        cfg.yaw_rad = (sins_real_t)ps;
        cfg.roll_rad = (sins_real_t)ga;
        static sins_state_t st;
        assert_int_equal(sins_init(&st, &cfg), SINS_OK);
        sins_m3_t Mq, Me;
        sins_get_M_launch2body(&st, &Mq);
        sins_M_from_euler(cfg.pitch_rad, cfg.yaw_rad, cfg.roll_rad, &Me);
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) ASSERT_NEAR(Mq.m[i][j], Me.m[i][j], TOL(1e-15, 1e-6));
        assert_true(orthonormality_error(&Me) < TOL(1e-15, 1e-6));
        sins_real_t p2, y2, r2;
        sins_euler_from_M(&Me, &p2, &y2, &r2);
        ASSERT_NEAR(p2, cfg.pitch_rad, TOL(1e-15, 1e-5)); /* measured 1.1e-16, 2.4e-7 */
        ASSERT_NEAR(y2, cfg.yaw_rad, TOL(1e-15, 1e-6)); /* atan2 form: 1.1e-16, 1.2e-7 measured */
        ASSERT_NEAR(r2, cfg.roll_rad, TOL(1e-15, 2e-6)); /* 5-10x 1.1e-16, 2.4e-7 measured */
        sins_m3_t printed = Me;
        printed.m[0][2] = -SINS_SIN(cfg.pitch_rad);
        worst_printed = fmax(worst_printed, orthonormality_error(&printed));
    }
    assert_true(worst_printed > 0.5);
}

/* The first solution describes the first sample: initial attitude, velocity, zero position. */
static void test_first_solution_is_initial_state(void **state)
{
    (void)state;
    sins_config_t cfg = linear_config();
    cfg.pitch_rad = SINS_R(0.4);
    cfg.vel_launch_mps[1] = SINS_R(3.0);
    static sins_state_t st;
    assert_int_equal(sins_init(&st, &cfg), SINS_OK);
    const double w[3] = {0.1, 0.2, 0.3}, f[3] = {0, 9.8, 0};
    const sins_sample_t s = sample_from(&cfg.params, w, f);
    sins_solution_t sol;
    assert_int_equal(sins_step(&st, &s, &sol), 0);
    assert_int_equal(sins_step(&st, &s, &sol), 1);
    assert_int_equal(sol.k, 0u);
    assert_true(sol.status & SINS_ST_STARTUP);
    ASSERT_NEAR(sol.pitch_rad, 0.4, TOL(1e-15, 1e-6));
    ASSERT_NEAR(sins_acc_value(&sol.V_launch_mps[1]), 3.0, 0.0);
    ASSERT_NEAR(sins_acc_value(&sol.R_launch_m[0]), 0.0, 0.0);
    ASSERT_NEAR(sol.omega_body_radps[2], 0.3, TOL(1e-15, 1e-7));
    assert_int_equal(sins_step(&st, &s, &sol), 1);
    assert_int_equal(sol.k, 1u);
    assert_int_equal(sol.status, 0u);
}

/* A navigation update that leaves the float range (a launch velocity near the type's largest
 * value: V_{k-1} + V_k overflows in the position's trapezoid) is not committed: the last finite
 * q, V, R and its DCM are kept, every such solution is flagged SINS_ST_NONFINITE and counted. */
static void test_nonfinite_update_keeps_the_state(void **state)
{
    (void)state;
    sins_config_t cfg = linear_config();
#if SINS_REAL_FLOAT
    const sins_real_t big = SINS_R(0.9) * FLT_MAX;
#else
    const sins_real_t big = SINS_R(0.9) * DBL_MAX;
#endif
    cfg.vel_launch_mps[0] = big;
    cfg.pitch_rad = SINS_R(0.3);
    static sins_state_t st;
    assert_int_equal(sins_init(&st, &cfg), SINS_OK);
    const sins_m3_t C0 = st.C_body2launch;
    const double w[3] = {0.1, -0.2, 0.05}, f[3] = {0.5, 9.8, -0.3};
    const sins_sample_t s = sample_from(&cfg.params, w, f);
    sins_solution_t sol;
    int n_sol = 0;
    for (int k = 0; k < 6; ++k) {
        if (sins_step(&st, &s, &sol) != 1) {
            continue;
        }
        ++n_sol;
        for (int j = 0; j < 3; ++j) {
            assert_true(SINS_ISFINITE(sol.R_launch_m[j].hi) && SINS_ISFINITE(sol.V_launch_mps[j].hi));
            ASSERT_NEAR(sins_acc_value(&sol.R_launch_m[j]), 0.0, 0.0);
        }
        ASSERT_NEAR(sins_acc_value(&sol.V_launch_mps[0]), (double)big, 0.0);
        ASSERT_NEAR(sol.pitch_rad, 0.3, TOL(1e-15, 1e-6));
        if (sol.k >= 1u) {
            assert_true(sol.status & SINS_ST_NONFINITE);
        }
    }
    assert_int_equal(n_sol, 5);
    assert_int_equal(st.counters.nonfinite, 4u);
    assert_memory_equal(&st.C_body2launch, &C0, sizeof C0); /* the DCM of the kept q */
}

/* The sample count through 2^32 by the test hook, and the hook's refusals (test_twin.h; the
 * fixed core passes the same test in test_q_core.c). */
static void test_sample_index_runs_through_2_pow_32(void **state)
{
    (void)state;
    static sins_state_t a, b;
    const twin_core_t core = twin_real(&a, &b);
    twin_index_through_2_pow_32(&core);
}

/* The angle window's ring positions count modulo 2^32 and a clean stream never restarts, so
 * after 2^31 (or 2^32) samples its positions are far from the restart floor it started with
 * (the offsets cross 2^31 and 2^32 during the run).
 * A state whose window positions are moved on by such an offset (a multiple of the ring's
 * size: the same ring slots) must give the same solutions bit for bit. The signed test p - f
 * < 0 read every slot as the floor's past 2^31: rates off by 6.7e-3 rad/s, status 0. */
static void test_window_positions_far_from_the_floor(void **state)
{
    (void)state;
    static sins_state_t a, b;
    const uint32_t offsets[] = {0x7fffff38u, 0xffffff00u, 0x40000000u};
    for (size_t o = 0; o < sizeof offsets / sizeof offsets[0]; ++o) {
        sins_config_t cfg;
        test_config_flat(&cfg);
        cfg.model = SINS_MODEL_DYNAMIC;
        assert_int_equal(sins_init(&a, &cfg), SINS_OK);
        b = a;
        int n_diff = 0;
        for (int k = 0; k < 400; ++k) {
            if (k == 100) {
                for (int w = 0; w < 3; ++w) {
                    b.win_pos[w] += offsets[o]; /* the floor stays where it was */
                }
            }
            sins_sample_t in;
            memset(&in, 0, sizeof in);
            const double t = k * (double)cfg.dt_s;
            for (int j = 0; j < 3; ++j) {
                in.beta_rad[j] = (sins_real_t)(1e-3 * sin(6.283185307179586 * (3.0 + j) * t + j));
                in.phi_rad[j] = (sins_real_t)(1e-2 * (j == 2 ? 1.0 : 0.1)
                                              + 1e-3 * cos(12.566370614359172 * t));
            }
            sins_solution_t sa, sb;
            memset(&sa, 0, sizeof sa);
            memset(&sb, 0, sizeof sb);
            const int ra = sins_step(&a, &in, &sa), rb = sins_step(&b, &in, &sb);
            assert_int_equal(ra, rb);
            n_diff += memcmp(sa.omega_body_radps, sb.omega_body_radps, sizeof sa.omega_body_radps)
                      != 0 || sa.status != sb.status;
        }
        assert_int_equal(n_diff, 0);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_atan2f_error_bound),
        cmocka_unit_test(test_sincosf_error_bound),
        cmocka_unit_test(test_expf_error_bound),
        cmocka_unit_test(test_dcm_orthonormal_after_1e6_tumbling_steps),
        cmocka_unit_test(test_constant_rate_and_specific_force_closed_form),
        cmocka_unit_test(test_coning_against_analytic_attitude),
        cmocka_unit_test(test_constant_acceleration_closed_form),
        cmocka_unit_test(test_euler_dcm_and_erratum3),
        cmocka_unit_test(test_first_solution_is_initial_state),
        cmocka_unit_test(test_nonfinite_update_keeps_the_state),
        cmocka_unit_test(test_sample_index_runs_through_2_pow_32),
        cmocka_unit_test(test_window_positions_far_from_the_floor),
    };
    return cmocka_run_group_tests_name("nav_" SINS_REAL_NAME, tests, NULL, NULL);
}
