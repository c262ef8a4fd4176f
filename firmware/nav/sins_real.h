/*
 * sins_real.h - the real type of the navigation core, chosen at build time.
 *
 * Build with -DSINS_REAL_FLOAT=1 for the single-precision twin; the default is double.
 * Every literal in the core goes through SINS_R() so that neither build promotes silently.
 */
#ifndef SINS_REAL_H
#define SINS_REAL_H

#include <math.h>

/* SINS_COLD: a function run once per configuration (init, config checks, the geodesy's init),
 * never on a step's path: GCC optimises it for size (the node image's flash budget). */
#if defined(__GNUC__)
#define SINS_COLD __attribute__((cold))
#else
#define SINS_COLD
#endif

#if defined(SINS_REAL_FLOAT) && SINS_REAL_FLOAT
typedef float sins_real_t;
#define SINS_R(x) ((float)(x))
#define SINS_SIN sins_sinf /* sins_math.c: sins_sincosf, <= 1.2e-7; no libm reduction */
#define SINS_COS sins_cosf
#define SINS_SQRT sqrtf
#define SINS_FABS fabsf
#define SINS_ATAN2 sins_atan2f /* sins_math.c: polynomial, <= 3e-7 rad; libm's costs 3x */
#define SINS_REAL_EPS SINS_R(1.1920929e-7)
#define SINS_REAL_NAME "float"
#else
typedef double sins_real_t;
#define SINS_R(x) ((double)(x))
#define SINS_SIN sin
#define SINS_COS cos
#define SINS_SQRT sqrt
#define SINS_FABS fabs
#define SINS_ATAN2 atan2
#define SINS_REAL_EPS SINS_R(2.220446049250313e-16)
#define SINS_REAL_NAME "double"
#endif

/* True when x is neither NaN nor +-Inf (no libm call, works under -ffinite-math too). */
#define SINS_ISFINITE(x) (((x) == (x)) && ((x) - (x) == SINS_R(0.0)))

#endif /* SINS_REAL_H */
