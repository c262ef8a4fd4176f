/*
 * test_inversion.c - the sensor-model inversion: generated Jacobian against the SymPy derivation
 * and finite differences, static inversion against an independent forward model, the full
 * dynamic pipeline against RK4-integrated eq. (1)-(2), errata 1 and 2, singular and bad input.
 */
#include "test_util.h"

#include <stdlib.h>
#include <string.h>

#include "gyro_model_vectors.h"
#include "sins_gyro_model_gen.h"

static double urand(double lo, double hi) { return lo + (hi - lo) * rand() / (double)RAND_MAX; }

static sins_params_t default_params(void)
{
    sins_config_t c;
    test_config_flat(&c);
    return c.params;
}

/* ---- Jacobian -------------------------------------------------------------------------------- */

static void eval_gen(const double *v, double out[4])
{
    const sins_gyro_param_t p = {(sins_real_t)v[0], (sins_real_t)v[1], (sins_real_t)v[2],
                                 (sins_real_t)v[3], (sins_real_t)v[4]};
    const sins_real_t beta = (sins_real_t)v[5];
    sins_real_t r, a, b, c;
    sins_gyro_residual_jac(&p, beta, SINS_SIN(beta), SINS_COS(beta), SINS_COS(SINS_R(2.0) * beta),
                           (sins_real_t)v[6], (sins_real_t)v[7], (sins_real_t)v[8],
                           (sins_real_t)v[9], (sins_real_t)v[10], &r, &a, &b, &c);
    out[0] = (double)r;
    out[1] = (double)a;
    out[2] = (double)b;
    out[3] = (double)c;
}

/* Magnitude of the largest terms of the residual: the scale its rounding error is relative to. */
static double residual_scale(const double *v)
{
    const double wi = fabs(v[8]), wc = fabs(v[9]);
    return fabs(v[3] * v[7]) + fabs(v[4] * v[6]) + fabs(v[2] * v[5]) + v[1] * (wi + wc)
         + v[0] * (wi * wi + wc * wc + wi * wc) + fabs(v[3] * v[10]);
}

static void test_jacobian_matches_sympy_derivation(void **state)
{
    (void)state;
    const size_t n = sizeof gyro_model_vectors / sizeof gyro_model_vectors[0];
    assert_true(n >= 10);
    for (size_t k = 0; k < n; ++k) {
        const double *v = gyro_model_vectors[k];
        double out[4];
        eval_gen(v, out);
        const double tol = TOL(1e-14, 2e-6) * residual_scale(v);
        for (int j = 0; j < 4; ++j) {
            ASSERT_NEAR(out[j], v[11 + j], tol);
        }
    }
}

/* The residual is quadratic in (w_in, w_cr) and linear in wdot, so central differences are exact
 * up to rounding: an independent check of the derivation itself. */
static void test_jacobian_matches_finite_differences(void **state)
{
    (void)state;
    srand(7);
    for (int k = 0; k < 200; ++k) {
        double v[11] = {urand(3e-5, 7e-5), urand(0.1, 0.4), urand(1, 4), urand(3e-5, 7e-5),
                        urand(5e-3, 3e-2), urand(-1.2, 1.2), urand(-5, 5), urand(-500, 500),
                        urand(-15, 15), urand(-15, 15), urand(-50, 50)};
        double base[4];
        eval_gen(v, base);
        for (int u = 0; u < 3; ++u) {
            const double e = TOL(1e-3, 0.5);
            double vp[11], vm[11], op[4], om[4];
            memcpy(vp, v, sizeof v);
            memcpy(vm, v, sizeof v);
            vp[8 + u] += e;
            vm[8 + u] -= e;
            eval_gen(vp, op);
            eval_gen(vm, om);
            const double fd = (op[0] - om[0]) / (2.0 * e);
            ASSERT_NEAR(fd, base[1 + u], TOL(1e-15, 1e-6) * residual_scale(v) / e + 1e-12); /* ~6x measured */
        }
    }
}

/* The remainder past the linear part, r(w + d) - r(w) - J(w) d, from the generated factored
 * form against its definition evaluated by SymPy at 30 digits (the vectors do not use the form):
 * the residual is exactly quadratic, which the chord iterations of sins_gyro_solve rely on. */
static void test_remainder_matches_its_definition(void **state)
{
    (void)state;
    const size_t n = sizeof gyro_remainder_vectors / sizeof gyro_remainder_vectors[0];
    assert_true(n >= 10);
    double worst = 0.0;
    for (size_t k = 0; k < n; ++k) {
        const double *v = gyro_remainder_vectors[k];
        const sins_gyro_param_t p = {(sins_real_t)v[0], (sins_real_t)v[1], (sins_real_t)v[2],
                                     (sins_real_t)v[3], (sins_real_t)v[4]};
        const sins_real_t beta = (sins_real_t)v[5];
        sins_real_t k2, k11;
        sins_gyro_remainder_coef(&p, SINS_SIN(beta), SINS_COS(beta),
                                 SINS_COS(SINS_R(2.0) * beta), &k2, &k11);
        const double got = (double)sins_gyro_remainder(k2, k11, (sins_real_t)v[11],
                                                       (sins_real_t)v[12]);
        const double scale = v[0] * (v[11] * v[11] + v[12] * v[12] + fabs(v[11] * v[12]));
        ASSERT_NEAR(got, v[14], TOL(1e-15, 5e-7) * scale); /* 1.3e-16 / 9.2e-8 measured */
        worst = fmax(worst, fabs(got - v[14]) / scale);
        /* and the generated residual itself: r(w + d) - r(w) - J d in this build (double only:
         * in float the difference of two residuals of order 1 loses the remainder) */
#if !(defined(SINS_REAL_FLOAT) && SINS_REAL_FLOAT)
        double w1[11], r0[4], r1[4];
        memcpy(w1, v, sizeof w1);
        w1[8] += v[11];
        w1[9] += v[12];
        w1[10] += v[13];
        eval_gen(v, r0);
        eval_gen(w1, r1);
        const double def = r1[0] - r0[0] - (r0[1] * v[11] + r0[2] * v[12] + r0[3] * v[13]);
        ASSERT_NEAR(got, def, 1e-14 * residual_scale(w1) + 1e-12 * scale);
#endif
    }
    print_message("remainder: worst error %.3g of Q |d|^2\n", worst);
}

/* A misaligned gyro triad (the instrument's axes R = Rodrigues(mis), docs/calibration.md), with
 * the implicit differencer's wdot = omega / h + const: the forward balance on the rotated rates
 * (test_util.h, not the core) is inverted from the truth plus a sample's change and from the
 * linear reading, through the Jacobian and the remainder both projected on R's rows; and a
 * misaligned accelerometer triad on the rotated force (the general 3x3 solve, not the aligned
 * pattern's). */
