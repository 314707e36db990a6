"""The parts every twin model is built from, box bodies (``twin.build``) and imported ones
(``twin.body_build``) alike: servo-matched joints (figures, checked ``servo_params``,
default classes) and the floor with its contact pairs. One module below both builders, so
neither imports the other back (issue 28).

Joint angle convention (THESIS.md §2): the gait's angle θ is measured from straight up,
relative to the parent; the hinge's ``qpos`` is θ - 180° in radians (0: straight down).

Servo-matched joints (our reading of "a position servo with the torque and speed limits of
a real hobby servo"): each joint is driven by a position actuator

* torque limited to the servo's stall torque τs (``forcerange = ±τs``),
* proportional gain kp = τs / saturation angle (stall torque is reached ``saturation_deg``
  from the goal, 10° by default: hobby servos' default P gains),
* joint damping b = τs / ω0 (ω0 the no-load speed), so that while the servo pushes its full
  torque the joint follows the torque–speed line τ = τs (1 - ω/ω0): unloaded it runs at ω0,
  and it cannot hold or lift a load above τs,
* armature (reflected rotor inertia) = b × time constant (20 ms by default),
* commanded range exactly 110°–250° (``ctrlrange = ±70°``); a joint stop at ±135° from
  straight stands in for a segment meeting its parent.

Measured servos (``servo_params``, what ``gaitbot identify`` writes into a robot file):
plain data ``{joint: {"saturation_deg": …, "speed_limit_deg_s": …, "time_constant_s": …}}``
overrides those joints' figures by the same formula (``gains_from``), with the speed limit in
place of the catalog's no-load speed; the force range stays ±τs of the catalog's servo.

Servos as measured (``servo_model = "bam-m1"``, issue 15): a ``servo_params`` entry
``{"servo_model": "bam-m1", "servo": NAME, "kp": K, "vin_v": V}`` (kp and vin_v optional:
the catalog's factory gain and supply) gives that joint the law of ``gaitbot.servo.law``
with the catalog's ``ServoPhysics``: position actuator gain (kt·V/R)·kp·g, force range
±(kt·V/R)·d_max, joint damping kt²/R + Kv, frictionloss Kc, armature from the catalog
(``gaitbot.servo.law.mujoco_figures``). An entry without ``servo_model`` is datasheet-v1,
exactly as before, so every recorded run replays to its numbers.

These figures live in a default class named after the servo (``<default class="xl430-w250">``
in the exported MJCF, as Menagerie's models keep servo limits), which every hinge and
actuator uses. Contacts are explicit floor pairs (``gaitbot.twin.physics``).
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import mujoco
import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.gait import ANGLE_MAX_DEG, ANGLE_MIN_DEG, STRAIGHT_DOWN_DEG
from gaitbot.servo.catalog import ServoModel
from gaitbot.servo.law import BAM_M1, DATASHEET_V1, SERVO_MODELS, law_for, mujoco_figures
from gaitbot.servo.servo_file import get_servo
from gaitbot.twin import physics
from gaitbot.twin.morphology import Morphology, ServoResponse

SERVO_FIELDS = ("saturation_deg", "speed_limit_deg_s", "time_constant_s")
#: Optional fields of a ``bam-m1`` entry (besides ``servo_model`` and ``servo``).
LAW_FIELDS = ("kp", "vin_v")
#: Friction constraint of a measured joint (MuJoCo solref, solimp): stiffer and harder than
#: the defaults (0.02 s, 1; impedance 0.9–0.95) so that a joint held by Coulomb friction
#: creeps < 0.25 mrad/s (our choice: two timesteps' time constant, MuJoCo's stable minimum,
#: and impedance 0.99–0.999; measured on the bench: STS3215 0.04, XL-320 0.23 mrad/s).
FRICTION_SOLREF = (2.0 * physics.TIMESTEP_S, 1.0)
FRICTION_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
JOINT_STOP_DEG = 135.0  # hinge limit, from straight down (our reading: a segment meets its parent)
HOME_KEY = "home"


def angle_to_qpos_rad(angle_deg):
    """Gait angle (degrees from straight up) → hinge qpos (radians from straight down)."""
    return np.deg2rad(np.asarray(angle_deg, dtype=float) - STRAIGHT_DOWN_DEG)


def qpos_to_angle_deg(qpos_rad):
    """Hinge qpos (radians from straight down) → gait angle (degrees from straight up)."""
    return np.rad2deg(np.asarray(qpos_rad, dtype=float)) + STRAIGHT_DOWN_DEG


def gains_from(stall_torque_nm: float, *, saturation_rad: float, speed_rad_s: float,
               time_constant_s: float) -> dict[str, float]:
    """The one servo formula: kp (N·m/rad), force limit (N·m), damping (N·m·s/rad), armature (kg·m²).

    kp = τs / saturation, force limit = τs, damping b = τs / speed, armature = b × time constant.
    """
    damping = stall_torque_nm / speed_rad_s
    return {
        "kp_nm_per_rad": stall_torque_nm / saturation_rad,
        "force_limit_nm": stall_torque_nm,
        "damping_nm_s_per_rad": damping,
        "armature_kg_m2": damping * time_constant_s,
    }


def servo_gains(servo: ServoModel, response: ServoResponse) -> dict[str, float]:
    """The twin's figures for one servo: kp (N·m/rad), force limit (N·m), damping (N·m·s/rad), armature (kg·m²)."""
    return gains_from(servo.stall_torque_nm, saturation_rad=math.radians(response.saturation_deg),
                      speed_rad_s=servo.no_load_speed_rad_s, time_constant_s=response.time_constant_s)


