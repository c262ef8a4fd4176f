"""The replay tool's interface: header, row count, options, and malformed input (line number on
stderr, exit 2, rows already computed flushed)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from sim.csvio import ANGLE_HEADER, SOLUTION_COLUMNS, read_solution


def _phi_1g() -> float:
    """phi_X of accelerometer 2 (input Y) at rest, level: ky phi = -m L g cos(phi)."""
    phi = 0.0
    for _ in range(100):
        phi = -30e-3 * 12e-3 * 9.80665 * np.cos(phi) / 15.6e-3
    return float(phi)


PHI_1G = _phi_1g()
LEVEL = f"0,0,0,{PHI_1G!r},0,0"  # beta = 0, accelerometers level at rest


def _rows(n: int, dt: float = 1e-3, angles: str = LEVEL) -> list[str]:
    return [f"{k * dt:.6f},{angles}" for k in range(n)]


def _run(binary: Path, lines: list[str], *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(binary), *args], input="\n".join(lines) + "\n", text=True,
                          capture_output=True, check=False)


@pytest.mark.parametrize("build", ["double", "float", "fixed"])
def test_one_output_row_per_input_row(replay_bins: dict[str, Path], build: str) -> None:
    res = _run(replay_bins[build], [ANGLE_HEADER, *_rows(50)])
    assert res.returncode == 0, res.stderr
    sol = read_solution(res.stdout)
    assert sol["t"].size == 50
    assert np.allclose(sol["t"], np.arange(50) * 1e-3)
    assert list(sol) == SOLUTION_COLUMNS


def test_level_rest_reads_one_g_up(replay_bins: dict[str, Path]) -> None:
    res = _run(replay_bins["double"], [ANGLE_HEADER, *_rows(200)], "--model", "static",
               "--gravity", "flat", "--earth-rotation", "off")
    sol = read_solution(res.stdout)
    # the static model inverts ky phi = -m L W_Y cos(phi) exactly: 1 g up, at rest
    assert np.allclose(sol["fy"], 9.80665, rtol=1e-12)
    assert np.allclose(sol["fx"], 0.0, atol=1e-12) and np.allclose(sol["fz"], 0.0, atol=1e-12)
    assert np.abs(sol["vy"]).max() < 1e-9 and np.abs(sol["y"]).max() < 1e-9


def test_malformed_line_reports_line_and_flushes(replay_bins: dict[str, Path]) -> None:
    lines = [ANGLE_HEADER, *_rows(10), "0.010000,0,0,x,0,0,0", *_rows(5)]
    res = _run(replay_bins["double"], lines)
    assert res.returncode == 2
    assert "line 12" in res.stderr
    sol = read_solution(res.stdout)
    assert sol["t"].size == 10  # every good row before the bad line has its output row


def test_uneven_time_step_is_an_error(replay_bins: dict[str, Path]) -> None:
    rows = _rows(20)
    del rows[7]  # a dropped row: one step of 2 ms
    res = _run(replay_bins["double"], [ANGLE_HEADER, *rows])
    assert res.returncode == 2
    assert "line 9" in res.stderr and "uneven" in res.stderr
    assert read_solution(res.stdout)["t"].size == 7


@pytest.mark.parametrize("lines,needle", [
    ([], "line 1"),
    (["t,beta_x,beta_y"], "line 1"),
    ([ANGLE_HEADER, "0,0,0,0,0,0,0"], "at least two rows"),
    ([ANGLE_HEADER, "0,0,0,0,0,0,0", "0.1,0,0,0,0,0,0"], "50-4000 Hz"),
])
def test_bad_header_or_rate(replay_bins: dict[str, Path], lines: list[str], needle: str) -> None:
    res = _run(replay_bins["double"], lines)
    assert res.returncode == 2
    assert needle in res.stderr


def test_options(replay_bins: dict[str, Path], tmp_path: Path) -> None:
    b = replay_bins["double"]
    assert _run(b, [], "--help").returncode == 0
    assert "--params" in _run(b, [], "--help").stdout
    assert _run(b, [], "--model", "quantum").returncode == 1
    assert _run(b, [], "--gravity", "moon").returncode == 1
    assert _run(b, [], "--bogus").returncode == 1
    res = _run(b, [ANGLE_HEADER, *_rows(100)], "--decimate", "10", "--vel", "1,2,3",
               "--pitch", "10")
    sol = read_solution(res.stdout)
    assert np.allclose(sol["t"], np.arange(0, 100, 10) * 1e-3)
    assert np.isclose(sol["pitch"][0], np.radians(10.0))
    assert np.isclose(sol["vx"][0], 1.0) and np.isclose(sol["vz"][0], 3.0)
    # --params: doubling C of gyro 1 doubles the linear rate read from beta_Z
    params = tmp_path / "p.txt"
    params.write_text("# stiffer gyro 1\nC1 = 5.6\n")
    rows = [ANGLE_HEADER, *_rows(5, angles=f"0,0,-0.01,{PHI_1G!r},0,0")]
    base = read_solution(_run(b, rows, "--model", "linear").stdout)["wx"][0]
    stiff = read_solution(_run(b, rows, "--model", "linear", "--params", str(params)).stdout)
    assert np.isclose(stiff["wx"][0], 2.0 * base, rtol=1e-12)
    params.write_text("C9 = 1\n")
    assert _run(b, rows, "--params", str(params)).returncode == 1


def test_missing_row_is_extrapolated_and_flagged(replay_bins: dict[str, Path]) -> None:
    """A row 't,,,,,,' is a missing sample: the core extrapolates it (at rest: exactly the same
    angles) and flags the three solutions whose central differences use it."""
    rows = _rows(40)
    rows[20] = rows[20].split(",")[0] + ",,,,,,"
    res = _run(replay_bins["double"], [ANGLE_HEADER, *rows], "--model", "dynamic",
               "--gravity", "flat", "--earth-rotation", "off")
    assert res.returncode == 0, res.stderr
    sol = read_solution(res.stdout)
    flagged = np.flatnonzero(sol["status"].astype(int) & 32)
    assert flagged.tolist() == [19, 20, 21]
    assert np.allclose(sol["fy"], 9.80665, rtol=1e-9)  # still at rest, 1 g up
    # a lost head (rows 0 and 1): the state held until row 2, which restarts the window; from
    # solution 3 on the same specific force as with every row, the flags on solutions 0-2
    rows = _rows(10)
    for i in (0, 1):
        rows[i] = rows[i].split(",")[0] + ",,,,,,"
    head = _run(replay_bins["double"], [ANGLE_HEADER, *rows], "--model", "dynamic",
                "--gravity", "flat", "--earth-rotation", "off")
    assert head.returncode == 0, head.stderr
    hs = read_solution(head.stdout)
    assert (hs["status"].astype(int) & 32).nonzero()[0].tolist() == [0, 1, 2]
    assert np.allclose(hs["fy"][3:], 9.80665, rtol=1e-9) and np.all(hs["vx"] == 0.0)
    rows = _rows(10)
    rows[1] = rows[1].split(",")[0] + ",,,,,,"  # the second may be missing: t gives the rate
    ok = _run(replay_bins["double"], [ANGLE_HEADER, *rows], "--gravity", "flat",
              "--earth-rotation", "off")
    assert ok.returncode == 0, ok.stderr
    assert (read_solution(ok.stdout)["status"].astype(int) & 32).nonzero()[0].tolist() == [0, 1, 2]
