/*
 * test_earth.c - the triaxial Earth: gravity against the finite-difference gradient of
 * MacCullagh's potential (written here from the raw constants), symmetry of the biaxial case,
 * M_CO orthonormality, launch <-> planetocentric round trip, points on the ellipsoid, J2, and a
 * vehicle at rest on the rotating Earth for 600 s.
 */
#include "test_util.h"

#include <stdlib.h>

static double urand(double lo, double hi) { return lo + (hi - lo) * rand() / (double)RAND_MAX; }

#define F_GRAV 6.6742e-11
#define M_EARTH 5.9742e24
#define A_EARTH 8.0101e37
#define B_EARTH 8.0103e37
#define C_EARTH 8.0365e37
#define DEG (3.14159265358979323846 / 180.0)

/* U = fM/r + f(A + B + C - 3I)/(2 r^3), I = A ux^2 + B uy^2 + C uz^2 (docs/conventions.md). */
static double potential(const double P[3], double A, double B, double C)
{
    const double r = sqrt(P[0] * P[0] + P[1] * P[1] + P[2] * P[2]);
    const double I = (A * P[0] * P[0] + B * P[1] * P[1] + C * P[2] * P[2]) / (r * r);
    return F_GRAV * M_EARTH / r + F_GRAV * (A + B + C - 3.0 * I) / (2.0 * r * r * r);
}

static void gravity_d(const sins_earth_param_t *e, const double P[3], double g[3])
{
    const sins_real_t Pr[3] = {(sins_real_t)P[0], (sins_real_t)P[1], (sins_real_t)P[2]};
    sins_real_t gr[3];
    sins_earth_gravity(e, Pr, gr);
    for (int j = 0; j < 3; ++j) g[j] = (double)gr[j];
}

static void test_gravity_is_gradient_of_potential(void **state)
{
    (void)state;
    sins_earth_param_t e;
    sins_earth_default(&e);
    srand(5);
    double worst = 0;
    for (int k = 0; k < 300; ++k) {
        const double r = urand(6.35e6, 8.0e6), lat = urand(-90, 90) * DEG, lon = urand(-180, 180) * DEG;
        const double P[3] = {r * cos(lat) * cos(lon), r * cos(lat) * sin(lon), r * sin(lat)};
        double g[3];
        gravity_d(&e, P, g);
        for (int j = 0; j < 3; ++j) {
            double Pp[3] = {P[0], P[1], P[2]}, Pm[3] = {P[0], P[1], P[2]};
            const double step = 2.0;
            Pp[j] += step;
            Pm[j] -= step;
            const double fd = (potential(Pp, A_EARTH, B_EARTH, C_EARTH)
                               - potential(Pm, A_EARTH, B_EARTH, C_EARTH)) / (2.0 * step);
            worst = fmax(worst, fabs(fd - g[j]));
        }
    }
    print_message("max |g - grad U| = %.3g m/s^2\n", worst);
    assert_true(worst < TOL(2e-8, 3e-6));
}

