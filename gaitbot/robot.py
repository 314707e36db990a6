"""The robot file and its calibration: which servo drives which joint, and the one angle ↔ tick map.

Every part of gaitbot that turns a joint angle into a servo tick (the player, the firmware
upload, the hardware-in-the-loop emulator) goes through :class:`Calibration` here, so a
calibration bug shows up everywhere at once, never in one path only.

The robot file (TOML) says which body the robot is and how its servos are wired::

    format = "gaitbot.robot/1"
    name = "thesis-1-xl430"         # optional, for messages; the file's stem if absent
    model = "thesis-1"              # a built-in twin model, or a model file (relative to this file)

    [bus]
    protocol = "dynamixel2"         # dynamixel1 | dynamixel2 | feetech
    baud = 1000000                  # bit/s

    [joints]                        # one entry per joint of the model, any order
    fl_hip = { id = 1, servo = "xl430-w250" }
    fl_knee = { id = 2, servo = "xl430-w250", kp = 640, vin_v = 12.0 }   # optional settings
    ...

    [servo_params.fl_hip]           # optional: measured servo response (gaitbot identify)
    ...

    [world]                         # optional: how this robot's world differs from the twin's
    friction = 0.82                 # (gaitbot.world's factors; gaitbot fit-twin writes it)
    torque = 0.9
    [world.fit]                     # optional: where the values came from (plain data, kept)
    ...

A joint's optional ``kp`` is its servo's firmware position P gain (Dynamixel Position P
Gain / P Gain, Feetech P coefficient; register units; default the catalog's factory value)
and ``vin_v`` its supply voltage (default the catalog's); the twin's measured servo
(``gaitbot.servo.law``) uses exactly these, and ``gaitbot deploy`` / ``calibrate`` must write
``kp`` to the servo so the real one matches.

Checked on load: every joint of the model has exactly one servo, ids are unique and on the
wire's id range, servo models are in the catalog and speak the bus's protocol at its baud
rate, and every servo's range can hold 110°–250° (140°).

The calibration file (TOML, one per robot, by default beside the robot file:
``NAME.robot.toml`` → ``NAME.calibration.toml``) gives per joint the tick at 180° (the
segment straight down), the direction (+1, or −1 for a servo mounted mirrored) and soft
limits in ticks::

    format = "gaitbot.calibration/1"
    robot = "thesis-1-xl430"        # the robot it was made for (checked against the robot file)

    [joints.fl_hip]
    neutral_tick = 2048
    direction = 1
    min_tick = 1195
    max_tick = 2901

The one mapping, used everywhere (``ticks_per_rev`` from the servo catalog: 4096 for X
series and STS, 1228.8 for servos with 1024 ticks over 300°)::

    tick = neutral_tick + round(direction × (angle_deg − 180) × ticks_per_rev / 360)
    angle_deg = 180 + direction × (tick − neutral_tick) × 360 / ticks_per_rev

``round`` is half away from zero, applied to the offset from neutral (our reading), so a
mirrored joint's ticks are the exact mirror of its twin's about the neutral tick. The
formula lives once, in :func:`angle_to_tick`; ``Calibration.angles_to_ticks`` (a table) and
``JointCalibration.tick`` (one joint) both call it. A tick outside a joint's soft limits is
refused (:class:`TickLimitError`) naming the joint and the angle, before anything is sent to
a servo.

This module imports the servo catalog, the gait module and the twin's plain-data
morphology (no MuJoCo).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.files import load_toml, toml_value, write_text_atomic
from gaitbot.gait import ANGLE_MAX_DEG, ANGLE_MIN_DEG, STRAIGHT_DOWN_DEG, Gait
from gaitbot.servo.catalog import (
    BAM_M1,
    SERVO_ID_MAX,
    SERVOS,
    STALL_DEFAULTS,
    Protocol,
    ServoModel,
    StallLimits,
    is_servo_file,
)
from gaitbot.servo.servo_file import get_servo, resolve_servo_ref
from gaitbot.world import WorldError, check_world

ROBOT_FORMAT = "gaitbot.robot/1"
CALIBRATION_FORMAT = "gaitbot.calibration/1"
#: Degrees of range a servo must offer to hold the thesis's 110°–250°.
NEEDED_SPAN_DEG = ANGLE_MAX_DEG - ANGLE_MIN_DEG
#: Default soft limits written by ``gaitbot calibrate`` and in the examples: 180° ± this.
DEFAULT_SOFT_MARGIN_DEG = 75.0


class RobotError(GaitbotError):
    """A robot or calibration file that is malformed or does not fit the model; names the field."""


class TickLimitError(RobotError):
    """A commanded angle whose tick falls outside the joint's soft limits."""


# --- the robot file ------------------------------------------------------------------

@dataclass(frozen=True)
class JointServo:
    """One joint's servo: its bus id and catalog model name; its firmware P gain ``kp`` and
    supply ``vin_v`` when the robot file sets them (None: the catalog's defaults)."""

    joint: str
    servo_id: int
    servo: str  # a catalog name, or a servo file's absolute path (``ServoModel.ref``)
    kp: float | None = None
    vin_v: float | None = None
    #: The servo resolved once, when the robot file was read (None: resolved on first use).
    resolved: ServoModel | None = field(default=None, compare=False, repr=False)

    def twin_servo(self) -> dict[str, Any]:
        """The twin's ``bam-m1`` entry for this joint (``gaitbot.twin.build``'s servo_params)."""
        entry: dict[str, Any] = {"servo_model": BAM_M1, "servo": self.servo}
        if self.kp is not None:
            entry["kp"] = self.kp
        if self.vin_v is not None:
            entry["vin_v"] = self.vin_v
        return entry

    @property
    def servo_model(self) -> ServoModel:
        return self.resolved if self.resolved is not None else get_servo(self.servo)


