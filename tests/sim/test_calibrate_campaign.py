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
    assert sum("| dynamic |" in line for line in table) == 3
    campaign.write_table(rows, tmp_path / "r.parquet")
    campaign.write_table(rows, tmp_path / "r.csv")
    import pyarrow.parquet as pq
    back = pq.read_table(tmp_path / "r.parquet").to_pylist()
    assert [r["pos_err_m"] for r in back] == [r["pos_err_m"] for r in rows]
    assert (tmp_path / "r.csv").read_text().count("\n") == len(rows) + 1


def test_draw_respects_tolerances() -> None:
    p, t = campaign.draw(5, tol=0.03, offset_quanta=20.0)
    nominal = campaign.Params()
    for f in campaign.PHYS:
        assert np.all(np.abs(getattr(p, f) / getattr(nominal, f) - 1) <= 0.03)
    assert np.all(np.abs(np.concatenate([t.gbias, t.abias])) <= 20 * 2.0**-18)
    assert np.any(t.gmis != 0)
