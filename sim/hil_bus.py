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
import socket
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import can
import cantools
import numpy as np

from . import protocol
from .paths import repo_root
from .protocol import decode_signals

ROOT = repo_root()  # the checkout (SINS_ROOT or the current directory when installed)
DBC = protocol.DBC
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
MODELS = {k: protocol.choice("INIT_OPT", "init_model", k.upper()) for k in
          ("linear", "static", "dynamic")}
# the node's real-time deadline in periods (the DBC's NodeRtDelay): the plant, like a sensor,
# drops a sample it could not send within NODE_RT_DELAY - 2 periods instead of sending it stale
# (the 4-bit sequence number cannot tell a frame 16 samples old from a current one)
NODE_RT_DELAY = protocol.NODE_RT_DELAY  # the DBC's NodeRtDelay, as sins_node.h's
NODE_RT_EARLY = protocol.NODE_RT_EARLY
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

    def command(self, code: int | str, timeout: float = 5.0) -> int:
        """Sends CMD (a code or its DBC name: "START"), returns the node's ack_result."""
        if isinstance(code, str):
            code = protocol.cmd(code)
        self.send("CMD", command=code, mode=0)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            msg = self.recv(0.1)
            if msg is not None and msg.arbitration_id == self.msg["CMD_ACK"].frame_id:
                ack = self.msg["CMD_ACK"].decode(msg.data, decode_choices=False)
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
) -> tuple[np.ndarray, np.ndarray]:
    """The sensor frames' payloads as little-endian 64-bit words (quantised exactly as the log
    already is, to the DBC's scale, 2^-18 rad; the 4-bit sequence number on top)."""
    qb, qp = protocol.scale("SENSOR_GYRO", "beta_x"), protocol.scale("SENSOR_ACCEL", "phi_x")
    b = np.clip(np.round(beta / qb), -(1 << 19), (1 << 19) - 1).astype(np.int64)
    p = np.clip(np.round(phi / qp), -(1 << 19), (1 << 19) - 1).astype(np.int64)
    seq = np.arange(beta.shape[0]) & 15

    def pack(a: np.ndarray) -> np.ndarray:
        m = (1 << 20) - 1
        words = (a[:, 0] & m) | ((a[:, 1] & m) << 20) | ((a[:, 2] & m) << 40) | (seq << 60)
        return words.astype(np.uint64)

    gyro, accel = pack(b), pack(p)
    # cross-check the hand packing against cantools on the first sample
    dec = plant.msg["SENSOR_GYRO"].decode(int(gyro[0]).to_bytes(8, "little"))
    assert abs(dec["beta_x"] - beta[0, 0]) <= qb / 2 + 1e-12 and dec["gyro_seq"] == 0
    return gyro, accel




def unwrap_counts(wire: np.ndarray, bits: int = 16) -> np.ndarray:
    """The totals a counter reached, from its successive wire values modulo 2**bits (the node
    sends its 32-bit counters modulo 2**16: HEALTH_*, NAV_STATUS missing_count): the first value
    plus every step taken modulo 2**bits. Exact while fewer than 2**bits counts fall between two
    frames."""
    v = np.asarray(wire, dtype=np.int64)
    if v.size == 0:
        return v
    return v[0] + np.r_[0, np.cumsum(np.diff(v) % (1 << bits))]


