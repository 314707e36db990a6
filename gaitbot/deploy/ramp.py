"""The slow ramp: from where the servos are to where the gait starts, under a speed limit.

Never a jump: the goal moves in small steps (``step_s`` apart) along a straight line in tick
space, every joint arriving together, no joint faster than ``speed_deg_s``, and the whole
move taking at least ``min_s``. Pure: returns the steps; the player writes them.
"""

from __future__ import annotations

import math

import numpy as np

from gaitbot.errors import GaitbotError

#: Default speed limit of the ramp and of the move to the standing pose, degrees per second.
RAMP_SPEED_DEG_S = 30.0
#: Shortest ramp, seconds ("over a couple of seconds").
RAMP_MIN_S = 2.0
#: Time between goal updates during a ramp, seconds.
RAMP_STEP_S = 0.02


def ramp_steps(start_ticks: np.ndarray, goal_ticks: np.ndarray, ticks_per_deg: np.ndarray, *,
               speed_deg_s: float = RAMP_SPEED_DEG_S, min_s: float = RAMP_MIN_S,
               step_s: float = RAMP_STEP_S) -> tuple[np.ndarray, np.ndarray]:
    """The ramp's steps: (times_s, ticks).

    ``start_ticks``, ``goal_ticks``: shape (n_joints,) ticks; ``ticks_per_deg``: shape
    (n_joints,), positive. Returns ``times_s`` shape (k,) seconds after the ramp starts
    (step_s, 2·step_s, …) and ``ticks`` shape (k, n_joints) int64, the last row exactly the
    goal. Duration: max(min_s, largest move in degrees / speed_deg_s).
    """
    start = np.asarray(start_ticks, dtype=np.int64)
    goal = np.asarray(goal_ticks, dtype=np.int64)
    tpd = np.abs(np.asarray(ticks_per_deg, dtype=float))
    if start.shape != goal.shape or start.shape != tpd.shape or start.ndim != 1:
        raise GaitbotError(f"ramp: start {start.shape}, goal {goal.shape} and ticks_per_deg {tpd.shape} "
                           "must all be shape (n_joints,)")
    if not (speed_deg_s > 0 and step_s > 0 and min_s >= 0):
        raise GaitbotError(f"ramp: speed_deg_s {speed_deg_s}, step_s {step_s} must be > 0 and min_s {min_s} ≥ 0")
    move_deg = np.abs(goal - start) / tpd
    duration = max(min_s, float(move_deg.max(initial=0.0)) / speed_deg_s)
    k = max(1, math.ceil(duration / step_s - 1e-9))
    frac = np.arange(1, k + 1, dtype=float) / k
    delta = (goal - start).astype(float)
    ticks = start + np.rint(frac[:, None] * delta[None, :]).astype(np.int64)
    ticks[-1] = goal
    return frac * (k * step_s), ticks
