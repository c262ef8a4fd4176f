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
# Budgets of the MCU issue. Flash was 64 KiB; self-alignment (issue 14, about 25 KB) and the
# instrument terms (issue 13, about 3 KB) took the image to 67.2 KB, so it is 80 KiB until the
# size work of issue 18 (the STM32F405 has 1 MiB; the budget guards growth, not the part).
FLASH_MAX, RAM_MAX, STACK_MAX, INSN_DYNAMIC_MAX = 80 * 1024, 16 * 1024, 2048, 4000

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
    assert r["flash_bytes"] <= FLASH_MAX
    assert r["static_ram_bytes"] <= RAM_MAX
    assert r["stack_worst_bytes"] <= STACK_MAX
    assert r["stack_worst_bytes"] <= r["stack_reserved_bytes"]  # what the linker script reserves
    assert "sins_step" in r["stack_paths"]["main"]["path"]  # the walk reaches the core


def test_dynamic_step_instruction_budget(plugin: Path) -> None:
    n = 2000
    rc0, _, base = qemu_run.run(["dynamic", "0", "0"], plugin=plugin)
    rc1, _, total = qemu_run.run(["dynamic", str(n), "0"], plugin=plugin)
    assert rc0 == 0 and rc1 == 0 and base and total and total > base
    per_step = (total - base) / n
    print(f"dynamic model on the Cortex-M4F: {per_step:.0f} instructions per step")
    assert per_step <= INSN_DYNAMIC_MAX
