"""The HIL rig's fault injection as data: a FaultPlan lists each fault the plant injects, where it
goes and what the node must make of it (the HEALTH counter that counts it, a missing sample, or
nothing); the real-time schedule canplay (tools/hil/canplay.c) plays is built from it. Pure numpy:
no bus here (sim/hil_bus.py sends; sim/hil_eval.py checks the node's counts against the plan).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from . import protocol


class _HasMsg(Protocol):
    msg: dict  # the DBC's messages by name (sim/hil_bus.py Plant)


# What the node must make of a fault (Fault.produces): a HEALTH counter that counts each one,
# or a sample it steps as missing (named by a NODE_EVENT), or nothing at all (absorbed)
MISSING, ABSORBED = "missing", "absorbed"
# Where a fault goes (Fault.slot): a sample's sensor frames (at most one such fault per sample,
# drawn), an extra frame beside them (drawn), a silence (periodic), a command (periodic), or,
# in lockstep, an extra frame at fixed samples (every/offset, at_fraction)
SENSOR, EXTRA, SILENCE, COMMAND, LOCKSTEP = "sensor", "extra", "silence", "command", "lockstep"
# the sensor faults' codes in the plan's "kind" array (0: none), used by the schedule
KIND = {"drop_gyro": 1, "drop_accel": 2, "dup_gyro": 3, "reorder": 4, "out_of_range": 5}
# the extra frames' codes in the plan's "garbage" array (0: none)
EXTRA_CODE = {"unknown_id": 1, "short_dlc": 2}
# the ill-timed commands, in the order a COMMAND fault cycles through them (its "command" code
# is 1 + the index): INIT_APPLY and RESET while navigating, an INIT frame, an unknown code
COMMANDS = (("CMD", {"command": "INIT_APPLY"}), ("CMD", {"command": "RESET"}),
            ("INIT_ALT_AZ", {"init_alt": 100.0, "init_azimuth": 0.5}),
            ("CMD", {"command": 99}))
OUT_OF_RANGE_RAD = 1.9  # beta_x beyond the core's angle_max_rad (1.5 rad)
OUT_OF_RANGE_RAW = round(OUT_OF_RANGE_RAD / protocol.scale("SENSOR_GYRO", "beta_x"))  # fits 20 bits
SOAK_UNKNOWN_IDS = np.array([i for i in range(0x300, 0x7F0)])  # no DBC frame lives there


@dataclass(frozen=True)
class Fault:
    """One injected fault: what is done (name), where (slot and its placement), and what the
    node must make of it (produces: a HEALTH counter, MISSING or ABSORBED)."""

    name: str
    slot: str
    produces: str
    share: float = 0.0  # SENSOR, EXTRA: the share of the samples that carry it
    period_s: float = 0.0  # SILENCE, COMMAND: one every period_s, the first at start_s
    start_s: float = 0.0
    width_s: float = 0.0  # SILENCE: its length
    every: int = 0  # LOCKSTEP: at the samples k with k % every == offset
    offset: int = 0
    at_fraction: float = -1.0  # LOCKSTEP: once, at sample int(n * at_fraction)


@dataclass(frozen=True)
class FaultPlan:
    """The faults of one run. Real time (drawn with `seed`): none in the first clean_head_s
    seconds but head_fault on sample 0, none in the last clean_tail samples. Lockstep: tail adds
    the faults after the last sample (sim/hil_bus.py _lockstep_tail: a saturating angle, then a
    stream break with an out-of-order frame)."""

    faults: tuple[Fault, ...] = ()
    seed: int = 7
    clean_head_s: float = 0.0
    clean_tail: int = 0
    head_fault: str = ""
    tail: bool = False

    def of(self, slot: str) -> tuple[Fault, ...]:
        return tuple(f for f in self.faults if f.slot == slot)

    def counters(self) -> tuple[str, ...]:
        """The HEALTH counters the plan's faults must raise, in plan order."""
        return tuple(dict.fromkeys(f.produces for f in self.faults
                                   if f.produces not in (MISSING, ABSORBED)))

    def lockstep_at(self, k: int, n: int) -> list[Fault]:
        """The lockstep faults sent after sample k's frames (of n), in plan order."""
        return [f for f in self.of(LOCKSTEP)
                if (f.every and k % f.every == f.offset)
                or (f.at_fraction >= 0 and k == int(n * f.at_fraction))]

    def draw(self, n: int, rate: float) -> dict[str, np.ndarray]:
        """The real-time faults of n samples at `rate` Hz, at most one sensor fault per sample:
        kind (KIND codes), silent, garbage (EXTRA_CODE), command (1 + the COMMANDS index), and
        the extra frames' random payloads and unknown IDs. The EXTRA faults share one draw (a
        sample carries one with the sum of their shares, which one uniformly: equal shares)."""
        rng = np.random.default_rng(self.seed)
        kind = np.zeros(n, dtype=np.int8)
        u = rng.random(n)
        lo = 0.0
        for f in self.of(SENSOR):  # consecutive bands of u: exclusive, each its share
            kind[(u >= lo) & (u < lo + f.share)] = KIND[f.name]
            lo += f.share
        silent = np.zeros(n, dtype=bool)
        for f in self.of(SILENCE):
            per, width = int(f.period_s * rate), round(f.width_s * rate)
            for k0 in range(int(f.start_s * rate), n - width - 10, per):
                silent[k0:k0 + width] = True
        kind[silent] = 0
        kind[: int(self.clean_head_s * rate)] = 0
        if self.head_fault:
            kind[0] = KIND[self.head_fault]
        if self.clean_tail:
            kind[-self.clean_tail:] = 0
        garbage = np.zeros(n, dtype=np.int64)
        extra = self.of(EXTRA)
        if extra:
            if len({f.share for f in extra}) != 1:
                raise ValueError("the EXTRA faults share one draw: their shares must be equal")
            hit = rng.random(n) < sum(f.share for f in extra)
            codes = np.array([0] + [EXTRA_CODE[f.name] for f in extra])
            garbage = np.where(hit, codes[rng.integers(1, len(extra) + 1, n)], 0)
            garbage[silent] = 0
        command = np.zeros(n, dtype=np.int8)
        for f in self.of(COMMAND):
            at = np.arange(int(f.start_s * rate), n, int(f.period_s * rate))
            command[at] = 1 + np.arange(at.size) % len(COMMANDS)
        command[silent] = 0
        return {"kind": kind, "silent": silent, "garbage": garbage, "command": command,
                "rand": rng.integers(0, 256, (n, 9)), "ids": rng.choice(SOAK_UNKNOWN_IDS, n)}