class _Collector:
    """The node's frames as they came, then (decode) its solution sets (the NAV_* frames up to
    and including NAV_STATUS: a set counts when it holds each of them once), acks, events and
    health, decoded in bulk."""

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        self.status_id = plant.msg["NAV_STATUS"].frame_id
        self.ack_id = plant.msg["CMD_ACK"].frame_id
        self.event_id = plant.msg["NODE_EVENT"].frame_id
        self.own_ids = {m.frame_id for m in plant.db.messages if m.senders == ["PLANT"]}
        self.nav = [m for m in plant.db.messages if m.name.startswith("NAV_")]
        self.pending: list[tuple[int, bytes, float]] = []
        self.chunks: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.events = np.zeros((0, 3), dtype=np.int64)  # (code, sample, count)
        self.table: dict[str, np.ndarray] = {}
        self.first_times = np.zeros(0)
        self.health: dict[str, int] = {}
        self.acks: list[tuple[int, int]] = []
        self.incomplete = 0
        self.align: dict[str, float] = {}  # the ALIGN_* result frames (the last of each)

    def feed(self, msg: can.Message) -> int | None:
        """Stores a node's frame; returns the sample index when a NAV_STATUS closes a set."""
        fid = msg.arbitration_id
        if fid in self.plant.by_id and fid not in self.own_ids and msg.dlc == 8:
            self.pending.append((fid, bytes(msg.data), msg.timestamp))
            if fid == self.status_id:
                return int.from_bytes(msg.data[0:4], "little")
        return None

    def feed_arrays(self, ids: np.ndarray, data: np.ndarray, ts: np.ndarray) -> None:
        """Node frames in bulk (ids, N x 8 payloads, timestamps), after those fed so far."""
        self._flush()
        self.chunks.append((ids.astype(np.int64), data.astype(np.uint8), ts.astype(float)))

    def _flush(self) -> None:
        if self.pending:
            ids = np.array([f[0] for f in self.pending], dtype=np.int64)
            data = np.frombuffer(b"".join(f[1] for f in self.pending), np.uint8).reshape(-1, 8)
            self.chunks.append((ids, data, np.array([f[2] for f in self.pending])))
            self.pending = []

    def decode(self) -> None:
        self._flush()
        if not self.chunks:
            return
        ids = np.concatenate([c[0] for c in self.chunks])
        data = np.concatenate([c[1] for c in self.chunks])
        ts = np.concatenate([c[2] for c in self.chunks])
        m = self.plant.by_id
        sel = ids == self.ack_id
        a = decode_signals(m[self.ack_id], data[sel])
        self.acks = list(zip(a["ack_command"].tolist(), a["ack_result"].tolist(), strict=True))
        sel = ids == self.event_id
        e = decode_signals(m[self.event_id], data[sel])
        self.events = np.stack([e["event_code"], e["event_sample"], e["event_count"]], -1)
        for name in ("ALIGN_ATT", "ALIGN_YAW_HEAD", "ALIGN_RESULT"):
            at = np.flatnonzero(ids == self.plant.msg[name].frame_id)
            if at.size:
                a_sig = decode_signals(self.plant.msg[name], data[at[-1:]])
                self.align.update({k: float(v[0]) for k, v in a_sig.items()})
        for name in ("HEALTH_A", "HEALTH_B", "HEALTH_C"):
            at = np.flatnonzero(ids == self.plant.msg[name].frame_id)
            if at.size:
                h = decode_signals(self.plant.msg[name], data[at])
                self.health.update({k: int(unwrap_counts(v)[-1]) for k, v in h.items()})
        nav_ids = np.array(sorted(x.frame_id for x in self.nav))
        at = np.flatnonzero(np.isin(ids, nav_ids))
        nid, ndata = ids[at], data[at]
        closes = nid == self.status_id
        set_no = np.cumsum(closes) - closes  # a frame belongs to the set the next status closes
        n_sets = int(closes.sum())
        inside = set_no < n_sets
        pos = np.searchsorted(nav_ids, nid)
        counts = np.bincount(set_no[inside] * nav_ids.size + pos[inside],
                             minlength=n_sets * nav_ids.size).reshape(n_sets, nav_ids.size)
        whole = (counts == 1).all(axis=1)  # each frame of the set once: else a frame was lost
        self.incomplete = int(n_sets - whole.sum())
        keep = inside.copy()
        keep[inside] = whole[set_no[inside]]
        for msg in self.nav:
            one = keep & (nid == msg.frame_id)  # one per whole set, in set order
            self.table.update(decode_signals(msg, ndata[one]))
        if "missing_count" in self.table:  # the sets in the order sent
            self.table["missing_count"] = unwrap_counts(self.table["missing_count"])
        if "sample_index" in self.table:  # the core's 64-bit index, modulo 2^32 on the wire
            self.table["sample_index"] = unwrap_counts(self.table["sample_index"], 32)
        first = np.unique(set_no[keep], return_index=True)[1]
        self.first_times = ts[at][keep][first]


SOAK_UNKNOWN_IDS = np.array([i for i in range(0x300, 0x7F0)])  # no DBC frame lives there


