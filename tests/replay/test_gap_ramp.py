"""Gaps in a ramp: the documented policy extrapolates a missing sample linearly from the last
two slots for N_EXTRAPOLATE = 2 samples, then holds. On angles that are exactly linear in time
(a whole number of 2^-28 rad per sample: exact in double, in float and in the fixed core's
Q28) a gap of one or two samples is then filled exactly: every output column equals the
gap-free run's, only the status says which solutions had a missing sample in their window.
(The full policy, sample by sample on moving angles, is checked in the core tests.)"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from sim.csvio import ANGLE_HEADER, read_solution

STEP_RAD = 1000 * 2.0**-28  # per sample, exact in binary
N = 200
MISSING_BIT = 1 << 5  # SINS_ST_SAMPLE_MISSING


def _log(gap: range) -> str:
    rows = [ANGLE_HEADER]
    for k in range(N):
        t = f"{k * 1e-3:.6f}"
        if k in gap:
            rows.append(t + ",,,,,,")
            continue
        # a ramp on every gyro and on two accelerometers, the third carries 1 g
        b = [STEP_RAD * k * m for m in (1, -2, 3)]
        p = [STEP_RAD * k, -0.2207 + 0.0, -STEP_RAD * k * 2]
        rows.append(",".join([t, *(f"{v:.17g}" for v in (*b, *p))]))
    return "\n".join(rows) + "\n"


def _run(binary: Path, text: str) -> dict[str, np.ndarray]:
    res = subprocess.run([str(binary), "--full-precision", "--gravity", "flat",
                          "--earth-rotation", "off"], input=text, capture_output=True, text=True,
                         check=False)
    assert res.returncode == 0, res.stderr
    return read_solution(res.stdout)


@pytest.mark.parametrize("build", ["double", "float", "fixed"])
@pytest.mark.parametrize("gap", [range(100, 101), range(100, 102)])
def test_short_gap_in_a_ramp_is_filled_exactly(replay_bins: dict[str, Path], build: str,
                                               gap: range) -> None:
    clean = _run(replay_bins[build], _log(range(0)))
    holed = _run(replay_bins[build], _log(gap))
    assert clean["t"].size == holed["t"].size == N
    for col in ("wx", "wy", "wz", "fx", "fy", "fz", "pitch", "yaw", "roll", "vx", "x", "z"):
        assert np.array_equal(clean[col], holed[col]), col
    flagged = (holed["status"].astype(np.int64) & MISSING_BIT) != 0
    # the solutions whose window k - 1 .. k + 1 holds a missing sample
    assert np.array_equal(np.flatnonzero(flagged), np.arange(gap.start - 1, gap.stop + 1))
