"""sim/logimport.py against the node itself: the node's C code (firmware/app/sins_node.c on the
fake HAL, through ctypes) is fed the rig's own frames (sim/hil_bus.py), with frames lost, doubled
and malformed; the bus (the plant's frames and the node's) is written as candump -L, ASC and BLF by
python-can's writers, as the rig does. Converting each log back must give the samples sent, the
lost ones as missing rows, and angles whose sins_replay equals the node's solution to the LSB."""

from __future__ import annotations

import ctypes
import subprocess
from pathlib import Path

import can
import cantools
import numpy as np
import pytest

from sim import hil_bus, logimport
from sim.csvio import read_solution
from sim.hil import SCALE, initial_values
from sim.scenarios import SCENARIOS, scenario_log

ROOT = Path(__file__).resolve().parents[2]
DB = cantools.database.load_file(str(logimport.DBC))
RATE = 500.0
N = 300  # samples: 0.6 s


class _Frame(ctypes.Structure):
    _fields_ = [("id", ctypes.c_uint32), ("dlc", ctypes.c_uint8), ("data", ctypes.c_uint8 * 8),
                ("t_us", ctypes.c_uint64)]


@pytest.fixture(scope="module")
def node_lib(tmp_path_factory: pytest.TempPathFactory) -> ctypes.CDLL:
    """The node (double build) and the fake HAL as a shared library."""
    d = tmp_path_factory.mktemp("node")
    shim = d / "shim.c"
    shim.write_text('#include <stddef.h>\n#include "sins_node.h"\nsize_t node_size(void);\n'
                    "size_t node_size(void) { return sizeof(sins_node_t); }\n")
    srcs = [ROOT / "firmware/app/sins_node.c", ROOT / "firmware/proto/gen/sins_can.c",
            ROOT / "hal/fake/hal_fake.c", *sorted((ROOT / "firmware/nav").glob("*.c")), shim]
    inc = [f"-I{ROOT / p}" for p in ("firmware/nav", "firmware/proto/gen", "firmware/app", "hal",
                                     "hal/fake")]
    so = d / "libnode.so"
    subprocess.run(["cc", "-std=c11", "-O2", "-fPIC", "-shared", "-DSINS_REAL_FLOAT=0", *inc,
                    *map(str, srcs), "-lm", "-o", str(so)], check=True)
    lib = ctypes.CDLL(str(so))
    lib.node_size.restype = ctypes.c_size_t
    lib.node_on_tick.restype = ctypes.c_uint64
    lib.node_on_tick.argtypes = [ctypes.c_void_p, ctypes.c_uint64]
    lib.node_on_frame.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Frame), ctypes.c_uint64]
    lib.node_set_bus.argtypes = [ctypes.c_void_p, ctypes.c_uint32, ctypes.c_uint32]
    lib.hal_fake_set_time_us.argtypes = [ctypes.c_uint64]
    return lib


class _Plant:
    """The parts of hil_bus.Plant its frame builders use; frames go to a list."""

    def __init__(self) -> None:
        self.db = DB
        self.msg = {m.name: m for m in DB.messages}
        self.out: list[can.Message] = []

    def send(self, name: str, **signals: float) -> None:
        m = self.msg[name]
        self.out.append(can.Message(arbitration_id=m.frame_id, data=m.encode(signals),
                                    is_extended_id=False))


def _angles(rate: float, n: int) -> tuple[np.ndarray, np.ndarray, dict]:
    sc = SCENARIOS["maneuver"]
    log = scenario_log(sc, rate_hz=rate, duration_s=n / rate)
    q = 2.0**-18  # what the sensor frames carry
    return np.round(log.beta[:n] / q) * q, np.round(log.phi[:n] / q) * q, initial_values(sc)