static void test_misaligned_inversion_is_exact(void **state)
{
    (void)state;
    const sins_params_t p = default_params();
    srand(13);
    double worst_w = 0.0, worst_f = 0.0;
    int worst_it = 0;
    for (int trial = 0; trial < 300; ++trial) {
        sins_instr_cal_t cal[3], cal_a[3];
        for (int i = 0; i < 6; ++i) {
            sins_instr_terms_t t;
            memset(&t, 0, sizeof t);
            for (int j = 0; j < 3; ++j) {
                t.mis_rad[j] = (sins_real_t)urand(-0.05, 0.05);
            }
            sins_instr_cal_t *c = (i < 3) ? &cal[i] : &cal_a[i - 3];
            assert_int_equal(sins_instr_cal_from_terms(&t, SINS_R(1.0), c), 1);
            assert_true(c->misaligned);
        }
        double w[3], dw[3], f[3];
        for (int j = 0; j < 3; ++j) {
            w[j] = urand(-5, 5);
            dw[j] = urand(-20, 20);
            f[j] = urand(-30, 30);
        }
        const sins_real_t coef = (trial % 2) ? SINS_R(1000.0) : SINS_R(0.0);
        sins_angles_t a;
        memset(&a, 0, sizeof a);
        for (int i = 0; i < 3; ++i) {
            double wi[3], dwi[3];
            for (int r = 0; r < 3; ++r) {
                wi[r] = 0.0;
                dwi[r] = 0.0;
                for (int j = 0; j < 3; ++j) {
                    wi[r] += (double)cal[i].R.m[r][j] * w[j];
                    dwi[r] += (double)cal[i].R.m[r][j] * dw[j];
                }
            }
            const fwd_ctx_t ctx = {&p.gyro[i], &p.accel[i], wi, wi, dwi[ax_g(i)], i};
            a.beta[ax_g(i)] = (sins_real_t)fwd_static_angle((double)p.gyro[i].C, gyro_F, &ctx);
            double fi[3], dwa[3];
            for (int r = 0; r < 3; ++r) {
                fi[r] = 0.0;
                dwa[r] = 0.0;
                for (int j = 0; j < 3; ++j) {
                    fi[r] += (double)cal_a[i].R.m[r][j] * f[j];
                    dwa[r] += (double)cal_a[i].R.m[r][j] * dw[j];
                }
            }
            const fwd_ctx_t ctx_a = {&p.gyro[i], &p.accel[i], fi, fi, dwa[ax_g(i)], i};
            a.phi[ax_g(i)] = (sins_real_t)fwd_static_angle((double)p.accel[i].ky, accel_F, &ctx_a);
        }
        sins_real_t wd_const[3], omega[3];
        for (int j = 0; j < 3; ++j) { /* domega = coef omega + const = dw at the truth */
            wd_const[j] = (sins_real_t)(dw[j] - (double)coef * w[j]);
            omega[j] = (trial % 4 < 2) ? (sins_real_t)(w[j] + urand(-0.05, 0.05))
                                       : -p.gyro[j].C * a.beta[ax_g(j)] / p.gyro[j].H;
        }
        const int it = sins_gyro_solve_cal(&p, cal, SINS_MODEL_STATIC, &a, coef, wd_const, 8u,
                                           SINS_R(4.0) * SINS_REAL_EPS, omega);
        assert_true(it >= 1 && it <= 8);
        double wn = 0;
        for (int j = 0; j < 3; ++j) {
            wn = fmax(wn, fabs(w[j]));
        }
        worst_it = (it > worst_it) ? it : worst_it;
        for (int j = 0; j < 3; ++j) {
            ASSERT_NEAR(omega[j], w[j], TOL(5e-15, 2e-6) * (1.0 + wn)); /* 7.5e-16 / 2.3e-7 */
            worst_w = fmax(worst_w, fabs((double)omega[j] - w[j]) / (1.0 + wn));
        }
        const sins_real_t dom[3] = {(sins_real_t)dw[0], (sins_real_t)dw[1], (sins_real_t)dw[2]};
        sins_real_t W[3] = {0};
        int stuck = 1;
        assert_int_equal(sins_accel_solve_cal(&p, cal_a, SINS_MODEL_STATIC, &a, dom, SINS_R(1e-3),
                                              SINS_R(1e-4), W, &stuck), 0);
        assert_int_equal(stuck, 0);
        double fn = 0;
        for (int j = 0; j < 3; ++j) {
            fn = fmax(fn, fabs(f[j]));
        }
        for (int j = 0; j < 3; ++j) {
            ASSERT_NEAR(W[j], f[j], TOL(5e-15, 3e-6) * (1.0 + fn)); /* 7.2e-16 / 4.1e-7 */
            worst_f = fmax(worst_f, fabs((double)W[j] - f[j]) / (1.0 + fn));
        }
    }
    print_message("misaligned: worst |omega - w| / (1 + |w|) %.3g, |W - f| / (1 + |f|) %.3g, "
                  "at most %d iterations\n", worst_w, worst_f, worst_it);
}

/* Iteration 1 is Newton's first step from the guess: started at the root (to rounding) the
 * solve returns 1 and stays there; the solve's failure codes: a singular Jacobian at the guess
 * (-2) and a non-finite iterate (-2), the bound (-1, the last iterate kept). */
static void test_gyro_solve_iterations_and_failures(void **state)
{
    (void)state;
    sins_params_t p = default_params();
    const double w[3] = {1.5, -2.0, 0.7}, zero3[3] = {0, 0, 0};
    sins_angles_t a;
    memset(&a, 0, sizeof a);
    for (int i = 0; i < 3; ++i) {
        const fwd_ctx_t ctx = {&p.gyro[i], &p.accel[i], w, zero3, 0.0, i};
        a.beta[ax_g(i)] = (sins_real_t)fwd_static_angle((double)p.gyro[i].C, gyro_F, &ctx);
    }
    const sins_real_t wd0[3] = {SINS_R(0.0), SINS_R(0.0), SINS_R(0.0)};
    const sins_real_t tol = SINS_R(16.0) * SINS_REAL_EPS;
    sins_real_t omega[3] = {SINS_R(1.5), SINS_R(-2.0), SINS_R(0.7)};
    assert_int_equal(sins_gyro_solve(&p, SINS_MODEL_STATIC, &a, SINS_R(0.0), wd0, 8u, tol,
                                     omega), 1);
    for (int j = 0; j < 3; ++j) {
        ASSERT_NEAR(omega[j], w[j], TOL(1e-14, 1e-5) * 3.0);
    }
    /* from the linear reading: more than one iteration, and the bound of one is reported with
     * Newton's first step kept */
    sins_real_t lin[3], one[3];
    for (int i = 0; i < 3; ++i) {
        lin[i] = -p.gyro[i].C * a.beta[ax_g(i)] / p.gyro[i].H;
        one[i] = lin[i];
    }
    assert_int_equal(sins_gyro_solve(&p, SINS_MODEL_STATIC, &a, SINS_R(0.0), wd0, 1u, tol,
                                     one), -1);
    sins_v3_copy(omega, lin);
    const int it = sins_gyro_solve(&p, SINS_MODEL_STATIC, &a, SINS_R(0.0), wd0, 8u, tol, omega);
    assert_true(it >= 2 && it <= 8);
    for (int j = 0; j < 3; ++j) {
        assert_true(SINS_FABS(one[j] - lin[j]) > SINS_R(0.0));        /* it moved ... */
        ASSERT_NEAR(one[j], w[j], 1e-3);                              /* ... most of the way */
        ASSERT_NEAR(omega[j], w[j], TOL(1e-14, 1e-5) * 3.0);
    }
    /* no rate terms (H = Q = 0) and no wdot column: J = 0 at
     * any guess, singular */
    for (int i = 0; i < 3; ++i) {
        p.gyro[i].Q = SINS_R(0.0);
        p.gyro[i].H = SINS_R(0.0);
    }
    sins_real_t om2[3] = {SINS_R(0.1), SINS_R(0.2), SINS_R(0.3)};
    assert_int_equal(sins_gyro_solve(&p, SINS_MODEL_STATIC, &a, SINS_R(0.0), wd0, 8u, tol, om2),
                     -2);
    assert_true(om2[0] == SINS_R(0.1) && om2[1] == SINS_R(0.2) && om2[2] == SINS_R(0.3));
    /* a non-finite guess: a non-finite residual and Jacobian, -2 */
    p = default_params();
    sins_real_t om3[3] = {SINS_R(INFINITY), SINS_R(0.0), SINS_R(0.0)};
    assert_int_equal(sins_gyro_solve(&p, SINS_MODEL_STATIC, &a, SINS_R(0.0), wd0, 8u, tol, om3),
                     -2);
}

/* A far guess where the chord contracts slowly: a large Q/H (0.01 s, 55x the default) from the
 * linear reading at 4-10 rad/s. The chord alone needed 11 iterations (over the default bound of
 * 8: not converged); with Newton's step again after a slow chord step it converges within 8 to
 * the forward model's rates. */
static void test_gyro_solve_far_guess_large_q(void **state)
{
    (void)state;
    const double ws[2][3] = {{4.0, -5.0, 3.0}, {10.0, -8.0, 6.0}}, zero3[3] = {0, 0, 0};
    for (int c = 0; c < 2; ++c) {
        sins_params_t p = default_params();
        for (int i = 0; i < 3; ++i) {
            p.gyro[i].Q = SINS_R(0.01) * p.gyro[i].H;
        }
        sins_angles_t a;
        memset(&a, 0, sizeof a);
        sins_real_t omega[3];
        for (int i = 0; i < 3; ++i) {
            const fwd_ctx_t ctx = {&p.gyro[i], &p.accel[i], ws[c], zero3, 0.0, i};
            a.beta[ax_g(i)] = (sins_real_t)fwd_static_angle((double)p.gyro[i].C, gyro_F, &ctx);
        }
        for (int i = 0; i < 3; ++i) {
            omega[i] = -p.gyro[i].C * a.beta[ax_g(i)] / p.gyro[i].H; /* linear reading */
        }
        const sins_real_t wd0[3] = {SINS_R(0.0), SINS_R(0.0), SINS_R(0.0)};
        const int it = sins_gyro_solve(&p, SINS_MODEL_STATIC, &a, SINS_R(0.0), wd0, 8u,
                                       SINS_R(16.0) * SINS_REAL_EPS, omega);
        assert_true(it >= 2 && it <= 8);
        for (int j = 0; j < 3; ++j) {
            ASSERT_NEAR(omega[j], ws[c][j], TOL(1e-13, 1e-4) * 10.0);
        }
    }
}

