"""Content-addressed cache of the plant's simulated instruments in build/cache/ (cache_dir()).

The key is a SHA-256 over everything the integrated angles depend on: the trajectory (its class
and fields), the parameters, rate, duration, sub-steps, warm-up, environment and the drawn
misalignment, and the plant's own source (every sim/*.py and sim/_rk4.c). Any change to one of
them is a new key; a stale entry is never read. Only values whose code is hashed can be keyed: a
trajectory of a class from outside the sim package, or a field holding a function, makes key()
raise ValueError and the caller simulates without the cache. Writes go to a temporary file in
the same directory and are renamed into place (atomic on POSIX), so two processes that fill the
same entry at once both end with a whole file. SINS_PLANT_CACHE=0 turns the cache off.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .paths import repo_root

FORMAT = 1
_PLANT_DIGEST: list[bytes] = []


def cache_dir() -> Path:
    """$SINS_CACHE_DIR, else build/cache/ of the checkout; for an installed package (no
    checkout) $XDG_CACHE_HOME/sins-strapdown (~/.cache); a per-user temporary directory where
    that is not writable."""
    root = repo_root()
    if os.environ.get("SINS_CACHE_DIR"):
        d = Path(os.environ["SINS_CACHE_DIR"])
    elif (root / "firmware" / "proto" / "sins.dbc").is_file():
        d = root / "build" / "cache"
    else:
        d = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "sins-strapdown"
    try:
        d.mkdir(parents=True, exist_ok=True)
        if os.access(d, os.W_OK):
            return d
    except OSError:
        pass
    d = Path(tempfile.gettempdir()) / f"sins-cache-{os.getuid()}"
    d.mkdir(parents=True, exist_ok=True)
    return d


def enabled() -> bool:
    return os.environ.get("SINS_PLANT_CACHE", "1") != "0"


def _plant_digest() -> bytes:
    """SHA-256 of the plant's sources: every sim/*.py and sim/*.c (read once per process)."""
    if not _PLANT_DIGEST:
        h = hashlib.sha256()
        here = Path(__file__).resolve().parent
        for p in sorted([*here.glob("*.py"), *here.glob("*.c")]):
            h.update(p.name.encode())
            h.update(hashlib.sha256(p.read_bytes()).digest())
        _PLANT_DIGEST.append(h.digest())
    return _PLANT_DIGEST[0]


def _feed(h: Any, obj: Any, depth: int = 0) -> None:
    """Hash a value by content: arrays by dtype, shape and bytes; objects of the sim package's
    classes (whose source is in the plant digest) by class and fields."""
    if depth > 12:
        raise ValueError("cache key: nesting too deep")
    t = type(obj)
    h.update(f"<{t.__module__}.{t.__qualname__}>".encode())
    if obj is None or isinstance(obj, (bool, int, float, complex, str, bytes)):
        h.update(repr(obj).encode())
    elif isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    elif isinstance(obj, np.generic):
        h.update(repr(obj.item()).encode())
    elif isinstance(obj, (list, tuple)):
        h.update(str(len(obj)).encode())
        for v in obj:
            _feed(h, v, depth + 1)
    elif isinstance(obj, dict):
        for k in sorted(obj, key=repr):
            _feed(h, k, depth + 1)
            _feed(h, obj[k], depth + 1)
    elif t.__module__.split(".")[0] == __name__.split(".")[0] and not callable(obj) \
            and hasattr(obj, "__dict__"):
        _feed(h, vars(obj), depth + 1)
    else:
        raise ValueError(f"cache key: cannot hash a {t.__qualname__}")


def key(**inputs: Any) -> str:
    """Hex digest of the inputs and the plant's source."""
    h = hashlib.sha256()
    h.update(f"sins-plant-cache-{FORMAT}".encode())
    h.update(_plant_digest())
    _feed(h, inputs)
    return h.hexdigest()


def cached_arrays(k: str, compute: Callable[[], dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """The arrays stored under key k, or compute() stored there (temp file + rename)."""
    if not enabled():
        return compute()
    path = cache_dir() / "plant" / f"{k}.npz"
    if path.is_file():
        try:
            with np.load(path, allow_pickle=False) as z:
                return {name: z[name] for name in z.files}
        except (OSError, ValueError, EOFError):
            pass  # a damaged entry: recompute and replace it
    arrays = compute()
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{k[:16]}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, path)
    except OSError:
        Path(tmp).unlink(missing_ok=True)
    return arrays
