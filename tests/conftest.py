"""Shared fixtures: the repository root on sys.path and the built replay tools."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim.study import REPLAY  # noqa: E402


@pytest.fixture(scope="session")
def replay_bins() -> dict[str, Path]:
    for p in REPLAY.values():
        if not p.exists():
            pytest.fail(f"{p} is missing: run `make` first")
    return REPLAY
