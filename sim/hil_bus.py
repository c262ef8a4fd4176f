"""HIL bus side: streams an angle log's sensor frames over SocketCAN to the navigation node
(build/host/sins_node): in lockstep through python-can, in real time as a schedule played by
tools/hil/canplay.c (the faults of sim/hil_faults.py's plans in it); receives the solution
frames, records the whole bus as a `candump -L` log and measures latency and loss. Imports only
numpy, python-can and cantools, so that it starts quickly inside the CAN VM; the host side
(sim/hil.py) simulates, evaluates and reports.

    python -m sim.hil_bus ANGLES.csv INIT.json OUT.npz [--log BUS.log] [--channel vcan0]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import socket
import struct
import subprocess
import sys
import time
import traceback
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import can
import cantools
import numpy as np

from . import protocol
from .hil_faults import (  # noqa: F401 (the rig's fault plans and schedule, re-exported)
    CANPLAY_WAIT,
    CLEAN,
    ENTRY,
    KIND,
    LOCKSTEP,
    LOCKSTEP_FAULTS,
    OUT_OF_RANGE_RAD,
    OUT_OF_RANGE_RAW,
    REC,
    SENSOR,
    SENSOR_TAGS,
    SILENCE,
    SOAK_FAULTS,
    TAG_ACCEL,
    TAG_CMD,
    TAG_DLC,
    TAG_DUP,
    TAG_GYRO,
    TAG_GYRO_OUT_OF_RANGE,
    TAG_UNKNOWN,
    Fault,
    FaultPlan,
    schedule,
    soak_plan,
    tick_us,
)
from .paths import repo_root
from .protocol import decode_signals

_ENTRY, _REC, _soak_schedule = ENTRY, REC, schedule  # their names before sim/hil_faults.py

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
        self.channel = channel
        self.bus = self.open()
        self.msg = {m.name: m for m in self.db.messages}
        self.by_id = {m.frame_id: m for m in self.db.messages}
        self.sent = 0
        self.acks: list[tuple[int, int]] = []
        self.log: list[can.Message] = []

    def open(self, only: list[int] | None = None) -> can.BusABC:
        """The plant's socket (only: the frame IDs the kernel passes, None for all). One socket,
        one thread: it also receives its own frames, so the whole bus is recorded here (a second
        reader thread would fight the sender for the GIL: 4 ms per frame in TCG)."""
        filters = None if only is None else [{"can_id": i, "can_mask": 0x7FF} for i in only]
        bus = can.Bus(interface="socketcan", channel=self.channel, receive_own_messages=True,
                      can_filters=filters)
        try:  # a deep receive queue: while the plant stalls the node keeps sending (root: FORCE)
            bus.socket.setsockopt(socket.SOL_SOCKET, 33, 8 << 20)  # SO_RCVBUFFORCE
        except (AttributeError, OSError):
            bus.socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        return bus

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
        self.incomplete_k = np.zeros(0, dtype=np.int64)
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
        status_k = ndata[closes][:, :4].copy().view("<u4").ravel().astype(np.int64)
        self.incomplete_k = status_k[~whole]  # the sample index each incomplete set names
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


# beta_x within the core's range (1.5 rad) whose rate, about C/H x 1.0 = 11.8 rad/s, passes
# NAV_RATE's 10.49 rad/s but not the core's plausibility limit (26.6 rad/s with the datasheet's
# parameters); reached over SATURATION_RAMP samples, so that the angular acceleration stays
# plausible too (a step to it in one sample, about 1.2e4 rad/s^2, was rejected as implausible
# and no set reached a limit: the check was vacuous)
SATURATING_RAD = 1.0
SATURATION_RAMP, SATURATION_HOLD = 100, 20
NODE_FLAG_SATURATED = protocol.NODE_FLAG_SATURATED  # the DBC's value tables
NODE_EVENT_BREAK = protocol.NODE_EVENT_BREAK


def _with_seq(word: int, k: int, beta_x_rad: float | None = None) -> bytes:
    """A sensor payload (little-endian word) renamed to sample k (its 4-bit sequence number),
    its first angle replaced when beta_x_rad is given."""
    w = (word & ~(15 << 60)) | ((k & 15) << 60)
    if beta_x_rad is not None:
        raw = round(beta_x_rad / protocol.scale("SENSOR_GYRO", "beta_x"))
        w = (w & ~((1 << 20) - 1)) | (raw & ((1 << 20) - 1))
    return w.to_bytes(8, "little")


def _await_solution(plant: Plant, col: _Collector, k: int, timeout_s: float = 2.0) -> bool:
    """Reads the bus until the node's set for sample k closes (or timeout_s passes)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        msg = plant.recv(0.1)
        if msg is not None and col.feed(msg) == k:
            return True
    return False