@dataclass(frozen=True)
class Robot:
    """A physical robot: the body (``model``), the bus, and a servo for every joint.

    ``joints`` is in the model's joint order (the gait's column order), whatever order the
    file lists them in. ``path`` is the robot file it came from (None when built in code).
    """

    name: str
    model: str
    joints: tuple[JointServo, ...]
    protocol: Protocol
    baud: int
    model_source: str = ""
    path: Path | None = None
    #: Measured servo response per joint (``gaitbot identify`` writes it, ``gaitbot.hil`` reads
    #: it); kept as plain data here, its fields checked by ``gaitbot.hil.servo_params``.
    servo_params: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    #: Stall protection (``[stall]`` in the robot file); None: the protocol family's defaults
    #: (``gaitbot.servo.catalog.STALL_DEFAULTS``). Read ``stall_limits``.
    stall: StallLimits | None = None
    #: The robot's world (``[world]``): ``gaitbot.world`` factor → value, the twin's own where
    #: absent; the twin-driven emulator, ``gaitbot simulate --robot`` and ``evolve --robot`` play it.
    world: Mapping[str, float] = field(default_factory=dict)
    #: Where the world came from (``[world.fit]``, written by ``gaitbot fit-twin``), plain data.
    world_fit: Mapping[str, Any] = field(default_factory=dict)

    @property
    def stall_limits(self) -> StallLimits:
        return self.stall or STALL_DEFAULTS[self.protocol]

    def __post_init__(self) -> None:
        object.__setattr__(self, "joints", tuple(self.joints))
        object.__setattr__(self, "protocol", Protocol(self.protocol))
        _validate_robot(self)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names in the model's (and every gait's) column order."""
        return tuple(j.joint for j in self.joints)

    @property
    def servo_ids(self) -> tuple[int, ...]:
        """Servo ids in joint order."""
        return tuple(j.servo_id for j in self.joints)

    @property
    def servos(self) -> dict[int, str]:
        """Servo id → catalog model name, the ``servos`` argument of ``open_bus``."""
        return {j.servo_id: j.servo for j in self.joints}

    def joint(self, name: str) -> JointServo:
        """The joint called ``name``; raises listing the robot's joints."""
        for j in self.joints:
            if j.joint == name:
                return j
        raise RobotError(f"robot {self.name!r} has no joint {name!r}; its joints: {', '.join(self.joint_names)}")

    def joint_of_id(self, servo_id: int) -> str:
        """The joint that servo ``servo_id`` drives (``"?"`` if none)."""
        for j in self.joints:
            if j.servo_id == servo_id:
                return j.joint
        return "?"

    def check_gait(self, gait: Gait) -> None:
        """Refuse a gait made for another model or with other joints than this robot's."""
        if gait.model != self.model:
            raise RobotError(f"gait is for model {gait.model!r} but robot {self.name!r} is a {self.model!r}; "
                             "evolve a gait for this model or use the matching robot file")
        if tuple(gait.joints) != self.joint_names:
            if set(gait.joints) == set(self.joint_names):
                raise RobotError(f"gait joints {list(gait.joints)} are in another order than robot "
                                 f"{self.name!r}'s {list(self.joint_names)}; re-export the gait for this model")
            missing = sorted(set(self.joint_names) - set(gait.joints))
            extra = sorted(set(gait.joints) - set(self.joint_names))
            raise RobotError(f"gait joints differ from robot {self.name!r}'s: missing {missing}, "
                             f"unknown {extra}; the gait was made for another body")

    def calibration_path(self) -> Path:
        """Where this robot's calibration lives by default: beside the robot file."""
        if self.path is None:
            raise RobotError(f"robot {self.name!r} has no file; pass the calibration file explicitly")
        return default_calibration_path(self.path)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, base_dir: str | os.PathLike = ".",
                  joint_names: Sequence[str] | None = None, path: Path | None = None) -> "Robot":
        """Parse robot-file content; raises ``RobotError`` naming the bad field.

        ``joint_names``: the model's joints in order; looked up from the twin's morphology
        (built-in name, or a model file relative to ``base_dir``) when None.
        """
        if not isinstance(data, Mapping):
            raise RobotError("robot file: expected a TOML table at the top level")
        fmt = data.get("format")
        if fmt != ROBOT_FORMAT:
            raise RobotError(f"format: {fmt!r} is not a robot file format this version reads "
                             f"(expected {ROBOT_FORMAT!r})")
        known = {"format", "name", "model", "bus", "joints", "servo_params", "stall", "world"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise RobotError(f"{unknown[0]}: unknown field; a robot file has: {', '.join(sorted(known))}")
        model_src = data.get("model")
        if not isinstance(model_src, str) or not model_src:
            raise RobotError("model: expected a built-in model name (e.g. \"thesis-1\") or a model file path")
        name = data.get("name", _stem(path) if path else model_src)
        if not isinstance(name, str) or not name:
            raise RobotError("name: expected a non-empty string")
        protocol, baud = _bus(data.get("bus"))
        if joint_names is None:
            model_name, joint_names = _model_joints(model_src, Path(base_dir))
        else:
            model_name = model_src
        joint_names = tuple(joint_names)
        joints = _joints(data.get("joints"), joint_names, model_name, Path(base_dir))
        params = _servo_params(data.get("servo_params", {}), joint_names, model_name)
        world, world_fit = _world(data.get("world", {}))
        return cls(name=name, model=model_name, joints=joints, protocol=protocol, baud=baud,
                   model_source=model_src, path=path, servo_params=params,
                   stall=_stall_limits(data.get("stall"), protocol), world=world, world_fit=world_fit)

    def to_toml(self) -> str:
        """The robot file's text (joints in model order)."""
        lines = [f'format = "{ROBOT_FORMAT}"', f"name = {_q(self.name)}",
                 f"model = {_q(self.model_source or self.model)}", "", "[bus]",
                 f'protocol = "{self.protocol.value}"', f"baud = {self.baud}", "", "[joints]"]
        for j in self.joints:
            extra = "".join(f", {k} = {v!r}" for k, v in (("kp", j.kp), ("vin_v", j.vin_v)) if v is not None)
            lines.append(f'{j.joint} = {{ id = {j.servo_id}, servo = "{j.servo}"{extra} }}')
        if self.stall is not None:
            st = self.stall
            lines += ["", "[stall]", f"error_deg = {st.error_deg!r}", f"load_pct = {st.load_pct!r}",
                      f"timeout_s = {st.timeout_s!r}", f"enabled = {'true' if st.enabled else 'false'}"]
        for joint, params in self.servo_params.items():
            lines += ["", f"[servo_params.{joint}]"]
            lines += [f"{k} = {_q(v) if isinstance(v, str) else repr(v)}" for k, v in params.items()]
        if self.world or self.world_fit:
            lines += ["", "[world]"] + [f"{k} = {float(v)!r}" for k, v in self.world.items()]
            lines += _toml_table("world.fit", self.world_fit)
        return "\n".join(lines) + "\n"


def _toml_value(v: Any) -> str:
    try:
        return toml_value(v)
    except TypeError as exc:
        raise RobotError(f"robot file: {exc}") from None


def _toml_table(name: str, table: Mapping[str, Any]) -> list[str]:
    """``[name]`` with its plain values, then its sub-tables (``[name.key]``); empty: nothing."""
    if not table:
        return []
    lines = ["", f"[{name}]"] + [f"{k} = {_toml_value(v)}" for k, v in table.items() if not isinstance(v, Mapping)]
    for k, v in table.items():
        if isinstance(v, Mapping):
            lines += _toml_table(f"{name}.{k}", v)
    return lines


def _world(table: Any) -> tuple[dict[str, float], dict[str, Any]]:
    """``[world]`` → (factor → value, checked by ``gaitbot.world``; the ``[world.fit]`` provenance)."""
    if not isinstance(table, Mapping):
        raise RobotError("world: expected a [world] table of factors, e.g. friction = 0.8")
    fit = table.get("fit", {})
    if not isinstance(fit, Mapping):
        raise RobotError("world.fit: expected a table (where the world came from)")
    try:
        world = check_world({k: v for k, v in table.items() if k != "fit"}, what="world")
    except WorldError as exc:
        raise RobotError(str(exc)) from None
    return world, dict(fit)


#: The ``[stall]`` fields: name -> (check, what it must be).
_STALL_FIELDS = {
    "error_deg": (lambda v: 0 < v <= 180, "degrees in (0, 180]"),
    "load_pct": (lambda v: 0 < v <= 100, "percent of maximum load in (0, 100]"),
    "timeout_s": (lambda v: 0 < v <= 10, "seconds in (0, 10]"),
}


def _bus(bus: Any) -> tuple[Protocol, int]:
    """A robot file's ``[bus]``: (protocol, baud in bit/s)."""
    if not isinstance(bus, Mapping):
        raise RobotError("bus: missing; expected a table with protocol and baud")
    bad = sorted(set(bus) - {"protocol", "baud"})
    if bad:
        raise RobotError(f"bus.{bad[0]}: unknown field; [bus] has protocol and baud")
    if "protocol" not in bus:
        raise RobotError(f"bus.protocol: missing; give one of {', '.join(p.value for p in Protocol)}")
    try:
        protocol = Protocol(bus.get("protocol"))
    except ValueError:
        raise RobotError(f"bus.protocol: {bus.get('protocol')!r} is not a protocol; expected one of "
                         f"{', '.join(p.value for p in Protocol)}") from None
    baud = bus.get("baud", 1_000_000)
    if isinstance(baud, bool) or not isinstance(baud, int) or baud <= 0:
        raise RobotError(f"bus.baud: {baud!r} is not a baud rate in bit/s (e.g. 1000000)")
    return protocol, baud


def _joints(table: Any, joint_names: tuple[str, ...], model_name: str, base_dir: Path) -> tuple[JointServo, ...]:
    """A robot file's ``[joints]``: one servo per joint of the model, in the model's order."""
    if not isinstance(table, Mapping) or not table:
        raise RobotError(f"joints: missing; expected one entry per joint of {model_name!r}: "
                         f"{', '.join(joint_names)}")
    unknown = [j for j in table if j not in joint_names]
    if unknown:
        raise RobotError(f"joints.{unknown[0]}: model {model_name!r} has no such joint; "
                         f"its joints: {', '.join(joint_names)}")
    missing = [j for j in joint_names if j not in table]
    if missing:
        raise RobotError(f"joints: no servo for {', '.join(missing)} of model {model_name!r}; "
                         "every joint needs exactly one servo")
    return tuple(_joint_servo(jn, table[jn], base_dir) for jn in joint_names)


def _joint_servo(jn: str, entry: Any, base_dir: Path) -> JointServo:
    """One ``joints.JOINT`` entry: ``{ id = N, servo = "model" }`` and optionally kp, vin_v; a servo
    file's path is from the robot file's folder ``base_dir``."""
    if not isinstance(entry, Mapping):
        raise RobotError(f"joints.{jn}: expected {{ id = N, servo = \"model\" }}")
    bad = sorted(set(entry) - {"id", "servo", "kp", "vin_v"})
    if bad:
        raise RobotError(f"joints.{jn}.{bad[0]}: unknown field; a joint has id, servo and optionally "
                         "kp (firmware P gain) and vin_v (supply voltage)")
    for key, what in (("id", "the servo's id (an integer)"), ("servo", f"its model, one of {', '.join(SERVOS)}")):
        if key not in entry:
            raise RobotError(f"joints.{jn}.{key}: missing; give {what}")
    sid = entry.get("id")
    if isinstance(sid, bool) or not isinstance(sid, int):
        raise RobotError(f"joints.{jn}.id: {sid!r} is not a servo id (an integer)")
    servo = entry.get("servo")
    if not isinstance(servo, str) or not (servo.lower() in SERVOS or is_servo_file(servo)):
        raise RobotError(f"joints.{jn}.servo: {servo!r} is not a known servo model; "
                         f"known models: {', '.join(SERVOS)} (or a NAME.servo.toml file)")
    try:
        model = get_servo(resolve_servo_ref(servo, base_dir))
    except GaitbotError as exc:
        raise RobotError(f"joints.{jn}.servo: {exc}") from None
    settings = {}
    for key, what in (("kp", "the firmware P gain, register units"), ("vin_v", "the supply, volts")):
        if key in entry:
            v = entry[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise RobotError(f"joints.{jn}.{key}: {v!r} must be a positive number ({what})")
            settings[key] = float(v)
    return JointServo(jn, sid, model.ref, **settings, resolved=model)


def _servo_params(params: Any, joint_names: tuple[str, ...], model_name: str) -> dict[str, dict[str, Any]]:
    """A robot file's ``[servo_params.JOINT]`` tables, as plain data (checked by hil.servo_params)."""
    if not isinstance(params, Mapping) or not all(isinstance(v, Mapping) for v in params.values()):
        raise RobotError("servo_params: expected a [servo_params.JOINT] table per measured joint")
    unknown = [j for j in params if j not in joint_names]
    if unknown:
        raise RobotError(f"servo_params.{unknown[0]}: model {model_name!r} has no such joint; "
                         f"its joints: {', '.join(joint_names)}")
    return {j: dict(v) for j, v in params.items()}


def _stall_limits(table: Any, protocol: Protocol) -> StallLimits | None:
    """``[stall]`` of a robot file over the family's defaults; None when absent."""
    if table is None:
        return None
    if not isinstance(table, Mapping):
        raise RobotError("stall: expected a table with error_deg, load_pct, timeout_s, enabled")
    bad = sorted(set(table) - {*_STALL_FIELDS, "enabled"})
    if bad:
        raise RobotError(f"stall.{bad[0]}: unknown field; [stall] has error_deg, load_pct, timeout_s, enabled")
    base = STALL_DEFAULTS[protocol]
    values = {}
    for name, (ok, what) in _STALL_FIELDS.items():
        v = table.get(name, getattr(base, name))
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not ok(v):
            raise RobotError(f"stall.{name}: {v!r} is not {what}")
        values[name] = float(v)
    enabled = table.get("enabled", True)
    if not isinstance(enabled, bool):
        raise RobotError(f"stall.enabled: {enabled!r} is not true or false")
    return StallLimits(enabled=enabled, **values)


def write_robot_file(path: str | os.PathLike, content: "Robot | str") -> Path:
    """The one writer of robot files: ``content`` (a ``Robot``, written as its ``to_toml()``, or
    the whole text of an edited robot file, as ``gaitbot identify`` keeps a user's comments)
    written atomically (``gaitbot.files``) to ``path``, its folder made; returns the path.

    ``gaitbot import-robot`` writes new robot files and ``gaitbot.hil.servo_params`` the
    ``[servo_params]`` tables of existing ones through here; nothing else writes one.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_text_atomic(path, content.to_toml() if isinstance(content, Robot) else content)


def load_robot(path: str | os.PathLike, *, joint_names: Sequence[str] | None = None) -> Robot:
    """Read and check a robot file; every problem is a one-line ``RobotError`` naming the file."""
    path = Path(path)
    try:
        data = load_toml(path, "robot file")
    except GaitbotError as exc:
        raise RobotError(str(exc)) from None
    try:
        return Robot.from_dict(data, base_dir=path.parent, joint_names=joint_names, path=path)
    except RobotError as exc:
        raise RobotError(f"{path}: {exc}") from None


def model_given(text: str) -> str:
    """What a command's MODEL argument names, as ``twin.morphology.load_model`` takes it: a robot
    file (``NAME.robot.toml``) gives its body (a built-in name, or its body file resolved beside
    it); a model name or body file is itself. ``check-model``, ``models`` and ``export-mjcf``
    all take the same."""
    if not str(text).endswith(".robot.toml"):
        return str(text)
    robot = load_robot(text)
    src = robot.model_source or robot.model
    return str(Path(text).parent / src) if src.endswith(".toml") else src


def _stem(path: Path) -> str:
    """``NAME.robot.toml`` or ``NAME.toml`` → ``NAME``."""
    name = Path(path).name
    for suffix in (".robot.toml", ".toml"):
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return name


def default_calibration_path(robot_path: str | os.PathLike) -> Path:
    """``NAME.robot.toml`` (or ``NAME.toml``) → ``NAME.calibration.toml`` in the same folder."""
    return Path(robot_path).with_name(_stem(Path(robot_path)) + ".calibration.toml")


def _model_joints(model_src: str, base_dir: Path) -> tuple[str, tuple[str, ...]]:
    """(model name, joint names) of a built-in model or a model file, from the twin's morphology.

    A ``model`` ending in ``.toml`` is a body description relative to the robot file's folder.
    """
    from gaitbot.twin.morphology import load_model  # plain data, no MuJoCo

    src = str(base_dir / model_src) if model_src.endswith(".toml") else model_src
    try:
        morph = load_model(src)
    except GaitbotError as exc:
        raise RobotError(f"model: {exc}") from None
    return morph.name, tuple(morph.joint_names)


def _q(s: str) -> str:
    return toml_value(str(s))


def _validate_robot(r: Robot) -> None:
    if not r.joints:
        raise RobotError("joints: a robot needs at least one joint")
    names = [j.joint for j in r.joints]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise RobotError(f"joints.{dup}: listed twice; every joint has exactly one servo")
    top = SERVO_ID_MAX[r.protocol]  # the catalog's, from firmware/protocol.toml
    seen: dict[int, str] = {}
    for j in r.joints:
        if not 0 <= j.servo_id <= top:
            raise RobotError(f"joints.{j.joint}.id: {j.servo_id} is off the bus's id range 0..{top}")
        if j.servo_id in seen:
            raise RobotError(f"joints.{j.joint}.id: id {j.servo_id} is also {seen[j.servo_id]}'s; "
                             "ids must be unique on a bus: change one, with only that servo connected, "
                             "by `gaitbot set-id --port PORT --from OLD --to NEW`")
        seen[j.servo_id] = j.joint
        model = j.servo_model
        if model.protocol != r.protocol:
            raise RobotError(f"joints.{j.joint}.servo: {model.name} speaks {model.protocol.value}, "
                             f"but bus.protocol is {r.protocol.value}; one bus holds one protocol family")
        problem = model.baud_problem(r.baud)
        if problem:
            raise RobotError(f"bus.baud: {problem}")
        if model.span_deg < NEEDED_SPAN_DEG:
            raise RobotError(f"joints.{j.joint}.servo: {model.name} turns {model.span_deg:g}°, less than the "
                             f"{NEEDED_SPAN_DEG:g}° that 110°–250° needs")


# --- calibration ---------------------------------------------------------------------

def round_half_away(x: float | np.ndarray) -> np.ndarray:
    """Round to the nearest integer, halves away from zero (int64 array or scalar)."""
    x = np.asarray(x, dtype=float)
    return (np.sign(x) * np.floor(np.abs(x) + 0.5)).astype(np.int64)


def degrees_to_ticks(offset_deg: float | np.ndarray, ticks_per_rev: float | np.ndarray) -> np.ndarray:
    """Ticks of an angle offset in degrees (from neutral, or a span), rounded half away from
    zero: ``round(offset_deg × ticks_per_rev / 360)``, int64 of the broadcast shape.

    Multiplied by ``ticks_per_rev`` first and divided by 360 last, on purpose: the offset of a
    gait angle from 180° is exact in binary floating point, and so is its product with 4096
    (X series, STS), leaving one rounding (the division), so an angle that is exactly half a
    tick from neutral rounds as the exact arithmetic says. Scaling by a pre-divided
    ``ticks_per_rev / 360`` instead (11.377…, or 3.41333… for 1024 ticks over 300°) adds a
    second rounding that puts about one half-tick angle in five of the AX-12A, XL-320 and
    SCS0009 one tick off (tests/test_angle_ticks.py sweeps every catalog model). No committed
    calibration or gait lands on a half tick, so none of their ticks depends on the choice.
    """
    return round_half_away(np.asarray(offset_deg, dtype=float) * ticks_per_rev / 360.0)


def angle_to_tick(angle_deg: float | np.ndarray, neutral_tick: int | np.ndarray, direction: int | np.ndarray,
                  ticks_per_rev: float | np.ndarray) -> np.ndarray:
    """The one angle → tick mapping: ``neutral_tick + round(direction × (angle_deg − 180) ×
    ticks_per_rev / 360)``, halves away from zero (see ``degrees_to_ticks`` for the order).

    Arguments broadcast (a table (n_poses, n_joints) against per-joint (n_joints,) figures);
    returns int64 ticks of that shape, unchecked: ``Calibration.angles_to_ticks`` and
    ``JointCalibration.tick`` call this and check the soft limits.
    """
    offset_deg = direction * (np.asarray(angle_deg, dtype=float) - STRAIGHT_DOWN_DEG)
    return np.asarray(neutral_tick, dtype=np.int64) + degrees_to_ticks(offset_deg, ticks_per_rev)


def tick_to_angle(tick: float | np.ndarray, neutral_tick: int | np.ndarray, direction: int | np.ndarray,
                  ticks_per_rev: float | np.ndarray) -> np.ndarray:
    """The inverse of ``angle_to_tick``: ``180 + direction × (tick − neutral_tick) × 360 /
    ticks_per_rev`` degrees, float of the broadcast shape (exact for 4096 ticks a turn)."""
    return STRAIGHT_DOWN_DEG + direction * (np.asarray(tick, dtype=float) - neutral_tick) * 360.0 / ticks_per_rev


@dataclass(frozen=True)
class JointCalibration:
    """One joint: the tick at 180° (``neutral_tick``), ``direction`` ±1, soft limits in ticks.

    ``ticks_per_rev`` comes from the servo's catalog entry (4096, or 1228.8 for 1024/300°).
    """

    joint: str
    servo_id: int
    neutral_tick: int
    direction: int
    min_tick: int
    max_tick: int
    ticks_per_rev: float

    def tick(self, angle_deg: float, *, check: bool = True) -> int:
        """The servo tick for ``angle_deg`` (the one mapping, ``angle_to_tick``).

        With ``check`` (the default) a tick outside the soft limits raises ``TickLimitError``.
        """
        if not math.isfinite(angle_deg):
            raise RobotError(f"joint {self.joint}: {angle_deg!r} is not a finite number of degrees")
        tick = int(angle_to_tick(angle_deg, self.neutral_tick, self.direction, self.ticks_per_rev))
        if check and not self.min_tick <= tick <= self.max_tick:
            raise self.limit_error(angle_deg, tick)
        return tick

    def limit_error(self, angle_deg: float, tick: int, pose: int | None = None) -> TickLimitError:
        """The refusal of ``angle_deg`` (in pose ``pose`` of a table), whose tick is off the soft limits."""
        a, b = self.limits_deg
        where = "" if pose is None else f" in pose {pose}"
        return TickLimitError(
            f"joint {self.joint}: {angle_deg:g}°{where} is tick {tick}, outside its soft limits "
            f"{self.min_tick}..{self.max_tick} ticks ({a:.1f}°..{b:.1f}°); nothing was moved — "
            "recalibrate or widen the limits in the calibration file")

    def angle_deg(self, tick: float) -> float:
        """The joint angle in degrees of servo tick ``tick``."""
        return float(tick_to_angle(tick, self.neutral_tick, self.direction, self.ticks_per_rev))

    @property
    def limits_deg(self) -> tuple[float, float]:
        """The soft limits as joint angles (low, high) in degrees."""
        a, b = self.angle_deg(self.min_tick), self.angle_deg(self.max_tick)
        return (min(a, b), max(a, b))


@dataclass(frozen=True)
class Calibration:
    """A robot's calibration: one :class:`JointCalibration` per joint, in the robot's joint order."""

    robot: Robot
    joints: tuple[JointCalibration, ...]
    path: Path | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "joints", tuple(self.joints))
        names = tuple(j.joint for j in self.joints)
        if names != self.robot.joint_names:
            raise RobotError(f"calibration joints {list(names)} differ from robot {self.robot.name!r}'s "
                             f"{list(self.robot.joint_names)}")
        for jc, js in zip(self.joints, self.robot.joints):
            _validate_joint_cal(jc, js.servo_model)

    # The arrays below are the vectorised mapping; shapes (..., n_joints).
    @property
    def _neutral(self) -> np.ndarray:
        return np.array([j.neutral_tick for j in self.joints], dtype=np.int64)

    @property
    def _direction(self) -> np.ndarray:
        return np.array([j.direction for j in self.joints], dtype=np.int64)

    @property
    def _ticks_per_rev(self) -> np.ndarray:
        return np.array([j.ticks_per_rev for j in self.joints], dtype=float)

    def angles_to_ticks(self, angles_deg: np.ndarray | Sequence[float], *, check: bool = True) -> np.ndarray:
        """Ticks for joint angles: shape (..., n_joints) degrees → same shape int64 ticks.

        With ``check`` (the default) a tick outside a joint's soft limits raises
        ``TickLimitError`` naming the joint, the angle and the pose index (for a table).
        """
        angles = np.asarray(angles_deg, dtype=float)
        if angles.shape[-1:] != (len(self.joints),):
            raise RobotError(f"angles_deg: last axis has {angles.shape[-1:] or 'no'} entries, "
                             f"expected one per joint ({len(self.joints)})")
        if not np.isfinite(angles).all():
            raise RobotError("angles_deg: not every angle is a finite number of degrees")
        ticks = angle_to_tick(angles, self._neutral, self._direction, self._ticks_per_rev)
        if check:
            lo = np.array([j.min_tick for j in self.joints])
            hi = np.array([j.max_tick for j in self.joints])
            bad = (ticks < lo) | (ticks > hi)
            if bad.any():
                where = tuple(int(v) for v in np.argwhere(bad)[0])
                pose = where[0] if len(where) == 2 else None
                raise self.joints[where[-1]].limit_error(float(angles[where]), int(ticks[where]), pose)
        return ticks

    def ticks_to_angles(self, ticks: np.ndarray | Sequence[float]) -> np.ndarray:
        """Joint angles in degrees for ticks: shape (..., n_joints) → same shape float."""
        t = np.asarray(ticks, dtype=float)
        if t.shape[-1:] != (len(self.joints),):
            raise RobotError(f"ticks: last axis has {t.shape[-1:] or 'no'} entries, expected {len(self.joints)}")
        return tick_to_angle(t, self._neutral, self._direction, self._ticks_per_rev)

    def goal_ticks(self, pose_deg: Sequence[float]) -> dict[int, int]:
        """One pose (n_joints,) in degrees → {servo id: goal tick}, checked against the soft limits."""
        ticks = self.angles_to_ticks(np.asarray(pose_deg, dtype=float).reshape(len(self.joints)))
        return {j.servo_id: int(t) for j, t in zip(self.joints, ticks)}

    def neutral_ticks(self) -> dict[int, int]:
        """{servo id: tick at 180°}, the standing pose."""
        return {j.servo_id: j.neutral_tick for j in self.joints}

    def present_angles(self, ticks_by_id: Mapping[int, int]) -> np.ndarray:
        """{servo id: present tick} → angles in degrees, shape (n_joints,), joint order."""
        return self.ticks_to_angles([ticks_by_id[j.servo_id] for j in self.joints])

    def to_toml(self) -> str:
        """The calibration file's text."""
        lines = [f'format = "{CALIBRATION_FORMAT}"', f"robot = {_q(self.robot.name)}", ""]
        for j in self.joints:
            lines += [f"[joints.{j.joint}]  # servo id {j.servo_id}",
                      f"neutral_tick = {j.neutral_tick}", f"direction = {j.direction}",
                      f"min_tick = {j.min_tick}", f"max_tick = {j.max_tick}", ""]
        return "\n".join(lines)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the calibration file atomically; returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        return write_text_atomic(path, self.to_toml())

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], robot: Robot, *, path: Path | None = None) -> "Calibration":
        """Parse calibration content for ``robot``; raises ``RobotError`` naming the bad field."""
        if not isinstance(data, Mapping):
            raise RobotError("calibration file: expected a TOML table at the top level")
        fmt = data.get("format")
        if fmt != CALIBRATION_FORMAT:
            raise RobotError(f"format: {fmt!r} is not a calibration format this version reads "
                             f"(expected {CALIBRATION_FORMAT!r})")
        unknown = sorted(set(data) - {"format", "robot", "joints"})
        if unknown:
            raise RobotError(f"{unknown[0]}: unknown field; a calibration file has format, robot, joints")
        rname = data.get("robot")
        if rname is not None and rname != robot.name:
            raise RobotError(f"robot: calibration is for robot {rname!r}, not {robot.name!r}; "
                             f"run gaitbot calibrate for this robot")
        table = data.get("joints")
        if not isinstance(table, Mapping):
            raise RobotError("joints: missing; expected a [joints.NAME] table per joint")
        unknown = [j for j in table if j not in robot.joint_names]
        if unknown:
            raise RobotError(f"joints.{unknown[0]}: robot {robot.name!r} has no such joint; "
                             f"its joints: {', '.join(robot.joint_names)}")
        missing = [j for j in robot.joint_names if j not in table]
        if missing:
            raise RobotError(f"joints: no calibration for {', '.join(missing)}; run gaitbot calibrate")
        joints = []
        for js in robot.joints:
            e = table[js.joint]
            if not isinstance(e, Mapping):
                raise RobotError(f"joints.{js.joint}: expected a table")
            keys = ("neutral_tick", "direction", "min_tick", "max_tick")
            bad = sorted(set(e) - set(keys))
            if bad:
                raise RobotError(f"joints.{js.joint}.{bad[0]}: unknown field; a joint has {', '.join(keys)}")
            vals = {}
            for k in keys:
                v = e.get(k)
                if isinstance(v, bool) or not isinstance(v, int):
                    raise RobotError(f"joints.{js.joint}.{k}: {v!r} is not an integer"
                                     + (" (+1 or -1)" if k == "direction" else " tick"))
                vals[k] = v
            joints.append(JointCalibration(js.joint, js.servo_id, ticks_per_rev=js.servo_model.ticks_per_rev,
                                           **vals))
        return cls(robot=robot, joints=tuple(joints), path=path)


