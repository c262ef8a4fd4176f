"""Motion definition files: a trajectory as a list of segments, for users who do not write Python
(in the spirit of gnss-ins-sim's motion_def and PSINS's trajectory segments).

    python -m sim.motion examples/motion.yaml --out build/motion [--rate HZ] [--noise RAD]
    python -m sim.motion examples/motion.csv --check

A file is a YAML list of mappings or a CSV file with one segment per line, `kind,duration` then
`key=value` cells (`#` comments and blank lines are skipped):

    start, 0, speed=20, gravity=flat        # optional first line: initial state and environment
    accel, 5, accel=2                       # along-track acceleration, m/s^2
    turn, 10, angle=90, bank=20             # heading change (deg, + to the right), bank (deg)
    pitch, 4, angle=10                      # climb (+) or pitch-over (-), deg
    oscillation, 6, axis=roll, amplitude=2, freq=1.5
    rate, 3, heading_rate=-5, roll_rate=10  # constant rates, deg/s (also pitch_rate, accel)
    cruise, 5                               # hold: no rates, constant speed
    rest, 2                                 # at rest (the speed must be zero)

The vehicle moves along its body X axis (no sideslip) at the speed the segments' along-track
accelerations give. Its attitude is a heading (about the launch vertical YC, + to the right:
from XC towards ZC, i.e. from north towards east at azimuth 0), a pitch (nose up +) and a roll
(right wing down +), applied in that order (aerospace Z-Y-X in the launch frame; the truth file
and the replay's initial attitude carry the pitch/yaw/roll of docs/conventions.md computed from
it). Each segment's commands start with a smooth (C2, quintic) ramp of `ramp` seconds (default
0.5, set on `start`; every segment lasts at least that), so that rates stay continuous and
angular accelerations finite, and every segment's totals hold exactly: `turn` changes the heading
by `angle`, `pitch` (alias `climb`, `pitch-over`) the pitch by `angle`, `accel` the speed by
accel x duration, `rate` each angle by rate x duration (the last segment's ramp-down is cut by
the end of the file). `turn` banks by `bank` over its first quarter and back over its last;
`oscillation` adds amplitude sin(2 pi freq t) to one angle (heading, pitch or roll) under a
smooth envelope. Every error names the file's line.

start keys: heading, pitch, roll (deg), speed (m/s), ramp (s), gravity (flat|earth; default flat),
rotation (on|off), lat, lon (deg, geocentric), alt (m), azimuth (deg): the launch point (Env).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from .truth import Env, Trajectory, _smoothstep

ANGLE_KEYS = ("heading", "pitch", "roll")  # the channels, in this order
ENV_KEYS = {"gravity", "rotation", "lat", "lon", "alt", "azimuth"}
START_KEYS = {"heading", "pitch", "roll", "speed", "ramp"} | ENV_KEYS
KEYS: dict[str, tuple[set[str], set[str]]] = {  # kind: (required, optional) beside duration
    "rest": (set(), set()),
    "cruise": (set(), set()),
    "rate": (set(), {"heading_rate", "pitch_rate", "roll_rate", "accel"}),
    "accel": ({"accel"}, set()),
    "turn": ({"angle"}, {"bank"}),
    "pitch": ({"angle"}, set()),
    "oscillation": ({"axis", "amplitude", "freq"}, set()),
}
ALIASES = {"climb": "pitch", "pitch-over": "pitch", "pitchover": "pitch", "hold": "cruise",
           "acceleration": "accel", "oscillate": "oscillation"}


class MotionError(ValueError):
    """A motion file that cannot be flown; the message names the file and line."""


def _ramp_integral(x: np.ndarray) -> np.ndarray:
    """int_0^x S: 0 below 0, 2.5x^4 - 3x^5 + x^6 on [0, 1], x - 1/2 above (S the smoothstep)."""
    xc = np.clip(x, 0.0, 1.0)
    inner = xc**4 * (2.5 - 3.0 * xc + xc**2)
    return np.where(x >= 1.0, x - 0.5, inner)


@dataclass
class _Channel:
    """One quantity (an Euler angle, or the speed) as a base value plus smoothed rate steps
    (integrated), smoothed steps of the value itself, and enveloped oscillations."""

    base: float = 0.0
    rate_steps: list[tuple[float, float, float]] = field(default_factory=list)  # t, delta, tau
    steps: list[tuple[float, float, float]] = field(default_factory=list)       # t, delta, tau
    oscillations: list[tuple[float, float, float, float, float]] = field(default_factory=list)

    def eval(self, t: np.ndarray, order: int) -> np.ndarray:
        out = np.full_like(t, self.base if order == 0 else 0.0, dtype=float)
        for tk, d, tau in self.rate_steps:
            x = (t - tk) / tau
            out += d * (tau * _ramp_integral(x) if order == 0
                        else _smoothstep(x, order - 1) / tau ** (order - 1))
        for tk, d, tau in self.steps:
            out += d * _smoothstep((t - tk) / tau, order) / tau**order
        for t0, dur, amp, w, tau in self.oscillations:
            s = t - t0
            s1, s2 = s / tau, (dur - s) / tau
            e = [_smoothstep(s1, 0) * _smoothstep(s2, 0)]
            e.append((_smoothstep(s1, 1) * _smoothstep(s2, 0)
                      - _smoothstep(s1, 0) * _smoothstep(s2, 1)) / tau)
            e.append((_smoothstep(s1, 2) * _smoothstep(s2, 0)
                      - 2 * _smoothstep(s1, 1) * _smoothstep(s2, 1)
                      + _smoothstep(s1, 0) * _smoothstep(s2, 2)) / tau**2)
            sn, cs = np.sin(w * s), np.cos(w * s)
            if order == 0:
                out += amp * sn * e[0]
            elif order == 1:
                out += amp * (w * cs * e[0] + sn * e[1])
            else:
                out += amp * (-w * w * sn * e[0] + 2 * w * cs * e[1] + sn * e[2])
        return out


def _rx(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, s], -1),
                     np.stack([z, -s, c], -1)], -2)


def _rz(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, s, z], -1), np.stack([-s, c, z], -1),
                     np.stack([z, z, o], -1)], -2)


def _ry(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, -s], -1), np.stack([z, o, z], -1),
                     np.stack([s, z, c], -1)], -2)


class SegmentTrajectory(Trajectory):
    """A trajectory made of segments: heading, pitch, roll and the along-body-X speed, all C2.

    The attitude uses the aerospace order in the launch frame, M = Rx(roll) Rz(pitch)
    Ry(-heading): the heading turns about the launch vertical YC (+ to the right, from XC
    towards ZC), the pitch about the new starboard axis, the roll about body X; singular only
    at +-90 deg of pitch. `euler` gives the angles of docs/conventions.md (M = Rx(gamma)
    Ry(psi) Rz(theta)) extracted from M, for the truth file and the replay's initial attitude.
    """

    def __init__(self, angles: list[_Channel], speed: _Channel, duration_s: float) -> None:
        self.angles, self.speed, self.duration_s = angles, speed, duration_s
        self.vel0 = tuple(float(x) for x in self.velocity_launch(np.zeros(1))[0])

    def hpr(self, t: np.ndarray, order: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Heading, pitch, roll (rad) of the motion file and their time derivatives."""
        t = np.asarray(t, dtype=float)
        h, p, r = (c.eval(t, order) for c in self.angles)
        return h, p, r

    def M(self, t: np.ndarray) -> np.ndarray:
        h, p, r = self.hpr(t)
        return _rx(r) @ _rz(p) @ _ry(-h)

    def euler(self, t: np.ndarray, order: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pitch theta, yaw psi, roll gamma of docs/conventions.md (order 0 only)."""
        if order != 0:
            raise NotImplementedError("SegmentTrajectory gives its rates through omega_body")
        M = self.M(t)
        psi = -np.arcsin(np.clip(M[:, 0, 2], -1.0, 1.0))
        return np.arctan2(M[:, 0, 1], M[:, 0, 0]), psi, np.arctan2(M[:, 1, 2], M[:, 2, 2])

    def omega_body(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """omega = r' e_x + Rx(r) (p' e_z) + Rx(r) Rz(p) (-h' e_y) and its derivative, using
        d/dt (R(a) v) = -a' e x (R v) + R v' for each frame rotation R about the axis e."""
        t = np.asarray(t, dtype=float)
        _, p, r = self.hpr(t)
        h1, p1, r1 = self.hpr(t, 1)
        h2, p2, r2 = self.hpr(t, 2)
        z = np.zeros_like(t)
        ex = np.stack([np.ones_like(t), z, z], -1)
        ez = np.stack([z, z, np.ones_like(t)], -1)
        Rx, Rz = _rx(r), _rz(p)
        a, da = p1[:, None] * ez, p2[:, None] * ez                      # pitch rate, e_z
        b = np.stack([z, -h1, z], -1)                                   # heading rate, -e_y
        db = np.stack([z, -h2, z], -1)
        mv = lambda m, v: np.einsum("nij,nj->ni", m, v)  # noqa: E731
        Rx_a, Rz_b = mv(Rx, a), mv(Rz, b)
        Rx_Rz_b = mv(Rx, Rz_b)
        w = r1[:, None] * ex + Rx_a + Rx_Rz_b
        dw = (r2[:, None] * ex - r1[:, None] * np.cross(ex, Rx_a) + mv(Rx, da)
              - r1[:, None] * np.cross(ex, Rx_Rz_b)
              + mv(Rx, -p1[:, None] * np.cross(ez, Rz_b) + mv(Rz, db)))
        return w, dw

    def velocity_launch(self, t: np.ndarray) -> np.ndarray:
        """V = v X_body: body X in launch axes is the first row of M."""
        t = np.asarray(t, dtype=float)
        return self.speed.eval(t, 0)[:, None] * self.M(t)[:, 0, :]

    def accel_launch(self, t: np.ndarray) -> np.ndarray:
        """dV/dt = v' X_body + v M^T (omega x e_x), dM^T/dt = M^T [omega x]."""
        t = np.asarray(t, dtype=float)
        M = self.M(t)
        w, _ = self.omega_body(t)
        turn = np.stack([np.zeros_like(t), w[:, 2], -w[:, 1]], -1)  # omega x e_x, body axes
        return (self.speed.eval(t, 1)[:, None] * M[:, 0, :]
                + self.speed.eval(t, 0)[:, None] * np.einsum("nji,nj->ni", M, turn))


@dataclass
class Motion:
    """A parsed motion file: the trajectory, its environment and its length."""

    trajectory: SegmentTrajectory
    env: Env
    duration_s: float
    segments: int


# ---- parsing -------------------------------------------------------------------------------

Row = tuple[int, str, dict[str, str | float]]  # line, kind, values (duration among them)


def _read_csv(text: str) -> list[Row]:
    rows: list[Row] = []
    for line_no, line in enumerate(text.splitlines(), start=1):
        body = line.split("#", 1)[0].strip()
        if not body:
            continue
        cells = [c.strip() for c in next(csv.reader([body]))]
        if len(cells) < 2 and cells[0].lower() != "start":
            raise MotionError(f"line {line_no}: expected `kind,duration[,key=value...]`, "
                              f"got {line.strip()!r}")
        values: dict[str, str | float] = {}
        if len(cells) > 1 and cells[1] != "":
            values["duration"] = cells[1]
        for cell in cells[2:]:
            if not cell:
                continue
            key, sep, val = cell.partition("=")
            if not sep or not key.strip():
                raise MotionError(f"line {line_no}: cell {cell!r} is not key=value")
            values[key.strip().lower()] = val.strip()
        rows.append((line_no, cells[0].lower(), values))
    return rows


def _read_yaml(text: str) -> list[Row]:
    import yaml

    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else "YAML"
        raise MotionError(f"{where}: {getattr(exc, 'problem', None) or exc}") from None
    if data is None:
        return []
    if not isinstance(data, list) or not isinstance(node, yaml.SequenceNode):
        raise MotionError("line 1: a motion file is a YAML list of segments (- kind: ...)")
    rows: list[Row] = []
    for item, item_node in zip(data, node.value, strict=True):
        line_no = item_node.start_mark.line + 1
        if not isinstance(item, dict):
            raise MotionError(f"line {line_no}: a segment is a mapping (kind: ..., duration: ...)")
        values = {str(k).lower(): v for k, v in item.items()}
        kind = values.pop("kind", None)
        if kind is None:
            raise MotionError(f"line {line_no}: the segment has no `kind`")
        rows.append((line_no, str(kind).lower(), values))
    return rows


def _number(line_no: int, key: str, value: object) -> float:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise MotionError(f"line {line_no}: {key} = {value!r} is not a number") from None
    if not math.isfinite(x):
        raise MotionError(f"line {line_no}: {key} = {value!r} is not finite")
    return x


def _env(line_no: int, values: dict[str, str | float]) -> Env:
    env = Env()
    if "gravity" in values:
        g = str(values["gravity"]).lower()
        if g not in ("flat", "earth"):
            raise MotionError(f"line {line_no}: gravity = {g!r}: flat or earth")
        env.gravity = g
    if "rotation" in values:
        r = values["rotation"]
        r = {"on": True, "off": False, "true": True, "false": False}.get(str(r).lower(), r)
        if not isinstance(r, bool):
            raise MotionError(f"line {line_no}: rotation = {values['rotation']!r}: on or off")
        env.rotation = r
    for key, attr in (("lat", "lat_deg"), ("lon", "lon_deg"), ("alt", "alt_m"),
                      ("azimuth", "az_deg")):
        if key in values:
            setattr(env, attr, _number(line_no, key, values[key]))
    if abs(env.lat_deg) > 90.0:
        raise MotionError(f"line {line_no}: lat = {env.lat_deg} is outside [-90, 90]")
    return env


def build(rows: list[Row], rate_hz: float | None = None, name: str = "motion") -> Motion:
    """Validate the segments and build the trajectory. `rate_hz`, if given, also checks that
    every oscillation is well below the Nyquist rate (a quarter of the sample rate)."""
    try:
        return _build(rows, rate_hz, name)
    except MotionError as exc:
        if str(exc).startswith(f"{name}, "):
            raise
        raise MotionError(f"{name}, {exc}") from None


def _build(rows: list[Row], rate_hz: float | None, name: str) -> Motion:
    angles = [_Channel() for _ in ANGLE_KEYS]
    speed = _Channel()
    env, ramp = Env(gravity="flat"), 0.5
    t0, v_nom = 0.0, 0.0
    rates = {"heading_rate": 0.0, "pitch_rate": 0.0, "roll_rate": 0.0, "accel": 0.0}
    n_seg = 0
    for index, (line_no, kind_raw, values) in enumerate(rows):
        kind = ALIASES.get(kind_raw, kind_raw)
        if kind == "start":
            if index != 0:
                raise MotionError(f"{name}, line {line_no}: `start` must be the first segment")
            unknown = set(values) - START_KEYS - {"duration"}
            if unknown:
                raise MotionError(f"{name}, line {line_no}: start: unknown key(s) "
                                  f"{', '.join(sorted(unknown))} (known: "
                                  f"{', '.join(sorted(START_KEYS))})")
            try:
                env = _env(line_no, values)
            except MotionError as exc:
                raise MotionError(f"{name}, {exc}") from None
            for ch, key in zip(angles, ANGLE_KEYS, strict=True):
                ch.base = math.radians(_number(line_no, key, values.get(key, 0.0)))
            v_nom = speed.base = _number(line_no, "speed", values.get("speed", 0.0))
            ramp = _number(line_no, "ramp", values.get("ramp", ramp))
            if v_nom < 0.0 or ramp <= 0.0:
                raise MotionError(f"{name}, line {line_no}: speed must be >= 0 and ramp > 0 "
                                  f"(speed {v_nom}, ramp {ramp})")
            continue
        if kind not in KEYS:
            raise MotionError(f"{name}, line {line_no}: unknown segment kind {kind_raw!r} "
                              f"(known: start, {', '.join(KEYS)})")
        required, optional = KEYS[kind]
        if "duration" not in values:
            raise MotionError(f"{name}, line {line_no}: {kind}: no duration")
        dur = _number(line_no, "duration", values["duration"])
        if dur < ramp:
            raise MotionError(f"{name}, line {line_no}: {kind}: duration {dur:g} s is shorter "
                              f"than the ramp ({ramp:g} s)")
        given = set(values) - {"duration"}
        if given - required - optional:
            raise MotionError(f"{name}, line {line_no}: {kind}: unknown key(s) "
                              f"{', '.join(sorted(given - required - optional))} (known: "
                              f"{', '.join(sorted(required | optional)) or 'none'})")
        if required - given:
            raise MotionError(f"{name}, line {line_no}: {kind}: missing "
                              f"{', '.join(sorted(required - given))}")
        num = {k: _number(line_no, k, v) for k, v in values.items()
               if k not in ("duration", "axis")}
        new = dict.fromkeys(rates, 0.0)
        if kind == "rate":
            new.update({k: num.get(k, 0.0) for k in rates})
        elif kind == "accel":
            new["accel"] = num["accel"]
        elif kind == "turn":
            new["heading_rate"] = num["angle"] / dur
            bank = math.radians(num.get("bank", 0.0))
            if abs(bank) >= math.pi / 2:
                raise MotionError(f"{name}, line {line_no}: turn: bank {num['bank']:g} deg "
                                  f"must be within +-90 deg")
            if bank:
                tb = dur / 4.0
                angles[2].steps += [(t0, bank, tb), (t0 + dur - tb, -bank, tb)]
        elif kind == "pitch":
            new["pitch_rate"] = num["angle"] / dur
        elif kind == "oscillation":
            axis = {"yaw": "heading"}.get(str(values["axis"]).lower(), str(values["axis"]).lower())
            if axis not in ANGLE_KEYS:
                raise MotionError(f"{name}, line {line_no}: oscillation: axis = {axis!r}: "
                                  f"heading (yaw), pitch or roll")
            freq, amp = num["freq"], math.radians(num["amplitude"])
            if freq <= 0.0:
                raise MotionError(f"{name}, line {line_no}: oscillation: freq must be > 0")
            if rate_hz is not None and freq > rate_hz / 4.0:
                raise MotionError(f"{name}, line {line_no}: oscillation: freq {freq:g} Hz is "
                                  f"above a quarter of the {rate_hz:g} Hz sample rate")
            angles[ANGLE_KEYS.index(axis)].oscillations.append(
                (t0, dur, amp, 2.0 * math.pi * freq, min(ramp, dur / 4.0)))
        if kind == "rest" and abs(v_nom) > 1e-9:
            raise MotionError(f"{name}, line {line_no}: rest: the speed is {v_nom:g} m/s here; "
                              f"decelerate first (accel) or use cruise")
        v_end = v_nom + new["accel"] * dur
        if v_end < -1e-9:
            raise MotionError(f"{name}, line {line_no}: {kind}: the speed would reach "
                              f"{v_end:g} m/s (the vehicle moves forward only)")
        for key, ch in (("heading_rate", angles[0]), ("pitch_rate", angles[1]),
                        ("roll_rate", angles[2]), ("accel", speed)):
            d = new[key] - rates[key]
            if d:
                ch.rate_steps.append((t0, math.radians(d) if key != "accel" else d, ramp))
        rates, v_nom, t0, n_seg = new, v_end, t0 + dur, n_seg + 1
    if n_seg == 0:
        raise MotionError(f"{name}: no segments")
    return Motion(SegmentTrajectory(angles, speed, t0), env, t0, n_seg)


def load(path: Path, rate_hz: float | None = None) -> Motion:
    """Read and validate a motion file (.yaml/.yml: YAML; anything else: CSV)."""
    text = Path(path).read_text()
    try:
        rows = _read_yaml(text) if Path(path).suffix.lower() in (".yaml", ".yml") \
            else _read_csv(text)
    except MotionError as exc:
        raise MotionError(f"{path}, {exc}") from None
    return build(rows, rate_hz=rate_hz, name=str(path))


def main(argv: list[str] | None = None) -> int:
    from .api import instruments
    from .csvio import angles_csv, truth_csv
    from .evaluate import replay_initial_options
    from .gen import replay_hint
    from .sensors import SensorErrors

    ap = argparse.ArgumentParser(prog="sins-motion", description=__doc__.splitlines()[0],
                                 epilog="File format: see `python -m pydoc sim.motion`.")
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    ap.add_argument("file", type=Path, help="motion file (.yaml, .yml or CSV)")
    ap.add_argument("--out", type=Path, default=Path("build/motion"))
    ap.add_argument("--rate", type=float, default=1000.0, help="sample rate, Hz (1000)")
    ap.add_argument("--noise", type=float, default=0.0, help="white angle noise, rad (1 sigma)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--check", action="store_true", help="validate only")
    args = ap.parse_args(argv)
    if not args.rate > 0.0:
        ap.error(f"--rate {args.rate}: must be > 0")
    try:
        motion = load(args.file, rate_hz=args.rate)
    except (MotionError, OSError) as exc:
        print(f"sins-motion: {exc}", file=sys.stderr)
        return 2
    if args.check:
        print(f"{args.file}: {motion.segments} segments, {motion.duration_s:g} s: OK")
        return 0
    errors = SensorErrors(noise_rad=args.noise, seed=args.seed) if args.noise else None
    log = instruments(motion.trajectory, motion.duration_s, args.rate, motion.env, errors=errors)
    args.out.mkdir(parents=True, exist_ok=True)
    stem = args.file.stem
    angles = args.out / f"{stem}_angles.csv"
    angles.write_text(angles_csv(log))
    (args.out / f"{stem}_truth.csv").write_text(truth_csv(motion.trajectory, motion.env, log.t))
    options = motion.env.replay_options() + replay_initial_options(motion.trajectory)
    print(f"wrote {angles} and {stem}_truth.csv ({log.t.size} rows); replay with:\n"
          f"  {replay_hint(angles, options)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
