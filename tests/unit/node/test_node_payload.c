/* test_node_payload.c - what the node puts on the wire, decoded and judged.
 *
 * Every frame the node sends is decoded here by a bit reader written from the DBC
 * (firmware/proto/sins.dbc: little-endian signals, start bit, length, sign, scale), not by the
 * generated sins_can.c, and compared with the core (sins_step) fed the same samples: value,
 * scale, the order of an output set, the status byte and the clamping of a value beyond its
 * signal. The INIT_* frames are packed by the same independent bit writer and read back from the
 * node's staged configuration. The HEALTH counters are checked against one run with a different,
 * known number of each fault, so that two swapped counters, a doubled one or a window bound off
 * by one changes the figures. (The issue also names CAL/ALIGN frames: the DBC has none yet.)
 */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "hal_fake.h"
#include "sins_can.h"
#include "sins_node.h"

/* ---- An independent codec for the DBC's little-endian signals ------------------------------- */

typedef struct {
    uint32_t id;
    unsigned start, len;
    int is_signed;
    double scale;
} sig_t;

/* The signals of sins.dbc, written out from the DBC text. */
static const sig_t S_LAT = {129, 0, 32, 1, 2e-9}, S_LON = {129, 32, 32, 1, 2e-9};
static const sig_t S_ALT = {130, 0, 32, 1, 1e-3}, S_AZ = {130, 32, 32, 1, 2e-9};
static const sig_t S_IPITCH = {131, 0, 32, 1, 2e-9}, S_IYAW = {131, 32, 32, 1, 2e-9};
static const sig_t S_IROLL = {132, 0, 32, 1, 2e-9}, S_RATE = {132, 32, 16, 0, 1.0};
static const sig_t S_MODEL = {132, 48, 4, 0, 1.0}, S_GRAV = {132, 52, 1, 0, 1.0};
static const sig_t S_ROT = {132, 53, 1, 0, 1.0}, S_RT = {132, 54, 1, 0, 1.0};
static const sig_t S_DEC = {132, 56, 8, 0, 1.0};
static const sig_t S_IVX = {133, 0, 32, 1, 1e-4}, S_IVY = {133, 32, 32, 1, 1e-4};
static const sig_t S_IVZ = {134, 0, 32, 1, 1e-4};
static const sig_t S_CMD = {128, 0, 8, 0, 1.0};
static const sig_t S_ACK_CMD = {144, 0, 8, 0, 1.0}, S_ACK_RES = {144, 8, 8, 1, 1.0};
static const sig_t S_ACK_MODE = {144, 16, 4, 0, 1.0}, S_ACK_REF = {144, 32, 32, 0, 1.0};
static const sig_t S_BX = {256, 0, 20, 1, 1.0}, S_BY = {256, 20, 20, 1, 1.0};
static const sig_t S_BZ = {256, 40, 20, 1, 1.0}, S_GSEQ = {256, 60, 4, 0, 1.0};
static const sig_t S_PX = {257, 0, 20, 1, 1.0}, S_PY = {257, 20, 20, 1, 1.0};
static const sig_t S_PZ = {257, 40, 20, 1, 1.0}, S_ASEQ = {257, 60, 4, 0, 1.0};
/* the output set, in the order the node documents: nine NAV_* frames, then NAV_STATUS */
static const sig_t S_WX = {512, 0, 21, 1, 1e-5}, S_WY = {512, 21, 21, 1, 1e-5};
static const sig_t S_WZ = {512, 42, 21, 1, 1e-5};
static const sig_t S_FX = {513, 0, 21, 1, 1e-4}, S_FY = {513, 21, 21, 1, 1e-4};
static const sig_t S_FZ = {513, 42, 21, 1, 1e-4};
static const sig_t S_PITCH = {514, 0, 32, 1, 2e-9}, S_ROLL = {514, 32, 32, 1, 2e-9};
static const sig_t S_YAW = {515, 0, 32, 1, 2e-9}, S_H = {515, 32, 32, 1, 1e-3};
static const sig_t S_VX = {516, 0, 32, 1, 1e-4}, S_VY = {516, 32, 32, 1, 1e-4};
static const sig_t S_VZ = {517, 0, 32, 1, 1e-4};
static const sig_t S_X = {518, 0, 32, 1, 1e-3}, S_Y = {518, 32, 32, 1, 1e-3};
static const sig_t S_Z = {519, 0, 32, 1, 1e-3};
static const sig_t S_LATO = {520, 0, 32, 1, 2e-9}, S_LONO = {520, 32, 32, 1, 2e-9};
static const sig_t S_SIDX = {527, 0, 32, 0, 1.0}, S_SMODE = {527, 32, 2, 0, 1.0};
static const sig_t S_SFLAGS = {527, 34, 4, 0, 1.0}, S_SSTAT = {527, 38, 10, 0, 1.0};
static const sig_t S_SMISS = {527, 48, 16, 0, 1.0};
static const sig_t S_DUP = {528, 0, 16, 0, 1.0}, S_OOO = {528, 16, 16, 0, 1.0};
static const sig_t S_DLC = {528, 32, 16, 0, 1.0}, S_UNK = {528, 48, 16, 0, 1.0};
static const sig_t S_LATE = {529, 0, 16, 0, 1.0}, S_REJ = {529, 16, 16, 0, 1.0};
static const sig_t S_REF = {529, 32, 16, 0, 1.0}, S_OVR = {529, 48, 16, 0, 1.0};
static const sig_t S_ECODE = {530, 0, 8, 0, 1.0}, S_ESAMP = {530, 8, 32, 0, 1.0};

