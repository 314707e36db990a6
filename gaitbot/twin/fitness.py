"""Fitness functions: how far a creature went, from its torso's start and end (THESIS.md §5).

Each kind has a version string; a result records it so numbers from different definitions
are never compared. Change a definition → bump its version.

* ``distance`` (thesis, our reading): planar (x, y) displacement of the torso centre from its
  start after the run, metres. Any motion counts: walking, running, tumbling.
* ``forward``: displacement of the torso centre along the creature's initial heading (the
  torso's +x axis at the start, projected on the floor), metres; negative when it went back.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Mapping

import numpy as np

from gaitbot.errors import GaitbotError

FITNESS_VERSIONS: Mapping[str, str] = MappingProxyType({
    "distance": "distance-v1",
    "forward": "forward-v1",
})
FITNESS_KINDS = tuple(FITNESS_VERSIONS)


def check_kind(kind: str) -> str:
    """``kind`` if it is a known fitness; raises listing the known kinds."""
    if kind not in FITNESS_VERSIONS:
        raise GaitbotError(f"fitness: unknown kind {kind!r}; known kinds: {', '.join(FITNESS_KINDS)}")
    return kind


def planar_distance_m(start_m: np.ndarray, end_m: np.ndarray) -> np.ndarray:
    """Planar displacement, (n,) metres, from torso positions (n, 3) at start and end."""
    d = np.asarray(end_m)[:, :2] - np.asarray(start_m)[:, :2]
    return np.hypot(d[:, 0], d[:, 1])


def forward_m(start_m: np.ndarray, end_m: np.ndarray, heading_xy: np.ndarray) -> np.ndarray:
    """Displacement along the unit planar heading (n, 2), (n,) metres."""
    d = np.asarray(end_m)[:, :2] - np.asarray(start_m)[:, :2]
    return np.einsum("ij,ij->i", d, heading_xy)


def score(kind: str, *, distance_m: np.ndarray, forward_m: np.ndarray) -> np.ndarray:
    """The fitness of ``kind`` from the measured terms, (n,) float64."""
    check_kind(kind)
    return np.asarray({"distance": distance_m, "forward": forward_m}[kind], dtype=np.float64).copy()
