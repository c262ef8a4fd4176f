/*
 * mcu_replay_q.c - the fixed-point core over the built-in test vector (sim/mcu_vector.py), for
 * the Cortex-M3 image in QEMU (mps2-an385, soft float: the core must need none) and, from the
 * same source, for the host: integer arithmetic, so the two must print identical lines.
 *
 *   mcu_replay_q linear|static|dynamic [STEPS [EVERY]]
 *
 * Prints "S k status omega[3] W[3] pitch yaw roll V[3] R[3] lat lon h" in hex of the integers
 * for every EVERY-th solution and the last one. STEPS = 0 runs sins_q_init only (the
 * instruction-count base). No floating point anywhere: the vector's launch values are
 * converted at compile time.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sins_q.h"
#include "vector.h"

static void print_solution(const sins_q_solution_t *s)
{
    const int32_t r32[] = {s->omega_body_radps[0], s->omega_body_radps[1], s->omega_body_radps[2],
                           s->W_body_mps2[0], s->W_body_mps2[1], s->W_body_mps2[2],
                           s->pitch_rad, s->yaw_rad, s->roll_rad};
    printf("S %lu %lu", (unsigned long)s->k, (unsigned long)s->status);
    for (size_t i = 0; i < sizeof r32 / sizeof r32[0]; ++i) {
        printf(" %08lx", (unsigned long)(uint32_t)r32[i]);
    }
    for (int j = 0; j < 6; ++j) { /* two 32-bit halves: newlib-nano's printf has no %llx */
        const uint64_t u = (uint64_t)((j < 3) ? s->V_launch_mps[j] : s->R_launch_m[j - 3]);
        printf(" %08lx%08lx", (unsigned long)(u >> 32), (unsigned long)(u & 0xffffffffu));
    }
    printf(" %08lx %08lx %08lx\n", (unsigned long)(uint32_t)s->lat_rad,
           (unsigned long)(uint32_t)s->lon_rad, (unsigned long)(uint32_t)s->h_m);
}

/* The measured region for the instruction counts: STEPS calls of sins_q_step. */
__attribute__((noinline)) static long run(sins_q_state_t *st, long steps, long every)
{
    sins_q_solution_t sol;
    long printed = 0;
    for (long k = 0; k < steps; ++k) {
        sins_q_sample_t smp;
        memset(&smp, 0, sizeof smp);
        for (int j = 0; j < 3; ++j) { /* 2^-18 rad -> 2^-28 rad: exact */
            smp.beta_rad[j] = vec_angles[k][j] * (1 << (SINS_Q_ANGLE_FRAC - 18));
            smp.phi_rad[j] = vec_angles[k][3 + j] * (1 << (SINS_Q_ANGLE_FRAC - 18));
        }
        if (sins_q_step(st, &smp, &sol) == 1 && every > 0 && sol.k % (uint32_t)every == 0u) {
            print_solution(&sol);
            ++printed;
        }
    }
    if (steps > 0 && sins_q_finish(st, &sol) == 1) {
        print_solution(&sol);
        ++printed;
    }
    return printed;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        printf("usage: mcu_replay_q linear|static|dynamic [STEPS [EVERY]]\n");
        return 2;
    }
    sins_q_config_t cfg;
    sins_q_config_default(&cfg);
    static const sins_model_t models[] = {SINS_MODEL_LINEAR, SINS_MODEL_STATIC, SINS_MODEL_DYNAMIC};
    static const char *const names[] = {"linear", "static", "dynamic"};
    int found = 0;
    for (int i = 0; i < 3; ++i) {
        if (strcmp(argv[1], names[i]) == 0) {
            cfg.model = models[i];
            found = 1;
        }
    }
    if (!found) {
        printf("unknown model %s\n", argv[1]);
        return 2;
    }
    long steps = (argc > 2) ? atol(argv[2]) : VEC_N;
    const long every = (argc > 3) ? atol(argv[3]) : 100;
    steps = (steps < 0) ? 0 : (steps > VEC_N ? VEC_N : steps);
    cfg.dt_s = (int32_t)SINS_Q_CONST(1.0 / VEC_RATE_HZ, SINS_Q_DT_FRAC);
    cfg.lat_rad = (int32_t)SINS_Q_CONST(VEC_LAT_RAD, SINS_Q_ANGLE_FRAC);
    cfg.lon_rad = (int32_t)SINS_Q_CONST(VEC_LON_RAD, SINS_Q_ANGLE_FRAC);
    cfg.alt_m = (int32_t)SINS_Q_CONST(VEC_ALT_M, SINS_Q_PC_FRAC);
    cfg.azimuth_rad = (int32_t)SINS_Q_CONST(VEC_AZIMUTH_RAD, SINS_Q_ANGLE_FRAC);
    cfg.pitch_rad = (int32_t)SINS_Q_CONST(VEC_PITCH_RAD, SINS_Q_ANGLE_FRAC);
    cfg.yaw_rad = (int32_t)SINS_Q_CONST(VEC_YAW_RAD, SINS_Q_ANGLE_FRAC);
    cfg.roll_rad = (int32_t)SINS_Q_CONST(VEC_ROLL_RAD, SINS_Q_ANGLE_FRAC);
    cfg.vel_launch_mps[0] = SINS_Q_CONST(VEC_VEL_X_MPS, SINS_Q_VEL_FRAC);
    cfg.vel_launch_mps[1] = SINS_Q_CONST(VEC_VEL_Y_MPS, SINS_Q_VEL_FRAC);
    cfg.vel_launch_mps[2] = SINS_Q_CONST(VEC_VEL_Z_MPS, SINS_Q_VEL_FRAC);
    cfg.gravity = VEC_EARTH_GRAVITY ? SINS_GRAVITY_EARTH : SINS_GRAVITY_FLAT;
    cfg.earth_rotation = VEC_EARTH_ROTATION;
    static sins_q_state_t st;
    if (sins_q_init(&st, &cfg) != SINS_OK) {
        printf("sins_q_init refused the configuration\n");
        return 1;
    }
    const long printed = run(&st, steps, every);
    printf("E model=%s steps=%ld printed=%ld state_bytes=%lu\n", argv[1], steps, printed,
           (unsigned long)sizeof st);
    return 0;
}