def soak_plan(n: int, rate: float, seed: int = 7) -> dict[str, np.ndarray]:
    """Faults for the real-time soak, at known rates, at most one per sample: 1% of the sensor
    frames dropped, 1% of the samples duplicated, 1% reordered by one frame, 0.1% with an angle
    out of range; a 200 ms silence every 30 s; garbage on 10% of the frames (half unknown IDs with
    random payloads and DLCs, half sensor IDs with a wrong DLC); every 10 s an ill-timed command
    (INIT_APPLY or RESET while navigating, an INIT frame, an unknown code); the head of the
    stream (sample 0) loses its accelerometer frame."""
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
    kind[: int(rate)] = 0  # the first second clean, but for:
    kind[0] = 2  # the head of the stream: sample 0's accel frame lost (the node names samples by
    # its first frame; anchored on the first complete sample it took sample 16 for 0: a CI failure)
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


CAL_APPLY, CAL_CLEAR = (protocol.choice("CAL_CMD", "cal_command", n) for n in ("APPLY", "CLEAR"))


def calibration_terms(path: Path) -> list[float]:
    """The whole calibration set of a --params file in the node's CAL_SEL index order (the DBC's
    CalKeys: the 30 instrument terms, gyro 1..3 then accelerometer 1..3, each bias, scale, mis_x,
    mis_y, mis_z; then per gyro Q, H, C, B, b and per accelerometer m, L, ky, I, kd, Qco), keys
    the file leaves out at their defaults: every key the replay's --params takes."""
    from dataclasses import fields

    from .params import read_params

    p, t = read_params(path)
    vals = {f"{f.name}{i + 1}": float(getattr(p, f.name)[i]) for f in fields(p) for i in range(3)}
    for line in t.lines():  # "key = repr(value)": exact
        key, _, v = line.partition(" = ")
        vals[key] = float(v)
    keys = protocol.cal_keys()
    if set(vals) != set(keys):
        raise ValueError(f"{path}: the params keys {sorted(set(vals) ^ set(keys))} are not the "
                         "DBC's CalKeys")
    return [vals[k] for k in keys]


def calibration_crc(terms: list[float]) -> int:
    """CRC-32 (zlib) of the set as little-endian binary64: what CAL_ACK carries."""
    return zlib.crc32(struct.pack(f"<{len(terms)}d", *terms)) & 0xFFFFFFFF


def send_calibration(plant: Plant, terms: list[float], timeout: float = 5.0) -> int:
    """CAL_CMD CLEAR, the whole set (CAL_SEL + CAL_VALUE, the binary64 bits), CAL_CMD APPLY; the
    CAL_ACK of APPLY must be OK with the CRC of what was sent. Returns the CRC."""
    plant.send("CAL_CMD", cal_command=CAL_CLEAR)
    for i, v in enumerate(terms):
        plant.send("CAL_SEL", cal_sel_index=i)
        plant.send_raw(plant.msg["CAL_VALUE"].frame_id, struct.pack("<d", v))
    plant.send("CAL_CMD", cal_command=CAL_APPLY)
    want, ack_id = calibration_crc(terms), plant.msg["CAL_ACK"].frame_id
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        msg = plant.recv(0.1)
        if msg is None or msg.arbitration_id != ack_id:
            continue
        ack = plant.msg["CAL_ACK"].decode(msg.data, decode_choices=False)
        if int(ack["cal_ack_command"]) != CAL_APPLY:
            continue
        if int(ack["cal_result"]) != protocol.choice("CAL_ACK", "cal_result", "OK"):
            i = int(ack["cal_index"])
            key = protocol.cal_keys()[i] if i < len(terms) else "none"
            raise RuntimeError(f"calibration refused: result {int(ack['cal_result'])}, "
                               f"index {i} ({key})")
        if int(ack["cal_crc"]) != want:
            raise RuntimeError(f"calibration CRC {int(ack['cal_crc']):#010x} from the node, "
                               f"{want:#010x} sent")
        return want
    raise TimeoutError("no CAL_ACK for APPLY")


OUT_OF_RANGE_RAD = 1.9  # beta_x beyond the core's angle_max_rad (1.5 rad)
SATURATING_RAD = 1.0  # beta_x within the core's range whose rate passes NAV_RATE's 10.5 rad/s
NODE_FLAG_SATURATED = protocol.NODE_FLAG_SATURATED  # the DBC's value tables
NODE_EVENT_BREAK = protocol.NODE_EVENT_BREAK
OUT_OF_RANGE_RAW = round(OUT_OF_RANGE_RAD / protocol.scale("SENSOR_GYRO", "beta_x"))  # fits 20 bits


