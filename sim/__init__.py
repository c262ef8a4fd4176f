"""Python plant model of the SINS: truth trajectories, instrument dynamics of eq. (1)-(2),
angle logs for the replay tool, and error evaluation against truth. Independent of the C core.

The documented Python API is `sim.api` (fly a trajectory, simulate the instruments, replay through
the C core, evaluate); motion files are `sim.motion`; standard outputs `sim.navout`; plots
`sim.plot`. Frames and units: docs/conventions.md.
"""

from __future__ import annotations

from pathlib import Path


def _version() -> str:
    """The release version: one source, the file VERSION at the repository root (pyproject.toml
    reads it at build time); an installed distribution reports it through its metadata."""
    root_file = Path(__file__).resolve().parent.parent / "VERSION"
    if root_file.is_file():  # a source checkout (also an editable install): the file itself
        return root_file.read_text().strip()
    try:
        from importlib.metadata import PackageNotFoundError, version
        return version("sins-strapdown")
    except PackageNotFoundError:  # pragma: no cover - neither installed nor in a checkout
        return "0+unknown"


__version__ = _version()