def measured_gains(stall_torque_nm: float, params: Mapping[str, float]) -> dict[str, float]:
    """The twin's figures for a measured servo, ``params`` holding ``SERVO_FIELDS`` (deg, deg/s, s)."""
    return gains_from(stall_torque_nm, saturation_rad=math.radians(params["saturation_deg"]),
                      speed_rad_s=math.radians(params["speed_limit_deg_s"]),
                      time_constant_s=params["time_constant_s"])


class CheckedServoParams(dict):
    """``check_servo_params``'s answer: the plain per-joint entries (a dict, config.json's form)
    that also keep each entry's servo resolved once (``servos``: joint → ``ServoModel``), so
    the build below it asks the catalog no more, and checking it again for the same joints
    returns it as it is (issue 28: a parameter's trip down to the physics climbs back once)."""

    def __init__(self, rows: Mapping[str, dict[str, Any]], servos: Mapping[str, ServoModel],
                 joint_names: Sequence[str]) -> None:
        super().__init__(rows)
        self.servos = dict(servos)
        self.joint_names = tuple(joint_names)


def check_servo_params(morph: Morphology, servo_params: Mapping[str, Mapping[str, Any]] | None
                       ) -> dict[str, dict[str, float]]:
    """Validated plain copy of a per-joint servo override, in the model's joint order ({} for None).

    An entry may name its ``servo`` (a catalog model or a servo file, default the
    morphology's): the stall torque τs, and so the force range, is that servo's. The answer
    is a ``CheckedServoParams`` (its servos resolved); one given again is returned unchanged.

    Raises ``GaitbotError`` (one line) for an unknown joint (listing the model's joints), a
    missing field or a value that is not a positive finite number.
    """
    if isinstance(servo_params, CheckedServoParams) and servo_params.joint_names == tuple(morph.joint_names):
        return servo_params
    if not servo_params:
        return {}
    if not isinstance(servo_params, Mapping):
        raise GaitbotError(f"servo_params: expected {{joint: {{{', '.join(SERVO_FIELDS)}}}}}, "
                           f"got {type(servo_params).__name__}")
    names = morph.joint_names
    unknown = [j for j in servo_params if j not in names]
    if unknown:
        raise GaitbotError(f"servo_params: model {morph.name!r} has no joint {unknown[0]!r}; "
                           f"its joints: {', '.join(names)}")
    out: dict[str, dict[str, float]] = {}
    servos: dict[str, ServoModel] = {}
    for joint in names:
        if joint not in servo_params:
            continue
        entry = servo_params[joint]
        if isinstance(entry, Mapping) and "servo_model" in entry:
            out[joint], servos[joint] = _check_law_entry(joint, entry, morph.servo)
            continue
        if not isinstance(entry, Mapping) or not set(SERVO_FIELDS) <= set(entry) <= {*SERVO_FIELDS, "servo"}:
            raise GaitbotError(f"servo_params.{joint}: expected the fields {', '.join(SERVO_FIELDS)} "
                               "(and optionally servo, a catalog name)")
        row: dict[str, Any] = {}
        for f in SERVO_FIELDS:
            v = entry[f]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise GaitbotError(f"servo_params.{joint}.{f}: {v!r} must be a positive number")
            row[f] = float(v)
        if "servo" in entry:
            if not isinstance(entry["servo"], str):
                raise GaitbotError(f"servo_params.{joint}.servo: {entry['servo']!r}, expected a catalog model name")
            servos[joint] = get_servo(entry["servo"])  # an unknown name fails, listing the catalog
            row["servo"] = servos[joint].ref
        else:
            servos[joint] = get_servo(morph.servo)
        out[joint] = row
    return CheckedServoParams(out, servos, names)


