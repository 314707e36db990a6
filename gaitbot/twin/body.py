"""An imported body: a user's robot described as MJCF (what ``gaitbot import-robot`` writes).

A box morphology (``gaitbot.twin.morphology``) is built from segments; an imported body is
a cleaned MJCF file the importer wrote (``gaitbot.twin.importer``) plus this plain-data
description of it, a TOML file beside it::

    format = "gaitbot.body/1"
    name = "pupper12"
    description = "imported from pupper12.urdf"
    servo = "sts3215"                 # the catalog servo of every joint (the robot file may differ)
    mjcf = "pupper12.body.xml"        # the cleaned body, relative to this file
    torso = "base_link"               # the body that carries the free joint
    mass_kg = 1.42                    # total, as compiled
    stand_height_m = 0.21             # torso origin above the floor in the reference pose, lowest point on it
    n_bodies = 13                     # bodies of the compiled model besides the world
    timestep_s = 0.00444444           # optional: the twin's step for this body (default 1/450 s);
                                      # import-robot writes the largest step it is stable at

    [[joints]]                        # every actuated hinge, in the body's order: the gait's columns
    name = "fl_hip"
    limit_deg = [-45.0, 45.0]         # the body's joint range about its reference pose (qpos 0)
    grid_deg = [135.0, 225.0]         # the gait grid: 8 levels evenly over these gait angles
    stand_deg = -30.0                 # optional record: import-robot --stand re-posed the body by this

Gait angles are degrees with 180° = the body's reference pose (qpos 0) for every joint, as a
box body's 180° is straight down: a hinge's qpos is (angle − 180°) in radians. Each joint's
levels spread over its ``grid_deg`` (default: the thesis's 110°–250° clipped to the joint's
range; edit it to narrow a joint's swing). The genome and the gait file are unchanged
(``gaitbot.gait``, per-joint ``levels_deg``).

This module imports no MuJoCo: ``gaitbot.robot`` reads joint names from it.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from gaitbot.errors import GaitbotError
from gaitbot.files import toml_value
from gaitbot.gait import ANGLE_MAX_DEG, ANGLE_MIN_DEG, THESIS_LEVELS, joint_levels_deg
from gaitbot.servo.catalog import SERVOS, is_servo_file
from gaitbot.twin.servo_response import ServoResponse

BODY_FORMAT = "gaitbot.body/1"
MAX_TIMESTEP_S = 0.01  # a longer step cannot resolve a contact (about 20 ms) at all


class BodyError(GaitbotError):
    """A malformed imported-body description; the message names the file and the field."""


@dataclass(frozen=True)
class BodyJoint:
    """One actuated hinge: its range about the reference pose and its gait grid, degrees."""

    name: str
    limit_deg: tuple[float, float]
    grid_deg: tuple[float, float]
    stand_deg: float = 0.0  # the stand pose in the user's original file, degrees from its qpos 0 (a record)


@dataclass(frozen=True)
class ImportedBody:
    """A body from MJCF/URDF: the cleaned MJCF path and the joints the gait drives.

    ``mjcf_path``: absolute path of the cleaned MJCF; ``mjcf_sha256``: its content's hash (so
    a run's config and the twin's model cache tell two versions apart).
    """

    name: str
    mjcf_path: str
    torso: str
    joints: tuple[BodyJoint, ...]
    mass_kg: float
    stand_height_m: float
    servo: str
    n_bodies: int = 1
    description: str = ""
    mjcf_sha256: str = ""
    servo_response: ServoResponse | None = None  # None: the defaults (set in __post_init__)
    legs: tuple = field(default=())  # no box legs: code that walks legs sees none
    timestep_s: float | None = None  # the twin's step for this body (None: the thesis's 1/450 s)

    def __post_init__(self) -> None:
        if self.servo_response is None:
            object.__setattr__(self, "servo_response", ServoResponse())
        if self.servo not in SERVOS and not is_servo_file(self.servo):
            raise BodyError(f"servo: unknown servo model {self.servo!r}; known models: {', '.join(SERVOS)}")
        if not self.joints:
            raise BodyError("joints: an imported body needs at least one actuated hinge")
        for j in self.joints:
            lo, hi = j.grid_deg
            if not (ANGLE_MIN_DEG - 1e-9 <= lo < hi <= ANGLE_MAX_DEG + 1e-9):
                raise BodyError(f"joints.{j.name}.grid_deg: {list(j.grid_deg)} must be two increasing angles "
                                f"within {ANGLE_MIN_DEG:g}°–{ANGLE_MAX_DEG:g}° (180° = reference pose)")
        t = self.timestep_s
        if t is not None and (isinstance(t, bool) or not isinstance(t, (int, float)) or not 0 < t <= MAX_TIMESTEP_S):
            raise BodyError(f"timestep_s: {t!r}; expected seconds, 0 < timestep_s ≤ {MAX_TIMESTEP_S:g} "
                            "(gaitbot import-robot writes the step the body is stable at)")

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    def levels_deg(self, n_levels: int = THESIS_LEVELS) -> tuple[tuple[float, ...], ...]:
        """Each joint's gait grid, (n_joints, n_levels) degrees."""
        return tuple(joint_levels_deg(*j.grid_deg, n_levels) for j in self.joints)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (for a run's config.json); ``from_dict`` reads it back."""
        return {"format": BODY_FORMAT, "name": self.name, "description": self.description,
                "servo": self.servo, "mjcf": self.mjcf_path, "mjcf_sha256": self.mjcf_sha256,
                "torso": self.torso, "mass_kg": self.mass_kg, "stand_height_m": self.stand_height_m,
                "n_bodies": self.n_bodies, "joints": [{"name": j.name, "limit_deg": list(j.limit_deg), "grid_deg": list(j.grid_deg),
                            "stand_deg": j.stand_deg} for j in self.joints],
                "servo_model": {"saturation_deg": self.servo_response.saturation_deg,
                                "time_constant_s": self.servo_response.time_constant_s},
                **({} if self.timestep_s is None else {"timestep_s": self.timestep_s})}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "body", base_dir: Path | None = None
                  ) -> "ImportedBody":
        """Parse a body file's content; ``mjcf`` is relative to ``base_dir`` (None: as given)."""
        where = source
        known = {"format", "name", "description", "servo", "mjcf", "mjcf_sha256", "torso", "mass_kg",
                 "stand_height_m", "n_bodies", "joints", "servo_model", "timestep_s"}
        extra = sorted(set(data) - known)
        if extra:
            raise BodyError(f"{where}: unknown field(s) {extra}; known fields: {sorted(known)}")
        for key in ("name", "mjcf", "torso", "servo"):
            if not isinstance(data.get(key), str) or not data.get(key):
                raise BodyError(f"{where}: {key}: missing or not a string")
        path = Path(data["mjcf"])
        if base_dir is not None and not path.is_absolute():
            path = base_dir / path
        path = path.resolve()
        if not path.is_file():
            raise BodyError(f"{where}: mjcf: {path} does not exist; re-run gaitbot import-robot")
        sha = hashlib.sha256(path.read_bytes()).hexdigest()
        recorded = data.get("mjcf_sha256")
        if recorded and recorded != sha:
            raise BodyError(f"{where}: mjcf: {path} changed since this description was made "
                            "(sha256 differs); re-import the robot or use the matching body file")
        joints_d = data.get("joints")
        if not isinstance(joints_d, list) or not joints_d:
            raise BodyError(f"{where}: joints: expected at least one [[joints]] table")
        joints = [_joint(jd, f"{where}: joints[{i}]") for i, jd in enumerate(joints_d)]
        resp_d = data.get("servo_model", {})
        resp = ServoResponse(**{k: float(v) for k, v in resp_d.items()
                                if k in ("saturation_deg", "time_constant_s")})
        for key in ("mass_kg", "stand_height_m"):
            v = data.get(key)
            if v is None:
                raise BodyError(f"{where}: {key}: missing; expected a positive number")
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
                raise BodyError(f"{where}: {key}: {v!r} is not a positive number")
        nb = data.get("n_bodies", 1)
        if isinstance(nb, bool) or not isinstance(nb, int) or nb < 1:
            raise BodyError(f"{where}: n_bodies: {nb!r} is not a positive whole number")
        return cls(name=data["name"], mjcf_path=str(path), torso=data["torso"], joints=tuple(joints), n_bodies=nb,
                   mass_kg=float(data["mass_kg"]), stand_height_m=float(data["stand_height_m"]),
                   servo=data["servo"].lower(), description=str(data.get("description", "")),
                   mjcf_sha256=sha, servo_response=resp, timestep_s=data.get("timestep_s"))