/* With A = B and a = b the field and the figure are symmetric about Z0. */
static void test_biaxial_case_is_axisymmetric(void **state)
{
    (void)state;
    sins_earth_param_t e;
    sins_earth_default(&e);
    e.dBA_m2 = SINS_R(0.0);
    e.b_m = e.a_m;
    srand(9);
    for (int k = 0; k < 200; ++k) {
        const double r = urand(6.35e6, 7e6), lat = urand(-89, 89) * DEG;
        const double lon1 = urand(-180, 180) * DEG, lon2 = urand(-180, 180) * DEG;
        const double P1[3] = {r * cos(lat) * cos(lon1), r * cos(lat) * sin(lon1), r * sin(lat)};
        const double P2[3] = {r * cos(lat) * cos(lon2), r * cos(lat) * sin(lon2), r * sin(lat)};
        double g1[3], g2[3];
        gravity_d(&e, P1, g1);
        gravity_d(&e, P2, g2);
        const double rad1 = (g1[0] * P1[0] + g1[1] * P1[1] + g1[2] * P1[2]) / r;
        const double rad2 = (g2[0] * P2[0] + g2[1] * P2[1] + g2[2] * P2[2]) / r;
        ASSERT_NEAR(rad1, rad2, TOL(4e-14, 6e-6)); /* double: 6x 7.1e-15 measured */
        ASSERT_NEAR(g1[2], g2[2], TOL(4e-14, 6e-6)); /* double: 9x 4.4e-15 measured */
        sins_real_t u1[3], u2[3];
        sins_earth_radial((sins_real_t)lat, (sins_real_t)lon1, u1);
        sins_earth_radial((sins_real_t)lat, (sins_real_t)lon2, u2);
        ASSERT_NEAR(sins_earth_surface_radius(&e, u1), sins_earth_surface_radius(&e, u2),
                    TOL(1e-8, 1.0));
    }
    /* and the default (triaxial) field is not: the equatorial ellipticity shows at 1e-5 */
    sins_earth_default(&e);
    const double P1[3] = {6.4e6, 0, 0}, P2[3] = {0, 6.4e6, 0};
    double g1[3], g2[3];
    gravity_d(&e, P1, g1);
    gravity_d(&e, P2, g2);
    assert_true(fabs(fabs(g1[0]) - fabs(g2[1])) > 1e-5);
}

static double det3d(const sins_m3_t *M)
{
    double m[3][3];
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) m[i][j] = (double)M->m[i][j];
    return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
         - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
         + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
}

static void test_launch_axes_orthonormal_right_handed(void **state)
{
    (void)state;
    srand(13);
    for (int k = 0; k < 1000; ++k) {
        const sins_real_t lat = (sins_real_t)(urand(-90, 90) * DEG);
        const sins_real_t lon = (sins_real_t)(urand(-180, 180) * DEG);
        const sins_real_t az = (sins_real_t)(urand(-360, 360) * DEG);
        sins_m3_t M;
        sins_earth_launch_axes(lat, lon, az, &M);
        for (int i = 0; i < 3; ++i) {
            for (int j = 0; j < 3; ++j) {
                double d = 0;
                for (int n = 0; n < 3; ++n) d += (double)M.m[n][i] * (double)M.m[n][j];
                ASSERT_NEAR(d, i == j ? 1.0 : 0.0, TOL(1e-15, 5e-7));
            }
        }
        ASSERT_NEAR(det3d(&M), 1.0, TOL(1e-15, 5e-7));
        /* YC is the geocentric radial; XC points north at azimuth 0, so its Z0 part is
         * cos(az) cos(lat) */
        sins_real_t u[3];
        sins_earth_radial(lat, lon, u);
        for (int i = 0; i < 3; ++i) ASSERT_NEAR(M.m[i][1], u[i], TOL(1e-15, 5e-7));
        ASSERT_NEAR(M.m[2][0], cos((double)az) * cos((double)lat), TOL(1e-15, 5e-7));
    }
}

static void test_launch_pc_round_trip(void **state)
{
    (void)state;
    sins_earth_param_t e;
    sins_earth_default(&e);
    srand(17);
    double worst = 0;
    for (int k = 0; k < 1000; ++k) {
        const sins_real_t lat = (sins_real_t)(urand(-90, 90) * DEG);
        const sins_real_t lon = (sins_real_t)(urand(-180, 180) * DEG);
        sins_m3_t M;
        sins_real_t PL[3], R[3], P0[3], R2[3];
        sins_earth_launch_axes(lat, lon, (sins_real_t)(urand(0, 360) * DEG), &M);
        sins_earth_launch_origin(&e, lat, lon, (sins_real_t)urand(-100, 5000), PL);
        for (int j = 0; j < 3; ++j) R[j] = (sins_real_t)urand(-2e6, 2e6);
        sins_earth_launch_to_pc(&M, PL, R, P0);
        sins_earth_pc_to_launch(&M, PL, P0, R2);
        for (int j = 0; j < 3; ++j) worst = fmax(worst, fabs((double)R2[j] - (double)R[j]));
    }
    print_message("launch -> planetocentric -> launch: max error %.3g m\n", worst);
    assert_true(worst < TOL(6e-9, 1.0)); /* double: 5x 1.2e-9 measured on 7c53dfa */
}

