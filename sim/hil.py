"""HIL on the host: make the runs (angle logs by the plant, init values), execute them over real
SocketCAN (vcan0 here, or inside the CAN VM of tools/canvm when the kernel has no CAN), then
evaluate against truth and against sins_replay and write build/hil/report.md.

    python -m sim.hil [--quick] [--realtime-rates 1000,500,250,200]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import __version__, protocol
from .csvio import angles_csv, read_solution
from .evaluate import errors
from .hil_bus import (
    NODE_RT_DELAY,
    NODE_RT_EARLY,
    OUT_OF_RANGE_RAW,
    SOLUTION_SIGNALS,
    check_soak_seconds,
)
from .params import InstrumentTerms, Params
from .paths import repo_root
from .rest_scenarios import REST_MANEUVER_CASE, rest_then_maneuver
from .scenarios import SCENARIOS, Scenario, scenario_log
from .table import instrument_errors

ROOT = repo_root()  # the checkout (SINS_ROOT or the current directory when installed)
OUT = ROOT / "build" / "hil"
CANVM = ROOT / "tools" / "canvm" / "canvm.sh"
REPLAY = ROOT / "build" / "host" / "sins_replay"
# DBC scale of each solution signal (firmware/proto/sins.dbc, read by sim/protocol.py)
SCALE = protocol.solution_scales()


def calibration_draw() -> InstrumentTerms:
    """The instrument terms of a calibrated HIL run: issue 13 item 3's draw (offsets +-20 quanta,
    scale +-0.1 %), misalignment 3 mrad."""
    from .campaign import draw

    _, t = draw(1)
    t.gmis *= 3.0
    t.amis *= 3.0
    return t


def calibration_physical() -> Params:
    """The physical parameters of a calibrated HIL run, identified-like (issue 13): every gyro's H
    +1.3 % and every accelerometer's kd -0.7 % off the datasheet. The plant's instruments have
    them, the params file carries them, the rig sends them over CAL_*."""
    p = Params()
    p.H = p.H * 1.013
    p.kd = p.kd * 0.993
    return p


ALIGN_MANEUVER_S = 20.0  # the maneuver after the rest segment of the align runs


def scenario_of(name: str) -> Scenario:
    """SCENARIOS, or `rest-maneuver-<S>`: the parked, swaying vehicle of rest-sway for S s (the
    alignment window), then the maneuver (sim/rest_scenarios.py), Earth gravity and rotation."""
    if name in SCENARIOS:
        return SCENARIOS[name]
    rest_s = float(name.removeprefix("rest-maneuver-"))
    c = REST_MANEUVER_CASE
    return Scenario(name, rest_s + ALIGN_MANEUVER_S, 1000.0, c.env(),
                    lambda: rest_then_maneuver(rest_s),
                    f"{rest_s:g} s at rest (rest-sway) then the maneuver, for --align")


def initial_values(sc: Scenario) -> dict:
    """Launch point, initial attitude and velocity of a scenario, on the DBC's grid (SI, rad)."""
    traj = sc.make() if sc.make else None
    th, ps, ga = (
        (0.0, 0.0, 0.0) if traj is None else (float(x[0]) for x in traj.euler(np.zeros(1)))
    )
    v0 = [0.0, 0.0, 0.0] if traj is None else traj.velocity_launch(np.zeros(1))[0].tolist()
    e = sc.env
    g = protocol.on_grid  # the DBC's grid of each INIT_* signal
    return {
        "lat": g(float(np.radians(e.lat_deg)), "INIT_LATLON", "init_lat"),
        "lon": g(float(np.radians(e.lon_deg)), "INIT_LATLON", "init_lon"),
        "alt": g(e.alt_m, "INIT_ALT_AZ", "init_alt"),
        "azimuth": g(float(np.radians(e.az_deg)), "INIT_ALT_AZ", "init_azimuth"),
        "pitch": g(th, "INIT_ATT", "init_pitch"),
        "yaw": g(ps, "INIT_ATT", "init_yaw"),
        "roll": g(ga, "INIT_OPT", "init_roll"),
        "vel": [g(v, "INIT_VXY" if i < 2 else "INIT_VZ", f"init_v{'xyz'[i]}")
                for i, v in enumerate(v0)],
        "gravity": e.gravity,
        "rotation": e.rotation,
    }


