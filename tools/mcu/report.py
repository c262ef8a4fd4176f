"""Size and worst-case stack of a Cortex-M image.

Sizes from the ELF's sections (flash: text, rodata, data image; static RAM: data, bss, and the
reserved stack section). Stack: every function's frame from GCC's -fstack-usage/-fcallgraph-info
files where the compiler wrote one, otherwise from its prologue in the disassembly (push, vpush,
sub sp); calls from the .ci edges and from bl/b.w in the disassembly; the worst path from each
root; interrupt handlers nest on top of main. Exception frames (ARMv7-M B1.5.7): the handler
that interrupts main pushes the 104-byte frame with the FPU context (main uses the FPU); a
handler that interrupts another handler pushes 104 bytes if that handler executes FPU
instructions (CONTROL.FPCA set), else the 32-byte basic frame: the report reads which handlers
reach an FPU instruction in the disassembly. Every handler is assumed to nest on every other.
Each figure is printed against its budget (BUDGETS; tests/mcu/test_mcu.py asserts them).
An indirect call (blx rN: the cores' policy calls its core's arithmetic through a const table)
reaches the table entries its policy function names (INDIRECT_TARGETS, read from
firmware/nav/sins_policy.c and sins.c's table), else every function whose
address the image holds as a word (the Thumb address of a function, in its read-only or
initialised data). Two functions of one name are an error (the graph is keyed by name).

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
EXC_FRAME_BASIC = 32  # bytes: R0-R3, R12, LR, PC, xPSR (the interrupted code has no FPU context)

# The node image's budgets (issue 18) and why each is what it is. The targets (flash
# 32 KiB, static RAM 8 KiB, stack 1 KiB) date from an image of 33.8 kB with 4.6 kB of RAM,
# before self-alignment (issue 14) and the instrument terms (issue 13) came in.
BUDGETS = {
    # 51.5 kB (issue 18's memory pass: 53.1 kB before): the navigation core 27.7 kB at -O3 with
    # the policy (the step's speed; its init, config checks and the geodesy's init at size,
    # SINS_COLD: -0.9 kB),
    # alignment 9.7 kB, node + protocol 9.1 kB (the 63-value CAL set), libgcc 2.8 kB (the node's
    # and protocol's double scaling and the alignment's double API: no 64-bit division left,
    # -0.8 kB). 52 KiB: 1.7 kB for the step's work in flight. 32 KiB would need the alignment
    # out of the image or the core at -Os (the step's speed) and no soft double.
    "flash_bytes": 52 * 1024,
    # 11.7 kB (14.1 kB before): the alignment state 6.3 kB (the acceleration test's 301 1 s
    # blocks 1.8 kB, the rotation test's 64 blocks 0.5 kB, the 96-sample raw ring 2.3 kB for
    # 20 ms at 4 kHz) beside the navigation state 1.6 kB (the window's solutions are stepped
    # too), the configurations 0.7 kB, the staged CAL set 0.5 kB (the one in force is its CRC),
    # the bxCAN rings 1.6 kB. 8 KiB would need the ring at 1 kHz only or 1 s blocks dropped
    # from the acceleration test (docs/mcu.md). 12 KiB: 0.5 kB margin.
    "static_ram_bytes": 12 * 1024,
    # 1004 B, the 1 KiB: main through the node's step and the alignment's finish (768 B:
    # its phases each their own frame, fin_attitude > fin_M_end > triad the deepest), plus the
    # three handlers nested (236 B with their frames). The navigation path is 712 + 236 B.
    "stack_worst_bytes": 1024,
}
# Instructions per step on the Cortex-M4F (tools/mcu/bench.py: 2487 dynamic, 2454 static, 1655
# linear; the maneuver, within 8 km of the launch point, where the geodesy takes its increments,
# 185 instructions; beyond, its two-float sums add about 360): issue 18's goal of 2500 itself,
# so that a change past it fails here (docs/mcu.md has the profile).
INSN_BUDGETS = {"dynamic": 2500, "static": 2500}

# Indirect calls: a function of the policy (firmware/nav/sins_policy.c) calls only the core's
# table entries (sins_core_ops_t) its source names, itself or through the policy's functions it
# calls (which the compiler may inline into it); the float core's table is sins.c's k_ops. Read
# from the sources (policy_indirect_targets); every other indirect call is followed to every
# address-taken function.
REPO = Path(__file__).resolve().parents[2]


def _c_functions(src: str) -> dict[str, str]:
    """Top-level function definitions of a C file: name -> body."""
    out: dict[str, str] = {}
    for m in re.finditer(r"^[A-Za-z_][\w \t\*]*?\b(\w+)\([^;{]*?\)\s*\n\{(.*?)^\}", src,
                         re.M | re.S):
        out[m.group(1)] = m.group(2)
    return out


def policy_indirect_targets(repo: Path = REPO) -> dict[str, set[str]]:
    """Per function of sins_policy.c: the float core's functions its indirect calls can reach."""
    hdr = (repo / "firmware/nav/sins_policy.h").read_text()
    ops_t = re.search(r"typedef struct \{(.*?)\} sins_core_ops_t;", hdr, re.S)
    fields = re.findall(r"\(\*(\w+)\)\(", ops_t.group(1)) if ops_t else []
    core = (repo / "firmware/nav/sins.c").read_text()
    init = re.search(r"sins_core_ops_t k_ops = \{(.*?)\};", core, re.S)
    entries = re.findall(r"\b(\w+)\s*,", init.group(1).split("offsetof")[0]) if init else []
    if not fields or len(fields) != len(entries):
        raise SystemExit("sins_core_ops_t and sins.c's k_ops do not match (tools/mcu/report.py)")
    impl = dict(zip(fields, entries, strict=True))
    funcs = _c_functions((repo / "firmware/nav/sins_policy.c").read_text())
    own = {f: set(re.findall(r"ops->(\w+)\(", body)) for f, body in funcs.items()}
    calls = {f: {g for g in re.findall(r"\b(\w+)\(", body) if g in funcs and g != f}
             for f, body in funcs.items()}
    out: dict[str, set[str]] = {}
    for f in funcs:  # the fields f reaches, itself and through its callees (bounded by the set)
        seen, todo, named = {f}, [f], set()
        while todo:
            g = todo.pop()
            named |= own[g]
            for h in calls[g] - seen:
                seen.add(h)
                todo.append(h)
        unknown = named - set(impl)
        if unknown:
            raise SystemExit(f"sins_policy.c {f}: unknown table entries {sorted(unknown)}")
        out[f] = {impl[n] for n in named}
    return out


