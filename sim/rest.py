"""A vehicle at rest at the launch point on the rotating Earth: the exact, constant angles its
instruments show (static balance of eq. (1)-(2) with the Earth rate and the plumb-line specific
force, both constant in body axes)."""

from __future__ import annotations

import numpy as np

from .earth import Earth, launch_axes, launch_origin
from .params import AX_CR, AX_GIMBAL, AX_IN, Params
from .sensors import AngleLog
from .truth import M_launch2body


def _static_angle(k: float, force: callable) -> float:
    """k x = F(x) by Newton with a numerical slope."""
    x = force(0.0) / k
    for _ in range(100):
        e = 1e-7
        g = k * x - force(x)
        dg = k - (force(x + e) - force(x - e)) / (2 * e)
        step = g / dg
        x -= step
        if abs(step) < 1e-17:
            break
    return x


def rest_body_inputs(
    lat: float,
    lon: float,
    h0: float,
    az: float,
    attitude: tuple[float, float, float],
    earth: Earth | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Body rate (the Earth rate) and specific force (the plumb line) of the vehicle at rest."""
    e = earth or Earth()
    m_co = launch_axes(lat, lon, az)
    P = launch_origin(e, lat, lon, h0)
    M = M_launch2body(*(np.array(a) for a in attitude))
    w_body = M @ (m_co.T @ np.array([0.0, 0.0, e.omega]))
    f_body = M @ (m_co.T @ e.plumb_specific_force(P))
    return w_body, f_body


def rest_angles(
    w: np.ndarray, f: np.ndarray, p: Params | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """beta, phi (rad, by axis) of the static balance for constant body rate and specific force."""
    p = p or Params()
    beta, phi = np.zeros(3), np.zeros(3)
    for i in range(3):
        wi, wc = w[AX_IN[i]], w[AX_CR[i]]
        Wi, Wc = f[AX_IN[i]], f[AX_CR[i]]

        def gyro(x: float, i: int = i, wi: float = wi, wc: float = wc) -> float:
            s, c = np.sin(x), np.cos(x)
            return -p.Q[i] * ((wi * wi - wc * wc) * s * c - wi * wc * np.cos(2 * x)) - p.H[i] * (
                wc * s + wi * c
            )

        def accel(x: float, i: int = i, Wi: float = Wi, Wc: float = Wc) -> float:
            return -p.m[i] * p.L[i] * (Wi * np.cos(x) + Wc * np.sin(x))

        beta[AX_GIMBAL[i]] = _static_angle(p.C[i], gyro)
        phi[AX_GIMBAL[i]] = _static_angle(p.ky[i], accel)
    return beta, phi


def rest_log(
    lat: float,
    lon: float,
    h0: float,
    az: float,
    attitude: tuple[float, float, float] = (0.0, 0.0, 0.0),
    duration_s: float = 600.0,
    rate_hz: float = 100.0,
) -> AngleLog:
    w, f = rest_body_inputs(lat, lon, h0, az, attitude)
    beta, phi = rest_angles(w, f)
    n = round(duration_s * rate_hz) + 1
    return AngleLog(t=np.arange(n) / rate_hz, beta=np.tile(beta, (n, 1)), phi=np.tile(phi, (n, 1)))
