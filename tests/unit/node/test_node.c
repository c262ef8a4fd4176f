/* test_node.c - the CAN node against the fake HAL: commands, lockstep, faults, real time. */
#include <math.h>
#include <stdlib.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#include "hal_fake.h"
#include "linux/hal_can_stamp.h" /* the Linux port's stamp guard: pure, no socket */
#include "sins_can.h"
#include "sins_node.h"
#include "test_node_util.h"

static sins_node_t node;

static void deliver(const hal_can_frame_t *f) { node_on_frame(&node, f, hal_time_now_us()); }

static int cmd(uint8_t c) { return node_cmd_ack(&node, c, hal_time_now_us()); }

static void init_frames(double lat_deg, uint16_t rate, int realtime)
{
    uint8_t d[8] = {0};
    const struct sins_can_init_latlon_t ll = {(int32_t)llround(lat_deg / 57.29577951308232 / 2e-9),
                                              (int32_t)llround(0.6327 / 2e-9)};
    (void)sins_can_init_latlon_pack(d, &ll, 8);
    hal_can_frame_t f = frame8(SINS_CAN_INIT_LATLON_FRAME_ID, d);
    deliver(&f);
    const struct sins_can_init_opt_t o = {0, rate, 1u, 0u, 0u, (uint8_t)realtime, 1u};
    (void)sins_can_init_opt_pack(d, &o, 8);
    f = frame8(SINS_CAN_INIT_OPT_FRAME_ID, d);
    deliver(&f);
}

static int32_t gyro_x_raw = 100; /* beta_x of the gyro frames send_sample makes, 2^-18 rad */

static void send_sample(uint32_t k, int gyro, int accel)
{
    uint8_t d[8] = {0};
    if (gyro) {
        const struct sins_can_sensor_gyro_t g = {gyro_x_raw, -50, 20, (uint8_t)(k & 15u)};
        (void)sins_can_sensor_gyro_pack(d, &g, 8);
        const hal_can_frame_t f = frame8(SINS_CAN_SENSOR_GYRO_FRAME_ID, d);
        deliver(&f);
    }
    if (accel) {
        const struct sins_can_sensor_accel_t a = {-57870, 0, 0, (uint8_t)(k & 15u)};
        (void)sins_can_sensor_accel_pack(d, &a, 8);
        const hal_can_frame_t f = frame8(SINS_CAN_SENSOR_ACCEL_FRAME_ID, d);
        deliver(&f);
    }
}

/* Pops every sent frame; returns the number of NAV_STATUS frames and checks their indices run
 * on from *next. */
static int drain_status(uint32_t *next)
{
    hal_can_frame_t out;
    int n = 0;
    while (hal_fake_pop_sent(&out)) {
        if (out.id == SINS_CAN_NAV_STATUS_FRAME_ID) {
            struct sins_can_nav_status_t s;
            (void)sins_can_nav_status_unpack(&s, out.data, 8);
            assert_int_equal(s.sample_index, *next);
            ++*next;
            ++n;
        }
    }
    return n;
}

static int setup(void **state)
{
    (void)state;
    gyro_x_raw = 100;
    hal_fake_reset();
    node_init(&node);
    return 0;
}

static void test_commands_and_refusals(void **state)
{
    (void)state;
    assert_int_equal(cmd(NODE_CMD_START), NODE_E_NOT_READY);
    init_frames(95.0, 1000, 0); /* latitude beyond 90 deg */
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_E_CONFIG);
    init_frames(50.0, 40, 0); /* rate below 50 Hz */
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_E_CONFIG);
    init_frames(50.0, 1000, 0);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(cmd(NODE_CMD_START), NODE_OK);
    assert_int_equal(node.mode, NODE_NAVIGATING);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_E_REFUSED);
    assert_int_equal(cmd(NODE_CMD_RESET), NODE_E_REFUSED);
    init_frames(10.0, 500, 0); /* INIT frames while navigating: refused, not applied */
    assert_true(fabs((double)node.applied.lat_rad - 50.0 / 57.29577951308232) < 1e-8);
    assert_int_equal(cmd(NODE_CMD_STOP), NODE_OK);
    assert_int_equal(cmd(NODE_CMD_RESET), NODE_OK);
    assert_int_equal(cmd(77), NODE_E_UNKNOWN);
    assert_int_equal(node.c.refused, 3u + 2u + 2u + 1u); /* ... and the unknown code */
}

static void test_lockstep_one_solution_per_sample(void **state)
{
    (void)state;
    init_frames(50.0, 1000, 0);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(cmd(NODE_CMD_START), NODE_OK);
    uint32_t next = 0;
    for (uint32_t k = 0; k < 40; ++k) {
        send_sample(k, 1, 1);
        assert_int_equal(drain_status(&next), k == 0 ? 0 : 1); /* one sample behind */
    }
    assert_int_equal(next, 39u);
    assert_int_equal(node.c.missing + node.c.dup + node.c.ooo, 0u);
}

static void test_faults_are_counted(void **state)
{
    (void)state;
    init_frames(50.0, 1000, 0);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(cmd(NODE_CMD_START), NODE_OK);
    uint32_t next = 0;
    for (uint32_t k = 0; k < 100; ++k) {
        if (k == 10) {
            send_sample(k, 1, 1);
            send_sample(k, 1, 0); /* duplicate: this sample was just stepped */
        } else if (k == 20) {
            send_sample(k, 0, 1); /* gyro frame lost */
        } else if (k == 30) {
            send_sample(k + 1, 1, 0); /* reordered by one frame: k+1's gyro first */
            send_sample(k, 1, 1);
        } else if (k == 31) {
            send_sample(k, 0, 1);
        } else {
            send_sample(k, 1, 1);
        }
        if (k == 40) {
            send_sample(k + 5, 1, 0); /* far ahead: out of order */
            uint8_t d[8] = {0};
            hal_can_frame_t f = frame8(SINS_CAN_SENSOR_GYRO_FRAME_ID, d);
            f.dlc = 6u;
            deliver(&f);
            f = frame8(0x3FFu, d);
            deliver(&f);
        }
        (void)drain_status(&next);
    }
    assert_int_equal(next, 99u); /* every index has its solution, the lost one propagated */
    assert_int_equal(node.c.dup, 1u);
    assert_int_equal(node.c.missing, 1u);
    assert_int_equal(node.c.ooo, 1u);
    assert_int_equal(node.c.wrong_dlc, 1u);
    assert_int_equal(node.c.unknown, 1u);
}

/* Status frames popped so far: sample index, node flags (one entry per solution). */
static uint32_t st_flags[256];
static uint32_t st_n;
static uint32_t ev_code[256], ev_sample[256], ev_n; /* NODE_EVENT frames */

static void drain_flags(void)
{
    hal_can_frame_t out;
    while (hal_fake_pop_sent(&out)) {
        if (out.id == SINS_CAN_NODE_EVENT_FRAME_ID && ev_n < 256u) {
            struct sins_can_node_event_t e;
            (void)sins_can_node_event_unpack(&e, out.data, 8);
            ev_code[ev_n] = e.event_code;
            ev_sample[ev_n++] = e.event_sample;
        }
        if (out.id == SINS_CAN_NAV_STATUS_FRAME_ID && st_n < 256u) {
            struct sins_can_nav_status_t s;
            (void)sins_can_nav_status_unpack(&s, out.data, 8);
            assert_int_equal(s.sample_index, st_n);
            st_flags[st_n++] = s.node_flags;
        }
    }
}

static void start_realtime(void)
{
    st_n = 0u;
    ev_n = 0u;
    init_frames(50.0, 1000, 1);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(cmd(NODE_CMD_START), NODE_OK);
}

/* One sample per 1 ms tick, sample 25 lost: it is stepped as missing NODE_RT_DELAY periods after
 * its tick (not before: the samples after it wait in the ring), its frames arriving later count
 * as late; every other sample is stepped as soon as it is in. */
static void test_realtime_missing_and_late(void **state)
{
    (void)state;
    start_realtime();
    uint64_t t = 1000000;
    uint32_t stepped_25_at = 0u;
    for (uint32_t k = 0; k < 50; ++k, t += 1000) {
        hal_fake_set_time_us(t);
        if (k != 25) {
            send_sample(k, 1, 1);
        }
        if (k >= 1u && k != 25u && k < 25u) {
            assert_int_equal(node.k_next, k + 1u); /* stepped on arrival */
        }
        hal_fake_set_time_us(t + 600);
        (void)node_on_tick(&node, t + 600);
        if (stepped_25_at == 0u && node.k_next > 25u) {
            stepped_25_at = k;
        }
        if (k == 25 + NODE_RT_DELAY) {
            send_sample(25, 1, 1); /* after its deadline: late */
        }
        drain_flags();
    }
    assert_int_equal(stepped_25_at, 25u + NODE_RT_DELAY);
    assert_int_equal(node.c.missing, 1u);
    assert_int_equal(node.c.late, 2u);
    assert_int_equal(node.c.overrun, 0u);
    assert_int_equal(st_n, 49u); /* the solution for k leaves with sample k + 1 */
    assert_int_equal(ev_n, 3u); /* the events name the sample: missing once, two late frames */
    assert_int_equal(ev_code[0], NODE_EVENT_MISSING);
    assert_int_equal(ev_code[1], NODE_EVENT_LATE);
    assert_int_equal(ev_code[2], NODE_EVENT_LATE);
    for (uint32_t i = 0; i < 3u; ++i) {
        assert_int_equal(ev_sample[i], 25u);
    }
    for (uint32_t k = 0; k < st_n; ++k) {
        /* the solution for k uses samples k - 1, k, k + 1 (central difference) */
        const int hit = (k + 1u >= 25u && k <= 26u);
        assert_int_equal(st_flags[k] & NODE_FLAG_MISSING, hit ? NODE_FLAG_MISSING : 0u);
    }
}

/* The whole host stalls 40 ms (the node and the sender alike). The node wakes 40 periods after
 * the time it asked for: one overrun (flag, NODE_EVENT). The sender, like a sensor, drops what
 * it could not send in time and goes on with the current sample (50): the samples whose deadline
 * passed are missing, each once, and sample 50's frames land in sample 50's slot. */
