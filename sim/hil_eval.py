"""The HIL runs judged: the node's solutions against sins_replay on the same samples and against
truth; in real time every missing sample explained by the host (a late send, a late delivery);
the soak's faults counted as injected (sim/hil_faults.py)."""

from __future__ import annotations

import json
import subprocess

import numpy as np

from . import protocol
from .csvio import read_solution
from .evaluate import errors
from .hil_bus import NODE_RT_DELAY, NODE_RT_EARLY, OUT_OF_RANGE_RAW, SOLUTION_SIGNALS
from .hil_faults import SOAK_FAULTS
from .hil_runs import OUT, REPLAY, HilRun, load, scenario_of
from .scenarios import Scenario

# DBC scale of each solution signal (firmware/proto/sins.dbc, read by sim/protocol.py)
SCALE = protocol.solution_scales()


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
    """What the node flagged missing against what the plant sent too late to count and what
    its fault plan took away (the soak's dropped frames and silences): every flag must be
    explained by one of them (a host stall on the plant's side, an injected fault), none by
    the bus. The soak's verdict (soak_ok) checks the same figure."""
    lat = st["send_late_s"]
    late_k = sender_late(st, run.rate_hz)
    host = np.array(sorted(host_explained(st, run.rate_hz)), dtype=int)
    # the injected missing samples explain their flags too: without them the soak reported 649
    # unexplained flagged sets while its own checks passed
    planned = np.asarray(st.get("injected", {}).get("missing_samples", []), dtype=int)
    explained = np.union1d(host, planned)
    allowed = set((explained[:, None] + np.array([-1, 0, 1])).ravel().tolist())
    flagged = sol["k"][(sol["node_flags"] & 1) != 0].tolist()
    missing_total = int(sol["missing_count"].max()) if sol["missing_count"].size else 0
    bus_late = st["frame_bus_late_s"]
    return {
        # frames that crossed the bus after the node's deadline although the plant had found
        # their sample fresh (a stall between its check and the send): the host's own faults,
        # which the node may count late, as duplicates, or take under an aliased sequence number
        "host_late_frames": int(np.count_nonzero(bus_late > (NODE_RT_DELAY - 1) / run.rate_hz)),
        # samples a frame that far late can be taken for (16 or more periods on, by its 4-bit
        # sequence number: NODE_RT_EARLY + lateness >= 16): the sender broke the protocol's
        # contract (sins_node.h: a stale sample must be dropped, not sent), the node cannot
        # tell, and its solution there carries another sample's angles
        "aliased_samples": len(aliased_by_late_frames(st, run.rate_hz)),
        "bus_late_max_ms": float(bus_late.max() * 1e3) if bus_late.size else 0.0,
        "sender_late_samples": int(late_k.size),
        # every sample a host stall can take (sent late, dropped as stale, a frame late on the
        # bus, or delivered to the node after its deadline): the node's missing samples are at
        # most these, however loaded the host (a parallel lane, other jobs)
        "host_explained_samples": int(host.size),
        "sender_late_max_ms": float(lat.max() * 1e3) if lat.size else 0.0,
        "unexplained_missing": len(set(flagged) - allowed),
        "missing_total": missing_total,
        "sustained": bool(late_k.size <= SENDER_LATE_MAX * lat.size),
    }


def run_ok(row: dict) -> bool:
    """Nothing lost. Lockstep: the same numbers as sins_replay. Real time: every missing sample
    named by a NODE_EVENT and explained by the host (a late send, a late delivery), and the
    accuracy of sins_replay given the same missing samples (bit for bit unless a frame delayed
    past 8 samples aliased; reported). How many samples the host sent late (`sustained`) is
    reported, not checked."""
    if row["lost"] or not row["stop_acked"] or row.get("incomplete_sets", 0):
        return False
    if "align_status" in row and not (row["align_status"] == 0 and row["align_modes_ok"]
                                      and row["align_heading_vs_replay_deg"] < 1e-3):
        return False
    if row["mode"] != "realtime":
        return (row["node_flag_missing"] == 0 and row.get("late_count", 0) == 0
                and row["max_diff_vs_replay_lsb"] == 0)
    rep = row.get("replay_pos_err_end_m")
    # not judged when the host put a frame on the bus so late that it aliases onto a later
    # sample (`aliased_samples`, reported): the replay cannot know which angles the node took
    accurate = (rep is None or row.get("aliased_samples", 0) > 0
                or row["pos_err_end_m"] <= max(2 * rep, rep + 0.05))
    return (row["unexplained_missing"] == 0 and accurate
            and row["missing_events"] == row["missing_total"]
            and row["missing_total"] <= row["host_explained_samples"])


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
        "send_late_p99_ms": st.get("send_lateness_ms", [0.0] * 3)[1],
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
    # the HEALTH counters SOAK_FAULTS' faults must raise (sim/hil_faults.py), each as injected
    counted = {key: row.get(key, 0) for key in SOAK_FAULTS.counters()}
    host = row.get("host_late_frames", 0)
    # exact, but for what the host's own late frames (measured on the bus) can add to the dup
    # count (a frame delayed 16 samples aliases onto a later one), and the injected duplicates
    # of a sample the node reported late (NODE_EVENT "late": a stalled vCPU handed it the
    # sample's frames after its deadline, and it counts such a duplicate late instead: in a
    # 60 s soak sample 5734's gyro, accel and duplicate all came late, 552 counted of 553).
    # Every late frame as the allowance let a node that counts no duplicate pass under load.
    exact = {key: inj[key] == counted[key] for key in counted}
    ev = st["events"]
    late_samples = set(ev[ev[:, 0] == 2][:, 1].tolist()) if ev.size else set()
    dup_late = sum(1 for j in inj.get("dup_samples", []) if j in late_samples)
    exact["dup_count"] = (inj["dup_count"] - dup_late <= counted["dup_count"]
                          <= inj["dup_count"] + host)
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
    if r.get("unexplained_missing", 0):  # flagged sets neither the host nor the plan explains
        bad.append(f"{r['unexplained_missing']} solution sets flagged missing, not explained by "
                   "a host stall or an injected fault")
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
