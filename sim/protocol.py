"""The CAN protocol as the DBC (firmware/proto/sins.dbc) defines it, for the Python side: scales,
value tables (choices) and the node's constants (the DBC's database attributes Node*), all read
with cantools, so that nothing here repeats a number of the DBC. The C side reads the same
facts from the generated firmware/proto/gen/sins_proto.h and sins_can.h (tools/gen_can.sh).
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path

import cantools
import numpy as np

from .paths import repo_root

ROOT = repo_root()
# The checkout's DBC; an installed wheel carries it as sim/sins.dbc (a symbolic link to the one
# file in a checkout). SINS_DBC: another DBC (tests/can/proto: a changed scale, regenerated node)
_CHECKOUT_DBC = ROOT / "firmware" / "proto" / "sins.dbc"
DBC = Path(os.environ.get("SINS_DBC", _CHECKOUT_DBC if _CHECKOUT_DBC.is_file()
                          else Path(__file__).resolve().parent / "sins.dbc"))


@lru_cache(maxsize=4)
def database(path: str = str(DBC)) -> cantools.database.Database:
    return cantools.database.load_file(path)


def signal(message: str, name: str, db: cantools.database.Database | None = None):
    """The cantools signal `name` of `message`."""
    return (db or database()).get_message_by_name(message).get_signal_by_name(name)


def scale(message: str, name: str, db: cantools.database.Database | None = None) -> float:
    """Physical value of one raw step of a signal."""
    return float(signal(message, name, db).scale)


def choice(message: str, name: str, value_name: str,
           db: cantools.database.Database | None = None) -> int:
    """The raw value of a named choice (VAL_ table): choice("CMD", "command", "START") == 1."""
    choices = signal(message, name, db).choices or {}
    for raw, label in choices.items():
        if str(label) == value_name:
            return int(raw)
    raise KeyError(f"{message}.{name} has no value {value_name!r} (DBC {DBC})")


def node_constant(name: str, db: cantools.database.Database | None = None) -> int:
    """A node constant, the DBC database attribute Node<name>: node_constant("RtDelay") == 6."""
    attrs = (db or database()).dbc.attributes
    key = "Node" + name
    if key not in attrs:
        raise KeyError(f"the DBC has no database attribute {key} ({DBC})")
    return int(attrs[key].value)


def cal_keys(db: cantools.database.Database | None = None) -> list[str]:
    """The calibration set's --params keys in CAL_SEL index order (the DBC attribute CalKeys):
    NodeCalTerms instrument terms, then the physical parameters, NodeCalSet in all."""
    attrs = (db or database()).dbc.attributes
    keys = str(attrs["CalKeys"].value).split(",")
    if len(keys) != node_constant("CalSet", db) or len(set(keys)) != len(keys):
        raise ValueError(f"the DBC's CalKeys does not list NodeCalSet distinct keys ({DBC})")
    return keys


def on_grid(value: float, message: str, name: str,
            db: cantools.database.Database | None = None) -> float:
    """value rounded to the signal's raw grid (what a receiver decodes)."""
    s = scale(message, name, db)
    return round(value / s) * s


def solution_scales(db: cantools.database.Database | None = None) -> dict[str, float]:
    """Scale of every solution signal (the NAV_* frames but NAV_STATUS), by signal name."""
    out: dict[str, float] = {}
    for m in (db or database()).messages:
        if m.name.startswith("NAV_") and m.name != "NAV_STATUS":
            out.update({s.name: float(s.scale) for s in m.signals})
    return out


def cmd(name: str) -> int:
    """The CMD command code by name (START, STOP, RESET, INIT_APPLY)."""
    return choice("CMD", "command", name)


def ack_result(name: str) -> int:
    """A CMD_ACK result code by name (OK, E_CONFIG, E_REFUSED, ...)."""
    return choice("CMD_ACK", "ack_result", name)


NODE_RT_DELAY = node_constant("RtDelay")
NODE_RT_EARLY = node_constant("RtEarly")
NODE_HEALTH_EVERY = node_constant("HealthEvery")
NODE_FLAG_SATURATED = choice("NAV_STATUS", "node_flags", "SATURATED")
NODE_EVENT_BREAK = choice("NODE_EVENT", "event_code", "STREAM_BREAK")

def decode_signals(msg: cantools.database.Message, data: np.ndarray) -> dict[str, np.ndarray]:
    """Every signal of `msg` from frames' payloads (N x 8 bytes), vectorised: the DBC's
    little-endian integer signals as cantools decodes them (raw * scale + offset; integers where
    scale is 1 and offset 0), checked against cantools on the first frame."""
    w = np.ascontiguousarray(data, dtype=np.uint8).reshape(-1, 8).view("<u8").ravel()
    out: dict[str, np.ndarray] = {}
    for sig in msg.signals:
        if sig.byte_order != "little_endian" or sig.is_float:
            raise ValueError(f"{msg.name}.{sig.name}: only little-endian integers are decoded")
        bits = (w >> np.uint64(sig.start)) & np.uint64((1 << sig.length) - 1)
        if sig.length == 64:  # a whole word (CAL_VALUE): unsigned as is, signed two's complement
            raw = bits.view(np.int64) if sig.is_signed else bits
        else:
            raw = bits.astype(np.int64)
            if sig.is_signed:
                raw -= (raw >> (sig.length - 1)) << sig.length
        plain = sig.scale == 1 and sig.offset == 0
        out[sig.name] = raw if plain else raw * sig.scale + sig.offset
    if w.size:
        ref = msg.decode(bytes(data[0]), decode_choices=False)
        assert all(ref[k] == out[k][0] for k in ref), f"{msg.name}: decoder differs from cantools"
    return out
