"""What is wrong with a body description, computed from the twin (``gaitbot check-model``).

    from gaitbot.twin.check import check_model
    report = check_model("my-bot.toml")
    report.ok, report.findings, report.load

Checks (each a ``Finding`` with a level, a code and a one-line message saying the fix):

* ``overlap`` (error): segments of two different legs intersect when the body stands
  straight (every joint 180°). Measured with ``mj_geomDistance`` on the compiled model.
* ``legs-meet`` (warning): two legs can reach into each other within the servo range
  (each joint tried at 110°, 180°, 250°). The twin lets a creature's parts pass through each
  other (our reading of the thesis), a real robot would jam: keep such gaits off hardware or
  move the attach points apart.
* ``leg-in-torso`` (warning): a leg's attach point lies inside the torso box.
* ``short-leg`` (error): with the torso level on its longest legs, a leg's lowest point stays
  more than ``REACH_TOL_M`` above the floor. Straight down is a leg's longest reach (the
  range is ±70° about it), so that leg can never bear weight.
* ``tips-over`` (error): in a stance the torso falls to the floor with no servo saturated:
  the feet do not surround the centre of mass.
* ``weak-servo`` (error): the body cannot hold itself up standing. The twin stands the
  creature on the floor in two stances, straight (every joint 180°) and bent (each leg's
  first joint ``bend_deg`` forward, every joint below folding back by twice that, so the
  segments zigzag ±``bend_deg`` about vertical), for ``settle_s`` seconds; a servo pushing
  ≥ 95 % of its stall torque while missing its target by ≥ its saturation angle cannot
  hold the load, and a torso resting on the floor was not held up at all.
  ``load``: each joint's highest |torque| over both stances as a fraction of stall torque.
  A bent stance above ``LOAD_WARN`` (50 %) is a ``servo-margin`` warning: gaits swing the
  body and push harder than standing does.
"""

from __future__ import annotations

import itertools
import os
from dataclasses import dataclass, field
from typing import Any, Mapping

import mujoco
import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.gait import ANGLE_MAX_DEG, ANGLE_MIN_DEG, STRAIGHT_DOWN_DEG
from gaitbot.servo.servo_file import get_servo
from gaitbot.twin.body_check import body_reach, self_collisions
from gaitbot.twin.build import angle_to_qpos_rad, build_model
from gaitbot.twin.evaluate import compiled_model
from gaitbot.twin.findings import REACH_TOL_M, Finding, standing_at_home
from gaitbot.twin.importer import OVERLAP_TOL_M
from gaitbot.twin.morphology import Morphology, as_morphology, is_imported
from gaitbot.twin.rollout import replay

SATURATED = 0.95        # fraction of stall torque that counts as saturated
LOAD_WARN = 0.5         # bent-stance load that earns a warning


@dataclass(frozen=True)
class CheckReport:
    """The outcome of ``check_model``.

    ``load``: joint name → highest |servo torque| / stall torque seen in the stances (0..1).
    ``clearance_m``: leg name → gap between its lowest point and the floor, torso level on
    the longest legs (0 for a leg that reaches). ``stances``: per stance, the torso-centre
    height after settling (m) and whether the torso touched the floor.
    """

    model: str
    servo: str
    findings: tuple[Finding, ...]
    load: Mapping[str, float]
    clearance_m: Mapping[str, float]
    stances: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    @property
    def errors(self) -> tuple[Finding, ...]:
        return tuple(f for f in self.findings if f.level == "error")

    @property
    def ok(self) -> bool:
        """True when nothing is an error (warnings allowed)."""
        return not self.errors

    def codes(self) -> set[str]:
        return {f.code for f in self.findings}

    def to_dict(self) -> dict[str, Any]:
        return {"model": self.model, "servo": self.servo, "ok": self.ok,
                "findings": [f.to_dict() for f in self.findings],
                "load": {k: round(float(v), 4) for k, v in self.load.items()},
                "clearance_m": {k: round(float(v), 5) for k, v in self.clearance_m.items()},
                "stances": {k: dict(v) for k, v in self.stances.items()}}


def _leg_geoms(mj_model, morph: Morphology) -> dict[str, list[int]]:
    return {leg.name: [mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_GEOM, f"{leg.name}_{s.name}")
                       for s in leg.segments] for leg in morph.legs}


def _min_distance(mj_model, data, geoms_a: list[int], geoms_b: list[int]) -> float:
    return min(mujoco.mj_geomDistance(mj_model, data, a, b, 1.0, None) for a in geoms_a for b in geoms_b)


