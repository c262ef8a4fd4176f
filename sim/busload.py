"""Bus load of the SINS protocol, computed from the DBC (firmware/proto/sins.dbc).

Every periodic message's GenMsgCycleTime holds its period at the default configuration (1 kHz,
every solution sent): the plant's (SENSOR_*) run on the sample clock, the node's (NAV_*,
HEALTH_*) on the solution clock, which decimation slows by its factor. A classic frame with an
11-bit ID and n data bytes has 47 + 8n bits and, in the worst case, one stuff bit per 4 bits
after the first of its 34 + 8n stuffable bits (SOF to CRC): 8-byte frames are 111 bits, 135
worst case (Davis et al., Controller Area Network schedulability analysis, 2007, eq. 1).

    python -m sim.busload [--bitrate 500000 1000000] [--rates ...] [--decimations ...]
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import cantools
import numpy as np

from . import __version__, protocol
from .paths import repo_root

ROOT = repo_root()  # the checkout (SINS_ROOT or the current directory when installed)
DBC = protocol.DBC  # the checkout's, or the copy an installed wheel carries
DEFAULT_RATE_HZ = 1000.0  # the rate the DBC's GenMsgCycleTime describes (sins_config_default)
RATES_HZ = (50, 100, 200, 250, 500, 1000, 2000, 4000)
DECIMATIONS = (1, 2, 5, 10, 20, 50)
BITRATES = (500_000, 1_000_000)


def frame_bits(dlc: int, extended: bool = False, stuffed: bool = True) -> int:
    """Bits on the wire of one classic data frame, interframe space included; stuffed: with the
    worst case of stuff bits."""
    g = 54 if extended else 34  # stuffable bits besides the data: SOF, arbitration, control, CRC
    fixed = 13  # CRC delimiter, ACK slot and delimiter, EOF 7, IFS 3
    n = g + 8 * dlc
    return n + fixed + ((n - 1) // 4 if stuffed else 0)


@dataclass(frozen=True)
class Periodic:
    name: str
    cycle_ms: float  # at the default configuration
    bits: int
    on_sample_clock: bool  # the plant's sensor frames; else the node's solution clock


def periodic_messages(dbc: Path = DBC, stuffed: bool = True) -> list[Periodic]:
    """The DBC's cyclic messages with their cycle time, worst-case length and clock."""
    db = cantools.database.load_file(str(dbc))
    out = []
    for m in db.messages:
        if not m.cycle_time:
            continue
        if m.senders not in (["PLANT"], ["NODE"]):
            raise ValueError(f"{dbc}: {m.name}: a cyclic message needs one sender, PLANT or NODE")
        out.append(Periodic(m.name, float(m.cycle_time),
                            frame_bits(m.length, m.is_extended_frame, stuffed),
                            m.senders == ["PLANT"]))
    return out


def load(rate_hz: np.ndarray | float, decimate: np.ndarray | float, bitrate: float,
         msgs: list[Periodic] | None = None) -> np.ndarray:
    """Bus load in % of `bitrate` at a sample rate and decimation (broadcasts over arrays)."""
    msgs = periodic_messages() if msgs is None else msgs
    r, d = np.asarray(rate_hz, dtype=float), np.asarray(decimate, dtype=float)
    bits_per_s = np.zeros(np.broadcast(r, d).shape)
    for m in msgs:
        # period at (rate, decimate): the default period scaled by 1 kHz / rate, times decimate
        # on the solution clock
        period_s = m.cycle_ms * 1e-3 * (DEFAULT_RATE_HZ / r) * (1.0 if m.on_sample_clock else d)
        bits_per_s = bits_per_s + m.bits / period_s
    return 100.0 * bits_per_s / bitrate


BUDGET_PCT = 80.0  # sins_node's default --bus-load-max (firmware/app/main_linux.c, main_mcu.c)


def markdown_table(bitrate: float, rates: tuple[int, ...] = RATES_HZ,
                   decimations: tuple[int, ...] = DECIMATIONS, stuffed: bool = True,
                   budget_pct: float = BUDGET_PCT) -> str:
    """Rows: sample rate; columns: decimation; cells: worst-case load in %, bold over 100 %
    (does not fit), italic over the budget (the node refuses it in real time)."""
    msgs = periodic_messages(stuffed=stuffed)
    r, d = np.meshgrid(np.array(rates, float), np.array(decimations, float), indexing="ij")
    pct = load(r, d, bitrate, msgs)
    bus = f"{bitrate / 1e6:g} Mbit/s" if bitrate >= 1e6 else f"{bitrate / 1e3:g} kbit/s"
    head = f"| {bus} | " + " | ".join(f"/{x}" for x in decimations) + " |"
    lines = [head, "|" + "---:|" * (len(decimations) + 1)]
    for i, rate in enumerate(rates):
        cells = [(f"**{p:.0f}**" if p > 100.0 else f"_{p:.1f}_" if p > budget_pct
                  else f"{p:.1f}") for p in pct[i]]
        lines.append(f"| {rate} Hz | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="sins-busload", description=__doc__.splitlines()[0],
                                 epilog="Cells over 100 %% are bold (that combination does not "
                                 "fit the bus), over the budget italic (sins_node refuses it).")
    ap.add_argument("--bitrate", type=float, nargs="+", default=list(BITRATES), help="bit/s")
    ap.add_argument("--rates", type=int, nargs="+", default=list(RATES_HZ), help="Hz")
    ap.add_argument("--decimations", type=int, nargs="+", default=list(DECIMATIONS))
    ap.add_argument("--no-stuffing", action="store_true",
                    help="frames without stuff bits (the lower bound) instead of the worst case")
    ap.add_argument("--budget", type=float, default=BUDGET_PCT, help="%% (default 80)")
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    a = ap.parse_args(argv)
    if any(x <= 0 for x in a.rates + a.decimations + a.bitrate):
        ap.error("rates, decimations and bit rates must be positive")
    for b in a.bitrate:
        print(markdown_table(b, tuple(a.rates), tuple(a.decimations), not a.no_stuffing, a.budget))
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
