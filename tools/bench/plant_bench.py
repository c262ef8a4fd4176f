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

    h = 1.0 / (sc.rate_hz * 10)
    n_warm = round(sc.rate_hz) * 10  # 1 s of warm-up, as simulate()

    def n_of(dur: float) -> int:
        return n_warm + round(dur * sc.rate_hz) * 10

    def old_plant(dur: float) -> tuple[float, float, float, float]:
        """The previous plant: the forcing in one pass, the Python RK4 (wall, CPU of each)."""
        n = n_of(dur)
        t_half = -n_warm * h + 0.5 * h * np.arange(2 * n + 1)
        fw, fc, coefs = _timed(lambda: sensors._forcing(
            Params(), *body_inputs(sc.make(), t_half, sc.env), None))
        iw, ic, _ = _timed(lambda: [sensors.integrate_instrument_py(cf, h, n, 10)
                                    for cf in coefs])  # type: ignore[union-attr]
        return fw, fc, iw, ic

    print(f"plant: scenario {a.scenario}, {sc.rate_hz:g} Hz x 10 sub-steps, six instruments, "
          "uncached, wall / CPU s (wall moves with the machine's load)")
    pfw, pfc, piw, pic = old_plant(a.py_seconds)
    s = n_of(a.seconds) / n_of(a.py_seconds)
    print(f"  before (forcing in one pass, Python RK4), {a.py_seconds:g} s simulated: forcing "
          f"{pfw:.2f} / {pfc:.2f}, RK4 {piw:.2f} / {pic:.2f};")
    print(f"    scaled to {a.seconds:g} s: {(pfw + piw) * s:.1f} / {(pfc + pic) * s:.1f}")
    cw, cc, _ = _timed(lambda: sensors._integrate_all(sc.make(), Params(), sc.env, None, h,
                                                      n_warm, n_of(a.seconds), 10))
    print(f"  after (forcing in blocks, C RK4), {a.seconds:g} s simulated: {cw:.1f} / {cc:.1f}")
    print(f"  speedup: {(pfw + piw) * s / cw:.1f}x wall, {(pfc + pic) * s / cc:.1f}x CPU")
    os.environ["SINS_PLANT_CACHE"] = "1"
    w1, _, _ = _timed(lambda: sensors.simulate(sc.make(), Params(), a.py_seconds,
                                               rate_hz=sc.rate_hz, env=sc.env))
    w2, _, _ = _timed(lambda: sensors.simulate(sc.make(), Params(), a.py_seconds,
                                               rate_hz=sc.rate_hz, env=sc.env))
    print(f"  cache: {a.py_seconds:g} s simulated, first call {w1:.2f} s, hit {w2:.3f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
