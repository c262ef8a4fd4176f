/*
 * sins_q.h - the fixed-point twin of the navigation core (sins.h), for MCUs without an FPU.
 *
 * Integer arithmetic only: every quantity is an integer times 2^-FRAC with one SINS_Q_*_FRAC per
 * quantity below (units in the name), products widened to 64 bits and rounded to nearest (ties
 * away from zero, so no bias), saturation where a quantity can overflow (flagged
 * SINS_ST_SATURATED), polynomial sine/cosine and CORDIC atan2 / bitwise square root with the
 * error bounds of sins_qmath.h. Velocity and position are accumulators that carry the remainder
 * of every increment (sins_qacc_t): the sum of the increments is kept exactly, no drift from
 * truncation. docs/fixed-point.md gives each format's range and resolution and why.
 *
 * Same pipeline, models, fault handling, status bits and counters as the float core (sins.h,
 * whose SINS_MODEL_*, SINS_GRAVITY_*, SINS_ST_* and SINS_E_* it uses): the solution for sample k
 * comes with sample k+1; a missing or out-of-range sample is extrapolated and flagged, and so
 * is one that makes the inversion implausible (SINS_ST_IMPLAUSIBLE, the same limits and policy).
 * No heap, no globals, no recursion, every loop bounded.
 */
#ifndef SINS_Q_H
#define SINS_Q_H

#include <stdint.h>

#include "sins_policy.h" /* the window and fault policy, shared with sins.h */
#include "sins_types.h" /* models, status bits, counters and error codes, shared with sins.h */

/* ---- Formats: value = integer * 2^-FRAC -------------------------------------------------- */
#define SINS_Q_ANGLE_FRAC 28   /* rad, int32: +-8 rad, 3.7e-9 rad (beta, phi, Euler, lat, lon) */
#define SINS_Q_ANGLE_D_FRAC 20 /* rad/s, int32: +-2048, 9.5e-7 (beta', phi') */
#define SINS_Q_ANGLE_DD_FRAC 12 /* rad/s^2, int32: +-5.2e5, 2.4e-4 (beta'', phi'') */
#define SINS_Q_RATE_FRAC 26    /* rad/s, int32: +-32, 1.5e-8 (omega; the gyro's own limit is 18) */
#define SINS_Q_WDOT_FRAC 16    /* rad/s^2, int32: +-32768, 1.5e-5 (domega) */
#define SINS_Q_FORCE_FRAC 24   /* m/s^2, int32: +-128, 6.0e-8 (W; the pendulum's limit is 65) */
#define SINS_Q_GRAV_FRAC 24    /* m/s^2, int32: +-128, 6.0e-8 (gravity, Coriolis) */
#define SINS_Q_UNIT_FRAC 30    /* 1, int32: +-2, 9.3e-10 (sin, cos, quaternion, DCM) */
#define SINS_Q_ROT_FRAC 30     /* rad per step, int32: +-2 (rotation increment omega h) */
#define SINS_Q_DV_FRAC 40      /* m/s per step, int64 (velocity increment) */
#define SINS_Q_VEL_FRAC 32     /* m/s, int64 + carried remainder: +-2.1e9, 2.3e-10 */
#define SINS_Q_POS_FRAC 32     /* m, int64 + carried remainder: +-2.1e9, 2.3e-10 */
#define SINS_Q_PC_FRAC 7       /* m, int32: +-1.67e7, 7.8e-3 (planetocentric position) */
#define SINS_Q_DT_FRAC 36      /* s, int32: 1/50 s is 1.37e9; relative error 3.8e-9 at 1 kHz */
#define SINS_Q_EARTH_RATE_FRAC 40 /* rad/s, int32: +-1.9e-3 (Earth rate) */
/* Coefficients of the balances divided by H (gyro) or m L (accelerometer), per instrument: */
#define SINS_Q_KB_FRAC 40   /* B/H, s: <= 1.9e-3 (1.6e-4 by default) */
#define SINS_Q_KC_FRAC 24   /* C/H, 1/s: <= 128 (11.8) */
#define SINS_Q_KQ_FRAC 40   /* Q/H, s: <= 1.9e-3 (1.8e-4) */
#define SINS_Q_KD_FRAC 30   /* b/H, 1: <= 2 (0.053) */
#define SINS_Q_KY_FRAC 22   /* ky/(m L), m/s^2 per rad: <= 512 (43.3) */
#define SINS_Q_KI_FRAC 34   /* I/(m L), m: <= 0.125 (0.0122) */
#define SINS_Q_KK_FRAC 28   /* kd/(m L), m/s: <= 8 (1.03) */
#define SINS_Q_KF_FRAC 24   /* Qco/(m L), m/s^2: <= 128 (0) */
/* Earth, scaled by SINS_Q_EARTH_LEN_M = 2^23 m so that every term is of order one: */
#define SINS_Q_EARTH_LEN_LOG2 23
#define SINS_Q_GM_FRAC 30   /* GM / L^2 (m/s^2: the attraction at r = L), int64: 5.67 */
#define SINS_Q_DJ_FRAC 50   /* (B - A)/(M L^2), (C - A)/(M L^2), int64: 4.8e-6, 6.3e-4 */

