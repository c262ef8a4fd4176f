"""Alignment accuracy benchmark (issue 14, item 5; not a timed test): levelling and azimuth error
of sim.align against the window T, noise on and off, with the theoretical floor beside it.
`python -m sim.align_bench` writes build/align/report.md (docs/alignment.md explains the floor).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from .align import LEVEL_S, AlignResult, align, heading_of, invert, references, triad
from .params import Params
from .rest_scenarios import REST_CASES, RestCase, rest_case_log
from .sensors import QUANTUM_RAD
from .truth import M_launch2body

OUT = Path(__file__).resolve().parent.parent / "build" / "align" / "report.md"
WINDOWS_S = (30.0, 60.0, 120.0, 300.0)
NOISE_RAD = 1e-5


def errors_deg(case: RestCase, r: AlignResult, t_end: float) -> tuple[float, float | None]:
    """Level error (angle between estimated and true body-up) and heading error, at the window
    end, against the trajectory's truth."""
    traj = case.trajectory()
    Mt = M_launch2body(*(np.asarray(a)[0] for a in traj.euler(np.array([t_end]))))
    f_L, _ = references(case.lat_deg, case.lon_deg, case.az_deg)
    up = f_L / np.linalg.norm(f_L)
    if r.level_pitch_deg is None or r.level_roll_deg is None:
        return float("nan"), None
    lp, lr = math.radians(r.level_pitch_deg), math.radians(r.level_roll_deg)
    up_b = np.array([math.sin(lp), math.cos(lp) * math.cos(lr), -math.cos(lp) * math.sin(lr)])
    lev = math.degrees(float(np.linalg.norm(np.cross(up_b, Mt @ up))))
    if r.M_end is None:
        return lev, None
    dh = (r.heading_deg - math.degrees(heading_of(Mt, up)) + 180.0) % 360.0 - 180.0
    return lev, dh


def floor(case: RestCase, T: float, noise_rad: float, rate_hz: float = 1000.0,
          p: Params | None = None) -> tuple[float, float, float]:
    """(level_still_deg, level_sway_deg, azimuth_deg) 1-sigma floors, docs/alignment.md:
    still body: level = (ky/mL) sigma / (g sqrt N) over the whole window; swaying body: the
    accelerometers over the last LEVEL_S plus the gyros' angle random walk (C/H) sigma
    sqrt(dt LEVEL_S / 3) that following the sway brings in; azimuth = (C/H) sigma / sqrt(N) /
    omega_h. With pure quantisation (no dither) the mean keeps a bias up to q/2 per instrument
    and none of it falls with T."""
    p = p or Params()
    f_L, w_L = references(case.lat_deg, case.lon_deg, case.az_deg)
    g = float(np.linalg.norm(f_L))
    up = f_L / g
    w_h = float(np.linalg.norm(w_L - (w_L @ up) * up))
    n = T * rate_hz + 1
    kw, kf = float(np.mean(p.C / p.H)), float(np.mean(p.ky / (p.m * p.L)))
    if noise_rad == 0.0:
        q2 = QUANTUM_RAD / 2
        return (math.degrees(kf * q2 / g), math.degrees(kf * q2 / g),
                math.degrees(kw * q2 / w_h))
    n_l = LEVEL_S * rate_hz
    lev_sway = math.hypot(kf * noise_rad / (g * math.sqrt(n_l)),
                          kw * noise_rad * math.sqrt(LEVEL_S / (3 * rate_hz)))
    return (math.degrees(kf * noise_rad / (g * math.sqrt(n))), math.degrees(lev_sway),
            math.degrees(kw * noise_rad / math.sqrt(n) / w_h))


