"""sim.calibrate: identification on plant runs (sim.sensors' RK4, an independent implementation of
eq. (1)-(2)) recovers the drawn parameters within its own 3 sigma; bad runs are refused by name."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from sim import calibrate as cal
from sim.campaign import draw
from sim.params import InstrumentTerms, Params, read_params
from sim.sensors import simulate
from sim.table import TABLE_ENV, TableRun, _multisine, calib_csv, instrument_errors
from sim.truth import still

ROOT = Path(__file__).resolve().parents[2]


def _rich_runs() -> list[tuple[str, TableRun, float]]:
    """Two short runs exciting every term: rates about all axes at once, 1-15 Hz oscillation,
    a tilted start (gravity along every input and cross axis as the body turns)."""
    osc = _multisine(1.0, [1.0, 5.0, 15.0])
    return [("rich_a", TableRun(e0=(0.3, 0.2, 0.1), rate=(1.5, 2.0, 2.5),
                                harmonics=(osc, osc[::-1], osc)), 3.0),
            ("rich_b", TableRun(e0=(-0.4, -0.3, 0.5), rate=(-2.5, 1.0, -1.5),
                                harmonics=(osc[::-1], osc, osc)), 3.0)]


@pytest.fixture(scope="module")
def drawn(tmp_path_factory: pytest.TempPathFactory) -> tuple[Params, InstrumentTerms, list[Path]]:
    d = tmp_path_factory.mktemp("calib")
    p, terms = draw(11)
    paths = []
    for k, (name, run, dur) in enumerate(_rich_runs()):
        log = simulate(run, p, dur, env=TABLE_ENV, errors=instrument_errors(terms, 1e-6, 5 + k),
                       warmup_s=0.3)
        calib_csv(d / f"{name}.csv", run, log)
        paths.append(d / f"{name}.csv")
    return p, terms, paths


def _truth(p: Params, t: InstrumentTerms, n: int) -> np.ndarray:
    i = n % 3
    if n < 3:
        return np.array([p.Q[i] / p.C[i], p.H[i] / p.C[i], p.B[i] / p.C[i], p.b[i] / p.C[i],
                         t.gbias[i], t.gscale[i], *t.gmis[i]])
    return np.array([p.m[i] * p.L[i] / p.ky[i], p.I[i] / p.ky[i], p.kd[i] / p.ky[i],
                     t.abias[i], t.ascale[i], *t.amis[i]])


def test_recovers_drawn_instruments_within_3_sigma(drawn) -> None:
    p, terms, paths = drawn
    res = cal.calibrate(paths)
    nominal_off = []
    for n, ft in enumerate(res.fits):
        true = _truth(p, terms, n)
        free = ~np.isnan(ft.sigma)
        z = (ft.value - true)[free] / ft.sigma[free]
        names = np.array(ft.names)[free]
        assert np.all(np.abs(z) < 3.0), (ft.label, dict(zip(names, z, strict=True)))
        # the essential ratios are always free, and far better than the +-3% draw
        assert free[1] if n < 3 else free[0]
        k = 1 if n < 3 else 0
        nominal_off.append(abs(ft.value[k] / true[k] - 1))
    assert max(nominal_off) < 5e-5  # 14x measured 3.6e-6 on f064c97; the draw is +-3e-2


def test_params_file_round_trip_and_replay_accepts_physical(drawn, tmp_path: Path) -> None:
    _, _, paths = drawn
    out = tmp_path / "id.params"
    assert cal.main(["--out", str(out), *map(str, paths)]) == 0
    p, t = read_params(out)
    res = cal.calibrate(paths)
    np.testing.assert_array_equal(p.H, res.params.H)
    np.testing.assert_array_equal(t.gmis, res.terms.gmis)
    assert (tmp_path / "id_residuals.png").stat().st_size > 0
    assert "1-sigma" in (tmp_path / "id.params.md").read_text()
    phys = tmp_path / "phys.params"
    assert cal.main(["--out", str(phys), "--physical-only", *map(str, paths)]) == 0
    assert "gbias" not in phys.read_text()
    binary = ROOT / "build" / "host" / "sins_replay"
    if binary.exists():  # today's replay accepts the physical-only file
        csv = "t,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z\n" + "".join(
            f"{k / 1000:.3f},0,0,0,0,0,0\n" for k in range(20))
        r = subprocess.run([str(binary), "--params", str(phys)], input=csv, text=True,
                           capture_output=True, check=False)
        assert r.returncode == 0, r.stderr


def test_unexciting_run_refused_naming_file(tmp_path: Path) -> None:
    path = tmp_path / "at_rest.csv"
    calib_csv(path, still(), simulate(still(), Params(), 1.0, env=TABLE_ENV, warmup_s=0.2))
    with pytest.raises(cal.CalibrationError, match=r"at_rest\.csv.*H/C is not determined"):
        cal.calibrate([path])


@pytest.mark.parametrize("mutate, what", [
    (lambda lines: ["t,wx,wy", *lines[1:]], "header lacks"),
    (lambda lines: [*lines[:5], lines[5].replace(lines[5].split(",")[3], "nan", 1), *lines[6:]],
     "non-finite"),
    (lambda lines: lines[:50] + lines[51:], "not a constant rate"),
    (lambda lines: lines[:30], "rows, at least"),
    (lambda lines: [*lines[:5], "0.1,x" + lines[5][lines[5].index(",", 2):], *lines[6:]],
     "not numbers"),
])
def test_malformed_runs_refused_naming_file(drawn, tmp_path: Path, mutate, what: str) -> None:
    lines = drawn[2][0].read_text().splitlines()
    bad = tmp_path / "bad_run.csv"
    bad.write_text("\n".join(mutate(lines)) + "\n")
    with pytest.raises(cal.CalibrationError, match=rf"bad_run\.csv.*{what}"):
        cal.calibrate([drawn[2][1], bad])
    assert cal.main(["--out", str(tmp_path / "x.params"), str(bad)]) == 2


def test_params_write_read_round_trip(tmp_path: Path) -> None:
    p, t = draw(3)
    path = tmp_path / "p.params"
    p.write(path, t)
    q, u = read_params(path)
    for f in ("Q", "H", "C", "ky", "kd"):
        np.testing.assert_array_equal(getattr(q, f), getattr(p, f))
    np.testing.assert_array_equal(u.amis, t.amis)
    np.testing.assert_array_equal(u.gscale, t.gscale)
    path.write_text("gbias4 = 1\n")
    with pytest.raises(ValueError, match="unknown key"):
        read_params(path)


def test_cli_help_and_version() -> None:
    for mod in ("sim.calibrate", "sim.campaign"):
        for flag in ("--help", "--version"):
            r = subprocess.run([str(ROOT / ".venv" / "bin" / "python"), "-m", mod, flag],
                               cwd=ROOT, capture_output=True, text=True, check=False)
            assert r.returncode == 0 and r.stdout.strip(), (mod, flag, r.stderr)


def test_kernel_derivatives_are_exact_on_polynomials() -> None:
    """g' * x = g * x' and g'' * x = g * x'' (integration by parts) on the sampled kernel: the
    moments sum(g) = 1, sum(g') = sum(g'') = 0, sum(g' s) = 1, sum(g'' s^2) = 2 at s = t + k h.
    A kernel truncated at 5 sigma (the first version) gave sum(g'') = -0.12 s^-2: every
    accelerometer ratio came out 1.5e-4 low (13 sigma)."""
    for h in (1e-3, 2.5e-4):
        K = cal._kernels(h)
        half = (K.shape[1] - 1) // 2
        s = np.arange(-half, half + 1) * h
        scale = 1.0 / cal.SIGMA_S**2
        # rounding of the sums; about 10x measured on f064c97 (8.9e-16, 1.8e-18, 6.6e-14, 6.7e-14,
        # 1e-17, 4.4e-12 in the units of each bound)
        assert abs(K[0].sum() - 1.0) < 1e-14
        assert abs(K[1].sum()) < 1e-16 / cal.SIGMA_S and abs(K[2].sum()) < 1e-12 * scale
        assert abs(K[1] @ s - 1.0) < 1e-12 and abs(K[2] @ s) < 1e-15 / cal.SIGMA_S
        assert abs(K[2] @ (s * s) - 2.0) < 5e-11


def test_table_program_sweeps_every_angle_over_many_quanta() -> None:
    """Issue 13 item 5's trap: 1e-6 rad of noise only partly dithers the 2^-18 rad quantiser, so
    an angle that sits still biases the offsets (the program without the wobble: gyro offsets up
    to 13 sigma off). Every instrument's quasi-static angle (first order of eq. (1)-(2): gyro
    x = -(H/C) wi - (B/C) dw_g, accelerometer x = -(mL/ky) f_i - (I/ky) dw_g) must move over at
    least 5 quanta in every half second of every run (without the wobble: 0 in 41 of 78
    run x instrument pairs), and over 100 quanta in each run as a whole."""
    from sim.params import AX_GIMBAL, AX_IN
    from sim.table import program
    from sim.truth import body_inputs
    p, q = Params(), 2.0**-18
    for s in program():
        t = np.arange(0.0, s.duration_s, 1e-3)
        w, dw, f = body_inputs(s.run, t, TABLE_ENV)
        for n in range(6):
            i = n % 3
            if n < 3:
                x = -p.H[i] / p.C[i] * w[:, AX_IN[i]] - p.B[i] / p.C[i] * dw[:, AX_GIMBAL[i]]
            else:
                x = (-p.m[i] * p.L[i] / p.ky[i] * f[:, AX_IN[i]]
                     - p.I[i] / p.ky[i] * dw[:, AX_GIMBAL[i]])
            win = x[: x.size // 500 * 500].reshape(-1, 500)
            span_q = (win.max(axis=1) - win.min(axis=1)) / q
            assert span_q.min() > 5.0, (s.name, cal._label(n), float(span_q.min()))
            assert np.ptp(x) / q > 100.0, (s.name, cal._label(n), float(np.ptp(x) / q))
    assert sum(s.duration_s for s in program()) <= 20 * 60  # issue 13: <= 20 min of table time


def test_table_program_offsets_within_3_sigma(tmp_path: Path) -> None:
    """The table program itself (at 0.4 of its length), quantised at 2^-18 rad with 1e-6 rad of
    noise: every term, offsets and misalignment included, within the reported 3 sigma, and no
    still-stretch warning. Without the wobble (the program before) gyro 1's offset came out
    7.2 sigma off and gyro 2's misalignment 4.4 sigma (seed 5), and every gyro was flagged."""
    from sim.table import write_runs
    p, terms = draw(5)
    res = cal.calibrate(write_runs(tmp_path, p, terms, seed=5, scale=0.4, warmup_s=0.5))
    for n, ft in enumerate(res.fits):
        free = ~np.isnan(ft.sigma)
        z = ((ft.value - _truth(p, terms, n)) / ft.sigma)[free]
        assert np.all(np.abs(z) < 3.0), (ft.label, dict(zip(np.array(ft.names)[free], z,
                                                            strict=True)))
        assert ft.quantum_rad == 2.0**-18 and not any(v >= 0.05 for v in ft.still.values())
    assert "still stretches" not in cal.report_md(res)


def test_quantiser_and_still_stretches_detected() -> None:
    """quantum_of finds the grid of quantised samples (and none on unquantised ones);
    still_fraction flags the half seconds in which a quantised angle moves < 8 quanta."""
    q, h = 2.0**-18, 1e-3
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 2.0, h)
    x = 0.1 + 1e-6 * rng.standard_normal(t.size) + np.where(t < 1.0, 0.0, 1e-3 * (t - 1.0) / 0.1)
    y = np.round(x / q) * q
    assert cal.quantum_of(y) == q
    assert cal.quantum_of(x) is None
    assert cal.still_fraction(y, h, q) == 0.5  # the first second still, the ramp not
