"""tools/canvm hands the environment and the command to the VM as quoted shell text, sourced
and eval'd there by the host's /bin/sh: every value must arrive verbatim and none may run
(issue 15, defect 8: the old `export NAME="value"` ran `$(id -u)` as root in the VM and broke
on a `"`). The quoting functions are tested as the VM uses them, without booting it."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
QUOTE = ROOT / "tools" / "canvm" / "quote.sh"

HOSTILE = [
    "$(id -u)", "`id -u`", 'say "hi"', "it's", "a\nb", "back\\slash", "$HOME", "${PATH}",
    "; echo pwned", "' ; echo pwned ; '", '"; echo pwned; "', "", " lead and trail ", "*", "~",
    "\t\x01\x7f", "é ü 中", "!", "$'x'", "\\'",
]


def _write(tmp_path: Path, fn: str, env: dict[str, str], *args: str) -> Path:
    out = tmp_path / fn
    script = f'. "{QUOTE}"; {fn} "$@" > "{out}"'
    subprocess.run(["bash", "-c", script, "bash", *args], env=env, check=True)
    return out


def _sh() -> str:
    return "/bin/sh"  # what the VM runs the job with (the host root's /bin/sh)


def test_environment_arrives_verbatim(tmp_path: Path) -> None:
    canary = tmp_path / "ran"
    values = [*HOSTILE, f"$(touch {canary})", f"`touch {canary}`"]
    env = {"PATH": os.environ["PATH"], "HOME": "/root"}
    env |= {f"SINS_V{i}": v for i, v in enumerate(values)}
    env["NOT_FORWARDED"] = "x"
    envfile = _write(tmp_path, "canvm_env_file", env)
    text = envfile.read_text()
    assert "NOT_FORWARDED" not in text and "export PATH=" in text
    names = " ".join(f'"$SINS_V{i}"' for i in range(len(values)))
    res = subprocess.run([_sh(), "-c", f'. "$1"; printf "%s\\0" {names}', "sh", str(envfile)],
                         env={"PATH": os.environ["PATH"]}, capture_output=True, check=True)
    got = res.stdout.decode().split("\0")[:-1]
    assert got == values
    assert not canary.exists()


@pytest.mark.parametrize("args", [HOSTILE, ["python3", "-c", "print('a b')"], ["true"]])
def test_command_arrives_verbatim(tmp_path: Path, args: list[str]) -> None:
    canary = tmp_path / "ran"
    words = ["printf", "%s\\0", *args, f"$(touch {canary})"]
    cmd = _write(tmp_path, "canvm_cmd_file", {"PATH": os.environ["PATH"]}, *words)
    assert cmd.read_text().count("\n") == 1 + sum(a.count("\n") for a in words)
    res = subprocess.run([_sh(), "-c", 'eval "$(cat "$1")"', "sh", str(cmd)], capture_output=True,
                         check=True)
    assert res.stdout.decode().split("\0")[:-1] == [*args, f"$(touch {canary})"]
    assert not canary.exists()


def test_canvm_uses_the_quoting_and_states_what_the_vm_reads() -> None:
    src = (ROOT / "tools" / "canvm" / "canvm.sh").read_text()
    assert "canvm_env_file" in src and "canvm_cmd_file" in src
    assert 'sed \'s/^/export /' not in src
    assert "read-only" in src and "security_model=none" in src
    init = (ROOT / "tools" / "canvm" / "init.sh").read_text()
    assert '". $share' not in init  # the job path is an argument, not script text
    readme = (ROOT / "tools" / "canvm" / "README.md").read_text()
    assert "security_model=none" in readme and "read-only" in readme
