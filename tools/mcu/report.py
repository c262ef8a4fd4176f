"""Size and worst-case stack of a Cortex-M image.

Sizes from the ELF's sections (flash: text, rodata, data image; static RAM: data, bss, and the
reserved stack section). Stack: every function's frame from GCC's -fstack-usage/-fcallgraph-info
files where the compiler wrote one, otherwise from its prologue in the disassembly (push, vpush,
sub sp); calls from the .ci edges and from bl/b.w in the disassembly; the worst path from each
root; interrupt handlers nest on top of main (each with its 104-byte FPU exception frame).
An indirect call (blx rN: the cores' policy calls its core's arithmetic through a const table)
may reach every function whose address the image holds as a word (the Thumb address of a
function, in its read-only or initialised data): those are its callees here.

    python tools/mcu/report.py --elf IMAGE.elf --obj-dir DIR --roots main,ISR1,ISR2 [--json]
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

EXC_FRAME = 104  # bytes: R0-R3, R12, LR, PC, xPSR + S0-S15, FPSCR, reserved (FPU context)


def sections(elf: Path) -> dict[str, int]:
    out = subprocess.run(["arm-none-eabi-size", "-A", str(elf)], capture_output=True, text=True,
                         check=True).stdout
    sec = {}
    for line in out.splitlines():
        p = line.split()
        if len(p) >= 3 and p[0].startswith(".") and p[1].isdigit():
            sec[p[0]] = int(p[1])
    return sec


def sizes(elf: Path) -> dict[str, int]:
    s = sections(elf)
    flash = sum(s.get(k, 0) for k in (".isr_vector", ".text", ".ARM.exidx", ".data"))
    ram = s.get(".data", 0) + s.get(".bss", 0)
    return {"flash_bytes": flash, "static_ram_bytes": ram,
            "stack_reserved_bytes": s.get(".stack", 0)}


def compiler_frames(obj_dir: Path) -> tuple[dict[str, int], dict[str, set[str]]]:
    """Frames (-fstack-usage .su) and call edges (-fcallgraph-info .ci) of the compiled code."""
    frames: dict[str, int] = {}
    edges: dict[str, set[str]] = {}
    for su in obj_dir.rglob("*.su"):
        for line in su.read_text().splitlines():
            m = re.match(r"\S+:\d+:\d+:(\S+)\s+(\d+)\s+(\S+)", line)
            if m:
                if "dynamic" in m.group(3) and "bounded" not in m.group(3):
                    raise SystemExit(f"unbounded dynamic stack in {m.group(1)}")
                frames[m.group(1)] = max(frames.get(m.group(1), 0), int(m.group(2)))
    for ci in obj_dir.rglob("*.ci"):
        edge = r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"'
        for m in re.finditer(edge, ci.read_text()):
            src, dst = m.group(1).split(":")[-1], m.group(2).split(":")[-1]
            edges.setdefault(src, set()).add(dst)
    return frames, edges


def disassembly(elf: Path) -> tuple[dict[str, int], dict[str, set[str]], set[str]]:
    """Prologue frames, direct call targets and functions with indirect calls, per symbol."""
    out = subprocess.run(["arm-none-eabi-objdump", "-d", "--no-show-raw-insn", str(elf)],
                         capture_output=True, text=True, check=True).stdout
    frames: dict[str, int] = {}
    calls: dict[str, set[str]] = {}
    indirect: set[str] = set()
    fn = None
    for line in out.splitlines():
        m = re.match(r"^[0-9a-f]+ <([^>]+)>:", line)
        if m:
            fn = m.group(1)
            frames[fn], calls[fn] = 0, set()
            continue
        if fn is None or ":\t" not in line:
            continue
        ins = line.split(":\t", 1)[1].strip()
        if m := re.match(r"(push|stmdb)(\.w)?\s+(sp!,\s*)?\{([^}]*)\}", ins):
            frames[fn] += 4 * len(_regs(m.group(4)))
        elif m := re.match(r"vpush\s+\{([^}]*)\}", ins):
            frames[fn] += 4 * len(_regs(m.group(1)))
        elif m := re.match(r"sub(w|\.w)?\s+sp,\s*(sp,\s*)?#(\d+)", ins):
            frames[fn] += int(m.group(3))
        elif m := re.match(r"(bl|b\.w|b)\s+[0-9a-f]+ <([^>+]+)>", ins):
            if m.group(2) != fn:
                calls[fn].add(m.group(2))
        elif re.match(r"blx\s+r\d+", ins):
            indirect.add(fn)
    return frames, calls, indirect


def address_taken(elf: Path) -> set[str]:
    """Functions whose Thumb address (odd) is a word of the image (.text, which holds the
    read-only data here, and .data): the targets an indirect call may have (tables of function
    pointers are const data; a branch is PC-relative, so code holds no such word but for a
    function pointer in a literal pool)."""
    nm = subprocess.run(["arm-none-eabi-nm", "--defined-only", str(elf)], capture_output=True,
                        text=True, check=True).stdout
    funcs: dict[int, str] = {}
    for line in nm.splitlines():
        p = line.split()
        if len(p) == 3 and p[1] in "Tt":
            funcs[int(p[0], 16) | 1] = p[2]
    dump = subprocess.run(["arm-none-eabi-objdump", "-s", "-j", ".text", "-j", ".data", str(elf)],
                          capture_output=True, text=True, check=True).stdout
    words: set[int] = set()
    for line in dump.splitlines():  # " addr w0 w1 w2 w3  ascii": 4-byte groups, in memory order
        m = re.match(r"^ ([0-9a-f]+) ((?:[0-9a-f]{2,8} ?){1,4})", line)
        if m and int(m.group(1), 16) % 4 == 0:
            words |= {int.from_bytes(bytes.fromhex(g), "little") for g in m.group(2).split()
                      if len(g) == 8}
    return {funcs[w] for w in words if w in funcs}


def _regs(spec: str) -> list[str]:
    regs = []
    for part in spec.split(","):
        part = part.strip()
        if "-" in part:
            a, b = part.split("-")
            regs += [f"{a[0]}{i}" for i in range(int(a[1:]), int(b[1:]) + 1)]
        elif part:
            regs.append(part)
    return regs


def worst_stack(
    root: str, frames: dict[str, int], calls: dict[str, set[str]]
) -> tuple[int, list[str]]:
    """Deepest path from root (an explicit stack: no recursion here either); cycles are errors."""
    best: dict[str, tuple[int, list[str]]] = {}
    stack: list[tuple[str, int]] = [(root, 0)]
    onpath: list[str] = []
    while stack:
        fn, state = stack.pop()
        if state == 0:
            if fn in best:
                continue
            if fn in onpath:
                raise SystemExit(f"recursion: {' -> '.join([*onpath, fn])}")
            onpath.append(fn)
            stack.append((fn, 1))
            for c in sorted(calls.get(fn, ())):
                if c not in best:
                    stack.append((c, 0))
        else:
            onpath.pop()
            sub = max((best[c] for c in calls.get(fn, ()) if c in best), default=(0, []))
            best[fn] = (frames.get(fn, 0) + sub[0], [fn] + sub[1])
    return best[root]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--elf", type=Path, required=True)
    ap.add_argument("--obj-dir", type=Path, required=True)
    ap.add_argument("--roots", required=True, help="main first, then the interrupt handlers")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    sz = sizes(a.elf)
    cf, ce = compiler_frames(a.obj_dir)
    df, dc, indirect = disassembly(a.elf)
    frames = {**df, **cf}  # the compiler's figure where it has one
    calls = {f: set(dc.get(f, set())) | set(ce.get(f, set())) for f in set(dc) | set(ce)}
    targets = address_taken(a.elf)
    for f in indirect:
        calls.setdefault(f, set()).update(targets - {f})
    roots = a.roots.split(",")
    paths = {r: worst_stack(r, frames, calls) for r in roots}
    reach = set()
    for r in roots:
        todo = [r]
        while todo:
            f = todo.pop()
            if f not in reach:
                reach.add(f)
                todo += list(calls.get(f, ()))
    total = paths[roots[0]][0] + sum(paths[r][0] + EXC_FRAME for r in roots[1:])
    res = {**sz, "stack_worst_bytes": total,
           "stack_paths": {r: {"bytes": paths[r][0], "path": paths[r][1]} for r in roots},
           "indirect_calls_in": sorted(indirect & reach)}
    if a.json:
        print(json.dumps(res, indent=1))
        return 0
    print(f"image {a.elf.name}: flash {sz['flash_bytes']} B, static RAM {sz['static_ram_bytes']} B "
          f"(+ {sz['stack_reserved_bytes']} B stack reserved)")
    for r in roots:
        print(f"  stack from {r}: {paths[r][0]} B  via {' > '.join(paths[r][1])}")
    print(f"worst-case stack (main + nested interrupts, {EXC_FRAME} B frame each): {total} B")
    if res["indirect_calls_in"]:
        print("  indirect calls (followed to every address-taken function): "
              + ", ".join(res["indirect_calls_in"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
