/* sins_node.c - see sins_node.h. Frame layouts come from the generated sins_can.h. */
#include "sins_node.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "hal_time.h"
#include "sins_can.h"
#include "sins_defaults.h"
#include "sins_proto.h"

#define HEALTH_EVERY NODE_HEALTH_EVERY

/* Out of line where inlining would stack frames up on the MCU's budgeted stack (2048 B). */
#if defined(__GNUC__)
#define NODE_NOINLINE __attribute__((noinline))
#else
#define NODE_NOINLINE
#endif

/* (v - offset) / scale rounded to the signal's integer range [lo, hi]. A value that rounds to a limit or
 * beyond (clipped: the receiver cannot tell it from one at the limit) or is not finite (sent as
 * 0) sets *sat: the set's NAV_STATUS then carries NODE_FLAG_SATURATED. */
static int64_t q_round(double v, double scale, double offset, int64_t lo, int64_t hi, int *sat)
{
    if (!(v == v)) { /* NaN: never on the wire as a number */
        *sat = 1;
        return 0;
    }
    const double r = (v - offset) / scale;
    if (r >= (double)hi - 0.5) {
        *sat = 1;
        return hi;
    }
    if (r <= (double)lo + 0.5) {
        *sat = 1;
        return lo;
    }
    return (int64_t)llround(r);
}

/* The raw value of signal SIG (SINS_CAN_<MSG>_<SIG>, sins_proto.h: the DBC's scale, offset and
 * range) for the physical value v; sets sat when clipped. */