/* ---- Static inversion: exact ----------------------------------------------------------------- */

static void test_static_inversion_is_exact(void **state)
{
    (void)state;
    const sins_params_t p = default_params();
    srand(11);
    for (int trial = 0; trial < 500; ++trial) {
        double w[3], dw[3], f[3];
        for (int j = 0; j < 3; ++j) {
            w[j] = urand(-5, 5);
            dw[j] = urand(-20, 20);
            f[j] = urand(-30, 30);
        }
        sins_angles_t a;
        memset(&a, 0, sizeof a);
        for (int i = 0; i < 3; ++i) {
            const fwd_ctx_t ctx = {&p.gyro[i], &p.accel[i], w, f, dw[ax_g(i)], i};
            a.beta[ax_g(i)] = (sins_real_t)fwd_static_angle((double)p.gyro[i].C, gyro_F, &ctx);
            a.phi[ax_g(i)] = (sins_real_t)fwd_static_angle((double)p.accel[i].ky, accel_F, &ctx);
        }
        sins_real_t wd_const[3], omega[3], dom[3], W[3] = {0};
        for (int i = 0; i < 3; ++i) {
            wd_const[i] = (sins_real_t)dw[i];
            dom[i] = (sins_real_t)dw[i];
            omega[i] = -p.gyro[i].C * a.beta[ax_g(i)] / p.gyro[i].H; /* linear first guess */
        }
        const int it = sins_gyro_solve(&p, SINS_MODEL_STATIC, &a, SINS_R(0.0), wd_const, 8u,
                                       SINS_R(4.0) * SINS_REAL_EPS, omega);
        assert_true(it >= 1 && it <= 6);
        int stuck = 1;
        assert_int_equal(sins_accel_solve(&p, SINS_MODEL_STATIC, &a, dom, SINS_R(1e-3),
                                          SINS_R(1e-4), W, &stuck), 0);
        assert_int_equal(stuck, 0);
        double wn = 0, fn = 0;
        for (int j = 0; j < 3; ++j) {
            wn = fmax(wn, fabs(w[j]));
            fn = fmax(fn, fabs(f[j]));
        }
        for (int j = 0; j < 3; ++j) {
            ASSERT_NEAR(omega[j], w[j], TOL(1e-14, 2e-5) * wn); /* double: 13x 2.7e-15 measured */
            ASSERT_NEAR(W[j], f[j], TOL(1e-14, 2e-5) * fn); /* double: 7x 3.9e-14 measured */
        }
    }
}

/* The linear reading of a gyro under its input-axis rate alone: the static balance (3) gives
 * C beta = -H w cos(beta) - Q w^2 sin(beta) cos(beta), so -C beta / H = w cos(beta) (1 + (Q/H) w
 * sin(beta)); an accelerometer under its input-axis force: -ky phi / (m L) = W cos(phi). */
static void test_linear_model_reads_the_scale_factor_error(void **state)
{
    (void)state;
    sins_config_t cfg;
    test_config_flat(&cfg);
    cfg.model = SINS_MODEL_LINEAR;
    const sins_params_t *p = &cfg.params;
    for (int trial = 0; trial < 50; ++trial) {
        const double wx = -4.0 + 0.16 * trial, fy = -30.0 + 1.2 * trial;
        const double w[3] = {wx, 0, 0}, f[3] = {0, fy, 0}, zero3[3] = {0, 0, 0};
        const fwd_ctx_t g1 = {&p->gyro[0], &p->accel[1], w, f, 0.0, 0};
        const fwd_ctx_t a2 = {&p->gyro[0], &p->accel[1], zero3, f, 0.0, 1};
        const double beta_z = fwd_static_angle((double)p->gyro[0].C, gyro_F, &g1);
        const double phi_x = fwd_static_angle((double)p->accel[1].ky, accel_F, &a2);
        static sins_state_t st;
        assert_int_equal(sins_init(&st, &cfg), SINS_OK);
        sins_sample_t smp = {{0}, {0}, 0};
        smp.beta_rad[2] = (sins_real_t)beta_z;
        smp.phi_rad[0] = (sins_real_t)phi_x;
        sins_solution_t sol;
        (void)sins_step(&st, &smp, &sol);
        assert_int_equal(sins_step(&st, &smp, &sol), 1);
        const double Q = (double)p->gyro[0].Q, H = (double)p->gyro[0].H;
        const double expect_w = wx * cos(beta_z) * (1.0 + Q / H * wx * sin(beta_z));
        ASSERT_NEAR(sol.omega_body_radps[0], expect_w, TOL(1e-15, 1e-6) * (1.0 + fabs(wx))); /* 5x */
        ASSERT_NEAR(sol.W_body_mps2[1], fy * cos(phi_x), TOL(1e-15, 1e-6) * (1.0 + fabs(fy))); /* 4x */
        if (fabs(wx) > 1.0) { /* and it is wrong by the cosine: about beta^2 / 2 */
            assert_true(fabs((double)sol.omega_body_radps[0] - wx) > 0.1 * beta_z * beta_z * fabs(wx));
        }
    }
}

/* Dry friction: a moving pendulum is recovered exactly through Qco sign(phi'); a stuck one is
 * flagged and its friction torque taken as 0. */
static void test_accelerometer_friction_moving_and_stuck(void **state)
{
    (void)state;
    sins_params_t p = default_params();
    for (int i = 0; i < 3; ++i) {
        p.accel[i].Qco = SINS_R(2e-5);
    }
    const double f[3] = {3.0, 9.0, -4.0}, dw[3] = {0.5, -1.0, 2.0};
    const double phi_d[3] = {0.3, -0.2, 0.1}, phi_dd[3] = {5.0, -3.0, 8.0};
    sins_angles_t a;
    memset(&a, 0, sizeof a);
    /* forward eq. (2) for the angle given its derivatives: ky phi = F(phi) - I phi'' - kd phi'
     * - Qco sign(phi') */
    for (int i = 0; i < 3; ++i) {
        const int g = ax_g(i);
        const sins_accel_param_t *ap = &p.accel[i];
        double phi = 0;
        for (int it = 0; it < 200; ++it) {
            phi = (fwd_accel_torque(ap, phi, f, dw[g], i) - (double)ap->I * phi_dd[g]
                   - (double)ap->kd * phi_d[g] - (double)ap->Qco * (phi_d[g] > 0 ? 1.0 : -1.0))
                / (double)ap->ky;
        }
        a.phi[g] = (sins_real_t)phi;
        a.phi_d[g] = (sins_real_t)phi_d[g];
        a.phi_dd[g] = (sins_real_t)phi_dd[g];
    }
    const sins_real_t dom[3] = {(sins_real_t)dw[0], (sins_real_t)dw[1], (sins_real_t)dw[2]};
    sins_real_t W[3] = {0};
    int stuck = 1;
    assert_int_equal(sins_accel_solve(&p, SINS_MODEL_DYNAMIC, &a, dom, SINS_R(1e-3), SINS_R(1e-4),
                                      W, &stuck), 0);
    assert_int_equal(stuck, 0);
    for (int j = 0; j < 3; ++j) {
        ASSERT_NEAR(W[j], f[j], TOL(2e-15, 1.2e-6)); /* 5x 4.4e-16, 2.4e-7 measured on 7c53dfa */
    }
    a.phi_d[1] = SINS_R(0.0); /* the element on axis Y (accelerometer 3) at rest: stuck */
    assert_int_equal(sins_accel_solve(&p, SINS_MODEL_DYNAMIC, &a, dom, SINS_R(1e-3), SINS_R(1e-4),
                                      W, &stuck), 0);
    assert_int_equal(stuck, 1);
}

/* ---- Dynamic pipeline against RK4 of eq. (1)-(2) --------------------------------------------- */

