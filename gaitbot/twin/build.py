"""Morphology → MuJoCo model, built with ``mujoco.MjSpec`` (no XML strings).

Bodies: ``torso`` (free joint) and one body per segment named ``<leg>_<segment>``, which is
also the name of the hinge at its top face and of the servo (actuator) that drives it.
Geoms are boxes named like their bodies, plus the ``floor`` plane.

Joint angle convention (THESIS.md §2): the gait's angle θ is measured from straight up,
relative to the parent, about the torso's lateral (+y, left) axis, so θ = 180° hangs the
segment straight down and θ < 180° swings its foot forward. The hinge's ``qpos`` is
θ - 180° in radians: 0 is straight down, the model's rest pose.

Servo-matched joints, measured servos and the floor are ``gaitbot.twin.parts``'s (one module
below this one and ``twin.body_build``, which imported each other before issue 28); its names
are re-exported here, where callers have always found them.

These figures live in a default class named after the servo (``<default class="xl430-w250">``
in the exported MJCF, as Menagerie's models keep servo limits), which every hinge and
actuator uses. Contacts are explicit floor pairs (``gaitbot.twin.physics``).
"""

from __future__ import annotations

import os
from typing import Any, Mapping

import mujoco
import numpy as np

from gaitbot.servo.servo_file import get_servo
from gaitbot.twin import physics
from gaitbot.twin.body_build import body_spec
from gaitbot.twin.morphology import Morphology, as_morphology, is_imported
from gaitbot.twin.parts import (  # noqa: F401  re-exported: where callers have always found them
    FRICTION_SOLIMP,
    FRICTION_SOLREF,
    HOME_KEY,
    JOINT_STOP_DEG,
    LAW_FIELDS,
    SERVO_FIELDS,
    CheckedServoParams,
    add_floor,
    add_floor_pair,
    add_servo_joint,
    angle_to_qpos_rad,
    check_servo_params,
    entry_figures,
    figures_class,
    gains_from,
    measured_gains,
    qpos_to_angle_deg,
    resolved_servo,
    servo_class,
    servo_gains,
    set_joint_servo,
    set_model_servo,
)


def _box(body: mujoco.MjsBody, name: str, size_m, mass_kg: float, pos, rgba) -> None:
    body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=[s / 2 for s in size_m], pos=list(pos),
                  mass=mass_kg, contype=0, conaffinity=0, rgba=rgba)


def build_spec(model: Morphology | str | os.PathLike, *, fixed_base: bool = False,
               servo_params: Mapping[str, Mapping[str, Any]] | None = None) -> mujoco.MjSpec:
    """The MjSpec of a body on the thesis floor.

    ``fixed_base``: the torso is welded in the air, legs clear of the floor (a bench test rig).
    ``servo_params``: measured servos, ``{joint: {saturation_deg, speed_limit_deg_s,
    time_constant_s[, servo]}}`` (see ``check_servo_params``); None or {}: every joint the catalog's.
    """
    morph = as_morphology(model)
    if is_imported(morph):  # a user's MJCF/URDF, imported by gaitbot import-robot
        return body_spec(morph, fixed_base=fixed_base, servo_params=servo_params)  # type: ignore[arg-type]
    override = check_servo_params(morph, servo_params)
    spec = mujoco.MjSpec()
    spec.modelname = morph.name
    spec.compiler.degree = False  # every angle below is in radians
    physics.apply_options(spec)
    servo_cls = servo_class(spec, get_servo(morph.servo), morph.servo_response)
    add_floor(spec)
    height = morph.stand_height_m
    if fixed_base:  # held in the air: no leg reaches the floor at any angle
        height += max(leg.length_m for leg in morph.legs) + 0.05
    torso = spec.worldbody.add_body(name="torso", pos=[0.0, 0.0, height])
    if not fixed_base:
        torso.add_freejoint(name="root")
    _box(torso, "torso", morph.torso.size_m, morph.torso.mass_kg, (0, 0, 0), [0.85, 0.55, 0.2, 1.0])
    add_floor_pair(spec, "torso", physics.RESTITUTION_TORSO)
    for leg in morph.legs:
        parent, pos = torso, leg.attach_m
        for seg in leg.segments:
            name = f"{leg.name}_{seg.name}"
            body = parent.add_body(name=name, pos=list(pos))
            add_servo_joint(spec, body, name, servo_cls)
            if name in override:
                set_joint_servo(spec, name, entry_figures(override[name], morph.servo, resolved_servo(override, name)))
            _box(body, name, seg.size_m, seg.mass_kg, (0, 0, -seg.length_m / 2), [0.3, 0.45, 0.7, 1.0])
            add_floor_pair(spec, name, physics.RESTITUTION_LEG)
            parent, pos = body, (0.0, 0.0, -seg.length_m)
    nq = (0 if fixed_base else 7) + morph.n_joints
    qpos = np.zeros(nq)
    if not fixed_base:
        qpos[:7] = [0.0, 0.0, height, 1.0, 0.0, 0.0, 0.0]
    spec.add_key(name=HOME_KEY, qpos=qpos.tolist(), ctrl=[0.0] * morph.n_joints)
    return spec


def build_model(model: Morphology | str | os.PathLike, *, fixed_base: bool = False,
                servo_params: Mapping[str, Mapping[str, Any]] | None = None) -> mujoco.MjModel:
    """Compile a body into an ``MjModel``: standing straight (every joint 180°) at key ``home``.

    ``servo_params``: per-joint measured servos, as ``build_spec``.
    """
    return build_spec(model, fixed_base=fixed_base, servo_params=servo_params).compile()


def to_mjcf(model: Morphology | str | os.PathLike, *,
            servo_params: Mapping[str, Mapping[str, Any]] | None = None) -> str:
    """The generated model as MJCF text, to open in MuJoCo's own viewer (``python -m mujoco.viewer``).

    Every real number is written in full (``twin.mjcf.exact_xml``): the file compiles to the
    very model ``build_model`` gives, so a gait replayed from it goes the same distance.
    """
    from gaitbot.twin.mjcf import exact_xml

    return exact_xml(build_spec(model, servo_params=servo_params))
