"""sins_replay --align (issue 14, docs/alignment.md): the C alignment in the three replay tools
against the closed form (levelling on exact angles), the truth (noisy azimuth within the
reported sigma), the quantum (`uncertain`), motion (refused, exit 2), and the Python reference
sim/align.py on the same samples."""

from __future__ import annotations

import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from sim.align import align, heading_of, references
from sim.csvio import angles_csv, read_solution
from sim.params import Params
from sim.rest import rest_body_inputs
from sim.rest_scenarios import REST_CASES, RestCase, RestPose, exact_angles, rest_case_log
from sim.sensors import AngleLog, simulate
from sim.truth import M_launch2body

ALIGNING = 1024
BUILDS = ["double", "float", "fixed"]


def _run(binary: Path, log: AngleLog, case: RestCase, window_s: float,
         *extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(binary), "--lat", repr(case.lat_deg), "--lon", repr(case.lon_deg), "--azimuth",
         repr(case.az_deg), "--align", repr(window_s), "--full-precision", *extra],
        input=angles_csv(log), text=True, capture_output=True, check=False)


def _line(res: subprocess.CompletedProcess[str]) -> str:
    lines = [x for x in res.stderr.splitlines() if x.startswith("align:")]
    assert len(lines) == 1, res.stderr
    return lines[0]


def _num(line: str, key: str) -> float:
    m = re.search(re.escape(key) + r" (-?[0-9.e+-]+)", line)
    assert m, (key, line)
    return float(m.group(1))


def _closed_form(case: RestCase) -> tuple[np.ndarray, np.ndarray]:
    """Body-up of the plumb line for the pose (closed form) and the launch-frame up."""
    lat, lon, az = np.radians([case.lat_deg, case.lon_deg, case.az_deg])
    _, f_b = rest_body_inputs(lat, lon, 0.0, az, tuple(np.radians(case.pose_deg)))
    f_L, _ = references(case.lat_deg, case.lon_deg, case.az_deg)
    return f_b / np.linalg.norm(f_b), f_L / np.linalg.norm(f_L)


def _true_heading_deg(case: RestCase) -> float:
    _, up_L = _closed_form(case)
    return math.degrees(heading_of(M_launch2body(*np.radians(case.pose_deg)), up_L))


def _M_row(sol: dict[str, np.ndarray], k: int) -> np.ndarray:
    return M_launch2body(sol["pitch"][k], sol["yaw"][k], sol["roll"][k])


@pytest.mark.parametrize("build", BUILDS)
@pytest.mark.parametrize("name", ["rest-kharkiv", "rest-north", "rest-south"])
def test_levelling_closed_form_on_exact_angles(replay_bins: dict[str, Path], build: str,
                                               name: str) -> None:
    """Exact angles, the true heading given (--align-yaw: only level): the level angles equal
    the closed form of the plumb line, and the attitude the tool navigates from (the window's
    last row) is the pose."""
    case = REST_CASES[name]
    log = exact_angles(case, 5.5)
    res = _run(replay_bins[build], log, case, 5.0, "--align-yaw", repr(_true_heading_deg(case)))
    assert res.returncode == 0, res.stderr
    line = _line(res)
    up_b, up_L = _closed_form(case)
    assert abs(_num(line, "level pitch") - math.degrees(math.asin(up_b[0]))) < 2e-5  # 5 dec.
    assert abs(_num(line, "roll") - math.degrees(math.atan2(-up_b[2], up_b[1]))) < 2e-5
    sol = read_solution(res.stdout)
    M = _M_row(sol, 5000)
    tol = {"double": 1e-9, "float": 3e-6, "fixed": 3e-6}[build]  # rad; the fixed core's format
    assert np.abs(M @ up_L - up_b).max() < tol
    E = M @ M_launch2body(*np.radians(case.pose_deg)).T
    assert np.abs(E - np.eye(3)).max() < max(tol, 1e-8)
    st = sol["status"].astype(int)
    assert np.all(st[:5000] & ALIGNING) and not np.any(st[5000:] & ALIGNING)
    assert np.abs(sol["x"][5000]) + np.abs(sol["vx"][5000]) == 0.0  # at rest at the origin


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_azimuth_on_noisy_angles_within_the_reported_sigma(replay_bins: dict[str, Path],
                                                           seed: int) -> None:
    """1e-5 rad of pickoff noise, quantised, 60 s: the heading error within 3 of the reported
    1-sigma, and the sigma near the floor of docs/alignment.md (0.59 deg at 50 N)."""
    case = REST_CASES["rest-kharkiv"]
    log = rest_case_log(case, 60.5, noise_rad=1e-5, seed=seed)
    res = _run(replay_bins["double"], log, case, 60.0)
    assert res.returncode == 0, res.stderr
    line = _line(res)
    assert line.startswith("align: ok")
    m = re.search(r"heading (-?[0-9.]+) \+- ([0-9.]+) deg", line)
    assert m, line
    head, sig = float(m.group(1)), float(m.group(2))
    err = (head - _true_heading_deg(case) + 180.0) % 360.0 - 180.0
    print(f"seed {seed}: heading error {err:+.3f} deg, sigma {sig:.3f} deg")
    assert abs(err) < 3 * sig
    assert 0.5 < sig < 0.75


