"""make bench-mcu: instructions per navigation step on the Cortex-M4F (QEMU's TCG insn plugin on
mps2-an386: total of N steps minus a run with zero steps, over N), the fixed-point core against
the soft-float core on the Cortex-M3 (mps2-an385), the integer alignment's instructions per
sample and for its finish on the M3, and the node image's flash, static RAM and worst-case
stack."""

from __future__ import annotations

import json
import profile as insn_profile
import subprocess
import sys
from pathlib import Path

import qemu_run
from report import INSN_BUDGETS

ROOT = Path(__file__).resolve().parents[2]
MCU = ROOT / "build" / "mcu"
STEPS = 2000
ALIGN_SAMPLES = 10001  # the rest vector: 10 s at 1 kHz (mk/mcu.mk)


def align_m3(plugin: Path, m3: dict[str, str]) -> int:
    """The integer alignment on the Cortex-M3 (tests/mcu/mcu_align_q.c over the rest vector):
    instructions per pushed sample and for the finish; the target's result against the host's."""
    image = MCU / "mcu_align_q_m3.elf"
    n = ALIGN_SAMPLES
    counts = {}
    for key, args in (("base", ["0", "0"]), ("push", [str(n), "0"]), ("all", [str(n), "1"])):
        rc, out, insns = qemu_run.run(args, image=image, plugin=plugin, **m3)
        if rc or insns is None:
            print(f"alignment run {args} failed:\n{out}")
            return 1
        counts[key] = insns
        if key == "all":
            host = subprocess.run([str(MCU / "mcu_align_q_host"), *args], capture_output=True,
                                  text=True, check=True).stdout
            same = [x for x in out.splitlines() if x.startswith("A ")] == [
                x for x in host.splitlines() if x.startswith("A ")]
            status = next((x.split()[1] for x in out.splitlines() if x.startswith("A ")), "?")
    per_push = (counts["push"] - counts["base"]) / n
    fin = counts["all"] - counts["push"]
    print(f"\nCortex-M3, integer self-alignment (sins_q_align) over {n} samples at rest at 1 kHz "
          f"(tests/mcu/mcu_align_q.c): {per_push:.0f} insn per sample pushed "
          f"({100 * per_push / 168000:.1f}% of 1 ms at 168 MHz), finish {fin} insn; status "
          f"{status}, target {'equals' if same else 'DIFFERS FROM'} the host bit for bit")
    return 0 if same else 1


def main() -> int:
    plugin = Path(subprocess.run([str(ROOT / "tools" / "mcu" / "build_insn_plugin.sh"), str(MCU)],
                                 capture_output=True, text=True, check=True).stdout.split()[-1])
    print(f"Cortex-M4F (QEMU mps2-an386, TCG insn plugin), {STEPS} steps of the maneuver vector "
          "at 1 kHz, float build (flat gravity, launch frame inertial: the maneuver scenario)")
    print(f"{'model':>8} {'insn/step':>10} {'of 1 ms at 168 MHz, 1 insn = 1 cycle':>38}")
    for model in ("linear", "static", "dynamic"):
        rc0, _, base = qemu_run.run([model, "0", "0"], plugin=plugin)
        rc1, _, total = qemu_run.run([model, str(STEPS), "0"], plugin=plugin)
        if rc0 or rc1 or base is None or total is None:
            print(f"{model:>8} the run failed")
            return 1
        per = (total - base) / STEPS
        budget = f"  (budget {INSN_BUDGETS[model]})" if model in INSN_BUDGETS else ""
        print(f"{model:>8} {per:10.0f} {100 * per / 168000:37.1f}%{budget}")
    for model in ("dynamic", "static"):
        prof = insn_profile.profile(model, STEPS)
        tot = sum(prof.values())
        print(f"\n{model} step by function (self instructions per step, inlined callees included; "
              f"tools/mcu/profile.py):")
        for name, n in sorted(prof.items(), key=lambda kv: -kv[1])[:14]:
            print(f"  {name:28} {n:7.1f} {100 * n / tot:5.1f}%")
        files = insn_profile.by_file(prof, MCU / "mcu_replay.map")
        print("  by file: " + ", ".join(f"{f} {n:.0f}" for f, n in sorted(
            files.items(), key=lambda kv: -kv[1])))
    print(f"\nCortex-M3 (QEMU mps2-an385, no FPU), {STEPS} steps: the fixed-point core against "
          "the float core compiled with -mfloat-abi=soft for the same M3")
    print(f"{'model':>8} {'fixed':>8} {'soft float':>11} {'ratio':>6}")
    m3 = {"machine": "mps2-an385", "cpu": "cortex-m3"}
    for model in ("linear", "static", "dynamic"):
        per = []
        for image in (MCU / "mcu_replay_q_m3.elf", MCU / "mcu_replay_f32soft_m3.elf"):
            rc0, _, base = qemu_run.run([model, "0", "0"], image=image, plugin=plugin, **m3)
            rc1, _, total = qemu_run.run([model, str(STEPS), "0"], image=image, plugin=plugin,
                                         **m3)
            if rc0 or rc1 or base is None or total is None:
                print(f"{model:>8} the run of {image.name} failed")
                return 1
            per.append((total - base) / STEPS)
        print(f"{model:>8} {per[0]:8.0f} {per[1]:11.0f} {per[1] / per[0]:5.2f}x")
    if align_m3(plugin, m3):
        return 1
    r = json.loads(subprocess.run(
        [sys.executable, str(ROOT / "tools" / "mcu" / "report.py"), "--elf",
         str(MCU / "sins_node_stm32f4.elf"), "--obj-dir", str(MCU / "node"), "--roots",
         "main,CAN1_RX0_IRQHandler,CAN1_TX_IRQHandler,TIM2_IRQHandler", "--json"],
        capture_output=True, text=True, check=True).stdout)
    b = r["budgets"]
    print(f"\nnode image (STM32F405): flash {r['flash_bytes']} B (budget {b['flash_bytes']}), "
          f"static RAM {r['static_ram_bytes']} B (budget {b['static_ram_bytes']}), worst-case "
          f"stack {r['stack_worst_bytes']} B (budget {b['stack_worst_bytes']}, reserved "
          f"{r['stack_reserved_bytes']} B)")
    print("flash by feature: " + ", ".join(f"{k} {v} B" for k, v in sorted(
        r["flash_by_feature"].items(), key=lambda kv: -kv[1])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
