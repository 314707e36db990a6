"""Calibration on the robot: find each joint's neutral tick and direction by hand, torque off.

The procedure (``calibrate``), every prompt through an injectable ``ask`` function:

1. every servo must answer with the robot file's model (all problems named in one message);
2. torque off on every servo, so the legs move freely by hand;
3. "hold every leg straight down" → the present ticks are the neutral ticks (180°);
4. for each joint in turn, "swing it forward" → the sign of the tick change gives the
   direction: forward is *below* 180° (THESIS.md §2's convention: 0° straight up, 90°
   forward, 180° straight down; the twin's hinge angles grow backward), so
   ``direction = -sign(forward tick − neutral tick)``;
5. a summary (neutral, direction, soft limits 180° ± 75° clamped to the servo's range) and
   a yes/no question; only a "y" writes the file, atomically.

Ctrl-C (or end of input) at any prompt leaves no file and no torque on: the file is written
last in one atomic rename, and torque is turned off again on the way out, whatever happens.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable

from gaitbot.deploy.preflight import check_servos, sync_position_gains, sync_position_limits
from gaitbot.errors import GaitbotError
from gaitbot.robot import DEFAULT_SOFT_MARGIN_DEG, Calibration, Robot, calibration_from_neutrals, format_joint_table
from gaitbot.servo.catalog import Reg

#: A swing smaller than this (degrees) is too small to tell the direction; the prompt repeats.
MIN_SWING_DEG = 10.0
#: Prompts repeated before a joint that does not move is given up on.
MAX_TRIES = 3


class CalibrationAborted(GaitbotError):
    """The user declined, or input ended, before the calibration was written."""


def calibrate(bus, robot: Robot, out_path: str | os.PathLike, *, ask: Callable[[str], str] | None = None,
              say: Callable[[str], None] | None = None,
              margin_deg: float = DEFAULT_SOFT_MARGIN_DEG) -> Calibration:
    """Run the interactive procedure on ``bus`` and write the calibration to ``out_path``.

    ``ask(prompt) -> answer`` and ``say(line)`` default to ``input`` and ``print`` (looked up
    when called).

    Returns the calibration written. Raises ``CalibrationAborted`` when the user says no or
    input ends; ``KeyboardInterrupt`` passes through. Either way no file is written and
    torque is off on every servo that answers.
    """
    ask = ask or (lambda prompt: input(prompt))
    say = say or print
    out_path = Path(out_path)
    ids = list(robot.servo_ids)
    check_servos(bus, robot)
    try:
        bus.set_torque(ids, False)
        _ask(ask, "Torque is off. Hold every leg straight down (every segment pointing at the floor), "
                  "then press Enter: ")
        got = bus.sync_read(Reg.PRESENT_POSITION, ids)
        neutral = {j.joint: int(got[j.servo_id]) for j in robot.joints}
        for j in robot.joints:  # a badly seated horn is told now, before any joint is swung
            neutral[j.joint] = _seated_neutral(bus, j, neutral[j.joint], ask, say, margin_deg)
        directions = {}
        for j in robot.joints:
            tpd = j.servo_model.ticks_per_rev / 360.0
            for _attempt in range(MAX_TRIES):
                _ask(ask, f"Swing {j.joint} (servo {j.servo_id}) forward, its lower end toward the robot's "
                          "front, by about 30°; hold it there and press Enter: ")
                tick = int(bus.read(j.servo_id, Reg.PRESENT_POSITION))
                moved_deg = (tick - neutral[j.joint]) / tpd
                if abs(moved_deg) >= MIN_SWING_DEG:
                    directions[j.joint] = -1 if moved_deg > 0 else 1
                    say(f"  {j.joint}: moved {abs(moved_deg):.0f}°, direction {directions[j.joint]:+d}")
                    break
                say(f"  {j.joint}: moved only {abs(moved_deg):.1f}° (need ≥ {MIN_SWING_DEG:g}°); swing it further")
            else:
                raise GaitbotError(f"joint {j.joint} (servo {j.servo_id}) did not move {MIN_SWING_DEG:g}° in "
                                   f"{MAX_TRIES} tries; is servo {j.servo_id} really on that joint? "
                                   "Check the ids in the robot file")
        cal = calibration_from_neutrals(robot, neutral, directions, margin_deg=margin_deg, path=out_path)
        say(format_joint_table(cal))
        verb = "Replace" if out_path.exists() else "Write"
        answer = _ask(ask, f"{verb} {out_path}? [y/N] ").strip().lower()
        if answer not in ("y", "yes"):
            raise CalibrationAborted(f"calibration not written ({out_path} left as it was)")
        cal.save(out_path)
        say(f"wrote {out_path}")
        for line in sync_position_limits(bus, cal, always=True):  # the servos refuse goals beyond them
            say(line)
        for line in sync_position_gains(bus, robot):  # the twin's controller, on the servo
            say(line)
        return cal
    finally:
        _torque_off_quietly(bus, ids)


def _seated_neutral(bus, j, tick: int, ask, say, margin_deg: float) -> int:
    """``tick`` if the joint's horn leaves 70° each way from it; else say so at once and offer
    to re-seat that horn and read it again (``MAX_TRIES`` times)."""
    from gaitbot.robot import RobotError, soft_limits

    m = j.servo_model
    for attempt in range(MAX_TRIES):
        try:
            soft_limits(tick, m.ticks_per_rev, m.max_tick, margin_deg=margin_deg)
            return tick
        except RobotError as exc:
            problem = f"joint {j.joint} (servo {j.servo_id}): {exc}"
        if attempt == MAX_TRIES - 1:
            break
        say(f"  {problem}")
        _ask(ask, f"Re-seat the horn of {j.joint} (servo {j.servo_id}), hold that leg straight down again and "
                  "press Enter (Ctrl-C stops): ")
        tick = int(bus.read(j.servo_id, Reg.PRESENT_POSITION))
    raise GaitbotError(f"{problem} (still after {MAX_TRIES} tries); nothing was written")


def _ask(ask: Callable[[str], str], prompt: str) -> str:
    try:
        return ask(prompt)
    except EOFError:
        raise CalibrationAborted("input ended before the calibration was finished; nothing was written") from None


def _torque_off_quietly(bus, ids: list[int]) -> None:
    from gaitbot.servo.bus import ServoError

    try:
        bus.set_torque(ids, False)
    except (ServoError, OSError):
        for sid in ids:
            try:
                bus.set_torque([sid], False)
            except (ServoError, OSError):
                pass
