/*
 * sins_align.h - self-alignment at rest (issue 14): levelling from the plumb line of the triaxial
 * Earth and gyrocompassing from the horizontal Earth rate, over T seconds of raw angles at the
 * launch point and azimuth of a sins_config_t. The method, its thresholds and formulas are the
 * contract of docs/alignment.md ("C implementation contract"); sim/align.py is the reference.
 *
 * Streaming, bounded memory, no heap: sins_align_push() takes one raw sample per tick (O(K) work,
 * K = 20 ms of samples for the smoothed derivative terms), sins_align_finish() makes the three
 * Earth-rate passes on moment sums (the closed form exp(-[w x] t) applied to sums of t^m W0,
 * m <= 5; the 6th-order term is < 1e-10 relative at 300 s). Used by the double and float builds;
 * the fixed-point build's tools run it in double at their boundary (docs/alignment.md).
 */
#ifndef SINS_ALIGN_H
#define SINS_ALIGN_H

#include <stdint.h>

#include "sins.h"
#include "sins_align_codes.h" /* status and refusal codes, shared with sins_q_align.h */

#define SINS_ALIGN_MAX_S 300          /* longest window, s (blocks of 1 s are stored) */
#define SINS_ALIGN_MIN_SAMPLES 200u
#define SINS_ALIGN_MAX_BLOCKS (SINS_ALIGN_MAX_S + 1) /* 1 s blocks of the acceleration test */
/* Blocks of the rotation test (mean and largest turn in it): 1 s up to a 64 s window, beyond it
 * the block length doubles until the window has at most 64 (2 s to 128 s, 4 s to 256 s, 8 s to
 * 300 s; docs/alignment.md "Motion tests"). 512 B instead of 2.4 kB for 301 blocks of 1 s. */
#define SINS_ALIGN_ROT_BLOCKS 64u
#define SINS_ALIGN_RING 96            /* raw-angle history: >= 20 ms at 4 kHz (80 samples) */
#define SINS_ALIGN_MOM 6              /* moments t^0 .. t^5 */


typedef struct {
    sins_align_status_t status;
    sins_align_reason_t reason;
    double value, limit;         /* the failed test's value and limit (refused), SI units */
    double window_s;
    sins_m3_t M_end;             /* launch -> body at the window end (ok only) */
    double pitch_rad, yaw_rad, roll_rad;  /* docs/conventions.md angles of M_end (ok only) */
    double heading_rad;          /* body X about the local vertical, from XC towards ZC (ok) */
    double level_pitch_rad, level_roll_rad;   /* not refused */
    double sigma_level_rad;      /* 1-sigma per level axis */
    double sigma_azimuth_rad;    /* 1-sigma of the heading (negative: external heading) */
    int external_heading;
    int still;                   /* level from the whole window (1) or its last 2 s (0) */
} sins_align_result_t;

/* Scratch of sins_align_finish: what its phases share (each phase its own stack frame, this in
 * the state: the finish runs inside the node's step, whose stack budget is 1 KiB). */
typedef struct {
    sins_real_t dt, T, nr, ner, tau_mean, base, g_plumb, w_h;
    sins_real_t up_L[3];
    sins_real_t var_lev_still, var_lev_sway, max_kf_sa, sum_kf_sa2, sigma_rate;
    sins_real_t wT[3], f0[3], w_perp[3], mean[3], w_e[3], up_b0[3];
} sins_align_fin_t;

