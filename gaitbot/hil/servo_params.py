"""Measured servo parameters: what ``gaitbot identify`` fits and the twin then uses, per joint.

The twin's servo (``gaitbot.twin.build``) is a position actuator whose torque is
``clamp(kp × (goal − q), ±τs)`` against a joint damping ``b`` and a rotor inertia
(armature) ``a``. Held in the air, a servo's position log tells three numbers apart, and
these are what we fit (our reading of "effective gain, damping, speed limit"):

* ``saturation_deg`` — the effective gain, as the position error at which the servo gives
  its full (stall) torque: ``kp = τs / saturation``. Smaller = stiffer.
* ``speed_limit_deg_s`` — the fastest the joint turns under full torque (the no-load
  speed): it sets the damping ``b = τs / speed_limit``.
* ``time_constant_s`` — how sluggishly the rotor answers, inertia over damping:
  ``a = b × time_constant``.

The stall torque ``τs`` stays the catalog's figure: a servo swinging a leg in the air never
works near stall, so its position log cannot tell a stronger servo from a less damped one
(both divide out of the motion). Report it against a loaded test if you need it.

Where they live: a ``[servo_params.JOINT]`` table per joint in the robot file (which
``gaitbot.robot`` accepts and keeps as plain data, ``Robot.servo_params``; its fields are
checked here), written atomically. (``NAME.servo.toml`` is a servo file now,
``gaitbot.servo.servo_file``: the side file these tables once fell back to is gone.)
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.files import load_toml
from gaitbot.robot import load_robot, write_robot_file
from gaitbot.servo.servo_file import get_servo

TABLE = "servo_params"
FIELDS = ("saturation_deg", "speed_limit_deg_s", "time_constant_s")


class ServoParamsError(GaitbotError):
    """A malformed servo-parameter table; names the file and field."""


@dataclass(frozen=True)
class ServoParams:
    """One joint's servo response. Units in the names; see the module docstring."""

    saturation_deg: float
    speed_limit_deg_s: float
    time_constant_s: float

    def __post_init__(self) -> None:
        for name in FIELDS:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ServoParamsError(f"{name}: {v!r} must be a positive number")

    def gains(self, stall_torque_nm: float) -> dict[str, float]:
        """The twin's figures: kp (N·m/rad), force limit (N·m), damping (N·m·s/rad), armature (kg·m²).

        The twin's own formula (``gaitbot.twin.build.measured_gains``), the one evolution uses."""
        from gaitbot.twin.build import measured_gains

        return measured_gains(stall_torque_nm, self.to_dict())

    def to_dict(self) -> dict[str, float]:
        """Plain data, the twin's ``servo_params`` entry for one joint."""
        return {f: float(getattr(self, f)) for f in FIELDS}

    def as_array(self) -> np.ndarray:
        return np.array([getattr(self, f) for f in FIELDS], dtype=float)

    @classmethod
    def from_array(cls, x: Sequence[float]) -> "ServoParams":
        return cls(*(float(v) for v in x))

    def relative_error(self, other: "ServoParams") -> dict[str, float]:
        """|self − other| / other, per field."""
        return {f: abs(getattr(self, f) - getattr(other, f)) / getattr(other, f) for f in FIELDS}


def default_params(morph, servo_name: str | None = None) -> ServoParams:
    """What the twin assumes without a measurement: the morphology's servo response and the
    catalog's no-load speed of ``servo_name`` (default the morphology's servo)."""
    servo = get_servo(servo_name or morph.servo)
    return ServoParams(saturation_deg=morph.servo_response.saturation_deg,
                       speed_limit_deg_s=math.degrees(servo.no_load_speed_rad_s),
                       time_constant_s=morph.servo_response.time_constant_s)


def as_plain(params: Mapping[str, ServoParams]) -> dict[str, dict[str, float]]:
    """joint → ``ServoParams`` as the twin's plain ``servo_params`` (``gaitbot.twin.evaluate``)."""
    return {joint: p.to_dict() for joint, p in params.items()}


def apply_to_model(mj_model, joint: str, params: ServoParams, stall_torque_nm: float) -> None:
    """Set joint ``joint``'s servo in a compiled ``MjModel`` (built by ``gaitbot.twin.build``) to
    ``params``: actuator gain and bias, force range, joint damping and armature. In place."""
    from gaitbot.twin.build import set_model_servo

    try:
        set_model_servo(mj_model, joint, params.gains(stall_torque_nm))
    except GaitbotError:
        raise ServoParamsError(f"joint {joint!r}: not in the twin model") from None


