/* test_node_util.h - what the node's tests on the fake HAL (test_node.c, test_node_busload.c)
 * share: a frame from 8 bytes, and a command sent with its CMD_ACK read back. */
#ifndef TEST_NODE_UTIL_H
#define TEST_NODE_UTIL_H

#include <stdint.h>
#include <string.h>

#include "hal_fake.h"
#include "sins_can.h"
#include "sins_node.h"

static inline hal_can_frame_t frame8(uint32_t id, const uint8_t d[8])
{
    hal_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = id;
    f.dlc = 8u;
    memcpy(f.data, d, 8);
    return f;
}

/* Pops every frame sent so far; returns 1 with the last one of CAN ID id in *f, 0 if none. */
static inline int pop_last_sent(uint32_t id, hal_can_frame_t *f)
{
    int found = 0;
    hal_can_frame_t out;
    while (hal_fake_pop_sent(&out)) {
        if (out.id == id) {
            *f = out;
            found = 1;
        }
    }
    return found;
}

/* Sends CMD with code c to n at t_us and returns the ack_result of the (last) CMD_ACK among
 * the frames sent since, every one popped; 99: no CMD_ACK. */
static inline int node_cmd_ack(sins_node_t *n, uint8_t c, uint64_t t_us)
{
    uint8_t d[8] = {0};
    const struct sins_can_cmd_t m = {c, 0};
    (void)sins_can_cmd_pack(d, &m, 8);
    const hal_can_frame_t f = frame8(SINS_CAN_CMD_FRAME_ID, d);
    node_on_frame(n, &f, t_us);
    hal_can_frame_t ack;
    struct sins_can_cmd_ack_t a;
    if (!pop_last_sent(SINS_CAN_CMD_ACK_FRAME_ID, &ack)) {
        return 99;
    }
    (void)sins_can_cmd_ack_unpack(&a, ack.data, 8);
    return a.ack_result;
}

#endif /* TEST_NODE_UTIL_H */
