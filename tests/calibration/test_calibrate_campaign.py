"""sim.campaign on a LocalCluster and on an existing cluster (`dask scheduler` + `dask worker`
subprocesses, --scheduler tcp://...) with one tiny draw: the rows, the summary, Parquet and CSV."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator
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


def _wait_for(path: Path, procs: list[subprocess.Popen], what: str,
              timeout_s: float = 60.0) -> None:
    t_end = time.monotonic() + timeout_s
    while not (path.exists() and path.stat().st_size > 0):
        for pr in procs:
            if pr.poll() is not None:
                raise RuntimeError(f"{what}: a dask process exited with {pr.returncode}")
        if time.monotonic() > t_end:
            raise RuntimeError(f"{what}: not ready after {timeout_s:g} s")
        time.sleep(0.2)


@pytest.fixture()
def dask_cluster(tmp_path: Path) -> Iterator[str]:
    """A scheduler on 127.0.0.1 (random port) and one single-thread worker, each a subprocess
    started from its own directory (not the client's), as on another host of a cluster."""
    wdir = tmp_path / "worker_host"
    wdir.mkdir()
    sfile = tmp_path / "scheduler.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs: list[subprocess.Popen] = []
    try:
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
             "--port", "0", "--no-dashboard", "--scheduler-file", str(sfile)],
            cwd=wdir, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        _wait_for(sfile, procs, "dask scheduler")
        address = json.loads(sfile.read_text())["address"]
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
             "--nworkers", "1", "--no-dashboard", "--local-directory", str(wdir)],
            cwd=wdir, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from dask.distributed import Client
        with Client(address, timeout=30) as c:
            c.wait_for_workers(1, timeout=60)
        yield address
    finally:
        for pr in reversed(procs):  # only the processes this fixture started
            pr.terminate()
        for pr in reversed(procs):
            try:
                pr.wait(timeout=20)
            except subprocess.TimeoutExpired:
                pr.kill()
                pr.wait()


@pytest.mark.skipif(not BINARY.exists(), reason="build/host/sins_replay missing: run make")
def test_campaign_on_existing_scheduler(dask_cluster: str, tmp_path: Path,
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """`--scheduler tcp://127.0.0.1:PORT`: the draw runs on the external worker (its own cwd),
    the results file and the per-draw files land under the client's --out, given relative."""
    assert dask_cluster.startswith("tcp://127.0.0.1:")
    client_dir = tmp_path / "client"
    client_dir.mkdir()
    monkeypatch.chdir(client_dir)
    seed = 3
    rc = campaign.main(["--scheduler", dask_cluster, "--seeds", str(seed), "--models", "dynamic",
                        "--table-scale", "0.02", "--maneuver-s", "0.5", "--warmup-s", "0.25",
                        "--no-sensitivity", "--instrument-terms", "--out", "out",
                        "--results", "r.csv"])
    assert rc == 0
    out = client_dir / "out"
    lines = (out / "r.csv").read_text().splitlines()
    head = lines[0].split(",")
    rows = [dict(zip(head, ln.split(","), strict=True)) for ln in lines[1:]]
    assert sorted(r["set"] for r in rows) == ["identified", "nominal", "true"]
    assert all(r["seed"] == str(seed) and r["model"] == "dynamic" for r in rows)
    assert all(np.isfinite(float(r["pos_err_m"])) and float(r["t_draw_s"]) > 0 for r in rows)
    # the worker wrote where the client's report links, not under its own cwd
    assert (out / "work" / f"draw{seed:05d}" / "calibration.md").exists()
    assert not (tmp_path / "worker_host" / "out").exists()
    report = (out / "report.md").read_text()
    assert "1 draws" in report and f"work/draw{seed:05d}/calibration.md" in report


@pytest.mark.parametrize("args, what", [
    (["--seeds", "1,x"], "comma list of integers"), (["--seeds", "-3"], ">= 0"),
    (["--seed", "-1"], ">= 0"), (["--models", "dynamic,kalman"], "unknown kalman"),
    (["--wobble-rad", "nan"], "--wobble-rad must be"), (["--table-scale", "0"], "--table-scale"),
    (["--warmup-s", "-1"], "--warmup-s must be"), (["--draws", "0"], "--draws must be"),
])
def test_bad_options_refused(args: list[str], what: str, capsys: pytest.CaptureFixture[str],
                             tmp_path: Path) -> None:
    with pytest.raises(SystemExit) as e:
        campaign.main([*args, "--out", str(tmp_path / "o")])
    assert e.value.code == 2 and what in capsys.readouterr().err
    assert not (tmp_path / "o").exists()  # refused before anything ran
