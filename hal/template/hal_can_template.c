/*
 * hal_can_template.c - the skeleton of a new CAN port: every function of hal_can.h, with what
 * the contract there asks of it. It compiles (make all builds it, make static-analysis checks
 * it) and does nothing: open fails with -ENODEV. Copy it to hal/<port>/, fill in each TODO,
 * add the port to hal/README.md and a build rule. What a port must do:
 * - keep received frames in a queue the receive side (an interrupt, a DMA, the kernel) fills and
 *   hal_can_recv empties: single producer, single consumer, no lock on the consumer side;
 * - stamp each frame on arrival with hal_time_now_us() (so that must be interrupt-safe);
 * - drop frames the filters (hal_can_set_filters) do not pass, in hardware if it can;
 * - count what it drops for a full queue (rx_overflows) and refuses to send (tx_errors);
 * - send in the order hal_can_send accepted the frames, without blocking.
 */
#include <stddef.h>

#include "hal_can.h"
#include "hal_can_filter.h"

#define E_INVAL 22
#define E_NODEV 19

static hal_can_filter_t filt[HAL_CAN_FILTERS_MAX];
static uint32_t n_filt;
static hal_can_stats_t stats;
static int is_open;

int hal_can_set_filters(const hal_can_filter_t *filters, uint32_t n)
{
    if (is_open || hal_can_filters_check(filters, n) != 0) {
        return -E_INVAL;
    }
    for (uint32_t i = 0; i < n; ++i) {
        filt[i] = filters[i];
    }
    n_filt = n;
    return 0;
}

int hal_can_open(const char *ifname)
{
    (void)ifname;
    if (is_open) {
        return -E_INVAL;
    }
    stats = (hal_can_stats_t){0u, 0u, 0u, 0u, 0u};
    /* TODO: clocks, pins, bit timing, filters (n_filt of them), RX/TX interrupts; is_open = 1 */
    return -E_NODEV;
}

int hal_can_send(const hal_can_frame_t *frame)
{
    if (frame->id > 0x7FFu || frame->dlc > 8u) {
        return -E_INVAL;
    }
    /* TODO: queue the frame (never block); -EAGAIN (11) and tx_errors++ when the queue is full */
    stats.tx_errors++;
    return -E_NODEV;
}

int hal_can_recv(hal_can_frame_t *frame, int64_t timeout_us)
{
    (void)frame;
    (void)timeout_us;
    /* TODO: take the oldest queued frame (1), else wait up to timeout_us (sleep until an
     * interrupt, not a busy loop) and return 0 */
    return 0;
}

int hal_can_wait(int64_t timeout_us)
{
    (void)timeout_us;
    return 0; /* TODO: as hal_can_recv, without taking the frame */
}

void hal_can_stats(hal_can_stats_t *out) { *out = stats; }

void hal_can_close(void)
{
    is_open = 0; /* TODO: stop the controller, mask its interrupts */
}
