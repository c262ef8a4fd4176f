"""The replay tool's time base: the rate comes from the first step; a later step that differs
from it by more than 1% is refused (exit 2, the line named), one within 1% is accepted as
jitter. test_replay_cli.py checks a dropped row (a 100% step); here the tolerance's edges."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from sim.csvio import ANGLE_HEADER

DT_S = 1e-3


def _log(step_scale: float, at: int = 8, n: int = 20) -> str:
    """n rows at 1 kHz, level, with the step into row `at` scaled by step_scale."""
    t, rows = 0.0, [ANGLE_HEADER]
    for k in range(n):
        if k > 0:
            t += DT_S * (step_scale if k == at else 1.0)
        rows.append(f"{t:.9f},0,0,0,-0.2207,0,0")
    return "\n".join(rows) + "\n"


def _run(binary: Path, text: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(binary)], input=text, capture_output=True, text=True, check=False)


@pytest.mark.parametrize("build", ["double", "fixed"])
@pytest.mark.parametrize("scale", [1.02, 0.98, 1.5])
def test_step_beyond_one_percent_is_refused(replay_bins: dict[str, Path], build: str,
                                            scale: float) -> None:
    res = _run(replay_bins[build], _log(scale))
    assert res.returncode == 2, res.stderr
    assert "line 10" in res.stderr and "uneven" in res.stderr  # row 8 is line 10 (header: 1)


@pytest.mark.parametrize("scale", [1.005, 0.995])
def test_jitter_within_one_percent_is_accepted(replay_bins: dict[str, Path], scale: float) -> None:
    res = _run(replay_bins["double"], _log(scale))
    assert res.returncode == 0, res.stderr
    assert len(res.stdout.splitlines()) == 1 + 20  # the header and one row per sample
