"""Run the replay tool on an angle log and measure its errors against the truth."""

from __future__ import annotations

import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .csvio import angles_csv, read_solution
from .sensors import AngleLog
from .truth import Env, M_launch2body, Trajectory, body_inputs


@dataclass
class Errors:
    pos_err_end_m: float
    vel_err_end_mps: float
    att_err_max_deg: float
    att_err_end_deg: float
    omega_err_rms_radps: float
    W_err_rms_mps2: float
    rows: int
    status_or: int


def replay_initial_options(traj: Trajectory) -> list[str]:
    th, ps, ga = (float(x[0]) for x in traj.euler(np.zeros(1)))
    v0 = traj.velocity_launch(np.zeros(1))[0]
    return ["--pitch", f"{np.degrees(th):.17g}", "--yaw", f"{np.degrees(ps):.17g}",
            "--roll", f"{np.degrees(ga):.17g}", "--vel", ",".join(f"{x:.17g}" for x in v0)]


def run_replay(binary: Path, log: AngleLog, traj: Trajectory, model: str,
               extra: list[str] | None = None) -> dict[str, np.ndarray]:
    cmd = [str(binary), "--model", model, *replay_initial_options(traj), *(extra or [])]
    res = subprocess.run(cmd, input=angles_csv(log), capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {res.returncode}: {res.stderr.strip()}")
    return read_solution(res.stdout)


def attitude_error_rad(traj: Trajectory, t: np.ndarray, pitch: np.ndarray, yaw: np.ndarray,
                       roll: np.ndarray) -> np.ndarray:
    """Rotation angle of M_est M_true^T at each row (from its skew part: no acos precision loss)."""
    d = np.einsum("nij,nkj->nik", M_launch2body(pitch, yaw, roll), traj.M(t))
    c = (np.trace(d, axis1=1, axis2=2) - 1.0) / 2.0
    skew = np.stack([d[:, 2, 1] - d[:, 1, 2], d[:, 0, 2] - d[:, 2, 0], d[:, 1, 0] - d[:, 0, 1]], 1)
    return np.arctan2(0.5 * np.linalg.norm(skew, axis=1), c)


def error_series(sol: dict[str, np.ndarray], traj: Trajectory, env: Env) -> dict[str, np.ndarray]:
    """Per-row errors: position (m), velocity (m/s), attitude (rad), rate (rad/s), W (m/s^2)."""
    t = sol["t"]
    w_true, _, f_true = body_inputs(traj, t, env)
    col = lambda *names: np.column_stack([sol[n] for n in names])  # noqa: E731
    return {
        "t": t,
        "pos": np.linalg.norm(col("x", "y", "z") - traj.position_launch(t), axis=1),
        "vel": np.linalg.norm(col("vx", "vy", "vz") - traj.velocity_launch(t), axis=1),
        "att": attitude_error_rad(traj, t, sol["pitch"], sol["yaw"], sol["roll"]),
        "omega": np.linalg.norm(col("wx", "wy", "wz") - w_true, axis=1),
        "W": np.linalg.norm(col("fx", "fy", "fz") - f_true, axis=1),
    }


def errors(sol: dict[str, np.ndarray], traj: Trajectory, env: Env | None = None) -> Errors:
    e = error_series(sol, traj, env or Env())
    return Errors(
        pos_err_end_m=float(e["pos"][-1]),
        vel_err_end_mps=float(e["vel"][-1]),
        att_err_max_deg=float(np.degrees(e["att"].max())),
        att_err_end_deg=float(np.degrees(e["att"][-1])),
        omega_err_rms_radps=float(np.sqrt(np.mean(e["omega"] ** 2))),
        W_err_rms_mps2=float(np.sqrt(np.mean(e["W"] ** 2))),
        rows=int(e["t"].size),
        status_or=int(np.bitwise_or.reduce(sol["status"].astype(np.int64))),
    )
