"""An imported body (``gaitbot.twin.body``) → the twin's MjSpec, as ``build_spec`` does for boxes.

The cleaned MJCF the importer wrote gets what every twin model has:

* the thesis physics (``physics.apply_options``) and gaitbot's floor, with one explicit
  floor pair per collision geom (restitution: the torso's geoms 0.6, the others 0.3,
  combined with the floor's 0.9 by product, as for box bodies);
* a free joint ``root`` on the torso (none with ``fixed_base``: the torso held in the air);
* a servo-matched position actuator per gait joint, named like its joint, with the figures
  of ``parts.servo_gains`` (or a ``servo_params`` entry's; the file's own joint damping,
  armature, friction loss and stiffness are replaced): kp = τs / saturation, force
  range ±τs, joint damping τs / ω0, armature from the time constant. Its control range is
  the joint's gait grid (``grid_deg`` − 180°, radians); the joint keeps the body's range;
* key ``home``: the reference pose (every gait joint at 180° = qpos 0), the lowest
  collision point on the floor.

Self-collision stays as the importer set it (collision geoms collide with each other except
parent–child links and the excluded pairs).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping

import mujoco
import numpy as np

from gaitbot.servo.servo_file import get_servo
from gaitbot.twin import physics
from gaitbot.twin.body import ImportedBody
from gaitbot.twin.importer import SELF_BITS
from gaitbot.twin.parts import (
    HOME_KEY,
    add_floor,
    add_floor_pair,
    check_servo_params,
    entry_figures,
    resolved_servo,
    servo_gains,
    set_joint_servo,
)

#: How far above its standing height a fixed-base body is held (m): clear of the floor.
HOLD_MARGIN_M = 0.05


def body_spec(body: ImportedBody, *, fixed_base: bool = False,
              servo_params: Mapping[str, Mapping[str, Any]] | None = None) -> mujoco.MjSpec:
    """The MjSpec of an imported body on the thesis floor (see the module docstring)."""
    override = check_servo_params(body, servo_params)  # type: ignore[arg-type]
    spec = mujoco.MjSpec.from_file(body.mjcf_path)
    spec.modelname = body.name
    meshdir = Path(body.mjcf_path).parent / spec.meshdir
    for mesh in spec.meshes:  # absolute: the model's MJCF text (export-mjcf, exact_xml) reads anywhere
        if mesh.file and not Path(mesh.file).is_absolute():
            mesh.file = str(meshdir / mesh.file)
    spec.meshdir = ""
    physics.apply_options(spec)
    if body.timestep_s is not None:  # the step import-robot found the body stable at (twin.stability)
        spec.option.timestep = body.timestep_s
    add_floor(spec)
    torso = spec.body(body.torso)
    height = body.stand_height_m
    if fixed_base:
        height += _reach_m(spec) + HOLD_MARGIN_M
    torso.pos = [0.0, 0.0, height]
    if not fixed_base:
        torso.add_freejoint(name="root")
    torso_geoms = {g.name for g in torso.geoms}
    for g in spec.geoms:
        if g.contype & SELF_BITS and g.name:
            e = physics.RESTITUTION_TORSO if g.name in torso_geoms else physics.RESTITUTION_LEG
            add_floor_pair(spec, g.name, e)
    gains = servo_gains(get_servo(body.servo), body.servo_response)
    for j in body.joints:
        joint = spec.joint(j.name)  # the servo is all there is at a gait joint: the file's friction and spring go
        joint.frictionloss, joint.stiffness = 0.0, [0.0, 0.0, 0.0]
        lo, hi = (math.radians(a - 180.0) for a in j.grid_deg)
        act = spec.add_actuator(name=j.name, target=j.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [lo, hi]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        set_joint_servo(spec, j.name, entry_figures(override[j.name], body.servo, resolved_servo(override, j.name))
                        if j.name in override else gains)
    model = spec.compile()
    qpos = model.qpos0.copy()
    if not fixed_base:
        quat = np.asarray(torso.quat, dtype=float)
        qpos[:7] = [0.0, 0.0, height, *(quat / np.linalg.norm(quat))]
    spec.add_key(name=HOME_KEY, qpos=qpos.tolist(), ctrl=[0.0] * body.n_joints)
    return spec


def _reach_m(spec: mujoco.MjSpec) -> float:
    """An upper bound of how far any part reaches from the torso (m): the model's extent."""
    m = spec.compile()
    return float(2.0 * m.stat.extent)
