/* sins_earth.c - see sins_earth.h. */
#include "sins_earth.h"

#include "sins_defaults.h"

void sins_earth_default(sins_earth_param_t *e)
{
    const double f = SINS_EARTH_F, M = SINS_EARTH_MASS_KG;
    const double A = SINS_EARTH_MOMENT_A, B = SINS_EARTH_MOMENT_B, C = SINS_EARTH_MOMENT_C;
    e->a_m = SINS_R(SINS_EARTH_A_M);
    e->b_m = SINS_R(SINS_EARTH_B_M);
    e->c_m = SINS_R(SINS_EARTH_C_M);
    e->GM_m3ps2 = (sins_real_t)(f * M);
    e->dBA_m2 = (sins_real_t)((B - A) / M);
    e->dCA_m2 = (sins_real_t)((C - A) / M);
    e->omega_ie_radps = SINS_R(SINS_EARTH_RATE_RADPS);
}

/* With B = A + dB, C = A + dC and u = P0/r, U = fM/r + f(3A + dB + dC - 3(A + dB uy^2 + dC uz^2))
 * / (2 r^3) = fM/r + fM (dB (1 - 3 uy^2) + dC (1 - 3 uz^2)) / (2 r^3) (per unit mass, dB, dC / M).
 * grad: g_j = -(fM / r^2) u_j [1 + (3/2)(dB + dC)/r^2 + 3 d_j / r^2 - (15/2)(dB uy^2 + dC uz^2)/r^2]
 * with d = (0, dB, dC). */
void sins_earth_gravity(const sins_earth_param_t *e, const sins_real_t P0_m[3], sins_real_t g0[3])
{
    const sins_real_t r2 = sins_v3_dot(P0_m, P0_m);
    const sins_real_t r = SINS_SQRT(r2);
    const sins_real_t inv_r = SINS_R(1.0) / r;
    const sins_real_t u[3] = {P0_m[0] * inv_r, P0_m[1] * inv_r, P0_m[2] * inv_r};
    const sins_real_t inv_r2 = inv_r * inv_r;
    const sins_real_t dB = e->dBA_m2 * inv_r2, dC = e->dCA_m2 * inv_r2; /* ~1e-5, ~1e-3 */
    const sins_real_t common = SINS_R(1.5) * (dB + dC)
                             - SINS_R(7.5) * (dB * u[1] * u[1] + dC * u[2] * u[2]);
    const sins_real_t d[3] = {SINS_R(0.0), dB, dC};
    const sins_real_t g_r = e->GM_m3ps2 * inv_r2;
    for (int j = 0; j < 3; ++j) {
        g0[j] = -g_r * u[j] * (SINS_R(1.0) + common + SINS_R(3.0) * d[j]);
    }
}

sins_real_t sins_earth_surface_radius(const sins_earth_param_t *e, const sins_real_t u[3])
{
    const sins_real_t x = u[0] / e->a_m, y = u[1] / e->b_m, z = u[2] / e->c_m;
    return SINS_R(1.0) / SINS_SQRT(x * x + y * y + z * z);
}

void sins_earth_geocentric(const sins_earth_param_t *e, const sins_real_t P0_m[3],
                           sins_real_t *lat_rad, sins_real_t *lon_rad, sins_real_t *h_m)
{
    const sins_real_t rxy = SINS_SQRT(P0_m[0] * P0_m[0] + P0_m[1] * P0_m[1]);
    const sins_real_t r = SINS_SQRT(rxy * rxy + P0_m[2] * P0_m[2]);
    if (!(r > SINS_R(0.0))) {
        const sins_real_t z0[3] = {SINS_R(0.0), SINS_R(0.0), SINS_R(1.0)};
        *lat_rad = SINS_R(0.0);
        *lon_rad = SINS_R(0.0);
        *h_m = -sins_earth_surface_radius(e, z0);
        return;
    }
    const sins_real_t u[3] = {P0_m[0] / r, P0_m[1] / r, P0_m[2] / r};
    *lat_rad = SINS_ATAN2(P0_m[2], rxy);
    *lon_rad = SINS_ATAN2(P0_m[1], P0_m[0]);
    *h_m = r - sins_earth_surface_radius(e, u);
}

void sins_earth_radial(sins_real_t lat_rad, sins_real_t lon_rad, sins_real_t u[3])
{
    const sins_real_t cl = SINS_COS(lat_rad);
    u[0] = cl * SINS_COS(lon_rad);
    u[1] = cl * SINS_SIN(lon_rad);
    u[2] = SINS_SIN(lat_rad);
}

void sins_earth_launch_axes(sins_real_t lat_rad, sins_real_t lon_rad, sins_real_t az_rad,
                            sins_m3_t *M_CO)
{
    const sins_real_t sp = SINS_SIN(lat_rad), cp = SINS_COS(lat_rad);
    const sins_real_t sl = SINS_SIN(lon_rad), cl = SINS_COS(lon_rad);
    const sins_real_t sa = SINS_SIN(az_rad), ca = SINS_COS(az_rad);
    const sins_real_t up[3] = {cp * cl, cp * sl, sp};
    const sins_real_t north[3] = {-sp * cl, -sp * sl, cp};
    const sins_real_t east[3] = {-sl, cl, SINS_R(0.0)};
    for (int i = 0; i < 3; ++i) {
        M_CO->m[i][0] = ca * north[i] + sa * east[i]; /* XC */
        M_CO->m[i][1] = up[i];                        /* YC */
        M_CO->m[i][2] = ca * east[i] - sa * north[i]; /* ZC = XC x YC */
    }
}

void sins_earth_launch_origin(const sins_earth_param_t *e, sins_real_t lat_rad, sins_real_t lon_rad,
                              sins_real_t h0_m, sins_real_t P_L_m[3])
{
    sins_real_t u[3];
    sins_earth_radial(lat_rad, lon_rad, u);
    const sins_real_t r = sins_earth_surface_radius(e, u) + h0_m;
    for (int i = 0; i < 3; ++i) {
        P_L_m[i] = r * u[i];
    }
}

void sins_earth_launch_to_pc(const sins_m3_t *M_CO, const sins_real_t P_L_m[3],
                             const sins_real_t R_C_m[3], sins_real_t P0_m[3])
{
    sins_m3_mul_v3(P0_m, M_CO, R_C_m);
    for (int i = 0; i < 3; ++i) {
        P0_m[i] += P_L_m[i];
    }
}

void sins_earth_pc_to_launch(const sins_m3_t *M_CO, const sins_real_t P_L_m[3],
                             const sins_real_t P0_m[3], sins_real_t R_C_m[3])
{
    const sins_real_t d[3] = {P0_m[0] - P_L_m[0], P0_m[1] - P_L_m[1], P0_m[2] - P_L_m[2]};
    sins_m3t_mul_v3(R_C_m, M_CO, d);
}