static void test_realtime_host_stall_is_an_overrun(void **state)
{
    (void)state;
    start_realtime();
    uint64_t t = 1000000;
    uint64_t next = 0;
    for (uint32_t k = 0; k < 10; ++k, t += 1000) {
        hal_fake_set_time_us(t);
        send_sample(k, 1, 1);
        next = node_on_tick(&node, t + 300);
    }
    assert_int_equal(next, t + NODE_RT_DELAY * 1000u); /* sample 10's deadline */
    t += 40000; /* stalled: neither side ran; now sample 50 is due */
    hal_fake_set_time_us(t);
    (void)node_on_tick(&node, t);
    assert_int_equal(node.c.overrun, 1u);
    assert_int_equal(node.c.missing, 50u - NODE_RT_DELAY - 10u + 1u); /* deadlines up to now */
    drain_flags();
    for (uint32_t k = 50; k < 70; ++k, t += 1000) {
        hal_fake_set_time_us(t);
        send_sample(k, 1, 1);
        (void)node_on_tick(&node, t + 300);
        drain_flags();
    }
    assert_int_equal(node.c.missing, 40u); /* samples 10 .. 49, never sent */
    assert_int_equal(node.c.late + node.c.dup + node.c.ooo, 0u);
    assert_int_equal(node.c.overrun, 1u);
    assert_true(st_n >= 60u);
    uint32_t flagged = 0u;
    for (uint32_t k = 0; k < st_n; ++k) {
        flagged += (st_flags[k] & NODE_FLAG_OVERRUN) ? 1u : 0u;
        const int lost = (k + 1u >= 10u && k <= 50u);
        assert_int_equal(st_flags[k] & NODE_FLAG_MISSING, lost ? NODE_FLAG_MISSING : 0u);
    }
    assert_int_equal(flagged, 1u);
    assert_int_equal(ev_code[0], NODE_EVENT_OVERRUN);
    assert_int_equal(ev_sample[0], 10u);
    uint32_t missing_events = 0u;
    for (uint32_t i = 0; i < ev_n; ++i) {
        missing_events += (ev_code[i] == NODE_EVENT_MISSING);
    }
    assert_int_equal(missing_events, 40u);
}

/* The head of the stream lost: sample 0's accelerometer frame, or whole samples 0 .. lost - 1.
 * The clock starts at the first frame, which names its own sample by its sequence number: the
 * samples before it are stepped missing at their deadlines, every later sample keeps its name
 * (stepped on arrival once the gap is behind), nothing counts late, duplicate or out of order.
 * (The clock once started at the first complete sample, taking sample 16 for sample 0.) */
static void test_realtime_lost_first_samples_keep_the_names(void **state)
{
    (void)state;
    const uint32_t heads[] = {0u, 3u, 12u}; /* 0: only sample 0's accel frame lost */
    for (unsigned h = 0; h < sizeof heads / sizeof heads[0]; ++h) {
        const uint32_t lost = heads[h];
        (void)setup(NULL);
        start_realtime();
        uint64_t t = 1000000;
        for (uint32_t k = 0; k < 60; ++k, t += 1000) {
            hal_fake_set_time_us(t);
            if (lost == 0u && k == 0u) {
                send_sample(k, 1, 0);
            } else if (k >= lost) {
                send_sample(k, 1, 1);
            }
            if (k >= lost + NODE_RT_DELAY) {
                assert_int_equal(node.k_next, k + 1u); /* stepped on arrival, as sample k */
            }
            (void)node_on_tick(&node, t + 300);
            drain_flags(); /* NAV_STATUS indices run 0, 1, 2, ... */
        }
        const uint32_t n_lost = (lost == 0u) ? 1u : lost;
        assert_int_equal(node.c.missing, n_lost);
        assert_int_equal(node.c.late + node.c.dup + node.c.ooo + node.c.overrun, 0u);
        assert_int_equal(st_n, 59u);
        for (uint32_t k = 0; k < st_n; ++k) {
            const int hit = (k <= n_lost); /* windows k - 1 .. k + 1 holding a lost sample */
            assert_int_equal(st_flags[k] & NODE_FLAG_MISSING, hit ? NODE_FLAG_MISSING : 0u);
        }
    }
}

/* The sensor stream stops while the node keeps time: from NODE_RT_DELAY periods after the next
 * sample's tick on, one missing sample per period, each flagged, propagated with the last rates;
 * when the stream comes back (its sequence numbers on from the node's count) the flag clears. */
static void test_realtime_silence_propagates_and_flags(void **state)
{
    (void)state;
    start_realtime();
    uint64_t t = 1000000;
    for (uint32_t k = 0; k < 10; ++k, t += 1000) {
        hal_fake_set_time_us(t);
        send_sample(k, 1, 1);
        (void)node_on_tick(&node, t + 300);
    }
    for (uint32_t i = 0; i < 20; ++i, t += 1000) { /* 20 ms of silence, woken on every tick */
        hal_fake_set_time_us(t);
        (void)node_on_tick(&node, t);
    }
    drain_flags();
    assert_int_equal(node.c.overrun, 0u);
    /* samples 10 .. 10 + 20 - NODE_RT_DELAY - 1 have passed their deadline */
    assert_int_equal(node.c.missing, 20u - NODE_RT_DELAY);
    const uint32_t k0 = (uint32_t)node.k_next;
    t -= 500; /* the sender resumes half a period before sample k0's deadline */
    for (uint32_t k = k0; k < k0 + 20u; ++k, t += 1000) {
        hal_fake_set_time_us(t);
        send_sample(k, 1, 1);
        (void)node_on_tick(&node, t + 300);
        drain_flags();
    }
    assert_int_equal(node.c.missing, 20u - NODE_RT_DELAY);
    for (uint32_t k = 0; k < st_n; ++k) {
        const int lost = (k + 1u >= 10u && k <= k0); /* a lost sample in k - 1 .. k + 1 */
        assert_int_equal(st_flags[k] & NODE_FLAG_MISSING, lost ? NODE_FLAG_MISSING : 0u);
    }
    assert_int_equal(st_n, k0 + 19u);
    assert_int_equal(node.nav.counters.samples_missing, 20u - NODE_RT_DELAY);
}

/* A frame 10 periods old carries the 4-bit sequence number of sample 19 as well as its own
 * (sample 3): stamped 10 periods after sample 3's tick and 6 before sample 19's, it is sample
 * 3's. Sample 3 complete: a duplicate; sample 3 stepped missing: late, its NODE_EVENT naming 3.
 * Neither is taken for sample 19, whose own frames then go in cleanly. */
static void test_realtime_wrapped_sequence_is_late(void **state)
{
    (void)state;
    for (int lost = 0; lost < 2; ++lost) {
        (void)setup(NULL);
        start_realtime();
        uint64_t t = 1000000;
        for (uint32_t k = 0; k < 25; ++k, t += 1000) {
            hal_fake_set_time_us(t);
            send_sample(k, !(lost && k == 3u), 1);
            if (k == 13u) {
                send_sample(3, 1, 0); /* sample 3's gyro frame, 10 periods late */
            }
            (void)node_on_tick(&node, t + 300);
            drain_flags();
        }
        assert_int_equal(node.c.dup, lost ? 0u : 1u);
        assert_int_equal(node.c.late, lost ? 1u : 0u);
        assert_int_equal(node.c.missing, lost ? 1u : 0u);
        assert_int_equal(ev_n, lost ? 2u : 0u);
        if (lost) {
            assert_int_equal(ev_code[0], NODE_EVENT_MISSING);
            assert_int_equal(ev_code[1], NODE_EVENT_LATE);
            assert_int_equal(ev_sample[0], 3u);
            assert_int_equal(ev_sample[1], 3u);
        }
        assert_int_equal(st_n, 24u);
    }
}

/* The receiving side stalls 30 periods while the sender keeps time: the frames of samples
 * 10 .. 39 arrive on time (stamped so by the kernel) but are handed to the node only after it
 * has stepped the samples whose deadlines passed as missing. Each such frame is late and its
 * NODE_EVENT names its own sample, twice per sample, though most lie more than 16 samples back
 * (beyond the 4-bit sequence number); the rest go in as current samples; a duplicate of an old
 * complete sample, delivered in the backlog, is a duplicate. */
static void test_realtime_frames_delivered_late_keep_their_sample(void **state)
{
    (void)state;
    start_realtime();
    uint64_t t = 1000000;
    for (uint32_t k = 0; k < 10; ++k, t += 1000) {
        hal_fake_set_time_us(t);
        send_sample(k, 1, 1);
        (void)node_on_tick(&node, t + 300);
    }
    const uint64_t t10 = t;
    const uint64_t t_wake = t10 + 30000u; /* the node runs again at sample 40's tick */
    (void)node_on_tick(&node, t_wake);
    const uint32_t stepped = (uint32_t)node.k_next; /* 10 .. stepped - 1 went missing */
    assert_int_equal(stepped, 40u - NODE_RT_DELAY + 1u);
    for (uint32_t k = 10; k <= 40u; ++k) { /* the backlog, in arrival order, with its stamps */
        hal_fake_set_time_us(t10 + (k - 10u) * 1000u + 200u);
        (void)node_on_tick(&node, t10 + (k - 10u) * 1000u + 200u);
        send_sample(k, 1, 1);
        if (k == 12u) {
            send_sample(5, 1, 0); /* sample 5's gyro frame again */
        }
    }
    t = t10 + 31000u;
    for (uint32_t k = 41; k < 60; ++k, t += 1000) {
        hal_fake_set_time_us(t);
        send_sample(k, 1, 1);
        (void)node_on_tick(&node, t + 300);
    }
    drain_flags();
    assert_int_equal(node.c.missing, stepped - 10u);
    assert_int_equal(node.c.late, 2u * (stepped - 10u));
    assert_int_equal(node.c.dup, 1u);
    assert_int_equal(node.c.ooo, 0u);
    uint32_t late_for[64] = {0};
    for (uint32_t i = 0; i < ev_n; ++i) {
        if (ev_code[i] == NODE_EVENT_LATE) {
            assert_true(ev_sample[i] >= 10u && ev_sample[i] < stepped);
            late_for[ev_sample[i]]++;
        }
    }
    for (uint32_t k = 10; k < stepped; ++k) {
        assert_int_equal(late_for[k], 2u);
    }
    assert_int_equal(st_n, 59u); /* every sample stepped once, in order */
}

