"""HIL on the host: make the runs (angle logs by the plant, init values), execute them over real
SocketCAN (vcan0 here, or inside the CAN VM of tools/canvm when the kernel has no CAN), then
evaluate against truth and against sins_replay and write build/hil/report.md.

    python -m sim.hil [--quick] [--realtime-rates 1000,500,250,200]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .csvio import angles_csv, read_solution
from .evaluate import errors
from .hil_bus import SOLUTION_SIGNALS
from .scenarios import SCENARIOS, Scenario, scenario_log

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "build" / "hil"
CANVM = ROOT / "tools" / "canvm" / "canvm.sh"
REPLAY = ROOT / "build" / "host" / "sins_replay"
# DBC scale of each solution signal (firmware/proto/sins.dbc)
SCALE = {
    "wx": 1e-5,
    "wy": 1e-5,
    "wz": 1e-5,
    "fx": 1e-4,
    "fy": 1e-4,
    "fz": 1e-4,
    "pitch": 2e-9,
    "yaw": 2e-9,
    "roll": 2e-9,
    "vx": 1e-4,
    "vy": 1e-4,
    "vz": 1e-4,
    "x": 1e-3,
    "y": 1e-3,
    "z": 1e-3,
    "lat": 2e-9,
    "lon": 2e-9,
    "h": 1e-3,
}


def initial_values(sc: Scenario) -> dict:
    """Launch point, initial attitude and velocity of a scenario, on the DBC's grid (SI, rad)."""
    traj = sc.make() if sc.make else None
    th, ps, ga = (
        (0.0, 0.0, 0.0) if traj is None else (float(x[0]) for x in traj.euler(np.zeros(1)))
    )
    v0 = [0.0, 0.0, 0.0] if traj is None else traj.velocity_launch(np.zeros(1))[0].tolist()
    e = sc.env
    a, lin = lambda x: round(x / 2e-9) * 2e-9, lambda x, s: round(x / s) * s  # DBC grid
    return {
        "lat": a(float(np.radians(e.lat_deg))),
        "lon": a(float(np.radians(e.lon_deg))),
        "alt": lin(e.alt_m, 1e-3),
        "azimuth": a(float(np.radians(e.az_deg))),
        "pitch": a(th),
        "yaw": a(ps),
        "roll": a(ga),
        "vel": [lin(v, 1e-4) for v in v0],
        "gravity": e.gravity,
        "rotation": e.rotation,
    }


@dataclass
class HilRun:
    name: str
    scenario: str
    mode: str
    rate_hz: float
    duration_s: float
    decimate: int = 1
    model: str = "dynamic"
    inject: bool = False
    log_formats: tuple[str, ...] = ()  # besides the candump -L .log: "asc", "blf"

    @property
    def angles(self) -> Path:
        return OUT / "runs" / f"{self.name}_angles.csv"

    @property
    def result(self) -> Path:
        return OUT / "runs" / f"{self.name}.npz"

    def prepare(self) -> None:
        sc = SCENARIOS[self.scenario]
        log = scenario_log(sc, rate_hz=self.rate_hz, duration_s=self.duration_s)
        q = 2.0**-18  # what the sensor frames carry (the paper's laws are not quantised)
        log.beta, log.phi = np.round(log.beta / q) * q, np.round(log.phi / q) * q
        self.angles.parent.mkdir(parents=True, exist_ok=True)
        self.angles.write_text(angles_csv(log))
        init = {
            **initial_values(sc),
            "rate": self.rate_hz,
            "model": self.model,
            "mode": self.mode,
            "decimate": self.decimate,
            "build": "double",
            "inject": self.inject,
        }
        (OUT / "runs" / f"{self.name}_init.json").write_text(json.dumps(init))

    def command(self) -> str:
        d = OUT / "runs"
        return (
            f".venv/bin/python -m sim.hil_bus {d}/{self.name}_angles.csv "
            f"{d}/{self.name}_init.json {self.result} --log {OUT}/{self.name}.log"
            + "".join(f" {OUT}/{self.name}.{ext}" for ext in self.log_formats)
        )


