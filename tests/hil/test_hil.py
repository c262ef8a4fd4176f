"""HIL over real SocketCAN (vcan0 here, or inside the CAN VM of tools/canvm): the node against
the plant through python-can. One VM session runs every bus run; the checks run on the host."""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from sim.hil import (
    OUT,
    PROBE_RATES,
    REALTIME_HZ,
    SENDER_LATE_MAX,
    HilRun,
    evaluate,
    execute,
    probe_runs,
    probe_table,
    run_ok,
    soak_ok,
    soak_table,
)
from sim.hil_bus import ENTRY, NODE, PLAYER, REC, SATURATION_HOLD

NATIVE = subprocess.run(["ip", "link", "show", "vcan0"], capture_output=True).returncode == 0
# the real-time runs are paced by tools/hil/canplay.c: 1 kHz (the goal) in the VM too
RT_MIN = REALTIME_HZ
RUNS = [HilRun("t_lockstep", "maneuver", "lockstep", 1000.0, 3.0, log_formats=("asc", "blf")),
        HilRun("t_faults", "maneuver", "lockstep", 1000.0, 3.0, inject=True),
        HilRun("t_paper", "paper", "lockstep", 1000.0, 1.0),
        HilRun("t_calib", "maneuver", "lockstep", 1000.0, 3.0, calibration=True),
        # issue 14: CMD ALIGN over 10 s at rest (swaying), then 3 s of the maneuver in lockstep
        # (`make hil`: 60 s and 20 s)
        HilRun("t_align", "rest-maneuver-10", "lockstep", 1000.0, 13.0, align_s=10.0)]
PROBES = probe_runs(PROBE_RATES, 10.0)  # 4000, 2000, 1000 Hz: the highest sustained, reported
# The fault-injection soak of the hardening issue, 60 s of the ascent (`make soak`: 600 s of the
# cruise), at 1 kHz: its frames paced by tools/hil/canplay.c, which holds 1 kHz in the VM
SOAK = HilRun("t_soak", "ascent", "realtime", 1000.0, 60.0, decimate=5, soak=True)
REALTIME = HilRun("t_realtime", "maneuver", "realtime", RT_MIN, 60.0, decimate=10)
# After the runs of session 1: the node with vcan0 taken down under it (a CAN read error) must
# exit non-zero naming the cause; it once exited 0. Killed after 5 s if it does not exit.
READ_ERROR = (f"{NODE['double']} --if vcan0 2> {OUT}/read_error.err & pid=$!; sleep 1; "
              f"ip link set vcan0 down; ( sleep 5; kill $pid 2>/dev/null ) & wait $pid; "
              f"echo $? > {OUT}/read_error.rc; ip link set vcan0 up")


# canplay's anchor with a schedule that starts late (its first entry at ANCHOR_T_US): the t0
# marker of its log is the kernel's stamp of that first frame less ANCHOR_T_US, exactly
ANCHOR_T_US = (50000, 60000, 70000)
ANCHOR = [OUT / f"anchor.{x}" for x in ("sch", "sent", "rec", "err")]
ANCHOR_RUN = (f"{PLAYER} vcan0 {ANCHOR[0]} {ANCHOR[1]} {ANCHOR[2]} 1000000 2> {ANCHOR[3]}; "
              f"echo $? >> {ANCHOR[3]}")


def anchor_schedule() -> None:
    """Three frames of an ID no node receives (0x7F0), at ANCHOR_T_US after t0."""
    sch = np.zeros(len(ANCHOR_T_US), dtype=ENTRY)
    sch["t_us"], sch["id"], sch["dlc"] = ANCHOR_T_US, 0x7F0, 8
    sch["data"][:, 0] = np.arange(len(ANCHOR_T_US))
    sch.tofile(ANCHOR[0])


@pytest.fixture(scope="module")
def results() -> dict[str, dict]:
    """One session (one VM boot): the lockstep runs, the 10 s real-time probes, the soak, 60 s
    in real time at RT_MIN, then the read-error check."""
    runs = [*RUNS, *PROBES, SOAK, REALTIME]
    for r in runs:
        r.prepare()
    (OUT / "read_error.rc").unlink(missing_ok=True)
    for f in ANCHOR:
        f.unlink(missing_ok=True)
    anchor_schedule()
    execute(runs, keep_going=True, extra=f"{ANCHOR_RUN}\n{READ_ERROR}")
    out = {r.name: evaluate(r) for r in [*RUNS, SOAK, REALTIME]}
    best, rows = probe_table(PROBES, NATIVE)
    floor = [r for r in rows if r["rate_hz"] == RT_MIN]
    out["rate"] = {"rate_hz": RT_MIN, "best_probe_hz": best, "native": NATIVE,
                   "floor_probe_ok": bool(floor) and all(run_ok(r) for r in floor)}
    for name, row in out.items():
        print(name, {k: v for k, v in row.items() if k not in ("acks",)})
    return out


