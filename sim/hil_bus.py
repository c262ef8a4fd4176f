"""HIL bus side: streams an angle log's sensor frames over SocketCAN (python-can) to the
navigation node (build/host/sins_node), in lockstep or paced in real time, receives the solution
frames, records the whole bus as a `candump -L` log and measures latency and loss. Imports only
numpy, python-can and cantools, so that it starts quickly inside the CAN VM; the host side
(sim/hil.py) simulates, evaluates and reports.

    python -m sim.hil_bus ANGLES.csv INIT.json OUT.npz [--log BUS.log] [--channel vcan0]
"""

from __future__ import annotations

import argparse
import gc
import json
import re
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import can
import cantools
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DBC = ROOT / "firmware" / "proto" / "sins.dbc"
NODE = {
    "double": ROOT / "build" / "host" / "sins_node",
    "float": ROOT / "build" / "host" / "sins_node_f32",
}
SOLUTION_SIGNALS = (
    "wx",
    "wy",
    "wz",
    "fx",
    "fy",
    "fz",
    "pitch",
    "yaw",
    "roll",
    "vx",
    "vy",
    "vz",
    "x",
    "y",
    "z",
    "lat",
    "lon",
    "h",
)
MODELS = {"linear": 0, "static": 1, "dynamic": 2}
# the node's real-time deadline in periods (firmware/app/sins_node.h): the plant, like a sensor,
# drops a sample it could not send within NODE_RT_DELAY - 2 periods instead of sending it stale
# (the 4-bit sequence number cannot tell a frame 16 samples old from a current one)
NODE_RT_DELAY = int(re.search(r"#define NODE_RT_DELAY (\d+)u",
                              (ROOT / "firmware" / "app" / "sins_node.h").read_text()).group(1))
ANGLE_HEADER = "t,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z"


class Plant:
    """The bus side of the plant: encodes frames from the DBC and talks to the node."""

    def __init__(self, channel: str) -> None:
        self.db = cantools.database.load_file(str(DBC))
        # one socket, one thread: it also receives its own frames, so the whole bus is recorded
        # here (a second reader thread would fight the sender for the GIL: 4 ms per frame in TCG)
        self.bus = can.Bus(interface="socketcan", channel=channel, receive_own_messages=True)
        try:  # a deep receive queue: while the plant stalls the node keeps sending (root: FORCE)
            self.bus.socket.setsockopt(socket.SOL_SOCKET, 33, 8 << 20)  # SO_RCVBUFFORCE
        except (AttributeError, OSError):
            self.bus.socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        self.channel = channel
        self.msg = {m.name: m for m in self.db.messages}
        self.by_id = {m.frame_id: m for m in self.db.messages}
        self.sent = 0
        self.acks: list[tuple[int, int]] = []
        self.log: list[can.Message] = []

    def send(self, name: str, **signals: float) -> None:
        m = self.msg[name]
        self.bus.send(
            can.Message(arbitration_id=m.frame_id, data=m.encode(signals), is_extended_id=False)
        )
        self.sent += 1

    def send_raw(self, frame_id: int, data: bytes) -> None:
        self.bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))
        self.sent += 1

    def recv(self, timeout: float) -> can.Message | None:
        """One frame from the bus (the plant's own too), recorded for the bus log."""
        msg = self.bus.recv(timeout)
        if msg is not None:
            self.log.append(msg)
        return msg

    def command(self, code: int, timeout: float = 5.0) -> int:
        """Sends CMD, returns the node's ack_result."""
        self.send("CMD", command=code, mode=0)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            msg = self.recv(0.1)
            if msg is not None and msg.arbitration_id == self.msg["CMD_ACK"].frame_id:
                ack = self.msg["CMD_ACK"].decode(msg.data)
                self.acks.append((int(ack["ack_command"]), int(ack["ack_result"])))
                if int(ack["ack_command"]) == code:
                    return int(ack["ack_result"])
        raise TimeoutError(f"no CMD_ACK for command {code}")

    def write_logs(self, paths: list[Path]) -> None:
        """The recorded bus through python-can's writers: .log is `candump -L`, .asc, .blf."""
        for path in paths:
            path.parent.mkdir(parents=True, exist_ok=True)
            with can.Logger(str(path)) as writer:
                for m in self.log:
                    m.channel = self.channel
                    writer.on_message_received(m)

    def close(self) -> None:
        self.bus.shutdown()


