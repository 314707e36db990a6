"""The MuJoCo twin: morphology → model, thesis physics, batched evaluation, fitness.

    from gaitbot.twin import load_model, build_model, evaluate
    morph = load_model("thesis-1")
    res = evaluate(morph, angles_deg)     # (n_gaits, n_poses, n_joints) degrees, or Gaits
    res.fitness, res.upright

Modules: ``morphology`` (body description, plain TOML → dataclasses, no MuJoCo),
``physics`` (the thesis world in MuJoCo terms), ``build`` (MjSpec → MjModel), ``evaluate``
(batched evaluation; the function of the same name is re-exported here), ``fitness``.

The names below are loaded on first use (PEP 562), not when the package is imported: the
hardware side reads a robot file's body through ``gaitbot.twin.morphology`` (plain data), and
importing a submodule runs this file first, so an eager ``import build`` here would load MuJoCo
on a Raspberry Pi that only plays gaits (issue 28; tested in tests/test_layering.py).
"""

import importlib
import sys
import types

# name → the submodule that defines it
_LAZY = {
    "build_model": "build", "build_spec": "build", "to_mjcf": "build",
    "EvalResult": "evaluate", "evaluate": "evaluate",
    "FITNESS_KINDS": "fitness", "FITNESS_VERSIONS": "fitness",
    "Leg": "morphology", "Morphology": "morphology", "MorphologyError": "morphology",
    "Segment": "morphology", "ServoResponse": "morphology", "Torso": "morphology",
    "list_models": "morphology", "load_model": "morphology",
}

__all__ = list(_LAZY)


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    globals()[name] = value
    return value


class _Package(types.ModuleType):
    """Importing the submodule ``evaluate`` sets the package's attribute of that name to the
    module; this keeps it bound to the function, as ``from gaitbot.twin import evaluate`` promises."""

    def __setattr__(self, name: str, value) -> None:
        if name == "evaluate" and isinstance(value, types.ModuleType):
            value = value.evaluate
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
