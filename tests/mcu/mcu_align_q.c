/*
 * mcu_align_q.c - the integer self-alignment (sins_q_align.h) over the built-in rest vector
 * (sim/mcu_vector.py --scenario rest), for the Cortex-M3 image in QEMU (mps2-an385, no FPU) and,
 * from the same source, for the host: integer arithmetic, so the two must print identical lines.
 *
 *   mcu_align_q PUSHES [FINISH]
 *
 * Starts an alignment over the vector's whole window (VEC_N samples), pushes the first PUSHES
 * samples (0: sins_q_align_init only, the instruction-count base) and, if FINISH is 1 and the
 * window is complete, runs sins_q_align_finish. Prints "A status reason value limit M_end[9]
 * sigma_level sigma_azimuth heading level_pitch level_roll" in hex (tools/mcu/bench.py: per push
 * = (count(PUSHES) - count(0)) / PUSHES; finish = count(VEC_N, 1) - count(VEC_N, 0)).
 * No floating point anywhere: the vector's launch values are converted at compile time.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sins_q.h"
#include "sins_q_align.h"
#include "vector.h"

static void hex64(int64_t x) /* two 32-bit halves: newlib-nano's printf has no %llx */
{
    const uint64_t u = (uint64_t)x;
    printf(" %08lx%08lx", (unsigned long)(u >> 32), (unsigned long)(u & 0xffffffffu));
}

static void print_result(const sins_q_align_result_t *r)
{
    printf("A %d %d", (int)r->status, (int)r->reason);
    hex64(r->value);
    hex64(r->limit);
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            printf(" %08lx", (unsigned long)(uint32_t)r->M_end[i][j]);
        }
    }
    hex64(r->sigma_level_rad);
    hex64(r->sigma_azimuth_rad);
    printf(" %08lx %08lx %08lx\n", (unsigned long)(uint32_t)r->heading_rad,
           (unsigned long)(uint32_t)r->level_pitch_rad, (unsigned long)(uint32_t)r->level_roll_rad);
}

/* Dither: uniform in +-DITHER units of 2^-28 rad (+-2^-18 rad, one frame LSB) from a 32-bit
 * LCG, so that the scatter is the instruments' and the azimuth resolves (a noise-free vector
 * is quantisation only: `uncertain`, docs/alignment.md). */
#define DITHER 1024
static uint32_t lcg = 1u;
static int32_t dither(void)
{
    lcg = lcg * 1664525u + 1013904223u;
    return (int32_t)((lcg >> 8) % (2u * DITHER + 1u)) - DITHER;
}

/* The measured region: PUSHES calls of sins_q_align_push, then the finish if asked. */
__attribute__((noinline)) static int run(sins_q_align_t *al, long pushes, int finish)
{
    int last = 0;
    for (long k = 0; k < pushes; ++k) {
        sins_q_sample_t smp;
        memset(&smp, 0, sizeof smp);
        for (int j = 0; j < 3; ++j) { /* 2^-18 rad -> 2^-28 rad: exact */
            smp.beta_rad[j] = vec_angles[k][j] * (1 << (SINS_Q_ANGLE_FRAC - 18)) + dither();
            smp.phi_rad[j] = vec_angles[k][3 + j] * (1 << (SINS_Q_ANGLE_FRAC - 18)) + dither();
        }
        last = sins_q_align_push(al, &smp);
        if (last < 0) {
            return last;
        }
    }
    if (finish && last == 1) {
        sins_q_align_result_t res;
        sins_q_align_finish(al, &res);
        print_result(&res);
    }
    return last;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        printf("usage: mcu_align_q PUSHES [FINISH]\n");
        return 2;
    }
    long pushes = atol(argv[1]);
    const int finish = (argc > 2) ? atoi(argv[2]) : 1;
    pushes = (pushes < 0) ? 0 : (pushes > VEC_N ? VEC_N : pushes);
    sins_q_config_t cfg;
    sins_q_config_default(&cfg);
    cfg.dt_s = (int32_t)SINS_Q_CONST(1.0 / VEC_RATE_HZ, SINS_Q_DT_FRAC);
    cfg.lat_rad = (int32_t)SINS_Q_CONST(VEC_LAT_RAD, SINS_Q_ANGLE_FRAC);
    cfg.lon_rad = (int32_t)SINS_Q_CONST(VEC_LON_RAD, SINS_Q_ANGLE_FRAC);
    cfg.alt_m = (int32_t)SINS_Q_CONST(VEC_ALT_M, SINS_Q_PC_FRAC);
    cfg.azimuth_rad = (int32_t)SINS_Q_CONST(VEC_AZIMUTH_RAD, SINS_Q_ANGLE_FRAC);
    cfg.gravity = VEC_EARTH_GRAVITY ? SINS_GRAVITY_EARTH : SINS_GRAVITY_FLAT;
    cfg.earth_rotation = VEC_EARTH_ROTATION;
    /* the window: (VEC_N - 1) samples of dt, n = floor(T/dt + 0.05) + 1 = VEC_N */
    const int32_t window_s = (int32_t)SINS_Q_CONST((double)(VEC_N - 1) / VEC_RATE_HZ,
                                                   SINS_QA_WIN_FRAC);
    static sins_q_align_t al;
    if (sins_q_align_init(&al, &cfg, window_s, 0, 0) != SINS_OK) {
        printf("sins_q_align_init refused the configuration\n");
        return 1;
    }
    if (sins_q_align_window_samples(&al) != (uint32_t)VEC_N) {
        printf("window of %lu samples, the vector has %d\n",
               (unsigned long)sins_q_align_window_samples(&al), VEC_N);
        return 1;
    }
    const int last = run(&al, pushes, finish);
    printf("E pushes=%ld last=%d state_bytes=%lu\n", pushes, last, (unsigned long)sizeof al);
    return last < 0 ? 1 : 0;
}
