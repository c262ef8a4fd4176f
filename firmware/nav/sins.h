/*
 * sins.h - public API of the SINS navigation core.
 *
 * Strapdown inertial navigation from the raw deflection angles of three spring-restrained rate
 * gyros (beta) and three pendulous accelerometers (phi), after Gordin & Kopysov (2010); frames,
 * parameters and errata in docs/conventions.md, derivations in docs/equations.md.
 *
 * The core does no I/O and keeps no globals: all state lives in a caller-owned sins_state_t
 * (sizeof printed by `make bench`), time is the sample index k at the fixed period dt_s.
 *
 * Pipeline and delay: the angle derivatives of the dynamic model are central differences, so the
 * solution for sample k is produced when sample k+1 arrives (a fixed delay of one sample).
 * Every solution carries the index k of the instant it describes. sins_finish() emits the last
 * sample's solution with one-sided differences when a recording ends.
 *
 * Axes are indexed X=0, Y=1, Z=2. Instrument i (1..3 in the paper, index i-1 here) has its input
 * axis i-1, its cross axis i mod 3 and its gimbal (output) axis (i+1) mod 3:
 *   gyro 1 / accelerometer 1: angle about Z, input X, cross Y;
 *   gyro 2 / accelerometer 2: angle about X, input Y, cross Z;
 *   gyro 3 / accelerometer 3: angle about Y, input Z, cross X.
 */
#ifndef SINS_H
#define SINS_H

#include <stdint.h>

#include "sins_earth.h"
#include "sins_math.h"
#include "sins_policy.h"
#include "sins_real.h"
#include "sins_types.h"

/* ---- Models and options ------------------------------------------------------------------- */

#define SINS_G0_MPS2 9.80665

/* ---- Instrument parameters (Table 1 of the paper + docs/conventions.md) --------------------- */

typedef struct {
    sins_real_t Q; /* kg m^2, Q_i = I0 + I_i */
    sins_real_t H; /* kg m^2/s, rotor angular momentum */
    sins_real_t C; /* N m/rad, spring */
    sins_real_t B; /* kg m^2, gimbal moment of inertia */
    sins_real_t b; /* N m s/rad, damping */
} sins_gyro_param_t;

typedef struct {
    sins_real_t m;   /* kg, pendulum mass */
    sins_real_t L;   /* m, pendulum arm */
    sins_real_t ky;  /* N m/rad, spring */
    sins_real_t I;   /* kg m^2, pendulum moment of inertia */
    sins_real_t kd;  /* N m s/rad, damping */
    sins_real_t Qco; /* N m, dry-friction torque */
} sins_accel_param_t;

/* Pickoff and mounting terms of one instrument (docs/calibration.md "The contract"): the
 * sampled angle is y = (1 + scale) x + bias, x the true deflection; the instrument sees
 * R(mis) v_body (Rodrigues) and takes its input, cross and gimbal components as those of body
 * axes i, i+1, i+2 (mod 3). All zero (the default): the ideal instrument, today's output bit
 * for bit. Ranges (sins_init): |scale| < 0.5, |bias| < angle_max_rad, |mis_rad[j]| < 0.1.
 * Cost per step (`make bench`, callgrind, dynamic model): all zero +85 instructions (double)
 * / +65 (float) against the core without them; every instrument misaligned with offsets and
 * scale +930 (double) / +700 (float) / +3100 (fixed point, sins_q.h). */
typedef struct {
    sins_real_t bias_rad;   /* rad, pickoff zero offset */
    sins_real_t scale;      /* 1, relative pickoff scale error */
    sins_real_t mis_rad[3]; /* rad, rotation vector of the instrument axes, body components */
} sins_instr_terms_t;

typedef struct {
    sins_gyro_param_t gyro[3];   /* index = instrument number - 1 */
    sins_accel_param_t accel[3]; /* index = instrument number - 1 */
    sins_instr_terms_t gyro_terms[3];  /* instrument terms, index as gyro[] */
    sins_instr_terms_t accel_terms[3]; /* instrument terms, index as accel[] */
} sins_params_t;

