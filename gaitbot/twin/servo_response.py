"""How the twin's servo model responds, as plain data (no MuJoCo).

Its own module because both body descriptions carry one: a box body (``twin/morphology.py``)
and an imported body (``twin/body.py``), and the morphology module reads imported bodies,
so neither can hold it without the two importing each other.
"""

from __future__ import annotations

from dataclasses import dataclass

from gaitbot.servo.catalog import FALLBACK_SATURATION_DEG, FALLBACK_TIME_CONSTANT_S

# Servo response defaults (our reading, documented in docs/twin.md): a hobby servo's P
# controller reaches stall torque about 10° from its goal (XL430 default P gain 800 →
# ~140 ticks ≈ 12°; AX-12A default compliance slope 32 ≈ 9.4°), and its geared rotor
# reflects an inertia that gives a mechanical time constant of about 20 ms. One source: the
# catalog's datasheet-v1 readings (its datasheet fallback uses the same two).
DEFAULT_SATURATION_DEG = FALLBACK_SATURATION_DEG
DEFAULT_TIME_CONSTANT_S = FALLBACK_TIME_CONSTANT_S


@dataclass(frozen=True)
class ServoResponse:
    """How the twin's servo model responds (see ``gaitbot.twin.build``).

    ``saturation_deg``: position error at which the servo's torque reaches stall torque.
    ``time_constant_s``: rotor inertia expressed as armature / damping, in seconds.
    """

    saturation_deg: float = DEFAULT_SATURATION_DEG
    time_constant_s: float = DEFAULT_TIME_CONSTANT_S