def _validate_joint_cal(jc: JointCalibration, model: ServoModel) -> None:
    where = f"joints.{jc.joint}"
    if jc.direction not in (1, -1):
        raise RobotError(f"{where}.direction: {jc.direction!r} must be +1 or -1 (-1 for a mirrored servo)")
    for k in ("neutral_tick", "min_tick", "max_tick"):
        v = getattr(jc, k)
        if not 0 <= v <= model.max_tick:
            raise RobotError(f"{where}.{k}: {v} is off {model.name}'s range 0..{model.max_tick} ticks")
    if jc.min_tick >= jc.max_tick:
        raise RobotError(f"{where}: min_tick {jc.min_tick} must be below max_tick {jc.max_tick}")
    if not jc.min_tick <= jc.neutral_tick <= jc.max_tick:
        raise RobotError(f"{where}.neutral_tick: {jc.neutral_tick} is outside the soft limits "
                         f"{jc.min_tick}..{jc.max_tick}; the standing pose must be reachable")
    if not math.isfinite(jc.ticks_per_rev) or jc.ticks_per_rev <= 0:
        raise RobotError(f"{where}: ticks_per_rev {jc.ticks_per_rev!r} must be positive")


def load_calibration(path: str | os.PathLike, robot: Robot) -> Calibration:
    """Read and check ``robot``'s calibration file; problems are a one-line ``RobotError``."""
    path = Path(path)
    if not path.exists():
        raise RobotError(f"{path}: no calibration file; run: gaitbot calibrate --port PORT --robot "
                         f"{robot.path or 'ROBOT'} (or pass --calibration FILE)")
    try:
        data = load_toml(path, "calibration file")
    except GaitbotError as exc:
        raise RobotError(str(exc)) from None
    try:
        return Calibration.from_dict(data, robot, path=path)
    except RobotError as exc:
        raise RobotError(f"{path}: {exc}") from None


