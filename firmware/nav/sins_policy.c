/*
 * sins_policy.c - the window, fault and head-of-stream policy and the step/finish sequence of
 * both cores (sins_policy.h); the arithmetic is the core's, through sins_core_ops_t.
 */
#include "sins_policy.h"

#include <string.h>

/* One core as the policy sees it for a call. */
typedef struct {
    const sins_core_ops_t *ops;
    void *core;
    sins_policy_t *pol;
    sins_counters_t *counters;
    void *r; /* the core's inversion result */
} sins_core_t;

static void *member(void *core, size_t offset) { return (unsigned char *)core + offset; }

static sins_core_t core_of(const sins_core_ops_t *ops, void *core)
{
    const sins_core_t c = {ops, core, member(core, ops->pol_offset),
                           member(core, ops->counters_offset), member(core, ops->inv_offset)};
    return c;
}

/* ---- Sample window ------------------------------------------------------------------------- */

static sins_window_mark_t *mark_of(sins_policy_t *p, sins_win_copy_t which)
{
    return &p->marks[(which == SINS_WIN_NOW) ? p->mark_now : p->mark_last];
}

/* What window_push changes, kept to push a sample again as rejected (an implausible one): into
 * the mark that is not the last one (SINS_WIN_NOW; only it is saved). */
static void window_save(const sins_core_t *c, sins_win_copy_t which)
{
    sins_policy_t *p = c->pol;
    if (which == SINS_WIN_NOW) {
        p->mark_now = (uint8_t)(1u - p->mark_last);
    }
    sins_window_mark_t *w = mark_of(c->pol, which);
    memcpy(w->win_flags, p->win_flags, sizeof w->win_flags);
    w->bad_run = p->bad_run;
    w->head_lost = p->head_lost;
    w->restart_at = p->restart_at;
    w->samples_missing = c->counters->samples_missing;
    w->input_rejected = c->counters->input_rejected;
    w->implausible = c->counters->implausible;
    c->ops->window_copy(c->core, which, SINS_WIN_CUR);
}

static void window_restore(const sins_core_t *c, sins_win_copy_t which)
{
    sins_policy_t *p = c->pol;
    const sins_window_mark_t *w = mark_of(c->pol, which);
    memcpy(p->win_flags, w->win_flags, sizeof w->win_flags);
    p->bad_run = w->bad_run;
    p->head_lost = w->head_lost;
    p->restart_at = w->restart_at;
    c->counters->samples_missing = w->samples_missing;
    c->counters->input_rejected = w->input_rejected;
    c->counters->implausible = w->implausible;
    c->ops->window_copy(c->core, SINS_WIN_CUR, which);
}

/* The window before this push becomes the one before the last push (its mark by index). */
static void window_keep(const sins_core_t *c)
{
    c->pol->mark_last = c->pol->mark_now;
    c->ops->window_copy(c->core, SINS_WIN_LAST, SINS_WIN_NOW);
}

/* Shifts the window and stores sample n (n_in) in slot 2; a bad sample is extrapolated from the
 * last two slots for SINS_N_EXTRAPOLATE ticks, then held. reject != 0 (SINS_ST_IMPLAUSIBLE)
 * rejects an in-range sample; in == NULL is a rejected sample with no angles. Returns 1 when
 * the sample was taken as it is. */
static int window_push(const sins_core_t *c, const void *in, uint32_t reject)
{
    sins_policy_t *p = c->pol;
    c->ops->window_shift(c->core);
    p->win_flags[0] = p->win_flags[1];
    p->win_flags[1] = p->win_flags[2];
    const uint32_t bad = (in == NULL) ? SINS_ST_INPUT_REJECTED : c->ops->sample_check(c->core, in);
    if (bad == 0u && reject == 0u) {
        p->win_flags[2] = c->ops->window_take(c->core, in);
        const int after_head = (p->bad_run > 0u && p->bad_run == p->n_in);
        if (after_head) {
            p->head_lost = p->bad_run; /* the solution for sample head_lost - 1 starts afresh */
        }
        if (p->bad_run > SINS_N_EXTRAPOLATE && !after_head) {
            p->restart_at = p->n_in; /* the solution for sample restart_at - 1 starts afresh */
        }
        if (p->bad_run > SINS_N_EXTRAPOLATE || after_head) {
            /* back after a gap whose angles were held, or the first good sample after a lost
             * head of the stream (the window held zeros): differences across the gap would be
             * a step, not a rate (a spike in beta'' and phi''); restart them from this sample.
             * The slots keep their flags, so the solutions around the gap stay flagged. */
            c->ops->window_restart(c->core);
        }
        p->bad_run = 0u;
        return 1;
    }
    const int missing = (bad == SINS_ST_SAMPLE_MISSING);
    p->win_flags[2] = missing ? SINS_ST_SAMPLE_MISSING : (SINS_ST_INPUT_REJECTED | reject);
    if (missing) {
        c->counters->samples_missing++;
    } else {
        c->counters->input_rejected++;
        c->counters->implausible += (reject != 0u) ? 1u : 0u;
    }
    p->bad_run++;
    /* n_in == 0: nothing to extrapolate from, the window starts at zero angles (flagged). */
    const int slope = (p->n_in >= 2u && p->bad_run <= SINS_N_EXTRAPOLATE);
    p->win_flags[2] |= c->ops->window_extrapolate(c->core, p->n_in >= 1u, slope);
    return 0;
}