def saturating_ramp(beta_x0_rad: float) -> np.ndarray:
    """The tail's beta_x: from beta_x0_rad to SATURATING_RAD in SATURATION_RAMP samples (a
    raised cosine), then SATURATION_HOLD samples there."""
    u = np.arange(1, SATURATION_RAMP + 1) / SATURATION_RAMP
    ramp = beta_x0_rad + (SATURATING_RAD - beta_x0_rad) * 0.5 * (1.0 - np.cos(np.pi * u))
    return np.r_[ramp, np.full(SATURATION_HOLD, SATURATING_RAD)]


def _lockstep_tail(plant: Plant, col: _Collector, gyro: np.ndarray, accel: np.ndarray,
                   injected: dict) -> None:
    """Faults a real bus can carry, after a lockstep run's last sample (the rig waits for each
    solution, so they cannot sit inside it): beta_x ramped to SATURATING_RAD and held there
    (saturating_ramp), a rate the core finds plausible beyond NAV_RATE's range: those sets must
    carry NODE_FLAG_SATURATED, and no other; then a complete sample 3 further on (whole
    samples lost: the node reports a stream break and goes to STANDBY; its first frame is out
    of order)."""
    n = gyro.size
    gid, aid = plant.msg["SENSOR_GYRO"].frame_id, plant.msg["SENSOR_ACCEL"].frame_id
    raw0 = int(gyro[-1]) & ((1 << 20) - 1)
    beta0 = (raw0 - (1 << 20) * (raw0 >> 19)) * protocol.scale("SENSOR_GYRO", "beta_x")
    tail = saturating_ramp(beta0)
    for i, b in enumerate(tail.tolist()):
        plant.send_raw(gid, _with_seq(int(gyro[-1]), n + i, b))
        plant.send_raw(aid, _with_seq(int(accel[-1]), n + i))
        _await_solution(plant, col, n + i - 1)
    injected["saturating_samples"] = int(tail.size)
    k_break = n + tail.size + 3
    plant.send_raw(gid, _with_seq(int(gyro[-1]), k_break))
    plant.send_raw(aid, _with_seq(int(accel[-1]), k_break))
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


def kernel_backlog_drops() -> int:
    """Frames the kernel dropped from its per-CPU receive backlogs so far (the second column of
    /proc/net/softnet_stat, summed): frames lost between a send and the sockets. 0 if unreadable."""
    try:
        lines = Path("/proc/net/softnet_stat").read_text().split("\n")
    except OSError:
        return 0
    return sum(int(x.split()[1], 16) for x in lines if x.strip())


@dataclass
class _Stream:
    """What the plant did with the sample stream, per sample: when its last frame left against
    its tick (late, s), whether it was dropped as stale (skipped), when its last frame was on
    the bus (sent_t, the kernel's CLOCK_REALTIME stamp in s, 0 if not sent); the injected
    faults; each 8-byte sensor frame's sample and its kernel timestamp against that sample's
    tick (frame_k, frame_late); frames on the bus."""

    late: np.ndarray
    skipped: np.ndarray
    sent_t: np.ndarray
    injected: dict
    frame_k: np.ndarray
    frame_late: np.ndarray
    logged_vs_sent: tuple[int, int]
    frames_sent: int


@dataclass
class _Rig:
    """One run's node process, plant, payloads and collector, from setup to teardown."""

    init: dict
    node: subprocess.Popen
    plant: Plant
    gyro: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint64))
    accel: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint64))
    col: _Collector | None = None
    drops0: int = 0
    cal_crc: int | None = None
    played: Path | None = None  # canplay's candump of the real-time stream
    played_at: int = 0  # where it goes in the plant's log (the frames before it: setup)
    played_recs: np.ndarray | None = None  # the same frames as records (.asc, .blf)

    @property
    def rate(self) -> float:
        return float(self.init["rate"])

    @property
    def ids(self) -> tuple[int, int]:
        return self.plant.msg["SENSOR_GYRO"].frame_id, self.plant.msg["SENSOR_ACCEL"].frame_id


