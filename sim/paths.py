"""Where the project checkout is: the tools that drive its C builds (sins_replay, sins_node, the
CAN VM, the DBC) look there, installed or not."""

from __future__ import annotations

import os
from pathlib import Path

_MARKER = Path("firmware") / "proto" / "sins.dbc"


def repo_root() -> Path:
    """The package's parent in a checkout (or an editable install); for an installed wheel
    $SINS_ROOT, else the current directory if it is a checkout; else the package's parent."""
    here = Path(__file__).resolve().parent.parent
    candidates = [here]
    if os.environ.get("SINS_ROOT"):
        candidates.append(Path(os.environ["SINS_ROOT"]).resolve())
    candidates.append(Path.cwd())
    for c in candidates:
        if (c / _MARKER).is_file():
            return c
    return here