static uint32_t window_flags(const sins_policy_t *p, int have3)
{
    return p->win_flags[1] | p->win_flags[2] | (have3 ? p->win_flags[0] : 0u);
}

/* ---- One solution -------------------------------------------------------------------------- */

/* How the solution for sample k starts. */
typedef struct {
    int head;  /* a lost head of the stream: the navigation state held at the initial one */
    int first; /* k = 0 or head: no navigation update, the integrals' history starts here */
    int fresh; /* first, or the first solution after a held gap: the rates start afresh */
} sins_start_t;

/* A lost head of the stream (no good sample yet, or the first solution after it, whose window
 * restarted at the first good sample): treated as k = 0, the navigation state held at the
 * initial one (nothing measured to integrate; zero angles would read free fall). */
static int head_of_stream(const sins_policy_t *p, uint64_t k)
{
    return (p->bad_run == p->n_in) || (p->head_lost > 0u && k + 1u == p->head_lost);
}

/* The first solution after a held gap (its window restarted at the first good sample): its
 * rates start afresh as at k = 0 (the linear reading as the Newton start and the derivative of
 * the linear reading as domega, no step check), since the last rate before the gap is stale; the
 * navigation goes on. Without it a rate that changed over the gap read as an angular
 * acceleration (omega_k - omega_before) / h, which the plausibility check rejects for good. */
static int restarted(const sins_policy_t *p, uint64_t k)
{
    return p->restart_at > 0u && k + 1u == p->restart_at;
}

static sins_start_t start_of(const sins_policy_t *p, uint64_t k)
{
    sins_start_t s;
    s.head = head_of_stream(p, k);
    s.first = (k == 0u) || s.head;
    s.fresh = s.first || restarted(p, k);
    return s;
}

/* Still implausible after the newest sample was rejected: the last good rate and force held. */
static uint32_t policy_hold(const sins_core_t *c, void *r, uint32_t status)
{
    c->ops->hold(c->core, r);
    return (status & ~(SINS_ST_NEWTON_NOCONV | SINS_ST_ACC_SINGULAR | SINS_ST_STICTION))
         | SINS_ST_IMPLAUSIBLE | SINS_ST_OMEGA_HELD;
}

/* Counts the solution's status, commits it (the core: also solutions_out) and counts what the
 * commit added. */
static void policy_commit(const sins_core_t *c, uint64_t k, const sins_start_t *s,
                          uint32_t status, const void *r, void *out)
{
    sins_counters_t *n = c->counters;
    if (status & (SINS_ST_NEWTON_NOCONV | SINS_ST_OMEGA_HELD | SINS_ST_ACC_SINGULAR
                  | SINS_ST_STICTION)) { /* one test for the usual solution, none of them */
        n->newton_noconv += (status & SINS_ST_NEWTON_NOCONV) ? 1u : 0u;
        n->omega_held += (status & SINS_ST_OMEGA_HELD) ? 1u : 0u;
        n->acc_singular += (status & SINS_ST_ACC_SINGULAR) ? 1u : 0u;
        n->stiction += (status & SINS_ST_STICTION) ? 1u : 0u;
    }
    const uint32_t added = c->ops->commit(c->core, k, s->head, s->first, status, r, out);
    n->nonfinite += (added & SINS_ST_NONFINITE) ? 1u : 0u;
}

/* Pushes the sample that the solution for k reads last again as rejected (SINS_ST_IMPLAUSIBLE),
 * with everything pushed after it; returns 0 when that sample was not taken as it came (a
 * missing, rejected or extrapolated one: nothing to reject). The dynamic model reads sample k+1
 * (slot 2) through its central differences: the sample just pushed. The linear and static
 * models read the angles at k alone (slot 1): the sample pushed one call earlier, which no
 * solution has read yet; the window goes back to before it (SINS_WIN_LAST). */
