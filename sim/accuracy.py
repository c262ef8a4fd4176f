"""`make accuracy`: every scenario x model x build through the replay tools, a sample-rate and
sensor-noise sweep, and the report: build/accuracy/{results.json, report.md, *.png}."""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from . import __version__
from .evaluate import error_series, errors
from .scenarios import SCENARIOS, Scenario, scenario_log
from .sensors import NOISE_ON
from .study import MODELS, REPLAY, ROOT, replay

OUT = ROOT / "build" / "accuracy"
SWEEP_RATES = (250.0, 500.0, 1000.0, 2000.0)
KEYS = ("scenario", "model", "build", "rate_hz", "noise", "pos_err_end_m", "vel_err_end_mps",
        "att_err_max_deg")


@dataclass
class Run:
    total: int
    done: int = 0
    t0: float = time.monotonic()

    def progress(self, text: str) -> None:
        self.done += 1
        print(f"[{self.done:3d}/{self.total}] {time.monotonic() - self.t0:7.1f} s  {text}",
              flush=True)


def _row(sc: Scenario, model: str, build: str, rate: float, noise: bool, e) -> dict:
    vals = (None, None, None) if e is None else (e.pos_err_end_m, e.vel_err_end_mps,
                                                 e.att_err_max_deg)
    return dict(zip(KEYS, (sc.name, model, build, rate, noise, *vals), strict=True))


def _fmt(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.4g}"


def _paper_figures(sol: dict[str, np.ndarray], out: Path) -> list[Path]:
    """The paper's Fig. 3-5: components of the full acceleration, velocity and position."""
    t = sol["t"]
    V = np.column_stack([sol["vx"], sol["vy"], sol["vz"]])
    R = np.column_stack([sol["x"], sol["y"], sol["z"]])
    acc = np.gradient(V, t, axis=0)
    files = []
    for fig_no, data, what, unit in ((3, acc, "full acceleration", "m/s$^2$"),
                                     (4, V, "velocity", "m/s"), (5, R, "position", "m")):
        fig, ax = plt.subplots(figsize=(7, 4))
        for j, axis in enumerate("XYZ"):
            ax.plot(t, data[:, j], label=f"{axis}C")
        ax.set(xlabel="t, s", ylabel=f"{what}, {unit}",
               title=f"Paper scenario (Table 2 angles), dynamic model: {what} (Fig. {fig_no})")
        ax.grid(True, alpha=0.3)
        ax.legend()
        fig.tight_layout()
        path = out / f"paper_fig{fig_no}_{what.split()[-1]}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        files.append(path)
    return files