/* The lateness bound of a frame read late (sins_node.h): its sample is the one with its sequence
 * number among the 16 whose ticks come at or before its stamp + NODE_RT_EARLY periods. Sample
 * 10's gyro frame is lost, sample 10 stepped missing; the frame then arrives stamped d periods
 * after sample 10's tick, read when the node is at sample 40 (its stamp + EARLY periods before
 * the current tick: the floor of a negative quotient, between ticks). The expected sample by
 * that rule, in doubles here: d < 14 keeps sample 10 (late, its NODE_EVENT naming 10); d = 14.3
 * aliases to sample 26, complete (a duplicate). With the quotient truncated toward 0 instead of
 * floored, a frame 13.3 or 13.8 periods late was taken for sample 26. */
static void test_realtime_late_stamp_names_its_sample_up_to_14_periods(void **state)
{
    (void)state;
    const double late_periods[] = {0.3, 5.5, 12.7, 13.3, 13.8, 14.3};
    const uint32_t j = 10u, p_us = 1000u;
    const uint64_t t0 = 1000000u; /* sample 0's tick: the first frame's stamp */
    for (size_t c = 0; c < sizeof late_periods / sizeof late_periods[0]; ++c) {
        (void)setup(NULL);
        start_realtime();
        uint64_t t = t0;
        for (uint32_t k = 0; k <= 40u; ++k, t += p_us) {
            hal_fake_set_time_us(t);
            send_sample(k, k != j, 1);
            (void)node_on_tick(&node, t + 300u);
            drain_flags();
        }
        assert_int_equal(node.c.missing, 1u);
        assert_true(node.k_next >= 40u);
        const double d = late_periods[c];
        const uint64_t stamp = t0 + (uint64_t)llround(((double)j + d) * (double)p_us);
        const long k_hi = (long)floor((double)(stamp - t0) / (double)p_us + (double)NODE_RT_EARLY);
        const long expect = k_hi - ((k_hi - (long)j) & 15L); /* the rule, independently */
        uint8_t dat[8] = {0};
        const struct sins_can_sensor_gyro_t g = {gyro_x_raw, -50, 20, (uint8_t)(j & 15u)};
        (void)sins_can_sensor_gyro_pack(dat, &g, 8);
        const hal_can_frame_t f = frame8(SINS_CAN_SENSOR_GYRO_FRAME_ID, dat);
        hal_fake_set_time_us(t);
        node_on_frame(&node, &f, stamp);
        (void)node_on_tick(&node, t + 300u);
        drain_flags();
        print_message("stamped %.1f periods late: sample %ld by the rule; late %u, dup %u\n", d,
                      expect, node.c.late, node.c.dup);
        if (d < 14.0) {
            assert_int_equal(expect, (long)j);
            assert_int_equal(node.c.late, 1u);
            assert_int_equal(node.c.dup, 0u);
            assert_int_equal(ev_n, 2u);
            assert_int_equal(ev_code[1], NODE_EVENT_LATE);
            assert_int_equal(ev_sample[1], j);
        } else {
            assert_int_equal(expect, (long)j + 16L);
            assert_int_equal(node.c.late, 0u);
            assert_int_equal(node.c.dup, 1u);
            assert_int_equal(ev_n, 1u);
        }
        assert_int_equal(node.c.ooo + node.c.future, 0u);
    }
}

/* A rate whose period is not a whole number of microseconds (300 Hz: 3333.3 us): the node's
 * ticks follow t0 + k s / rate, not a rounded period added up (that one ran 0.33 us a sample
 * ahead of the sender: past the deadline's 6 periods after 60000 samples, every sample late). */
static void test_realtime_ticks_do_not_drift(void **state)
{
    (void)state;
    st_n = 0u;
    ev_n = 0u;
    init_frames(50.0, 300, 1);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(cmd(NODE_CMD_START), NODE_OK);
    const uint64_t t0 = 1000000u;
    for (uint32_t k = 0; k < 80000u; ++k) {
        const uint64_t t = t0 + (uint64_t)k * 1000000u / 300u + 100u; /* the sender's clock */
        hal_fake_set_time_us(t);
        send_sample(k, 1, 1);
        (void)node_on_tick(&node, t + 50u);
        hal_can_frame_t out;
        while (hal_fake_pop_sent(&out)) {
        }
    }
    assert_int_equal(node.k_next, 80000u);
    assert_int_equal(node.c.missing + node.c.late + node.c.dup + node.c.ooo + node.c.overrun, 0u);
}

/* INIT frames in STANDBY after an INIT_APPLY are staged, not run: the node starts with what was
 * applied; an INIT_APPLY of a bad staged rate is refused and changes nothing. */
static void test_staged_timing_waits_for_apply(void **state)
{
    (void)state;
    init_frames(50.0, 1000, 1);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    init_frames(50.0, 0, 0); /* rate 0, lockstep: staged only */
    assert_int_equal(cmd(NODE_CMD_START), NODE_OK);
    assert_int_equal(node.realtime, 1);
    assert_int_equal(node.rate_hz, 1000u);
    assert_int_equal(node.period_us, 1000u);
    assert_int_equal(cmd(NODE_CMD_STOP), NODE_OK);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_E_CONFIG);
    assert_int_equal(node.realtime, 1);
    assert_int_equal(node.rate_hz, 1000u);
}

/* What the wire told of a run: NAV_STATUS (index, flags, missing_count), NODE_EVENT codes. */
typedef struct {
    uint32_t sets, max_index, missing_wire, flags_or, breaks, futures, events;
    int indices_in_order;
} wire_t;

static void wire_drain(wire_t *w)
{
    hal_can_frame_t out;
    while (hal_fake_pop_sent(&out)) {
        if (out.id == SINS_CAN_NAV_STATUS_FRAME_ID) {
            struct sins_can_nav_status_t s;
            (void)sins_can_nav_status_unpack(&s, out.data, 8);
            if (w->sets > 0u && s.sample_index != w->max_index + 1u) {
                w->indices_in_order = 0;
            }
            w->max_index = s.sample_index;
            w->missing_wire = s.missing_count;
            w->flags_or |= s.node_flags;
            w->sets++;
        } else if (out.id == SINS_CAN_NODE_EVENT_FRAME_ID) {
            struct sins_can_node_event_t e;
            (void)sins_can_node_event_unpack(&e, out.data, 8);
            w->events++;
            w->breaks += (e.event_code == 4u);   /* NODE_EVENT_BREAK */
            w->futures += (e.event_code == 5u);  /* NODE_EVENT_FUTURE */
        }
    }
}

/* Whole samples 10 .. 10 + gap - 1 lost, then 40 more samples (sequence numbers k & 15).
 * Whatever the node does, no solution names a sample other than its own: either it names the
 * samples after the gap by their true index (the last set is sample N - 2's, the gap's samples
 * counted missing), or it reports a stream break and sends no set past the gap (the last is
 * sample 8's, which sample 9 completes). Lockstep cannot see a gap of a multiple of 16 (the
 * stream then looks whole to the sequence number): those are left out there. The gap of
 * 2 once gave 16 samples' time lost: sample 26 stepped as sample 10, missing_count 0. */
static void run_gap(int realtime, uint32_t gap, wire_t *w)
{
    (void)setup(NULL);
    memset(w, 0, sizeof *w);
    w->indices_in_order = 1;
    init_frames(50.0, 1000, realtime);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(cmd(NODE_CMD_START), NODE_OK);
    const uint32_t n = 10u + gap + 40u;
    uint64_t t = 1000000u;
    for (uint32_t k = 0; k < n; ++k, t += 1000u) {
        hal_fake_set_time_us(t);
        if (k < 10u || k >= 10u + gap) {
            send_sample(k, 1, 1);
        }
        if (realtime) {
            (void)node_on_tick(&node, t + 300u);
        }
        wire_drain(w);
    }
}

static void test_gaps_never_relabel_a_sample(void **state)
{
    (void)state;
    for (int realtime = 0; realtime < 2; ++realtime) {
        for (uint32_t gap = 1u; gap <= 40u; ++gap) {
            if (!realtime && gap % 16u == 0u) {
                continue; /* invisible to a 4-bit sequence number without a clock */
            }
            wire_t w;
            run_gap(realtime, gap, &w);
            const uint32_t n = 10u + gap + 40u;
            print_message("%s gap %2u: %u sets, last index %u (true last %u), missing %u, "
                          "breaks %u\n", realtime ? "real time" : "lockstep", gap, w.sets,
                          w.max_index, n - 2u, w.missing_wire, w.breaks);
            assert_true(w.indices_in_order);
            if (w.breaks == 0u) { /* resynchronised: every sample by its own index */
                assert_int_equal(w.max_index, n - 2u);
                assert_int_equal(w.missing_wire, gap);
                assert_true(w.flags_or & NODE_FLAG_MISSING);
            } else { /* a reported break: nothing named past the gap */
                assert_int_equal(w.breaks, 1u);
                assert_int_equal(w.max_index, 8u);
                assert_int_equal(node.mode, NODE_STANDBY);
            }
            assert_true(realtime ? (w.breaks == 0u) : (w.breaks == 1u));
        }
    }
}

/* Real time at 1 kHz: after 20 good samples, one gyro frame stamped 1 s ahead of the clock
 * (a wall-clock step under the Linux HAL's old stamps), then the stream goes on. The frame is
 * counted and ignored; the schedule is untouched: no sample missing, nothing late, one set
 * per sample. It once stepped 256 samples missing at once (256 NODE_EVENTs, 275 sets) and then
 * took every on-time frame for late. */
