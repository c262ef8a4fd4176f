"""The C Earth model against outside peers: pymap3d for the biaxial ellipsoid, the independent
Python model of sim/earth.py for the triaxial one; and the printed errata 5-9 quantified."""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from pymap3d.latitude import geodetic2geocentric
from pymap3d.rcurve import geocentric_radius

from sim.earth import Earth, launch_axes, launch_origin
from tools.earth_errata import compute

LIB = Path(__file__).resolve().parents[2] / "build" / "host" / "libsins_f64.so"
Vec3 = ctypes.c_double * 3


class EarthParam(ctypes.Structure):
    """sins_earth_param_t of the double build."""

    _fields_ = [
        (n, ctypes.c_double)
        for n in ("a_m", "b_m", "c_m", "GM_m3ps2", "dBA_m2", "dCA_m2", "omega_ie_radps")
    ]


class M3(ctypes.Structure):
    _fields_ = [("m", (ctypes.c_double * 3) * 3)]


@pytest.fixture(scope="module")
def lib() -> ctypes.CDLL:
    if not LIB.exists():
        pytest.fail(f"{LIB} is missing: run `make {LIB.relative_to(LIB.parents[2])}`")
    return ctypes.CDLL(str(LIB))


def _param(e: Earth) -> EarthParam:
    return EarthParam(
        e.a, e.b, e.c, 6.6742e-11 * e.M, (e.B - e.A) / e.M, (e.C - e.A) / e.M, e.omega
    )


def _geocentric(lib: ctypes.CDLL, p: EarthParam, P: np.ndarray) -> tuple[float, float, float]:
    lat, lon, h = ctypes.c_double(), ctypes.c_double(), ctypes.c_double()
    lib.sins_earth_geocentric(
        ctypes.byref(p), Vec3(*P), ctypes.byref(lat), ctypes.byref(lon), ctypes.byref(h)
    )
    return lat.value, lon.value, h.value


def test_default_constants_match(lib: ctypes.CDLL) -> None:
    c = EarthParam()
    lib.sins_earth_default(ctypes.byref(c))
    ref = _param(Earth())
    for name, _ in EarthParam._fields_:
        assert getattr(c, name) == pytest.approx(getattr(ref, name), rel=1e-15)


def test_biaxial_case_agrees_with_pymap3d(lib: ctypes.CDLL) -> None:
    """a = b, A = B: geocentric latitude, longitude and radius of surface points against pymap3d
    (WGS-84-sized ellipsoid) at 1e-9 relative."""
    a, c = 6378137.0, 6356752.314245
    ell = pymap3d.Ellipsoid(a, c)
    p = _param(Earth(a=a, b=a, c=c, B=Earth().A))
    rng = np.random.default_rng(1)
    for lat_gd, lon in zip(rng.uniform(-89.9, 89.9, 200), rng.uniform(-180, 180, 200), strict=True):
        P = np.array(pymap3d.geodetic2ecef(lat_gd, lon, 0.0, ell))
        lat_c, lon_c, h = _geocentric(lib, p, P)
        # pymap3d, independent: 23x measured 4.4e-16 (relative) on f064c97
        assert lat_c == pytest.approx(np.radians(geodetic2geocentric(lat_gd, 0.0, ell)), rel=1e-14)
        assert lon_c == pytest.approx(np.radians(lon), rel=1e-14)
        rho = np.linalg.norm(P) - h  # the C ellipsoid radius along P
        assert rho == pytest.approx(geocentric_radius(lat_gd, ell), rel=1e-14)
        assert abs(h) < 2e-8  # 11x measured 1.9e-9 m on f064c97