@dataclass
class HilRun:
    name: str
    scenario: str
    mode: str
    rate_hz: float
    duration_s: float
    decimate: int = 1
    model: str = "dynamic"
    inject: bool = False
    # real time with the soak's fault plan (sim/hil_bus.py soak_plan), its frames paced by
    # tools/hil/canplay.c (a rate Python cannot hold in the VM)
    soak: bool = False
    log_formats: tuple[str, ...] = ()  # besides the candump -L .log: "asc", "blf"
    align_s: float = 0.0  # > 0: CMD ALIGN over the first align_s (sins_replay --align)
    # instruments with pickoff offsets, scale errors and misalignment (issue 13): the plant
    # simulates them, the rig sends their terms over CAL_* before INIT_APPLY, and the replay
    # it is compared with reads the same --params file
    calibration: bool = False

    @property
    def params(self) -> Path:
        return OUT / "runs" / f"{self.name}.params"

    @property
    def angles(self) -> Path:
        return OUT / "runs" / f"{self.name}_angles.csv"

    @property
    def result(self) -> Path:
        return OUT / "runs" / f"{self.name}.npz"

    def prepare(self) -> None:
        sc = scenario_of(self.scenario)
        errs, phys = None, None
        self.angles.parent.mkdir(parents=True, exist_ok=True)
        if self.calibration:
            terms, phys = calibration_draw(), calibration_physical()
            phys.write(self.params, terms)
            errs = instrument_errors(terms, 0.0, 4)
        log = scenario_log(sc, rate_hz=self.rate_hz, duration_s=self.duration_s, errors=errs,
                           params=phys)
        q = 2.0**-18  # what the sensor frames carry (the paper's laws are not quantised)
        log.beta, log.phi = np.round(log.beta / q) * q, np.round(log.phi / q) * q
        self.angles.parent.mkdir(parents=True, exist_ok=True)
        self.angles.write_text(angles_csv(log))
        init = {
            **initial_values(sc),
            "rate": self.rate_hz,
            "model": self.model,
            "mode": self.mode,
            "decimate": self.decimate,
            "build": "double",
            "inject": self.inject,
            "soak": self.soak,
            **({"params": str(self.params)} if self.calibration else {}),
            "align_s": self.align_s,
        }
        (OUT / "runs" / f"{self.name}_init.json").write_text(json.dumps(init))

    def command(self) -> str:
        d = OUT / "runs"
        return (
            f".venv/bin/python -m sim.hil_bus {d}/{self.name}_angles.csv "
            f"{d}/{self.name}_init.json {self.result} --log {OUT}/{self.name}.log"
            + "".join(f" {OUT}/{self.name}.{ext}" for ext in self.log_formats)
        )


def execute(runs: list[HilRun], extra: str = "", keep_going: bool = False,
            vm_timeout_s: float = 0.0) -> int:
    """All runs in one go on a CAN-capable kernel (the VM when this one has none); keep_going
    runs the rest after a failed run (its result file is then missing); vm_timeout_s raises the
    VM's CANVM_TIMEOUT (default 3600 s) to at least that."""
    script = OUT / "runs" / "run_all.sh"
    for r in runs:
        r.result.unlink(missing_ok=True)
    lines = [*([] if keep_going else ["set -e"]), *[r.command() for r in runs]]
    if extra:
        lines.append(extra)
    script.write_text("\n".join(lines) + "\n")
    env = dict(os.environ)
    if vm_timeout_s > float(env.get("CANVM_TIMEOUT", 3600)):
        env["CANVM_TIMEOUT"] = str(int(np.ceil(vm_timeout_s)))
    return subprocess.run(
        [str(CANVM), "--share", str(ROOT), "--", "sh", str(script)], cwd=ROOT, check=False,
        env=env).returncode


def load(run: HilRun) -> tuple[dict[str, np.ndarray], dict]:
    """The run's solutions for the samples sent (in real time the node goes on propagating
    after the plant's last sample until STOP: those rows are dropped and counted)."""
    z = np.load(run.result, allow_pickle=False)
    st = {**json.loads(str(z["stats"])), "latency_s": z["latency_s"]}
    keep = z["k"] < st["samples"] - 1
    per_sample = ("send_late_s", "skipped", "frame_k", "frame_bus_late_s", "frames_logged_vs_sent")
    sol = {k: z[k][keep] for k in z.files
           if k not in ("stats", "latency_s", "events", *per_sample)}
    st["send_late_s"] = z["send_late_s"] if "send_late_s" in z.files else np.zeros(st["samples"])
    st["skipped"] = z["skipped"] if "skipped" in z.files else np.zeros(st["samples"], bool)
    for key in ("frame_k", "frame_bus_late_s", "frames_logged_vs_sent"):
        st[key] = z[key] if key in z.files else np.zeros(0)
    ev = z["events"] if "events" in z.files else np.zeros((0, 3), dtype=np.int64)
    st["events"] = ev
    st["missing_samples"] = np.unique(ev[(ev[:, 0] == 1) & (ev[:, 1] < st["samples"]), 1])
    st["solutions"] = int(keep.sum())
    st["after_end"] = int((~keep).sum())
    return sol, st


def replay_quantised(
    run: HilRun, sc: Scenario, missing: np.ndarray | None = None,
    rejected: list[int] | None = None,
) -> dict[str, np.ndarray]:
    """sins_replay on the same samples, rounded to the DBC's resolution like the node's frames;
    the samples in `missing` (the node's NODE_EVENT list) replayed as missing rows."""
    i = json.loads((OUT / "runs" / f"{run.name}_init.json").read_text())
    opts = ["--angles-rad", "--vel", ",".join(repr(v) for v in i["vel"]),
            "--gravity", sc.env.gravity, "--earth-rotation", "on" if sc.env.rotation else "off"]
    for key in ("lat", "lon", "alt", "azimuth", "pitch", "yaw", "roll"):
        opts += [f"--{key}", repr(i[key])]
    if "params" in i:
        opts += ["--params", i["params"]]
    if i.get("align_s", 0.0) > 0.0:
        opts += ["--align", repr(i["align_s"])]
    res = subprocess.run(
        [str(REPLAY), "--model", run.model, "--full-precision", *opts],
        input=_with_missing(run.angles.read_text(), missing, rejected),
        capture_output=True,
        text=True,
        check=True,
    )
    if run.align_s > 0.0:
        (OUT / "runs" / f"{run.name}_replay_align.txt").write_text(res.stderr)
    sol = read_solution(res.stdout)
    return {s: np.round(sol[s] / SCALE[s]) * SCALE[s] for s in SOLUTION_SIGNALS}