def _leg_qpos_slices(morph: Morphology, offset: int) -> dict[str, slice]:
    out, k = {}, offset
    for leg in morph.legs:
        out[leg.name] = slice(k, k + len(leg.segments))
        k += len(leg.segments)
    return out


def _overlaps(morph: Morphology) -> list[Finding]:

    m = build_model(morph, fixed_base=True)  # torso welded in the air: legs swing freely
    d = mujoco.MjData(m)
    geoms = _leg_geoms(m, morph)
    slices = _leg_qpos_slices(morph, 0)
    findings: list[Finding] = []
    mujoco.mj_forward(m, d)
    swing = angle_to_qpos_rad([ANGLE_MIN_DEG, STRAIGHT_DOWN_DEG, ANGLE_MAX_DEG])
    for a, b in itertools.combinations(morph.legs, 2):
        d.qpos[:] = 0.0
        mujoco.mj_kinematics(m, d)
        dist = _min_distance(m, d, geoms[a.name], geoms[b.name])
        if dist < -OVERLAP_TOL_M:
            findings.append(Finding("error", "overlap",
                                    f"legs {a.name!r} and {b.name!r} overlap by {-dist * 100:.1f} cm standing "
                                    "straight; move their attach_m apart or make the segments thinner"))
            continue
        worst, where = 0.0, None
        for qa in itertools.product(swing, repeat=len(a.segments)):
            for qb in itertools.product(swing, repeat=len(b.segments)):
                d.qpos[:] = 0.0
                d.qpos[slices[a.name]] = qa
                d.qpos[slices[b.name]] = qb
                mujoco.mj_kinematics(m, d)
                dist = _min_distance(m, d, geoms[a.name], geoms[b.name])
                if dist < worst:
                    worst, where = dist, (qa, qb)
        if where is not None and worst < -OVERLAP_TOL_M:
            to_deg = lambda q: "/".join(f"{np.rad2deg(x) + STRAIGHT_DOWN_DEG:.0f}°" for x in q)  # noqa: E731
            findings.append(Finding("warning", "legs-meet",
                                    f"legs {a.name!r} ({to_deg(where[0])}) and {b.name!r} ({to_deg(where[1])}) "
                                    f"reach {-worst * 100:.1f} cm into each other within the servo range; the "
                                    "twin lets them pass, a real robot would jam (move the attach points apart "
                                    "or shorten the legs)"))
    half = np.asarray(morph.torso.size_m) / 2
    for leg in morph.legs:
        if np.all(np.abs(leg.attach_m) < half - 1e-9):
            findings.append(Finding("warning", "leg-in-torso",
                                    f"leg {leg.name!r} is attached at {list(leg.attach_m)} m, inside the torso box "
                                    f"(half sizes {half.tolist()} m); put attach_m on or outside the torso's surface"))
    return findings


def _reach(morph: Morphology) -> tuple[dict[str, float], list[Finding]]:
    m, d, floor = standing_at_home(morph)
    clearance, findings = {}, []
    for leg, geoms in _leg_geoms(m, morph).items():
        gap = min(mujoco.mj_geomDistance(m, d, floor, g, 1.0, None) for g in geoms)
        clearance[leg] = round(max(0.0, float(gap)), 6)
        if gap > REACH_TOL_M:
            findings.append(Finding("error", "short-leg",
                                    f"leg {leg!r} stays {gap * 100:.1f} cm above the floor when the body stands "
                                    "level on its longest legs, so it can never bear weight; lengthen its "
                                    "segments or lower its attach_m z"))
    return clearance, findings


def stance_deg(morph: Morphology, bend_deg: float) -> np.ndarray:
    """The bent stance, (n_joints,) degrees: first joint ``bend_deg`` forward, then ±2·bend zigzag."""
    out = []
    for leg in morph.legs:
        for k in range(len(leg.segments)):
            if k == 0:
                out.append(STRAIGHT_DOWN_DEG - bend_deg)
            else:
                out.append(STRAIGHT_DOWN_DEG + (2 * bend_deg if k % 2 else -2 * bend_deg))
    return np.clip(np.array(out), ANGLE_MIN_DEG, ANGLE_MAX_DEG)


