"""Standard outputs: a replay solution (launch frame, radians) as geodetic coordinates, NED
velocity and aerospace roll/pitch/heading, in CSV and in the i2Nav/KF-GINS `.nav` text format.

    python -m sim.navout solution.csv -o solution_std.csv [--nav solution.nav]
           [--lat DEG --lon DEG --alt M --azimuth DEG]   # the launch point given to sins_replay

Columns of the CSV (header line, one row per solution row):
  t                                 s, as in the solution
  lat_wgs84_deg, lon_wgs84_deg, h_wgs84_m
                                    geodetic latitude and longitude over the WGS-84 ellipsoid,
                                    ellipsoidal height (the same Earth-centred point, no datum
                                    shift)
  lat_tri_deg, lon_tri_deg, h_tri_m geodetic (along the surface normal) over the triaxial
                                    Krasovsky ellipsoid of docs/conventions.md; sins_replay's own
                                    lat/lon/h are geocentric (along the radial) over that ellipsoid
  vn_mps, ve_mps, vd_mps            velocity relative to the Earth (the launch frame) in the local
                                    north-east-down frame of the WGS-84 geodetic position
  roll_deg, pitch_deg, yaw_deg      aerospace Z-Y-X Euler angles of the body (x forward, y right,
                                    z down) against that NED frame; yaw is the heading from north
                                    towards east, in (-180, 180]
  status                            the solution's status word, when it has one

The `.nav` file is whitespace-separated: week (0), time (s), latitude, longitude (deg, WGS-84),
height (m), vn, ve, vd (m/s), roll, pitch, yaw (deg): the layout of KF-GINS's NavResult.nav.

Frames (docs/conventions.md): the launch point (lat, lon geocentric, alt along the radial over the
triaxial ellipsoid, azimuth of XC from north) gives M_CO; P_ecef = P_launch + M_CO R, the body's
x forward, y up, z starboard becomes x forward, y starboard, z down. With Earth rotation off the
launch frame is inertial; the conversion then treats it as Earth-fixed (the paper's assumption).
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

import numpy as np

from . import __version__
from .earth import Earth, launch_axes, launch_origin
from .truth import M_launch2body

WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_AXES = (WGS84_A_M, WGS84_A_M, WGS84_A_M * (1.0 - WGS84_F))
# Body x forward, y up, z starboard (the project's) to x forward, y starboard, z down.
BODY_TO_FRD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
STD_COLUMNS = ("t", "lat_wgs84_deg", "lon_wgs84_deg", "h_wgs84_m", "lat_tri_deg", "lon_tri_deg",
               "h_tri_m", "vn_mps", "ve_mps", "vd_mps", "roll_deg", "pitch_deg", "yaw_deg")


def geodetic(P: np.ndarray, axes: tuple[float, float, float]) -> tuple[np.ndarray, ...]:
    """Geodetic latitude, longitude (rad) and height (m) of the points P (N, 3) over the
    ellipsoid x^2/a^2 + y^2/b^2 + z^2/c^2 = 1 (biaxial or triaxial): the foot point
    p_i = P_i a_i^2/(a_i^2 + l) with sum (p_i/a_i)^2 = 1 (Newton on l, convex and decreasing),
    latitude and longitude those of the surface normal n = p_i/a_i^2, height +-|P - p|."""
    P = np.atleast_2d(np.asarray(P, dtype=float))
    a2 = np.asarray(axes, dtype=float) ** 2
    r = np.linalg.norm(P, axis=1)
    u = P / np.where(r > 0, r, 1.0)[:, None]
    r_surf = 1.0 / np.sqrt(np.sum(u * u / a2, axis=1))
    lam = (r - r_surf) * np.sqrt(a2.min())  # l ~ h a near the surface
    for _ in range(50):  # bounded: converges in a few steps from here (monotone after one)
        q = P / (a2 + lam[:, None])
        f = np.sum(a2 * q * q, axis=1) - 1.0
        df = -2.0 * np.sum(a2 * q * q / (a2 + lam[:, None]), axis=1)
        step = f / df
        lam = np.maximum(lam - step, -a2.min() * (1.0 - 1e-12))
        if np.all(np.abs(step) <= 1e-12 * np.maximum(1.0, np.abs(lam))):
            break
    p = P * a2 / (a2 + lam[:, None])
    n = p / a2
    lat = np.arctan2(n[:, 2], np.hypot(n[:, 0], n[:, 1]))
    lon = np.arctan2(n[:, 1], n[:, 0])
    h = np.sign(lam) * np.linalg.norm(P - p, axis=1)
    return lat, lon, h


def ecef_to_ned(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    """C_en (N, 3, 3): rows north, east, down in ECEF axes at geodetic (lat, lon) in rad."""
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    z = np.zeros_like(lat)
    return np.stack([np.stack([-sl * co, -sl * so, cl], -1),
                     np.stack([-so, co, z], -1),
                     np.stack([-cl * co, -cl * so, -sl], -1)], -2)


def standard(sol: dict[str, np.ndarray], lat_deg: float = 50.0, lon_deg: float = 36.25,
             alt_m: float = 0.0, az_deg: float = 0.0, earth: Earth | None = None,
             ) -> dict[str, np.ndarray]:
    """The standard columns (STD_COLUMNS) of a launch-frame solution or truth: columns t,
    pitch, yaw, roll (rad), vx, vy, vz (m/s), x, y, z (m); launch point as for sins_replay."""
    earth = earth or Earth()
    lat0, lon0, az0 = np.radians([lat_deg, lon_deg, az_deg])
    m_co = launch_axes(lat0, lon0, az0)
    R = np.column_stack([sol["x"], sol["y"], sol["z"]])
    P = launch_origin(earth, lat0, lon0, alt_m) + R @ m_co.T
    lat, lon, h = geodetic(P, WGS84_AXES)
    lat_t, lon_t, h_t = geodetic(P, (earth.a, earth.b, earth.c))
    c_en = ecef_to_ned(lat, lon)
    v_e = np.column_stack([sol["vx"], sol["vy"], sol["vz"]]) @ m_co.T
    v_n = np.einsum("nij,nj->ni", c_en, v_e)
    # C_n^b = T M M_CO^T C_en^T; C_b^n its transpose; Z-Y-X angles from C_b^n.
    M = M_launch2body(sol["pitch"], sol["yaw"], sol["roll"])
    c_nb = np.einsum("ij,njk,kl,nml->nim", BODY_TO_FRD, M, m_co.T, c_en)
    c_bn = np.transpose(c_nb, (0, 2, 1))
    yaw = np.arctan2(c_bn[:, 1, 0], c_bn[:, 0, 0])
    pitch = np.arcsin(np.clip(-c_bn[:, 2, 0], -1.0, 1.0))
    roll = np.arctan2(c_bn[:, 2, 1], c_bn[:, 2, 2])
    out = {"t": np.asarray(sol["t"], dtype=float),
           "lat_wgs84_deg": np.degrees(lat), "lon_wgs84_deg": np.degrees(lon), "h_wgs84_m": h,
           "lat_tri_deg": np.degrees(lat_t), "lon_tri_deg": np.degrees(lon_t), "h_tri_m": h_t,
           "vn_mps": v_n[:, 0], "ve_mps": v_n[:, 1], "vd_mps": v_n[:, 2],
           "roll_deg": np.degrees(roll), "pitch_deg": np.degrees(pitch),
           "yaw_deg": np.degrees(yaw)}
    if "status" in sol:
        out["status"] = sol["status"]
    return out


def read_columns(text: str) -> dict[str, np.ndarray]:
    """A CSV with a header line, columns by name (`#` lines skipped, empty cells NaN)."""
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise ValueError("empty file: no header line")
    names = [c.strip() for c in lines[0].split(",")]
    if len(lines) == 1:
        return {n: np.zeros(0) for n in names}
    data = np.genfromtxt(io.StringIO("\n".join(lines[1:])), delimiter=",", ndmin=2)
    if data.shape[1] != len(names):
        raise ValueError(f"{data.shape[1]} columns in the rows, {len(names)} in the header")
    return {n: data[:, i] for i, n in enumerate(names)}


def std_csv(std: dict[str, np.ndarray]) -> str:
    names = list(std)
    fmt = ["%.6f"] + ["%.12f" if n.endswith("_deg") and n.startswith(("lat", "lon")) else
                      "%.17g" if n == "status" else "%.9f" for n in names[1:]]
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack([std[n] for n in names]), delimiter=",", fmt=fmt,
               header=",".join(names), comments="")
    return buf.getvalue()


def nav_text(std: dict[str, np.ndarray]) -> str:
    """KF-GINS NavResult.nav layout: week, time, lat, lon, h, vn, ve, vd, roll, pitch, yaw."""
    cols = ["lat_wgs84_deg", "lon_wgs84_deg", "h_wgs84_m", "vn_mps", "ve_mps", "vd_mps",
            "roll_deg", "pitch_deg", "yaw_deg"]
    data = np.column_stack([np.zeros_like(std["t"]), std["t"], *(std[c] for c in cols)])
    buf = io.StringIO()
    np.savetxt(buf, data, fmt=["%4d", "%14.6f", "%16.12f", "%16.12f", "%13.6f", "%13.6f",
                               "%13.6f", "%13.6f", "%13.8f", "%13.8f", "%13.8f"], delimiter=" ")
    return buf.getvalue()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="sins-navout", description=__doc__.splitlines()[0],
                                 epilog="Columns and frames: `python -m pydoc sim.navout`.")
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    ap.add_argument("solution", type=Path, help="sins_replay output (or a sim.gen truth CSV)")
    ap.add_argument("-o", "--out", type=Path, help="standard CSV (default: stdout)")
    ap.add_argument("--nav", type=Path, help="also write a KF-GINS-style .nav file")
    ap.add_argument("--lat", type=float, default=50.0, help="launch latitude, deg (50.0)")
    ap.add_argument("--lon", type=float, default=36.25, help="launch longitude, deg (36.25)")
    ap.add_argument("--alt", type=float, default=0.0, help="launch altitude, m (0)")
    ap.add_argument("--azimuth", type=float, default=0.0, help="launch azimuth, deg (0)")
    args = ap.parse_args(argv)
    if not abs(args.lat) <= 90.0:
        ap.error(f"--lat {args.lat}: outside [-90, 90]")
    try:
        sol = read_columns(args.solution.read_text())
    except (OSError, ValueError) as exc:
        print(f"sins-navout: {args.solution}: {exc}", file=sys.stderr)
        return 2
    need = ["t", "pitch", "yaw", "roll", "vx", "vy", "vz", "x", "y", "z"]
    missing = [c for c in need if c not in sol]
    if missing:
        print(f"sins-navout: {args.solution}: missing column(s) {', '.join(missing)}",
              file=sys.stderr)
        return 2
    bad = ~np.all(np.isfinite(np.column_stack([sol[c] for c in need])), axis=1)
    if bad.any():
        print(f"sins-navout: {args.solution}: {int(bad.sum())} row(s) with empty or non-finite "
              f"values (first: data row {int(np.argmax(bad)) + 1}); written as nan",
              file=sys.stderr)
    std = standard(sol, args.lat, args.lon, args.alt, args.azimuth)
    text = std_csv(std)
    if args.out:
        args.out.write_text(text)
    else:
        sys.stdout.write(text)
    if args.nav:
        args.nav.write_text(nav_text(std))
    return 0


if __name__ == "__main__":
    sys.exit(main())