static const uint32_t SET_ORDER[10] = {512, 513, 514, 515, 516, 517, 518, 519, 520, 527};

static uint64_t word_of(const uint8_t d[8])
{
    uint64_t w = 0;
    for (int i = 7; i >= 0; --i) {
        w = (w << 8) | d[i];
    }
    return w;
}

static uint64_t mask_of(unsigned len) { return (len >= 64u) ? ~0ull : ((1ull << len) - 1u); }

/* The raw (integer) value of a signal. */
static int64_t get_raw(const uint8_t d[8], const sig_t *s)
{
    const uint64_t u = (word_of(d) >> s->start) & mask_of(s->len);
    if (s->is_signed && (u >> (s->len - 1u)) & 1u) {
        return (int64_t)u - (int64_t)(1ull << s->len);
    }
    return (int64_t)u;
}

static double get_phys(const uint8_t d[8], const sig_t *s) { return (double)get_raw(d, s) * s->scale; }

static void put_raw(uint8_t d[8], const sig_t *s, int64_t raw)
{
    uint64_t w = word_of(d);
    w &= ~(mask_of(s->len) << s->start);
    w |= ((uint64_t)raw & mask_of(s->len)) << s->start;
    for (int i = 0; i < 8; ++i) {
        d[i] = (uint8_t)(w >> (8 * i));
    }
}

/* What a signal must carry for value v: rounded to the nearest LSB, clamped to the signal. */
static int64_t expect_raw(double v, const sig_t *s)
{
    const int64_t hi = s->is_signed ? (int64_t)(mask_of(s->len - 1u)) : (int64_t)mask_of(s->len);
    const int64_t lo = s->is_signed ? -hi - 1 : 0;
    const double r = v / s->scale;
    if (r >= (double)hi) return hi;
    if (r <= (double)lo) return lo;
    return (int64_t)llround(r);
}

#define ASSERT_NEAR_REL(a, b)                                                                  \
    assert_true(fabs((a) - (b)) <= 4.0 * (double)SINS_REAL_EPS * fabs(b))

#define ASSERT_RAW(d, sig, v)                                                                  \
    do {                                                                                       \
        const int64_t got_ = get_raw((d), &(sig)), want_ = expect_raw((double)(v), &(sig));   \
        if (got_ != want_) {                                                                   \
            fail_msg("%s: wire %lld, expected %lld (value %.12g)", #sig, (long long)got_,       \
                     (long long)want_, (double)(v));                                           \
        }                                                                                      \
    } while (0)

/* ---- The node on the fake HAL ---------------------------------------------------------------- */

static sins_node_t node;

static int setup(void **state)
{
    (void)state;
    hal_fake_reset();
    node_init(&node);
    return 0;
}

static void deliver_at(uint32_t id, uint8_t dlc, const uint8_t d[8], uint64_t t_us)
{
    hal_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = id;
    f.dlc = dlc;
    memcpy(f.data, d, 8);
    if (t_us > hal_time_now_us()) { /* a frame reaches the node no earlier than its stamp */
        hal_fake_set_time_us(t_us);
    }
    node_on_frame(&node, &f, t_us);
}

static void deliver(uint32_t id, const uint8_t d[8]) { deliver_at(id, 8u, d, hal_time_now_us()); }

/* Sent frames, popped in order. */
#define OUT_MAX 4096u
static hal_can_frame_t out[OUT_MAX];
static uint32_t n_out;

static void pop_all(void)
{
    hal_can_frame_t f;
    while (hal_fake_pop_sent(&f)) {
        assert_true(n_out < OUT_MAX);
        out[n_out++] = f;
    }
}

/* A command; returns ack_result from the (independently decoded) CMD_ACK. */
static int command(uint8_t code)
{
    uint8_t d[8] = {0};
    put_raw(d, &S_CMD, code);
    n_out = 0u;
    deliver(SINS_CAN_CMD_FRAME_ID, d);
    pop_all();
    for (uint32_t i = 0; i < n_out; ++i) {
        if (out[i].id == SINS_CAN_CMD_ACK_FRAME_ID) {
            assert_int_equal(get_raw(out[i].data, &S_ACK_CMD), code);
            assert_int_equal(get_raw(out[i].data, &S_ACK_MODE), node.mode);
            assert_int_equal(get_raw(out[i].data, &S_ACK_REF), node.c.refused);
            return (int)get_raw(out[i].data, &S_ACK_RES);
        }
    }
    fail_msg("no CMD_ACK");
    return 99;
}

/* A configuration as physical values; sent as INIT_* frames by the independent writer. */
typedef struct {
    double lat, lon, alt, az, pitch, yaw, roll, v[3];
    unsigned rate, model, gravity, rotation, realtime, decimate;
} init_t;