# The rig sustains a rate when the plant puts at most this share of the samples on the bus after
# the node's deadline. On this project's machines the host itself stalls for up to 150 ms (a
# tight C loop sees it), which a 200 Hz stream cannot hide. This is a timing figure: reported,
# never a failure; what is checked is the node's handling of every such sample (named by an
# event, and the solution equal to sins_replay's given the same missing samples).
SENDER_LATE_MAX = 0.05


def sender_late(st: dict, rate_hz: float) -> np.ndarray:
    """Samples the plant put on the bus too late to count, or dropped as stale (a host stall on
    its side): its send lateness against its own schedule beyond NODE_RT_DELAY - 1 periods."""
    late = st["send_late_s"] > (NODE_RT_DELAY - 1) / rate_hz
    return np.flatnonzero(late | st["skipped"])


def host_explained(st: dict, rate_hz: float) -> set[int]:
    """The samples a host stall can take: sent late or dropped as stale by the plant, with a
    frame that crossed the bus after the node's deadline although found fresh (a stall between
    the check and the send), or whose frames the node saw arrive after the deadline (NODE_EVENT
    "late": on time on the bus, delivered late, the VM's vCPU stalled in between; the kernel
    stamps a frame when it is queued and hands it to the sockets after)."""
    out = set(sender_late(st, rate_hz).tolist())
    bus_late, fk = st["frame_bus_late_s"], st["frame_k"]
    if bus_late.size:
        out |= set(fk[bus_late > (NODE_RT_DELAY - 1) / rate_hz].tolist())
    ev = st["events"]
    if ev.size:
        out |= set(ev[ev[:, 0] == 2][:, 1].tolist())
    return out


def aliased_by_late_frames(st: dict, rate_hz: float) -> set[int]:
    """Samples a sensor frame the host put on the bus after the node's deadline can be taken
    for: the node names a frame's sample from its stamp (the latest tick before it plus
    NODE_RT_EARLY periods) and its 4-bit sequence number, so a frame of sample j stamped L
    periods late lands on j + 16 m for 16 m <= L + NODE_RT_EARLY."""
    bus_late, fk = st["frame_bus_late_s"], st["frame_k"]
    late = bus_late > (NODE_RT_DELAY - 1) / rate_hz
    out: set[int] = set()
    for j, lat in zip(fk[late].tolist(), bus_late[late].tolist(), strict=True):
        out.update(range(j + 16, j + int(lat * rate_hz) + NODE_RT_EARLY + 1, 16))
    return out


def realtime_checks(run: HilRun, sol: dict[str, np.ndarray], st: dict) -> dict:
    """What the node flagged missing against what the plant sent too late to count: every flag
    must be explained by a late send (a host stall on the plant's side), none by the bus."""
    lat = st["send_late_s"]
    late_k = sender_late(st, run.rate_hz)
    host = np.array(sorted(host_explained(st, run.rate_hz)), dtype=int)
    allowed = set((host[:, None] + np.array([-1, 0, 1])).ravel().tolist())
    flagged = sol["k"][(sol["node_flags"] & 1) != 0].tolist()
    missing_total = int(sol["missing_count"].max()) if sol["missing_count"].size else 0
    bus_late = st["frame_bus_late_s"]
    return {
        # frames that crossed the bus after the node's deadline although the plant had found
        # their sample fresh (a stall between its check and the send): the host's own faults,
        # which the node may count late, as duplicates, or take under an aliased sequence number
        "host_late_frames": int(np.count_nonzero(bus_late > (NODE_RT_DELAY - 1) / run.rate_hz)),
        "bus_late_max_ms": float(bus_late.max() * 1e3) if bus_late.size else 0.0,
        "sender_late_samples": int(late_k.size),
        "sender_late_max_ms": float(lat.max() * 1e3) if lat.size else 0.0,
        "unexplained_missing": len(set(flagged) - allowed),
        "missing_total": missing_total,
        "sustained": bool(late_k.size <= SENDER_LATE_MAX * lat.size),
    }


def run_ok(row: dict) -> bool:
    """Nothing lost. Lockstep: the same numbers as sins_replay. Real time: every missing sample
    named by a NODE_EVENT and explained by a late send, and the accuracy of sins_replay given
    the same missing samples (bit for bit unless a frame delayed past 8 samples aliased;
    reported). How many samples the host sent late (`sustained`) is reported, not checked."""
    if row["lost"] or not row["stop_acked"] or row.get("incomplete_sets", 0):
        return False
    if "align_status" in row and not (row["align_status"] == 0 and row["align_modes_ok"]
                                      and row["align_heading_vs_replay_deg"] < 1e-3):
        return False
    if row["mode"] != "realtime":
        return (row["node_flag_missing"] == 0 and row.get("late_count", 0) == 0
                and row["max_diff_vs_replay_lsb"] == 0)
    rep = row.get("replay_pos_err_end_m")
    accurate = rep is None or row["pos_err_end_m"] <= max(2 * rep, rep + 0.05)
    return (row["unexplained_missing"] == 0 and accurate
            and row["missing_events"] == row["missing_total"]
            and row["missing_total"] <= row["sender_late_samples"])


