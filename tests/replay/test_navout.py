"""Standard outputs against independent implementations: pymap3d for WGS-84 geodetic
coordinates and NED vectors, scipy's rotations and closed forms for the Euler angles."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pymap3d
import pytest
from scipy.spatial.transform import Rotation

from sim.earth import Earth, launch_axes, launch_origin
from sim.navout import (
    BODY_TO_FRD,
    STD_COLUMNS,
    WGS84_AXES,
    geodetic,
    nav_text,
    read_columns,
    standard,
    std_csv,
)
from sim.truth import M_launch2body

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]
RNG = np.random.default_rng(16)


def _points(n: int) -> np.ndarray:
    lat = RNG.uniform(-89.9, 89.9, n)
    lon = RNG.uniform(-180, 180, n)
    h = RNG.uniform(-5e3, 2e6, n)
    x, y, z = pymap3d.geodetic2ecef(lat, lon, h)
    return np.column_stack([x, y, z])


def test_wgs84_geodetic_matches_pymap3d() -> None:
    """Near the surface against pymap3d's inverse; up to 2000 km against the forward formula
    (pymap3d's own inverse drifts to 7e-7 deg at 2000 km)."""
    lat_g, lon_g, h_g = RNG.uniform(-89.9, 89.9, 2000), RNG.uniform(-180, 180, 2000), \
        RNG.uniform(-5e3, 2e6, 2000)
    P = np.column_stack(pymap3d.geodetic2ecef(lat_g, lon_g, h_g))
    lat, lon, h = geodetic(P, WGS84_AXES)
    assert np.abs(np.degrees(lat) - lat_g).max() < 1e-11
    assert np.abs((np.degrees(lon) - lon_g + 180) % 360 - 180).max() < 1e-11
    assert np.abs(h - h_g).max() < 1e-6
    near = h_g < 1e5
    lat_r, lon_r, h_r = pymap3d.ecef2geodetic(P[near, 0], P[near, 1], P[near, 2])
    assert np.abs(np.degrees(lat[near]) - lat_r).max() < 1e-9
    assert np.abs((np.degrees(lon[near]) - lon_r + 180) % 360 - 180).max() < 1e-10
    assert np.abs(h[near] - h_r).max() < 1e-6


def test_biaxial_krasovsky_size_matches_pymap3d() -> None:
    """The same solver with a = b (an oblate ellipsoid of the triaxial one's size)."""
    e = Earth()
    ell = pymap3d.Ellipsoid(e.a, e.c, name="test")
    x, y, z = pymap3d.geodetic2ecef(RNG.uniform(-80, 80, 500), RNG.uniform(-180, 180, 500),
                                    RNG.uniform(0, 1e5, 500), ell=ell)
    P = np.column_stack([x, y, z])
    lat, _, h = geodetic(P, (e.a, e.a, e.c))
    lat_r, _, h_r = pymap3d.ecef2geodetic(x, y, z, ell=ell)
    assert np.abs(np.degrees(lat) - lat_r).max() < 1e-10
    assert np.abs(h - h_r).max() < 1e-6


def test_triaxial_foot_point_on_surface_along_normal() -> None:
    """Over the triaxial ellipsoid: P - h n_unit is on the surface and n is its normal there."""
    e = Earth()
    axes = np.array([e.a, e.b, e.c])
    P = _points(1000)
    lat, lon, h = geodetic(P, (e.a, e.b, e.c))
    n = np.column_stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)])
    foot = P - h[:, None] * n
    assert np.abs(np.sum((foot / axes) ** 2, axis=1) - 1.0).max() < 1e-14
    normal = foot / axes**2
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    assert np.abs(np.cross(normal, n)).max() < 1e-13


