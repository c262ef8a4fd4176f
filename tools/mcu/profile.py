"""Instructions per step by function on the Cortex-M4F (self time: the instructions executed
inside each function's own code, inlined callees included), from QEMU's TCG plugin
tools/mcu/insn_profile.c: a run of N steps minus a run of none, over N.

    python tools/mcu/profile.py [--model dynamic] [--steps 2000] [--top 20]
    python tools/mcu/profile.py --lines [--functions commit,op_invert]   # by source line
"""

from __future__ import annotations

import argparse
import bisect
import re
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

import qemu_run

ROOT = Path(__file__).resolve().parents[2]
MCU = ROOT / "build" / "mcu"


def plugin_path() -> Path:
    out = subprocess.run([str(ROOT / "tools" / "mcu" / "build_insn_plugin.sh"), str(MCU),
                          "profile"], capture_output=True, text=True, check=True).stdout
    return Path(out.split()[-1])


def symbols(elf: Path) -> tuple[list[int], list[tuple[int, str]]]:
    """Function symbols sorted by address (Thumb bit cleared): starts and (end, name)."""
    out = subprocess.run(["arm-none-eabi-nm", "-S", "--defined-only", str(elf)],
                         capture_output=True, text=True, check=True).stdout
    syms = []
    for line in out.splitlines():
        p = line.split()
        if len(p) == 4 and p[2] in "tTwW":
            a = int(p[0], 16) & ~1
            syms.append((a, a + int(p[1], 16), p[3]))
    syms.sort()
    return [s[0] for s in syms], [(s[1], s[2]) for s in syms]


def counts(args: list[str], image: Path, plugin: Path) -> Counter[int]:
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "pc.txt"
        rc, _, _ = qemu_run.run(args, image=image, plugin=plugin, plugin_args=[f"out={out}"])
        if rc != 0 or not out.exists():
            raise SystemExit(f"the run {' '.join(args)} failed ({rc})")
        c: Counter[int] = Counter()
        for line in out.read_text().splitlines():
            pc, n = line.split()
            c[int(pc, 16)] += int(n)
    return c


def by_function(c: Counter[int], starts: list[int], ends: list[tuple[int, str]]) -> Counter[str]:
    f: Counter[str] = Counter()
    for pc, n in c.items():
        i = bisect.bisect_right(starts, pc) - 1
        f[ends[i][1] if i >= 0 and pc < ends[i][0] else f"?{pc:x}"] += n
    return f


def profile(model: str, steps: int, image: Path = qemu_run.IMAGE) -> dict[str, float]:
    """Instructions per step of each function (the base run's subtracted)."""
    plugin = plugin_path()
    starts, ends = symbols(image)
    base = by_function(counts([model, "0", "0"], image, plugin), starts, ends)
    total = by_function(counts([model, str(steps), "0"], image, plugin), starts, ends)
    return {k: (total[k] - base.get(k, 0)) / steps for k in total
            if total[k] - base.get(k, 0) > 0}


def by_line(model: str, steps: int, functions: set[str] | None = None,
            image: Path = qemu_run.IMAGE) -> dict[tuple[str, str], float]:
    """Instructions per step of each (function, source file:line), from the disassembly's line
    table (objdump -l): where inside a function the instructions go, inlined code by its own
    line."""
    plugin = plugin_path()
    base = counts([model, "0", "0"], image, plugin)
    total = counts([model, str(steps), "0"], image, plugin)
    dis = subprocess.run(["arm-none-eabi-objdump", "-d", "-l", "--no-show-raw-insn", str(image)],
                         capture_output=True, text=True, check=True).stdout
    out: dict[tuple[str, str], float] = {}
    fn, line = "?", "?"
    for text in dis.splitlines():
        if m := re.match(r"^[0-9a-f]+ <(.+)>:", text):
            fn = m.group(1)
        elif m := re.match(r"^(\S+\.[ch]):(\d+)", text):
            line = f"{Path(m.group(1)).name}:{m.group(2)}"
        elif (m := re.match(r"^\s+([0-9a-f]+):", text)) and (functions is None or fn in functions):
            pc = int(m.group(1), 16)
            n = (total.get(pc, 0) - base.get(pc, 0)) / steps
            if n > 0:
                out[(fn, line)] = out.get((fn, line), 0.0) + n
    return out


def by_file(prof: dict[str, float], map_file: Path) -> dict[str, float]:
    """The profile summed by object file (the linker map's .text.<function> input sections)."""
    text = map_file.read_text()
    where = {m.group(1): m.group(2).split("/")[-1] for m in re.finditer(
        r"^ \.text\.([A-Za-z0-9_.$]+)\s*\n?\s+0x[0-9a-f]+\s+0x[0-9a-f]+\s+(\S+)", text, re.M)}
    out: dict[str, float] = {}
    for name, n in prof.items():
        f = where.get(name, where.get(name.split(".")[0], "other"))
        f = re.sub(r"^lib\w+\.a\(.*", "libc", f)
        out[f] = out.get(f, 0.0) + n
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="dynamic")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--top", type=int, default=20)
    ap.add_argument("--lines", action="store_true", help="by source line instead of function")
    ap.add_argument("--functions", default="", help="with --lines: these functions only (a,b)")
    a = ap.parse_args()
    if a.lines:
        only = set(a.functions.split(",")) if a.functions else None
        rows = by_line(a.model, a.steps, only)
        print(f"{a.model}: {sum(rows.values()):.0f} instructions per step, by source line")
        for (fn, line), n in sorted(rows.items(), key=lambda kv: -kv[1])[:a.top]:
            print(f"  {n:8.1f}  {fn:32} {line}")
        return 0
    prof = profile(a.model, a.steps)
    tot = sum(prof.values())
    print(f"{a.model}: {tot:.0f} instructions per step, by function (self)")
    for name, n in sorted(prof.items(), key=lambda kv: -kv[1])[:a.top]:
        print(f"  {name:32} {n:8.1f} {100 * n / tot:5.1f}%")
    print("by file: " + ", ".join(f"{f} {n:.0f}" for f, n in sorted(
        by_file(prof, MCU / "mcu_replay.map").items(), key=lambda kv: -kv[1])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