def _sensor_payloads(
    plant: Plant, beta: np.ndarray, phi: np.ndarray
) -> tuple[list[bytes], list[bytes]]:
    """Pre-encoded frames (quantised exactly as the log already is, to 2^-18 rad)."""
    q = 2.0**-18
    b = np.clip(np.round(beta / q), -(1 << 19), (1 << 19) - 1).astype(np.int64)
    p = np.clip(np.round(phi / q), -(1 << 19), (1 << 19) - 1).astype(np.int64)
    seq = np.arange(beta.shape[0]) & 15

    def pack(a: np.ndarray) -> list[bytes]:
        m = (1 << 20) - 1
        words = (a[:, 0] & m) | ((a[:, 1] & m) << 20) | ((a[:, 2] & m) << 40) | (seq << 60)
        return [int(w).to_bytes(8, "little") for w in words.astype(np.uint64)]

    gyro, accel = pack(b), pack(p)
    # cross-check the hand packing against cantools on the first sample
    dec = plant.msg["SENSOR_GYRO"].decode(gyro[0])
    assert abs(dec["beta_x"] - beta[0, 0]) < 1e-12 and dec["gyro_seq"] == 0
    return gyro, accel


class _Collector:
    """Assembles solution sets (NAV_* frames up to NAV_STATUS) from received frames."""

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        self.status_id = plant.msg["NAV_STATUS"].frame_id
        self.ack_id = plant.msg["CMD_ACK"].frame_id
        self.health_ids = {plant.msg["HEALTH_A"].frame_id, plant.msg["HEALTH_B"].frame_id}
        self.own_ids = {m.frame_id for m in plant.db.messages if m.senders == ["PLANT"]}
        self.event_id = plant.msg["NODE_EVENT"].frame_id
        self.events: list[tuple[int, int, int]] = []  # (code, sample, count)
        self.cur: dict[str, float] = {}
        self.first_t: float | None = None
        self.rows: list[dict[str, float]] = []
        self.first_times: list[float] = []
        self.health: dict[str, int] = {}
        self.acks: list[tuple[int, int]] = []
        self.frames: list[tuple[int, bytes, float]] = []
        self.incomplete = 0
        self.cur_ids: set[int] = set()

    def feed(self, msg: can.Message) -> int | None:
        """Stores the frame; returns the sample index when a NAV_STATUS closes a set."""
        fid = msg.arbitration_id
        if fid == self.status_id:
            self.frames.append((fid, bytes(msg.data), msg.timestamp))
            return int.from_bytes(msg.data[0:4], "little")
        if fid in self.plant.by_id and fid not in self.own_ids:
            self.frames.append((fid, bytes(msg.data), msg.timestamp))
        return None

    def decode(self) -> None:
        """After the run: solution sets, acks and health from the stored frames."""
        for fid, data, ts in self.frames:
            m = self.plant.by_id[fid]
            if fid == self.ack_id:
                a = m.decode(data)
                self.acks.append((int(a["ack_command"]), int(a["ack_result"])))
            elif fid == self.event_id:
                e = m.decode(data, decode_choices=False)
                self.events.append(
                    (int(e["event_code"]), int(e["event_sample"]), int(e["event_count"])))
            elif fid in self.health_ids:
                self.health.update({k: int(v) for k, v in m.decode(data).items()})
            else:
                if fid in self.cur_ids:  # the last set lost its NAV_STATUS: do not mix sets
                    self.incomplete += 1
                    self.cur, self.cur_ids, self.first_t = {}, set(), None
                self.cur_ids.add(fid)
                if self.first_t is None:
                    self.first_t = ts
                self.cur.update(m.decode(data, decode_choices=False))
                if fid == self.status_id:
                    if all(sig in self.cur for sig in SOLUTION_SIGNALS):
                        self.rows.append(dict(self.cur))
                        self.first_times.append(self.first_t)
                    else:  # a frame of the set was lost on the way: the set does not count
                        self.incomplete += 1
                    self.cur, self.cur_ids, self.first_t = {}, set(), None