INDIRECT_TARGETS = {f: t for f, t in policy_indirect_targets().items() if t}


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


FPU_INSN = re.compile(r"v[a-z]+(\.[a-z0-9.]+)?\s")  # VFP: vldr, vmov, vadd.f32, vpush, ...


def disassembly(elf: Path) -> tuple[dict[str, int], dict[str, set[str]], set[str]]:
    """Prologue frames, direct call targets and functions with indirect calls, per symbol."""
    return _disassembly(elf)[:3]


def fpu_users(elf: Path) -> set[str]:
    """Functions with at least one FPU instruction."""
    return _disassembly(elf)[3]


_DIS: dict[Path, tuple[dict[str, int], dict[str, set[str]], set[str], set[str]]] = {}


def _disassembly(elf: Path) -> tuple[dict[str, int], dict[str, set[str]], set[str], set[str]]:
    if elf in _DIS:
        return _DIS[elf]
    out = subprocess.run(["arm-none-eabi-objdump", "-d", "--no-show-raw-insn", str(elf)],
                         capture_output=True, text=True, check=True).stdout
    frames: dict[str, int] = {}
    calls: dict[str, set[str]] = {}
    indirect: set[str] = set()
    fpu: set[str] = set()
    fn = None
    cur = 0  # this copy's frame (a header's static inline may have a copy per object file)
    for line in out.splitlines():
        m = re.match(r"^[0-9a-f]+ <([^>]+)>:", line)
        if m:
            fn, cur = m.group(1), 0
            frames.setdefault(fn, 0)
            calls.setdefault(fn, set())
            continue
        if fn is None or ":\t" not in line:
            continue
        ins = line.split(":\t", 1)[1].strip()
        if FPU_INSN.match(ins + " "):
            fpu.add(fn)
        if m := re.match(r"(push|stmdb)(\.w)?\s+(sp!,\s*)?\{([^}]*)\}", ins):
            cur += 4 * len(_regs(m.group(4)))
        elif m := re.match(r"vpush\s+\{([^}]*)\}", ins):
            cur += 4 * len(_regs(m.group(1)))
        elif m := re.match(r"sub(w|\.w)?\s+sp,\s*(sp,\s*)?#(\d+)", ins):
            cur += int(m.group(3))
        elif m := re.match(r"(bl|b\.w|b)\s+[0-9a-f]+ <([^>+]+)>", ins):
            if m.group(2) != fn:
                calls[fn].add(m.group(2))
        elif re.match(r"blx\s+r\d+", ins):
            indirect.add(fn)
        frames[fn] = max(frames[fn], cur)
    _DIS[elf] = (frames, calls, indirect, fpu)
    return _DIS[elf]


