"""Instrument parameters of docs/conventions.md (Table 1 of the paper plus the assumed values)."""

from __future__ import annotations

import re
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

G0_MPS2 = 9.80665


def _vec(*v: float) -> np.ndarray:
    return np.array(v, dtype=float)


@dataclass
class Params:
    """Per-instrument parameters, index = instrument number - 1, SI units."""

    Q: np.ndarray = field(default_factory=lambda: _vec(4.3e-5, 4.8e-5, 5.85e-5))  # kg m^2
    H: np.ndarray = field(default_factory=lambda: _vec(0.237, 0.237, 0.237))  # kg m^2/s
    C: np.ndarray = field(default_factory=lambda: _vec(2.8, 2.8, 2.8))  # N m/rad
    B: np.ndarray = field(default_factory=lambda: _vec(3.9e-5, 4.4e-5, 5.3e-5))  # kg m^2
    b: np.ndarray = field(default_factory=lambda: _vec(1.25e-2, 1.33e-2, 1.46e-2))  # N m s/rad
    m: np.ndarray = field(default_factory=lambda: _vec(30e-3, 30e-3, 30e-3))  # kg
    L: np.ndarray = field(default_factory=lambda: _vec(12e-3, 12e-3, 12e-3))  # m
    ky: np.ndarray = field(default_factory=lambda: _vec(15.6e-3, 15.6e-3, 15.6e-3))  # N m/rad
    I: np.ndarray = field(default_factory=lambda: _vec(4.4e-6, 4.6e-6, 4.8e-6))
    kd: np.ndarray = field(default_factory=lambda: _vec(3.7e-4, 3.8e-4, 3.9e-4))  # N m s/rad
    Qco: np.ndarray = field(default_factory=lambda: _vec(0.0, 0.0, 0.0))  # N m

    def write(self, path: Path, terms: InstrumentTerms | None = None,
              instrument_terms: bool = True) -> None:
        """Write the replay tool's --params format (key = value lines); with `terms` and
        `instrument_terms` also the pickoff/mounting keys of docs/calibration.md (gbias1 ...).
        instrument_terms=False writes the physical keys only (what today's replay accepts)."""
        lines = [f"{f.name}{i + 1} = {float(getattr(self, f.name)[i])!r}" for f in fields(self)
                 for i in range(3)]
        if terms is not None and instrument_terms:
            lines += terms.lines()
        path.write_text("\n".join(lines) + "\n")


@dataclass
class InstrumentTerms:
    """Pickoff and mounting terms per instrument (docs/calibration.md, the contract): the sampled
    angle is (1 + scale) x + bias, and the instrument sees R(mis) v_body, R by Rodrigues from the
    rotation vector mis (rad). Index = instrument number - 1; all zero = the ideal instrument."""

    gbias: np.ndarray = field(default_factory=lambda: np.zeros(3))     # rad
    gscale: np.ndarray = field(default_factory=lambda: np.zeros(3))    # relative
    gmis: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))  # rad, rows = gyro
    abias: np.ndarray = field(default_factory=lambda: np.zeros(3))
    ascale: np.ndarray = field(default_factory=lambda: np.zeros(3))
    amis: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))

    def lines(self) -> list[str]:
        out = []
        for kind in ("g", "a"):
            bias, scale, mis = (getattr(self, kind + n) for n in ("bias", "scale", "mis"))
            for i in range(3):
                out += [f"{kind}bias{i + 1} = {float(bias[i])!r}",
                        f"{kind}scale{i + 1} = {float(scale[i])!r}"]
                out += [f"{kind}mis{i + 1}_{ax} = {float(mis[i, j])!r}"
                        for j, ax in enumerate("xyz")]
        return out

    def plant_draw(self) -> dict[str, np.ndarray]:
        """The same terms in sim.sensors.SensorErrors' drawn layout (gyros 1-3, accels 1-3)."""
        return {"bias": np.concatenate([self.gbias, self.abias]),
                "scale": np.concatenate([self.gscale, self.ascale]),
                "misalign": np.vstack([self.gmis, self.amis])}


def read_params(path: Path) -> tuple[Params, InstrumentTerms]:
    """Parse a --params file (physical and instrument keys); unknown keys are an error."""
    p, terms = Params(), InstrumentTerms()
    for n, raw in enumerate(path.read_text().splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        key, sep, val = (s.strip() for s in line.partition("="))
        try:
            value = float(val)
        except ValueError:
            value = float("nan")
        if not sep or not np.isfinite(value):
            raise ValueError(f"{path}:{n}: not 'key = finite number': {raw!r}")
        m = re.fullmatch(r"([A-Za-z]+?)([123])(?:_([xyz]))?", key)
        name, i, ax = (m.group(1), int(m.group(2)) - 1, m.group(3)) if m else ("", 0, None)
        if ax is None and name in {f.name for f in fields(p)}:
            getattr(p, name)[i] = value
        elif ax is None and name in ("gbias", "gscale", "abias", "ascale"):
            getattr(terms, name)[i] = value
        elif ax is not None and name in ("gmis", "amis"):
            getattr(terms, name)[i, "xyz".index(ax)] = value
        else:
            raise ValueError(f"{path}:{n}: unknown key {key!r}")
    return p, terms


# Instrument i: input axis i, cross axis (i+1)%3, gimbal (angle) axis (i+2)%3 (docs/conventions.md).
AX_IN = np.array([0, 1, 2])
AX_CR = np.array([1, 2, 0])
AX_GIMBAL = np.array([2, 0, 1])