def _with_missing(csv: str, missing: np.ndarray | None, rejected: list[int] | None = None) -> str:
    """The angle log as the node had it: missing samples as 't,,,,,,' rows, and the soak's
    out-of-range samples with their beta_x as sent."""
    if (missing is None or missing.size == 0) and not rejected:
        return csv
    lines = csv.splitlines()
    for k in rejected or []:
        f = lines[k + 1].split(",")
        f[1] = repr(OUT_OF_RANGE_RAW / 2**18)  # what the frame carried
        lines[k + 1] = ",".join(f)
    for k in (missing if missing is not None else np.zeros(0, int)).tolist():
        if 0 <= k + 1 < len(lines):
            lines[k + 1] = lines[k + 1].split(",", 1)[0] + ",,,,,,"
    return "\n".join(lines) + "\n"


def align_checks(run: HilRun, sol: dict[str, np.ndarray], st: dict) -> dict:
    """The node's ALIGN_* result against sins_replay --align's line, and its modes: ALIGNING
    (nav_mode 2) up to the window's last sample, NAVIGATING from it."""
    line = (OUT / "runs" / f"{run.name}_replay_align.txt").read_text().strip()
    a = st.get("align", {})
    k_end = round(run.align_s * run.rate_hz)
    k = sol["k"].astype(int)
    mode = sol["nav_mode"].astype(int)
    heading = float(line.split("heading ")[1].split()[0]) if "heading " in line else float("nan")
    return {
        "align_line": line,
        "align_status": int(a.get("align_status", -1)),
        "align_heading_deg": float(np.degrees(a.get("align_heading_out", float("nan")))),
        "align_heading_vs_replay_deg": abs(float(np.degrees(a.get("align_heading_out", 0.0)))
                                           - heading),
        "align_modes_ok": bool(np.all(mode[k < k_end] == 2) and np.all(mode[k >= k_end] == 1)),
    }


def evaluate(run: HilRun) -> dict:
    sc = scenario_of(run.scenario)
    sol, st = load(run)
    lat = st["latency_s"]
    row = {
        "run": run.name,
        "scenario": run.scenario,
        "mode": run.mode,
        "rate_hz": run.rate_hz,
        "samples": st["samples"],
        "frames_sent": st["frames_sent"],
        "solutions": st["solutions"],
        "lost": st["solutions_expected"] - st["solutions"],
        "missed_deadlines": st["missed_deadlines"],
        "latency_p50_ms": float(np.percentile(lat, 50) * 1e3) if lat.size else float("nan"),
        "latency_p99_ms": float(np.percentile(lat, 99) * 1e3) if lat.size else float("nan"),
        "latency_max_ms": float(lat.max() * 1e3) if lat.size else float("nan"),
        "node_flag_missing": int(np.count_nonzero(sol["node_flags"] & 1)),
        "incomplete_sets": st.get("incomplete_sets", 0),
        "kernel_backlog_drops": st.get("kernel_backlog_drops", 0),
        "injected": st.get("injected", {}),
        "stop_acked": st.get("stop_result", 0) == 0,
        "acks": st.get("acks", []),
        "saturation": st.get("saturation", {}),
        "break_events": st.get("break_events", 0),
        **{k: int(v) for k, v in st["health"].items()},
    }
    missing = st["missing_samples"]
    if run.mode == "realtime":
        row.update(realtime_checks(run, sol, st))
        # missing_count of the last set sent counts the samples up to its k + 1
        last = int(sol["k"].max()) + 1 if sol["k"].size else -1
        row["missing_events"] = int(np.count_nonzero(missing <= last))
    k = sol["k"].astype(int)
    inj = st.get("injected", {})
    rep = replay_quantised(run, sc, missing, inj.get("rejected_samples"))
    diff = max(float(np.abs(sol[s] - rep[s][k]).max() / SCALE[s]) for s in SOLUTION_SIGNALS)
    row["max_diff_vs_replay_lsb"] = diff
    if run.align_s > 0.0:
        row.update(align_checks(run, sol, st))
    if sc.make is not None:
        e = errors(sol, sc.make(), sc.env)
        rep_sol = {s: rep[s][k] for s in SOLUTION_SIGNALS}  # the same rows as the node's
        rep_sol["t"], rep_sol["status"] = sol["t"], np.zeros(k.size)
        e_rep = errors(rep_sol, sc.make(), sc.env)
        row.update(
            pos_err_end_m=e.pos_err_end_m,
            att_err_max_deg=e.att_err_max_deg,
            replay_pos_err_end_m=e_rep.pos_err_end_m,
        )
        if missing.size:  # what the replay gives with every sample: the cost of the late ones
            clean = replay_quantised(run, sc)
            c_sol = {s: clean[s][k] for s in SOLUTION_SIGNALS}
            c_sol["t"], c_sol["status"] = sol["t"], np.zeros(k.size)
            row["replay_all_samples_pos_err_end_m"] = errors(c_sol, sc.make(), sc.env).pos_err_end_m
    if run.soak and sc.make is not None:
        # a clean run on this host misses what the host's stalls took (the node's missing
        # samples that were not injected): the soak's faults are judged against that
        host_missing = np.setdiff1d(missing, np.array(inj.get("missing_samples", []), dtype=int))
        hm = replay_quantised(run, sc, host_missing)
        h_sol = {s: hm[s][k] for s in SOLUTION_SIGNALS}
        h_sol["t"], h_sol["status"] = sol["t"], np.zeros(k.size)
        row["replay_host_missing_pos_err_end_m"] = errors(h_sol, sc.make(), sc.env).pos_err_end_m
        row["host_missing_samples"] = int(host_missing.size)
    if run.soak:
        row.update(soak_checks(run, sol, st, row))
    return row