# The fault-injection soak (`make soak`, tests/hil t_soak): 1% of the sensor frames dropped (one
# of the two frames of 2% of the samples), 1% of the samples duplicated, 1% reordered by one
# frame, 0.1% with an angle out of range; a 200 ms silence every 30 s; garbage beside 20% of the
# samples (half unknown IDs with random payloads and DLCs, half sensor IDs with a wrong DLC);
# every 10 s an ill-timed command (COMMANDS); the head of the stream (sample 0) loses its
# accelerometer frame (the node names samples by its first frame; anchored on the first complete
# sample it took sample 16 for 0: a CI failure).
SOAK_FAULTS = FaultPlan(
    faults=(Fault("drop_gyro", SENSOR, MISSING, share=0.01),
            Fault("drop_accel", SENSOR, MISSING, share=0.01),
            Fault("dup_gyro", SENSOR, "dup_count", share=0.01),
            Fault("reorder", SENSOR, ABSORBED, share=0.01),
            Fault("out_of_range", SENSOR, "rejected_count", share=0.001),
            Fault("silence", SILENCE, MISSING, period_s=30.0, start_s=15.0, width_s=0.2),
            Fault("unknown_id", EXTRA, "unknown_count", share=0.1),
            Fault("short_dlc", EXTRA, "dlc_count", share=0.1),
            Fault("ill_timed_command", COMMAND, "refused_count", period_s=10.0, start_s=5.0)),
    seed=7, clean_head_s=1.0, clean_tail=10, head_fault="drop_accel")
# The lockstep fault run (tests/hil t_faults): beside the samples a duplicate gyro frame, a
# sensor ID with a short payload, an unknown ID with data; re-initialising (INIT_APPLY, RESET)
# while navigating halfway; after the last sample the tail's faults.
LOCKSTEP_FAULTS = FaultPlan(
    faults=(Fault("dup_gyro", LOCKSTEP, "dup_count", every=97, offset=13),
            Fault("short_dlc", LOCKSTEP, "dlc_count", every=89, offset=7),
            Fault("unknown_id", LOCKSTEP, "unknown_count", every=83, offset=5),
            Fault("cmd_init_apply", LOCKSTEP, "refused_count", at_fraction=0.5),
            Fault("cmd_reset", LOCKSTEP, "refused_count", at_fraction=0.5)),
    tail=True)
CLEAN = FaultPlan()  # a real-time run without faults: its sensor frames only


def soak_plan(n: int, rate: float, seed: int = 7) -> dict[str, np.ndarray]:
    """SOAK_FAULTS drawn for n samples at `rate` Hz (FaultPlan.draw)."""
    return FaultPlan(**{**SOAK_FAULTS.__dict__, "seed": seed}).draw(n, rate)


def command_frames() -> list[tuple[str, dict[str, float]]]:
    """COMMANDS with the command names as their DBC codes."""
    return [(m, {**{k: protocol.cmd(v) if isinstance(v, str) else v for k, v in sig.items()},
                 **({"mode": 0} if m == "CMD" else {})}) for m, sig in COMMANDS]


# canplay's struct entry (tools/hil/canplay.c): 64-bit microseconds (32 bits wrapped at 71.6 min)
ENTRY = np.dtype([("t_us", "<u8"), ("id", "<u2"), ("dlc", "u1"), ("fresh", "u1"),
                   ("data", "u1", 8)])
REC = np.dtype([("t_ns", "<i8"), ("id", "<u4"), ("dlc", "u1"), ("own", "u1"), ("pad", "u1", 2),
                 ("data", "u1", 8)])