/* Rounds x * 2^FRAC to the nearest integer at compile time (constants only: no float code). */
#define SINS_Q_CONST(x, frac) ((int64_t)((x) * (double)(1LL << (frac)) + ((x) >= 0 ? 0.5 : -0.5)))

/* ---- Accumulator: value = v + rem / 2^32, in units of 2^-FRAC ---------------------------- */
typedef struct {
    int64_t v;
    uint32_t rem;
} sins_qacc_t;

/* ---- Configuration (the twin of sins_config_t) ------------------------------------------- */
typedef struct {
    int32_t kB, kC, kQ, kD; /* SINS_Q_KB/KC/KQ/KD_FRAC */
} sins_q_gyro_t;

typedef struct {
    int32_t kY, kI, kK, kF; /* SINS_Q_KY/KI/KK/KF_FRAC */
} sins_q_accel_t;

/* Instrument terms (sins.h sins_instr_terms_t) in this build's formats: the sampled angle is
 * (1 + scale) x + bias, the instrument sees R(mis) v_body. All zero: the ideal instrument,
 * today's output bit for bit. Ranges (sins_q_init): |scale| < 0.5, |bias| < angle_max_rad,
 * |mis_rad[j]| < 0.1 rad. */
typedef struct {
    int32_t bias_rad;   /* SINS_Q_ANGLE_FRAC */
    int32_t scale;      /* SINS_Q_UNIT_FRAC */
    int32_t mis_rad[3]; /* SINS_Q_ANGLE_FRAC, rotation vector, body components */
} sins_q_terms_t;

/* What sins_q_init derives from the terms (sins.h sins_instr_cal_t). */
typedef struct {
    int32_t bias_rad;   /* SINS_Q_ANGLE_FRAC */
    int32_t gain_m1;    /* 1/(1 + scale) - 1, SINS_Q_UNIT_FRAC: x = d + d gain_m1, d = y - bias */
    int32_t misaligned; /* 0: R is the identity, the aligned inversion is used */
    int32_t R[3][3];    /* SINS_Q_UNIT_FRAC, v_inst = R v_body (Rodrigues, series in |mis|^2) */
} sins_q_cal_t;

typedef struct {
    int32_t a, b, c;        /* ellipsoid semi-axes, m, SINS_Q_PC_FRAC */
    int64_t GM;             /* SINS_Q_GM_FRAC, scaled */
    int64_t dBA, dCA;       /* SINS_Q_DJ_FRAC, scaled */
    int32_t omega_ie;       /* rad/s, SINS_Q_EARTH_RATE_FRAC */
} sins_q_earth_t;

