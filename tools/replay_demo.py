"""Replay demo (`make hil` until the CAN HIL lands): simulate the 30 s maneuver through the
instrument dynamics, replay it through both builds with every model, print the error table."""

from __future__ import annotations

import argparse
import sys
import time

from sim.study import accuracy_matrix, maneuver_log, table


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=30.0, help="maneuver length, s")
    args = ap.parse_args()
    t0 = time.monotonic()
    print(f"simulating {args.duration:g} s maneuver: rates ~1 rad/s, accelerations ~5 m/s^2, "
          "eq. (1)-(2) at 10 kHz, sampled at 1 kHz, quantised to 2^-18 rad ...", flush=True)
    man, log = maneuver_log(args.duration)
    print(f"  {log.t.size} samples in {time.monotonic() - t0:.1f} s; replaying ...", flush=True)
    print(table(accuracy_matrix(man, log)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
