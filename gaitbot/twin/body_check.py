"""``check-model``'s geometric checks for an imported body (``gaitbot.twin.body``).

A box body is checked leg by leg (``gaitbot.twin.check``); an imported body has links, not
legs, so:

* ``legs-meet`` (warning): two links that are not parent and child hit each other (the
  torso included) in a pose of the gait grid. Poses tried, torso held in the air: each joint
  alone at each of its grid's levels (the others at 180°, the reference pose), then every
  joint at its grid's low end, and every joint at its high end. The twin simulates these
  collisions (self-collision is on for imported bodies), so a gait learns to avoid or use
  them; a real robot may jam or break there.
* ``short-leg`` (warning): an end link (one with no child links, a foot) stays more than
  ``REACH_TOL_M`` above the floor when the body stands in its reference pose.
* ``torso-down`` (error): the torso is the body's lowest part in the reference pose.

Strength (``weak-servo``, ``tips-over``, ``servo-margin``) is ``gaitbot.twin.check``'s, on
the reference pose.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from gaitbot.gait import STRAIGHT_DOWN_DEG
from gaitbot.twin.body import ImportedBody
from gaitbot.twin.build import build_model
from gaitbot.twin.findings import REACH_TOL_M, Finding, standing_at_home
from gaitbot.twin.importer import OVERLAP_TOL_M, collision_geoms


def grid_poses(body: ImportedBody) -> list[tuple[str, np.ndarray]]:
    """The poses ``self_collisions`` tries: (label, gait angles (n_joints,) in degrees)."""
    levels = body.levels_deg()
    out = []
    for j, joint in enumerate(body.joints):
        for a in levels[j]:
            pose = np.full(body.n_joints, STRAIGHT_DOWN_DEG)
            pose[j] = a
            out.append((f"{joint.name} at {a:.0f}°", pose))
    out.append(("every joint at its low end", np.array([g[0] for g in levels])))
    out.append(("every joint at its high end", np.array([g[-1] for g in levels])))
    return out


def self_collisions(body: ImportedBody) -> list[Finding]:
    """``legs-meet`` findings, one per pair of links that hit each other in a grid pose."""
    m = build_model(body, fixed_base=True)
    d = mujoco.MjData(m)
    qadr = m.jnt_qposadr[[m.joint(j).id for j in body.joint_names]]
    worst: dict[tuple[str, str], tuple[float, str]] = {}
    for label, pose in grid_poses(body):
        d.qpos[:] = m.qpos0
        d.qpos[qadr] = np.deg2rad(pose - STRAIGHT_DOWN_DEG)
        mujoco.mj_forward(m, d)
        for c in d.contact[: d.ncon]:
            b1, b2 = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
            # held in the air the torso is welded to the world, which turns MuJoCo's parent filter off
            # for its children: skip parent–child contacts, as the free-standing twin does
            if c.dist >= -OVERLAP_TOL_M or m.body_parentid[b1] == b2 or m.body_parentid[b2] == b1:
                continue
            pair = tuple(sorted((m.body(m.geom_bodyid[c.geom1]).name, m.body(m.geom_bodyid[c.geom2]).name)))
            if pair not in worst or c.dist < worst[pair][0]:
                worst[pair] = (float(c.dist), label)  # type: ignore[index]
    return [Finding("warning", "legs-meet",
                    f"links {a!r} and {b!r} reach {-dist * 100:.1f} cm into each other with {label}; the twin "
                    "simulates the collision, a real robot may jam (narrow the joints' grid_deg in the body file)")
            for (a, b), (dist, label) in sorted(worst.items())]


def body_reach(body: ImportedBody) -> tuple[dict[str, float], list[Finding]]:
    """Each end link's gap to the floor standing in the reference pose (m), and findings."""
    m, d, floor = standing_at_home(body)
    gap_by_body: dict[int, float] = {}
    for g in collision_geoms(m):
        b = int(m.geom_bodyid[g])
        gap = float(mujoco.mj_geomDistance(m, d, floor, g, 1.0, None))
        gap_by_body[b] = min(gap, gap_by_body.get(b, math.inf))
    parents = {int(p) for p in m.body_parentid[1:]}
    ends = [b for b in gap_by_body if b not in parents]
    clearance = {m.body(b).name: round(max(0.0, gap_by_body[b]), 6) for b in ends}
    findings = []
    if 1 in gap_by_body and gap_by_body[1] <= min(gap_by_body.values()) + 1e-9:
        findings.append(Finding("error", "torso-down", f"the torso {body.torso!r} is the lowest part in the "
                                "reference pose: no leg holds it up; give the body a reference pose (qpos 0) "
                                "with the legs down"))
    for name, gap in clearance.items():
        if gap > REACH_TOL_M:
            findings.append(Finding("warning", "short-leg", f"end link {name!r} stays {gap * 100:.1f} cm above the "
                                    "floor in the reference pose: it bears no weight standing"))
    return clearance, findings
