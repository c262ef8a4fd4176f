/*
 * sins_types.h - what the float core (sins.h) and the fixed-point core (fixed/sins_q.h) share:
 * the models and options, the status bits of a solution, the run counters and the error codes.
 * No real type here, so the fixed build includes no floating-point declaration.
 */
#ifndef SINS_TYPES_H
#define SINS_TYPES_H

#include <stdint.h>

/* SINS_ASSERT(x): an internal invariant (window slots, at least two samples before an
 * inversion), checked like CANARD_ASSERT when SINS_ASSERT_ENABLE is 1 (the unit tests, the
 * sanitizer and fuzz builds), compiled out otherwise (release: the replay tools, the node
 * image, the benchmarks). A build may define SINS_ASSERT itself (e.g. to a trap on an MCU). */
#ifndef SINS_ASSERT
#if defined(SINS_ASSERT_ENABLE) && SINS_ASSERT_ENABLE
#include <assert.h>
#define SINS_ASSERT(x) assert(x)
#else
#define SINS_ASSERT(x) ((void)0)
#endif
#endif

typedef enum {
    SINS_MODEL_LINEAR = 0,  /* scale-factor reading: omega_in = -C beta / H, W_in = -ky phi / (m L) */
    SINS_MODEL_STATIC = 1,  /* eq. (3)-(4): steady-state balance with cross-axis, Q and domega terms */
    SINS_MODEL_DYNAMIC = 2  /* eq. (1)-(2): full balance with beta', beta'', phi', phi'', friction */
} sins_model_t;

typedef enum {
    SINS_GRAVITY_FLAT = 0,  /* uniform SINS_G0_MPS2 along -YC */
    SINS_GRAVITY_EARTH = 1  /* triaxial Earth: gradient of MacCullagh's potential at the position */
} sins_gravity_t;

/* Status bits of a solution. */
#define SINS_ST_STARTUP        (1u << 0) /* first/last sample: one-sided differences, domega = 0 */
#define SINS_ST_NEWTON_NOCONV  (1u << 1) /* gyro Newton solve hit its iteration bound */
#define SINS_ST_OMEGA_HELD     (1u << 2) /* gyro solve failed (non-finite): last good omega held */
#define SINS_ST_ACC_SINGULAR   (1u << 3) /* accelerometer determinant below acc_det_min: last W held */
#define SINS_ST_INPUT_REJECTED (1u << 4) /* an angle in the window was out of range or non-finite */
#define SINS_ST_SAMPLE_MISSING (1u << 5) /* a sample in the window was missing, extrapolated */
#define SINS_ST_STICTION       (1u << 6) /* an accelerometer with friction is stuck: torque taken 0 */
#define SINS_ST_NONFINITE      (1u << 7) /* the navigation update went non-finite: state held */
#define SINS_ST_SATURATED      (1u << 8) /* fixed build: a quantity was clamped to its format */
#define SINS_ST_IMPLAUSIBLE    (1u << 9) /* the inversion read a rate, specific force or Newton step
                                          * beyond its plausibility limit (sins_config_t
                                          * omega_max_radps, force_max_mps2, wdot_max_radps2): the
                                          * newest sample of the window is rejected (with
                                          * SINS_ST_INPUT_REJECTED, extrapolated like any rejected
                                          * sample) and the sample solved again; still implausible,
                                          * the last good rate and force are held (SINS_ST_OMEGA_HELD) */
#define SINS_ST_ALIGNING       (1u << 10) /* self-alignment at rest in progress (issue 14, docs/
                                          * alignment.md): the attitude is not yet the aligned one.
                                          * Bit 10, not 9 (SINS_ST_IMPLAUSIBLE); not in NAV_STATUS's
                                          * 10-bit sins_status: the node's nav_mode ALIGNING */

/* Counters over the whole run (never reset by the core except by sins_init); 32 bits, they wrap
 * modulo 2^32 (the sample index itself is 64 bits: sins_solution_t.k). */
typedef struct {
    uint32_t samples_in;
    uint32_t solutions_out;
    uint32_t newton_noconv;
    uint32_t omega_held;
    uint32_t acc_singular;
    uint32_t input_rejected;
    uint32_t samples_missing;
    uint32_t stiction;
    uint32_t nonfinite;
    uint32_t implausible;   /* samples rejected as implausible (also counted in input_rejected) */
} sins_counters_t;

/* ---- Error codes --------------------------------------------------------------------------- */

#define SINS_OK 0
#define SINS_E_ARG (-1)         /* NULL pointer */
#define SINS_E_CONFIG (-2)      /* a configuration value out of its range or non-finite */
#define SINS_E_UNSUPPORTED (-3) /* option not in this build */
#define SINS_E_STATE (-4)       /* sins_step/sins_finish before sins_init or after sins_finish */

#endif /* SINS_TYPES_H */