typedef struct {
    sins_q_gyro_t gyro[3];     /* index = instrument number - 1, as sins_params_t */
    sins_q_accel_t accel[3];
    sins_q_terms_t gyro_terms[3];  /* instrument terms, index as gyro[] */
    sins_q_terms_t accel_terms[3]; /* index as accel[] */
    sins_model_t model;
    sins_gravity_t gravity;
    int earth_rotation;        /* 0 or 1 */
    sins_q_earth_t earth;
    int32_t dt_s;              /* SINS_Q_DT_FRAC: 1/4000 .. 1/50 s */
    int32_t lat_rad, lon_rad;  /* SINS_Q_ANGLE_FRAC */
    int32_t alt_m;             /* SINS_Q_PC_FRAC */
    int32_t azimuth_rad, pitch_rad, yaw_rad, roll_rad; /* SINS_Q_ANGLE_FRAC */
    int64_t vel_launch_mps[3]; /* SINS_Q_VEL_FRAC */
    uint32_t newton_max_iter;  /* 1..32 */
    int32_t newton_tol_radps;  /* SINS_Q_RATE_FRAC, >= 1 */
    int32_t acc_det_min;       /* SINS_Q_UNIT_FRAC, 0 < x < 1 */
    int32_t angle_max_rad;     /* SINS_Q_ANGLE_FRAC, 0 < x <= 3.2 rad */
    int32_t stick_rate_radps;  /* SINS_Q_ANGLE_D_FRAC, > 0 */
    /* plausibility limits (SINS_ST_IMPLAUSIBLE), as sins_config_t's; > 0 */
    int32_t omega_max_radps;   /* SINS_Q_RATE_FRAC: a saturated rate (32 rad/s) is beyond it */
    int32_t force_max_mps2;    /* SINS_Q_FORCE_FRAC: a saturated force (128 m/s^2) is beyond it */
    int32_t wdot_max_radps2;   /* SINS_Q_WDOT_FRAC: Newton step |w_k - w_{k-1}| <= wdot_max dt */
} sins_q_config_t;

/* ---- Samples and solutions ---------------------------------------------------------------- */
typedef struct {
    int32_t beta_rad[3]; /* SINS_Q_ANGLE_FRAC */
    int32_t phi_rad[3];
    int missing;
} sins_q_sample_t;

typedef struct {
    uint64_t k;                   /* sample index, 64 bits as sins_solution_t's */
    uint32_t status, newton_iter;
    int32_t omega_body_radps[3];  /* SINS_Q_RATE_FRAC */
    int32_t W_body_mps2[3];       /* SINS_Q_FORCE_FRAC */
    int32_t pitch_rad, yaw_rad, roll_rad; /* SINS_Q_ANGLE_FRAC */
    int64_t V_launch_mps[3];      /* SINS_Q_VEL_FRAC */
    int64_t R_launch_m[3];        /* SINS_Q_POS_FRAC */
    int32_t lat_rad, lon_rad;     /* SINS_Q_ANGLE_FRAC */
    int32_t h_m;                  /* SINS_Q_PC_FRAC */
} sins_q_solution_t;

/* ---- State (caller-owned; treat as opaque) ------------------------------------------------ */
/* The angle window (sins.h sins_window_t), SINS_Q_ANGLE_FRAC, slots k-1, k, k+1. */
typedef struct {
    int32_t beta[3][3], phi[3][3];
} sins_q_window_t;

/* What the inversion read for one sample (sins.h sins_inversion_t). */
typedef struct {
    int32_t w[3], f[3];
    uint32_t status, iters;
    int sat;
} sins_q_inversion_t;