static void test_realtime_future_stamp_is_ignored(void **state)
{
    (void)state;
    start_realtime();
    wire_t w;
    memset(&w, 0, sizeof w);
    w.indices_in_order = 1;
    uint64_t t = 1000000u;
    for (uint32_t k = 0; k < 60u; ++k, t += 1000u) {
        hal_fake_set_time_us(t);
        send_sample(k, 1, 1);
        if (k == 20u) {
            uint8_t d[8] = {0};
            const struct sins_can_sensor_gyro_t g = {100, -50, 20, (uint8_t)((k + 1u) & 15u)};
            (void)sins_can_sensor_gyro_pack(d, &g, 8);
            const hal_can_frame_t f = frame8(SINS_CAN_SENSOR_GYRO_FRAME_ID, d);
            node_on_frame(&node, &f, t + 1000000u); /* stamped 1 s after now */
        }
        (void)node_on_tick(&node, t + 300u);
        wire_drain(&w);
    }
    print_message("future stamp: %u sets, missing %u, late %u, events %u\n", w.sets,
                  node.c.missing, node.c.late, w.events);
    assert_int_equal(node.c.missing, 0u);
    assert_int_equal(node.c.late + node.c.dup + node.c.ooo, 0u);
    assert_int_equal(w.sets, 59u);
    assert_int_equal(w.max_index, 58u);
    assert_int_equal(node.c.future, 1u);
    assert_int_equal(w.futures, 1u);
    assert_int_equal(w.events, 1u);
}

/* Decoded raw integer of a signal at its limit: a clipped value (or one exactly at the limit). */
static int at_limit(int64_t raw, unsigned bits)
{
    const int64_t hi = ((int64_t)1 << (bits - 1u)) - 1, lo = -((int64_t)1 << (bits - 1u));
    return raw == hi || raw == lo;
}

/* A gyro angle of 0.8 rad in one sample (in the core's range): the core's rate passes the
 * NAV_RATE range (+-10.48575 rad/s) in the sets that use the sample. Every set whose rate
 * went out at a limit carries NODE_FLAG_SATURATED in its own NAV_STATUS, no other set does,
 * and the counter (HEALTH_C) holds how many. It once went out clipped with node_flags 0. */
static void test_saturated_values_are_flagged(void **state)
{
    (void)state;
    init_frames(50.0, 1000, 0);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(cmd(NODE_CMD_START), NODE_OK);
    uint32_t sets = 0u, clipped = 0u, flagged = 0u;
    int rate_clipped = 0;
    for (uint32_t k = 0; k < 30u; ++k) {
        /* 0.8 rad from sample 12 on (-13.59 rad/s): a one-sample spike is implausible and
         * rejected by the core (issue 15, defect 6), a held deflection is read after the gap */
        gyro_x_raw = (k >= 12u) ? (int32_t)llround(0.8 * 262144.0) : 100;
        send_sample(k, 1, 1);
        hal_can_frame_t out;
        while (hal_fake_pop_sent(&out)) {
            if (out.id == SINS_CAN_NAV_RATE_FRAME_ID || out.id == SINS_CAN_NAV_FORCE_FRAME_ID) {
                uint64_t word = 0u;
                memcpy(&word, out.data, 8);
                for (unsigned j = 0; j < 3u; ++j) {
                    int64_t raw = (int64_t)((word >> (21u * j)) & ((1u << 21) - 1u));
                    raw -= (raw >> 20) << 21; /* sign of the 21-bit field */
                    rate_clipped |= at_limit(raw, 21u);
                }
            } else if (out.id == SINS_CAN_NAV_STATUS_FRAME_ID) {
                struct sins_can_nav_status_t s;
                (void)sins_can_nav_status_unpack(&s, out.data, 8);
                const int flag = (s.node_flags & NODE_FLAG_SATURATED) != 0u;
                assert_int_equal(flag, rate_clipped);
                clipped += (uint32_t)rate_clipped;
                flagged += (uint32_t)flag;
                rate_clipped = 0;
                sets++;
            }
        }
    }
    print_message("saturation: %u of %u sets clipped, %u flagged, counter %u\n", clipped, sets,
                  flagged, node.c.saturated);
    assert_true(clipped >= 1u);
    assert_int_equal(node.c.saturated, clipped);
    node_send_health(&node); /* HEALTH_C carries the count */
    hal_can_frame_t out;
    uint32_t health_c = 0u;
    while (hal_fake_pop_sent(&out)) {
        if (out.id == SINS_CAN_HEALTH_C_FRAME_ID) {
            struct sins_can_health_c_t h;
            (void)sins_can_health_c_unpack(&h, out.data, 8);
            health_c = h.saturated_count;
        }
    }
    assert_int_equal(health_c, clipped);
}

/* Real time with the clock near its origin: the first frame (sample 5, the first five lost)
 * comes at 2 ms, when sample 0's tick lies 3 ms before the origin. Every sample keeps its
 * name: the five are missing, nothing is late. Clamped to 0, sample 0's tick once moved 3 ms
 * on, and every later sample was named 3 too early (with 0: 30 missing, 70 late). */
static void test_realtime_clock_near_zero(void **state)
{
    (void)state;
    const uint32_t first[] = {0u, 5u, 15u};
    for (unsigned h = 0; h < 3u; ++h) {
        (void)setup(NULL);
        start_realtime();
        for (uint32_t k = first[h]; k < 60u; ++k) {
            const uint64_t t = (uint64_t)(k - first[h]) * 1000u + 2000u; /* first frame at 2 ms */
            hal_fake_set_time_us(t);
            send_sample(k, 1, 1);
            (void)node_on_tick(&node, t + 300u);
            drain_flags();
        }
        print_message("clock near 0, first sample %u: missing %u, late %u, next %u\n",
                      first[h], node.c.missing, node.c.late, (unsigned)node.k_next);
        assert_int_equal(node.c.missing, first[h]);
        assert_int_equal(node.c.late + node.c.dup + node.c.ooo + node.c.future, 0u);
        assert_int_equal(node.k_next, 60u);
        assert_int_equal(st_n, 59u);
    }
}

/* The Linux port's stamps (hal/linux/hal_can_stamp.h): three frames arrive 1 ms apart, then the
 * wall clock steps (back, or on) by 1 s before they are read. Each keeps its true arrival time
 * (the offset from before the step), a frame stamped after the step too; with no record of the
 * step a stamp is clamped between the previous frame's and the read. By the offset read now
 * alone (the old port) they went 1 s into the future, where the node took them for samples a
 * second ahead (test_realtime_future_stamp_is_ignored). */
static void test_linux_stamps_survive_a_wall_clock_step(void **state)
{
    (void)state;
    const int64_t real_minus_mono = 1700000000000000; /* CLOCK_REALTIME - CLOCK_MONOTONIC */
    for (int dir = -1; dir <= 1; dir += 2) {
        const int64_t step_us = dir * 1000000; /* the wall clock steps by this */
        const int64_t off_before = -real_minus_mono, off_now = off_before - step_us;
        int64_t last = 0;
        for (int64_t i = 0; i < 3; ++i) {
            const int64_t arrival = 100000000 + i * 1000, read = 100010000 + i * 10;
            const int64_t st_rt = arrival + real_minus_mono; /* stamped before the step */
            const int64_t t = hal_can_mono_stamp_us(st_rt, off_now, off_before, last, read);
            print_message("step %+lld us: frame %lld at %lld us, stamped %lld (old port: %+lld "
                          "us off)\n", (long long)step_us, (long long)i, (long long)arrival,
                          (long long)t, (long long)(st_rt + off_now - arrival));
            assert_true(t == arrival);
            assert_true(llabs(st_rt + off_now - arrival) == 1000000); /* the old port's error */
            last = t;
        }
        const int64_t arrival = 100011000, read = 100012000; /* stamped after the step */
        const int64_t st_rt = arrival + real_minus_mono + step_us;
        assert_true(hal_can_mono_stamp_us(st_rt, off_now, off_before, last, read) == arrival);
        /* no record of the step (off_before already moved on): clamped into [last, read] */
        const int64_t future = hal_can_mono_stamp_us(st_rt + 5000000, off_now, off_now, last, read);
        const int64_t past = hal_can_mono_stamp_us(st_rt - 5000000, off_now, off_now, last, read);
        assert_true(future == read && past == last);
    }
}

/* The sample index through 2^32 (49.7 days at 1 kHz; issue 15, defect 7): the core counts in
 * 64 bits, NAV_STATUS carries the index modulo 2^32, so it runs on 0xFFFFFFFF, 0, 1 with no
 * solution lost (before, the core re-primed at the wrap: 2 solutions lost, the index jumped to
 * 0). Reached by the core's test hook and the node's own index set to the same count. */
static void test_sample_index_wraps_on_the_wire(void **state)
{
    (void)state;
    init_frames(50.0, 1000, 0);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(cmd(NODE_CMD_START), NODE_OK);
    uint32_t next = 0;
    for (uint32_t k = 0; k < 32; ++k) {
        send_sample(k, 1, 1);
        (void)drain_status(&next);
    }
    const uint32_t to = 0xFFFFFFF0u; /* the same sequence number (k & 15) as sample 32 */
    assert_int_equal(sins_test_set_sample_count(&node.nav, to), SINS_OK);
    node.k_next = to;
    next = to - 1u; /* the last sample stepped is now sample to - 1 */
    int n = 0;
    for (uint32_t k = to; k != 24u; ++k) { /* 0xFFFFFFF0 .. 0xFFFFFFFF, 0 .. 23 */
        send_sample(k, 1, 1);
        if (k == 0xFFFFFFFFu) {
            send_sample(k, 1, 0); /* its gyro frame again, the sample just stepped: a duplicate */
        }
        n += drain_status(&next);
    }
    assert_int_equal(n, 40);
    assert_int_equal(next, 23u);
    assert_int_equal(node.c.missing + node.c.ooo + node.c.late, 0u);
    assert_int_equal(node.c.dup, 1u); /* a 32-bit k_next had it sample -1: counted late */
}

/* ---- Calibration set (CAL_SEL, CAL_VALUE, CAL_CMD -> CAL_ACK) ----------------------------- */

/* CRC-32 by the textbook table method (independent of the node's bitwise loop). */
static uint32_t crc32_table_bytes(const uint8_t *p, size_t n)
{
    uint32_t table[256];
    for (uint32_t i = 0; i < 256u; ++i) {
        uint32_t c = i;
        for (int k = 0; k < 8; ++k) {
            c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
        }
        table[i] = c;
    }
    uint32_t crc = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; ++i) {
        crc = table[(crc ^ p[i]) & 0xFFu] ^ (crc >> 8);
    }
    return crc ^ 0xFFFFFFFFu;
}

