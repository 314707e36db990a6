"""The MuJoCo twin: morphology → model, thesis physics, batched evaluation, fitness.

    from gaitbot.twin import load_model, build_model, evaluate
    morph = load_model("thesis-1")
    res = evaluate(morph, angles_deg)     # (n_gaits, n_poses, n_joints) degrees, or Gaits
    res.fitness, res.upright

``gaitbot.twin.morphology`` imports no MuJoCo; the names that need MuJoCo (``build_model``,
``evaluate`` …) are loaded on first use, so ``import gaitbot.twin.morphology`` stays light.
"""

from __future__ import annotations

import importlib
from typing import Any

from gaitbot.twin.morphology import (Leg, Morphology, MorphologyError, Segment, ServoResponse, Torso,
                                     list_models, load_model)

_LAZY = {
    "build_model": "gaitbot.twin.build", "build_spec": "gaitbot.twin.build", "to_mjcf": "gaitbot.twin.build",
    "EvalResult": "gaitbot.twin.evaluate", "evaluate": "gaitbot.twin.evaluate",
    "FITNESS_KINDS": "gaitbot.twin.fitness", "FITNESS_VERSIONS": "gaitbot.twin.fitness",
}

__all__ = ["Leg", "Morphology", "MorphologyError", "Segment", "ServoResponse", "Torso", "list_models",
           "load_model", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'gaitbot.twin' has no attribute {name!r}")
