"""The plant's scenarios: what moves, where, for how long, at which sample rate."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .params import Params
from .rest_scenarios import REST_CASES
from .sensors import AngleLog, SensorErrors, simulate
from .table import _tilts
from .truth import Ascent, Env, Trajectory, cruise, maneuver_default, still, vibration


@dataclass(frozen=True)
class Scenario:
    name: str
    duration_s: float
    rate_hz: float
    env: Env
    make: Callable[[], Trajectory] | None  # None: the angles are prescribed, there is no truth
    description: str


# Table 2 of the paper: the instrument angles as functions of time (rad).
PAPER_LAWS = {  # axis: (amplitude, angular frequency)
    "beta_x": (0.1, 0.8), "beta_y": (0.07, 1.0), "beta_z": (0.13, 0.2),
    "phi_x": (0.05, 2.0), "phi_y": (0.1, 1.1), "phi_z": (1.0, 0.6),
}

SCENARIOS: dict[str, Scenario] = {s.name: s for s in [
    Scenario("paper", 60.0, 1000.0, Env(gravity="earth", rotation=False), None,
             "Table 2 angle laws played directly (no truth); triaxial gravity, inertial frame"),
    Scenario("rest", 600.0, 100.0, Env(gravity="earth", rotation=True), still,
             "at rest at the launch point on the rotating Earth"),
    Scenario("maneuver", 60.0, 1000.0, Env(gravity="flat", rotation=False), maneuver_default,
             "sinusoidal rates ~1 rad/s, accelerations ~5 m/s^2; flat gravity, inertial frame"),
    Scenario("ascent", 120.0, 1000.0, Env(gravity="earth", rotation=True), Ascent,
             "vertical launch, roll program, pitch-over to 25 deg; 3-5 g; Earth gravity, rotation"),
    Scenario("cruise", 600.0, 1000.0, Env(gravity="earth", rotation=True), cruise,
             "an aircraft at 200 m/s for 10 min: banked S-turns, light turbulence; Earth gravity, "
             "rotation (the soak's vehicle: it stays within the DBC's position range)"),
    Scenario("vibration", 30.0, 1000.0, Env(gravity="flat", rotation=False), vibration,
             "5-20 Hz angular (10 Hz cone) and linear vibration with sculling content"),
    Scenario("table", 41.0, 1000.0, Env(gravity="flat", rotation=False), lambda: _tilts()[0],
             "calibration table: 14 static tilts with smooth moves (the whole program, 13 runs "
             "of spins, pairs, 0.5-20 Hz oscillations and tilts: sim/table.py, make calibrate)"),
]}
# Rest scenarios for self-alignment (issue 14; sim/rest_scenarios.py, docs/alignment.md); kept
# out of SCENARIOS so that the accuracy report's default set does not change.
REST_SCENARIOS: dict[str, Scenario] = {c.name: Scenario(
    c.name, 300.0, 1000.0, c.env(), c.trajectory,
    f"at rest, pose (pitch, yaw, roll) {c.pose_deg} deg, at {c.lat_deg} N {c.lon_deg} E, "
    f"azimuth {c.az_deg} deg" + ("; parked-vehicle sway 0.05 deg at 0.5-2 Hz" if c.sway else ""))
    for c in REST_CASES.values()}


def paper_log(duration_s: float, rate_hz: float) -> AngleLog:
    t = np.arange(round(duration_s * rate_hz) + 1) / rate_hz
    law = {k: a * np.sin(w * t) for k, (a, w) in PAPER_LAWS.items()}
    return AngleLog(t=t, beta=np.column_stack([law["beta_x"], law["beta_y"], law["beta_z"]]),
                    phi=np.column_stack([law["phi_x"], law["phi_y"], law["phi_z"]]))


def scenario_log(sc: Scenario, rate_hz: float | None = None, duration_s: float | None = None,
                 errors: SensorErrors | None = None, params: Params | None = None) -> AngleLog:
    """The angles of the scenario (integrated instrument dynamics, or the paper's laws)."""
    rate = rate_hz or sc.rate_hz
    dur = duration_s or sc.duration_s
    if sc.make is None:
        return paper_log(dur, rate)
    return simulate(sc.make(), params or Params(), dur, rate_hz=rate, env=sc.env, errors=errors)
