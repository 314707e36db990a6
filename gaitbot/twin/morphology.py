"""Morphology: a body description read from TOML, as plain frozen dataclasses.

A body (THESIS.md §2) is one box torso and any number of legs; each leg is a chain of box
segments hanging from an attach point on the torso. Every joint is a hinge about the
torso's lateral axis at the top face of its segment, driven by one servo.

Frame (MuJoCo's convention, not the thesis's): x forward, y left, z up, metres. The thesis
frame (z forward, x left, y up) is the same body turned; only names differ.

The file format (``gaitbot/twin/models/*.toml`` are examples)::

    name = "my-bot"                      # how gait files and commands refer to it
    description = "one line for `gaitbot models`"
    servo = "xl430-w250"                 # servo catalog name, every joint (default xl430-w250)

    [torso]
    size_m = [0.22, 0.12, 0.05]          # full length (x, forward), width (y), height (z)
    mass_kg = 0.55                       # everything the torso carries (hip servos, board, battery)

    [[legs]]
    name = "fl"                          # joint names are <leg>_<segment>, e.g. fl_hip
    attach_m = [0.09, 0.075, 0.0]        # top-face centre of the first segment, from the torso centre
    segments = [                         # from the torso down
      { name = "hip",  size_m = [0.03, 0.03, 0.09], mass_kg = 0.075 },
      { name = "knee", size_m = [0.03, 0.03, 0.09], mass_kg = 0.075 },
    ]                                    # size_m: thickness (x), width (y), length (z, along the leg)

Optional keys: ``[servo_model]`` with ``saturation_deg`` (position error at which the servo
gives its stall torque) and ``time_constant_s`` (rotor inertia as a mechanical time constant),
see ``gaitbot/twin/build.py``.

This module imports no MuJoCo: ``gaitbot.robot`` reads joint names from it.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Mapping, Sequence

from gaitbot.errors import GaitbotError
from gaitbot.files import load_toml
from gaitbot.servo.catalog import DEFAULT_SERVO, FALLBACK_SATURATION_DEG, FALLBACK_TIME_CONSTANT_S, SERVOS
from gaitbot.twin.body import BODY_FORMAT, ImportedBody

_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_.-]*$")

# Servo response defaults (our reading, documented in docs/twin.md): a hobby servo's P
# controller reaches stall torque about 10° from its goal (XL430 default P gain 800 →
# ~140 ticks ≈ 12°; AX-12A default compliance slope 32 ≈ 9.4°), and its geared rotor
# reflects an inertia that gives a mechanical time constant of about 20 ms. One source: the
# catalog's datasheet-v1 readings (its datasheet fallback uses the same two).
DEFAULT_SATURATION_DEG = FALLBACK_SATURATION_DEG
DEFAULT_TIME_CONSTANT_S = FALLBACK_TIME_CONSTANT_S


class MorphologyError(GaitbotError):
    """A malformed body description; the message names the file and the field."""


@dataclass(frozen=True)
class Segment:
    """One box of a leg. ``size_m``: thickness (x), width (y), length along the leg (z)."""

    name: str
    size_m: tuple[float, float, float]
    mass_kg: float

    @property
    def length_m(self) -> float:
        return self.size_m[2]


@dataclass(frozen=True)
class Leg:
    """A chain of segments; ``attach_m`` is the first segment's top-face centre in the torso frame."""

    name: str
    attach_m: tuple[float, float, float]
    segments: tuple[Segment, ...]

    @property
    def length_m(self) -> float:
        return sum(s.length_m for s in self.segments)


@dataclass(frozen=True)
class Torso:
    """The box torso: full sizes (x forward, y left, z up) in metres and its mass."""

    size_m: tuple[float, float, float]
    mass_kg: float


@dataclass(frozen=True)
class ServoResponse:
    """How the twin's servo model responds (see ``gaitbot.twin.build``).

    ``saturation_deg``: position error at which the servo's torque reaches stall torque.
    ``time_constant_s``: rotor inertia expressed as armature / damping, in seconds.
    """

    saturation_deg: float = DEFAULT_SATURATION_DEG
    time_constant_s: float = DEFAULT_TIME_CONSTANT_S