def _bus(lib: ctypes.CDLL, init: dict, beta: np.ndarray, phi: np.ndarray, drop: dict[int, str],
         realtime: bool) -> list[can.Message]:
    """Runs the node on the plant's frames; returns the whole bus in order, time-stamped. drop:
    sample -> 'gyro' / 'accel' / 'both' lost; a few duplicates and malformed frames too."""
    node = ctypes.create_string_buffer(int(lib.node_size()))
    lib.hal_fake_reset()
    lib.node_init(node)
    plant = _Plant()
    hil_bus.init_frames(plant, {**init, "mode": "realtime" if realtime else "lockstep"})
    plant.send("CMD", command=4, mode=0)
    plant.send("CMD", command=1, mode=0)
    gyro, accel = hil_bus._sensor_payloads(plant, beta, phi)
    gid, aid = plant.msg["SENSOR_GYRO"].frame_id, plant.msg["SENSOR_ACCEL"].frame_id
    timed: list[tuple[float, can.Message | None]] = [(1000.0 + 1e-3 * i, m)
                                                      for i, m in enumerate(plant.out)]
    t0 = 1000.0 + 1e-3 * len(timed) + 0.01
    for k in range(beta.shape[0]):
        timed.append((t0 + k / RATE, None))  # the node's own tick (main_linux.c's timeout)
        t = t0 + k / RATE + (37e-6 * (k % 5))  # jitter within a period
        lost = drop.get(k, "")
        for fid, w, name in ((gid, gyro[k], "gyro"), (aid, accel[k], "accel")):
            if lost not in (name, "both"):
                timed.append((t, can.Message(arbitration_id=fid, data=int(w).to_bytes(8, "little"),
                                             is_extended_id=False)))
                t += 20e-6
        if k % 41 == 3 and not lost:  # the gyro frame again: the node keeps the first
            again = int(gyro[k]).to_bytes(8, "little")
            timed.append((t, can.Message(arbitration_id=gid, data=again, is_extended_id=False)))
        if k % 53 == 9:  # a short frame on a sensor ID, an unknown ID
            timed.append((t, can.Message(arbitration_id=gid, data=bytes(5), is_extended_id=False)))
            timed.append((t, can.Message(arbitration_id=0x345, data=bytes(range(8)),
                                         is_extended_id=False)))
    bus: list[can.Message] = []
    out = _Frame()

    def collect(t: float) -> None:
        while lib.hal_fake_pop_sent(ctypes.byref(out)):
            bus.append(can.Message(timestamp=t, arbitration_id=out.id, dlc=out.dlc,
                                   data=bytes(out.data)[: out.dlc], is_extended_id=False))

    for t, m in timed:
        t_us = round(t * 1e6)
        lib.hal_fake_set_time_us(t_us)  # the HAL clock reads the frame's time (main_linux.c)
        if m is None:
            lib.node_on_tick(node, t_us)
            collect(t)
            continue
        m.timestamp = t
        f = _Frame(m.arbitration_id, m.dlc, (ctypes.c_uint8 * 8)(*bytes(m.data).ljust(8, b"\0")),
                   t_us)
        lib.node_on_tick(node, t_us)  # the ticks due before the frame (main_linux.c's order)
        collect(t)
        bus.append(m)
        lib.node_on_frame(node, ctypes.byref(f), t_us)
        collect(t)
    if realtime:  # the deadlines of the last samples
        lib.hal_fake_set_time_us(round((timed[-1][0] + 10 / RATE) * 1e6))
        lib.node_on_tick(node, round((timed[-1][0] + 10 / RATE) * 1e6))
        collect(timed[-1][0] + 10 / RATE)
    for m in bus:
        m.channel = "vcan0"
    return bus


def _write(bus: list[can.Message], path: Path) -> Path:
    with can.Logger(str(path)) as w:
        for m in bus:
            w.on_message_received(m)
    return path


def _convert(log: Path, tmp: Path, *extra: str) -> tuple[str, str, str]:
    a, s = tmp / f"{log.name}.angles.csv", tmp / f"{log.name}.solution.csv"
    assert logimport.main([str(log), "-o", str(a), "--solution", str(s), *extra]) == 0
    return a.read_text(), s.read_text(), str(log)


def _replay(angles: str, opts: list[str]) -> dict[str, np.ndarray]:
    res = subprocess.run([str(ROOT / "build/host/sins_replay"), "--full-precision", *opts],
                         input=angles, capture_output=True, text=True, check=True)
    return read_solution(res.stdout)


def _max_lsb(node: dict[str, np.ndarray], rep: dict[str, np.ndarray], rate: float = RATE) -> float:
    """The largest difference in DBC LSBs, the replay rounded to the DBC grid, row by time."""
    k_node, k_rep = np.round(node["t"] * rate).astype(int), np.round(rep["t"] * rate).astype(int)
    at = np.searchsorted(k_rep, k_node)
    assert np.array_equal(k_rep[at], k_node)
    assert np.array_equal(node["status"], rep["status"][at])  # the core's flags too
    return max(float(np.abs(node[s] - np.round(rep[s][at] / SCALE[s]) * SCALE[s]).max()
                     / SCALE[s]) for s in SCALE)