typedef struct {
    sins_q_config_t cfg;
    int32_t inv_h_hz;        /* 1/dt, Q16 */
    int32_t inv_h2;          /* 1/dt^2, Q6 */
    int32_t h12;             /* dt/12, s, SINS_Q_DT_FRAC + 4 */
    int32_t jac_gimbal[3];   /* B/(H dt) per gyro: the Jacobian's gimbal column, Q30 */
    int32_t inv_axis[3];     /* 2^23 m / (a, b, c) in Q30 (7.8e-3 m / axis in SINS_Q_PC_FRAC) */
    int64_t step_max;        /* wdot_max_radps2 dt_s, SINS_Q_RATE_FRAC (int64: 142 rad/s at 50 Hz) */
    sins_policy_t pol;       /* sample counts, window flags, fault policy (sins_policy.h) */
    sins_q_window_t win;     /* angle window */
    int32_t omega_prev[3], omega_prev2[3], omega_good[3]; /* SINS_Q_RATE_FRAC */
    int32_t W_prev[3], W_prev2[3], W_good[3];             /* SINS_Q_FORCE_FRAC */
    sins_qacc_t q_body2launch[4]; /* SINS_Q_UNIT_FRAC, (w, x, y, z), increments carried */
    int32_t C_body2launch[3][3]; /* SINS_Q_UNIT_FRAC, v_launch = C v_body */
    sins_qacc_t V_launch_mps[3]; /* SINS_Q_VEL_FRAC */
    sins_qacc_t R_launch_m[3];   /* SINS_Q_POS_FRAC */
    int32_t M_CO[3][3];          /* SINS_Q_UNIT_FRAC, launch axes in planetocentric axes */
    int32_t P_L_m[3];            /* SINS_Q_PC_FRAC */
    int32_t R_L_launch_m[3];     /* SINS_Q_PC_FRAC */
    int32_t omega_ie_L[3];       /* SINS_Q_EARTH_RATE_FRAC */
    sins_counters_t counters;
    uint32_t saturated;          /* solutions with SINS_ST_SATURATED */
    sins_q_cal_t cal_gyro[3];    /* from cfg.gyro_terms (sins_q_init) */
    sins_q_cal_t cal_accel[3];   /* from cfg.accel_terms */
    int cal_pickoff;             /* some bias or scale != 0: the window takes x, not y */
    int cal_misaligned;          /* some instrument misaligned */
    sins_q_window_t win_last; /* the window before the last push (sins.h) */
    sins_q_window_t win_now;  /* the window before this push (sins.h) */
    sins_q_inversion_t inv;   /* scratch of sins_q_step and sins_q_finish */
} sins_q_state_t;

/* ---- API: as sins.h ----------------------------------------------------------------------- */

/* The defaults of sins_config_default() in this build's formats (compile-time constants). */
void sins_q_config_default(sins_q_config_t *cfg);

/* Checks cfg (SINS_E_CONFIG when a value is out of its range) and sets the initial state.
 * Cost: 12 polynomial sine/cosine, 2 square roots, a few 64-bit divisions. */
int sins_q_init(sins_q_state_t *st, const sins_q_config_t *cfg);

/* Derives cal from terms (sins.h sins_instr_cal_from_terms, integers only). Returns 1, or 0
 * when a term is out of its range. */
int sins_q_cal_from_terms(const sins_q_terms_t *terms, int32_t angle_max_rad, sins_q_cal_t *cal);

/* The launch frame of cfg's launch point: M_CO (launch axes in planetocentric ones, Q30,
 * erratum 8) and P_L_m (the origin, planetocentric, m); *sat set if P_L_m saturates. Used by
 * sins_q_init and the integer alignment (sins_q_align.c). Cost: 3 sincos, 1 isqrt. */
void sins_q_launch_frame(const sins_q_config_t *cfg, int32_t M_CO[3][3], int32_t P_L_m[3],
                         int *sat);

/* As sins_step(). Cost on a Cortex-M3 at -O3 (`make bench-mcu`, flat gravity): 9.6k
 * instructions (linear), 18.6k (static), 18.8k (dynamic, 2-3 Newton iterations); the float
 * core in soft float on the same M3 takes 47.1k / 70.9k / 71.8k. No division in the step but
 * one 64/32 reciprocal per 3x3 solve (and three with Earth gravity). */
int sins_q_step(sins_q_state_t *st, const sins_q_sample_t *in, sins_q_solution_t *out);

/* As sins_finish(). */
int sins_q_finish(sins_q_state_t *st, sins_q_solution_t *out);

/* Alignment (issue 14): starts navigation at the solution *out from the attitude q_body2launch
 * (w, x, y, z, SINS_Q_UNIT_FRAC, unit), velocity and position zero; *out is rewritten to carry
 * them. The attitude comes from the integer alignment (sins_q_align.h) or any other source.
 * Returns SINS_OK or SINS_E_ARG. Cost: one DCM, the Euler angles and the geodetic position. */
int sins_q_align_apply(sins_q_state_t *st, const int32_t q_body2launch[4], sins_q_solution_t *out);

/* TEST HOOK, for tests only: as sins_test_set_sample_count() (sins.h). */
int sins_q_test_set_sample_count(sins_q_state_t *st, uint64_t n_in);

#endif /* SINS_Q_H */
