"""The real-time verdict and its figures agree (sim/hil_eval.py): a set the node flagged missing
is explained by a host stall or by the fault plan (the soak's dropped frames and silences), and
a soak with a flagged set neither explains fails. The soak once printed 649 unexplained missing
samples (its injected ones) while its verdict passed."""

from __future__ import annotations

import numpy as np

from sim.hil_eval import realtime_checks, run_ok, soak_checks, soak_ok
from sim.hil_faults import SOAK_FAULTS
from sim.hil_runs import HilRun

N = 400
RATE = 1000.0


def _run(flag_k: list[int], planned: list[int], late_k: list[int]) -> dict:
    """realtime_checks on a synthetic run of N samples: sets flagged missing at flag_k, the plan's
    missing samples, the samples the plant sent late (a host stall)."""
    k = np.arange(N - 1)
    flags = np.zeros(k.size, dtype=np.int64)
    flags[flag_k] = 1  # NODE_FLAG_MISSING
    sol = {"k": k, "node_flags": flags, "missing_count": np.cumsum(flags)}
    late = np.zeros(N)
    late[late_k] = 10.0 / RATE  # well past the node's deadline
    st = {"send_late_s": late, "skipped": np.zeros(N, bool), "frame_bus_late_s": np.zeros(0),
          "frame_k": np.zeros(0, dtype=int), "events": np.zeros((0, 3), dtype=np.int64),
          "injected": {"missing_samples": planned}}
    return realtime_checks(HilRun("t", "maneuver", "realtime", RATE, N / RATE), sol, st)


def test_injected_missing_samples_are_explained() -> None:
    # sample 100 dropped by the plan, 250 sent late by the host: their sets (and the neighbours,
    # whose window holds them) are explained; the flag at 330 is not
    r = _run([99, 100, 101, 249, 250, 330], planned=[100], late_k=[250])
    assert r["unexplained_missing"] == 1
    assert _run([99, 100, 101], planned=[100], late_k=[])["unexplained_missing"] == 0
    # without the plan the same flags are unexplained
    assert _run([99, 100, 101], planned=[], late_k=[])["unexplained_missing"] == 3


def _soak_row(unexplained: int) -> dict:
    """A soak's row whose every other check passes."""
    ok = ("soak_counts_exact", "soak_missing_injected_all_seen", "soak_missing_extra_explained",
          "soak_flags_up_in_silence", "soak_flags_down_after", "soak_flags_up_when_rejected",
          "soak_flags_down_after_rejected")
    return {"lost": 0, "incomplete_sets": 0, "stop_acked": True, **dict.fromkeys(ok, True),
            "saturation": {"mismatched": 0}, "soak_nonfinite": 0, "max_diff_vs_replay_lsb": 0,
            "host_late_frames": 0, "replay_pos_err_end_m": 10.0, "pos_err_end_m": 10.0,
            "unexplained_missing": unexplained}


def test_soak_verdict_fails_on_an_unexplained_flag() -> None:
    assert soak_ok(_soak_row(0)) == []
    bad = soak_ok(_soak_row(_run([330], planned=[100], late_k=[])["unexplained_missing"]))
    assert len(bad) == 1 and "1 solution sets flagged missing" in bad[0]


def _dup_exact(counted: int, late_frames: int, late_event_samples: list[int]) -> bool:
    """soak_checks' dup_count verdict: 553 duplicates injected on samples 0, 3, 6, ..., a node
    that counted `counted`, saw `late_frames` late frames (HEALTH late_count) and reported
    `late_event_samples` late (NODE_EVENT code 2)."""
    n = 2000
    dup_samples = list(range(0, 3 * 553, 3))
    inj = {key: 0 for key in SOAK_FAULTS.counters()}
    inj.update(dup_count=553, dup_samples=dup_samples, missing_samples=[], silences=[],
               rejected_samples=[], dropped_frames=0, reordered=0)
    ev = np.array([[2, j, 0] for j in late_event_samples], dtype=np.int64).reshape(-1, 3)
    st = {"injected": inj, "missing_samples": np.zeros(0, dtype=int), "send_late_s": np.zeros(n),
          "skipped": np.zeros(n, bool), "frame_bus_late_s": np.zeros(0),
          "frame_k": np.zeros(0, dtype=int), "events": ev}
    k = np.arange(n - 1)
    sol = {"k": k, "node_flags": np.zeros(k.size, np.int64), "status": np.zeros(k.size)}
    row = {key: 0 for key in SOAK_FAULTS.counters()}
    row.update(dup_count=counted, late_count=late_frames, host_late_frames=0)
    r = soak_checks(HilRun("soak", "maneuver", "realtime", 1000.0, n / 1000.0), sol, st, row)
    return bool(r["soak_counts_exact"])


def test_soak_duplicates_allowance_is_the_late_duplicates_only() -> None:
    # every duplicate counted: exact, with or without late frames elsewhere
    assert _dup_exact(553, 0, [])
    assert _dup_exact(553, 600, [1, 2, 4])
    # one duplicate's sample reported late (its frames came after the deadline): 552 is exact
    assert _dup_exact(552, 3, [300])
    # a node that counts no duplicate fails, however many late frames the run had (the old
    # allowance, every late frame, passed it at 600)
    assert not _dup_exact(0, 0, [])
    assert not _dup_exact(0, 600, [1, 2, 4])
    # late samples that carried no duplicate do not excuse one
    assert not _dup_exact(552, 3, [301])


def _rt_row(pos_err_m: float, aliased: int) -> dict:
    """A real-time row whose every check but the accuracy passes (the replay: 0.20 m)."""
    return {"lost": 0, "stop_acked": True, "incomplete_sets": 0, "mode": "realtime",
            "replay_pos_err_end_m": 0.20, "pos_err_end_m": pos_err_m, "unexplained_missing": 0,
            "missing_events": 3, "missing_total": 3, "host_explained_samples": 5,
            "aliased_samples": aliased}


def test_accuracy_not_judged_only_when_a_frame_aliased() -> None:
    # a 2 kHz probe under host stalls ended 3.2 m off against the replay's 0.20 m: a failure,
    # unless a frame went out so late (14+ periods) that it aliased onto a later sample
    assert run_ok(_rt_row(0.25, 0))
    assert not run_ok(_rt_row(3.2, 0))
    assert run_ok(_rt_row(3.2, 2))
    bus_late = np.array([3.0, 14.5]) / 1000.0  # ms late at 1 kHz: the second aliases (16 on)
    st = {"send_late_s": np.zeros(N), "skipped": np.zeros(N, bool), "frame_bus_late_s": bus_late,
          "frame_k": np.array([50, 120]), "events": np.zeros((0, 3), dtype=np.int64),
          "injected": {"missing_samples": []}}
    k = np.arange(N - 1)
    sol = {"k": k, "node_flags": np.zeros(k.size, np.int64), "missing_count": np.zeros(k.size)}
    r = realtime_checks(HilRun("t", "maneuver", "realtime", RATE, N / RATE), sol, st)
    assert r["aliased_samples"] == 1  # sample 136 may carry 120's late frame
    st["frame_bus_late_s"] = np.array([3.0, 12.0]) / 1000.0
    assert realtime_checks(HilRun("t", "maneuver", "realtime", RATE, N / RATE), sol,
                           st)["aliased_samples"] == 0
