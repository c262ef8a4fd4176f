"""Acceptance: an independently generated 30 s maneuver through the three replay tools.

The plant (sim/) integrates eq. (1)-(2) with its own RK4 at 10 kHz from an analytic truth; the
three inversion models must differ the way the physics says, the dynamic model must meet the
accuracy budget, the float build must stay within 2x of the double build and the fixed-point
build within 2x of the float build (issue: fixed point checked against its float twin).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from sim.study import Row, accuracy_matrix, maneuver_log, table


@pytest.fixture(scope="module")
def rows(replay_bins: dict[str, Path]) -> dict[tuple[str, str], Row]:
    man, log = maneuver_log(30.0)
    result = accuracy_matrix(man, log)
    print("\n" + table(result))
    return {(r.model, r.build): r for r in result}


def test_every_input_row_has_one_output_row(rows: dict[tuple[str, str], Row]) -> None:
    assert all(r.err.rows == 30001 for r in rows.values())


@pytest.mark.parametrize("build", ["double", "float", "fixed"])
def test_dynamic_model_meets_budget(rows: dict[tuple[str, str], Row], build: str) -> None:
    e = rows[("dynamic", build)].err
    assert e.pos_err_end_m <= 0.05  # the budget (requirement); 0.0052 m measured on 7c53dfa
    assert e.att_err_max_deg <= 0.002  # the budget; 2.5e-4 deg measured on 7c53dfa


@pytest.mark.parametrize("build", ["double", "float", "fixed"])
def test_models_differ_as_the_physics_says(rows: dict[tuple[str, str], Row], build: str) -> None:
    lin, sta, dyn = (rows[(m, build)].err for m in ("linear", "static", "dynamic"))
    # static: tens of metres, a fraction of a degree; linear: hundreds of metres, ~10 degrees
    assert 5.0 <= sta.pos_err_end_m <= 100.0
    assert 0.05 <= sta.att_err_max_deg < 1.0
    assert lin.pos_err_end_m >= 100.0
    assert lin.att_err_max_deg >= 5.0
    assert lin.pos_err_end_m > 10 * sta.pos_err_end_m > 100 * dyn.pos_err_end_m
    assert lin.att_err_max_deg > 10 * sta.att_err_max_deg > 100 * dyn.att_err_max_deg


@pytest.mark.parametrize("model", ["linear", "static", "dynamic"])
def test_float_build_within_2x_of_double(rows: dict[tuple[str, str], Row], model: str) -> None:
    d, f = rows[(model, "double")].err, rows[(model, "float")].err
    assert f.pos_err_end_m <= 2.0 * d.pos_err_end_m
    assert f.att_err_max_deg <= 2.0 * d.att_err_max_deg
    assert f.vel_err_end_mps <= 2.0 * d.vel_err_end_mps


@pytest.mark.parametrize("model", ["linear", "static", "dynamic"])
def test_fixed_point_build_within_2x_of_float(rows: dict[tuple[str, str], Row], model: str) -> None:
    f, q = rows[(model, "float")].err, rows[(model, "fixed")].err
    assert q.pos_err_end_m <= 2.0 * f.pos_err_end_m
    assert q.att_err_max_deg <= 2.0 * f.att_err_max_deg
    assert q.vel_err_end_mps <= 2.0 * f.vel_err_end_mps