# Real-time placement of the node and the player (SINS_HIL_RT), where it can be had (root, as
# inside the CAN VM): "same" runs both SCHED_FIFO with their memory locked on one CPU (the
# highest), the node above the player, so that a sample's last frame wakes the node and it
# preempts the player at once and steps: the vCPU is already running (the player spins up to
# each frame), where a node on a vCPU of its own waits for the host to wake that vCPU's thread
# (1 kHz in the TCG VM, p99 latency in two interleaved sessions, docs/hil.md: same 0.47-1.86
# ms, off 0.98-4.8 ms, fifo 0.71-8.7 ms, pin 2.1-48 ms). One CPU does not hold both above
# RT_SAME_MAX_HZ (4 kHz: 39874 of 40000 samples missing), so the default ("") is "same" up to
# it and "off" above. "fifo" puts them on two CPUs (the node on the highest, the player on the
# lowest; at 4 kHz the kernel throttled the SCHED_FIFO node, 729 unexplained missing samples),
# "pin" only the two CPUs, "off" neither. On one CPU "fifo" and "pin" fall back to "same" and "off".
RT_MODES = ("off", "pin", "fifo", "same")
RT_NODE_PRIO, RT_PLAYER_PRIO = 50, 40
RT_SAME_MAX_HZ = 1000.0


def rt_placement(rate_hz: float = 0.0) -> tuple[str, int, int]:
    """The mode (RT_MODES) and the node's and the player's CPU (-1: not pinned) for a run at
    rate_hz (0: lockstep)."""
    mode = os.environ.get("SINS_HIL_RT", "")
    if mode not in ("", *RT_MODES):
        raise ValueError(f"SINS_HIL_RT={mode!r}: needs one of {', '.join(RT_MODES)}")
    mode = mode or ("same" if rate_hz <= RT_SAME_MAX_HZ else "off")
    cpus = sorted(os.sched_getaffinity(0))
    if os.geteuid() != 0 or mode == "off":
        return "off", -1, -1
    if len(cpus) < 2:
        return ("off" if mode == "pin" else "same"), -1, -1
    return mode, cpus[-1], cpus[-1] if mode == "same" else cpus[0]


def rt_node_args(rate_hz: float = 0.0) -> list[str]:
    """sins_node's --cpu and --rt-prio for rt_placement(rate_hz)."""
    mode, cpu, _ = rt_placement(rate_hz)
    return ([] if cpu < 0 else ["--cpu", str(cpu)]) + (
        ["--rt-prio", str(RT_NODE_PRIO)] if mode in ("fifo", "same") else [])


def rt_player_env(rate_hz: float = 0.0) -> dict[str, str]:
    """canplay's environment for rt_placement(rate_hz) (SINS_CANPLAY_CPU, SINS_CANPLAY_RT_PRIO)."""
    mode, _, cpu = rt_placement(rate_hz)
    env = {k: v for k, v in os.environ.items()
           if k not in ("SINS_CANPLAY_CPU", "SINS_CANPLAY_RT_PRIO")}
    if cpu >= 0:
        env["SINS_CANPLAY_CPU"] = str(cpu)
    if mode in ("fifo", "same"):
        env["SINS_CANPLAY_RT_PRIO"] = str(RT_PLAYER_PRIO)
    return env


def _rt_rate(init: dict) -> float:
    """A run's rate for rt_placement (0 in lockstep)."""
    return float(init["rate"]) if init.get("mode") == "realtime" else 0.0


def _setup(init: dict, channel: str) -> _Rig:
    """Starts the node and opens the plant's socket (_start then configures the node)."""
    bitrate = [] if init.get("bitrate") is None else ["--bitrate", str(int(init["bitrate"]))]
    node = subprocess.Popen([str(NODE[init.get("build", "double")]), "--if", channel, *bitrate,
                             *rt_node_args(_rt_rate(init))], stderr=subprocess.PIPE, text=True)
    try:
        rig = _Rig(init, node, Plant(channel), drops0=kernel_backlog_drops())
    except BaseException:
        node.kill()
        node.wait(5)
        raise
    return rig


