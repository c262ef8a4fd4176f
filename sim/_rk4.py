"""The C instrument integrator (sim/_rk4.c) behind ctypes, built on first use.

The shared library goes to build/cache/rk4/ under a name that carries the hash of the C source
and the compiler flags, so an edited source is rebuilt, and it is written to a temporary name and
renamed (two processes building at once both end with a whole library). Without a C compiler,
or with SINS_PLANT_PY=1, load() returns None and sim/sensors.py integrates in Python (the
reference; about 30 times slower).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import numpy as np

from .cache import cache_dir

_SRC = Path(__file__).resolve().parent / "_rk4.c"
# Bit-identical to the Python reference: no FMA contraction, no sin+cos fused into sincos, no
# fast math; -O2 otherwise.
CFLAGS = ("-std=c11", "-O2", "-fPIC", "-shared", "-ffp-contract=off", "-fno-builtin",
          "-fno-fast-math", "-Wall", "-Wextra", "-Werror")
_LIB: list[ctypes.CDLL | None] = []

_dp = ctypes.POINTER(ctypes.c_double)


def _build() -> Path:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise OSError("no C compiler (cc)")
    src = _SRC.read_bytes()
    tag = hashlib.sha256(src + repr((cc, CFLAGS)).encode()).hexdigest()[:16]
    d = cache_dir() / "rk4"
    lib = d / f"libplant_rk4-{tag}.so"
    if lib.is_file():
        return lib
    d.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".libplant_rk4.", suffix=".so", dir=d)
    os.close(fd)
    try:
        r = subprocess.run([cc, *CFLAGS, str(_SRC), "-lm", "-o", tmp], capture_output=True,
                           text=True, check=False)
        if r.returncode != 0:
            raise OSError(f"{cc} failed on {_SRC.name}: {r.stderr.strip()}")
        os.replace(tmp, lib)
    finally:
        Path(tmp).unlink(missing_ok=True)
    return lib


def load() -> ctypes.CDLL | None:
    """The library (built if needed), or None: Python reference."""
    if os.environ.get("SINS_PLANT_PY") == "1":
        return None
    if not _LIB:
        try:
            lib = ctypes.CDLL(str(_build()))
            f = lib.plant_rk4
            f.restype = ctypes.c_long
            f.argtypes = [_dp, _dp, _dp, _dp, _dp, _dp, ctypes.c_long, ctypes.c_double,
                          ctypes.c_long, ctypes.c_long, ctypes.c_int, ctypes.c_double,
                          ctypes.c_double, _dp, ctypes.c_long, _dp]
            _LIB.append(lib)
        except OSError as e:
            warnings.warn(f"plant RK4 in Python (slow): {e}", RuntimeWarning, stacklevel=2)
            _LIB.append(None)
    return _LIB[0]


def _arr(a: object, n: int) -> np.ndarray:
    v = np.ascontiguousarray(a, dtype=np.float64)
    if v.ndim != 1 or v.size < n:
        raise ValueError(f"forcing: need a 1-D sequence of at least {n} values, got {v.shape}")
    return v


def integrate(lib: ctypes.CDLL, coef: tuple, h: float, n_steps: int, every: int,
              x0: float | None, v0: float) -> np.ndarray:
    """plant_rk4 on one instrument's coefficients (sim/sensors.py integrate_instrument)."""
    return integrate_state(lib, coef, h, n_steps, every, x0, v0)[0]


def integrate_state(lib: ctypes.CDLL, coef: tuple, h: float, n_steps: int, every: int,
                    x0: float | None, v0: float) -> tuple[np.ndarray, float, float]:
    """As integrate, and the final x, x' (to continue in the next block of forcing)."""
    J, c, k, qco, Qv, Hv, *forcing = coef
    if n_steps < 0 or every < 1:
        raise ValueError(f"n_steps {n_steps} must be >= 0 and every {every} >= 1")
    n_f = 2 * n_steps + 1
    A, Bc, P, Qq, R = (_arr(f, n_f) for f in forcing)
    par = np.array([J, c, k, qco, Qv, Hv], dtype=np.float64)
    out = np.empty(1 + n_steps // every)
    xv = np.empty(2)
    ptr = [a.ctypes.data_as(_dp) for a in (par, A, Bc, P, Qq, R)]
    m = lib.plant_rk4(*ptr, n_f, h, n_steps, every, int(x0 is not None),
                      0.0 if x0 is None else float(x0), float(v0), out.ctypes.data_as(_dp),
                      out.size, xv.ctypes.data_as(_dp))
    if m != out.size:
        raise ValueError(f"plant_rk4 refused its arguments ({m})")
    return out, float(xv[0]), float(xv[1])
