"""Fixtures for the servo tests; the helpers live in servo_helpers.py."""

from __future__ import annotations

import pytest
from servo_helpers import VirtualClock


@pytest.fixture
def clock() -> VirtualClock:
    return VirtualClock()
