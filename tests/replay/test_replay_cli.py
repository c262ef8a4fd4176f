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


# ---- Issue 15 (defects 4, 5, 9) and issue 16 item 3: hostile input and the command line ----

def _solution_without_t(text: str) -> dict[str, np.ndarray]:
    sol = read_solution(text)
    return {c: v for c, v in sol.items() if c != "t"}


def _same_solution(a: str, b: str) -> bool:
    sa, sb = _solution_without_t(a), _solution_without_t(b)
    return sa["wx"].size > 0 and all(np.array_equal(sa[c], sb[c]) for c in sa)


GYRO_ROWS = [ANGLE_HEADER, *_rows(20, angles=f"0,0,-0.01,{PHI_1G!r},0,0")]


def test_params_comment_of_any_length_is_a_comment(replay_bins: dict[str, Path],
                                                   tmp_path: Path) -> None:
    """A comment longer than any line buffer stays a comment: its tail ('H1 = 1e-3') must not
    take effect (the old fgets split made it a parameter: wx = -5378 rad/s, exit 0)."""
    b = replay_bins["double"]
    params = tmp_path / "p.txt"
    # the old reader's 4095-character buffer ended right before 'H1': the tail was a line
    params.write_text("#" + "x" * 4094 + "H1 = 1e-3\n" + "C1 = 2.8 # the default\n" + "#" * 9000
                      + "\n")
    base = _run(b, GYRO_ROWS, "--model", "linear")
    res = _run(b, GYRO_ROWS, "--model", "linear", "--params", str(params))
    assert res.returncode == 0, res.stderr
    assert _same_solution(res.stdout, base.stdout)
    # a parameter line too long to hold is refused, naming the line, never split
    params.write_text("C1 = 2.8\nH1 = " + "0" * 5000 + "1\n")
    res = _run(b, GYRO_ROWS, "--params", str(params))
    assert res.returncode == 1 and f"{params}:2:" in res.stderr


@pytest.mark.parametrize("bad", [
    "H1 garbage = 0.3 0.4 junk", "H1 = 0.3 0.4", "H1 = 0.3junk", "H1 = 0.3 junk", "= 0.3",
    "H1 0.3", "H1 == 0.3", "H1 = nan", "H1 = inf", "H1 =", "H1", "1H = 0.3", "H1 = 1e999",
    "H1 = 0.3, 0.4", "H 1 = 0.3", "Hx = 0.3",
])
def test_params_line_is_exactly_key_number(replay_bins: dict[str, Path], tmp_path: Path,
                                           bad: str) -> None:
    """Anything but `key = one finite number [# comment]` exits 1 naming the file and line
    (the old parser took 'H1 garbage = 0.3 0.4 junk' as H1 = 0.3, exit 0)."""
    params = tmp_path / "p.txt"
    params.write_text(f"# gyro 1\nC1 = 5.6   # stiffer\n\n{bad}\n")
    res = _run(replay_bins["double"], GYRO_ROWS, "--params", str(params))
    assert res.returncode == 1, (bad, res.stderr)
    assert f"{params}:4:" in res.stderr
    assert res.stdout == ""


def test_rate_is_judged_from_the_whole_time_column(replay_bins: dict[str, Path]) -> None:
    """A 1 kHz file whose first step is 0.9951 ms runs at 1 kHz: the same solution as the clean
    file (the old tool took 1004.9 Hz from the first step, with status 0)."""
    clean = _rows(300)
    jittered = list(clean)
    jittered[1] = "0.0009951," + LEVEL
    for build in ("double", "float", "fixed"):
        a = _run(replay_bins[build], [ANGLE_HEADER, *clean])
        b = _run(replay_bins[build], [ANGLE_HEADER, *jittered])
        assert a.returncode == 0 and b.returncode == 0, b.stderr
        assert _same_solution(a.stdout, b.stdout), build
    # rounded stamps of a rate that is no whole multiple of the print resolution pass
    rows = [f"{k / 3000:.6f},{LEVEL}" for k in range(3000)]
    assert _run(replay_bins["double"], [ANGLE_HEADER, *rows]).returncode == 0


def test_drift_is_judged_against_the_slot_not_the_last_step(
        replay_bins: dict[str, Path]) -> None:
    """Steps 0.9% long after 100 good rows: each step passes a step-to-step check, the t column
    does not: row k = 101 (line 103) is the first 1% of a period off t0 + k dt (the old tool
    accepted the whole file, exit 0)."""
    t = [k * 1e-3 for k in range(100)] + [99e-3 + j * 1.009e-3 for j in range(1, 21)]
    res = _run(replay_bins["double"], [ANGLE_HEADER, *[f"{x!r},{LEVEL}" for x in t]])
    assert res.returncode == 2
    assert "line 103" in res.stderr and "column 1 (t)" in res.stderr
    assert read_solution(res.stdout)["t"].size == 101  # the rows before it, computed
    # a stated rate is held against every row, the first step included
    res = _run(replay_bins["double"], [ANGLE_HEADER, *_rows(50)], "--rate", "1005")
    assert res.returncode == 2 and "line 4" in res.stderr  # k = 2: 0.0199 periods off
    assert _run(replay_bins["double"], [ANGLE_HEADER, *_rows(50)], "--rate",
                "1000").returncode == 0