def _joint(jd: Any, where: str) -> BodyJoint:
    """One ``[[joints]]`` table."""
    if not isinstance(jd, Mapping) or not isinstance(jd.get("name"), str):
        raise BodyError(f"{where}: expected a table with name, limit_deg, grid_deg")
    stand = jd.get("stand_deg", 0.0)
    if isinstance(stand, bool) or not isinstance(stand, (int, float)) or not math.isfinite(stand):
        raise BodyError(f"{where}: stand_deg: {stand!r} is not a number of degrees")
    return BodyJoint(jd["name"], _pair(jd, "limit_deg", where), _pair(jd, "grid_deg", where), float(stand))


def _pair(d: Mapping[str, Any], key: str, where: str) -> tuple[float, float]:
    v = d.get(key)
    if v is None:
        raise BodyError(f"{where}: {key}: missing; expected [low, high], two increasing numbers of degrees")
    if (not isinstance(v, (list, tuple)) or len(v) != 2
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
            or not v[0] < v[1]):
        raise BodyError(f"{where}: {key}: {v!r} is not [low, high], two increasing numbers of degrees")
    return (float(v[0]), float(v[1]))


def body_toml(body: ImportedBody, mjcf_rel: str) -> str:
    """The body file's text (``mjcf`` written relative, as ``mjcf_rel``). No ``mjcf_sha256``: the
    user may edit the MJCF; a run's config.json records the hash (``to_dict``) and a resume checks it."""
    q = toml_value
    lines = [f'format = "{BODY_FORMAT}"', f"name = {q(body.name)}", f"description = {q(body.description)}",
             f"servo = {q(body.servo)}", f"mjcf = {q(mjcf_rel)}",
             f"torso = {q(body.torso)}", f"mass_kg = {body.mass_kg!r}",
             f"stand_height_m = {body.stand_height_m!r}", f"n_bodies = {body.n_bodies}"]
    if body.timestep_s is not None:
        lines.append(f"timestep_s = {body.timestep_s!r}  # the twin's step (import-robot's stability check)")
    lines.append("")
    for j in body.joints:
        lines += ["[[joints]]", f"name = {q(j.name)}",
                  f"limit_deg = [{j.limit_deg[0]!r}, {j.limit_deg[1]!r}]  # body's range about qpos 0",
                  (f"grid_deg = [{j.grid_deg[0]!r}, {j.grid_deg[1]!r}]  # gait angles the 8 levels span "
                   "(180 = reference pose)")]
        if j.stand_deg:
            lines.append(f"stand_deg = {j.stand_deg!r}  # import-robot --stand: the file's pose turned by this")
        lines.append("")
    return "\n".join(lines)
