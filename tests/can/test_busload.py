"""The bus-load figures (sim/busload.py) against a bit-level frame builder, the node's constants
(firmware/app/sins_node.h) and the table in docs/can.md."""

from __future__ import annotations

import re
from pathlib import Path

import cantools
import numpy as np

from sim import busload

ROOT = Path(__file__).resolve().parents[2]
DB = cantools.database.load_file(str(busload.DBC))


def _crc15(bits: list[int]) -> list[int]:
    """CAN's CRC-15 (polynomial 0x4599, ISO 11898-1) over a bit sequence, MSB first."""
    crc = 0
    for b in bits:
        nxt = b ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if nxt:
            crc ^= 0x4599
    return [(crc >> (14 - i)) & 1 for i in range(15)]


def _wire_bits(frame_id: int, data: bytes) -> tuple[int, int]:
    """(bits without stuffing, stuff bits) of a standard data frame, built field by field."""
    head = [0] + [(frame_id >> (10 - i)) & 1 for i in range(11)] + [0, 0, 0]  # SOF ID RTR IDE r0
    head += [(len(data) >> (3 - i)) & 1 for i in range(4)]
    head += [(byte >> (7 - i)) & 1 for byte in data for i in range(8)]
    stuffable = head + _crc15(head)
    stuff, run, last = 0, 0, None
    for b in stuffable:
        run = run + 1 if b == last else 1
        last = b
        if run == 5:  # a complement bit goes in; it starts the next run
            stuff += 1
            last, run = 1 - b, 1
    return len(stuffable) + 13, stuff


def test_frame_bits_match_the_wire() -> None:
    """An 8-byte frame is 111 bits; random and extreme SINS frames never stuff more than the
    bound, and the bound's 135 bits are the published worst case (Davis et al. 2007)."""
    assert busload.frame_bits(8, stuffed=False) == 111
    assert busload.frame_bits(8) == 135 and busload.frame_bits(0) == 55
    assert busload.frame_bits(8, extended=True) == 160
    rng = np.random.default_rng(3)
    worst = 0
    for m in DB.messages:
        payloads = [bytes(8), b"\xff" * 8, b"\x0f\x0f\x0f\x0f\x0f\x0f\x0f\x0f",
                    b"\xf0\x78\x3c\x1e\x0f\x87\xc3\xe1"]
        payloads += [bytes(rng.integers(0, 256, 8, dtype=np.uint8)) for _ in range(50)]
        for p in payloads:
            nominal, stuff = _wire_bits(m.frame_id, p)
            assert nominal == busload.frame_bits(8, stuffed=False)
            assert nominal + stuff <= busload.frame_bits(8)
            worst = max(worst, stuff)
    assert worst >= 10  # the builder does stuff (all-zero payloads: one bit per 4)


def test_cycle_times_and_the_node_agree() -> None:
    """The DBC's periodic messages are the node's: 2 sensor frames a sample, NODE_SET_FRAMES
    NAV_* frames a set (each sent by send_solution), HEALTH every HEALTH_EVERY sets."""
    msgs = busload.periodic_messages()
    # the node's constants are generated from the DBC (tools/gen_proto.py: sins_proto.h)
    header = (ROOT / "firmware" / "proto" / "gen" / "sins_proto.h").read_text()
    source = (ROOT / "firmware" / "app" / "sins_node.c").read_text()
    set_frames = int(re.search(r"#define SINS_NODE_SET_FRAMES (\d+)u", header).group(1))
    bits_max = int(re.search(r"#define SINS_NODE_FRAME_BITS_MAX (\d+)u", header).group(1))
    every = int(re.search(r"#define SINS_NODE_HEALTH_EVERY (\d+)u", header).group(1))
    assert "#define HEALTH_EVERY NODE_HEALTH_EVERY" in source
    body = source[re.search(r"static (?:\w+ )*void send_solution\(", source).start():]
    body = body[: body.index("\n}\n")]
    assert len(re.findall(r"send\(n, SINS_CAN_NAV_\w+_FRAME_ID", body)) == set_frames
    sensors = [m for m in msgs if m.on_sample_clock]
    nav = [m for m in msgs if m.name.startswith("NAV_")]
    health = [m for m in msgs if m.name.startswith("HEALTH_")]
    assert {m.name for m in sensors} == {"SENSOR_GYRO", "SENSOR_ACCEL"}
    assert len(nav) == set_frames == len([m for m in DB.messages if m.name.startswith("NAV_")])
    assert len(msgs) == len(sensors) + len(nav) + len(health)
    assert all(m.cycle_ms == 1000.0 / busload.DEFAULT_RATE_HZ for m in sensors + nav)
    assert all(m.cycle_ms == every * 1000.0 / busload.DEFAULT_RATE_HZ for m in health)
    assert all(m.bits == bits_max for m in msgs)
    assert DB.dbc.attributes["BusType"].value == "CAN"


def test_load_scales_and_the_issue_case_does_not_fit() -> None:
    """A full set every sample at 1 kHz is 12.03 frames a millisecond: 162 % of 1 Mbit/s
    (the issue's case); the load is linear in the rate and in 1/bit rate."""
    full = float(busload.load(1000.0, 1.0, 1e6))
    assert abs(full - 100.0 * 135 * (2 + 10 + 3 / 100) * 1000 / 1e6) < 1e-9  # HEALTH_A/B/C
    assert full > 100.0
    assert abs(float(busload.load(500.0, 1.0, 5e5)) - full) < 1e-9
    sensors_only = 100.0 * 2 * 135 * 1000 / 1e6
    d = np.array([1.0, 10.0, 1e6])
    assert np.all(np.diff(busload.load(1000.0, d, 1e6)) < 0)
    assert abs(float(busload.load(1000.0, 1e9, 1e6)) - sensors_only) < 1e-3


def test_docs_table_is_current() -> None:
    """docs/can.md shows the tables this module prints (regenerate: python -m sim.busload)."""
    doc = (ROOT / "docs" / "can.md").read_text()
    for bitrate in busload.BITRATES:
        assert busload.markdown_table(bitrate) in doc, f"stale bus-load table at {bitrate}"


def test_cli(capsys) -> None:
    assert busload.main(["--bitrate", "1e6", "--rates", "1000", "--decimations", "1"]) == 0
    assert "**162**" in capsys.readouterr().out
