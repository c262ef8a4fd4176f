"""Mutation check: apply each curated one-line mutant in a scratch copy, build, run the tests.

    python tools/mutate/mutate.py [-j 2] [--only ID,ID] [--check]

The mutants are in tools/mutate/mutants.toml (file, an exact original snippet, its
replacement). A snippet that no longer occurs exactly once is reported STALE or AMBIGUOUS, loudly,
and fails the run. Each mutant is built in a scratch copy of the tree (build/mutate/slotN) and
run against the unit binaries of `make unit` and the quick pytest files, stopping at its first
failing test: KILLED, or SURVIVED. A mutant documented as equivalent (`equivalent = "reason"`)
may survive. Prints one line per mutant and the score; exit status 0 only when every mutant that
is not equivalent was killed and none is stale.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import shutil
import subprocess
import sys
import threading
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LIST = ROOT / "tools" / "mutate" / "mutants.toml"
WORK = ROOT / "build" / "mutate"
QUICK_PYTEST = [
    "tests/replay/test_replay_cli.py",
    "tests/replay/test_replay_timebase.py",
    "tests/replay/test_gap_ramp.py",
    "tests/plant/test_earth_models.py",
    "tests/accuracy/test_moving_earth.py",
    "tests/accuracy/test_earth_rest.py",
    "tests/accuracy/test_accuracy_maneuver.py",
]
BUILD_TARGETS = ["all", "unit-bins", "build/host/libsins_f64.so"]
TIMEOUT_S = 900  # a mutant that hangs a test is killed by the timeout (counted as killed)


@dataclass
class Mutant:
    id: str
    file: str
    find: str
    replace: str
    what: str
    equivalent: str | None = None
    needs: str | None = None


@dataclass
class Result:
    id: str
    verdict: str  # killed, survived, stale, ambiguous, build-error
    by: str
    seconds: float


def load(path: Path) -> list[Mutant]:
    data = tomllib.loads(path.read_text())
    ms = [Mutant(**m) for m in data["mutant"]]
    ids = [m.id for m in ms]
    dup = {i for i in ids if ids.count(i) > 1}
    if dup:
        raise SystemExit(f"mutate: duplicate ids in {path}: {sorted(dup)}")
    return ms


def snippet_state(m: Mutant) -> str:
    """ok, stale (the snippet is gone), ambiguous (more than once) or missing (no such file)."""
    p = ROOT / m.file
    if not p.exists():
        return "stale"
    n = p.read_text().count(m.find)
    return "ok" if n == 1 else ("stale" if n == 0 else "ambiguous")


def tracked_files() -> list[str]:
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout
    return [f for f in out.splitlines() if f and (ROOT / f).is_file()]


def make_slot(n: int) -> Path:
    """A scratch copy of the tree; the build directory is copied too (mtimes kept), so that a
    mutant rebuilds only what its file feeds."""
    slot = WORK / f"slot{n}"
    if slot.exists():
        shutil.rmtree(slot)
    for f in tracked_files():
        dst = slot / f
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, dst)
    host = ROOT / "build" / "host"
    if host.exists():
        shutil.copytree(host, slot / "build" / "host", symlinks=True)
    return slot


def run(cmd: list[str], cwd: Path, env: dict[str, str]) -> tuple[bool, str]:
    try:
        r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True,
                           timeout=TIMEOUT_S, check=False)
    except subprocess.TimeoutExpired:
        return False, "timeout"
    return r.returncode == 0, (r.stdout + r.stderr)[-2000:]


def unit_bins(slot: Path, env: dict[str, str]) -> list[str]:
    r = subprocess.run(["make", "-s", "--no-print-directory", "print-unit-bins"], cwd=slot,
                       env=env, capture_output=True, text=True, check=True)
    return r.stdout.split()


def try_mutant(m: Mutant, slot: Path, py: str, env: dict[str, str]) -> Result:
    t0 = time.monotonic()
    target = slot / m.file
    original = target.read_text()
    if original.count(m.find) != 1:
        return Result(m.id, "stale" if original.count(m.find) == 0 else "ambiguous", "", 0.0)
    target.write_text(original.replace(m.find, m.replace))
    try:
        ok, log = run(["make", "-s", "--no-print-directory", "-j1", *BUILD_TARGETS], slot, env)
        if not ok:
            return Result(m.id, "build-error", log.strip().splitlines()[-1] if log else "",
                          time.monotonic() - t0)
        for b in unit_bins(slot, env):
            ok, _ = run([str(slot / b)], slot, env)
            if not ok:
                return Result(m.id, "killed", Path(b).name, time.monotonic() - t0)
        for f in QUICK_PYTEST:
            ok, log = run([py, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", f], slot, env)
            if not ok:
                return Result(m.id, "killed", Path(f).name, time.monotonic() - t0)
        return Result(m.id, "survived", "", time.monotonic() - t0)
    finally:
        target.write_text(original)
        os.utime(target)  # newer than the mutant's objects: the next build recompiles it


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-j", "--jobs", type=int, default=2, help="mutants in parallel (at most 2)")
    ap.add_argument("--only", help="comma-separated mutant ids")
    ap.add_argument("--check", action="store_true", help="only check that every snippet applies")
    ap.add_argument("--list", type=Path, default=LIST)
    args = ap.parse_args()
    mutants = load(args.list)
    if args.only:
        want = set(args.only.split(","))
        unknown = want - {m.id for m in mutants}
        if unknown:
            raise SystemExit(f"mutate: unknown ids {sorted(unknown)}")
        mutants = [m for m in mutants if m.id in want]
    bad = [(m, s) for m in mutants if (s := snippet_state(m)) != "ok"]
    for m, s in bad:
        print(f"mutate: {s.upper()}: {m.id}: the snippet of {m.file} "
              f"{'no longer occurs' if s == 'stale' else 'occurs more than once'}; "
              f"update {args.list.relative_to(ROOT)}", file=sys.stderr)
    if args.check:
        print(f"{len(mutants) - len(bad)} of {len(mutants)} mutants apply")
        return 1 if bad else 0
    jobs = max(1, min(2, args.jobs))
    py = sys.executable
    env = dict(os.environ)
    env.pop("MAKEFLAGS", None)
    env.pop("MFLAGS", None)
    env.pop("MAKELEVEL", None)
    env["SINS_TEST_CACHE"] = str(ROOT / "build" / "test-cache")
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    t_start = time.monotonic()
    WORK.mkdir(parents=True, exist_ok=True)
    slots: queue.Queue[Path] = queue.Queue()
    for n in range(jobs):
        slots.put(make_slot(n))
    todo = [m for m in mutants if (m, "stale") not in bad and (m, "ambiguous") not in bad]
    lock = threading.Lock()
    results: list[Result] = [Result(m.id, s, "", 0.0) for m, s in bad]
    by_id = {m.id: m for m in mutants}

    def one(m: Mutant) -> None:
        slot = slots.get()
        try:
            r = try_mutant(m, slot, py, env)
        finally:
            slots.put(slot)
        with lock:
            results.append(r)
            note = ""
            if r.verdict == "survived" and m.equivalent:
                note = f"  [equivalent: {m.equivalent}]"
            elif r.verdict == "survived" and m.needs:
                note = f"  [needs: {m.needs}]"
            elif r.verdict == "killed" and m.equivalent:
                note = "  [documented as equivalent, but killed: fix the list]"
            by = f" by {r.by}" if r.by else ""
            print(f"[{len(results):3d}/{len(mutants)}] {r.verdict.upper():9} {m.id}{by} "
                  f"({r.seconds:.0f} s){note}", flush=True)

    with ThreadPoolExecutor(max_workers=jobs) as ex:
        list(ex.map(one, todo))
    elapsed = time.monotonic() - t_start
    killed = sum(r.verdict == "killed" for r in results)
    equiv = sum(r.verdict == "survived" and by_id[r.id].equivalent is not None for r in results)
    survived = [r.id for r in results if r.verdict == "survived" and not by_id[r.id].equivalent]
    broken = [r.id for r in results if r.verdict in ("stale", "ambiguous", "build-error")]
    scored = len(results) - equiv - len(broken)
    print(f"\nmutants: {len(results)}, killed {killed}, survived {len(survived)}, "
          f"equivalent {equiv}, stale/ambiguous/build-error {len(broken)}; "
          f"score {killed}/{scored} = {100.0 * killed / max(scored, 1):.1f}%; "
          f"{elapsed / 60:.1f} min with {jobs} job(s)")
    if survived:
        print("survived: " + ", ".join(survived))
    if broken:
        print("STALE or broken (update the list): " + ", ".join(broken))
    (WORK / "results.json").write_text(json.dumps(
        {"elapsed_s": round(elapsed, 1), "jobs": jobs,
         "results": [r.__dict__ for r in sorted(results, key=lambda r: r.id)]}, indent=1))
    return 0 if not survived and not broken else 1


if __name__ == "__main__":
    sys.exit(main())
