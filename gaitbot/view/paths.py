"""Every entity path a gaitbot recording uses, and the timeline: one place, read by the loggers,
the blueprint and the tests.

Timeline ``time``: seconds (a duration). On deploy it is the telemetry's ``t_s`` (0 at the
first pose switch), on simulate the twin's simulated time; evolve and adapt play their
replays one after another on it.
"""

from __future__ import annotations

import re
from typing import Iterable

TIMELINE = "time"
#: The twin's 3D world: one entity per body (``twin/bodies/<body>``), its shapes below it.
TWIN = "twin"
#: The torso's path on the floor.
TRACE = "twin/trace"
#: Joint angles, degrees: ``joints/<leg>/<joint>/<series>``; one plot per leg.
JOINTS = "joints"
#: Present load, % of the servo's maximum: ``load/<leg>/<joint>``.
LOAD = "load"
#: Temperature, °C, and input voltage, V: ``temperature/<joint>``, ``voltage/<joint>``.
TEMPERATURE = "temperature"
VOLTAGE = "voltage"
#: Pose switches (text events) and faults, stops and notes (text with a level).
POSES = "events/poses"
LOG = "events/log"
#: Scalars of a run (evolve: best fitness by generation).
SCORE = "score"
#: fit-twin: the best error per CMA-ES generation (on the ``generation`` timeline) and the
#: fitted factors as a text document.
FIT_ERROR = "fit/error"
FIT_FACTORS = "fit/factors"
GENERATION = "generation"

#: The joint series: what was commanded, what the servo (or the twin) reports, and on deploy
#: the twin's replay of the same commands (the ghost).
COMMANDED, PRESENT, GHOST = "commanded", "present", "twin"
#: fit-twin: the twin's replay of a log's commands in the robot file's world and in the fitted one.
UNFITTED, FITTED = "twin_unfitted", "twin_fitted"


def clean(name: str) -> str:
    """A body or joint name as one entity-path part (letters, digits, ``_`` and ``-``)."""
    return re.sub(r"[^A-Za-z0-9_\-]", "_", name) or "_"


def leg_of(joint: str) -> str:
    """The leg a joint belongs to: ``fl_knee`` → ``fl`` (names are ``<leg>_<segment>``); else ``joints``."""
    return clean(joint.rsplit("_", 1)[0]) if "_" in joint else "joints"


def legs(joints: Iterable[str]) -> list[str]:
    """The legs of these joints, in the joints' order."""
    return list(dict.fromkeys(leg_of(j) for j in joints))


def joint_path(joint: str, series: str) -> str:
    return f"{JOINTS}/{leg_of(joint)}/{clean(joint)}/{series}"


def load_path(joint: str) -> str:
    return f"{LOAD}/{leg_of(joint)}/{clean(joint)}"


def body_path(body: str) -> str:
    return f"{TWIN}/bodies/{clean(body)}"