/* Body-frame truth: rates ~1 rad/s and specific force ~1 g plus 5 m/s^2, several frequencies. */
static void truth(double t, double w[3], double dw[3], double f[3])
{
    static const double aw[3] = {0.9, 0.7, 0.6}, fw[3] = {1.3, 2.1, 0.8}, pw[3] = {0.1, 0.9, 2.0};
    static const double af[3] = {4.0, 5.0, 3.0}, ff[3] = {0.7, 1.7, 2.3}, f0[3] = {1.0, 9.8, -2.0};
    for (int j = 0; j < 3; ++j) {
        w[j] = aw[j] * sin(fw[j] * t + pw[j]) + 0.3 * sin(3.7 * t + j);
        dw[j] = aw[j] * fw[j] * cos(fw[j] * t + pw[j]) + 0.3 * 3.7 * cos(3.7 * t + j);
        f[j] = f0[j] + af[j] * sin(ff[j] * t + 0.5 * j);
    }
}

/* d/dt of (x, x') for the six instruments (gyros 0-2, accelerometers 3-5). */
static void rhs(const sins_params_t *p, double t, const double x[12], double dx[12])
{
    double w[3], dw[3], f[3];
    truth(t, w, dw, f);
    for (int i = 0; i < 3; ++i) {
        const sins_gyro_param_t *g = &p->gyro[i];
        const sins_accel_param_t *a = &p->accel[i];
        const double bg = x[i], vg = x[6 + i], ba = x[3 + i], va = x[9 + i];
        dx[i] = vg;
        dx[6 + i] = (fwd_gyro_torque(g, bg, w, dw[ax_g(i)], i) - (double)g->b * vg
                     - (double)g->C * bg) / (double)g->B;
        dx[3 + i] = va;
        dx[9 + i] = (fwd_accel_torque(a, ba, f, dw[ax_g(i)], i) - (double)a->kd * va
                     - (double)a->ky * ba) / (double)a->I;
    }
}

static void rk4(const sins_params_t *p, double t, double h, double x[12])
{
    double k1[12], k2[12], k3[12], k4[12], y[12];
    rhs(p, t, x, k1);
    for (int j = 0; j < 12; ++j) y[j] = x[j] + 0.5 * h * k1[j];
    rhs(p, t + 0.5 * h, y, k2);
    for (int j = 0; j < 12; ++j) y[j] = x[j] + 0.5 * h * k2[j];
    rhs(p, t + 0.5 * h, y, k3);
    for (int j = 0; j < 12; ++j) y[j] = x[j] + h * k3[j];
    rhs(p, t + h, y, k4);
    for (int j = 0; j < 12; ++j) x[j] += h / 6.0 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
}

typedef struct {
    double w_max, f_max;   /* max error from sample 10 on, rad/s and m/s^2 */
    double w_start, f_start; /* max error over samples 1..9 (start-up transient) */
} rec_err_t;

static rec_err_t run_dynamic(sins_model_t model, double seconds)
{
    sins_config_t cfg;
    test_config_flat(&cfg);
    cfg.model = model;
    static sins_state_t st;
    assert_int_equal(sins_init(&st, &cfg), SINS_OK);
    const double h = 1e-4; /* 10 kHz, 10 sub-steps per 1 kHz sample */
    double x[12] = {0};
    double t = -1.0; /* 1 s of settling before the first sample */
    rec_err_t e = {0, 0, 0, 0};
    const long n = (long)(seconds * 1000.0 + 0.5);
    for (long s = -1000; s <= n; ++s) {
        if (s >= 0) {
            sins_sample_t smp = {{0}, {0}, 0};
            for (int i = 0; i < 3; ++i) {
                smp.beta_rad[ax_g(i)] = (sins_real_t)x[i];
                smp.phi_rad[ax_g(i)] = (sins_real_t)x[3 + i];
            }
            sins_solution_t sol;
            if (sins_step(&st, &smp, &sol) == 1 && sol.k >= 1u) {
                double w[3], dw[3], f[3];
                truth((double)sol.k * 1e-3, w, dw, f);
                double *ew = (sol.k >= 10u) ? &e.w_max : &e.w_start;
                double *ef = (sol.k >= 10u) ? &e.f_max : &e.f_start;
                for (int j = 0; j < 3; ++j) {
                    *ew = fmax(*ew, fabs((double)sol.omega_body_radps[j] - w[j]));
                    *ef = fmax(*ef, fabs((double)sol.W_body_mps2[j] - f[j]));
                }
                assert_int_equal(sol.status, 0u);
            }
        }
        for (int sub = 0; sub < 10; ++sub) {
            rk4(&cfg.params, t, h, x);
            t += h;
        }
    }
    return e;
}

static void test_dynamic_inversion_recovers_rates(void **state)
{
    (void)state;
    const rec_err_t dyn = run_dynamic(SINS_MODEL_DYNAMIC, 3.0);
    const rec_err_t sta = run_dynamic(SINS_MODEL_STATIC, 3.0);
    print_message("dynamic: max |omega err| %.3g rad/s, max |W err| %.3g m/s^2 (samples 1-9: "
                  "%.3g, %.3g); static: %.3g rad/s, %.3g m/s^2\n", dyn.w_max, dyn.f_max,
                  dyn.w_start, dyn.f_start, sta.w_max, sta.f_max);
    /* Documented bound (docs/equations.md): central differences O(h^2), backward domega O(h). */
    /* Documented bounds (docs/equations.md, "Differentiator"): from sample 10 on the error is the
     * O(h) lag of the backward-difference domega (~h/2 domega'' times B/H and I/(mL)); in float
     * the angles' own rounding, differentiated twice, dominates. Samples 1-9 carry the start-up
     * transient of the implicit differencer. */
    assert_true(dyn.w_max < TOL(3e-6, 1e-5));
    assert_true(dyn.f_max < TOL(2e-4, 2e-3));
    assert_true(dyn.w_start < 1e-4);
    assert_true(dyn.f_start < 5e-3);
    /* The physics: ignoring b beta' and B beta'' (static) costs orders of magnitude. */
    assert_true(sta.w_max > 100.0 * dyn.w_max);
    assert_true(sta.f_max > 100.0 * dyn.f_max);
}

/* ---- Erratum 1: the printed Cauchy form (5) is unstable -------------------------------------- */

static void cauchy_rhs(const sins_params_t *p, const double w[3], double dw[3])
{
    /* eq. (5) at beta = 0 as printed (no C beta term): domega_g = (1/B)(-H w_in - Q(-w_in w_cr)) */
    for (int i = 0; i < 3; ++i) {
        const double wi = w[ax_in(i)], wc = w[ax_cr(i)];
        dw[ax_g(i)] = (-(double)p->gyro[i].H * wi + (double)p->gyro[i].Q * wi * wc)
                    / (double)p->gyro[i].B;
    }
}

static void test_erratum1_cauchy_form_is_unstable(void **state)
{
    (void)state;
    const sins_params_t p = default_params();
    double w[3] = {1e-9, 0.0, 0.0};
    const double h = 1e-7, T = 5e-3;
    double norm0 = 1e-9, norm = 0;
    for (long k = 0; k < (long)(T / h); ++k) { /* RK4 */
        double k1[3], k2[3], k3[3], k4[3], y[3];
        cauchy_rhs(&p, w, k1);
        for (int j = 0; j < 3; ++j) y[j] = w[j] + 0.5 * h * k1[j];
        cauchy_rhs(&p, y, k2);
        for (int j = 0; j < 3; ++j) y[j] = w[j] + 0.5 * h * k2[j];
        cauchy_rhs(&p, y, k3);
        for (int j = 0; j < 3; ++j) y[j] = w[j] + h * k3[j];
        cauchy_rhs(&p, y, k4);
        for (int j = 0; j < 3; ++j) w[j] += h / 6.0 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
    }
    norm = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    /* Linear part: a cyclic chain with lambda^3 = -prod(H/B); its complex pair has real part
     * +(1/2) cbrt(prod(H/B)), about +2.6e3 1/s with the default parameters. */
    const double hb = cbrt((double)(p.gyro[0].H / p.gyro[0].B * p.gyro[1].H / p.gyro[1].B
                                    * p.gyro[2].H / p.gyro[2].B));
    const double rate = log(norm / norm0) / T;
    print_message("eq. (5): growth rate %.4g 1/s, predicted +%.4g 1/s\n", rate, 0.5 * hb);
    assert_true(norm > 1e4 * norm0);
    assert_true(fabs(rate - 0.5 * hb) < 0.1 * 0.5 * hb);
}

/* ---- Erratum 2: eq. (4) as a 3x3 system; its determinant --------------------------------------- */

