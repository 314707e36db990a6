"""The rules that stop a robot: stall, overload, servo-side position limits, flip.

Pure functions of per-step (or per-read) servo load, goal, position and the torso's pose, so
the twin (``twin.rollout.ProtectionMeasure``: every sample of every simulation), deploy
(``deploy.player``: every telemetry read), the twin-driven emulator (``hil.twin_servos``, which
reports the load these rules read) and the firmware's fault watch (``firmware/core/watch.c``,
limits from ``firmware/protocol.toml``) apply the same rule. docs/hardware.md "Protections"
says why each rule is what it is.

* **stall** (a blocked horn): a servo's |load| stays at or above ``load_pct`` for longer than
  ``timeout_s`` while its horn does not follow its goal — over that whole stretch the horn moved
  less than ``error_deg`` although the goal moved ``error_deg`` or more (frozen across pose
  switches), or the goal held still and the error stayed above ``error_deg``. What the error
  is at one instant does not restart the timer: goals that pass near a frozen horn cannot
  hide it (issue 26).
* **overload**: |load| at or above ``load_pct`` for longer than ``overload_s``, moving or not
  (a servo's own firmware shuts down on persistent full output; we stop first).
* **servo-side position limits**: a goal outside a joint's limits (the calibration's soft
  limits, which deploy and upload write into the servos) is refused by the servo itself.
* **flip**: the torso's up axis more than 60° from vertical (``up_z < UPRIGHT_MIN_COS``), "on
  its back" when below the horizon, or its centre below a given height.

Imports nothing of gaitbot (numpy only).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Upright: the torso's up axis within 60° of vertical (z of the up axis ≥ 0.5).
UPRIGHT_MIN_COS = 0.5
#: Trip kinds (``StallWatch.update``'s codes).
NONE, STALL, OVERLOAD = 0, 1, 2
TRIP_NAMES = {STALL: "stall", OVERLOAD: "overload"}
#: How often the rules are applied, seconds: deploy reads every servo at this period (its
#: telemetry rate), and the twin applies them as often, so both see the same strain.
READ_PERIOD_S = 0.02
#: Overload after this many times the stall timeout at or above the stall load (our reading:
#: an X-series servo sets its overload bit after a few seconds at full output; 3 × 1 s. 2 × was
#: measured too tight: a robot-default thesis-2 gait's knee, healthy, read ≥ 90 % for 2.1 s on
#: the emulated robot).
OVERLOAD_FACTOR = 3.0
#: The twin trips its robot-default worlds this much sooner than the robot does (timeouts ×
#: this), so a gait evolved to pass there passes on the robot despite the bus's timing jitter
#: and the small differences between the twin's worlds and the robot (our reading: a quarter).
TWIN_MARGIN = 0.75


@dataclass(frozen=True)
class StallLimits:
    """When a joint counts as stalled (see the module docstring): |load| ≥ ``load_pct`` % for
    longer than ``timeout_s`` while the horn moves less than ``error_deg`` against a goal that
    moves ``error_deg`` or more (or holds still ``error_deg`` away). ``enabled`` False turns
    stall and overload checks off. ``overload_s``: the overload rule's time (default
    ``OVERLOAD_FACTOR`` × ``timeout_s``)."""

    error_deg: float
    load_pct: float
    timeout_s: float
    enabled: bool = True

    @property
    def overload_s(self) -> float:
        return OVERLOAD_FACTOR * self.timeout_s

    def with_margin(self, factor: float = TWIN_MARGIN) -> "StallLimits":
        """The same limits with the timeouts × ``factor`` (the twin's margin, ``TWIN_MARGIN``)."""
        return StallLimits(self.error_deg, self.load_pct, self.timeout_s * factor, self.enabled)


class StallWatch:
    """The stall and overload rules for ``n`` servos (any shape of arrays, (n,)), read by read.

    ``update(t_s, load_pct, goal_deg, present_deg)`` takes one read of every servo (time in
    seconds, |load| or signed load in %, goal and present angle in degrees) and returns (n,)
    codes: ``NONE``, ``STALL`` or ``OVERLOAD`` (the first read past the rule's time; a servo
    stays tripped until ``reset``). ``strain_s(t_s)``: how long each has strained so far.
    """

    def __init__(self, n: int | tuple[int, ...], limits: StallLimits) -> None:
        self.limits = limits
        shape = (n,) if isinstance(n, int) else tuple(n)
        self.active = np.zeros(shape, dtype=bool)      # straining now
        self.since = np.zeros(shape)                   # time the strain began (where active)
        self.goal_lo, self.goal_hi = np.zeros(shape), np.zeros(shape)
        self.pos_lo, self.pos_hi = np.zeros(shape), np.zeros(shape)
        self.err_min = np.zeros(shape)                 # least |error| seen in the strain, degrees
        self.tripped = np.zeros(shape, dtype=np.int8)

    def reset(self) -> None:
        self.active[:] = False
        self.tripped[:] = NONE

    def update(self, t_s: float, load_pct, goal_deg, present_deg) -> np.ndarray:
        st = self.limits
        goal, pos = np.asarray(goal_deg, dtype=float), np.asarray(present_deg, dtype=float)
        err = np.abs(goal - pos)
        strained = np.abs(np.asarray(load_pct, dtype=float)) >= st.load_pct
        new = strained & ~self.active
        self.active = strained
        self.since[new] = t_s
        for lo, hi, v in ((self.goal_lo, self.goal_hi, goal), (self.pos_lo, self.pos_hi, pos)):
            np.minimum(lo, v, out=lo)
            np.maximum(hi, v, out=hi)
            lo[new] = hi[new] = v[new]
        np.minimum(self.err_min, err, out=self.err_min)
        self.err_min[new] = err[new]
        due = strained & (t_s - self.since > st.timeout_s) & (self.tripped == NONE)
        code = np.zeros(strained.shape, dtype=np.int8)
        if not due.any():  # the common case: nothing has strained long enough
            return code
        frozen = (self.pos_hi - self.pos_lo) < st.error_deg
        not_following = frozen & (((self.goal_hi - self.goal_lo) >= st.error_deg) | (self.err_min > st.error_deg))
        code[due & not_following] = STALL
        code[due & ~not_following & (t_s - self.since > st.overload_s)] = OVERLOAD
        self.tripped[code != NONE] = code[code != NONE]
        return code

    def strain_s(self, t_s: float) -> np.ndarray:
        return np.where(self.active, t_s - self.since, 0.0)


def load_pct(force, force_limit) -> np.ndarray:
    """A servo's load as its present-load register reads it, %: output torque over the largest
    it can give (the twin's actuator force over its force range; the emulator reports this)."""
    force, limit = np.asarray(force, dtype=float), np.asarray(force_limit, dtype=float)
    return np.divide(force, limit, out=np.zeros(np.broadcast(force, limit).shape), where=limit > 0) * 100.0


def outside_limits(goal, low, high) -> np.ndarray:
    """Where a goal lies outside a servo's own position limits [low, high] (same units):
    the servo refuses it."""
    goal = np.asarray(goal)
    return (goal < np.asarray(low)) | (goal > np.asarray(high))


def upright(up_z) -> np.ndarray:
    """The torso's up axis within 60° of vertical, from its z component."""
    return np.asarray(up_z) >= UPRIGHT_MIN_COS


def flipped(up_z, height_m=None, min_height_m: float | None = None) -> np.ndarray:
    """The flip rule: not upright, or (given both) the torso centre below ``min_height_m``."""
    out = ~upright(up_z)
    if height_m is not None and min_height_m is not None:
        out = out | (np.asarray(height_m) < min_height_m)
    return out


def pose_words(up_z: float) -> str:
    """How a robot lies that ended flipped: "on its back" (up axis below the horizon) or "on its side"."""
    return "on its back" if up_z < 0.0 else "on its side"


@dataclass(frozen=True)
class Trip:
    """The first protection a run would trip: ``kind`` ("stall", "overload", "limit", "flip"),
    ``joint`` (None for a flip), ``t_s`` seconds from the start of the gait. ``in_stand``: a flip
    in deploy's move to the standing pose after the gait (upright at its last switch)."""

    kind: str
    joint: str | None
    t_s: float
    up_z: float = 1.0
    in_stand: bool = False

    def words(self) -> str:
        """"would trip fl_knee's stall guard at 6.3 s" or "ends on its back"."""
        if self.kind == "flip" and self.in_stand:
            return f"ends {pose_words(self.up_z)} after the move to the standing pose (every joint 180°)"
        if self.kind == "flip":
            return f"ends {pose_words(self.up_z)}"
        if self.kind == "limit":
            return f"would hit {self.joint}'s position limit at {self.t_s:.1f} s"
        return f"would trip {self.joint}'s {self.kind} guard at {self.t_s:.1f} s"

    def to_dict(self) -> dict:
        d = {"kind": self.kind, "joint": self.joint, "t_s": round(float(self.t_s), 4),
             "up_z": round(float(self.up_z), 4)}
        if self.in_stand:
            d["in_stand"] = True
        return d

    @classmethod
    def from_dict(cls, d) -> "Trip":
        return cls(kind=str(d["kind"]), joint=d.get("joint"), t_s=float(d.get("t_s", 0.0)),
                   up_z=float(d.get("up_z", 1.0)), in_stand=bool(d.get("in_stand", False)))
