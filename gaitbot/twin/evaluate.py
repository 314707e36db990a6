"""Batched evaluation: many gaits, each its own simulation, stepped in C on every core.

A gait is open-loop: the control of every step is known in advance (the pose schedule), so
a whole population is one ``mujoco.batch.Batch`` of independent simulations (agents never
interact; the thesis let them overlap in one world, separate states give the same result).
Between step blocks the next pose's targets are written to every simulation's ``ctrl``; the
blocks run in C on ``nthread`` threads with the GIL released. MuJoCo's batch is bit-identical
to a plain loop over one ``MjData`` at any thread count, and simulations never share state,
so a gait's result does not depend on the thread count or on what else is in the batch.

The schedule is ``gaitbot.twin.rollout``'s (the one every simulation of the twin uses): pose
k starts at step ``round(k · pose_s / timestep)``; pose 0 is commanded from t = 0; the
creature starts standing straight (every joint at 180°) with its lowest foot on the floor.
The torso is sampled every ``SAMPLE_S`` (and at every pose switch) for its minimum height.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any, Mapping

import mujoco
import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.gait import ANGLE_MAX_DEG, ANGLE_MIN_DEG, THESIS_POSE_S, Gait
from gaitbot.protections import UPRIGHT_MIN_COS
from gaitbot.twin import fitness as fitness_mod
from gaitbot.twin.build import angle_to_qpos_rad, build_model, check_servo_params
from gaitbot.twin.morphology import Morphology, as_morphology
from gaitbot.twin.rollout import Torso, rollout

SAMPLE_S = 1.0 / 30.0  # torso sampling period for min_height_m, seconds
_ANGLE_TOL_DEG = 1e-9


@dataclass(frozen=True)
class EvalResult:
    """What ``evaluate`` measured, one entry per gait (arrays of shape (n,)).

    ``fitness``: the chosen kind (``fitness_kind``, definition ``fitness_version``), metres;
    0.0 where ``ok`` is False. ``distance_m``: planar displacement of the torso centre.
    ``forward_m``: displacement along the initial heading. ``upright``: the torso's up axis
    within 60° of vertical at the end (``up_z`` ≥ 0.5). ``up_z``: z component of the torso's
    up axis at the end (1 upright, -1 upside down). ``min_height_m``: lowest torso-centre
    height seen (sampled every ``SAMPLE_S`` s). ``final_pos_m``: (n, 3) torso centre at the
    end. ``ok``: the simulation ran clean (no MuJoCo warning or error, finite state).
    """

    fitness: np.ndarray
    fitness_kind: str
    fitness_version: str
    distance_m: np.ndarray
    forward_m: np.ndarray
    upright: np.ndarray
    up_z: np.ndarray
    min_height_m: np.ndarray
    final_pos_m: np.ndarray
    ok: np.ndarray
    duration_s: float
    pose_s: float
    timestep_s: float

    def __len__(self) -> int:
        return int(self.fitness.shape[0])

    def row(self, i: int) -> dict:
        """Plain data of gait ``i`` (JSON-ready)."""
        return {
            "fitness": float(self.fitness[i]), "fitness_kind": self.fitness_kind,
            "fitness_version": self.fitness_version, "distance_m": float(self.distance_m[i]),
            "forward_m": float(self.forward_m[i]), "upright": bool(self.upright[i]),
            "up_z": float(self.up_z[i]), "min_height_m": float(self.min_height_m[i]),
            "final_pos_m": [float(x) for x in self.final_pos_m[i]], "ok": bool(self.ok[i]),
            "duration_s": self.duration_s, "pose_s": self.pose_s, "timestep_s": self.timestep_s,
        }


# --- inputs ----------------------------------------------------------------------------

def gait_controls(morph: Morphology, gaits, *, pose_s: float | None = None) -> tuple[np.ndarray, float]:
    """Servo targets in radians, (n_gaits, n_poses, n_joints), and the pose period in seconds.

    ``gaits``: an array (n_gaits, n_poses, n_joints) of angles in degrees (110°–250°), or a
    sequence of ``Gait`` with the model's joint names (in its order), all of one pose count.
    ``pose_s``: seconds per pose; None takes the gaits' own (which must agree) or 1/3.
    """
    if isinstance(gaits, Gait):
        gaits = [gaits]
    if isinstance(gaits, (list, tuple)) and gaits and all(isinstance(g, Gait) for g in gaits):
        for i, g in enumerate(gaits):
            if g.joints != morph.joint_names:
                raise GaitbotError(f"gaits[{i}]: joints {list(g.joints)} do not match model {morph.name!r} "
                                   f"joints {list(morph.joint_names)}")
        poses = {g.n_poses for g in gaits}
        if len(poses) > 1:
            raise GaitbotError(f"gaits: pose counts differ ({sorted(poses)}); evaluate gaits of one pose count "
                               "per call")
        periods = {g.pose_s for g in gaits}
        if pose_s is None:
            if len(periods) > 1:
                raise GaitbotError(f"gaits: pose_s differ ({sorted(periods)}); pass pose_s= or evaluate "
                                   "them separately")
            pose_s = periods.pop()
        angles = np.stack([g.angles_deg for g in gaits])
    else:
        angles = np.asarray(gaits, dtype=float)
    if pose_s is None:
        pose_s = THESIS_POSE_S
    if isinstance(pose_s, bool) or not isinstance(pose_s, (int, float)) or not pose_s > 0:
        raise GaitbotError(f"pose_s: {pose_s!r}, expected a positive number of seconds (thesis: 1/3)")
    if angles.ndim != 3 or angles.shape[0] < 1 or angles.shape[1] < 1:
        raise GaitbotError(f"angles_deg: shape {angles.shape}, expected (n_gaits, n_poses, n_joints) "
                           "with at least one gait and one pose")
    if angles.shape[2] != morph.n_joints:
        raise GaitbotError(f"angles_deg: {angles.shape[2]} joints per pose, model {morph.name!r} has "
                           f"{morph.n_joints} ({', '.join(morph.joint_names)})")
    bad = ~np.isfinite(angles) | (angles < ANGLE_MIN_DEG - _ANGLE_TOL_DEG) | (angles > ANGLE_MAX_DEG + _ANGLE_TOL_DEG)
    if bad.any():
        g, p, j = (int(v) for v in np.argwhere(bad)[0])
        raise GaitbotError(f"angles_deg[{g}][{p}][{j}]: {float(angles[g, p, j])!r}° is outside the servo range "
                           f"{ANGLE_MIN_DEG:g}°–{ANGLE_MAX_DEG:g}°")
    return angle_to_qpos_rad(angles), float(pose_s)


# --- evaluation ------------------------------------------------------------------------

_MODEL_CACHE: dict[str, mujoco.MjModel] = {}


def compiled_model(morph: Morphology, servo_params: Mapping[str, Mapping[str, Any]] | None = None
                   ) -> mujoco.MjModel:
    """The compiled model of ``morph`` (with ``servo_params``, per-joint measured servos, see
    ``gaitbot.twin.build``), cached by both descriptions (do not modify it)."""
    override = check_servo_params(morph, servo_params)
    key = json.dumps(morph.to_dict(), sort_keys=True)
    if override:
        key += json.dumps(override, sort_keys=True)
    model = _MODEL_CACHE.get(key)
    if model is None:
        if len(_MODEL_CACHE) >= 16:
            _MODEL_CACHE.clear()
        model = _MODEL_CACHE[key] = build_model(morph, servo_params=override)
    return model


def default_nthread() -> int:
    """One thread per core this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def evaluate(model: Morphology | str | os.PathLike, gaits, *, duration_s: float = 20.0,
             pose_s: float | None = None, fitness: str = "distance",
             nthread: int | None = None,
             servo_params: Mapping[str, Mapping[str, Any]] | None = None) -> EvalResult:
    """Play every gait on its own copy of the creature for ``duration_s`` seconds; score each.

    Args:
      model: a ``Morphology``, a built-in model name or a path to a ``.toml`` body.
      gaits: angles in degrees, (n_gaits, n_poses, n_joints), columns in the model's
        ``joint_names`` order, each within 110°–250°; or a sequence of ``Gait``.
      duration_s: simulated seconds per gait (thesis: 20).
      pose_s: seconds per pose; None: the gaits' own, or 1/3 for an array.
      fitness: ``"distance"`` (thesis) or ``"forward"``; see ``gaitbot.twin.fitness``.
      nthread: threads; None: one per core (capped at n_gaits).
      servo_params: measured servos by joint, ``{joint: {"saturation_deg", "speed_limit_deg_s",
        "time_constant_s"}}`` (what ``gaitbot identify`` fits) or ``{joint: {"servo_model":
        "bam-m1", "servo", "kp"?, "vin_v"?}}`` (the servo as measured, ``gaitbot.servo.law``);
        None: the catalog's servos, datasheet-v1.

    Returns:
      An ``EvalResult`` with (n_gaits,) arrays. Deterministic: the same gait gives the same
      bits whatever ``nthread`` and whatever else is in the batch.
    """
    morph = as_morphology(model)
    fitness_mod.check_kind(fitness, fitness_mod.PLAIN_KINDS)
    ctrl_table, pose_s = gait_controls(morph, gaits, pose_s=pose_s)
    if nthread is None:
        nthread = default_nthread()
    if isinstance(nthread, bool) or not isinstance(nthread, int) or nthread < 1:
        raise GaitbotError(f"nthread: {nthread!r}, expected a positive number of threads")
    mj_model = compiled_model(morph, servo_params)
    timestep = float(mj_model.opt.timestep)
    run = rollout(mj_model, ctrl_table, duration_s=duration_s, pose_s=pose_s,
                  sample_steps=int(round(SAMPLE_S / timestep)), measures=[Torso()],
                  nthread=min(nthread, ctrl_table.shape[0]))
    state, ok = run.measured, run.ok
    start, end = state["start_pos_m"], state["end_pos_m"]
    dist = np.where(ok, fitness_mod.planar_distance_m(start, end), 0.0)
    fwd = np.where(ok, fitness_mod.forward_m(start, end, state["heading_xy"]), 0.0)
    up_z = state["up_z"]
    return EvalResult(
        fitness=np.where(ok, fitness_mod.score(fitness, distance_m=dist, forward_m=fwd), 0.0),
        fitness_kind=fitness, fitness_version=fitness_mod.FITNESS_VERSIONS[fitness],
        distance_m=dist, forward_m=fwd, upright=(up_z >= UPRIGHT_MIN_COS) & ok, up_z=up_z,
        min_height_m=state["min_height_m"], final_pos_m=end, ok=ok,
        duration_s=float(duration_s), pose_s=pose_s, timestep_s=timestep)