SOAK_UNKNOWN_IDS = np.array([i for i in range(0x300, 0x7F0)])  # no DBC frame lives there


def soak_plan(n: int, rate: float, seed: int = 7) -> dict[str, np.ndarray]:
    """Faults for the real-time soak, at known rates, at most one per sample: 1% of the sensor
    frames dropped, 1% of the samples duplicated, 1% reordered by one frame, 0.1% with an angle
    out of range; a 200 ms silence every 30 s; garbage on 10% of the frames (half unknown IDs with
    random payloads and DLCs, half sensor IDs with a wrong DLC); every 10 s an ill-timed command
    (INIT_APPLY or RESET while navigating, an INIT frame, an unknown code)."""
    rng = np.random.default_rng(seed)
    kind = np.zeros(n, dtype=np.int8)  # 0 none, 1/2 drop gyro/accel, 3 dup, 4 reorder, 5 range
    u = rng.random(n)
    kind[u < 0.01] = 1  # one of the two frames: 1% of frames = 2% of samples over two kinds
    kind[(u >= 0.01) & (u < 0.02)] = 2
    kind[(u >= 0.02) & (u < 0.03)] = 3
    kind[(u >= 0.03) & (u < 0.04)] = 4
    kind[(u >= 0.04) & (u < 0.041)] = 5
    silent = np.zeros(n, dtype=bool)
    per, width = int(30 * rate), round(0.2 * rate)
    for k0 in range(per // 2, n - width - 10, per):
        silent[k0:k0 + width] = True
    kind[silent] = 0
    kind[: int(rate)] = 0  # the first second clean (the node's clock starts)
    kind[-10:] = 0
    garbage = np.where(rng.random(n) < 0.2, rng.integers(1, 3, n), 0)  # 1 unknown, 2 wrong DLC
    garbage[silent] = 0
    command = np.zeros(n, dtype=np.int8)
    at = np.arange(int(5 * rate), n, int(10 * rate))
    command[at] = 1 + np.arange(at.size) % 4
    command[silent] = 0
    return {"kind": kind, "silent": silent, "garbage": garbage, "command": command,
            "rand": rng.integers(0, 256, (n, 9)), "ids": rng.choice(SOAK_UNKNOWN_IDS, n)}


def init_frames(plant: Plant, init: dict) -> None:
    """INIT_* frames: launch point, initial attitude and velocity, options (SI units, rad)."""
    plant.send("INIT_LATLON", init_lat=init["lat"], init_lon=init["lon"])
    plant.send("INIT_ALT_AZ", init_alt=init["alt"], init_azimuth=init["azimuth"])
    plant.send("INIT_ATT", init_pitch=init["pitch"], init_yaw=init["yaw"])
    plant.send(
        "INIT_OPT",
        init_roll=init["roll"],
        init_rate=round(init["rate"]),
        init_model=MODELS[init["model"]],
        init_gravity=int(init["gravity"] == "earth"),
        init_rotation=int(init["rotation"]),
        init_realtime=int(init["mode"] == "realtime"),
        init_decimate=int(init["decimate"]),
    )
    plant.send("INIT_VXY", init_vx=init["vel"][0], init_vy=init["vel"][1])
    plant.send("INIT_VZ", init_vz=init["vel"][2])


OUT_OF_RANGE_RAD = 1.9  # beta_x beyond the core's angle_max_rad (1.5 rad)
OUT_OF_RANGE_RAW = round(OUT_OF_RANGE_RAD * 2**18)  # 2^-18 rad, positive: fits 20 bits signed


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) of every run of True."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


