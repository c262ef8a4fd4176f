"""sim.campaign on a LocalCluster with one tiny draw: the rows, the summary, Parquet and CSV."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sim import campaign

ROOT = Path(__file__).resolve().parents[2]
BINARY = ROOT / "build" / "host" / "sins_replay"


@pytest.mark.skipif(not BINARY.exists(), reason="build/host/sins_replay missing: run make")
def test_tiny_campaign_on_local_cluster(tmp_path: Path) -> None:
    rows = campaign.run_draws([7], tmp_path / "work", None, 1, table_scale=0.02, maneuver_s=0.5,
                              warmup_s=0.25, binary=str(BINARY))
    assert sorted(r["set"] for r in rows) == sorted(campaign.SETS)
    assert all(np.isfinite(r["pos_err_m"]) and r["t_draw_s"] > 0 for r in rows)
    assert (tmp_path / "work" / "draw00007" / "calibration.md").exists()
    table = campaign.summarize(rows)
    assert sum("| dynamic |" in line for line in table) == len(campaign.SETS)
    campaign.write_table(rows, tmp_path / "r.parquet")
    campaign.write_table(rows, tmp_path / "r.csv")
    import pyarrow.parquet as pq
    back = pq.read_table(tmp_path / "r.parquet").to_pylist()
    assert [r["pos_err_m"] for r in back] == [r["pos_err_m"] for r in rows]
    assert (tmp_path / "r.csv").read_text().count("\n") == len(rows) + 1


def test_draw_respects_tolerances() -> None:
    p, t = campaign.draw(5, tol=0.03, offset_quanta=20.0)
    nominal = campaign.Params()
    for f in campaign.PHYS:  # the draw's own limits: +-3 %, 20 LSB of 2^-18
        assert np.all(np.abs(getattr(p, f) / getattr(nominal, f) - 1) <= 0.03)
    assert np.all(np.abs(np.concatenate([t.gbias, t.abias])) <= 20 * 2.0**-18)
    assert np.any(t.gmis != 0)


def test_correct_pickoff_inverts_the_plant_pickoff() -> None:
    """The plant applies (1 + scale) x + bias (sim/sensors.py); correct_pickoff undoes it."""
    from sim.sensors import simulate
    from sim.table import TABLE_ENV, TableRun, instrument_errors
    run = TableRun(e0=(0.3, 0.2, 0.1), rate=(1.0, -2.0, 1.5))
    _, t = campaign.draw(9)
    t.gmis[:] = 0.0
    t.amis[:] = 0.0
    p = campaign.Params()
    clean = simulate(run, p, 0.2, env=TABLE_ENV, quantum_rad=None, warmup_s=0.2)
    raw = simulate(run, p, 0.2, env=TABLE_ENV, quantum_rad=None, warmup_s=0.2,
                   errors=instrument_errors(t, 0.0, 1))
    assert np.abs(raw.beta - clean.beta).max() > 1e-5  # the terms do act
    fixed = campaign.correct_pickoff(raw, t)
    # an exact inverse: a few ulps of angles of 0.1-0.3 rad
    np.testing.assert_allclose(fixed.beta, clean.beta, rtol=0, atol=1e-15)
    np.testing.assert_allclose(fixed.phi, clean.phi, rtol=0, atol=1e-15)
