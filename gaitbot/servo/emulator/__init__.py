"""A byte-level servo emulator that the unmodified ``dynamixel_sdk`` / ``scservo_sdk`` talk to.

Usage::

    from gaitbot.servo.emulator import Emulator, EmulatedServo
    from gaitbot.servo.bus import open_bus

    emu = Emulator("dynamixel2", [EmulatedServo(i, "xl430-w250") for i in range(1, 9)])
    bus = open_bus(protocol="dynamixel2", port_handler=emu.memory_port())  # in memory
    path = emu.start_pty()          # or any client, on /dev/pts/N
    ...
    emu.servos[3].inject_error("overload")   # faults: set_absent, silence, corrupt, delay
    emu.echo = True                          # an adapter that echoes every request
    emu.stop()

Pieces: ``packets`` (framing, CRC, stuffing, stream parsers), ``servo`` (one servo's control
table, motion model and faults), ``emulator`` (the bus: instructions -> replies),
``transports`` (in-memory SDK port, pty server). A twin drives a servo by setting
``servo.motion = None`` (or its own ``MotionModel``), pushing ``servo.set_present(...)`` and
watching ``servo.listeners`` / ``servo.goal_tick`` / ``servo.torque_enabled``; pass a
``clock`` to run on the twin's time.
"""

from gaitbot.servo.emulator.emulator import Emulator
from gaitbot.servo.emulator.servo import EmulatedServo, MotionModel, SlewMotion

__all__ = ["Emulator", "EmulatedServo", "MotionModel", "SlewMotion"]
