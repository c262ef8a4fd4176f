/*
 * sins_node.h - the navigation node: CAN protocol (firmware/proto/sins.dbc), mode state machine
 * STANDBY -> NAVIGATING, sample assembly from the two sensor frames, the fixed-rate step, output
 * decimation and health counters. Knows only the HAL contract (hal_can.h, hal_time.h); all state
 * lives in the caller's sins_node_t, time is injected.
 */
#ifndef SINS_NODE_H
#define SINS_NODE_H

#include <stdint.h>

#include "hal_can.h"
#include "sins.h"
#include "sins_align.h"
#include "sins_can.h"   /* the DBC's value tables: *_CHOICE */
#include "sins_proto.h" /* the DBC's scales and node constants (tools/gen_proto.py) */

/* ALIGNING (issue 14, docs/alignment.md): CMD ALIGN from STANDBY; the node steps and sends its
 * solutions as in NAVIGATING (nav_mode ALIGNING: the core's SINS_ST_ALIGNING bit 10 is not on
 * the wire) and aligns over the ALIGN_OPT window; the window's last solution starts navigation
 * from the aligned attitude (NAVIGATING). START while ALIGNING ends the alignment without a
 * result: navigation goes on from the INIT attitude. A refusal, or `uncertain` without an
 * external heading, returns to STANDBY after the ALIGN_* result frames. */
typedef enum { NODE_STANDBY = 0, NODE_NAVIGATING = 1, NODE_ALIGNING = 2 } node_mode_t;

/* Command codes of the CMD frame and results of CMD_ACK: the DBC's value tables (VAL_ 128
 * command, VAL_ 144 ack_command / ack_result), by the names the node's code uses. */
#define NODE_CMD_START SINS_CAN_CMD_COMMAND_START_CHOICE
#define NODE_CMD_STOP SINS_CAN_CMD_COMMAND_STOP_CHOICE
#define NODE_CMD_RESET SINS_CAN_CMD_COMMAND_RESET_CHOICE
#define NODE_CMD_INIT_APPLY SINS_CAN_CMD_COMMAND_INIT_APPLY_CHOICE
#define NODE_CMD_ALIGN SINS_CAN_CMD_COMMAND_ALIGN_CHOICE /* STANDBY -> ALIGNING (issue 14) */
/* in CMD_ACK only: an INIT_* frame was refused */
#define NODE_CMD_INIT_FRAME SINS_CAN_CMD_ACK_ACK_COMMAND_INIT_FRAME_CHOICE
#define NODE_OK SINS_CAN_CMD_ACK_ACK_RESULT_OK_CHOICE
/* INIT_APPLY: a value out of range (lat, rate, model, ...); START, ALIGN, RESET: the core
 * (sins_init) refuses the configuration in force, the node stays in STANDBY */
#define NODE_E_CONFIG SINS_CAN_CMD_ACK_ACK_RESULT_E_CONFIG_CHOICE
/* not allowed in this mode (re-init or reset while NAVIGATING) */
#define NODE_E_REFUSED SINS_CAN_CMD_ACK_ACK_RESULT_E_REFUSED_CHOICE
#define NODE_E_NOT_READY SINS_CAN_CMD_ACK_ACK_RESULT_E_NOT_READY_CHOICE /* START before INIT_APPLY */
#define NODE_E_UNKNOWN SINS_CAN_CMD_ACK_ACK_RESULT_E_UNKNOWN_CHOICE     /* unknown command code */

/* node_flags of NAV_STATUS (VAL_ 527 node_flags) */
#define NODE_FLAG_MISSING SINS_CAN_NAV_STATUS_NODE_FLAGS_MISSING_CHOICE
#define NODE_FLAG_LATE SINS_CAN_NAV_STATUS_NODE_FLAGS_LATE_CHOICE
#define NODE_FLAG_OVERRUN SINS_CAN_NAV_STATUS_NODE_FLAGS_OVERRUN_CHOICE
/* a value of this set clipped to its DBC range (or not finite) */
#define NODE_FLAG_SATURATED SINS_CAN_NAV_STATUS_NODE_FLAGS_SATURATED_CHOICE