def _error_plot(sc: Scenario, series: dict[str, dict], out: Path) -> Path:
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for model, e in series.items():
        axes[0].semilogy(e["t"], np.maximum(e["pos"], 1e-9), label=model)
        axes[1].semilogy(e["t"], np.maximum(np.degrees(e["att"]), 1e-12), label=model)
    axes[0].set(ylabel="position error, m", title=f"{sc.name}: errors against truth (double)")
    axes[1].set(ylabel="attitude error, deg", xlabel="t, s")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.tight_layout()
    path = out / f"errors_{sc.name}.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _markdown(rows: list[dict], plots: list[Path], sweep_scenario: str) -> str:
    main = [r for r in rows if not r["noise"] and r["rate_hz"] == SCENARIOS[r["scenario"]].rate_hz]
    lines = ["# Accuracy report", "",
             "Errors against the plant's truth at the end of each scenario (`pos_err_end_m`, "
             "`vel_err_end_mps`) and over it (`att_err_max_deg`); instruments ideal but for the "
             "2^-18 rad quantisation. The `paper` scenario plays the paper's angle laws and has "
             "no truth.", "",
             "| scenario | rate, Hz | model | build | pos err end, m | vel err end, m/s | "
             "att err max, deg |", "|---|---|---|---|---|---|---|"]
    for r in main:
        lines.append(f"| {r['scenario']} | {r['rate_hz']:g} | {r['model']} | {r['build']} | "
                     f"{_fmt(r['pos_err_end_m'])} | {_fmt(r['vel_err_end_mps'])} | "
                     f"{_fmt(r['att_err_max_deg'])} |")
    lines += ["", f"## Sample rate and sensor noise (`{sweep_scenario}`, double build)", "",
              f"Noise on: white noise of {NOISE_ON.noise_rad:g} rad on every angle sample "
              "(seeded), before quantisation.", "",
              "| rate, Hz | noise | model | pos err end, m | att err max, deg |",
              "|---|---|---|---|---|"]
    sweep = sorted((r for r in rows if r["scenario"] == sweep_scenario and r["build"] == "double"),
                   key=lambda r: (r["rate_hz"], r["noise"], MODELS.index(r["model"])))
    for r in sweep:
        lines.append(f"| {r['rate_hz']:g} | {'on' if r['noise'] else 'off'} | {r['model']} | "
                     f"{_fmt(r['pos_err_end_m'])} | {_fmt(r['att_err_max_deg'])} |")
    lines += ["", "## Plots", ""] + [f"![{p.stem}]({p.name})" for p in plots]
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS), help="comma-separated subset")
    ap.add_argument("--sweep", default="maneuver", help="scenario of the rate and noise sweep")
    ap.add_argument("--duration-scale", type=float, default=1.0,
                    help="shorten every scenario by this factor (quick looks)")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    names = [n for n in args.scenarios.split(",") if n]
    args.out.mkdir(parents=True, exist_ok=True)
    n_sweep = (len(SWEEP_RATES) * 2 - 1) * len(MODELS) if args.sweep else 0
    run = Run(total=len(names) * len(MODELS) * len(REPLAY) + n_sweep)
    rows: list[dict] = []
    plots: list[Path] = []
    for name in names:
        sc = SCENARIOS[name]
        dur = sc.duration_s * args.duration_scale
        log = scenario_log(sc, duration_s=dur)
        traj = sc.make() if sc.make else None
        series = {}
        for build in REPLAY:
            for model in MODELS:
                if traj is None:
                    sol = replay(sc, _Zero(), log, model, build)
                    e = None
                    if model == "dynamic" and build == "double":
                        plots += _paper_figures(sol, args.out)
                else:
                    sol = replay(sc, traj, log, model, build)
                    e = errors(sol, traj, sc.env)
                    if build == "double":
                        series[model] = error_series(sol, traj, sc.env)
                rows.append(_row(sc, model, build, sc.rate_hz, False, e))
                run.progress(f"{name:9} {model:7} {build:6} {sc.rate_hz:6g} Hz  pos "
                             f"{_fmt(rows[-1]['pos_err_end_m']):>9} m  att "
                             f"{_fmt(rows[-1]['att_err_max_deg']):>9} deg")
        if series:
            plots.append(_error_plot(sc, series, args.out))
    if args.sweep:
        sc = SCENARIOS[args.sweep]
        traj = sc.make()
        dur = sc.duration_s * args.duration_scale
        for rate in SWEEP_RATES:
            for noise in (False, True):
                if rate == sc.rate_hz and not noise and sc.name in names:
                    continue  # already in the main table
                log = scenario_log(sc, rate_hz=rate, duration_s=dur,
                                   errors=NOISE_ON if noise else None)
                for model in MODELS:
                    e = errors(replay(sc, traj, log, model, "double"), traj, sc.env)
                    rows.append(_row(sc, model, "double", rate, noise, e))
                    run.progress(f"{sc.name:9} {model:7} double {rate:6g} Hz  noise "
                                 f"{'on ' if noise else 'off'} pos {e.pos_err_end_m:9.4g} m  att "
                                 f"{e.att_err_max_deg:9.4g} deg")
    (args.out / "results.json").write_text(json.dumps(rows, indent=1) + "\n")
    report = _markdown(rows, plots, args.sweep)
    (args.out / "report.md").write_text(report)
    print()
    print(report.split("## Plots")[0].strip())
    print(f"\nwrote {args.out / 'results.json'}, {args.out / 'report.md'} and {len(plots)} plots")
    return 0


class _Zero:
    """Initial conditions of the paper scenario: level, at rest."""

    vel0 = (0.0, 0.0, 0.0)

    def euler(self, t: np.ndarray, order: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        z = np.zeros_like(t, dtype=float)
        return z, z, z

    def velocity_launch(self, t: np.ndarray) -> np.ndarray:
        return np.zeros((np.size(t), 3))


if __name__ == "__main__":
    sys.exit(main())