static void test_erratum2_determinant_is_printed_denominator(void **state)
{
    (void)state;
    const sins_params_t p = default_params();
    srand(3);
    for (int trial = 0; trial < 2000; ++trial) {
        sins_angles_t a;
        memset(&a, 0, sizeof a);
        for (int j = 0; j < 3; ++j) {
            a.phi[j] = (sins_real_t)urand(-1.4, 1.4);
        }
        const double den = cos((double)a.phi[0]) * cos((double)a.phi[1]) * cos((double)a.phi[2])
                         + sin((double)a.phi[0]) * sin((double)a.phi[1]) * sin((double)a.phi[2]);
        const sins_real_t zero[3] = {0};
        sins_real_t W[3] = {0};
        int stuck;
        const sins_real_t dmin = SINS_R(0.05);
        const int rc = sins_accel_solve(&p, SINS_MODEL_STATIC, &a, zero, dmin, SINS_R(1e-4), W,
                                        &stuck);
        if (fabs(fabs(den) - 0.05) > TOL(1e-9, 1e-5)) {
            assert_int_equal(rc, fabs(den) > 0.05 ? 0 : -1);
        }
    }
}

static void test_singular_accelerometer_holds_last_good_value(void **state)
{
    (void)state;
    sins_config_t cfg;
    test_config_flat(&cfg);
    /* the jump into the singular attitude in one sample is itself implausible (it would be
     * rejected as such): the limits are lifted to reach the singular system alone */
    cfg.omega_max_radps = cfg.force_max_mps2 = cfg.wdot_max_radps2 = SINS_R(1e30);
    static sins_state_t st;
    assert_int_equal(sins_init(&st, &cfg), SINS_OK);
    sins_sample_t good = {{SINS_R(-0.01), SINS_R(0.02), SINS_R(0.005)},
                          {SINS_R(0.0), SINS_R(0.0), SINS_R(-0.2)}, 0};
    /* cos^3 + sin^3 = 0 at phi = -pi/4 on every axis: the printed denominator vanishes */
    sins_sample_t sing = good;
    for (int j = 0; j < 3; ++j) {
        sing.phi_rad[j] = SINS_R(-0.7853981633974483);
    }
    sins_solution_t sol, last_good;
    int n_sing = 0;
    for (int k = 0; k < 20; ++k) {
        const sins_sample_t *s = (k >= 10 && k < 15) ? &sing : &good;
        if (sins_step(&st, s, &sol) == 1) {
            for (int j = 0; j < 3; ++j) {
                assert_true(SINS_ISFINITE(sol.W_body_mps2[j]));
                assert_true(SINS_ISFINITE(sol.omega_body_radps[j]));
            }
            if (sol.status & SINS_ST_ACC_SINGULAR) {
                ++n_sing;
                for (int j = 0; j < 3; ++j) {
                    assert_true(sol.W_body_mps2[j] == last_good.W_body_mps2[j]);
                }
            } else {
                last_good = sol;
            }
        }
    }
    assert_int_equal(n_sing, 5);
    assert_int_equal(st.counters.acc_singular, 5u);
}

/* ---- Newton bound, bad samples, configuration -------------------------------------------------- */

static void test_newton_iteration_bound_sets_flag(void **state)
{
    (void)state;
    sins_config_t cfg;
    test_config_flat(&cfg);
    cfg.newton_max_iter = 1u;
    static sins_state_t st;
    assert_int_equal(sins_init(&st, &cfg), SINS_OK);
    sins_solution_t sol;
    uint32_t seen = 0;
    for (int k = 0; k < 50; ++k) {
        const sins_real_t b = SINS_R(0.3) * SINS_SIN(SINS_R(0.2) * (sins_real_t)k);
        const sins_sample_t s = {{b, -b, b}, {SINS_R(0.0), SINS_R(-0.2), SINS_R(0.0)}, 0};
        if (sins_step(&st, &s, &sol) == 1) {
            seen |= sol.status;
            assert_true(sins_v3_isfinite(sol.omega_body_radps));
        }
    }
    assert_true(seen & SINS_ST_NEWTON_NOCONV);
    assert_true(st.counters.newton_noconv > 0u);
}

static void test_bad_samples_are_flagged_and_never_propagate_nan(void **state)
{
    (void)state;
    sins_config_t cfg;
    test_config_flat(&cfg);
    static sins_state_t st;
    assert_int_equal(sins_init(&st, &cfg), SINS_OK);
    sins_solution_t sol;
    uint32_t next_k = 0, seen = 0;
    for (int k = 0; k < 100; ++k) {
        sins_sample_t s = {{SINS_R(0.01), SINS_R(0.0), SINS_R(0.0)},
                           {SINS_R(0.0), SINS_R(-0.2), SINS_R(0.0)}, 0};
        if (k == 20) s.beta_rad[1] = SINS_R(NAN);
        if (k == 30) s.phi_rad[2] = SINS_R(INFINITY);
        if (k == 40) s.beta_rad[0] = SINS_R(2.0); /* beyond angle_max_rad */
        if (k >= 50 && k < 60) s.missing = 1;
        if (sins_step(&st, &s, &sol) == 1) {
            assert_int_equal(sol.k, next_k);
            ++next_k;
            seen |= sol.status;
            assert_true(sins_v3_isfinite(sol.omega_body_radps) && sins_v3_isfinite(sol.W_body_mps2));
            for (int j = 0; j < 3; ++j) {
                assert_true(SINS_ISFINITE(sins_acc_value(&sol.V_launch_mps[j])));
                assert_true(SINS_ISFINITE(sins_acc_value(&sol.R_launch_m[j])));
            }
        }
    }
    assert_int_equal(sins_finish(&st, &sol), 1);
    assert_int_equal(sol.k, 99u);
    assert_true(sol.status & SINS_ST_STARTUP);
    assert_int_equal(st.counters.input_rejected, 3u);
    assert_int_equal(st.counters.samples_missing, 10u);
    assert_true(seen & SINS_ST_INPUT_REJECTED);
    assert_true(seen & SINS_ST_SAMPLE_MISSING);
    assert_int_equal(st.counters.solutions_out, 100u);
    assert_int_equal(sins_step(&st, &(sins_sample_t){{0}, {0}, 0}, &sol), SINS_E_STATE);
}

/* ---- Implausible results (issue 15, defect 6) ----------------------------------------------- */

/* A smooth motion on every instrument (rates of order 1 rad/s, forces of order 1 g). */
static sins_sample_t smooth_sample(int k)
{
    const double t = 1e-3 * k;
    sins_sample_t s = {{0}, {0}, 0};
    for (int j = 0; j < 3; ++j) {
        s.beta_rad[j] = (sins_real_t)(0.05 * sin(3.0 * t + j) + 0.01 * j);
        s.phi_rad[j] = (sins_real_t)(0.1 * cos(2.0 * t + 0.5 * j) - (j == 0 ? 0.2268 : 0.0));
    }
    return s;
}

/* One in-range sample that the instruments cannot have produced: a 1 rad gyro deflection
 * (rate check), a 0.5 rad pendulum deflection (force check) and a 0.1 rad gyro deflection
 * (within the rate limit; beyond the force and Newton-step limits). Each is flagged
 * SINS_ST_IMPLAUSIBLE on the first solution whose window holds it and
 * then treated exactly like a sample out of range: every solution (rate, force, attitude,
 * velocity, position) equals bit for bit that of the same stream with the sample at 2 rad
 * (rejected by angle_max_rad), the status bits the same but for SINS_ST_IMPLAUSIBLE. No solution
 * ever leaves the limits. Before the check the 1 rad sample read 783 rad/s with status 0 and
 * left vz 3.7 m/s off for good. */
