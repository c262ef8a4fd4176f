/*
 * sins_bench - cost of sins_step per sample for one model: prints the median wall time per step
 * over several repetitions. Under `valgrind --tool=callgrind --toggle-collect=bench_run` the
 * instruction count of bench_run() divided by the step count is the instructions per step.
 * Built with -DSINS_BENCH_Q it drives the fixed-point core (sins_q_step, firmware/nav/fixed)
 * on the same samples, rounded to its angle format before the measured region.
 * usage: sins_bench linear|static|dynamic [steps] [repetitions]
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "sins.h"
#ifdef SINS_BENCH_Q
#include <math.h>

#include "sins_q.h"
typedef sins_q_state_t bench_state_t;
typedef sins_q_solution_t bench_solution_t;
#define BENCH_STEP sins_q_step
#define BENCH_REAL_NAME "fixed"
#define BENCH_POS(sol) ((double)(sol).R_launch_m[0])
#else
typedef sins_state_t bench_state_t;
typedef sins_solution_t bench_solution_t;
#define BENCH_STEP sins_step
#define BENCH_REAL_NAME SINS_REAL_NAME
#define BENCH_POS(sol) ((double)(sol).R_launch_m[0].hi)
#endif

#define MAX_STEPS 20000
#define MAX_REPS 15

static sins_sample_t samples[MAX_STEPS];
#ifdef SINS_BENCH_Q
static sins_q_sample_t samples_q[MAX_STEPS];

/* The samples in the fixed core's angle format, round(x 2^SINS_Q_ANGLE_FRAC). */
static void make_samples_q(int n)
{
    for (int k = 0; k < n; ++k) {
        for (int i = 0; i < 3; ++i) {
            samples_q[k].beta_rad[i] =
                (int32_t)lround(ldexp((double)samples[k].beta_rad[i], SINS_Q_ANGLE_FRAC));
            samples_q[k].phi_rad[i] =
                (int32_t)lround(ldexp((double)samples[k].phi_rad[i], SINS_Q_ANGLE_FRAC));
        }
        samples_q[k].missing = 0;
    }
}
#define BENCH_SAMPLES samples_q
#else
#define BENCH_SAMPLES samples
#endif

/* A gentle tumbling maneuver: rates ~1 rad/s, specific force ~1 g, as the instruments show it. */
static void make_samples(int n, double dt)
{
    for (int k = 0; k < n; ++k) {
        const double t = k * dt;
        const double w[3] = {0.8 * sin(1.3 * t), 0.6 * cos(0.9 * t), 0.5 * sin(2.1 * t + 0.4)};
        const double f[3] = {1.5 * sin(0.7 * t), 9.8 + 2.0 * cos(1.1 * t), 1.2 * sin(1.9 * t)};
        for (int i = 0; i < 3; ++i) {
            const int g = (i + 2) % 3; /* instrument i reads its angle about axis g */
            samples[k].beta_rad[g] = (sins_real_t)(-0.237 * w[i] / 2.8);
            samples[k].phi_rad[g] = (sins_real_t)(-0.036 * f[i] / 1.56);
        }
        samples[k].missing = 0;
    }
}

/* The measured region: n calls of sins_step. Returns a checksum so nothing is optimised away. */
__attribute__((noinline)) double bench_run(bench_state_t *st, int n, unsigned long *iters);
__attribute__((noinline)) double bench_run(bench_state_t *st, int n, unsigned long *iters)
{
    bench_solution_t sol;
    double acc = 0.0;
    for (int k = 0; k < n; ++k) {
        if (BENCH_STEP(st, &BENCH_SAMPLES[k], &sol) == 1) {
            acc += BENCH_POS(sol);
            *iters += sol.newton_iter;
        }
    }
    return acc;
}

static int cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: %s linear|static|dynamic [steps] [repetitions]\n", argv[0]);
        return 1;
    }
    sins_config_t cfg;
    sins_config_default(&cfg);
    if (!sins_model_from_name(argv[1], &cfg.model)) {
        fprintf(stderr, "unknown model %s\n", argv[1]);
        return 1;
    }
    int n = (argc > 2) ? (int)strtol(argv[2], NULL, 10) : MAX_STEPS;
    int reps = (argc > 3) ? (int)strtol(argv[3], NULL, 10) : 7;
    n = (n < 1) ? 1 : (n > MAX_STEPS ? MAX_STEPS : n);
    reps = (reps < 1) ? 1 : (reps > MAX_REPS ? MAX_REPS : reps);
    make_samples(n, (double)cfg.dt_s);
#ifdef SINS_BENCH_Q
    make_samples_q(n);
    sins_q_config_t qcfg;
    sins_q_config_default(&qcfg);
    qcfg.model = cfg.model;
#endif
    double ns[MAX_REPS] = {0.0};
    double check = 0.0;
    unsigned long iters = 0;
    static bench_state_t st;
    for (int r = 0; r < reps; ++r) {
#ifdef SINS_BENCH_Q
        if (sins_q_init(&st, &qcfg) != SINS_OK) {
#else
        if (sins_init(&st, &cfg) != SINS_OK) {
#endif
            fprintf(stderr, "sins_init failed\n");
            return 1;
        }
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        check += bench_run(&st, n, &iters);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        ns[r] = ((double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec)) / n;
    }
    qsort(ns, (size_t)reps, sizeof ns[0], cmp_double);
    printf("model=%s real=%s steps=%d reps=%d ns_per_step_median=%.1f state_bytes=%zu "
           "newton_iter_mean=%.2f check=%g\n", argv[1], BENCH_REAL_NAME, n, reps, ns[reps / 2],
           sizeof(bench_state_t), (double)iters / ((double)reps * (double)(n - 1)), check);
    return 0;
}