typedef struct {
    sins_params_t p;
    sins_real_t dt_s;
    sins_real_t f_L[3], w_L[3];          /* plumb-line specific force, Earth rate, launch axes */
    int have_heading;
    sins_real_t heading_rad;
    uint32_t n;                          /* window samples (both ends included) */
    uint32_t n_e, nb, n_lev, ks;         /* end segment, 1 s block, level tail, smoothing */
    uint32_t j;                          /* raw samples pushed */
    uint32_t i;                          /* samples processed (delay ks - ks/2) */
    int bad;                             /* a missing or non-finite sample */
    int heading_bad;                     /* a non-finite external heading */
    sins_real_t ring[SINS_ALIGN_RING][6];/* raw beta X..Z, phi X..Z */
    sins_real_t sm[3][6];                /* smoothed angles at i-1, i, i+1 */
    sins_angles_t angles;                /* scratch of the inversion (not on the stack) */
    sins_real_t prev1[6], prev2[6];      /* raw at j-1, j-2 (scatter) */
    sins_acc_t s_d1sq[6], s_d2[6], s_d2sq[6];
    sins_real_t omega[3], omega_prev[3]; /* Newton guess / trapezoid */
    sins_real_t q[4];                    /* C_b0_b(t_i) (body at t_i -> body at t_0, inertial) */
    sins_real_t W0_ref[3], Wb_ref[3];    /* first sample's W0 and body W: sums are of offsets */
    sins_real_t P_all[SINS_ALIGN_MOM], P_first[SINS_ALIGN_MOM], P_last[SINS_ALIGN_MOM];
    sins_acc_t D_all[SINS_ALIGN_MOM][3], D_first[SINS_ALIGN_MOM][3], D_last[SINS_ALIGN_MOM][3];
    sins_real_t P_lev[3];
    sins_acc_t D_lev[3][3];              /* sum over the last n_lev of s^m (W0 - W0_ref), s = T - t */
    sins_acc_t Wb_sum[3];                /* sum of W - Wb_ref (body axes) */
    sins_acc_t a_sum[3], a_usum[3];      /* rotation vector of C_b0_b: sum, sum u a */
    /* 1 s blocks */
    uint32_t blk_n, nblk;
    sins_real_t cur_W0[3], cur_Wb[3];
    /* rotation blocks of nb_r samples (nb doubled, see SINS_ALIGN_ROT_BLOCKS) */
    uint32_t nb_r, nblk_r, blk_n_r;
    sins_real_t cur_a[3], cur_a0[3], cur_dev;
    /* per block, 16 bits (the MCU's RAM budget; saturation only beyond the refusal limits) */
    int16_t blk_W0[SINS_ALIGN_MAX_BLOCKS][3];   /* block means of W0 - W0_ref, 1e-5 m/s^2 */
    int16_t blk_a[SINS_ALIGN_ROT_BLOCKS][3];    /* rotation block means of a, 2e-6 rad */
    int16_t blk_dev[SINS_ALIGN_ROT_BLOCKS];     /* max |a - a(block start)| in it, 2e-6 rad */
    sins_real_t Wb_blk0[3];
    sins_acc_t Wb_blk_sum[3], Wb_blk_sq;            /* sums of (block mean - first block mean) */
    sins_align_fin_t fin;                /* scratch of the finish */
} sins_align_t;

/* Starts an alignment over window_s seconds (samples with t <= t_0 + window_s) at cfg's launch
 * point and azimuth, with cfg's instruments and rate; heading_rad (if have_heading) is an
 * external heading of body X (docs/alignment.md "heading_deg"): then it only levels.
 * Returns SINS_OK, SINS_E_ARG or SINS_E_CONFIG (window outside 0.2 s .. SINS_ALIGN_MAX_S, or
 * shorter than 200 samples). Cost: O(1) plus the clear of the state. */
int sins_align_init(sins_align_t *al, const sins_config_t *cfg, double window_s, int have_heading,
                    double heading_rad);

/* Pushes the next raw sample. Returns 1 when it was the window's last (call sins_align_finish),
 * 0 before, SINS_E_STATE after. Cost: O(ks) (20 ms of samples). */
int sins_align_push(sins_align_t *al, const sins_sample_t *in);

/* The window's samples in this alignment. */
uint32_t sins_align_window_samples(const sins_align_t *al);

/* Ends the alignment: the result (never fails; a refusal is a status with a reason).
 * Cost: O(ks + blocks). */
void sins_align_finish(sins_align_t *al, sins_align_result_t *res);

/* Starts navigation from an ok result at the solution *out of the window's last sample: the
 * attitude becomes M_end, velocity and position zero (at rest at the launch point); *out is
 * rewritten to carry them. Returns SINS_OK or SINS_E_ARG (NULL, or not an ok result). */
int sins_align_apply(sins_state_t *st, const sins_align_result_t *res, sins_solution_t *out);

/* Name of a reason ("ok", "bad_input", "acceleration", "rotation", "rate", "geometry"). */
const char *sins_align_reason_name(sins_align_reason_t r);

/* Quaternion q_body2launch (w, x, y, z) of a launch-to-body DCM M (C = M^T); Shepperd's method. */
void sins_align_quat_from_M(const sins_m3_t *M, double q[4]);

#endif /* SINS_ALIGN_H */