@pytest.mark.parametrize("realtime", [False, True], ids=["lockstep", "realtime"])
def test_round_trip_through_the_node(node_lib: ctypes.CDLL, replay_bins: dict,
                                     tmp_path: Path, realtime: bool) -> None:
    beta, phi, init = _angles(RATE, N)
    init = {**init, "rate": RATE, "model": "dynamic", "decimate": 2 if realtime else 1}
    drop = {0: "accel", 57: "gyro", 130: "accel", 200: "gyro"}
    if realtime:  # a silence longer than the 16 numbers of the sequence: told apart by time
        drop.update({k: "both" for k in range(150, 171)})
    bus = _bus(node_lib, init, beta, phi, drop, realtime)
    logs = [_write(bus, tmp_path / f"bus.{ext}") for ext in ("log", "asc", "blf")]
    outs = [_convert(p, tmp_path) for p in logs]
    for a, s, name in outs[1:]:  # every format gives the same
        assert (a, s) == outs[0][:2], name
    angles, sol_text = outs[0][0], outs[0][1]
    rows = angles.splitlines()[1:]
    missing = [i for i, r in enumerate(rows) if r.endswith(",,,,,,")]
    assert missing == sorted(drop) and len(rows) == N
    got = np.array([[float(x) for x in r.split(",")[1:]] for r in rows if not r.endswith(",,,,,,")])
    keep = np.setdiff1d(np.arange(N), missing)
    assert np.array_equal(got, np.column_stack([beta, phi])[keep])  # exact: 2^-18 rad steps
    assert np.allclose([float(r.split(",")[0]) for r in rows], np.arange(N) / RATE, atol=1e-9)
    runs = logimport.split_runs(logimport.read_log(logs[0]), DB)
    sol = read_solution(sol_text)
    # in real time the node goes on propagating after the stream's end (until STOP)
    sol = {c: v[np.round(sol["t"] * RATE) < N - 1] for c, v in sol.items()}
    assert sol["t"].size == (N - 2) // init["decimate"] + 1
    rep = _replay(angles, logimport.replay_options(runs[0].init))
    assert _max_lsb(sol, rep) == 0.0
    # the node's flags: the solutions that used a missing sample carry status 32 in both
    k_rep = np.round(rep["t"] * RATE).astype(int)
    flagged = np.round(sol["t"][(sol["status"].astype(int) & 32) != 0] * RATE).astype(int)
    assert set(flagged) <= set(k_rep[(rep["status"].astype(int) & 32) != 0])
    assert flagged.size > 0


def test_realtime_log_read_as_lockstep_misnames_a_long_gap(node_lib: ctypes.CDLL,
                                                           tmp_path: Path) -> None:
    """The sequence number alone cannot tell a 21-sample silence: the time must (the check that
    the real-time path does something)."""
    beta, phi, init = _angles(RATE, 200)
    init = {**init, "rate": RATE, "model": "dynamic", "decimate": 1}
    bus = _bus(node_lib, init, beta, phi, {k: "both" for k in range(100, 121)}, True)
    log = _write(bus, tmp_path / "rt.log")
    a_rt = _convert(log, tmp_path)[0]
    (tmp_path / "seq").mkdir()
    a_seq = _convert(log, tmp_path / "seq", "--mode", "lockstep")[0]
    assert len(a_rt.splitlines()) == 201
    assert len(a_seq.splitlines()) == 201 - 16  # 21 lost samples taken for 5


def test_decoder_equals_cantools() -> None:
    rng = np.random.default_rng(5)
    for msg in DB.messages:
        data = rng.integers(0, 256, (64, 8), dtype=np.uint8)
        got = logimport.decode(msg, data)
        for i in range(data.shape[0]):
            ref = msg.decode(bytes(data[i]), decode_choices=False)
            assert all(got[k][i] == v for k, v in ref.items()), msg.name


def test_constants_follow_the_node() -> None:
    from sim import protocol  # the node's constants: the DBC's (sins_proto.h is generated)

    assert logimport.NODE_RT_EARLY == protocol.NODE_RT_EARLY
    assert DB.get_message_by_name("CMD").signals[0].choices[logimport.CMD_START] == "START"
    ev = DB.get_message_by_name("NODE_EVENT").get_signal_by_name("event_code")
    assert ev.choices[logimport.EVENT_SAMPLE_MISSING] == "SAMPLE_MISSING"


@pytest.mark.parametrize(("name", "text", "where"), [
    ("bad.log", "(1.000000) vcan0 100#0102030405060708\n\n(1.001000) vcan0 10X#01\n", "line 3"),
    ("bad2.log", "(1.000000) vcan0 100#0102030405060708\nnot a frame\n", "line 2"),
    ("bad.asc", "date Wed Dec 16 10:00:00 am 2026\nbase hex  timestamps absolute\n"
     "   1.000000 1  100             Rx   d 8 01 02 03 04 05 06 07 08\n"
     "   1.001000 1  zzz  Rx d 8 01\n", "line 4"),
])
def test_malformed_logs_name_the_line(tmp_path: Path, capsys: pytest.CaptureFixture,
                                      name: str, text: str, where: str) -> None:
    p = tmp_path / name
    p.write_text(text)
    assert logimport.main([str(p), "-o", str(tmp_path / "a.csv")]) == 2
    err = capsys.readouterr().err
    assert str(p) in err and where in err, err