/* The physical values of the default set in CalKeys order (per gyro Q, H, C, B, b; per
 * accelerometer m, L, ky, I, kd, Qco): Table 1 of docs/conventions.md, typed here. */
static const double PHYS_DEFAULT[33] = {
    4.3e-5, 0.237, 2.8, 3.9e-5, 1.25e-2,  4.8e-5, 0.237, 2.8, 4.4e-5, 1.33e-2,
    5.85e-5, 0.237, 2.8, 5.3e-5, 1.46e-2,
    30e-3, 12e-3, 15.6e-3, 4.4e-6, 3.7e-4, 0.0,  30e-3, 12e-3, 15.6e-3, 4.6e-6, 3.8e-4, 0.0,
    30e-3, 12e-3, 15.6e-3, 4.8e-6, 3.9e-4, 0.0,
};

/* CRC-32 of the whole set (30 terms, then 33 physical values) as little-endian binary64. */
static uint32_t crc_of_set(const double terms[30], const double phys[33])
{
    uint8_t bytes[8 * 63];
    for (int t = 0; t < 63; ++t) {
        uint64_t bits;
        memcpy(&bits, t < 30 ? &terms[t] : &phys[t - 30], 8);
        for (int b = 0; b < 8; ++b) {
            bytes[8 * t + b] = (uint8_t)(bits >> (8 * b));
        }
    }
    return crc32_table_bytes(bytes, sizeof bytes);
}

/* The set of these terms with the default physical values. */
static uint32_t crc_of_terms(const double v[30]) { return crc_of_set(v, PHYS_DEFAULT); }

static void cal_term(uint32_t index, double v)
{
    uint8_t d[8] = {0};
    const struct sins_can_cal_sel_t s = {(uint8_t)index};
    (void)sins_can_cal_sel_pack(d, &s, 8);
    hal_can_frame_t f = frame8(SINS_CAN_CAL_SEL_FRAME_ID, d);
    deliver(&f);
    struct sins_can_cal_value_t m;
    memcpy(&m.cal_value_bits, &v, 8);
    (void)sins_can_cal_value_pack(d, &m, 8);
    f = frame8(SINS_CAN_CAL_VALUE_FRAME_ID, d);
    deliver(&f);
}

/* Sends CAL_CMD c; returns the last CAL_ACK (cal_result 99 if none came). */
static struct sins_can_cal_ack_t cal_cmd(uint8_t c)
{
    uint8_t d[8] = {0};
    const struct sins_can_cal_cmd_t m = {c};
    (void)sins_can_cal_cmd_pack(d, &m, 8);
    const hal_can_frame_t f = frame8(SINS_CAN_CAL_CMD_FRAME_ID, d);
    deliver(&f);
    struct sins_can_cal_ack_t a = {0, 99, 0, 0, 0};
    hal_can_frame_t out;
    while (hal_fake_pop_sent(&out)) {
        if (out.id == SINS_CAN_CAL_ACK_FRAME_ID) {
            (void)sins_can_cal_ack_unpack(&a, out.data, 8);
        }
    }
    return a;
}

/* A set in range with every term distinct: bias ~1e-4 rad, scale ~1e-3, mis ~1e-3 rad. */
static void cal_set(double v[30], double seed)
{
    for (int t = 0; t < 30; ++t) {
        const double u = sin(seed + 1.7 * t);
        v[t] = (t % 5 == 0) ? 1e-4 * u : (t % 5 == 1) ? 1e-3 * u : 2e-3 * u;
    }
}

static void test_cal_round_trip(void **state)
{
    (void)state;
    static const uint8_t check[9] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
    assert_int_equal(crc32_table_bytes(check, 9), 0xCBF43926u); /* the CRC-32 check value */
    const double zeros[30] = {0};
    struct sins_can_cal_ack_t a = cal_cmd(NODE_CAL_QUERY);
    assert_int_equal(a.cal_result, NODE_OK);
    assert_int_equal(a.cal_crc, crc_of_terms(zeros)); /* power-up: the defaults */
    double v[30];
    cal_set(v, 0.3);
    for (uint32_t t = 30; t-- > 0;) { /* any order */
        cal_term(t, v[t]);
    }
    a = cal_cmd(NODE_CAL_APPLY);
    assert_int_equal(a.cal_result, NODE_OK);
    assert_int_equal(a.cal_index, NODE_CAL_NO_INDEX);
    assert_int_equal(a.cal_crc, crc_of_terms(v));
    double set[NODE_CAL_SET];
    memcpy(set, v, sizeof v);
    memcpy(&set[30], PHYS_DEFAULT, sizeof PHYS_DEFAULT);
    assert_int_equal(a.cal_crc, node_cal_crc(set));
    for (int i = 0; i < 3; ++i) { /* in the configuration INIT_APPLY and START use */
        const sins_instr_terms_t *g = &node.applied.params.gyro_terms[i];
        const sins_instr_terms_t *ac = &node.applied.params.accel_terms[i];
        assert_true(g->bias_rad == (sins_real_t)v[5 * i] && g->scale == (sins_real_t)v[5 * i + 1]);
        assert_true(ac->bias_rad == (sins_real_t)v[15 + 5 * i]);
        for (int j = 0; j < 3; ++j) {
            assert_true(g->mis_rad[j] == (sins_real_t)v[5 * i + 2 + j]);
            assert_true(ac->mis_rad[j] == (sins_real_t)v[15 + 5 * i + 2 + j]);
        }
    }
    init_frames(50.0, 1000, 0);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK); /* INIT_APPLY keeps the set */
    assert_int_equal(cmd(NODE_CMD_START), NODE_OK);
    assert_true(node.nav.cal_gyro[2].bias_rad == (sins_real_t)v[10]);
    assert_true(node.nav.cal_accel[0].misaligned);
    assert_int_equal(cmd(NODE_CMD_STOP), NODE_OK);
    a = cal_cmd(NODE_CAL_QUERY);
    assert_int_equal(a.cal_crc, crc_of_terms(v));
    a = cal_cmd(NODE_CAL_CLEAR); /* clears the staged set only */
    assert_int_equal(a.cal_crc, crc_of_terms(v));
    a = cal_cmd(NODE_CAL_APPLY);
    assert_int_equal(a.cal_crc, crc_of_terms(zeros));
    assert_false(node.applied.params.accel_terms[0].mis_rad[0] != SINS_R(0.0));
}

static void test_cal_refused_while_navigating(void **state)
{
    (void)state;
    double v[30], w[30];
    cal_set(v, 1.0);
    cal_set(w, 2.0);
    for (uint32_t t = 0; t < 30; ++t) {
        cal_term(t, v[t]);
    }
    assert_int_equal(cal_cmd(NODE_CAL_APPLY).cal_result, NODE_OK);
    init_frames(50.0, 1000, 0);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(cmd(NODE_CMD_START), NODE_OK);
    const uint32_t refused0 = node.c.refused;
    for (uint32_t t = 0; t < 30; ++t) {
        cal_term(t, w[t]); /* each frame refused with an ack */
    }
    hal_can_frame_t out;
    uint32_t acks = 0;
    while (hal_fake_pop_sent(&out)) {
        if (out.id == SINS_CAN_CAL_ACK_FRAME_ID) {
            struct sins_can_cal_ack_t a;
            (void)sins_can_cal_ack_unpack(&a, out.data, 8);
            assert_int_equal(a.cal_result, NODE_E_REFUSED);
            assert_int_equal(a.cal_ack_command, NODE_CAL_FRAME);
            assert_int_equal(a.cal_mode, NODE_NAVIGATING);
            acks++;
        }
    }
    assert_int_equal(acks, 60u);
    for (uint8_t c = NODE_CAL_APPLY; c <= NODE_CAL_QUERY; ++c) {
        const struct sins_can_cal_ack_t a = cal_cmd(c);
        assert_int_equal(a.cal_result, NODE_E_REFUSED);
        assert_int_equal(a.cal_crc, crc_of_terms(v)); /* the set in force is untouched */
    }
    assert_int_equal(node.c.refused, refused0 + 63u);
    assert_true(node.nav.cal_gyro[0].bias_rad == (sins_real_t)v[0]);
    assert_int_equal(cmd(NODE_CMD_STOP), NODE_OK);
    assert_int_equal(cal_cmd(NODE_CAL_APPLY).cal_crc, crc_of_terms(v)); /* nothing was staged */
}

/* C/H of gyro 1 overflowing (each value finite and accepted alone, their ratio beyond the core's
 * real): APPLY is refused with E_RANGE naming H or C (index 31 or 32), the set in force stays
 * (the same parameters, limits and CRC, still passing sins_config_check), and START then
 * navigates on it. The old node acked OK with omega_max = inf and navigated silently. */
static void test_cal_overflowing_limits_are_refused(void **state)
{
    (void)state;
    init_frames(50.0, 1000, 0);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    const sins_config_t before = node.applied;
    const uint32_t crc = cal_cmd(NODE_CAL_QUERY).cal_crc;
    const int f32 = sizeof(sins_real_t) == 4;
    const double tiny = f32 ? 1e-20 : 1e-160, huge = f32 ? 1e20 : 1e160;
    /* the premise: the ratio overflows the core's real though each value is finite */
    assert_false(isfinite((double)((sins_real_t)huge / (sins_real_t)tiny)) != 0);
    cal_term(30 + 1, tiny); /* gyro 1 H */
    cal_term(30 + 2, huge); /* gyro 1 C */
    const struct sins_can_cal_ack_t a = cal_cmd(NODE_CAL_APPLY);
    print_message("APPLY result %d index %u; omega_max %g wdot_max %g\n", a.cal_result,
                  a.cal_index, (double)node.applied.omega_max_radps,
                  (double)node.applied.wdot_max_radps2);
    assert_int_equal(a.cal_result, NODE_E_RANGE);
    assert_true(a.cal_index == 31u || a.cal_index == 32u);
    assert_int_equal(a.cal_crc, crc);
    assert_int_equal(sins_config_check(&node.applied), SINS_OK);
    assert_memory_equal(&node.applied.params, &before.params, sizeof before.params);
    assert_true(node.applied.omega_max_radps == before.omega_max_radps);
    assert_true(node.applied.force_max_mps2 == before.force_max_mps2);
    assert_true(node.applied.wdot_max_radps2 == before.wdot_max_radps2);
    assert_memory_equal(&node.staged.params, &before.params, sizeof before.params);
    /* each alone is in range: the set with only one of them applies */
    cal_term(30 + 2, PHYS_DEFAULT[2]);
    assert_int_equal(cal_cmd(NODE_CAL_APPLY).cal_result, NODE_OK);
    assert_int_equal(sins_config_check(&node.applied), SINS_OK);
    assert_true(isfinite((double)node.applied.omega_max_radps) != 0);
    assert_true(node.applied.omega_max_radps > before.omega_max_radps); /* C/H grew: the limit too */
    assert_int_equal(cmd(NODE_CMD_START), NODE_OK);
    assert_int_equal(node.mode, NODE_NAVIGATING);
    uint32_t next = 0;
    int sols = 0;
    for (uint32_t k = 0; k < 20; ++k) {
        send_sample(k, 1, 1);
        sols += drain_status(&next);
    }
    assert_true(sols > 0);
    assert_int_equal(cmd(NODE_CMD_STOP), NODE_OK);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
}

