"""The HIL report: build/hil/report.md (a row per run), its figures, the soak's table."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .hil_runs import HilRun, load, scenario_of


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
        sc = scenario_of(r.scenario)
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


def report(rows: list[dict], path: Path, figures: list[Path] | None = None,
           where: str = "") -> str:
    cols = [
        "run",
        "mode",
        "rate_hz",
        "samples",
        "solutions",
        "lost",
        "send_late_p99_ms",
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
        "overrun_count",
        "kernel_backlog_drops",
        "node_flag_missing",
        "sender_late_samples",
        "sender_late_max_ms",
        "missing_total",
        "missing_events",
        "unexplained_missing",
        "aliased_samples",
        "replay_all_samples_pos_err_end_m",
    ]
    fmt = lambda v: f"{v:.4g}" if isinstance(v, float) else str(v)  # noqa: E731
    lines = [
        "# HIL report",
        "",
        "The node (`build/host/sins_node`, double) on real SocketCAN (vcan0). The plant builds "
        "the schedule (every frame, its send time) and `tools/hil/canplay.c` plays it and "
        "records the bus: in lockstep each sample after the solution of the one before, in "
        "real time at its tick, dropping a sample that went stale as a sensor would. "
        "Latency: from the send of the last frame of sample k+1 (the central differences need "
        "it) to the first frame of the solution for k. `send_late_p99_ms`: the 99th percentile "
        "of how late the plant put a sample's last frame on the bus after the sample's tick "
        "(0 in lockstep). `max_diff_vs_replay_lsb`: largest difference from `sins_replay` on the "
        "same samples, in units of the DBC resolution. Real time: `sender_late_samples` are "
        "samples the plant put on the bus more than NODE_RT_DELAY - 1 periods after their tick "
        "or dropped as stale (a host stall on the plant's side); every sample the node flags "
        "missing must be one of them, or one whose frame the kernel delivered after the "
        "deadline (`unexplained_missing` = 0), and named by a NODE_EVENT frame "
        "(`missing_events`); the replay then runs with the same samples missing, so "
        "`max_diff_vs_replay_lsb` = 0 holds in real time too. `aliased_samples`: samples a "
        "frame the host put on the bus 14 or more periods late can be taken for (its 4-bit "
        "sequence number aliases onto a sample 16 on); a run with any is not judged on "
        "accuracy (the sender broke the protocol's contract, the node cannot tell). "
        "A rate is sustained when at most "
        "5% of its samples are late. `probe_*` rows are the 10 s probes (4, 2 and 1 kHz, 200 "
        "solution sets per second; above 1 kHz without the node's 1 Mbit/s bus-load check, "
        "since vcan has no bit rate): the highest rate the rig sustains.",
        "",
        f"Bus: {where or 'not recorded'}.",
        "",
        "| " + " | ".join(cols) + " |",
        "|" + "---|" * len(cols),
    ]
    for r in rows:
        lines.append("| " + " | ".join(fmt(r.get(c, "")) for c in cols) + " |")
    for r in rows:
        if "align_line" in r:  # issue 14: CMD ALIGN, then the maneuver
            lines += ["", f"Self-alignment (`{r['run']}`): `sins_replay --align`: "
                      f"`{r['align_line']}`; the node's ALIGN_RESULT status {r['align_status']} "
                      f"(0 ok), heading {r['align_heading_deg']:.4f} deg; nav_mode ALIGNING to "
                      f"the window's end, NAVIGATING from it: {r['align_modes_ok']}."]
    lines += ["", "Bus logs (`candump -L` format): " + ", ".join(f"`{r['run']}.log`" for r in rows)]
    lines += [""] + [f"![{f.stem}]({f.name})" for f in figures or []]
    text = "\n".join(lines) + "\n"
    path.write_text(text)
    return text


def soak_table(r: dict) -> str:
    inj, cnt = r["soak_injected"], r["soak_counted"]
    lines = [f"soak: {r['samples']} samples at {r['rate_hz']:g} Hz in real time",
             f"{'fault':>16} {'injected':>9} {'counted':>8}"]
    for key, name in (("missing", "missing samples"), ("dup_count", "duplicates"),
                      ("dlc_count", "wrong DLC"), ("unknown_count", "unknown IDs"),
                      ("rejected_count", "out of range"), ("refused_count", "refused cmds")):
        lines.append(f"{name:>16} {inj[key]:9d} {cnt[key]:8d}")
    lines.append(f"dropped frames {inj['dropped_frames']}, reorderings {inj['reordered']} "
                 f"(absorbed), silences {inj['silences']} x 200 ms; extra missing samples (host "
                 f"stalls on the plant's side, each sent late) {cnt['missing'] - inj['missing']}")
    lines.append(f"solution sets {r['solutions']} of {r['solutions'] + r['lost']}, incomplete "
                 f"{r.get('incomplete_sets', 0)}; frames the kernel dropped from its receive "
                 f"backlog: {r.get('kernel_backlog_drops', 0)}")
    lines.append(f"frames the host's stalls put on the bus after the node's deadline: "
                 f"{r['host_late_frames']} (latest {r['bus_late_max_ms']:.0f} ms); largest "
                 f"difference from sins_replay on the node's samples: "
                 f"{r['max_diff_vs_replay_lsb']:g} LSB")
    yes = {True: "yes", False: "NO"}
    lines.append(f"flags up in every silence {yes[r['soak_flags_up_in_silence']]}, down after "
                 f"{yes[r['soak_flags_down_after']]}; up at every out-of-range sample "
                 f"{yes[r['soak_flags_up_when_rejected']]}, down after "
                 f"{yes[r['soak_flags_down_after_rejected']]}; non-finite values on the bus "
                 f"{r['soak_nonfinite']}; overruns {r.get('overrun_count', 0)}, late frames "
                 f"{r.get('late_count', 0)}; solution latency p50 {r['latency_p50_ms']:.2f} ms, "
                 f"p99 {r['latency_p99_ms']:.1f} ms, max {r['latency_max_ms']:.0f} ms")
    lines.append(f"position error {r['pos_err_end_m']:.4g} m; clean run on this host (missing "
                 f"only the {r.get('host_missing_samples', 0)} samples its stalls took) "
                 f"{r.get('replay_host_missing_pos_err_end_m', float('nan')):.4g} m; with every "
                 f"sample {r.get('replay_all_samples_pos_err_end_m', float('nan')):.4g} m; "
                 f"replay of the node's samples {r['replay_pos_err_end_m']:.4g} m")
    return "\n".join(lines)
