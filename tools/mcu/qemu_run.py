"""Runs a Cortex-M test image in qemu-system-arm (mps2-an386: Cortex-M4F) with semihosting,
optionally counting executed instructions with QEMU's TCG insn plugin."""

from __future__ import annotations

import re
import subprocess
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MCU = ROOT / "build" / "mcu"
IMAGE = MCU / "mcu_replay.elf"


def run(args: list[str], image: Path = IMAGE, machine: str = "mps2-an386",
        cpu: str = "cortex-m4", plugin: Path | None = None,
        plugin_args: list[str] | None = None,
        timeout: float = 600.0) -> tuple[int, str, int | None]:
    """(exit status, semihosted stdout, executed instructions or None)."""
    cmd = ["qemu-system-arm", "-M", machine, "-cpu", cpu, "-nographic", "-monitor", "none",
           "-serial", "none",
           "-semihosting-config", "enable=on,target=native," + ",".join(
               f"arg={a}" for a in [image.stem, *args]),
           "-kernel", str(image)]
    insns = None
    with tempfile.TemporaryDirectory() as d:
        log = Path(d) / "plugin.log"
        if plugin is not None:
            spec = ",".join([str(plugin), *(plugin_args or [])])
            cmd += ["-plugin", spec, "-d", "plugin", "-D", str(log)]
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
        if plugin is not None:
            m = re.search(r"insns:\s*(\d+)", log.read_text() if log.exists() else "")
            insns = int(m.group(1)) if m else None
    return p.returncode, p.stdout, insns
