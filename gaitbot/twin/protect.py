"""A gait's first trip of the robot's protections in the twin: what ``simulate``, ``transfer``,
``check-model``, ``report``, ``deploy`` and ``upload`` say before anything moves.

    from gaitbot.twin.protect import first_trip
    trip = first_trip("thesis-2", gait, duration_s=26.7)     # None, or a protections.Trip
    trip.words()    # "would trip fl_knee's stall guard at 6.3 s" / "ends on its back"

One nominal world (the twin itself, no randomization), the robot's ``[stall]`` limits
(``protect``; default ``trials.DEFAULT_PROTECT``), the rollout's ``ProtectionMeasure`` every
sample (``trials.SAMPLE_STEPS``), as the ``robot`` fitness measures it. A trip of stall or
overload is named first; otherwise a run that ends not upright is a flip.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from gaitbot.protections import StallLimits, Trip
from gaitbot.twin.morphology import as_morphology
from gaitbot.twin.rollout import trip_kind
from gaitbot.twin.trials import evaluate_trials


def first_trip(model: Any, gait: Any, *, duration_s: float = 20.0, pose_s: float | None = None,
               servo_params: Mapping[str, Mapping[str, Any]] | None = None,
               protect: StallLimits | None = None, nthread: int | None = 1) -> Trip | None:
    """The first protection ``gait`` (a ``Gait`` or angles (n_poses, n_joints) degrees) trips when
    played for ``duration_s`` seconds (``pose_s`` per pose: default the gait's) on ``model``'s twin
    with ``servo_params``; None when it plays to the end upright."""
    morph = as_morphology(model)
    res = evaluate_trials(morph, [gait], duration_s=duration_s, pose_s=pose_s, fitness="robot",
                          servo_params=servo_params, protect=protect, nthread=nthread)
    t = {k: float(np.asarray(v).ravel()[0]) for k, v in res.per_trial_terms.items()}
    kind = trip_kind(t["trip"])
    if kind is not None:
        return Trip(kind, morph.joint_names[int(t["trip_joint"])], t["trip_s"])
    if not t["upright"]:
        return Trip("flip", None, duration_s, up_z=-1.0 if t["flipped"] else 0.0)
    return None