static void send_init(const init_t *c)
{
    uint8_t d[8] = {0};
    put_raw(d, &S_LAT, expect_raw(c->lat, &S_LAT));
    put_raw(d, &S_LON, expect_raw(c->lon, &S_LON));
    deliver(SINS_CAN_INIT_LATLON_FRAME_ID, d);
    memset(d, 0, 8);
    put_raw(d, &S_ALT, expect_raw(c->alt, &S_ALT));
    put_raw(d, &S_AZ, expect_raw(c->az, &S_AZ));
    deliver(SINS_CAN_INIT_ALT_AZ_FRAME_ID, d);
    memset(d, 0, 8);
    put_raw(d, &S_IPITCH, expect_raw(c->pitch, &S_IPITCH));
    put_raw(d, &S_IYAW, expect_raw(c->yaw, &S_IYAW));
    deliver(SINS_CAN_INIT_ATT_FRAME_ID, d);
    memset(d, 0, 8);
    put_raw(d, &S_IROLL, expect_raw(c->roll, &S_IROLL));
    put_raw(d, &S_RATE, c->rate);
    put_raw(d, &S_MODEL, c->model);
    put_raw(d, &S_GRAV, c->gravity);
    put_raw(d, &S_ROT, c->rotation);
    put_raw(d, &S_RT, c->realtime);
    put_raw(d, &S_DEC, c->decimate);
    deliver(SINS_CAN_INIT_OPT_FRAME_ID, d);
    memset(d, 0, 8);
    put_raw(d, &S_IVX, expect_raw(c->v[0], &S_IVX));
    put_raw(d, &S_IVY, expect_raw(c->v[1], &S_IVY));
    deliver(SINS_CAN_INIT_VXY_FRAME_ID, d);
    memset(d, 0, 8);
    put_raw(d, &S_IVZ, expect_raw(c->v[2], &S_IVZ));
    deliver(SINS_CAN_INIT_VZ_FRAME_ID, d);
}

/* A moving launch: every field different, none zero, so a swap or a scale error shows. */
static init_t init_moving(unsigned realtime, unsigned decimate)
{
    const init_t c = {0.8727, 0.6327, 1234.567, 0.3141, 0.0523, -0.0349, 0.0175,
                      {12.3456, -7.8901, 3.2109}, 1000u, 2u, 1u, 1u, realtime, decimate};
    return c;
}

/* The core's configuration for c, built from the DBC's scales (the reference run). */
static void config_of(const init_t *c, sins_config_t *cfg)
{
    sins_config_default(cfg);
    cfg->lat_rad = (sins_real_t)((double)expect_raw(c->lat, &S_LAT) * S_LAT.scale);
    cfg->lon_rad = (sins_real_t)((double)expect_raw(c->lon, &S_LON) * S_LON.scale);
    cfg->alt_m = (sins_real_t)((double)expect_raw(c->alt, &S_ALT) * S_ALT.scale);
    cfg->azimuth_rad = (sins_real_t)((double)expect_raw(c->az, &S_AZ) * S_AZ.scale);
    cfg->pitch_rad = (sins_real_t)((double)expect_raw(c->pitch, &S_IPITCH) * S_IPITCH.scale);
    cfg->yaw_rad = (sins_real_t)((double)expect_raw(c->yaw, &S_IYAW) * S_IYAW.scale);
    cfg->roll_rad = (sins_real_t)((double)expect_raw(c->roll, &S_IROLL) * S_IROLL.scale);
    cfg->vel_launch_mps[0] = (sins_real_t)((double)expect_raw(c->v[0], &S_IVX) * S_IVX.scale);
    cfg->vel_launch_mps[1] = (sins_real_t)((double)expect_raw(c->v[1], &S_IVY) * S_IVY.scale);
    cfg->vel_launch_mps[2] = (sins_real_t)((double)expect_raw(c->v[2], &S_IVZ) * S_IVZ.scale);
    cfg->dt_s = (sins_real_t)(1.0 / (double)c->rate);
    cfg->model = (sins_model_t)c->model;
    cfg->gravity = c->gravity ? SINS_GRAVITY_EARTH : SINS_GRAVITY_FLAT;
    cfg->earth_rotation = (int)c->rotation;
}

/* Sample k of a test stream, in LSB of 2^-18 rad: smooth motion about a 1 g reading on X
 * (-57870 LSB, test_node.c's level sample), with a segment whose rate exceeds NAV_RATE's
 * +-10.48 rad/s (beta_x 1 rad: omega about C/H = 11.8 rad/s) and one of out-of-range angles
 * (beyond angle_max_rad = 1.5 rad: rejected by the core). */
