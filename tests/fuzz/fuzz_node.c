/*
 * fuzz_node.c - libFuzzer target: any sequence of CAN frames and ticks into the node (fake HAL).
 * Input: records of 12 bytes: id selector, id low byte, dlc, flags, 8 data bytes. The selector
 * picks a DBC ID most of the time (so decoding paths are reached) or takes a raw 11-bit ID; flags
 * bit 0 calls node_on_tick after the frame, bits 1-7 advance the clock (x 50 us). With a DBC ID
 * the id low byte is free: its bit 7 stamps the frame (r[1] & 127) x 10 ms after the clock's now
 * (a future stamp, as a wall-clock step once made them). Gaps (frames or whole samples left
 * out) and saturating values (large angles, in the seeds) come from the data itself.
 * Checked after every frame: the navigation state stays finite, every frame sent has 8 bytes,
 * solution sample indices only grow within a run, the fault counters never exceed the frames
 * given; a real-time sensor frame stamped beyond the plausible window leaves the schedule as it
 * was (k_next, missing) and is counted; a solution set with a value at its signal's limit (a
 * clipped value) carries NODE_FLAG_SATURATED.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "hal_fake.h"
#include "sins_can.h"
#include "sins_node.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static const uint32_t ids[] = {
    SINS_CAN_CMD_FRAME_ID,          SINS_CAN_INIT_LATLON_FRAME_ID, SINS_CAN_INIT_ALT_AZ_FRAME_ID,
    SINS_CAN_INIT_ATT_FRAME_ID,     SINS_CAN_INIT_OPT_FRAME_ID,    SINS_CAN_INIT_VXY_FRAME_ID,
    SINS_CAN_INIT_VZ_FRAME_ID,      SINS_CAN_SENSOR_GYRO_FRAME_ID, SINS_CAN_SENSOR_ACCEL_FRAME_ID,
    SINS_CAN_SENSOR_GYRO_FRAME_ID,  SINS_CAN_SENSOR_ACCEL_FRAME_ID, SINS_CAN_NAV_STATUS_FRAME_ID,
};

static sins_node_t node;

/* 1 if a raw field of the frame's payload sits at its signal's limit (NAV_RATE and NAV_FORCE:
 * three 21-bit fields; the other NAV_* frames: 32-bit fields, NAV_VZ and NAV_Z one). */
static int at_limit(const hal_can_frame_t *f)
{
    uint64_t w = 0u;
    memcpy(&w, f->data, 8);
    if (f->id == SINS_CAN_NAV_RATE_FRAME_ID || f->id == SINS_CAN_NAV_FORCE_FRAME_ID) {
        for (unsigned j = 0; j < 3u; ++j) {
            const uint64_t v = (w >> (21u * j)) & 0x1FFFFFu;
            if (v == 0xFFFFFu || v == 0x100000u) {
                return 1;
            }
        }
        return 0;
    }
    const unsigned fields = (f->id == SINS_CAN_NAV_VZ_FRAME_ID || f->id == SINS_CAN_NAV_Z_FRAME_ID)
                                ? 1u : 2u;
    for (unsigned j = 0; j < fields; ++j) {
        const uint32_t v = (uint32_t)(w >> (32u * j));
        if (v == 0x7FFFFFFFu || v == 0x80000000u) {
            return 1;
        }
    }
    return 0;
}

static void check_state(void)
{
    const sins_state_t *st = &node.nav;
    for (int i = 0; i < 4; ++i) {
        if (!SINS_ISFINITE(st->q_body2launch[i].hi)) {
            abort();
        }
    }
    for (int j = 0; j < 3; ++j) {
        if (!SINS_ISFINITE(st->V_launch_mps[j].hi) || !SINS_ISFINITE(st->R_launch_m[j].hi)) {
            abort();
        }
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    hal_fake_reset();
    node_init(&node);
    uint64_t t_us = 1000000u;
    uint32_t next_index = 0u, frames = 0u;
    int set_at_limit = 0;
    for (size_t off = 0; off + 12u <= size && frames < 4000u; off += 12u, ++frames) {
        const uint8_t *r = data + off;
        hal_can_frame_t f;
        memset(&f, 0, sizeof f);
        f.id = (r[0] < 200u) ? ids[r[0] % (sizeof ids / sizeof ids[0])]
                             : (((uint32_t)r[0] << 8) | r[1]) & 0x7FFu;
        f.dlc = (r[2] < 200u) ? 8u : (uint8_t)(r[2] % 9u);
        memcpy(f.data, r + 4, 8);
        t_us += (uint64_t)(r[3] >> 1) * 50u;
        hal_fake_set_time_us(t_us);
        const uint64_t ahead_us = (r[0] < 200u && (r[1] & 128u)) ? (uint64_t)(r[1] & 127u) * 10000u
                                                                 : 0u;
        const int sensor = (f.id == SINS_CAN_SENSOR_GYRO_FRAME_ID
                            || f.id == SINS_CAN_SENSOR_ACCEL_FRAME_ID) && f.dlc == 8u;
        const int future = sensor && node.mode == NODE_NAVIGATING && node.realtime
                           && ahead_us > (uint64_t)NODE_RT_FUTURE * node.period_us;
        const uint64_t k_before = node.k_next;
        const uint32_t missing_before = node.c.missing;
        const uint32_t future_before = node.c.future;
        node_on_frame(&node, &f, t_us + ahead_us);
        if (future && (node.k_next != k_before || node.c.missing != missing_before
                       || node.c.future != future_before + 1u)) {
            abort(); /* a future stamp moved the schedule, or went uncounted */
        }
        if (r[3] & 1u) {
            (void)node_on_tick(&node, t_us);
        }
        check_state();
        hal_can_frame_t out;
        while (hal_fake_pop_sent(&out)) {
            if (out.dlc != 8u) {
                abort();
            }
            if (out.id != SINS_CAN_NAV_STATUS_FRAME_ID && out.id >= SINS_CAN_NAV_RATE_FRAME_ID
                && out.id <= SINS_CAN_NAV_LATLON_FRAME_ID) {
                set_at_limit |= at_limit(&out);
            }
            if (out.id == SINS_CAN_NAV_STATUS_FRAME_ID) {
                struct sins_can_nav_status_t s;
                if (sins_can_nav_status_unpack(&s, out.data, 8) != 0) {
                    abort();
                }
                if (set_at_limit && !(s.node_flags & NODE_FLAG_SATURATED)) {
                    abort(); /* a clipped value went out unflagged */
                }
                set_at_limit = 0;
                if (s.sample_index == 0u) {
                    next_index = 0u; /* a new run after STOP / RESET / START */
                }
                if (s.sample_index < next_index) {
                    abort(); /* every sample index at most once, in order (decimation skips) */
                }
                next_index = s.sample_index + 1u;
            }
        }
    }
    const node_counters_t *c = &node.c;
    if (c->dup + c->ooo + c->wrong_dlc + c->unknown + c->late + c->future > frames) {
        abort();
    }
    return 0;
}
