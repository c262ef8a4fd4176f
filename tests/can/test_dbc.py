"""The DBC is the single definition of every frame: it loads, names the signals the node and
the plant use, fits classic CAN, and the generated C code is built from it (make gen-check)."""

from __future__ import annotations

from pathlib import Path

import cantools

DBC = Path(__file__).resolve().parents[2] / "firmware" / "proto" / "sins.dbc"


def test_dbc_loads_with_the_required_signals() -> None:
    db = cantools.database.load_file(str(DBC))
    names = {s.name for m in db.messages for s in m.signals}
    required = {"beta_x", "beta_y", "beta_z", "phi_x", "phi_y", "phi_z", "gyro_seq", "accel_seq",
                "wx", "wy", "wz", "fx", "fy", "fz", "pitch", "yaw", "roll", "vx", "vy", "vz",
                "x", "y", "z", "lat", "lon", "h", "sample_index", "nav_mode", "sins_status"}
    assert required <= names
    for m in db.messages:
        assert m.length == 8 and not m.is_extended_frame and m.frame_id < 0x800
        for s in m.signals:
            assert s.byte_order == "little_endian"


def test_resolutions_and_ranges() -> None:
    db = cantools.database.load_file(str(DBC))
    sig = {s.name: s for m in db.messages for s in m.signals}
    assert sig["beta_x"].scale <= 2.0**-18 and sig["beta_x"].minimum <= -2.0
    assert sig["x"].scale <= 1e-3 and sig["x"].maximum >= 2.0e6
    assert sig["vx"].scale <= 1e-4 and sig["vx"].maximum >= 1e4
    assert sig["pitch"].scale <= 1e-6 and sig["roll"].maximum >= 3.1416
    m = db.get_message_by_name("SENSOR_GYRO")
    data = m.encode({"beta_x": -1.5, "beta_y": 0.25, "beta_z": 1.9, "gyro_seq": 9})
    back = m.decode(data)
    assert abs(back["beta_x"] + 1.5) < 2.0**-18 and back["gyro_seq"] == 9


def test_calibration_frames() -> None:
    """Issue 13: CAL_SEL/CAL_VALUE/CAL_CMD from the plant inside the node's 128..143 filter,
    CAL_ACK from the node outside it; a binary64 value round-trips through CAL_VALUE bit for
    bit; CAL_ACK's codes shared with CMD_ACK have CMD_ACK's values."""
    import struct

    db = cantools.database.load_file(str(DBC))
    m = {x.name: x for x in db.messages}
    for name in ("CAL_SEL", "CAL_VALUE", "CAL_CMD"):
        assert 128 <= m[name].frame_id <= 143 and m[name].senders == ["PLANT"]
    assert not 128 <= m["CAL_ACK"].frame_id <= 143 and m["CAL_ACK"].senders == ["NODE"]
    v = -2.0496799853416867e-3
    raw = struct.pack("<d", v)
    bits = m["CAL_VALUE"].decode(raw, scaling=False)["cal_value_bits"]
    assert struct.unpack("<d", int(bits).to_bytes(8, "little"))[0] == v
    cal = {str(k): int(c) for c, k in m["CAL_ACK"].get_signal_by_name("cal_result").choices.items()}
    cmd = {str(k): int(c) for c, k in m["CMD_ACK"].get_signal_by_name("ack_result").choices.items()}
    for code in ("OK", "E_REFUSED", "E_UNKNOWN"):
        assert cal[code] == cmd[code]
    assert len(set(cal.values())) == len(cal)


def test_calibration_index_space_is_every_params_key(tmp_path) -> None:
    """Issue 13 items 1/6: CAL_SEL reaches every key the replay's --params takes (the keys
    sim.params writes), the instrument terms first (the node's range checks), and the rig's set
    of a file is the file's values in that order."""
    from sim import protocol
    from sim.hil_bus import calibration_terms
    from sim.params import InstrumentTerms, Params

    keys = protocol.cal_keys()
    n_terms = protocol.node_constant("CalTerms")
    path = tmp_path / "x.params"
    p, t = Params(), InstrumentTerms()
    p.H = p.H * 1.013
    p.kd = p.kd * 0.993
    t.gmis[1, 2] = 1e-3
    p.write(path, t)
    written = [line.partition(" = ")[0] for line in path.read_text().splitlines()]
    assert sorted(keys) == sorted(written) and len(keys) == protocol.node_constant("CalSet")
    assert set(keys[:n_terms]) == {k for k in written if k[:2] in ("gb", "gs", "gm", "ab", "as",
                                                                        "am")}
    sel = protocol.signal("CAL_SEL", "cal_sel_index")
    assert sel.maximum == len(keys) - 1 and 2**sel.length > len(keys)
    vals = dict(line.split(" = ") for line in path.read_text().splitlines())
    got = calibration_terms(path)
    assert got == [float(vals[k]) for k in keys]
    assert got[keys.index("H2")] == 0.237 * 1.013 and got[keys.index("gmis2_z")] == 1e-3
