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

/* --align in this build: sins_align.h in the float builds, the integer sins_q_align.h in the
 * fixed-point one (its result scaled to the double fields of sins_align_result_t only for the
 * report; the navigation starts from the integer attitude). As sins_align_init / _push /
 * _window_samples / _finish / _reason_name on one static state; call after replay_core_init. */
int replay_core_align_init(const sins_config_t *cfg, double window_s, int have_heading,
                           double heading_rad);
int replay_core_align_push(const sins_sample_t *in);
uint32_t replay_core_align_window_samples(void);
void replay_core_align_finish(sins_align_result_t *res);
const char *replay_core_align_reason_name(sins_align_reason_t r);

#endif /* REPLAY_CORE_H */
