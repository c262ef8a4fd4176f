"""The HIL rig's fault plans (sim/hil_faults.py) against what they declare: the drawn faults at
their shares and periods, the lockstep faults at their samples, the clean real-time schedule
(what canplay plays for `make hil`'s real-time runs) holding each sample's two frames at its
tick; and the split sim.hil package still answering as one command."""

from __future__ import annotations

import subprocess
import sys

import cantools
import numpy as np
import pytest

from sim import hil_faults as hf
from sim.hil_bus import DBC

DB = cantools.database.load_file(str(DBC))


class _Plant:
    def __init__(self) -> None:
        self.msg = {m.name: m for m in DB.messages}


def test_drawn_faults_follow_their_shares() -> None:
    """600 s at 1 kHz: each sensor fault near its share (binomial, 5 sigma), the silences every
    period_s for width_s, a command every period_s cycling through COMMANDS, the head fault on
    sample 0, nothing drawn in the clean head and tail."""
    n, rate = 600_000, 1000.0
    p = hf.SOAK_FAULTS.draw(n, rate)
    kind, silent = p["kind"], p["silent"]
    body = ~silent
    body[: int(hf.SOAK_FAULTS.clean_head_s * rate)] = False
    body[-hf.SOAK_FAULTS.clean_tail:] = False
    m = int(body.sum())
    for f in hf.SOAK_FAULTS.of(hf.SENSOR):
        got = int(np.count_nonzero(kind[body] == hf.KIND[f.name]))
        sd = np.sqrt(m * f.share * (1 - f.share))
        assert abs(got - m * f.share) < 5 * sd, f.name
    sil = hf.SOAK_FAULTS.of(hf.SILENCE)[0]
    starts = np.flatnonzero(np.diff(silent.astype(int)) == 1) + 1
    assert np.array_equal(np.diff(starts), np.full(starts.size - 1, int(sil.period_s * rate)))
    assert starts[0] == int(sil.start_s * rate)
    assert silent.sum() == starts.size * round(sil.width_s * rate)
    assert np.all(kind[silent] == 0) and np.all(p["garbage"][silent] == 0)
    cmd = hf.SOAK_FAULTS.of(hf.COMMAND)[0]
    at = np.flatnonzero(p["command"])
    assert np.all(np.diff(at) % int(cmd.period_s * rate) == 0)
    assert set(p["command"][at].tolist()) == set(range(1, len(hf.COMMANDS) + 1))
    assert kind[0] == hf.KIND[hf.SOAK_FAULTS.head_fault]
    assert np.all(kind[1:int(rate)] == 0) and np.all(kind[-hf.SOAK_FAULTS.clean_tail:] == 0)
    share = sum(f.share for f in hf.SOAK_FAULTS.of(hf.EXTRA))
    hit = int(np.count_nonzero(p["garbage"][~silent]))
    assert abs(hit - (~silent).sum() * share) < 5 * np.sqrt((~silent).sum() * share)
    assert set(np.unique(p["garbage"]).tolist()) == {0, *hf.EXTRA_CODE.values()}


def test_every_fault_names_what_it_must_produce() -> None:
    """The counters a plan's faults must raise are HEALTH signals of the DBC (or missing /
    absorbed); the soak's are the five the evaluation compares."""
    health = {s.name for m in DB.messages if m.name.startswith("HEALTH_") for s in m.signals}
    for plan in (hf.SOAK_FAULTS, hf.LOCKSTEP_FAULTS):
        for f in plan.faults:
            assert f.produces in health | {hf.MISSING, hf.ABSORBED}, f
    assert set(hf.SOAK_FAULTS.counters()) == {"dup_count", "rejected_count", "unknown_count",
                                              "dlc_count", "refused_count"}


def test_lockstep_faults_at_their_samples() -> None:
    n = 3000
    at = {k: [f.name for f in hf.LOCKSTEP_FAULTS.lockstep_at(k, n)] for k in range(n)}
    for f in hf.LOCKSTEP_FAULTS.of(hf.LOCKSTEP):
        ks = [k for k, names in at.items() if f.name in names]
        want = ([k for k in range(n) if k % f.every == f.offset] if f.every
                else [int(n * f.at_fraction)])
        assert ks == want, f.name
    assert hf.FaultPlan().lockstep_at(13, n) == []