def _with_seq(word: int, k: int, beta_x_rad: float | None = None) -> bytes:
    """A sensor payload (little-endian word) renamed to sample k (its 4-bit sequence number),
    its first angle replaced when beta_x_rad is given."""
    w = (word & ~(15 << 60)) | ((k & 15) << 60)
    if beta_x_rad is not None:
        raw = round(beta_x_rad / protocol.scale("SENSOR_GYRO", "beta_x"))
        w = (w & ~((1 << 20) - 1)) | (raw & ((1 << 20) - 1))
    return w.to_bytes(8, "little")


def _lockstep_tail(plant: Plant, col: _Collector, gyro: np.ndarray, accel: np.ndarray,
                   injected: dict) -> None:
    """Faults a real bus can carry, after a lockstep run's last sample (the rig waits for each
    solution, so they cannot sit inside it): sample n with a gyro angle of SATURATING_RAD (the
    rate of solution n - 1 passes NAV_RATE's range: that set must carry NODE_FLAG_SATURATED),
    then a complete sample 3 further on (whole samples lost: the node reports a stream break and
    goes to STANDBY; its first frame is out of order)."""
    n = gyro.size
    gid, aid = plant.msg["SENSOR_GYRO"].frame_id, plant.msg["SENSOR_ACCEL"].frame_id
    plant.send_raw(gid, _with_seq(int(gyro[-1]), n, SATURATING_RAD))
    plant.send_raw(aid, _with_seq(int(accel[-1]), n))
    end = time.monotonic() + 2.0
    while time.monotonic() < end:
        msg = plant.recv(0.1)
        if msg is not None and col.feed(msg) == n - 1:
            break
    injected["saturating_samples"] = 1
    plant.send_raw(gid, _with_seq(int(gyro[-1]), n + 4))
    plant.send_raw(aid, _with_seq(int(accel[-1]), n + 4))
    injected["break_count"] = 1
    injected["ooo_count"] = 1
    end = time.monotonic() + 2.0
    while time.monotonic() < end:
        msg = plant.recv(0.1)
        if msg is not None:
            col.feed(msg)
            if msg.arbitration_id == plant.msg["NODE_EVENT"].frame_id and msg.data[0] == \
                    NODE_EVENT_BREAK:
                break


def saturation_check(db_msgs: list, tab: dict[str, np.ndarray]) -> dict[str, int]:
    """Solution sets with a value at its signal's limit (the node clips there) against those
    flagged NODE_FLAG_SATURATED: the node flags exactly the sets at a limit."""
    if "node_flags" not in tab:
        return {"sets_at_limit": 0, "sets_flagged": 0, "mismatched": 0}
    at = np.zeros(tab["node_flags"].size, dtype=bool)
    for m in db_msgs:
        if not m.name.startswith("NAV_") or m.name == "NAV_STATUS":
            continue
        for sig in m.signals:
            raw = np.round(np.asarray(tab[sig.name], dtype=float) / sig.scale).astype(np.int64)
            at |= (raw == (1 << (sig.length - 1)) - 1) | (raw == -(1 << (sig.length - 1)))
    flagged = (tab["node_flags"].astype(np.int64) & NODE_FLAG_SATURATED) != 0
    return {"sets_at_limit": int(at.sum()), "sets_flagged": int(flagged.sum()),
            "mismatched": int(np.count_nonzero(at != flagged))}


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) of every run of True."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


PLAYER = ROOT / "build" / "host" / "canplay"
# canplay's struct entry (tools/hil/canplay.c): 64-bit microseconds (32 bits wrapped at 71.6 min)
_ENTRY = np.dtype([("t_us", "<u8"), ("id", "<u2"), ("dlc", "u1"), ("fresh", "u1"),
                   ("data", "u1", 8)])
_REC = np.dtype([("t_ns", "<i8"), ("id", "<u4"), ("dlc", "u1"), ("own", "u1"), ("pad", "u1", 2),
                 ("data", "u1", 8)])


def tick_us(sample: np.ndarray, rate: float) -> np.ndarray:
    """Sample k's tick after sample 0's, k s / rate in whole microseconds (64 bits; exact while
    k * 1e6 / rate < 2**53 us, 285 years)."""
    return np.round(np.asarray(sample, dtype=np.float64) * 1e6 / rate).astype(np.uint64)