@dataclass(frozen=True)
class Morphology:
    """A body: a torso, legs of box segments, the servo that drives every joint."""

    name: str
    torso: Torso
    legs: tuple[Leg, ...]
    servo: str = DEFAULT_SERVO
    description: str = ""
    servo_response: ServoResponse = field(default_factory=ServoResponse)

    def __post_init__(self) -> None:
        _validate(self)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names ``<leg>_<segment>``, leg by leg, torso outwards: the gait's column order."""
        return tuple(f"{leg.name}_{seg.name}" for leg in self.legs for seg in leg.segments)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def n_bodies(self) -> int:
        """Bodies of the compiled model besides the world: the torso and every segment."""
        return 1 + sum(len(leg.segments) for leg in self.legs)

    @property
    def mass_kg(self) -> float:
        """Total mass: torso and every segment."""
        return self.torso.mass_kg + sum(s.mass_kg for leg in self.legs for s in leg.segments)

    @property
    def stand_height_m(self) -> float:
        """Torso-centre height when every joint is at 180° and the lowest foot touches the floor."""
        return max(leg.length_m - leg.attach_m[2] for leg in self.legs)

    def to_dict(self) -> dict[str, Any]:
        """Plain data with the TOML file's layout (for a run's config.json); see ``from_dict``."""
        return {
            "name": self.name,
            "description": self.description,
            "servo": self.servo,
            "torso": {"size_m": list(self.torso.size_m), "mass_kg": self.torso.mass_kg},
            "legs": [{"name": leg.name, "attach_m": list(leg.attach_m),
                      "segments": [{"name": s.name, "size_m": list(s.size_m), "mass_kg": s.mass_kg}
                                   for s in leg.segments]}
                     for leg in self.legs],
            "servo_model": {"saturation_deg": self.servo_response.saturation_deg,
                            "time_constant_s": self.servo_response.time_constant_s},
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "morphology") -> "Morphology":
        """Parse plain data (a TOML file's content); raises ``MorphologyError`` naming the field."""
        where = source
        if not isinstance(data, Mapping):
            raise MorphologyError(f"{where}: expected a table of body fields")
        if data.get("format") == BODY_FORMAT:  # an imported body (a run's config.json holds either)
            return ImportedBody.from_dict(data, source=source)  # type: ignore[return-value]
        known = {"name", "description", "servo", "torso", "legs", "servo_model"}
        extra = sorted(set(data) - known)
        if extra:
            raise MorphologyError(f"{where}: unknown field(s) {extra}; known fields: {sorted(known)}")
        name = _str(data, "name", where)
        description = _str(data, "description", where, default="")
        servo = _str(data, "servo", where, default=DEFAULT_SERVO).lower()
        torso_d = _table(data, "torso", where)
        torso = Torso(size_m=_vec3(torso_d, "size_m", f"{where}: torso", positive=True),
                      mass_kg=_positive(torso_d, "mass_kg", f"{where}: torso"))
        legs_d = data.get("legs")
        if not isinstance(legs_d, list) or not legs_d:
            raise MorphologyError(f"{where}: legs: expected at least one [[legs]] table")
        legs = []
        for i, leg_d in enumerate(legs_d):
            lw = f"{where}: legs[{i}]"
            if not isinstance(leg_d, Mapping):
                raise MorphologyError(f"{lw}: expected a table with name, attach_m, segments")
            leg_name = _str(leg_d, "name", lw)
            lw = f"{where}: leg {leg_name!r}"
            segs_d = leg_d.get("segments")
            if not isinstance(segs_d, list) or not segs_d:
                raise MorphologyError(f"{lw}: segments: expected a list of at least one segment table")
            segs = []
            for k, seg_d in enumerate(segs_d):
                sw = f"{lw}: segments[{k}]"
                if not isinstance(seg_d, Mapping):
                    raise MorphologyError(f"{sw}: expected a table with name, size_m, mass_kg")
                segs.append(Segment(name=_str(seg_d, "name", sw),
                                    size_m=_vec3(seg_d, "size_m", sw, positive=True),
                                    mass_kg=_positive(seg_d, "mass_kg", sw)))
            legs.append(Leg(name=leg_name, attach_m=_vec3(leg_d, "attach_m", lw), segments=tuple(segs)))
        resp_d = data.get("servo_model", {})
        if not isinstance(resp_d, Mapping):
            raise MorphologyError(f"{where}: servo_model: expected a table")
        extra = sorted(set(resp_d) - {"saturation_deg", "time_constant_s"})
        if extra:
            raise MorphologyError(f"{where}: servo_model: unknown field(s) {extra}; "
                                  "known: saturation_deg, time_constant_s")
        resp = ServoResponse(
            saturation_deg=_positive(resp_d, "saturation_deg", f"{where}: servo_model",
                                     default=DEFAULT_SATURATION_DEG),
            time_constant_s=_positive(resp_d, "time_constant_s", f"{where}: servo_model",
                                      default=DEFAULT_TIME_CONSTANT_S))
        try:
            return cls(name=name, torso=torso, legs=tuple(legs), servo=servo, description=description,
                       servo_response=resp)
        except MorphologyError as exc:
            raise MorphologyError(f"{where}: {exc}") from None


