"""Shared fixtures of the MCU tests."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MCU = ROOT / "build" / "mcu"


@pytest.fixture(scope="module")
def plugin() -> Path:
    out = subprocess.run([str(ROOT / "tools" / "mcu" / "build_insn_plugin.sh"), str(MCU)],
                         capture_output=True, text=True, check=True).stdout
    return Path(out.strip().splitlines()[-1])
