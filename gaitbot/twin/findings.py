"""What check-model's two checkers share: a finding, the reach tolerance both measure against
(the overlap one is the importer's, ``twin.importer.OVERLAP_TOL_M``), and the twin posed at its
home key.

``twin/check.py`` checks a box body and ``twin/body_check.py`` an imported one; check.py calls
body_check for an imported body, so what both use lives here, below both.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco

from gaitbot.twin.build import HOME_KEY
from gaitbot.twin.evaluate import compiled_model

REACH_TOL_M = 0.005     # foot clearance that counts as not reaching


@dataclass(frozen=True)
class Finding:
    """One problem: ``level`` "error" or "warning", a short ``code``, a one-line ``message``."""

    level: str
    code: str
    message: str

    def to_dict(self) -> dict[str, str]:
        return {"level": self.level, "code": self.code, "message": self.message}


def standing_at_home(morph) -> tuple[Any, Any, int]:
    """The compiled twin posed at key ``home`` (kinematics only): (model, data, floor geom id)."""

    m = compiled_model(morph)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, HOME_KEY))
    mujoco.mj_kinematics(m, d)
    return m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
