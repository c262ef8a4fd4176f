"""The HIL rig's bulk paths against their one-at-a-time references: the vectorised DBC decoder
against cantools, the solution-set assembly on a stream with a lost frame, and the soak's
schedule against its fault plan."""

from __future__ import annotations

import errno
import os
import re
import subprocess

import cantools
import numpy as np
import pytest

from sim import hil_bus
from sim.hil_bus import (
    DBC,
    TAG_ACCEL,
    TAG_CMD,
    TAG_DLC,
    TAG_DUP,
    TAG_GYRO,
    TAG_GYRO_OUT_OF_RANGE,
    TAG_UNKNOWN,
    decode_signals,
    soak_plan,
)

DB = cantools.database.load_file(str(DBC))


@pytest.mark.parametrize("msg", DB.messages, ids=lambda m: m.name)
def test_bulk_decoder_equals_cantools(msg: cantools.database.Message) -> None:
    """Random payloads (every bit pattern, signed extremes included) decode as cantools does."""
    rng = np.random.default_rng(msg.frame_id)
    data = rng.integers(0, 256, (300, 8), dtype=np.uint8)
    data[0], data[1] = 0xFF, 0x00
    got = decode_signals(msg, data)
    for i in range(data.shape[0]):
        ref = msg.decode(bytes(data[i]), decode_choices=False, scaling=True)
        for name, v in ref.items():
            assert got[name][i] == v, (name, i)


class _Plant:
    """The parts of hil_bus.Plant the collector and the schedule use (no bus)."""

    def __init__(self) -> None:
        self.db = DB
        self.msg = {m.name: m for m in DB.messages}
        self.by_id = {m.frame_id: m for m in DB.messages}