static void test_points_on_ellipsoid_have_zero_altitude(void **state)
{
    (void)state;
    sins_earth_param_t e;
    sins_earth_default(&e);
    srand(19);
    for (int k = 0; k < 1000; ++k) {
        const double lat = urand(-90, 90) * DEG, lon = urand(-180, 180) * DEG;
        sins_real_t u[3], P[3];
        sins_earth_radial((sins_real_t)lat, (sins_real_t)lon, u);
        const sins_real_t rho = sins_earth_surface_radius(&e, u);
        for (int j = 0; j < 3; ++j) P[j] = rho * u[j];
        const double q = pow((double)P[0] / (double)e.a_m, 2) + pow((double)P[1] / (double)e.b_m, 2)
                       + pow((double)P[2] / (double)e.c_m, 2);
        ASSERT_NEAR(q, 1.0, TOL(1e-14, 5e-7));
        sins_real_t la, lo, h;
        sins_earth_geocentric(&e, P, &la, &lo, &h);
        ASSERT_NEAR(h, 0.0, TOL(1e-8, 1.5));
        ASSERT_NEAR(la, lat, TOL(1e-14, 5e-7));
        if (fabs(lat) < 89.9 * DEG) {
            ASSERT_NEAR(cos((double)lo - lon), 1.0, TOL(1e-14, 3e-13)); /* float: 5x 6e-14 */
        }
        /* and 1 km up along the radius is 1 km of altitude */
        for (int j = 0; j < 3; ++j) P[j] = (rho + SINS_R(1000.0)) * u[j];
        sins_earth_geocentric(&e, P, &la, &lo, &h);
        ASSERT_NEAR(h, 1000.0, TOL(1e-8, 1.5));
    }
}

static void test_J2_of_the_constants(void **state)
{
    (void)state;
    sins_earth_param_t e;
    sins_earth_default(&e);
    const double J2 = ((double)e.dCA_m2 - 0.5 * (double)e.dBA_m2) / ((double)e.a_m * (double)e.a_m);
    const double J2_raw = (C_EARTH - 0.5 * (A_EARTH + B_EARTH)) / (M_EARTH * 6378351.3 * 6378351.3);
    print_message("J2 = %.6g\n", J2);
    ASSERT_NEAR(J2, J2_raw, TOL(1.1e-18, 1e-9)); /* 5x 2.2e-19, 9x 1.1e-10 measured */
    assert_true(J2 > 1.07e-3 && J2 < 1.09e-3);
    ASSERT_NEAR(e.GM_m3ps2, 3.9873e14, 5e9); /* erratum 5: printed 3.9873e25; its 5 digits */
}

/* ---- At rest on the rotating Earth ---------------------------------------------------------- */

typedef struct {
    double lat_deg, lon_deg, alt_m, az_deg, pitch_deg, yaw_deg, roll_deg;
} site_t;