def soft_limits(neutral_tick: int, ticks_per_rev: float, max_tick: int, *,
                margin_deg: float = DEFAULT_SOFT_MARGIN_DEG) -> tuple[int, int]:
    """Soft limits (min, max) ticks: neutral ± ``margin_deg`` clamped to 0..max_tick.

    Raises ``RobotError`` when the clamped range cannot hold 110°–250° (the horn is mounted
    too far round: re-seat it so straight down is near the middle of the servo's range).
    """
    half = degrees_to_ticks(margin_deg, ticks_per_rev)
    need = int(degrees_to_ticks(STRAIGHT_DOWN_DEG - ANGLE_MIN_DEG, ticks_per_rev))
    lo, hi = max(0, int(neutral_tick - half)), min(max_tick, int(neutral_tick + half))
    if neutral_tick - lo < need or hi - neutral_tick < need:
        raise RobotError(f"neutral tick {neutral_tick} leaves less than 70° each side on a 0..{max_tick} servo; "
                         "re-seat the horn so the leg hangs straight down near the middle of the range")
    return lo, hi


def calibration_from_neutrals(robot: Robot, neutral_ticks: Mapping[str, int], directions: Mapping[str, int], *,
                              margin_deg: float = DEFAULT_SOFT_MARGIN_DEG, path: Path | None = None) -> Calibration:
    """Build a calibration from measured neutral ticks and directions (joint name → value)."""
    joints = []
    for js in robot.joints:
        m = js.servo_model
        n = int(neutral_ticks[js.joint])
        try:
            lo, hi = soft_limits(n, m.ticks_per_rev, m.max_tick, margin_deg=margin_deg)
        except RobotError as exc:
            raise RobotError(f"joint {js.joint} (servo {js.servo_id}): {exc}") from None
        joints.append(JointCalibration(js.joint, js.servo_id, n, int(directions[js.joint]), lo, hi,
                                       m.ticks_per_rev))
    return Calibration(robot=robot, joints=tuple(joints), path=path)