# --- files ----------------------------------------------------------------------------

def _parse_table(table, joint_names: Sequence[str], where: str) -> dict[str, ServoParams]:
    if not isinstance(table, Mapping):
        raise ServoParamsError(f"{where}: [{TABLE}] must hold one [{TABLE}.JOINT] table per measured joint")
    out = {}
    for joint, entry in table.items():
        if joint not in joint_names:
            raise ServoParamsError(f"{where}: {TABLE}.{joint}: no such joint; the joints: {', '.join(joint_names)}")
        if not isinstance(entry, Mapping):
            raise ServoParamsError(f"{where}: {TABLE}.{joint}: expected a table with {', '.join(FIELDS)}")
        missing = [f for f in FIELDS if f not in entry]
        if missing:
            raise ServoParamsError(f"{where}: {TABLE}.{joint}: missing {', '.join(missing)}; "
                                   "re-run gaitbot identify for this joint")
        try:
            out[joint] = ServoParams(**{f: entry[f] for f in FIELDS})
        except ServoParamsError as exc:
            raise ServoParamsError(f"{where}: {TABLE}.{joint}.{exc}") from None
    return out


def load_servo_params(robot_path: str | os.PathLike, joint_names: Sequence[str]) -> dict[str, ServoParams]:
    """Measured parameters by joint: the robot file's ``[servo_params]`` table, or none ({})."""
    robot_path = Path(robot_path)
    data = load_toml(robot_path, "robot file")
    return _parse_table(data[TABLE], joint_names, str(robot_path)) if TABLE in data else {}


def _table_text(params: Mapping[str, ServoParams], notes: Mapping[str, str]) -> str:
    lines = []
    for joint, p in params.items():
        note = notes.get(joint)
        lines.append(f"[{TABLE}.{joint}]" + (f"  # {note}" if note else ""))
        lines += [f"{f} = {getattr(p, f):.6g}" for f in FIELDS]
        lines.append("")
    return "\n".join(lines)


_HEADER = re.compile(r"^\s*\[+\s*([A-Za-z0-9_.\"' -]+?)\s*\]+")


def _strip_table(text: str) -> str:
    """``text`` without its ``[servo_params...]`` sections (every other line kept)."""
    out, skipping = [], False
    for line in text.splitlines():
        m = _HEADER.match(line)
        if m:
            skipping = m.group(1).split(".")[0].strip() == TABLE
        if not skipping:
            out.append(line)
    while out and not out[-1].strip():
        out.pop()
    return "\n".join(out) + "\n"


def save_servo_params(robot_path: str | os.PathLike, joint_names: Sequence[str],
                      new: Mapping[str, ServoParams], *, notes: Mapping[str, str] | None = None) -> Path:
    """Merge ``new`` (joint → params) into the robot file's table and write it atomically
    (``gaitbot.robot.write_robot_file``, which checks the result loads). Returns the path written.
    """
    robot_path = Path(robot_path)
    merged = dict(load_servo_params(robot_path, joint_names))
    merged.update(new)
    merged = {j: merged[j] for j in joint_names if j in merged}  # joint order
    notes = dict(notes or {})
    text = _strip_table(robot_path.read_text(encoding="utf-8"))
    text += "\n# measured by gaitbot identify; the twin uses these for these joints\n" + _table_text(merged, notes)
    return write_robot_file(robot_path, text)


def robot_twin_servos(robot_path: str | os.PathLike) -> tuple[str, dict[str, dict[str, Any]]]:
    """What ``gaitbot evolve --robot`` evolves on: the robot file's model (a name, or its .toml
    resolved beside the robot file) and a twin servo entry per joint: the ``gaitbot identify``
    table where the file has one (its stall torque the joint's own servo's), else the joint's
    servo as the catalog measured it (``bam-m1``, with the file's gain and supply)."""
    robot = load_robot(robot_path)
    src = robot.model_source or robot.model
    model = str((Path(robot_path).parent / src).resolve()) if src.endswith(".toml") else src
    measured = as_plain(load_servo_params(robot_path, robot.joint_names))
    for joint, entry in measured.items():
        entry["servo"] = robot.joint(joint).servo
    return model, {js.joint: measured.get(js.joint) or js.twin_servo() for js in robot.joints}
