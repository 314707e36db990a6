"""The fast tier: tests listed in tests/slow_tests.txt are marked ``slow``.

``pytest -m "not slow"`` runs the rest (about 33 s on 2 cores); the full suite (CI,
``bash scripts/test.sh``) runs everything. ``scripts/slow_tests.py`` remakes the list from a
timed run; a new test is fast until the list is remade.
"""

from __future__ import annotations

from pathlib import Path

import pytest

_LIST = Path(__file__).with_name("slow_tests.txt")
SLOW = frozenset(line.strip() for line in _LIST.read_text(encoding="utf-8").splitlines()
                 if line.strip() and not line.startswith("#")) if _LIST.is_file() else frozenset()


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.nodeid in SLOW:
            item.add_marker(pytest.mark.slow)
