"""Accuracy of every inversion model and real type on one scenario through the replay tools:
the acceptance tests and `make accuracy` share this."""

from __future__ import annotations

from dataclasses import dataclass

from .evaluate import Errors, errors, run_replay
from .paths import repo_root
from .scenarios import SCENARIOS, Scenario, scenario_log
from .sensors import AngleLog
from .truth import Trajectory

ROOT = repo_root()  # the checkout (SINS_ROOT or the current directory when installed)
REPLAY = {"double": ROOT / "build" / "host" / "sins_replay",
          "float": ROOT / "build" / "host" / "sins_replay_f32",
          "fixed": ROOT / "build" / "host" / "sins_replay_q"}
MODELS = ("linear", "static", "dynamic")


@dataclass
class Row:
    model: str
    build: str
    err: Errors


def maneuver_log(duration_s: float = 30.0, rate_hz: float = 1000.0) -> tuple[Trajectory, AngleLog]:
    """The acceptance maneuver: eq. (1)-(2) with default parameters at 10 kHz, sampled at
    rate_hz and quantised to 2^-18 rad, flat gravity, no Earth rotation."""
    sc = SCENARIOS["maneuver"]
    return sc.make(), scenario_log(sc, rate_hz=rate_hz, duration_s=duration_s)


def replay(sc: Scenario, traj: Trajectory, log: AngleLog, model: str, build: str) -> dict:
    return run_replay(REPLAY[build], log, traj, model, sc.env.replay_options())


def accuracy_matrix(traj: Trajectory, log: AngleLog, sc: Scenario | None = None) -> list[Row]:
    """Every model and build on one angle log."""
    sc = sc or SCENARIOS["maneuver"]
    return [Row(m, b, errors(replay(sc, traj, log, m, b), traj, sc.env))
            for b in REPLAY for m in MODELS]


def table(rows: list[Row]) -> str:
    head = (f"{'model':8} {'build':6} {'pos_err_end_m':>14} {'vel_err_end_mps':>16} "
            f"{'att_err_max_deg':>16} {'omega_rms_radps':>16} {'W_rms_mps2':>11}")
    lines = [head, "-" * len(head)]
    for r in rows:
        e = r.err
        lines.append(f"{r.model:8} {r.build:6} {e.pos_err_end_m:14.4g} {e.vel_err_end_mps:16.4g} "
                     f"{e.att_err_max_deg:16.4g} {e.omega_err_rms_radps:16.4g} "
                     f"{e.W_err_rms_mps2:11.4g}")
    return "\n".join(lines)