class _FreshBus:
    """Sends a sensor frame only while its sample is fresh (a stall between a sample's frames
    would put the second out stale, where the 4-bit sequence number can alias it)."""

    def __init__(self, bus: can.BusABC, fresh: Callable[[], bool], sent: list[int], k: int) -> None:
        self.bus, self.fresh, self.dropped = bus, fresh, False
        self.sent, self.k = sent, k

    def send(self, msg: can.Message) -> None:
        if self.fresh():
            self.bus.send(msg)
            self.sent.append(self.k)  # the sample of every sensor frame put on the bus, in order
        else:
            self.dropped = True


def _soak_send(plant: Plant, bus: _FreshBus, plan: dict, k: int, mg: can.Message,
               ma: can.Message, gid: int, injected: dict) -> float:
    """Sample k's frames with its planned fault; returns when its first frame left."""
    kind = int(plan["kind"][k])
    t = time.time()
    if plan["silent"][k]:
        injected["silent_samples"] += 1
        return t
    if kind == 1:
        bus.send(ma)
        injected["dropped_frames"] += 1
    elif kind == 2:
        bus.send(mg)
        injected["dropped_frames"] += 1
    elif kind == 4:
        bus.send(ma)
        bus.send(mg)
        injected["reordered"] += 1
    elif kind == 5:
        w = int.from_bytes(mg.data, "little")
        w = (w & ~((1 << 20) - 1)) | OUT_OF_RANGE_RAW
        bus.send(can.Message(arbitration_id=gid, data=w.to_bytes(8, "little"),
                             is_extended_id=False))
        bus.send(ma)
        if not bus.dropped:  # a stale sample is not sent
            injected["rejected_count"] += 1
            injected["rejected_samples"].append(k)
    else:
        bus.send(mg)
        bus.send(ma)
        if kind == 3 and not bus.dropped:
            bus.send(mg)
            injected["dup_count"] += 0 if bus.dropped else 1
    r = plan["rand"][k]
    if plan["garbage"][k] == 1:
        dlc = int(r[8]) % 9
        plant.send_raw(int(plan["ids"][k]), bytes(r[:dlc].astype(np.uint8).tolist()))
        injected["unknown_count"] += 1
    elif plan["garbage"][k] == 2:
        dlc = int(r[8]) % 8  # 0..7: never 8
        plant.send_raw(gid + (k & 1), bytes(r[:dlc].astype(np.uint8).tolist()))
        injected["dlc_count"] += 1
    c = int(plan["command"][k])
    if c == 1:
        plant.send("CMD", command=4, mode=0)  # INIT_APPLY while navigating
    elif c == 2:
        plant.send("CMD", command=3, mode=0)  # RESET while navigating
    elif c == 3:
        plant.send("INIT_ALT_AZ", init_alt=100.0, init_azimuth=0.5)  # an INIT frame now
    elif c == 4:
        plant.send("CMD", command=99, mode=0)  # no such command
    if c:
        injected["refused_count"] += 1
    return t


PLAYER = ROOT / "build" / "host" / "canplay"
_ENTRY = np.dtype([("t_us", "<u4"), ("id", "<u2"), ("dlc", "u1"), ("fresh", "u1"),
                   ("data", "u1", 8)])
_REC = np.dtype([("t_ns", "<i8"), ("id", "<u4"), ("dlc", "u1"), ("own", "u1"), ("pad", "u1", 2),
                 ("data", "u1", 8)])