def _stand(morph: Morphology, angles_deg: np.ndarray, settle_s: float) -> dict[str, Any]:
    """Stand the creature with servos at ``angles_deg`` for ``settle_s``; loads over the last quarter."""

    m = compiled_model(morph)
    target = angle_to_qpos_rad(angles_deg)
    limit = m.actuator_forcerange[:, 1].copy()
    n = int(round(settle_s / m.opt.timestep))
    load = np.zeros(m.nu)
    err = np.zeros(m.nu)
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    qadr = m.jnt_qposadr[m.actuator_trnid[:, 0]]  # the servos' joints (an imported body may have passive ones)
    torso_geoms = [int(g) for g in m.pair_geom2 if m.geom_bodyid[g] == 1]  # the torso's geoms on the floor
    # one pose held for the whole run, sampled after every step (the twin's one schedule)
    for steps, d in replay(m, target[None], duration_s=settle_s, pose_s=settle_s, sample_steps=1):
        if steps > 3 * n // 4:
            load = np.maximum(load, np.abs(d.actuator_force) / limit)
            err = np.maximum(err, np.abs(d.qpos[qadr] - target))
    mujoco.mj_forward(m, d)
    torso_down = min(mujoco.mj_geomDistance(m, d, floor, g, 1.0, None) for g in torso_geoms) <= 0.0
    return {"load": load, "error_deg": np.rad2deg(err), "height_m": float(d.qpos[2]),
            "torso_on_floor": bool(torso_down)}


def _strength(morph: Morphology, *, bend_deg: float, settle_s: float) -> tuple[dict[str, float], dict, list[Finding]]:
    servo = get_servo(morph.servo)
    sat = morph.servo_response.saturation_deg
    names = morph.joint_names
    stances = {"straight": np.full(morph.n_joints, STRAIGHT_DOWN_DEG)}
    if not is_imported(morph):  # an imported body's joints bend every which way: its reference pose only
        stances[f"bent {bend_deg:g}°"] = stance_deg(morph, bend_deg)
    load = np.zeros(morph.n_joints)
    summary, findings = {}, []
    for label, angles in stances.items():
        r = _stand(morph, angles, settle_s)
        load = np.maximum(load, r["load"])
        summary[label] = {"height_m": round(r["height_m"], 4), "torso_on_floor": r["torso_on_floor"],
                          "max_load": round(float(r["load"].max()), 4)}
        weak = (r["load"] >= SATURATED) & (r["error_deg"] >= sat)
        if r["torso_on_floor"] and not weak.any():
            findings.append(Finding("error", "tips-over",
                                    f"the body falls onto its torso in the {label} stance with no servo "
                                    "saturated: its centre of mass is not over its feet; spread the legs "
                                    "around the torso's centre"))
        elif weak.any():
            j = int(np.argmax(r["load"]))
            findings.append(Finding("error", "weak-servo",
                                    f"{servo.name} ({servo.stall_torque_nm:g} N·m stall) is too weak to hold "
                                    f"{morph.mass_kg:.2f} kg up in the {label} stance: {names[j]} pushes "
                                    f"{r['load'][j] * 100:.0f}% of stall torque and sags {r['error_deg'][j]:.0f}°"
                                    f"{', the torso rests on the floor' if r['torso_on_floor'] else ''}; use a "
                                    "stronger servo, a lighter body or shorter legs"))
        elif label != "straight" and r["load"].max() > LOAD_WARN:
            j = int(np.argmax(r["load"]))
            findings.append(Finding("warning", "servo-margin",
                                    f"{names[j]} needs {r['load'][j] * 100:.0f}% of the {servo.name}'s stall "
                                    f"torque just to stand in the {label} stance; walking needs more (aim "
                                    f"below {LOAD_WARN * 100:.0f}%)"))
    return dict(zip(names, load.tolist())), summary, findings


def check_model(model: Morphology | str | os.PathLike, *, bend_deg: float = 30.0,
                settle_s: float = 2.0) -> CheckReport:
    """Check a body: overlapping legs, legs that cannot reach the floor, servos too weak to stand.

    ``model``: a ``Morphology``, a built-in name or a ``.toml`` path (a malformed file raises
    ``MorphologyError`` naming the field). ``bend_deg``: the bent stance's fold (0–70°).
    ``settle_s``: simulated seconds each stance is held.
    """

    morph = as_morphology(model)
    if not (0.0 <= bend_deg <= 70.0):
        raise GaitbotError(f"bend_deg: {bend_deg!r}, expected 0 to 70 degrees")
    if not settle_s > 0:
        raise GaitbotError(f"settle_s: {settle_s!r}, expected a positive number of seconds")
    if is_imported(morph):
        findings = self_collisions(morph)
        clearance, reach = body_reach(morph)
    else:
        findings = _overlaps(morph)
        clearance, reach = _reach(morph)
    findings += reach
    load, stances, strength = _strength(morph, bend_deg=bend_deg, settle_s=settle_s)
    findings += strength
    order = {"error": 0, "warning": 1}
    findings.sort(key=lambda f: order.get(f.level, 2))
    return CheckReport(model=morph.name, servo=morph.servo, findings=tuple(findings), load=load,
                       clearance_m=clearance, stances=stances)
