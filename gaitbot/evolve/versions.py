"""Which versions made a result, which run now, and what a replay can promise.

A run records the versions of everything that shapes its numbers (config.json ``versions``,
and each best.json's ``provenance.versions``) and the twin's fingerprint (config.json
``evaluation.twin_fingerprint``: a hash of the exact fitness bits of fixed probe gaits). The
physics is chaotic in small changes: a MuJoCo release, or a change to the twin, moves an
evolved gait's distance by tens of percent. So a replay compares what was recorded with what
runs: the same versions replay exactly; otherwise ``version_note`` gives the one line that a
replay prints before its (still printed) result. ``requirements.lock`` pins the versions the
committed results were recorded with (docs/DEVELOPING.md, "Upgrading the lock").
"""

from __future__ import annotations

import platform
from typing import Any, Mapping

import numpy as np

# what decides the physics' bits, in the order a note names them
PHYSICS_PACKAGES = ("mujoco", "numpy")


def running_versions() -> dict[str, str]:
    """gaitbot / numpy / Python / MuJoCo versions of this process."""
    from gaitbot import __version__
    out = {"gaitbot": __version__, "numpy": np.__version__, "python": platform.python_version()}
    try:
        import mujoco
        out["mujoco"] = mujoco.__version__
    except ImportError:  # pragma: no cover - mujoco is a dependency
        out["mujoco"] = "absent"
    return out


def recorded_versions(provenance: Mapping[str, Any], config: Mapping[str, Any] | None) -> list[dict[str, str]]:
    """The versions a gait was scored under, as recorded: its provenance's (when the best was
    found) and its run's config.json's (when the run began); either may be missing."""
    out = []
    for source in (provenance.get("versions"), (config or {}).get("versions")):
        if isinstance(source, Mapping) and source:
            out.append({str(k): str(v) for k, v in source.items()})
    return out


def physics_differs(recorded: Mapping[str, str], running: Mapping[str, str]) -> list[str]:
    """``"pkg version"`` of each recorded physics package whose running version differs."""
    return [f"{p} {recorded[p]}" for p in PHYSICS_PACKAGES if p in recorded and recorded[p] != running.get(p)]


def version_note(recorded: Mapping[str, str] | None, running: Mapping[str, str] | None = None, *,
                 twin_changed: bool | None = None) -> str | None:
    """One line saying why a replay will not give the recorded number, or None if it will.

    ``twin_changed``: the run's recorded twin fingerprint differs from this twin's (None: not
    known). A different MuJoCo (or numpy) or a changed twin: the distance will differ. Only
    gaitbot differs and the fingerprint is unknown: it may differ. Nothing recorded: None.
    """
    if not recorded:
        return None
    running = dict(running or running_versions())
    physics = physics_differs(recorded, running)
    if physics:
        now = ", ".join(f"{p.split()[0]} {running.get(p.split()[0], 'absent')}" for p in physics)
        return (f"recorded under {', '.join(physics)}, this is {now}: the distance will differ "
                "(physics is chaotic in small changes)")
    if twin_changed:
        return (f"recorded by another twin (its fingerprint differs; gaitbot {recorded.get('gaitbot', '?')}, "
                f"this is {running.get('gaitbot')}): the distance will differ")
    if twin_changed is None and recorded.get("gaitbot") not in (None, running.get("gaitbot")):
        return (f"recorded under gaitbot {recorded['gaitbot']}, this is {running.get('gaitbot')}: "
                "the distance may differ")
    return None
