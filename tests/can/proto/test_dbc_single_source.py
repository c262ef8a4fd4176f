"""The DBC is the single source of the protocol: a scale changed in a copy of the DBC and
regenerated (tools/gen_can.sh) changes the node (built against the regenerated code) and the rig
(sim/protocol.py on the copy) alike, so that they still agree; read with the old DBC, the new
node's frames are wrong by the factor, loudly."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import cantools
import numpy as np
import pytest

from sim import protocol

ROOT = Path(__file__).resolve().parents[3]
DBC = ROOT / "firmware" / "proto" / "sins.dbc"
CC = shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler")


def build_node(dbc: Path, out: Path) -> Path:
    """The node on the fake HAL, built against the code generated from `dbc`."""
    gen = out / "gen"
    subprocess.run(["bash", str(ROOT / "tools" / "gen_can.sh"), sys.executable, str(gen), str(dbc)],
                   check=True, capture_output=True)
    srcs = [ROOT / "tests/can/proto/node_probe.c", ROOT / "firmware/app/sins_node.c",
            gen / "sins_can.c", ROOT / "hal/fake/hal_fake.c",
            *sorted((ROOT / "firmware/nav").glob("*.c"))]
    exe = out / "node_probe"
    inc = [f"-I{gen}"] + [f"-I{ROOT / d}" for d in ("firmware/nav", "firmware/app", "hal",
                                                     "hal/fake")]
    subprocess.run([CC, "-std=c11", "-O1", *inc, *map(str, srcs), "-lm", "-o", str(exe)],
                   check=True, capture_output=True)
    return exe


def run(exe: Path, db: cantools.database.Database, pitch_rad: float, beta: np.ndarray) -> dict:
    """Configures the node with the rig's encoding (`db`), steps the samples, and decodes the
    node's NAV_ATT pitch and NAV_RATE wx of every set with `db`."""
    m = {x.name: x for x in db.messages}
    frames = [("INIT_ATT", {"init_pitch": pitch_rad, "init_yaw": 0.0}),
              ("INIT_OPT", {"init_roll": 0.0, "init_rate": 100, "init_model": 1,
                            "init_gravity": 0, "init_rotation": 0, "init_realtime": 0,
                            "init_decimate": 1}),
              ("CMD", {"command": protocol.choice("CMD", "command", "INIT_APPLY", db), "mode": 0}),
              ("CMD", {"command": protocol.choice("CMD", "command", "START", db), "mode": 0})]
    for k, b in enumerate(beta):
        frames.append(("SENSOR_GYRO", {"beta_x": b, "beta_y": b / 2, "beta_z": -b,
                                       "gyro_seq": k & 15}))
        frames.append(("SENSOR_ACCEL", {"phi_x": 0.0, "phi_y": 0.0, "phi_z": 0.0,
                                        "accel_seq": k & 15}))
    text = "".join(f"{m[n].frame_id:x} {m[n].encode(s).hex()}\n" for n, s in frames)
    out = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True)
    by_id = {x.frame_id: x for x in db.messages}
    res: dict[str, list[float]] = {"pitch": [], "wx": [], "ack": []}
    for line in out.stdout.split():
        if len(line) == 3:
            fid = int(line, 16)
            continue
        d = by_id[fid].decode(bytes.fromhex(line), decode_choices=False)
        if by_id[fid].name == "NAV_ATT":
            res["pitch"].append(float(d["pitch"]))
        elif by_id[fid].name == "NAV_RATE":
            res["wx"].append(float(d["wx"]))
        elif by_id[fid].name == "CMD_ACK":
            res["ack"].append(int(d["ack_result"]))
    return res


def changed_dbc(tmp: Path) -> Path:
    """A copy of the DBC with NAV_RATE's and INIT_ATT's scales changed."""
    text = DBC.read_text()
    for old, new in ((" SG_ wx : 0|21@1- (1E-005,0) [-10.48576|10.48575]",
                      " SG_ wx : 0|21@1- (2E-005,0) [-20.97152|20.9715]"),
                     (" SG_ init_pitch : 0|32@1- (2E-009,0)",
                      " SG_ init_pitch : 0|32@1- (1E-009,0)")):
        assert old in text, old
        text = text.replace(old, new)
    p = tmp / "sins.dbc"
    p.write_text(text)
    return p


def test_a_changed_scale_keeps_node_and_rig_in_agreement(tmp_path: Path) -> None:
    beta = 0.02 + 0.001 * np.arange(12)  # rad: gyro deflection angles, steadily growing
    pitch = 0.3
    new_dbc = changed_dbc(tmp_path)
    db0, db1 = cantools.database.load_file(str(DBC)), cantools.database.load_file(str(new_dbc))
    assert protocol.scale("NAV_RATE", "wx", db1) == 2 * protocol.scale("NAV_RATE", "wx", db0)
    exe0 = build_node(DBC, tmp_path / "old")
    exe1 = build_node(new_dbc, tmp_path / "new")
    r0, r1 = run(exe0, db0, pitch, beta), run(exe1, db1, pitch, beta)
    assert r0["ack"][:2] == [0, 0] and r1["ack"][:2] == [0, 0]  # INIT_APPLY, START accepted
    assert len(r0["wx"]) == len(r1["wx"]) >= 8
    # node and rig agree on each DBC: the same physics to the coarser grid
    s = protocol.scale("NAV_RATE", "wx", db1)
    assert np.max(np.abs(np.array(r0["wx"]) - np.array(r1["wx"]))) <= s
    assert abs(r0["pitch"][0] - pitch) <= 2e-9 and abs(r1["pitch"][0] - pitch) <= 2e-9
    # and a rig on the old DBC reading the new node is off by the factor: a mismatch is loud
    wx_new_raw = np.array(r1["wx"]) / s
    wrong = wx_new_raw * protocol.scale("NAV_RATE", "wx", db0)
    big = np.abs(np.array(r0["wx"])) > 100 * s
    assert big.any() and np.allclose(wrong[big] / np.array(r0["wx"])[big], 0.5, rtol=1e-3)


def test_protocol_reads_the_dbc() -> None:
    db = cantools.database.load_file(str(DBC))
    assert protocol.cmd("START") == db.get_message_by_name("CMD").get_signal_by_name(
        "command").choices.__iter__().__next__()
    with pytest.raises(KeyError):
        protocol.cmd("LAUNCH")
    with pytest.raises(KeyError):
        protocol.node_constant("NoSuchThing")
    assert protocol.NODE_RT_DELAY > protocol.NODE_RT_EARLY >= 0
