"""Bus log -> replay CSVs: a `candump -L` (.log), Vector ASC (.asc) or BLF (.blf) log of the SINS
protocol (firmware/proto/sins.dbc) into the angle CSV sins_replay reads and, from the node's
NAV_* frames, the solution CSV it writes.

Sample indices come from the sensor frames' 4-bit sequence numbers: in lockstep (or when the log
has no INIT_OPT) by unwrapping them frame after frame, in real time as the node names them, from
the frame's time (the first sensor frame after START names its sample by its number; then, of the
16 samples whose ticks come before a frame's time + 2 periods, the one with its number). A sample
without both frames is written as a missing row `t,,,,,,` (sins_replay extrapolates it and flags
it, as the node does). The rate and mode come from the log's INIT_OPT, or --rate/--mode. The
sins_replay options that reproduce the node's configuration (INIT_*) are printed on stderr.

    python -m sim.logimport BUS.log [-o angles.csv] [--solution solution.csv] [--run N]
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can
import cantools
import numpy as np

from . import __version__, protocol
from .paths import repo_root
from .protocol import decode_signals

ROOT = repo_root()  # the checkout (SINS_ROOT or the current directory when installed)
DBC = protocol.DBC  # the checkout's, or the copy an installed wheel carries
ANGLE_HEADER = "t,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z"
SOLUTION_SIGNALS = ("wx", "wy", "wz", "fx", "fy", "fz", "pitch", "yaw", "roll", "vx", "vy", "vz",
                    "x", "y", "z", "lat", "lon", "h")
NODE_RT_EARLY = 2  # firmware/app/sins_node.h: no sender is this many periods ahead of a tick
CMD_START = 1
EVENT_SAMPLE_MISSING = 1
MODELS = ("linear", "static", "dynamic")  # init_model 0, 1, 2


class LogError(ValueError):
    """A log that cannot be read or converted; the message names the file and where."""


class _Lines:
    """A text file that counts the lines a python-can reader has taken, for error messages."""

    def __init__(self, path: Path) -> None:
        self.f = open(path, encoding="utf-8", errors="replace")
        self.line = 0

    def __iter__(self) -> Iterator[str]:
        for text in self.f:
            self.line += 1
            yield text

    def readline(self) -> str:
        self.line += 1
        return self.f.readline()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.f, name)


def read_log(path: Path) -> list[can.Message]:
    """Every frame of a log through python-can's reader for its extension; a malformed line
    (text logs) or frame (BLF) raises LogError naming it."""
    path = Path(path)
    ext = path.suffix.lower()
    readers = {".log": can.CanutilsLogReader, ".asc": can.ASCReader, ".blf": can.BLFReader}
    if ext not in readers:
        raise LogError(f"{path}: unknown log format '{ext}' (.log candump -L, .asc, .blf)")
    if not path.is_file():
        raise LogError(f"{path}: no such file")
    src: Any = _Lines(path) if ext != ".blf" else str(path)
    out: list[can.Message] = []
    try:
        for msg in readers[ext](src):
            out.append(msg)
    except Exception as e:  # the readers raise anything on a bad line
        where = f"line {src.line}" if ext != ".blf" else f"frame {len(out) + 1}"
        raise LogError(f"{path}: {where}: malformed {ext[1:]} log ({type(e).__name__}: {e})") \
            from e
    finally:
        if ext != ".blf":
            src.f.close()
    if not out:
        raise LogError(f"{path}: no CAN frames in the log")
    return out


def decode(msg: cantools.database.Message, data: np.ndarray) -> dict[str, np.ndarray]:
    """Every signal of `msg` from payloads (N x 8 bytes), vectorised (sim.protocol.decode_signals,
    checked against cantools)."""
    try:
        return decode_signals(msg, data)
    except ValueError as e:
        raise LogError(str(e)) from e


@dataclass
class Run:
    """The frames of one run (from a START to the next, or the whole log), as arrays."""

    t: np.ndarray
    ids: np.ndarray
    dlc: np.ndarray
    data: np.ndarray  # N x 8, zero-padded
    where: np.ndarray  # the frame's number in the log (1-based), for messages
    init: dict[str, float] = field(default_factory=dict)  # INIT_* signals staged before it


def split_runs(msgs: list[can.Message], db: cantools.database.Database) -> list[Run]:
    """Runs at each CMD START; the INIT_* signals last sent before each (the node's staged
    configuration, applied by INIT_APPLY)."""
    n = len(msgs)
    t = np.array([m.timestamp for m in msgs], dtype=float)
    # extended IDs, remote and error frames are none of the protocol's: ID -1
    ids = np.array([-1 if m.is_extended_id or m.is_remote_frame or m.is_error_frame
                    else m.arbitration_id for m in msgs], np.int64)
    dlc = np.array([m.dlc for m in msgs], dtype=np.int64)
    data = np.zeros((n, 8), dtype=np.uint8)
    for i, m in enumerate(msgs):
        b = bytes(m.data)[:8]
        data[i, : len(b)] = np.frombuffer(b, dtype=np.uint8)
    cmd = db.get_message_by_name("CMD")
    init_ids = {m.frame_id: m for m in db.messages if m.name.startswith("INIT_")}
    starts, inits, staged = [], [], {}
    for i in range(n):
        fid = int(ids[i])
        if dlc[i] != 8:
            continue
        if fid in init_ids:
            staged.update(init_ids[fid].decode(bytes(data[i]), decode_choices=False))
        elif (fid == cmd.frame_id
              and cmd.decode(bytes(data[i]), decode_choices=False)["command"] == CMD_START):
            starts.append(i)
            inits.append(dict(staged))
    bounds = [*starts, n] if starts else [0, n]
    if not starts:
        inits = [dict(staged)]
    return [Run(t[a:b], ids[a:b], dlc[a:b], data[a:b], np.arange(a, b) + 1, init)
            for a, b, init in zip(bounds[:-1], bounds[1:], inits, strict=True)]


def indices_by_sequence(seq: np.ndarray) -> np.ndarray:
    """Sample indices from 4-bit sequence numbers alone: each frame is up to 8 samples after
    the newest seen, or up to 8 before (a late or reordered frame). Starts at the first number."""
    k = np.zeros(seq.size, dtype=np.int64)
    newest = int(seq[0]) if seq.size else 0
    for i, s in enumerate(seq.tolist()):
        d = (s - newest) % 16
        k[i] = newest + d if d <= 8 else newest - (16 - d)
        newest = max(newest, int(k[i]))
    return k


def indices_by_time(t: np.ndarray, seq: np.ndarray, rate_hz: float) -> np.ndarray:
    """Sample indices as the node names them in real time (sins_node.c rt_sample_of): sample
    0's tick is seq_0 periods before the first frame; a frame belongs to the latest sample with
    its number among those whose ticks come before t + NODE_RT_EARLY periods."""
    if not t.size:
        return np.zeros(0, dtype=np.int64)
    t0 = t[0] - int(seq[0]) / rate_hz
    k_hi = np.floor((t - t0) * rate_hz + 1e-6).astype(np.int64) + NODE_RT_EARLY
    return k_hi - ((k_hi - seq.astype(np.int64)) % 16)


@dataclass
class Angles:
    k: np.ndarray  # sample indices, consecutive
    beta: np.ndarray  # N x 3, rad
    phi: np.ndarray
    ok: np.ndarray  # both frames in
    stats: dict[str, int]


def angles(run: Run, db: cantools.database.Database, rate_hz: float, realtime: bool,
           node_missing: bool = False) -> Angles:
    """The samples of a run: the first gyro and accel frame of each sample index."""
    gyro, accel = db.get_message_by_name("SENSOR_GYRO"), db.get_message_by_name("SENSOR_ACCEL")
    sensor = np.isin(run.ids, [gyro.frame_id, accel.frame_id])
    good = sensor & (run.dlc == 8)
    stats = {"frames": int(run.ids.size), "sensor_frames": int(good.sum()),
             "wrong_dlc": int((sensor & (run.dlc != 8)).sum())}
    at = np.flatnonzero(good)
    if at.size == 0:
        raise LogError("no SENSOR_GYRO/SENSOR_ACCEL frames in this run")
    is_gyro = run.ids[at] == gyro.frame_id
    seq = (run.data[at].view("<u8").ravel() >> np.uint64(60)).astype(np.int64)
    k = indices_by_time(run.t[at], seq, rate_hz) if realtime else indices_by_sequence(seq)
    before = k < 0  # a late frame of a sample before the stream's first: not one of its samples
    stats["before_stream"] = int(before.sum())
    at, is_gyro, k = at[~before], is_gyro[~before], k[~before]
    k0 = 0  # a run starts at sample 0 (START); samples before its first frame are missing
    n = int(k.max()) + 1
    beta, phi = np.zeros((n, 3)), np.zeros((n, 3))
    have = np.zeros((n, 2), dtype=bool)
    dup = 0
    for which, msg, names, dst in ((0, gyro, ("beta_x", "beta_y", "beta_z"), beta),
                                   (1, accel, ("phi_x", "phi_y", "phi_z"), phi)):
        sel = is_gyro if which == 0 else ~is_gyro
        kk = k[sel] - k0
        first = np.unique(kk, return_index=True)[1]  # the node keeps the first, counts the rest
        dup += int(kk.size - first.size)
        sig = decode(msg, run.data[at][sel][first])
        dst[kk[first]] = np.column_stack([sig[s] for s in names])
        have[kk[first], which] = True
    ok = have.all(axis=1)
    if node_missing:  # the samples the node reported stepping without their frames
        ev = db.get_message_by_name("NODE_EVENT")
        e = run.dlc == 8
        e &= run.ids == ev.frame_id
        sig = decode(ev, run.data[e])
        miss = sig["event_sample"][sig["event_code"] == EVENT_SAMPLE_MISSING] - k0
        ok[miss[(miss >= 0) & (miss < n)]] = False
    stats.update(samples=n, missing=int((~ok).sum()), duplicates=dup)
    return Angles(np.arange(k0, k0 + n), beta, phi, ok, stats)


def angles_csv(a: Angles, rate_hz: float) -> str:
    """The replay's input: t = k / rate, 17 significant digits; missing samples 't,,,,,,'."""
    t = a.k / rate_hz
    rows = [ANGLE_HEADER]
    vals = np.column_stack([a.beta, a.phi])
    for i in range(a.k.size):
        if a.ok[i]:
            rows.append(f"{t[i]:.9f}," + ",".join(f"{v:.17g}" for v in vals[i]))
        else:
            rows.append(f"{t[i]:.9f},,,,,,")
    return "\n".join(rows) + "\n"


