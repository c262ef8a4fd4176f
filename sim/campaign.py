"""Calibration pipeline and campaigns (docs/calibration.md).

One draw: instruments from tolerances (+-3% on each parameter, offsets +-20 quanta, 1 mrad
misalignment, 1e-6 rad noise, quantisation) -> the table program -> sim.calibrate -> the
maneuver replayed (build/host/sins_replay --params) with the nominal, identified and true
parameters. `python -m sim.campaign --draws 1 --report build/calib/report.md` is `make
calibrate`; N draws run as Dask distributed tasks (LocalCluster, or --scheduler tcp://HOST:PORT).

The params files are written with the physical keys only (`--instrument-terms` adds gbias1 ...
once the replay accepts them): offsets and misalignment are then identified and reported, but not
applied in the replay.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from . import __version__
from .api import replay, replay_binary
from .calibrate import calibrate, plot_residuals, report_md
from .evaluate import errors
from .params import AX_GIMBAL, InstrumentTerms, Params
from .sensors import AngleLog, simulate
from .table import WOBBLE_RAD, instrument_errors, write_runs
from .truth import Env, maneuver_default

QUANTUM_RAD = 2.0**-18
PHYS = ("Q", "H", "C", "B", "b", "m", "L", "ky", "I", "kd")
SETS = ("nominal", "identified", "true", "identified_pickoff", "true_pickoff")


def draw(seed: int, tol: float = 0.03, offset_quanta: float = 20.0, mis_rad: float = 1e-3,
         scale_tol: float = 1e-3) -> tuple[Params, InstrumentTerms]:
    """One instrument set: uniform +-tol on each parameter, +-offset_quanta, N(0, mis_rad) per
    misalignment component, uniform +-scale_tol pickoff scale."""
    rng = np.random.default_rng(seed)
    p = Params()
    for f in PHYS:
        getattr(p, f)[:] *= 1 + rng.uniform(-tol, tol, 3)
    q = offset_quanta * QUANTUM_RAD
    t = InstrumentTerms(gbias=rng.uniform(-q, q, 3), abias=rng.uniform(-q, q, 3),
                        gscale=rng.uniform(-scale_tol, scale_tol, 3),
                        ascale=rng.uniform(-scale_tol, scale_tol, 3),
                        gmis=rng.normal(0, mis_rad, (3, 3)), amis=rng.normal(0, mis_rad, (3, 3)))
    return p, t


def fold_scale(p: Params, t: InstrumentTerms) -> Params:
    """The pickoff scale folded into Q/C, H/C and mL/ky, as sim.calibrate does for a replay
    without the instrument keys (the same treatment for the true and identified sets)."""
    q = Params(**{f: getattr(p, f).copy() for f in (*PHYS, "Qco")})
    q.Q *= 1 + t.gscale
    q.H *= 1 + t.gscale
    q.m *= 1 + t.ascale
    return q


def correct_pickoff(log: AngleLog, t: InstrumentTerms) -> AngleLog:
    """x = (y - bias) / (1 + scale) per instrument, as the core will (docs/calibration.md)."""
    beta, phi = log.beta.copy(), log.phi.copy()
    for i in range(3):
        g = AX_GIMBAL[i]
        beta[:, g] = (beta[:, g] - t.gbias[i]) / (1 + t.gscale[i])
        phi[:, g] = (phi[:, g] - t.abias[i]) / (1 + t.ascale[i])
    return AngleLog(t=log.t, beta=beta, phi=phi)


def one_draw(seed: int, workdir: str, table_scale: float = 1.0, maneuver_s: float = 30.0,
             models: tuple[str, ...] = ("dynamic",), instrument_terms: bool = False,
             binary: str | None = None, warmup_s: float = 1.0,
             wobble_rad: float = WOBBLE_RAD) -> list[dict]:
    """Table program -> calibration -> maneuver for one draw; one row per model and set."""
    t0 = time.perf_counter()
    p, terms = draw(seed)
    wd = Path(workdir) / f"draw{seed:05d}"
    runs = write_runs(wd / "runs", p, terms, noise_rad=1e-6, seed=seed, scale=table_scale,
                      warmup_s=warmup_s, wobble_rad=wobble_rad)
    t_table = time.perf_counter() - t0
    res = calibrate(runs)
    t_cal = time.perf_counter() - t0 - t_table
    plot_residuals(res, wd / "residuals.png")
    (wd / "calibration.md").write_text(report_md(res, wd / "residuals.png"))
    env = Env(gravity="flat", rotation=False)
    traj = maneuver_default()
    log = simulate(traj, p, maneuver_s, env=env, errors=instrument_errors(terms, 1e-6, seed + 3))
    true_p = p if instrument_terms else fold_scale(p, terms)
    sets = {"nominal": (Params(), None, log), "true": (true_p, terms, log),
            "identified": (res.params if instrument_terms else res.params_folded, res.terms, log)}
    if not instrument_terms:  # what the pickoff terms will give: applied to the log in Python
        sets["identified_pickoff"] = (res.params, None, correct_pickoff(log, res.terms))
        sets["true_pickoff"] = (p, None, correct_pickoff(log, terms))
    rows = []
    for name, (pp, tt, lg) in sets.items():
        path = wd / f"{name}.params"
        pp.write(path, tt, instrument_terms=instrument_terms)
        for model in models:
            sol = replay(lg, traj, env, model=model, extra=["--params", str(path)],
                         binary=Path(binary) if binary else None)
            e = errors(sol, traj, env)
            rows.append({"seed": seed, "model": model, "set": name,
                         "pos_err_m": e.pos_err_end_m, "att_err_deg": e.att_err_end_deg})
    t_all = time.perf_counter() - t0
    for r in rows:
        r.update(t_table_s=t_table, t_calibrate_s=t_cal, t_draw_s=t_all)
    return rows


def sensitivity(models: tuple[str, ...], maneuver_s: float, binary: str | None) -> list[dict]:
    """Position/attitude error per +1% on each parameter (all three instruments), exact plant."""
    env = Env(gravity="flat", rotation=False)
    traj = maneuver_default()
    log = simulate(traj, Params(), maneuver_s, env=env)
    out = []
    with tempfile.TemporaryDirectory() as td:
        for f in (None, *PHYS):
            p = Params()
            if f:
                getattr(p, f)[:] *= 1.01
            path = Path(td) / "p.params"
            p.write(path)
            for model in models:
                sol = replay(log, traj, env, model=model, extra=["--params", str(path)],
                             binary=Path(binary) if binary else None)
                e = errors(sol, traj, env)
                out.append({"param": f or "exact", "model": model, "pos_err_m": e.pos_err_end_m,
                            "att_err_deg": e.att_err_end_deg})
    return out


def summarize(rows: list[dict]) -> list[str]:
    out = ["| model | parameters | draws | position error median | 95th pct | attitude median | "
           "95th pct |", "|---|---|---|---|---|---|---|"]
    for model in sorted({r["model"] for r in rows}):
        for s in SETS:
            sel = [r for r in rows if r["model"] == model and r["set"] == s]
            if not sel:
                continue
            pe = np.array([r["pos_err_m"] for r in sel])
            ae = np.array([r["att_err_deg"] for r in sel])
            out.append(f"| {model} | {s} | {len(sel)} | {np.median(pe):.4g} m | "
                       f"{np.percentile(pe, 95):.4g} m | {np.median(ae):.3g} deg | "
                       f"{np.percentile(ae, 95):.3g} deg |")
    return out


def write_table(rows: list[dict], path: Path) -> None:
    if path.suffix == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq
        pq.write_table(pa.Table.from_pylist(rows), path)
    else:
        keys = list(rows[0])
        lines = [",".join(keys)] + [",".join(str(r[k]) for k in keys) for r in rows]
        path.write_text("\n".join(lines) + "\n")


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4))
    model = "dynamic" if any(r["model"] == "dynamic" for r in rows) else rows[0]["model"]
    for s in SETS:
        pe = [r["pos_err_m"] for r in rows if r["set"] == s and r["model"] == model]
        if not pe:
            continue
        ax.plot(sorted(pe), np.linspace(0, 1, len(pe)), marker=".", label=s)
    ax.set_xscale("log")
    ax.set_xlabel(f"position error at the end of the maneuver (m), {model} model")
    ax.set_ylabel("fraction of draws")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def run_draws(seeds: list[int], workdir: Path, scheduler: str | None, workers: int,
              **kw: object) -> list[dict]:
    from dask.distributed import Client, LocalCluster, as_completed, progress
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0")
        client = Client(cluster)
    try:
        futs = [client.submit(one_draw, s, str(workdir), pure=False, **kw) for s in seeds]
        tty = sys.stderr.isatty()
        if tty:
            progress(futs)  # the bar; a log gets one line per finished draw instead
        rows: list[dict] = []
        for k, fut in enumerate(as_completed(futs), 1):
            rows += fut.result()
            if not tty:
                print(f"draw {k}/{len(futs)} done", file=sys.stderr, flush=True)
        return sorted(rows, key=lambda r: (r["seed"], r["model"], r["set"]))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="sins-campaign", description=__doc__.split("\n\n")[0],
                                 epilog="docs/calibration.md: method, figures, clusters")
    ap.add_argument("--draws", type=int, default=100, help="instrument draws (default 100)")
    ap.add_argument("--seed", type=int, default=1, help="first draw's seed")
    ap.add_argument("--models", default="linear,static,dynamic",
                    help="comma list of linear,static,dynamic (default all three)")
    ap.add_argument("--scheduler", help="tcp://HOST:PORT of a running Dask scheduler "
                    "(default: a LocalCluster on this machine)")
    ap.add_argument("--workers", type=int, default=2, help="LocalCluster workers (default 2)")
    ap.add_argument("--table-scale", type=float, default=1.0,
                    help="shorten every table run by this factor (tests)")
    ap.add_argument("--maneuver-s", type=float, default=30.0)
    ap.add_argument("--warmup-s", type=float, default=1.0,
                    help="plant warm-up before each table run (default 1 s)")
    ap.add_argument("--wobble-rad", type=float, default=WOBBLE_RAD,
                    help=f"the table program's slow wobble per Euler angle (default "
                    f"{WOBBLE_RAD:g} rad; 0: the constant spins and dwells without it)")
    ap.add_argument("--seeds", help="comma list of draw seeds (instead of --seed/--draws)")
    ap.add_argument("--instrument-terms", action="store_true",
                    help="write gbias.. keys into the params files (needs a replay accepting "
                         "them)")
    ap.add_argument("--no-sensitivity", action="store_true")
    ap.add_argument("--out", type=Path, default=Path("build/calib"), help="output directory")
    ap.add_argument("--results", default="campaign.parquet",
                    help="results file name in --out (.parquet or .csv)")
    ap.add_argument("-V", "--version", action="version", version=f"%(prog)s {__version__}")
    a = ap.parse_args(argv)
    if a.draws < 1:
        ap.error("--draws must be >= 1")
    for name, v, lo, hi in (("--table-scale", a.table_scale, 1e-6, 10.0),
                            ("--maneuver-s", a.maneuver_s, 1e-3, 3600.0),
                            ("--warmup-s", a.warmup_s, 0.0, 60.0),
                            ("--wobble-rad", a.wobble_rad, 0.0, 0.2)):
        if not lo <= v <= hi:  # also refuses nan
            ap.error(f"{name} must be in {lo:g}..{hi:g}, not {v!r}")
    if a.seeds:
        try:
            seeds = [int(x) for x in a.seeds.split(",")]
        except ValueError:
            ap.error(f"--seeds must be a comma list of integers, not {a.seeds!r}")
        a.draws, a.seed = len(seeds), seeds[0]
    else:
        seeds = list(range(a.seed, a.seed + a.draws))
    if min(seeds) < 0:
        ap.error("--seed/--seeds must be >= 0")
    models = tuple(m.strip() for m in a.models.split(","))
    bad = [m for m in models if m not in ("linear", "static", "dynamic")]
    if bad:
        ap.error(f"--models: unknown {','.join(bad)} (linear, static, dynamic)")
    # absolute: the workers (other hosts, other cwd) write the per-draw files under the client's
    # --out, which a cluster shares; a relative path would land in each worker's own cwd
    a.out = a.out.resolve()
    a.out.mkdir(parents=True, exist_ok=True)
    binary = str(replay_binary())
    kw = dict(table_scale=a.table_scale, maneuver_s=a.maneuver_s, models=models,
              instrument_terms=a.instrument_terms, binary=binary, warmup_s=a.warmup_s,
              wobble_rad=a.wobble_rad)
    t0 = time.perf_counter()
    rows = run_draws(seeds, a.out / "work", a.scheduler, a.workers, **kw)
    wall = time.perf_counter() - t0
    write_table(rows, a.out / a.results)
    plot(rows, a.out / "campaign_errors.png")
    md = [f"# Calibration campaign: {a.draws} draws, {a.maneuver_s:g} s maneuver", "",
          f"Wall time {wall:.1f} s; one draw on one core: "
          f"{np.median([r['t_draw_s'] for r in rows]):.1f} s (table program "
          f"{np.median([r['t_table_s'] for r in rows]):.1f} s, calibration "
          f"{np.median([r['t_calibrate_s'] for r in rows]):.1f} s).", "",
          *summarize(rows), "", "![errors](campaign_errors.png)", ""]
    if a.draws == 1:
        md += ["## The draw", "", "| model | parameters | position error | attitude error |",
               "|---|---|---|---|"]
        md += [f"| {r['model']} | {r['set']} | {r['pos_err_m']:.4g} m | "
               f"{r['att_err_deg']:.3g} deg |" for r in rows]
        md += ["", f"Identification report with residual plots: "
               f"[work/draw{a.seed:05d}/calibration.md](work/draw{a.seed:05d}/calibration.md).",
               ""]
    if not a.no_sensitivity:
        sens = sensitivity(models, a.maneuver_s, binary)
        md += ["## Sensitivity: +1% on each parameter (all three instruments)", "",
               "| parameter | model | position error | attitude error |", "|---|---|---|---|"]
        md += [f"| {r['param']} | {r['model']} | {r['pos_err_m']:.4g} m | "
               f"{r['att_err_deg']:.3g} deg |" for r in sens]
    (a.out / "report.md").write_text("\n".join(md) + "\n")
    print("\n".join(summarize(rows)))
    print(f"wrote {a.out / 'report.md'}, {a.out / a.results}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