@pytest.mark.parametrize("name", ["t_lockstep", "t_paper", "t_calib"])
def test_lockstep_equals_replay(results: dict[str, dict], name: str) -> None:
    r = results[name]
    assert r["lost"] == 0 and r["solutions"] == r["samples"] - 1
    assert r["max_diff_vs_replay_lsb"] == 0  # the same numbers to the last bit on the wire


def test_calibrated_run_is_acknowledged_and_corrected(results: dict[str, dict]) -> None:
    """Issue 13: the instrument terms sent over CAL_* before INIT_APPLY were acknowledged with
    the CRC of what was sent (sim/hil_bus.py send_calibration raises otherwise), the node's
    solutions equal `sins_replay --params` of the same file to the bit (above), and the terms
    undo the plant's offsets and misalignment (the maneuver's error at the clean level)."""
    from sim.hil import OUT
    from sim.hil_bus import calibration_crc, calibration_terms

    r = results["t_calib"]
    print(f"calibrated lockstep: {r['pos_err_end_m']:.4f} m at 3 s, replay "
          f"{r['replay_pos_err_end_m']:.4f} m")
    z = np.load(OUT / "runs" / "t_calib.npz")
    st = json.loads(str(z["stats"]))
    assert st["cal_crc"] == calibration_crc(calibration_terms(OUT / "runs" / "t_calib.params"))
    assert r["pos_err_end_m"] <= 3 * results["t_lockstep"]["pos_err_end_m"] + 2e-3


def test_align_then_navigate_equals_replay(results: dict[str, dict]) -> None:
    """CMD ALIGN: nav_mode ALIGNING over the window, NAVIGATING from its last sample; every
    solution on the wire equal to sins_replay --align's to the bit; the ALIGN_* result (ok,
    heading) that of the replay's line."""
    r = results["t_align"]
    print(f"align run: {r['align_line']}; node heading {r['align_heading_deg']:.4f} deg")
    assert r["lost"] == 0 and r["solutions"] == r["samples"] - 1
    assert r["align_status"] == 0 and r["align_modes_ok"]
    assert r["align_heading_vs_replay_deg"] < 1e-3  # the line prints 3 decimals
    assert r["max_diff_vs_replay_lsb"] == 0
    assert run_ok(r)


def test_faults_are_counted_as_injected(results: dict[str, dict]) -> None:
    r = results["t_faults"]
    inj = r["injected"]
    assert inj["dup_count"] > 0 and inj["dlc_count"] > 0 and inj["unknown_count"] > 0
    for key in ("dup_count", "dlc_count", "unknown_count", "refused_count", "break_count",
                "ooo_count"):
        assert r[key] == inj[key], key
    assert r["late_count"] == 0
    assert r["lost"] == 0 and r["max_diff_vs_replay_lsb"] == 0  # the faults change nothing
    # after the last sample (sim/hil_bus.py _lockstep_tail): beta_x ramped to a plausible rate
    # beyond NAV_RATE's range and held, then a jump of the sequence numbers: the sets at a DBC
    # limit flagged (and no other; some do reach it: the old single-sample step was rejected
    # as implausible and left 0 sets at a limit), a stream break reported once (NODE_EVENT,
    # HEALTH_C)
    sat = r["saturation"]
    print(f"lockstep tail: {sat}, break events {r['break_events']}, saturated_count "
          f"{r['saturated_count']}")
    assert sat["sets_at_limit"] >= SATURATION_HOLD
    assert sat["mismatched"] == 0 and sat["sets_flagged"] == r["saturated_count"]
    assert r["break_events"] == 1


def test_refused_commands_are_refused(results: dict[str, dict]) -> None:
    acks = [tuple(a) for a in results["t_faults"]["acks"]]
    assert (4, -2) in acks and (3, -2) in acks  # INIT_APPLY and RESET while NAVIGATING
    assert (1, 0) in acks and (2, 0) in acks    # START and STOP accepted


