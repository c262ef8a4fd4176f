/*
 * hal_time_template.c - the skeleton of a new time port (hal_time.h): a free-running counter
 * extended to 64 bits. hal_time_now_us is called from interrupts (the CAN receive side): read
 * the counter and its overflow count consistently (re-read on a wrap) without a lock.
 */
#include "hal_time.h"

static volatile uint64_t fake_us; /* TODO: the timer counter and its overflow count */

uint64_t hal_time_now_us(void) { return fake_us; }

void hal_time_sleep_until_us(uint64_t t_us)
{
    /* TODO: program a compare interrupt at t_us, then sleep (WFI) until it or another
     * interrupt; returning early is allowed (the caller checks the time) */
    if (t_us > fake_us) {
        fake_us = t_us;
    }
}