static void rest_run(const site_t *s, sins_model_t model, double *pos_err, double *att_err)
{
    sins_config_t cfg;
    sins_config_default(&cfg); /* Earth gravity and rotation on */
    cfg.model = model;
    cfg.dt_s = SINS_R(0.01);
    cfg.lat_rad = (sins_real_t)(s->lat_deg * DEG);
    cfg.lon_rad = (sins_real_t)(s->lon_deg * DEG);
    cfg.alt_m = (sins_real_t)s->alt_m;
    cfg.azimuth_rad = (sins_real_t)(s->az_deg * DEG);
    cfg.pitch_rad = (sins_real_t)(s->pitch_deg * DEG);
    cfg.yaw_rad = (sins_real_t)(s->yaw_deg * DEG);
    cfg.roll_rad = (sins_real_t)(s->roll_deg * DEG);
    static sins_state_t st;
    assert_int_equal(sins_init(&st, &cfg), SINS_OK);
    /* Body rate = M omega_ie_L; specific force = -M (g - w x (w x P_L)) in launch axes. */
    sins_m3_t M0;
    sins_get_M_launch2body(&st, &M0);
    sins_real_t g0[3];
    sins_earth_gravity(&cfg.earth, st.P_L_m, g0);
    const double W = (double)cfg.earth.omega_ie_radps;
    const double P[3] = {(double)st.P_L_m[0], (double)st.P_L_m[1], (double)st.P_L_m[2]};
    const double plumb0[3] = {-((double)g0[0] + W * W * P[0]), -((double)g0[1] + W * W * P[1]),
                              -(double)g0[2]};
    const double w0[3] = {0, 0, W};
    double wL[3] = {0}, fL[3] = {0}, wb[3] = {0}, fb[3] = {0};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
            wL[i] += (double)st.M_CO.m[j][i] * w0[j];
            fL[i] += (double)st.M_CO.m[j][i] * plumb0[j];
        }
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
            wb[i] += (double)M0.m[i][j] * wL[j];
            fb[i] += (double)M0.m[i][j] * fL[j];
        }
    sins_sample_t smp = {{0}, {0}, 0};
    for (int i = 0; i < 3; ++i) { /* static balance (3)-(4): the Earth rate, the plumb line */
        const fwd_ctx_t ctx = {&cfg.params.gyro[i], &cfg.params.accel[i], wb, fb, 0.0, i};
        smp.beta_rad[ax_g(i)] =
            (sins_real_t)fwd_static_angle((double)cfg.params.gyro[i].C, gyro_F, &ctx);
        smp.phi_rad[ax_g(i)] =
            (sins_real_t)fwd_static_angle((double)cfg.params.accel[i].ky, accel_F, &ctx);
    }
    sins_solution_t sol;
    *pos_err = 0;
    *att_err = 0;
    for (long k = 0; k <= 60000; ++k) { /* 600 s at 100 Hz */
        if (sins_step(&st, &smp, &sol) == 1) {
            double r2 = 0;
            for (int j = 0; j < 3; ++j) r2 += pow((double)sins_acc_value(&sol.R_launch_m[j]), 2);
            *pos_err = fmax(*pos_err, sqrt(r2));
        }
    }
    sins_m3_t M1;
    sins_get_M_launch2body(&st, &M1);
    /* rotation angle of D = M1 M0^T from its skew part (acos of the trace loses it near 0) */
    double D[3][3] = {{0}};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            for (int n = 0; n < 3; ++n) D[i][j] += (double)M1.m[i][n] * (double)M0.m[j][n];
    const double sx = D[2][1] - D[1][2], sy = D[0][2] - D[2][0], sz = D[1][0] - D[0][1];
    *att_err = atan2(0.5 * sqrt(sx * sx + sy * sy + sz * sz),
                     0.5 * (D[0][0] + D[1][1] + D[2][2] - 1.0)) / DEG;
}

static void test_at_rest_on_rotating_earth_stays_put(void **state)
{
    (void)state;
    static const site_t sites[] = {
        {50.0, 36.25, 0.0, 0.0, 0.0, 0.0, 0.0},       /* the default launch point */
        {-33.9, 151.2, 500.0, 30.0, 0.0, 0.0, 0.0},   /* Sydney, 500 m, azimuth 30 deg */
        {70.0, -20.0, 3000.0, 135.0, 10.0, -5.0, 3.0}, /* far north, tilted body */
        {-5.0, 100.0, 0.0, 270.0, 0.0, 0.0, 0.0},     /* near the equator, west launch */
    };
    for (size_t n = 0; n < sizeof sites / sizeof sites[0]; ++n) {
        for (int m = SINS_MODEL_STATIC; m <= SINS_MODEL_DYNAMIC; ++m) {
            double pos, att;
            rest_run(&sites[n], (sins_model_t)m, &pos, &att);
            print_message("at rest %6.1f %6.1f %6.0f m az %5.1f %s: max |R| %.3g m, attitude %.3g deg\n",
                          sites[n].lat_deg, sites[n].lon_deg, sites[n].alt_m, sites[n].az_deg,
                          m == SINS_MODEL_STATIC ? "static " : "dynamic", pos, att);
            assert_true(pos < TOL(5e-7, 1.0)); /* 6x 8.5e-8, 7x 0.14 m measured on 7c53dfa */
            assert_true(att < TOL(3e-13, 1e-6)); /* 5x 5.8e-14, 5x 1.9e-7 deg measured */
        }
    }
}

