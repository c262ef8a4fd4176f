"""canplay (tools/hil) refuses what it cannot play exactly, before it touches the bus: a
schedule with trailing bytes (the old player dropped them silently) and a bad STALE_US."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from sim.hil_bus import PLAYER

# 80 bytes: a whole number of entries of 16 bytes (uint32 t_us) and of 20 (uint64 t_us), so the
# test holds for either layout; 80 + extra leaves `extra` trailing bytes under both
WHOLE = 80


@pytest.mark.parametrize("extra", [1, 7, 15])
def test_schedule_with_trailing_bytes_is_refused(tmp_path: Path, extra: int) -> None:
    if not PLAYER.exists():
        pytest.fail(f"{PLAYER} is missing: run `make` first")
    sch = tmp_path / "sch"
    sch.write_bytes(b"\0" * WHOLE + b"\x01" * extra)
    files = [str(tmp_path / x) for x in ("sent", "log")]
    res = subprocess.run([str(PLAYER), "vcan-none", str(sch), *files, "1000"],
                         capture_output=True, text=True, check=False)
    assert res.returncode == 1
    assert f"{extra} trailing bytes" in res.stderr
    sch.write_bytes(b"\0" * WHOLE)
    res = subprocess.run([str(PLAYER), "vcan-none", str(sch), *files, "10x"],
                         capture_output=True, text=True, check=False)
    assert res.returncode == 1 and "STALE_US" in res.stderr