def test_bad_inputs_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    blf = _write([can.Message(timestamp=1 + i * 1e-3, arbitration_id=0x100, data=bytes(8),
                              is_extended_id=False) for i in range(2000)], tmp_path / "ok.blf")
    data = blf.read_bytes()
    blf = tmp_path / "bad.blf"  # a corrupted object (its zlib stream)
    blf.write_bytes(data[:200] + bytes([0xAB]) * 50 + data[250:])
    junk = tmp_path / "junk.blf"
    junk.write_bytes(b"LOGG" + bytes(range(200)))
    cases = [(blf, "malformed blf"), (tmp_path / "x.trc", "unknown log format"),
             (tmp_path / "none.log", "no such file"), (junk, "no CAN frames")]
    empty = tmp_path / "empty.log"
    empty.write_text("(1.000000) vcan0 200#0102030405060708\n")  # a NAV frame only
    cases.append((empty, "no SENSOR_GYRO/SENSOR_ACCEL frames"))
    for path, what in cases:
        assert logimport.main([str(path), "--rate", "1000", "-o", str(tmp_path / "a.csv")]) == 2
        err = capsys.readouterr().err
        assert str(path) in err and what in err, err
    assert logimport.main([str(empty), "--run", "3"]) == 2
    assert "holds 1 run" in capsys.readouterr().err


def test_log_without_init_frames(node_lib: ctypes.CDLL, tmp_path: Path,
                                 capsys: pytest.CaptureFixture) -> None:
    """A bench log with the sensor frames only: the rate estimated from the frame times (and
    said so), the samples as with the INIT frames; given --rate and --mode, the same again."""
    beta, phi, init = _angles(RATE, 120)
    init = {**init, "rate": RATE, "model": "dynamic", "decimate": 1}
    bus = _bus(node_lib, init, beta, phi, {40: "gyro"}, True)
    full = _convert(_write(bus, tmp_path / "full.log"), tmp_path)[0]
    sensor_ids = {DB.get_message_by_name(n).frame_id for n in ("SENSOR_GYRO", "SENSOR_ACCEL")}
    bare = _write([m for m in bus if m.arbitration_id in sensor_ids], tmp_path / "bare.log")
    capsys.readouterr()
    assert _convert(bare, tmp_path, "--mode", "realtime")[0] == full
    assert "rate estimated 500 Hz" in capsys.readouterr().err
    assert _convert(bare, tmp_path, "--mode", "realtime", "--rate", "500")[0] == full


def test_cli_help_and_version(capsys: pytest.CaptureFixture) -> None:
    for arg in ("--help", "--version"):
        with pytest.raises(SystemExit) as e:
            logimport.main([arg])
        assert e.value.code == 0
    out = capsys.readouterr().out
    assert "candump" in out and (ROOT / "VERSION").read_text().strip() in out


def test_recorded_hil_log(replay_bins: dict, tmp_path: Path) -> None:
    """A real HIL run (sim.hil_bus in the CAN VM, the maneuver in real time at 200 Hz, every
    5th set, 5 s; the bus recorded by the plant, written by python-can's BLF writer; 58 kB):
    the plant dropped 22 samples as stale under the host's stalls, and the node named each in a
    NODE_EVENT. Converted back, the missing rows are exactly those samples, and sins_replay on
    the angles equals every solution set on the bus to the last bit (0 LSB, the same flags).
    Recorded before NAV_STATUS moved sins_status to bits 38-47; its NAV_STATUS frames were
    re-encoded to the new layout (decoded with the old DBC, every other frame untouched)."""
    log = ROOT / "tests" / "can" / "data" / "hil_realtime_200hz.blf"
    angles, sol_text, _ = _convert(log, tmp_path)
    rows = angles.splitlines()[1:]
    missing = [i for i, r in enumerate(rows) if r.endswith(",,,,,,")]
    run = logimport.split_runs(logimport.read_log(log), DB)[0]
    ev = logimport.decode(DB.get_message_by_name("NODE_EVENT"),
                          run.data[run.ids == DB.get_message_by_name("NODE_EVENT").frame_id])
    named = ev["event_sample"][ev["event_code"] == logimport.EVENT_SAMPLE_MISSING]
    assert len(rows) == 1001 and len(missing) == 22
    assert missing == sorted(named[named < len(rows)].tolist())
    assert _convert(log, tmp_path, "--node-missing")[0] == angles
    rate = float(run.init["init_rate"])
    sol = read_solution(sol_text)
    sol = {c: v[np.round(sol["t"] * rate) < len(rows) - 1] for c, v in sol.items()}
    assert sol["t"].size == 200  # every set of the stream (0, 5, .. 995)
    rep = _replay(angles, logimport.replay_options(run.init))
    assert _max_lsb(sol, rep, rate) == 0.0