/* A configuration in force that sins_init refuses (the limits corrupted past the node's checks,
 * as the old APPLY left them): START, ALIGN and RESET ack E_CONFIG and the node stays in
 * STANDBY, never NAVIGATING on a core that refuses every step. */
static void test_start_refused_when_the_core_refuses(void **state)
{
    (void)state;
    init_frames(50.0, 1000, 0);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    const sins_real_t omega_max = node.applied.omega_max_radps;
    node.applied.omega_max_radps = (sins_real_t)INFINITY;
    assert_int_not_equal(sins_config_check(&node.applied), SINS_OK);
    const uint8_t c[3] = {NODE_CMD_START, NODE_CMD_ALIGN, NODE_CMD_RESET};
    for (int i = 0; i < 3; ++i) {
        const int rc = cmd(c[i]);
        print_message("command %u: ack %d mode %d\n", c[i], rc, node.mode);
        assert_int_equal(rc, NODE_E_CONFIG);
        assert_int_equal(node.mode, NODE_STANDBY);
    }
    uint32_t next = 0;
    for (uint32_t k = 0; k < 5; ++k) {
        send_sample(k, 1, 1);
        assert_int_equal(drain_status(&next), 0);
    }
    node.applied.omega_max_radps = omega_max; /* valid again: START navigates */
    assert_int_equal(cmd(NODE_CMD_START), NODE_OK);
    assert_int_equal(node.mode, NODE_NAVIGATING);
}

static void test_cal_bad_values_keep_the_set_in_force(void **state)
{
    (void)state;
    double v[30];
    cal_set(v, 0.7);
    for (uint32_t t = 0; t < 30; ++t) {
        cal_term(t, v[t]);
    }
    assert_int_equal(cal_cmd(NODE_CAL_APPLY).cal_result, NODE_OK);
    const uint32_t crc = crc_of_terms(v);
    static const struct {
        uint32_t index;
        double value;
        int result;
    } bad[] = {
        {6, -1.0, NODE_E_RANGE},   /* gyro 2 scale -100 % */
        {21, 0.5, NODE_E_RANGE},   /* accelerometer 2 scale +50 % */
        {3, 0.1, NODE_E_RANGE},    /* gyro 1 mis_y 0.1 rad */
        {29, -0.2, NODE_E_RANGE},  /* accelerometer 3 mis_z */
        {15, 1.6, NODE_E_RANGE},   /* accelerometer 1 bias beyond the angle limit */
        {10, NAN, NODE_E_NONFINITE},
        {27, INFINITY, NODE_E_NONFINITE},
    };
    for (size_t b = 0; b < sizeof bad / sizeof bad[0]; ++b) {
        cal_term(bad[b].index, bad[b].value);
        const struct sins_can_cal_ack_t a = cal_cmd(NODE_CAL_APPLY);
        assert_int_equal(a.cal_result, bad[b].result);
        assert_int_equal(a.cal_index, bad[b].index);
        assert_int_equal(a.cal_crc, crc); /* the previous set stays in force */
        assert_true(node.applied.params.gyro_terms[0].bias_rad == (sins_real_t)v[0]);
        cal_term(bad[b].index, v[bad[b].index]); /* repaired */
    }
    uint8_t d[8] = {0};
    const struct sins_can_cal_sel_t s = {63u}; /* one past CalKeys */
    (void)sins_can_cal_sel_pack(d, &s, 8);
    const hal_can_frame_t f = frame8(SINS_CAN_CAL_SEL_FRAME_ID, d);
    deliver(&f);
    hal_can_frame_t out;
    int seen = 0;
    while (hal_fake_pop_sent(&out)) {
        if (out.id == SINS_CAN_CAL_ACK_FRAME_ID) {
            struct sins_can_cal_ack_t a;
            (void)sins_can_cal_ack_unpack(&a, out.data, 8);
            assert_int_equal(a.cal_result, NODE_E_INDEX);
            seen = 1;
        }
    }
    assert_true(seen);
    assert_int_equal(cal_cmd(77).cal_result, NODE_E_UNKNOWN);
    assert_int_equal(cal_cmd(NODE_CAL_APPLY).cal_crc, crc); /* everything repaired: same set */
}

/* An identified-like physical set (issue 13): every H +1.3 %, every kd -0.7 %, Q2 +2 %, a dry
 * friction on accelerometer 3. */
static void phys_identified(double phys[33])
{
    memcpy(phys, PHYS_DEFAULT, sizeof PHYS_DEFAULT);
    for (int i = 0; i < 3; ++i) {
        phys[5 * i + 1] *= 1.013;      /* H */
        phys[15 + 6 * i + 4] *= 0.993; /* kd */
    }
    phys[5] *= 1.02;  /* Q2 */
    phys[32] = 1e-6;  /* Qco3 */
}

static void cal_send_set(const double terms[30], const double phys[33])
{
    for (uint32_t t = 63; t-- > 0;) { /* any order */
        cal_term(t, t < 30 ? terms[t] : phys[t - 30]);
    }
}

/* Every --params key reaches the core: the physical values in the configurations, the
 * plausibility limits recomputed as the replay does after --params, the CRC over the whole set
 * (an independent table CRC), CLEAR back to the defaults. */
static void test_cal_physical_round_trip(void **state)
{
    (void)state;
    double v[30], phys[33];
    cal_set(v, 0.4);
    phys_identified(phys);
    cal_send_set(v, phys);
    struct sins_can_cal_ack_t a = cal_cmd(NODE_CAL_APPLY);
    assert_int_equal(a.cal_result, NODE_OK);
    assert_int_equal(a.cal_index, NODE_CAL_NO_INDEX);
    assert_int_equal(a.cal_crc, crc_of_set(v, phys));
    assert_true(a.cal_crc != crc_of_terms(v)); /* the physical values are in the CRC */
    sins_config_t want; /* what sins_replay --params builds: the defaults, the keys, the limits */
    sins_config_default(&want);
    for (int i = 0; i < 3; ++i) {
        sins_gyro_param_t *g = &want.params.gyro[i];
        sins_accel_param_t *ac = &want.params.accel[i];
        const double *pg = &phys[5 * i], *pa = &phys[15 + 6 * i];
        g->Q = (sins_real_t)pg[0]; g->H = (sins_real_t)pg[1]; g->C = (sins_real_t)pg[2];
        g->B = (sins_real_t)pg[3]; g->b = (sins_real_t)pg[4];
        ac->m = (sins_real_t)pa[0]; ac->L = (sins_real_t)pa[1]; ac->ky = (sins_real_t)pa[2];
        ac->I = (sins_real_t)pa[3]; ac->kd = (sins_real_t)pa[4]; ac->Qco = (sins_real_t)pa[5];
    }
    sins_config_limits_from_params(&want);
    for (int c = 0; c < 2; ++c) {
        const sins_config_t *got = c ? &node.applied : &node.staged;
        assert_memory_equal(got->params.gyro, want.params.gyro, sizeof want.params.gyro);
        assert_memory_equal(got->params.accel, want.params.accel, sizeof want.params.accel);
        assert_true(got->omega_max_radps == want.omega_max_radps);
        assert_true(got->force_max_mps2 == want.force_max_mps2);
        assert_true(got->wdot_max_radps2 == want.wdot_max_radps2);
    }
    sins_config_t def;
    sins_config_default(&def);
    assert_true(node.applied.omega_max_radps != def.omega_max_radps); /* C/H changed */
    init_frames(50.0, 1000, 0);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(cmd(NODE_CMD_START), NODE_OK);
    assert_true(node.nav.cfg.params.gyro[1].H == (sins_real_t)phys[6]);
    assert_true(node.nav.cfg.params.accel[2].Qco == (sins_real_t)1e-6);
    assert_int_equal(cmd(NODE_CMD_STOP), NODE_OK);
    assert_int_equal(cal_cmd(NODE_CAL_QUERY).cal_crc, crc_of_set(v, phys));
    assert_int_equal(cal_cmd(NODE_CAL_CLEAR).cal_result, NODE_OK);
    const double zeros[30] = {0};
    assert_int_equal(cal_cmd(NODE_CAL_APPLY).cal_crc, crc_of_set(zeros, PHYS_DEFAULT));
    assert_memory_equal(node.applied.params.gyro, def.params.gyro, sizeof def.params.gyro);
    assert_true(node.applied.omega_max_radps == def.omega_max_radps);
}

/* A physical value the replay's --params check (sins_config_check) refuses is refused at APPLY
 * with its index; the previous set stays in force, in both configurations. */
