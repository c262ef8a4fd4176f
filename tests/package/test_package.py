"""The package as a user gets it: a wheel built from a copy of the sources, `pip install` into a
fresh venv, the console scripts' --help and --version, the example, and `pip install -e`.

The fresh venv sees the pinned dependencies of .venv through a .pth file (no PyPI access needed;
`pip check` then verifies the declared dependencies are the installed ones), and builds without
isolation with .venv's setuptools (requirements.txt)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
VERSION = (ROOT / "VERSION").read_text().strip()
# every console script pyproject.toml declares (the one list of them)
SCRIPTS = sorted(tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"])


def run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env.update(kw.pop("env", {}))
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, check=False,
                          env=env, **kw)


@pytest.fixture(scope="module")
def venv(tmp_path_factory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("pkg")
    src = tmp / "src"  # only what the distribution declares: a stray dependency on the tree fails
    src.mkdir()
    for name in ("pyproject.toml", "VERSION", "README.md", "LICENSE"):
        shutil.copy(ROOT / name, src / name)
    shutil.copytree(ROOT / "sim", src / "sim", ignore=shutil.ignore_patterns("__pycache__"))
    vdir = tmp / "venv"
    r = run([sys.executable, "-m", "venv", vdir])
    assert r.returncode == 0, r.stderr
    py = vdir / "bin" / "python"
    purelib = Path(run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"])
                   .stdout.strip())
    (purelib / "dev_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    run([py, "-m", "pip", "uninstall", "-q", "-y", "setuptools"])  # use the pinned one
    return {"tmp": tmp, "src": src, "py": py, "bin": vdir / "bin"}


def test_pip_install_then_scripts_and_example(venv) -> None:
    py, bindir, tmp = venv["py"], venv["bin"], venv["tmp"]
    r = run([py, "-m", "pip", "install", "-q", "--no-deps", "--no-index", "--no-build-isolation",
             venv["src"]], cwd=tmp)
    assert r.returncode == 0, r.stdout + r.stderr
    r = run([py, "-m", "pip", "check"], cwd=tmp)
    assert r.returncode == 0, r.stdout + r.stderr
    r = run([py, "-c", "import sim, importlib.metadata as m; print(sim.__file__); "
             "print(sim.__version__, m.version('sins-strapdown'))"], cwd=tmp)
    where, versions = r.stdout.split("\n")[:2]
    assert "site-packages" in where, where
    assert versions.split() == [VERSION, VERSION]
    for script in SCRIPTS:
        # the HIL and accuracy tools drive a checkout's builds: SINS_ROOT (or run in the checkout)
        env = {"SINS_ROOT": str(ROOT)} if script in ("sins-hil", "sins-accuracy") else {}
        r = run([bindir / script, "--help"], cwd=tmp, env=env)
        assert r.returncode == 0 and "usage:" in r.stdout, (script, r.stderr)
        r = run([bindir / script, "--version"], cwd=tmp, env=env)
        assert r.returncode == 0 and VERSION in r.stdout, (script, r.stdout, r.stderr)
    replay = ROOT / "build" / "host" / "sins_replay"
    if not replay.exists():
        pytest.fail(f"{replay} is missing: run `make` first")
    r = run([py, ROOT / "examples" / "own_trajectory.py", "2"], cwd=tmp,
            env={"SINS_REPLAY": str(replay)})
    assert r.returncode == 0, r.stderr
    err = {m: float(e) for m, e in re.findall(r"^(\w+)\s+position error\s+([\d.]+) m", r.stdout,
                                                re.M)}
    assert set(err) == {"linear", "static", "dynamic"}
    assert err["dynamic"] < 0.01 < err["linear"]


def test_editable_install_reads_the_version_file(venv) -> None:
    py, tmp = venv["py"], venv["tmp"]
    r = run([py, "-m", "pip", "install", "-q", "--no-deps", "--no-index", "--no-build-isolation",
             "-e", venv["src"]], cwd=tmp)
    assert r.returncode == 0, r.stdout + r.stderr
    r = run([py, "-c", "import sim; print(sim.__file__); print(sim.__version__)"], cwd=tmp)
    where, version = r.stdout.split("\n")[:2]
    assert Path(where).resolve().is_relative_to(venv["src"].resolve())
    assert version == VERSION
