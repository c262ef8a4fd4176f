/*
 * hal_time.h - the time/tick port contract: a monotonic microsecond clock and an absolute sleep.
 */
#ifndef HAL_TIME_H
#define HAL_TIME_H

#include <stdint.h>

/* Monotonic time in microseconds since an arbitrary origin. */
uint64_t hal_time_now_us(void);

/* Sleeps until hal_time_now_us() >= t_us (returns at once if it already is). */
void hal_time_sleep_until_us(uint64_t t_us);

#endif /* HAL_TIME_H */