def execute(runs: list[HilRun], extra: str = "", keep_going: bool = False) -> int:
    """All runs in one go on a CAN-capable kernel (the VM when this one has none); keep_going
    runs the rest after a failed run (its result file is then missing)."""
    script = OUT / "runs" / "run_all.sh"
    for r in runs:
        r.result.unlink(missing_ok=True)
    lines = [*([] if keep_going else ["set -e"]), *[r.command() for r in runs]]
    if extra:
        lines.append(extra)
    script.write_text("\n".join(lines) + "\n")
    return subprocess.run(
        [str(CANVM), "--share", str(ROOT), "--", "sh", str(script)], cwd=ROOT, check=False
    ).returncode


def load(run: HilRun) -> tuple[dict[str, np.ndarray], dict]:
    """The run's solutions for the samples sent (in real time the node goes on propagating
    after the plant's last sample until STOP: those rows are dropped and counted)."""
    z = np.load(run.result, allow_pickle=False)
    st = {**json.loads(str(z["stats"])), "latency_s": z["latency_s"]}
    keep = z["k"] < st["samples"] - 1
    sol = {k: z[k][keep] for k in z.files if k not in ("stats", "latency_s")}
    st["solutions"] = int(keep.sum())
    st["after_end"] = int((~keep).sum())
    return sol, st


def replay_quantised(run: HilRun, sc: Scenario) -> dict[str, np.ndarray]:
    """sins_replay on the same samples, rounded to the DBC's resolution like the node's frames."""
    i = json.loads((OUT / "runs" / f"{run.name}_init.json").read_text())
    opts = ["--angles-rad", "--vel", ",".join(repr(v) for v in i["vel"]),
            "--gravity", sc.env.gravity, "--earth-rotation", "on" if sc.env.rotation else "off"]
    for key in ("lat", "lon", "alt", "azimuth", "pitch", "yaw", "roll"):
        opts += [f"--{key}", repr(i[key])]
    res = subprocess.run(
        [str(REPLAY), "--model", run.model, "--full-precision", *opts],
        input=run.angles.read_text(),
        capture_output=True,
        text=True,
        check=True,
    )
    sol = read_solution(res.stdout)
    return {s: np.round(sol[s] / SCALE[s]) * SCALE[s] for s in SOLUTION_SIGNALS}


def evaluate(run: HilRun) -> dict:
    sc = SCENARIOS[run.scenario]
    sol, st = load(run)
    lat = st["latency_s"]
    row = {
        "run": run.name,
        "scenario": run.scenario,
        "mode": run.mode,
        "rate_hz": run.rate_hz,
        "samples": st["samples"],
        "frames_sent": st["frames_sent"],
        "solutions": st["solutions"],
        "lost": st["solutions_expected"] - st["solutions"],
        "missed_deadlines": st["missed_deadlines"],
        "latency_p50_ms": float(np.percentile(lat, 50) * 1e3) if lat.size else float("nan"),
        "latency_p99_ms": float(np.percentile(lat, 99) * 1e3) if lat.size else float("nan"),
        "latency_max_ms": float(lat.max() * 1e3) if lat.size else float("nan"),
        "node_flag_missing": int(np.count_nonzero(sol["node_flags"] & 1)),
        "injected": st.get("injected", {}),
        "stop_acked": st.get("stop_result", 0) == 0,
        "acks": st.get("acks", []),
        **{k: int(v) for k, v in st["health"].items()},
    }
    k = sol["k"].astype(int)
    rep = replay_quantised(run, sc)
    diff = max(float(np.abs(sol[s] - rep[s][k]).max() / SCALE[s]) for s in SOLUTION_SIGNALS)
    row["max_diff_vs_replay_lsb"] = diff
    if sc.make is not None:
        e = errors(sol, sc.make(), sc.env)
        rep_sol = {s: rep[s][k] for s in SOLUTION_SIGNALS}  # the same rows as the node's
        rep_sol["t"], rep_sol["status"] = sol["t"], np.zeros(k.size)
        e_rep = errors(rep_sol, sc.make(), sc.env)
        row.update(
            pos_err_end_m=e.pos_err_end_m,
            att_err_max_deg=e.att_err_max_deg,
            replay_pos_err_end_m=e_rep.pos_err_end_m,
        )
    return row


