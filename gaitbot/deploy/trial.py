"""One trial on the real robot: play a gait for a while, then ask how far it went.

``gaitbot adapt --port P --robot R`` searches a repertoire on the robot itself (trial and
error after damage, Cully et al. 2015): each trial is an ordinary deploy (checks, ramp,
absolute schedule, stand, torque off) of one stored gait, and the distance is what the user
measures from a start mark (or reads from a twin-driven emulator, ``gaitbot emulate
--robot``). Nothing here knows of repertoires or evolution: a gait in, a distance out.
"""

from __future__ import annotations

import os
from typing import Callable

from gaitbot.deploy.plan import plan
from gaitbot.deploy.player import play
from gaitbot.deploy.preflight import DeployError
from gaitbot.deploy.session import bus_opener
from gaitbot.deploy.stop import FINISHED, INTERRUPTED, PlayResult
from gaitbot.errors import GaitbotError
from gaitbot.gait import Gait
from gaitbot.robot import load_robot_and_calibration


class RobotTrials:
    """The robot at ``port``, opened once for a series of trials (``with RobotTrials(...) as t``).

    ``t.play(gait, duration_s=...)`` is one ordinary deploy on the open bus (checks, ramp,
    absolute schedule, stand, torque off). A trial that does not finish (a servo fault, a lost
    port) stops the series with a one-line ``DeployError`` (exit 1): the robot needs a person
    before the next trial; Ctrl-C stops it as ``KeyboardInterrupt`` (exit 130), torque off. The port is closed on leaving, torque already off.
    """

    def __init__(self, robot_path: str | os.PathLike, port: str, *,
                 calibration_path: str | os.PathLike | None = None, latency_ms: float | None = None,
                 say: Callable[[str], None] = print, open_bus: Callable[..., object] | None = None) -> None:
        self.calibration = load_robot_and_calibration(robot_path, calibration_path)
        self._open = bus_opener(self.calibration.robot, port, latency_ms=latency_ms, open_bus=open_bus)
        self.say, self.bus = say, None

    def __enter__(self) -> "RobotTrials":
        self.bus = self._open()
        return self

    def __exit__(self, *exc) -> None:
        try:
            self.bus.close()
        except Exception:  # noqa: BLE001 - the port may be gone; closing is best effort
            pass

    def play(self, gait: Gait, *, duration_s: float) -> PlayResult:
        p = plan(gait, self.calibration, duration_s=duration_s)
        result = play(p, self.bus, on_exit="relax", say=self.say, reopen=self._open)
        if result.reason == INTERRUPTED:  # Ctrl-C: torque is off; the command exits 130 like deploy
            raise KeyboardInterrupt
        if result.reason != FINISHED:  # a fault: exit 1, as gaitbot deploy does
            err = DeployError(f"the trial stopped early ({result.reason}: {result.message}; {result.torque_state}); "
                              "see to the robot, then run gaitbot adapt again")
            err.exit_code = 1
            raise err
        return result


def ask_distance(prompt: str, *, read: Callable[[str], str] = input, say: Callable[[str], None] = print) -> float:
    """The distance (m) the user measured: asked until it is a number ≥ 0; end of input is an error."""
    while True:
        try:
            text = read(prompt)
        except EOFError:
            raise GaitbotError("no distance given (end of input); measure the walk and type it in metres, "
                               "e.g. 0.42") from None
        try:
            value = float(text.strip().removesuffix("m").strip())
        except ValueError:
            value = -1.0
        if value >= 0.0 and value == value and value != float("inf"):
            return value
        say(f"{text.strip()!r} is not a distance; type metres walked from the start mark, e.g. 0.42")