def header_inlines(repo: Path = REPO) -> set[str]:
    """The static inline functions of the firmware's headers: one source, so a copy of one in
    two object files (not inlined in a cold, size-optimised caller) is the same function (the
    graph takes the larger frame and every call of the copies)."""
    names: set[str] = set()
    for h in [*(repo / "firmware").rglob("*.h"), *(repo / "hal").rglob("*.h")]:
        names |= set(re.findall(r"^static inline [\w \*]*?\b(\w+)\(", h.read_text(), re.M))
    return names


def duplicate_functions(elf: Path) -> set[str]:
    """Function symbols defined more than once (static functions of one name in two files)
    but for the headers' static inline functions (header_inlines)."""
    nm = subprocess.run(["arm-none-eabi-nm", "--defined-only", str(elf)], capture_output=True,
                        text=True, check=True).stdout
    seen: set[str] = set()
    dup: set[str] = set()
    for line in nm.splitlines():
        p = line.split()
        if len(p) == 3 and p[1] in "Tt":
            (dup if p[2] in seen else seen).add(p[2])
    return dup - header_inlines()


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


FEATURES = {  # object file (as the map names it) -> feature, for --features
    "sins.o": "navigation core", "sins_inversion.o": "navigation core",
    "sins_math.o": "navigation core", "sins_earth.o": "navigation core",
    "sins_policy.o": "navigation core",
    "sins_align.o": "self-alignment", "sins_node.o": "node", "main_mcu.o": "node",
    "sins_can.o": "protocol (generated)",
}


def feature_flash(map_file: Path) -> dict[str, int]:
    """Flash bytes by feature, from the linker map's input sections (text, rodata, data)."""
    text = map_file.read_text().split("Linker script and memory map", 1)[-1]
    out: dict[str, int] = {}
    sec = (r"^ (\.(?:text|rodata|data|isr_vector|ARM)\S*)\s*\n?\s+0x([0-9a-f]+)\s+0x([0-9a-f]+)"
           r"\s+(\S+)")
    for m in re.finditer(sec, text, re.M):
        addr, size, obj = int(m.group(2), 16), int(m.group(3), 16), m.group(4)
        if size == 0 or (addr >= 0x20000000 and not m.group(1).startswith(".data")):
            continue
        name = obj.split("/")[-1]
        if name in FEATURES:
            f = FEATURES[name]
        elif "libgcc" in name:
            f = "libgcc (soft double)"
        elif "libc" in name or "libm" in name:
            f = "libc (memcpy, memset, llround)"
        else:
            f = "HAL, start-up, vectors"
        out[f] = out.get(f, 0) + size
    return out