@pytest.mark.parametrize("build", BUILDS)
def test_pure_quantisation_is_uncertain(replay_bins: dict[str, Path], build: str) -> None:
    """No noise, no sway: the angles are constant quanta; the azimuth cannot be resolved. The
    tool says `uncertain` (no heading, no attitude), exits 3 and does not navigate; the level
    is still given, within its sigma of the closed form."""
    case = REST_CASES["rest-kharkiv"]
    log = rest_case_log(case, 12.0, noise_rad=0.0)
    res = _run(replay_bins[build], log, case, 10.0)
    assert res.returncode == 3, res.stderr
    line = _line(res)
    assert line.startswith("align: uncertain") and "heading uncertain" in line
    assert " yaw " not in line
    sol = read_solution(res.stdout)
    assert sol["t"].size <= 10001 and np.all(sol["status"].astype(int) & ALIGNING)
    up_b, _ = _closed_form(case)
    sig = _num(line, "+-")
    assert abs(_num(line, "level pitch") - math.degrees(math.asin(up_b[0]))) < 3 * sig + 1e-5


@pytest.mark.parametrize("build", BUILDS)
@pytest.mark.parametrize("motion", ["turn", "rock", "push"])
def test_motion_is_refused(replay_bins: dict[str, Path], build: str, motion: str) -> None:
    """Not at rest: a slow turn about the vertical (0.5 deg/s), a 2 deg rocking at 0.5 Hz, a
    0.2 m/s^2 push: refused with the reason, exit 2, nothing navigated after the window."""
    case = REST_CASES["rest-kharkiv"]
    pose = tuple(np.radians(case.pose_deg))
    tau = 2 * np.pi
    sway = {"turn": ([], [(math.radians(5.0), tau / 20.0, 0.0)], []),   # 5 deg over 5 s
            "rock": ([(math.radians(2.0), tau * 0.5, 0.0)], [], []),
            "push": ([], [], [])}[motion]
    traj = RestPose(pose=pose, sway=sway)  # type: ignore[arg-type]
    if motion == "push":
        class Push(RestPose):
            def accel_launch(self, t: np.ndarray) -> np.ndarray:
                a = np.zeros((np.asarray(t).size, 3))
                a[:, 0] = 0.2 * np.sin(tau * 0.25 * np.asarray(t))
                return a
        traj = Push(pose=pose)
    log = simulate(traj, Params(), 5.5, env=case.env())
    res = _run(replay_bins[build], log, case, 5.0)
    assert res.returncode == 2, res.stderr
    line = _line(res)
    print(motion, line)
    assert line.startswith("align: refused (") and "not at rest" in line
    assert read_solution(res.stdout)["t"].size < 5001


def _turn_and_return_csv(window_s: float, rate_hz: float, t0_s: float, dur_s: float,
                         amp_deg: float) -> str:
    """Angles at rest at 50 N with a quasi-static turn-and-return about a skew body axis,
    psi(t) = A sin^2(pi (t - t0) / D), as the static balances give them (the Earth rate plus
    psi' u, the plumb line turned)."""
    from scipy.spatial.transform import Rotation

    from sim.rest import rest_angles
    lat, lon, az = np.radians([50.0, 36.25, 0.0])
    w0, f0 = rest_body_inputs(lat, lon, 0.0, az, tuple(np.radians([3.0, 0.0, -2.0])))
    u = np.array([0.3, 0.8, 0.5]) / np.linalg.norm([0.3, 0.8, 0.5])
    t = np.arange(round(window_s * rate_hz) + 40) / rate_hz
    b0, p0 = rest_angles(w0, f0)
    beta, phi = np.tile(b0, (t.size, 1)), np.tile(p0, (t.size, 1))
    amp = math.radians(amp_deg)
    for k in np.nonzero((t > t0_s) & (t < t0_s + dur_s))[0]:
        x = math.pi * (t[k] - t0_s) / dur_s
        psi, dpsi = amp * math.sin(x) ** 2, amp * math.pi / dur_s * math.sin(2 * x)
        R = Rotation.from_rotvec(psi * u).as_matrix()
        beta[k], phi[k] = rest_angles(R.T @ w0 + dpsi * u, R.T @ f0)
    rows = ["t,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z"]
    rows += [f"{t[k]:.6f}," + ",".join(f"{v:.12e}" for v in (*beta[k], *phi[k]))
             for k in range(t.size)]
    return "\n".join(rows) + "\n"


