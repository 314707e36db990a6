"""Shared helpers for the twin's tests: small rigs built from the twin's own building blocks."""

from __future__ import annotations

import mujoco

from gaitbot.twin import build, physics
from gaitbot.twin.morphology import Morphology


def bench_arm(servo: str, *, length_m: float, mass_kg: float, thickness_m: float = 0.02) -> Morphology:
    """One servo on a torso held in the air, driving one segment (a horn or an arm)."""
    return Morphology.from_dict({
        "name": "bench", "servo": servo,
        "torso": {"size_m": [0.1, 0.1, 0.01], "mass_kg": 1.0},
        "legs": [{"name": "a", "attach_m": [0.0, 0.08, 0.0],
                  "segments": [{"name": "s", "size_m": [thickness_m, thickness_m, length_m],
                                "mass_kg": mass_kg}]}]})


def drop_box_model(restitution: float, *, height_m: float, size_m=(0.22, 0.12, 0.05),
                   mass_kg: float = 0.55) -> mujoco.MjModel:
    """A free box above the thesis floor, bottom ``height_m`` up, with the twin's floor contact."""
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    physics.apply_options(spec)
    build.add_floor(spec)
    body = spec.worldbody.add_body(name="box", pos=[0.0, 0.0, height_m + size_m[2] / 2])
    body.add_freejoint()
    body.add_geom(name="box", type=mujoco.mjtGeom.mjGEOM_BOX, size=[s / 2 for s in size_m], mass=mass_kg,
                  contype=0, conaffinity=0)
    build.add_floor_pair(spec, "box", restitution)
    return spec.compile()