def test_header_only_is_no_samples(replay_bins: dict[str, Path]) -> None:
    for build in ("double", "float", "fixed"):
        res = _run(replay_bins[build], ["# a log", ANGLE_HEADER, "", "# nothing else"])
        assert res.returncode == 2 and "no samples" in res.stderr, res.stderr


@pytest.mark.parametrize("args,needle", [
    (["--lat", "200"], "--lat 200"), (["--yaw=91"], "--yaw 91"), (["--lat", "-90.5"], "--lat"),
    (["--alt", "2e7"], "--alt 2e7"), (["--yaw", "2", "--angles-rad"], "--yaw 2"),
    (["--rate", "10"], "--rate"), (["--time-tolerance", "0"], "--time-tolerance"),
    (["--decimate", "0"], "--decimate"), (["--time-scale", "min"], "--time-scale"),
    (["--vel", "1,2"], "--vel"), (["--lat", "1e999"], "--lat"),
])
def test_invalid_option_value_exits_1_naming_it(replay_bins: dict[str, Path], args: list[str],
                                                needle: str) -> None:
    """The old tool ran into the core with them and blamed 'line 3' with exit 2."""
    for build in ("double", "float", "fixed"):
        res = _run(replay_bins[build], [ANGLE_HEADER, *_rows(10)], *args)
        assert res.returncode == 1, (build, res.stderr)
        assert needle in res.stderr and "line 3" not in res.stderr


def test_rejected_parameter_exits_1_naming_file_and_line(replay_bins: dict[str, Path],
                                                         tmp_path: Path) -> None:
    params = tmp_path / "p.txt"
    params.write_text("C1 = 5.6\nH1 = 0\nQco2 = -1\n")
    for build in ("double", "float", "fixed"):
        res = _run(replay_bins[build], [ANGLE_HEADER, *_rows(10)], "--params", str(params))
        assert res.returncode == 1, res.stderr
        assert f"{params}:2: H1 = 0" in res.stderr and f"{params}:3: Qco2 = -1" in res.stderr
        assert f"{params}:1" not in res.stderr


def test_bad_second_row_reports_its_cause(replay_bins: dict[str, Path]) -> None:
    """The old tool said 'need at least two rows' for any bad second row."""
    res = _run(replay_bins["double"], [ANGLE_HEADER, "0,0,0,0,0,0,0", "0.001,0,x,0,0,0,0"])
    assert res.returncode == 2
    assert "line 3" in res.stderr and "column 3 (beta_y)" in res.stderr
    assert "two rows" not in res.stderr


def test_text_after_nul_is_an_error(replay_bins: dict[str, Path]) -> None:
    """A NUL byte hides the rest of a line from C string functions: the old tool ignored
    '\\0junk' after a last line without a newline, with exit 0."""
    body = ANGLE_HEADER + "\n" + "\n".join(_rows(5)) + "\n" + _rows(6)[5] + "\0junk"
    res = subprocess.run([str(replay_bins["double"])], input=body.encode(), capture_output=True,
                         check=False)
    assert res.returncode == 2 and b"line 7" in res.stderr and b"NUL" in res.stderr
    assert read_solution(res.stdout.decode())["t"].size == 5


def test_long_lines_are_never_split(replay_bins: dict[str, Path]) -> None:
    """A data line longer than the buffer is an error naming it, a long comment line is a
    comment (the old tool split both at 4095 characters)."""
    rows = _rows(10)
    long_comment = ["# " + "y" * 70000]
    res = _run(replay_bins["double"], [ANGLE_HEADER, *long_comment, *rows])
    assert res.returncode == 0, res.stderr
    assert read_solution(res.stdout)["t"].size == 10
    res = _run(replay_bins["double"], [ANGLE_HEADER, *rows[:5], rows[5] + " " * 70000, *rows[6:]])
    assert res.returncode == 2 and "line 7" in res.stderr and "longer" in res.stderr