/* ---- Geodetic output against the position (issue 18) ---------------------------------------- */

typedef struct {
    double lat_deg, lon_deg, alt_m, az_deg;
} launch_t;

/* The launch point (lat0, lon0, h0, az: the build's values, exact in double) and the build's
 * ellipsoid, in double, written here from eq. (16), (17), (20)-(21): P0 = P_L + M_CO R. */
typedef struct {
    double a, b, c, P_L[3], M[3][3];
} ref_frame_t;

static double ref_rho(const ref_frame_t *f, const double u[3])
{
    return 1.0 / sqrt(u[0] * u[0] / (f->a * f->a) + u[1] * u[1] / (f->b * f->b)
                      + u[2] * u[2] / (f->c * f->c));
}

static void ref_frame(const sins_earth_param_t *e, sins_real_t lat, sins_real_t lon,
                      sins_real_t h0, sins_real_t az, ref_frame_t *f)
{
    f->a = (double)e->a_m;
    f->b = (double)e->b_m;
    f->c = (double)e->c_m;
    const double p = (double)lat, l = (double)lon, z = (double)az;
    const double up[3] = {cos(p) * cos(l), cos(p) * sin(l), sin(p)};
    const double north[3] = {-sin(p) * cos(l), -sin(p) * sin(l), cos(p)};
    const double east[3] = {-sin(l), cos(l), 0.0};
    const double r = ref_rho(f, up) + (double)h0;
    for (int i = 0; i < 3; ++i) {
        f->M[i][0] = cos(z) * north[i] + sin(z) * east[i];
        f->M[i][1] = up[i];
        f->M[i][2] = cos(z) * east[i] - sin(z) * north[i];
        f->P_L[i] = r * up[i];
    }
}

/* Horizontal and vertical distance (m) of the build's (lat, lon, h) from those of P0 = P_L + M R. */
static void geo_miss(const ref_frame_t *f, const double R[3], double lat, double lon, double h,
                     double *horiz_m, double *vert_m)
{
    double P[3];
    for (int i = 0; i < 3; ++i) {
        P[i] = f->P_L[i] + f->M[i][0] * R[0] + f->M[i][1] * R[1] + f->M[i][2] * R[2];
    }
    const double rxy = hypot(P[0], P[1]), r = hypot(rxy, P[2]);
    const double u[3] = {P[0] / r, P[1] / r, P[2] / r};
    double dlon = lon - atan2(P[1], P[0]);
    dlon -= 360.0 * DEG * floor(dlon / (360.0 * DEG) + 0.5);
    *horiz_m = hypot((lat - atan2(P[2], rxy)) * r, dlon * rxy);
    *vert_m = fabs(h - (r - ref_rho(f, u)));
}

static const launch_t LAUNCHES[] = {
    {0.0, 0.0, 0.0, 0.0},          /* equator, prime meridian */
    {50.0, 36.25, 200.0, 30.0},    /* mid latitude (the default point) */
    {89.9, -120.0, 1000.0, 135.0}, /* 11 km from the pole */
    {-89.5, 10.0, 0.0, 60.0},      /* near the south pole */
    {-33.9, 151.2, 5000.0, 270.0}, /* southern, eastern, 5 km up */
    {20.0, -179.95, -300.0, 90.0}, /* at the antimeridian, below the ellipsoid */
    {-5.0, 300.0, 0.0, 350.0},     /* longitude given past 2 pi - 1 */
    {90.0, 0.0, 0.0, 0.0},         /* at the north pole (float: lat rounds past pi/2) */
    {-90.0, 45.0, 0.0, 0.0},       /* at the south pole */
};

