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

from .paths import repo_root

ROOT = repo_root()
# SINS_DBC: another DBC (tests/py/proto: a changed scale, regenerated node)
DBC = Path(os.environ.get("SINS_DBC", ROOT / "firmware" / "proto" / "sins.dbc"))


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