def _solution(n: int = 50) -> dict[str, np.ndarray]:
    return {"t": np.arange(n) * 0.1, "pitch": RNG.uniform(-1.4, 1.4, n),
            "yaw": RNG.uniform(-1.4, 1.4, n), "roll": RNG.uniform(-3, 3, n),
            "vx": RNG.normal(0, 100, n), "vy": RNG.normal(0, 100, n), "vz": RNG.normal(0, 100, n),
            "x": RNG.normal(0, 1e5, n), "y": RNG.normal(0, 1e4, n), "z": RNG.normal(0, 1e5, n)}


@pytest.mark.parametrize("lat0, lon0, az0", [(50.0, 36.25, 0.0), (-33.0, 151.0, 73.0),
                                             (0.0, 0.0, -120.0)])
def test_position_and_ned_velocity_against_pymap3d(lat0: float, lon0: float, az0: float) -> None:
    sol = _solution()
    std = standard(sol, lat0, lon0, 100.0, az0)
    m_co = launch_axes(*np.radians([lat0, lon0, az0]))
    P = launch_origin(Earth(), *np.radians([lat0, lon0]), 100.0) + np.column_stack(
        [sol["x"], sol["y"], sol["z"]]) @ m_co.T
    lat_r, lon_r, h_r = pymap3d.ecef2geodetic(P[:, 0], P[:, 1], P[:, 2])
    assert np.abs(std["lat_wgs84_deg"] - lat_r).max() < 1e-10
    assert np.abs(std["h_wgs84_m"] - h_r).max() < 1e-6
    v_e = np.column_stack([sol["vx"], sol["vy"], sol["vz"]]) @ m_co.T
    n_r, e_r, d_r = pymap3d.ecef2nedv(v_e[:, 0], v_e[:, 1], v_e[:, 2], lat_r, lon_r)
    v_ref = np.column_stack([n_r, e_r, d_r])
    v_std = np.column_stack([std["vn_mps"], std["ve_mps"], std["vd_mps"]])
    assert np.abs(v_std - v_ref).max() < 1e-9
    # speed is frame-independent
    assert np.allclose(np.linalg.norm(v_std, axis=1), np.linalg.norm(v_e, axis=1), rtol=1e-13)


@pytest.mark.parametrize("az", [0.0, 30.0, -135.0])
def test_euler_closed_forms_at_the_equator(az: float) -> None:
    """At latitude 0, longitude 0 the launch vertical is the geodetic one (both ellipsoids), so
    heading = azimuth - psi, pitch = theta, roll = gamma for one angle at a time."""
    a = np.radians(np.array([-70.0, -20.0, 0.0, 15.0, 60.0]))
    z = np.zeros_like(a)
    base = {"t": np.arange(a.size) * 1.0, "vx": z, "vy": z, "vz": z, "x": z, "y": z, "z": z}
    wrap = lambda d: (d + 180.0) % 360.0 - 180.0  # noqa: E731
    s = standard({**base, "pitch": z, "yaw": a, "roll": z}, 0.0, 0.0, 0.0, az)
    assert np.abs(wrap(s["yaw_deg"] - (az - np.degrees(a)))).max() < 1e-9
    assert np.abs(s["pitch_deg"]).max() < 1e-9 and np.abs(s["roll_deg"]).max() < 1e-9
    s = standard({**base, "pitch": a, "yaw": z, "roll": z}, 0.0, 0.0, 0.0, az)
    assert np.abs(s["pitch_deg"] - np.degrees(a)).max() < 1e-9
    assert np.abs(wrap(s["yaw_deg"] - az)).max() < 1e-9
    s = standard({**base, "pitch": z, "yaw": z, "roll": a}, 0.0, 0.0, 0.0, az)
    assert np.abs(s["roll_deg"] - np.degrees(a)).max() < 1e-9