/* What sins_init derives from one instrument's terms for the inversion. */
typedef struct {
    sins_real_t gain;     /* 1 / (1 + scale): x = (y - bias) gain */
    sins_real_t bias_rad;
    int misaligned;       /* 0: R is the identity and the aligned inversion is used */
    sins_m3_t R;          /* v_inst = R v_body, Rodrigues of mis_rad */
} sins_instr_cal_t;

/* Derives cal from terms (Rodrigues, 1/(1 + scale)). Returns 1, or 0 when a term is non-finite
 * or out of its range (|scale| < 0.5, |bias| < angle_max, |mis| < 0.1 rad per component). */
int sins_instr_cal_from_terms(const sins_instr_terms_t *terms, sins_real_t angle_max_rad,
                              sins_instr_cal_t *cal);

/* ---- Configuration ------------------------------------------------------------------------- */

typedef struct {
    sins_params_t params;
    sins_model_t model;
    sins_gravity_t gravity;
    int earth_rotation;             /* 0: launch frame inertial (the paper); 1: Earth-fixed, rotating */
    sins_earth_param_t earth;       /* ellipsoid, gravity field and rate of the Earth */
    sins_real_t dt_s;               /* sample period, 1/4000 .. 1/50 s */
    sins_real_t lat_rad;            /* launch point, geocentric latitude */
    sins_real_t lon_rad;            /* launch point, longitude (east) */
    sins_real_t alt_m;              /* launch point height along the radial */
    sins_real_t azimuth_rad;        /* launch azimuth of XC from north towards east */
    sins_real_t pitch_rad;          /* initial attitude, docs/conventions.md "Attitude" */
    sins_real_t yaw_rad;
    sins_real_t roll_rad;
    sins_real_t vel_launch_mps[3];  /* initial velocity, launch axes */
    uint32_t newton_max_iter;       /* bound of the gyro Newton solve, 1..32 */
    sins_real_t newton_tol_radps;   /* step size that counts as converged */
    sins_real_t acc_det_min;        /* |det| of the accelerometer system below this is singular */
    sins_real_t angle_max_rad;      /* |beta|, |phi| above this (or non-finite) is rejected */
    sins_real_t stick_rate_radps;   /* |phi'| below this counts as stuck when Qco > 0 */
    /* Plausibility limits of the inversion (SINS_ST_IMPLAUSIBLE; defaults from the instruments'
     * ranges by sins_config_limits_from_params(), docs/equations.md "Implausible results"): */
    sins_real_t omega_max_radps;    /* |omega_i| above this is implausible */
    sins_real_t force_max_mps2;     /* |W_i| above this is implausible */
    sins_real_t wdot_max_radps2;    /* Newton step |omega_k - omega_{k-1}| above wdot_max dt_s */
} sins_config_t;

/* ---- Samples and solutions ----------------------------------------------------------------- */

typedef struct {
    sins_real_t beta_rad[3]; /* gyro deflections beta_X, beta_Y, beta_Z */
    sins_real_t phi_rad[3];  /* accelerometer deflections phi_X, phi_Y, phi_Z */
    int missing;             /* non-zero: no sample at this tick (the core extrapolates) */
} sins_sample_t;

typedef struct {
    uint64_t k;                     /* sample index this solution describes, t = t0 + k dt_s
                                     * (64 bits: no wrap in 5.8e6 years at 4 kHz) */
    uint32_t status;                /* SINS_ST_* bits */
    uint32_t newton_iter;           /* Newton iterations used for this sample (0: linear model) */
    sins_real_t omega_body_radps[3];/* recovered body rate, body axes */
    sins_real_t W_body_mps2[3];     /* recovered specific force, body axes */
    sins_real_t pitch_rad, yaw_rad, roll_rad;
    sins_acc_t V_launch_mps[3];     /* velocity, launch axes (value = hi + lo) */
    sins_acc_t R_launch_m[3];       /* position, launch axes (value = hi + lo) */
    sins_real_t lat_rad, lon_rad, h_m; /* geocentric latitude, longitude, altitude along the radius */
    sins_real_t lat_lo_rad, lon_lo_rad, h_lo_m; /* their low parts: value = lat_rad + lat_lo_rad
                                     * (float build, sins_earth_geocentric2; 0 in the double build) */
} sins_solution_t;