def test_files_as_arguments_and_getopt_forms(replay_bins: dict[str, Path],
                                             tmp_path: Path) -> None:
    b = replay_bins["double"]
    rows = [ANGLE_HEADER, *_rows(30)]
    ref = _run(b, rows, "--model", "static")
    src = tmp_path / "angles.csv"
    src.write_text("\n".join(rows) + "\n")
    out = tmp_path / "sol.csv"
    res = subprocess.run([str(b), "--model=static", str(src), str(out)], capture_output=True,
                         text=True, check=False)
    assert res.returncode == 0 and res.stdout == "", res.stderr
    assert out.read_text() == ref.stdout
    res = subprocess.run([str(b), str(src), "-", "--model", "static"], capture_output=True,
                         text=True, check=False)  # options after the files, '-' for stdout
    assert res.stdout == ref.stdout
    res = _run(b, rows, "-", "--model=static")  # '-' for stdin
    assert res.stdout == ref.stdout
    missing = _run(b, [], str(tmp_path / "nope.csv"))
    assert missing.returncode == 1 and "nope.csv" in missing.stderr
    version = (Path(__file__).resolve().parents[2] / "VERSION").read_text().strip()
    for build in ("double", "float", "fixed"):
        v = _run(replay_bins[build], [], "--version")
        assert v.returncode == 0 and version in v.stdout
        h = _run(replay_bins[build], [], "-h")
        assert h.returncode == 0
        for opt in ("--time-scale", "--rate", "--time-tolerance", "--params", "--version",
                    "INPUT", "OUTPUT", "[ms]", "#"):
            assert opt in h.stdout, opt
    bad = _run(b, rows, str(src), str(out), "third")
    assert bad.returncode == 1


@pytest.mark.parametrize("build", ["double", "float", "fixed"])
def test_columns_by_name(replay_bins: dict[str, Path], build: str) -> None:
    """Reordered columns, blanks, units, extra columns and comment lines give the solution of
    the canonical file; t in ms or us by header unit or --time-scale gives it too."""
    b = replay_bins[build]
    n = 40
    rng = np.random.default_rng(7)
    ang = np.column_stack([rng.normal(0, 1e-3, (n, 3)), PHI_1G + rng.normal(0, 1e-4, (n, 3))])
    t = np.arange(n) * 1e-3
    canon = [ANGLE_HEADER, *[",".join([f"{t[k]:.6f}", *(repr(float(x)) for x in ang[k])])
                             for k in range(n)]]
    ref = _run(b, canon)
    assert ref.returncode == 0, ref.stderr
    order = [6, 0, 3, 1, 5, 2, 4]  # phi_z, t, beta_z, beta_x, phi_y, beta_y, phi_x
    names = ["t[ms]", "beta_x [rad]", "beta_y", "beta_z[rad]", " phi_x", "phi_y ", "phi_z[rad]"]
    hdr = ",".join(["note", *[names[j] for j in order], "temp_C[degC]"])
    body = []
    for k in range(n):
        vals = [f"{t[k] * 1e3:.3f}", *(repr(float(x)) for x in ang[k])]
        body.append(",".join(["x", *[vals[j] for j in order], "21.5"]))
        if k == 10:
            body.append("# a comment line between rows")
            body.append("")
    res = _run(b, ["# logged on the bench", hdr, *body])
    assert res.returncode == 0, res.stderr
    sol, want = read_solution(res.stdout), read_solution(ref.stdout)
    assert all(np.array_equal(sol[c], want[c]) for c in want)
    us = [ANGLE_HEADER, *[f"{round(t[k] * 1e6)}," + r.split(",", 1)[1] for k, r in
                          enumerate(canon[1:])]]
    res = _run(b, us, "--time-scale", "us")
    assert res.returncode == 0, res.stderr
    assert all(np.array_equal(read_solution(res.stdout)[c], want[c]) for c in want)
    us[0] = us[0].replace("t,", "t[us],", 1)
    assert _run(b, us).stdout == res.stdout
    clash = _run(b, us, "--time-scale=ms")
    assert clash.returncode == 2 and "line 1" in clash.stderr and "column 1" in clash.stderr