def _soak_schedule(plant: Plant, plan: dict, mg: list[can.Message], ma: list[can.Message],
                   gid: int, rate: float) -> tuple[np.ndarray, list[tuple[int, str]]]:
    """The soak's frames as canplay's schedule, one tag (sample, what) per entry: the faults of
    _soak_send, sample by sample at its tick. Sensor frames are `fresh` (dropped when stale)."""
    rows: list[tuple[int, int, bytes, int]] = []
    tags: list[tuple[int, str]] = []

    def add(k: int, fid: int, data: bytes, fresh: int, tag: str) -> None:
        rows.append((round(k * 1e6 / rate), fid, bytes(data), fresh))
        tags.append((k, tag))

    for k in range(len(mg)):
        if plan["silent"][k]:
            continue
        kind = int(plan["kind"][k])
        g, a = bytes(mg[k].data), bytes(ma[k].data)
        if kind == 1:
            add(k, ma[k].arbitration_id, a, 1, "a")
        elif kind == 2:
            add(k, gid, g, 1, "g")
        elif kind == 4:
            add(k, ma[k].arbitration_id, a, 1, "a")
            add(k, gid, g, 1, "g")
        elif kind == 5:
            w = (int.from_bytes(g, "little") & ~((1 << 20) - 1)) | OUT_OF_RANGE_RAW
            add(k, gid, w.to_bytes(8, "little"), 1, "g5")
            add(k, ma[k].arbitration_id, a, 1, "a")
        else:
            add(k, gid, g, 1, "g")
            add(k, ma[k].arbitration_id, a, 1, "a")
            if kind == 3:
                add(k, gid, g, 1, "dup")
        r = plan["rand"][k]
        if plan["garbage"][k] == 1:
            dlc = int(r[8]) % 9
            add(k, int(plan["ids"][k]), bytes(r[:dlc].astype(np.uint8).tolist()), 0, "unk")
        elif plan["garbage"][k] == 2:
            dlc = int(r[8]) % 8
            add(k, gid + (k & 1), bytes(r[:dlc].astype(np.uint8).tolist()), 0, "dlc")
        c = int(plan["command"][k])
        if c:
            m = {1: ("CMD", {"command": 4, "mode": 0}), 2: ("CMD", {"command": 3, "mode": 0}),
                 3: ("INIT_ALT_AZ", {"init_alt": 100.0, "init_azimuth": 0.5}),
                 4: ("CMD", {"command": 99, "mode": 0})}[c]
            msg = plant.msg[m[0]]
            add(k, msg.frame_id, msg.encode(m[1]), 0, "cmd")
    sch = np.zeros(len(rows), dtype=_ENTRY)
    for i, (t, fid, data, fresh) in enumerate(rows):
        sch[i] = (t, fid, len(data), fresh, np.frombuffer(data.ljust(8, b"\0"), np.uint8))
    return sch, tags


def _play(plant: Plant, plan: dict, mg: list[can.Message], ma: list[can.Message], gid: int,
          aid: int, rate: float, col: _Collector, work: Path, candump: Path | None) -> dict:
    """The soak's sample stream through canplay: Python's socket is closed meanwhile (the C
    player records the bus), then the results are read back in the shapes run() returns."""
    n = len(mg)
    sch, tags = _soak_schedule(plant, plan, mg, ma, gid, rate)
    work.mkdir(parents=True, exist_ok=True)
    files = [work / f"canplay.{x}" for x in ("sch", "sent", "log")]
    sch.tofile(files[0])
    plant.bus.shutdown()
    stale_us = round((NODE_RT_DELAY - 2) * 1e6 / rate)
    subprocess.run([str(PLAYER), plant.channel, *map(str, files), str(stale_us),
                    *([str(candump)] if candump else [])], check=True)
    sent = np.fromfile(files[1], dtype="<i8")
    recs = np.fromfile(files[2], dtype=_REC)
    t0_real = recs[0]["t_ns"] / 1e9
    injected = {"dup_count": 0, "dlc_count": 0, "unknown_count": 0, "refused_count": 0,
                "rejected_count": 0, "dropped_frames": 0, "reordered": 0,
                "silent_samples": int(plan["silent"].sum()), "rejected_samples": []}
    late = np.full(n, np.nan)
    skipped = np.zeros(n, dtype=bool)
    g5_ok: dict[int, int] = {}
    frame_k: list[int] = []
    for (k, tag), d in zip(tags, sent.tolist(), strict=True):
        ok = d >= 0
        if tag in ("g", "a", "g5", "dup"):
            if not ok:
                skipped[k] = True
                continue
            frame_k.append(k)
            if np.isnan(late[k]):
                late[k] = d / 1e9
            if tag == "dup":
                injected["dup_count"] += 1
            if tag in ("g5", "a") and int(plan["kind"][k]) == 5:
                g5_ok[k] = g5_ok.get(k, 0) + 1
        elif ok:
            key = {"unk": "unknown_count", "dlc": "dlc_count", "cmd": "refused_count"}[tag]
            injected[key] += 1
    for k, c in sorted(g5_ok.items()):
        if c == 2:  # both frames of the out-of-range sample went out
            injected["rejected_count"] += 1
            injected["rejected_samples"].append(k)
    kinds = plan["kind"]
    injected["dropped_frames"] = int(np.count_nonzero((kinds == 1) | (kinds == 2)))
    injected["reordered"] = int(np.count_nonzero(kinds == 4))
    body = recs[1:]
    own = body["own"] != 0
    sensor = own & np.isin(body["id"], [gid, aid]) & (body["dlc"] == 8)
    own_ts = (body["t_ns"][sensor] / 1e9).tolist()
    # only the node's frames become Messages, for the collector (the player wrote the log)
    for r in body[~own]:
        dlc = int(r["dlc"])
        col.feed(can.Message(timestamp=float(r["t_ns"]) / 1e9, arbitration_id=int(r["id"]),
                             data=bytes(r["data"][:dlc]), is_extended_id=False))
    late = np.nan_to_num(late, nan=0.0)
    fk = np.array(frame_k[: len(own_ts)], dtype=int)
    # back on the bus for STOP with the kernel passing only the ack and the health frames: the
    # node, its stream gone, floods the bus with propagated solutions and missing-sample events
    # faster than Python reads here, and a full socket would drop the ack
    keep = [plant.msg[m].frame_id for m in ("CMD_ACK", "HEALTH_A", "HEALTH_B")]
    plant.bus = can.Bus(interface="socketcan", channel=plant.channel, receive_own_messages=True,
                        can_filters=[{"can_id": i, "can_mask": 0x7FF} for i in keep])
    return {"late": late, "skipped": skipped, "injected": injected, "t0_real": t0_real,
            "sent_t": t0_real + np.arange(n) / rate + late, "frame_k": fk,
            "frame_late": np.array(own_ts[: fk.size]) - (t0_real + fk / rate),
            "logged_vs_sent": (len(own_ts), len(frame_k))}