#define SAT_FROM 120u
#define SAT_TO 124u
#define SAT_RAMP 60u
#define REJ_FROM 200u
#define REJ_TO 204u
static void sample_lsb(uint32_t k, int32_t beta[3], int32_t phi[3])
{
    const double t = (double)k * 1e-3;
    beta[0] = (int32_t)lround(3000.0 * sin(2.0 * 3.14159265 * 2.0 * t));
    beta[1] = (int32_t)lround(-1500.0 + 800.0 * cos(2.0 * 3.14159265 * 3.0 * t));
    beta[2] = (int32_t)lround(500.0 * sin(2.0 * 3.14159265 * 5.0 * t + 0.3));
    phi[0] = (int32_t)lround(-57870.0 + 400.0 * sin(2.0 * 3.14159265 * 1.5 * t));
    phi[1] = (int32_t)lround(900.0 * sin(2.0 * 3.14159265 * 4.0 * t));
    phi[2] = (int32_t)lround(-600.0 * cos(2.0 * 3.14159265 * 2.5 * t));
    /* 1 rad on gyro 1 (11.8 rad/s, beyond NAV_RATE's 10.49 rad/s, within the core's 26.6 rad/s
     * plausibility limit), reached and left by a raised cosine over SAT_RAMP samples: a step or
     * a kink of that size reads an angular acceleration, through the dynamic model's B/H term,
     * that the core rejects as implausible (docs/equations.md "Implausible results"). */
    if (k + SAT_RAMP >= SAT_FROM && k <= SAT_TO + SAT_RAMP) {
        const uint32_t d = k < SAT_FROM ? SAT_FROM - k : (k > SAT_TO ? k - SAT_TO : 0u);
        const double w = 0.5 * (1.0 + cos(3.14159265358979 * (double)d / (double)SAT_RAMP));
        beta[0] = (int32_t)lround((1.0 - w) * (double)beta[0] + w * 262144.0);
    }
    if (k >= REJ_FROM && k <= REJ_TO) {
        beta[1] = 450000; /* 1.72 rad > 1.5 rad: rejected */
    }
}

static void send_sensor(uint32_t k, int gyro, int accel, uint64_t t_us)
{
    int32_t b[3], p[3];
    sample_lsb(k, b, p);
    uint8_t d[8] = {0};
    if (gyro) {
        put_raw(d, &S_BX, b[0]);
        put_raw(d, &S_BY, b[1]);
        put_raw(d, &S_BZ, b[2]);
        put_raw(d, &S_GSEQ, k & 15u);
        deliver_at(SINS_CAN_SENSOR_GYRO_FRAME_ID, 8u, d, t_us);
    }
    if (accel) {
        memset(d, 0, 8);
        put_raw(d, &S_PX, p[0]);
        put_raw(d, &S_PY, p[1]);
        put_raw(d, &S_PZ, p[2]);
        put_raw(d, &S_ASEQ, k & 15u);
        deliver_at(SINS_CAN_SENSOR_ACCEL_FRAME_ID, 8u, d, t_us);
    }
}

static void ref_sample(uint32_t k, int missing, sins_sample_t *s)
{
    int32_t b[3], p[3];
    sample_lsb(k, b, p);
    memset(s, 0, sizeof *s);
    s->missing = missing;
    for (int j = 0; j < 3; ++j) {
        s->beta_rad[j] = (sins_real_t)((double)b[j] / 262144.0);
        s->phi_rad[j] = (sins_real_t)((double)p[j] / 262144.0);
    }
}

static double accv(const sins_acc_t *a) { return (double)a->hi + (double)a->lo; }

/* One output set (frames out[i0 .. i0 + 9]) against the core's solution s. */
static void check_set(uint32_t i0, const sins_solution_t *s, uint32_t missing_count)
{
    for (uint32_t j = 0; j < 10u; ++j) {
        assert_int_equal(out[i0 + j].id, SET_ORDER[j]);
        assert_int_equal(out[i0 + j].dlc, 8u);
    }
    const uint8_t *d = out[i0].data;
    ASSERT_RAW(d, S_WX, s->omega_body_radps[0]);
    ASSERT_RAW(d, S_WY, s->omega_body_radps[1]);
    ASSERT_RAW(d, S_WZ, s->omega_body_radps[2]);
    d = out[i0 + 1].data;
    ASSERT_RAW(d, S_FX, s->W_body_mps2[0]);
    ASSERT_RAW(d, S_FY, s->W_body_mps2[1]);
    ASSERT_RAW(d, S_FZ, s->W_body_mps2[2]);
    d = out[i0 + 2].data;
    ASSERT_RAW(d, S_PITCH, s->pitch_rad);
    ASSERT_RAW(d, S_ROLL, s->roll_rad);
    d = out[i0 + 3].data;
    ASSERT_RAW(d, S_YAW, s->yaw_rad);
    ASSERT_RAW(d, S_H, (double)s->h_m + (double)s->h_lo_m); /* hi + lo (issue 18) */
    d = out[i0 + 4].data;
    ASSERT_RAW(d, S_VX, accv(&s->V_launch_mps[0]));
    ASSERT_RAW(d, S_VY, accv(&s->V_launch_mps[1]));
    ASSERT_RAW(out[i0 + 5].data, S_VZ, accv(&s->V_launch_mps[2]));
    d = out[i0 + 6].data;
    ASSERT_RAW(d, S_X, accv(&s->R_launch_m[0]));
    ASSERT_RAW(d, S_Y, accv(&s->R_launch_m[1]));
    ASSERT_RAW(out[i0 + 7].data, S_Z, accv(&s->R_launch_m[2]));
    d = out[i0 + 8].data;
    ASSERT_RAW(d, S_LATO, (double)s->lat_rad + (double)s->lat_lo_rad);
    ASSERT_RAW(d, S_LONO, (double)s->lon_rad + (double)s->lon_lo_rad);
    /* the physical value read back: within half an LSB where the signal is not clamped */
    assert_true(fabs(get_phys(out[i0 + 2].data, &S_PITCH) - (double)s->pitch_rad) <= 1.0000001e-9);
    assert_true(fabs(get_phys(out[i0 + 3].data, &S_H) - ((double)s->h_m + (double)s->h_lo_m))
                <= 0.50000001e-3);
    assert_true(fabs(get_phys(out[i0 + 4].data, &S_VY) - accv(&s->V_launch_mps[1])) <= 0.50000001e-4);
    d = out[i0 + 9].data;
    assert_int_equal(get_raw(d, &S_SIDX), s->k);
    assert_int_equal(get_raw(d, &S_SMODE), NODE_NAVIGATING);
    assert_int_equal(get_raw(d, &S_SSTAT), s->status & 0x3FFu); /* SINS_ST bits 0-9 */
    assert_int_equal(get_raw(d, &S_SMISS), missing_count);
    /* the status's sample-missing bit and the node's agree (lockstep: no late, no overrun) */
    int clipped = 0; /* the only signals this motion can take beyond their range */
    for (int a = 0; a < 3; ++a) {
        clipped |= fabs((double)s->omega_body_radps[a]) > 10.48576;
        clipped |= fabs((double)s->W_body_mps2[a]) > 104.8576;
    }
    assert_int_equal(get_raw(d, &S_SFLAGS),
                     ((s->status & SINS_ST_SAMPLE_MISSING) ? NODE_FLAG_MISSING : 0u)
                         | (clipped ? NODE_FLAG_SATURATED : 0u));
    /* a value beyond its signal is clamped to the signal's end, never wrapped */
    const sig_t *const rate_sig[3] = {&S_WX, &S_WY, &S_WZ};
    for (int a = 0; a < 3; ++a) {
        if (fabs((double)s->omega_body_radps[a]) > 10.48576) {
            assert_true(llabs(get_raw(out[i0].data, rate_sig[a])) >= (1ll << 20) - 1);
        }
    }
}

