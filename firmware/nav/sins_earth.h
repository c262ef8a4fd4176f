/*
 * sins_earth.h - the triaxial Earth of the paper: MacCullagh gravity (eq. 15, 19 corrected), the
 * triaxial Krasovsky ellipsoid (eq. 17, 20-21), the launch frame and its link to planetocentric
 * axes (eq. 16, 18). Planetocentric axes O0 X0 Y0 Z0 are right-handed (docs/conventions.md): Z0 polar,
 * X0 at longitude 0, Y0 at 90 deg E. Errata 5-9 are derived in docs/equations.md.
 * No state, no heap; every function is O(1).
 */
#ifndef SINS_EARTH_H
#define SINS_EARTH_H

#include "sins_math.h"

typedef struct {
    sins_real_t a_m;          /* ellipsoid semi-axis along X0 */
    sins_real_t b_m;          /* ellipsoid semi-axis along Y0 */
    sins_real_t c_m;          /* polar semi-axis */
    sins_real_t GM_m3ps2;     /* f M, erratum 5: 3.9873e14 (printed e25) */
    sins_real_t dBA_m2;       /* (B - A) / M, equatorial ellipticity of the inertia */
    sins_real_t dCA_m2;       /* (C - A) / M */
    sins_real_t omega_ie_radps; /* Earth rate about Z0 */
} sins_earth_param_t;

/* The constants of docs/conventions.md (A, B, C = 8.0101e37, 8.0103e37, 8.0365e37 kg m^2,
 * M = 5.9742e24 kg, f = 6.6742e-11, a, b, c = 6378351.3, 6378137.7, 6356863 m). */
void sins_earth_default(sins_earth_param_t *e);

/* Gravitational acceleration (m/s^2, planetocentric axes) at P0 (m): the gradient of
 * U = fM/r + f(A + B + C - 3I)/(2 r^3), I = A ux^2 + B uy^2 + C uz^2, written with A taken out
 * (it cancels) so that float keeps the J2-sized terms: ~40 flops, one sqrt. */
void sins_earth_gravity(const sins_earth_param_t *e, const sins_real_t P0_m[3], sins_real_t g0[3]);

/* Radius of the ellipsoid along the unit vector u (erratum 7): 1/sqrt(ux^2/a^2 + uy^2/b^2 + uz^2/c^2). */
sins_real_t sins_earth_surface_radius(const sins_earth_param_t *e, const sins_real_t u[3]);

/* Geocentric latitude, longitude (rad) and planetocentric altitude along the radius (m) of P0
 * (eq. 20-21: h = |P0| - rho(u)). At the centre (|P0| = 0) returns 0, 0, -rho(Z0). */
void sins_earth_geocentric(const sins_earth_param_t *e, const sins_real_t P0_m[3],
                           sins_real_t *lat_rad, sins_real_t *lon_rad, sins_real_t *h_m);

/* Unit radial of a geocentric latitude and longitude. */
void sins_earth_radial(sins_real_t lat_rad, sins_real_t lon_rad, sins_real_t u[3]);

/* M_CO (erratum 8): columns XC, YC, ZC in planetocentric axes; YC up the geocentric radial, XC at
 * azimuth az from local north towards east, ZC = XC x YC. Orthonormal, determinant +1. */
void sins_earth_launch_axes(sins_real_t lat_rad, sins_real_t lon_rad, sins_real_t az_rad,
                            sins_m3_t *M_CO);

/* Planetocentric position of the launch point: (rho(u) + h0) u. */
void sins_earth_launch_origin(const sins_earth_param_t *e, sins_real_t lat_rad, sins_real_t lon_rad,
                              sins_real_t h0_m, sins_real_t P_L_m[3]);

/* eq. (16) corrected: P0 = P_L + M_CO R_C, and its inverse R_C = M_CO^T (P0 - P_L). */
void sins_earth_launch_to_pc(const sins_m3_t *M_CO, const sins_real_t P_L_m[3],
                             const sins_real_t R_C_m[3], sins_real_t P0_m[3]);
