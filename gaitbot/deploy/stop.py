"""How a play ends: the reasons, the ``PlayResult``, and the safe stop.

Whatever ends the play — the last switch held its full period, Ctrl-C, a servo's
hardware-error bit, a servo that stops answering, a lost port, a stall — ``safe_stop`` moves
to the neutral standing pose (every joint 180°) if the bus still works, then turns torque
off (``on_exit="relax"``) or keeps it holding the standing pose (``on_exit="hold"``, honoured
only after a normal end or Ctrl-C: after a fault torque is always turned off). After a lost
port it tries once to reopen it. Ctrl-C is held off while torque is being turned off.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

import numpy as np

from gaitbot.errors import PORT_FAILURES, TORQUE_UNKNOWN, GaitbotError, describe_port_failure
from gaitbot.servo.bus import ServoError, relax_confirmed
from gaitbot.servo.catalog import Reg

#: How the play ended (``PlayResult.reason``).
FINISHED = "finished"
INTERRUPTED = "interrupted"
HARDWARE_ERROR = "hardware-error"
SERVO_GONE = "servo-gone"
PORT_LOST = "port-lost"
STALL = "stall"
OVERLOAD = "overload"
#: Reasons after which torque always goes off (``on_exit="hold"`` is not honoured).
FAULTS = (HARDWARE_ERROR, SERVO_GONE, PORT_LOST, STALL, OVERLOAD)

ON_EXIT = ("relax", "hold")
#: Minimum ramp to the standing pose when stopping, seconds.
STOP_MIN_S = 1.0
#: After a fault the stand takes at most this long (faster than RAMP_SPEED_DEG_S if it must),
#: so torque is off within 3 s of the fault (detection ≤ one switch period + this + torque off,
#: with a second of room for a loaded machine). The servo the fault is about has its torque
#: turned off first, before the stand (within 0.5 s of the detection): a blocked or overloaded
#: horn must not be driven to the standing pose.
FAULT_STAND_MAX_S = 0.75


class Stoppable(Protocol):
    """What ``safe_stop`` needs of the play loop's state (``deploy.player.Runner``)."""

    bus: Any
    ids: list[int]
    robot: Any
    cal: Any
    commanded: np.ndarray | None
    torque_maybe_on: bool
    reopened: bool
    ticks_per_deg: np.ndarray
    clock: Callable[[], float]

    def read_positions(self, num_retry: int = 0) -> np.ndarray: ...

    def ramp(self, start: np.ndarray, goal: np.ndarray, *, speed_deg_s: float, min_s: float) -> None: ...


@dataclass
class PlayResult:
    """How a play went.

    ``reason``: FINISHED, INTERRUPTED, HARDWARE_ERROR, SERVO_GONE or PORT_LOST; ``message``: one
    line for the user; ``notes``: further lines (a servo whose torque-off was not confirmed, ...). ``switch_errors_s``: shape (switches,), actual sync-write time minus its
    scheduled time, seconds. ``torque_off``: True when every servo confirmed torque off.
    """

    reason: str
    message: str
    switches: int = 0
    switch_errors_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    torque_off: bool = False
    stood: bool = False
    telemetry_rows: int = 0
    notes: list[str] = field(default_factory=list)
    t0_s: float | None = None  # clock time of switch 0 (telemetry's t_s = 0); None if never reached
    missed_reads: int = 0  # reads that got no reply and were skipped (fewer than MAX_MISSES in a row)
    holding: bool = False  # torque deliberately left on (on_exit="hold" after a normal end)
    fault_s: float | None = None  # clock time the fault that stopped the play was detected
    torque_off_s: float | None = None  # clock time torque off was confirmed on every servo
    fault_servo: int | None = None  # the servo the fault is about (its torque goes off first)
    faulted_off_s: float | None = None  # clock time that servo's torque-off was sent

    @property
    def torque_state(self) -> str:
        """``torque off``, ``holding the standing pose`` or ``TORQUE_UNKNOWN``."""
        if self.torque_off:
            return "torque off"
        return "holding the standing pose" if self.holding else TORQUE_UNKNOWN

    @property
    def ok(self) -> bool:
        return self.reason == FINISHED


