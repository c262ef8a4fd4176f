/*
 * sins_inversion.c - recovery of body rate and specific force from the instrument angles:
 * the gyro balance of eq. (1)/(3) by Newton's method (one Jacobian, then chord steps on the
 * residual's exact quadratic remainder), the accelerometer balance of eq. (2)/(4)
 * as a 3x3 linear system (errata 1 and 2 of docs/conventions.md: neither eq. (5) nor eq. (6) is used).
 */
#include <stddef.h>

#include "sins.h"
#include "sins_gyro_model_gen.h"

#define AX_IN(i) (i)
#define AX_CR(i) (((i) + 1) % 3)
#define AX_GIMBAL(i) (((i) + 2) % 3)

static sins_real_t dot3(const sins_real_t a[3], const sins_real_t b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

SINS_COLD int sins_instr_cal_from_terms(const sins_instr_terms_t *t, sins_real_t angle_max_rad,
                              sins_instr_cal_t *cal)
{
    const sins_real_t *r = t->mis_rad;
    int ok = SINS_ISFINITE(t->scale) && SINS_FABS(t->scale) < SINS_R(0.5)
          && SINS_ISFINITE(t->bias_rad) && SINS_FABS(t->bias_rad) < angle_max_rad;
    for (int j = 0; j < 3; ++j) {
        ok = ok && SINS_ISFINITE(r[j]) && SINS_FABS(r[j]) < SINS_R(0.1);
    }
    if (!ok) {
        return 0;
    }
    cal->gain = SINS_R(1.0) / (SINS_R(1.0) + t->scale);
    cal->bias_rad = t->bias_rad;
    /* Rodrigues: R = I + sin(th) K + (1 - cos th) K^2, K = [n x], n = r / th (the active
     * rotation by r, scipy's Rotation.from_rotvec(r).as_matrix(), as the plant applies it) */
    const sins_real_t th = SINS_SQRT(dot3(r, r));
    cal->misaligned = th > SINS_R(0.0);
    const sins_real_t sth = cal->misaligned ? SINS_SIN(th) / th : SINS_R(0.0);
    const sins_real_t cth = cal->misaligned ? (SINS_R(1.0) - SINS_COS(th)) / (th * th) : SINS_R(0.0);
    const sins_real_t K[3][3] = {{SINS_R(0.0), -r[2], r[1]},
                                 {r[2], SINS_R(0.0), -r[0]},
                                 {-r[1], r[0], SINS_R(0.0)}};
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            const sins_real_t k2 = K[i][0] * K[0][j] + K[i][1] * K[1][j] + K[i][2] * K[2][j];
            cal->R.m[i][j] = ((i == j) ? SINS_R(1.0) : SINS_R(0.0)) + sth * K[i][j] + cth * k2;
        }
    }
    return 1;
}

int sins_gyro_solve(const sins_params_t *p, sins_model_t model, const sins_angles_t *a,
                    sins_real_t wdot_coef, const sins_real_t wdot_const[3],
                    uint32_t max_iter, sins_real_t tol, sins_real_t omega[3])
{
    return sins_gyro_solve_cal(p, NULL, model, a, wdot_coef, wdot_const, max_iter, tol, omega);
}

/* Row i of the gyro Newton system for a misaligned gyro: eq. (1) on the instrument's own axes,
 * w_in = R_in . omega, w_cr = R_cr . omega, domega_g = R_g . (wdot_coef omega + wdot_const), so
 * dr/domega_j = d_in R_in,j + d_cr R_cr,j + d_wdot wdot_coef R_g,j (docs/equations.md). */
#if defined(__GNUC__)
__attribute__((noinline)) /* one copy, not one per inlined row: the aligned rows stay small */
#endif
static void gyro_row_misaligned(const sins_gyro_param_t *p, const sins_m3_t *R, int i,
                                sins_real_t beta, sins_real_t s, sins_real_t c, sins_real_t c2,
                                sins_real_t bd, sins_real_t bdd, sins_real_t wdot_coef,
                                const sins_real_t wdot_const[3], const sins_real_t omega[3],
                                sins_real_t *r, sins_real_t J[3])
{
    const sins_real_t *Ri = R->m[AX_IN(i)], *Rc = R->m[AX_CR(i)], *Rg = R->m[AX_GIMBAL(i)];
    const sins_real_t wdot = wdot_coef * dot3(Rg, omega) + dot3(Rg, wdot_const);
    sins_real_t d_in, d_cr, d_wdot;
    sins_gyro_residual_jac(p, beta, s, c, c2, bd, bdd, dot3(Ri, omega), dot3(Rc, omega), wdot,
                           r, &d_in, &d_cr, &d_wdot);
    for (int j = 0; j < 3; ++j) {
        J[j] = d_in * Ri[j] + d_cr * Rc[j] + d_wdot * wdot_coef * Rg[j];
    }
}

