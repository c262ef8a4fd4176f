/*
 * sins_q_align.h - self-alignment at rest (issue 14) in the fixed-point build: the contract of
 * sins_align.h (docs/alignment.md "C implementation contract") in integers only. Levelling from
 * the plumb line of the triaxial Earth, gyrocompassing from the horizontal Earth rate, the sway
 * followed with the gyros, uncertainties from scatter and quantum, stationarity refusals with a
 * reason, an external heading. No float, no libm, no heap, every loop bounded.
 *
 * Per sample (sins_q_align_push) the raw angles go through the same inversion as sins_align.c:
 * the dynamic model with the C beta / ky phi terms on the raw angles and the derivative terms
 * of angles smoothed over 20 ms, solved with sins_qmath's q_solve3; the attitude C_b0_b is a
 * Q62 quaternion; the sums are int64 in the formats below. sins_q_align_finish makes the three
 * Earth-rate passes on the moment sums with 64x64-bit products (q_mul6464, q_muldiv).
 * docs/fixed-point.md lists the formats and what they cost in accuracy.
 */
#ifndef SINS_Q_ALIGN_H
#define SINS_Q_ALIGN_H

#include <stdint.h>

#include "sins_align_codes.h" /* status and refusal codes, shared with sins_align.h */
#include "sins_q.h"

/* Limits as sins_align.h's. */
#define SINS_QA_MAX_S 300
#define SINS_QA_MIN_SAMPLES 200u
#define SINS_QA_MAX_BLOCKS (SINS_QA_MAX_S + 1)
#define SINS_QA_ROT_BLOCKS 64u /* rotation-test blocks: as SINS_ALIGN_ROT_BLOCKS (sins_align.h) */
#define SINS_QA_RING 96
#define SINS_QA_MOM 6

/* ---- Formats: value = integer * 2^-FRAC -------------------------------------------------- */
#define SINS_QA_WIN_FRAC 16      /* window, s, int32: 300 s is 1.97e7 (1.5e-5 s) */
#define SINS_QA_RATE_FRAC 30     /* omega_ib, rad/s, int32: +-2, 9.3e-10 (beyond: refused) */
#define SINS_QA_FORCE_FRAC 26    /* W, W0 (m/s^2), int32: +-32, 1.5e-8 */
#define SINS_QA_INC_FRAC 38      /* rotation increment per step, rad, int32: +-7.8e-3, 3.6e-12 */
#define SINS_QA_QUAT_FRAC 62     /* C_b0_b, quaternion (w, x, y, z), int64 */
#define SINS_QA_U_FRAC 30        /* u = t/T and its powers, int32 */
#define SINS_QA_S_FRAC 28        /* s = T - t in the level tail, s, and s^2, int32 */
#define SINS_QA_SUM_FRAC 36      /* sums of W0 - W0_ref (m/s^2 x samples), sins_qacc_t */
#define SINS_QA_ROTV_FRAC 30     /* rotation vector of C_b0_b, rad, int32: +-2 */
#define SINS_QA_USUM_FRAC 40     /* sum of u times the rotation vector, int64 */
#define SINS_QA_DSQ_FRAC 56      /* sums of squared angle differences, rad^2, uint64 (saturating) */
#define SINS_QA_BLK_W_FRAC 17    /* 1 s block means of W0 - W0_ref, int16: +-0.25 m/s^2 */
#define SINS_QA_BLK_A_FRAC 19    /* block means of the rotation vector, int16: +-0.0625 rad */
#define SINS_QA_HZ_FRAC 32       /* 1/dt, int64 */
#define SINS_QA_HZ2_FRAC 16      /* 1/dt^2, int64 */
/* results */
#define SINS_QA_UNIT_FRAC 30     /* M_end, int32 (SINS_Q_UNIT_FRAC) */
#define SINS_QA_SIGMA_LEVEL_FRAC 45 /* rad, int64: 2.8e-14 */
#define SINS_QA_SIGMA_AZ_FRAC 40 /* rad, int64: 9.1e-13 */
#define SINS_QA_VALUE_FRAC 40    /* refusal value and limit, SI units, int64 */

typedef struct {
    sins_align_status_t status;
    sins_align_reason_t reason;
    int64_t value, limit;          /* failed test's value and limit, SINS_QA_VALUE_FRAC (SI) */
    int64_t window_s;              /* SINS_Q_DT_FRAC */
    int32_t M_end[3][3];           /* launch -> body at the window end, Q30 (ok only) */
    int32_t q_body2launch[4];      /* (w, x, y, z) of M_end^T, Q30, w >= 0 (ok only) */
    int32_t pitch_rad, yaw_rad, roll_rad; /* SINS_Q_ANGLE_FRAC, conventions angles (ok) */
    int32_t heading_rad;           /* SINS_Q_ANGLE_FRAC, about the local vertical (ok) */
    int32_t level_pitch_rad, level_roll_rad; /* SINS_Q_ANGLE_FRAC (not refused) */
    int64_t sigma_level_rad;       /* SINS_QA_SIGMA_LEVEL_FRAC, 1-sigma per level axis */
    int64_t sigma_azimuth_rad;     /* SINS_QA_SIGMA_AZ_FRAC, 1-sigma; -1: external heading */
    int external_heading;
    int still;
} sins_q_align_result_t;