def _validate(m: Morphology) -> None:
    if not _NAME_RE.match(m.name):
        raise MorphologyError(f"name: {m.name!r} must start with a letter and use letters, digits, _ . -")
    if m.servo not in SERVOS:
        raise MorphologyError(f"servo: unknown servo model {m.servo!r}; known models: {', '.join(SERVOS)}")
    if not m.legs:
        raise MorphologyError("legs: a body needs at least one leg")
    seen_legs: set[str] = set()
    for leg in m.legs:
        if not _NAME_RE.match(leg.name) or "_" in leg.name:
            raise MorphologyError(f"leg name {leg.name!r}: use letters, digits, . or - (no _), "
                                  "starting with a letter")
        if leg.name in seen_legs:
            raise MorphologyError(f"leg name {leg.name!r} is used twice; leg names must be unique")
        seen_legs.add(leg.name)
        seen_segs: set[str] = set()
        for seg in leg.segments:
            if not _NAME_RE.match(seg.name):
                raise MorphologyError(f"leg {leg.name!r}: segment name {seg.name!r} must start with a "
                                      "letter and use letters, digits, _ . -")
            if seg.name in seen_segs:
                raise MorphologyError(f"leg {leg.name!r}: segment name {seg.name!r} is used twice")
            seen_segs.add(seg.name)
    if m.stand_height_m <= m.torso.size_m[2] / 2:
        raise MorphologyError("legs: too short to hold the torso off the floor when straight "
                              f"(stand height {m.stand_height_m:.3f} m ≤ half the torso height)")


def _str(d: Mapping[str, Any], key: str, where: str, *, default: str | None = None) -> str:
    if key not in d:
        if default is None:
            raise MorphologyError(f"{where}: {key}: missing")
        return default
    v = d[key]
    if not isinstance(v, str):
        raise MorphologyError(f"{where}: {key}: expected a string, got {v!r}")
    return v


def _table(d: Mapping[str, Any], key: str, where: str) -> Mapping[str, Any]:
    v = d.get(key)
    if not isinstance(v, Mapping):
        raise MorphologyError(f"{where}: [{key}]: missing or not a table")
    return v


def _num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _positive(d: Mapping[str, Any], key: str, where: str, *, default: float | None = None) -> float:
    if key not in d:
        if default is None:
            raise MorphologyError(f"{where}: {key}: missing")
        return default
    v = d[key]
    if not _num(v) or v <= 0:
        raise MorphologyError(f"{where}: {key}: {v!r} is not a positive number")
    return float(v)


def _vec3(d: Mapping[str, Any], key: str, where: str, *, positive: bool = False) -> tuple[float, float, float]:
    if key not in d:
        raise MorphologyError(f"{where}: {key}: missing (expected [x, y, z] in metres)")
    v = d[key]
    if not isinstance(v, (list, tuple)) or len(v) != 3 or not all(_num(x) for x in v):
        raise MorphologyError(f"{where}: {key}: {v!r} is not [x, y, z], three numbers in metres")
    if positive and not all(x > 0 for x in v):
        raise MorphologyError(f"{where}: {key}: {v!r} must be three positive sizes in metres")
    return (float(v[0]), float(v[1]), float(v[2]))


# --- built-in models and loading -------------------------------------------------------

def _models_dir():
    return resources.files("gaitbot.twin") / "models"


def list_models() -> tuple[str, ...]:
    """Names of the built-in models, sorted (``thesis-1``, ``thesis-2``, ``thesis-3``)."""
    return tuple(sorted(p.name[:-5] for p in _models_dir().iterdir() if p.name.endswith(".toml")))


def load_model(name_or_path: str | os.PathLike) -> Morphology:
    """A built-in model by name, or a body description from a ``.toml`` file.

    Raises ``MorphologyError`` for an unknown name (listing the built-ins), a missing file or
    a malformed description (naming the field).
    """
    text = os.fspath(name_or_path)
    builtins = list_models()
    if text in builtins:
        res = _models_dir() / f"{text}.toml"
        with resources.as_file(res) as path:
            data = load_toml(path, "model file")
        return Morphology.from_dict(data, source=f"built-in model {text}")
    path = Path(text)
    if path.suffix == ".toml" or path.exists():
        data = load_toml(path, "model file")
        if data.get("format") == BODY_FORMAT:  # what gaitbot import-robot writes
            return ImportedBody.from_dict(data, source=str(path), base_dir=path.parent)  # type: ignore[return-value]
        return Morphology.from_dict(data, source=str(path))
    raise MorphologyError(f"unknown model {text!r}; built-in models: {', '.join(builtins)} "
                          "(or give the path to a .toml body description)")


def model_name(model: str) -> str:
    """A model's name: a built-in name as given, a .toml body file's own name (read from it)."""
    return load_model(model).name if str(model).endswith(".toml") else str(model)


def as_morphology(model: "Morphology | ImportedBody | str | os.PathLike") -> Morphology:
    """Accept a ``Morphology`` or ``ImportedBody``, a built-in name or a ``.toml`` path."""
    return model if isinstance(model, (Morphology, ImportedBody)) else load_model(model)  # type: ignore[return-value]


def is_imported(model: Any) -> bool:
    """True for a body imported from MJCF/URDF (``gaitbot.twin.body``), False for box segments."""
    return isinstance(model, ImportedBody)


__all__: Sequence[str] = ("Morphology", "Torso", "Leg", "Segment", "ServoResponse", "MorphologyError",
                          "load_model", "list_models", "as_morphology", "is_imported", "ImportedBody")