static void test_cal_bad_physical_value_keeps_the_set_in_force(void **state)
{
    (void)state;
    double v[30], phys[33];
    cal_set(v, 0.9);
    phys_identified(phys);
    cal_send_set(v, phys);
    assert_int_equal(cal_cmd(NODE_CAL_APPLY).cal_result, NODE_OK);
    const uint32_t crc = crc_of_set(v, phys);
    const sins_config_t before = node.applied;
    static const struct {
        uint32_t index;
        double value;
        int result;
    } bad[] = {
        {31, 0.0, NODE_E_RANGE},         /* H1 = 0 */
        {37, -2.8, NODE_E_RANGE},        /* C2 < 0 */
        {34, -1.25e-2, NODE_E_RANGE},    /* b1 < 0 */
        {47, NAN, NODE_E_NONFINITE},     /* ky1 */
        {58, INFINITY, NODE_E_NONFINITE}, /* I3 */
        {62, -1e-9, NODE_E_RANGE},       /* Qco3 < 0 */
        {45, -30e-3, NODE_E_RANGE},      /* m1 < 0 */
#if defined(SINS_REAL_FLOAT) && SINS_REAL_FLOAT
        {40, 1e300, NODE_E_RANGE},       /* B3: infinite as the core's float */
        {49, 1e-50, NODE_E_RANGE},       /* kd1: zero as the core's float */
#endif
    };
    for (size_t b = 0; b < sizeof bad / sizeof bad[0]; ++b) {
        cal_term(bad[b].index, bad[b].value);
        const struct sins_can_cal_ack_t a = cal_cmd(NODE_CAL_APPLY);
        assert_int_equal(a.cal_result, bad[b].result);
        assert_int_equal(a.cal_index, bad[b].index);
        assert_int_equal(a.cal_crc, crc); /* the previous set stays in force */
        assert_memory_equal(&node.applied.params, &before.params, sizeof before.params);
        assert_memory_equal(&node.staged.params, &before.params, sizeof before.params);
        assert_true(node.applied.omega_max_radps == before.omega_max_radps);
        cal_term(bad[b].index, phys[bad[b].index - 30]); /* repaired */
    }
    /* and a bad term with good physical values: nothing of the set moves */
    cal_term(6, -1.0);
    phys[1] = 0.3;
    cal_term(31, phys[1]);
    const struct sins_can_cal_ack_t a = cal_cmd(NODE_CAL_APPLY);
    assert_int_equal(a.cal_result, NODE_E_RANGE);
    assert_int_equal(a.cal_index, 6u);
    assert_memory_equal(&node.applied.params, &before.params, sizeof before.params);
    init_frames(50.0, 1000, 0); /* navigating: a physical index is refused like any CAL frame */
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(cmd(NODE_CMD_START), NODE_OK);
    cal_term(31, 0.25);
    hal_can_frame_t out;
    int refused = 0;
    while (hal_fake_pop_sent(&out)) {
        if (out.id == SINS_CAN_CAL_ACK_FRAME_ID) {
            struct sins_can_cal_ack_t r;
            (void)sins_can_cal_ack_unpack(&r, out.data, 8);
            refused += r.cal_result == NODE_E_REFUSED;
        }
    }
    assert_int_equal(refused, 2);
    assert_int_equal(cal_cmd(NODE_CAL_APPLY).cal_result, NODE_E_REFUSED);
    assert_true(node.nav.cfg.params.gyro[0].H == before.params.gyro[0].H);
    assert_int_equal(cmd(NODE_CMD_STOP), NODE_OK);
    assert_int_equal(cal_cmd(NODE_CAL_QUERY).cal_crc, crc);
}

/* ---- Self-alignment (issue 14): mode transitions and refusals ------------------------------ */

/* INIT_* for an alignment (Earth gravity and rotation on, dynamic model, 1 kHz, Kharkiv) and
 * ALIGN_OPT: window seconds (0: none), optional external heading. */
static void align_frames(double seconds, int heading_given, double heading_rad, int rotation)
{
    init_frames(50.0, 1000, 0);
    uint8_t d[8] = {0};
    const struct sins_can_init_opt_t o = {0, 1000u, 2u, 1u, (uint8_t)rotation, 0u, 1u};
    (void)sins_can_init_opt_pack(d, &o, 8);
    hal_can_frame_t f = frame8(SINS_CAN_INIT_OPT_FRAME_ID, d);
    deliver(&f);
    const struct sins_can_align_opt_t a = {(uint16_t)llround(seconds / 0.01),
                                           (int32_t)llround(heading_rad / 2e-9),
                                           (uint8_t)heading_given};
    memset(d, 0, sizeof d);
    (void)sins_can_align_opt_pack(d, &a, 8);
    f = frame8(SINS_CAN_ALIGN_OPT_FRAME_ID, d);
    deliver(&f);
}

/* The static balance of the pose (3, 0, -2) deg at 50 N (sim/rest_scenarios.py rest-kharkiv),
 * quantised: inputs of a vehicle at rest. ramp: raw counts per sample added to phi_x (motion). */
static void send_rest_sample(uint32_t k, int32_t ramp)
{
    uint8_t d[8] = {0};
    const struct sins_can_sensor_gyro_t g = {-1, 0, -1, (uint8_t)(k & 15u)};
    (void)sins_can_sensor_gyro_pack(d, &g, 8);
    hal_can_frame_t f = frame8(SINS_CAN_SENSOR_GYRO_FRAME_ID, d);
    deliver(&f);
    const struct sins_can_sensor_accel_t a = {-57377 + ramp * (int32_t)k, -2043, -2694,
                                              (uint8_t)(k & 15u)};
    (void)sins_can_sensor_accel_pack(d, &a, 8);
    f = frame8(SINS_CAN_SENSOR_ACCEL_FRAME_ID, d);
    deliver(&f);
}

typedef struct {
    int have_result, status, reason, external, have_yaw;
    double heading_rad;
    uint32_t modes[4];  /* NAV_STATUS frames per nav_mode */
    int last_mode;
} align_seen_t;

static void drain_align(align_seen_t *a)
{
    hal_can_frame_t out;
    while (hal_fake_pop_sent(&out)) {
        if (out.id == SINS_CAN_NAV_STATUS_FRAME_ID) {
            struct sins_can_nav_status_t s;
            (void)sins_can_nav_status_unpack(&s, out.data, 8);
            a->modes[s.nav_mode & 3u]++;
            a->last_mode = s.nav_mode;
        } else if (out.id == SINS_CAN_ALIGN_RESULT_FRAME_ID) {
            struct sins_can_align_result_t r;
            (void)sins_can_align_result_unpack(&r, out.data, 8);
            a->have_result++;
            a->status = r.align_status;
            a->reason = r.align_reason;
            a->external = r.align_external;
        } else if (out.id == SINS_CAN_ALIGN_YAW_HEAD_FRAME_ID) {
            struct sins_can_align_yaw_head_t y;
            (void)sins_can_align_yaw_head_unpack(&y, out.data, 8);
            a->have_yaw = 1;
            a->heading_rad = (double)y.align_heading_out * 2e-9;
        }
    }
}

static void test_align_commands_and_refusals(void **state)
{
    (void)state;
    assert_int_equal(cmd(NODE_CMD_ALIGN), NODE_E_NOT_READY);
    align_frames(0.0, 0, 0.0, 1); /* no window */
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(cmd(NODE_CMD_ALIGN), NODE_E_CONFIG);
    align_frames(1.0, 0, 0.0, 0); /* Earth rotation off: no Earth rate to find */
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(cmd(NODE_CMD_ALIGN), NODE_E_CONFIG);
    align_frames(0.1, 0, 0.0, 1); /* 101 samples: fewer than 200 */
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(cmd(NODE_CMD_ALIGN), NODE_E_CONFIG);
    assert_int_equal(node.mode, NODE_STANDBY);
    align_frames(1.0, 1, 0.3, 1);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(cmd(NODE_CMD_ALIGN), NODE_OK);
    assert_int_equal(node.mode, NODE_ALIGNING);
    assert_int_equal(cmd(NODE_CMD_ALIGN), NODE_E_REFUSED);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_E_REFUSED);
    assert_int_equal(cmd(NODE_CMD_RESET), NODE_E_REFUSED);
    const uint32_t refused = node.c.refused;
    align_frames(2.0, 0, 0.0, 1); /* staging while aligning: refused */
    assert_true(node.c.refused > refused);
    assert_int_equal(cmd(NODE_CMD_STOP), NODE_OK);
    assert_int_equal(node.mode, NODE_STANDBY);
    /* START during ALIGNING: navigation on from the INIT attitude, no result */
    assert_int_equal(cmd(NODE_CMD_ALIGN), NODE_OK);
    align_seen_t a;
    memset(&a, 0, sizeof a);
    for (uint32_t k = 0; k < 20u; ++k) {
        send_rest_sample(k, 0);
    }
    drain_align(&a);
    assert_int_equal(a.last_mode, NODE_ALIGNING);
    assert_int_equal(cmd(NODE_CMD_START), NODE_OK);
    assert_int_equal(node.mode, NODE_NAVIGATING);
    for (uint32_t k = 20u; k < 1200u; ++k) {
        send_rest_sample(k, 0);
    }
    drain_align(&a);
    assert_int_equal(a.have_result, 0);
    assert_int_equal(a.last_mode, NODE_NAVIGATING);
    assert_int_equal(cmd(NODE_CMD_ALIGN), NODE_E_REFUSED); /* while NAVIGATING */
}

/* ALIGNING over the window (nav_mode 2), NAVIGATING from its last sample with the result. */
static void run_align(double heading, int given, int32_t ramp, align_seen_t *a)
{
    align_frames(1.0, given, heading, 1);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(cmd(NODE_CMD_ALIGN), NODE_OK);
    memset(a, 0, sizeof *a);
    for (uint32_t k = 0; k < 1100u; ++k) {
        send_rest_sample(k, ramp);
        drain_align(a);
    }
}

static void test_align_external_heading_then_navigates(void **state)
{
    (void)state;
    align_seen_t a;
    run_align(0.3, 1, 0, &a);
    assert_int_equal(a.have_result, 1);
    assert_int_equal(a.status, 0);
    assert_int_equal(a.external, 1);
    assert_true(a.have_yaw);
    assert_true(fabs(a.heading_rad - 0.3) < 1e-6);
    assert_int_equal(a.modes[NODE_ALIGNING], 1000u); /* samples 0 .. 999; 1000 is the window end */
    assert_int_equal(node.mode, NODE_NAVIGATING);
    assert_int_equal(a.last_mode, NODE_NAVIGATING);
    /* the node's attitude is the aligned one: heading of body X about the plumb line */
    assert_int_equal(cmd(NODE_CMD_ALIGN), NODE_E_REFUSED);
}

