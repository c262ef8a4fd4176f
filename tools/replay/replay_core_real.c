/* replay_core_real.c - replay_core.h on the float or double core. */
#include "replay_core.h"

static sins_state_t st;

const char *replay_core_name(void) { return SINS_REAL_NAME; }
int replay_core_init(const sins_config_t *cfg) { return sins_init(&st, cfg); }
int replay_core_step(const sins_sample_t *in, sins_solution_t *out) { return sins_step(&st, in, out); }
int replay_core_finish(sins_solution_t *out) { return sins_finish(&st, out); }
int replay_core_align_apply(const sins_align_result_t *res, sins_solution_t *out)
{
    return sins_align_apply(&st, res, out);
}

static sins_align_t align_state; /* tens of kB: static, not on the stack */

int replay_core_align_init(const sins_config_t *cfg, double window_s, int have_heading,
                           double heading_rad)
{
    return sins_align_init(&align_state, cfg, window_s, have_heading, heading_rad);
}
int replay_core_align_push(const sins_sample_t *in) { return sins_align_push(&align_state, in); }
uint32_t replay_core_align_window_samples(void) { return sins_align_window_samples(&align_state); }
void replay_core_align_finish(sins_align_result_t *res) { sins_align_finish(&align_state, res); }
const char *replay_core_align_reason_name(sins_align_reason_t r)
{
    return sins_align_reason_name(r);
}
