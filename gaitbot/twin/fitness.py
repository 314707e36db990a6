"""Fitness functions: how far a creature went, from its torso's start and end (THESIS.md §5).

Each kind has a version string; a result records it so numbers from different definitions
are never compared. Change a definition → bump its version.

* ``distance`` (thesis, our reading): planar (x, y) displacement of the torso centre from its
  start after the run, metres. Any motion counts: walking, running, tumbling.
* ``forward``: displacement of the torso centre along the creature's initial heading (the
  torso's +x axis at the start, projected on the floor), metres; negative when it went back.
* ``walk``: forward distance less penalties for posture, drift, turning and energy
  (``gaitbot.twin.trials``, where its terms are measured during the run).
* ``robot`` (``robot-v1``, the ``--robot`` default, issue 26): what the robot can play — the
  planar distance up to the first trip of the robot's protections (``gaitbot.protections``:
  stall or overload, measured every sample; a trip ends that world's run there); a run that
  ends flipped (not upright) fails: it scores ``up_z − 0.5 − tilt_s / duration_s`` (negative,
  below every upright run; nearer 0 the nearer it ended to upright and the less of the run it
  spent tilted past 35°, so a population that all falls still has a slope to climb). Measured in ``gaitbot.twin.trials``.

``FITNESS_VERSIONS`` is the one list of kinds; ``PLAIN_KINDS`` are those measured from the
torso's start and end alone (``gaitbot.twin.evaluate``).
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Mapping

import numpy as np

from gaitbot.errors import GaitbotError

FITNESS_VERSIONS: Mapping[str, str] = MappingProxyType({
    "distance": "distance-v1",
    "forward": "forward-v1",
    "walk": "walk-v1",
    "robot": "robot-v1",
})
FITNESS_KINDS = tuple(FITNESS_VERSIONS)
PLAIN_KINDS = ("distance", "forward")


def check_kind(kind: str, kinds: tuple[str, ...] = FITNESS_KINDS) -> str:
    """``kind`` if it is one of ``kinds``; raises listing them."""
    if kind not in kinds:
        hint = ("; walk and robot are scored during the run (gaitbot.twin.trials.evaluate_trials)"
                if kind in ("walk", "robot") else "")
        raise GaitbotError(f"fitness: unknown kind {kind!r}; known kinds: {', '.join(kinds)}{hint}")
    return kind


def planar_distance_m(start_m: np.ndarray, end_m: np.ndarray) -> np.ndarray:
    """Planar displacement, (n,) metres, from torso positions (n, 3) at start and end."""
    d = np.asarray(end_m)[:, :2] - np.asarray(start_m)[:, :2]
    return np.hypot(d[:, 0], d[:, 1])


def forward_m(start_m: np.ndarray, end_m: np.ndarray, heading_xy: np.ndarray) -> np.ndarray:
    """Displacement along the unit planar heading (n, 2), (n,) metres."""
    d = np.asarray(end_m)[:, :2] - np.asarray(start_m)[:, :2]
    return np.einsum("ij,ij->i", d, heading_xy)


def up_z(quat: np.ndarray) -> np.ndarray:
    """z component of the torso's up axis (1 upright, -1 upside down), (n,), from unit
    quaternions (n, 4) w, x, y, z."""
    x, y = quat[:, 1], quat[:, 2]
    return 1.0 - 2.0 * (x * x + y * y)


def heading_xy(quat: np.ndarray) -> np.ndarray:
    """The torso's +x axis projected on the floor, normalised, (n, 2), from unit quaternions (n, 4)."""
    w, x, y, z = quat.T
    hx = 1.0 - 2.0 * (y * y + z * z)
    hy = 2.0 * (x * y + w * z)
    norm = np.hypot(hx, hy)
    norm = np.where(norm > 0, norm, 1.0)
    return np.stack([hx / norm, hy / norm], axis=1)


def score(kind: str, *, distance_m: np.ndarray, forward_m: np.ndarray) -> np.ndarray:
    """The fitness of ``kind`` from the measured terms, (n,) float64."""
    check_kind(kind, PLAIN_KINDS)
    return np.asarray({"distance": distance_m, "forward": forward_m}[kind], dtype=np.float64).copy()
