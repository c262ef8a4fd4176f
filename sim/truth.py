"""Truth trajectories in the launch frame and the body-frame inputs they give the instruments.

A trajectory prescribes the attitude as Euler angles (pitch theta, yaw psi, roll gamma of
docs/conventions.md, relative to the launch frame) with analytic derivatives, and the launch-frame
kinematic acceleration; velocity and position follow in closed form (harmonic motion) or by
Gauss-Legendre quadrature of the analytic acceleration (exact to rounding). `body_inputs` adds the
environment: flat or triaxial-Earth gravity, and Earth rotation (the gyros then sense inertial rate,
the accelerometers the Coriolis and centrifugal terms too).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .earth import Earth, launch_axes, launch_origin
from .params import G0_MPS2

# A harmonic term: amplitude, angular frequency (rad/s), phase (rad).
Harmonic = tuple[float, float, float]


def _harm(terms: list[Harmonic], t: np.ndarray, order: int) -> np.ndarray:
    """d^order/dt^order of sum a sin(w t + p)."""
    out = np.zeros_like(t, dtype=float)
    for a, w, p in terms:
        out += a * w**order * np.sin(w * t + p + order * np.pi / 2)
    return out


def M_launch2body(theta: np.ndarray, psi: np.ndarray, gamma: np.ndarray) -> np.ndarray:
    """Eq. (8) with erratum 3, M = Rx(gamma) Ry(psi) Rz(theta); shape (..., 3, 3)."""
    st, ct = np.sin(theta), np.cos(theta)
    sp, cp = np.sin(psi), np.cos(psi)
    sg, cg = np.sin(gamma), np.cos(gamma)
    return np.stack([
        np.stack([ct * cp, st * cp, -sp], -1),
        np.stack([-st * cg + ct * sg * sp, ct * cg + st * sg * sp, cp * sg], -1),
        np.stack([st * sg + ct * sp * cg, -sg * ct + st * sp * cg, cp * cg], -1),
    ], -2)


class Trajectory:
    """Base: subclasses give euler(t, order) for order 0..2 and accel_launch(t)."""

    vel0: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def euler(self, t: np.ndarray, order: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def accel_launch(self, t: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def M(self, t: np.ndarray) -> np.ndarray:
        return M_launch2body(*self.euler(t))

    def omega_body(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Body rate relative to the launch frame (rad/s) and its derivative, shape (N, 3):
        omega = gamma' e_x + Rx(gamma) psi' e_y + Rx(gamma) Ry(psi) theta' e_z."""
        _, ps, ga = self.euler(t)
        th1, ps1, ga1 = self.euler(t, 1)
        th2, ps2, ga2 = self.euler(t, 2)
        sp, cp, sg, cg = np.sin(ps), np.cos(ps), np.sin(ga), np.cos(ga)
        w = np.stack([ga1 - th1 * sp, ps1 * cg + th1 * sg * cp, -ps1 * sg + th1 * cg * cp], -1)
        dw = np.stack([
            ga2 - th2 * sp - th1 * ps1 * cp,
            ps2 * cg - ps1 * ga1 * sg + th2 * sg * cp + th1 * ga1 * cg * cp - th1 * ps1 * sg * sp,
            -ps2 * sg - ps1 * ga1 * cg + th2 * cg * cp - th1 * ga1 * sg * cp - th1 * ps1 * cg * sp,
        ], -1)
        return w, dw

    # Velocity and position by Gauss-Legendre quadrature of the analytic acceleration: the
    # requested times, merged with a grid of QUAD_STEP_S, split [0, t] into intervals of at most
    # that length, each integrated by 4-point Gauss-Legendre (exact to degree 7; for a 20 Hz
    # harmonic over 1 ms the error is below 1e-13 relative). R uses R(t) = V0 t + int_0^t (t-s) a.
    _GL_X, _GL_W = np.polynomial.legendre.leggauss(4)
    QUAD_STEP_S = 1e-3

    def _cumulative(self, t: np.ndarray, weight_by_time: bool) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        lo_t, hi_t = min(0.0, float(t.min())), max(0.0, float(t.max()))
        grid = np.arange(np.floor(lo_t / self.QUAD_STEP_S), np.ceil(hi_t / self.QUAD_STEP_S) + 1)
        knots = np.unique(np.concatenate([grid * self.QUAD_STEP_S, t, [0.0]]))
        lo, hi = knots[:-1], knots[1:]
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        nodes = mid[:, None] + half[:, None] * self._GL_X[None, :]
        a = self.accel_launch(nodes.ravel()).reshape((*nodes.shape, 3))
        if weight_by_time:
            a = a * nodes[..., None]
        steps = np.einsum("nk,nkj->nj", half[:, None] * self._GL_W[None, :], a)
        cum = np.concatenate([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
        cum -= cum[np.searchsorted(knots, 0.0)]  # integrals from 0
        return cum[np.searchsorted(knots, t)]

    def velocity_launch(self, t: np.ndarray) -> np.ndarray:
        return np.asarray(self.vel0, dtype=float) + self._cumulative(t, False)

    def position_launch(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return (np.outer(t, np.asarray(self.vel0, dtype=float))
                + t[:, None] * self._cumulative(t, False) - self._cumulative(t, True))


@dataclass
class Maneuver(Trajectory):
    """Euler angles and launch-frame acceleration as sums of harmonics (closed-form V and R)."""

    pitch: list[Harmonic]
    yaw: list[Harmonic]
    roll: list[Harmonic]
    accel: tuple[list[Harmonic], list[Harmonic], list[Harmonic]]  # launch X, Y, Z, m/s^2
    pitch0: float = 0.0
    vel0: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def euler(self, t: np.ndarray, order: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        th = _harm(self.pitch, t, order) + (self.pitch0 if order == 0 else 0.0)
        return th, _harm(self.yaw, t, order), _harm(self.roll, t, order)

    def accel_launch(self, t: np.ndarray) -> np.ndarray:
        return np.stack([_harm(a, t, 0) for a in self.accel], -1)

    def velocity_launch(self, t: np.ndarray) -> np.ndarray:
        """V0 + int_0^t a; a sin(w t + p) integrates to a/w (cos p - cos(w t + p))."""
        t = np.asarray(t, dtype=float)
        out = np.tile(np.asarray(self.vel0, dtype=float), (t.size, 1))
        for j, terms in enumerate(self.accel):
            for a, w, p in terms:
                out[:, j] += a / w * (np.cos(p) - np.cos(w * t + p))
        return out

    def position_launch(self, t: np.ndarray) -> np.ndarray:
        """R(t) = V0 t + sum a/w (t cos p - (sin(w t + p) - sin p) / w), R(0) = 0."""
        t = np.asarray(t, dtype=float)
        out = np.outer(t, np.asarray(self.vel0, dtype=float))
        for j, terms in enumerate(self.accel):
            for a, w, p in terms:
                out[:, j] += a / w * (t * np.cos(p) - (np.sin(w * t + p) - np.sin(p)) / w)
        return out


def still() -> Maneuver:
    """At rest in the launch frame."""
    return Maneuver(pitch=[], yaw=[], roll=[], accel=([], [], []))


def _smoothstep(x: np.ndarray, order: int) -> np.ndarray:
    """S(x) = 10x^3 - 15x^4 + 6x^5 on [0, 1] (0 below, 1 above) and its derivatives."""
    xc = np.clip(x, 0.0, 1.0)
    inside = (x > 0.0) & (x < 1.0)
    if order == 0:
        return xc**3 * (10 - 15 * xc + 6 * xc**2)
    if order == 1:
        return np.where(inside, 30 * xc**2 * (1 - xc) ** 2, 0.0)
    return np.where(inside, 60 * xc * (1 - xc) * (1 - 2 * xc), 0.0)


@dataclass
class Ascent(Trajectory):
    """A rocket-like vertical launch: body X up, a roll program, then a pitch-over towards +XC;
    thrust along body X ramping from 3 g to 5 g of specific force, net acceleration
    a = S(t/t_ramp) (A(t) X_body - g0 YC), at rest on the pad before t = 0."""

    duration_s: float = 120.0
    t_ramp_s: float = 2.0
    t_pitch_s: float = 8.0       # vertical rise, then the pitch-over
    pitch_end_rad: float = np.radians(25.0)
    roll_rad: float = 0.6        # roll program over the first 6 s
    vel0: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def euler(self, t: np.ndarray, order: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        span = self.duration_s - self.t_pitch_s
        x = (t - self.t_pitch_s) / span
        drop = np.pi / 2 - self.pitch_end_rad
        th = (np.pi / 2 if order == 0 else 0.0) - drop * _smoothstep(x, order) / span**order
        ga = self.roll_rad * _smoothstep(t / 6.0, order) / 6.0**order
        return th, np.zeros_like(t), ga

    def thrust(self, t: np.ndarray) -> np.ndarray:
        """Specific-force magnitude along body X, m/s^2."""
        return G0_MPS2 * (3.0 + 2.0 * np.clip(t, 0.0, self.duration_s) / self.duration_s)

    def accel_launch(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        th, _, _ = self.euler(t)
        x_body = np.stack([np.cos(th), np.sin(th), np.zeros_like(th)], -1)
        ramp = _smoothstep(t / self.t_ramp_s, 0)[:, None]
        return ramp * (self.thrust(t)[:, None] * x_body - np.array([0.0, G0_MPS2, 0.0]))


@dataclass
class Env:
    """Where the trajectory flies: gravity model, Earth rotation and the launch point."""

    gravity: str = "flat"          # "flat" | "earth"
    rotation: bool = False
    lat_deg: float = 50.0
    lon_deg: float = 36.25
    alt_m: float = 0.0
    az_deg: float = 0.0
    earth: Earth = field(default_factory=Earth)

    def replay_options(self) -> list[str]:
        return ["--gravity", self.gravity, "--earth-rotation", "on" if self.rotation else "off",
                "--lat", repr(self.lat_deg), "--lon", repr(self.lon_deg),
                "--alt", repr(self.alt_m), "--azimuth", repr(self.az_deg)]

    def frame(self) -> tuple[np.ndarray, np.ndarray]:
        lat, lon, az = np.radians([self.lat_deg, self.lon_deg, self.az_deg])
        return launch_axes(lat, lon, az), launch_origin(self.earth, lat, lon, self.alt_m)


def body_inputs(traj: Trajectory, t: np.ndarray, env: Env) -> tuple[np.ndarray, np.ndarray,
                                                                    np.ndarray]:
    """Inertial body rate, its derivative and specific force (body axes) along the trajectory.

    omega_ib = omega + M omega_ie_L, d/dt(M omega_ie_L) = -omega x (M omega_ie_L);
    W = M (a - g + 2 omega_ie_L x V + omega_ie_L x (omega_ie_L x R_geo)).
    """
    t = np.asarray(t, dtype=float)
    w, dw = traj.omega_body(t)
    M = traj.M(t)
    a = traj.accel_launch(t)
    m_co, p_l = env.frame()
    R = traj.position_launch(t) if (env.gravity != "flat" or env.rotation) else None
    if R is None:
        g = np.tile([0.0, -G0_MPS2, 0.0], (t.size, 1))
    elif env.gravity == "flat":
        g = np.tile([0.0, -G0_MPS2, 0.0], (t.size, 1))
    else:
        g = env.earth.gravity(p_l + R @ m_co.T) @ m_co
    f = a - g
    if env.rotation:
        w_ie = m_co.T @ np.array([0.0, 0.0, env.earth.omega])
        w_ie_b = np.einsum("nij,j->ni", M, w_ie)
        dw = dw - np.cross(w, w_ie_b)
        w = w + w_ie_b
        V = traj.velocity_launch(t)
        R_geo = (m_co.T @ p_l) + R
        f = f + 2 * np.cross(w_ie, V) + np.cross(w_ie, np.cross(w_ie, R_geo))
    return w, dw, np.einsum("nij,nj->ni", M, f)


def maneuver_default(duration_s: float = 60.0) -> Maneuver:
    """The 'maneuver' scenario: body rates about 1 rad/s, accelerations about 5 m/s^2,
    incommensurate frequencies so that every cross-coupling term is excited."""
    del duration_s
    return Maneuver(
        pitch=[(0.35, 1.3, 0.0), (0.15, 3.1, 0.7)],
        yaw=[(0.30, 1.7, 0.3), (0.10, 2.3, 1.1)],
        roll=[(0.45, 1.1, 0.5), (0.20, 2.9, 2.0)],
        accel=([(4.0, 0.9, 0.2), (1.5, 2.1, 1.3)],
               [(3.0, 1.2, 0.9), (1.0, 2.7, 0.1)],
               [(3.5, 0.7, 1.7), (1.2, 1.9, 2.4)]),
        pitch0=0.2,
        vel0=(10.0, 2.0, -3.0),
    )


def vibration() -> Maneuver:
    """Angular and linear vibration at 5-20 Hz: a 10 Hz cone (roll and yaw in quadrature), a
    17 Hz pitch oscillation, and linear vibration along YC in phase with the roll (sculling)."""
    w10, w17, w6 = 2 * np.pi * 10, 2 * np.pi * 17, 2 * np.pi * 6
    return Maneuver(
        pitch=[(1.0e-3, w17, 0.0)],
        yaw=[(2.0e-3, w10, np.pi / 2)],
        roll=[(2.0e-3, w10, 0.0), (1.5e-3, w6, 0.4)],
        accel=([(2.0, w6, 0.3)], [(5.0, w10, 0.0)], [(3.0, 2 * np.pi * 20, 1.0)]),
    )


def cruise() -> Maneuver:
    """An aircraft cruising at 200 m/s along launch X for ten minutes: S-turns banked +-0.35 rad
    with +-0.4 rad of heading over a 300 s period, a phugoid (+-0.02 rad of pitch over 125 s)
    with +-200 m of climb and descent, and a lateral acceleration of 2 m/s^2 (body rates below
    0.01 rad/s, angular accelerations below 2e-4 rad/s^2: what a 200 ms blackout costs, held
    rates, stays below the 2^-18 rad quantum's own drift); it stays within 130 km of the launch
    point, inside the DBC's position range."""
    w_turn = 2 * np.pi / 300.0
    return Maneuver(
        pitch=[(0.02, 0.05, 0.0)],
        yaw=[(0.4, w_turn, 0.0)],
        roll=[(0.35, w_turn, np.pi / 2)],
        accel=([(1.0, w_turn, np.pi / 2)], [(0.5, 0.05, np.pi / 2)], [(2.0, w_turn, np.pi / 2)]),
        vel0=(200.0, 0.0, 0.0),
    )
