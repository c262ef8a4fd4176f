/*
 * hal_time.h - the time/tick port contract: a monotonic microsecond clock and an absolute sleep.
 *
 * Contract, for every port:
 * - hal_time_now_us may be called from any context, interrupts included (the CAN receive side
 *   stamps frames with it), and never blocks. It is monotonic: it never steps back, and it
 *   does not wrap within 2^63 us. Its origin is arbitrary (0 at boot on an MCU).
 * - hal_time_sleep_until_us is called from the node's main loop only (never an interrupt). It may
 *   return early when an event (a received frame, a signal) wakes the CPU; the caller checks
 *   the time again. It never returns later than needed except for the platform's latency.
 */
#ifndef HAL_TIME_H
#define HAL_TIME_H

#include <stdint.h>

/* Monotonic time in microseconds since an arbitrary origin. Interrupt-safe. */
uint64_t hal_time_now_us(void);

/* Sleeps until hal_time_now_us() >= t_us (returns at once if it already is), or until an event. */
void hal_time_sleep_until_us(uint64_t t_us);

#endif /* HAL_TIME_H */