def _solution_frames(k: int, missing: int | None = None) -> list[tuple[int, bytes]]:
    nav = [m for m in DB.messages if m.name.startswith("NAV_") and m.name != "NAV_STATUS"]
    out = []
    for m in nav:
        sig = {s.name: 0.1 * (k % 7) if s.scale != 1 else 1 for s in m.signals}
        out.append((m.frame_id, m.encode(sig)))
    st = DB.get_message_by_name("NAV_STATUS")
    out.append((st.frame_id, st.encode({"sample_index": k, "nav_mode": 1, "node_flags": k % 3,
                                        "sins_status": 0,
                                        "missing_count": k // 2 if missing is None else missing})))
    return out


def test_collector_keeps_whole_sets_only() -> None:
    """Sets of the nine NAV_* frames and NAV_STATUS: one with a frame lost, one whose status was
    lost (merged into the next): those count as incomplete, the rest decode in order."""
    frames: list[tuple[int, bytes]] = []
    for k in range(20):
        f = _solution_frames(k)
        if k == 5:
            f = f[:3] + f[4:]  # NAV_YAW_H lost
        if k == 9:
            f = f[:-1]  # NAV_STATUS lost: sets 9 and 10 merge
        frames += f
    ev = DB.get_message_by_name("NODE_EVENT")
    frames.insert(30, (ev.frame_id, ev.encode({"event_code": 1, "event_sample": 3,
                                               "event_count": 1})))
    col = hil_bus._Collector(_Plant())  # type: ignore[arg-type]
    ids = np.array([f[0] for f in frames])
    data = np.frombuffer(b"".join(f[1] for f in frames), np.uint8).reshape(-1, 8)
    col.feed_arrays(ids, data, np.arange(ids.size) * 1e-3)
    col.decode()
    want = [k for k in range(20) if k not in (5, 9, 10)]
    assert col.table["sample_index"].tolist() == want
    assert col.incomplete == 2
    assert col.table["missing_count"].tolist() == [k // 2 for k in want]
    assert np.allclose(col.table["x"], [0.1 * (k % 7) for k in want])
    assert col.events.tolist() == [[1, 3, 1]]
    first = [i for i, (fid, _) in enumerate(frames)
             if fid == DB.get_message_by_name("NAV_RATE").frame_id]
    assert np.allclose(col.first_times, [first[k] * 1e-3 for k in want])


def test_soak_schedule_follows_the_plan() -> None:
    """Every sample's entries at its tick: the sensor frames its fault leaves (none in a
    silence), one garbage frame where planned, one command where planned."""
    n, rate = 40000, 1000.0
    plan = soak_plan(n, rate)
    rng = np.random.default_rng(3)
    gyro = rng.integers(0, 2**60, n, dtype=np.uint64) | (np.arange(n, dtype=np.uint64) % 16 << 60)
    accel = rng.integers(0, 2**60, n, dtype=np.uint64)
    sch, sample, tag = hil_bus._soak_schedule(_Plant(), plan, gyro, accel, rate)  # type: ignore[arg-type]
    assert np.all(np.diff(sample) >= 0) and np.all(sch["t_us"] == sample.astype(np.uint64) * 1000)
    kind, live = plan["kind"], ~plan["silent"]
    per = lambda t: np.bincount(sample[tag == t], minlength=n)  # noqa: E731
    assert np.array_equal(per(TAG_GYRO), (live & (kind != 1) & (kind != 5)).astype(int))
    assert np.array_equal(per(TAG_ACCEL), (live & (kind != 2)).astype(int))
    assert np.array_equal(per(TAG_DUP), (live & (kind == 3)).astype(int))
    assert np.array_equal(per(TAG_GYRO_OUT_OF_RANGE), (live & (kind == 5)).astype(int))
    assert np.array_equal(per(TAG_UNKNOWN) + per(TAG_DLC), (plan["garbage"] > 0).astype(int))
    assert np.array_equal(per(TAG_CMD), (plan["command"] > 0).astype(int))
    words = sch["data"].copy().view("<u8").ravel()
    g = tag == TAG_GYRO
    assert np.array_equal(words[g], gyro[sample[g]]) and np.all(sch["dlc"][g] == 8)
    r = tag == TAG_GYRO_OUT_OF_RANGE
    assert np.all(words[r] & ((1 << 20) - 1) == hil_bus.OUT_OF_RANGE_RAW)
    assert np.array_equal(words[r] >> 20, gyro[sample[r]] >> 20)
    swapped = (tag == TAG_ACCEL) & (kind[sample] == 4)  # reordered: the accel frame goes first
    first = np.r_[True, sample[1:] != sample[:-1]]
    assert np.all(first[swapped])
    assert np.all(sch["dlc"][tag == TAG_DLC] < 8) and np.all(sch["fresh"] == (tag <= TAG_DUP))


def test_collector_unwraps_health_counters() -> None:
    """The node's 32-bit counters go on the wire modulo 2**16: the totals the collector reports
    equal the true ones through several wraps (true counts drawn here, encoded by cantools)."""
    rng = np.random.default_rng(11)
    names = ("HEALTH_A", "HEALTH_B", "HEALTH_C")
    sigs = {n: [s.name for s in DB.get_message_by_name(n).signals] for n in names}
    steps = {s: rng.integers(0, 9000, 40) for n in names for s in sigs[n]}  # < 2**16 per frame
    true = {s: np.cumsum(v) for s, v in steps.items()}
    assert max(int(t[-1]) for t in true.values()) > 3 * 65536  # several wraps
    frames: list[tuple[int, bytes]] = []
    for i in range(40):
        for n in names:
            msg = DB.get_message_by_name(n)
            frames.append((msg.frame_id, msg.encode({s: int(true[s][i]) % 65536 for s in sigs[n]})))
    col = hil_bus._Collector(_Plant())  # type: ignore[arg-type]
    ids = np.array([f[0] for f in frames])
    data = np.frombuffer(b"".join(f[1] for f in frames), np.uint8).reshape(-1, 8)
    col.feed_arrays(ids, data, np.arange(ids.size) * 1e-3)
    col.decode()
    assert col.health == {s: int(t[-1]) for s, t in true.items()}


def test_collector_unwraps_missing_count() -> None:
    """NAV_STATUS carries the node's missing-sample counter modulo 2**16: the collector's table
    holds the true running totals through several wraps, a set lost on the way included."""
    rng = np.random.default_rng(12)
    true = np.cumsum(rng.integers(0, 20000, 30))
    assert true[-1] > 3 * 65536
    frames: list[tuple[int, bytes]] = []
    for k in range(30):
        f = _solution_frames(k, int(true[k]) % 65536)
        frames += f[1:] if k == 17 else f  # set 17 loses NAV_RATE: incomplete, dropped
    col = hil_bus._Collector(_Plant())  # type: ignore[arg-type]
    ids = np.array([f[0] for f in frames])
    data = np.frombuffer(b"".join(f[1] for f in frames), np.uint8).reshape(-1, 8)
    col.feed_arrays(ids, data, np.arange(ids.size) * 1e-3)
    col.decode()
    want = [k for k in range(30) if k != 17]
    assert col.table["sample_index"].tolist() == want
    assert col.table["missing_count"].tolist() == true[want].tolist()


def test_schedule_times_hold_every_sample_index() -> None:
    """canplay's schedule holds the tick of every sample the wire can name (2**32 - 1, at the
    slowest rate) exactly: 32-bit microseconds wrapped at 71.6 min (sample 4294968 at 1 kHz went
    out at 704 us). The Python record and canplay's packed struct agree field by field."""
    k = np.array([0, 4294967, 4294968, 10**8, 2**32 - 1], dtype=np.int64)
    for rate in (50.0, 300.0, 1000.0, 4000.0):
        t = hil_bus.tick_us(k, rate)
        exact = [round(int(x) * 10**6 / rate) for x in k]  # Python integers, no float wrap
        assert t.tolist() == exact
        assert np.all(np.diff(t.astype(np.float64)) > 0)
        assert np.iinfo(hil_bus._ENTRY["t_us"]).max >= int(t[-1])
    src = (hil_bus.ROOT / "tools" / "hil" / "canplay_fmt.h").read_text()
    body = re.search(r"struct __attribute__\(\(packed\)\) canplay_entry \{(.*?)\};", src, re.S)
    assert body is not None
    ctype = {"uint64_t": "u8", "uint32_t": "u4", "uint16_t": "u2", "uint8_t": "u1"}
    c = [(name, ctype[t], int(n) if n else 1)
         for t, name, n in re.findall(r"(uint\d+_t) (\w+)(?:\[(\d+)\])?;", body.group(1))]
    py = []
    for name in hil_bus._ENTRY.names:
        dt = hil_bus._ENTRY[name]
        py.append((name, dt.base.str.lstrip("<|"), dt.shape[0] if dt.shape else 1))
    assert c == py


def test_soak_duration_the_rig_cannot_hold_is_refused() -> None:
    """SOAK_SECONDS within the rig's memory runs, beyond it is refused naming the limit and the
    fix; non-positive or non-finite durations are refused; at any memory the 32-bit sample index
    bounds the run."""
    hil_bus.check_soak_seconds(600.0, 1000.0, 2048.0)  # the CI soak
    cap = hil_bus.soak_capacity_s(1000.0, 2048.0)
    assert 600.0 < cap < 4 * 3600.0
    with pytest.raises(ValueError, match="CANVM_MEM"):
        hil_bus.check_soak_seconds(cap + 1.0, 1000.0, 2048.0)
    # twice the samples need about twice the memory above the reserve
    assert hil_bus.soak_capacity_s(2000.0, 2048.0) == pytest.approx(cap / 2)
    for bad in (0.0, -5.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="SOAK_SECONDS"):
            hil_bus.check_soak_seconds(bad, 1000.0, 2048.0)
    huge = hil_bus.soak_capacity_s(50.0, 1e12)
    assert huge * 50.0 < 2**32


def test_node_open_error_says_what_to_do() -> None:
    """sins_node on an interface it cannot open exits 1 naming the errno's meaning and what to
    do (this kernel without CAN: EAFNOSUPPORT, use the CAN VM; with CAN: create the vcan). It
    once said only "cannot open vcan0: error 97"."""
    node = hil_bus.NODE["double"]
    if not node.exists():
        pytest.skip("build/host/sins_node not built (make all)")
    r = subprocess.run([str(node), "--if", "sinsnone0"], capture_output=True, text=True,
                       timeout=10)
    assert r.returncode == 1
    m = re.search(r"cannot open sinsnone0: (.*) \(errno (\d+)\)", r.stderr)
    assert m is not None, r.stderr
    code = int(m.group(2))
    assert m.group(1) == os.strerror(code)
    if code in (errno.EAFNOSUPPORT, errno.EPROTONOSUPPORT):
        assert "tools/canvm/canvm.sh" in r.stderr
    elif code == errno.ENODEV:
        assert "type vcan" in r.stderr and "tools/canvm/canvm.sh" in r.stderr


def test_saturation_check_and_tail_payloads() -> None:
    """The rig's saturation check counts a set at a signal's raw limit (either end, any NAV_*
    signal) and compares it with the node's flag; the lockstep tail's payloads decode (cantools)
    to the sample and angle meant."""
    col = hil_bus._Collector(_Plant())  # type: ignore[arg-type]
    frames: list[tuple[int, bytes]] = []
    for k in range(6):
        frames += _solution_frames(k)
    ids = np.array([f[0] for f in frames])
    data = np.frombuffer(b"".join(f[1] for f in frames), np.uint8).reshape(-1, 8).copy()
    rate = DB.get_message_by_name("NAV_RATE")
    wz = (1 << 20) - 1  # wz at +max, set 2; x at -2**31, set 4 (flagged); set 5 flagged only
    for k, fid, word in ((2, rate.frame_id, wz << 42),
                         (4, DB.get_message_by_name("NAV_XY").frame_id, 1 << 31)):
        at = np.flatnonzero(ids == fid)[k]
        data[at] = np.frombuffer(int(word).to_bytes(8, "little"), np.uint8)
    status = np.flatnonzero(ids == DB.get_message_by_name("NAV_STATUS").frame_id)
    flags = DB.get_message_by_name("NAV_STATUS").get_signal_by_name("node_flags")
    for k in (4, 5):  # the flag set where the DBC puts node_flags
        word = int.from_bytes(data[status[k]].tobytes(), "little")
        word |= hil_bus.NODE_FLAG_SATURATED << flags.start
        data[status[k]] = np.frombuffer(word.to_bytes(8, "little"), np.uint8)
    col.feed_arrays(ids, data, np.arange(ids.size) * 1e-3)
    col.decode()
    assert hil_bus.saturation_check(DB.messages, col.table) == {
        "sets_at_limit": 2, "sets_flagged": 2, "mismatched": 2}
    g = DB.get_message_by_name("SENSOR_GYRO")
    word = int.from_bytes(g.encode({"beta_x": 0.1, "beta_y": -0.2, "beta_z": 0.3, "gyro_seq": 7}),
                          "little")
    d = g.decode(hil_bus._with_seq(word, 1234, hil_bus.SATURATING_RAD))
    assert d["gyro_seq"] == 1234 & 15 and d["beta_x"] == hil_bus.SATURATING_RAD
    assert d["beta_y"] == pytest.approx(-0.2, abs=4e-6)
    assert d["beta_z"] == pytest.approx(0.3, abs=4e-6)


def test_collector_unwraps_the_sample_index() -> None:
    """NAV_STATUS carries the node's 64-bit sample index modulo 2^32 (49.7 days at 1 kHz): the
    collector reads it on through the wrap like the other wrapped counters, not as a new run."""
    start = (1 << 32) - 3
    frames: list[tuple[int, bytes]] = []
    for k in range(start, start + 6):
        f = _solution_frames(k % (1 << 32), missing=0)
        frames += f
    col = hil_bus._Collector(_Plant())  # type: ignore[arg-type]
    ids = np.array([f[0] for f in frames])
    data = np.frombuffer(b"".join(f[1] for f in frames), np.uint8).reshape(-1, 8)
    col.feed_arrays(ids, data, np.arange(ids.size) * 1e-3)
    col.decode()
    assert col.table["sample_index"].tolist() == list(range(start, start + 6))
