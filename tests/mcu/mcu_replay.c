/*
 * mcu_replay.c - the navigation core over the built-in test vector (sim/mcu_vector.py), for the
 * Cortex-M4F image in QEMU and, from the same source, for the host float build: both print the
 * same lines, every real as the hex bits of its float, so a test can compare them exactly.
 *
 *   mcu_replay linear|static|dynamic [STEPS [EVERY]]
 *
 * Prints "S k status omega[3] W[3] pitch yaw roll V[3](hi lo) R[3](hi lo) lat lon h" for every
 * EVERY-th solution and the last one. STEPS = 0 runs sins_init only (the instruction-count base).
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sins.h"
#include "vector.h"

static unsigned long bits(sins_real_t v)
{
    uint32_t u;
    _Static_assert(sizeof(sins_real_t) == 4, "the harness prints float bits");
    memcpy(&u, &v, sizeof u);
    return (unsigned long)u;
}

static void print_solution(const sins_solution_t *s)
{
    const sins_real_t r[] = {
        s->omega_body_radps[0], s->omega_body_radps[1], s->omega_body_radps[2],
        s->W_body_mps2[0], s->W_body_mps2[1], s->W_body_mps2[2],
        s->pitch_rad, s->yaw_rad, s->roll_rad,
        s->V_launch_mps[0].hi, s->V_launch_mps[0].lo, s->V_launch_mps[1].hi,
        s->V_launch_mps[1].lo, s->V_launch_mps[2].hi, s->V_launch_mps[2].lo,
        s->R_launch_m[0].hi, s->R_launch_m[0].lo, s->R_launch_m[1].hi,
        s->R_launch_m[1].lo, s->R_launch_m[2].hi, s->R_launch_m[2].lo,
        s->lat_rad, s->lon_rad, s->h_m,
    };
    printf("S %lu %lu", (unsigned long)s->k, (unsigned long)s->status);
    for (size_t i = 0; i < sizeof r / sizeof r[0]; ++i) {
        printf(" %08lx", bits(r[i]));
    }
    printf("\n");
}

/* The measured region for the instruction counts: STEPS calls of sins_step. */
__attribute__((noinline)) static long run(sins_state_t *st, long steps, long every)
{
    sins_solution_t sol;
    long printed = 0;
    for (long k = 0; k < steps; ++k) {
        sins_sample_t smp;
        memset(&smp, 0, sizeof smp);
        for (int j = 0; j < 3; ++j) {
            smp.beta_rad[j] = (sins_real_t)vec_angles[k][j] * (sins_real_t)(1.0 / 262144.0);
            smp.phi_rad[j] = (sins_real_t)vec_angles[k][3 + j] * (sins_real_t)(1.0 / 262144.0);
        }
        if (sins_step(st, &smp, &sol) == 1 && every > 0 && sol.k % (uint32_t)every == 0u) {
            print_solution(&sol);
            ++printed;
        }
    }
    if (steps > 0 && sins_finish(st, &sol) == 1) {
        print_solution(&sol);
        ++printed;
    }
    return printed;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        printf("usage: mcu_replay linear|static|dynamic [STEPS [EVERY]]\n");
        return 2;
    }
    sins_config_t cfg;
    sins_config_default(&cfg);
    if (!sins_model_from_name(argv[1], &cfg.model)) {
        printf("unknown model %s\n", argv[1]);
        return 2;
    }
    long steps = (argc > 2) ? atol(argv[2]) : VEC_N;
    const long every = (argc > 3) ? atol(argv[3]) : 100;
    steps = (steps < 0) ? 0 : (steps > VEC_N ? VEC_N : steps);
    const double vel[3] = VEC_VEL_MPS;
    cfg.dt_s = (sins_real_t)(1.0 / VEC_RATE_HZ);
    cfg.lat_rad = (sins_real_t)VEC_LAT_RAD;
    cfg.lon_rad = (sins_real_t)VEC_LON_RAD;
    cfg.alt_m = (sins_real_t)VEC_ALT_M;
    cfg.azimuth_rad = (sins_real_t)VEC_AZIMUTH_RAD;
    cfg.pitch_rad = (sins_real_t)VEC_PITCH_RAD;
    cfg.yaw_rad = (sins_real_t)VEC_YAW_RAD;
    cfg.roll_rad = (sins_real_t)VEC_ROLL_RAD;
    for (int j = 0; j < 3; ++j) {
        cfg.vel_launch_mps[j] = (sins_real_t)vel[j];
    }
    cfg.gravity = VEC_EARTH_GRAVITY ? SINS_GRAVITY_EARTH : SINS_GRAVITY_FLAT;
    cfg.earth_rotation = VEC_EARTH_ROTATION;
    static sins_state_t st;
    if (sins_init(&st, &cfg) != SINS_OK) {
        printf("sins_init refused the configuration\n");
        return 1;
    }
    const long printed = run(&st, steps, every);
    printf("E model=%s steps=%ld printed=%ld state_bytes=%lu\n", argv[1], steps, printed,
           (unsigned long)sizeof st);
    return 0;
}
