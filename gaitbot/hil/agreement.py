"""Does the gait walk on the bus as in the twin? Two checks, one tight, one loose.

``gaitbot evolve`` scores a gait with ``gaitbot.twin.evaluate``: the creature starts standing
straight (every joint 180°), pose 0 is commanded at t = 0 as a step, and the fitness is the
torso's planar displacement after ``duration_s``. ``gaitbot deploy`` against the twin-driven
emulator plays the same poses through the whole real path (calibration → ticks → packets →
inverse calibration → the same twin), with three differences:

* **Ramp-in.** The player ramps slowly (≥ 2 s, ≤ 30°/s) from where the servos are to pose 0
  and then switches; the body shuffles a few cm during the ramp and its heading may turn.
  So the bus run is measured *from the first pose switch* t0 (``PlayResult.t0_s``) to
  ``t0 + duration_s``, in the torso's heading frame at t0.
* **Bus timing.** A goal takes effect from the physics step in force when its packet arrives:
  with the virtual clock (``--faster``), exactly at the player's time, on the 1/450 s grid;
  on the wall clock, later by the pty's and the OS's latency.
* **Ticks.** Angles go through ticks and back (±0.5 tick: ±0.04° on a 4096-tick servo).

1. **The bridge check** (tight, lockstep): ``predict_deploy`` runs the twin through the
   deploy's own timeline (torque on, the player's ramp, switches every ``pose_s / tempo``)
   with each pose's angles applied *as intended*, through the twin's own calibration. A
   correct bridge reproduces it to the tick: the displacement from t0 agrees within
   ``BRIDGE_TOL_M`` (measured: 0.000 m on every built-in robot). A mirrored servo left at
   direction +1, a neutral tick off, joints in the wrong order: the robot walks another gait
   and the check fails by tens of cm. (Distance alone would not do: on our thesis-1 gait a
   mirrored fr_hip still walks 0.29 m against 0.28 m, only sideways.)
2. **The fitness check** (loose, any clock): the distance from t0 against ``evaluate``'s
   fitness for the same duration, within ``FITNESS_TOL_REL``. What differs here is the start:
   the twin's creature leaps from 180° into pose 0, the robot stands in pose 0 at rest. The
   gait's sensitivity to its start decides the gap: measured 1–31 % on our gaits (6 s and
   20 s, docs/hil.md), so 35 % (our choice).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gaitbot.errors import GaitbotError

BRIDGE_TOL_M = 0.01
FITNESS_TOL_REL = 0.35


class GaitMismatch(GaitbotError):
    """The robot (or the twin on the bus) does not walk the gait the twin evaluated."""


@dataclass(frozen=True)
class Agreement:
    """``bus_m``: displacement (2,) m on the bus, heading frame at t0; ``twin_m``: the twin's
    (2,) m; ``gap_m``: what the check measured; ``tolerance_m``: what it allows."""

    kind: str
    bus_m: np.ndarray
    twin_m: np.ndarray
    gap_m: float
    tolerance_m: float

    @property
    def ok(self) -> bool:
        return self.gap_m <= self.tolerance_m

    def message(self) -> str:
        b, t = self.bus_m, self.twin_m
        what = {"bridge": "the twin's prediction of this deploy", "fitness": "the twin's evaluation"}[self.kind]
        return (f"on the bus the torso went {math.hypot(*b):.3f} m (forward {b[0]:+.3f}, left {b[1]:+.3f}); "
                f"{what} {math.hypot(*t):.3f} m (forward {t[0]:+.3f}, left {t[1]:+.3f}); "
                f"{self.kind} gap {self.gap_m:.3f} m, allowed {self.tolerance_m:.3f} m")


def bridge_agreement(bus_m, predicted_m, *, tol_m: float = BRIDGE_TOL_M) -> Agreement:
    """Check 1: the distance (m) between the two displacement vectors (2,)."""
    b, p = _vec(bus_m), _vec(predicted_m)
    return Agreement("bridge", b, p, float(np.hypot(*(b - p))), tol_m)


def fitness_agreement(bus_m, twin_m, *, tol_rel: float = FITNESS_TOL_REL) -> Agreement:
    """Check 2: the difference of the two distances (m), against ``tol_rel`` × the twin's."""
    b, t = _vec(bus_m), _vec(twin_m)
    d = float(np.hypot(*t))
    return Agreement("fitness", b, t, abs(float(np.hypot(*b)) - d), tol_rel * d)


def check(a: Agreement) -> Agreement:
    """``a``, or ``GaitMismatch`` (one line: both displacements, the gap, the likely causes)."""
    if not a.ok:
        raise GaitMismatch(a.message() + " — the gait on the bus is not the evolved one: check the calibration "
                           "(a mirrored servo with direction +1, a wrong neutral tick) and the joint order")
    return a


def _vec(x) -> np.ndarray:
    return np.asarray(x, dtype=float).reshape(2)


def predict_deploy(calibration, gait, *, duration_s: float, tempo: float = 1.0, servo_params=None) -> np.ndarray:
    """What the twin predicts ``gaitbot deploy`` of ``gait`` (``duration_s``, ``tempo``) does on the
    robot ``calibration`` describes: the torso's displacement (2,) m from the first pose switch
    to ``duration_s`` after it, in its heading frame at that switch (see module doc)."""
    from gaitbot.hil.compare import _Clock, ramp_in
    from gaitbot.hil.twin_servos import TwinServos, displacement_between

    calibration.robot.check_gait(gait)
    period = gait.pose_s / float(tempo)
    n = max(1, math.ceil(duration_s / period - 1e-9))
    ticks = calibration.angles_to_ticks(gait.angles_deg)
    clock = _Clock()
    twin = TwinServos(calibration, clock=clock.now, servo_params=servo_params, background=False)
    t0 = ramp_in(twin, clock, ticks[0])
    for i in range(n):
        clock.t = t0 + i * period
        twin.set_goals(ticks[i % gait.n_poses])
    clock.t = t0 + duration_s
    with twin.lock:
        twin.sync()
    twin.close()
    return displacement_between(np.array(twin.trace), t0, t0 + duration_s)
