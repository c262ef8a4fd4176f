/*
 * hal_can.h - the CAN port contract (classic CAN, 11-bit IDs, up to 8 data bytes).
 * One implementation is linked per build: hal/linux (SocketCAN raw socket), hal/fake (queues,
 * for unit tests), the MCU port. The node code includes only this header and hal_time.h.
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

/* Opens the interface (e.g. "vcan0"). Returns 0 or a negative errno-style code. */
int hal_can_open(const char *ifname);

/* Queues one frame for transmission. Returns 0, or a negative code (the frame is not sent). */
int hal_can_send(const hal_can_frame_t *frame);

/* Waits up to timeout_us (0: poll, <0: forever) for one frame. Returns 1 (frame read), 0 (timeout)
 * or a negative code. Frames with extended IDs, RTR or error flags are not returned. */
int hal_can_recv(hal_can_frame_t *frame, int64_t timeout_us);

void hal_can_close(void);

#endif /* HAL_CAN_H */