#if defined(__GNUC__)
#define INV_INLINE __attribute__((always_inline)) inline /* one copy per row: the indices fold */
#else
#define INV_INLINE inline
#endif

/* Row i of the gyro system at the guess omega: the residual r_i, the Jacobian row J_i of eq. (1)
 * and the coefficients k2_i, k11_i of its remainder (sins_gyro_model_gen.h). */
static INV_INLINE void gyro_row(const sins_params_t *p, const sins_instr_cal_t *cal, int dyn,
                                const sins_angles_t *a, int i, sins_real_t wdot_coef,
                                const sins_real_t wdot_const[3], const sins_real_t omega[3],
                                sins_real_t *r, sins_real_t J[3], sins_real_t *k2,
                                sins_real_t *k11)
{
    const int g = AX_GIMBAL(i);
    const sins_real_t beta = a->beta[g];
    sins_real_t s, c;
    SINS_SINCOS(beta, &s, &c);
    const sins_real_t c2 = c * c - s * s;
    const sins_real_t bd = dyn ? a->beta_d[g] : SINS_R(0.0);
    const sins_real_t bdd = dyn ? a->beta_dd[g] : SINS_R(0.0);
    sins_gyro_remainder_coef(&p->gyro[i], s, c, c2, k2, k11);
    if (cal != NULL && cal[i].misaligned) {
        gyro_row_misaligned(&p->gyro[i], &cal[i].R, i, beta, s, c, c2, bd, bdd, wdot_coef,
                            wdot_const, omega, r, J);
        return;
    }
    const sins_real_t wdot = wdot_coef * omega[g] + wdot_const[g];
    sins_real_t d_in, d_cr, d_wdot;
    sins_gyro_residual_jac_k(&p->gyro[i], beta, s, c, bd, bdd, omega[AX_IN(i)],
                             omega[AX_CR(i)], wdot, *k2, *k11, r, &d_in, &d_cr, &d_wdot);
    J[AX_IN(i)] = d_in;
    J[AX_CR(i)] = d_cr;
    J[g] = d_wdot * wdot_coef; /* domega_g depends on omega_g through the differencer */
}

/* The remainder of row i for the step D (eq. (1)'s part of degree 2, sins_gyro_model_gen.h), on
 * a misaligned gyro's own axes d_in = R_in . D, d_cr = R_cr . D (wdot is linear: no part). */
static INV_INLINE sins_real_t gyro_remainder_row(const sins_instr_cal_t *cal, int i,
                                                 sins_real_t k2, sins_real_t k11,
                                                 const sins_real_t D[3])
{
    if (cal != NULL && cal[i].misaligned) {
        const sins_m3_t *R = &cal[i].R;
        return sins_gyro_remainder(k2, k11, dot3(R->m[AX_IN(i)], D), dot3(R->m[AX_CR(i)], D));
    }
    return sins_gyro_remainder(k2, k11, D[AX_IN(i)], D[AX_CR(i)]);
}

/* Newton's method on the exact expansion of the residual about the start omega0 (the residual is
 * of degree 2 in the rates, sins_gyro_model_gen.h): r(omega0 + D) = r0 + J0 D + R(D). So with one
 * residual, one Jacobian J0 and its inverse, the iteration is D <- D1 - J0^-1 R(D), D1 = -J0^-1 r0
 * (the chord method, exact: its fixed point is the root). Iteration 1 is Newton's first step
 * (D1), each further one evaluates R (5 flops per row) and one 3x3 product; the stopping rule is
 * Newton's, |D_it - D_it-1| <= tol (1 + |omega|). The chord contracts by |J0^-1 dR/dD| ~ 2 Q |D| / H
 * per iteration (about 1e-6 for one sample's rate change at 1 kHz): iteration 2 only confirms.
 * A chord step that shrinks the step by less than 100x (a far guess, a large Q/H: from the linear
 * reading at Q/H = 0.01 s the chord alone took 11 iterations where Newton took 5, and diverged
 * at 0.1 s) is followed by Newton's step about the iterate: the residual, Jacobian and inverse
 * again, a new expansion (6 iterations in that case). */