def solutions(run: Run, db: cantools.database.Database) -> tuple[dict[str, np.ndarray], int]:
    """The node's solution sets: the NAV_* frames up to and including each NAV_STATUS, kept
    when they hold each NAV_* frame once. Returns the columns and the incomplete sets."""
    nav = sorted((m for m in db.messages if m.name.startswith("NAV_")), key=lambda m: m.frame_id)
    nav_ids = np.array([m.frame_id for m in nav])
    status = db.get_message_by_name("NAV_STATUS")
    at = np.flatnonzero(np.isin(run.ids, nav_ids) & (run.dlc == 8))
    nid, ndata = run.ids[at], run.data[at]
    closes = nid == status.frame_id
    set_no = np.cumsum(closes) - closes  # a frame belongs to the set the next status closes
    n_sets = int(closes.sum())
    inside = set_no < n_sets
    counts = np.zeros((n_sets, nav_ids.size), dtype=np.int64)
    np.add.at(counts, (set_no[inside], np.searchsorted(nav_ids, nid[inside])), 1)
    whole = (counts == 1).all(axis=1)  # each frame of the set once: else a frame was lost
    keep = inside.copy()
    keep[inside] = whole[set_no[inside]]
    out: dict[str, np.ndarray] = {}
    for m in nav:
        out.update(decode(m, ndata[keep & (nid == m.frame_id)]))
    return out, int(n_sets - whole.sum())


