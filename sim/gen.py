"""Write a scenario's angle log (the replay tool's input) and its truth as CSV.

    python -m sim.gen maneuver --out build/scenarios [--rate HZ] [--duration S] [--noise RAD]

It prints the sins_replay command that replays the log: the scenario's gravity, Earth rotation
and launch point and the truth's initial attitude and velocity (without them the replay starts
level and at rest, and a moving start is an error of metres within seconds).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import __version__
from .csvio import angles_csv, truth_csv
from .evaluate import replay_initial_options
from .scenarios import SCENARIOS, scenario_log
from .sensors import SensorErrors


def replay_hint(angles: Path, options: list[str]) -> str:
    """The shell command that replays `angles` with `options` into a solution CSV beside it."""
    out = angles.with_name(angles.name.replace("_angles", "_solution"))
    return f"build/host/sins_replay {' '.join(options)} < {angles} > {out}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="sins-gen", description=__doc__.splitlines()[0])
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    ap.add_argument("scenario", choices=sorted(SCENARIOS))
    ap.add_argument("--out", type=Path, default=Path("build/scenarios"))
    ap.add_argument("--rate", type=float, help="sample rate, Hz (default: the scenario's)")
    ap.add_argument("--duration", type=float, help="s (default: the scenario's)")
    ap.add_argument("--noise", type=float, default=0.0, help="white angle noise, rad (1 sigma)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    sc = SCENARIOS[args.scenario]
    errors = SensorErrors(noise_rad=args.noise, seed=args.seed) if args.noise else None
    log = scenario_log(sc, rate_hz=args.rate, duration_s=args.duration, errors=errors)
    args.out.mkdir(parents=True, exist_ok=True)
    angles = args.out / f"{sc.name}_angles.csv"
    angles.write_text(angles_csv(log))
    options = sc.env.replay_options()
    if sc.make is not None:
        traj = sc.make()
        (args.out / f"{sc.name}_truth.csv").write_text(truth_csv(traj, sc.env, log.t))
        options += replay_initial_options(traj)
    print(f"wrote {angles} ({log.t.size} rows); replay with:\n  {replay_hint(angles, options)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
