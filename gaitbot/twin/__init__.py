"""The MuJoCo twin: morphology → model, thesis physics, batched evaluation, fitness.

    from gaitbot.twin import load_model, build_model, evaluate
    morph = load_model("thesis-1")
    res = evaluate(morph, angles_deg)     # (n_gaits, n_poses, n_joints) degrees, or Gaits
    res.fitness, res.upright

Modules: ``morphology`` (body description, plain TOML → dataclasses, no MuJoCo),
``physics`` (the thesis world in MuJoCo terms), ``build`` (MjSpec → MjModel), ``evaluate``
(batched evaluation; the function of the same name is re-exported here), ``fitness``.
"""

from gaitbot.twin.build import build_model, build_spec, to_mjcf

# binds the name ``evaluate`` to the function, not to the submodule of the same name
from gaitbot.twin.evaluate import EvalResult, evaluate
from gaitbot.twin.fitness import FITNESS_KINDS, FITNESS_VERSIONS
from gaitbot.twin.morphology import (
                                     Leg,
                                     Morphology,
                                     MorphologyError,
                                     Segment,
                                     ServoResponse,
                                     Torso,
                                     list_models,
                                     load_model,
)

__all__ = ["Leg", "Morphology", "MorphologyError", "Segment", "ServoResponse", "Torso", "list_models",
           "load_model", "build_model", "build_spec", "to_mjcf", "EvalResult", "evaluate",
           "FITNESS_KINDS", "FITNESS_VERSIONS"]
