"""The fast tier: tests listed in tests/slow_tests.txt are marked ``slow``.

``pytest -m "not slow"`` runs the rest (about a minute on 2 cores; docs/DEVELOPING.md); the full suite (CI,
``bash scripts/test.sh``) runs everything. ``scripts/slow_tests.py`` remakes the list from a
timed run; a new test is fast until the list is remade.

With ``CI=true`` (as CI sets it) a skip is a failure: the firmware toolchain, OpenGL, ffmpeg and
Ray skips exist for a developer's machine that lacks them, and CI installs them all, so a skip
there means CI lost a package and the test it guards would pass silently (issue 28).
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

# A suite started in the background of a script (``bash .ci/run &``) inherits SIGINT ignored, and
# an ignored signal stays ignored across exec: the commands the Ctrl-C tests start would never see
# their Ctrl-C. Python's own handler here makes every child start with SIGINT at its default.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

_LIST = Path(__file__).with_name("slow_tests.txt")
SLOW = frozenset(line.strip() for line in _LIST.read_text(encoding="utf-8").splitlines()
                 if line.strip() and not line.startswith("#")) if _LIST.is_file() else frozenset()


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.nodeid in SLOW:
            item.add_marker(pytest.mark.slow)


def _in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() in ("true", "1", "yes")


def _fail_skip(report) -> None:
    reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
    report.outcome = "failed"
    report.longrepr = f"CI=true: a skip is a failure here (install what the test needs): {reason}"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    report = (yield).get_result()
    if _in_ci() and report.skipped and not hasattr(report, "wasxfail"):
        _fail_skip(report)


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    report = (yield).get_result()  # a module-level importorskip skips at collection
    if _in_ci() and report.skipped:
        _fail_skip(report)