static void test_implausible_sample_is_rejected_like_an_out_of_range_one(void **state)
{
    (void)state;
    sins_config_t cfg;
    test_config_flat(&cfg);
    static sins_state_t sp, sr, sc;
    enum { N = 300, AT = 120 };
    const struct { sins_model_t model; int beta; int axis; double value; } cases[] = {
        {SINS_MODEL_DYNAMIC, 1, 2, 1.0}, {SINS_MODEL_DYNAMIC, 0, 1, 0.5},
        {SINS_MODEL_DYNAMIC, 1, 0, 0.1}, {SINS_MODEL_STATIC, 1, 2, 1.0},
        {SINS_MODEL_LINEAR, 1, 2, 1.0}};
    for (unsigned c = 0; c < sizeof cases / sizeof cases[0]; ++c) {
        cfg.model = cases[c].model;
        /* the linear and static models read the angles at k alone: the culprit is the sample
         * they solve; the solution before it, out before the culprit came in, does not read it
         * (the same values as the rejected run, without its flag) */
        const uint32_t first_flagged = (cases[c].model == SINS_MODEL_DYNAMIC) ? AT - 1u : AT;
        assert_int_equal(sins_init(&sp, &cfg), SINS_OK);
        assert_int_equal(sins_init(&sr, &cfg), SINS_OK);
        assert_int_equal(sins_init(&sc, &cfg), SINS_OK);
        uint32_t seen = 0u;
        double w_max = 0.0, f_max = 0.0, dv_clean = 0.0, diff = 0.0;
        for (int k = 0; k < N; ++k) {
            const sins_sample_t clean = smooth_sample(k);
            sins_sample_t spike = clean, range = clean;
            if (k == AT) {
                sins_real_t *x = cases[c].beta ? spike.beta_rad : spike.phi_rad;
                sins_real_t *y = cases[c].beta ? range.beta_rad : range.phi_rad;
                x[cases[c].axis] = (sins_real_t)cases[c].value;
                y[cases[c].axis] = SINS_R(2.0);
            }
            sins_solution_t a, b, o;
            const int ra = sins_step(&sp, &spike, &a), rb = sins_step(&sr, &range, &b);
            (void)sins_step(&sc, &clean, &o);
            assert_int_equal(ra, rb);
            if (ra != 1) {
                continue;
            }
            seen |= a.status;
            if (a.k != first_flagged - 1u || cases[c].model == SINS_MODEL_DYNAMIC) {
                assert_int_equal(a.status & ~SINS_ST_IMPLAUSIBLE, b.status);
            } else {
                assert_int_equal(a.status, b.status & ~SINS_ST_INPUT_REJECTED);
            }
            assert_int_equal((a.status & SINS_ST_IMPLAUSIBLE) != 0,
                             a.k >= first_flagged && a.k <= AT + 1u);
            for (int j = 0; j < 3; ++j) {
                diff = fmax(diff, fabs((double)(a.omega_body_radps[j] - b.omega_body_radps[j])));
                diff = fmax(diff, fabs((double)(a.W_body_mps2[j] - b.W_body_mps2[j])));
                diff = fmax(diff, fabs((double)(sins_acc_value(&a.V_launch_mps[j])
                                                - sins_acc_value(&b.V_launch_mps[j]))));
                diff = fmax(diff, fabs((double)(sins_acc_value(&a.R_launch_m[j])
                                                - sins_acc_value(&b.R_launch_m[j]))));
                w_max = fmax(w_max, fabs((double)a.omega_body_radps[j]));
                f_max = fmax(f_max, fabs((double)a.W_body_mps2[j]));
                dv_clean = fmax(dv_clean, fabs((double)(sins_acc_value(&a.V_launch_mps[j])
                                                        - sins_acc_value(&o.V_launch_mps[j]))));
            }
            diff = fmax(diff, fabs((double)(a.pitch_rad - b.pitch_rad)));
            diff = fmax(diff, fabs((double)(a.yaw_rad - b.yaw_rad)));
            diff = fmax(diff, fabs((double)(a.roll_rad - b.roll_rad)));
        }
        print_message("model %d, implausible %s[%d] = %g rad: max |omega| %.3g rad/s, |W| %.3g "
                      "m/s^2, |dV| against the clean run %.3g m/s, against the rejected run %.3g\n",
                      cases[c].model, cases[c].beta ? "beta" : "phi", cases[c].axis,
                      cases[c].value, w_max, f_max,
                      dv_clean, diff);
        assert_true(seen & SINS_ST_IMPLAUSIBLE);
        assert_true(diff == 0.0);
        assert_int_equal(sp.counters.implausible, 1u);
        assert_int_equal(sp.counters.input_rejected, 1u);
        assert_int_equal(sr.counters.implausible, 0u);
        assert_true(w_max <= (double)cfg.omega_max_radps && f_max <= (double)cfg.force_max_mps2);
        /* the extrapolated sample costs what extrapolation costs: measured 5.3e-6 m/s (double) */
        assert_true(dv_clean < TOL(1e-4, 1e-3));
    }
}

/* The limits' defaults are the documented derivation from the instruments (computed here in
 * double from the default parameters), the three are refused when not positive and finite, and
 * raising one lets through what only it caught: in the linear model (whose readings can never
 * pass the rate and force limits: 17.7 rad/s and 65 m/s^2 at angle_max) a 1 rad gyro sample
 * is caught by the Newton-step check alone (a step of 11.8 rad/s in 1 ms). A 0.05 rad sample
 * in the dynamic model (a 0.032 rad spike on the motion) is caught one solution late: the
 * solution before reads a 7.0 rad/s step, just within wdot_max h = 7.1 rad/s (the detection
 * threshold, docs/equations.md); the solutions after are flagged. */
static void test_plausibility_limits_defaults_and_effect(void **state)
{
    (void)state;
    sins_config_t cfg;
    sins_config_default(&cfg);
    double kc = 0.0, ky = 0.0, wn = 0.0;
    for (int i = 0; i < 3; ++i) {
        const sins_gyro_param_t *g = &cfg.params.gyro[i];
        const sins_accel_param_t *a = &cfg.params.accel[i];
        kc = fmax(kc, (double)g->C / (double)g->H);
        ky = fmax(ky, (double)a->ky / ((double)a->m * (double)a->L));
        wn = fmax(wn, sqrt((double)g->C / (double)g->B));
    }
    const double th = (double)cfg.angle_max_rad;
    ASSERT_NEAR(cfg.omega_max_radps, 1.5 * kc * th, 1.5 * kc * th * TOL(1e-15, 1e-6));
    ASSERT_NEAR(cfg.force_max_mps2, 1.5 * ky * th, 1.5 * ky * th * TOL(1e-15, 1e-6));
    ASSERT_NEAR(cfg.wdot_max_radps2, 1.5 * kc * th * wn, 1.5 * kc * th * wn * TOL(1e-15, 1e-6));
    ASSERT_NEAR(cfg.omega_max_radps, 26.58, 0.01);
    ASSERT_NEAR(cfg.force_max_mps2, 97.5, 0.01);
    ASSERT_NEAR(cfg.wdot_max_radps2, 7122.6, 0.1);
    static sins_state_t st;
    const sins_real_t bad[] = {SINS_R(0.0), SINS_R(-1.0), SINS_R(NAN), SINS_R(INFINITY)};
    for (int f = 0; f < 3; ++f) {
        for (size_t b = 0; b < sizeof bad / sizeof bad[0]; ++b) {
            sins_config_t c = cfg;
            sins_real_t *p = (f == 0) ? &c.omega_max_radps
                           : (f == 1) ? &c.force_max_mps2 : &c.wdot_max_radps2;
            *p = bad[b];
            assert_int_equal(sins_init(&st, &c), SINS_E_CONFIG);
        }
    }
    /* limits follow the instruments: a stiffer gyro (C x 2) doubles the rate limit */
    sins_config_t stiff = cfg;
    for (int i = 0; i < 3; ++i) {
        stiff.params.gyro[i].C *= SINS_R(2.0);
    }
    sins_config_limits_from_params(&stiff);
    ASSERT_NEAR(stiff.omega_max_radps, 2.0 * (double)cfg.omega_max_radps, 1e-4);
    for (int lift = 0; lift < 2; ++lift) {
        sins_config_t c;
        test_config_flat(&c);
        c.model = SINS_MODEL_LINEAR;
        if (lift) {
            c.wdot_max_radps2 = SINS_R(1e30);
        }
        assert_int_equal(sins_init(&st, &c), SINS_OK);
        uint32_t seen = 0u;
        for (int k = 0; k < 200; ++k) {
            sins_sample_t s = smooth_sample(k);
            if (k == 120) {
                s.beta_rad[0] = SINS_R(1.0);
            }
            sins_solution_t o;
            if (sins_step(&st, &s, &o) == 1) {
                seen |= o.status;
            }
        }
        assert_int_equal((seen & SINS_ST_IMPLAUSIBLE) != 0, !lift);
        assert_int_equal(st.counters.implausible, lift ? 0u : 1u);
    }
    test_config_flat(&cfg);
    assert_int_equal(sins_init(&st, &cfg), SINS_OK);
    uint32_t seen = 0u;
    for (int k = 0; k < 200; ++k) {
        sins_sample_t s = smooth_sample(k);
        if (k == 120) {
            s.beta_rad[0] = SINS_R(0.05);
        }
        sins_solution_t o;
        if (sins_step(&st, &s, &o) == 1) {
            seen |= o.status;
        }
    }
    assert_true(seen & SINS_ST_IMPLAUSIBLE);
}

