/* sins_earth.c - see sins_earth.h. */
#include "sins_earth.h"

#include "sins_defaults.h"

SINS_COLD void sins_earth_default(sins_earth_param_t *e)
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
    *lon_rad = SINS_ATAN2(P0_m[1] + SINS_R(0.0), P0_m[0]); /* + 0: y = -0 gives +pi, in (-pi, pi] */
    *h_m = r - sins_earth_surface_radius(e, u);
}

void sins_earth_radial(sins_real_t lat_rad, sins_real_t lon_rad, sins_real_t u[3])
{
    const sins_real_t cl = SINS_COS(lat_rad);
    u[0] = cl * SINS_COS(lon_rad);
    u[1] = cl * SINS_SIN(lon_rad);
    u[2] = SINS_SIN(lat_rad);
}

SINS_COLD void sins_earth_launch_axes(sins_real_t lat_rad, sins_real_t lon_rad, sins_real_t az_rad,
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

SINS_COLD void sins_earth_launch_origin(const sins_earth_param_t *e, sins_real_t lat_rad, sins_real_t lon_rad,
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

/* ---- Two-float geodesy (sins_earth_geocentric2) -------------------------------------------- */

#if defined(SINS_REAL_FLOAT) && SINS_REAL_FLOAT
#define DF_SPLIT SINS_R(4097.0) /* 2^12 + 1: Dekker's split of a 24-bit significand */
#define SINS_FMA fmaf
/* A double constant as float hi + lo (folded at compile time). */
#define DF_C(x) {(float)(x), (float)((x) - (double)(float)(x))}
#else
#define DF_SPLIT SINS_R(134217729.0) /* 2^27 + 1 */
#define SINS_FMA fma
#define DF_C(x) {(x), 0.0}
#endif

typedef sins_acc_t df_t;

static const df_t DF_PI_2 = DF_C(1.5707963267948966);
static const df_t DF_PI = DF_C(3.141592653589793);
static const df_t DF_2PI = DF_C(6.283185307179586);

/* atan(k/64), k = 0..64 (Python: math.atan(k / 64)). */
static const df_t ATAN_K64[65] = {
    DF_C(0.0), DF_C(0.015623728620476831), DF_C(0.031239833430268277), DF_C(0.046840712915969654),
    DF_C(0.06241880999595735), DF_C(0.0779666338315423), DF_C(0.09347678115858947),
    DF_C(0.10894195698986579), DF_C(0.12435499454676144), DF_C(0.13970887428916365),
    DF_C(0.15499674192394097), DF_C(0.1702119252854744), DF_C(0.18534794999569476),
    DF_C(0.2003985538258785), DF_C(0.21535769969773805), DF_C(0.23021958727684372),
    DF_C(0.24497866312686414), DF_C(0.2596296294082575), DF_C(0.2741674511196588),
    DF_C(0.2885873618940774), DF_C(0.3028848683749714), DF_C(0.31705575320914703),
    DF_C(0.3310960767041321), DF_C(0.34500217720710513), DF_C(0.35877067027057225),
    DF_C(0.3723984466767542), DF_C(0.38588266939807375), DF_C(0.39922076957525254),
    DF_C(0.4124104415973873), DF_C(0.42544963737004227), DF_C(0.43833655985795783),
    DF_C(0.4510696559885235), DF_C(0.4636476090008061), DF_C(0.4760693303227612),
    DF_C(0.48833395105640554), DF_C(0.5004408131472942), DF_C(0.5123894603107377),
    DF_C(0.5241796287829132), DF_C(0.5358112379604637), DF_C(0.5472843809874369),
    DF_C(0.5585993153435624), DF_C(0.5697564534829784), DF_C(0.5807563535676704),
    DF_C(0.5915997103351114), DF_C(0.6022873461349642), DF_C(0.6128202021652414),
    DF_C(0.6231993299340659), DF_C(0.6334258829691446), DF_C(0.6435011087932844),
    DF_C(0.6534263411807619), DF_C(0.6632029927060933), DF_C(0.6728325475937632),
    DF_C(0.6823165548747481), DF_C(0.6916566218531999), DF_C(0.7008544078844502),
    DF_C(0.7099116184635249), DF_C(0.7188299996216245), DF_C(0.7276113326265107),
    DF_C(0.7362574289814281), DF_C(0.7447701257160751), DF_C(0.7531512809621944),
    DF_C(0.7614027698055784), DF_C(0.7695264804056583), DF_C(0.7775243103733478),
    DF_C(0.7853981633974483)
};

/* s + e = a + b exactly (Knuth's TwoSum). */
static df_t two_sum(sins_real_t a, sins_real_t b)
{
    const sins_real_t s = a + b;
    const sins_real_t bb = s - a;
    const df_t r = {s, (a - (s - bb)) + (b - bb)};
    return r;
}

/* s + e = a + b exactly when |a| >= |b| (Dekker's Fast2Sum). */
static df_t fast_two_sum(sins_real_t a, sins_real_t b)
{
    const sins_real_t s = a + b;
    const df_t r = {s, b - (s - a)};
    return r;
}

/* a = h + l with h of half the significand (Dekker/Veltkamp). */
static void split(sins_real_t a, sins_real_t *h, sins_real_t *l)
{
    const sins_real_t t = DF_SPLIT * a;
    *h = t - (t - a);
    *l = a - *h;
}

/* p + e = a b exactly: e = fma(a, b, -p) is exact, the error of a product being representable
 * (one VFMA on the Cortex-M4F; libm's fmaf elsewhere, exact here even where it rounds twice,
 * as a b - p needs no rounding in double either). */
static df_t two_prod(sins_real_t a, sins_real_t b)
{
    const sins_real_t p = a * b;
    const df_t r = {p, SINS_FMA(a, b, -p)};
    return r;
}

static df_t df_add(df_t a, df_t b)
{
    const df_t s = two_sum(a.hi, b.hi);
    return fast_two_sum(s.hi, s.lo + (a.lo + b.lo));
}

static df_t df_mul(df_t a, df_t b)
{
    const df_t p = two_prod(a.hi, b.hi);
    return fast_two_sum(p.hi, p.lo + (a.hi * b.lo + a.lo * b.hi));
}

static df_t df_neg(df_t a)
{
    const df_t r = {-a.hi, -a.lo};
    return r;
}

static df_t df_of(sins_real_t x)
{
    const df_t r = {x, SINS_R(0.0)};
    return r;
}

/* sqrt(a) = s + (a - s^2) / (2 s), one Newton step from the float root. */
static df_t df_sqrt(df_t a)
{
    if (!(a.hi > SINS_R(0.0))) {
        return df_of(SINS_R(0.0));
    }
    const sins_real_t s = SINS_SQRT(a.hi);
    const df_t p = two_prod(s, s);
    return fast_two_sum(s, (((a.hi - p.hi) - p.lo) + a.lo) / (SINS_R(2.0) * s));
}

/* atan2 in hi + lo: with t = num/den in [0, 1] and t0 = k/64 the nearest table point,
 * atan t = atan t0 + atan tau, tau = (num - t0 den) / (den + t0 num), |tau| <= 1/128, and
 * atan tau = tau - tau^3/3 + tau^5/5 (the next term: 3e-16). num - t0 den is exact in its leading
 * part: t0 has 7 bits, so t0 times the halves of den's split is exact, and the difference of two
 * numbers within a factor 2 is exact (Sterbenz). */
void sins_earth_atan2_2(const sins_acc_t *y, const sins_acc_t *x, sins_acc_t *a)
{
    /* signs of hi + lo (hi = 0 with lo < 0 is negative: lon stays in (-pi, pi]) */
    const int xneg = x->hi < SINS_R(0.0) || (x->hi == SINS_R(0.0) && x->lo < SINS_R(0.0));
    const int yneg = y->hi < SINS_R(0.0) || (y->hi == SINS_R(0.0) && y->lo < SINS_R(0.0));
    const df_t ax = xneg ? df_neg(*x) : *x;
    const df_t ay = yneg ? df_neg(*y) : *y;
    if (ax.hi == SINS_R(0.0) && ay.hi == SINS_R(0.0)) {
        *a = df_of(SINS_R(0.0)); /* the origin; a NaN goes on to a NaN */
        return;
    }
    const int swap = ay.hi > ax.hi;
    const df_t num = swap ? ax : ay, den = swap ? ay : ax;
    const sins_real_t t = num.hi / den.hi; /* 0 .. 1, or NaN from a NaN or infinite argument */
    const int k = (t >= SINS_R(0.0) && t <= SINS_R(1.0)) ? (int)(t * SINS_R(64.0) + SINS_R(0.5)) : 0;
    const sins_real_t t0 = (sins_real_t)k * SINS_R(0.015625);
    sins_real_t dh, dl;
    split(den.hi, &dh, &dl);
    const sins_real_t n = ((num.hi - t0 * dh) - t0 * dl) + (num.lo - t0 * den.lo);
    const sins_real_t tau = n / (den.hi + t0 * num.hi);
    df_t r = two_sum(ATAN_K64[k].hi, tau);
    const sins_real_t tau2 = tau * tau;
    r = fast_two_sum(r.hi, r.lo + (ATAN_K64[k].lo
                                   - tau * tau2 * (SINS_R(0.3333333333333333) - SINS_R(0.2) * tau2)));
    if (swap) {
        r = df_add(DF_PI_2, df_neg(r));
    }
    if (xneg) {
        r = df_add(DF_PI, df_neg(r));
    }
    *a = yneg ? df_neg(r) : r;
}

/* sin and cos of the float angle x in hi + lo: the float pair (s0, c0), then the rotation by
 * the pair's own angle error eta = atan2_2(s0, c0) - x and the norm error d = s0^2 + c0^2 - 1,
 * to first order (eta, d ~ 1e-7: the second order is 1e-14). */
static void df_sincos(sins_real_t x, df_t *s, df_t *c)
{
    const sins_real_t s0 = SINS_SIN(x), c0 = SINS_COS(x);
    const df_t S = df_of(s0), C = df_of(c0);
    df_t A;
    sins_earth_atan2_2(&S, &C, &A);
    df_t eta = df_add(A, df_of(-x));
    if (eta.hi > DF_PI.hi) {
        eta = df_add(eta, df_neg(DF_2PI));
    } else if (eta.hi < -DF_PI.hi) {
        eta = df_add(eta, DF_2PI);
    }
    const sins_real_t e = eta.hi + eta.lo;
    const sins_real_t d = df_add(df_add(two_prod(s0, s0), two_prod(c0, c0)), df_of(SINS_R(-1.0))).hi;
    *s = two_sum(s0, -c0 * e - SINS_R(0.5) * d * s0);
    *c = two_sum(c0, s0 * e - SINS_R(0.5) * d * c0);
}

/* 1/sqrt(1 - q) - 1 = q / (s (1 + s)), s = sqrt(1 - q): small, so float keeps it. */
static sins_real_t radius_excess(const sins_earth_geo_t *g, sins_real_t ux, sins_real_t uy)
{
    const sins_real_t q = g->ka * ux * ux + g->kb * uy * uy;
    const sins_real_t s = SINS_SQRT(SINS_R(1.0) - q);
    return q / (s * (SINS_R(1.0) + s));
}

static void geocentric2_full(const sins_earth_geo_t *g, const sins_acc_t R_C_m[3],
                             sins_acc_t *lat_rad, sins_acc_t *lon_rad, sins_acc_t *h_m);

SINS_COLD void sins_earth_geo_init(const sins_earth_param_t *e, sins_real_t lat_rad, sins_real_t lon_rad,
                         sins_real_t h0_m, sins_real_t az_rad, sins_earth_geo_t *g)
{
    df_t sp, cp, sl, cl, sa, ca;
    df_sincos(lat_rad, &sp, &cp);
    df_sincos(lon_rad, &sl, &cl);
    df_sincos(az_rad, &sa, &ca);
    const df_t up[3] = {df_mul(cp, cl), df_mul(cp, sl), sp};
    const df_t north[3] = {df_neg(df_mul(sp, cl)), df_neg(df_mul(sp, sl)), cp};
    const df_t east[3] = {df_neg(sl), cl, df_of(SINS_R(0.0))};
    for (int i = 0; i < 3; ++i) { /* as sins_earth_launch_axes */
        g->M_CO[i][0] = df_add(df_mul(ca, north[i]), df_mul(sa, east[i]));
        g->M_CO[i][1] = up[i];
        g->M_CO[i][2] = df_add(df_mul(ca, east[i]), df_neg(df_mul(sa, north[i])));
    }
    const sins_real_t a = e->a_m, b = e->b_m, c = e->c_m;
    g->c_m = c;
    g->ka = (a - c) * (a + c) / (a * a); /* a - c exact (Sterbenz) */
    g->kb = (b - c) * (b + c) / (b * b);
    /* P_L = (rho(u) + h0) u, rho = c (1 + excess) */
    const df_t r = df_add(two_sum(c, h0_m), df_of(c * radius_excess(g, up[0].hi, up[1].hi)));
    for (int i = 0; i < 3; ++i) {
        g->P_L_m[i] = df_mul(r, up[i]);
    }
    /* the increments' constants (geocentric2_near): the launch point's values from the general
     * case at R_C = 0 */
    static const sins_acc_t zero[3] = {{SINS_R(0.0), SINS_R(0.0)}, {SINS_R(0.0), SINS_R(0.0)},
                                       {SINS_R(0.0), SINS_R(0.0)}};
    geocentric2_full(g, zero, &g->lat0_rad, &g->lon0_rad, &g->h0_m);
    g->r0_m = df_sqrt(df_add(df_add(df_mul(g->P_L_m[0], g->P_L_m[0]),
                                    df_mul(g->P_L_m[1], g->P_L_m[1])),
                             df_mul(g->P_L_m[2], g->P_L_m[2]))).hi;
    for (int i = 0; i < 3; ++i) {
        g->u0[i] = up[i].hi;
    }
    g->sin_lat0 = SINS_SIN(g->lat0_rad.hi);
    g->cos_lat0 = SINS_COS(g->lat0_rad.hi);
    g->sin_az = sa.hi;
    g->cos_az = ca.hi;
    /* At a pole the launch point's own longitude (from P_L) need not be the configured one whose
     * meridian the local axes follow (float: pi/2 rounds past the pole): the sums only. */
    g->near_ok = cp.hi > SINS_R(1e-6);
    /* e(q) = (1 - q)^(-1/2) - 1: e' = (1 - q)^(-3/2) / 2, e''/2 = 3 (1 - q)^(-5/2) / 8 */
    const sins_real_t q0 = g->ka * up[0].hi * up[0].hi + g->kb * up[1].hi * up[1].hi;
    const sins_real_t s0 = SINS_SQRT(SINS_R(1.0) - q0);
    g->ex1 = SINS_R(0.5) / (s0 * s0 * s0);
    g->ex2 = SINS_R(0.375) / (s0 * s0 * s0 * s0 * s0);
}

/* The general case: eq. (16), (20)-(21) in hi + lo. */
static void geocentric2_full(const sins_earth_geo_t *g, const sins_acc_t R_C_m[3],
                             sins_acc_t *lat_rad, sins_acc_t *lon_rad, sins_acc_t *h_m)
{
    df_t P[3];
    for (int i = 0; i < 3; ++i) { /* eq. (16): P0 = P_L + M_CO R_C, compensated dot product */
        df_t s = g->P_L_m[i];
        sins_real_t lo = SINS_R(0.0);
        for (int j = 0; j < 3; ++j) {
            const df_t p = two_prod(g->M_CO[i][j].hi, R_C_m[j].hi);
            const df_t t = two_sum(s.hi, p.hi);
            lo += s.lo + p.lo + t.lo + (g->M_CO[i][j].hi * R_C_m[j].lo
                                        + g->M_CO[i][j].lo * R_C_m[j].hi);
            s.hi = t.hi;
            s.lo = SINS_R(0.0);
        }
        P[i] = fast_two_sum(s.hi, lo);
    }
    const df_t rxy2 = df_add(df_mul(P[0], P[0]), df_mul(P[1], P[1]));
    const df_t r = df_sqrt(df_add(rxy2, df_mul(P[2], P[2])));
    if (!(r.hi > SINS_R(0.0))) {
        *lat_rad = df_of(SINS_R(0.0));
        *lon_rad = df_of(SINS_R(0.0));
        *h_m = df_of(-g->c_m);
        return;
    }
    const df_t rxy = df_sqrt(rxy2);
    sins_earth_atan2_2(&P[2], &rxy, lat_rad);
    sins_earth_atan2_2(&P[1], &P[0], lon_rad);
    /* eq. (20)-(21): h = |P0| - rho(u) = (r - c) - c excess(u) */
    const sins_real_t ex = radius_excess(g, P[0].hi / r.hi, P[1].hi / r.hi);
    *h_m = df_add(df_add(r, df_of(-g->c_m)), df_of(-g->c_m * ex));
}

/* atan t for |t| <= 1/32: t - t^3/3 + t^5/5 - t^7/7 (the next term: 4e-15 t) */
static sins_real_t atan_small(sins_real_t t)
{
    const sins_real_t t2 = t * t;
    return t * (SINS_R(1.0) + t2 * (SINS_R(-1.0 / 3.0) + t2 * (SINS_R(0.2) - t2 * SINS_R(1.0 / 7.0))));
}

/* hi + lo of x0 + d (x0 in hi + lo, d a float) */
static df_t df_add_real(df_t x0, sins_real_t d)
{
    const df_t s = two_sum(x0.hi, d);
    return fast_two_sum(s.hi, s.lo + x0.lo);
}

/* Near the launch point: the offset in local north, up, east (d_n, w, d_e; M_CO's columns are
 * the azimuth's turn of north and east, and the radial), A = r0 + w along the launch radial.
 * In lon0's meridian plane the distance from the polar axis is rho1 = A cos lat0 - d_n sin lat0,
 * so dlon = atan2(d_e, rho1); with rxy = rho1 + delta, delta = d_e^2 / (sqrt(rho1^2 + d_e^2) +
 * rho1), and z = A sin lat0 + d_n cos lat0, turning (rxy, z) by -lat0 gives
 * dlat = atan2(d_n - delta sin lat0, A + delta cos lat0); |P0| - r0 = w + s^2 / (|P0| + A),
 * s^2 = d_n^2 + d_e^2. The radius excess moves by e'(q0) dq + e''(q0)/2 dq^2 with
 * du = (M_CO R - u0 (|P0| - r0)) / |P0|. Every increment is a float of its own size (relative
 * error ~1e-7: < 2 mm at 8 km), added to the launch point's hi + lo. Returns 0 (nothing
 * written) off its domain: an offset beyond SINS_EARTH_NEAR_M or not finite, |dlon| above
 * ~1/32 (within ~250 km of the pole's axis). */
static int geocentric2_near(const sins_earth_geo_t *g, const sins_acc_t R_C_m[3],
                            sins_acc_t *lat_rad, sins_acc_t *lon_rad, sins_acc_t *h_m)
{
    if (!g->near_ok) {
        return 0;
    }
    sins_real_t r[3];
    for (int j = 0; j < 3; ++j) {
        if (!(SINS_FABS(R_C_m[j].hi) <= SINS_EARTH_NEAR_M)) {
            return 0;
        }
        r[j] = R_C_m[j].hi + R_C_m[j].lo;
    }
    const sins_real_t dn = g->cos_az * r[0] - g->sin_az * r[2];
    const sins_real_t de = g->sin_az * r[0] + g->cos_az * r[2];
    const sins_real_t w = r[1];
    const sins_real_t A = g->r0_m + w;
    const sins_real_t rho1 = A * g->cos_lat0 - dn * g->sin_lat0;
    if (!(rho1 >= SINS_R(32.0) * SINS_FABS(de))) {
        return 0;
    }
    const sins_real_t dlon = atan_small(de / rho1);
    const sins_real_t delta = de * de / (SINS_SQRT(rho1 * rho1 + de * de) + rho1);
    const sins_real_t dlat = atan_small((dn - delta * g->sin_lat0) / (A + delta * g->cos_lat0));
    const sins_real_t s2 = dn * dn + de * de;
    const sins_real_t P = SINS_SQRT(A * A + s2);
    const sins_real_t dr = w + s2 / (P + A);
    sins_real_t du[2];
    for (int i = 0; i < 2; ++i) { /* planetocentric X0, Y0: what the excess reads */
        const sins_real_t dP = g->M_CO[i][0].hi * r[0] + g->M_CO[i][1].hi * r[1]
                             + g->M_CO[i][2].hi * r[2];
        du[i] = (dP - g->u0[i] * dr) / P;
    }
    const sins_real_t dq = g->ka * du[0] * (SINS_R(2.0) * g->u0[0] + du[0])
                         + g->kb * du[1] * (SINS_R(2.0) * g->u0[1] + du[1]);
    const sins_real_t dex = dq * (g->ex1 + g->ex2 * dq);
    *lat_rad = df_add_real(g->lat0_rad, dlat);
    df_t lon = df_add_real(g->lon0_rad, dlon);
    if (lon.hi > DF_PI.hi) {
        lon = df_add(lon, df_neg(DF_2PI));
    } else if (lon.hi <= -DF_PI.hi) {
        lon = df_add(lon, DF_2PI);
    }
    *lon_rad = lon;
    *h_m = df_add_real(g->h0_m, dr - g->c_m * dex);
    return 1;
}

void sins_earth_geocentric2(const sins_earth_geo_t *g, const sins_acc_t R_C_m[3],
                            sins_acc_t *lat_rad, sins_acc_t *lon_rad, sins_acc_t *h_m)
{
    if (!geocentric2_near(g, R_C_m, lat_rad, lon_rad, h_m)) {
        geocentric2_full(g, R_C_m, lat_rad, lon_rad, h_m);
    }
}