def plain_average_error_deg(case: RestCase, log: object, T: float) -> float:
    """Heading error of the naive estimator (TRIAD of the plain means of W and omega in body
    axes, no sway following): the sway's net turn over the window biases the rate mean."""
    from .sensors import AngleLog
    assert isinstance(log, AngleLog)
    n = round(T * float(1.0 / (log.t[1] - log.t[0]))) + 1
    w, W = invert(AngleLog(t=log.t[:n], beta=log.beta[:n], phi=log.phi[:n]))
    f_L, w_L = references(case.lat_deg, case.lon_deg, case.az_deg)
    up = f_L / np.linalg.norm(f_L)
    M = triad(W.mean(axis=0), w.mean(axis=0), f_L, w_L)
    traj = case.trajectory()
    Mt = M_launch2body(*(np.asarray(a)[0] for a in traj.euler(np.array([float(log.t[n - 1])]))))
    return (math.degrees(heading_of(M, up) - heading_of(Mt, up)) + 180.0) % 360.0 - 180.0


def run(cases: list[str], windows: tuple[float, ...], seeds: int) -> str:
    rows = ["| case | noise (rad) | T (s) | status | level err (deg) | level sigma (deg) | "
            "level floor still / sway (deg) | azimuth err (deg) | azimuth sigma (deg) | "
            "azimuth floor (deg) |", "|" + "---|" * 10]
    for name in cases:
        case = REST_CASES[name]
        for noise in (0.0, NOISE_RAD):
            for seed in range(1, (seeds if noise else 1) + 1):
                log = rest_case_log(case, max(windows), noise_rad=noise, seed=seed)
                for T in windows:
                    r = align(log, case.lat_deg, case.lon_deg, case.az_deg, window_s=T)
                    fa, fg, fz = floor(case, T, noise)
                    kind = "(still)" if r.diagnostics.get("still") else "(sway)"
                    if r.status == "refused":
                        rows.append(f"| {name} | {noise:g} | {T:g} | refused ({r.reason}) |"
                                    + " |" * 6)
                        continue
                    lev, dh = errors_deg(case, r, r.window_s)
                    az = "-" if dh is None else f"{dh:+.3f}"
                    sz = f"{r.sigma_azimuth_deg:.3f}"
                    rows.append(f"| {name} | {noise:g} | {T:g} | {r.status} | {lev:.2e} | "
                                f"{r.sigma_level_deg:.2e} | {fa:.1e} / {fg:.1e} {kind} | "
                                f"{az} | {sz} | {fz:.3f} |")
    sway = [n for n in cases if REST_CASES[n].sway]
    if sway:
        rows += ["", "Without following the sway (plain means of W and omega in body axes):", "",
                 "| case | noise (rad) | T (s) | plain-average heading err (deg) | followed "
                 "(deg) |", "|---|---|---|---|---|"]
        for name in sway:
            case = REST_CASES[name]
            for noise in (0.0, NOISE_RAD):
                log = rest_case_log(case, max(windows), noise_rad=noise)
                for T in windows:
                    r = align(log, case.lat_deg, case.lon_deg, case.az_deg, window_s=T)
                    _, dh = errors_deg(case, r, r.window_s)
                    followed = "-" if dh is None else f"{dh:+.3f}"
                    rows.append(f"| {name} | {noise:g} | {T:g} | "
                                f"{plain_average_error_deg(case, log, T):+.3f} | {followed} |")
    return "\n".join(rows) + "\n"


def main(argv: list[str] | None = None) -> int:
    from . import __version__
    ap = argparse.ArgumentParser(prog="sins-align-bench", description=__doc__.splitlines()[0])
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    ap.add_argument("--cases", default="rest-kharkiv,rest-equator,rest-north,rest-sway",
                    help="comma-separated rest cases (sim.rest_scenarios.REST_CASES)")
    ap.add_argument("--windows", default=",".join(f"{w:g}" for w in WINDOWS_S),
                    help="windows T, s")
    ap.add_argument("--seeds", type=int, default=1, help="noise seeds per case")
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args(argv)
    windows = tuple(float(w) for w in a.windows.split(","))
    table = run(a.cases.split(","), windows, a.seeds)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text("# Alignment benchmark (python -m sim.align_bench)\n\n"
                     f"Noise on: white {NOISE_RAD:g} rad 1-sigma on every angle, 1 kHz; all "
                     "angles quantised to 2^-18 rad. Errors at the window end against truth.\n\n"
                     + table)
    print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
