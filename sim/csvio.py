"""CSV of the replay tool: angle logs in, navigation solutions out."""

from __future__ import annotations

import io

import numpy as np

from .sensors import AngleLog
from .truth import Env, Trajectory, body_inputs

ANGLE_HEADER = "t,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z"
SOLUTION_COLUMNS = ("t,wx,wy,wz,fx,fy,fz,pitch,yaw,roll,vx,vy,vz,x,y,z,lat,lon,h,status").split(",")


def angles_csv(log: AngleLog) -> str:
    """The replay tool's input; angles with 17 significant digits (exact round trip)."""
    data = np.column_stack([log.t, log.beta, log.phi])
    buf = io.StringIO()
    np.savetxt(buf, data, delimiter=",", fmt=["%.6f"] + ["%.17g"] * 6, header=ANGLE_HEADER,
               comments="")
    return buf.getvalue()


def read_angles(text: str) -> AngleLog:
    """Parses the replay tool's input CSV."""
    lines = text.strip().splitlines()
    if not lines or lines[0] != ANGLE_HEADER:
        raise ValueError("not an angle log (header mismatch)")
    d = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
    return AngleLog(t=d[:, 0], beta=d[:, 1:4], phi=d[:, 4:7])


TRUTH_HEADER = "t,wx,wy,wz,fx,fy,fz,pitch,yaw,roll,vx,vy,vz,x,y,z"


def truth_csv(traj: Trajectory, env: Env, t: np.ndarray) -> str:
    """The truth in the replay output's units and frames (inertial body rate and specific force
    in body axes, attitude, velocity and position in launch axes), for the same instants."""
    w, _, f = body_inputs(traj, t, env)
    th, ps, ga = traj.euler(t)
    data = np.column_stack([t, w, f, th, ps, ga, traj.velocity_launch(t), traj.position_launch(t)])
    buf = io.StringIO()
    np.savetxt(buf, data, delimiter=",", fmt=["%.6f"] + ["%.17g"] * 15, header=TRUTH_HEADER,
               comments="")
    return buf.getvalue()


def read_solution(text: str) -> dict[str, np.ndarray]:
    """Columns of the replay tool's output by name."""
    lines = text.strip().splitlines()
    if not lines or lines[0].split(",") != SOLUTION_COLUMNS:
        raise ValueError("not a sins_replay solution (header mismatch)")
    if len(lines) == 1:
        return {c: np.zeros(0) for c in SOLUTION_COLUMNS}
    data = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
    return {c: data[:, i] for i, c in enumerate(SOLUTION_COLUMNS)}
