"""MJCF text of a spec at full precision: the exported twin *is* the twin.

``MjSpec.to_xml`` writes every real number with 6 significant digits (``timestep="0.00222222"``),
so a model reloaded from its own XML differs from the one the GA scored, and a chaotic walk
drifts away from the recorded distance (one committed gait: 1.56 m instead of 3.60 m). MuJoCo
(4.0.1) has no precision option, so ``exact_xml`` takes its XML and rewrites each numeric
attribute that does not read back to its exact double with the shortest text that does
(Python's ``repr``),
looking the value up in the spec element the XML element came from (by tag and name, or the
default class / ``<option>`` it sits in). Then it compiles the rewritten text and refuses to
return it unless every real array of the compiled model is bit-identical to the spec's own
compile (``ExportError`` naming the first field that differs), so a MuJoCo version whose
writer this module does not understand fails loudly instead of exporting a different robot.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Any

import mujoco
import numpy as np

from gaitbot.errors import GaitbotError


class ExportError(GaitbotError):
    """The exact MJCF could not be made (the model read back is not the model)."""


# XML attribute -> spec attribute, where the names differ (per XML tag; "*" for every tag)
_RENAMED = {
    "inertial": {"pos": "ipos", "quat": "iquat", "diaginertia": "inertia"},
    "*": {"solreffriction": "solref_friction", "solimpfriction": "solimp_friction",
          "solreflimit": "solref_limit", "solimplimit": "solimp_limit"},
}
# attributes that are never numbers (or are numbers the spec keeps as ints/enums)
_NOT_REAL = {"name", "class", "type", "joint", "body", "geom", "geom1", "geom2", "site", "childclass",
             "limited", "ctrllimited", "forcelimited", "actlimited", "actuatorfrclimited", "input",
             "biastype", "gaintype", "dyntype", "integrator", "angle", "contype", "conaffinity",
             "condim", "group", "priority", "nkey", "mode", "target", "material", "mesh", "texture",
             "hfield", "jointinparent", "model", "coordinate", "autolimits", "inertiafromgeom",
             "inertiagrouprange", "eulerseq", "meshdir", "texturedir", "assetdir", "cone", "jacobian",
             "solver", "iterations", "ls_iterations", "noslip_iterations", "ccd_iterations",
             "sdf_iterations", "sdf_initpoints", "actearly", "user", "file", "content_type"}
_ACTUATOR_TAGS = {"general", "motor", "position", "velocity", "intvelocity", "damper", "cylinder",
                  "muscle", "adhesion"}


def _text(values: Any, old: str) -> str | None:
    """``old`` (the XML's text of ``values``) with every number that does not read back to its
    exact value rewritten in full (``repr``); None if ``values`` are not reals."""
    tokens = old.split()
    arr = np.atleast_1d(np.asarray(values))
    if arr.dtype.kind not in "fi" or arr.size < len(tokens):
        return None
    out = []
    for token, value in zip(tokens, arr.ravel()):
        try:
            same = arr.dtype.type(float(token)) == value
        except ValueError:
            return None
        out.append(token if same else repr(float(value)))
    return " ".join(out)


def _element(spec: mujoco.MjSpec, tag: str, name: str | None, default_class: str | None,
             parent_body: Any) -> Any:
    """The spec element an XML element was written from, or None."""
    if default_class is not None:
        d = spec.find_default(default_class)
        if d is None:
            return None
        return {"joint": d.joint, "geom": d.geom, "site": d.site, "camera": d.camera, "light": d.light,
                **{t: d.actuator for t in _ACTUATOR_TAGS}}.get(tag)
    if tag == "option":
        return spec.option
    if tag == "inertial":
        return parent_body
    if not name:
        return None
    if tag in _ACTUATOR_TAGS:
        return spec.actuator(name)
    if tag == "pair":
        return next((p for p in spec.pairs if p.name == name), None)
    find = {"body": spec.body, "joint": spec.joint, "geom": spec.geom, "site": spec.site,
            "key": spec.key, "camera": spec.camera, "light": spec.light}.get(tag)
    return find(name) if find is not None else None


# Attributes an element may inherit from its default class. MuJoCo's writer leaves one out
# when it prints like the class's (6 digits), even if the values differ in the last bits;
# those are written explicitly. Minimum count of numbers per attribute (else: up to the last
# non-zero one).
_INHERITED = {
    "joint": {"damping": 1, "armature": 1, "frictionloss": 1, "stiffness": 1, "range": 2, "springref": 1,
              "solreffriction": 2, "solimpfriction": 5, "solreflimit": 2, "solimplimit": 5, "margin": 1},
    **{t: {"gainprm": 1, "biasprm": 1, "forcerange": 2, "ctrlrange": 2, "gear": 1} for t in _ACTUATOR_TAGS},
}


def _write_inherited(spec: mujoco.MjSpec, node: ET.Element, target: Any, childclass: str | None) -> None:
    """Set the attributes ``node`` leaves to its class but whose exact values differ from it."""
    names = _INHERITED.get(node.tag)
    cls = spec.find_default(node.get("class") or childclass or "main") if names else None
    if cls is None:
        return
    default = cls.joint if node.tag == "joint" else cls.actuator
    for attr, least in names.items():
        field = _RENAMED["*"].get(attr, attr)
        if attr in node.attrib or not hasattr(target, field):
            continue
        value = np.atleast_1d(np.asarray(getattr(target, field), dtype=float))
        if np.array_equal(value, np.atleast_1d(np.asarray(getattr(default, field), dtype=float))):
            continue
        nonzero = np.flatnonzero(value)
        count = max(least, int(nonzero[-1]) + 1 if nonzero.size else 0)
        node.set(attr, " ".join(repr(float(v)) for v in value[:count]))


def _rewrite(spec: mujoco.MjSpec, node: ET.Element, default_class: str | None, body: Any,
             childclass: str | None = None) -> None:
    if node.tag == "default":
        default_class = node.get("class", default_class)
    elif node.tag == "body":
        body = spec.body(node.get("name")) if node.get("name") else None
        childclass = node.get("childclass", childclass)
    target = None if node.tag in ("default", "mujoco") else _element(
        spec, node.tag, node.get("name"), default_class if node.tag != "body" else None, body)
    if target is not None and default_class is None:
        _write_inherited(spec, node, target, childclass)
    if target is not None:
        renamed = {**_RENAMED["*"], **_RENAMED.get(node.tag, {})}
        for attr, old in list(node.attrib.items()):
            if attr in _NOT_REAL:
                continue
            field = renamed.get(attr, attr)
            if not hasattr(target, field):
                continue
            new = _text(getattr(target, field), old)
            if new is not None:
                node.set(attr, new)
    for child in node:
        _rewrite(spec, child, default_class, body, childclass)


def _compare(reference: mujoco.MjModel, copy: mujoco.MjModel) -> str | None:
    """The first real array of the two compiled models that is not bit-identical, or None."""
    for field in dir(reference):
        if field.startswith("_"):
            continue
        try:
            a, b = getattr(reference, field), getattr(copy, field)
        except Exception:  # noqa: BLE001 - some attributes are views that need a context
            continue
        if isinstance(a, np.ndarray) and a.dtype.kind == "f":
            if a.shape != b.shape or not np.array_equal(a, b, equal_nan=True):
                return field
    for group in ("opt", "stat"):
        ra, rb = getattr(reference, group), getattr(copy, group)
        for field in dir(ra):
            if field.startswith("_"):
                continue
            a, b = getattr(ra, field), getattr(rb, field)
            if isinstance(a, (float, np.ndarray)) and not np.array_equal(np.asarray(a), np.asarray(b)):
                return f"{group}.{field}"
    return None


def exact_xml(spec: mujoco.MjSpec) -> str:
    """``spec`` as MJCF text whose every real number reads back to the spec's exact double.

    Compiles ``spec``. Raises ``ExportError`` if the text, compiled, differs in any real array
    of ``MjModel`` (or ``opt`` / ``stat``) from ``spec.compile()``.
    """
    reference = spec.compile()
    root = ET.fromstring(spec.to_xml())
    _rewrite(spec, root, None, None)
    ET.indent(root, space="  ")
    text = ET.tostring(root, encoding="unicode") + "\n"
    differs = _compare(reference, mujoco.MjModel.from_xml_string(text))
    if differs is not None:
        raise ExportError(f"the exported MJCF does not read back to the same model (field {differs} "
                          f"differs) under mujoco {mujoco.__version__}; report it, and use "
                          "gaitbot.twin.build_model for exact work meanwhile")
    return text