/* ---- State (caller-owned; treat as opaque) ------------------------------------------------- */

/* One sample of the angle window [axis] (the rest of the window: sins_policy_t). */
typedef struct {
    sins_real_t beta[3];
    sins_real_t phi[3];
} sins_window_slot_t;

/* The angle windows' ring of samples: window w's slots k-1, k, k+1 are the ring positions
 * win_pos[w] + 0, 1, 2 (mod SINS_WIN_RING), a position before win_floor[w] read as win_floor[w]
 * (a restart of the differences). The windows in use (the current one, the one before this push,
 * the one before the last push) span 5 consecutive positions at most. */
#define SINS_WIN_RING 8u

/* What the inversion read for one sample, before anything is committed (scratch of sins_step,
 * in the state for the MCU's stack budget). */
typedef struct {
    sins_real_t w[3], f[3];
    uint32_t status;
    uint32_t iters;
} sins_inversion_t;

typedef struct {
    sins_config_t cfg;
    sins_real_t h_s;                 /* dt_s */
    sins_policy_t pol;               /* sample counts, window flags, fault policy (sins_policy.h) */
    sins_window_slot_t win_ring[SINS_WIN_RING]; /* the angle windows' samples */
    uint32_t win_pos[3];             /* each window's slot 0 in the ring: the current one, the
                                      * one before this push (NOW), the one before the last push
                                      * (LAST: the linear and static models solve the sample
                                      * pushed one call earlier); sins_win_copy_t picks it. A
                                      * shift is win_pos + 1, a copy of a window two words */
    uint32_t win_floor[3];           /* each window's restart position (positions before it
                                      * read as it) */
    sins_real_t omega_prev[3];       /* omega at k-1, rad/s: also the last good one (held) */
    sins_real_t W_prev[3];           /* W at k-1, m/s^2: also the last good one (held) */
    sins_real_t omega_prev2[3];      /* omega at k-2, rad/s (valid from k = 2) */
    sins_real_t W_prev2[3];          /* W at k-2, m/s^2 */
    sins_acc_t q_body2launch[4];     /* attitude quaternion (w, x, y, z), C = M^T */
    sins_m3_t C_body2launch;         /* DCM of q's hi parts, cached (v_launch = C v_body) */
    sins_acc_t V_launch_mps[3];
    sins_acc_t R_launch_m[3];
    sins_m3_t M_CO;                  /* launch axes in planetocentric axes (columns XC, YC, ZC) */
    sins_real_t P_L_m[3];            /* launch point, planetocentric */
    sins_earth_geo_t geo;            /* P_L, M_CO in hi + lo for the float build's lat/lon/h */
    sins_real_t R_L_launch_m[3];     /* Earth's centre to the launch point, launch axes */
    sins_real_t omega_ie_L_radps[3]; /* Earth rate in launch axes (zero with rotation off) */
    sins_counters_t counters;
    sins_instr_cal_t cal_gyro[3];    /* from cfg.params.gyro_terms (sins_init) */
    sins_instr_cal_t cal_accel[3];   /* from cfg.params.accel_terms */
    int cal_pickoff;                 /* some bias or scale != 0: the window takes x, not y */
    int cal_misaligned;              /* some instrument misaligned: the inversion uses cal_* */
    sins_inversion_t inv;            /* scratch of sins_step and sins_finish */
    sins_acc_t saved_q[4], saved_V[3], saved_R[3]; /* scratch of the commit: the navigation state
                                      * it restores when the update is not finite (the MCU's
                                      * stack budget) */
} sins_state_t;

/* ---- API ----------------------------------------------------------------------------------- */

/* Defaults of docs/conventions.md: dynamic model, triaxial Earth gravity with Earth rotation, 1000 Hz,
 * default launch point, level start at rest. Cost: O(1), no failure. */