def _start(rig: _Rig, beta: np.ndarray, phi: np.ndarray) -> None:
    """The alignment options, the INIT_* frames and the calibration, then INIT_APPLY and START
    (or ALIGN); the samples' payloads and the collector."""
    plant, init = rig.plant, rig.init
    time.sleep(0.3)
    if rig.node.poll() is not None:
        raise RuntimeError(f"sins_node exited: {rig.node.stderr.read()}")  # type: ignore[union-attr]
    align_s = float(init.get("align_s", 0.0))  # self-alignment first (docs/alignment.md)
    if align_s > 0.0:
        plant.send("ALIGN_OPT", align_seconds=align_s, align_heading=0.0, align_heading_given=0)
    init_frames(plant, init)
    rig.cal_crc = (send_calibration(plant, calibration_terms(Path(init["params"])))
                   if init.get("params") else None)
    assert plant.command("INIT_APPLY") == protocol.ack_result("OK"), "INIT_APPLY refused"
    if align_s > 0.0:
        assert plant.command("ALIGN") == protocol.ack_result("OK"), "ALIGN refused"
    else:
        assert plant.command("START") == protocol.ack_result("OK"), "START refused"
    rig.gyro, rig.accel = _sensor_payloads(plant, beta, phi)
    rig.col = _Collector(plant)


def _lockstep_schedule(rig: _Rig, plan: FaultPlan) -> tuple[np.ndarray, np.ndarray, dict]:
    """The lockstep stream as canplay's schedule: per sample k its gyro and accel frames, then
    the plan's faults at k (hil_faults.LOCKSTEP_FAULTS, in plan order); t_us holds k, and the
    last entry of sample k waits for the solution of k - 1 (decimation permitting). Returns the
    entries, each entry's sample and the injected counts."""
    plant, n, decimate = rig.plant, rig.gyro.size, int(rig.init["decimate"])
    gid, aid = rig.ids
    k_all = np.arange(n)
    ks, order, ids, dlc, words = [k_all, k_all], [0, 1], [gid, aid], [8, 8], [rig.gyro, rig.accel]
    injected = {key: 0 for key in ("dup_count", "dlc_count", "unknown_count", "refused_count",
                                   "rejected_count", "dropped_frames", "reordered",
                                   "silent_samples")}
    injected["rejected_samples"] = []
    for i, f in enumerate(plan.of(LOCKSTEP)):
        at = (k_all[k_all % f.every == f.offset] if f.every
              else np.array([int(n * f.at_fraction)]) if f.at_fraction >= 0 else k_all[:0])
        at = at[at < n]
        if f.name == "dup_gyro":  # the gyro frame again: a duplicate
            fid, length, w = gid, 8, rig.gyro[at]
        elif f.name == "short_dlc":  # a sensor ID with a short payload
            fid, length, w = gid, 5, np.zeros(at.size, np.uint64)
        elif f.name == "unknown_id":  # an ID the node does not receive, data from k
            fid, length = 0x300 + at % 0xFF, 8
            b = (at[:, None] * 37 + np.arange(8)) & 255
            w = (b.astype(np.uint64) << (np.arange(8, dtype=np.uint64) * np.uint64(8))).sum(
                axis=1, dtype=np.uint64)
        elif f.name.startswith("cmd_"):  # re-initialising while navigating: refused
            code = protocol.cmd(f.name.removeprefix("cmd_").upper())
            fid, length = plant.msg["CMD"].frame_id, 8
            w = np.full(at.size, int.from_bytes(plant.msg["CMD"].encode(
                {"command": code, "mode": 0}), "little"), np.uint64)
        else:
            raise ValueError(f"lockstep fault {f.name!r}: not a fault the rig can send")
        ks.append(at)
        order.append(2 + i)
        ids.append(fid)
        dlc.append(length)
        words.append(w)
        injected[f.produces] += int(at.size)
    sample = np.concatenate(ks)
    slot = np.concatenate([np.full(a.size, o) for a, o in zip(ks, order, strict=True)])
    sort = np.lexsort((slot, sample))
    sch = np.zeros(sample.size, dtype=ENTRY)
    sch["t_us"] = sample[sort].astype(np.uint64)
    sch["id"] = np.concatenate([np.broadcast_to(i, a.shape) for i, a in zip(ids, ks,
                                                                           strict=True)])[sort]
    sch["dlc"] = np.concatenate([np.full(a.size, d) for d, a in zip(dlc, ks, strict=True)])[sort]
    sch["data"] = (np.concatenate(words).astype("<u8")[sort].view(np.uint8).reshape(-1, 8))
    sample = sample[sort]
    # the last entry of each sample k >= 1 with (k - 1) % decimate == 0 waits for solution k - 1
    wait_k = np.arange(1, n)[(np.arange(1, n) - 1) % decimate == 0]
    last = np.searchsorted(sample, wait_k, side="right") - 1
    sch["fresh"][last] = CANPLAY_WAIT
    return sch, sample, injected