#define QS(v, SIG)                                                                             \
    ((int32_t)q_round((v), SINS_CAN_##SIG##_SCALE, SINS_CAN_##SIG##_OFFSET,                    \
                      SINS_CAN_##SIG##_RAW_MIN, SINS_CAN_##SIG##_RAW_MAX, &sat))
/* The physical value of the raw value r of signal SIG. */
#define PHYS(r, SIG) ((double)(r) * SINS_CAN_##SIG##_SCALE + SINS_CAN_##SIG##_OFFSET)

static void send(sins_node_t *n, uint32_t id, const uint8_t data[8])
{
    hal_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = id;
    f.dlc = 8u;
    memcpy(f.data, data, 8);
    if (hal_can_send(&f) != 0) {
        n->c.tx_errors++;
    }
}

static void ack(sins_node_t *n, uint32_t command, int result)
{
    struct sins_can_cmd_ack_t a = {(uint8_t)command, (int8_t)result, (uint8_t)n->mode,
                                   n->c.refused};
    uint8_t d[8] = {0};
    (void)sins_can_cmd_ack_pack(d, &a, sizeof d);
    send(n, SINS_CAN_CMD_ACK_FRAME_ID, d);
}

void node_init(sins_node_t *n)
{
    memset(n, 0, sizeof *n);
    n->mode = NODE_STANDBY;
    n->decimate = 1u;
    n->staged_timing.decimate = 1u;
    sins_config_default(&n->staged);
    n->applied = n->staged;
    node_cal_defaults(n->cal.staged);
    n->cal.applied_crc = node_cal_crc(n->cal.staged);
}

void node_send_health(sins_node_t *n)
{
    uint8_t d[8] = {0};
    hal_can_stats_t *port = &n->port; /* in the node, off the stack */
    hal_can_stats(port); /* foreign IDs the port dropped count as unknown; its RX overflows */
    const struct sins_can_health_a_t a = {(uint16_t)n->c.dup, (uint16_t)n->c.ooo,
                                          (uint16_t)n->c.wrong_dlc,
                                          (uint16_t)(n->c.unknown + port->rx_filtered)};
    (void)sins_can_health_a_pack(d, &a, sizeof d);
    send(n, SINS_CAN_HEALTH_A_FRAME_ID, d);
    const struct sins_can_health_b_t b = {(uint16_t)n->c.late, (uint16_t)n->c.rejected,
                                          (uint16_t)n->c.refused, (uint16_t)n->c.overrun};
    (void)sins_can_health_b_pack(d, &b, sizeof d);
    send(n, SINS_CAN_HEALTH_B_FRAME_ID, d);
    const struct sins_can_health_c_t c = {(uint16_t)n->c.saturated, (uint16_t)n->c.future,
                                          (uint16_t)n->c.breaks, (uint16_t)port->rx_overflows};
    memset(d, 0, sizeof d);
    (void)sins_can_health_c_pack(d, &c, sizeof d);
    send(n, SINS_CAN_HEALTH_C_FRAME_ID, d);
}

/* NODE_EVENT: one timing fault as it happens (real-time mode), so that a log names each sample
 * (by its index modulo 2^32, the DBC's field). */
static NODE_NOINLINE void send_event(sins_node_t *n, uint8_t code, uint32_t sample, uint32_t count)
{
    uint8_t d[8] = {0};
    const struct sins_can_node_event_t e = {code, sample, (uint16_t)count};
    (void)sins_can_node_event_pack(d, &e, sizeof d);
    send(n, SINS_CAN_NODE_EVENT_FRAME_ID, d);
}

static double accv(const sins_acc_t *a) { return (double)a->hi + (double)a->lo; }

/* The output set of one solution: nine NAV_* frames, then NAV_STATUS (the set's delimiter).
 * A value beyond its signal's DBC range goes out clipped to the limit, and that set's
 * NAV_STATUS carries NODE_FLAG_SATURATED (counted: saturated, HEALTH_C). Once a 0.8 rad gyro
 * angle sent NAV_RATE -10.48576 rad/s for the core's -13.59 with no flag. */
static NODE_NOINLINE void send_solution(sins_node_t *n, const sins_solution_t *s, uint32_t node_flags)
{
    int sat = 0;
    uint8_t d[8];
    memset(d, 0, sizeof d);
    const struct sins_can_nav_rate_t r = {QS((double)s->omega_body_radps[0], NAV_RATE_WX),
                                          QS((double)s->omega_body_radps[1], NAV_RATE_WY),
                                          QS((double)s->omega_body_radps[2], NAV_RATE_WZ)};
    (void)sins_can_nav_rate_pack(d, &r, 8);
    send(n, SINS_CAN_NAV_RATE_FRAME_ID, d);
    const struct sins_can_nav_force_t fo = {QS((double)s->W_body_mps2[0], NAV_FORCE_FX),
                                            QS((double)s->W_body_mps2[1], NAV_FORCE_FY),
                                            QS((double)s->W_body_mps2[2], NAV_FORCE_FZ)};
    (void)sins_can_nav_force_pack(d, &fo, 8);
    send(n, SINS_CAN_NAV_FORCE_FRAME_ID, d);
    const struct sins_can_nav_att_t at = {QS((double)s->pitch_rad, NAV_ATT_PITCH),
                                          QS((double)s->roll_rad, NAV_ATT_ROLL)};
    (void)sins_can_nav_att_pack(d, &at, 8);
    send(n, SINS_CAN_NAV_ATT_FRAME_ID, d);
    const struct sins_can_nav_yaw_h_t yh = {QS((double)s->yaw_rad, NAV_YAW_H_YAW),
                                            QS((double)s->h_m + (double)s->h_lo_m, NAV_YAW_H_H)};
    (void)sins_can_nav_yaw_h_pack(d, &yh, 8);
    send(n, SINS_CAN_NAV_YAW_H_FRAME_ID, d);
    const struct sins_can_nav_vxy_t vxy = {QS(accv(&s->V_launch_mps[0]), NAV_VXY_VX),
                                           QS(accv(&s->V_launch_mps[1]), NAV_VXY_VY)};
    (void)sins_can_nav_vxy_pack(d, &vxy, 8);
    send(n, SINS_CAN_NAV_VXY_FRAME_ID, d);
    const struct sins_can_nav_vz_t vz = {QS(accv(&s->V_launch_mps[2]), NAV_VZ_VZ)};
    memset(d, 0, sizeof d);
    (void)sins_can_nav_vz_pack(d, &vz, 8);
    send(n, SINS_CAN_NAV_VZ_FRAME_ID, d);
    const struct sins_can_nav_xy_t xy = {QS(accv(&s->R_launch_m[0]), NAV_XY_X),
                                         QS(accv(&s->R_launch_m[1]), NAV_XY_Y)};
    (void)sins_can_nav_xy_pack(d, &xy, 8);
    send(n, SINS_CAN_NAV_XY_FRAME_ID, d);
    const struct sins_can_nav_z_t z = {QS(accv(&s->R_launch_m[2]), NAV_Z_Z)};
    memset(d, 0, sizeof d);
    (void)sins_can_nav_z_pack(d, &z, 8);
    send(n, SINS_CAN_NAV_Z_FRAME_ID, d);
    const struct sins_can_nav_latlon_t ll = {QS((double)s->lat_rad + (double)s->lat_lo_rad,
                                                NAV_LATLON_LAT),
                                             QS((double)s->lon_rad + (double)s->lon_lo_rad,
                                                NAV_LATLON_LON)};
    (void)sins_can_nav_latlon_pack(d, &ll, 8);
    send(n, SINS_CAN_NAV_LATLON_FRAME_ID, d);
    if (sat) {
        node_flags |= NODE_FLAG_SATURATED;
        n->c.saturated++;
    }
    /* the core's 64-bit index modulo 2^32 on the wire (the rig unwraps it like a counter) */
    const struct sins_can_nav_status_t st = {(uint32_t)(s->k & 0xFFFFFFFFu), (uint8_t)n->mode,
                                             (uint8_t)(node_flags & 15u),
                                             (uint16_t)(s->status & 0x3FFu), /* SINS_ST_* bits 0-9 */
                                             (uint16_t)n->c.missing};
    (void)sins_can_nav_status_pack(d, &st, 8);
    send(n, SINS_CAN_NAV_STATUS_FRAME_ID, d);
}

static node_slot_t *slot_of(sins_node_t *n, uint64_t k) { return &n->slot[k % NODE_SLOTS]; }

/* ALIGNING: the window's solutions carry SINS_ST_ALIGNING; its last one starts navigation from
 * the aligned attitude (as sins_replay --align, bit for bit). */
static NODE_NOINLINE void align_mark(sins_node_t *n, sins_solution_t *sol)
{
    if (n->mode != NODE_ALIGNING) {
        return;
    }
    if (sol->k < n->align_k_end) {
        sol->status |= SINS_ST_ALIGNING;
    } else if (n->align_done && n->align_res.status == SINS_ALIGN_OK) {
        (void)sins_align_apply(&n->nav, &n->align_res, sol);
        n->mode = NODE_NAVIGATING;
    }
}

/* ALIGN_ATT, ALIGN_YAW_HEAD (ok only) and ALIGN_RESULT; a refusal, or `uncertain` without an
 * external heading, ends the run (STANDBY). */
NODE_NOINLINE static void send_align_result(sins_node_t *n)
{
    const sins_align_result_t *r = &n->align_res;
    int sat = 0;
    uint8_t d[8];
    memset(d, 0, sizeof d);
    const int ok = (r->status == SINS_ALIGN_OK), unc = (r->status == SINS_ALIGN_UNCERTAIN);
    const struct sins_can_align_att_t at = {
        QS(ok ? r->pitch_rad : (unc ? r->level_pitch_rad : 0.0), ALIGN_ATT_ALIGN_PITCH),
        QS(ok ? r->roll_rad : (unc ? r->level_roll_rad : 0.0), ALIGN_ATT_ALIGN_ROLL)};
    (void)sins_can_align_att_pack(d, &at, 8);
    send(n, SINS_CAN_ALIGN_ATT_FRAME_ID, d);
    if (ok) {
        const struct sins_can_align_yaw_head_t yh = {
            QS(r->yaw_rad, ALIGN_YAW_HEAD_ALIGN_YAW),
            QS(r->heading_rad, ALIGN_YAW_HEAD_ALIGN_HEADING_OUT)};
        (void)sins_can_align_yaw_head_pack(d, &yh, 8);
        send(n, SINS_CAN_ALIGN_YAW_HEAD_FRAME_ID, d);
    }
    const int refused = (r->status == SINS_ALIGN_REFUSED), ext = (r->sigma_azimuth_rad < 0.0);
    const struct sins_can_align_result_t res = {
        (uint8_t)r->status, (uint8_t)r->reason, (uint8_t)(r->external_heading ? 1 : 0),
        (uint8_t)(r->still ? 1 : 0),
        (uint16_t)QS(refused ? 0.0 : r->sigma_level_rad, ALIGN_RESULT_ALIGN_SIGMA_LEVEL),
        (uint16_t)(ext ? SINS_CAN_ALIGN_RESULT_ALIGN_SIGMA_AZIMUTH_RAW_MAX /* none */
                       : QS(refused ? 0.0 : r->sigma_azimuth_rad,
                            ALIGN_RESULT_ALIGN_SIGMA_AZIMUTH)),
        (uint16_t)QS(r->window_s, ALIGN_RESULT_ALIGN_WINDOW)};
    memset(d, 0, sizeof d);
    (void)sins_can_align_result_pack(d, &res, 8);
    send(n, SINS_CAN_ALIGN_RESULT_FRAME_ID, d);
    if (!ok) {
        n->mode = NODE_STANDBY;
    }
}

/* floor(x / p) for 2 <= p < 2^16 (a period: 250 .. 20000 us) in 32-bit divisions: long division
 * of |x| in 16-bit digits (each partial dividend < p 2^16 < 2^32), exact for every int64 x; the
 * MCU image then links no 64-bit division (libgcc's __udivmoddi4, 0.7 kB). */
static NODE_NOINLINE int64_t floor_div_small(int64_t x, uint32_t p)
{
    const uint64_t u = (x < 0) ? (uint64_t)0 - (uint64_t)x : (uint64_t)x;
    uint64_t q = 0u;
    uint32_t r = 0u;
    for (int d = 3; d >= 0; --d) {
        const uint32_t cur = (r << 16) | (uint32_t)((u >> (16 * d)) & 0xffffu);
        q = (q << 16) | (uint64_t)(cur / p);
        r = cur % p;
    }
    if (x >= 0) {
        return (int64_t)q;
    }
    return -(int64_t)q - (r != 0u ? 1 : 0); /* q <= 2^63 / p: no overflow */
}

/* k mod decimate (decimate 1..255) for the 64-bit sample index, without 64-bit division. */
static uint32_t k_phase(uint64_t k, uint32_t decimate)
{
    if (decimate < 2u) {
        return 0u;
    }
    const int64_t x = (int64_t)(k & (uint64_t)INT64_MAX); /* k < 2^63: a sample a ns for 292 y */
    return (uint32_t)((uint64_t)x - (uint64_t)floor_div_small(x, decimate) * decimate);
}

/* Steps the core with sample k_next (or a missing sample) and frees its slot. */
static void step(sins_node_t *n, int missing)
{
    sins_sample_t *smp = &n->step_in; /* in the node, off the (budgeted) stack */
    memset(smp, 0, sizeof *smp);
    node_slot_t *s0 = slot_of(n, n->k_next);
    uint32_t flags = 0u;
    if (missing) {
        smp->missing = 1;
        n->c.missing++;
        flags |= NODE_FLAG_MISSING;
        send_event(n, NODE_EVENT_MISSING, (uint32_t)n->k_next, n->c.missing);
    } else {
        memcpy(smp->beta_rad, s0->beta, sizeof smp->beta_rad);
        memcpy(smp->phi_rad, s0->phi, sizeof smp->phi_rad);
    }
    if (n->late_this_step) {
        flags |= NODE_FLAG_LATE;
        n->late_this_step = 0u;
    }
    if (n->overrun_this_step) {
        flags |= NODE_FLAG_OVERRUN;
        n->overrun_this_step = 0u;
    }
    int align_end = 0;
    if (n->mode == NODE_ALIGNING && !n->align_done
        && sins_align_push(&n->align, smp) == 1) {
        sins_align_finish(&n->align, &n->align_res);
        n->align_done = 1;
        align_end = 1;
    }
    const uint32_t rejected_before = n->nav.counters.input_rejected;
    sins_solution_t *sol = &n->step_out; /* in the node, off the stack */
    const int rc = sins_step(&n->nav, smp, sol);
    n->c.rejected += n->nav.counters.input_rejected - rejected_before;
    n->past_have[n->k_next % NODE_PAST] = s0->have;
    memset(s0, 0, sizeof *s0);
    n->k_next++;
    if (rc == 1) {
        n->c.solutions++;
        if (sol->status & SINS_ST_SAMPLE_MISSING) {
            flags |= NODE_FLAG_MISSING;
        }
        align_mark(n, sol);
        if (k_phase(sol->k, n->decimate) == 0u) {
            send_solution(n, sol, flags);
        }
        if (n->c.solutions % HEALTH_EVERY == 0u) {
            node_send_health(n);
        }
    }
    if (align_end) {
        send_align_result(n);
    }
}

/* Real time: on to the next sample's tick, t0 + k s / rate_hz rounded down to the microsecond,
 * by the whole period and the carried remainder of 1 s / rate_hz (no drift against a sender at
 * any rate, where the rounded period alone would drift: 1 ms in 10 s at 300 Hz; no division). */
static void rt_next_tick(sins_node_t *n)
{
    n->t_tick_us += n->period_us;
    n->tick_rem += 1000000u % n->rate_hz;
    if (n->tick_rem >= n->rate_hz) {
        n->tick_rem -= n->rate_hz;
        n->t_tick_us += 1u;
    }
}

/* Real time: when sample k_next counts as missing, NODE_RT_DELAY periods after its tick. */
static uint64_t rt_deadline(const sins_node_t *n)
{
    return n->t_tick_us + (uint64_t)NODE_RT_DELAY * n->period_us;
}

/* Real time: steps sample k_next once it is complete and due (its tick, t_tick_us), or as
 * missing once its deadline has passed.
 * At most 64 steps per call; the caller calls again with no wait while a step is due. */
static void rt_advance(sins_node_t *n, uint64_t t_us)
{
    for (int guard = 0; guard < 64 && t_us >= n->t_tick_us; ++guard) {
        const int complete = (slot_of(n, n->k_next)->have == 3u);
        if (!complete && t_us < rt_deadline(n)) {
            break;
        }
        step(n, !complete);
        rt_next_tick(n);
    }
}

/* Real time: the sample a frame belongs to, from its arrival stamp and its 4-bit sequence
 * number: of the 16 samples whose ticks come before t_us + NODE_RT_EARLY periods, the one with
 * that number. A frame stamped on time names its own sample however late this side takes it in
 * (the kernel stamps a frame on arrival; a stalled CPU may hand it over tens of periods later,
 * past what the sequence number alone can tell); a frame stamped 14 or more periods after its
 * tick (a sender that did not drop a stale sample) still aliases. Cost: O(1). */
static int64_t rt_sample_of(const sins_node_t *n, uint64_t t_us, uint8_t seq)
{
    const int64_t ahead = (int64_t)(t_us + (uint64_t)NODE_RT_EARLY * n->period_us - n->t_tick_us);
    const int64_t q = floor_div_small(ahead, (uint32_t)n->period_us); /* floor(ahead / p) */
    const int64_t k_hi = (int64_t)n->k_next + q;
    return k_hi - (int64_t)(((uint64_t)k_hi - seq) & 15u);
}

/* Real time: the clock starts at the first sensor frame after START, which names sample `seq`
 * (a sender's stream starts at sample 0, sequence number 0; fewer than 16 of its first samples
 * lost): sample 0's tick is that many periods before the frame's stamp, sample seq's is the
 * stamp, and the samples before it are stepped missing at their deadlines. Anchoring on the
 * first complete sample instead took sample 16 for sample 0 when a frame of sample 0 was lost
 * (every sample after named 16 too early). t_us is internal (NODE_T_BIAS_US on), so sample 0's
 * tick is never before 0. Cost: O(1), one 32-bit division. */
static void rt_start_clock(sins_node_t *n, uint64_t t_us, uint8_t seq)
{
    const uint64_t back_us = (uint64_t)((uint32_t)(seq & 15u) * 1000000u / n->rate_hz);
    n->ticking = 1;
    n->tick_rem = 0u;
    n->t_tick_us = t_us - back_us; /* t_us >= NODE_T_BIAS_US > 15 periods at 50 Hz */
    n->t_wake_us = t_us;
}

/* Lockstep: a stream break (see sins_node.h): reported, the health sent, navigation stopped. */
static void stream_break(sins_node_t *n)
{
    n->c.breaks++;
    send_event(n, NODE_EVENT_BREAK, (uint32_t)n->k_next, n->c.breaks);
    n->mode = NODE_STANDBY;
    node_send_health(n);
}

/* A frame for sample k, already stepped: a duplicate if its frame was in, else late (stepped
 * missing; NODE_EVENT names it). Beyond NODE_PAST samples back it cannot be told: late. */
static void past_frame(sins_node_t *n, int64_t k, uint8_t bit)
{
    const int known = (k >= 0) && ((int64_t)n->k_next - k <= (int64_t)NODE_PAST);
    if (known && (n->past_have[(uint64_t)k % NODE_PAST] & bit)) {
        n->c.dup++;
        return;
    }
    n->c.late++; /* real time: stepped as missing, its frame came after the deadline */
    n->late_this_step = 1u;
    send_event(n, NODE_EVENT_LATE, (k >= 0) ? (uint32_t)k : 0u, n->c.late);
}

/* Lockstep: a frame of neither the current nor the next sample (its offset d from k_next by
 * sequence number: 2 .. 15). One frame of the sample just stepped (d = 15) is a duplicate (or
 * late, if that sample went missing); any other is out of order. Such frames of one sample
 * completing it (both frames: not a stray frame) are a stream break. Returns 1 at a break. */
static int off_stream(sins_node_t *n, uint8_t seq, uint8_t bit, uint32_t d)
{
    if (n->off_have == 0u || n->off_seq != seq) {
        n->off_seq = seq;
        n->off_have = 0u;
    }
    n->off_have |= bit;
    if (n->off_have == 3u) {
        stream_break(n);
        return 1;
    }
    if (d == 15u) {
        past_frame(n, (int64_t)n->k_next - 1, bit);
    } else {
        n->c.ooo++; /* lockstep: only the current and the next sample can be in flight */
    }
    return 0;
}

static void on_sensor(sins_node_t *n, const hal_can_frame_t *f, uint64_t t_us)
{
    const int is_gyro = (f->id == SINS_CAN_SENSOR_GYRO_FRAME_ID);
    int32_t raw[3]; /* raw angles: the DBC's scale and offset applied as they are stored */
    uint8_t seq;
    if (is_gyro) {
        struct sins_can_sensor_gyro_t g;
        (void)sins_can_sensor_gyro_unpack(&g, f->data, 8);
        raw[0] = g.beta_x;
        raw[1] = g.beta_y;
        raw[2] = g.beta_z;
        seq = g.gyro_seq;
    } else {
        struct sins_can_sensor_accel_t a;
        (void)sins_can_sensor_accel_unpack(&a, f->data, 8);
        raw[0] = a.phi_x;
        raw[1] = a.phi_y;
        raw[2] = a.phi_z;
        seq = a.accel_seq;
    }
    const uint8_t bit = is_gyro ? 1u : 2u;
    uint32_t d;
    if (n->realtime && n->period_us > 0u) {
        if (t_us > hal_time_now_us() + NODE_T_BIAS_US + (uint64_t)NODE_RT_FUTURE * n->period_us) {
            n->c.future++; /* stamped after now: not a sample's frame, the schedule untouched */
            send_event(n, NODE_EVENT_FUTURE, (uint32_t)n->k_next, n->c.future);
            return;
        }
        if (!n->ticking) {
            rt_start_clock(n, t_us, seq);
        }
        int64_t k = rt_sample_of(n, t_us, seq);
        /* a sample beyond the ring: the deadlines of the ones before it have passed by t_us */
        for (int guard = 0; guard < 4 && k >= (int64_t)n->k_next + (int64_t)NODE_SLOTS; ++guard) {
            rt_advance(n, t_us);
        }
        if (k < (int64_t)n->k_next) {
            past_frame(n, k, bit);
            return;
        }
        if (k >= (int64_t)n->k_next + (int64_t)NODE_SLOTS) {
            n->c.ooo++; /* not reachable with a consistent clock; counted, never stored */
            return;
        }
        d = (uint32_t)(k - (int64_t)n->k_next);
    } else {
        d = (uint32_t)((seq - (n->k_next & 15u)) & 15u);
        if (d > 1u) {
            (void)off_stream(n, seq, bit, d);
            return;
        }
        n->off_have = 0u; /* back on the stream: earlier stray frames stay counted */
    }
    node_slot_t *s = slot_of(n, n->k_next + d);
    if (s->have & bit) {
        n->c.dup++;
        return;
    }
    s->have |= bit;
    if (is_gyro) {
        s->beta[0] = (sins_real_t)PHYS(raw[0], SENSOR_GYRO_BETA_X);
        s->beta[1] = (sins_real_t)PHYS(raw[1], SENSOR_GYRO_BETA_Y);
        s->beta[2] = (sins_real_t)PHYS(raw[2], SENSOR_GYRO_BETA_Z);
    } else {
        s->phi[0] = (sins_real_t)PHYS(raw[0], SENSOR_ACCEL_PHI_X);
        s->phi[1] = (sins_real_t)PHYS(raw[1], SENSOR_ACCEL_PHI_Y);
        s->phi[2] = (sins_real_t)PHYS(raw[2], SENSOR_ACCEL_PHI_Z);
    }
    if (n->realtime) {
        if (n->ticking) {
            rt_advance(n, t_us);
        }
        return;
    }
    /* lockstep: step every complete sample; a complete next sample means the current is lost:
     * its frame that came names it; with none, a whole sample (or 17, ...) was lost: a break */
    if (slot_of(n, n->k_next + 1u)->have == 3u && slot_of(n, n->k_next)->have != 3u) {
        if (slot_of(n, n->k_next)->have == 0u) {
            stream_break(n);
            return;
        }
        step(n, 1);
    }
    while (slot_of(n, n->k_next)->have == 3u) {
        step(n, 0);
    }
}

uint64_t node_on_tick(sins_node_t *n, uint64_t t_caller_us)
{
    if ((n->mode != NODE_NAVIGATING && n->mode != NODE_ALIGNING) || !n->realtime || !n->ticking) {
        return UINT64_MAX;
    }
    const uint64_t t_us = t_caller_us + NODE_T_BIAS_US; /* internal time */
    /* The node itself ran late (woken NODE_RT_SLIP periods after the time it asked for): an
     * overrun, counted and flagged. The samples whose deadline passed meanwhile are missing:
     * a sensor does not send stale samples, and the 4-bit sequence number cannot wait for them. */
    if (t_us > n->t_wake_us + (uint64_t)NODE_RT_SLIP * n->period_us) {
        n->c.overrun++;
        n->overrun_this_step = 1u;
        send_event(n, NODE_EVENT_OVERRUN, (uint32_t)n->k_next, n->c.overrun);
    }
    rt_advance(n, t_us);
    const uint64_t next = (slot_of(n, n->k_next)->have == 3u) ? n->t_tick_us : rt_deadline(n);
    n->t_wake_us = (next > t_us) ? next : t_us;
    return (next > NODE_T_BIAS_US) ? next - NODE_T_BIAS_US : 0u; /* the caller's time */
}

static void staged_frame(sins_node_t *n, const hal_can_frame_t *f)
{
    sins_config_t *c = &n->staged;
    switch (f->id) {
    case SINS_CAN_INIT_LATLON_FRAME_ID: {
        struct sins_can_init_latlon_t m;
        (void)sins_can_init_latlon_unpack(&m, f->data, 8);
        c->lat_rad = (sins_real_t)(PHYS(m.init_lat, INIT_LATLON_INIT_LAT));
        c->lon_rad = (sins_real_t)(PHYS(m.init_lon, INIT_LATLON_INIT_LON));
        break;
    }
    case SINS_CAN_INIT_ALT_AZ_FRAME_ID: {
        struct sins_can_init_alt_az_t m;
        (void)sins_can_init_alt_az_unpack(&m, f->data, 8);
        c->alt_m = (sins_real_t)(PHYS(m.init_alt, INIT_ALT_AZ_INIT_ALT));
        c->azimuth_rad = (sins_real_t)(PHYS(m.init_azimuth, INIT_ALT_AZ_INIT_AZIMUTH));
        break;
    }
    case SINS_CAN_INIT_ATT_FRAME_ID: {
        struct sins_can_init_att_t m;
        (void)sins_can_init_att_unpack(&m, f->data, 8);
        c->pitch_rad = (sins_real_t)(PHYS(m.init_pitch, INIT_ATT_INIT_PITCH));
        c->yaw_rad = (sins_real_t)(PHYS(m.init_yaw, INIT_ATT_INIT_YAW));
        break;
    }
    case SINS_CAN_INIT_OPT_FRAME_ID: {
        struct sins_can_init_opt_t m;
        (void)sins_can_init_opt_unpack(&m, f->data, 8);
        c->roll_rad = (sins_real_t)(PHYS(m.init_roll, INIT_OPT_INIT_ROLL));
        c->dt_s = (m.init_rate > 0u) ? (sins_real_t)(1.0 / (double)m.init_rate) : SINS_R(0.0);
        c->model = (sins_model_t)m.init_model;
        c->gravity = m.init_gravity ? SINS_GRAVITY_EARTH : SINS_GRAVITY_FLAT;
        c->earth_rotation = m.init_rotation ? 1 : 0;
        n->staged_timing.realtime = m.init_realtime ? 1 : 0;
        n->staged_timing.decimate = (m.init_decimate > 0u) ? m.init_decimate : 1u;
        break;
    }
    case SINS_CAN_INIT_VXY_FRAME_ID: {
        struct sins_can_init_vxy_t m;
        (void)sins_can_init_vxy_unpack(&m, f->data, 8);
        c->vel_launch_mps[0] = (sins_real_t)(PHYS(m.init_vx, INIT_VXY_INIT_VX));
        c->vel_launch_mps[1] = (sins_real_t)(PHYS(m.init_vy, INIT_VXY_INIT_VY));
        break;
    }
    case SINS_CAN_ALIGN_OPT_FRAME_ID: {
        struct sins_can_align_opt_t m;
        (void)sins_can_align_opt_unpack(&m, f->data, 8);
        n->staged_align.seconds = PHYS(m.align_seconds, ALIGN_OPT_ALIGN_SECONDS);
        n->staged_align.heading_rad = PHYS(m.align_heading, ALIGN_OPT_ALIGN_HEADING);
        n->staged_align.heading_given = m.align_heading_given ? 1 : 0;
        break;
    }
    default: { /* SINS_CAN_INIT_VZ_FRAME_ID */
        struct sins_can_init_vz_t m;
        (void)sins_can_init_vz_unpack(&m, f->data, 8);
        c->vel_launch_mps[2] = (sins_real_t)(PHYS(m.init_vz, INIT_VZ_INIT_VZ));
        break;
    }
    }
}

/* ---- Calibration (sins_node.h "Calibration set") ------------------------------------------ */

uint32_t node_cal_crc(const double set[NODE_CAL_SET])
{
    uint32_t crc = 0xFFFFFFFFu;
    for (uint32_t t = 0; t < NODE_CAL_SET; ++t) {
        uint64_t bits;
        memcpy(&bits, &set[t], sizeof bits);
        for (unsigned b = 0; b < 8u; ++b) { /* little-endian bytes, whatever the host */
            crc ^= (uint32_t)((bits >> (8u * b)) & 0xFFu);
            for (unsigned k = 0; k < 8u; ++k) {
                crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
            }
        }
    }
    return ~crc;
}

_Static_assert(NODE_CAL_SET == NODE_CAL_TERMS + 3u * 5u + 3u * 6u,
               "CalKeys: 30 terms, 5 parameters per gyro, 6 per accelerometer");

void node_cal_defaults(double set[NODE_CAL_SET])
{
    static const double gyro[3][5] = {
#define GYRO_ROW(i, Q, H, C, B, b) {Q, H, C, B, b},
        SINS_T1_GYROS(GYRO_ROW)
#undef GYRO_ROW
    };
    static const double accel[3][6] = {
#define ACCEL_ROW(i, m, L, ky, I, kd, Qc) {m, L, ky, I, kd, Qc},
        SINS_T1_ACCELS(ACCEL_ROW)
#undef ACCEL_ROW
    };
    memset(set, 0, sizeof(double) * NODE_CAL_TERMS);
    memcpy(&set[NODE_CAL_TERMS], gyro, sizeof gyro);
    memcpy(&set[NODE_CAL_TERMS + 15u], accel, sizeof accel);
}

/* The physical parameter of set index t (NODE_CAL_TERMS .. NODE_CAL_SET - 1) in p. */
static sins_real_t *cal_phys_slot(sins_params_t *p, uint32_t t)
{
    static const size_t gyro_off[5] = {
        offsetof(sins_gyro_param_t, Q), offsetof(sins_gyro_param_t, H),
        offsetof(sins_gyro_param_t, C), offsetof(sins_gyro_param_t, B),
        offsetof(sins_gyro_param_t, b)};
    static const size_t accel_off[6] = {
        offsetof(sins_accel_param_t, m), offsetof(sins_accel_param_t, L),
        offsetof(sins_accel_param_t, ky), offsetof(sins_accel_param_t, I),
        offsetof(sins_accel_param_t, kd), offsetof(sins_accel_param_t, Qco)};
    const uint32_t q = t - NODE_CAL_TERMS;
    unsigned char *base = (q < 15u) ? (unsigned char *)&p->gyro[q / 5u]
                                    : (unsigned char *)&p->accel[(q - 15u) / 6u];
    return (sins_real_t *)(void *)(base + ((q < 15u) ? gyro_off[q % 5u] : accel_off[(q - 15u) % 6u]));
}

static void cal_ack(sins_node_t *n, uint32_t command, int result, uint32_t index)
{
    const struct sins_can_cal_ack_t a = {(uint8_t)command, (int8_t)result, (uint8_t)index,
                                         (uint8_t)n->mode, n->cal.applied_crc};
    uint8_t d[8] = {0};
    (void)sins_can_cal_ack_pack(d, &a, sizeof d);
    send(n, SINS_CAN_CAL_ACK_FRAME_ID, d);
}

/* The staged set as the core's terms; returns NODE_OK or the code and *bad of the first term
 * that is not finite or out of its range (the core's sins_instr_cal_from_terms decides last). */
static int cal_check(const sins_node_t *n, sins_instr_terms_t g[3], sins_instr_terms_t a[3],
                     uint32_t *bad)
{
    const double *v = n->cal.staged;
    const double amax = (double)n->staged.angle_max_rad;
    for (uint32_t t = 0; t < NODE_CAL_TERMS; ++t) {
        const uint32_t j = t % 5u;
        const double lim = (j == 0u) ? amax : (j == 1u) ? 0.5 : 0.1;
        *bad = t;
        if (!(v[t] - v[t] == 0.0)) {
            return NODE_E_NONFINITE;
        }
        if (!(fabs(v[t]) < lim)) {
            return NODE_E_RANGE;
        }
    }
    for (uint32_t i = 0; i < 6u; ++i) {
        sins_instr_terms_t *ti = (i < 3u) ? &g[i] : &a[i - 3u];
        const double *w = &v[(size_t)5u * i];
        ti->bias_rad = (sins_real_t)w[0];
        ti->scale = (sins_real_t)w[1];
        for (int k = 0; k < 3; ++k) {
            ti->mis_rad[k] = (sins_real_t)w[2 + k];
        }
        sins_instr_cal_t c;
        *bad = 5u * i;
        if (!sins_instr_cal_from_terms(ti, n->staged.angle_max_rad, &c)) {
            return NODE_E_RANGE;
        }
    }
    *bad = NODE_CAL_NO_INDEX;
    return NODE_OK;
}

/* sins_config_check of cfg with its plausibility limits recomputed from its parameters first
 * (sins_config_limits_from_params, as the replay's --params): C/H or C/B can overflow to inf
 * (or 0) though each value is finite, and the check must see the limits that would be in force. */
static int cal_config_ok(sins_config_t *cfg)
{
    sins_config_limits_from_params(cfg);
    return sins_config_check(cfg) == SINS_OK;
}

/* The staged physical values (indices NODE_CAL_TERMS..) on the configuration in force, checked
 * by cal_config_ok as the replay checks --params, cumulatively in index order, so that *bad
 * names the first one refused, alone or with the values before it. On NODE_OK they are in
 * n->applied.params with its limits; otherwise the caller restores n->applied.params from
 * n->staged.params (the parameters in force) and the limits. */
static int cal_check_phys(sins_node_t *n, uint32_t *bad)
{
    const double *v = n->cal.staged;
    for (uint32_t t = NODE_CAL_TERMS; t < NODE_CAL_SET; ++t) {
        *bad = t;
        if (!(v[t] - v[t] == 0.0)) {
            return NODE_E_NONFINITE;
        }
        /* as the replay: the binary64 value cast to the core's real */
        *cal_phys_slot(&n->applied.params, t) = (sins_real_t)v[t];
        if (!cal_config_ok(&n->applied)) { /* this value, or it with those before (C/H overflow) */
            return NODE_E_RANGE;
        }
    }
    *bad = NODE_CAL_NO_INDEX;
    return NODE_OK;
}

/* Not inlined: its temporaries (two sets of terms) stay off node_on_frame's frame, which is on
 * the navigation step's stack path (the M4F budget, tests/mcu). */
static NODE_NOINLINE void on_cal(sins_node_t *n, const hal_can_frame_t *f)
{
    if (f->id != SINS_CAN_CAL_CMD_FRAME_ID) {
        if (n->mode != NODE_STANDBY) { /* navigating or aligning: the terms are in use */
            n->c.refused++;
            cal_ack(n, NODE_CAL_FRAME, NODE_E_REFUSED, NODE_CAL_NO_INDEX);
        } else if (f->id == SINS_CAN_CAL_SEL_FRAME_ID) {
            struct sins_can_cal_sel_t m;
            (void)sins_can_cal_sel_unpack(&m, f->data, 8);
            if (m.cal_sel_index >= NODE_CAL_SET) {
                n->c.refused++;
                cal_ack(n, NODE_CAL_FRAME, NODE_E_INDEX, m.cal_sel_index);
            } else {
                n->cal.sel = m.cal_sel_index;
            }
        } else { /* SINS_CAN_CAL_VALUE_FRAME_ID: the bits as they came, checked at APPLY */
            struct sins_can_cal_value_t m;
            (void)sins_can_cal_value_unpack(&m, f->data, 8);
            memcpy(&n->cal.staged[n->cal.sel], &m.cal_value_bits, sizeof(double));
        }
        return;
    }
    struct sins_can_cal_cmd_t m;
    (void)sins_can_cal_cmd_unpack(&m, f->data, 8);
    int result = NODE_OK;
    uint32_t bad = NODE_CAL_NO_INDEX;
    if (n->mode != NODE_STANDBY) {
        result = NODE_E_REFUSED;
    } else if (m.cal_command == NODE_CAL_APPLY) {
        sins_instr_terms_t g[3], a[3];
        result = cal_check(n, g, a, &bad);
        if (result == NODE_OK) { /* n->staged.params: the set in force, should this one fail */
            const sins_real_t lim[3] = {n->applied.omega_max_radps, n->applied.force_max_mps2,
                                        n->applied.wdot_max_radps2};
            memcpy(n->applied.params.gyro_terms, g, sizeof g);
            memcpy(n->applied.params.accel_terms, a, sizeof a);
            result = cal_check_phys(n, &bad);
            if (result != NODE_OK) { /* the set and its limits in force stay */
                n->applied.params = n->staged.params;
                n->applied.omega_max_radps = lim[0];
                n->applied.force_max_mps2 = lim[1];
                n->applied.wdot_max_radps2 = lim[2];
            }
        }
        if (result == NODE_OK) { /* the limits follow the parameters (cal_check_phys), as the replay's */
            n->staged.params = n->applied.params;
            sins_config_limits_from_params(&n->staged);
            n->cal.applied_crc = node_cal_crc(n->cal.staged);
        }
    } else if (m.cal_command == NODE_CAL_CLEAR) {
        node_cal_defaults(n->cal.staged);
        n->cal.sel = 0u;
    } else if (m.cal_command != NODE_CAL_QUERY) {
        result = NODE_E_UNKNOWN;
    }
    if (result != NODE_OK) {
        n->c.refused++;
    }
    cal_ack(n, m.cal_command, result, bad);
}

/* Returns sins_init's status: the callers refuse (E_CONFIG, STANDBY) unless SINS_OK, so the node
 * never navigates or aligns on a core that would refuse every step. */
static int restart_nav(sins_node_t *n)
{
    const int rc = sins_init(&n->nav, &n->applied);
    n->k_next = 0u;
    memset(n->past_have, 0, sizeof n->past_have);
    n->ticking = 0;
    n->off_have = 0u;
    n->late_this_step = 0u;
    n->overrun_this_step = 0u;
    memset(n->slot, 0, sizeof n->slot);
    return rc;
}

void node_set_bus(sins_node_t *n, uint32_t bitrate_bps, uint32_t load_max_pct)
{
    n->bus_bitrate_bps = bitrate_bps;
    n->bus_load_max_pct = load_max_pct;
}

/* Whether the staged timing fits the bus (sins_node.h): the worst-case bits per second times
 * HEALTH_EVERY * decimate, L = bits * rate * (2 HEALTH_EVERY decimate + SET_FRAMES HEALTH_EVERY
 * + HEALTH_FRAMES), against max_pct % of the bit rate; integers only (L < 2^42). */
static int bus_load_ok(const sins_node_t *n, uint32_t rate_hz)
{
    if (!n->staged_timing.realtime || n->bus_bitrate_bps == 0u) {
        return 1;
    }
    const uint64_t dec = n->staged_timing.decimate;
    const uint64_t per = (uint64_t)HEALTH_EVERY * dec;
    const uint64_t frames = 2u * per + (uint64_t)NODE_SET_FRAMES * HEALTH_EVERY + NODE_HEALTH_FRAMES;
    const uint64_t bits = (uint64_t)NODE_FRAME_BITS_MAX * rate_hz * frames;
    return 100u * bits <= (uint64_t)n->bus_load_max_pct * n->bus_bitrate_bps * per;
}

static void on_command(sins_node_t *n, const hal_can_frame_t *f)
{
    struct sins_can_cmd_t m;
    (void)sins_can_cmd_unpack(&m, f->data, 8);
    int result = NODE_OK;
    switch (m.command) {
    case NODE_CMD_START:
        if (!n->configured) {
            result = NODE_E_NOT_READY;
        } else if (n->mode == NODE_STANDBY) {
            if (restart_nav(n) == SINS_OK) {
                n->mode = NODE_NAVIGATING;
            } else {
                result = NODE_E_CONFIG;
            }
        } else if (n->mode == NODE_ALIGNING) { /* no result: on from the INIT attitude */
            n->mode = NODE_NAVIGATING;
        }
        break;
    case NODE_CMD_ALIGN:
        if (!n->configured) {
            result = NODE_E_NOT_READY;
        } else if (n->mode != NODE_STANDBY) {
            result = NODE_E_REFUSED;
        } else if (!n->applied.earth_rotation
                   || sins_align_init(&n->align, &n->applied, n->applied_align.seconds,
                                      n->applied_align.heading_given,
                                      n->applied_align.heading_rad) != SINS_OK
                   || restart_nav(n) != SINS_OK) {
            result = NODE_E_CONFIG;
        } else {
            n->align_k_end = sins_align_window_samples(&n->align) - 1u;
            n->align_done = 0;
            n->mode = NODE_ALIGNING;
        }
        break;
    case NODE_CMD_STOP:
        n->mode = NODE_STANDBY;
        break;
    case NODE_CMD_RESET:
        if (n->mode != NODE_STANDBY) {
            result = NODE_E_REFUSED;
        } else if (restart_nav(n) != SINS_OK) {
            result = NODE_E_CONFIG;
        }
        break;
    case NODE_CMD_INIT_APPLY:
        if (n->mode != NODE_STANDBY) {
            result = NODE_E_REFUSED;
        } else {
            const double rate = (n->staged.dt_s > SINS_R(0.0)) ? 1.0 / (double)n->staged.dt_s : 0.0;
            if (rate < 49.999 || rate > 4000.001 || sins_config_check(&n->staged) != SINS_OK) {
                result = NODE_E_CONFIG;
            } else if (!bus_load_ok(n, (uint32_t)(rate + 0.5))) {
                result = NODE_E_BUS_LOAD;
            } else {
                n->applied = n->staged;
                n->applied_align = n->staged_align;
                n->realtime = n->staged_timing.realtime;
                n->decimate = n->staged_timing.decimate;
                n->rate_hz = (uint32_t)(rate + 0.5); /* 50 .. 4000: checked above */
                n->period_us = 1000000u / n->rate_hz;
                n->configured = restart_nav(n) == SINS_OK; /* checked above: a guard only */
                if (!n->configured) {
                    result = NODE_E_CONFIG;
                }
            }
        }
        break;
    default:
        result = NODE_E_UNKNOWN;
        break;
    }
    if (result != NODE_OK) { /* refused, not ready, invalid or unknown: every refusal counts */
        n->c.refused++;
    }
    ack(n, m.command, result);
    if (m.command == NODE_CMD_STOP) {
        node_send_health(n); /* the final counters of the run, after the ack */
    }
}

void node_on_frame(sins_node_t *n, const hal_can_frame_t *f, uint64_t t_us)
{
    n->c.frames_rx++;
    switch (f->id) {
    case SINS_CAN_SENSOR_GYRO_FRAME_ID:
    case SINS_CAN_SENSOR_ACCEL_FRAME_ID:
    case SINS_CAN_CMD_FRAME_ID:
    case SINS_CAN_INIT_LATLON_FRAME_ID:
    case SINS_CAN_INIT_ALT_AZ_FRAME_ID:
    case SINS_CAN_INIT_ATT_FRAME_ID:
    case SINS_CAN_INIT_OPT_FRAME_ID:
    case SINS_CAN_INIT_VXY_FRAME_ID:
    case SINS_CAN_INIT_VZ_FRAME_ID:
    case SINS_CAN_ALIGN_OPT_FRAME_ID:
    case SINS_CAN_CAL_SEL_FRAME_ID:
    case SINS_CAN_CAL_VALUE_FRAME_ID:
    case SINS_CAN_CAL_CMD_FRAME_ID:
        break;
    default:
        n->c.unknown++;
        return;
    }
    if (f->dlc != 8u) {
        n->c.wrong_dlc++;
        return;
    }
    if (f->id == SINS_CAN_CMD_FRAME_ID) {
        on_command(n, f);
    } else if (f->id == SINS_CAN_SENSOR_GYRO_FRAME_ID || f->id == SINS_CAN_SENSOR_ACCEL_FRAME_ID) {
        if (n->mode == NODE_NAVIGATING || n->mode == NODE_ALIGNING) {
            on_sensor(n, f, t_us + NODE_T_BIAS_US); /* internal time, see NODE_T_BIAS_US */
        }
    } else if (f->id == SINS_CAN_CAL_SEL_FRAME_ID || f->id == SINS_CAN_CAL_VALUE_FRAME_ID
               || f->id == SINS_CAN_CAL_CMD_FRAME_ID) {
        on_cal(n, f);
    } else if (n->mode != NODE_STANDBY) { /* INIT_* would re-initialise: refused */
        n->c.refused++;
        ack(n, NODE_CMD_INIT_FRAME, NODE_E_REFUSED);
    } else {
        staged_frame(n, f);
    }
}

uint32_t node_rx_filters(hal_can_filter_t *out, uint32_t max)
{
    if (max < 2u) {
        return 0u;
    }
    /* CMD, INIT_*, ALIGN_OPT and CAL_* are 0x80..0x8F, the sensor frames 0x100..0x101
     * (test_node checks every ID the node takes passes, and none it sends) */
    out[0].id = SINS_CAN_CMD_FRAME_ID;
    out[0].mask = 0x7F0u;
    out[1].id = SINS_CAN_SENSOR_GYRO_FRAME_ID;
    out[1].mask = 0x7FEu;
    return 2u;
}

/* node_service calls node_on_tick and node_on_frame out of line: inlined, their frames (a
 * solution each) would add up on the MCU's stack (2104 B worst case against the 2048 B budget,
 * 1912 B out of line) */
static NODE_NOINLINE uint64_t service_tick(sins_node_t *n, uint64_t t_us)
{
    return node_on_tick(n, t_us);
}
static NODE_NOINLINE void service_frame(sins_node_t *n, const hal_can_frame_t *f, uint64_t t_us)
{
    node_on_frame(n, f, t_us);
}

/* node_service's time: the frame's stamp (now when it has none), never before the last */
static uint64_t service_time(sins_node_t *n, uint64_t t_us)
{
    if (t_us > n->t_service_us) {
        n->t_service_us = t_us;
    }
    return n->t_service_us;
}

int64_t node_service(sins_node_t *n, uint64_t now_us)
{
    hal_can_frame_t *f = &n->rx; /* in the node, off the (budgeted) stack */
    int r = 0;
    for (uint32_t guard = 0; guard < 4096u && (r = hal_can_recv(f, 0)) == 1; ++guard) {
        const uint64_t t = service_time(n, f->t_us ? f->t_us : now_us);
        (void)service_tick(n, t); /* in arrival order: the ticks due before this frame first */
        service_frame(n, f, t);
    }
    if (r < 0) {
        return r;
    }
    const uint64_t t = service_time(n, now_us);
    const uint64_t next = service_tick(n, t);
    if (next == UINT64_MAX) {
        return 100000;
    }
    return (next > t) ? (int64_t)(next - t) : 0;
}
