"""The Cortex-M4F target (make mcu-test): the navigation core in QEMU's mps2-an386 gives the host
float build's answers; the node image has no heap or stdio; flash, RAM, stack and instruction
budgets hold."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools" / "mcu"))
import qemu_run  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from harness import TOL, parse  # noqa: E402

MCU = ROOT / "build" / "mcu"
NODE_ELF = MCU / "sins_node_stm32f4.elf"
HOST = MCU / "mcu_replay_host"
MODELS = ("linear", "static", "dynamic")
# Budgets (issue 18): one source, tools/mcu/report.py BUDGETS and INSN_BUDGETS, each with the
# reason it is not the target (flash 32 KiB, RAM 8 KiB, stack 1 KiB, 2500 instructions).
from report import (  # noqa: E402
    BUDGETS,
    INSN_BUDGETS,
    header_inlines,
    nested_total,
    policy_indirect_targets,
)


@pytest.mark.parametrize("model", MODELS)
def test_target_equals_host_float_build(model: str) -> None:
    rc, out, _ = qemu_run.run([model, "5000", "250"])
    assert rc == 0, out
    host = subprocess.run([str(HOST), model, "5000", "250"], capture_output=True, text=True,
                          check=True).stdout
    t, h = parse(out), parse(host)
    assert np.array_equal(t["k"], h["k"]) and t["k"][-1] == 4999
    assert np.array_equal(t["status"], h["status"])
    worst = {}
    for key, tol in TOL.items():
        d = float(np.abs(t[key] - h[key]).max())
        worst[key] = d
        assert d <= tol, f"{model} {key}: target - host = {d:.3g} > {tol:g}"
    print(f"{model}: target vs host float, worst |diff| after 5 s: "
          + ", ".join(f"{k} {v:.2g}" for k, v in worst.items()))
    assert np.abs(h["R"][-1]).max() > 1.0  # the vector moves: the comparison is not of zeros


@pytest.mark.parametrize("model", MODELS)
def test_target_bit_for_bit_host_float_build(model: str) -> None:
    """No libm in the float core (its trig, atan2 and exp are sins_math.c's; sqrtf is IEEE's
    correctly rounded square root): the Cortex-M4F prints the host's float bits exactly. Before
    issue 18 newlib's and glibc's sinf/cosf made them differ by up to 6.4e-8 m."""
    rc, out, _ = qemu_run.run([model, "5000", "50"])
    assert rc == 0, out
    host = subprocess.run([str(HOST), model, "5000", "50"], capture_output=True, text=True,
                          check=True).stdout
    t = [ln for ln in out.splitlines() if ln.startswith("S ")]
    h = [ln for ln in host.splitlines() if ln.startswith("S ")]
    assert len(t) == len(h) > 50
    diff = [i for i, (a, b) in enumerate(zip(t, h, strict=True)) if a != b]
    assert not diff, f"{model}: {len(diff)} of {len(t)} solutions differ, first {t[diff[0]]}"


def test_node_image_has_no_heap_or_stdio() -> None:
    syms = subprocess.run(["arm-none-eabi-nm", str(NODE_ELF)], capture_output=True, text=True,
                          check=True).stdout.split()
    banned = {"malloc", "free", "calloc", "realloc", "_sbrk", "_sbrk_r", "_malloc_r", "_free_r",
              "printf", "sprintf", "snprintf", "puts", "_printf_r", "_vfprintf_r", "iprintf"}
    found = banned & set(syms)
    assert not found, f"the node image links {sorted(found)}"
    assert "sins_step" in syms and "CAN1_RX0_IRQHandler" in syms  # the check reads real symbols


def test_node_image_budgets() -> None:
    out = subprocess.run([sys.executable, str(ROOT / "tools" / "mcu" / "report.py"), "--elf",
                          str(NODE_ELF), "--obj-dir", str(MCU / "node"), "--roots",
                          "main,CAN1_RX0_IRQHandler,CAN1_TX_IRQHandler,TIM2_IRQHandler",
                          "--json"], capture_output=True, text=True, check=True).stdout
    r = json.loads(out)
    print({k: r[k] for k in ("flash_bytes", "static_ram_bytes", "stack_worst_bytes")})
    for key in ("flash_bytes", "static_ram_bytes", "stack_worst_bytes"):
        assert r[key] <= BUDGETS[key], f"{key} {r[key]} > budget {BUDGETS[key]}"
    assert r["stack_worst_bytes"] <= r["stack_reserved_bytes"]  # what the linker script reserves
    path = r["stack_paths"]["main"]["path"]  # the walk reaches the core (step or alignment)
    assert "sins_step" in path or "sins_align_finish" in path, path


@pytest.mark.parametrize("model", ("dynamic", "static"))
def test_step_instruction_budget(plugin: Path, model: str) -> None:
    n = 2000
    rc0, _, base = qemu_run.run([model, "0", "0"], plugin=plugin)
    rc1, _, total = qemu_run.run([model, str(n), "0"], plugin=plugin)
    assert rc0 == 0 and rc1 == 0 and base and total and total > base
    per_step = (total - base) / n
    print(f"{model} model on the Cortex-M4F: {per_step:.0f} instructions per step")
    assert per_step <= INSN_BUDGETS[model]


def test_node_image_links_no_libm_reduction_or_double_math() -> None:
    """The float build's trig and exp are its own (sins_math.c): no libm sinf/cosf with their
    large-argument reduction (3.5 kB of flash, a 400-byte frame on the step's path), no
    double-precision libm; the image before issue 18 linked them all."""
    syms = set(subprocess.run(["arm-none-eabi-nm", str(NODE_ELF)], capture_output=True,
                              text=True, check=True).stdout.split())
    banned = {"sinf", "cosf", "atan2f", "atanf", "asinf", "expf", "__ieee754_rem_pio2f",
              "__kernel_rem_pio2f", "two_over_pi", "sqrt", "floor", "__ieee754_sqrt"}
    found = banned & syms
    assert not found, f"the node image links {sorted(found)}"
    assert "sins_sincosf" in syms  # the check reads real symbols


def test_node_image_links_no_64_bit_division() -> None:
    """The node divides by its period in 32-bit long division and takes the decimation modulo
    on the 32-bit sample index: no libgcc 64-bit division (0.8 kB of flash); the image before
    the memory pass of issue 18 linked __udivmoddi4 through both."""
    syms = set(subprocess.run(["arm-none-eabi-nm", str(NODE_ELF)], capture_output=True,
                              text=True, check=True).stdout.split())
    found = {"__udivmoddi4", "__aeabi_uldivmod", "__aeabi_ldivmod", "__divdi3", "__udivdi3",
             "__moddi3", "__umoddi3"} & syms
    assert not found, f"the node image links {sorted(found)}"
    assert "node_on_frame" in syms  # the check reads real symbols


def test_header_inline_copies_are_not_duplicate_names() -> None:
    """A header's static inline left out of line in two objects (a cold, size-optimised caller)
    is one function for the stack graph; two different static functions of one name stay an
    error (report.py duplicate_functions)."""
    inl = header_inlines()
    assert "sins_m3t_mul_v3" in inl and "sins_v3_dot" in inl
    assert "commit" not in inl and "config_valid" not in inl


def test_nested_exception_frames() -> None:
    """The FPU context is stacked where the interrupted code has one: 104 B on main, 104 B on
    a handler that uses the FPU, 32 B on one that does not; the handler on top pushes none."""
    isr = {"a": 10, "b": 20, "c": 0}
    none = nested_total(100, isr, {"a": False, "b": False, "c": False})
    assert none == 100 + 30 + 104 + 32 + 32
    one = nested_total(100, isr, {"a": True, "b": False, "c": False})
    assert one == none + 104 - 32  # a is interrupted: its FPU context is stacked
    every = nested_total(100, isr, {"a": True, "b": True, "c": True})
    assert every == 100 + 30 + 3 * 104  # the figure before issue 18, for FPU-using handlers
    assert nested_total(100, {}, {}) == 100


def test_policy_indirect_targets(tmp_path: Path) -> None:
    """The stack report's callees of the policy's indirect calls, read from the sources: the
    window's push reaches the window entries only (not the commit or the inversion, whose frames
    stack on the step's), the step reaches them all; a call added to the source shows up."""
    t = policy_indirect_targets()
    window_ops = {"op_sample_check", "op_window_shift", "op_window_take", "op_window_restart",
                  "op_window_extrapolate"}
    assert t["window_push"] == window_ops
    assert t["policy_commit"] == {"commit"}
    assert {"op_invert", "plausible", "commit", "op_window_copy"} <= t["sins_policy_step"]
    nav = tmp_path / "firmware" / "nav"
    nav.mkdir(parents=True)
    for f in ("sins_policy.h", "sins.c"):
        (nav / f).write_text((ROOT / "firmware" / "nav" / f).read_text())
    src = (ROOT / "firmware" / "nav" / "sins_policy.c").read_text()
    anchor = "    c->ops->window_shift(c->core);\n"
    assert anchor in src
    (nav / "sins_policy.c").write_text(src.replace(
        anchor, anchor + "    (void)c->ops->invert(c->core, 1, 1, 0, c->r);\n", 1))
    t2 = policy_indirect_targets(tmp_path)
    assert t2["window_push"] == window_ops | {"op_invert"}
    assert "op_invert" in t2["reject_newest_read"]  # through its call of window_push