def solution_csv(sol: dict[str, np.ndarray], rate_hz: float) -> str:
    """sins_replay's output columns: t = sample_index / rate, status = the core's status."""
    rows = ["t," + ",".join(SOLUTION_SIGNALS) + ",status"]
    k = sol.get("sample_index", np.zeros(0, dtype=np.int64))
    for i in range(k.size):
        vals = ",".join(f"{sol[s][i]:.17g}" for s in SOLUTION_SIGNALS)
        rows.append(f"{k[i] / rate_hz:.9f},{vals},{int(sol['sins_status'][i])}")
    return "\n".join(rows) + "\n"


def replay_options(init: dict[str, float]) -> list[str]:
    """The sins_replay options of the node's configuration from INIT_* signals (rad, SI)."""
    opts = ["--angles-rad"]
    if "init_model" in init:
        model = int(init["init_model"])
        opts += ["--model", MODELS[model] if 0 <= model < len(MODELS) else str(model)]
    if "init_gravity" in init:
        opts += ["--gravity", "earth" if init["init_gravity"] else "flat"]
    if "init_rotation" in init:
        opts += ["--earth-rotation", "on" if init["init_rotation"] else "off"]
    for key, opt in (("init_lat", "--lat"), ("init_lon", "--lon"), ("init_alt", "--alt"),
                     ("init_azimuth", "--azimuth"), ("init_pitch", "--pitch"),
                     ("init_yaw", "--yaw"), ("init_roll", "--roll")):
        if key in init:
            opts += [opt, repr(float(init[key]))]
    if all(f"init_v{c}" in init for c in "xyz"):
        opts += ["--vel", ",".join(repr(float(init[f"init_v{c}"])) for c in "xyz")]
    if int(init.get("init_decimate", 1)) > 1:
        opts += ["--decimate", str(int(init["init_decimate"]))]
    return opts