int sins_gyro_solve_cal(const sins_params_t *p, const sins_instr_cal_t *cal, sins_model_t model,
                        const sins_angles_t *a, sins_real_t wdot_coef,
                        const sins_real_t wdot_const[3], uint32_t max_iter, sins_real_t tol,
                        sins_real_t omega[3])
{
    const int dyn = (model == SINS_MODEL_DYNAMIC);
    uint32_t it = 0u;
    while (it < max_iter) { /* a pass: Newton's step about omega, then chord steps (it grows) */
        sins_real_t k2[3], k11[3], r[3];
        sins_real_t Jr[3][3]; /* every element set by the rows: columns in, cr and gimbal */
        gyro_row(p, cal, dyn, a, 0, wdot_coef, wdot_const, omega, &r[0], Jr[0], &k2[0], &k11[0]);
        gyro_row(p, cal, dyn, a, 1, wdot_coef, wdot_const, omega, &r[1], Jr[1], &k2[1], &k11[1]);
        gyro_row(p, cal, dyn, a, 2, wdot_coef, wdot_const, omega, &r[2], Jr[2], &k2[2], &k11[2]);
        const sins_m3_t J = {{{Jr[0][0], Jr[0][1], Jr[0][2]},
                              {Jr[1][0], Jr[1][1], Jr[1][2]},
                              {Jr[2][0], Jr[2][1], Jr[2][2]}}};
        sins_m3_t Ji;
        if (!sins_inv3(&J, SINS_R(1e-30), &Ji)) {
            return -2;
        }
        const sins_real_t w0[3] = {omega[0], omega[1], omega[2]};
        sins_real_t D1[3], D[3], step = SINS_R(0.0);
        sins_m3_mul_v3(D1, &Ji, r);
        for (int j = 0; j < 3; ++j) { /* Newton's step: D = D1, its step D1 - 0 */
            D1[j] = -D1[j];
            D[j] = D1[j];
            step = (SINS_FABS(D1[j]) > step) ? SINS_FABS(D1[j]) : step;
        }
        int slow = 0;
        while (it < max_iter) {
            ++it;
            sins_real_t mag = SINS_R(0.0), z = SINS_R(0.0);
            for (int j = 0; j < 3; ++j) {
                const sins_real_t wj = w0[j] + D[j];
                omega[j] = wj;
                mag = (SINS_FABS(wj) > mag) ? SINS_FABS(wj) : mag;
                z += wj - wj; /* 0 for a finite iterate, NaN otherwise */
            }
            if (!(z == SINS_R(0.0))) {
                return -2;
            }
            if (step <= tol * (SINS_R(1.0) + mag)) {
                return (int)it;
            }
            if (slow) {
                break; /* Newton's step about this iterate */
            }
            /* the chord step from D */
            const sins_real_t q[3] = {gyro_remainder_row(cal, 0, k2[0], k11[0], D),
                                      gyro_remainder_row(cal, 1, k2[1], k11[1], D),
                                      gyro_remainder_row(cal, 2, k2[2], k11[2], D)};
            sins_real_t Jq[3];
            sins_m3_mul_v3(Jq, &Ji, q);
            const sins_real_t prev = step;
            step = SINS_R(0.0);
            for (int j = 0; j < 3; ++j) {
                const sins_real_t dn = D1[j] - Jq[j];
                const sins_real_t dj = SINS_FABS(dn - D[j]);
                D[j] = dn;
                step = (dj > step) ? dj : step;
            }
            slow = !(step <= SINS_R(0.01) * prev); /* under 100x smaller (or NaN) */
        }
    }
    return -1;
}

int sins_accel_solve(const sins_params_t *p, sins_model_t model, const sins_angles_t *a,
                     const sins_real_t domega[3], sins_real_t det_min, sins_real_t stick_rate,
                     sins_real_t W[3], int *stuck)
{
    return sins_accel_solve_cal(p, NULL, model, a, domega, det_min, stick_rate, W, stuck);
}

