"""The world a twin plays in: the factors that make one robot's world differ from the twin's.

Plain data, no MuJoCo: the robot file's ``[world]`` table is checked against it
(``gaitbot.robot``), ``gaitbot emulate --world`` plays it (``gaitbot.hil``), ``gaitbot
fit-twin`` fits it, ``gaitbot.twin.transfer`` perturbs around it. How each factor changes the
compiled twin is ``gaitbot.twin.perturb.perturbed_model`` (the one formula); how the control
factors (backlash, noise, latency) act is the rollout's (``gaitbot.twin.transfer``) and the
emulator's (``gaitbot.hil.twin_servos``).

``kind``: ``"factor"`` multiplies the twin's value (nominal 1); ``"offset"`` is added to it
(nominal 0; a unit of its own). ``applies``: ``"model"`` (a changed MjModel) or ``"control"``
(what the servo acts on: the target's play, noise and delay).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Mapping

from gaitbot.errors import GaitbotError


@dataclass(frozen=True)
class WorldFactor:
    """One way a world differs from the twin: name, nominal value, unit, kind, what it is."""

    name: str
    nominal: float
    unit: str
    kind: str      # "factor" (× the twin's value) or "offset" (+ on the twin's value)
    applies: str   # "model" or "control"
    meaning: str


#: Every world factor, in the order the robot file and the messages list them.
FACTORS: tuple[WorldFactor, ...] = (
    WorldFactor("friction", 1.0, "×", "factor", "model", "floor friction μ, every contact pair"),
    WorldFactor("mass", 1.0, "×", "factor", "model", "every body's mass and inertia"),
    WorldFactor("com_x_m", 0.0, "m", "offset", "model", "every body's centre of mass shifted along x"),
    WorldFactor("tilt_deg", 0.0, "°", "offset", "model", "floor pitched about y (+: downhill along +x)"),
    WorldFactor("contact_damping", 1.0, "×", "factor", "model", "the floor contact's damping"),
    WorldFactor("torque", 1.0, "×", "factor", "model", "servo stall torque (gain alike: saturation kept)"),
    WorldFactor("speed", 1.0, "×", "factor", "model", "servo no-load speed (damping and armature × 1/speed)"),
    WorldFactor("kp", 1.0, "×", "factor", "model", "servo position stiffness (torque limit kept)"),
    WorldFactor("deadband_deg", 0.0, "°", "offset", "model", "servo deadband, as dry friction kp × deadband"),
    WorldFactor("backlash_deg", 0.0, "°", "offset", "control",
                "gear play: the target lags half of it, against the last move"),
    WorldFactor("noise_deg", 0.0, "°", "offset", "control",
                "position-sensor noise σ: the servo acts on a target off by fresh noise every 1/150 s"),
    WorldFactor("latency_s", 0.0, "s", "offset", "control", "command latency: a goal takes effect this much later"),
)
BY_NAME: Mapping[str, WorldFactor] = MappingProxyType({f.name: f for f in FACTORS})
NAMES: tuple[str, ...] = tuple(BY_NAME)
#: The twin's own world: every factor at its nominal value.
NOMINAL: Mapping[str, float] = MappingProxyType({f.name: f.nominal for f in FACTORS})


class WorldError(GaitbotError):
    """A world factor that does not exist or a value it cannot take; names it and the fix."""


def check_world(world: Mapping[str, Any], *, what: str = "world") -> dict[str, float]:
    """``world`` (factor name → value) checked: known names, finite numbers, factors > 0,
    non-negative deadband, backlash, noise and latency. Returns a plain dict of floats."""
    out: dict[str, float] = {}
    for name, value in world.items():
        f = BY_NAME.get(name)
        if f is None:
            raise WorldError(f"{what}: {name!r} is not a world factor; the factors: {', '.join(NAMES)}")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise WorldError(f"{what}.{name}: {value!r} is not a number ({f.meaning}, {f.unit})")
        if f.kind == "factor" and value <= 0:
            raise WorldError(f"{what}.{name}: {value!r} must be a positive factor (1 = the twin's)")
        if f.kind == "offset" and name != "com_x_m" and name != "tilt_deg" and value < 0:
            raise WorldError(f"{what}.{name}: {value!r} must be zero or more ({f.unit})")
        out[name] = float(value)
    return out


def parse_world(text: str, *, what: str = "--world") -> dict[str, float]:
    """``"friction=0.7,mass=1.2,latency_s=0.02"`` → a checked world (``check_world``)."""
    world: dict[str, Any] = {}
    for item in (i.strip() for i in text.split(",")):
        if not item:
            continue
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep:
            raise WorldError(f"{what}: {item!r}; expected NAME=VALUE with NAME one of {', '.join(NAMES)}, "
                             "e.g. friction=0.7,mass=1.2")
        try:
            world[name] = float(value)
        except ValueError:
            world[name] = value.strip()  # check_world names it (or the unknown name first)
        if name not in BY_NAME:
            check_world({name: 0.0}, what=what)
    return check_world(world, what=what)


def world_text(world: Mapping[str, float]) -> str:
    """A world as ``name=value`` pairs (``--world``'s form); ``nominal`` for the twin's own."""
    return ",".join(f"{k}={v:g}" for k, v in world.items()) or "nominal"