def estimate_rate(t: np.ndarray, k: np.ndarray) -> float:
    """The sample rate from sensor frame times and indices (least-squares slope of k over t),
    whole Hz; meaningful for a log paced in real time."""
    if k.size < 3 or np.ptp(t) <= 0 or np.ptp(k) <= 0:
        raise LogError("cannot estimate the sample rate from the frame times: give --rate")
    return float(np.round(np.polyfit(t - t[0], k.astype(float), 1)[0]))


def _write(path: str, text: str) -> None:
    if path == "-":
        sys.stdout.write(text)
    else:
        Path(path).write_text(text)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="sins-logimport", description=__doc__.splitlines()[0],
        epilog="Exit status: 0 ok, 1 bad usage, 2 a log that cannot be read or converted.")
    ap.add_argument("log", type=Path, help="bus log: .log (candump -L), .asc or .blf")
    ap.add_argument("-o", "--angles", default="-", metavar="CSV",
                    help="the angle CSV for sins_replay (default: stdout)")
    ap.add_argument("--solution", metavar="CSV", help="also the node's solutions as a CSV")
    ap.add_argument("--dbc", type=Path, default=DBC, help="protocol (default: the project's)")
    ap.add_argument("--run", type=int, default=1,
                    help="which run of the log, counted from 1 at each START (default 1)")
    ap.add_argument("--rate", type=float, help="sample rate, Hz (default: the log's INIT_OPT)")
    ap.add_argument("--mode", choices=("auto", "lockstep", "realtime"), default="auto",
                    help="how the samples are named: auto takes the log's INIT_OPT "
                    "(without one: by sequence number, as lockstep)")
    ap.add_argument("--node-missing", action="store_true",
                    help="also write as missing the samples the node reported stepping "
                    "without their frames (NODE_EVENT): the samples as the node had them")
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    a = ap.parse_args(argv)
    if a.rate is not None and not 50.0 <= a.rate <= 4000.0:
        ap.error("--rate must be 50..4000 Hz")
    try:
        db = cantools.database.load_file(str(a.dbc))
        runs = split_runs(read_log(a.log), db)
        if not 1 <= a.run <= len(runs):
            raise LogError(f"{a.log}: --run {a.run}: the log holds {len(runs)} run(s)")
        run = runs[a.run - 1]
        rate = a.rate or float(run.init.get("init_rate", 0.0))
        realtime = (a.mode == "realtime" or
                    (a.mode == "auto" and bool(run.init.get("init_realtime", 0))))
        if not rate:
            g = np.flatnonzero((run.ids == db.get_message_by_name("SENSOR_GYRO").frame_id)
                               & (run.dlc == 8))
            seq = (run.data[g].view("<u8").ravel() >> np.uint64(60)).astype(np.int64)
            rate = estimate_rate(run.t[g], indices_by_sequence(seq))
            print(f"sins-logimport: no INIT_OPT in the run, rate estimated {rate:g} Hz from the "
                  "frame times (give --rate)", file=sys.stderr)
        try:
            ang = angles(run, db, rate, realtime, a.node_missing)
        except LogError as e:
            raise LogError(f"{a.log}: run {a.run} (frames {run.where[0]}..): {e}") from e
        _write(a.angles, angles_csv(ang, rate))
        st = ang.stats
        msg = (f"sins-logimport: {a.log.name} run {a.run}/{len(runs)}: {st['samples']} samples "
               f"at {rate:g} Hz ({'real time' if realtime else 'by sequence number'}), "
               f"{st['missing']} missing, {st['duplicates']} duplicate and {st['wrong_dlc']} "
               "wrong-DLC sensor frames ignored")
        if a.solution:
            sol, incomplete = solutions(run, db)
            _write(a.solution, solution_csv(sol, rate))
            msg += f"; {sol['sample_index'].size} solution sets ({incomplete} incomplete)"
        print(msg, file=sys.stderr)
        if run.init:
            print("sins-logimport: replay with: sins_replay " + " ".join(replay_options(run.init))
                  + " < ANGLES.csv", file=sys.stderr)
    except LogError as e:
        print(f"sins-logimport: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"sins-logimport: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