/* event_code of NODE_EVENT (VAL_ 530 event_code) */
#define NODE_EVENT_MISSING SINS_CAN_NODE_EVENT_EVENT_CODE_SAMPLE_MISSING_CHOICE /* a sample stepped without its frames (event_sample: its index) */
#define NODE_EVENT_LATE SINS_CAN_NODE_EVENT_EVENT_CODE_FRAME_LATE_CHOICE /* a frame of a sample already stepped as missing */
#define NODE_EVENT_OVERRUN SINS_CAN_NODE_EVENT_EVENT_CODE_OVERRUN_CHOICE /* the node woke > NODE_RT_SLIP periods late */
#define NODE_EVENT_BREAK SINS_CAN_NODE_EVENT_EVENT_CODE_STREAM_BREAK_CHOICE /* lockstep: the stream jumped (event_sample: the first sample not
                               * received); the node stopped (STANDBY), see on_sensor */
#define NODE_EVENT_FUTURE SINS_CAN_NODE_EVENT_EVENT_CODE_FRAME_FUTURE_CHOICE /* real time: a frame stamped after the HAL clock's now, ignored
                               * (event_sample: the next sample to step) */

typedef struct {
    uint32_t frames_rx;
    uint32_t dup;       /* a sensor frame already received for its sample */
    uint32_t ooo;       /* a sensor frame for a sample other than the current or the next */
    uint32_t wrong_dlc; /* a known ID with a DLC other than 8 */
    uint32_t unknown;   /* an ID the node does not receive */
    uint32_t missing;   /* samples stepped without their frames (propagated with the last rates) */
    uint32_t late;      /* real-time mode: a frame of a sample already stepped */
    uint32_t rejected;  /* out-of-range angles (the core's input_rejected) */
    uint32_t refused;   /* commands and INIT frames refused */
    uint32_t overrun;   /* real-time mode: the node woke > NODE_RT_SLIP periods late */
    uint32_t tx_errors;
    uint32_t solutions;
    uint32_t saturated; /* solution sets sent with a value clipped to its DBC range (HEALTH_C) */
    uint32_t future;    /* real time: frames stamped beyond NODE_RT_FUTURE periods after now */
    uint32_t breaks;    /* lockstep: stream breaks (a whole sample lost or a jump) */
} node_counters_t;

/* Sample buffer: in lockstep the 4-bit sequence number of the sensor frames tells NODE_SLOTS
 * samples ahead from NODE_SLOTS behind. In real time the node steps sample k at its tick
 * (t0 + k/rate; the first sensor frame after START, of sample seq, is stamped at t0 + seq/rate)
 * or when it completes after that; it is stepped as missing NODE_RT_DELAY periods
 * after its tick (the jitter budget). A real-time frame's sample is the one with its sequence
 * number among the 16 whose ticks come before its arrival stamp + NODE_RT_EARLY periods: a frame
 * stamped on time keeps its sample however late it is read, one stamped 14 or more periods late
 * aliases (a sender must drop a sample it cannot send in time rather than send it stale). A node
 * woken more than NODE_RT_SLIP periods after the time it asked for counts an overrun (flag and
 * NODE_EVENT). */
/* The numbers are the DBC's database attributes (Node*), which the rig reads too. */
#define NODE_SLOTS SINS_NODE_SLOTS
#define NODE_RT_DELAY SINS_NODE_RT_DELAY
#define NODE_RT_SLIP SINS_NODE_RT_SLIP
#define NODE_RT_EARLY SINS_NODE_RT_EARLY /* no sender is this many periods ahead of a tick */
/* A real-time frame stamped more than NODE_RT_FUTURE periods after the HAL clock's now
 * (hal_time_now_us, the clock the stamps are on) cannot have arrived yet: counted (future,
 * NODE_EVENT_FUTURE) and ignored, the schedule untouched. Taken for a sample, one frame stamped
 * 1 s ahead stepped 256 samples missing and made every later on-time frame late. */
#define NODE_RT_FUTURE SINS_NODE_RT_FUTURE
/* Internal times are the caller's plus NODE_T_BIAS_US, so that sample 0's tick, up to 15
 * periods (300 ms at 50 Hz) before the first frame, exists when that frame comes right after
 * the clock's origin (an MCU just after boot): clamped to 0 it named the stream wrongly (30
 * samples missing, 70 late). */
