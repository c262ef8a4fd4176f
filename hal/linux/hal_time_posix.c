/* hal_time_posix.c - hal_time.h over CLOCK_MONOTONIC and clock_nanosleep(TIMER_ABSTIME). */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <time.h>

#include "hal_time.h"

uint64_t hal_time_now_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
}

void hal_time_sleep_until_us(uint64_t t_us)
{
    struct timespec ts;
    ts.tv_sec = (time_t)(t_us / 1000000u);
    ts.tv_nsec = (long)(t_us % 1000000u) * 1000L;
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR) {
    }
}
