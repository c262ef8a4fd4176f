"""Run the replay tool on an angle log and measure its errors against the truth."""

from __future__ import annotations

import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .csvio import angles_csv, read_solution
from .sensors import AngleLog
from .truth import M_launch2body, Maneuver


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


def replay_initial_options(man: Maneuver) -> list[str]:
    th, ps, ga = (float(x[0]) for x in man.euler(np.zeros(1)))
    v0 = man.velocity_launch(np.zeros(1))[0]
    return ["--pitch", f"{np.degrees(th):.15g}", "--yaw", f"{np.degrees(ps):.15g}",
            "--roll", f"{np.degrees(ga):.15g}", "--vel", ",".join(f"{x:.15g}" for x in v0)]


def run_replay(binary: Path, log: AngleLog, man: Maneuver, model: str,
               extra: list[str] | None = None) -> dict[str, np.ndarray]:
    cmd = [str(binary), "--model", model, *replay_initial_options(man), *(extra or [])]
    res = subprocess.run(cmd, input=angles_csv(log), capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {res.returncode}: {res.stderr.strip()}")
    return read_solution(res.stdout)


def attitude_error_rad(man: Maneuver, t: np.ndarray, pitch: np.ndarray, yaw: np.ndarray,
                       roll: np.ndarray) -> np.ndarray:
    """Rotation angle of M_est M_true^T at each row."""
    d = np.einsum("nij,nkj->nik", M_launch2body(pitch, yaw, roll), man.M(t))
    c = np.clip((np.trace(d, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    # acos loses precision near 0; use the skew part for small angles
    skew = np.stack([d[:, 2, 1] - d[:, 1, 2], d[:, 0, 2] - d[:, 2, 0], d[:, 1, 0] - d[:, 0, 1]], 1)
    return np.arctan2(0.5 * np.linalg.norm(skew, axis=1), c)


def errors(sol: dict[str, np.ndarray], man: Maneuver) -> Errors:
    t = sol["t"]
    att = attitude_error_rad(man, t, sol["pitch"], sol["yaw"], sol["roll"])
    r_true = man.position_launch(t)
    v_true = man.velocity_launch(t)
    r = np.column_stack([sol["x"], sol["y"], sol["z"]])
    v = np.column_stack([sol["vx"], sol["vy"], sol["vz"]])
    w_true, _ = man.omega_body(t)
    f_true = man.specific_force_body(t)
    w = np.column_stack([sol["wx"], sol["wy"], sol["wz"]])
    f = np.column_stack([sol["fx"], sol["fy"], sol["fz"]])
    return Errors(
        pos_err_end_m=float(np.linalg.norm(r[-1] - r_true[-1])),
        vel_err_end_mps=float(np.linalg.norm(v[-1] - v_true[-1])),
        att_err_max_deg=float(np.degrees(att.max())),
        att_err_end_deg=float(np.degrees(att[-1])),
        omega_err_rms_radps=float(np.sqrt(np.mean(np.sum((w - w_true) ** 2, axis=1)))),
        W_err_rms_mps2=float(np.sqrt(np.mean(np.sum((f - f_true) ** 2, axis=1)))),
        rows=int(t.size),
        status_or=int(np.bitwise_or.reduce(sol["status"].astype(np.int64))),
    )
