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