def plots(runs: list[HilRun], out: Path) -> list[Path]:
    """Latency distribution of every run, and position error against time where there is truth."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .evaluate import error_series

    files = []
    fig, ax = plt.subplots(figsize=(7, 4))
    for r in runs:
        _, st = load(r)
        lat = st["latency_s"] * 1e3
        if lat.size:
            ax.hist(lat, bins=np.logspace(-1, 3, 80), histtype="step", label=r.name)
    ax.set(xscale="log", xlabel="latency, ms", ylabel="solutions",
           title="Last frame of sample k+1 -> first frame of the solution for k")
    ax.legend()
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    files.append(out / "latency.png")
    fig.savefig(files[-1], dpi=100)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 4))
    for r in runs:
        sc = SCENARIOS[r.scenario]
        if sc.make is None:
            continue
        sol, _ = load(r)
        e = error_series(sol, sc.make(), sc.env)
        ax.semilogy(e["t"], np.maximum(e["pos"], 1e-6), label=f"{r.name} ({r.rate_hz:g} Hz)")
    ax.set(xlabel="t, s", ylabel="position error, m", title="HIL: position error against truth")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    files.append(out / "position_error.png")
    fig.savefig(files[-1], dpi=100)
    plt.close(fig)
    return files


def report(rows: list[dict], path: Path, figures: list[Path] | None = None) -> str:
    cols = [
        "run",
        "mode",
        "rate_hz",
        "samples",
        "solutions",
        "lost",
        "missed_deadlines",
        "latency_p50_ms",
        "latency_p99_ms",
        "latency_max_ms",
        "max_diff_vs_replay_lsb",
        "pos_err_end_m",
        "replay_pos_err_end_m",
        "att_err_max_deg",
        "dup_count",
        "ooo_count",
        "dlc_count",
        "unknown_count",
        "late_count",
        "rejected_count",
        "refused_count",
        "node_flag_missing",
    ]
    fmt = lambda v: f"{v:.4g}" if isinstance(v, float) else str(v)  # noqa: E731
    lines = [
        "# HIL report",
        "",
        "The node (`build/host/sins_node`, double) on real SocketCAN (vcan0), fed by the plant "
        "through python-can. Latency: from the plant's send of the last frame of sample k+1 "
        "(the central differences need it) to the first frame of the solution for k. "
        "`max_diff_vs_replay_lsb`: largest difference from `sins_replay` on the same samples, "
        "in units of the DBC resolution.",
        "",
        "| " + " | ".join(cols) + " |",
        "|" + "---|" * len(cols),
    ]
    for r in rows:
        lines.append("| " + " | ".join(fmt(r.get(c, "")) for c in cols) + " |")
    lines += ["", "Bus logs (`candump -L` format): " + ", ".join(f"`{r['run']}.log`" for r in rows)]
    lines += [""] + [f"![{f.stem}]({f.name})" for f in figures or []]
    text = "\n".join(lines) + "\n"
    path.write_text(text)
    return text


def bench(native: bool, rates: tuple[float, ...] = (1000.0, 500.0, 250.0, 200.0, 100.0)) -> int:
    """Real-time runs of 10 s at each rate; the highest without loss is the sustained rate."""
    runs = [HilRun(f"bench_{int(r)}", "maneuver", "realtime", r, 10.0, decimate=5) for r in rates]
    for r in runs:
        r.prepare()
    execute(runs, keep_going=True)
    print(
        f"{'rate_hz':>8} {'lost':>5} {'late':>5} {'missing':>8} {'p50_ms':>8} {'p99_ms':>8} "
        f"{'max_ms':>8}   ({'native vcan' if native else 'inside the TCG VM'})"
    )
    best = 0.0
    for r in runs:
        if not r.result.exists():
            print(f"{r.rate_hz:8g}  the run failed (no result)")
            continue
        e = evaluate(r)
        ok = (e["lost"] == 0 and e.get("late_count", 0) == 0 and e["node_flag_missing"] == 0
              and e["stop_acked"])
        best = max(best, r.rate_hz) if ok else best
        print(
            f"{r.rate_hz:8g} {e['lost']:5d} {e.get('late_count', 0):5d} "
            f"{e['node_flag_missing']:8d} {e['latency_p50_ms']:8.2f} {e['latency_p99_ms']:8.2f} "
            f"{e['latency_max_ms']:8.2f}"
        )
    print(f"highest sustained real-time rate: {best:g} Hz")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short runs (the test suite)")
    ap.add_argument(
        "--realtime-rate",
        type=float,
        default=0.0,
        help="real-time rate, Hz (default: 1000 on native vcan, 200 in the VM)",
    )
    ap.add_argument("--bus-formats", nargs="*", default=[], choices=["asc", "blf"],
                    help="also write the bus logs in these formats (python-can's writers)")
    ap.add_argument("--evaluate-only", action="store_true", help="reuse the last bus runs")
    ap.add_argument("--bench", action="store_true", help="latency and sustained real-time rate")
    ap.add_argument("--bench-rates", type=float, nargs="+", help="rates for --bench, Hz")
    args = ap.parse_args()
    native = subprocess.run(["ip", "link", "show", "vcan0"], capture_output=True).returncode == 0
    rt = args.realtime_rate or (1000.0 if native else 50.0)
    if args.bench:
        return bench(native, *([tuple(args.bench_rates)] if args.bench_rates else []))
    dur = 5.0 if args.quick else 60.0
    runs = [
        HilRun("maneuver_lockstep", "maneuver", "lockstep", 1000.0, 5.0 if args.quick else 20.0),
        HilRun("maneuver_realtime", "maneuver", "realtime", rt, dur, decimate=10),
        HilRun("paper_lockstep", "paper", "lockstep", 1000.0, 2.0 if args.quick else 10.0),
    ]
    for r in runs:
        r.log_formats = tuple(args.bus_formats)
    t0 = time.monotonic()
    for r in runs:
        if not args.evaluate_only:
            r.prepare()
    print(
        f"hil: prepared {len(runs)} runs in {time.monotonic() - t0:.1f} s; running on "
        f"{'vcan0' if native else 'vcan0 inside the CAN VM (this kernel has no CAN)'}",
        flush=True,
    )
    rc = 0 if args.evaluate_only else execute(runs)
    if rc != 0:
        print(f"hil: the bus runs failed (exit {rc})", file=sys.stderr)
        return 1
    rows = [evaluate(r) for r in runs]
    print(report(rows, OUT / "report.md", plots(runs, OUT)))
    bad = []
    for r in rows:
        if r["lost"] or r["node_flag_missing"] or r.get("late_count", 0):
            bad.append(f"{r['run']}: {r['lost']} solutions lost, {r['node_flag_missing']} samples "
                       f"missing, {r.get('late_count', 0)} frames late")
        if not r["stop_acked"]:
            bad.append(f"{r['run']}: the node did not acknowledge STOP")
        if r["mode"] == "lockstep" and r["max_diff_vs_replay_lsb"] > 0:
            bad.append(f"{r['run']}: differs from sins_replay by {r['max_diff_vs_replay_lsb']} LSB")
        rep = r.get("replay_pos_err_end_m")
        if rep is not None and r["pos_err_end_m"] > max(2 * rep, rep + 0.05):
            bad.append(f"{r['run']}: position error {r['pos_err_end_m']:.3g} m against the "
                       f"replay's {rep:.3g} m")
    if bad:
        print("hil: FAILED:\n  " + "\n  ".join(bad), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