#define NODE_T_BIAS_US 1000000u
/* Lockstep names a sample by its 4-bit sequence number alone (no clock): the current sample and
 * the next can be in flight, and one frame of the sample just stepped may come again (a
 * duplicate). Any other complete sample (both frames, with one sequence number) means whole
 * samples were lost, and how many is known only modulo 16 (a gap of 2 and one of 18 look
 * alike), as is a whole sample lost before a complete next one: the node does not guess, it
 * reports a stream break (NODE_EVENT_BREAK, HEALTH_C), sends its health and goes to STANDBY
 * (START begins a new run). A gap of a multiple of 16 whole samples is invisible to the
 * sequence number: a lockstep sender must wait for the node (as sim/hil_bus.py does) or run in
 * real time, where the arrival stamps name every sample. */
/* Frames received of the last NODE_PAST stepped samples: a frame for one of them is told a
 * duplicate (its frame was in) from a late one (stepped missing) up to NODE_PAST periods on. */
#define NODE_PAST 64u

typedef struct {
    uint8_t have;       /* bit0 gyro frame, bit1 accel frame */
    sins_real_t beta[3];
    sins_real_t phi[3];
} node_slot_t;

/* ALIGN_OPT: staged, applied with INIT_APPLY. */
typedef struct {
    double seconds;          /* 0: no alignment configured (ALIGN answers E_CONFIG) */
    int heading_given;
    double heading_rad;
} node_align_opt_t;

/* How the node runs a configuration (INIT_OPT): staged with the core's, applied with it. */
typedef struct {
    int realtime;            /* 0 lockstep: step when a sample is complete; 1 on the tick */
    uint32_t decimate;       /* send every N-th solution */
} node_timing_t;

/* Calibration set (CAL_SEL, CAL_VALUE, CAL_CMD -> CAL_ACK; docs/calibration.md, docs/can.md):
 * NODE_CAL_SET binary64 values (the rig's values bit for bit) in the order of the DBC's CalKeys,
 * the replay's --params keys. 0..29 the instrument terms, index 15 k + 5 i + j for kind k (0 gyro,
 * 1 accelerometer), instrument i = 0..2 and j = 0 bias, 1 scale, 2..4 mis_x, mis_y, mis_z;
 * 30 + 5 i + j the gyro's Q, H, C, B, b; 45 + 6 i + j the accelerometer's m, L, ky, I, kd, Qco.
 * CAL_VALUE stages a value, CAL_CMD APPLY checks the whole staged set and, if every value is
 * finite and in range (terms: |bias| < angle_max_rad, |scale| < 0.5, |mis| < 0.1 rad; physical
 * values: what sins_config_check accepts with the plausibility limits the new parameters imply,
 * as the replay checks --params; C/H or C/B overflowing is E_RANGE naming the index at which the
 * staged values, taken in order, first fail), puts it in force (the staged and applied
 * configurations, the plausibility limits from the new parameters as the replay's: the next
 * START or RESET navigates with it); else the previous set and its limits stay in force.
 * Every CAL frame is refused outside STANDBY. CLEAR stages the defaults (terms zero, physical
 * values sins_defaults.h's). CAL_ACK carries the CRC-32 (zlib's) of the NODE_CAL_SET values in
 * force as little-endian binary64. */
#define NODE_CAL_TERMS SINS_NODE_CAL_TERMS
#define NODE_CAL_SET SINS_NODE_CAL_SET
#define NODE_CAL_APPLY SINS_CAN_CAL_CMD_CAL_COMMAND_APPLY_CHOICE
#define NODE_CAL_CLEAR SINS_CAN_CAL_CMD_CAL_COMMAND_CLEAR_CHOICE
#define NODE_CAL_QUERY SINS_CAN_CAL_CMD_CAL_COMMAND_QUERY_CHOICE
/* in CAL_ACK only: a CAL_SEL or CAL_VALUE frame was refused */
#define NODE_CAL_FRAME SINS_CAN_CAL_ACK_CAL_ACK_COMMAND_CAL_FRAME_CHOICE
#define NODE_CAL_NO_INDEX 255u
/* CAL_CMD APPLY: a term out of its range (cal_index names it), a term not finite; CAL_SEL: an
 * index beyond NODE_CAL_SET - 1 (OK, E_REFUSED and E_UNKNOWN as CMD_ACK's: test_dbc checks the tables) */
