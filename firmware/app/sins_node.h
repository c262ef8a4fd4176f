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

/* ALIGNING (issue 14, docs/alignment.md): CMD ALIGN from STANDBY; the node steps and sends its
 * solutions as in NAVIGATING (nav_mode ALIGNING: the core's SINS_ST_ALIGNING bit 10 is not on
 * the wire) and aligns over the ALIGN_OPT window; the window's last solution starts navigation
 * from the aligned attitude (NAVIGATING). START while ALIGNING ends the alignment without a
 * result: navigation goes on from the INIT attitude. A refusal, or `uncertain` without an
 * external heading, returns to STANDBY after the ALIGN_* result frames. */
typedef enum { NODE_STANDBY = 0, NODE_NAVIGATING = 1, NODE_ALIGNING = 2 } node_mode_t;

/* Command codes of the CMD frame and results of CMD_ACK. */
#define NODE_CMD_START 1u
#define NODE_CMD_STOP 2u
#define NODE_CMD_RESET 3u
#define NODE_CMD_INIT_APPLY 4u
#define NODE_CMD_ALIGN 5u      /* STANDBY -> ALIGNING (after INIT_APPLY with a window) */
#define NODE_CMD_INIT_FRAME 16u /* in CMD_ACK only: an INIT_* frame was refused */
#define NODE_OK 0
#define NODE_E_CONFIG (-1)  /* INIT_APPLY: a value out of range (lat, rate, model, ...) */
#define NODE_E_REFUSED (-2) /* not allowed in this mode (re-init or reset while NAVIGATING) */
#define NODE_E_NOT_READY (-3) /* START before a successful INIT_APPLY */
#define NODE_E_UNKNOWN (-4) /* unknown command code */

/* node_flags of NAV_STATUS */
#define NODE_FLAG_MISSING 1u
#define NODE_FLAG_LATE 2u
#define NODE_FLAG_OVERRUN 4u
#define NODE_FLAG_SATURATED 8u /* a value of this set clipped to its DBC range (or not finite) */

/* event_code of NODE_EVENT */
#define NODE_EVENT_MISSING 1u /* a sample stepped without its frames (event_sample: its index) */
#define NODE_EVENT_LATE 2u    /* a frame of a sample already stepped as missing */
#define NODE_EVENT_OVERRUN 3u /* the node woke > NODE_RT_SLIP periods late */
#define NODE_EVENT_BREAK 4u   /* lockstep: the stream jumped (event_sample: the first sample not
                               * received); the node stopped (STANDBY), see on_sensor */
#define NODE_EVENT_FUTURE 5u  /* real time: a frame stamped after the HAL clock's now, ignored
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
#define NODE_SLOTS 8u
#define NODE_RT_DELAY 6u
#define NODE_RT_SLIP 2u
#define NODE_RT_EARLY 2u /* no sender is this many periods ahead of a sample's tick */
/* A real-time frame stamped more than NODE_RT_FUTURE periods after the HAL clock's now
 * (hal_time_now_us, the clock the stamps are on) cannot have arrived yet: counted (future,
 * NODE_EVENT_FUTURE) and ignored, the schedule untouched. Taken for a sample, one frame stamped
 * 1 s ahead stepped 256 samples missing and made every later on-time frame late. */
#define NODE_RT_FUTURE 2u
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
    uint32_t k_next;         /* index of the sample to step next */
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
} sins_node_t;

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
#define NODE_E_BUS_LOAD (-5)
#define NODE_SET_FRAMES 10u
#define NODE_HEALTH_FRAMES 3u /* HEALTH_A, HEALTH_B, HEALTH_C every HEALTH_EVERY sets */
#define NODE_FRAME_BITS_MAX 135u

/* Sets the bus INIT_APPLY checks against (node_init: bitrate 0, no limit). */
void node_set_bus(sins_node_t *n, uint32_t bitrate_bps, uint32_t load_max_pct);

#endif /* SINS_NODE_H */