def _lockstep(rig: _Rig, plan: FaultPlan, log_paths: list[Path]) -> _Stream:
    """Each sample's two frames, the plan's faults beside them, then the wait for the solution
    it completes (decimation permitting), played by canplay --lockstep (as fast as the node
    answers; Python took 14 ms a sample in the VM); the tail's faults after the last sample."""
    plant, col, n = rig.plant, rig.col, rig.gyro.size
    assert col is not None
    sch, sample, injected = _lockstep_schedule(rig, plan)
    sent, recs = _play(rig, sch, 0, log_paths, lockstep=True)
    first_two = np.r_[True, sample[1:] != sample[:-1]]  # gyro, then accel: the sample's own
    own = first_two | np.r_[False, first_two[:-1]]
    body = recs[1:]
    # when each entry was on the bus: the kernel's stamp of the player's own copy (the entries
    # sent are a prefix, echoed in order), else when its write returned
    echoed = body["t_ns"][body["own"] != 0]
    on_bus = sent.astype(np.float64) / 1e9
    if echoed.size == np.count_nonzero(sent >= 0):
        on_bus[sent >= 0] = echoed / 1e9
    sent_t = np.zeros(n)
    np.maximum.at(sent_t, sample[own & (sent >= 0)], on_bus[own & (sent >= 0)])
    node = body[(body["own"] == 0) & (body["dlc"] == 8)]
    col.feed_arrays(node["id"], node["data"], node["t_ns"] / 1e9)
    plant.bus = plant.open()  # the tail and STOP: the node waits for samples, no flood
    if plan.tail:
        _lockstep_tail(plant, col, rig.gyro, rig.accel, injected)
    z = np.zeros(0, dtype=int)
    return _Stream(np.zeros(n), np.zeros(n, bool), sent_t, injected, z, np.zeros(0), (0, 0),
                   int(np.count_nonzero(sent >= 0)))


