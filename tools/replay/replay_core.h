/*
 * replay_core.h - the seam between the replay tool and the core it drives: the float builds
 * link replay_core_real.c (sins.h as is), the fixed-point build replay_core_q.c (sins_q.h,
 * with the configuration, samples and solutions converted at this boundary only).
 */
#ifndef REPLAY_CORE_H
#define REPLAY_CORE_H

#include "sins.h"
#include "sins_align.h"

const char *replay_core_name(void);
/* As sins_init / sins_step / sins_finish on one static state. */
int replay_core_init(const sins_config_t *cfg);
int replay_core_step(const sins_sample_t *in, sins_solution_t *out);
int replay_core_finish(sins_solution_t *out);
/* As sins_align_apply on the state: *out, the solution of the window's last sample, is
 * rewritten to start from the aligned attitude. */
int replay_core_align_apply(const sins_align_result_t *res, sins_solution_t *out);

#endif /* REPLAY_CORE_H */