def _check_law_entry(joint: str, entry: Mapping[str, Any], default_servo: str) -> tuple[dict[str, Any], ServoModel]:
    """A validated ``{"servo_model": "bam-m1", "servo", "kp"?, "vin_v"?}`` entry (plain copy) and its servo."""
    where = f"servo_params.{joint}"
    model = entry["servo_model"]
    if model == DATASHEET_V1:
        raise GaitbotError(f"{where}.servo_model: datasheet-v1 is the default; leave the entry out "
                           f"or give {', '.join(SERVO_FIELDS)}")
    if model not in SERVO_MODELS:
        raise GaitbotError(f"{where}.servo_model: {model!r} is not a servo model; known: {', '.join(SERVO_MODELS)}")
    extra = sorted(set(entry) - {"servo_model", "servo", *LAW_FIELDS})
    if extra:
        raise GaitbotError(f"{where}.{extra[0]}: unknown field; a {BAM_M1} entry has servo, {', '.join(LAW_FIELDS)}")
    servo = entry.get("servo", default_servo)
    if not isinstance(servo, str):
        raise GaitbotError(f"{where}.servo: {servo!r}, expected a catalog model name")
    resolved = get_servo(servo)
    row: dict[str, Any] = {"servo_model": model, "servo": resolved.ref}
    for f in LAW_FIELDS:
        if f in entry:
            v = entry[f]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise GaitbotError(f"{where}.{f}: {v!r} must be a positive number")
            row[f] = float(v)
    return row, resolved


def entry_figures(entry: Mapping[str, Any], default_servo: str, servo: ServoModel | None = None) -> dict[str, float]:
    """The MuJoCo figures of one checked ``servo_params`` entry: the law (``bam-m1``) or datasheet-v1.
    ``servo``: the entry's servo as ``check_servo_params`` resolved it (None: resolved here)."""
    if servo is None:
        servo = get_servo(entry.get("servo", default_servo))
    if entry.get("servo_model") == BAM_M1:
        return mujoco_figures(law_for(servo, kp=entry.get("kp"), vin_v=entry.get("vin_v")))
    return measured_gains(servo.stall_torque_nm, entry)


def resolved_servo(override: Mapping[str, Any], joint: str) -> ServoModel | None:
    """The servo ``check_servo_params`` resolved for ``joint`` (None if it was not resolved there)."""
    return getattr(override, "servos", {}).get(joint)


def servo_class(spec: mujoco.MjSpec, servo: ServoModel, response: ServoResponse) -> mujoco.MjsDefault:
    """A default class named after the servo: its hinge and its position actuator (as Menagerie does)."""
    lo, hi = angle_to_qpos_rad([ANGLE_MIN_DEG, ANGLE_MAX_DEG])
    stop = math.radians(JOINT_STOP_DEG)
    return figures_class(spec, servo.name, servo_gains(servo, response), ctrl_range_rad=(float(lo), float(hi)),
                         joint_range_rad=(-stop, stop))