void sins_config_default(sins_config_t *cfg);

/* Sets the plausibility limits from cfg's instruments and angle_max_rad (what
 * sins_config_default does for the default ones; call it again after changing them):
 *   omega_max_radps = 1.5 max_i(C_i / H_i) angle_max_rad        (26.6 rad/s by default)
 *   force_max_mps2  = 1.5 max_i(ky_i / (m_i L_i)) angle_max_rad (97.5 m/s^2)
 *   wdot_max_radps2 = omega_max_radps max_i sqrt(C_i / B_i)      (7.12e3 rad/s^2)
 * i.e. 1.5 times the linear reading at the angle limit, and that rate changing at the gyros'
 * highest natural frequency (derivation in docs/equations.md). Cost: O(1). */
void sins_config_limits_from_params(sins_config_t *cfg);

/* The model named "linear", "static" or "dynamic" (the tools' --model). Returns 1 and sets
 * *model, or 0 for any other name (then *model is untouched). */
int sins_model_from_name(const char *name, sins_model_t *model);

/* Checks cfg alone, as sins_init does: SINS_OK, SINS_E_ARG (NULL) or SINS_E_CONFIG. For a caller
 * that validates a configuration without a state (no sins_state_t on its stack). Cost: O(1). */
int sins_config_check(const sins_config_t *cfg);

/* Checks cfg and sets the state to the initial conditions at the first sample.
 * Returns SINS_OK, SINS_E_ARG or SINS_E_CONFIG (state then unusable).
 * Cost: one quaternion from Euler angles and the launch frame (12 trig calls). */
int sins_init(sins_state_t *st, const sins_config_t *cfg);

/* Pushes sample n (n = number of samples pushed before). From the second sample on, writes the
 * solution for sample n-1 to *out and returns 1; the first call returns 0 (priming the
 * differentiator). Returns SINS_E_ARG / SINS_E_STATE on misuse. Never fails on bad data: an
 * out-of-range, non-finite or missing sample is replaced by linear extrapolation and flagged;
 * so is a sample that makes the inversion implausible (SINS_ST_IMPLAUSIBLE); before the first
 * good sample the state is held at the initial one (docs/equations.md).
 * Cost per call (`make bench`, x86-64, gcc -O2): linear 3.1k instructions (double) / 2.6k
 * (float); static and dynamic 4.7k / 3.5k, of which the gyro solve (one Jacobian and its
 * inverse, 2-4 iterations bounded by newton_max_iter) and 12 trig calls; on the Cortex-M4F
 * (float) 1.6k, 2.4k, 2.5k (docs/mcu.md). No loop is unbounded; no recursion; stack use
 * is a few hundred bytes (measured for the MCU build by its issue). */
int sins_step(sins_state_t *st, const sins_sample_t *in, sins_solution_t *out);

/* At the end of a recording: writes the solution for the last pushed sample (one-sided
 * differences, SINS_ST_STARTUP set) and returns 1; returns 0 if fewer than two samples were
 * pushed. Further sins_step calls return SINS_E_STATE. */
int sins_finish(sins_state_t *st, sins_solution_t *out);

/* TEST HOOK, for tests only (never in navigation): continues the stream as if n_in samples had
 * been pushed so far, the last of them being the last one pushed. Only the sample count moves
 * (so the next solution is for sample n_in - 1); the window, the navigation state, the rate
 * history and the counters are kept, so the run goes on exactly as it would have. It lets a test
 * reach the count's large values (2^32 at 1 kHz is 49.7 days) without pushing every sample.
 * Returns SINS_OK; SINS_E_ARG for a NULL st or an n_in below the current count; SINS_E_STATE
 * before sins_init, after sins_finish, before three samples were pushed or while the head of
 * the stream is still lost (no good sample yet). Cost: O(1). */
int sins_test_set_sample_count(sins_state_t *st, uint64_t n_in);