def run(
    beta: np.ndarray,
    phi: np.ndarray,
    init: dict,
    channel: str = "vcan0",
    log_paths: list[Path] | None = None,
) -> dict:
    """One run; init holds the INIT_* values plus mode, rate, model, decimate and build."""
    mode, rate, decimate = init["mode"], float(init["rate"]), int(init["decimate"])
    node = subprocess.Popen(
        [str(NODE[init.get("build", "double")]), "--if", channel], stderr=subprocess.PIPE, text=True
    )
    plant = Plant(channel)
    try:
        time.sleep(0.3)
        if node.poll() is not None:
            raise RuntimeError(f"sins_node exited: {node.stderr.read()}")
        init_frames(plant, init)
        assert plant.command(4) == 0, "INIT_APPLY refused"
        assert plant.command(1) == 0, "START refused"
        gyro, accel = _sensor_payloads(plant, beta, phi)
        gid, aid = plant.msg["SENSOR_GYRO"].frame_id, plant.msg["SENSOR_ACCEL"].frame_id
        col = _Collector(plant)
        n = beta.shape[0]
        sent_t = np.zeros(n)
        late, cost = np.zeros(n), np.zeros(n)
        skipped = np.zeros(n, dtype=bool)
        missed = 0
        frame_k: list[int] = []  # the sample of each 8-byte sensor frame sent, in sending order
        t0_wall = 0.0
        mg = [can.Message(arbitration_id=gid, data=d, is_extended_id=False) for d in gyro]
        ma = [can.Message(arbitration_id=aid, data=d, is_extended_id=False) for d in accel]
        bus = plant.bus
        inject = init.get("inject", False)
        injected = {"dup_count": 0, "dlc_count": 0, "unknown_count": 0, "refused_count": 0,
                    "rejected_count": 0, "dropped_frames": 0, "reordered": 0, "silent_samples": 0,
                    "rejected_samples": []}
        plan = soak_plan(n, rate) if init.get("soak") else None
        played = None
        if plan is not None and init.get("player"):
            dump = next((Path(x) for x in log_paths or [] if str(x).endswith(".log")), None)
            played = _play(plant, plan, mg, ma, gid, aid, rate, col,
                           dump.parent if dump else ROOT / "build" / "hil", dump)
            log_paths = [x for x in log_paths or [] if not str(x).endswith(".log")]
            late, skipped, injected = played["late"], played["skipped"], played["injected"]
            sent_t, t0_wall = played["sent_t"], played["t0_real"]
        elif mode == "lockstep":
            for k in range(n):
                bus.send(mg[k])
                sent_t[k] = time.time()
                bus.send(ma[k])
                if inject and k % 97 == 13:  # the gyro frame again: a duplicate
                    bus.send(mg[k])
                    injected["dup_count"] += 1
                if inject and k % 89 == 7:  # a sensor ID with a short payload
                    plant.send_raw(gid, bytes(5))
                    injected["dlc_count"] += 1
                if inject and k % 83 == 5:  # an ID the node does not receive, random data
                    plant.send_raw(0x300 + (k % 0xFF), bytes((k * 37 + j) & 255 for j in range(8)))
                    injected["unknown_count"] += 1
                if inject and k == n // 2:  # re-initialising while navigating: refused
                    for code in (4, 3):
                        plant.send("CMD", command=code, mode=0)
                        injected["refused_count"] += 1
                if k >= 1 and (k - 1) % decimate == 0:
                    while True:
                        msg = plant.recv(2.0)
                        if msg is None:
                            raise TimeoutError(f"lockstep: no solution for sample {k - 1}")
                        if col.feed(msg) == k - 1:
                            break
        else:
            # one thread: send on the sample clock, receive in between (no GIL contention);
            # no garbage-collector pauses while the clock runs
            gc.disable()
            period = 1.0 / rate
            stale_s = (NODE_RT_DELAY - 2) * period
            t0 = time.perf_counter() + 0.05
            for k in range(n):
                target = t0 + k * period
                while True:  # busy-wait: a guest's timed waits overshoot by milliseconds
                    now = time.perf_counter()
                    if now >= target:
                        break
                    msg = plant.recv(0.0)
                    if msg is not None:
                        col.feed(msg)
                if now - target > 0.2 * period:
                    missed += 1
                late[k] = now - target
                if k == 0:  # the schedule starts when sample 0 really leaves (the node's too)
                    t0, target, late[0] = now, now, 0.0
                    t0_wall = time.time() - (time.perf_counter() - now)
                if late[k] > stale_s:  # a sensor does not send stale samples: this one is lost
                    skipped[k] = True
                    continue
                if plan is None:
                    bus.send(mg[k])
                    sent_t[k] = time.time()
                    frame_k.append(k)
                    if time.perf_counter() - target > stale_s:  # stalled between the frames
                        skipped[k] = True
                    else:
                        bus.send(ma[k])
                        frame_k.append(k)
                else:
                    fresh = lambda t=target: time.perf_counter() - t <= stale_s  # noqa: E731
                    fb = _FreshBus(plant.bus, fresh, frame_k, k)
                    sent_t[k] = _soak_send(plant, fb, plan, k, mg[k], ma[k], gid, injected)
                    skipped[k] = fb.dropped
                cost[k] = time.perf_counter() - now
            end = time.perf_counter() + 0.3 + 5 * period
            while time.perf_counter() < end:
                msg = plant.recv(0.02)
                if msg is not None:
                    col.feed(msg)
        plant.sent += 2 * n
        gc.enable()
        if plan is not None:
            injected["missing_samples"] = sorted(
                np.flatnonzero(plan["silent"] | (plan["kind"] == 1) | (plan["kind"] == 2)).tolist())
            injected["silences"] = _runs(plan["silent"])
        try:  # an overloaded node may take long to reach the command in its queue
            stop_result = plant.command(2, timeout=15.0)
        except TimeoutError:
            stop_result = None
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            msg = plant.recv(0.1)
            if msg is not None:
                col.feed(msg)
                if msg.arbitration_id == plant.msg["HEALTH_B"].frame_id:
                    break
    finally:
        plant.write_logs(log_paths or [])
        plant.close()
        node.terminate()
        try:
            node.wait(5)
        except subprocess.TimeoutExpired:  # an overloaded node: it must not outlive its run
            node.kill()
            node.wait(5)
    col.decode()
    idx = np.array([int(r["sample_index"]) for r in col.rows], dtype=int)
    # When each sensor frame really crossed the bus (the kernel's timestamp of the plant's own
    # copy) against its sample's tick: a stall after the freshness check shows here.
    if played is not None:
        fk, frame_late = played["frame_k"], played["frame_late"]
        own, frame_k = [0] * played["logged_vs_sent"][0], [0] * played["logged_vs_sent"][1]
    else:
        own = [m.timestamp for m in plant.log
               if m.arbitration_id in (gid, aid) and m.dlc == 8] if mode == "realtime" else []
        fk = np.array(frame_k[: len(own)], dtype=int)
        frame_late = ((np.array(own[: fk.size]) - (t0_wall + fk / rate)) if fk.size
                      else np.zeros(0))
    out = {
        "k": idx,
        "t": idx / rate,
        "status": np.array([int(r["sins_status"]) for r in col.rows]),
        "node_flags": np.array([int(r["node_flags"]) for r in col.rows]),
        "missing_count": np.array([int(r["missing_count"]) for r in col.rows]),
        "events": np.array(col.events, dtype=np.int64).reshape(-1, 3),
        "send_late_s": late + cost,  # when the sample's last frame had left, against schedule
        "skipped": skipped,
        "frame_k": fk,
        "frame_bus_late_s": frame_late,
        "frames_logged_vs_sent": np.array([len(own), len(frame_k)]),
    }
    for sig in SOLUTION_SIGNALS:
        out[sig] = np.array([float(r[sig]) for r in col.rows])
    # latency: the solution for k leaves once sample k+1 is in
    out["latency_s"] = np.array(
        [ft - sent_t[k + 1] for ft, k in zip(col.first_times, idx, strict=True)
         if k + 1 < n and sent_t[k + 1] > 0 and not skipped[k + 1]]
    )
    out["stats"] = np.array(
        json.dumps(
            {
                "samples": n,
                "frames_sent": plant.sent,
                "missed_deadlines": missed,
                "send_lateness_ms": [float(np.percentile(late, q) * 1e3) for q in (50, 99, 100)],
                "send_cost_ms": [float(np.percentile(cost, q) * 1e3) for q in (50, 99, 100)],
                "solutions_expected": len(range(0, n - 1, decimate)),
                "solutions": int(idx.size),
                "incomplete_sets": col.incomplete,
                "injected": injected,
                "stop_result": stop_result,
                "health": col.health,
                "acks": plant.acks + col.acks,
            }
        )
    )
    return out


