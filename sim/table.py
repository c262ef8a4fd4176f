"""The calibration table program: a rate table with a tilt fixture, as separate runs.

Each run is a `TableRun`: Euler angles (docs/conventions.md) = start + constant Euler rates
+ harmonics + smooth steps (the tilt moves), with a slow three-axis wobble on every run (so no
quantised angle sits still: `with_wobble`), the table's centre at rest (flat gravity, inertial
frame: the reference rate, angular acceleration and specific force of a table at a fixed place).
`write_runs` simulates the instruments on each run (sim.sensors.simulate, with the pickoff,
mounting and noise errors of `instrument_errors`) and writes the calibration CSV of
sim/calibrate.py: t, reference w, dw, f (body axes), then the raw angles.
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .params import InstrumentTerms, Params
from .sensors import AngleLog, SensorErrors, simulate
from .truth import Env, Harmonic, Trajectory, _harm, _smoothstep, body_inputs

CALIB_HEADER = "t,wx,wy,wz,dwx,dwy,dwz,fx,fy,fz,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z"
TABLE_ENV = Env(gravity="flat", rotation=False)
Step = tuple[float, float, tuple[float, float, float]]  # start s, length s, Euler change rad


@dataclass
class TableRun(Trajectory):
    """Euler angles (pitch, yaw, roll) = e0 + rate t + harmonics + smooth steps; centre at rest."""

    e0: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rate: tuple[float, float, float] = (0.0, 0.0, 0.0)  # Euler rates, rad/s
    harmonics: tuple[list[Harmonic], list[Harmonic], list[Harmonic]] = ([], [], [])
    steps: list[Step] = field(default_factory=list)

    def euler(self, t: np.ndarray, order: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        out = []
        for j in range(3):
            a = _harm(self.harmonics[j], t, order)
            a += (self.e0[j] + self.rate[j] * t) if order == 0 else (
                self.rate[j] if order == 1 else 0.0)
            for t0, length, delta in self.steps:
                a += delta[j] * _smoothstep((t - t0) / length, order) / length**order
            out.append(a)
        return out[0], out[1], out[2]

    def accel_launch(self, t: np.ndarray) -> np.ndarray:
        return np.zeros((np.asarray(t).size, 3))


@dataclass(frozen=True)
class Segment:
    name: str
    run: TableRun
    duration_s: float
    excites: str


def _multisine(rate_amp: float, freqs_hz: list[float]) -> list[Harmonic]:
    """Angle harmonics whose rates each have amplitude rate_amp (rad/s)."""
    return [(rate_amp / (2 * np.pi * f), 2 * np.pi * f, 0.7 * k) for k, f in enumerate(freqs_hz)]


# The wobble on every run (issue 13, item 5's second trap): 1e-6 rad of noise only partly dithers
# a 2^-18 rad quantiser, so an angle that sits still (a constant spin, a dwell, an instrument whose
# inputs are zero) is read with a bias of up to ~0.08 quanta that the fit takes for an offset. A
# slow wobble of 0.03 rad on each Euler angle (incommensurate 0.31/0.43/0.59 Hz, Euler rates of
# 0.06-0.11 rad/s) moves every gyro angle by ~(H/C) 0.1 rad/s ~ 8e-3 rad (~2000 quanta) and every
# accelerometer angle by ~(mL/ky) g 0.03 ~ 7e-3 rad (at least ~7 quanta per half second where its
# input axis is along gravity and the change is second order), so the quantiser error averages
# out over many quanta. It is small against each run's own motion (2.5% of a 4 rad/s spin,
# 1.7 deg of tilt).
WOBBLE_RAD = 0.03
WOBBLE_HZ = (0.31, 0.43, 0.59)


def with_wobble(run: TableRun, amp_rad: float = WOBBLE_RAD) -> TableRun:
    """The run with the slow three-axis wobble added to its Euler angles."""
    wob = [(amp_rad, 2 * np.pi * f, 1.1 * j) for j, f in enumerate(WOBBLE_HZ)]
    harm = tuple([*h, w] for h, w in zip(run.harmonics, wob, strict=True))
    return dataclasses.replace(run, harmonics=harm)


def _tilts() -> tuple[TableRun, float]:
    """14 orientations (6 faces, 8 corners) held 2 s each, 1 s smooth moves between them."""
    q = np.pi / 2
    c, d = np.arctan(1 / np.sqrt(2)), np.pi / 4
    poses = [(0, 0, 0), (q, 0, 0), (-q, 0, 0), (0, 0, q), (0, 0, -q), (0, 0, 2 * q),
             (c, d, d), (c, -d, 3 * d), (-c, d, -d), (-c, -d, -3 * d),
             (c, d, -3 * d), (-c, -d, d), (c, -d, -d), (-c, d, 3 * d)]
    steps, t = [], 2.0
    for a, b in itertools.pairwise(poses):
        steps.append((t, 1.0, tuple(float(y - x) for x, y in zip(a, b, strict=True))))
        t += 3.0
    return TableRun(steps=steps), t


def program(scale: float = 1.0, wobble_rad: float = WOBBLE_RAD) -> list[Segment]:
    """The table program (about 190 s of table time at scale 1; `scale` shortens every run).
    Every run carries the slow wobble of `with_wobble` (0 turns it off)."""
    freqs = [0.5, 1.0, 2.0, 5.0, 10.0, 20.0]
    tilt, tilt_s = _tilts()
    seg = [
        Segment("spin_x", TableRun(rate=(0.0, 0.0, 4.0)), 8.0,
                "constant rate about X: gyro 1 H/C, Q/C via the input rate; Y-Z gravity turning: "
                "accelerometers 2, 3 mL/ky, scale, offsets"),
        Segment("spin_x_neg", TableRun(rate=(0.0, 0.0, -4.0)), 8.0,
                "the same with the sign reversed: separates H/C and scale from the offsets"),
        Segment("spin_y", TableRun(rate=(0.0, 4.0, 0.0)), 8.0,
                "constant rate about Y (vertical): gyro 2 H/C and Q/C, offsets"),
        Segment("spin_y_neg", TableRun(rate=(0.0, -4.0, 0.0)), 8.0, "Y reversed"),
        Segment("spin_z", TableRun(rate=(4.0, 0.0, 0.0)), 8.0,
                "constant rate about Z: gyro 3 H/C; X-Y gravity turning: accelerometers 1, 2"),
        Segment("spin_z_neg", TableRun(rate=(-4.0, 0.0, 0.0)), 8.0, "Z reversed"),
        Segment("spin_xz", TableRun(rate=(2.5, 0.0, 2.5)), 10.0,
                "rates about X and Z together (turning cross rates): H wc sin x and Q terms, "
                "the scale against H/C, misalignment about the gimbal axes"),
        Segment("spin_yx", TableRun(rate=(0.0, 2.5, 2.5)), 10.0, "rates about Y and X together"),
        Segment("spin_zy", TableRun(rate=(2.5, 2.5, 0.0)), 10.0, "rates about Z and Y together"),
        Segment("osc_x", TableRun(harmonics=([], [], _multisine(1.5, freqs))), 20.0,
                "oscillation about X at 0.5-20 Hz: gyro B/C, b/C (x'', x'), angular acceleration"
                " about the gimbal axes: accelerometer I/ky, kd/ky"),
        Segment("osc_y", TableRun(harmonics=([], _multisine(1.5, freqs), [])), 20.0,
                "oscillation about Y at 0.5-20 Hz"),
        Segment("osc_z", TableRun(harmonics=(_multisine(1.5, freqs), [], [])), 20.0,
                "oscillation about Z at 0.5-20 Hz"),
        Segment("tilts", tilt, tilt_s,
                "14 static tilts: every accelerometer's mL/ky, scale, offset and misalignment "
                "against gravity; gyro offsets at zero rate"),
    ]
    if wobble_rad:
        seg = [Segment(s.name, with_wobble(s.run, wobble_rad), s.duration_s,
                       s.excites + "; the wobble sweeps every angle over hundreds of quanta")
               for s in seg]
    if scale != 1.0:
        seg = [Segment(s.name, s.run, max(1.0, s.duration_s * scale), s.excites) for s in seg]
    return seg


def instrument_errors(terms: InstrumentTerms, noise_rad: float, seed: int) -> SensorErrors:
    """SensorErrors carrying exactly these terms (its draw replaced by them)."""
    e = SensorErrors(noise_rad=noise_rad, misalign_rad=1.0 if np.any(
        np.vstack([terms.gmis, terms.amis])) else 0.0, seed=seed)
    e._draw.update(terms.plant_draw(), noise_rng=np.random.default_rng(seed + 1))
    return e


def calib_csv(path: Path, traj: Trajectory, log: AngleLog, env: Env = TABLE_ENV) -> None:
    w, dw, f = body_inputs(traj, log.t, env)
    data = np.column_stack([log.t, w, dw, f, log.beta, log.phi])
    np.savetxt(path, data, delimiter=",", fmt=["%.6f"] + ["%.17g"] * 15, header=CALIB_HEADER,
               comments="")


def write_runs(out_dir: Path, p: Params, terms: InstrumentTerms, noise_rad: float = 1e-6,
               seed: int = 1, rate_hz: float = 1000.0, scale: float = 1.0,
               quantum_rad: float | None = 2.0**-18, warmup_s: float = 1.0,
               wobble_rad: float = WOBBLE_RAD) -> list[Path]:
    """Simulate the table program on one instrument set; one CSV per segment."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for k, s in enumerate(program(scale, wobble_rad)):
        err = instrument_errors(terms, noise_rad, seed + 7919 * k)
        log = simulate(s.run, p, s.duration_s, rate_hz=rate_hz, env=TABLE_ENV, errors=err,
                       quantum_rad=quantum_rad, warmup_s=warmup_s)
        path = out_dir / f"{s.name}.csv"
        calib_csv(path, s.run, log)
        paths.append(path)
    return paths
