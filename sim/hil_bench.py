"""The HIL benchmarks: real-time probes (the highest rate the rig sustains, its latency) and the
fault-injection soak."""

from __future__ import annotations

import sys
from pathlib import Path

from .hil_eval import evaluate, run_ok, soak_ok
from .hil_report import soak_table
from .hil_runs import OUT, PROBE_RATES, HilRun, execute, probe_runs


def probe_table(runs: list[HilRun], native: bool) -> tuple[float, list[dict]]:
    """Evaluates real-time probe runs; returns the highest rate that passed with at most
    SENDER_LATE_MAX of its samples sent late (0 if none)."""
    print(f"{'rate_hz':>8} {'lost':>5} {'sent_late':>9} {'missing':>8} {'unexplained':>11} "
          f"{'p50_ms':>8} {'p99_ms':>8} {'max_ms':>8} {'ok':>3} {'sustained':>9}   "
          f"({'native vcan' if native else 'inside the TCG VM'})")
    best, rows = 0.0, []
    for r in runs:
        if not r.result.exists():
            print(f"{r.rate_hz:8g}  the run failed (no result)")
            continue
        e = evaluate(r)
        rows.append(e)
        ok = run_ok(e)
        best = max(best, r.rate_hz) if ok and e["sustained"] else best
        print(f"{r.rate_hz:8g} {e['lost']:5d} {e['sender_late_samples']:9d} "
              f"{e['missing_total']:8d} {e['unexplained_missing']:11d} "
              f"{e['latency_p50_ms']:8.2f} {e['latency_p99_ms']:8.2f} {e['latency_max_ms']:8.2f} "
              f"{'yes' if ok else 'no':>3} {'yes' if e['sustained'] else 'no':>9}")
    print(f"highest sustained real-time rate: {best:g} Hz")
    return best, rows


def bench(native: bool, rates: tuple[float, ...] = PROBE_RATES) -> int:
    """Real-time runs of 10 s at each rate; the highest that passes is the sustained rate."""
    runs = probe_runs(rates)
    for r in runs:
        r.prepare()
    execute(runs, keep_going=True)
    probe_table(runs, native)
    return 0


def soak(seconds: float, rate: float, scenario: str = "cruise") -> int:
    """The fault-injection soak. Its vehicle must stay inside the DBC's position range (+-2000
    km) for the whole run and move slowly enough that a 200 ms blackout (held rates) costs less
    than the quantum's own drift: the cruise (10 min). In the 1 rad/s maneuver one blackout
    costs ~100 m by physics alone; the ascent lasts 120 s (all measured with sins_replay)."""
    run = HilRun("soak", scenario, "realtime", rate, seconds, decimate=5, soak=True)
    run.prepare()
    # the VM's job: boot, the schedule, the run itself, STOP (a soak past the default 3600 s
    # timeout was killed)
    if execute([run], vm_timeout_s=1.25 * seconds + 900.0) != 0:
        print("soak: the bus run failed", file=sys.stderr)
        return 1
    r = evaluate(run)
    bad = soak_ok(r)
    text = soak_table(r) + ("\nsoak: FAILED:\n  " + "\n  ".join(bad) if bad else "\nsoak: PASSED")
    print(text)
    (OUT / "soak.md").write_text("# Soak\n\n```\n" + text + "\n```\n")
    return 1 if bad else 0


def host_mem_mb() -> float:
    """This host's available memory in MB (MemAvailable), for a soak on its own vcan0."""
    for line in Path("/proc/meminfo").read_text().splitlines():
        if line.startswith("MemAvailable:"):
            return int(line.split()[1]) / 1024
    return 2048.0