def soak_checks(run: HilRun, sol: dict[str, np.ndarray], st: dict, row: dict) -> dict:
    """Injected against counted, side by side; flags up during each silence and down after."""
    inj = st["injected"]
    counted = {key: row.get(key, 0) for key in
               ("dup_count", "dlc_count", "unknown_count", "refused_count", "rejected_count")}
    host = row.get("host_late_frames", 0)
    # exact, but for what the host's own late frames (measured on the bus) can add to the dup
    # count (a frame delayed 16 samples aliases onto a later one); none when there were none
    exact = {key: inj[key] == counted[key] for key in counted}
    exact["dup_count"] = inj["dup_count"] <= counted["dup_count"] <= inj["dup_count"] + host
    want = set(inj["missing_samples"])
    got = set(st["missing_samples"].tolist())
    late_k = host_explained(st, run.rate_hz)
    k, flagged = sol["k"], (sol["node_flags"] & 1) != 0
    near = set()
    for j in got:
        near.update((j - 1, j, j + 1))
    up = down = True
    for a, b in inj["silences"]:
        inside = (k >= a) & (k < b)
        up &= bool(flagged[inside].all()) and bool(inside.any())
        after = (k >= b + 2) & (k < b + 2 + int(run.rate_hz))
        clear = np.array([kk not in near for kk in k[after]], dtype=bool)
        down &= not bool(flagged[after][clear].any())
    # an out-of-range sample j: SINS_ST_INPUT_REJECTED on the solutions whose window holds it
    # (j-1..j+1, those of them the decimation sends), clear again from j+2 on
    status = sol["status"].astype(int)
    rej = set(inj.get("rejected_samples", []))
    rej_up = rej_down = True
    for j in rej:
        win = (k >= j - 1) & (k <= j + 1)
        rej_up &= bool(((status[win] & 16) != 0).all())
        after = (k >= j + 2) & (k <= j + 6)
        quiet = np.array([not any(abs(int(kk) - r2) <= 1 for r2 in rej) for kk in k[after]],
                         dtype=bool)
        rej_down &= not bool(((status[after][quiet] & 16) != 0).any())
    return {
        "soak_flags_up_when_rejected": rej_up,
        "soak_flags_down_after_rejected": rej_down,
        "soak_injected": {**{key: inj[key] for key in counted}, "missing": len(want),
                          "dropped_frames": inj["dropped_frames"], "reordered": inj["reordered"],
                          "silences": len(inj["silences"])},
        "soak_counted": {**counted, "missing": len(got)},
        "soak_counts_exact": all(exact.values()),
        "soak_host_late_frames": host,
        # an injected gap a frame can fill: one the host put on the bus late, stamped so late
        # that its 4-bit sequence number names a later sample (measured, never assumed)
        "soak_missing_injected_all_seen": (want - got) <= aliased_by_late_frames(st, run.rate_hz),
        "soak_missing_extra_explained": (got - want) <= late_k,
        "soak_flags_up_in_silence": up,
        "soak_flags_down_after": down,
        "soak_nonfinite": int(np.count_nonzero(sol["status"].astype(int) & 128)),
    }


