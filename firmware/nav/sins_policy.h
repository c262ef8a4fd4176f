/*
 * sins_policy.h - what the float core (sins.c) and the fixed-point core (fixed/sins_q.c) share
 * beyond their arithmetic: the sample-window and fault policy, the head-of-stream handling, the
 * mapping of the inversion's result to status bits and counters, and the step/finish sequence.
 *
 * Type-independent: the policy keeps only integers (sample indices, counters, status flags);
 * each core keeps its angle window and does every computation through a const table of
 * functions (sins_core_ops_t) that take the core's state as `core`. No heap, no globals, no
 * recursion; each call of sins_policy_step makes at most two inversions.
 *
 * The policy (docs/equations.md "Bad samples", "Implausible results"): a missing, out-of-range
 * or non-finite sample is extrapolated linearly from the last two slots for SINS_N_EXTRAPOLATE
 * samples, then held, and every solution whose window holds it is flagged; the first good
 * sample after a held gap or a lost head of the stream restarts the window; an implausible
 * inversion rejects the newest sample it read (SINS_ST_IMPLAUSIBLE) and solves again, or holds
 * the last good rate and force.
 */
#ifndef SINS_POLICY_H
#define SINS_POLICY_H

#include <stddef.h>
#include <stdint.h>

#include "sins_types.h"

/* Bad samples extrapolated before the window holds its last angles. */
#define SINS_N_EXTRAPOLATE 2u

/* The core's angle windows (sins_core_ops_t.window_copy). */
typedef enum {
    SINS_WIN_CUR = 0,  /* the window itself, slots k-1, k, k+1 */
    SINS_WIN_NOW = 1,  /* the window before this call's push */
    SINS_WIN_LAST = 2  /* the window before the last call's push */
} sins_win_copy_t;

/* What a push changes in the policy's part of the window (the angles are the core's). */
typedef struct {
    uint32_t win_flags[3];
    uint64_t bad_run, head_lost, restart_at;
    uint32_t samples_missing, input_rejected, implausible;
} sins_window_mark_t;

/* The policy's state, embedded in the core's state (zeroed by its init). */
typedef struct {
    uint64_t n_in;               /* samples pushed so far */
    uint64_t bad_run;            /* consecutive rejected or missing samples */
    uint64_t head_lost;          /* bad samples before the first good one (0: none) */
    uint64_t restart_at;         /* k + 1 of the first solution after a held gap (0: none) */
    uint32_t win_flags[3];       /* per slot: SINS_ST_INPUT_REJECTED, _SAMPLE_MISSING, _SATURATED */
    int ready;                   /* sins_policy_init was called (the core's init passed) */
    int finished;                /* the finish call was made */
    sins_model_t model;          /* the dynamic model reads slot 2 (the newest sample), the others
                                  * slot 1 */
    /* The marks of SINS_WIN_NOW's angles (marks[mark_now]) and of SINS_WIN_LAST's (marks[
     * mark_last]: the linear and static models solve the sample pushed one call earlier): the
     * window before this push becomes the last one by its index, not a copy. */
    sins_window_mark_t marks[2];
    uint8_t mark_now, mark_last;
} sins_policy_t;

/* The arithmetic of a core. `in` is the core's sample type, `r` its inversion result, `out`
 * its solution. */
typedef struct {
    /* 0 (take it), SINS_ST_SAMPLE_MISSING, or SINS_ST_INPUT_REJECTED (an angle out of range or
     * non-finite). */
    uint32_t (*sample_check)(const void *core, const void *in);
    /* Slots 0, 1 <- 1, 2 (the angles). */
    void (*window_shift)(void *core);
    /* Slot 2 <- the sample, the pickoff inverted; returns status bits of the slot (0, or
     * SINS_ST_SATURATED). */
    uint32_t (*window_take)(void *core, const void *in);
    /* Slots 0, 1 <- slot 2: the differences restart at this sample. */
    void (*window_restart)(void *core);
    /* Slot 2 <- slot 1 + slope (slot 1 - slot 0); slot 1 read as zero without have1; returns
     * status bits of the slot (0, or SINS_ST_SATURATED). */
    uint32_t (*window_extrapolate)(void *core, int have1, int slope);
    /* Angle window `to` <- angle window `from`. */
    void (*window_copy)(void *core, sins_win_copy_t to, sins_win_copy_t from);
    /* Rate and force of the window's slot `at` (1: central, 2: the end) into r; fresh: as at
     * k = 0 (no previous rate); returns the inversion's status bits. State untouched. */
    uint32_t (*invert)(const void *core, int at, int have3, int fresh, void *r);
    /* Every rate, force and Newton step of r within the plausibility limits. */
    int (*plausible)(const void *core, const void *r, int fresh);
    /* r <- the last good rate and force. */
    void (*hold)(const void *core, void *r);
    /* Navigation update (unless first), rate history and the solution `out` of sample k with
     * `status`, counted in solutions_out; head: the history starts here. Returns the status
     * bits it added (SINS_ST_NONFINITE, SINS_ST_SATURATED). */
    uint32_t (*commit)(void *core, uint64_t k, int head, int first, uint32_t status,
                       const void *r, void *out);
    /* Where the core's state holds the policy's state, the counters and the scratch inversion
     * result (offsetof). */
    size_t pol_offset, counters_offset, inv_offset;
} sins_core_ops_t;

/* Called by the core's init once its configuration is accepted (the state zeroed before). */
void sins_policy_init(sins_policy_t *pol, sins_model_t model);

/* The core's step (`core` its state, ops its arithmetic): pushes sample `in`; returns 1 and the
 * solution of the sample before it in *out, 0 while the window fills, SINS_E_ARG for a NULL
 * pointer, SINS_E_STATE before init or after finish. */
int sins_policy_step(const sins_core_ops_t *ops, void *core, const void *in, void *out);

/* The core's finish: the last sample's solution with one-sided differences: 1, 0 with fewer
 * than two samples, SINS_E_ARG, SINS_E_STATE before init or when called again. */
int sins_policy_finish(const sins_core_ops_t *ops, void *core, void *out);

/* TEST HOOK (sins_test_set_sample_count): SINS_E_ARG for NULL or a count below the samples
 * pushed, SINS_E_STATE before init, after finish, before three samples or during a lost head;
 * else SINS_OK. */
int sins_policy_set_sample_count(const sins_core_ops_t *ops, void *core, uint64_t n_in);

#endif /* SINS_POLICY_H */
