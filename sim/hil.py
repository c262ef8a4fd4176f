"""HIL on the host: make the runs (angle logs by the plant, init values), execute them over real
SocketCAN (vcan0 here, or inside the CAN VM of tools/canvm when the kernel has no CAN), then
evaluate against truth and against sins_replay and write build/hil/report.md.

    python -m sim.hil [--quick] [--realtime-rate HZ] [--bench [--bench-rates HZ ...]] [--soak S]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

from . import __version__
from .hil_bench import bench, host_mem_mb, probe_table, soak
from .hil_bus import check_soak_seconds
from .hil_eval import (  # noqa: F401 (the pieces by their old names: tests, other tools)
    SCALE,
    SENDER_LATE_MAX,
    aliased_by_late_frames,
    evaluate,
    failures,
    host_explained,
    realtime_checks,
    replay_quantised,
    run_ok,
    sender_late,
    soak_checks,
    soak_ok,
)
from .hil_report import plots, report, soak_table  # noqa: F401
from .hil_runs import (  # noqa: F401
    ALIGN_MANEUVER_S,
    OUT,
    PROBE_RATES,
    REALTIME_HZ,
    ROOT,
    HilRun,
    execute,
    initial_values,
    load,
    probe_runs,
    scenario_of,
)
from .scenarios import SCENARIOS


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    ap.add_argument("--quick", action="store_true", help="short runs (the test suite)")
    ap.add_argument(
        "--realtime-rate",
        type=float,
        default=0.0,
        help=f"the real-time run's rate, Hz, without the probes (default {REALTIME_HZ:g}, and "
        f"probes at {', '.join(f'{r:g}' for r in PROBE_RATES)} Hz)",
    )
    ap.add_argument("--bus-formats", nargs="*", default=[], choices=["asc", "blf"],
                    help="also write the bus logs in these formats (python-can's writers)")
    ap.add_argument("--evaluate-only", action="store_true", help="reuse the last bus runs")
    ap.add_argument("--bench", action="store_true", help="latency and sustained real-time rate")
    ap.add_argument("--bench-rates", type=float, nargs="+", help="rates for --bench, Hz")
    ap.add_argument("--soak", type=float, metavar="SECONDS",
                    help="fault-injection soak in real time (at --realtime-rate, default 1000 Hz)")
    ap.add_argument("--soak-scenario", default="cruise", choices=sorted(SCENARIOS),
                    help="the soak's vehicle (default: cruise, 600 s)")
    args = ap.parse_args()
    native = subprocess.run(["ip", "link", "show", "vcan0"], capture_output=True).returncode == 0
    if args.bench:
        return bench(native, *([tuple(args.bench_rates)] if args.bench_rates else []))
    if args.soak is not None:
        rate = args.realtime_rate or 1000.0
        try:  # before anything runs: memory of the VM (or of this host with vcan0)
            check_soak_seconds(args.soak, rate, host_mem_mb() if native
                               else float(os.environ.get("CANVM_MEM", 2048)))
        except ValueError as e:
            print(f"hil: soak refused: {e}", file=sys.stderr)
            return 2
        return soak(args.soak, rate, args.soak_scenario)
    dur = 5.0 if args.quick else 60.0
    align_s = 10.0 if args.quick else 60.0  # issue 14: align 60 s at rest, then the maneuver
    fixed = [
        HilRun("maneuver_lockstep", "maneuver", "lockstep", 1000.0, 5.0 if args.quick else 20.0),
        HilRun("paper_lockstep", "paper", "lockstep", 1000.0, 2.0 if args.quick else 10.0),
        HilRun("align_lockstep", f"rest-maneuver-{align_s:g}", "lockstep", 1000.0,
               align_s + (5.0 if args.quick else ALIGN_MANEUVER_S), align_s=align_s),
    ]
    probes = [] if args.realtime_rate else probe_runs(PROBE_RATES, 5.0 if args.quick else 10.0)
    rt = args.realtime_rate or REALTIME_HZ
    runs = [fixed[0], HilRun("maneuver_realtime", "maneuver", "realtime", rt, dur, decimate=10),
            fixed[1], fixed[2]]
    for r in runs + probes:
        r.log_formats = tuple(args.bus_formats) if r in runs else ()
        if not args.evaluate_only:
            r.prepare()
    where = "vcan0" if native else "vcan0 inside the CAN VM (this kernel has no CAN)"
    # one session (one VM boot): the lockstep runs, the probes, then real time at rt for dur
    print(f"hil: lockstep runs, real-time probes at {', '.join(f'{r.rate_hz:g}' for r in probes)}"
          f" Hz and real time at {rt:g} Hz for {dur:g} s on {where}", flush=True)
    if not args.evaluate_only and execute(runs + probes, keep_going=True) != 0:
        print("hil: the bus runs failed", file=sys.stderr)
        return 1
    missing = [r.name for r in runs if not r.result.exists()]
    if missing:
        print(f"hil: FAILED: no result from {', '.join(missing)}", file=sys.stderr)
        return 1
    probe_rows = probe_table(probes, native)[1] if probes else []
    rows = [evaluate(r) for r in runs]
    print(report(rows + probe_rows, OUT / "report.md", plots(runs, OUT),
                 where="native vcan0" if native else "vcan0 inside the TCG VM (no CAN here)"))
    bad = failures(rows)
    if bad:
        print("hil: FAILED:\n  " + "\n  ".join(bad), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
