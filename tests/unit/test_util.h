/*
 * test_util.h - shared helpers of the CMocka tests: build-dependent tolerances and an
 * independent forward model of the instruments (eq. (1)-(2)), written here in double, not taken
 * from the core.
 */
#ifndef TEST_UTIL_H
#define TEST_UTIL_H

#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "sins.h"
#include "test_twin.h"

#if defined(SINS_REAL_FLOAT) && SINS_REAL_FLOAT
#define TOL(dbl, flt) (flt)
#else
#define TOL(dbl, flt) (dbl)
#endif

#define ASSERT_NEAR(a, b, tol)                                                                 \
    do {                                                                                       \
        const double a_ = (double)(a), b_ = (double)(b), t_ = (double)(tol);                   \
        if (!(fabs(a_ - b_) <= t_)) {                                                          \
            fail_msg("%s = %.17g, %s = %.17g, |diff| %.3g > %.3g", #a, a_, #b, b_,            \
                     fabs(a_ - b_), t_);                                                       \
        }                                                                                      \
    } while (0)

/* Defaults with flat gravity and no Earth rotation: the closed forms of the tests assume them. */
static inline void test_config_flat(sins_config_t *c)
{
    sins_config_default(c);
    c->gravity = SINS_GRAVITY_FLAT;
    c->earth_rotation = 0;
}

/* Instrument i: input axis i, cross axis (i+1)%3, gimbal axis (i+2)%3 (docs/conventions.md). */
static inline int ax_in(int i) { return i; }
static inline int ax_cr(int i) { return (i + 1) % 3; }
static inline int ax_g(int i) { return (i + 2) % 3; }

/* Right-hand side of eq. (1) for gyro i, minus the spring: F(beta) = -Q(...) - H(...) - B dw. */
static inline double fwd_gyro_torque(const sins_gyro_param_t *p, double beta, const double w[3],
                                     double dw_g, int i)
{
    const double wi = w[ax_in(i)], wc = w[ax_cr(i)];
    const double s = sin(beta), c = cos(beta);
    return -(double)p->Q * ((wi * wi - wc * wc) * s * c - wi * wc * cos(2.0 * beta))
         - (double)p->H * (wc * s + wi * c) - (double)p->B * dw_g;
}

/* Right-hand side of eq. (2) for accelerometer i, without friction. */
static inline double fwd_accel_torque(const sins_accel_param_t *p, double phi, const double f[3],
                                      double dw_g, int i)
{
    return -(double)p->m * (double)p->L * (f[ax_in(i)] * cos(phi) + f[ax_cr(i)] * sin(phi))
         - (double)p->I * dw_g;
}

/* Static balance (eq. (3)/(4)): k x = F(x), solved by Newton with a numerical slope. */
static inline double fwd_static_angle(double k, double (*F)(const void *, double), const void *ctx)
{
    double x = F(ctx, 0.0) / k;
    for (int it = 0; it < 100; ++it) {
        const double e = 1e-7;
        const double g = k * x - F(ctx, x);
        const double dg = k - (F(ctx, x + e) - F(ctx, x - e)) / (2.0 * e);
        const double dx = g / dg;
        x -= dx;
        if (fabs(dx) < 1e-16) {
            break;
        }
    }
    return x;
}

/* One instrument's forward torque as a function of its angle, for fwd_static_angle(). */
typedef struct {
    const sins_gyro_param_t *gp;
    const sins_accel_param_t *ap;
    const double *w, *f;
    double dw_g;
    int i;
} fwd_ctx_t;

static inline double gyro_F(const void *c, double x)
{
    const fwd_ctx_t *k = c;
    return fwd_gyro_torque(k->gp, x, k->w, k->dw_g, k->i);
}

static inline double accel_F(const void *c, double x)
{
    const fwd_ctx_t *k = c;
    return fwd_accel_torque(k->ap, x, k->f, k->dw_g, k->i);
}

/* ---- The double/float core as a twin_core_t (test_twin.h): flat gravity, no Earth rotation -- */

static inline int twin_real_init(void *st, sins_model_t model)
{
    sins_config_t cfg;
    test_config_flat(&cfg);
    cfg.model = model;
    return sins_init(st, &cfg);
}

static inline int twin_real_step(void *st, const double x[6], int missing, void *out)
{
    sins_sample_t s = {{0}, {0}, missing};
    for (int j = 0; j < 6; ++j) {
        *(j < 3 ? &s.beta_rad[j] : &s.phi_rad[j - 3]) = (sins_real_t)x[j];
    }
    s.beta_rad[0] = missing ? SINS_R(1e3) : s.beta_rad[0]; /* what was sent: never read */
    return sins_step(st, &s, out);
}

static inline int twin_real_finish(void *st, void *out) { return sins_finish(st, out); }
static inline int twin_real_set_count(void *st, uint64_t n)
{
    return sins_test_set_sample_count(st, n);
}
static inline uint32_t twin_real_missing(const void *st)
{
    return ((const sins_state_t *)st)->counters.samples_missing;
}

static inline twin_core_t twin_real(sins_state_t *a, sins_state_t *b)
{
    const twin_core_t c = {a, b, twin_real_init, twin_real_step, twin_real_finish,
                           twin_real_set_count, twin_real_missing, sizeof(sins_solution_t),
                           offsetof(sins_solution_t, k), offsetof(sins_solution_t, status),
                           SINS_ST_SAMPLE_MISSING};
    return c;
}

#endif /* TEST_UTIL_H */
