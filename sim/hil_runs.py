"""The HIL runs: what each run is (scenario, mode, rate, faults), its plant inputs (angle log,
init values, parameters), its execution over SocketCAN (inside the CAN VM of tools/canvm when
this kernel has no CAN: every run of a call in one VM session) and its results read back."""

from __future__ import annotations

import json
import os
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import protocol
from .csvio import angles_csv
from .params import InstrumentTerms, Params
from .paths import repo_root
from .rest_scenarios import REST_MANEUVER_CASE, rest_then_maneuver
from .scenarios import SCENARIOS, Scenario, scenario_log
from .table import instrument_errors

ROOT = repo_root()  # the checkout (SINS_ROOT or the current directory when installed)


OUT = ROOT / "build" / "hil"


CANVM = ROOT / "tools" / "canvm" / "canvm.sh"


REPLAY = ROOT / "build" / "host" / "sins_replay"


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
    # the node's --bitrate (None: its default, 1 Mbit/s, against which INIT_APPLY checks the
    # run's worst-case bus load); 0 for no limit: vcan has no bit rate, and a probe above what a
    # 1 Mbit/s bus carries measures the node and the rig, not the bus
    bitrate_bps: int | None = None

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
            **({} if self.bitrate_bps is None else {"bitrate": self.bitrate_bps}),
        }
        (OUT / "runs" / f"{self.name}_init.json").write_text(json.dumps(init))

    def files(self) -> dict:
        """The run's files for sim.hil_bus: angle log, init JSON, result, bus logs."""
        d = OUT / "runs"
        return {"angles": str(d / f"{self.name}_angles.csv"),
                "init": str(d / f"{self.name}_init.json"), "out": str(self.result),
                "log": [str(OUT / f"{self.name}.log")]}

    def convert_logs(self) -> None:
        """The candump -L log in log_formats too (python-can's writers, on the host: in the TCG
        VM they took 45 s for a 3 s lockstep run)."""
        import can

        src = OUT / f"{self.name}.log"
        if not self.log_formats or not src.exists():
            return
        msgs = list(can.LogReader(str(src)))
        for ext in self.log_formats:
            with can.Logger(str(OUT / f"{self.name}.{ext}")) as writer:
                for m in msgs:
                    writer.on_message_received(m)

    def command(self) -> str:
        f = self.files()
        return (f".venv/bin/python -m sim.hil_bus {f['angles']} {f['init']} {f['out']} "
                f"--log {' '.join(f['log'])}")


def execute(runs: list[HilRun], extra: str = "", keep_going: bool = False,
            vm_timeout_s: float = 0.0) -> int:
    """All runs in one go on a CAN-capable kernel (the VM when this one has none); keep_going
    runs the rest after a failed run (its result file is then missing); vm_timeout_s raises the
    VM's CANVM_TIMEOUT (default 3600 s) to at least that."""
    script, batch = OUT / "runs" / "run_all.sh", OUT / "runs" / "batch.json"
    for r in runs:
        r.result.unlink(missing_ok=True)
    # one Python process for every run: each start (numpy, cantools, python-can) costs tens of
    # seconds inside the TCG VM
    batch.write_text(json.dumps([r.files() for r in runs]))
    lines = [*([] if keep_going else ["set -e"]),
             f".venv/bin/python -m sim.hil_bus --batch {batch}"
             + (" --keep-going" if keep_going else "")]
    if extra:
        lines.append(extra)
    script.write_text("\n".join(lines) + "\n")
    env = dict(os.environ)
    if vm_timeout_s > float(env.get("CANVM_TIMEOUT", 3600)):
        env["CANVM_TIMEOUT"] = str(int(np.ceil(vm_timeout_s)))
    rc = subprocess.run(
        [str(CANVM), "--share", str(ROOT), "--", "sh", str(script)], cwd=ROOT, check=False,
        env=env).returncode
    for r in runs:
        r.convert_logs()
    return rc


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


# The real-time probes (10 s each; sim/hil_bench.py) and the rate of the long real-time run (the
# issue's goal): the sample streams are paced by tools/hil/canplay.c, so the rate is the node's
# and the VM's limit, not Python's
PROBE_RATES = (4000.0, 2000.0, 1000.0)
REALTIME_HZ = 1000.0


# A 1 Mbit/s bus carries the frames of 1 kHz with every 5th solution set within the node's 80%
# budget, not 2 or 4 kHz (4 kHz: the sensor frames alone need about 1.1 Mbit/s, stuffed)
BUS_RATE_MAX_HZ = 1000.0


def probe_runs(rates: tuple[float, ...] = PROBE_RATES, seconds: float = 10.0) -> list[HilRun]:
    """10 s of the maneuver in real time at each rate, 200 solution sets per second (decimation
    5 at 1 kHz, the rate / 200 above); above BUS_RATE_MAX_HZ the node's bus-load check is off."""
    return [HilRun(f"probe_{int(r)}", "maneuver", "realtime", r, seconds,
                   decimate=max(5, round(r / 200)),
                   bitrate_bps=None if r <= BUS_RATE_MAX_HZ else 0) for r in rates]
