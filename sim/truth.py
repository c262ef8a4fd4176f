"""Analytic truth trajectories in the launch frame (flat gravity, Earth rotation off).

Attitude is prescribed as Euler angles (pitch theta, yaw psi, roll gamma of CONVENTIONS.md) that
are sums of sinusoids, and the launch-frame acceleration as a sum of sinusoids; body rate, angular
acceleration, specific force, velocity and position then follow in closed form, so the truth has
no integration error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import G0_MPS2

# A harmonic term: amplitude, angular frequency (rad/s), phase (rad).
Harmonic = tuple[float, float, float]


def _harm(terms: list[Harmonic], t: np.ndarray, order: int) -> np.ndarray:
    """d^order/dt^order of sum a sin(w t + p)."""
    out = np.zeros_like(t)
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


@dataclass
class Maneuver:
    """Euler angles and launch-frame acceleration as sums of harmonics, plus initial velocity."""

    pitch: list[Harmonic]
    yaw: list[Harmonic]
    roll: list[Harmonic]
    accel: tuple[list[Harmonic], list[Harmonic], list[Harmonic]]  # launch X, Y, Z, m/s^2
    pitch0: float = 0.0
    vel0: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def euler(self, t: np.ndarray, order: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        th = _harm(self.pitch, t, order) + (self.pitch0 if order == 0 else 0.0)
        return th, _harm(self.yaw, t, order), _harm(self.roll, t, order)

    def omega_body(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Body rate (rad/s) and its derivative (rad/s^2), shape (N, 3).

        omega = gamma' e_x + Rx(gamma) psi' e_y + Rx(gamma) Ry(psi) theta' e_z.
        """
        _, ps, ga = self.euler(t)
        th1, ps1, ga1 = self.euler(t, 1)
        th2, ps2, ga2 = self.euler(t, 2)
        sp, cp, sg, cg = np.sin(ps), np.cos(ps), np.sin(ga), np.cos(ga)
        w = np.stack([
            ga1 - th1 * sp,
            ps1 * cg + th1 * sg * cp,
            -ps1 * sg + th1 * cg * cp,
        ], -1)
        dw = np.stack([
            ga2 - th2 * sp - th1 * ps1 * cp,
            ps2 * cg - ps1 * ga1 * sg + th2 * sg * cp + th1 * ga1 * cg * cp - th1 * ps1 * sg * sp,
            -ps2 * sg - ps1 * ga1 * cg + th2 * cg * cp - th1 * ga1 * sg * cp - th1 * ps1 * cg * sp,
        ], -1)
        return w, dw

    def M(self, t: np.ndarray) -> np.ndarray:
        return M_launch2body(*self.euler(t))

    def accel_launch(self, t: np.ndarray) -> np.ndarray:
        return np.stack([_harm(a, t, 0) for a in self.accel], -1)

    def velocity_launch(self, t: np.ndarray) -> np.ndarray:
        """V(t) = V0 + int_0^t a; a sin(w t + p) integrates to a/w (cos p - cos(w t + p))."""
        out = np.tile(np.asarray(self.vel0, dtype=float), (t.size, 1))
        for j, terms in enumerate(self.accel):
            for a, w, p in terms:
                out[:, j] += a / w * (np.cos(p) - np.cos(w * t + p))
        return out

    def position_launch(self, t: np.ndarray) -> np.ndarray:
        """R(t) = V0 t + sum a/w (t cos p - (sin(w t + p) - sin p) / w), R(0) = 0."""
        out = np.outer(t, np.asarray(self.vel0, dtype=float))
        for j, terms in enumerate(self.accel):
            for a, w, p in terms:
                out[:, j] += a / w * (t * np.cos(p) - (np.sin(w * t + p) - np.sin(p)) / w)
        return out

    def specific_force_body(self, t: np.ndarray) -> np.ndarray:
        """W = M (a - g), g = -G0 along launch Y (flat gravity)."""
        f_launch = self.accel_launch(t) + np.array([0.0, G0_MPS2, 0.0])
        return np.einsum("nij,nj->ni", self.M(t), f_launch)


def maneuver_default() -> Maneuver:
    """The 'maneuver' of the acceptance test: body rates about 1 rad/s, accelerations about
    5 m/s^2, incommensurate frequencies so that every cross-coupling term is excited."""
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