/* ---- Gaps on moving angles (issue 19, item 4) ------------------------------------------------ */

/* The documented gap policy on a ramp and a sinusoid, every model (test_twin.h; the fixed core
 * passes the same test in test_q_core.c). */
static void test_gap_on_moving_angles_follows_the_policy(void **state)
{
    (void)state;
    static sins_state_t sg, sf;
    const twin_core_t core = twin_real(&sg, &sf);
    assert_true(twin_gap_on_moving_angles(&core) > 0);
}

/* No lock-out: an angle that steps and stays (0.8 rad on a gyro: -13.6 rad/s, a change beyond
 * the Newton-step limit) is rejected while it is a step (three samples: implausible, then held)
 * and read from the restart after that held gap on, its rates started afresh there; so is a
 * rate that changed during a gap of 3 (the shortest held gap) or 10 missing samples. From then on every solution is
 * plausible and unflagged and reads what a stream of the new angles from the start reads
 * (-13.47 rad/s). Without the fresh start the stale rate before the gap made every later
 * solution an implausible step: held at the old rate for good. */
static void test_a_lasting_change_is_read_after_the_gap(void **state)
{
    (void)state;
    static sins_state_t st, ref;
    const int gaps[] = {0, 3, 10}; /* 3: the shortest held gap (SINS_N_EXTRAPOLATE + 1) */
    for (unsigned gi = 0; gi < sizeof gaps / sizeof gaps[0]; ++gi) {
        const int gap = gaps[gi];
        sins_config_t cfg;
        test_config_flat(&cfg);
        assert_int_equal(sins_init(&st, &cfg), SINS_OK);
        assert_int_equal(sins_init(&ref, &cfg), SINS_OK);
        /* checked from the first solution whose window holds no gap sample (after a step with
         * no gap: once the step's three rejected samples have left the window, k = 60) */
        const uint64_t from = gap ? (uint64_t)(40 + gap + 1) : 60u;
        int bad_after = 0, n_ok = 0;
        double w_last = 0.0, err = 0.0;
        for (int k = 0; k < 100; ++k) {
            sins_sample_t s = {{SINS_R(0.01), SINS_R(0.0), SINS_R(0.0)},
                               {SINS_R(-0.2268), SINS_R(0.0), SINS_R(0.0)}, 0};
            if (k >= 40) {
                s.beta_rad[2] = SINS_R(0.8); /* gyro 1 (input X) reads beta_Z */
            }
            sins_sample_t r = s;
            r.beta_rad[2] = SINS_R(0.8);
            s.missing = (k >= 40 && k < 40 + gap);
            sins_solution_t o, p;
            const int got = sins_step(&st, &s, &o);
            (void)sins_step(&ref, &r, &p);
            if (got != 1 || o.k < from) {
                continue;
            }
            bad_after |= (o.status != 0u);
            w_last = (double)o.omega_body_radps[0];
            for (int j = 0; j < 3; ++j) {
                err = fmax(err, fabs((double)(o.omega_body_radps[j] - p.omega_body_radps[j])));
                err = fmax(err, fabs((double)(o.W_body_mps2[j] - p.W_body_mps2[j])));
            }
            ++n_ok;
        }
        print_message("a lasting step after a %d-sample gap: omega_x %.4f rad/s, %.3g from the run "
                      "with the new angle throughout, flags after %d\n", gap, w_last, err, bad_after);
        assert_int_equal(bad_after, 0);
        assert_int_equal(n_ok, 99 - (int)from);
        assert_true(w_last < -13.0);
        assert_true(err < TOL(1e-9, 1e-4));
    }
}

/* The first m samples of the stream lost: the window starts at the first good sample (as after a
 * held gap) and the navigation state is held at the initial one until then (zero angles would
 * read free fall). With constant angles the head-lost run is the clean run m - 1 samples later:
 * the same omega and W from the second solution after the gap on, the same velocity and position
 * m - 1 samples on, the initial state before. (The window once kept the lost head's zero angles:
 * a step read as a rate, 7.9e-4 in omega and W, and free fall integrated meanwhile.) */
static void test_lost_head_of_stream_restarts_the_window(void **state)
{
    (void)state;
    sins_config_t cfg;
    test_config_flat(&cfg);
    cfg.vel_launch_mps[0] = SINS_R(30.0);
    static sins_state_t clean, head;
    enum { N = 60 };
    static sins_solution_t ref[N];
    const sins_sample_t s = {{SINS_R(0.01), SINS_R(-0.004), SINS_R(0.002)},
                             {SINS_R(0.03), SINS_R(-0.2), SINS_R(0.01)}, 0};
    assert_int_equal(sins_init(&clean, &cfg), SINS_OK);
    for (uint32_t k = 0; k <= N; ++k) {
        sins_solution_t o;
        if (sins_step(&clean, &s, &o) == 1) {
            ref[o.k] = o;
        }
    }
    const uint32_t heads[] = {1u, 2u, 5u}; /* 5: beyond SINS_N_EXTRAPOLATE */
    for (unsigned i = 0; i < sizeof heads / sizeof heads[0]; ++i) {
        const uint32_t m = heads[i];
        assert_int_equal(sins_init(&head, &cfg), SINS_OK);
        double err_wf = 0.0, err_vr = 0.0, err_held = 0.0;
        for (uint32_t k = 0; k <= N; ++k) {
            sins_sample_t h = s;
            h.missing = (k < m);
            sins_solution_t b;
            if (sins_step(&head, &h, &b) != 1) {
                continue;
            }
            const double vx = (double)sins_acc_value(&b.V_launch_mps[0]);
            if (b.k + 1u < m) {
                assert_true(b.status & SINS_ST_SAMPLE_MISSING);
            }
            if (b.k < m) { /* held: the initial state */
                err_held = fmax(err_held, fabs(vx - 30.0));
                err_held = fmax(err_held, fabs((double)sins_acc_value(&b.R_launch_m[0])));
                continue;
            }
            const sins_solution_t *a = &ref[b.k];
            const sins_solution_t *a_nav = &ref[b.k + 1u - m];
            for (int j = 0; j < 3; ++j) {
                if (b.k >= m + 1u) {
                    err_wf = fmax(err_wf, fabs((double)(a->omega_body_radps[j]
                                                        - b.omega_body_radps[j])));
                    err_wf = fmax(err_wf, fabs((double)(a->W_body_mps2[j] - b.W_body_mps2[j])));
                }
                err_vr = fmax(err_vr, fabs((double)sins_acc_value(&a_nav->V_launch_mps[j])
                                           - (double)sins_acc_value(&b.V_launch_mps[j])));
                err_vr = fmax(err_vr, fabs((double)sins_acc_value(&a_nav->R_launch_m[j])
                                           - (double)sins_acc_value(&b.R_launch_m[j])));
            }
        }
        assert_int_equal(head.counters.samples_missing, m);
        print_message("lost head of %u: omega/W %.3g, V/R %.3g, held %.3g\n", (unsigned)m,
                      err_wf, err_vr, err_held);
        assert_true(err_wf < TOL(1e-12, 1e-8)); /* float: 5x 1.9e-9; double exact (0) */
        assert_true(err_vr < TOL(1e-9, 1e-4));
        assert_true(err_held < TOL(1e-12, 1e-5));
    }
}

