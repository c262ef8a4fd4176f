"""Reference self-alignment at rest (issue 14): levelling from the plumb line of the triaxial Earth
and gyrocompassing from the horizontal Earth rate, from T seconds of raw instrument angles at a
known launch point and launch azimuth. Independent of the C core (numpy); the method, the floor
and the C implementation contract are in docs/alignment.md.

Steps (docs/alignment.md, "Method"):
1. Dynamic inversion of eq. (1)-(2) in numpy, per sample: body rate omega_ib and specific force W.
2. Follow the sway: integrate omega_ib into C_b0_b(t) (body at the window start), rotate each
   W into b0; de-rotate by the Earth rate (pass 2) so that the series is constant at rest.
3. Level from the mean rotated W against the plumb line; azimuth from the drift of the rotated W
   (dW/dt = omega_ie x W in the inertial b0 frame), i.e. the horizontal Earth rate.
4. Uncertainties from the samples' scatter and the quantum; motion tests; the `uncertain` rule.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.ndimage import uniform_filter1d

from .earth import Earth, launch_axes, launch_origin
from .params import AX_CR, AX_GIMBAL, AX_IN, Params
from .sensors import QUANTUM_RAD, AngleLog

# --- thresholds (the C implementation contract, docs/alignment.md) ---
MIN_SAMPLES = 200
LEVEL_S = 2.0                          # level from the last LEVEL_S of the window
STILL_K = 3.0                          # still if the block means scatter < STILL_K sigma
STILL_ABS_MPS2 = 1e-6                  # ... plus this (rounding)
SMOOTH_S = 0.02                        # moving average of the angles for the derivative terms
AZ_UNCERTAIN_RAD = math.radians(5.0)   # 1-sigma azimuth above this: `uncertain`
END_FRACTION = 0.1                     # the drift is the difference of the end segments' means
FORCE_MAG_TOL_MPS2 = 0.05              # | |W| - |g_plumb| | above this: `acceleration`
BLOCK_S = 1.0                          # block length of the acceleration test
BLOCK_TOL_MPS2 = 0.02                  # block mean off the window mean by more: `acceleration`
ROTATION_TOL_RAD = math.radians(0.5)   # excursion against the Earth above this: `rotation`
RATE_TOL_RADPS = 1.0e-5                # plus 5 sigma: the Earth-rate consistency tests

REASONS = ("ok", "bad_input", "acceleration", "rotation", "rate", "geometry")
VERTICAL_X_SIN = 0.999                 # body X this close to the vertical: no heading of X


# --------------------------------------------------------------------------------------------
# 1. dynamic inversion of eq. (1)-(2)
# --------------------------------------------------------------------------------------------

def _d1(x: np.ndarray, dt: float) -> np.ndarray:
    return np.gradient(x, dt, axis=0)


def _d2(x: np.ndarray, dt: float) -> np.ndarray:
    out = np.zeros_like(x)
    out[1:-1] = (x[2:] - 2 * x[1:-1] + x[:-2]) / dt**2
    return out


def invert(log: AngleLog, p: Params | None = None, iterations: int = 3) -> tuple[np.ndarray,
                                                                                np.ndarray]:
    """Body rate omega_ib (rad/s) and specific force W (m/s^2), (N, 3), from the angles by the full
    eq. (1)-(2): per sample the 3x3 linear systems
      gyro i:  H_i (wc sin b + wi cos b) = -(B_i b'' + b_i b' + C_i b) - B_i dw_g - Q_i(...)
      accel i: m_i L_i (Wi cos f + Wc sin f) = -(I_i f'' + kd_i f' + ky_i f) - I_i dw_g
    (wi, wc input and cross axis, g the gimbal axis), with the Q terms and dw = d(omega)/dt taken
    from the previous iterate (they are 1e-4 of the H term at rest)."""
    p = p or Params()
    t = np.asarray(log.t, dtype=float)
    dt = float(t[1] - t[0])
    n = t.size
    beta = np.asarray(log.beta, dtype=float)
    phi = np.asarray(log.phi, dtype=float)
    b = beta[:, AX_GIMBAL]          # gyro i's angle, (N, 3)
    f = phi[:, AX_GIMBAL]
    # the derivative terms from angles smoothed over SMOOTH_S (they would amplify the pickoff
    # noise by 1/dt^2; at rest and in a 0.5-2 Hz sway they are small corrections)
    k = max(1, round(SMOOTH_S / dt))
    bs, fs = (uniform_filter1d(x, k, axis=0, mode="nearest") for x in (b, f))
    lhs_g = p.B * _d2(bs, dt) + p.b * _d1(bs, dt) + p.C * b
    lhs_a = p.I * _d2(fs, dt) + p.kd * _d1(fs, dt) + p.ky * f
    sb, cb, sf, cf = np.sin(b), np.cos(b), np.sin(f), np.cos(f)
    A_g = np.zeros((n, 3, 3))
    A_a = np.zeros((n, 3, 3))
    for i in range(3):
        A_g[:, i, AX_IN[i]] = p.H[i] * cb[:, i]
        A_g[:, i, AX_CR[i]] += p.H[i] * sb[:, i]
        A_a[:, i, AX_IN[i]] = p.m[i] * p.L[i] * cf[:, i]
        A_a[:, i, AX_CR[i]] += p.m[i] * p.L[i] * sf[:, i]
    w = np.zeros((n, 3))
    dw = np.zeros((n, 3))
    for _ in range(iterations):
        wi, wc = w[:, AX_IN], w[:, AX_CR]
        q = p.Q * ((wi * wi - wc * wc) * sb * cb - wi * wc * np.cos(2 * b))
        rhs = -lhs_g - p.B * dw[:, AX_GIMBAL] - q
        w = np.linalg.solve(A_g, rhs[..., None])[..., 0]
        dw = _d1(uniform_filter1d(w, k, axis=0, mode="nearest"), dt)
    rhs_a = -lhs_a - p.I * dw[:, AX_GIMBAL]
    W = np.linalg.solve(A_a, rhs_a[..., None])[..., 0]
    return w, W


# --------------------------------------------------------------------------------------------
# rotations (quaternions [w, x, y, z], Hamilton; q rotates body-at-t vectors into b0)
# --------------------------------------------------------------------------------------------

def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw],
                    -1)


def _qexp(rv: np.ndarray) -> np.ndarray:
    ang = np.linalg.norm(rv, axis=-1, keepdims=True)
    k = np.where(ang > 1e-12, np.sin(0.5 * ang) / np.where(ang > 0, ang, 1.0), 0.5 - ang**2 / 48)
    return np.concatenate([np.cos(0.5 * ang), k * rv], -1)


def _qrot(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """q v q*: a vector of the rotated frame in the reference frame."""
    u, s = q[..., 1:], q[..., :1]
    return v + 2 * np.cross(u, np.cross(u, v) + s * v)


def body_to_start(omega_ib: np.ndarray, dt: float) -> np.ndarray:
    """Quaternions C_b0_b(t_k): the product of the increments exp(omega dt) (trapezoid rate),
    an inclusive scan by doubling (log2 N vectorised products, order kept)."""
    inc = _qexp(0.5 * (omega_ib[1:] + omega_ib[:-1]) * dt)
    q = np.concatenate([np.array([[1.0, 0.0, 0.0, 0.0]]), inc])
    s = 1
    while s < q.shape[0]:
        q = np.concatenate([q[:s], _qmul(q[:-s], q[s:])])
        s *= 2
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


# --------------------------------------------------------------------------------------------
# the launch point's references and the attitude conventions
# --------------------------------------------------------------------------------------------

def references(lat_deg: float, lon_deg: float, az_deg: float, alt_m: float = 0.0,
               earth: Earth | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Plumb-line specific force and Earth rate in launch axes at the launch point."""
    e = earth or Earth()
    lat, lon, az = np.radians([lat_deg, lon_deg, az_deg])
    m_co = launch_axes(lat, lon, az)
    P = launch_origin(e, lat, lon, alt_m)
    return m_co.T @ e.plumb_specific_force(P), m_co.T @ np.array([0.0, 0.0, e.omega])


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def triad(b1: np.ndarray, b2: np.ndarray, r1: np.ndarray, r2: np.ndarray) -> np.ndarray:
    """M with M r1 = b1 exactly (directions) and M r2 in the plane of b1, b2."""
    def frame(v1: np.ndarray, v2: np.ndarray) -> np.ndarray:
        e1 = _unit(v1)
        e2 = _unit(np.cross(v1, v2))
        return np.column_stack([e1, e2, np.cross(e1, e2)])
    return frame(b1, b2) @ frame(r1, r2).T


def euler_from_M(M: np.ndarray) -> tuple[float, float, float]:
    """docs/conventions.md: psi = -asin(M13), theta = atan2(M12, M11), gamma = atan2(M23, M33)."""
    psi = -math.asin(max(-1.0, min(1.0, float(M[0, 2]))))
    return math.atan2(M[0, 1], M[0, 0]), psi, math.atan2(M[1, 2], M[2, 2])


def _horizontal_basis(up_L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """n: XC projected on the local horizontal (plumb), e = n x up (towards ZC)."""
    n = _unit(np.array([1.0, 0.0, 0.0]) - up_L[0] * up_L)
    return n, np.cross(n, up_L)


def heading_of(M: np.ndarray, up_L: np.ndarray) -> float:
    """Heading (rad) of body X about the local vertical: from XC's horizontal projection
    towards ZC's."""
    x_L = M[0]
    n, e = _horizontal_basis(up_L)
    return math.atan2(float(x_L @ e), float(x_L @ n))


def level_from_heading(up_b: np.ndarray, up_L: np.ndarray, heading_rad: float) -> np.ndarray:
    """Levelling only: M from the body's up direction and a given heading of body X."""
    n, e = _horizontal_basis(up_L)
    sx = float(np.clip(up_b[0], -1.0, 1.0))
    x_L = sx * up_L + math.sqrt(max(0.0, 1 - sx * sx)) * (math.cos(heading_rad) * n
                                                         + math.sin(heading_rad) * e)
    return triad(up_b, np.array([1.0, 0.0, 0.0]), up_L, x_L)


# --------------------------------------------------------------------------------------------
# the alignment
# --------------------------------------------------------------------------------------------

@dataclass
class AlignResult:
    status: str                         # "ok" | "uncertain" | "refused"
    reason: str                         # one of REASONS
    message: str
    window_s: float = 0.0
    M_start: list[list[float]] | None = None   # launch -> body at the window start
    M_end: list[list[float]] | None = None     # ... at the window end (navigation starts here)
    pitch_deg: float | None = None      # docs/conventions.md angles of M_end
    yaw_deg: float | None = None
    roll_deg: float | None = None
    heading_deg: float | None = None    # body X about the local vertical, from XC towards ZC
    level_pitch_deg: float | None = None   # body X above the local horizontal (plumb)
    level_roll_deg: float | None = None    # about body X, right-handed
    sigma_level_deg: float | None = None   # 1-sigma, per level axis
    sigma_azimuth_deg: float | None = None  # 1-sigma of the heading (None: external heading)
    external_heading: bool = False
    diagnostics: dict = field(default_factory=dict)

    def line(self) -> str:
        """The one-line report (what sins_replay --align prints to stderr)."""
        if self.status == "refused":
            return f"align: refused ({self.reason}): {self.message}"
        head = (f"heading {self.heading_deg:.3f} +- {self.sigma_azimuth_deg:.3f} deg"
                if self.status == "ok" and not self.external_heading else
                f"heading {self.heading_deg:.3f} deg (external)" if self.external_heading else
                f"heading uncertain (1-sigma {self.sigma_azimuth_deg:.1f} deg > "
                f"{math.degrees(AZ_UNCERTAIN_RAD):.1f})")
        att = ("" if self.pitch_deg is None else
               f"; pitch {self.pitch_deg:.4f} yaw {self.yaw_deg:.4f} roll {self.roll_deg:.4f} deg")
        return (f"align: {self.status} T={self.window_s:g} s; level pitch "
                f"{self.level_pitch_deg:.5f} roll {self.level_roll_deg:.5f} +- "
                f"{self.sigma_level_deg:.2e} deg; {head}{att}")


def _noise_and_dither(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per column: white-noise sigma from the second differences (a smooth sway drops out),
    sigma_x = std(D2 x)/sqrt(6); dither d = rms(D1 x)/sqrt(2) (how far the signal moves between
    samples: noise or sway)."""
    d2 = np.diff(x, 2, axis=0)
    d1 = np.diff(x, 1, axis=0)
    return d2.std(axis=0) / math.sqrt(6.0), np.sqrt(np.mean(d1**2, axis=0) / 2.0)


def quantum_bias(dither: np.ndarray, quantum: float) -> np.ndarray:
    """Bound on the residual bias of a mean of quantised samples: q/2 without dither, falling as
    the first Fourier term of the quantiser, (q/2) exp(-2 pi^2 d^2 / q^2), with dither d."""
    if quantum <= 0:
        return np.zeros_like(dither)
    return 0.5 * quantum * np.exp(-2 * math.pi**2 * (dither / quantum) ** 2)


def _refuse(reason: str, message: str, window_s: float = 0.0, **diag: object) -> AlignResult:
    return AlignResult(status="refused", reason=reason, message=message, window_s=window_s,
                       diagnostics=dict(diag))


def align(log: AngleLog, lat_deg: float, lon_deg: float, az_deg: float, alt_m: float = 0.0,
          window_s: float | None = None, heading_deg: float | None = None,
          params: Params | None = None, quantum_rad: float = QUANTUM_RAD,
          earth: Earth | None = None) -> AlignResult:
    """Align over the first window_s seconds (all of the log if None). heading_deg: an external
    heading (the reported heading's definition); then only level."""
    p = params or Params()
    t = np.asarray(log.t, dtype=float)
    if window_s is not None:
        keep = t <= t[0] + window_s + 1e-9
        log = AngleLog(t=t[keep], beta=np.asarray(log.beta)[keep], phi=np.asarray(log.phi)[keep])
        t = log.t
    n = t.size
    if n < MIN_SAMPLES:
        return _refuse("bad_input", f"{n} samples, at least {MIN_SAMPLES} needed")
    dts = np.diff(t)
    dt = float(np.mean(dts))
    if not (np.all(np.isfinite(log.beta)) and np.all(np.isfinite(log.phi))
            and np.all(np.isfinite(t))):
        return _refuse("bad_input", "non-finite angles or times")
    if dt <= 0 or np.max(np.abs(dts - dt)) > 1e-3 * dt:
        return _refuse("bad_input", "times not uniformly increasing")
    T = float(t[-1] - t[0])
    f_L, w_L = references(lat_deg, lon_deg, az_deg, alt_m, earth)
    g_plumb = float(np.linalg.norm(f_L))
    up_L = f_L / g_plumb

    omega, W = invert(log, p)
    q = body_to_start(omega, dt)                 # C_b0_b(t), inertial
    W0 = _qrot(q, W)                             # W in b0 (inertial) axes
    tau = t - t[0]
    n_end = max(2, round(END_FRACTION * n))
    base = float(np.mean(tau[-n_end:]) - np.mean(tau[:n_end]))

    # scatter and quantum (per instrument, instrument order = gimbal-axis columns)
    sig_g, dith_g = _noise_and_dither(np.asarray(log.beta)[:, AX_GIMBAL])
    sig_a, dith_a = _noise_and_dither(np.asarray(log.phi)[:, AX_GIMBAL])
    kw = p.C / p.H                               # rad/s of rate per rad of gyro angle
    kf = p.ky / (p.m * p.L)                      # m/s^2 of force per rad of accelerometer angle
    bq_g, bq_a = quantum_bias(dith_g, quantum_rad), quantum_bias(dith_a, quantum_rad)
    tau_end = n_end * dt
    # drift-rate variance: random walk between the end segments' means, sigma^2 dt (T - 4tau/3)
    var_rate = kw**2 * (sig_g**2 * dt * max(T - 4 * tau_end / 3, dt) / base**2 + bq_g**2)
    var_rate = var_rate + 2 * (kf * sig_a / g_plumb) ** 2 / (n_end * base**2)
    sigma_rate = math.sqrt(float(np.mean(var_rate)))
    # pass 1 (inertial b0): drift -> horizontal Earth rate, level at t0
    def solve(series: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        mean = series.mean(axis=0)
        v = (series[-n_end:].mean(axis=0) - series[:n_end].mean(axis=0)) / base
        f0 = mean - v * float(tau.mean())
        return f0, np.cross(mean, v) / float(mean @ mean), v

    f0, w_perp, _ = solve(W0)
    w_h_expected = float(np.linalg.norm(w_L - (w_L @ up_L) * up_L))
    derot = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    G = W0
    for _ in range(3):
        # pass 2+: de-rotate by the Earth rate (b0 becomes Earth-fixed), correct the residual
        # drift; the rate's vertical part comes from the model once level and azimuth are known
        M0 = triad(f0, w_perp, f_L, w_L)
        w_e_b0 = M0 @ w_L
        derot = _qexp(-np.outer(tau, w_e_b0))
        G = _qrot(derot, W0)
        f0, dw_perp, _ = solve(G)
        w_perp = _unit(w_perp + dw_perp - (dw_perp @ _unit(f0)) * _unit(f0)) * float(
            np.linalg.norm(w_perp + dw_perp)) if heading_deg is None else w_perp
    up_b0 = _unit(f0)
    diag = dict(sigma_angle_gyro_rad=sig_g.tolist(), sigma_angle_accel_rad=sig_a.tolist(),
                dither_gyro_rad=dith_g.tolist(), sigma_rate_radps=sigma_rate,
                w_h_measured_radps=float(np.linalg.norm(w_perp)),
                w_h_expected_radps=w_h_expected)
    # --- stationarity ---
    fmag = float(np.linalg.norm(f0))
    if abs(fmag - g_plumb) > FORCE_MAG_TOL_MPS2:
        return _refuse("acceleration", f"mean specific force {fmag:.4f} m/s^2, plumb line "
                       f"{g_plumb:.4f} m/s^2", T, **diag)
    nb = max(1, round(BLOCK_S / dt))
    nblk = n // nb
    # residual of a least-squares line: a gyro bias (the quantum's, up to q/2 C/H) turns G
    # slowly and steadily; an acceleration does not follow a line
    tcen = tau - tau.mean()
    resid = G - G.mean(axis=0) - np.outer(tcen, (tcen @ G) / (tcen @ tcen))
    blocks = resid[: nblk * nb].reshape(nblk, nb, 3).mean(axis=1) if nblk else resid[:1] * 0
    dev = float(np.max(np.linalg.norm(blocks, axis=1)))
    tol_b = BLOCK_TOL_MPS2 + 6 * float(np.max(kf * sig_a)) / math.sqrt(nb)
    if dev > tol_b:
        return _refuse("acceleration", f"specific force moved by {dev:.4f} m/s^2 over {BLOCK_S:g}"
                       f" s blocks (limit {tol_b:.4f})", T, **diag)
    rel = _qmul(derot, q)                        # body against the Earth-fixed b0
    rv = 2 * np.arcsin(np.clip(np.linalg.norm(rel[:, 1:], axis=1), 0, 1))[:, None] * (
        rel[:, 1:] / np.maximum(np.linalg.norm(rel[:, 1:], axis=1), 1e-300)[:, None])
    rv = rv * np.sign(rel[:, :1])                # rotation vector of the turn since t0
    tc = tau - tau.mean()
    slope = (tc @ rv) / (tc @ tc)
    # excursion about a least-squares line (a gyro's quantum bias turns steadily; the rate
    # tests below bound the line's slope)
    exc = float(np.max(np.linalg.norm(rv - rv.mean(axis=0) - np.outer(tc, slope), axis=1)))
    diag["excursion_rad"] = exc
    if exc > ROTATION_TOL_RAD:
        return _refuse("rotation", f"turned by {math.degrees(exc):.3f} deg against the Earth "
                       f"(limit {math.degrees(ROTATION_TOL_RAD):.2f})", T, **diag)
    # turn about the vertical against the Earth: least-squares slope of the angle (a sway's
    # net turn over the window drops out of a fit, not of an end-point difference)
    w_v_meas = float(slope @ up_b0)
    diag["w_v_relative_radps"] = w_v_meas
    tol_r = RATE_TOL_RADPS + 5 * sigma_rate
    if abs(w_v_meas) > tol_r:
        return _refuse("rate", f"turning about the vertical at {w_v_meas:.3e} rad/s against the "
                       f"Earth (limit {tol_r:.1e})", T, **diag)
    if heading_deg is None and abs(np.linalg.norm(w_perp) - w_h_expected) > tol_r:
        return _refuse("rate", f"horizontal rate {np.linalg.norm(w_perp):.3e} rad/s, Earth "
                       f"{w_h_expected:.3e} (limit {tol_r:.1e})", T, **diag)

    # --- attitude ---
    sigma_az = sigma_rate / w_h_expected
    M0 = triad(f0, w_perp, f_L, w_L)
    # the body at the end: C_b_L(T) = C_bT_b0 exp(w_e_b0 T) C_b0_L, with w_e_b0 = M0 w_L
    q_e = _qexp(M0 @ w_L * tau[-1])
    R_e = np.array([_qrot(q_e, e) for e in np.eye(3)]).T
    R_b = np.array([_qrot(q[-1], e) for e in np.eye(3)]).T   # C_b0_bT
    M_end = R_b.T @ R_e @ M0
    # level at the end from the last LEVEL_S: W rotated into the end body (against the Earth),
    # so that the gyros' random walk and quantum bias act over LEVEL_S, not T
    n_lev = min(n, max(2, round(LEVEL_S / dt)))
    rel_end = rel[-1] * np.array([1.0, -1.0, -1.0, -1.0])     # conjugate: b0 -> bT
    up_b_end = _unit(_qrot(_qmul(np.tile(rel_end, (n_lev, 1)), rel[-n_lev:]),
                           W[-n_lev:]).mean(axis=0))
    tau_l = n_lev * dt
    var_lev = (kf**2 * (sig_a**2 / n_lev + bq_a**2)) / g_plumb**2 + kw**2 * (
        sig_g**2 * dt * tau_l / 3 + (bq_g * tau_l / 2) ** 2)
    # a still body (the 1 s block means of W in body axes scatter no more than the noise):
    # the plain mean over the whole window, the accelerometers' floor
    blk_b = W[: nblk * nb].reshape(nblk, nb, 3).mean(axis=1) if nblk >= 2 else W[None, :1]
    spread = float(np.sqrt(np.mean(np.sum((blk_b - blk_b.mean(axis=0)) ** 2, axis=1))))
    still_tol = STILL_K * math.sqrt(float(np.sum((kf * sig_a) ** 2)) / nb) + STILL_ABS_MPS2
    still = nblk >= 2 and spread <= still_tol
    diag.update(still=still, block_spread_mps2=spread, still_tol_mps2=still_tol)
    if still:
        up_b_end = _unit(W.mean(axis=0))
        var_lev = (kf**2 * (sig_a**2 / n + bq_a**2)) / g_plumb**2
    sigma_level = math.sqrt(float(np.mean(var_lev)))
    if heading_deg is not None:
        if abs(float(up_b_end[0])) > VERTICAL_X_SIN or not math.isfinite(heading_deg):
            return _refuse("geometry", "an external heading needs body X off the vertical "
                           f"(|sin| {abs(float(up_b_end[0])):.4f} > {VERTICAL_X_SIN}) and finite",
                           T, **diag)
        M_end = level_from_heading(up_b_end, up_L, math.radians(heading_deg))
        status, external = "ok", True
    else:
        # re-level the propagated attitude: the smallest turn taking M_end up_L to up_b_end
        a = M_end @ up_L
        ax = np.cross(a, up_b_end)
        s_ax = float(np.linalg.norm(ax))
        if s_ax > 0:
            ang = math.atan2(s_ax, float(a @ up_b_end))
            R = _qexp(ax / s_ax * ang)
            M_end = np.array([_qrot(R, c) for c in M_end.T]).T
        status, external = ("uncertain" if sigma_az > AZ_UNCERTAIN_RAD else "ok"), False
    up_b_end = M_end @ up_L
    res = AlignResult(status=status, reason="ok", message="", window_s=T,
                      M_start=((R_b.T @ R_e).T @ M_end).tolist(), M_end=M_end.tolist(),
                      level_pitch_deg=math.degrees(math.asin(float(np.clip(up_b_end[0], -1, 1)))),
                      level_roll_deg=math.degrees(math.atan2(-up_b_end[2], up_b_end[1])),
                      sigma_level_deg=math.degrees(sigma_level),
                      sigma_azimuth_deg=math.degrees(sigma_az) if not external else None,
                      external_heading=external, diagnostics=diag)
    if status == "uncertain":
        res.message = "azimuth not resolved: the Earth rate is below the averaged quantum"
        res.M_start = res.M_end = None
        res.heading_deg = None
        return res
    th, ps, ga = euler_from_M(M_end)
    res.pitch_deg, res.yaw_deg, res.roll_deg = (math.degrees(a) for a in (th, ps, ga))
    res.heading_deg = math.degrees(heading_of(M_end, up_L))
    return res


def _read_log(path: str) -> AngleLog:
    """An angle CSV of the replay tool (t, beta_x..z, phi_x..z; sim.csvio)."""
    from pathlib import Path

    from .csvio import read_angles
    return read_angles(Path(path).read_text())


def main(argv: list[str] | None = None) -> int:
    from . import __version__
    ap = argparse.ArgumentParser(prog="sins-align", description=__doc__.splitlines()[0])
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    ap.add_argument("angles", help="angle CSV (t, beta_x..z, phi_x..z)")
    ap.add_argument("--lat", type=float, default=50.0, help="launch latitude, deg (geocentric)")
    ap.add_argument("--lon", type=float, default=36.25, help="launch longitude, deg")
    ap.add_argument("--alt", type=float, default=0.0, help="launch height, m")
    ap.add_argument("--azimuth", type=float, default=0.0, help="launch azimuth, deg")
    ap.add_argument("--align", type=float, default=None, help="window, s (default: all)")
    ap.add_argument("--align-yaw", type=float, default=None,
                    help="external heading, deg (about the local vertical); then only level")
    ap.add_argument("--json", action="store_true", help="print the full result as JSON")
    a = ap.parse_args(argv)
    try:
        log = _read_log(a.angles)
    except (OSError, ValueError, KeyError) as exc:
        print(f"sins-align: cannot read {a.angles}: {exc}", file=sys.stderr)
        return 2
    r = align(log, a.lat, a.lon, a.azimuth, a.alt, window_s=a.align, heading_deg=a.align_yaw)
    print(json.dumps(asdict(r), indent=1) if a.json else r.line())
    return {"refused": 2, "uncertain": 3}.get(r.status, 0)


if __name__ == "__main__":
    raise SystemExit(main())