typedef struct {
    /* configuration */
    sins_q_gyro_t gyro[3];
    sins_q_accel_t accel[3];
    int32_t dt_s;                        /* SINS_Q_DT_FRAC */
    int64_t inv_h, inv_h2;               /* 1/dt (SINS_QA_HZ_FRAC), 1/dt^2 (SINS_QA_HZ2_FRAC) */
    int32_t acc_det_min, stick_rate;     /* SINS_Q_UNIT_FRAC, SINS_Q_ANGLE_D_FRAC */
    int64_t f_L[3];                      /* plumb-line specific force, launch axes, Q40 */
    int64_t w_L[3];                      /* Earth rate, launch axes, rad/s, Q56 */
    int have_heading, heading_bad;
    int32_t heading_rad;                 /* SINS_Q_ANGLE_FRAC */
    uint32_t n, n_e, nb, n_lev, ks, nblk;
    uint32_t j, i;                       /* pushed, processed */
    int bad, sat;                        /* bad input; a value beyond its format (motion) */
    /* raw angles and their smoothing */
    int32_t ring[SINS_QA_RING][6];       /* SINS_Q_ANGLE_FRAC: beta X..Z, phi X..Z */
    int64_t sm[3][6];                    /* sums of ks raw angles at i-1, i, i+1, Q28 */
    int32_t prev1[6], prev2[6];
    uint64_t s_d1sq[6], s_d2sq[6];       /* SINS_QA_DSQ_FRAC */
    int64_t s_d2[6];                     /* SINS_Q_ANGLE_FRAC */
    /* inversion and attitude */
    int32_t omega[3], omega_prev[3];     /* SINS_QA_RATE_FRAC */
    int64_t q[4];                        /* SINS_QA_QUAT_FRAC */
    int32_t W0_ref[3], Wb_ref[3];        /* SINS_QA_FORCE_FRAC */
    int64_t P_all[SINS_QA_MOM], P_first[SINS_QA_MOM], P_last[SINS_QA_MOM]; /* SINS_QA_U_FRAC */
    sins_qacc_t D_all[SINS_QA_MOM][3], D_first[SINS_QA_MOM][3], D_last[SINS_QA_MOM][3];
    int64_t P_lev[3];                    /* sums of s^m, SINS_QA_S_FRAC */
    sins_qacc_t D_lev[3][3];             /* SINS_QA_SUM_FRAC (m/s^2 s^m samples) */
    int64_t Wb_sum[3];                   /* SINS_QA_FORCE_FRAC */
    int64_t a_sum[3];                    /* SINS_QA_ROTV_FRAC */
    int64_t a_usum[3];                   /* SINS_QA_USUM_FRAC */
    /* 1 s blocks */
    uint32_t blk_n;
    int64_t cur_W0[3], cur_Wb[3];        /* sums: FORCE formats */
    /* rotation blocks of nb_r samples (nb doubled: SINS_QA_ROT_BLOCKS) */
    uint32_t nb_r, nblk_r, blk_n_r;
    int64_t cur_a[3];                    /* sum, SINS_QA_ROTV_FRAC */
    int32_t cur_a0[3];
    uint64_t cur_dev;                    /* SINS_QA_ROTV_FRAC */
    int16_t blk_W0[SINS_QA_MAX_BLOCKS][3];
    int16_t blk_a[SINS_QA_ROT_BLOCKS][3];
    int16_t blk_dev[SINS_QA_ROT_BLOCKS];
    int64_t Wb_blk0[3];                  /* SINS_QA_FORCE_FRAC */
    int64_t Wb_blk_sum[3];               /* SINS_QA_FORCE_FRAC */
    uint64_t Wb_blk_sq;                  /* 2 SINS_QA_FORCE_FRAC, saturating */
} sins_q_align_t;

/* As sins_align_init: window_s in SINS_QA_WIN_FRAC, heading_rad in SINS_Q_ANGLE_FRAC (used if
 * have_heading). cfg is checked by sins_q_init's rules where the alignment uses it (dt, Earth
 * rotation on). Returns SINS_OK, SINS_E_ARG or SINS_E_CONFIG. */
int sins_q_align_init(sins_q_align_t *al, const sins_q_config_t *cfg, int32_t window_s,
                      int have_heading, int32_t heading_rad);

/* As sins_align_push: 1 for the window's last sample, 0 before, SINS_E_STATE after. */
int sins_q_align_push(sins_q_align_t *al, const sins_q_sample_t *in);

uint32_t sins_q_align_window_samples(const sins_q_align_t *al);

/* As sins_align_finish (never fails; a refusal is a status with a reason). A rate beyond
 * +-2 rad/s or a force beyond +-32 m/s^2 in the window refuses as rotation or acceleration;
 * an intermediate of the end computation beyond its format (a scatter far beyond any
 * instrument's, sigma_rate > 2.8e-3 rad/s or sigma_level > 8.6e-5 rad) as bad_input.
 * Cost: O(ks + blocks) plus some hundreds of 64x64-bit products and 128/64 divisions. */
void sins_q_align_finish(sins_q_align_t *al, sins_q_align_result_t *res);

/* "ok", "bad_input", "acceleration", "rotation", "rate", "geometry". */
const char *sins_q_align_reason_name(sins_align_reason_t r);

#endif /* SINS_Q_ALIGN_H */
