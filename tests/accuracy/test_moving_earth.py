"""Acceptance: a moving vehicle on the rotating triaxial Earth, judged against the plant's truth.

The first 20 s of the `ascent` (vertical launch, roll program, pitch-over; 3-5 g) and `cruise`
(200 m/s, banked S-turns) scenarios: the plant (sim/truth.py, sim/sensors.py) integrates eq.
(1)-(2) by RK4 at 10 kHz from an analytic trajectory, with the Earth's gravity and rotation;
`sins_replay --gravity earth --earth-rotation on` (dynamic model) must follow the truth in
position, velocity and attitude. The angles are not quantised (quantum_rad=None, written with 17
digits): the 2^-18 rad quantum through the second difference costs 0.2 m in 20 s and would hide
the navigation equations, so the errors left are those of the core's discretisation and real
type, and the Earth terms (frame rotation, Coriolis, centrifugal, triaxial gravity) are visible.

Bounds: 5x the error measured on the reference commit 7c53dfa (MEASURED below), per scenario
and build. What they must catch, e.g. the frame rotation of the velocity increment with h in
place of h/2 (sins.c, nav_update): an extra h/2 |w_ie x dv| per step, |dv| = |f| h, i.e. an
acceleration error h/2 W |f| = 0.5e-3 * 7.29e-5 * 40 m/s^2 = 1.5e-6 m/s^2 on the ascent, whose
position error after 20 s is 1.5e-6 * 20^2 / 2 = 2.9e-4 m: 8x the double bound (3.8e-5 m).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np
import pytest

from sim.evaluate import error_series, run_replay
from sim.params import Params
from sim.scenarios import SCENARIOS
from sim.sensors import AngleLog, simulate

ROOT = Path(__file__).resolve().parents[2]
DURATION_S = 20.0
RATE_HZ = 1000.0

# Measured on 7c53dfa (20 s, dynamic model): max position error (m), max velocity error (m/s),
# max attitude error (deg) over the run.
MEASURED = {
    ("ascent", "double"): (7.55e-6, 1.11e-6, 5.46e-7),
    ("ascent", "float"): (9.19e-5, 2.23e-5, 1.78e-5),
    ("ascent", "fixed"): (2.32e-4, 3.89e-5, 9.9e-6),
    ("cruise", "double"): (1.12e-6, 3.49e-8, 5.2e-10),
    ("cruise", "float"): (3.14e-4, 1.77e-5, 6.61e-6),
    ("cruise", "fixed"): (1.76e-4, 2.64e-5, 1.5e-5),
}
MARGIN = 5.0  # the bound: 5x measured (another compiler or libm moves the last digits only)
# The fixed build's position: 1.25x measured. Its core is integer only (no libm, bit for bit the
# same on the host and the Cortex-M3, tests/mcu), and the plant's angles reach it rounded to
# 2^-28 rad, far above their ulp variation between platforms, so its error is reproducible; its
# format error (2.3e-4 m) is of the size of the h-for-h/2 frame rotation above (2.9e-4 m), which
# 5x would hide (measured with it: 3.2e-4 m ascent, 2.2e-4 m cruise).
FIXED_POS_MARGIN = 1.25


def _cache_dir() -> Path:
    return Path(os.environ.get("SINS_TEST_CACHE", ROOT / "build" / "test-cache"))


def _sim_key(name: str) -> str:
    """The angle log depends on the plant's sources and the cut; a changed plant regenerates."""
    h = hashlib.sha256(f"{name} {DURATION_S} {RATE_HZ}".encode())
    for p in sorted((ROOT / "sim").glob("*.py")):
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def _angles(name: str) -> AngleLog:
    sc = SCENARIOS[name]
    path = _cache_dir() / f"moving_{name}_{_sim_key(name)}.npz"
    if path.exists():
        z = np.load(path)
        return AngleLog(t=z["t"], beta=z["beta"], phi=z["phi"])
    log = simulate(sc.make(), Params(), DURATION_S, rate_hz=RATE_HZ, env=sc.env, quantum_rad=None)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.npz")
    np.savez(tmp, t=log.t, beta=log.beta, phi=log.phi)
    tmp.replace(path)
    return log


@pytest.fixture(scope="session")
def moving_logs() -> dict[str, AngleLog]:
    return {name: _angles(name) for name in ("ascent", "cruise")}


@pytest.mark.parametrize("build", ["double", "float", "fixed"])
@pytest.mark.parametrize("name", ["ascent", "cruise"])
def test_moving_vehicle_on_rotating_earth(replay_bins: dict[str, Path],
                                          moving_logs: dict[str, AngleLog],
                                          name: str, build: str) -> None:
    sc = SCENARIOS[name]
    assert sc.env.gravity == "earth" and sc.env.rotation
    traj = sc.make()
    sol = run_replay(replay_bins[build], moving_logs[name], traj, "dynamic",
                     sc.env.replay_options())
    e = error_series(sol, traj, sc.env)
    pos, vel, att = float(e["pos"].max()), float(e["vel"].max()), float(np.degrees(e["att"].max()))
    print(f"{name} {build}: pos {pos:.3g} m, vel {vel:.3g} m/s, att {att:.3g} deg")
    assert e["t"].size == round(DURATION_S * RATE_HZ) + 1
    # the vehicle moves: the Earth terms act on a velocity of tens to hundreds of m/s
    assert float(np.abs(traj.velocity_launch(e["t"])).max()) > 50.0
    mp, mv, ma = MEASURED[(name, build)]
    assert pos <= (FIXED_POS_MARGIN if build == "fixed" else MARGIN) * mp
    assert vel <= MARGIN * mv
    assert att <= MARGIN * ma
