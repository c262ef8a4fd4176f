"""Benchmark of the plant's instrument simulation (sim/sensors.py): the C RK4 against the Python
reference on the soak's scenario, uncached, and a cache hit. Prints, never fails on speed.

usage: python -m tools.bench.plant_bench [--seconds S] [--py-seconds S]
"""

from __future__ import annotations

import argparse
import os
import resource
import time
from collections.abc import Callable

import numpy as np

from sim import _rk4, sensors
from sim.params import Params
from sim.scenarios import SCENARIOS
from sim.truth import body_inputs


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _timed(f: Callable[[], object]) -> tuple[float, float, object]:
    w0, c0 = time.perf_counter(), _cpu()
    out = f()
    return time.perf_counter() - w0, _cpu() - c0, out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="cruise")
    ap.add_argument("--seconds", type=float, default=600.0, help="simulated span, C (the soak's)")
    ap.add_argument("--py-seconds", type=float, default=10.0,
                    help="simulated span for the Python reference (scaled to --seconds)")
    a = ap.parse_args(argv)
    sc = SCENARIOS[a.scenario]
    lib = _rk4.load()
    if lib is None:
        print("plant bench: no C library (no compiler); nothing to compare")
        return 0
    os.environ["SINS_PLANT_CACHE"] = "0"

    def run(dur: float, py: bool) -> tuple[float, float, float, float]:
        """(wall, cpu) of the forcing (body_inputs) and of the six RK4 integrations."""
        h = 1.0 / (sc.rate_hz * 10)
        n = round(1.0 * sc.rate_hz) * 10 + round(dur * sc.rate_hz) * 10
        t_half = -1.0 + 0.5 * h * np.arange(2 * n + 1)
        fw, fc, coefs = _timed(lambda: sensors._forcing(Params(), *body_inputs(sc.make(), t_half,
                                                                                sc.env), None))
        integ = sensors.integrate_instrument_py if py else sensors._integrate
        iw, ic, _ = _timed(lambda: [integ(cf, h, n, 10) for cf in coefs])  # type: ignore[arg-type]
        return fw, fc, iw, ic

    print(f"plant: scenario {a.scenario}, {sc.rate_hz:g} Hz x 10 sub-steps, six instruments, "
          "uncached (wall / CPU s)")
    pfw, pfc, piw, pic = run(a.py_seconds, True)
    s = (a.seconds + 1.0) / (a.py_seconds + 1.0)  # 1 s of warm-up in each
    print(f"  Python RK4  {a.py_seconds:6.0f} s simulated: forcing {pfw:6.2f} / {pfc:6.2f}, "
          f"RK4 {piw:7.2f} / {pic:7.2f}; scaled to {a.seconds:g} s: RK4 {piw * s:7.1f} s")
    cfw, cfc, ciw, cic = run(a.seconds, False)
    print(f"  C RK4       {a.seconds:6.0f} s simulated: forcing {cfw:6.2f} / {cfc:6.2f}, "
          f"RK4 {ciw:7.2f} / {cic:7.2f}; total {cfw + ciw:.1f} s")
    print(f"  speedup of the RK4: {piw * s / ciw:.0f}x wall, {pic * s / cic:.0f}x CPU; "
          f"whole simulation (forcing + RK4): {(pfw * s + piw * s) / (cfw + ciw):.1f}x")
    os.environ["SINS_PLANT_CACHE"] = "1"
    w1, _, _ = _timed(lambda: sensors.simulate(sc.make(), Params(), a.py_seconds,
                                               rate_hz=sc.rate_hz, env=sc.env))
    w2, _, _ = _timed(lambda: sensors.simulate(sc.make(), Params(), a.py_seconds,
                                               rate_hz=sc.rate_hz, env=sc.env))
    print(f"  cache: {a.py_seconds:g} s simulated, first call {w1:.2f} s, hit {w2:.3f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
