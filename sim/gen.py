"""Write a scenario's angle log (the replay tool's input) and its truth as CSV.

    python -m sim.gen maneuver --out build/scenarios [--rate HZ] [--duration S] [--noise RAD]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .csvio import angles_csv, truth_csv
from .scenarios import SCENARIOS, scenario_log
from .sensors import SensorErrors


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", choices=sorted(SCENARIOS))
    ap.add_argument("--out", type=Path, default=Path("build/scenarios"))
    ap.add_argument("--rate", type=float, help="sample rate, Hz (default: the scenario's)")
    ap.add_argument("--duration", type=float, help="s (default: the scenario's)")
    ap.add_argument("--noise", type=float, default=0.0, help="white angle noise, rad (1 sigma)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    sc = SCENARIOS[args.scenario]
    errors = SensorErrors(noise_rad=args.noise, seed=args.seed) if args.noise else None
    log = scenario_log(sc, rate_hz=args.rate, duration_s=args.duration, errors=errors)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"{sc.name}_angles.csv").write_text(angles_csv(log))
    if sc.make is not None:
        (args.out / f"{sc.name}_truth.csv").write_text(truth_csv(sc.make(), sc.env, log.t))
    print(f"wrote {args.out}/{sc.name}_angles.csv ({log.t.size} rows); replay with: "
          f"sins_replay {' '.join(sc.env.replay_options())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