/* The build's launch point of L (its float or double values) for sins_earth_geocentric2, and the
 * double reference frame of the same values. */
static void launch_setup(const sins_earth_param_t *e, const launch_t *L, sins_earth_geo_t *g,
                         ref_frame_t *f)
{
    const sins_real_t lat = (sins_real_t)(L->lat_deg * DEG), lon = (sins_real_t)(L->lon_deg * DEG);
    const sins_real_t h0 = (sins_real_t)L->alt_m, az = (sins_real_t)(L->az_deg * DEG);
    sins_earth_geo_init(e, lat, lon, h0, az, g);
    ref_frame(e, lat, lon, h0, az, f);
}

/* sins_earth_geocentric2 at the launch-frame offset R (m; rewritten to the accumulator's hi + lo
 * of it) against the reference: the horizontal and vertical miss (m). The longitude must lie in
 * (-pi, pi]: hi + lo against pi itself (long double), not hi alone (hi may be the type's own pi,
 * which lies inside), to within the float pair's own error of pi (3.4e-15 rad). */
static void geocentric2_miss(const sins_earth_geo_t *g, const ref_frame_t *f, double R[3],
                             double *horiz_m, double *vert_m)
{
    sins_acc_t Rc[3], la, lo, h;
    for (int j = 0; j < 3; ++j) {
        Rc[j].hi = (sins_real_t)R[j];
        Rc[j].lo = (sins_real_t)(R[j] - (double)Rc[j].hi);
        R[j] = (double)Rc[j].hi + (double)Rc[j].lo;
    }
    sins_earth_geocentric2(g, Rc, &la, &lo, &h);
    const long double lonv = (long double)lo.hi + (long double)lo.lo;
    const long double pi = 3.14159265358979323846L;
    const long double pair_err = sizeof(sins_real_t) == 4u ? 1e-14L : 0.0L; /* pi as a float pair */
    assert_true(lonv > -pi - pair_err && lonv <= pi + pair_err);
    geo_miss(f, R, (double)la.hi + (double)la.lo, (double)lo.hi + (double)lo.lo,
             (double)h.hi + (double)h.lo, horiz_m, vert_m);
}

/* sins_earth_geocentric2 at several launch points, out to the DBC's NAV_XY/NAV_Z limit
 * (+-2147483.647 m per axis): within 5 cm of the double reference in the float build. */
static void test_geocentric2_matches_position(void **state)
{
    (void)state;
    sins_earth_param_t e;
    sins_earth_default(&e);
    const double dist[] = {0.0, 1e3, 1e5, 2147483.0};
    srand(18);
    double worst_h = 0, worst_v = 0;
    for (size_t n = 0; n < sizeof LAUNCHES / sizeof LAUNCHES[0]; ++n) {
        const launch_t *L = &LAUNCHES[n];
        sins_earth_geo_t g;
        ref_frame_t f;
        launch_setup(&e, L, &g, &f);
        double wh = 0, wv = 0;
        for (size_t d = 0; d < sizeof dist / sizeof dist[0]; ++d) {
            for (int k = 0; k < 40; ++k) {
                double R[3];
                if (d == 3 && k < 8) { /* the corners of the DBC's cube */
                    for (int j = 0; j < 3; ++j) R[j] = ((k >> j) & 1) ? dist[d] : -dist[d];
                } else { /* a random direction; at the limit, the largest component at it */
                    double v[3], m = 0, nrm = 0;
                    for (int j = 0; j < 3; ++j) {
                        v[j] = urand(-1, 1);
                        m = fmax(m, fabs(v[j]));
                        nrm += v[j] * v[j];
                    }
                    for (int j = 0; j < 3; ++j) R[j] = v[j] * dist[d] / (d == 3 ? m : sqrt(nrm));
                    if (d == 3 && R[1] < -4e5) R[1] = -R[1]; /* not through the Earth's core */
                }
                double mh, mv;
                geocentric2_miss(&g, &f, R, &mh, &mv);
                wh = fmax(wh, mh);
                wv = fmax(wv, mv);
            }
        }
        print_message("launch %6.2f %8.2f %6.0f m az %5.1f: lat/lon within %.3g m, h within %.3g m\n",
                      L->lat_deg, L->lon_deg, L->alt_m, L->az_deg, wh, wv);
        worst_h = fmax(worst_h, wh);
        worst_v = fmax(worst_v, wv);
    }
    assert_true(worst_h <= TOL(1e-6, 0.05));
    assert_true(worst_v <= TOL(1e-6, 0.05));
}

