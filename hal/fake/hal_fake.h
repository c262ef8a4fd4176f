/* hal_fake.h - test side of the fake CAN and time ports: inject frames, read what was sent. */
#ifndef HAL_FAKE_H
#define HAL_FAKE_H

#include "hal_can.h"
#include "hal_time.h"

#define HAL_FAKE_QUEUE 4096

void hal_fake_reset(void);
int hal_fake_inject(const hal_can_frame_t *frame);     /* next frame hal_can_recv returns */
int hal_fake_pop_sent(hal_can_frame_t *frame);         /* 1 if a sent frame was popped */
unsigned hal_fake_sent_count(void);
void hal_fake_set_time_us(uint64_t t_us);
void hal_fake_add_rx_overflows(uint32_t n); /* as if the port had dropped n frames */

#endif /* HAL_FAKE_H */