def nested_total(main_bytes: int, isr_bytes: dict[str, int], isr_fpu: dict[str, bool]) -> int:
    """main + every handler nested on it: the first frame 104 B (main's FPU context), each
    further one 104 B if the handler it interrupts uses the FPU, else 32 B; the handler on top
    (interrupting, never interrupted) is the one that leaves the largest total."""
    if not isr_bytes:
        return main_bytes
    frame = {r: EXC_FRAME if isr_fpu[r] else EXC_FRAME_BASIC for r in isr_bytes}
    top = min(frame, key=lambda r: frame[r])
    return main_bytes + sum(isr_bytes.values()) + EXC_FRAME + sum(
        frame[r] for r in isr_bytes if r != top)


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
    fpu = fpu_users(a.elf)
    frames = {**df, **cf}  # the compiler's figure where it has one
    calls = {f: set(dc.get(f, set())) | set(ce.get(f, set())) for f in set(dc) | set(ce)}
    targets = address_taken(a.elf)
    dup = duplicate_functions(a.elf) & (set(frames) | targets)
    if dup:  # the call graph is keyed by name: two static functions of one name would merge
        raise SystemExit(f"functions defined twice (rename one): {', '.join(sorted(dup))}")
    for f in indirect:
        named = INDIRECT_TARGETS.get(f.split(".")[0], targets)  # GCC's clones: name.isra.0
        if named - targets:  # a renamed table entry: its callers would fall out of the graph
            raise SystemExit(f"{f}: indirect targets not address-taken: {sorted(named - targets)}")
        calls.setdefault(f, set()).update(named - {f})
    roots = a.roots.split(",")
    paths = {r: worst_stack(r, frames, calls) for r in roots}
    reach_of: dict[str, set[str]] = {}
    for r in roots:
        seen: set[str] = set()
        todo = [r]
        while todo:
            f = todo.pop()
            if f not in seen:
                seen.add(f)
                todo += list(calls.get(f, ()))
        reach_of[r] = seen
    reach = set().union(*reach_of.values())
    isr_fpu = {r: bool(reach_of[r] & fpu) for r in roots[1:]}
    total = nested_total(paths[roots[0]][0], {r: paths[r][0] for r in roots[1:]}, isr_fpu)
    map_file = a.elf.with_suffix(".map")
    res = {**sz, "stack_worst_bytes": total,
           "stack_paths": {r: {"bytes": paths[r][0], "path": paths[r][1]} for r in roots},
           "isr_uses_fpu": isr_fpu,
           "indirect_calls_in": sorted(indirect & reach),
           "budgets": BUDGETS,
           "flash_by_feature": feature_flash(map_file) if map_file.exists() else {}}
    if a.json:
        print(json.dumps(res, indent=1))
        return 0
    print(f"image {a.elf.name}: flash {sz['flash_bytes']} B, static RAM {sz['static_ram_bytes']} B "
          f"(+ {sz['stack_reserved_bytes']} B stack reserved)")
    for r in roots:
        fp = "" if r == roots[0] else (" (uses the FPU)" if isr_fpu[r] else " (no FPU instruction)")
        print(f"  stack from {r}: {paths[r][0]} B{fp}  via {' > '.join(paths[r][1])}")
    print(f"worst-case stack (main + nested interrupts: {EXC_FRAME} B frame on main, "
          f"{EXC_FRAME_BASIC} B on a handler without FPU context): {total} B")
    if res["indirect_calls_in"]:
        print("  indirect calls (to the table entries each names, INDIRECT_TARGETS; "
              "elsewhere to every address-taken function): "
              + ", ".join(f + ("" if f.split(".")[0] in INDIRECT_TARGETS else " (all)")
                          for f in res["indirect_calls_in"]))
    print("against the budgets (tools/mcu/report.py BUDGETS):")
    for key, name in (("flash_bytes", "flash"), ("static_ram_bytes", "static RAM"),
                      ("stack_worst_bytes", "worst-case stack")):
        v, b = res[key], BUDGETS[key]
        print(f"  {name:17} {v:6d} B of {b:6d} B  {'ok' if v <= b else 'OVER'}")
    if res["flash_by_feature"]:
        print("flash by feature:")
        for f, n in sorted(res["flash_by_feature"].items(), key=lambda kv: -kv[1]):
            print(f"  {f:40} {n:6d} B")
    return 0


if __name__ == "__main__":
    sys.exit(main())