@pytest.mark.parametrize("build", BUILDS)
@pytest.mark.parametrize("t0_s", [130.0, 265.5])
def test_turn_in_a_long_windows_tail_is_refused(replay_bins: dict[str, Path], build: str,
                                                t0_s: float) -> None:
    """A 1 deg turn-and-return over 5 s in a 271 s window at 50 Hz, in its middle and in its
    last 5.5 s: refused (rotation) in both. The rotation test's blocks are 8 s there (at most
    64 blocks), and the 7 s after the last whole block were left out of it: the turn in the
    tail was accepted, its level 3.4 of its own sigmas off."""
    res = subprocess.run(
        [str(replay_bins[build]), "--rate", "50", "--lat", "50", "--lon", "36.25", "--azimuth",
         "0", "--align", "271", "--align-yaw", "0"],
        input=_turn_and_return_csv(271.0, 50.0, t0_s, 5.0, 1.0), text=True,
        capture_output=True, check=False)
    line = _line(res)
    assert res.returncode == 2, line
    assert line.startswith("align: refused (rotation)"), line


@pytest.mark.parametrize("name,window,noise", [("rest-kharkiv", 30.0, 1e-5),
                                               ("rest-equator", 30.0, 1e-5),
                                               ("rest-sway", 30.0, 1e-5),
                                               ("rest-sway", 30.0, 0.0)])
@pytest.mark.parametrize("build", BUILDS)
def test_c_agrees_with_the_python_reference(replay_bins: dict[str, Path], name: str,
                                            window: float, noise: float, build: str) -> None:
    """The same samples through sim/align.py and the C tool: the attitude navigation starts
    from, the level and both sigmas. Measured (double): level 4e-7 rad, heading 2.5e-5 rad on
    rest-sway (the C core's streaming derivative terms against numpy's smoothed ones); the
    azimuth is the sensitive one (1e-9 rad/s of Earth rate is 2e-5 rad of heading)."""
    case = REST_CASES[name]
    log = rest_case_log(case, window + 0.5, noise_rad=noise, seed=1)
    ref = align(log, case.lat_deg, case.lon_deg, case.az_deg, window_s=window)
    assert ref.status == "ok", ref.line()
    res = _run(replay_bins[build], log, case, window)
    assert res.returncode == 0, res.stderr
    line = _line(res)
    k = round(window * 1000)
    sol = read_solution(res.stdout)
    _, up_L = _closed_form(case)
    M_c, M_ref = _M_row(sol, k), np.array(ref.M_end)
    d_level = float(np.abs(M_c @ up_L - M_ref @ up_L).max())  # the body-up: level only
    d_head = abs(heading_of(M_c, up_L) - heading_of(M_ref, up_L))
    lev = {"double": 2e-6, "float": 2e-6, "fixed": 2e-6}[build]
    az = {"double": 1e-4, "float": 2e-4, "fixed": 1e-4}[build]
    print(f"{name} {build}: level {d_level:.2e} rad, heading {d_head:.2e} rad")
    assert d_level < lev and d_head < az
    assert abs(_num(line, "heading") - ref.heading_deg) < math.degrees(az) + 1e-3
    m = re.search(r"\+- ([0-9.e+-]+) deg; heading -?[0-9.]+ \+- ([0-9.]+) deg", line)
    assert m, line
    assert abs(float(m.group(1)) / ref.sigma_level_deg - 1) < 0.01  # printed to 3 digits
    assert abs(float(m.group(2)) - ref.sigma_azimuth_deg) < 1.5e-3


def test_bad_input_and_options(replay_bins: dict[str, Path]) -> None:
    """A missing sample in the window: bad_input, exit 2; input shorter than the window: exit 2;
    --align-yaw without --align and a window beyond 300 s: exit 1."""
    case = REST_CASES["rest-kharkiv"]
    log = rest_case_log(case, 3.0, noise_rad=1e-5)
    text = angles_csv(log).splitlines()
    t_miss = text[501].split(",")[0]
    text[501] = t_miss + ",,,,,,"
    binary = str(replay_bins["double"])
    opts = ["--lat", "50", "--lon", "36.25", "--align", "2"]
    r = subprocess.run([binary, *opts], input="\n".join(text) + "\n", text=True,
                       capture_output=True, check=False)
    assert r.returncode == 2 and "refused (bad_input)" in r.stderr
    r = subprocess.run([binary, "--align", "5"], input=angles_csv(log), text=True,
                       capture_output=True, check=False)
    assert r.returncode == 2 and "input ended" in r.stderr
    for bad in (["--align-yaw", "10"], ["--align", "301"], ["--align", "0"]):
        r = subprocess.run([binary, *bad], input="", text=True, capture_output=True, check=False)
        assert r.returncode == 1, (bad, r.stderr)


