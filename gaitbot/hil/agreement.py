"""Does the gait walk the same on the bus as in the twin's own evaluation? One check, one number.

``gaitbot evolve`` scores a gait with ``gaitbot.twin.evaluate``: the creature starts standing
straight (every joint 180°), pose 0 is commanded at t = 0 as a step, and the fitness is the
torso's planar displacement after ``duration_s``. ``gaitbot deploy`` against the twin-driven
emulator plays the same poses through the whole real path: calibration → ticks → packets →
inverse calibration → the same twin. It differs in three ways, and this is how we make the
two comparable (our reading):

* **Ramp-in.** The player ramps slowly (≥ 2 s, ≤ 30°/s) from where the servos are to pose 0
  and then switches. The body shuffles a few cm during the ramp, and its heading may turn,
  so we measure the HIL run *from the first pose switch* (t0, ``PlayResult.t0_s``) to
  ``t0 + duration_s``, in the torso's heading frame at t0, against ``evaluate``'s
  displacement over ``[0, duration_s]`` (its creature starts facing +x). What remains is
  the start itself: the twin's creature leaps from 180° into pose 0 during its first pose,
  the robot is already in pose 0 and at rest. That transient is the bulk of the gap and
  shrinks, relative to the distance, as the run gets longer.
* **Bus timing.** A goal takes effect from the physics step in force when its packet arrives:
  with the virtual clock (``--faster``), exactly at the switch, rounded down to the 1/450 s
  step grid (the player's t0 is 10 ms after the ramp, off the grid by half a step); on the
  wall clock, plus the pty's and the OS's latency.
* **Ticks.** Angles go through ticks and back (±0.5 tick: ±0.04° on a 4096-tick servo).

The check: the HIL displacement vector (2,) lies within ``max(TOL_ABS_M, TOL_REL × |twin's|)``
of the twin's. Comparing the vector, not only its length, is what catches a mirrored joint:
a robot that walks as far but veers off sideways is not walking the evolved gait.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gaitbot.errors import GaitbotError

TOL_REL = 0.35
TOL_ABS_M = 0.05


class GaitMismatch(GaitbotError):
    """The robot (or the twin on the bus) does not walk the gait the twin evaluated."""


@dataclass(frozen=True)
class Agreement:
    """``bus_m``: HIL displacement (2,) m in the heading frame at t0; ``twin_m``: ``evaluate``'s
    (2,) m; ``gap_m`` the distance between them; ``tolerance_m`` what the check allows."""

    bus_m: np.ndarray
    twin_m: np.ndarray
    gap_m: float
    tolerance_m: float

    @property
    def ok(self) -> bool:
        return self.gap_m <= self.tolerance_m

    def message(self) -> str:
        b, t = self.bus_m, self.twin_m
        return (f"on the bus the torso went {math.hypot(*b):.3f} m (forward {b[0]:+.3f}, left {b[1]:+.3f}); "
                f"the twin's evaluation {math.hypot(*t):.3f} m (forward {t[0]:+.3f}, left {t[1]:+.3f}); "
                f"gap {self.gap_m:.3f} m, allowed {self.tolerance_m:.3f} m")


def agreement(bus_m, twin_m, *, tol_rel: float = TOL_REL, tol_abs_m: float = TOL_ABS_M) -> Agreement:
    """Compare two planar displacements (2,) metres (see module doc)."""
    b = np.asarray(bus_m, dtype=float).reshape(2)
    t = np.asarray(twin_m, dtype=float).reshape(2)
    return Agreement(bus_m=b, twin_m=t, gap_m=float(np.hypot(*(b - t))),
                     tolerance_m=max(tol_abs_m, tol_rel * float(np.hypot(*t))))


def check_agreement(bus_m, twin_m, **kw) -> Agreement:
    """``agreement``, raising ``GaitMismatch`` (one line: both displacements, the gap, the
    likely causes) when they disagree."""
    a = agreement(bus_m, twin_m, **kw)
    if not a.ok:
        raise GaitMismatch(a.message() + " — the gait on the bus is not the evolved one: check the calibration "
                           "(a mirrored servo with direction +1, a wrong neutral tick) and the joint order")
    return a