@pytest.mark.parametrize("lines,needle", [
    (["t,beta_x,beta_y,beta_z,phi_x,phi_y"], "no column 'phi_z'"),
    (["t,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z,beta_x"], "column 8: 'beta_x' repeats column 2"),
    (["t,beta_x[deg/s],beta_y,beta_z,phi_x,phi_y,phi_z"], "column 2 (beta_x): unknown unit"),
    (["t[h],beta_x,beta_y,beta_z,phi_x,phi_y,phi_z"], "column 1 (t): unknown unit"),
    (["t,beta_x[rad,beta_y,beta_z,phi_x,phi_y,phi_z"], "column 2"),
    ([ANGLE_HEADER, "0,0,0,0,0,0,0", "0.001,0,0,0,0,0"], "line 3: 6 fields, the header has 7"),
    ([ANGLE_HEADER, "0,0,0,0,0,0,0", "0.001,0,0,0,0,0,0,0"], "line 3: more than the header"),
    ([ANGLE_HEADER, "0,0,0,0,0,0,0", "0.001,0,,0,0,0,0"], "line 3: column 3 (beta_y): empty"),
    ([ANGLE_HEADER, "0,0,0,0,0,0,0", ",0,0,0,0,0,0"], "line 3: column 1 (t): empty"),
    ([ANGLE_HEADER, "0,0,0,0,0,0,0", "0.001,0,0,0,0,0,1e999"], "column 7 (phi_z)"),
    ([ANGLE_HEADER, "0,0,0,0,0,0,0", "0,0,0,0,0,0,0"], "line 3"),  # t does not increase
])
def test_input_errors_name_line_column_cause(replay_bins: dict[str, Path], lines: list[str],
                                             needle: str) -> None:
    res = _run(replay_bins["double"], [*lines, *(["0.002,0,0,0,0,0,0"] if len(lines) > 1
                                                  else [])])
    assert res.returncode == 2, res.stderr
    assert needle in res.stderr, res.stderr


def test_azimuth_turns_the_launch_frame(replay_bins: dict[str, Path]) -> None:
    """--azimuth is XC's bearing from north: flying 100 m/s along XC for 0.2 s (level, flat
    gravity, no rotation: no acceleration) goes north at azimuth 0 and east at azimuth 90."""
    rows = [ANGLE_HEADER, *_rows(201)]
    flat = ("--model", "static", "--gravity", "flat", "--earth-rotation", "off", "--vel",
            "100,0,0")
    for build in ("double", "float", "fixed"):
        moved = {}
        for az in (0, 90):
            res = _run(replay_bins[build], rows, *flat, f"--azimuth={az}", "--full-precision")
            assert res.returncode == 0, res.stderr
            sol = read_solution(res.stdout)
            assert np.isclose(sol["x"][-1], 20.0, rtol=1e-3)
            moved[az] = (sol["lat"][-1] - sol["lat"][0], sol["lon"][-1] - sol["lon"][0])
        r = 6.37e6  # the arc of 20 m, in rad, to 1%; the other way under 5% of it (float lon)
        assert np.isclose(moved[0][0], 20.0 / r, rtol=0.01) and abs(moved[0][1]) < 0.05 * 20 / r
        assert abs(moved[90][0]) < 0.05 * 20 / r
        assert np.isclose(moved[90][1] * np.cos(np.radians(50.0)), 20.0 / r, rtol=0.01)


@pytest.mark.parametrize("build", ["double", "float", "fixed"])
def test_plausibility_limits_follow_the_params(replay_bins: dict[str, Path], tmp_path: Path,
                                               build: str) -> None:
    """The rate limit is 1.5 (C/H) angle_max (sins_config_limits_from_params): with H halved by
    --params, a constant beta of 1.2 rad reads (C/H') 1.2 = 28.4 rad/s in the linear model, above
    the default instruments' limit (26.6 rad/s) and far below the limit of the instruments given
    (53.2 rad/s), so no sample may be flagged implausible (512); with limits left at the
    defaults every one was."""
    params = tmp_path / "half_h.params"
    params.write_text("".join(f"H{i} = 0.1185\n" for i in (1, 2, 3)))
    angles = f"1.2,1.2,1.2,{PHI_1G!r},0,0"
    r = _run(replay_bins[build], [ANGLE_HEADER, *_rows(20, angles=angles)], "--model", "linear",
             "--gravity", "flat", "--earth-rotation", "off", "--params", str(params))
    assert r.returncode == 0, r.stderr
    sol = read_solution(r.stdout)
    assert np.all((sol["status"].astype(int) & 512) == 0)
    assert np.allclose(np.abs(sol["wx"]), 2.8 / 0.1185 * 1.2, rtol=1e-3)


@pytest.mark.parametrize("build", ["double", "float", "fixed"])
def test_params_whose_limits_overflow_are_named(replay_bins: dict[str, Path],
                                                tmp_path: Path, build: str) -> None:
    """H1 = 1e-160 with C1 = 1e160: each value is positive and finite, but C/H overflows, so the
    plausibility limits the tool derives from --params are not finite. Exit 1 naming the file
    and the limits (the double tool took it and then blamed the sample rate, exit 2)."""
    params = tmp_path / "ovf.params"
    params.write_text("H1 = 1e-160\nC1 = 1e160\n")
    res = _run(replay_bins[build], [ANGLE_HEADER, *_rows(50)], "--params", str(params))
    assert res.returncode == 1, res.stderr
    assert str(params) in res.stderr
    assert "sample rate" not in res.stderr
    assert res.stdout == ""
