"""Rest scenarios for self-alignment (issue 14): a vehicle parked at the launch point in a rest
pose other than level, at several sites and launch azimuths, optionally swaying like a parked
vehicle (small oscillations at 0.5-2 Hz), on the rotating triaxial Earth.

The angles come from the existing plant: `sim.sensors.simulate` for a swaying vehicle; for a
still one the instruments sit in static balance, so the exact balance of `sim.rest.rest_angles`
is the plant's output (tests/alignment/test_align.py checks this against `simulate`), with the same
pickoff-error pipeline as `simulate`: (1 + scale) x + bias + noise, then the 2^-18 rad quantum.
Long integrations are cached under build/align/cache.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .params import Params
from .rest import rest_angles, rest_body_inputs
from .sensors import QUANTUM_RAD, AngleLog, SensorErrors, apply_pickoff, simulate
from .truth import Env, Harmonic, Maneuver, Trajectory, _harm, _smoothstep, maneuver_default

CACHE_DIR = Path(__file__).resolve().parent.parent / "build" / "align" / "cache"


@dataclass
class RestPose(Trajectory):
    """Constant Euler angles (pitch, yaw, roll of docs/conventions.md, rad) plus small harmonic
    sway about them; no translation (a pure rotation about the body origin)."""

    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sway: tuple[list[Harmonic], list[Harmonic], list[Harmonic]] = field(
        default_factory=lambda: ([], [], []))
    vel0: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def euler(self, t: np.ndarray, order: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        return tuple(_harm(s, t, order) + (p if order == 0 else 0.0)  # type: ignore[return-value]
                     for p, s in zip(self.pose, self.sway, strict=True))

    def accel_launch(self, t: np.ndarray) -> np.ndarray:
        return np.zeros((np.asarray(t).size, 3))

    @property
    def swaying(self) -> bool:
        return any(self.sway)


SWAY_AMP_RAD = np.radians(0.05)


def parked_sway(amp_rad: float = SWAY_AMP_RAD) -> tuple[list[Harmonic], list[Harmonic],
                                                        list[Harmonic]]:
    """A parked vehicle rocking on its suspension: 0.5-2 Hz, incommensurate, amp_rad each."""
    tau = 2 * np.pi
    return ([(amp_rad, tau * 0.53, 0.3), (0.5 * amp_rad, tau * 1.7, 1.1)],
            [(0.6 * amp_rad, tau * 0.81, 2.0)],
            [(amp_rad, tau * 1.13, 0.7), (0.5 * amp_rad, tau * 1.97, 2.9)])


@dataclass(frozen=True)
class RestCase:
    name: str
    lat_deg: float
    lon_deg: float
    az_deg: float
    pose_deg: tuple[float, float, float]  # pitch, yaw, roll (docs/conventions.md)
    sway: bool = False

    def env(self) -> Env:
        return Env(gravity="earth", rotation=True, lat_deg=self.lat_deg, lon_deg=self.lon_deg,
                   az_deg=self.az_deg)

    def trajectory(self) -> RestPose:
        return RestPose(pose=tuple(np.radians(self.pose_deg)),  # type: ignore[arg-type]
                        sway=parked_sway() if self.sway else ([], [], []))


REST_CASES: dict[str, RestCase] = {c.name: c for c in [
    RestCase("rest-kharkiv", 50.0, 36.25, 0.0, (3.0, 0.0, -2.0)),
    RestCase("rest-kharkiv-az", 50.0, 36.25, 30.0, (-1.5, 25.0, 4.0)),
    RestCase("rest-equator", 0.5, -60.0, 90.0, (2.0, -40.0, 1.0)),
    RestCase("rest-north", 68.0, 20.0, 200.0, (0.5, 10.0, -6.0)),
    RestCase("rest-south", -35.0, 150.0, -45.0, (5.0, 60.0, 2.5)),
    RestCase("rest-sway", 45.0, 10.0, 15.0, (2.0, 20.0, -1.0), sway=True),
]}




def _to_instruments(log: AngleLog) -> np.ndarray:
    """(N, 6) in instrument order: gyros measure beta_Z, beta_X, beta_Y; accels phi_Z, X, Y."""
    return np.column_stack([log.beta[:, [2, 0, 1]], log.phi[:, [2, 0, 1]]])


def _from_instruments(t: np.ndarray, xs: np.ndarray) -> AngleLog:
    return AngleLog(t=t, beta=xs[:, [1, 2, 0]], phi=xs[:, [4, 5, 3]])


def exact_angles(case: RestCase, duration_s: float, rate_hz: float = 1000.0,
                 params: Params | None = None) -> AngleLog:
    """Unquantised, error-free angles: the static balance (still) or the integrated plant."""
    n = round(duration_s * rate_hz) + 1
    t = np.arange(n) / rate_hz
    if not case.sway:
        lat, lon, az = np.radians([case.lat_deg, case.lon_deg, case.az_deg])
        w, f = rest_body_inputs(lat, lon, 0.0, az, tuple(np.radians(case.pose_deg)))
        beta, phi = rest_angles(w, f, params)
        return AngleLog(t=t, beta=np.tile(beta, (n, 1)), phi=np.tile(phi, (n, 1)))
    key = hashlib.sha1(repr((case, duration_s, rate_hz, params)).encode()).hexdigest()[:16]
    path = CACHE_DIR / f"{case.name}-{key}.npz"
    if path.is_file():
        z = np.load(path)
        return AngleLog(t=z["t"], beta=z["beta"], phi=z["phi"])
    log = simulate(case.trajectory(), params or Params(), duration_s, rate_hz=rate_hz,
                   quantum_rad=None, env=case.env(), errors=None)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, t=log.t, beta=log.beta, phi=log.phi)
    return log


def rest_case_log(case: RestCase, duration_s: float, rate_hz: float = 1000.0,
                  noise_rad: float = 0.0, seed: int = 1,
                  quantum_rad: float | None = QUANTUM_RAD) -> AngleLog:
    """The angles of a rest case with white pickoff noise (1-sigma, 0 = off) and the quantum."""
    exact = exact_angles(case, duration_s, rate_hz)
    errors = SensorErrors(noise_rad=noise_rad, seed=seed) if noise_rad else None
    return _from_instruments(exact.t, apply_pickoff(_to_instruments(exact), errors, quantum_rad))


# --------------------------------------------------------------------------------------------
# a rest segment followed by the maneuver (the HIL's align run: sins_replay --align, the node's
# ALIGN; sim/hil.py)
# --------------------------------------------------------------------------------------------

@dataclass
class RestThenManeuver(Trajectory):
    """`rest` (pose and sway) throughout; from `t0_s` the maneuver's harmonics (attitude and
    launch-frame acceleration, started from rest: its vel0 dropped) faded in by a quintic
    smoothstep over `ramp_s`, so that rate and acceleration stay continuous."""

    rest: RestPose = field(default_factory=RestPose)
    maneuver: Maneuver = field(default_factory=maneuver_default)
    t0_s: float = 60.0
    ramp_s: float = 2.0
    vel0: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def _s(self, t: np.ndarray, order: int) -> np.ndarray:
        return _smoothstep((t - self.t0_s) / self.ramp_s, order) / self.ramp_s**order

    def euler(self, t: np.ndarray, order: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        r = self.rest.euler(t, order)
        h = [self.maneuver.euler(t - self.t0_s, k) for k in range(order + 1)]
        s = [self._s(t, k) for k in range(order + 1)]
        binom = {0: (1,), 1: (1, 1), 2: (1, 2, 1)}[order]  # Leibniz: (s h)^(n)
        return tuple(r[a] + sum(c * s[order - k] * h[k][a]  # type: ignore[misc]
                                for k, c in enumerate(binom)) for a in range(3))

    def accel_launch(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return self._s(t, 0)[:, None] * self.maneuver.accel_launch(t - self.t0_s)


REST_MANEUVER_CASE = REST_CASES["rest-sway"]  # 45 N, azimuth 15 deg, swaying (dither)


def rest_then_maneuver(rest_s: float) -> RestThenManeuver:
    """The parked, swaying vehicle of rest-sway for rest_s, then the maneuver."""
    return RestThenManeuver(rest=REST_MANEUVER_CASE.trajectory(), t0_s=rest_s)