#define NODE_E_RANGE SINS_CAN_CAL_ACK_CAL_RESULT_E_RANGE_CHOICE
#define NODE_E_NONFINITE SINS_CAN_CAL_ACK_CAL_RESULT_E_NONFINITE_CHOICE
#define NODE_E_INDEX SINS_CAN_CAL_ACK_CAL_RESULT_E_INDEX_CHOICE


typedef struct {
    uint8_t sel;                     /* the term the next CAL_VALUE sets */
    double staged[NODE_CAL_SET];     /* from CAL_VALUE frames (defaults at power-up, CLEAR) */
    uint32_t applied_crc;            /* node_cal_crc of the set in force (the set itself is in
                                      * the applied configuration: only its CRC is read) */
} node_cal_t;

/* CRC-32 (IEEE 802.3, zlib.crc32) of the set as NODE_CAL_SET little-endian binary64. Cost: 4032
 * bit steps. */
uint32_t node_cal_crc(const double set[NODE_CAL_SET]);

/* The default set (power-up, CLEAR): terms zero, physical values sins_defaults.h's. */
void node_cal_defaults(double set[NODE_CAL_SET]);

typedef struct {
    node_mode_t mode;
    int configured;          /* a successful INIT_APPLY since power-up */
    int realtime;            /* applied: see node_timing_t */
    uint32_t decimate;
    uint32_t rate_hz;        /* applied: 1 / dt of the core's configuration */
    node_timing_t staged_timing;
    sins_config_t staged;    /* built from INIT_* frames */
    sins_config_t applied;
    sins_state_t nav;
    node_align_opt_t staged_align, applied_align;
    sins_align_t align;      /* the alignment in progress (ALIGNING) */
    sins_align_result_t align_res;
    uint64_t align_k_end;    /* the sample index of the window's last sample */
    int align_done;          /* the window is complete, align_res holds the result */
    uint64_t k_next;         /* index of the sample to step next (64 bits, as the core's k) */
    node_slot_t slot[NODE_SLOTS];  /* samples k_next .. k_next + NODE_SLOTS - 1, by index mod */
    uint8_t past_have[NODE_PAST];  /* frames received of the last stepped samples, by index mod */
    uint8_t off_seq;         /* lockstep: the frames off the stream lately, of one sample */
    uint8_t off_have;
    uint32_t late_this_step;
    uint32_t overrun_this_step;
    uint64_t period_us;      /* 1 s / rate_hz, rounded down (deadlines, slack) */
    uint64_t t_tick_us;      /* real time: when sample k_next is due, t0 + k_next s / rate_hz */
    uint32_t tick_rem;       /* real time: what t_tick_us rounds off, in 1/rate_hz us */
    uint64_t t_wake_us;      /* real time: the wake-up time node_on_tick last asked for */
    int ticking;
    node_counters_t c;
    uint32_t bus_bitrate_bps;  /* the bus the node is on (node_set_bus); 0: no limit */
    uint32_t bus_load_max_pct; /* real time: the highest worst-case bus load INIT_APPLY accepts */
    uint64_t t_service_us;     /* node_service: the latest time taken (never steps back) */
    hal_can_frame_t rx;        /* node_service: the frame being taken in (off the stack) */
    hal_can_stats_t port;      /* the port's counters at the last HEALTH (hal_can_stats) */
    sins_sample_t step_in;     /* the sample being stepped (off the stack) */
    sins_solution_t step_out;  /* its solution (off the stack) */
    node_cal_t cal;            /* calibration set (CAL_* frames) */
} sins_node_t;

