"""Plot a solution (and its errors against a truth): trajectory, attitude, velocity, errors.

    python -m sim.plot solution.csv [truth.csv] [-o solution.png]

Both files are launch-frame CSVs (sins_replay output; sim.gen or sim.motion truth: columns t,
pitch, yaw, roll, vx..vz, x..z) or both standard outputs of sim.navout (lat/lon in degrees, NED
velocity, roll/pitch/yaw). The truth is interpolated to the solution's times. Errors: position
and velocity (norm of the difference), attitude (the rotation angle between the two attitudes;
for standard outputs the largest wrapped angle difference). PNG through matplotlib's Agg backend.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from . import __version__
from .navout import read_columns
from .truth import M_launch2body

LAUNCH = ("t", "pitch", "yaw", "roll", "vx", "vy", "vz", "x", "y", "z")
STANDARD = ("t", "lat_wgs84_deg", "lon_wgs84_deg", "h_wgs84_m", "vn_mps", "ve_mps", "vd_mps",
            "roll_deg", "pitch_deg", "yaw_deg")
EARTH_RADIUS_M = 6371000.0  # only to show a standard output's track in metres


def kind(cols: dict[str, np.ndarray]) -> str:
    """'launch' or 'standard', by the columns present; ValueError if neither."""
    if all(c in cols for c in LAUNCH):
        return "launch"
    if all(c in cols for c in STANDARD):
        return "standard"
    raise ValueError("neither a launch-frame solution (t, pitch, yaw, roll, vx.., x..) nor a "
                     "standard output (t, lat_wgs84_deg, ..., yaw_deg)")


def _series(c: dict[str, np.ndarray], k: str) -> dict[str, np.ndarray]:
    """Common series: track (north, east, up in m), attitude (deg), velocity (m/s)."""
    if k == "launch":
        # Heading, pitch, roll against the launch axes (M = Rx(roll) Rz(pitch) Ry(-heading)):
        # continuous where the yaw of docs/conventions.md locks (heading +-90 deg).
        M = M_launch2body(c["pitch"], c["yaw"], c["roll"])
        hpr = np.column_stack([np.arctan2(M[:, 0, 2], M[:, 0, 0]),
                               np.arcsin(np.clip(M[:, 0, 1], -1.0, 1.0)),
                               np.arctan2(-M[:, 2, 1], M[:, 1, 1])])
        return {"pos": np.column_stack([c["x"], c["z"], c["y"]]), "att": np.degrees(hpr),
                "vel": np.column_stack([c["vx"], c["vy"], c["vz"]])}
    lat, lon = np.radians(c["lat_wgs84_deg"]), np.radians(c["lon_wgs84_deg"])
    north = (lat - lat[0]) * EARTH_RADIUS_M
    east = (lon - lon[0]) * EARTH_RADIUS_M * np.cos(lat[0])
    return {"pos": np.column_stack([north, east, c["h_wgs84_m"]]),
            "att": np.column_stack([c["roll_deg"], c["pitch_deg"], c["yaw_deg"]]),
            "vel": np.column_stack([c["vn_mps"], c["ve_mps"], c["vd_mps"]])}


def errors(sol: dict[str, np.ndarray], truth: dict[str, np.ndarray], k: str,
           ) -> dict[str, np.ndarray]:
    """Position (m), velocity (m/s) and attitude (deg) errors at the solution's times."""
    t = sol["t"]
    tr = {n: np.interp(t, truth["t"], v) for n, v in truth.items()}
    s, r = _series(sol, k), _series(tr, k)
    if k == "launch":
        d = np.einsum("nij,nkj->nik", M_launch2body(sol["pitch"], sol["yaw"], sol["roll"]),
                      M_launch2body(tr["pitch"], tr["yaw"], tr["roll"]))
        skew = np.stack([d[:, 2, 1] - d[:, 1, 2], d[:, 0, 2] - d[:, 2, 0],
                         d[:, 1, 0] - d[:, 0, 1]], 1)
        att = np.degrees(np.arctan2(0.5 * np.linalg.norm(skew, axis=1),
                                    (np.trace(d, axis1=1, axis2=2) - 1.0) / 2.0))
    else:
        att = np.abs((s["att"] - r["att"] + 180.0) % 360.0 - 180.0).max(axis=1)
    return {"pos": np.linalg.norm(s["pos"] - r["pos"], axis=1),
            "vel": np.linalg.norm(s["vel"] - r["vel"], axis=1), "att": att}


def plot(sol: dict[str, np.ndarray], truth: dict[str, np.ndarray] | None, out: Path) -> None:
    k = kind(sol)
    if truth is not None and kind(truth) != k:
        raise ValueError("the solution and the truth are not the same kind of file")
    s, t = _series(sol, k), sol["t"]
    att_names = (("heading (launch)", "pitch (launch)", "roll (launch)") if k == "launch"
                 else ("roll", "pitch", "yaw"))
    vel_names = ("vx", "vy (up)", "vz") if k == "launch" else ("vn", "ve", "vd")
    fig, ax = plt.subplots(2, 2, figsize=(12, 8))
    ax[0, 0].plot(s["pos"][:, 1], s["pos"][:, 0], label="solution")
    if truth is not None:
        r = _series(truth, k)
        ax[0, 0].plot(r["pos"][:, 1], r["pos"][:, 0], "--", label="truth")
    ax[0, 0].set(xlabel="east (ZC), m", ylabel="north (XC), m", title="track")
    ax[0, 0].axis("equal")
    ax[0, 0].legend()
    for i, n in enumerate(att_names):
        ax[0, 1].plot(t, s["att"][:, i], label=n)
    ax[0, 1].set(xlabel="t, s", ylabel="deg", title="attitude")
    ax[0, 1].legend()
    for i, n in enumerate(vel_names):
        ax[1, 0].plot(t, s["vel"][:, i], label=n)
    ax[1, 0].set(xlabel="t, s", ylabel="m/s", title="velocity")
    ax[1, 0].legend()
    if truth is not None:
        e = errors(sol, truth, k)
        for key, label in (("pos", "position, m"), ("vel", "velocity, m/s"),
                           ("att", "attitude, deg")):
            ax[1, 1].semilogy(t, np.maximum(e[key], 1e-12), label=label)
        ax[1, 1].set(xlabel="t, s", title="errors against truth")
        ax[1, 1].legend()
    else:
        ax[1, 1].plot(t, s["pos"][:, 2])
        ax[1, 1].set(xlabel="t, s", ylabel="m", title="height (launch YC or WGS-84)")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="sins-plot", description=__doc__.splitlines()[0])
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    ap.add_argument("solution", type=Path)
    ap.add_argument("truth", type=Path, nargs="?")
    ap.add_argument("-o", "--out", type=Path, help="PNG (default: the solution's name .png)")
    args = ap.parse_args(argv)
    out = args.out or args.solution.with_suffix(".png")
    try:
        sol = read_columns(args.solution.read_text())
        truth = read_columns(args.truth.read_text()) if args.truth else None
        plot(sol, truth, out)
    except (OSError, ValueError) as exc:
        print(f"sins-plot: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