def _play(rig: _Rig, sch: np.ndarray, stale_us: int, log_paths: list[Path],
          lockstep: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Plays a schedule with canplay: Python's socket is closed meanwhile (the C player records
    the bus; its candump text goes into the .log at teardown). Returns per entry its lateness
    in ns (-1: dropped as stale; lockstep: its CLOCK_REALTIME send time) and the bus records."""
    plant = rig.plant
    dump = next((Path(x) for x in log_paths if str(x).endswith(".log")), None)
    work = dump.parent if dump else ROOT / "build" / "hil"
    work.mkdir(parents=True, exist_ok=True)
    stem = dump.stem if dump else "canplay"
    files = [work / f".{stem}.canplay.{x}" for x in ("sch", "sent", "log", "candump")]
    sch.tofile(files[0])
    plant.bus.shutdown()
    rig.played_at = len(plant.log)
    mode = ["--lockstep", str(plant.msg["NAV_STATUS"].frame_id)] if lockstep else []
    res = subprocess.run([str(PLAYER), *mode, plant.channel, *map(str, files[:3]),
                          str(stale_us), *([str(files[3])] if dump else [])], check=False,
                         env=rt_player_env(_rt_rate(rig.init)))
    rig.played = files[3] if dump else None
    if res.returncode != 0 and not files[2].exists():
        raise RuntimeError(f"canplay failed (exit {res.returncode})")
    sent = np.fromfile(files[1], dtype="<i8")
    recs = np.fromfile(files[2], dtype=REC)
    for f in files[:3]:
        f.unlink(missing_ok=True)
    if any(not str(x).endswith(".log") for x in log_paths):
        rig.played_recs = recs[1:]
    if res.returncode != 0:  # its message says why (lockstep: no solution for a sample)
        raise TimeoutError(f"canplay exit {res.returncode}")
    return sent, recs


def _realtime(rig: _Rig, plan: FaultPlan, log_paths: list[Path]) -> _Stream:
    """The sample stream in real time, paced by canplay (tools/hil/canplay.c: Python cannot hold
    1 kHz in the VM): Python builds the schedule from the plan (CLEAN: the sensor frames alone)
    and closes its socket meanwhile (the C player records the bus), then reads the results."""
    plant, col, rate, n = rig.plant, rig.col, rig.rate, rig.gyro.size
    assert col is not None
    gid, aid = rig.ids
    drawn = plan.draw(n, rate)
    sch, sample, tag = schedule(plant, drawn, rig.gyro, rig.accel, rate)
    sent, recs = _play(rig, sch, round((NODE_RT_DELAY - 2) * 1e6 / rate), log_paths)
    t0_real = recs[0]["t_ns"] / 1e9
    ok = sent >= 0
    sensor = np.isin(tag, SENSOR_TAGS)
    skipped = np.zeros(n, dtype=bool)
    skipped[sample[sensor & ~ok]] = True  # found stale: not sent
    out_k, out_ns = sample[sensor & ok], sent[sensor & ok]
    late = np.zeros(n)
    np.maximum.at(late, out_k, out_ns / 1e9)  # when the sample's last frame had left
    # an out-of-range sample counts when both its frames went out
    both = np.bincount(sample[ok & np.isin(tag, (TAG_GYRO_OUT_OF_RANGE, TAG_ACCEL))
                              & (drawn["kind"][sample] == KIND["out_of_range"])],
                       minlength=n) == 2
    rejected = np.flatnonzero(both).tolist()
    kinds = drawn["kind"]
    injected = {"dup_count": int(np.count_nonzero(ok & (tag == TAG_DUP))),
                "dup_samples": sorted(sample[ok & (tag == TAG_DUP)].tolist()),
                "dlc_count": int(np.count_nonzero(ok & (tag == TAG_DLC))),
                "unknown_count": int(np.count_nonzero(ok & (tag == TAG_UNKNOWN))),
                "refused_count": int(np.count_nonzero(ok & (tag == TAG_CMD))),
                "rejected_count": len(rejected), "rejected_samples": rejected,
                "dropped_frames": int(np.count_nonzero((kinds == KIND["drop_gyro"])
                                                       | (kinds == KIND["drop_accel"]))),
                "reordered": int(np.count_nonzero(kinds == KIND["reorder"])),
                "silent_samples": int(drawn["silent"].sum())}
    if plan.of(SENSOR) or plan.of(SILENCE):  # the samples the plan took away
        injected["missing_samples"] = sorted(np.flatnonzero(
            drawn["silent"] | (kinds == KIND["drop_gyro"]) | (kinds == KIND["drop_accel"])
        ).tolist())
        injected["silences"] = _runs(drawn["silent"])
    body = recs[1:]
    own = body["own"] != 0
    own_sensor = own & np.isin(body["id"], [gid, aid]) & (body["dlc"] == 8)
    own_ts = body["t_ns"][own_sensor] / 1e9
    node = body[~own & (body["dlc"] == 8)]  # the node's frames, for the collector
    col.feed_arrays(node["id"], node["data"], node["t_ns"] / 1e9)
    fk = out_k[: own_ts.size]
    # the latency's start: the kernel's stamp of the sample's last own frame (gyro or accel) on
    # the bus; write()'s return came after the node's solution when the node, woken by the
    # frame, ran first (a player on the node's CPU: latency p50 -0.17 ms)
    need = np.isin(tag[sensor & ok][: own_ts.size], (TAG_GYRO, TAG_ACCEL, TAG_GYRO_OUT_OF_RANGE))
    on_bus = np.zeros(n)
    np.maximum.at(on_bus, fk[need], own_ts[: fk.size][need])
    # back on the bus for STOP with the kernel passing only the ack and the health frames: the
    # node, its stream gone, floods the bus with propagated solutions and missing-sample events
    # faster than Python reads here, and a full socket would drop the ack
    plant.bus = plant.open([plant.msg[m].frame_id
                            for m in ("CMD_ACK", "HEALTH_A", "HEALTH_B", "HEALTH_C")])
    sent_t = np.where(skipped, 0.0, np.where(on_bus > 0, on_bus,
                                              t0_real + np.arange(n) / rate + late))
    return _Stream(late, skipped, sent_t, injected, fk, own_ts[: fk.size] - (t0_real + fk / rate),
                   (int(own_ts.size), int(out_k.size)), int(np.count_nonzero(ok)))


def _soak(rig: _Rig, log_paths: list[Path]) -> _Stream:
    """The fault-injection soak: real time with SOAK_FAULTS."""
    return _realtime(rig, FaultPlan(**{**SOAK_FAULTS.__dict__,
                                       "seed": int(rig.init.get("seed", SOAK_FAULTS.seed))}),
                     log_paths)


def _stop(rig: _Rig) -> int | None:
    """STOP (its ack's result, None if none came), reading the backlog meanwhile."""
    plant, col = rig.plant, rig.col
    assert col is not None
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
    return stop_result


def _teardown(rig: _Rig, log_paths: list[Path]) -> None:
    """The bus logs (setup frames, canplay's stream, STOP), the socket, the node."""
    try:
        _write_logs(rig, log_paths)
    finally:
        rig.plant.close()
        rig.node.terminate()
        try:
            rig.node.wait(5)
        except subprocess.TimeoutExpired:  # an overloaded node: it must not outlive its run
            rig.node.kill()
            rig.node.wait(5)


def _write_logs(rig: _Rig, paths: list[Path]) -> None:
    """The plant's recorded frames through python-can's writers, with a real-time stream where
    canplay played it: its candump text spliced into the .log, its records into .asc and .blf."""
    plant = rig.plant
    if rig.played_at == 0 and rig.played is None and rig.played_recs is None:
        plant.write_logs(paths)
        return
    pre, post = plant.log[:rig.played_at], plant.log[rig.played_at:]
    recs = rig.played_recs
    stream = [] if recs is None else [
        can.Message(timestamp=float(r["t_ns"]) / 1e9, arbitration_id=int(r["id"]) & 0x7FF,
                    is_extended_id=False, dlc=int(r["dlc"]), data=bytes(r["data"][: r["dlc"]]),
                    is_rx=not r["own"])
        for r in recs if not int(r["id"]) & 0xC0000000]  # the rig sends standard frames only
    for path in paths:
        if str(path).endswith(".log"):
            parts = [path.with_suffix(".pre.log"), path.with_suffix(".post.log")]
            plant.log = pre
            plant.write_logs(parts[:1])
            plant.log = post
            plant.write_logs(parts[1:])
            with open(path, "wb") as out:
                for part in (parts[0], rig.played, parts[1]):
                    if part is not None and part.exists():
                        with open(part, "rb") as src:
                            shutil.copyfileobj(src, out)
            for part in parts:
                part.unlink(missing_ok=True)
        else:
            plant.log = [*pre, *stream, *post]
            plant.write_logs([path])
    plant.log = [*pre, *post]
    if rig.played is not None:
        rig.played.unlink(missing_ok=True)


def _results(rig: _Rig, s: _Stream, stop_result: int | None) -> dict:
    """The solutions, the per-sample send figures and the run's statistics (np.savez-able)."""
    col, plant, n = rig.col, rig.plant, rig.gyro.size
    assert col is not None
    col.decode()
    tab = col.table
    idx = tab["sample_index"].astype(int) if tab else np.zeros(0, dtype=int)
    out = {
        "k": idx,
        "t": idx / rig.rate,
        "status": tab.get("sins_status", np.zeros(0, dtype=int)),
        "node_flags": tab.get("node_flags", np.zeros(0, dtype=int)),
        "nav_mode": tab.get("nav_mode", np.zeros(0, dtype=int)),
        "missing_count": tab.get("missing_count", np.zeros(0, dtype=int)),
        "events": col.events.astype(np.int64).reshape(-1, 3),
        "send_late_s": s.late,  # when the sample's last frame had left, against schedule
        "skipped": s.skipped,
        "frame_k": s.frame_k,
        "frame_bus_late_s": s.frame_late,
        "frames_logged_vs_sent": np.array(s.logged_vs_sent),
    }
    for sig in SOLUTION_SIGNALS:
        out[sig] = tab[sig].astype(float) if tab else np.zeros(0)
    # latency: the solution for k leaves once sample k+1 is in; from the kernel's stamp of
    # sample k+1's last frame on the bus to that of the set's first frame
    nxt = np.minimum(idx + 1, n - 1)
    seen = (idx + 1 < n) & (s.sent_t[nxt] > 0) & ~s.skipped[nxt]
    out["latency_s"] = col.first_times[seen] - s.sent_t[nxt][seen]
    late_ms = [float(np.percentile(s.late, q) * 1e3) for q in (50, 99, 100)] if n else [0.0] * 3
    stats = {
        "samples": n,
        "frames_sent": s.frames_sent + plant.sent,
        "send_lateness_ms": late_ms,
        "solutions_expected": len(range(0, n - 1, int(rig.init["decimate"]))),
        "solutions": int(idx.size),
        # the sets of the samples sent; after the stream's end the node goes on propagating
        # until STOP, flooding the bus, and a set there may lose a frame (load() drops those
        # rows): counted apart
        "incomplete_sets": int(np.count_nonzero(col.incomplete_k < n - 1)),
        "incomplete_sets_after_end": int(np.count_nonzero(col.incomplete_k >= n - 1)),
        "kernel_backlog_drops": kernel_backlog_drops() - rig.drops0,
        "injected": s.injected,
        "stop_result": stop_result,
        "health": col.health,
        "saturation": saturation_check(plant.db.messages, tab),
        "break_events": int(np.count_nonzero(col.events[:, 0] == NODE_EVENT_BREAK))
        if col.events.size else 0,
        "acks": plant.acks + col.acks,
        "cal_crc": rig.cal_crc,
        "align": col.align,
    }
    out["stats"] = np.array(json.dumps(stats))
    return out


def run(
    beta: np.ndarray,
    phi: np.ndarray,
    init: dict,
    channel: str = "vcan0",
    log_paths: list[Path] | None = None,
) -> dict:
    """One run; init holds the INIT_* values plus mode, rate, model, decimate and build, and
    inject (lockstep: LOCKSTEP_FAULTS) or soak (real time: SOAK_FAULTS)."""
    logs = list(log_paths or [])
    rig = _setup(init, channel)
    try:
        _start(rig, beta, phi)
        if init.get("soak"):
            stream = _soak(rig, logs)
        elif init["mode"] == "lockstep":
            stream = _lockstep(rig, LOCKSTEP_FAULTS if init.get("inject") else FaultPlan(), logs)
        else:
            stream = _realtime(rig, CLEAN, logs)
        stop_result = _stop(rig)
    finally:
        _teardown(rig, logs)
    return _results(rig, stream, stop_result)


def read_angles(path: Path) -> tuple[np.ndarray, np.ndarray]:
    with open(path) as f:
        if f.readline().strip() != ANGLE_HEADER:
            raise ValueError(f"{path}: not an angle log")
        d = np.loadtxt(f, delimiter=",", ndmin=2)
    return d[:, 1:4], d[:, 4:7]


def run_files(angles: Path, init: Path, out: Path, logs: list[Path], channel: str) -> None:
    """One run from its files: the angle log, the init JSON, the result .npz, the bus logs."""
    beta, phi = read_angles(angles)
    t0 = time.monotonic()
    res = run(beta, phi, json.loads(init.read_text()), channel, logs)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez(out, **res)
    st = json.loads(str(res["stats"]))
    print(
        f"hil_bus: {out.name}: {st['solutions']}/{st['solutions_expected']} solutions, "
        f"send lateness p99 {st['send_lateness_ms'][1]:.2f} ms, {time.monotonic() - t0:.1f} s",
        flush=True,
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("angles", type=Path, nargs="?")
    ap.add_argument(
        "init",
        type=Path,
        nargs="?",
        help="JSON: lat lon alt azimuth pitch yaw roll vel rate "
        "model gravity rotation mode decimate build",
    )
    ap.add_argument("out", type=Path, nargs="?")
    ap.add_argument("--log", type=Path, nargs="*", default=[],
                    help="bus logs; the writer by extension: .log (candump -L), .asc, .blf")
    ap.add_argument("--channel", default="vcan0")
    ap.add_argument("--batch", type=Path,
                    help="JSON list of runs ({angles, init, out, log: [...]}), one after another "
                    "in this process (a Python start costs tens of seconds in the TCG VM)")
    ap.add_argument("--keep-going", action="store_true",
                    help="--batch: run the rest after a failed run (its result is then missing)")
    args = ap.parse_args()
    if args.batch is None:
        if args.out is None:
            ap.error("ANGLES INIT OUT, or --batch FILE")
        run_files(args.angles, args.init, args.out, args.log, args.channel)
        return 0
    failed = 0
    for r in json.loads(args.batch.read_text()):
        try:
            run_files(Path(r["angles"]), Path(r["init"]), Path(r["out"]),
                      [Path(x) for x in r.get("log", [])], args.channel)
        except Exception as e:  # reported with its traceback; the other runs go on
            failed += 1
            traceback.print_exc()
            print(f"hil_bus: {Path(r['out']).name}: FAILED: {type(e).__name__}: {e}",
                  file=sys.stderr, flush=True)
            if not args.keep_going:
                return 1
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
