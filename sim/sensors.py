"""Instrument dynamics: eq. (1) and (2) integrated by classical RK4 at a sub-step rate.

Every instrument is a damped pendulum-like element J x'' + c x' + k x = F(x, t):
  gyro i:  J = B_i, c = b_i,  k = C_i,  F = -Q_i((wi^2 - wc^2) sin x cos x - wi wc cos 2x)
                                          - H_i (wc sin x + wi cos x) - B_i domega_g;
  accel i: J = I_i, c = kd_i, k = ky_i, F = -m_i L_i (Wi cos x + Wc sin x) - I_i domega_g,
with wi/wc (Wi/Wc) the input/cross-axis components and g the gimbal axis (CONVENTIONS.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import AX_CR, AX_GIMBAL, AX_IN, Params
from .truth import Maneuver

QUANTUM_RAD = 2.0**-18


@dataclass
class AngleLog:
    t: np.ndarray      # s, shape (N,)
    beta: np.ndarray   # rad, (N, 3): beta_X, beta_Y, beta_Z
    phi: np.ndarray    # rad, (N, 3): phi_X, phi_Y, phi_Z


def _forcing(p: Params, w: np.ndarray, dw: np.ndarray, f: np.ndarray) -> list[tuple]:
    """Per instrument (gyros 1-3, accelerometers 1-3): (J, c, k, Qv, Hv, A, Bc, P, Qq, R), the
    coefficients of F = -Qv (A s c - Bc c2) - Hv (P s + Qq c) - R, as Python lists over time."""
    out = []
    for i in range(3):
        wi, wc, dg = w[:, AX_IN[i]], w[:, AX_CR[i]], dw[:, AX_GIMBAL[i]]
        out.append((p.B[i], p.b[i], p.C[i], p.Q[i], p.H[i], (wi * wi - wc * wc).tolist(),
                    (wi * wc).tolist(), wc.tolist(), wi.tolist(), (p.B[i] * dg).tolist()))
    for i in range(3):
        fi, fc, dg = f[:, AX_IN[i]], f[:, AX_CR[i]], dw[:, AX_GIMBAL[i]]
        zeros = [0.0] * len(fi)
        out.append((p.I[i], p.kd[i], p.ky[i], 0.0, p.m[i] * p.L[i], zeros, zeros, fc.tolist(),
                    fi.tolist(), (p.I[i] * dg).tolist()))
    return out


def _integrate_one(coef: tuple, h: float, n_steps: int, every: int) -> list[float]:
    """RK4 of one instrument over n_steps sub-steps (forcing given at every half step); returns x
    at every `every`-th step, starting with the initial value."""
    J, c, k, Qv, Hv, A, Bc, P, Qq, R = coef
    sin, cos = math.sin, math.cos

    def acc(x: float, v: float, j: int) -> float:
        s, co = sin(x), cos(x)
        F = -Qv * (A[j] * s * co - Bc[j] * (co * co - s * s)) - Hv * (P[j] * s + Qq[j] * co) - R[j]
        return (F - c * v - k * x) / J

    # Start in the static balance k x = F(x) (fixed point, |dF/dx| << k), at rest.
    x = 0.0
    for _ in range(60):
        s, co = sin(x), cos(x)
        x = (-Qv * (A[0] * s * co - Bc[0] * (co * co - s * s)) - Hv * (P[0] * s + Qq[0] * co)
             - R[0]) / k
    v = 0.0
    out = [x]
    half = 0.5 * h
    for n in range(n_steps):
        j = 2 * n
        k1x, k1v = v, acc(x, v, j)
        k2x, k2v = v + half * k1v, acc(x + half * k1x, v + half * k1v, j + 1)
        k3x, k3v = v + half * k2v, acc(x + half * k2x, v + half * k2v, j + 1)
        k4x, k4v = v + h * k3v, acc(x + h * k3x, v + h * k3v, j + 2)
        x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        if (n + 1) % every == 0:
            out.append(x)
    return out


def simulate(man: Maneuver, p: Params, duration_s: float, rate_hz: float = 1000.0,
             substeps: int = 10, warmup_s: float = 1.0,
             quantum_rad: float | None = QUANTUM_RAD) -> AngleLog:
    """Angles the instruments show for the maneuver, sampled at rate_hz from t = 0.

    The dynamics start `warmup_s` before t = 0 in static balance, so that the start-up transient
    has died out (time constants 6 ms gyro, 24 ms accelerometer) by the first sample.
    """
    if np.any(p.Qco != 0.0):
        raise NotImplementedError("dry friction (Qco > 0) lands with the plant model issue")
    h = 1.0 / (rate_hz * substeps)
    n_warm = round(warmup_s * rate_hz) * substeps
    n_samples = round(duration_s * rate_hz) + 1
    n_steps = n_warm + (n_samples - 1) * substeps
    t_half = -n_warm * h + 0.5 * h * np.arange(2 * n_steps + 1)
    w, dw = man.omega_body(t_half)
    f = man.specific_force_body(t_half)
    xs = np.array([_integrate_one(cf, h, n_steps, substeps) for cf in _forcing(p, w, dw, f)]).T
    xs = xs[n_warm // substeps:]
    if quantum_rad:
        xs = np.round(xs / quantum_rad) * quantum_rad
    t = np.arange(n_samples) / rate_hz
    # columns: gyros 1-3 measure beta_Z, beta_X, beta_Y; accelerometers phi_Z, phi_X, phi_Y
    beta = xs[:, [1, 2, 0]]
    phi = xs[:, [4, 5, 3]]
    return AngleLog(t=t, beta=beta, phi=phi)