/* Near the launch point (per axis within SINS_EARTH_NEAR_M, where sins_earth_geocentric2 takes
 * the launch point's values plus float increments) and just beyond it (the hi + lo sums), at
 * every launch point, against the double reference: within 1 cm in the float build (the
 * increments' relative error ~1e-7 of 8 km). Near the poles' axis the increments give way to the
 * general case (|dlon| > 1/32), which this covers too. */
static void test_geocentric2_near_launch(void **state)
{
    (void)state;
    sins_earth_param_t e;
    sins_earth_default(&e);
    srand(1818);
    const double lim = (double)SINS_EARTH_NEAR_M;
    double worst_h = 0, worst_v = 0;
    for (size_t n = 0; n < sizeof LAUNCHES / sizeof LAUNCHES[0]; ++n) {
        const launch_t *L = &LAUNCHES[n];
        sins_earth_geo_t g;
        ref_frame_t f;
        launch_setup(&e, L, &g, &f);
        for (int k = 0; k < 400; ++k) {
            double R[3];
            for (int j = 0; j < 3; ++j) {
                if (k < 16) { /* the corners of the near cube, and just outside them */
                    R[j] = (((k >> j) & 1) ? lim : -lim) * (k < 8 ? 1.0 : 1.0001);
                } else if (k < 32) { /* tiny offsets: the launch point's own values */
                    R[j] = urand(-1e-3, 1e-3) * (double)(k - 15);
                } else {
                    R[j] = urand(-1.05, 1.05) * lim;
                }
            }
            double mh, mv;
            geocentric2_miss(&g, &f, R, &mh, &mv);
            worst_h = fmax(worst_h, mh);
            worst_v = fmax(worst_v, mv);
        }
    }
    print_message("geocentric2 within %.0f m per axis: lat/lon within %.3g m, h within %.3g m\n",
                  1.05 * lim, worst_h, worst_v);
    assert_true(worst_h <= TOL(1e-6, 0.01));
    assert_true(worst_v <= TOL(1e-6, 0.01));
}

/* The atan2 in hi + lo against libm's atan2 in double, in all four quadrants and both octants. */
static void test_atan2_2_against_double(void **state)
{
    (void)state;
    srand(7);
    double worst = 0;
    for (int k = 0; k < 20000; ++k) {
        const double y = urand(-1, 1) * pow(10.0, urand(-3, 7)), x = urand(-1, 1) * pow(10.0, urand(-3, 7));
        sins_acc_t Y = {(sins_real_t)y, SINS_R(0.0)}, X = {(sins_real_t)x, SINS_R(0.0)}, A;
        sins_earth_atan2_2(&Y, &X, &A);
        const double ref = atan2((double)Y.hi, (double)X.hi);
        worst = fmax(worst, fabs((double)A.hi + (double)A.lo - ref));
    }
    sins_acc_t Z = {SINS_R(0.0), SINS_R(0.0)}, A;
    sins_earth_atan2_2(&Z, &Z, &A);
    assert_true(A.hi == SINS_R(0.0) && A.lo == SINS_R(0.0));
    const sins_acc_t one = {SINS_R(1.0), SINS_R(0.0)}, bad[2] = {{(sins_real_t)NAN, SINS_R(0.0)},
                                                                 {(sins_real_t)INFINITY, SINS_R(0.0)}};
    for (int b = 0; b < 2; ++b) { /* a non-finite argument: not finite out (no UB, no crash) */
        sins_earth_atan2_2(&bad[b], &bad[b], &A);
        assert_false(SINS_ISFINITE(A.hi + A.lo));
        sins_earth_atan2_2(&one, &bad[0], &A);
        assert_false(SINS_ISFINITE(A.hi + A.lo));
    }
    print_message("max |atan2_2 - atan2| = %.3g rad\n", worst);
    assert_true(worst < TOL(1e-14, 2e-9));
}