static void test_align_quantised_is_uncertain(void **state)
{
    (void)state;
    align_seen_t a;
    run_align(0.0, 0, 0, &a); /* constant quantised angles: no dither, azimuth unresolved */
    assert_int_equal(a.have_result, 1);
    assert_int_equal(a.status, 1);
    assert_false(a.have_yaw);
    assert_int_equal(node.mode, NODE_STANDBY);
}

static void test_align_motion_is_refused(void **state)
{
    (void)state;
    align_seen_t a;
    run_align(0.3, 1, 20, &a); /* phi_x ramps by 0.076 rad over the window */
    assert_int_equal(a.have_result, 1);
    assert_int_equal(a.status, 2);
    assert_int_equal(a.reason, 2); /* ACCELERATION */
    assert_int_equal(node.mode, NODE_STANDBY);
}

/* The node's filters pass every frame the node takes (the PLANT frames of the DBC) and none
 * the node sends; with them set, the port drops a foreign ID and HEALTH_A counts it as unknown,
 * and the port's RX overflows reach HEALTH_C. */
static int filters_pass(const hal_can_filter_t *f, uint32_t n, uint32_t id)
{
    for (uint32_t i = 0; i < n; ++i) {
        if ((id & f[i].mask) == (f[i].id & f[i].mask)) {
            return 1;
        }
    }
    return 0;
}

static void test_filters_and_port_counters_reach_health(void **state)
{
    (void)state;
    hal_can_filter_t filt[HAL_CAN_FILTERS_MAX];
    const uint32_t nf = node_rx_filters(filt, HAL_CAN_FILTERS_MAX);
    assert_true(nf >= 1u && nf <= HAL_CAN_FILTERS_MAX);
    assert_int_equal(node_rx_filters(filt, 1u), 0u); /* too little room: none */
    (void)node_rx_filters(filt, HAL_CAN_FILTERS_MAX);
    const uint32_t takes[] = {SINS_CAN_CMD_FRAME_ID, SINS_CAN_INIT_LATLON_FRAME_ID,
                              SINS_CAN_INIT_ALT_AZ_FRAME_ID, SINS_CAN_INIT_ATT_FRAME_ID,
                              SINS_CAN_INIT_OPT_FRAME_ID, SINS_CAN_INIT_VXY_FRAME_ID,
                              SINS_CAN_INIT_VZ_FRAME_ID, SINS_CAN_SENSOR_GYRO_FRAME_ID,
                              SINS_CAN_SENSOR_ACCEL_FRAME_ID, SINS_CAN_CAL_SEL_FRAME_ID,
                              SINS_CAN_CAL_VALUE_FRAME_ID, SINS_CAN_CAL_CMD_FRAME_ID};
    const uint32_t sends[] = {SINS_CAN_CMD_ACK_FRAME_ID, SINS_CAN_CAL_ACK_FRAME_ID, SINS_CAN_NAV_RATE_FRAME_ID,
                              SINS_CAN_NAV_FORCE_FRAME_ID, SINS_CAN_NAV_ATT_FRAME_ID,
                              SINS_CAN_NAV_YAW_H_FRAME_ID, SINS_CAN_NAV_VXY_FRAME_ID,
                              SINS_CAN_NAV_VZ_FRAME_ID, SINS_CAN_NAV_XY_FRAME_ID,
                              SINS_CAN_NAV_Z_FRAME_ID, SINS_CAN_NAV_LATLON_FRAME_ID,
                              SINS_CAN_NAV_STATUS_FRAME_ID, SINS_CAN_HEALTH_A_FRAME_ID,
                              SINS_CAN_HEALTH_B_FRAME_ID, SINS_CAN_HEALTH_C_FRAME_ID,
                              SINS_CAN_NODE_EVENT_FRAME_ID};
    for (size_t i = 0; i < sizeof takes / sizeof takes[0]; ++i) {
        assert_true(filters_pass(filt, nf, takes[i]));
    }
    for (size_t i = 0; i < sizeof sends / sizeof sends[0]; ++i) {
        assert_false(filters_pass(filt, nf, sends[i]));
    }
    assert_int_equal(hal_can_set_filters(filt, nf), 0);
    assert_int_equal(hal_can_set_filters(filt, 0u), -22);
    const uint8_t z[8] = {0};
    hal_can_frame_t f = frame8(0x300u, z); /* foreign: dropped by the port, counted */
    assert_int_equal(hal_fake_inject(&f), 0);
    f = frame8(SINS_CAN_NAV_RATE_FRAME_ID, z); /* another node's output: the same */
    assert_int_equal(hal_fake_inject(&f), 0);
    hal_fake_add_rx_overflows(7u);
    (void)node_service(&node, 1000u);
    assert_int_equal(node.c.frames_rx, 0u); /* never reached the node */
    node_send_health(&node);
    hal_can_frame_t out;
    int seen = 0;
    while (hal_fake_pop_sent(&out)) {
        if (out.id == SINS_CAN_HEALTH_A_FRAME_ID) {
            struct sins_can_health_a_t a;
            (void)sins_can_health_a_unpack(&a, out.data, 8);
            assert_int_equal(a.unknown_count, 2);
            seen |= 1;
        } else if (out.id == SINS_CAN_HEALTH_C_FRAME_ID) {
            struct sins_can_health_c_t c;
            (void)sins_can_health_c_unpack(&c, out.data, 8);
            assert_int_equal(c.rx_overflow_count, 7);
            seen |= 2;
        }
    }
    assert_int_equal(seen, 3);
}

/* node_service: frames in the port's queue are taken in order at their stamps (0: at now), the
 * node's time never steps back (a clock read earlier than the last frame's stamp), and the wait
 * it returns is never negative. Lockstep: every complete sample is stepped. */
static void test_node_service_takes_the_queue_and_keeps_time(void **state)
{
    (void)state;
    init_frames(50.0, 1000, 0);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(cmd(NODE_CMD_START), NODE_OK);
    uint8_t d[8] = {0};
    for (uint32_t k = 0; k < 5u; ++k) {
        const struct sins_can_sensor_gyro_t g = {100, -50, 20, (uint8_t)(k & 15u)};
        (void)sins_can_sensor_gyro_pack(d, &g, 8);
        hal_can_frame_t f = frame8(SINS_CAN_SENSOR_GYRO_FRAME_ID, d);
        f.t_us = (k == 2u) ? 0u : 5000u + 1000u * k; /* sample 2: the port has no stamp */
        assert_int_equal(hal_fake_inject(&f), 0);
        const struct sins_can_sensor_accel_t a = {-57870, 0, 0, (uint8_t)(k & 15u)};
        (void)sins_can_sensor_accel_pack(d, &a, 8);
        f = frame8(SINS_CAN_SENSOR_ACCEL_FRAME_ID, d);
        f.t_us = (k == 2u) ? 0u : 5000u + 1000u * k;
        assert_int_equal(hal_fake_inject(&f), 0);
    }
    const int64_t w = node_service(&node, 3000u); /* a clock behind the stamps */
    assert_true(w >= 0);
    assert_true(node.t_service_us >= 9000u); /* the last stamp, not the earlier now */
    uint32_t next = 0u;
    assert_int_equal(drain_status(&next), 4); /* 5 samples, the first solution after two */
    assert_true(node_service(&node, 0u) >= 0); /* a clock stepped back to 0 */
    assert_true(node.t_service_us >= 9000u);
    assert_int_equal(node.c.missing, 0u);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_commands_and_refusals, setup),
        cmocka_unit_test_setup(test_lockstep_one_solution_per_sample, setup),
        cmocka_unit_test_setup(test_faults_are_counted, setup),
        cmocka_unit_test_setup(test_realtime_missing_and_late, setup),
        cmocka_unit_test_setup(test_realtime_host_stall_is_an_overrun, setup),
        cmocka_unit_test_setup(test_realtime_lost_first_samples_keep_the_names, setup),
        cmocka_unit_test_setup(test_realtime_silence_propagates_and_flags, setup),
        cmocka_unit_test_setup(test_realtime_wrapped_sequence_is_late, setup),
        cmocka_unit_test_setup(test_realtime_frames_delivered_late_keep_their_sample, setup),
        cmocka_unit_test_setup(test_realtime_late_stamp_names_its_sample_up_to_14_periods, setup),
        cmocka_unit_test_setup(test_realtime_ticks_do_not_drift, setup),
        cmocka_unit_test_setup(test_staged_timing_waits_for_apply, setup),
        cmocka_unit_test_setup(test_gaps_never_relabel_a_sample, setup),
        cmocka_unit_test_setup(test_realtime_future_stamp_is_ignored, setup),
        cmocka_unit_test_setup(test_saturated_values_are_flagged, setup),
        cmocka_unit_test_setup(test_realtime_clock_near_zero, setup),
        cmocka_unit_test_setup(test_linux_stamps_survive_a_wall_clock_step, setup),
        cmocka_unit_test_setup(test_sample_index_wraps_on_the_wire, setup),
        cmocka_unit_test_setup(test_cal_round_trip, setup),
        cmocka_unit_test_setup(test_cal_refused_while_navigating, setup),
        cmocka_unit_test_setup(test_cal_bad_values_keep_the_set_in_force, setup),
        cmocka_unit_test_setup(test_cal_overflowing_limits_are_refused, setup),
        cmocka_unit_test_setup(test_start_refused_when_the_core_refuses, setup),
        cmocka_unit_test_setup(test_cal_physical_round_trip, setup),
        cmocka_unit_test_setup(test_cal_bad_physical_value_keeps_the_set_in_force, setup),
        cmocka_unit_test_setup(test_align_commands_and_refusals, setup),
        cmocka_unit_test_setup(test_align_external_heading_then_navigates, setup),
        cmocka_unit_test_setup(test_align_quantised_is_uncertain, setup),
        cmocka_unit_test_setup(test_align_motion_is_refused, setup),
        cmocka_unit_test_setup(test_filters_and_port_counters_reach_health, setup),
        cmocka_unit_test_setup(test_node_service_takes_the_queue_and_keeps_time, setup),
    };
    return cmocka_run_group_tests_name("node_" SINS_REAL_NAME, tests, NULL, NULL);
}