static int reject_newest_read(const sins_core_t *c, const void *in, int taken)
{
    sins_policy_t *p = c->pol;
    if (p->model == SINS_MODEL_DYNAMIC) {
        if (!taken) {
            return 0;
        }
        window_restore(c, SINS_WIN_NOW);
        p->n_in--;
        (void)window_push(c, in, SINS_ST_IMPLAUSIBLE);
        p->n_in++;
        return 1;
    }
    if (p->win_flags[1] != 0u) {
        return 0;
    }
    window_restore(c, SINS_WIN_LAST);
    p->n_in -= 2u;
    (void)window_push(c, NULL, SINS_ST_IMPLAUSIBLE); /* angles unused: extrapolated */
    p->n_in++;
    window_save(c, SINS_WIN_NOW); /* the window before this call's sample, for the next call */
    (void)window_push(c, in, 0u);
    p->n_in++;
    return 1;
}

/* ---- API ----------------------------------------------------------------------------------- */

void sins_policy_init(sins_policy_t *pol, sins_model_t model)
{
    pol->model = model;
    pol->ready = 1;
}

int sins_policy_step(const sins_core_ops_t *ops, void *core, const void *in, void *out)
{
    if (core == NULL || in == NULL || out == NULL) {
        return SINS_E_ARG;
    }
    const sins_core_t cc = core_of(ops, core);
    const sins_core_t *c = &cc;
    sins_policy_t *p = c->pol;
    void *r = c->r;
    if (!p->ready || p->finished) {
        return SINS_E_STATE;
    }
    window_save(c, SINS_WIN_NOW); /* in the state, not on the stack (the MCU's budget) */
    const int taken = window_push(c, in, 0u);
    p->n_in++;
    c->counters->samples_in++;
    if (p->n_in < 2u) {
        window_keep(c);
        return 0;
    }
    const uint64_t k = p->n_in - 2u;
    const int have3 = (p->n_in >= 3u);
    sins_start_t s = start_of(p, k);
    uint32_t status = c->ops->invert(c->core, 1, have3, s.fresh, r);
    if (!c->ops->plausible(c->core, r, s.fresh)) {
        /* the solution was plausible before the sample it reads last came in: that sample is
         * the culprit, rejected like an out-of-range one (extrapolated, flagged), and the
         * solution computed again; when that is not possible or not enough, held */
        if (reject_newest_read(c, in, taken)) {
            s = start_of(p, k);
            status = c->ops->invert(c->core, 1, have3, s.fresh, r);
        }
        if (!c->ops->plausible(c->core, r, s.fresh)) {
            status = policy_hold(c, r, status);
        }
    }
    window_keep(c);
    const uint32_t startup = (s.first || !have3) ? SINS_ST_STARTUP : 0u;
    policy_commit(c, k, &s, window_flags(p, have3) | status | startup, r, out);
    return 1;
}

int sins_policy_finish(const sins_core_ops_t *ops, void *core, void *out)
{
    if (core == NULL || out == NULL) {
        return SINS_E_ARG;
    }
    const sins_core_t c = core_of(ops, core);
    sins_policy_t *p = c.pol;
    if (!p->ready || p->finished) {
        return SINS_E_STATE;
    }
    p->finished = 1;
    if (p->n_in < 2u) {
        return 0;
    }
    const int have3 = (p->n_in >= 3u);
    const uint64_t k = p->n_in - 1u;
    const sins_start_t s = start_of(p, k);
    uint32_t status = ops->invert(core, 2, have3, s.fresh, c.r);
    if (!ops->plausible(core, c.r, s.fresh)) { /* no later sample to solve again with: held */
        status = policy_hold(&c, c.r, status);
    }
    policy_commit(&c, k, &s, window_flags(p, have3) | status | SINS_ST_STARTUP, c.r, out);
    return 1;
}

int sins_policy_set_sample_count(const sins_core_ops_t *ops, void *core, uint64_t n_in)
{
    if (core == NULL) {
        return SINS_E_ARG;
    }
    sins_policy_t *pol = member(core, ops->pol_offset);
    if (!pol->ready || pol->finished || pol->n_in < 3u || pol->bad_run == pol->n_in) {
        return SINS_E_STATE;
    }
    if (n_in < pol->n_in) {
        return SINS_E_ARG;
    }
    pol->n_in = n_in;
    return SINS_OK;
}