def safe_stop(runner: Stoppable, result: PlayResult, *, on_exit: str, ramp_speed_deg_s: float,
               reopen: Callable[[], object] | None, say: Callable[[str], None]) -> None:
    """Stand, then relax (or hold); records what happened in ``result``.

    After a lost port: one attempt to reopen it (``reopen``), then stand and relax through it.
    After a fault the stand takes at most ``FAULT_STAND_MAX_S``.
    """
    fault = result.reason in FAULTS
    port_down = result.reason == PORT_LOST
    if fault and result.fault_servo is not None and runner.bus is not None and not port_down:
        _faulted_off(runner, result)
    if port_down:
        port_down = not _reopen_once(runner, result, reopen, say)
    if runner.torque_maybe_on and not port_down:
        try:
            start = runner.commanded if runner.commanded is not None else runner.read_positions()
            neutral = np.array([runner.cal.neutral_ticks()[i] for i in runner.ids], dtype=np.int64)
            speed, least = ramp_speed_deg_s, STOP_MIN_S
            if fault:  # quick: torque must be off within seconds of the fault
                far_deg = float(np.max(np.abs(neutral - start) / runner.ticks_per_deg, initial=0.0))
                speed, least = max(speed, far_deg / FAULT_STAND_MAX_S), min(STOP_MIN_S, FAULT_STAND_MAX_S)
            say("moving to the standing pose (every joint 180°)")
            runner.ramp(start, neutral, speed_deg_s=speed, min_s=least)
            result.stood = True
        except KeyboardInterrupt:
            result.notes.append("second Ctrl-C: skipped the move to the standing pose")
        except ServoError as exc:
            result.notes.append(f"could not reach the standing pose ({exc})")
        except PORT_FAILURES as exc:
            result.notes.append(f"could not reach the standing pose: lost the port ({port_words(exc)})")
            port_down = True
    if runner.torque_maybe_on and on_exit == "hold" and not fault:
        result.notes.append("torque left on, holding the standing pose (--on-exit hold)")
        result.holding = True
        return
    with _sigint_deferred(result):
        _relax(runner, result, reopen, say, port_down=port_down)
    if runner.reopened and runner.bus is not None:
        try:
            runner.bus.close()
        except Exception:  # noqa: BLE001 - best effort on a port that may be gone again
            pass


def _faulted_off(runner: Stoppable, result: PlayResult) -> None:
    """Torque off on the servo the fault is about, at once: one sync write (no reply to wait
    for, so a silent servo costs nothing), then one confirmed write; the stand moves the others."""
    sid = result.fault_servo
    try:
        runner.bus.sync_write(Reg.TORQUE_ENABLE, {sid: 0})
    except (ServoError, *PORT_FAILURES):
        pass
    result.faulted_off_s = runner.clock()
    if result.reason != SERVO_GONE:
        try:
            runner.bus.write(sid, Reg.TORQUE_ENABLE, 0)
        except (ServoError, *PORT_FAILURES):
            pass


def _reopen_once(runner: Stoppable, result: PlayResult, reopen, say) -> bool:
    """The one attempt to reopen a lost port; True when ``runner.bus`` is the reopened bus."""
    if reopen is None or runner.reopened:
        return False
    runner.reopened = True
    try:
        runner.bus = reopen()
    except (GaitbotError, *PORT_FAILURES) as exc:
        runner.bus = None
        result.notes.append(f"could not reopen the port ({port_words(exc)})")
        return False
    say("reopened the port")
    return True


def _relax(runner: Stoppable, result: PlayResult, reopen: Callable[[], object] | None, say, *,
           port_down: bool) -> None:
    """Torque off on every servo, read back; after a lost port through the one reopened port."""
    failed = {sid: "the port is gone" for sid in runner.ids} if runner.bus is None else \
        relax_confirmed(runner.bus, runner.ids)
    if failed and port_down and _reopen_once(runner, result, reopen, say):
        failed = relax_confirmed(runner.bus, runner.ids)
    if failed and len(failed) == len(runner.ids) and len(set(failed.values())) == 1:
        result.notes.append(f"no servo confirmed torque off ({next(iter(failed.values()))})")
    else:
        for sid, why in failed.items():
            result.notes.append(f"servo {sid} ({runner.robot.joint_of_id(sid)}): torque off not confirmed ({why})")
    result.torque_off = not failed
    if not failed:
        result.torque_off_s = runner.clock()


def port_words(exc: BaseException) -> str:
    """What failed, in a few words: the port error's own message without the bus's fix."""
    sdk = getattr(exc, "sdk_message", None)
    if sdk:
        return f"{sdk} during {exc.operation}"
    return describe_port_failure(exc)


@contextlib.contextmanager
def _sigint_deferred(result: PlayResult):
    """Hold off Ctrl-C while torque is being turned off (main thread only); a press is noted."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pressed = []
    old = signal.signal(signal.SIGINT, lambda *_: pressed.append(1))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
        if pressed:
            result.notes.append("Ctrl-C while turning torque off: finished turning it off first")