def test_triaxial_model_agrees_with_independent_python(lib: ctypes.CDLL) -> None:
    e = Earth()
    p = _param(e)
    rng = np.random.default_rng(2)
    for _ in range(200):
        lat, lon, az = (
            rng.uniform(-np.pi / 2, np.pi / 2),
            rng.uniform(-np.pi, np.pi),
            rng.uniform(0, 7),
        )
        P = rng.uniform(6.3e6, 7e6) * np.array(
            [np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)]
        )
        g = Vec3()
        lib.sins_earth_gravity(ctypes.byref(p), Vec3(*P), g)
        # two implementations of one formula: 16x measured (1.3e-14 m/s^2) on f064c97
        assert np.allclose(np.array(g), e.gravity(P), rtol=2e-14, atol=1e-14)
        m = M3()
        lib.sins_earth_launch_axes(
            ctypes.c_double(lat), ctypes.c_double(lon), ctypes.c_double(az), ctypes.byref(m)
        )
        # a unit matrix from sines and cosines: a few ulps; launch origin: measured exact
        assert np.allclose(np.array(m.m), launch_axes(lat, lon, az), atol=1e-14)
        origin = Vec3()
        lib.sins_earth_launch_origin(
            ctypes.byref(p),
            ctypes.c_double(lat),
            ctypes.c_double(lon),
            ctypes.c_double(250.0),
            origin,
        )
        assert np.allclose(
            np.array(origin), launch_origin(e, lat, lon, 250.0), rtol=1e-14, atol=1e-6
        )
        lat_c, lon_c, h = _geocentric(lib, p, P)
        lat_p, lon_p, h_p = e.geocentric(P)
        # 98x and 54x measured (1e-14 rad, 1.9e-9 m) on f064c97
        assert (lat_c, lon_c) == pytest.approx((lat_p, lon_p), abs=1e-12)
        assert h == pytest.approx(h_p, abs=1e-7)


def test_printed_errata_quantified() -> None:
    r = compute()
    assert r.kg_printed / r.kg_corrected == pytest.approx(1e11, rel=1e-6)  # erratum 5; 7x measured
    assert r.swing_printed == pytest.approx(1.6e-2, rel=0.1)  # erratum 6: printed to 2 digits
    assert 5e-5 < r.swing_corrected < 2e-4  # measured 1.2e-4: the corrected order of size
    assert abs(r.g_printed[1] - r.g_corrected[1]) > 1e-2  # J2 radial term with the wrong sign
    assert abs(r.rho_printed - r.rho_corrected) > 1e3  # erratum 7
    assert r.mco_orth_err_printed > 0.1 and r.mco_det_printed < 0  # erratum 8
    assert r.mco_orth_err_corrected < 1e-15  # 4.5x measured 2.2e-16


def test_replay_lat_lon_h_track_the_vehicle(replay_bins: dict[str, Path]) -> None:
    """A vehicle coasting at constant velocity (flat gravity balanced by the accelerometers): the
    lat, lon, h columns are the geocentric coordinates of P_L + M_CO R, by the Python model."""
    import subprocess

    from sim.csvio import ANGLE_HEADER, read_solution

    phi = 0.0
    for _ in range(100):  # accelerometer 2 level at 1 g
        phi = -30e-3 * 12e-3 * 9.80665 * np.cos(phi) / 15.6e-3
    rows = [ANGLE_HEADER] + [f"{k * 0.01:.2f},0,0,0,{float(phi)!r},0,0" for k in range(1001)]
    lat0, lon0, alt0, az0 = -33.9, 151.2, 500.0, 30.0
    res = subprocess.run(
        [
            str(replay_bins["double"]),
            "--model",
            "static",
            "--gravity",
            "flat",
            "--earth-rotation",
            "off",
            "--lat",
            str(lat0),
            "--lon",
            str(lon0),
            "--alt",
            str(alt0),
            "--azimuth",
            str(az0),
            "--vel",
            "300,150,-20",
        ],
        input="\n".join(rows) + "\n",
        text=True,
        capture_output=True,
        check=True,
    )
    sol = read_solution(res.stdout)
    e = Earth()
    m_co = launch_axes(np.radians(lat0), np.radians(lon0), np.radians(az0))
    P = (
        launch_origin(e, np.radians(lat0), np.radians(lon0), alt0)
        + np.column_stack([sol["x"], sol["y"], sol["z"]]) @ m_co.T
    )
    lat, lon, h = e.geocentric(P)
    # 10 s at 300 m/s: measured exact on f064c97; 1e-11 m: a few ulps of 3000 m
    assert sol["x"][-1] == pytest.approx(3000.0, abs=1e-11)
    # 20x, 2x and 20x measured (5e-13 rad, 5e-12 rad, 5e-5 m) on f064c97
    assert np.abs(sol["lat"] - lat).max() < 1e-11
    assert np.abs(sol["lon"] - lon).max() < 1e-11
    assert np.abs(sol["h"] - h).max() < 1e-3
    # 150 m/s up (YC) for 10 s; the ellipsoid radius grows ~9 m over the 3 km towards the equator
    assert 1480.0 < h[-1] - alt0 < 1500.0
