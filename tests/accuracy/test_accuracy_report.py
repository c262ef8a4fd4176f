"""`make accuracy` in small: the report's files and keys, and the ordering of the models."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from sim.accuracy import KEYS

ROOT = Path(__file__).resolve().parents[2]


def test_accuracy_report_on_a_short_maneuver(tmp_path: Path, replay_bins: dict) -> None:
    res = subprocess.run([sys.executable, "-m", "sim.accuracy", "--scenarios", "maneuver",
                          "--sweep", "", "--duration-scale", "0.1", "--out", str(tmp_path)],
                         cwd=ROOT, capture_output=True, text=True, check=True)
    assert "[  9/9]" in res.stdout  # a progress line per run: 3 models x 3 builds
    rows = json.loads((tmp_path / "results.json").read_text())
    assert len(rows) == 9 and all(tuple(r) == KEYS for r in rows)
    pos = {(r["model"], r["build"]): r["pos_err_end_m"] for r in rows}
    for build in ("double", "float", "fixed"):
        # separation of the models: measured 44000x on f064c97 (3.4e-4 m against 15 m)
        assert pos[("dynamic", build)] * 10_000 <= pos[("linear", build)]
        assert pos[("dynamic", build)] < pos[("static", build)] < pos[("linear", build)]
    assert (tmp_path / "errors_maneuver.png").stat().st_size > 10_000
    report = (tmp_path / "report.md").read_text()
    assert "| maneuver | 1000 | dynamic | double |" in report
    assert "| maneuver | 1000 | dynamic | fixed |" in report
