/*
 * hal_can.h - the CAN port contract (classic CAN, 11-bit IDs, up to 8 data bytes).
 * One implementation is linked per build: hal/linux (SocketCAN raw socket), hal/fake (queues,
 * for unit tests), hal/stm32f4 (bxCAN), hal/template (the skeleton of a new port). The node code
 * includes only this header and hal_time.h. hal/README.md lists the ports.
 *
 * Contract, for every port (in the manner of Zephyr's can.h and TinyUSB's dcd.h):
 * - Context: every function is called from one thread (the node's main loop), never from an
 *   interrupt, and never concurrently with itself or another function of this header. A port
 *   may receive in an interrupt (bxCAN) or in the kernel (SocketCAN); that side stamps each
 *   frame with hal_time_now_us(), which must therefore be callable from an interrupt.
 * - Order: hal_can_set_filters, then hal_can_open, then send/recv/stats in any order, then
 *   hal_can_close. hal_can_send and hal_can_recv before hal_can_open are a caller error (a port
 *   may return -EINVAL, 22); hal_can_set_filters on an open port returns -EINVAL.
 * - Blocking: only hal_can_recv and hal_can_wait block, and at most timeout_us. hal_can_send never blocks: it
 *   queues the frame or fails at once.
 * - TX order: frames go on the bus in the order hal_can_send accepted them (the node's output
 *   set ends with NAV_STATUS, its delimiter); a port with several mailboxes must keep that order.
 * - RX order: hal_can_recv returns frames in arrival order, with non-decreasing t_us.
 * - Filters: a port passes only the frames that match the filter list (in hardware where it can,
 *   else in software), and every port filters alike: a frame that matches no filter is never
 *   returned (counted in rx_filtered where the port sees it).
 * - Return codes: 0 (or 1 from hal_can_recv: a frame) on success; negative errno values
 *   otherwise, the ones listed per function.
 */
#ifndef HAL_CAN_H
#define HAL_CAN_H

#include <stdint.h>

typedef struct {
    uint32_t id;     /* 11-bit standard identifier */
    uint8_t dlc;     /* 0..8 */
    uint8_t data[8];
    uint64_t t_us;   /* received: arrival time on the hal_time clock, never after the read (0:
                      * the port has none) */
} hal_can_frame_t;

/* An acceptance filter: a standard data frame with (frame.id & mask) == (id & mask) passes. */
typedef struct {
    uint32_t id;
    uint32_t mask;
} hal_can_filter_t;

#define HAL_CAN_FILTERS_MAX 8u /* the most filters every port takes */

/* Counters of the port since hal_can_open (32 bits, wrapping). */
typedef struct {
    uint32_t rx_frames;    /* frames returned by hal_can_recv */
    uint32_t rx_overflows; /* frames dropped because a receive queue (ring, FIFO, socket) was full */
    uint32_t rx_filtered;  /* frames the port saw and dropped for the filters (0 if in hardware) */
    uint32_t tx_frames;    /* frames accepted by hal_can_send */
    uint32_t tx_errors;    /* frames hal_can_send refused */
} hal_can_stats_t;

/* Sets the acceptance filters (n in 1..HAL_CAN_FILTERS_MAX), before hal_can_open; they apply from
 * the open on. Without a call every standard data frame passes. Returns 0, -EINVAL (22: n out of
 * range, an id or mask beyond 11 bits, or the port is open). */
int hal_can_set_filters(const hal_can_filter_t *filters, uint32_t n);

/* Opens the interface (e.g. "vcan0"; ports with one controller ignore the name). Returns 0,
 * -EINVAL (22: already open), -ENODEV (19: no such interface), -EIO (5: the controller did not
 * start), or another negative errno value of the platform (e.g. -EAFNOSUPPORT: no SocketCAN). */
int hal_can_open(const char *ifname);

/* Queues one frame for transmission, without blocking. Returns 0 (queued; sent in order),
 * -EAGAIN (11: the queue is full, the frame is not sent; counted in tx_errors), -EINVAL (22:
 * dlc > 8 or an id beyond 11 bits) or -EIO (5: the interface failed). */
int hal_can_send(const hal_can_frame_t *frame);

/* Waits up to timeout_us (0: poll, <0: forever) for one frame. Returns 1 (frame read), 0 (timeout)
 * or a negative code: -EIO (5: the interface failed; the caller may retry). Frames with
 * extended IDs, RTR or error flags, and frames no filter passes, are not returned. */
int hal_can_recv(hal_can_frame_t *frame, int64_t timeout_us);

/* Waits up to timeout_us (0: poll, <0: forever) until a frame is queued, without taking it.
 * Returns 1 (a frame can be read), 0 (timeout; also when woken early, e.g. by a signal) or a
 * negative code as hal_can_recv. The node's loop sleeps here (node_service). */
int hal_can_wait(int64_t timeout_us);

/* The port's counters (all 0 before hal_can_open). Never fails. */
void hal_can_stats(hal_can_stats_t *stats);

/* Closes the interface; the filters stay set. Safe to call when not open. */
void hal_can_close(void);

#endif /* HAL_CAN_H */