def load_robot_and_calibration(robot_path: str | os.PathLike,
                               calibration_path: str | os.PathLike | None = None) -> Calibration:
    """The robot file and its calibration (beside it unless given), both checked."""
    robot = load_robot(robot_path)
    return load_calibration(calibration_path or robot.calibration_path(), robot)


def format_joint_table(cal: Calibration) -> str:
    """A plain text table of a calibration, one row per joint (for summaries)."""
    rows = [("joint", "id", "neutral", "dir", "min", "max", "limits_deg")]
    for j in cal.joints:
        a, b = j.limits_deg
        rows.append((j.joint, str(j.servo_id), str(j.neutral_tick), f"{j.direction:+d}", str(j.min_tick),
                     str(j.max_tick), f"{a:.0f}..{b:.0f}"))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows)


def starter_robot(name: str, model_src: str, joint_names: Sequence[str], servo: str, *,
                  limits_deg: Mapping[str, tuple[float, float]], path: Path | None = None
                  ) -> tuple[Robot, Calibration, list[str]]:
    """A new robot's files for a body (``gaitbot import-robot``): servo ids 1..n in joint order,
    ``servo`` for every joint, neutral tick mid-range, direction +1, soft limits the joint's
    range (``limits_deg``: degrees about 180°, the body's reference pose) ∩ the servo's.

    Returns the robot, its calibration and one note per limit that had to change.
    """
    model = get_servo(servo)
    baud = 1_000_000 if 1_000_000 in model.baud_codes else max(model.baud_codes)
    robot = Robot(name=name, model=model_src, joints=tuple(JointServo(j, k + 1, model.ref, resolved=model)
                                                           for k, j in enumerate(joint_names)),
                  protocol=model.protocol, baud=baud, model_source=model_src, path=path)
    neutral = (model.max_tick + 1) // 2
    notes: list[str] = []
    joints = []
    for js in robot.joints:
        lo_deg, hi_deg = limits_deg[js.joint]
        if not lo_deg <= 0.0 <= hi_deg:
            notes.append(f"joint {js.joint}: its range {lo_deg:g}°..{hi_deg:g}° misses the reference pose; "
                         "the soft limits are widened to hold it")
            lo_deg, hi_deg = min(lo_deg, 0.0), max(hi_deg, 0.0)
        # the one angle → tick rounding (direction +1), so the grid's end angles are the limit ticks
        lo = max(0, neutral + int(degrees_to_ticks(lo_deg, model.ticks_per_rev)))
        hi = min(model.max_tick, neutral + int(degrees_to_ticks(hi_deg, model.ticks_per_rev)))
        joints.append(JointCalibration(js.joint, js.servo_id, neutral, 1, lo, hi, model.ticks_per_rev))
    return robot, Calibration(robot=robot, joints=tuple(joints)), notes
