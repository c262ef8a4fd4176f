"""Shared fixtures: the repository root on sys.path and the built replay tools."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim.study import REPLAY  # noqa: E402


@pytest.fixture(scope="session")
def replay_bins() -> dict[str, Path]:
    for p in REPLAY.values():
        if not p.exists():
            pytest.fail(f"{p} is missing: run `make` first")
    return REPLAY


# A skipped test fails the run: the CI machine has every tool, so a skip there hides a test that
# did not run (a missing binary, a missing package). SINS_ALLOW_SKIP=1 allows skips locally.
_SKIPPED: list[str] = []


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.skipped and not hasattr(report, "wasxfail"):
        _SKIPPED.append(report.nodeid)


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if _SKIPPED and exitstatus == 0 and os.environ.get("SINS_ALLOW_SKIP") != "1":
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    if _SKIPPED and os.environ.get("SINS_ALLOW_SKIP") != "1":
        terminalreporter.write_line(
            f"FAILED: {len(_SKIPPED)} test(s) skipped (a skip fails the run; "
            f"SINS_ALLOW_SKIP=1 allows it): " + ", ".join(_SKIPPED[:5]), red=True)