# What the soak holds in memory per sample, measured (tracemalloc, 2e5 samples at 1 kHz): the
# plan and the schedule in Python peak at 490 B; canplay holds the schedule, the lateness and
# the bus log (24 B per frame, ~4.3 frames per sample at decimation 5, its buffer doubling);
# the results read back take about as much again. Rounded up to 1000 B.
SOAK_BYTES_PER_SAMPLE = 1000
SOAK_RESERVE_MB = 512  # the VM's kernel, Python, numpy and cantools
SAMPLE_INDEX_LIMIT = 2**32  # NAV_STATUS sample_index and NODE_EVENT event_sample: 32 bits


def soak_capacity_s(rate: float, mem_mb: float) -> float:
    """The longest soak at `rate` that the rig can hold with `mem_mb` of memory (the CAN VM's
    CANVM_MEM, or this host's when it has vcan0)."""
    by_memory = (mem_mb - SOAK_RESERVE_MB) * 2**20 / SOAK_BYTES_PER_SAMPLE / rate
    return max(0.0, min(by_memory, (SAMPLE_INDEX_LIMIT - 1) / rate))


def check_soak_seconds(seconds: float, rate: float, mem_mb: float) -> None:
    """Refuses a soak duration the rig cannot hold (ValueError naming the limit and the fix)."""
    if not (np.isfinite(seconds) and seconds > 0):
        raise ValueError(f"SOAK_SECONDS={seconds!r}: must be a positive number of seconds")
    if not (np.isfinite(rate) and rate > 0):
        raise ValueError(f"soak rate {rate!r} Hz: must be positive")
    cap = soak_capacity_s(rate, mem_mb)
    if seconds > cap:
        need = SOAK_RESERVE_MB + seconds * rate * SOAK_BYTES_PER_SAMPLE / 2**20
        raise ValueError(
            f"SOAK_SECONDS={seconds:g} at {rate:g} Hz: the rig holds at most {cap:.0f} s with "
            f"{mem_mb:g} MB (~{SOAK_BYTES_PER_SAMPLE} B per sample); this run needs ~{need:.0f} "
            f"MB: set CANVM_MEM (MB) higher, or shorten the soak")


# the schedule's entry kinds, in the order a sample's entries go out
TAG_GYRO, TAG_ACCEL, TAG_GYRO_OUT_OF_RANGE, TAG_DUP, TAG_UNKNOWN, TAG_DLC, TAG_CMD = range(7)
_SENSOR_TAGS = (TAG_GYRO, TAG_ACCEL, TAG_GYRO_OUT_OF_RANGE, TAG_DUP)


