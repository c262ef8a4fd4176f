"""The harnesses' output (tests/mcu/mcu_replay.c): parsed, and the target-vs-host tolerances of
the float core."""

from __future__ import annotations

import numpy as np

# Target vs host float build over 5 s of the maneuver: the same C, differing only in libm (newlib's
# sinf, cosf, atan2f against glibc's). Measured worst: linear bit-identical except lat/lon/h;
# dynamic R 6.4e-8 m, V 2e-8 m/s, attitude 1.5e-8 rad, lat/lon 1.8e-7 rad (3 float ULP), h 1 m
# (2 ULP of a float at 6.4e6 m). The tolerances are about 10x those, or 4 ULP.
TOL = {"R": 1e-6, "V": 1e-6, "angle": 1e-6, "rate": 1e-6, "force": 1e-5, "latlon": 5e-7, "h": 2.0}


def parse(out: str) -> dict[str, np.ndarray]:
    rows = [line.split()[1:] for line in out.splitlines() if line.startswith("S ")]
    if not rows:
        raise AssertionError("no solution lines:\n" + out[-2000:])
    k = np.array([int(r[0]) for r in rows])
    status = np.array([int(r[1]) for r in rows])
    v = np.array([[int(x, 16) for x in r[2:]] for r in rows], dtype=np.uint32).view(np.float32)
    v = v.astype(np.float64)
    return {
        "k": k, "status": status, "rate": v[:, 0:3], "force": v[:, 3:6], "angle": v[:, 6:9],
        "V": v[:, 9:15:2] + v[:, 10:15:2], "R": v[:, 15:21:2] + v[:, 16:21:2],
        "latlon": v[:, 21:23], "h": v[:, 23],
    }
