"""Motion definition files: the segments' totals against their closed forms, the trajectory's
kinematics against finite differences, the examples in both formats, the refusals (each naming
its line), and a short file flown through the plant and the C core."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sim.evaluate import errors, run_replay
from sim.motion import MotionError, _read_csv, build, load
from sim.params import Params
from sim.sensors import simulate

ROOT = Path(__file__).resolve().parents[2]


def motion(text: str, **kw):
    return build(_read_csv(text), **kw)


def test_segment_totals_are_exact() -> None:
    m = motion("start, 0, speed=10, heading=30\naccel, 4, accel=1.5\nturn, 8, angle=90, bank=20\n"
               "pitch, 3, angle=12\ncruise, 2\npitch, 3, angle=-12\nrate, 2, roll_rate=10\n"
               "cruise, 1\n")
    tr = m.trajectory
    # a segment's totals are complete once the next one's ramp (0.5 s) has taken its commands off
    t = np.array([0.0, 4.0, 12.5, 15.5, 20.5, 22.5, 23.0])  # 4.0: the turn starts
    h, p, r = (np.degrees(x) for x in tr.hpr(t))
    assert np.allclose(h, [30, 30, 120, 120, 120, 120, 120], rtol=0, atol=1e-12)
    # inside a ramp: a rate r reached over tau has turned by r tau / 2 (12.5 s: 4 deg/s, 20.5 s:
    # 10 deg/s, tau = 0.5 s)
    assert np.allclose(p, [0, 0, 1.0, 12, 0, 0, 0], rtol=0, atol=1e-12)
    assert np.allclose(r, [0, 0, 0, 0, 2.5, 20, 20], rtol=0, atol=1e-12)  # bank off; 10 deg/s x 2
    v = tr.speed.eval(np.array([0.0, 12.5, 23.0]), 0)
    assert np.allclose(v, [10.0, 16.0, 16.0], rtol=0, atol=1e-12)
    # the velocity points along body X: at heading 120 deg (from XC towards ZC), level
    vel = tr.velocity_launch(np.array([20.5]))[0]
    assert np.allclose(vel, 16.0 * np.array([np.cos(np.radians(120)), 0.0,
                                             np.sin(np.radians(120))]), atol=1e-9)


def test_kinematics_are_consistent() -> None:
    """Poisson dM/dt = -[omega x] M, d omega/dt, dV/dt = a and dR/dt = V by central differences;
    the truth file's Euler angles give back M."""
    tr = load(ROOT / "examples" / "motion.yaml").trajectory
    t = np.linspace(0.01, 34.9, 1500)
    h = 1e-5
    w, dw = tr.omega_body(t)
    dM = (tr.M(t + h) - tr.M(t - h)) / (2 * h)
    skew = np.zeros((t.size, 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    skew -= np.transpose(skew, (0, 2, 1))
    assert np.abs(dM + skew @ tr.M(t)).max() < 1e-8
    assert np.abs((tr.omega_body(t + h)[0] - tr.omega_body(t - h)[0]) / (2 * h) - dw).max() < 1e-7
    dV = (tr.velocity_launch(t + h) - tr.velocity_launch(t - h)) / (2 * h)
    assert np.abs(dV - tr.accel_launch(t)).max() < 1e-7
    dR = (tr.position_launch(t + h) - tr.position_launch(t - h)) / (2 * h)
    assert np.abs(dR - tr.velocity_launch(t)).max() < 1e-6
    from sim.truth import M_launch2body
    assert np.abs(M_launch2body(*tr.euler(t)) - tr.M(t)).max() < 1e-7  # gimbal lock at 90 deg


def test_yaml_and_csv_examples_fly_the_same() -> None:
    a, b = load(ROOT / "examples" / "motion.yaml"), load(ROOT / "examples" / "motion.csv")
    t = np.linspace(0, a.duration_s, 777)
    assert a.duration_s == b.duration_s == 35.0 and a.segments == b.segments == 9
    assert np.array_equal(a.trajectory.position_launch(t), b.trajectory.position_launch(t))
    assert np.array_equal(a.trajectory.M(t), b.trajectory.M(t))


BAD_CSV = [
    ("accel, 4, accel=1\nwobble, 3\n", 2, "unknown segment kind 'wobble'"),
    ("# comment\n\naccel, x, accel=1\n", 3, "duration = 'x' is not a number"),
    ("accel, 4, accel=1\ncruise, 0.1\n", 2, "shorter than the ramp"),
    ("turn, 4\n", 1, "turn: missing angle"),
    ("turn, 4, angle=10, speed=3\n", 1, "unknown key(s) speed"),
    ("accel, 4, accel=2\naccel, 4, accel=-3\n", 2, "the speed would reach -4 m/s"),
    ("start, 0, speed=5\nrest, 2\n", 2, "rest: the speed is 5 m/s"),
    ("cruise, 2\nstart, 0, speed=5\n", 2, "`start` must be the first segment"),
    ("oscillation, 4, axis=up, amplitude=1, freq=2\n", 1, "axis = 'up'"),
    ("oscillation, 4, axis=roll, amplitude=1, freq=300\n", 1, "above a quarter of the 1000 Hz"),
    ("cruise, 2, bank\n", 1, "cell 'bank' is not key=value"),
    ("accel, inf, accel=1\n", 1, "is not finite"),
    ("start, 0, gravity=moon\n", 1, "gravity = 'moon'"),
    ("turn, 4, angle=10, bank=95\n", 1, "within +-90 deg"),
    ("# nothing\n", None, "no segments"),
]


@pytest.mark.parametrize("text, line, message", BAD_CSV)
def test_bad_csv_files_are_refused_with_the_line(tmp_path, text, line, message) -> None:
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(MotionError) as exc:
        load(f, rate_hz=1000.0)
    assert message in str(exc.value)
    assert str(f) in str(exc.value)
    if line is not None:
        assert f"line {line}:" in str(exc.value)


BAD_YAML = [
    ("- {kind: accel, duration: 4, accel: 1}\n- {kind: turn, duration: 3}\n", 2,
     "missing angle"),
    ("- {kind: accel, duration: 4, accel: 1}\n-\n  kind: pitch\n  duration: 2\n  angle: a\n", 3,
     "angle = 'a' is not a number"),
    ("- {duration: 4}\n", 1, "has no `kind`"),
    ("kind: accel\n", 1, "YAML list of segments"),
    ("- [1, 2]\n", 1, "a segment is a mapping"),
    ("- {kind: accel, duration: 4, accel: 1\n", 2, "line 2"),
]


@pytest.mark.parametrize("text, line, message", BAD_YAML)
def test_bad_yaml_files_are_refused_with_the_line(tmp_path, text, line, message) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(MotionError) as exc:
        load(f)
    assert message in str(exc.value) and f"line {line}" in str(exc.value)


def test_cli_refuses_with_status_2(tmp_path) -> None:
    f = tmp_path / "m.csv"
    f.write_text("accel, 4, accel=1\nturn, 4\n")
    r = subprocess.run([sys.executable, "-m", "sim.motion", str(f), "--check"], cwd=ROOT,
                       capture_output=True, text=True, check=False)
    assert r.returncode == 2 and "line 2: turn: missing angle" in r.stderr
    r = subprocess.run([sys.executable, "-m", "sim.motion", str(ROOT / "examples" / "motion.csv"),
                        "--check"], cwd=ROOT, capture_output=True, text=True, check=False)
    assert r.returncode == 0 and "9 segments, 35 s: OK" in r.stdout


def test_motion_file_through_the_plant_and_the_core(replay_bins, tmp_path) -> None:
    """A short file with every segment kind: the dynamic inversion follows it within 1 cm, the
    linear reading does not (the file excites the instruments' methodical errors)."""
    m = motion("start, 0, speed=12\naccel, 1, accel=3\nturn, 2, angle=60, bank=15\n"
               "pitch, 1, angle=10\noscillation, 1.5, axis=roll, amplitude=3, freq=2\n"
               "rate, 1, heading_rate=-20, roll_rate=10\naccel, 1, accel=-2\ncruise, 0.5\n")
    log = simulate(m.trajectory, Params(), m.duration_s, rate_hz=1000.0, env=m.env)
    dyn = errors(run_replay(replay_bins["double"], log, m.trajectory, "dynamic",
                            m.env.replay_options()), m.trajectory, m.env)
    lin = errors(run_replay(replay_bins["double"], log, m.trajectory, "linear",
                            m.env.replay_options()), m.trajectory, m.env)
    assert dyn.pos_err_end_m < 0.01 and dyn.att_err_max_deg < 0.01
    assert lin.pos_err_end_m > 10 * dyn.pos_err_end_m