/* Call order. node_rx_filters -> hal_can_set_filters -> hal_can_open -> node_init ->
 * node_set_bus, then node_service in a loop with hal_can_wait between the passes:
 *
 *     for (;;) {
 *         const int64_t wait_us = node_service(&node, hal_time_now_us());
 *         if (wait_us < 0 || hal_can_wait(wait_us) < 0) break;   (the bus is gone)
 *     }
 *     node_send_health(&node); hal_can_close();
 *
 * What is sent synchronously (hal_can_send from within the call, never queued for later):
 * node_on_frame / node_service send CMD_ACK for a command (then HEALTH_A/B/C after STOP), the
 * output set NAV_* + NAV_STATUS of each solution stepped (every decimate-th), HEALTH_A/B/C every
 * NODE_HEALTH_EVERY solutions and at a stream break, and NODE_EVENT at each timing fault.
 * node_on_tick sends the sets (and events) of the samples it steps. Nothing is sent otherwise:
 * the node has no timer of its own; its time is the t_us of these calls. */

/* Writes the acceptance filters of the frames the node receives (CMD, INIT_*, SENSOR_*: the
 * DBC's PLANT frames) into out[0..max); returns how many (2; 0 if max < 2). */
uint32_t node_rx_filters(hal_can_filter_t *out, uint32_t max);

/* One pass of the loop at the HAL clock's now_us: takes in every frame the port has queued
 * (hal_can_recv without waiting), each at its arrival stamp after the ticks due before it, then
 * steps what is due at now_us. Time: a stamp of 0 (the port has none) is taken as now_us, and
 * the node's time never steps back (a frame stamped before the last one, or a clock that stepped
 * back, is taken at the latest time seen). Returns how long the caller may wait for a frame
 * before the next pass (us, >= 0; 100 ms when nothing is due), or the negative hal_can_recv
 * code when the port failed. Reads the queue first and the clock's time after, so that no stall
 * of the caller turns a frame queued before now_us into a missing sample. */
int64_t node_service(sins_node_t *n, uint64_t now_us);

/* Power-up: STANDBY, defaults staged (sins_config_default), nothing configured. */
void node_init(sins_node_t *n);

/* One received frame at time t_us. Cost: O(1), plus one navigation step (and its output set of
 * 9 + 1 frames) when the frame completes a sample in lockstep mode. */
void node_on_frame(sins_node_t *n, const hal_can_frame_t *f, uint64_t t_us);

/* Real-time mode: steps every sample that is due at t_us (missing ones propagated) and checks the
 * node's own lateness. Returns when to call again (UINT64_MAX when not ticking). Cost: O(1)
 * plus up to 64 navigation steps and their output sets. */
uint64_t node_on_tick(sins_node_t *n, uint64_t t_us);

/* Sends HEALTH_A, HEALTH_B and HEALTH_C now (HEALTH_C last). */
void node_send_health(sins_node_t *n);

/* Bus load. In real time the bus carries per sample the 2 sensor frames, per solution set (every
 * decimate-th sample) NODE_SET_FRAMES, per 100 sets HEALTH_A/B/C; each an 8-byte frame with an
 * 11-bit ID: 111 bits, NODE_FRAME_BITS_MAX with the worst case of 24 stuff bits. INIT_APPLY of a
 * real-time configuration whose worst-case load exceeds bus_load_max_pct of bus_bitrate_bps is
 * refused (NODE_E_BUS_LOAD): a full set every sample at 1 kHz is 162 % of 1 Mbit/s. Lockstep is
 * never refused (the plant waits for each set, the bus sets the pace). sim/busload.py computes
 * the same figures from the DBC. */
#define NODE_E_BUS_LOAD SINS_CAN_CMD_ACK_ACK_RESULT_E_BUS_LOAD_CHOICE
#define NODE_SET_FRAMES SINS_NODE_SET_FRAMES /* the DBC's NODE frames of cycle 1 */
#define NODE_HEALTH_FRAMES SINS_NODE_HEALTH_FRAMES /* HEALTH_A/B/C every NODE_HEALTH_EVERY sets */
#define NODE_HEALTH_EVERY SINS_NODE_HEALTH_EVERY
#define NODE_FRAME_BITS_MAX SINS_NODE_FRAME_BITS_MAX

/* Sets the bus INIT_APPLY checks against (node_init: bitrate 0, no limit). */
void node_set_bus(sins_node_t *n, uint32_t bitrate_bps, uint32_t load_max_pct);

#endif /* SINS_NODE_H */