/* Through sins_step: a coast from 3 km/s to hundreds of km away; every solution's lat/lon/h
 * (hi + lo) against the reference of its own R (NAV_XY/NAV_Z). Old code, the float build: 1.5 m. */
static void test_step_geodesy_matches_its_position(void **state)
{
    (void)state;
    double worst_h = 0, worst_v = 0, far = 0;
    for (size_t n = 0; n < sizeof LAUNCHES / sizeof LAUNCHES[0]; ++n) {
        const launch_t *L = &LAUNCHES[n];
        sins_config_t cfg;
        sins_config_default(&cfg);
        cfg.dt_s = SINS_R(0.02);
        cfg.lat_rad = (sins_real_t)(L->lat_deg * DEG);
        cfg.lon_rad = (sins_real_t)(L->lon_deg * DEG);
        cfg.alt_m = (sins_real_t)L->alt_m;
        cfg.azimuth_rad = (sins_real_t)(L->az_deg * DEG);
        cfg.vel_launch_mps[0] = SINS_R(3000.0);
        cfg.vel_launch_mps[1] = SINS_R(1500.0);
        cfg.vel_launch_mps[2] = SINS_R(-2000.0);
        static sins_state_t st;
        assert_int_equal(sins_init(&st, &cfg), SINS_OK);
        ref_frame_t f;
        ref_frame(&cfg.earth, cfg.lat_rad, cfg.lon_rad, cfg.alt_m, cfg.azimuth_rad, &f);
        const sins_sample_t smp = {{0}, {0}, 0}; /* no rate, no specific force: a coast */
        sins_solution_t sol;
        for (long k = 0; k <= 10000; ++k) { /* 200 s */
            if (sins_step(&st, &smp, &sol) != 1) continue;
            double R[3];
            for (int j = 0; j < 3; ++j) R[j] = (double)sol.R_launch_m[j].hi + (double)sol.R_launch_m[j].lo;
            double mh, mv;
            geo_miss(&f, R, (double)sol.lat_rad + (double)sol.lat_lo_rad,
                     (double)sol.lon_rad + (double)sol.lon_lo_rad, (double)sol.h_m + (double)sol.h_lo_m,
                     &mh, &mv);
            worst_h = fmax(worst_h, mh);
            worst_v = fmax(worst_v, mv);
            far = fmax(far, sqrt(R[0] * R[0] + R[1] * R[1] + R[2] * R[2]));
        }
    }
    print_message("sins_step: lat/lon within %.3g m, h within %.3g m, out to %.0f km\n", worst_h,
                  worst_v, far / 1e3);
    assert_true(far > 5e5);
    assert_true(worst_h <= TOL(1e-6, 0.05));
    assert_true(worst_v <= TOL(1e-6, 0.05));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_gravity_is_gradient_of_potential),
        cmocka_unit_test(test_biaxial_case_is_axisymmetric),
        cmocka_unit_test(test_launch_axes_orthonormal_right_handed),
        cmocka_unit_test(test_launch_pc_round_trip),
        cmocka_unit_test(test_points_on_ellipsoid_have_zero_altitude),
        cmocka_unit_test(test_J2_of_the_constants),
        cmocka_unit_test(test_at_rest_on_rotating_earth_stays_put),
        cmocka_unit_test(test_geocentric2_matches_position),
        cmocka_unit_test(test_geocentric2_near_launch),
        cmocka_unit_test(test_atan2_2_against_double),
        cmocka_unit_test(test_step_geodesy_matches_its_position),
    };
    return cmocka_run_group_tests_name("earth_" SINS_REAL_NAME, tests, NULL, NULL);
}
