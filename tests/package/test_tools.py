"""The user-facing tools in the checkout: sim.gen's replay hint reproduces the truth (it gave
36 m on 5 s of the maneuver without the initial attitude and velocity), sim.api against the
lower-level path, and sim.plot's figures and error series."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from sim import __version__, api
from sim.csvio import angles_csv, read_solution, truth_csv
from sim.evaluate import error_series, replay_initial_options, run_replay
from sim.navout import read_columns, standard, std_csv
from sim.plot import errors as plot_errors
from sim.scenarios import SCENARIOS, scenario_log

ROOT = Path(__file__).resolve().parents[2]


def test_version_is_the_version_file() -> None:
    assert __version__ == (ROOT / "VERSION").read_text().strip()


def test_gen_replay_hint_reproduces_the_truth(replay_bins, tmp_path) -> None:
    r = subprocess.run([sys.executable, "-m", "sim.gen", "maneuver", "--duration", "5", "--out",
                        str(tmp_path)], cwd=ROOT, capture_output=True, text=True, check=True)
    cmd = r.stdout.strip().splitlines()[-1].strip()
    assert cmd.startswith("build/host/sins_replay ") and "--pitch" in cmd and "--vel" in cmd
    subprocess.run(cmd, shell=True, cwd=ROOT, check=True)
    sol = read_solution((tmp_path / "maneuver_solution.csv").read_text())
    truth = read_columns((tmp_path / "maneuver_truth.csv").read_text())
    d = np.array([sol[c][-1] - truth[c][-1] for c in ("x", "y", "z")])
    assert np.linalg.norm(d) < 0.01  # the old hint (no initial state): 36.3 m


def test_api_matches_the_replay_path(replay_bins) -> None:
    sc = SCENARIOS["maneuver"]
    traj = sc.make()
    log = api.instruments(traj, 1.0, 1000.0, sc.env)
    ref = scenario_log(sc, rate_hz=1000.0, duration_s=1.0)
    assert np.array_equal(log.beta, ref.beta) and np.array_equal(log.phi, ref.phi)
    sol = api.replay(log, traj, sc.env, binary=replay_bins["double"])
    old = run_replay(replay_bins["double"], log, traj, "dynamic", sc.env.replay_options())
    assert all(np.array_equal(sol[c], old[c]) for c in old)
    truth = api.fly(traj, api.sample_times(1.0, 1000.0), sc.env)
    assert np.allclose(truth.pos_m, traj.position_launch(truth.t), rtol=0, atol=0)
    e = api.evaluate(sol, traj, sc.env)
    assert e.rows == 1001 and e.pos_err_end_m < 1e-3


def test_plot_errors_and_png(replay_bins, tmp_path) -> None:
    sc = SCENARIOS["maneuver"]
    traj = sc.make()
    log = scenario_log(sc, rate_hz=500.0, duration_s=2.0)
    sol = run_replay(replay_bins["double"], log, traj, "static", sc.env.replay_options())
    truth = {"t": log.t, **dict(zip(("pitch", "yaw", "roll"), traj.euler(log.t), strict=True)),
             **{c: v for c, v in zip(("vx", "vy", "vz"), traj.velocity_launch(log.t).T,
                                     strict=True)},
             **{c: v for c, v in zip(("x", "y", "z"), traj.position_launch(log.t).T,
                                     strict=True)}}
    mine, ref = plot_errors(sol, truth, "launch"), error_series(sol, traj, sc.env)
    assert np.allclose(mine["pos"], ref["pos"], rtol=1e-9, atol=1e-12)
    assert np.allclose(mine["vel"], ref["vel"], rtol=1e-9, atol=1e-12)
    assert np.allclose(np.radians(mine["att"]), ref["att"], rtol=1e-6, atol=1e-12)
    # both kinds of files, through the command line
    (tmp_path / "truth.csv").write_text(truth_csv(traj, sc.env, log.t))
    res = subprocess.run([str(replay_bins["double"]), "--model", "static",
                          *sc.env.replay_options(), *replay_initial_options(traj)],
                         input=angles_csv(log), capture_output=True, text=True, check=True)
    (tmp_path / "sol.csv").write_text(res.stdout)
    (tmp_path / "sol_std.csv").write_text(std_csv(standard(read_columns(res.stdout))))
    (tmp_path / "truth_std.csv").write_text(std_csv(standard(read_columns(
        (tmp_path / "truth.csv").read_text()))))
    for a, b in (("sol.csv", "truth.csv"), ("sol_std.csv", "truth_std.csv"), ("sol.csv", None)):
        out = tmp_path / f"{a}.png"
        args = [str(tmp_path / a)] + ([str(tmp_path / b)] if b else []) + ["-o", str(out)]
        r = subprocess.run([sys.executable, "-m", "sim.plot", *args], cwd=ROOT,
                           capture_output=True, text=True, check=False)
        assert r.returncode == 0, r.stderr
        assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20000
    r = subprocess.run([sys.executable, "-m", "sim.plot", str(tmp_path / "sol.csv"),
                        str(tmp_path / "truth_std.csv")], cwd=ROOT, capture_output=True,
                       text=True, check=False)
    assert r.returncode == 2 and "not the same kind" in r.stderr