def _soak_schedule(plant: Plant, plan: dict, gyro: np.ndarray, accel: np.ndarray,
                   rate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The soak's frames as canplay's schedule (vectorised): per sample at its tick, in order,
    its sensor frames with the planned fault (dropped gyro or accel frame, duplicated gyro frame,
    the two swapped, beta_x out of range; none in a silence), a garbage frame, a command.
    gyro, accel: the samples' payloads as little-endian words. Returns the entries and, per
    entry, its sample and tag (TAG_*). Sensor frames are `fresh` (dropped when stale)."""
    n = gyro.size
    gid, aid = plant.msg["SENSOR_GYRO"].frame_id, plant.msg["SENSOR_ACCEL"].frame_id
    kind, live = plan["kind"], ~plan["silent"]
    g5 = (gyro & ~np.uint64((1 << 20) - 1)) | np.uint64(OUT_OF_RANGE_RAW)
    ids, tags = np.zeros((n, 5), np.int64), np.full((n, 5), -1, np.int64)
    words = np.zeros((n, 5), np.uint64)
    dlc = np.full((n, 5), 8, np.int64)
    # slot 0 and 1: the two sensor frames (one when dropped; swapped when reordered)
    first_accel = (kind == 1) | (kind == 4)
    tags[:, 0] = np.where(first_accel, TAG_ACCEL, np.where(kind == 5, TAG_GYRO_OUT_OF_RANGE,
                                                           TAG_GYRO))
    tags[:, 1] = np.where((kind == 1) | (kind == 2), -1,
                          np.where(kind == 4, TAG_GYRO, TAG_ACCEL))
    tags[:, 2] = np.where(kind == 3, TAG_DUP, -1)
    for c in range(3):
        t = tags[:, c]
        ids[:, c] = np.where((t == TAG_ACCEL), aid, gid)
        words[:, c] = np.where(t == TAG_ACCEL, accel,
                               np.where(t == TAG_GYRO_OUT_OF_RANGE, g5, gyro))
        tags[~live, c] = -1
    # slot 3: garbage, an unknown ID with 0-8 random bytes or a sensor ID with 0-7
    r = plan["rand"].astype(np.uint64)
    garbage = plan["garbage"]
    tags[:, 3] = np.where(garbage == 1, TAG_UNKNOWN, np.where(garbage == 2, TAG_DLC, -1))
    dlc[:, 3] = np.where(garbage == 1, r[:, 8] % 9, r[:, 8] % 8).astype(np.int64)
    ids[:, 3] = np.where(garbage == 1, plan["ids"], gid + (np.arange(n) & 1))
    shift = np.arange(8, dtype=np.uint64) * np.uint64(8)
    used = np.arange(8)[None, :] < dlc[:, 3:4]
    words[:, 3] = np.bitwise_or.reduce(np.where(used, r[:, :8] << shift, np.uint64(0)), axis=1)
    # slot 4: an ill-timed or invalid command
    cmds = {1: ("CMD", {"command": protocol.cmd("INIT_APPLY"), "mode": 0}),
            2: ("CMD", {"command": protocol.cmd("RESET"), "mode": 0}),
            3: ("INIT_ALT_AZ", {"init_alt": 100.0, "init_azimuth": 0.5}),
            4: ("CMD", {"command": 99, "mode": 0})}
    for c, (name, sig) in cmds.items():
        at = plan["command"] == c
        msg = plant.msg[name]
        tags[at, 4], ids[at, 4] = TAG_CMD, msg.frame_id
        words[at, 4] = int.from_bytes(msg.encode(sig), "little")
    keep = tags.ravel() >= 0
    sample = np.repeat(np.arange(n), 5)[keep]
    sch = np.zeros(int(keep.sum()), dtype=_ENTRY)
    sch["t_us"] = tick_us(sample, rate)
    sch["id"] = ids.ravel()[keep]
    sch["dlc"] = dlc.ravel()[keep]
    tag = tags.ravel()[keep]
    sch["fresh"] = np.isin(tag, _SENSOR_TAGS)
    sch["data"] = words.ravel()[keep].astype("<u8").view(np.uint8).reshape(-1, 8)
    return sch, sample, tag


def _play(plant: Plant, plan: dict, gyro: np.ndarray, accel: np.ndarray, rate: float,
          col: _Collector, work: Path, candump: Path | None) -> dict:
    """The soak's sample stream through canplay: Python's socket is closed meanwhile (the C
    player records the bus), then the results are read back in the shapes run() returns."""
    n = gyro.size
    gid, aid = plant.msg["SENSOR_GYRO"].frame_id, plant.msg["SENSOR_ACCEL"].frame_id
    sch, sample, tag = _soak_schedule(plant, plan, gyro, accel, rate)
    work.mkdir(parents=True, exist_ok=True)
    files = [work / f"canplay.{x}" for x in ("sch", "sent", "log")]
    sch.tofile(files[0])
    plant.bus.shutdown()
    stale_us = round((NODE_RT_DELAY - 2) * 1e6 / rate)
    subprocess.run([str(PLAYER), plant.channel, *map(str, files), str(stale_us),
                    *([str(candump)] if candump else [])], check=True)
    sent = np.fromfile(files[1], dtype="<i8")  # per entry: ns after its tick, -1 if dropped
    recs = np.fromfile(files[2], dtype=_REC)
    t0_real = recs[0]["t_ns"] / 1e9
    ok = sent >= 0
    sensor = np.isin(tag, _SENSOR_TAGS)
    skipped = np.zeros(n, dtype=bool)
    skipped[sample[sensor & ~ok]] = True  # found stale: not sent
    out_k, out_ns = sample[sensor & ok], sent[sensor & ok]
    late = np.zeros(n)
    first_k, first_at = np.unique(out_k, return_index=True)  # entries are in sample order
    late[first_k] = out_ns[first_at] / 1e9
    # an out-of-range sample counts when both its frames went out
    both = np.bincount(sample[ok & np.isin(tag, (TAG_GYRO_OUT_OF_RANGE, TAG_ACCEL))
                              & (plan["kind"][sample] == 5)], minlength=n) == 2
    rejected = np.flatnonzero(both).tolist()
    kinds = plan["kind"]
    injected = {"dup_count": int(np.count_nonzero(ok & (tag == TAG_DUP))),
                "dlc_count": int(np.count_nonzero(ok & (tag == TAG_DLC))),
                "unknown_count": int(np.count_nonzero(ok & (tag == TAG_UNKNOWN))),
                "refused_count": int(np.count_nonzero(ok & (tag == TAG_CMD))),
                "rejected_count": len(rejected), "rejected_samples": rejected,
                "dropped_frames": int(np.count_nonzero((kinds == 1) | (kinds == 2))),
                "reordered": int(np.count_nonzero(kinds == 4)),
                "silent_samples": int(plan["silent"].sum())}
    body = recs[1:]
    own = body["own"] != 0
    own_sensor = own & np.isin(body["id"], [gid, aid]) & (body["dlc"] == 8)
    own_ts = body["t_ns"][own_sensor] / 1e9
    node = body[~own & (body["dlc"] == 8)]  # the node's frames, for the collector
    col.feed_arrays(node["id"], node["data"], node["t_ns"] / 1e9)
    fk = out_k[: own_ts.size]
    # back on the bus for STOP with the kernel passing only the ack and the health frames: the
    # node, its stream gone, floods the bus with propagated solutions and missing-sample events
    # faster than Python reads here, and a full socket would drop the ack
    keep = [plant.msg[m].frame_id for m in ("CMD_ACK", "HEALTH_A", "HEALTH_B", "HEALTH_C")]
    plant.bus = can.Bus(interface="socketcan", channel=plant.channel, receive_own_messages=True,
                        can_filters=[{"can_id": i, "can_mask": 0x7FF} for i in keep])
    return {"late": late, "skipped": skipped, "injected": injected, "t0_real": t0_real,
            "sent_t": t0_real + np.arange(n) / rate + late, "frame_k": fk,
            "frame_late": own_ts[: fk.size] - (t0_real + fk / rate),
            "logged_vs_sent": (int(own_ts.size), int(out_k.size))}


def kernel_backlog_drops() -> int:
    """Frames the kernel dropped from its per-CPU receive backlogs so far (the second column of
    /proc/net/softnet_stat, summed): frames lost between a send and the sockets. 0 if unreadable."""
    try:
        lines = Path("/proc/net/softnet_stat").read_text().split("\n")
    except OSError:
        return 0
    return sum(int(x.split()[1], 16) for x in lines if x.strip())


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
    drops0 = kernel_backlog_drops()
    try:
        time.sleep(0.3)
        if node.poll() is not None:
            raise RuntimeError(f"sins_node exited: {node.stderr.read()}")
        align_s = float(init.get("align_s", 0.0))  # self-alignment first (docs/alignment.md)
        if align_s > 0.0:
            plant.send("ALIGN_OPT", align_seconds=align_s, align_heading=0.0,
                       align_heading_given=0)
        init_frames(plant, init)
        cal_crc = (send_calibration(plant, calibration_terms(Path(init["params"])))
                   if init.get("params") else None)
        assert plant.command("INIT_APPLY") == protocol.ack_result("OK"), "INIT_APPLY refused"
        if align_s > 0.0:
            assert plant.command("ALIGN") == protocol.ack_result("OK"), "ALIGN refused"
        else:
            assert plant.command("START") == protocol.ack_result("OK"), "START refused"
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
        plan = soak_plan(n, rate) if init.get("soak") else None
        def frames(fid: int, words: np.ndarray) -> list[can.Message]:
            return [can.Message(arbitration_id=fid, data=int(w).to_bytes(8, "little"),
                                is_extended_id=False) for w in words]

        # the frames Python sends itself (the soak's go to canplay as words)
        mg = frames(gid, gyro) if plan is None else []
        ma = frames(aid, accel) if plan is None else []
        bus = plant.bus
        inject = init.get("inject", False)
        injected = {"dup_count": 0, "dlc_count": 0, "unknown_count": 0, "refused_count": 0,
                    "rejected_count": 0, "dropped_frames": 0, "reordered": 0, "silent_samples": 0,
                    "rejected_samples": []}
        played = None
        if plan is not None:  # the soak: paced by canplay (Python cannot hold 1 kHz in the VM)
            dump = next((Path(x) for x in log_paths or [] if str(x).endswith(".log")), None)
            played = _play(plant, plan, gyro, accel, rate, col,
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
                    for code in (protocol.cmd("INIT_APPLY"), protocol.cmd("RESET")):
                        plant.send("CMD", command=code, mode=0)
                        injected["refused_count"] += 1
                if k >= 1 and (k - 1) % decimate == 0:
                    while True:
                        msg = plant.recv(2.0)
                        if msg is None:
                            raise TimeoutError(f"lockstep: no solution for sample {k - 1}")
                        if col.feed(msg) == (k - 1) % (1 << 32):  # the index modulo 2^32
                            break
            if inject:
                _lockstep_tail(plant, col, gyro, accel, injected)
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
                bus.send(mg[k])
                sent_t[k] = time.time()
                frame_k.append(k)
                if time.perf_counter() - target > stale_s:  # stalled between the frames
                    skipped[k] = True
                else:
                    bus.send(ma[k])
                    frame_k.append(k)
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
        before_stop = len(plant.log)
        try:  # an overloaded node may take long to reach the command in its queue
            stop_result = plant.command("STOP", timeout=15.0)
        except TimeoutError:
            stop_result = None
        for msg in plant.log[before_stop:]:  # the backlog read while waiting for the ack:
            col.feed(msg)  # solution sets on the bus, not lost (a loaded VM: 74 of 200 sets)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            msg = plant.recv(0.1)
            if msg is not None:
                col.feed(msg)
                if msg.arbitration_id == plant.msg["HEALTH_C"].frame_id:  # the set's last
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
    tab = col.table
    idx = tab["sample_index"].astype(int) if tab else np.zeros(0, dtype=int)
    # When each sensor frame really crossed the bus (the kernel's timestamp of the plant's own
    # copy) against its sample's tick: a stall after the freshness check shows here.
    if played is not None:
        fk, frame_late = played["frame_k"], played["frame_late"]
        logged_vs_sent = played["logged_vs_sent"]
    else:
        own = [m.timestamp for m in plant.log
               if m.arbitration_id in (gid, aid) and m.dlc == 8] if mode == "realtime" else []
        fk = np.array(frame_k[: len(own)], dtype=int)
        frame_late = ((np.array(own[: fk.size]) - (t0_wall + fk / rate)) if fk.size
                      else np.zeros(0))
        logged_vs_sent = (len(own), len(frame_k))
    out = {
        "k": idx,
        "t": idx / rate,
        "status": tab.get("sins_status", np.zeros(0, dtype=int)),
        "node_flags": tab.get("node_flags", np.zeros(0, dtype=int)),
        "nav_mode": tab.get("nav_mode", np.zeros(0, dtype=int)),
        "missing_count": tab.get("missing_count", np.zeros(0, dtype=int)),
        "events": col.events.astype(np.int64).reshape(-1, 3),
        "send_late_s": late + cost,  # when the sample's last frame had left, against schedule
        "skipped": skipped,
        "frame_k": fk,
        "frame_bus_late_s": frame_late,
        "frames_logged_vs_sent": np.array(logged_vs_sent),
    }
    for sig in SOLUTION_SIGNALS:
        out[sig] = tab[sig].astype(float) if tab else np.zeros(0)
    # latency: the solution for k leaves once sample k+1 is in
    nxt = np.minimum(idx + 1, n - 1)
    seen = (idx + 1 < n) & (sent_t[nxt] > 0) & ~skipped[nxt]
    out["latency_s"] = col.first_times[seen] - sent_t[nxt][seen]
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
                "kernel_backlog_drops": kernel_backlog_drops() - drops0,
                "injected": injected,
                "stop_result": stop_result,
                "health": col.health,
                "saturation": saturation_check(plant.db.messages, tab),
                "break_events": int(np.count_nonzero(col.events[:, 0] == NODE_EVENT_BREAK))
                if col.events.size else 0,
                "acks": plant.acks + col.acks,
                "cal_crc": cal_crc,
                "align": col.align,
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