def figures_class(spec: mujoco.MjSpec, name: str, g: Mapping[str, float], *, ctrl_range_rad: tuple[float, float],
                  joint_range_rad: tuple[float, float] | None) -> mujoco.MjsDefault:
    """A default class ``name``: a hinge about +y and a position actuator with figures ``g``
    (``gains_from``'s keys, or ``gaitbot.servo.law.mujoco_figures``'s with frictionloss)."""
    cls = spec.add_default(name, spec.default)
    cls.joint.type = mujoco.mjtJoint.mjJNT_HINGE
    cls.joint.axis = [0.0, 1.0, 0.0]
    cls.joint.damping = [g["damping_nm_s_per_rad"], 0.0, 0.0]  # linear term of the damping polynomial
    cls.joint.armature = g["armature_kg_m2"]
    if g.get("frictionloss_nm", 0.0) > 0.0:
        cls.joint.frictionloss = g["frictionloss_nm"]
        cls.joint.solref_friction = list(FRICTION_SOLREF)
        cls.joint.solimp_friction = list(FRICTION_SOLIMP)
    if joint_range_rad is not None:
        cls.joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        cls.joint.range = list(joint_range_rad)
    cls.actuator.set_to_position(kp=g["kp_nm_per_rad"])
    cls.actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    cls.actuator.ctrlrange = list(ctrl_range_rad)
    cls.actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    cls.actuator.forcerange = [-g["force_limit_nm"], g["force_limit_nm"]]
    return cls


def set_model_servo(mj_model: mujoco.MjModel, name: str, g: Mapping[str, float]) -> None:
    """Give a compiled model's joint and actuator ``name`` the figures ``g`` (as ``figures_class``), in place."""
    a = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
    j = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)
    if a < 0 or j < 0:
        raise GaitbotError(f"joint {name!r}: not in the model")
    mj_model.actuator_gainprm[a, 0] = g["kp_nm_per_rad"]
    mj_model.actuator_biasprm[a, 1] = -g["kp_nm_per_rad"]
    mj_model.actuator_forcerange[a] = (-g["force_limit_nm"], g["force_limit_nm"])
    dof = mj_model.jnt_dofadr[j]
    mj_model.dof_damping[dof] = g["damping_nm_s_per_rad"]
    mj_model.dof_armature[dof] = g["armature_kg_m2"]
    mj_model.dof_frictionloss[dof] = g.get("frictionloss_nm", 0.0)
    if g.get("frictionloss_nm", 0.0) > 0.0:  # the friction constraint as figures_class sets it
        mj_model.dof_solref[dof] = FRICTION_SOLREF
        mj_model.dof_solimp[dof] = FRICTION_SOLIMP


def add_servo_joint(spec: mujoco.MjSpec, body: mujoco.MjsBody, name: str, servo_cls: mujoco.MjsDefault) -> None:
    """Add a hinge about +y at ``body``'s origin and the servo actuator that drives it, both ``name``."""
    body.add_joint(servo_cls, name=name, pos=[0.0, 0.0, 0.0])
    spec.add_actuator(servo_cls, name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)


def set_joint_servo(spec: mujoco.MjSpec, name: str, gains: Mapping[str, float]) -> None:
    """Give joint ``name``'s hinge and actuator their own servo figures (``gains_from``'s keys)."""
    joint, act = spec.joint(name), spec.actuator(name)
    kp = gains["kp_nm_per_rad"]
    joint.damping = [gains["damping_nm_s_per_rad"], 0.0, 0.0]
    joint.armature = gains["armature_kg_m2"]
    if gains.get("frictionloss_nm", 0.0) > 0.0:  # datasheet-v1 joints have none: their MJCF is unchanged
        joint.frictionloss = gains["frictionloss_nm"]
        joint.solref_friction = list(FRICTION_SOLREF)
        joint.solimp_friction = list(FRICTION_SOLIMP)
    act.set_to_position(kp=kp)
    act.forcerange = [-gains["force_limit_nm"], gains["force_limit_nm"]]


def add_floor_pair(spec: mujoco.MjSpec, geom_name: str, restitution: float) -> None:
    """The one contact a body geom has: with the floor, thesis friction and combined restitution."""
    e = physics.combined_restitution(restitution, physics.RESTITUTION_FLOOR)
    tol = physics.DETECTION_TOLERANCE_M
    spec.add_pair(name=f"floor-{geom_name}", geomname1="floor", geomname2=geom_name, condim=3,
                  friction=[physics.FRICTION, physics.FRICTION, 0.005, 0.0001, 0.0001],
                  solref=list(physics.contact_solref(e)), solimp=list(physics.CONTACT_SOLIMP),
                  margin=0.0, gap=tol)


def add_floor(spec: mujoco.MjSpec) -> None:
    """The floor: an infinite plane at z = 0 that touches nothing by itself (contacts are pairs)."""
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 0.05],
                            contype=0, conaffinity=0, rgba=[0.55, 0.6, 0.65, 1.0])
