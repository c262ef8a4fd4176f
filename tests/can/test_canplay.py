"""canplay (tools/hil) refuses what it cannot play exactly, before it touches the bus: a
schedule with trailing bytes (the old player dropped them silently) and a bad STALE_US."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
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


VALGRIND = ["valgrind", "-q", "--leak-check=full", "--show-leak-kinds=all",
            "--errors-for-leak-kinds=all", "--error-exitcode=99"]


@pytest.mark.parametrize("case", ["no_interface", "bad_stale", "bad_env", "trailing",
                                  "no_schedule"])
def test_error_exits_free_everything(tmp_path: Path, case: str) -> None:
    """Every error exit frees what canplay had allocated (the schedule, the lateness array, the
    bus log) and closes its files: valgrind finds no block left (the old player leaked the
    schedule and the lateness array on a bad interface, 33 + 81 bytes for 4 entries)."""
    if not PLAYER.exists():
        pytest.fail(f"{PLAYER} is missing: run `make` first")
    sch = tmp_path / "sch"
    sch.write_bytes(b"\0" * WHOLE + (b"\x01" if case == "trailing" else b""))
    path = str(tmp_path / "absent") if case == "no_schedule" else str(sch)
    env = {"PATH": "/usr/bin:/bin", **({"SINS_CANPLAY_RT_PRIO": "0"} if case == "bad_env" else {})}
    args = [path, str(tmp_path / "sent"), str(tmp_path / "log"),
            "x" if case == "bad_stale" else "1000"]
    res = subprocess.run([*VALGRIND, str(PLAYER), "vcan-none", *args], capture_output=True,
                         text=True, check=False, env=env)
    assert res.returncode == 1, res.stderr  # 99: valgrind found a leak
    assert "canplay: " in res.stderr


def test_lockstep_write_error_leaves_unsent_entries_minus_one(tmp_path: Path) -> None:
    """A write error in lockstep (the interface went down at the 4th frame: an LD_PRELOAD
    fake socket) ends the run with status 1 and a SENT file whose unsent entries are -1; they
    held uninitialised memory (94052899906672, 0, 2, ...)."""
    if not PLAYER.exists():
        pytest.fail(f"{PLAYER} is missing: run `make` first")
    shim = tmp_path / "fakecan.so"
    subprocess.run(["cc", "-shared", "-fPIC", "-O1", "-o", str(shim),
                    str(Path(__file__).with_name("fakecan.c")), "-ldl"], check=True)
    entry = np.dtype([("t_us", "<u8"), ("id", "<u2"), ("dlc", "u1"), ("fresh", "u1"),
                      ("data", "u1", 8)])
    sch = np.zeros(10, dtype=entry)
    sch["t_us"] = np.arange(10)
    sch["id"] = 0x100
    sch["dlc"] = 8
    (tmp_path / "sch").write_bytes(sch.tobytes())
    sent = tmp_path / "sent"
    res = subprocess.run([*VALGRIND, str(PLAYER), "--lockstep", "0x200", "vcan0",
                          str(tmp_path / "sch"), str(sent), str(tmp_path / "log"), "0"],
                         capture_output=True, text=True, check=False,
                         env={"PATH": "/usr/bin:/bin", "LD_PRELOAD": str(shim),
                              "FAKECAN_OK": "3"})
    assert res.returncode == 1, res.stderr  # 99: valgrind saw uninitialised bytes written
    times = np.frombuffer(sent.read_bytes(), dtype="<i8")
    assert times.size == 10
    assert (times[:3] > 0).all()
    assert (times[3:] == -1).all(), times