def tick_us(sample: np.ndarray, rate: float) -> np.ndarray:
    """Sample k's tick after sample 0's, k s / rate in whole microseconds (64 bits; exact while
    k * 1e6 / rate < 2**53 us, 285 years)."""
    return np.round(np.asarray(sample, dtype=np.float64) * 1e6 / rate).astype(np.uint64)


CANPLAY_FRESH, CANPLAY_WAIT = 1, 2  # canplay_entry.fresh's flags (tools/hil/canplay_fmt.h)
# the schedule's entry kinds, in the order a sample's entries go out
TAG_GYRO, TAG_ACCEL, TAG_GYRO_OUT_OF_RANGE, TAG_DUP, TAG_UNKNOWN, TAG_DLC, TAG_CMD = range(7)
SENSOR_TAGS = (TAG_GYRO, TAG_ACCEL, TAG_GYRO_OUT_OF_RANGE, TAG_DUP)


def schedule(plant: _HasMsg, plan: dict, gyro: np.ndarray, accel: np.ndarray,
             rate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A real-time run's frames as canplay's schedule (vectorised; plan: FaultPlan.draw, CLEAN's
    for the two sensor frames of every sample alone): per sample at its tick, in order,
    its sensor frames with the planned fault (dropped gyro or accel frame, duplicated gyro frame,
    the two swapped, beta_x out of range; none in a silence), a garbage frame, a command.
    gyro, accel: the samples' payloads as little-endian words. Returns the entries and, per
    entry, its sample and tag (TAG_*). Sensor frames are `fresh` (dropped when stale)."""
    n = gyro.size
    gid, aid = plant.msg["SENSOR_GYRO"].frame_id, plant.msg["SENSOR_ACCEL"].frame_id
    kind, live = plan["kind"], ~plan["silent"]
    k_drop_g, k_drop_a, k_dup, k_swap, k_range = (KIND[x] for x in (
        "drop_gyro", "drop_accel", "dup_gyro", "reorder", "out_of_range"))
    g5 = (gyro & ~np.uint64((1 << 20) - 1)) | np.uint64(OUT_OF_RANGE_RAW)
    ids, tags = np.zeros((n, 5), np.int64), np.full((n, 5), -1, np.int64)
    words = np.zeros((n, 5), np.uint64)
    dlc = np.full((n, 5), 8, np.int64)
    # slot 0 and 1: the two sensor frames (one when dropped; swapped when reordered)
    first_accel = (kind == k_drop_g) | (kind == k_swap)
    tags[:, 0] = np.where(first_accel, TAG_ACCEL, np.where(kind == k_range, TAG_GYRO_OUT_OF_RANGE,
                                                           TAG_GYRO))
    tags[:, 1] = np.where((kind == k_drop_g) | (kind == k_drop_a), -1,
                          np.where(kind == k_swap, TAG_GYRO, TAG_ACCEL))
    tags[:, 2] = np.where(kind == k_dup, TAG_DUP, -1)
    for c in range(3):
        t = tags[:, c]
        ids[:, c] = np.where((t == TAG_ACCEL), aid, gid)
        words[:, c] = np.where(t == TAG_ACCEL, accel,
                               np.where(t == TAG_GYRO_OUT_OF_RANGE, g5, gyro))
        tags[~live, c] = -1
    # slot 3: garbage, an unknown ID with 0-8 random bytes or a sensor ID with 0-7
    r = plan["rand"].astype(np.uint64)
    garbage = plan["garbage"]
    unknown, short = garbage == EXTRA_CODE["unknown_id"], garbage == EXTRA_CODE["short_dlc"]
    tags[:, 3] = np.where(unknown, TAG_UNKNOWN, np.where(short, TAG_DLC, -1))
    dlc[:, 3] = np.where(unknown, r[:, 8] % 9, r[:, 8] % 8).astype(np.int64)
    ids[:, 3] = np.where(unknown, plan["ids"], gid + (np.arange(n) & 1))
    shift = np.arange(8, dtype=np.uint64) * np.uint64(8)
    used = np.arange(8)[None, :] < dlc[:, 3:4]
    words[:, 3] = np.bitwise_or.reduce(np.where(used, r[:, :8] << shift, np.uint64(0)), axis=1)
    # slot 4: an ill-timed or invalid command
    cmds = dict(enumerate(command_frames(), start=1))
    for c, (name, sig) in cmds.items():
        at = plan["command"] == c
        msg = plant.msg[name]
        tags[at, 4], ids[at, 4] = TAG_CMD, msg.frame_id
        words[at, 4] = int.from_bytes(msg.encode(sig), "little")
    keep = tags.ravel() >= 0
    sample = np.repeat(np.arange(n), 5)[keep]
    sch = np.zeros(int(keep.sum()), dtype=ENTRY)
    sch["t_us"] = tick_us(sample, rate)
    sch["id"] = ids.ravel()[keep]
    sch["dlc"] = dlc.ravel()[keep]
    tag = tags.ravel()[keep]
    sch["fresh"] = np.isin(tag, SENSOR_TAGS)
    sch["data"] = words.ravel()[keep].astype("<u8").view(np.uint8).reshape(-1, 8)
    return sch, sample, tag