def test_fixed_tool_aligns_in_integers(replay_bins: dict[str, Path]) -> None:
    """The fixed-point tool runs the integer alignment (sins_q_align.c), not the double one at
    its boundary: no symbol of sins_align.c is linked into it (before: sins_align_init,
    _push, _finish were)."""
    syms = subprocess.run(["nm", str(replay_bins["fixed"])], text=True, capture_output=True,
                          check=True).stdout.split()
    assert "sins_q_align_finish" in syms
    assert not [s for s in syms if s.startswith("sins_align_")], "double alignment linked"


@pytest.mark.parametrize("name,window,noise", [("rest-kharkiv", 30.0, 1e-5),
                                               ("rest-south", 20.0, 1e-5),
                                               ("rest-sway", 30.0, 0.0),
                                               ("rest-kharkiv", 10.0, 0.0)])
def test_fixed_tool_agrees_with_the_double_tool(replay_bins: dict[str, Path], name: str,
                                                window: float, noise: float) -> None:
    """The same samples through the double and the fixed tool: the same status, the level to
    the printed digits, the heading and its sigma to the printed 1e-3 deg (2.4e-7 rad measured,
    docs/alignment.md), the attitude navigation starts from within 1e-6 rad (Q30 quaternion,
    CORDIC angles)."""
    case = REST_CASES[name]
    log = rest_case_log(case, window + 0.5, noise_rad=noise, seed=4)
    res = {b: _run(replay_bins[b], log, case, window) for b in ("double", "fixed")}
    lines = {b: _line(r) for b, r in res.items()}
    print(f"{name} {noise:g} {window:g} s\n  double {lines['double']}\n  fixed  {lines['fixed']}")
    assert res["double"].returncode == res["fixed"].returncode
    d, f = lines["double"], lines["fixed"]
    assert d.split(" T=")[0] == f.split(" T=")[0]  # status
    for key in ("level pitch", "roll"):
        assert abs(_num(d, key) - _num(f, key)) <= 1.1e-5
    m = [re.search(r"\+- ([0-9.e+-]+) deg; heading (uncertain \(1-sigma )?(-?[0-9.]+)", x)
         for x in (d, f)]
    assert m[0] and m[1], (d, f)
    assert abs(float(m[0].group(1)) / float(m[1].group(1)) - 1) < 1e-2  # 3 printed digits
    if res["double"].returncode == 0:
        assert abs(_num(d, "heading") - _num(f, "heading")) <= 1e-3 + 1e-4
        sd = float(re.search(r"heading -?[0-9.]+ \+- ([0-9.]+)", d).group(1))  # type: ignore[union-attr]
        sf = float(re.search(r"heading -?[0-9.]+ \+- ([0-9.]+)", f).group(1))  # type: ignore[union-attr]
        assert abs(sd - sf) <= 1e-3
        k = round(window * 1000)
        sol = {b: read_solution(r.stdout) for b, r in res.items()}
        E = _M_row(sol["fixed"], k) @ _M_row(sol["double"], k).T
        assert np.abs(E - np.eye(3)).max() < 1e-6
    else:
        assert abs(float(m[0].group(3)) - float(m[1].group(3))) <= 0.11  # 1-sigma, 1 decimal


@pytest.mark.parametrize("build", BUILDS)
def test_aligned_row_has_the_steps_geodesy(replay_bins: dict[str, Path], build: str) -> None:
    """The row that starts navigation (the aligned attitude, position zero) gives the same
    lat/lon/h as the rows stepped after it at rest: the float build once wrote its coarse float
    geodesy there (h 0.5 m off, then a jump to the step's hi + lo value)."""
    case = REST_CASES["rest-kharkiv"]
    log = rest_case_log(case, 12.0, noise_rad=1e-5, seed=1)
    res = _run(replay_bins[build], log, case, 10.0)
    assert res.returncode == 0, res.stderr
    sol = read_solution(res.stdout)
    k = int(np.flatnonzero((sol["status"].astype(int) & ALIGNING) == 0)[0])
    nxt = slice(k + 1, k + 11)
    r_e = 6.37e6
    assert np.all(np.abs(sol["h"][nxt] - sol["h"][k]) < 0.01)
    assert np.all(np.abs(sol["lat"][nxt] - sol["lat"][k]) * r_e < 0.01)
    assert np.all(np.abs(sol["lon"][nxt] - sol["lon"][k]) * r_e < 0.01)