static void test_invalid_configuration_is_rejected(void **state)
{
    (void)state;
    static sins_state_t st;
    sins_config_t c;
    sins_solution_t sol;
    const sins_sample_t s = {{0}, {0}, 0};
    test_config_flat(&c);
    assert_int_equal(sins_init(NULL, &c), SINS_E_ARG);
    c.lat_rad = SINS_R(1.6);
    assert_int_equal(sins_init(&st, &c), SINS_E_CONFIG);
    assert_int_equal(sins_step(&st, &s, &sol), SINS_E_STATE);
    test_config_flat(&c);
    c.dt_s = SINS_R(1.0 / 5000.0);
    assert_int_equal(sins_init(&st, &c), SINS_E_CONFIG);
    test_config_flat(&c);
    c.dt_s = SINS_R(1.0 / 40.0);
    assert_int_equal(sins_init(&st, &c), SINS_E_CONFIG);
    test_config_flat(&c);
    c.params.gyro[1].H = SINS_R(-0.2);
    assert_int_equal(sins_init(&st, &c), SINS_E_CONFIG);
    test_config_flat(&c);
    c.params.accel[2].kd = SINS_R(NAN);
    assert_int_equal(sins_init(&st, &c), SINS_E_CONFIG);
    test_config_flat(&c);
    c.model = (sins_model_t)7;
    assert_int_equal(sins_init(&st, &c), SINS_E_CONFIG);
    test_config_flat(&c);
    c.earth_rotation = 2;
    assert_int_equal(sins_init(&st, &c), SINS_E_CONFIG);
    sins_config_default(&c);
    c.earth.b_m = SINS_R(0.0);
    assert_int_equal(sins_init(&st, &c), SINS_E_CONFIG);
    sins_config_default(&c);
    c.earth.GM_m3ps2 = SINS_R(INFINITY);
    assert_int_equal(sins_init(&st, &c), SINS_E_CONFIG);
    sins_config_default(&c);
    assert_int_equal(sins_init(&st, &c), SINS_OK);
    test_config_flat(&c);
    c.dt_s = SINS_R(1.0 / 4000.0);
    assert_int_equal(sins_init(&st, &c), SINS_OK);
    c.dt_s = SINS_R(1.0 / 50.0);
    assert_int_equal(sins_init(&st, &c), SINS_OK);
}

/* Every field sins_init checks, made invalid one at a time (each way it can be: NaN, infinite,
 * zero, negative, out of range): every one refused; the untouched default accepted. */
static void test_each_invalid_field_is_rejected(void **state)
{
    (void)state;
    static sins_state_t st;
    const sins_real_t bad[] = {SINS_R(NAN), SINS_R(INFINITY), SINS_R(0.0), SINS_R(-1.0)};
    int refused = 0, tried = 0;
    for (int field = 0; field < 40; ++field) {
        for (size_t b = 0; b < sizeof bad / sizeof bad[0]; ++b) {
            sins_config_t c;
            sins_config_default(&c);
            const int i = field % 3;
            sins_real_t *p = NULL;
            switch (field) {
            case 0: case 1: case 2: p = &c.params.gyro[i].Q; break;
            case 3: case 4: case 5: p = &c.params.gyro[i].H; break;
            case 6: case 7: case 8: p = &c.params.gyro[i].C; break;
            case 9: case 10: case 11: p = &c.params.gyro[i].B; break;
            case 12: case 13: case 14: p = &c.params.gyro[i].b; break;
            case 15: case 16: case 17: p = &c.params.accel[i].m; break;
            case 18: case 19: case 20: p = &c.params.accel[i].L; break;
            case 21: case 22: case 23: p = &c.params.accel[i].ky; break;
            case 24: case 25: case 26: p = &c.params.accel[i].I; break;
            case 27: case 28: case 29: p = &c.params.accel[i].kd; break;
            case 30: p = &c.earth.a_m; break;
            case 31: p = &c.earth.c_m; break;
            case 32: p = &c.newton_tol_radps; break;
            case 33: p = &c.acc_det_min; break;
            case 34: p = &c.angle_max_rad; break;
            case 35: p = &c.stick_rate_radps; break;
            case 36: p = &c.dt_s; break;
            default: break;
            }
            if (p == NULL) {
                continue;
            }
            *p = bad[b];
            ++tried;
            refused += (sins_init(&st, &c) == SINS_E_CONFIG && sins_config_check(&c) == SINS_E_CONFIG);
        }
    }
    assert_int_equal(refused, tried);
    /* fields with their own rules: signs, ranges, enumerations */
    for (int field = 0; field < 17; ++field) {
        sins_config_t c;
        sins_config_default(&c);
        switch (field) {
        case 0: c.params.accel[1].Qco = SINS_R(-1e-6); break;
        case 1: c.params.accel[0].Qco = SINS_R(NAN); break;
        case 2: c.vel_launch_mps[2] = SINS_R(INFINITY); break;
        case 3: c.earth.dBA_m2 = SINS_R(NAN); break;
        case 4: c.earth.dCA_m2 = SINS_R(INFINITY); break;
        case 5: c.earth.omega_ie_radps = SINS_R(0.5); break;
        case 6: c.earth.omega_ie_radps = SINS_R(NAN); break;
        case 7: c.gravity = (sins_gravity_t)5; break;
        case 8: c.lon_rad = SINS_R(7.0); break;
        case 9: c.alt_m = SINS_R(2e7); break;
        case 10: c.azimuth_rad = SINS_R(NAN); break;
        case 11: c.yaw_rad = SINS_R(1.6); break;
        case 12: c.roll_rad = SINS_R(INFINITY); break;
        case 13: c.newton_max_iter = 0u; break;
        case 14: c.newton_max_iter = 33u; break;
        case 15: c.alt_m = SINS_R(-7e6); break; /* below the Earth's centre: the origin turned inside out */
        default: c.acc_det_min = SINS_R(1.0); break;
        }
        assert_int_equal(sins_init(&st, &c), SINS_E_CONFIG);
        assert_int_equal(sins_config_check(&c), SINS_E_CONFIG);
    }
    assert_int_equal(sins_config_check(NULL), SINS_E_ARG);
    sins_config_t c;
    sins_config_default(&c);
    assert_int_equal(sins_config_check(&c), SINS_OK);
    c.pitch_rad = SINS_R(-3.0); /* pitch and roll are free angles; yaw is within +-90 deg */
    c.roll_rad = SINS_R(3.0);
    c.earth_rotation = 0;
    c.gravity = SINS_GRAVITY_FLAT;
    assert_int_equal(sins_init(&st, &c), SINS_OK);
}

/* The tools' model names: each of the three maps to its model, anything else is refused and
 * leaves the model as it was. */
static void test_model_names(void **state)
{
    (void)state;
    sins_model_t m = SINS_MODEL_DYNAMIC;
    assert_int_equal(sins_model_from_name("linear", &m), 1);
    assert_int_equal(m, SINS_MODEL_LINEAR);
    assert_int_equal(sins_model_from_name("static", &m), 1);
    assert_int_equal(m, SINS_MODEL_STATIC);
    assert_int_equal(sins_model_from_name("dynamic", &m), 1);
    assert_int_equal(m, SINS_MODEL_DYNAMIC);
    assert_int_equal(sins_model_from_name("Dynamic", &m), 0);
    assert_int_equal(sins_model_from_name("", &m), 0);
    assert_int_equal(sins_model_from_name(NULL, &m), 0);
    assert_int_equal(m, SINS_MODEL_DYNAMIC);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_jacobian_matches_sympy_derivation),
        cmocka_unit_test(test_each_invalid_field_is_rejected),
        cmocka_unit_test(test_model_names),
        cmocka_unit_test(test_jacobian_matches_finite_differences),
        cmocka_unit_test(test_static_inversion_is_exact),
        cmocka_unit_test(test_remainder_matches_its_definition),
        cmocka_unit_test(test_misaligned_inversion_is_exact),
        cmocka_unit_test(test_gyro_solve_iterations_and_failures),
        cmocka_unit_test(test_gyro_solve_far_guess_large_q),
        cmocka_unit_test(test_linear_model_reads_the_scale_factor_error),
        cmocka_unit_test(test_accelerometer_friction_moving_and_stuck),
        cmocka_unit_test(test_dynamic_inversion_recovers_rates),
        cmocka_unit_test(test_erratum1_cauchy_form_is_unstable),
        cmocka_unit_test(test_erratum2_determinant_is_printed_denominator),
        cmocka_unit_test(test_singular_accelerometer_holds_last_good_value),
        cmocka_unit_test(test_newton_iteration_bound_sets_flag),
        cmocka_unit_test(test_bad_samples_are_flagged_and_never_propagate_nan),
        cmocka_unit_test(test_lost_head_of_stream_restarts_the_window),
        cmocka_unit_test(test_gap_on_moving_angles_follows_the_policy),
        cmocka_unit_test(test_implausible_sample_is_rejected_like_an_out_of_range_one),
        cmocka_unit_test(test_plausibility_limits_defaults_and_effect),
        cmocka_unit_test(test_a_lasting_change_is_read_after_the_gap),
        cmocka_unit_test(test_invalid_configuration_is_rejected),
    };
    return cmocka_run_group_tests_name("inversion_" SINS_REAL_NAME, tests, NULL, NULL);
}
