/*
 * _rk4.c - the plant's instrument integrator (sim/sensors.py, integrate_instrument) in C, loaded
 * with ctypes by sim/_rk4.py. The same operations in the same order as the Python reference
 * (sim/sensors.py, integrate_instrument_py), so that the results are bit-identical: build with
 * -ffp-contract=off -fno-builtin (no FMA, no sin+cos -> sincos) and no -ffast-math.
 *
 * One damped element J x'' + c x' + k x = F(x, t) - friction, with
 *   F = -Qv (A s c - Bc (c^2 - s^2)) - Hv (P s + Qq c) - R      (s = sin x, c = cos x),
 * forcing given at every half step (index j = 2 n, 2 n + 1, 2 n + 2 for step n), classical RK4,
 * and Karnopp stick-slip friction when qco > 0 (see the docstring of sim/sensors.py).
 */
#include <math.h>
#include <stddef.h>

#define V_STICK_RADPS 1e-6 /* Karnopp's stick band: sim/sensors.py V_STICK_RADPS */

typedef struct {
    double J, c, k, qco, Qv, Hv;
    const double *A, *Bc, *P, *Qq, *R;
} element_t;

static double torque(const element_t *e, double x, double v, long j)
{
    const double s = sin(x), co = cos(x);
    return (-e->Qv * (e->A[j] * s * co - e->Bc[j] * (co * co - s * s))
            - e->Hv * (e->P[j] * s + e->Qq[j] * co) - e->R[j] - e->c * v - e->k * x);
}

/* x'' with Karnopp friction: stuck inside the band while |T| <= Qco, else slip. */
static double acc(const element_t *e, double x, double v, long j)
{
    const double T = torque(e, x, v, j);
    if (e->qco > 0.0) {
        if (fabs(v) < V_STICK_RADPS) {
            if (fabs(T) <= e->qco) {
                return 0.0;
            }
            return (T - copysign(e->qco, T)) / e->J;
        }
        return (T - copysign(e->qco, v)) / e->J;
    }
    return T / e->J;
}

long plant_rk4(const double *par, const double *A, const double *Bc, const double *P,
               const double *Qq, const double *R, long n_forcing, double h, long n_steps,
               long every, int has_x0, double x0, double v0, double *out, long n_out,
               double *xv_end);

/* par = (J, c, k, Qco, Qv, Hv); A..R have n_forcing >= 2 n_steps + 1 entries; out receives x
 * at step 0 and at every `every`-th step (n_out >= 1 + n_steps / every); xv_end (if not NULL)
 * the final x and x', to go on from there in the next block. Returns the number of values
 * written, or -1 when the sizes do not fit. */
long plant_rk4(const double *par, const double *A, const double *Bc, const double *P,
               const double *Qq, const double *R, long n_forcing, double h, long n_steps,
               long every, int has_x0, double x0, double v0, double *out, long n_out,
               double *xv_end)
{
    if (n_steps < 0 || every < 1 || n_forcing < 2 * n_steps + 1 || n_out < 1 + n_steps / every) {
        return -1;
    }
    const element_t e = {par[0], par[1], par[2], par[3], par[4], par[5], A, Bc, P, Qq, R};
    const double qco = e.qco, half = 0.5 * h;
    double x = 0.0;
    for (int it = 0; it < 60; ++it) { /* static balance k x = F(x): fixed point */
        x += torque(&e, x, 0.0, 0) / e.k;
    }
    double v = v0;
    if (has_x0) {
        x = x0;
    }
    long m = 0;
    out[m++] = x;
    for (long n = 0; n < n_steps; ++n) {
        const long j = 2 * n;
        const int sample = ((n + 1) % every) == 0;
        if (qco > 0.0 && fabs(v) < V_STICK_RADPS && fabs(torque(&e, x, 0.0, j)) <= qco) {
            v = 0.0; /* stuck: hold still until the torque exceeds the static friction */
            if (fabs(torque(&e, x, 0.0, j + 1)) <= qco && fabs(torque(&e, x, 0.0, j + 2)) <= qco) {
                if (sample) {
                    out[m++] = x;
                }
                continue;
            }
        }
        const double k1x = v, k1v = acc(&e, x, v, j);
        if (qco > 0.0 && v != 0.0 && v * (v + h * k1v) <= 0.0
            && fabs(torque(&e, x, 0.0, j)) <= qco) {
            v = 0.0; /* the element would stop within this step where static friction holds it */
            if (sample) {
                out[m++] = x;
            }
            continue;
        }
        const double k2x = v + half * k1v, k2v = acc(&e, x + half * k1x, v + half * k1v, j + 1);
        const double k3x = v + half * k2v, k3v = acc(&e, x + half * k2x, v + half * k2v, j + 1);
        const double k4x = v + h * k3v, k4v = acc(&e, x + h * k3x, v + h * k3v, j + 2);
        x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        if (sample) {
            out[m++] = x;
        }
    }
    if (xv_end != NULL) {
        xv_end[0] = x;
        xv_end[1] = v;
    }
    return m;
}
