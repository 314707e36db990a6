"""A world applied to the compiled twin: the one formula (``gaitbot.world`` names the factors).

``perturbed_model(base, world)`` is what ``gaitbot.twin.transfer`` (one world per condition),
``gaitbot.twin.trials`` (randomized trials: a mass factor per body, torque and speed per
servo), the twin-driven emulator (``gaitbot emulate --world``, a fitted robot file) and
``gaitbot fit-twin`` all use. A factor is a scalar, or an array where the quantity has one per
body (``mass``: (nbody − 1,)) or per servo (``torque``, ``speed``, ``kp``: (nu,)).
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import mujoco
import numpy as np

from gaitbot.world import NOMINAL


def perturbed_model(base: mujoco.MjModel, values: Mapping[str, Any]) -> mujoco.MjModel:
    """A copy of the compiled twin ``base`` under a world's model factors (``gaitbot.world``
    names; missing ones nominal; ``damping``: the servo joints' damping alone, the probe's)."""
    v = {**NOMINAL, "damping": 1.0, **values}
    m = base.__copy__()
    m.pair_friction[:, 0:2] = base.pair_friction[:, 0:2] * v["friction"]
    mass = np.asarray(v["mass"], dtype=float)
    m.body_mass[1:] = base.body_mass[1:] * mass
    m.body_inertia[1:] = base.body_inertia[1:] * (mass[:, None] if mass.ndim else mass)
    m.body_ipos[1:, 0] = base.body_ipos[1:, 0] + v["com_x_m"]
    tilt_floor(m, base, float(v["tilt_deg"]))
    m.pair_solref[:, 1] = base.pair_solref[:, 1] * v["contact_damping"]  # direct form: −damping
    scale_servos(m, base, torque=v["torque"], speed=v["speed"], kp=v["kp"])
    dofs = m.jnt_dofadr[m.actuator_trnid[:, 0]]
    m.dof_damping[dofs] = m.dof_damping[dofs] * v["damping"]
    # a deadband as dry friction: kp × deadband (N·m)
    m.dof_frictionloss[dofs] = base.dof_frictionloss[dofs] + m.actuator_gainprm[:, 0] * math.radians(v["deadband_deg"])
    return m


def tilt_floor(m, base, tilt_deg: float) -> None:
    """Write into ``m`` the gravity of ``base`` as on a floor pitched ``tilt_deg`` further about y
    than ``base``'s (the floor stays level in the model; gravity tilts the other way: + is
    downhill along +x). A twin's own gravity is straight down: then ``tilt_deg`` is the pitch."""
    g = float(np.linalg.norm(base.opt.gravity))
    t = math.radians(tilt_deg) + math.atan2(float(base.opt.gravity[0]), -float(base.opt.gravity[2]))
    m.opt.gravity[:] = [g * math.sin(t), 0.0, -g * math.cos(t)]


def scale_servos(m, base, *, torque, speed, kp=1.0) -> None:
    """Write into ``m`` the servos of ``base`` with stall torque × ``torque`` (gain alike, so the
    saturation angle is kept), no-load speed × ``speed`` (damping and armature × torque/speed)
    and position stiffness × ``kp`` (torque limit kept). Factors: scalars or (nu,) per servo."""
    k, s = np.asarray(torque, dtype=float), np.asarray(speed, dtype=float)
    m.actuator_forcerange[:] = base.actuator_forcerange * k[..., None]
    m.actuator_gainprm[:, 0] = base.actuator_gainprm[:, 0] * k * kp
    m.actuator_biasprm[:, 1] = base.actuator_biasprm[:, 1] * k * kp
    dofs = m.jnt_dofadr[m.actuator_trnid[:, 0]]
    m.dof_damping[dofs] = base.dof_damping[dofs] * k / s
    m.dof_armature[dofs] = base.dof_armature[dofs] * k / s


def model_part(world: Mapping[str, Any]) -> dict[str, Any]:
    """The factors of ``world`` that change the compiled model (``gaitbot.world``'s ``"model"``)."""
    from gaitbot.world import BY_NAME

    return {k: v for k, v in world.items() if k in BY_NAME and BY_NAME[k].applies == "model"}


def centred(condition: Mapping[str, float], world: Mapping[str, float]) -> dict[str, float]:
    """A transfer condition's control factors around ``world``'s: latency and backlash add, sensor
    noise adds in quadrature (the model factors are centred by perturbing the world's model)."""
    out = dict(condition)
    out["latency_s"] = condition.get("latency_s", 0.0) + world.get("latency_s", 0.0)
    out["backlash_deg"] = condition.get("backlash_deg", 0.0) + world.get("backlash_deg", 0.0)
    out["noise_deg"] = math.hypot(condition.get("noise_deg", 0.0), world.get("noise_deg", 0.0))
    return out
