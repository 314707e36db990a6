"""Helpers shared by the deploy tests (a unique module name: tests/ has no packages)."""

from pathlib import Path

import numpy as np

from gaitbot.gait import Gait

CAL_DIR = Path(__file__).resolve().parents[2] / "calibration"


class FakeClock:
    """A clock that only moves when slept on (or when told); records every sleep."""

    def __init__(self, start: float = 100.0, *, oversleep_s: float = 0.0):
        self.t = start
        self.sleeps: list[float] = []
        self.oversleep_s = oversleep_s  # every sleep wakes this much late

    def __call__(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        self.sleeps.append(s)
        self.t += max(0.0, s) + self.oversleep_s


def example_gait(model: str = "thesis-1", joints=None, n_poses: int = 8) -> Gait:
    """A gait on the thesis grid with a different angle in every cell of the first rows."""
    joints = tuple(joints)
    grid = np.array([110, 130, 150, 170, 190, 210, 230, 250], dtype=float)
    angles = np.array([[grid[(p + 3 * j) % 8] for j in range(len(joints))] for p in range(n_poses)])
    return Gait(model=model, joints=joints, angles_deg=angles)


def make_emulator(cal, *, clock=None, positions=None):
    """An emulator holding the robot's servos (ids and models from the robot file), in memory."""
    from gaitbot.servo.emulator import EmulatedServo, Emulator

    servos = [EmulatedServo(servo_id=j.servo_id, model=j.servo,
                            position_tick=None if positions is None else int(positions[k]))
              for k, j in enumerate(cal.robot.joints)]
    return Emulator(cal.robot.protocol, servos, baud=cal.robot.baud, clock=clock)


def open_memory_bus(cal, emu, port=None):
    from gaitbot.servo.bus import open_bus

    return open_bus(protocol=cal.robot.protocol, baud=cal.robot.baud, servos=cal.robot.servos,
                    port_handler=port or emu.memory_port(), latency_ms=1.0)


class GoalLog:
    """Every goal position a servo accepted from the wire: (clock time, servo id, tick)."""

    def __init__(self, emu, clock):
        from gaitbot.servo.catalog import Reg

        self.rows = []
        self._reg = Reg.GOAL_POSITION
        self.clock = clock
        for servo in emu.servos.values():
            servo.listeners.append(self._on_write)

    def _on_write(self, servo, reg, value):
        if reg == self._reg:
            self.rows.append((self.clock(), servo.servo_id, value))

    def by_id(self, sid):
        return [(t, v) for t, i, v in self.rows if i == sid]


class FailingPort:
    """Wraps a port: after ``fail()`` every write raises OSError, as an unplugged USB adapter does."""

    def __init__(self, port):
        self._port = port
        self.failed = False

    def fail(self):
        self.failed = True

    def writePort(self, packet):
        if self.failed:
            raise OSError(5, "Input/output error")
        return self._port.writePort(packet)

    def __getattr__(self, name):
        return getattr(self._port, name)
