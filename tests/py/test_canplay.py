"""canplay (tools/hil) refuses what it cannot play exactly, before it touches the bus: a
schedule with trailing bytes (the old player dropped them silently) and a bad STALE_US."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from sim.hil_bus import _ENTRY, PLAYER


@pytest.mark.parametrize("extra", [1, 7, 15])
def test_schedule_with_trailing_bytes_is_refused(tmp_path: Path, extra: int) -> None:
    if not PLAYER.exists():
        pytest.fail(f"{PLAYER} is missing: run `make` first")
    assert _ENTRY.itemsize == 16  # the C struct canplay_entry
    sch = tmp_path / "sch"
    sch.write_bytes(np.zeros(3, dtype=_ENTRY).tobytes() + b"\x01" * extra)
    files = [str(tmp_path / x) for x in ("sent", "log")]
    res = subprocess.run([str(PLAYER), "vcan-none", str(sch), *files, "1000"],
                         capture_output=True, text=True, check=False)
    assert res.returncode == 1
    assert f"{extra} trailing bytes" in res.stderr
    sch.write_bytes(np.zeros(3, dtype=_ENTRY).tobytes())
    res = subprocess.run([str(PLAYER), "vcan-none", str(sch), *files, "10x"],
                         capture_output=True, text=True, check=False)
    assert res.returncode == 1 and "STALE_US" in res.stderr