/* The generated packer and the DBC table written here agree bit for bit (one frame each way). */
static void test_codec_matches_generated_code(void **state)
{
    (void)state;
    uint8_t a[8] = {0}, b[8] = {0};
    const struct sins_can_nav_att_t at = {-123456789, 987654321};
    (void)sins_can_nav_att_pack(a, &at, 8);
    put_raw(b, &S_PITCH, -123456789);
    put_raw(b, &S_ROLL, 987654321);
    assert_memory_equal(a, b, 8);
    const struct sins_can_nav_rate_t r = {-1048576, 1048575, -3};
    (void)sins_can_nav_rate_pack(a, &r, 8);
    memset(b, 0, 8);
    put_raw(b, &S_WX, -1048576);
    put_raw(b, &S_WY, 1048575);
    put_raw(b, &S_WZ, -3);
    assert_memory_equal(a, b, 8);
    const struct sins_can_health_b_t h = {1, 2, 3, 4};
    (void)sins_can_health_b_pack(a, &h, 8);
    assert_int_equal(get_raw(a, &S_LATE), 1);
    assert_int_equal(get_raw(a, &S_REJ), 2);
    assert_int_equal(get_raw(a, &S_REF), 3);
    assert_int_equal(get_raw(a, &S_OVR), 4);
    const struct sins_can_init_opt_t o = {-5, 1234, 2, 1, 0, 1, 77};
    (void)sins_can_init_opt_pack(a, &o, 8);
    assert_int_equal(get_raw(a, &S_IROLL), -5);
    assert_int_equal(get_raw(a, &S_RATE), 1234);
    assert_int_equal(get_raw(a, &S_MODEL), 2);
    assert_int_equal(get_raw(a, &S_GRAV), 1);
    assert_int_equal(get_raw(a, &S_ROT), 0);
    assert_int_equal(get_raw(a, &S_RT), 1);
    assert_int_equal(get_raw(a, &S_DEC), 77);
}

/* Every INIT_* field, sent as physical value v, is staged as v to half an LSB (plus the float
 * build's rounding of v, |v| eps), each in its own field; INIT_APPLY carries it to the run. */
