/*
 * hal_can_stamp.h - the Linux port's arrival stamp on CLOCK_MONOTONIC from the kernel's
 * CLOCK_REALTIME stamp (see hal_can_socketcan.c): pure, so the unit tests check it.
 */
#ifndef HAL_CAN_STAMP_H
#define HAL_CAN_STAMP_H

#include <stdint.h>

/* st_rt_us: the kernel's stamp (CLOCK_REALTIME); off_us: CLOCK_MONOTONIC - CLOCK_REALTIME now;
 * off_before_us: the offset before the wall clock's last step; last_us: the previous frame's
 * stamp; now_us: CLOCK_MONOTONIC at the read. A frame lies within [min(last, now), now] (frames
 * queue in order and cannot arrive after they are read). Of the stamp by the offset now and by
 * the one before the step, the later one within that interval: a frame stamped before a step on
 * by S is S early by the offset now, one stamped after a step back is S early by the offset
 * before, and the other candidate falls after now. Neither within: the first, clamped into the
 * interval. Cost: O(1). */
static inline int64_t hal_can_mono_stamp_us(int64_t st_rt_us, int64_t off_us,
                                            int64_t off_before_us, int64_t last_us,
                                            int64_t now_us)
{
    const int64_t lo_us = (last_us < now_us) ? last_us : now_us;
    const int64_t t = st_rt_us + off_us;
    const int64_t t_before = st_rt_us + off_before_us;
    const int in = (t >= lo_us && t <= now_us);
    const int in_before = (t_before >= lo_us && t_before <= now_us);
    if (in_before && (!in || t_before > t)) {
        return t_before; /* stamped before the wall clock's step */
    }
    return (t > now_us) ? now_us : (t < lo_us) ? lo_us : t;
}

#endif /* HAL_CAN_STAMP_H */
