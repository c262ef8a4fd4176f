"""Writes the committed seed corpora of the fuzz targets (tests/fuzz/corpus/): valid inputs
that reach deep paths (an accepted INIT and START, then samples), which the fuzzer mutates.

    .venv/bin/python tests/fuzz/make_seeds.py
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

import cantools

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "tests" / "fuzz" / "corpus"
DB = cantools.database.load_file(str(ROOT / "firmware" / "proto" / "sins.dbc"))
IDS = [0x80, 0x81, 0x82, 0x83, 0x84, 0x85, 0x86, 0x100, 0x101]  # fuzz_node.c's selector table


def rec(name: str, tick: bool = False, dt_50us: int = 0, ahead_10ms: int = 0,
        **sig: float) -> bytes:
    """One record; ahead_10ms > 0 stamps the frame that many 10 ms after the clock (future)."""
    m = DB.get_message_by_name(name)
    data = m.encode(sig)
    ahead = 128 | ahead_10ms if ahead_10ms else 0
    return bytes([IDS.index(m.frame_id), ahead, 0, (dt_50us << 1) | int(tick)]) + data


def node_seed(realtime: bool, n: int, lost: range = range(0), future_at: int = -1,
              big_at: int = -1) -> bytes:
    """INIT, START, n samples (those in `lost` left out whole: a gap), STOP; sample future_at
    has a gyro frame stamped 1 s ahead first, sample big_at a 0.8 rad gyro angle (NAV_RATE
    saturates)."""
    out = rec("INIT_LATLON", init_lat=0.87, init_lon=0.63)
    out += rec("INIT_OPT", init_roll=0.0, init_rate=1000, init_model=2, init_gravity=1,
               init_rotation=1, init_realtime=int(realtime), init_decimate=1)
    out += rec("CMD", command=4, mode=0) + rec("CMD", command=1, mode=0)
    for k in range(n):
        b = [-0.02 * math.sin(0.01 * k), 0.01, 0.003 * k / n]
        p = [-0.2268, 0.001, 0.0]
        if k == big_at:
            b[0] = 0.8
        if k in lost:
            out += rec("CMD", tick=True, dt_50us=20, command=99, mode=0)  # time passes
            continue
        if k == future_at:
            out += rec("SENSOR_GYRO", ahead_10ms=100, beta_x=b[0], beta_y=b[1], beta_z=b[2],
                       gyro_seq=(k + 1) & 15)
        out += rec("SENSOR_GYRO", dt_50us=10, beta_x=b[0], beta_y=b[1], beta_z=b[2],
                   gyro_seq=k & 15)
        out += rec("SENSOR_ACCEL", tick=True, dt_50us=10, phi_x=p[0], phi_y=p[1], phi_z=p[2],
                   accel_seq=k & 15)
    return out + rec("CMD", command=2, mode=0)


def step_seed(model: int, n: int) -> bytes:
    out = bytes([model, 3]) + bytes([85] * 12)  # 1 kHz, Earth, parameters as the defaults
    for k in range(n):
        v = [-0.02 * math.sin(0.01 * k), 0.01, 0.0, -0.2268, 0.001, 0.0]
        out += struct.pack("<6f", *v) + bytes([int(k == n // 2)])
    return out


def step_q_seed(model: int, n: int) -> bytes:
    """fuzz_step_q.c: the same motion as step_seed in 2^-28 rad integers, in range (flag 2)."""
    out = bytes([model, 3]) + bytes([85] * 12)
    for k in range(n):
        v = [-0.02 * math.sin(0.01 * k), 0.01, 0.0, -0.2268, 0.001, 0.0]
        out += struct.pack("<6i", *(round(x * 2**28) for x in v)) + bytes([2 | int(k == n // 2)])
    return out


def step_faults_seed(n: int, q: bool) -> bytes:
    """fuzz_step.c / fuzz_step_q.c: the dynamic model with dry friction (bytes 11-13 odd), a
    gap of 8 samples (one record pushed 8 times), a 1 rad gyro spike (in range, implausible) and
    an angle at the range's edge: the input classes of issue 15."""
    out = bytes([2, 3]) + bytes([85] * 9) + bytes([33, 33, 33])
    for k in range(n):
        v = [-0.02 * math.sin(0.01 * k), 0.01, 0.0, -0.2268, 0.001, 0.0]
        flag = 2 if q else 0  # the fixed target's in-range values as they are
        if k == n // 4:
            flag |= 1 | (3 << 3)  # missing, 8 times
        if k == n // 2:
            v[2] = 1.0  # a spike within angle_max: implausible
        if k == 3 * n // 4:
            flag |= 4 | (1 << 5)  # channel 1 at +angle_max
        out += (struct.pack("<6i", *(round(x * 2**28) for x in v)) if q
                else struct.pack("<6f", *v)) + bytes([flag])
    return out


def main() -> int:
    seeds = {
        "fuzz_node": {"lockstep": node_seed(False, 40), "realtime": node_seed(True, 40),
                      # the input classes of issue 15: gaps, a future stamp, saturation
                      "lockstep_gap2": node_seed(False, 40, lost=range(10, 12)),
                      "lockstep_gap18": node_seed(False, 50, lost=range(10, 28)),
                      "realtime_gap20": node_seed(True, 60, lost=range(10, 30)),
                      "realtime_future": node_seed(True, 40, future_at=20),
                      "lockstep_saturating": node_seed(False, 30, big_at=12)},
        "fuzz_step": {**{f"model{m}": step_seed(m, 30) for m in range(3)},
                      "faults": step_faults_seed(40, False)},
        "fuzz_step_q": {**{f"model{m}": step_q_seed(m, 30) for m in range(3)},
                        "faults": step_faults_seed(40, True)},
        "fuzz_replay_csv": {
            "row": b"0.001,0.1,-0.2,3e-5,-0.2268,1e-3,0\n",
            "number": b"  -1.25e-3 \n",
            "bad": b"0.1,,nan,inf,1e999\n",
            # issue 15/16: whole files through the line reader, header by names, params lines
            "file": b"t,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z\n"
                    + b"".join(b"%.6f,0.1,-0.2,3e-5,-0.2268,1e-3,0\n" % (k * 1e-3)
                               for k in range(8))
                    + b"0.008,,,,,,\n",
            "reordered_units": b"# bench log\nnote, phi_z[rad], t [ms],beta_x[deg],beta_y,beta_z,"
                               b"phi_x,phi_y,temp[C]\nx,0,0,0.1,0,0,-0.2268,0,21\n"
                               b"x,0,1,0.1,0,0,-0.2268,0,21 # comment\r\n\nx,0,2,,,,,,21\n",
            "long_lines": b"t,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z\n#" + b"x" * 5000
                          + b"H1 = 1e-3\n" + b"0" * 5000 + b",0,0,0,0,0,0\n0.001,0,0,0,0,0,0",
            "nul": b"t,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z\n0,0,0,0,0,0,0\n"
                   b"0.001,0,0,0,0,0,0\x00junk",
            "params": b"# gyro 1\nC1 = 5.6   # stiffer\n\nH1 garbage = 0.3 0.4 junk\n"
                      b"Qco2=0\r\nH2 = nan\n= 1\n",
        },
    }
    for target, files in seeds.items():
        d = OUT / target
        d.mkdir(parents=True, exist_ok=True)
        for name, data in files.items():
            (d / name).write_bytes(data)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
