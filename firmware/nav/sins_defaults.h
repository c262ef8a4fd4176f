/*
 * sins_defaults.h - the default configuration, once for both cores: Table 1 of the paper (the
 * instruments' parameters per axis), the Earth model's constants and the run defaults, as
 * literals. sins_config_default() (sins.c, sins_earth.c) casts them to the real type,
 * sins_q_config_default() (fixed/sins_q.c) converts them to its formats at compile time.
 * No type here: the fixed build includes it too.
 */
#ifndef SINS_DEFAULTS_H
#define SINS_DEFAULTS_H

/* Table 1: every gyro has H = 0.237 and C = 2.8, every accelerometer m = 30e-3, L = 12e-3 and
 * ky = 15.6e-3 (SI units) */
#define SINS_T1_GYRO_H 0.237
#define SINS_T1_GYRO_C 2.8
#define SINS_T1_ACC_M 30e-3
#define SINS_T1_ACC_L 12e-3
#define SINS_T1_ACC_KY 15.6e-3
/* X(axis, Q, H, C, B, b) per gyro */
#define SINS_T1_GYROS(X)                                                                       \
    X(0, 4.3e-5, SINS_T1_GYRO_H, SINS_T1_GYRO_C, 3.9e-5, 1.25e-2)                              \
    X(1, 4.8e-5, SINS_T1_GYRO_H, SINS_T1_GYRO_C, 4.4e-5, 1.33e-2)                              \
    X(2, 5.85e-5, SINS_T1_GYRO_H, SINS_T1_GYRO_C, 5.3e-5, 1.46e-2)
/* X(axis, m, L, ky, I, kd, Q_coulomb) per accelerometer */
#define SINS_T1_ACCELS(X)                                                                      \
    X(0, SINS_T1_ACC_M, SINS_T1_ACC_L, SINS_T1_ACC_KY, 4.4e-6, 3.7e-4, 0.0)                    \
    X(1, SINS_T1_ACC_M, SINS_T1_ACC_L, SINS_T1_ACC_KY, 4.6e-6, 3.8e-4, 0.0)                    \
    X(2, SINS_T1_ACC_M, SINS_T1_ACC_L, SINS_T1_ACC_KY, 4.8e-6, 3.9e-4, 0.0)

/* The Earth: triaxial ellipsoid semi-axes (m), f and M, the principal moments A, B, C (kg m^2),
 * the rotation rate (rad/s) */
#define SINS_EARTH_A_M 6378351.3
#define SINS_EARTH_B_M 6378137.7
#define SINS_EARTH_C_M 6356863.0
#define SINS_EARTH_F 6.6742e-11
#define SINS_EARTH_MASS_KG 5.9742e24
#define SINS_EARTH_MOMENT_A 8.0101e37
#define SINS_EARTH_MOMENT_B 8.0103e37
#define SINS_EARTH_MOMENT_C 8.0365e37
#define SINS_EARTH_RATE_RADPS 7.292115e-5

/* Run defaults */
#define SINS_DEFAULT_DT_S 1e-3
#define SINS_DEFAULT_LAT_RAD (50.0 * 3.14159265358979323846 / 180.0)
#define SINS_DEFAULT_LON_RAD (36.25 * 3.14159265358979323846 / 180.0)
#define SINS_DEFAULT_NEWTON_MAX_ITER 8u
#define SINS_DEFAULT_ACC_DET_MIN 1e-3
#define SINS_DEFAULT_ANGLE_MAX_RAD 1.5
#define SINS_DEFAULT_STICK_RATE_RADPS 1e-4
#define SINS_LIMIT_HEADROOM 1.5 /* sins_config_limits_from_params: 50 % over the linear range */

#endif /* SINS_DEFAULTS_H */
