"""The triaxial Earth of the paper, implemented independently of the C core (numpy, float64):
MacCullagh's potential and its gradient in the direct form, the triaxial Krasovsky ellipsoid, and
the launch frame built by composing rotations. The C core and this module check each other."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

F_GRAV = 6.6742e-11  # m^3 kg^-1 s^-2
OMEGA_IE = 7.292115e-5  # rad/s


@dataclass(frozen=True)
class Earth:
    M: float = 5.9742e24  # kg
    A: float = 8.0101e37  # kg m^2, about X0
    B: float = 8.0103e37  # about Y0
    C: float = 8.0365e37  # about Z0 (polar)
    a: float = 6378351.3  # m, semi-axis along X0
    b: float = 6378137.7  # m, along Y0
    c: float = 6356863.0  # m, polar
    omega: float = OMEGA_IE

    def potential(self, P: np.ndarray) -> np.ndarray:
        """U = fM/r + f(A + B + C - 3I)/(2 r^3), I the moment about the radius; P (..., 3)."""
        r = np.linalg.norm(P, axis=-1)
        u = P / r[..., None]
        inertia = self.A * u[..., 0] ** 2 + self.B * u[..., 1] ** 2 + self.C * u[..., 2] ** 2
        return F_GRAV * self.M / r + F_GRAV * (self.A + self.B + self.C - 3 * inertia) / (2 * r**3)

    def gravity(self, P: np.ndarray) -> np.ndarray:
        """grad U in Cartesian form: -fM P/r^3 - (3f/2)(A+B+C) P/r^5 - 3f D P/r^5
        + (15f/2)(P.D.P) P/r^7, D = diag(A, B, C)."""
        P = np.asarray(P, dtype=float)
        r = np.linalg.norm(P, axis=-1)[..., None]
        D = np.array([self.A, self.B, self.C])
        pdp = np.sum(D * P * P, axis=-1)[..., None]
        f = F_GRAV
        return (-f * self.M * P / r**3 - 1.5 * f * D.sum() * P / r**5 - 3 * f * D * P / r**5
                + 7.5 * f * pdp * P / r**7)

    def surface_radius(self, u: np.ndarray) -> np.ndarray:
        """Radius of the ellipsoid along the unit vector u."""
        axes = np.array([self.a, self.b, self.c])
        return 1.0 / np.sqrt(np.sum((u / axes) ** 2, axis=-1))

    def geocentric(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Geocentric latitude, longitude (rad) and altitude along the radius (m)."""
        P = np.asarray(P, dtype=float)
        r = np.linalg.norm(P, axis=-1)
        lat = np.arcsin(P[..., 2] / r)
        lon = np.arctan2(P[..., 1], P[..., 0])
        return lat, lon, r - self.surface_radius(P / r[..., None])

    def plumb_specific_force(self, P: np.ndarray) -> np.ndarray:
        """What an accelerometer at rest on the Earth senses, planetocentric: -(g - w x (w x P))."""
        w = np.array([0.0, 0.0, self.omega])
        return -(self.gravity(P) - np.cross(w, np.cross(w, P)))


def radial(lat: float, lon: float) -> np.ndarray:
    return np.array([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)])


def launch_axes(lat: float, lon: float, az: float) -> np.ndarray:
    """M_CO, columns XC, YC, ZC in planetocentric axes: at (0, 0, 0) XC = north = Z0,
    YC = up = X0, ZC = east = Y0; then turned by the azimuth about the vertical, tilted to the
    latitude about Y0, and carried to the longitude about Z0."""
    m0 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    rot = (Rotation.from_rotvec([0.0, 0.0, lon]) * Rotation.from_rotvec([0.0, -lat, 0.0])
           * Rotation.from_rotvec([-az, 0.0, 0.0]))
    return rot.as_matrix() @ m0


def launch_origin(e: Earth, lat: float, lon: float, h0: float) -> np.ndarray:
    u = radial(lat, lon)
    return (e.surface_radius(u) + h0) * u
