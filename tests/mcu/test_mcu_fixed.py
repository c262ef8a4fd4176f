"""The fixed-point core on a Cortex-M3 without FPU (QEMU's mps2-an385, soft float ABI): its
object code has no floating-point instruction or call, the target prints the host's numbers bit
for bit (integer arithmetic), and the float core built for the same M3 (soft float) still runs
as the host float build; instructions per step of both are printed (`make bench-mcu` too)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools" / "mcu"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import qemu_run  # noqa: E402
from harness import TOL, parse  # noqa: E402

MCU = ROOT / "build" / "mcu"
Q_IMAGE, F_IMAGE = MCU / "mcu_replay_q_m3.elf", MCU / "mcu_replay_f32soft_m3.elf"
M3 = {"machine": "mps2-an385", "cpu": "cortex-m3"}
MODELS = ("linear", "static", "dynamic")
# Soft-float and libm entry points: what a core without an FPU must not call.
FLOAT_CALL = re.compile(r"^(__aeabi_[fd]\w*|__aeabi_[iu]?[il]2[fd]|__aeabi_ul2[fd]"
                        r"|__(add|sub|mul|div)[sd]f3|__float\w+|__fix\w+"
                        r"|(sin|cos|tan|atan2?|sqrt|exp|log|pow|fabs|floor|ceil|hypot)f?)$")


def undefined(obj: Path) -> set[str]:
    out = subprocess.run(["arm-none-eabi-nm", "-u", str(obj)], capture_output=True, text=True,
                         check=True).stdout
    return {line.split()[-1] for line in out.splitlines() if line.strip()}


def fp_instructions(obj: Path) -> list[str]:
    out = subprocess.run(["arm-none-eabi-objdump", "-d", str(obj)], capture_output=True,
                         text=True, check=True).stdout
    ops = [line.split("\t")[2] for line in out.splitlines() if line.count("\t") >= 2]
    return [op for op in ops if re.match(r"v[a-z]", op)]  # every VFP/NEON mnemonic starts with v


def test_fixed_core_object_code_has_no_floating_point() -> None:
    objs = sorted((MCU / "m3q" / "firmware" / "nav" / "fixed").glob("*.o"))
    assert len(objs) >= 2
    for o in objs:
        calls = {s for s in undefined(o) if FLOAT_CALL.match(s)}
        assert not calls, f"{o.name} calls {sorted(calls)}"
        assert not fp_instructions(o), o.name
    # the check can fail: the float core built the same way calls soft float
    soft = set().union(*(undefined(o) for o in (MCU / "m3f" / "firmware" / "nav").glob("*.o")))
    assert {s for s in soft if FLOAT_CALL.match(s)} >= {"__aeabi_fmul", "__aeabi_fadd"}


def target_and_host(image: Path, host_tool: str, model: str) -> tuple[str, str]:
    """What the M3 image and the same program built for the host print for 5000 steps of the
    maneuver, every 250th solution."""
    args = [model, "5000", "250"]
    rc, out, _ = qemu_run.run(args, image=image, **M3)
    assert rc == 0, out
    host = subprocess.run([str(MCU / host_tool), *args], capture_output=True, text=True,
                          check=True).stdout
    return out, host


@pytest.mark.parametrize("model", MODELS)
def test_m3_fixed_core_equals_host_bit_for_bit(model: str) -> None:
    out, host = target_and_host(Q_IMAGE, "mcu_replay_q_host", model)
    t = [x for x in out.splitlines() if x.startswith("S ")]
    h = [x for x in host.splitlines() if x.startswith("S ")]
    assert len(t) == 21 and t[-1].split()[1] == "4999"
    assert t == h


@pytest.mark.parametrize("model", MODELS)
def test_m3_soft_float_core_equals_host_float_build(model: str) -> None:
    out, host = target_and_host(F_IMAGE, "mcu_replay_host", model)
    t, h = parse(out), parse(host)
    assert (t["k"] == h["k"]).all() and (t["status"] == h["status"]).all()
    for key, tol in TOL.items():
        assert abs(t[key] - h[key]).max() <= tol, key


def test_instructions_per_step_fixed_and_soft_float(plugin: Path) -> None:
    """Printed, not judged: a figure of the issue (fixed point against soft float, same M3)."""
    n = 1000
    for model in MODELS:
        per = {}
        for name, image in (("fixed", Q_IMAGE), ("soft float", F_IMAGE)):
            rc0, _, base = qemu_run.run([model, "0", "0"], image=image, plugin=plugin, **M3)
            rc1, _, total = qemu_run.run([model, str(n), "0"], image=image, plugin=plugin, **M3)
            assert rc0 == 0 and rc1 == 0 and base and total and total > base
            per[name] = (total - base) / n
        print(f"Cortex-M3 {model}: fixed {per['fixed']:.0f}, soft float {per['soft float']:.0f} "
              f"instructions per step ({per['soft float'] / per['fixed']:.2f}x)")


def test_m3_fixed_alignment_equals_host_bit_for_bit() -> None:
    """The integer alignment (tests/mcu/mcu_align_q.c, 10 s at rest, dithered) on the M3 prints
    the host's result line; the window resolves (status ok)."""
    args = ["10001", "1"]
    rc, out, _ = qemu_run.run(args, image=MCU / "mcu_align_q_m3.elf", **M3)
    assert rc == 0, out
    host = subprocess.run([str(MCU / "mcu_align_q_host"), *args], capture_output=True, text=True,
                          check=True).stdout
    t = [x for x in out.splitlines() if x.startswith("A ")]
    assert len(t) == 1 and t[0].split()[1] == "0", out
    assert t == [x for x in host.splitlines() if x.startswith("A ")]
