"""The twin's check before anything moves, shared by ``gaitbot deploy`` and ``gaitbot upload``.

Here, at the command-line floor, by decision (issue 26): ``gaitbot.deploy`` and
``gaitbot.board`` import no twin (a Raspberry Pi that only plays gaits needs no MuJoCo), so the
command replays the gait in this robot's twin (``gaitbot.hil.predict.predict_trip``: the same
servos ``gaitbot emulate --robot`` serves, the player's ramp and schedule, the robot file's
``[stall]`` limits) and refuses a predicted trip or flip before a port is opened.
"""

from __future__ import annotations

import os
from typing import Callable


def check_in_twin(gait, calibration, *, robot_path: str | os.PathLike, switches: int, period_s: float,
                  force: bool, say: Callable[[str], None]) -> None:
    """Replay ``gait`` in the robot's twin; a trip or a flip raises ``GaitbotError`` (exit 2) naming
    the joint, the time and the fix, unless ``force`` (then a warning line through ``say``)."""
    from gaitbot.errors import GaitbotError
    from gaitbot.hil.predict import predict_trip
    from gaitbot.hil.servo_params import load_servo_params

    params = load_servo_params(robot_path, calibration.robot.joint_names)
    trip = predict_trip(calibration, gait, switches=switches, period_s=period_s, servo_params=params)
    if trip is None:
        say(f"twin: plays to the end upright on {calibration.robot.name} (no stall, overload or flip predicted)")
        return
    when = f" after {trip.t_s:.1f} s" if trip.kind == "flip" else ""
    problem = f"in {calibration.robot.name}'s twin this gait {trip.words()}{when}"
    if force:
        say(f"warning: {problem}; playing it anyway (--force)")
        return
    raise GaitbotError(f"{problem}; nothing was moved: evolve a gait for this robot "
                       f"(`gaitbot evolve --robot {robot_path}`), or --force to play it anyway")