def test_realtime_run_loses_nothing(results: dict[str, dict]) -> None:
    """60 s in real time at RT_MIN (1 kHz), paced by canplay: every solution arrives; every
    sample the node stepped as missing is named by a NODE_EVENT and is one the
    plant put on the bus after the node's deadline (a host stall on the plant's side); the
    accuracy is that of sins_replay given the same missing samples (the difference in LSB is
    reported: 0 unless a frame delayed past 8 samples aliased under its 4-bit sequence). How
    many samples the host's stalls made late is a timing figure: printed, never a failure."""
    rate = results["rate"]["rate_hz"]
    print(f"real-time rate for 60 s: {rate:g} Hz; highest probe sustained: "
          f"{results['rate']['best_probe_hz']:g} Hz")
    # the node must also have kept up at RT_MIN in its 10 s probe (every solution out, every
    # missing sample one the plant sent late and named by a NODE_EVENT, accuracy the replay's)
    print(f"bus: {'native vcan0' if results['rate']['native'] else 'vcan0 inside the TCG VM'}")
    assert results["rate"]["floor_probe_ok"], f"the node did not keep up at {RT_MIN:g} Hz"
    r = results["t_realtime"]
    print(f"real time at {rate:g} Hz, 60 s: latency p50 {r['latency_p50_ms']:.2f} ms, "
          f"p99 {r['latency_p99_ms']:.2f} ms, max {r['latency_max_ms']:.2f} ms; sent late "
          f"{r['sender_late_samples']}, missing {r['missing_total']}, overruns "
          f"{r['overrun_count']}; {r['max_diff_vs_replay_lsb']:g} LSB from the replay with the "
          f"same missing samples")
    assert r["lost"] == 0 and r["incomplete_sets"] == 0
    assert r["unexplained_missing"] == 0
    # at most the samples a host stall can take (sent late or stale, a frame late on the bus or
    # delivered late: measured), so a loaded host (a parallel make test lane) cannot fail it
    assert r["missing_events"] == r["missing_total"] <= r["host_explained_samples"]
    print(f"sent late by the plant: {r['sender_late_samples']} of {r['samples']} "
          f"(sustained, <= {SENDER_LATE_MAX:.0%}: {r['sustained']})")
    rep = r["replay_pos_err_end_m"]
    assert r["pos_err_end_m"] <= max(2 * rep, rep + 0.05)
    assert run_ok(r)


def test_asc_and_blf_logs_hold_the_bus(results: dict[str, dict]) -> None:
    """python-can's ASC and BLF writers record the same frames as the candump log."""
    import can

    from sim.hil import OUT

    n_log = len((OUT / "t_lockstep.log").read_text().splitlines())
    for ext in ("asc", "blf"):
        msgs = list(can.LogReader(str(OUT / f"t_lockstep.{ext}")))
        assert len(msgs) == n_log, ext
        assert {m.arbitration_id for m in msgs} >= {0x100, 0x101, 0x20F}


def test_candump_log_decodes(results: dict[str, dict]) -> None:
    """The recorded bus (candump -L format) decodes with `cantools decode` and the DBC."""
    from sim.hil import OUT, ROOT

    log = (OUT / "t_lockstep.log").read_text().splitlines()
    assert len(log) > 30000  # 2 sensor + 10 solution frames per sample, 3000 samples
    sample = "\n".join(log[100:400]) + "\n"
    res = subprocess.run([sys.executable, "-m", "cantools", "decode",
                          str(ROOT / "firmware" / "proto" / "sins.dbc")], input=sample,
                         capture_output=True, text=True, check=True)
    for name in ("SENSOR_GYRO", "beta_x", "NAV_XY", "NAV_STATUS", "sample_index", "lat"):
        assert name in res.stdout


def test_soak_counts_every_fault(results: dict[str, dict]) -> None:
    """60 s of the ascent in real time with faults at known rates (sim/hil_bus.py soak_plan):
    nothing lost, no NaN, every injected fault counted as injected (duplicates: plus at most the
    frames the host itself put on the bus late, measured there), flags up in each silence and
    around each out-of-range sample and down after, the final position error within 2x of a
    clean run's on this host (`make soak`: 10 minutes of the cruise)."""
    r = results["t_soak"]
    print(soak_table(r))
    # every missing sample the injection did not cause traced to a measured lateness (a frame
    # sent late, or one the node saw arrive after its deadline), and every injected one stepped
    # missing unless a frame the host put on the bus late could fill it
    assert soak_ok(r) == []


def test_node_exits_non_zero_on_a_read_error(results: dict[str, dict]) -> None:
    """vcan0 taken down under a running node: its socket read fails (ENETDOWN); the node exits
    2 with the cause (strerror) instead of 0."""
    rc = int((OUT / "read_error.rc").read_text())
    err = (OUT / "read_error.err").read_text()
    print(f"read error: exit {rc}: {err.strip()}")
    assert rc == 2
    assert os.strerror(errno.ENETDOWN) in err


def test_canplay_anchors_on_the_first_entrys_time(results: dict[str, dict]) -> None:
    """A schedule whose first entry is due ANCHOR_T_US[0] after t0: canplay's t0 (the log's
    marker, what Python counts every tick from) is the kernel's stamp of that first frame less
    its t_us, exactly (the old anchor took the stamp itself as t0: 50 ms off)."""
    err = ANCHOR[3].read_text()
    assert err.strip().splitlines()[-1] == "0", err
    rec = np.fromfile(ANCHOR[2], dtype=REC)
    own = rec[1:][(rec[1:]["own"] != 0) & (rec[1:]["id"] == 0x7F0)]
    assert rec[0]["id"] == 0xFFFFFFFF and own.size == len(ANCHOR_T_US)
    gap_ms = (own["t_ns"][0] - rec[0]["t_ns"]) / 1e6
    print(f"canplay anchor: first frame {gap_ms:.3f} ms after t0 (due {ANCHOR_T_US[0] / 1e3} ms)")
    if "anchored on write()" in err:  # no echo in 100 ms (a stalled VM): t0 from the write
        return
    assert own["t_ns"][0] - rec[0]["t_ns"] == ANCHOR_T_US[0] * 1000
