"""Instrument dynamics: eq. (1) and (2) integrated by classical RK4 at a sub-step rate, with
Karnopp stick-slip friction, pickoff errors and quantisation.

Every instrument is a damped element J x'' + c x' + k x = F(x, t) - friction:
  gyro i:  J = B_i, c = b_i,  k = C_i,  F = -Q_i((wi^2 - wc^2) sin x cos x - wi wc cos 2x)
                                          - H_i (wc sin x + wi cos x) - B_i domega_g;
  accel i: J = I_i, c = kd_i, k = ky_i, F = -m_i L_i (Wi cos x + Wc sin x) - I_i domega_g,
with wi/wc (Wi/Wc) the input/cross-axis components and g the gimbal axis (docs/conventions.md).
Friction (accelerometers, Qco > 0), Karnopp's model: inside the velocity band |x'| < V_STICK the
element sticks (x' = 0, x'' = 0) while the rest of the torque stays within Qco, and slips with
the torque reduced by Qco once it exceeds it; outside the band the friction is -Qco sign(x'). A
step whose Euler prediction takes the velocity through zero where static friction can hold ends
stuck: the band alone lets RK4 stages straddle zero and the element creep (Qco/J h is far wider
than any useful band).

The RK4 runs in C (sim/_rk4.c via sim/_rk4.py, bit-identical to integrate_instrument_py, the
Python reference kept here); the integrated angles are cached in build/cache/ keyed on all their
inputs and the plant's source (sim/cache.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from . import _rk4, cache
from .params import AX_CR, AX_GIMBAL, AX_IN, Params
from .truth import Env, Trajectory, body_inputs

# The forcing is evaluated in blocks of this many half steps: cache-sized numpy temporaries,
# 2.5x less CPU than one pass over the soak's 12 million half steps (tools/bench/plant_bench.py).
FORCING_BLOCK = 16384

QUANTUM_RAD = 2.0**-18
V_STICK_RADPS = 1e-6  # Karnopp's stick band


@dataclass
class AngleLog:
    t: np.ndarray      # s, shape (N,)
    beta: np.ndarray   # rad, (N, 3): beta_X, beta_Y, beta_Z
    phi: np.ndarray    # rad, (N, 3): phi_X, phi_Y, phi_Z


@dataclass
class SensorErrors:
    """Pickoff and mounting errors, drawn per instrument from a seeded generator (1-sigma)."""

    noise_rad: float = 0.0        # white noise on each angle sample
    bias_rad: float = 0.0         # constant pickoff offset
    scale: float = 0.0            # pickoff scale-factor error (relative)
    misalign_rad: float = 0.0     # small rotation of each instrument's axes against the body
    seed: int = 1
    _draw: dict = field(default_factory=dict, repr=False)

    def drawn(self) -> dict[str, np.ndarray]:
        if not self._draw:
            rng = np.random.default_rng(self.seed)
            self._draw.update(bias=rng.normal(0.0, 1.0, 6) * self.bias_rad,
                              scale=rng.normal(0.0, 1.0, 6) * self.scale,
                              misalign=rng.normal(0.0, 1.0, (6, 3)) * self.misalign_rad,
                              noise_rng=np.random.default_rng(self.seed + 1))
        return self._draw


NOISE_ON = SensorErrors(noise_rad=1e-5)


def _forcing(p: Params, w: np.ndarray, dw: np.ndarray, f: np.ndarray,
             errors: SensorErrors | None) -> list[tuple]:
    """Per instrument (gyros 1-3, accelerometers 1-3): (J, c, k, Qco, Qv, Hv, A, Bc, P, Qq, R),
    F = -Qv (A s c - Bc c2) - Hv (P s + Qq c) - R, as float64 arrays over time."""
    mis = errors.drawn()["misalign"] if errors and errors.misalign_rad else None
    out = []
    for n in range(6):
        i = n % 3
        rot = Rotation.from_rotvec(mis[n]).as_matrix() if mis is not None else None
        wv, dwv, fv = (w, dw, f) if rot is None else (w @ rot.T, dw @ rot.T, f @ rot.T)
        dg = dwv[:, AX_GIMBAL[i]]
        if n < 3:
            wi, wc = wv[:, AX_IN[i]], wv[:, AX_CR[i]]
            out.append((p.B[i], p.b[i], p.C[i], 0.0, p.Q[i], p.H[i], wi * wi - wc * wc,
                        wi * wc, wc, wi, p.B[i] * dg))
        else:
            fi, fc = fv[:, AX_IN[i]], fv[:, AX_CR[i]]
            zeros = np.zeros(len(fi))
            out.append((p.I[i], p.kd[i], p.ky[i], p.Qco[i], 0.0, p.m[i] * p.L[i], zeros, zeros,
                        fc, fi, p.I[i] * dg))
    return out


def _blockwise(traj: Trajectory, env: Env) -> bool:
    """True when body_inputs is elementwise in time, so that blocks give the very same values:
    the base class's velocity and position integrate over the whole time grid (quadrature with
    the requested times as knots), so a trajectory that needs them is taken in one pass."""
    needs_r = env.gravity != "flat" or env.rotation
    cls = type(traj)
    return not ((needs_r and cls.position_launch is Trajectory.position_launch)
                or (env.rotation and cls.velocity_launch is Trajectory.velocity_launch))


def forcing(traj: Trajectory, p: Params, t_half: np.ndarray, env: Env,
            errors: SensorErrors | None, block: int = FORCING_BLOCK) -> list[tuple]:
    """_forcing of body_inputs over t_half, in blocks where that gives the same values."""
    if not _blockwise(traj, env) or t_half.size <= block:
        return _forcing(p, *body_inputs(traj, t_half, env), errors)
    parts = [_forcing(p, *body_inputs(traj, t_half[a:a + block], env), errors)
             for a in range(0, t_half.size, block)]
    return [tuple(cf[:6]) + tuple(np.concatenate([pt[n][q] for pt in parts]) for q in range(6, 11))
            for n, cf in enumerate(parts[0])]


def integrate_instrument(coef: tuple, h: float, n_steps: int, every: int,
                         x0: float | None = None, v0: float = 0.0) -> list[float]:
    """RK4 of one instrument over n_steps sub-steps (forcing given at every half step); returns x
    at every `every`-th step, starting with the initial value: x0, v0 if given, else the static
    balance at rest. In C when it can be built (bit-identical), else integrate_instrument_py."""
    return _integrate(coef, h, n_steps, every, x0, v0).tolist()


def _integrate(coef: tuple, h: float, n_steps: int, every: int, x0: float | None = None,
               v0: float = 0.0) -> np.ndarray:
    lib = _rk4.load()
    if lib is None:
        return np.array(integrate_instrument_py(coef, h, n_steps, every, x0, v0))
    return _rk4.integrate(lib, coef, h, n_steps, every, x0, v0)


def integrate_instrument_py(coef: tuple, h: float, n_steps: int, every: int,
                            x0: float | None = None, v0: float = 0.0) -> list[float]:
    """The Python reference of integrate_instrument (the C version must agree bit for bit)."""
    J, c, k, qco, Qv, Hv, *forcing = coef
    A, Bc, P, Qq, R = (f.tolist() if isinstance(f, np.ndarray) else f for f in forcing)
    sin, cos = math.sin, math.cos

    def torque(x: float, v: float, j: int) -> float:
        s, co = sin(x), cos(x)
        return (-Qv * (A[j] * s * co - Bc[j] * (co * co - s * s)) - Hv * (P[j] * s + Qq[j] * co)
                - R[j] - c * v - k * x)

    def acc(x: float, v: float, j: int) -> float:
        T = torque(x, v, j)
        if qco > 0.0:
            if abs(v) < V_STICK_RADPS:
                if abs(T) <= qco:
                    return 0.0
                return (T - math.copysign(qco, T)) / J
            return (T - math.copysign(qco, v)) / J
        return T / J

    x = 0.0
    for _ in range(60):  # static balance k x = F(x): fixed point, |dF/dx| << k
        x += torque(x, 0.0, 0) / k
    v = v0
    if x0 is not None:
        x = x0
    out = [x]
    half = 0.5 * h
    for n in range(n_steps):
        j = 2 * n
        if qco > 0.0 and abs(v) < V_STICK_RADPS and abs(torque(x, 0.0, j)) <= qco:
            v = 0.0  # stuck: hold still until the torque exceeds the static friction
            ok = (abs(torque(x, 0.0, j + 1)) <= qco) and (abs(torque(x, 0.0, j + 2)) <= qco)
            if ok:
                if (n + 1) % every == 0:
                    out.append(x)
                continue
        k1x, k1v = v, acc(x, v, j)
        if qco > 0.0 and v != 0.0 and v * (v + h * k1v) <= 0.0 and abs(torque(x, 0.0, j)) <= qco:
            v = 0.0  # the element would stop within this step where static friction holds it
            if (n + 1) % every == 0:
                out.append(x)
            continue
        k2x, k2v = v + half * k1v, acc(x + half * k1x, v + half * k1v, j + 1)
        k3x, k3v = v + half * k2v, acc(x + half * k2x, v + half * k2v, j + 1)
        k4x, k4v = v + h * k3v, acc(x + h * k3x, v + h * k3v, j + 2)
        x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        if (n + 1) % every == 0:
            out.append(x)
    return out


def _integrate_all(traj: Trajectory, p: Params, env: Env, errors: SensorErrors | None, h: float,
                   n_warm: int, n_steps: int, every: int) -> np.ndarray:
    """x of the six instruments at every `every`-th sub-step from -n_warm h, shape (.., 6).

    With the C integrator and an elementwise truth, forcing and integration go block by block
    (FORCING_BLOCK half steps; the state x, x' carried from block to block, blocks a whole
    number of samples long): bit-identical to one pass, with cache-sized temporaries instead of
    gigabytes of forcing for the soak."""
    t0 = -n_warm * h
    lib = _rk4.load()
    if lib is None or not _blockwise(traj, env):
        t_half = t0 + 0.5 * h * np.arange(2 * n_steps + 1)
        coefs = forcing(traj, p, t_half, env, errors)
        return np.array([_integrate(cf, h, n_steps, every) for cf in coefs]).T
    block = every * max(1, FORCING_BLOCK // (2 * every))  # sub-steps per block
    outs: list[list[np.ndarray]] = [[] for _ in range(6)]
    state: list[tuple[float | None, float]] = [(None, 0.0)] * 6
    for s0 in range(0, max(n_steps, 1), block):
        nb = min(block, n_steps - s0)
        t_half = t0 + 0.5 * h * np.arange(2 * s0, 2 * (s0 + nb) + 1)
        for n, cf in enumerate(_forcing(p, *body_inputs(traj, t_half, env), errors)):
            out, x, v = _rk4.integrate_state(lib, cf, h, nb, every, *state[n])
            outs[n].append(out if s0 == 0 else out[1:])
            state[n] = (x, v)
    return np.array([np.concatenate(o) for o in outs]).T


def apply_pickoff(xs: np.ndarray, errors: SensorErrors | None,
                  quantum_rad: float | None) -> np.ndarray:
    """The pickoff on instrument-ordered columns (gyros 1-3, accelerometers 1-3):
    (1 + scale) x + bias + noise, then quantisation to quantum_rad."""
    if errors is not None:
        d = errors.drawn()
        xs = (1.0 + d["scale"]) * xs + d["bias"]
        if errors.noise_rad:
            xs = xs + d["noise_rng"].normal(0.0, errors.noise_rad, xs.shape)
    if quantum_rad:
        xs = np.round(xs / quantum_rad) * quantum_rad
    return xs


def simulate(traj: Trajectory, p: Params, duration_s: float, rate_hz: float = 1000.0,
             substeps: int = 10, warmup_s: float = 1.0, quantum_rad: float | None = QUANTUM_RAD,
             env: Env | None = None, errors: SensorErrors | None = None) -> AngleLog:
    """Angles the instruments show along the trajectory, sampled at rate_hz from t = 0.

    The dynamics start `warmup_s` before t = 0 in static balance, so that the start-up transient
    has died out (time constants 6 ms gyro, 24 ms accelerometer) by the first sample. Pickoff
    errors apply to the sampled angle: (1 + scale) x + bias + noise, then quantisation.
    """
    env = env or Env()
    h = 1.0 / (rate_hz * substeps)
    n_warm = round(warmup_s * rate_hz) * substeps
    n_samples = round(duration_s * rate_hz) + 1
    n_steps = n_warm + (n_samples - 1) * substeps

    def integrate() -> dict[str, np.ndarray]:
        xs = _integrate_all(traj, p, env, errors, h, n_warm, n_steps, substeps)
        return {"xs": xs[n_warm // substeps:]}

    # Bias, scale, noise and quantum act on the sampled angle below: only the misalignment
    # enters the dynamics, so only it is part of the key (and the noise generator's state, which
    # each call advances, stays out of the cache).
    mis = errors.drawn()["misalign"] if errors and errors.misalign_rad else None
    try:
        k = cache.key(traj=traj, params=p, duration_s=duration_s, rate_hz=rate_hz,
                      substeps=substeps, warmup_s=warmup_s, env=env, misalign=mis,
                      n_steps=n_steps)
    except ValueError:
        xs = integrate()["xs"]  # an input the cache cannot key on (a trajectory from outside)
    else:
        xs = cache.cached_arrays(k, integrate)["xs"]
    xs = apply_pickoff(xs, errors, quantum_rad)
    t = np.arange(n_samples) / rate_hz
    # columns: gyros 1-3 measure beta_Z, beta_X, beta_Y; accelerometers phi_Z, phi_X, phi_Y
    return AngleLog(t=t, beta=xs[:, [1, 2, 0]], phi=xs[:, [4, 5, 3]])
