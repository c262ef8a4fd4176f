"""Where the rig runs the node and the player in real time (sim/hil_bus.py rt_placement,
docs/hil.md "Latency, placement and the 1 ms goal") and the node's options for it."""

from __future__ import annotations

import subprocess

import pytest

from sim import hil_bus
from sim.hil_bus import NODE, RT_SAME_MAX_HZ, rt_node_args, rt_placement, rt_player_env


@pytest.fixture
def root_with(monkeypatch: pytest.MonkeyPatch):
    """rt_placement as root (or not) with the given CPUs."""
    def set_(cpus: set[int], uid: int = 0) -> None:
        monkeypatch.setattr(hil_bus.os, "geteuid", lambda: uid)
        monkeypatch.setattr(hil_bus.os, "sched_getaffinity", lambda _pid: cpus)
    monkeypatch.delenv("SINS_HIL_RT", raising=False)
    return set_


def test_default_is_one_cpu_up_to_1khz_then_off(root_with) -> None:
    root_with({0, 1})
    assert rt_placement(0.0) == ("same", 1, 1)  # lockstep
    assert rt_placement(RT_SAME_MAX_HZ) == ("same", 1, 1)
    assert rt_placement(2000.0) == ("off", -1, -1)
    assert rt_node_args(1000.0) == ["--cpu", "1", "--rt-prio", str(hil_bus.RT_NODE_PRIO)]
    env = rt_player_env(1000.0)
    assert env["SINS_CANPLAY_CPU"] == "1" and env["SINS_CANPLAY_RT_PRIO"] == str(
        hil_bus.RT_PLAYER_PRIO)
    assert hil_bus.RT_NODE_PRIO > hil_bus.RT_PLAYER_PRIO  # the node preempts the player
    env = rt_player_env(4000.0)
    assert "SINS_CANPLAY_CPU" not in env and "SINS_CANPLAY_RT_PRIO" not in env
    assert rt_node_args(4000.0) == []


def test_modes_and_their_fallbacks(root_with, monkeypatch: pytest.MonkeyPatch) -> None:
    root_with({0, 1, 2, 3})
    monkeypatch.setenv("SINS_HIL_RT", "fifo")
    assert rt_placement(1000.0) == ("fifo", 3, 0)
    monkeypatch.setenv("SINS_HIL_RT", "pin")
    assert rt_placement(1000.0) == ("pin", 3, 0) and rt_node_args(1000.0) == ["--cpu", "3"]
    root_with({0})  # one CPU: nothing to pin
    assert rt_placement(1000.0) == ("off", -1, -1)
    monkeypatch.setenv("SINS_HIL_RT", "fifo")
    assert rt_placement(1000.0) == ("same", -1, -1)
    root_with({0, 1}, uid=1000)  # not root: the default scheduler
    assert rt_placement(1000.0) == ("off", -1, -1)
    monkeypatch.setenv("SINS_HIL_RT", "fast")
    with pytest.raises(ValueError, match="SINS_HIL_RT"):
        rt_placement(1000.0)


@pytest.mark.parametrize(("args", "message"), [(["--cpu", "1024"], "--cpu needs 0..1023"),
                                               (["--cpu", "-1"], "--cpu needs"),
                                               (["--rt-prio", "0"], "--rt-prio needs 1..99"),
                                               (["--rt-prio", "100"], "--rt-prio needs 1..99")])
def test_node_refuses_bad_placement_options(args: list[str], message: str) -> None:
    res = subprocess.run([str(NODE["double"]), *args], capture_output=True, text=True,
                         check=False, timeout=10)
    assert res.returncode == 1 and message in res.stderr
    text = subprocess.run([str(NODE["double"]), "--help"], capture_output=True, text=True,
                          check=True).stdout
    assert "--cpu N" in text and "--rt-prio P" in text