def test_euler_round_trip_through_scipy_and_pymap3d() -> None:
    """Aerospace Z-Y-X angles against the local NED (scipy) -> the launch-frame attitude (NED
    axes from pymap3d, body axes swapped by hand) -> the converter gives the angles back."""
    lat0, lon0, az0 = 47.0, -122.0, 25.0
    n = 200
    yaw, pitch, roll = RNG.uniform(-179, 179, n), RNG.uniform(-85, 85, n), RNG.uniform(-179, 179, n)
    c_bn = Rotation.from_euler("ZYX", np.column_stack([yaw, pitch, roll]), degrees=True).as_matrix()
    m_co = launch_axes(*np.radians([lat0, lon0, az0]))
    P = launch_origin(Earth(), *np.radians([lat0, lon0]), 0.0)
    lat_g, lon_g, _ = pymap3d.ecef2geodetic(*P)
    c_en = np.vstack(pymap3d.ecef2nedv(*np.eye(3), lat_g, lon_g))  # column i: NED of e_i
    # v_frd = C_n^b v_ned, v_ned = C_en v_ecef, v_ecef = M_CO v_launch, v_body = T^T v_frd
    M = np.einsum("ij,njk,kl,lm->nim", BODY_TO_FRD.T, np.transpose(c_bn, (0, 2, 1)), c_en, m_co)
    theta = np.arctan2(M[:, 0, 1], M[:, 0, 0])
    psi = -np.arcsin(M[:, 0, 2])
    gamma = np.arctan2(M[:, 1, 2], M[:, 2, 2])
    assert np.abs(M_launch2body(theta, psi, gamma) - M).max() < 1e-12  # the extraction itself
    z = np.zeros(n)
    std = standard({"t": z, "pitch": theta, "yaw": psi, "roll": gamma, "vx": z, "vy": z,
                    "vz": z, "x": z, "y": z, "z": z}, lat0, lon0, 0.0, az0)
    wrap = lambda d: (d + 180.0) % 360.0 - 180.0  # noqa: E731
    assert np.abs(wrap(std["yaw_deg"] - yaw)).max() < 1e-8
    assert np.abs(std["pitch_deg"] - pitch).max() < 1e-8
    assert np.abs(wrap(std["roll_deg"] - roll)).max() < 1e-8


def test_csv_and_nav_files_round_trip(tmp_path) -> None:
    std = standard(_solution(30))
    back = read_columns(std_csv(std))
    assert list(back) == list(STD_COLUMNS)
    for c in STD_COLUMNS:
        assert np.allclose(back[c], std[c], rtol=0, atol=1e-6), c
    nav = np.loadtxt(nav_text(std).splitlines())
    assert nav.shape == (30, 11) and np.all(nav[:, 0] == 0)
    order = ["t", "lat_wgs84_deg", "lon_wgs84_deg", "h_wgs84_m", "vn_mps", "ve_mps", "vd_mps",
             "roll_deg", "pitch_deg", "yaw_deg"]
    for i, c in enumerate(order, start=1):
        assert np.allclose(nav[:, i], std[c], rtol=0, atol=1e-5), c


def test_cli_on_a_truth_file_and_refusals(tmp_path) -> None:
    from sim.csvio import truth_csv
    from sim.scenarios import SCENARIOS

    sc = SCENARIOS["maneuver"]
    t = np.arange(11) * 0.1
    (tmp_path / "truth.csv").write_text(truth_csv(sc.make(), sc.env, t))
    run = lambda *a: subprocess.run([sys.executable, "-m", "sim.navout", *a], cwd=ROOT,  # noqa: E731
                                    capture_output=True, text=True, check=False)
    r = run(str(tmp_path / "truth.csv"), "-o", str(tmp_path / "s.csv"), "--nav",
            str(tmp_path / "s.nav"))
    assert r.returncode == 0, r.stderr
    assert read_columns((tmp_path / "s.csv").read_text())["t"].size == 11
    (tmp_path / "bad.csv").write_text("t,pitch,yaw\n0,0,0\n")
    r = run(str(tmp_path / "bad.csv"))
    assert r.returncode == 2 and "missing column(s) roll, vx" in r.stderr
    r = run(str(tmp_path / "truth.csv"), "--lat", "95")
    assert r.returncode == 2 and "--lat 95" in r.stderr