/* Row i of the accelerometer system A W = rhs, eq. (2) (eq. (4) for STATIC); returns rhs_i. */
static INV_INLINE sins_real_t accel_row(const sins_params_t *p, const sins_instr_cal_t *cal,
                                        int dyn, const sins_angles_t *a, int i,
                                        const sins_real_t domega[3], sins_real_t stick_rate,
                                        sins_real_t A[3], int *stuck, sins_real_t *mL_out)
{
    const sins_accel_param_t *ap = &p->accel[i];
    const int g = AX_GIMBAL(i);
    const sins_real_t phi = a->phi[g];
    const sins_real_t mL = ap->m * ap->L;
    *mL_out = mL;
    /* eq. (2): -mL (W_in cos phi + W_cr sin phi) = I phi'' + kd phi' + ky phi + I domega_g
     *          + Qco sign(phi'); eq. (4) keeps ky phi + I domega_g only. */
    sins_real_t sphi, cphi;
    SINS_SINCOS(phi, &sphi, &cphi);
    sins_real_t dw_g = domega[g];
    if (cal != NULL && cal[i].misaligned) {
        /* the instrument's own axes: W_in = R_in . W, W_cr = R_cr . W, domega_g = R_g . domega */
        const sins_m3_t *R = &cal[i].R;
        for (int j = 0; j < 3; ++j) {
            A[j] = mL * (cphi * R->m[AX_IN(i)][j] + sphi * R->m[AX_CR(i)][j]);
        }
        dw_g = dot3(R->m[g], domega);
    } else {
        A[AX_IN(i)] = mL * cphi;
        A[AX_CR(i)] = mL * sphi;
        A[g] = SINS_R(0.0); /* the gimbal axis does not move the pendulum */
    }
    sins_real_t torque = ap->ky * phi + ap->I * dw_g;
    if (dyn) {
        const sins_real_t phi_d = a->phi_d[g];
        torque += ap->I * a->phi_dd[g] + ap->kd * phi_d;
        if (ap->Qco > SINS_R(0.0)) {
            if (phi_d > stick_rate) {
                torque += ap->Qco;
            } else if (phi_d < -stick_rate) {
                torque -= ap->Qco;
            } else {
                *stuck = 1; /* static friction anywhere in [-Qco, Qco]: take its midpoint 0 */
            }
        }
    }
    return -torque;
}

/* Cramer's rule on the aligned accelerometers' pattern (sins_solve3 with the gimbal column's
 * zeros folded): rows (a00 a01 0), (0 a11 a12), (a20 0 a22), det = a00 a11 a22 + a01 a12 a20,
 * the adjugate's nine entries single products. */
static INV_INLINE sins_real_t accel_solve_aligned(const sins_m3_t *A, const sins_real_t b[3],
                                                  sins_real_t det_min, sins_real_t x[3])
{
    const sins_real_t a00 = A->m[0][0], a01 = A->m[0][1], a11 = A->m[1][1];
    const sins_real_t a12 = A->m[1][2], a20 = A->m[2][0], a22 = A->m[2][2];
    const sins_real_t c00 = a11 * a22, c20 = a01 * a12;
    const sins_real_t det = a00 * c00 + a20 * c20;
    if (!(SINS_FABS(det) > det_min)) { /* also catches a NaN determinant */
        return det;
    }
    x[0] = (c00 * b[0] - (a01 * a22) * b[1] + c20 * b[2]) / det;
    x[1] = ((a12 * a20) * b[0] + (a00 * a22) * b[1] - (a00 * a12) * b[2]) / det;
    x[2] = ((a01 * a20) * b[1] - (a11 * a20) * b[0] + (a00 * a11) * b[2]) / det;
    return det;
}

int sins_accel_solve_cal(const sins_params_t *p, const sins_instr_cal_t *cal, sins_model_t model,
                         const sins_angles_t *a, const sins_real_t domega[3],
                         sins_real_t det_min, sins_real_t stick_rate, sins_real_t W[3],
                         int *stuck)
{
    const int dyn = (model == SINS_MODEL_DYNAMIC);
    sins_real_t Ar[3][3]; /* every element set by the rows */
    *stuck = 0;
    sins_real_t mL[3];
    const sins_real_t rhs[3] = {
        accel_row(p, cal, dyn, a, 0, domega, stick_rate, Ar[0], stuck, &mL[0]),
        accel_row(p, cal, dyn, a, 1, domega, stick_rate, Ar[1], stuck, &mL[1]),
        accel_row(p, cal, dyn, a, 2, domega, stick_rate, Ar[2], stuck, &mL[2])};
    const sins_m3_t A = {{{Ar[0][0], Ar[0][1], Ar[0][2]},
                          {Ar[1][0], Ar[1][1], Ar[1][2]},
                          {Ar[2][0], Ar[2][1], Ar[2][2]}}};
    /* det(A) / prod(mL) = cos phiX cos phiY cos phiZ + sin phiX sin phiY sin phiZ (erratum 2) */
    const sins_real_t scale = mL[0] * mL[1] * mL[2];
    const int aligned = cal == NULL || !(cal[0].misaligned || cal[1].misaligned || cal[2].misaligned);
    const sins_real_t det = aligned ? accel_solve_aligned(&A, rhs, det_min * scale, W)
                                    : sins_solve3(&A, rhs, det_min * scale, W);
    return (SINS_FABS(det) > det_min * scale) ? 0 : -1;
}