void sins_earth_pc_to_launch(const sins_m3_t *M_CO, const sins_real_t P_L_m[3],
                             const sins_real_t P0_m[3], sins_real_t R_C_m[3]);

/* ---- Geodesy in two-float (value = hi + lo, sins_acc_t) for the float build -----------------
 * A float holds a planetocentric coordinate to ~0.5 m and an angle to ~1e-7 rad (0.6 m), so the
 * float build cannot form P0 = P_L + M_CO R_C (eq. 16) and its latitude in float. sins_earth_geo
 * holds P_L and M_CO as hi + lo pairs (built at init in float arithmetic alone: no soft double on
 * the MCU) and sins_earth_geocentric2 evaluates eq. (16), (20)-(21) in hi + lo: error-free sums
 * and products (Knuth, FMA), atan2 from a table of atan(k/64) in hi + lo plus the series of the
 * small remainder, the ellipsoid radius as c (1 + g(q)) with the small g in float. Worst case
 * 1 cm in the float build over the DBC's NAV_XY/NAV_Z range (tests/unit/test_earth.c). */
/* Offsets (launch axes, per axis, m) up to which sins_earth_geocentric2 takes increments. */
#define SINS_EARTH_NEAR_M SINS_R(8192.0)

typedef struct {
    sins_acc_t P_L_m[3];   /* launch point, planetocentric */
    sins_acc_t M_CO[3][3]; /* launch axes in planetocentric axes, row-major as sins_m3_t */
    sins_real_t c_m;       /* polar semi-axis */
    sins_real_t ka, kb;    /* 1 - c^2/a^2, 1 - c^2/b^2: rho(u) = c / sqrt(1 - ka ux^2 - kb uy^2) */
    /* near the launch point (sins_earth_geocentric2's increments): the launch point's own
     * geocentric lat, lon, h in hi + lo, and in float its radius, radial, the sine and cosine of
     * its latitude and of the azimuth, the excess's first two derivatives in q there */
    sins_acc_t lat0_rad, lon0_rad, h0_m;
    sins_real_t r0_m, u0[3], sin_lat0, cos_lat0, sin_az, cos_az, ex1, ex2;
    int near_ok; /* 0 at a pole (cos lat <= 1e-6): the local axes' meridian is undefined there */
} sins_earth_geo_t;

/* The launch point's constants of sins_earth_geocentric2 (init only; ~1 us of float work). */
void sins_earth_geo_init(const sins_earth_param_t *e, sins_real_t lat_rad, sins_real_t lon_rad,
                         sins_real_t h0_m, sins_real_t az_rad, sins_earth_geo_t *g);

/* As sins_earth_geocentric of P0 = P_L + M_CO R_C (eq. 16) with R_C = hi + lo (launch axes, m);
 * each result as hi + lo. lon in (-pi, pi]. At the centre returns 0, 0, -c.
 * Within SINS_EARTH_NEAR_M of the launch point per axis (and off the pole's neighbourhood) the
 * launch point's lat, lon, h plus increments in float from the offset in local north, up, east
 * (exact spherical relations, atan of ratios below 1/32 by its series): 2.5 times fewer
 * instructions, within 5 mm; beyond, the sums in hi + lo. */
void sins_earth_geocentric2(const sins_earth_geo_t *g, const sins_acc_t R_C_m[3],
                            sins_acc_t *lat_rad, sins_acc_t *lon_rad, sins_acc_t *h_m);

/* atan2(y, x) of hi + lo arguments, as hi + lo (error ~5e-10 rad in float). atan2(0, 0) = 0. */
void sins_earth_atan2_2(const sins_acc_t *y, const sins_acc_t *x, sins_acc_t *a);

#endif /* SINS_EARTH_H */