def test_clean_schedule_is_two_frames_per_sample_at_its_tick() -> None:
    """CLEAN (the real-time runs of make hil, bench-hil, tests/hil): gyro then accel frame of
    every sample at k / rate, both fresh, nothing else."""
    n, rate = 5000, 2000.0
    rng = np.random.default_rng(1)
    gyro = rng.integers(0, 2**63, n, dtype=np.uint64)
    accel = rng.integers(0, 2**63, n, dtype=np.uint64)
    sch, sample, tag = hf.schedule(_Plant(), hf.CLEAN.draw(n, rate), gyro, accel, rate)
    assert sch.size == 2 * n
    assert np.array_equal(sample, np.repeat(np.arange(n), 2))
    assert np.array_equal(tag, np.tile([hf.TAG_GYRO, hf.TAG_ACCEL], n))
    assert np.array_equal(sch["t_us"], np.round(sample * 1e6 / rate).astype(np.uint64))
    assert np.all(sch["fresh"] == 1) and np.all(sch["dlc"] == 8)
    words = sch["data"].copy().view("<u8").ravel()
    assert np.array_equal(words[0::2], gyro) and np.array_equal(words[1::2], accel)
    ids = {m.name: m.frame_id for m in DB.messages}
    assert np.all(sch["id"][0::2] == ids["SENSOR_GYRO"])
    assert np.all(sch["id"][1::2] == ids["SENSOR_ACCEL"])


def test_unequal_extra_shares_are_refused() -> None:
    plan = hf.FaultPlan(faults=(hf.Fault("unknown_id", hf.EXTRA, "unknown_count", share=0.1),
                                hf.Fault("short_dlc", hf.EXTRA, "dlc_count", share=0.2)))
    with pytest.raises(ValueError, match="shares must be equal"):
        plan.draw(100, 1000.0)


def test_sim_hil_still_one_command() -> None:
    """sim.hil after the split: the module runs, and its old names are there."""
    import sim.hil as hil

    for name in ("HilRun", "evaluate", "execute", "report", "probe_table", "soak", "run_ok",
                 "SENDER_LATE_MAX", "PROBE_RATES", "REALTIME_HZ", "main"):
        assert hasattr(hil, name), name
    out = subprocess.run([sys.executable, "-m", "sim.hil", "--help"], capture_output=True,
                         text=True, check=True).stdout
    assert "--bench" in out and "--soak" in out


def test_bus_log_splices_the_played_stream(tmp_path) -> None:
    """A real-time run's logs: the setup frames Python recorded, canplay's stream (its candump
    text in the .log, its records in the .asc), then STOP's frames, in that order and all of
    them, reading back through python-can."""
    import can

    from sim import hil_bus

    class _LogPlant:
        write_logs = hil_bus.Plant.write_logs

        def __init__(self) -> None:
            self.channel = "vcan0"
            self.log = [can.Message(timestamp=1.0 + i, arbitration_id=0x80 + i,
                                    is_extended_id=False, data=bytes([i] * 8))
                        for i in range(5)]

    plant = _LogPlant()
    recs = np.zeros(7, dtype=hf.REC)
    recs["t_ns"] = (10 + np.arange(7)) * 10**9
    recs["id"], recs["dlc"], recs["own"] = 0x100 + np.arange(7) % 2, 8, 1
    recs["data"] = np.arange(7)[:, None]
    played = tmp_path / "played.candump"
    played.write_text("".join(f"({10 + i}.000000) vcan0 {0x100 + i % 2:03X}#{f'{i:02X}' * 8}\n"
                              for i in range(7)))
    rig = hil_bus._Rig({"rate": 1000.0}, None, plant, played=played, played_at=3,  # type: ignore[arg-type]
                       played_recs=recs)
    paths = [tmp_path / "run.log", tmp_path / "run.asc"]
    hil_bus._write_logs(rig, paths)
    for path in paths:
        msgs = list(can.LogReader(str(path)))
        ids = [m.arbitration_id for m in msgs]
        assert ids == [0x80, 0x81, 0x82, *(0x100 + np.arange(7) % 2).tolist(), 0x83, 0x84], path
        assert [m.data[0] for m in msgs[3:10]] == list(range(7))
    assert not played.exists() and len(plant.log) == 5


