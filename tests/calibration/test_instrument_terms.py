"""Issue 13 item 1: the cores' instrument terms against the plant, and their --params keys.

The plant (sim/sensors.py) applies pickoff offsets, scale errors and mounting misalignment
(SensorErrors carrying exactly the terms of sim.params.InstrumentTerms); the replay tools, given
the same terms in --params, must bring the error back to the clean level (no instrument errors)
in every build, while the nominal (zero) terms on the same log are orders of magnitude off.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from sim.campaign import draw
from sim.evaluate import errors, run_replay
from sim.params import InstrumentTerms, Params
from sim.sensors import simulate
from sim.table import instrument_errors
from sim.truth import Env, maneuver_default

ENV = Env(gravity="flat", rotation=False)
DURATION_S = 8.0


def _terms() -> InstrumentTerms:
    """Issue 13 item 3's draw (offsets +-20 quanta, scale +-0.1%) with 3 mrad misalignment."""
    _, t = draw(1)
    t.gmis *= 3.0
    t.amis *= 3.0
    return t


@pytest.fixture(scope="module")
def runs(replay_bins: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> dict:
    wd = tmp_path_factory.mktemp("terms")
    traj, p, terms = maneuver_default(), Params(), _terms()
    clean = simulate(traj, p, DURATION_S, env=ENV)
    log = simulate(traj, p, DURATION_S, env=ENV, errors=instrument_errors(terms, 0.0, 4))
    p.write(wd / "nominal.params", None)
    p.write(wd / "true.params", terms)
    out = {}
    for build, exe in replay_bins.items():
        for model in ("static", "dynamic"):
            for name, lg, par in (("clean", clean, "nominal"), ("nominal", log, "nominal"),
                                  ("true", log, "true")):
                opts = ["--gravity", "flat", "--earth-rotation", "off",
                        "--params", str(wd / f"{par}.params")]
                sol = run_replay(exe, lg, traj, model, opts)
                out[(build, model, name)] = (errors(sol, traj, ENV), sol)
    return out


@pytest.mark.parametrize("build", ["double", "float", "fixed"])
def test_true_terms_bring_the_dynamic_model_back_to_clean(runs: dict, build: str) -> None:
    clean, nominal, true = (runs[(build, "dynamic", n)][0] for n in ("clean", "nominal", "true"))
    print(f"{build}: clean {clean.pos_err_end_m:.3g} m, nominal terms {nominal.pos_err_end_m:.3g}"
          f" m, true terms {true.pos_err_end_m:.3g} m")
    assert nominal.pos_err_end_m > 0.3                 # the errors are visible (1.3 m)
    assert true.pos_err_end_m <= 3.0 * clean.pos_err_end_m + 2e-3
    assert true.att_err_end_deg <= 3.0 * clean.att_err_end_deg + 1e-4
    assert nominal.pos_err_end_m > 100.0 * true.pos_err_end_m


@pytest.mark.parametrize("build", ["double", "float", "fixed"])
def test_true_terms_bring_the_static_model_back_to_clean(runs: dict, build: str) -> None:
    clean, nominal, true = (runs[(build, "static", n)][0] for n in ("clean", "nominal", "true"))
    assert abs(true.pos_err_end_m - clean.pos_err_end_m) <= 0.01 * clean.pos_err_end_m
    assert abs(nominal.pos_err_end_m - clean.pos_err_end_m) > 0.1 * clean.pos_err_end_m


@pytest.mark.parametrize("build", ["float", "fixed"])
def test_builds_agree_with_the_terms_on(runs: dict, build: str) -> None:
    d, o = runs[("double", "dynamic", "true")][1], runs[(build, "dynamic", "true")][1]
    for k in ("wx", "wy", "wz"):
        assert np.max(np.abs(d[k] - o[k])) < 1e-4
    for k in ("x", "y", "z"):
        assert np.max(np.abs(d[k] - o[k])) < 5e-3


def _replay_with(exe: Path, tmp_path: Path, text: str) -> subprocess.CompletedProcess:
    par = tmp_path / "p.params"
    par.write_text(text)
    return subprocess.run([str(exe), "--params", str(par)], input="t,beta_x\n", capture_output=True,
                          text=True, check=False)


@pytest.mark.parametrize("build", ["double", "float", "fixed"])
@pytest.mark.parametrize("line", ["gscale2 = -1", "ascale1 = 0.5", "gscale3 = nan",
                                  "abias2 = 1.6", "gbias1 = inf", "gmis1_z = 0.1",
                                  "amis3_x = -0.2"])
def test_out_of_range_terms_are_refused_with_file_and_line(
        replay_bins: dict[str, Path], tmp_path: Path, build: str, line: str) -> None:
    r = _replay_with(replay_bins[build], tmp_path, f"# terms\nH1 = 0.237\n{line}\n")
    assert r.returncode == 1
    if "nan" in line or "inf" in line:  # the parser refuses them first, naming the line
        assert "p.params:3: " in r.stderr and "finite" in r.stderr
    else:
        assert f"p.params:3: {line.split()[0]}" in r.stderr
        assert "not accepted" in r.stderr and "0.5" in r.stderr


@pytest.mark.parametrize("key", ["gmis1", "gmis1_w", "gmis4_x", "gbias", "gbias12", "xbias1",
                                 "gscale1_x", "amis2_xx"])
def test_malformed_term_keys_are_unknown(replay_bins: dict[str, Path], tmp_path: Path,
                                          key: str) -> None:
    r = _replay_with(replay_bins["double"], tmp_path, f"{key} = 0\n")
    assert r.returncode == 1 and f"unknown parameter '{key}'" in r.stderr


def test_every_contract_key_is_accepted_and_documented(replay_bins: dict[str, Path],
                                                       tmp_path: Path) -> None:
    lines = InstrumentTerms().lines()
    assert len(lines) == 30
    for exe in replay_bins.values():
        r = _replay_with(exe, tmp_path, "\n".join(lines) + "\n")
        assert "unknown parameter" not in r.stderr and "not accepted" not in r.stderr
    h = subprocess.run([str(replay_bins["double"]), "--help"], capture_output=True, text=True,
                       check=True).stdout
    for k in ("gbias1..3", "gscale1..3", "gmis1..3_x/_y/_z", "abias1..3", "ascale1..3",
              "amis1..3_x/_y/_z"):
        assert k in h
