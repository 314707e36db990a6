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
                  force: bool, say: Callable[[str], None], dry_run: bool = False) -> None:
    """Replay ``gait`` in the robot's twin; a trip or a flip raises ``GaitbotError`` (exit 2) naming
    the joint, the time and the fix, unless ``force`` (then a warning line through ``say``).
    ``dry_run``: say what the command would do instead (a dry run shows, it refuses nothing)."""
    from gaitbot.errors import GaitbotError
    from gaitbot.hil.predict import predict_trip
    from gaitbot.hil.servo_params import load_servo_params

    params = load_servo_params(robot_path, calibration.robot.joint_names)
    trip = predict_trip(calibration, gait, switches=switches, period_s=period_s, servo_params=params)
    if trip is None:
        say(f"twin: plays to the end upright on {calibration.robot.name} (no stall, overload or flip predicted)")
        return
    when = f" after {trip.t_s:.1f} s" if trip.kind == "flip" and not trip.in_stand else ""
    problem = f"in {calibration.robot.name}'s twin this gait {trip.words()}{when}"
    fix = f"evolve a gait for this robot (`gaitbot evolve --robot {robot_path}`), or --force to play it anyway"
    if force:
        say(f"warning: {problem}; playing it anyway (--force)")
    elif dry_run:
        say(f"warning: {problem}; without --dry-run it would be refused: {fix}")
    else:
        raise GaitbotError(f"{problem}; nothing was moved: {fix}")


def protection_line(gait_path: str | os.PathLike, *, robot_path: str | os.PathLike | None = None) -> str:
    """One line: what the robot's protections would do with the gait file in the twin —
    "protections: would trip fl_knee's stall guard at 6.3 s", "protections: ends on its back",
    or "protections: none trips, ends upright". ``robot_path``: in that robot's twin, as
    ``deploy`` would play it (``DEFAULT_CYCLES`` cycles); else on the body and servos its run
    scored it on, for its own duration, with the run's ``[stall]`` limits (``protect``) or the
    twin's defaults."""
    from gaitbot.evolve.replay import gait_body
    from gaitbot.gait import Gait
    from gaitbot.protections import StallLimits
    from gaitbot.twin.protect import first_trip

    gait = Gait.load(gait_path)
    if robot_path is not None:
        from gaitbot.deploy.schedule import DEFAULT_CYCLES
        from gaitbot.hil.predict import predict_trip
        from gaitbot.hil.servo_params import load_servo_params
        from gaitbot.robot import load_robot_and_calibration

        cal = load_robot_and_calibration(robot_path)
        trip = predict_trip(cal, gait, switches=DEFAULT_CYCLES * gait.n_poses, period_s=gait.pose_s,
                            servo_params=load_servo_params(robot_path, cal.robot.joint_names))
    else:
        morph, servo_params = gait_body(gait, path=gait_path)
        limits = gait.provenance.get("protect")
        trip = first_trip(morph, gait, duration_s=float(gait.provenance.get("duration_s", 20.0)),
                          servo_params=servo_params, protect=StallLimits(**limits) if limits else None)
    return f"protections: {trip.words() if trip else 'none trips, ends upright'}"
