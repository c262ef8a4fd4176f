"""Instrument parameters of docs/conventions.md (Table 1 of the paper plus the assumed values)."""

from __future__ import annotations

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

    def write(self, path: Path) -> None:
        """Write the replay tool's --params format (key = value lines)."""
        lines = [f"{f.name}{i + 1} = {getattr(self, f.name)[i]!r}" for f in fields(self)
                 for i in range(3)]
        path.write_text("\n".join(lines) + "\n")


# Instrument i: input axis i, cross axis (i+1)%3, gimbal (angle) axis (i+2)%3 (docs/conventions.md).
AX_IN = np.array([0, 1, 2])
AX_CR = np.array([1, 2, 0])
AX_GIMBAL = np.array([2, 0, 1])