@pytest.mark.parametrize("decimate", [1, 5])
def test_lockstep_schedule_sends_what_the_plan_says(decimate: int) -> None:
    """canplay --lockstep's schedule (sim/hil_bus.py) against FaultPlan.lockstep_at, sample by
    sample: the gyro and accel frames, then each fault of the plan at k in plan order (the frame
    it is), the wait for solution k - 1 on the sample's last entry where the decimation sends
    one, and the injected counts those of the frames scheduled."""
    from sim import hil_bus

    n = 1000
    rng = np.random.default_rng(5)
    gyro = rng.integers(0, 2**63, n, dtype=np.uint64)
    accel = rng.integers(0, 2**63, n, dtype=np.uint64)
    rig = hil_bus._Rig({"rate": 1000.0, "decimate": decimate}, None, _Plant(),  # type: ignore[arg-type]
                       gyro=gyro, accel=accel)
    sch, sample, injected = hil_bus._lockstep_schedule(rig, hf.LOCKSTEP_FAULTS)
    ids = {m.name: m.frame_id for m in DB.messages}
    words = sch["data"].copy().view("<u8").ravel()
    cmd = DB.get_message_by_name("CMD")
    i = 0
    for k in range(n):
        want = [(ids["SENSOR_GYRO"], 8, int(gyro[k])), (ids["SENSOR_ACCEL"], 8, int(accel[k]))]
        for f in hf.LOCKSTEP_FAULTS.lockstep_at(k, n):
            if f.name == "dup_gyro":
                want.append((ids["SENSOR_GYRO"], 8, int(gyro[k])))
            elif f.name == "short_dlc":
                want.append((ids["SENSOR_GYRO"], 5, 0))
            elif f.name == "unknown_id":
                want.append((0x300 + k % 0xFF, 8, int.from_bytes(
                    bytes((k * 37 + j) & 255 for j in range(8)), "little")))
            else:
                code = {"cmd_init_apply": "INIT_APPLY", "cmd_reset": "RESET"}[f.name]
                want.append((cmd.frame_id, 8, int.from_bytes(cmd.encode(
                    {"command": code, "mode": 0}), "little")))
        got = [(int(sch["id"][j]), int(sch["dlc"][j]), int(words[j]) if sch["dlc"][j] == 8
                else 0) for j in range(i, i + len(want))]
        assert got == want, k
        assert np.all(sample[i:i + len(want)] == k) and np.all(sch["t_us"][i:i + len(want)] == k)
        waits = sch["fresh"][i:i + len(want)]
        assert waits[-1] == (hf.CANPLAY_WAIT if k >= 1 and (k - 1) % decimate == 0 else 0), k
        assert np.all(waits[:-1] == 0)
        i += len(want)
    assert i == sch.size
    per = {f.produces: 0 for f in hf.LOCKSTEP_FAULTS.faults}
    for k in range(n):
        for f in hf.LOCKSTEP_FAULTS.lockstep_at(k, n):
            per[f.produces] += 1
    assert {key: injected[key] for key in per} == per


def test_collector_names_the_sample_of_each_incomplete_set() -> None:
    """An incomplete solution set is named by the sample index of the status that closes it, so
    that the sets after the stream's end (the node propagating until STOP) count apart: a set
    with NAV_XY lost closes at its own status, two sets merged by a lost status at the later."""
    from sim import hil_bus

    nav = [m for m in DB.messages if m.name.startswith("NAV_") and m.name != "NAV_STATUS"]
    st = DB.get_message_by_name("NAV_STATUS")
    frames: list[tuple[int, bytes]] = []
    for k in range(12):
        f = [(m.frame_id, m.encode({s.name: 0 for s in m.signals})) for m in nav]
        f.append((st.frame_id, st.encode({"sample_index": k, "nav_mode": 1, "node_flags": 0,
                                          "sins_status": 0, "missing_count": 0})))
        if k == 3:
            f = [x for x in f if x[0] != DB.get_message_by_name("NAV_XY").frame_id]
        if k == 7:
            f = f[:-1]
        frames += f

    class _P:
        def __init__(self) -> None:
            self.db = DB
            self.msg = {m.name: m for m in DB.messages}
            self.by_id = {m.frame_id: m for m in DB.messages}

    col = hil_bus._Collector(_P())  # type: ignore[arg-type]
    ids = np.array([f[0] for f in frames])
    data = np.frombuffer(b"".join(f[1] for f in frames), np.uint8).reshape(-1, 8)
    col.feed_arrays(ids, data, np.arange(ids.size) * 1e-3)
    col.decode()
    assert col.incomplete == 2 and col.incomplete_k.tolist() == [3, 8]