static void test_init_frames_round_trip(void **state)
{
    (void)state;
    const init_t c = init_moving(1u, 3u);
    send_init(&c);
    const sins_config_t *s = &node.staged;
#define NEAR(got, v, sig)                                                                    \
    do {                                                                                     \
        const double tol_ = (sig).scale / 2 + fabs(v) * (double)SINS_REAL_EPS;               \
        if (!(fabs((double)(got) - (v)) <= tol_)) {                                          \
            fail_msg("%s = %.12g, sent %.12g", #got, (double)(got), (v));                    \
        }                                                                                    \
    } while (0)
    NEAR(s->lat_rad, c.lat, S_LAT);
    NEAR(s->lon_rad, c.lon, S_LON);
    NEAR(s->alt_m, c.alt, S_ALT);
    NEAR(s->azimuth_rad, c.az, S_AZ);
    NEAR(s->pitch_rad, c.pitch, S_IPITCH);
    NEAR(s->yaw_rad, c.yaw, S_IYAW);
    NEAR(s->roll_rad, c.roll, S_IROLL);
    NEAR(s->vel_launch_mps[0], c.v[0], S_IVX);
    NEAR(s->vel_launch_mps[1], c.v[1], S_IVY);
    NEAR(s->vel_launch_mps[2], c.v[2], S_IVZ);
#undef NEAR
    ASSERT_NEAR_REL(1.0 / (double)s->dt_s, (double)c.rate);
    assert_int_equal(s->model, SINS_MODEL_DYNAMIC);
    assert_int_equal(s->gravity, SINS_GRAVITY_EARTH);
    assert_int_equal(s->earth_rotation, 1);
    assert_int_equal(node.staged_timing.realtime, 1);
    assert_int_equal(node.staged_timing.decimate, 3u);
    assert_int_equal(command(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_true(node.applied.alt_m == s->alt_m && node.applied.lat_rad == s->lat_rad);
    assert_true(node.applied.vel_launch_mps[2] == s->vel_launch_mps[2]);
    assert_int_equal(node.realtime, 1);
    assert_int_equal(node.decimate, 3u);
    assert_int_equal(node.rate_hz, 1000u);
    /* the other value of each option bit, and model 0 */
    init_t c2 = c;
    c2.model = 0u;
    c2.gravity = 0u;
    c2.rotation = 0u;
    c2.realtime = 0u;
    c2.decimate = 1u;
    c2.rate = 250u;
    send_init(&c2);
    assert_int_equal(node.staged.model, SINS_MODEL_LINEAR);
    assert_int_equal(node.staged.gravity, SINS_GRAVITY_FLAT);
    assert_int_equal(node.staged.earth_rotation, 0);
    assert_int_equal(node.staged_timing.realtime, 0);
    assert_int_equal(node.staged_timing.decimate, 1u);
    assert_int_equal(command(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(node.rate_hz, 250u);
    assert_int_equal(node.period_us, 4000u);
}

/* INIT (moving launch, decimation dec, lockstep), INIT_APPLY and START on the node, and the
 * reference core started on the same configuration. */
static void start_moving(unsigned dec, sins_state_t *ref)
{
    const init_t c = init_moving(0u, dec);
    send_init(&c);
    assert_int_equal(command(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(command(NODE_CMD_START), NODE_OK);
    sins_config_t cfg;
    config_of(&c, &cfg);
    assert_int_equal(sins_init(ref, &cfg), SINS_OK);
}

/* Lockstep at decimation `dec`: every set the node sends against the core fed the same samples
 * (sample LOST_K lost whole: stepped as missing when the next one completes). */
#define N_SAMPLES 320u
#define LOST_K 150u
static void run_payload(unsigned dec)
{
    static sins_state_t ref;
    start_moving(dec, &ref);
    uint32_t sets = 0u, health = 0u, missing = 0u, solutions = 0u, saturated = 0u, flagged = 0u;
    for (uint32_t k = 0; k < N_SAMPLES; ++k) {
        n_out = 0u;
        /* LOST_K loses its accel frame: stepped missing (a whole sample lost is a stream break
         * in lockstep, sins_node.h) */
        send_sensor(k, 1, k != LOST_K, 0u);
        pop_all();
        /* the reference: what the node must have stepped for this delivery */
        sins_solution_t sol[2];
        uint32_t n_sol = 0u;
        if (k == LOST_K + 1u) {
            sins_sample_t sm;
            ref_sample(LOST_K, 1, &sm);
            missing++;
            if (sins_step(&ref, &sm, &sol[n_sol]) == 1) n_sol++;
        }
        if (k != LOST_K) {
            sins_sample_t sm;
            ref_sample(k, 0, &sm);
            if (sins_step(&ref, &sm, &sol[n_sol]) == 1) n_sol++;
        }
        uint32_t i = 0u;
        if (k == LOST_K + 1u) { /* NODE_EVENT first: the sample stepped as missing, the count */
            assert_true(n_out >= 1u);
            assert_int_equal(out[0].id, SINS_CAN_NODE_EVENT_FRAME_ID);
            assert_int_equal(get_raw(out[0].data, &S_ECODE), NODE_EVENT_MISSING);
            assert_int_equal(get_raw(out[0].data, &S_ESAMP), LOST_K);
            i = 1u;
        }
        for (uint32_t m = 0; m < n_sol; ++m) {
            solutions++;
            if (sol[m].k % dec == 0u) {
                check_set(i, &sol[m], missing);
                int over = 0;
                for (int a = 0; a < 3; ++a) {
                    over |= fabs((double)sol[m].omega_body_radps[a]) > 10.48576;
                }
                saturated += over ? 1u : 0u;
                flagged += (sol[m].status & (SINS_ST_INPUT_REJECTED | SINS_ST_SAMPLE_MISSING)) ? 1u : 0u;
                i += 10u;
                sets++;
            }
            if (solutions % 100u == 0u) { /* HEALTH_A, B, C after every 100th solution */
                assert_true(i + NODE_HEALTH_FRAMES <= n_out);
                assert_int_equal(out[i].id, SINS_CAN_HEALTH_A_FRAME_ID);
                assert_int_equal(out[i + 1u].id, SINS_CAN_HEALTH_B_FRAME_ID);
                assert_int_equal(out[i + 2u].id, SINS_CAN_HEALTH_C_FRAME_ID);
                assert_int_equal(get_raw(out[i + 1u].data, &S_REJ), node.c.rejected);
                i += NODE_HEALTH_FRAMES;
                health++;
            }
        }
        assert_int_equal(i, n_out); /* nothing else was sent */
    }
    assert_int_equal(solutions, N_SAMPLES - 1u);
    assert_int_equal(sets, (N_SAMPLES - 2u) / dec + 1u); /* k = 0 .. N - 2, every dec-th */
    assert_int_equal(health, (N_SAMPLES - 1u) / 100u);
    assert_true(saturated >= (dec == 1u ? 3u : 1u)); /* the test reached the clamp ... */
    assert_true(flagged >= 4u / dec);                /* ... and the status bits */
    assert_int_equal(node.c.rejected, ref.counters.input_rejected);
    assert_int_equal(ref.counters.input_rejected, REJ_TO - REJ_FROM + 1u);
}

static void test_payload_lockstep(void **state)
{
    (void)state;
    run_payload(1u);
}

static void test_payload_decimated(void **state)
{
    (void)state;
    run_payload(3u);
}

/* Decimation through the core's sample index 2^32 (49.7 days at 1 kHz, reached by the core's
 * test hook on both the node's core and the reference): a set goes out for every solution
 * whose 64-bit k is a multiple of the decimation, and only for those. A 32-bit k's modulo
 * sent two sets back to back at 2^32 (decimation 3). */
static void test_decimation_phase_through_2_pow_32(void **state)
{
    (void)state;
    const unsigned dec = 3u;
    static sins_state_t ref;
    start_moving(dec, &ref);
    uint32_t sets = 0u, expected = 0u, over_wrap = 0u;
    for (uint32_t k = 0; k < 40u; ++k) {
        if (k == 10u) {
            const uint64_t n_in = (1ull << 32) - 7u;
            assert_int_equal(sins_test_set_sample_count(&node.nav, n_in), SINS_OK);
            assert_int_equal(sins_test_set_sample_count(&ref, n_in), SINS_OK);
        }
        n_out = 0u;
        send_sensor(k, 1, 1, 0u);
        pop_all();
        sins_sample_t sm;
        sins_solution_t sol;
        ref_sample(k, 0, &sm);
        if (sins_step(&ref, &sm, &sol) == 1) {
            const int due = (sol.k % dec) == 0u;
            expected += due ? 1u : 0u;
            over_wrap += (sol.k >= (1ull << 32)) ? 1u : 0u;
            for (uint32_t i = 0; i < n_out; ++i) {
                sets += (out[i].id == SET_ORDER[0]) ? 1u : 0u;
            }
            assert_int_equal(n_out >= 10u, due);
            if (due) { /* NAV_STATUS names the sample by k's low 32 bits (the DBC's field) */
                assert_int_equal(out[9].id, SET_ORDER[9]);
                assert_int_equal(get_raw(out[9].data, &S_SIDX), (uint32_t)sol.k);
            }
        }
    }
    assert_true(over_wrap >= 20u); /* the run crossed 2^32 */
    assert_int_equal(sets, expected);
}

/* ---- HEALTH: one run with a known, different number of each fault ---------------------------- */

#define N_DUP_LOCK 1u   /* lockstep: a frame of the sample just stepped */
#define N_OOO 3u        /* lockstep: two frames 2 samples ahead, one of a sample 8 back (sins_node.h) */
#define N_DLC 4u
#define N_UNKNOWN 5u
#define N_REJECTED 5u   /* REJ_FROM .. REJ_TO */
#define N_REFUSED 6u
#define N_LATE_RT 4u    /* real time: frames of samples stepped missing, one NODE_PAST + 1 back */
#define N_DUP_RT 1u     /* real time: a frame of a sample NODE_PAST back (its frame was in) */
#define N_OVERRUN 1u

static void last_health(uint32_t *dup, uint32_t *ooo, uint32_t *dlc, uint32_t *unk, uint32_t *late,
                        uint32_t *rej, uint32_t *ref, uint32_t *ovr)
{
    int found = 0;
    for (uint32_t i = 0; i < n_out; ++i) {
        if (out[i].id == SINS_CAN_HEALTH_A_FRAME_ID) {
            *dup = (uint32_t)get_raw(out[i].data, &S_DUP);
            *ooo = (uint32_t)get_raw(out[i].data, &S_OOO);
            *dlc = (uint32_t)get_raw(out[i].data, &S_DLC);
            *unk = (uint32_t)get_raw(out[i].data, &S_UNK);
            found |= 1;
        }
        if (out[i].id == SINS_CAN_HEALTH_B_FRAME_ID) {
            *late = (uint32_t)get_raw(out[i].data, &S_LATE);
            *rej = (uint32_t)get_raw(out[i].data, &S_REJ);
            *ref = (uint32_t)get_raw(out[i].data, &S_REF);
            *ovr = (uint32_t)get_raw(out[i].data, &S_OVR);
            found |= 2;
        }
    }
    assert_int_equal(found, 3);
}

static void test_health_counts_each_fault(void **state)
{
    (void)state;
    uint8_t d[8] = {0};
    /* refusals in STANDBY: START before INIT_APPLY, an unknown code, a bad rate */
    assert_int_equal(command(NODE_CMD_START), NODE_E_NOT_READY);
    assert_int_equal(command(99), NODE_E_UNKNOWN);
    init_t c = init_moving(0u, 1u);
    c.rate = 40u;
    send_init(&c);
    assert_int_equal(command(NODE_CMD_INIT_APPLY), NODE_E_CONFIG);
    c.rate = 1000u;
    send_init(&c);
    assert_int_equal(command(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(command(NODE_CMD_START), NODE_OK);
    /* lockstep faults */
    uint32_t dlc = 0u, unk = 0u;
    for (uint32_t k = 0; k < 260u; ++k) {
        send_sensor(k, 1, 1, 0u);
        if (k == 30u) {
            send_sensor(30u, 1, 0, 0u); /* sample 30 was just stepped: a duplicate */
        }
        if (k == 40u) { /* sample 49's sequence number: d = 8, sample 33 (stepped, complete):
                          * a single stray frame, neither the sample just stepped nor the next */
            send_sensor(33u, 0, 1, 0u);
        }
        if (k == 50u || k == 60u) {
            send_sensor(k + 3u, 1, 0, 0u); /* d = 2: out of order in lockstep */
        }
        if (k >= 70u && k < 70u + N_DLC) {
            deliver_at(SINS_CAN_SENSOR_ACCEL_FRAME_ID, (uint8_t)(2u + dlc++), d, 0u);
        }
        if (k >= 80u && k < 80u + N_UNKNOWN) {
            deliver_at(0x300u + unk++, 8u, d, 0u);
        }
        if (k == 90u) {
            assert_int_equal(command(NODE_CMD_INIT_APPLY), NODE_E_REFUSED);
            assert_int_equal(command(NODE_CMD_RESET), NODE_E_REFUSED);
            n_out = 0u;
            deliver(SINS_CAN_INIT_VZ_FRAME_ID, d); /* INIT while navigating: refused, acked */
            pop_all();
            assert_int_equal(n_out, 1u);
            assert_int_equal(get_raw(out[0].data, &S_ACK_CMD), NODE_CMD_INIT_FRAME);
            assert_int_equal((int8_t)get_raw(out[0].data, &S_ACK_RES), NODE_E_REFUSED);
        }
        n_out = 0u;
        pop_all();
    }
    assert_int_equal(command(NODE_CMD_STOP), NODE_OK);
    /* real time: lost samples whose frames come late, an overrun, a frame NODE_PAST back */
    c.realtime = 1u;
    send_init(&c);
    assert_int_equal(command(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(command(NODE_CMD_START), NODE_OK);
    const uint64_t t0 = 1000000u;
    uint64_t t = t0;
    uint32_t late_events = 0u;
    for (uint32_t k = 0; k < 200u; ++k, t += 1000u) {
        const int lost = (k == 20u || k == 40u); /* sample 20: one frame late; 40: both */
        if (!lost) {
            send_sensor(k, 1, 1, t);
        }
        if (k == 30u) {
            send_sensor(20u, 1, 0, t);
        }
        if (k == 50u) {
            send_sensor(40u, 1, 1, t);
        }
        if (k == 150u) { /* stamped on their own ticks, handed over now: the frame of sample
                          * k_next - NODE_PAST is told a duplicate, one sample further back late */
            const uint32_t kp = (uint32_t)(node.k_next - NODE_PAST);
            send_sensor(kp, 1, 0, t0 + kp * 1000u + 100u);
            send_sensor(kp - 1u, 1, 0, t0 + (kp - 1u) * 1000u + 100u);
        }
        if (k == 170u) { /* the node wakes 10 periods late (it asked for sample 171's deadline,
                          * 6 periods on): one overrun; the sender drops samples 171 .. 180 */
            (void)node_on_tick(&node, t + 300u + 10000u);
            t += 10000u;
            k += 10u;
        } else {
            (void)node_on_tick(&node, t + 300u);
        }
        n_out = 0u;
        pop_all();
        for (uint32_t i = 0; i < n_out; ++i) { /* NODE_EVENT: one per late frame, naming it */
            if (out[i].id == SINS_CAN_NODE_EVENT_FRAME_ID
                && get_raw(out[i].data, &S_ECODE) == NODE_EVENT_LATE) {
                const int64_t e = get_raw(out[i].data, &S_ESAMP);
                assert_true(e == 20 || e == 40 || e == 150 - (int64_t)NODE_PAST);
                late_events++;
            }
        }
    }
    assert_int_equal(late_events, N_LATE_RT);
    assert_int_equal(command(NODE_CMD_STOP), NODE_OK); /* HEALTH after the ack */
    uint32_t h[8] = {0};
    last_health(&h[0], &h[1], &h[2], &h[3], &h[4], &h[5], &h[6], &h[7]);
    assert_int_equal(h[0], N_DUP_LOCK + N_DUP_RT);
    assert_int_equal(h[1], N_OOO);
    assert_int_equal(h[2], N_DLC);
    assert_int_equal(h[3], N_UNKNOWN);
    assert_int_equal(h[4], N_LATE_RT);
    assert_int_equal(h[5], N_REJECTED); /* the lockstep run's rejected segment */
    assert_int_equal(h[6], N_REFUSED);
    assert_int_equal(h[7], N_OVERRUN);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_codec_matches_generated_code, setup),
        cmocka_unit_test_setup(test_init_frames_round_trip, setup),
        cmocka_unit_test_setup(test_payload_lockstep, setup),
        cmocka_unit_test_setup(test_payload_decimated, setup),
        cmocka_unit_test_setup(test_decimation_phase_through_2_pow_32, setup),
        cmocka_unit_test_setup(test_health_counts_each_fault, setup),
    };
    return cmocka_run_group_tests_name("node_payload_" SINS_REAL_NAME, tests, NULL, NULL);
}
