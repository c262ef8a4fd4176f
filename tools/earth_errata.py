"""Errata 5-9 of the printed paper, evaluated at the default launch point (50 N, 36.25 E, on the
ellipsoid): printed form against corrected form, with the independent Earth model of sim/earth.py.
`python -m tools.earth_errata` prints the table quoted in docs/equations.md; the pytest
tests/plant/test_earth_models.py asserts its figures."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.earth import F_GRAV, Earth, launch_axes, radial

LAT0, LON0 = np.radians(50.0), np.radians(36.25)


@dataclass
class Errata:
    kg_printed: float
    kg_corrected: float
    g_printed: np.ndarray  # eq. (15) as printed (with K_g corrected), launch axes N, up, E
    g_corrected: np.ndarray  # gradient of U, launch axes
    swing_printed: float  # max - min over longitude of the north component, m/s^2
    swing_corrected: float
    rho_printed: float  # eq. (17) as printed, m
    rho_corrected: float
    mco_orth_err_printed: float  # max |M^T M - I| of eq. (18) as printed
    mco_det_printed: float
    mco_orth_err_corrected: float


def g_printed(e: Earth, lat: float, lon: float, rho: float) -> np.ndarray:
    """Eq. (15)/(19) as printed, with K_g = f M (erratum 5 corrected)."""
    kg, kg1, kg2 = F_GRAV * e.M, 0.75 * F_GRAV * (e.A + e.C - 2 * e.B), 0.75 * F_GRAV * (e.C - e.A)
    s2p, c2l, s2l = np.sin(2 * lat), np.cos(2 * lon), np.sin(2 * lon)
    gx = kg1 / rho**4 * s2p - kg2 / rho**4 * s2p * c2l
    gy = (
        -kg / rho**2
        - kg1 / rho**4 * (3 * np.sin(lat) ** 2 - 1)
        - 3 * kg2 / rho**4 * np.cos(lat) ** 2 * c2l
    )
    gz = -2 * kg2 / rho**4 * np.cos(2 * lat) ** 2 * s2l
    return np.array([gx, gy, gz])


def g_corrected(e: Earth, lat: float, lon: float, rho: float) -> np.ndarray:
    """grad U at radius rho along the geocentric radial, in launch axes (azimuth 0: N, up, E)."""
    return launch_axes(lat, lon, 0.0).T @ e.gravity(rho * radial(lat, lon))


def rho_printed(e: Earth, lat: float, lon: float) -> float:
    """Eq. (17) as printed: abc / M,
    M = (b^2 (c^2 cos^2 l + a^2 sin^2 l) cos^2 p + a^2 c^2 sin^2 p)^0.5."""
    a, b, c = e.a, e.b, e.c
    m = np.sqrt(
        b**2 * (c**2 * np.cos(lon) ** 2 + a**2 * np.sin(lon) ** 2) * np.cos(lat) ** 2
        + a**2 * c**2 * np.sin(lat) ** 2
    )
    return a * b * c / m


def mco_printed(lat: float, lon: float) -> np.ndarray:
    sp, cp, sl, cl = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    return np.array([[sl * sp, -sl * cp, cl], [-cl * sp, sl * cp, sl], [cp, sp, 0.0]])


def compute() -> Errata:
    e = Earth()
    rho = float(e.surface_radius(radial(LAT0, LON0)))
    lons = np.radians(np.linspace(0.0, 180.0, 361))
    north_p = [g_printed(e, LAT0, lon, rho)[0] for lon in lons]
    north_c = [g_corrected(e, LAT0, lon, rho)[0] for lon in lons]
    mp = mco_printed(LAT0, LON0)
    mc = launch_axes(LAT0, LON0, 0.0)
    return Errata(
        kg_printed=3.9873e25,
        kg_corrected=F_GRAV * e.M,
        g_printed=g_printed(e, LAT0, LON0, rho),
        g_corrected=g_corrected(e, LAT0, LON0, rho),
        swing_printed=float(np.ptp(north_p)),
        swing_corrected=float(np.ptp(north_c)),
        rho_printed=float(rho_printed(e, LAT0, LON0)),
        rho_corrected=rho,
        mco_orth_err_printed=float(np.abs(mp.T @ mp - np.eye(3)).max()),
        mco_det_printed=float(np.linalg.det(mp)),
        mco_orth_err_corrected=float(np.abs(mc.T @ mc - np.eye(3)).max()),
    )


def main() -> None:
    r = compute()
    v = lambda x: ", ".join(f"{c:.6g}" for c in x)  # noqa: E731
    print("| erratum | printed | corrected |\n|---|---|---|")
    print(f"| 5, K_g = f M | {r.kg_printed:.5g} m^3/s^2 | {r.kg_corrected:.5g} m^3/s^2 |")
    print(f"| 6, g at the launch point (N, up, E) | {v(r.g_printed)} | {v(r.g_corrected)} m/s^2 |")
    print(
        f"| 6, swing of g_N over longitude | {r.swing_printed:.3g} m/s^2 | "
        f"{r.swing_corrected:.3g} m/s^2 |"
    )
    print(
        f"| 7, ellipsoid radius at the launch point | {r.rho_printed:.3f} m | "
        f"{r.rho_corrected:.3f} m |"
    )
    print(
        f"| 8, M_CO: max abs(M^T M - I), det | {r.mco_orth_err_printed:.3g}, "
        f"{r.mco_det_printed:.3g} | {r.mco_orth_err_corrected:.1g}, 1 |"
    )


if __name__ == "__main__":
    main()
