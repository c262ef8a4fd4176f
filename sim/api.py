"""The Python API: fly a trajectory, simulate the instruments, replay through the C core, evaluate.

    from sim import api
    from sim.truth import Env, Maneuver

    traj = Maneuver(pitch=[(0.2, 1.0, 0.0)], yaw=[], roll=[], accel=([(2.0, 0.5, 0.0)], [], []))
    env = Env(gravity="flat", rotation=False)
    truth = api.fly(traj, api.sample_times(10.0, 1000.0), env)     # what the vehicle does
    log = api.instruments(traj, 10.0, 1000.0, env)                  # what the instruments show
    sol = api.replay(log, traj, env, model="dynamic")               # what the C core computes
    print(api.evaluate(sol, traj, env))                             # how far it is from truth

Frames, units and angles are those of docs/conventions.md: launch frame C XC YC ZC (YC up along
the geocentric radial, XC at the launch azimuth from north, ZC east when the azimuth is 0), body
X forward, Y up, Z starboard; pitch theta, yaw psi, roll gamma with M = Rx(gamma) Ry(psi)
Rz(theta). `sim.navout` converts a solution to geodetic coordinates, NED velocity and aerospace
roll/pitch/heading; `sim.motion` builds trajectories from a motion file without Python.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .csvio import angles_csv, read_solution
from .evaluate import Errors, errors, replay_initial_options
from .params import Params
from .sensors import AngleLog, SensorErrors, simulate
from .truth import Env, Trajectory, body_inputs

__all__ = ["Truth", "evaluate", "fly", "instruments", "replay", "replay_binary", "sample_times"]

_REPO_BUILD = Path(__file__).resolve().parent.parent / "build" / "host"


@dataclass
class Truth:
    """The motion at the sample instants: launch-frame kinematics and the body-frame inputs
    the instruments feel (inertial rate and specific force, body axes)."""

    t: np.ndarray           # s, (N,)
    euler_rad: np.ndarray   # (N, 3): pitch theta, yaw psi, roll gamma
    vel_mps: np.ndarray     # (N, 3): launch axes, relative to the launch frame
    pos_m: np.ndarray       # (N, 3): launch axes, from the launch point
    omega_ib_radps: np.ndarray  # (N, 3): inertial body rate, body axes
    f_body_mps2: np.ndarray     # (N, 3): specific force, body axes


def sample_times(duration_s: float, rate_hz: float) -> np.ndarray:
    """t = 0, 1/rate, ..., duration (inclusive): the instants of `instruments`' samples."""
    if not (duration_s > 0.0 and rate_hz > 0.0):
        raise ValueError(f"duration ({duration_s}) and rate ({rate_hz}) must be positive")
    return np.arange(round(duration_s * rate_hz) + 1) / rate_hz


def fly(traj: Trajectory, t: np.ndarray, env: Env | None = None) -> Truth:
    """Evaluate a trajectory (any `sim.truth.Trajectory`: `Maneuver`, `Ascent`, a motion file's
    `sim.motion.SegmentTrajectory`, or your own subclass giving `euler(t, order)` for orders
    0-2 and `accel_launch(t)`) at the instants `t` in the environment `env`."""
    env = env or Env()
    t = np.asarray(t, dtype=float)
    w, _, f = body_inputs(traj, t, env)
    return Truth(t=t, euler_rad=np.column_stack(traj.euler(t)), vel_mps=traj.velocity_launch(t),
                 pos_m=traj.position_launch(t), omega_ib_radps=w, f_body_mps2=f)


def instruments(traj: Trajectory, duration_s: float, rate_hz: float = 1000.0,
                env: Env | None = None, params: Params | None = None,
                errors: SensorErrors | None = None, quantum_rad: float | None = 2.0**-18,
                ) -> AngleLog:
    """The angles the six instruments show (eq. (1)-(2) integrated by RK4 at 10x the rate),
    sampled at `rate_hz` from t = 0 to `duration_s`; `params` default to Table 1 of the paper,
    `errors` (noise, bias, scale, misalignment) to none, quantised to `quantum_rad`."""
    return simulate(traj, params or Params(), duration_s, rate_hz=rate_hz, env=env or Env(),
                    errors=errors, quantum_rad=quantum_rad)


def replay_binary(name: str = "sins_replay") -> Path:
    """Where the replay tool is: $SINS_REPLAY, else this checkout's build/host/, else PATH."""
    env_path = os.environ.get("SINS_REPLAY")
    if env_path:
        return Path(env_path)
    local = _REPO_BUILD / name
    if local.is_file():
        return local
    found = shutil.which(name)
    if found:
        return Path(found)
    raise FileNotFoundError(f"{name} not found: run `make` in the repository or set SINS_REPLAY")


def replay(log: AngleLog, traj: Trajectory | None = None, env: Env | None = None,
           model: str = "dynamic", binary: Path | None = None,
           extra: list[str] | None = None) -> dict[str, np.ndarray]:
    """Run the C core (the replay tool, as a subprocess) on an angle log; returns the solution's
    columns by name (t, wx..wz, fx..fz, pitch, yaw, roll, vx..vz, x..z, lat, lon, h, status).

    `env` gives the gravity model, Earth rotation and launch point; `traj`, if given, the initial
    attitude and velocity (at t = 0). A non-zero exit raises RuntimeError with the tool's message.
    """
    env = env or Env()
    cmd = [str(binary or replay_binary()), "--model", model, *env.replay_options()]
    if traj is not None:
        cmd += replay_initial_options(traj)
    cmd += extra or []
    res = subprocess.run(cmd, input=angles_csv(log), capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {res.returncode}: {res.stderr.strip()}")
    return read_solution(res.stdout)


def evaluate(solution: dict[str, np.ndarray], traj: Trajectory, env: Env | None = None) -> Errors:
    """Errors of a solution against the trajectory's truth at the solution's instants: position
    and velocity at the end, attitude (max and end), rate and specific force (RMS)."""
    return errors(solution, traj, env or Env())