def read_angles(path: Path) -> tuple[np.ndarray, np.ndarray]:
    with open(path) as f:
        if f.readline().strip() != ANGLE_HEADER:
            raise ValueError(f"{path}: not an angle log")
        d = np.loadtxt(f, delimiter=",", ndmin=2)
    return d[:, 1:4], d[:, 4:7]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("angles", type=Path)
    ap.add_argument(
        "init",
        type=Path,
        help="JSON: lat lon alt azimuth pitch yaw roll vel rate "
        "model gravity rotation mode decimate build",
    )
    ap.add_argument("out", type=Path)
    ap.add_argument("--log", type=Path, nargs="*", default=[],
                    help="bus logs; the writer by extension: .log (candump -L), .asc, .blf")
    ap.add_argument("--channel", default="vcan0")
    args = ap.parse_args()
    beta, phi = read_angles(args.angles)
    t0 = time.monotonic()
    res = run(beta, phi, json.loads(args.init.read_text()), args.channel, args.log)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez(args.out, **res)
    st = json.loads(str(res["stats"]))
    print(
        f"hil_bus: {args.out.name}: {st['solutions']}/{st['solutions_expected']} solutions, "
        f"{st['missed_deadlines']} missed deadlines, {time.monotonic() - t0:.1f} s",
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