def plots(runs: list[HilRun], out: Path) -> list[Path]:
    """Latency distribution of every run, and position error against time where there is truth."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .evaluate import error_series

    files = []
    fig, ax = plt.subplots(figsize=(7, 4))
    for r in runs:
        _, st = load(r)
        lat = st["latency_s"] * 1e3
        if lat.size:
            ax.hist(lat, bins=np.logspace(-1, 3, 80), histtype="step", label=r.name)
    ax.set(xscale="log", xlabel="latency, ms", ylabel="solutions",
           title="Last frame of sample k+1 -> first frame of the solution for k")
    ax.legend()
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    files.append(out / "latency.png")
    fig.savefig(files[-1], dpi=100)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 4))
    for r in runs:
        sc = scenario_of(r.scenario)
        if sc.make is None:
            continue
        sol, _ = load(r)
        e = error_series(sol, sc.make(), sc.env)
        ax.semilogy(e["t"], np.maximum(e["pos"], 1e-6), label=f"{r.name} ({r.rate_hz:g} Hz)")
    ax.set(xlabel="t, s", ylabel="position error, m", title="HIL: position error against truth")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    files.append(out / "position_error.png")
    fig.savefig(files[-1], dpi=100)
    plt.close(fig)
    return files


def report(rows: list[dict], path: Path, figures: list[Path] | None = None,
           where: str = "") -> str:
    cols = [
        "run",
        "mode",
        "rate_hz",
        "samples",
        "solutions",
        "lost",
        "missed_deadlines",
        "latency_p50_ms",
        "latency_p99_ms",
        "latency_max_ms",
        "max_diff_vs_replay_lsb",
        "pos_err_end_m",
        "replay_pos_err_end_m",
        "att_err_max_deg",
        "dup_count",
        "ooo_count",
        "dlc_count",
        "unknown_count",
        "late_count",
        "rejected_count",
        "refused_count",
        "overrun_count",
        "kernel_backlog_drops",
        "node_flag_missing",
        "sender_late_samples",
        "sender_late_max_ms",
        "missing_total",
        "missing_events",
        "unexplained_missing",
        "replay_all_samples_pos_err_end_m",
    ]
    fmt = lambda v: f"{v:.4g}" if isinstance(v, float) else str(v)  # noqa: E731
    lines = [
        "# HIL report",
        "",
        "The node (`build/host/sins_node`, double) on real SocketCAN (vcan0), fed by the plant "
        "through python-can. Latency: from the plant's send of the last frame of sample k+1 "
        "(the central differences need it) to the first frame of the solution for k. "
        "`max_diff_vs_replay_lsb`: largest difference from `sins_replay` on the same samples, "
        "in units of the DBC resolution. Real time: `sender_late_samples` are samples the plant "
        "put on the bus after the node's deadline (NODE_RT_DELAY periods; a host stall on the "
        "plant's side); every sample the node flags missing must be one of them "
        "(`unexplained_missing` = 0) and named by a NODE_EVENT frame (`missing_events`); the "
        "replay then runs with the same samples missing, so `max_diff_vs_replay_lsb` = 0 holds in "
        "real time too. A rate is sustained when at most 5% are late. `probe_*` "
        "rows are the 10 s probes that choose the real-time rate.",
        "",
        f"Bus: {where or 'not recorded'}.",
        "",
        "| " + " | ".join(cols) + " |",
        "|" + "---|" * len(cols),
    ]
    for r in rows:
        lines.append("| " + " | ".join(fmt(r.get(c, "")) for c in cols) + " |")
    for r in rows:
        if "align_line" in r:  # issue 14: CMD ALIGN, then the maneuver
            lines += ["", f"Self-alignment (`{r['run']}`): `sins_replay --align`: "
                      f"`{r['align_line']}`; the node's ALIGN_RESULT status {r['align_status']} "
                      f"(0 ok), heading {r['align_heading_deg']:.4f} deg; nav_mode ALIGNING to "
                      f"the window's end, NAVIGATING from it: {r['align_modes_ok']}."]
    lines += ["", "Bus logs (`candump -L` format): " + ", ".join(f"`{r['run']}.log`" for r in rows)]
    lines += [""] + [f"![{f.stem}]({f.name})" for f in figures or []]
    text = "\n".join(lines) + "\n"
    path.write_text(text)
    return text


PROBE_RATES = (1000.0, 500.0, 250.0, 200.0)


def probe_runs(rates: tuple[float, ...] = PROBE_RATES, seconds: float = 10.0) -> list[HilRun]:
    return [HilRun(f"probe_{int(r)}", "maneuver", "realtime", r, seconds, decimate=5)
            for r in rates]


def long_run_rate(rows: list[dict], floor_hz: float) -> float:
    """The 60 s run's rate: the highest probe that passed with at most 1% of its samples sent
    late (a margin for a run six times longer), never below floor_hz (the issue's floor: the
    run is made at it even when the host's stalls made every probe late)."""
    calm = [r["rate_hz"] for r in rows
            if run_ok(r) and r["sender_late_samples"] <= 0.01 * r["samples"]]
    return max([floor_hz, *calm])


def probe_table(runs: list[HilRun], native: bool) -> tuple[float, list[dict]]:
    """Evaluates real-time probe runs; returns the highest rate that passed with at most
    SENDER_LATE_MAX of its samples sent late (0 if none)."""
    print(f"{'rate_hz':>8} {'lost':>5} {'sent_late':>9} {'missing':>8} {'unexplained':>11} "
          f"{'p50_ms':>8} {'p99_ms':>8} {'max_ms':>8} {'ok':>3} {'sustained':>9}   "
          f"({'native vcan' if native else 'inside the TCG VM'})")
    best, rows = 0.0, []
    for r in runs:
        if not r.result.exists():
            print(f"{r.rate_hz:8g}  the run failed (no result)")
            continue
        e = evaluate(r)
        rows.append(e)
        ok = run_ok(e)
        best = max(best, r.rate_hz) if ok and e["sustained"] else best
        print(f"{r.rate_hz:8g} {e['lost']:5d} {e['sender_late_samples']:9d} "
              f"{e['missing_total']:8d} {e['unexplained_missing']:11d} "
              f"{e['latency_p50_ms']:8.2f} {e['latency_p99_ms']:8.2f} {e['latency_max_ms']:8.2f} "
              f"{'yes' if ok else 'no':>3} {'yes' if e['sustained'] else 'no':>9}")
    print(f"highest sustained real-time rate: {best:g} Hz")
    return best, rows


def bench(native: bool, rates: tuple[float, ...] = PROBE_RATES) -> int:
    """Real-time runs of 10 s at each rate; the highest that passes is the sustained rate."""
    runs = probe_runs(rates)
    for r in runs:
        r.prepare()
    execute(runs, keep_going=True)
    probe_table(runs, native)
    return 0


def failures(rows: list[dict]) -> list[str]:
    bad = []
    for r in rows:
        if not run_ok(r):
            bad.append(f"{r['run']}: {r['lost']} solutions lost, {r['node_flag_missing']} flagged "
                       f"missing ({r.get('unexplained_missing', '-')} not explained by a late "
                       f"send), {r.get('late_count', 0)} frames late, STOP acked "
                       f"{r['stop_acked']}, sent late {r.get('sender_late_samples', 0)}")
        if "align_status" in r and not (r["align_status"] == 0 and r["align_modes_ok"]):
            bad.append(f"{r['run']}: alignment status {r['align_status']} (0 ok), modes "
                       f"ALIGNING then NAVIGATING {r['align_modes_ok']}; {r['align_line']}")
        if r["mode"] == "lockstep" and r["max_diff_vs_replay_lsb"] > 0:
            bad.append(f"{r['run']}: differs from sins_replay by {r['max_diff_vs_replay_lsb']} LSB")
        rep = r.get("replay_pos_err_end_m")
        if rep is not None and r["pos_err_end_m"] > max(2 * rep, rep + 0.05):
            bad.append(f"{r['run']}: position error {r['pos_err_end_m']:.3g} m against the "
                       f"replay's {rep:.3g} m")
    return bad


def soak_ok(r: dict) -> list[str]:
    """What fails a soak run."""
    bad = []
    if r["lost"] or r.get("incomplete_sets", 0) or not r["stop_acked"]:
        bad.append(f"{r['lost']} solution sets lost, STOP acked {r['stop_acked']}")
    for key in ("soak_counts_exact", "soak_missing_injected_all_seen",
                "soak_missing_extra_explained", "soak_flags_up_in_silence",
                "soak_flags_down_after", "soak_flags_up_when_rejected",
                "soak_flags_down_after_rejected"):
        if not r[key]:
            bad.append(key)
    if r.get("saturation", {}).get("mismatched", 0):
        bad.append(f"{r['saturation']['mismatched']} solution sets flagged saturated iff not "
                   "at a limit")
    if r["soak_nonfinite"]:
        bad.append(f"{r['soak_nonfinite']} non-finite solutions")
    if r["max_diff_vs_replay_lsb"] > 0 and r["host_late_frames"] == 0:
        # with no frame late on the bus the node has exactly the replay's samples
        bad.append(f"differs from sins_replay on the same samples by "
                   f"{r['max_diff_vs_replay_lsb']} LSB")
    # a clean run on this host: every sample but those the host's stalls took
    clean = r.get("replay_host_missing_pos_err_end_m",
                  r.get("replay_all_samples_pos_err_end_m", r["replay_pos_err_end_m"]))
    if r["pos_err_end_m"] > max(2 * clean, clean + 0.05):
        bad.append(f"position error {r['pos_err_end_m']:.3g} m against a clean run's {clean:.3g} m")
    return bad


def soak_table(r: dict) -> str:
    inj, cnt = r["soak_injected"], r["soak_counted"]
    lines = [f"soak: {r['samples']} samples at {r['rate_hz']:g} Hz in real time",
             f"{'fault':>16} {'injected':>9} {'counted':>8}"]
    for key, name in (("missing", "missing samples"), ("dup_count", "duplicates"),
                      ("dlc_count", "wrong DLC"), ("unknown_count", "unknown IDs"),
                      ("rejected_count", "out of range"), ("refused_count", "refused cmds")):
        lines.append(f"{name:>16} {inj[key]:9d} {cnt[key]:8d}")
    lines.append(f"dropped frames {inj['dropped_frames']}, reorderings {inj['reordered']} "
                 f"(absorbed), silences {inj['silences']} x 200 ms; extra missing samples (host "
                 f"stalls on the plant's side, each sent late) {cnt['missing'] - inj['missing']}")
    lines.append(f"solution sets {r['solutions']} of {r['solutions'] + r['lost']}, incomplete "
                 f"{r.get('incomplete_sets', 0)}; frames the kernel dropped from its receive "
                 f"backlog: {r.get('kernel_backlog_drops', 0)}")
    lines.append(f"frames the host's stalls put on the bus after the node's deadline: "
                 f"{r['host_late_frames']} (latest {r['bus_late_max_ms']:.0f} ms); largest "
                 f"difference from sins_replay on the node's samples: "
                 f"{r['max_diff_vs_replay_lsb']:g} LSB")
    yes = {True: "yes", False: "NO"}
    lines.append(f"flags up in every silence {yes[r['soak_flags_up_in_silence']]}, down after "
                 f"{yes[r['soak_flags_down_after']]}; up at every out-of-range sample "
                 f"{yes[r['soak_flags_up_when_rejected']]}, down after "
                 f"{yes[r['soak_flags_down_after_rejected']]}; non-finite values on the bus "
                 f"{r['soak_nonfinite']}; overruns {r.get('overrun_count', 0)}, late frames "
                 f"{r.get('late_count', 0)}; solution latency p50 {r['latency_p50_ms']:.2f} ms, "
                 f"p99 {r['latency_p99_ms']:.1f} ms, max {r['latency_max_ms']:.0f} ms")
    lines.append(f"position error {r['pos_err_end_m']:.4g} m; clean run on this host (missing "
                 f"only the {r.get('host_missing_samples', 0)} samples its stalls took) "
                 f"{r.get('replay_host_missing_pos_err_end_m', float('nan')):.4g} m; with every "
                 f"sample {r.get('replay_all_samples_pos_err_end_m', float('nan')):.4g} m; "
                 f"replay of the node's samples {r['replay_pos_err_end_m']:.4g} m")
    return "\n".join(lines)


def soak(seconds: float, rate: float, scenario: str = "cruise") -> int:
    """The fault-injection soak. Its vehicle must stay inside the DBC's position range (+-2000
    km) for the whole run and move slowly enough that a 200 ms blackout (held rates) costs less
    than the quantum's own drift: the cruise (10 min). In the 1 rad/s maneuver one blackout
    costs ~100 m by physics alone; the ascent lasts 120 s (all measured with sins_replay)."""
    run = HilRun("soak", scenario, "realtime", rate, seconds, decimate=5, soak=True)
    run.prepare()
    # the VM's job: boot, the schedule, the run itself, STOP (a soak past the default 3600 s
    # timeout was killed)
    if execute([run], vm_timeout_s=1.25 * seconds + 900.0) != 0:
        print("soak: the bus run failed", file=sys.stderr)
        return 1
    r = evaluate(run)
    bad = soak_ok(r)
    text = soak_table(r) + ("\nsoak: FAILED:\n  " + "\n  ".join(bad) if bad else "\nsoak: PASSED")
    print(text)
    (OUT / "soak.md").write_text("# Soak\n\n```\n" + text + "\n```\n")
    return 1 if bad else 0


def host_mem_mb() -> float:
    """This host's available memory in MB (MemAvailable), for a soak on its own vcan0."""
    for line in Path("/proc/meminfo").read_text().splitlines():
        if line.startswith("MemAvailable:"):
            return int(line.split()[1]) / 1024
    return 2048.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    ap.add_argument("--quick", action="store_true", help="short runs (the test suite)")
    ap.add_argument(
        "--realtime-rate",
        type=float,
        default=0.0,
        help="real-time rate, Hz (default: the highest that passes a 10 s probe)",
    )
    ap.add_argument("--bus-formats", nargs="*", default=[], choices=["asc", "blf"],
                    help="also write the bus logs in these formats (python-can's writers)")
    ap.add_argument("--evaluate-only", action="store_true", help="reuse the last bus runs")
    ap.add_argument("--bench", action="store_true", help="latency and sustained real-time rate")
    ap.add_argument("--bench-rates", type=float, nargs="+", help="rates for --bench, Hz")
    ap.add_argument("--soak", type=float, metavar="SECONDS",
                    help="fault-injection soak in real time (at --realtime-rate, default 1000 Hz)")
    ap.add_argument("--soak-scenario", default="cruise", choices=sorted(SCENARIOS),
                    help="the soak's vehicle (default: cruise, 600 s)")
    args = ap.parse_args()
    native = subprocess.run(["ip", "link", "show", "vcan0"], capture_output=True).returncode == 0
    if args.bench:
        return bench(native, *([tuple(args.bench_rates)] if args.bench_rates else []))
    if args.soak is not None:
        rate = args.realtime_rate or 1000.0
        try:  # before anything runs: memory of the VM (or of this host with vcan0)
            check_soak_seconds(args.soak, rate, host_mem_mb() if native
                               else float(os.environ.get("CANVM_MEM", 2048)))
        except ValueError as e:
            print(f"hil: soak refused: {e}", file=sys.stderr)
            return 2
        return soak(args.soak, rate, args.soak_scenario)
    dur = 5.0 if args.quick else 60.0
    align_s = 10.0 if args.quick else 60.0  # issue 14: align 60 s at rest, then the maneuver
    fixed = [
        HilRun("maneuver_lockstep", "maneuver", "lockstep", 1000.0, 5.0 if args.quick else 20.0),
        HilRun("paper_lockstep", "paper", "lockstep", 1000.0, 2.0 if args.quick else 10.0),
        HilRun("align_lockstep", f"rest-maneuver-{align_s:g}", "lockstep", 1000.0,
               align_s + (5.0 if args.quick else ALIGN_MANEUVER_S), align_s=align_s),
    ]
    probes = [] if args.realtime_rate else probe_runs(
        PROBE_RATES if native else PROBE_RATES[1:], 5.0 if args.quick else 10.0)
    for r in fixed + probes:
        r.log_formats = tuple(args.bus_formats) if r in fixed else ()
        if not args.evaluate_only:
            r.prepare()
    where = "vcan0" if native else "vcan0 inside the CAN VM (this kernel has no CAN)"
    print(f"hil: lockstep runs and real-time probes on {where}", flush=True)
    if not args.evaluate_only and execute(fixed + probes, keep_going=True) != 0:
        print("hil: the bus runs failed", file=sys.stderr)
        return 1
    missing = [r.name for r in fixed if not r.result.exists()]
    if missing:
        print(f"hil: FAILED: no result from {', '.join(missing)}", file=sys.stderr)
        return 1
    rt, probe_rows = args.realtime_rate, []
    if probes:
        _, probe_rows = probe_table(probes, native)
        rt = long_run_rate(probe_rows, 1000.0 if native else 200.0)
    runs = [fixed[0], HilRun("maneuver_realtime", "maneuver", "realtime", rt, dur, decimate=10),
            fixed[1], fixed[2]]
    runs[1].log_formats = tuple(args.bus_formats)
    print(f"hil: real time at {rt:g} Hz for {dur:g} s", flush=True)
    if not args.evaluate_only:
        runs[1].prepare()
        if execute([runs[1]]) != 0:
            print("hil: the real-time run failed", file=sys.stderr)
            return 1
    rows = [evaluate(r) for r in runs]
    print(report(rows + probe_rows, OUT / "report.md", plots(runs, OUT),
                 where="native vcan0" if native else "vcan0 inside the TCG VM (no CAN here)"))
    bad = failures(rows)
    if bad:
        print("hil: FAILED:\n  " + "\n  ".join(bad), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
