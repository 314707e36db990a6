"""Shared helpers for the servo tests: emulators on a virtual clock, buses over them.

A module of its own (not conftest) so that `from servo_helpers import ...` never picks up
another folder's conftest.
"""

from __future__ import annotations

from gaitbot.servo.bus import open_bus
from gaitbot.servo.catalog import SERVOS
from gaitbot.servo.emulator import EmulatedServo, Emulator

ALL_MODELS = tuple(SERVOS)  # every servo of the catalog
IDS = tuple(range(1, 9))


class VirtualClock:
    """Seconds that move only when a test says so."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now

    def advance(self, dt_s: float) -> None:
        self.now += dt_s


def make(model: str, ids=IDS, *, clock=None, baud: int = 1_000_000, latency_ms: float = 1.0):
    """An emulator of ``model`` servos ``ids`` and a bus to it over the in-memory port."""
    m = SERVOS[model]
    emu = Emulator(m.protocol, [EmulatedServo(i, model) for i in ids], baud=baud,
                   clock=clock or VirtualClock())
    bus = open_bus(protocol=m.protocol, baud=baud, servos={i: model for i in ids},
                   port_handler=emu.memory_port(), latency_ms=latency_ms)
    return emu, bus