/* The direction cosine matrix M_launch2body of the current attitude (v_body = M v_launch). */
void sins_get_M_launch2body(const sins_state_t *st, sins_m3_t *M);

/* ---- Building blocks, exposed for tests and tools ------------------------------------------ */

/* Angle derivatives at one instant (rad, rad/s, rad/s^2), per axis. */
typedef struct {
    sins_real_t beta[3], beta_d[3], beta_dd[3];
    sins_real_t phi[3], phi_d[3], phi_dd[3];
} sins_angles_t;

/* Solves the gyro balance for omega (rad/s) by Newton's method with the analytic Jacobian at the
 * initial guess and the residual's exact quadratic remainder (the chord method on the exact
 * expansion, sins_inversion.c): iteration 1 is Newton's step from the guess, each further one
 * a chord step, or Newton's again after a chord step that shrank the step by less than 100x.
 * model STATIC ignores beta_d, beta_dd. The gimbal-axis angular acceleration enters as
 * domega = wdot_coef * omega + wdot_const (per axis); pass wdot_coef = 1/dt,
 * wdot_const = -omega_prev/dt for the implicit backward difference, or 0 and the known domega.
 * omega holds the initial guess on entry. Returns the iterations used (the first whose step
 * was within tol (1 + max |omega|)), or -1 if the bound was hit (omega then holds the last
 * iterate) or -2 if the Jacobian at the guess (or at a Newton step's iterate) was singular
 * or non-finite, or an iterate non-finite (so omega is finite whenever the return value is
 * not -2). */
int sins_gyro_solve(const sins_params_t *p, sins_model_t model, const sins_angles_t *a,
                    sins_real_t wdot_coef, const sins_real_t wdot_const[3],
                    uint32_t max_iter, sins_real_t tol, sins_real_t omega[3]);

/* As sins_gyro_solve, with the misaligned axes of cal[3] (NULL: aligned, sins_gyro_solve). */
int sins_gyro_solve_cal(const sins_params_t *p, const sins_instr_cal_t *cal, sins_model_t model,
                        const sins_angles_t *a, sins_real_t wdot_coef,
                        const sins_real_t wdot_const[3], uint32_t max_iter, sins_real_t tol,
                        sins_real_t omega[3]);

/* Solves the accelerometer balance (eq. (2), or (4) for STATIC) for W (m/s^2), a 3x3 linear
 * system by Cramer's rule. domega is the body angular acceleration (rad/s^2). Returns 0, or -1
 * when |det| < det_min (W untouched). *stuck is set when an instrument with friction is stuck. */
int sins_accel_solve(const sins_params_t *p, sins_model_t model, const sins_angles_t *a,
                     const sins_real_t domega[3], sins_real_t det_min, sins_real_t stick_rate,
                     sins_real_t W[3], int *stuck);

/* As sins_accel_solve, with the misaligned axes of cal[3] (NULL: aligned). */
int sins_accel_solve_cal(const sins_params_t *p, const sins_instr_cal_t *cal, sins_model_t model,
                         const sins_angles_t *a, const sins_real_t domega[3],
                         sins_real_t det_min, sins_real_t stick_rate, sins_real_t W[3],
                         int *stuck);

/* Euler angles of docs/conventions.md from M_launch2body, and M from them (eq. (8), erratum 3). */
void sins_euler_from_M(const sins_m3_t *M, sins_real_t *pitch, sins_real_t *yaw,
                       sins_real_t *roll);
void sins_M_from_euler(sins_real_t pitch, sins_real_t yaw, sins_real_t roll, sins_m3_t *M);

/* lat/lon/h of the solution (eq. 16, 20-21) at the state's launch-frame position: in the float
 * build as hi + lo from the launch point (sins_earth_geocentric2), else from P0 directly. Used
 * by the step's commit and by sins_align_apply. */
void sins_solution_geodetic(const sins_state_t *st, sins_solution_t *out);

/* Value of a compensated accumulator as the widest real of this build. */
static inline sins_real_t sins_acc_value(const sins_acc_t *a) { return a->hi + a->lo; }

#endif /* SINS_H */
