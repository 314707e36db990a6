"""A gait replayed in the twin, step by step, and its trace: the torso sampled over time.

    tr = trace("thesis-1", gait)                       # torso height, pitch … over time

The replay is the evaluation's own schedule (``gaitbot.twin.rollout.schedule``) stepped on
one ``MjData``: the same controls at the same steps, so the creature in a video is the one
that was scored (tests/beyond/test_beyond_render.py checks that the replay ends on the exact
torso position ``evaluate`` reports). ``replay`` yields the live state every frame; the GL
frames (``gaitbot.twin.render.gl``) and the trace are both drawn from it.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any, Iterator, Mapping

import mujoco
import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.gait import Gait
from gaitbot.twin.evaluate import compiled_model, gait_controls
from gaitbot.twin.morphology import Morphology, as_morphology
from gaitbot.twin.rollout import replay as rollout_replay
from gaitbot.twin.trials import damaged_model


class RenderError(GaitbotError):
    """Rendering cannot be done: no OpenGL, no ffmpeg, a bad size or output name."""


def replay_controls(morph: Morphology, gait, pose_s: float | None) -> tuple[np.ndarray, float]:
    """Servo targets (n_poses, n_joints) radians of one gait (a ``Gait`` or an angle table)."""
    if isinstance(gait, Gait):
        ctrl, pose_s = gait_controls(morph, [gait], pose_s=pose_s)
    else:
        angles = np.asarray(gait, dtype=float)
        if angles.ndim != 2:
            raise GaitbotError(f"gait: angle table of shape {angles.shape}, expected (n_poses, n_joints)")
        ctrl, pose_s = gait_controls(morph, angles[None], pose_s=pose_s)
    return ctrl[0], pose_s


def replay(mj_model, ctrl_rad: np.ndarray, *, pose_s: float, duration_s: float,
           frame_s: float) -> Iterator[tuple[float, object]]:
    """Step one creature through a gait; yield ``(t_s, data)`` at t = 0 and every ``frame_s``.

    ``mj_model``: a compiled twin model (``build_model`` or ``scene_model``). ``ctrl_rad``:
    servo targets (n_poses, n_joints) in radians (hinge qpos), as ``evaluate`` uses them.
    The steps and control changes are the twin's one schedule (``twin.rollout.replay``, the
    plain loop ``evaluate``'s batch is tested against); the yielded ``MjData`` is live (copy
    what you keep).
    """
    timestep = float(mj_model.opt.timestep)
    if not (isinstance(frame_s, (int, float)) and frame_s >= timestep):
        raise RenderError(f"frame_s: {frame_s!r}, expected at least one timestep ({timestep:g} s)")
    per_frame = max(1, int(round(frame_s / timestep)))
    for steps, data in rollout_replay(mj_model, ctrl_rad, duration_s=duration_s, pose_s=pose_s,
                                      sample_steps=per_frame):
        if steps % per_frame == 0:
            yield steps * timestep, data


@dataclass(frozen=True)
class Trace:
    """The torso over a replay, sampled every ``sample_s``; arrays of shape (n,) unless noted.

    ``t_s``: time, seconds. ``pos_m``: (n, 3) torso centre, metres. ``height_m``: its z.
    ``pitch_deg``: nose up positive (the torso's +x axis above the floor plane).
    ``roll_deg``: left side up positive. ``tilt_deg``: angle between the torso's up axis and
    vertical (0 upright, 180 upside down). ``distance_m``: planar distance from the start.
    ``feet_down``: (n,) number of leg segments touching the floor.
    """

    t_s: np.ndarray
    pos_m: np.ndarray
    height_m: np.ndarray
    pitch_deg: np.ndarray
    roll_deg: np.ndarray
    tilt_deg: np.ndarray
    distance_m: np.ndarray
    feet_down: np.ndarray

    def to_dict(self) -> dict:
        """Plain JSON-ready lists."""
        return {k: np.asarray(getattr(self, k)).tolist() for k in self.__dataclass_fields__}


def _torso_angles(quat: np.ndarray) -> tuple[float, float, float]:
    """Pitch, roll and tilt in degrees from the torso's unit quaternion (w, x, y, z)."""
    r9 = np.zeros(9)
    mujoco.mju_quat2Mat(r9, np.asarray(quat, dtype=float))
    r = r9.reshape(3, 3)
    pitch = math.degrees(math.asin(max(-1.0, min(1.0, r[2, 0]))))
    roll = math.degrees(math.atan2(r[2, 1], r[2, 2]))
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, r[2, 2]))))
    return pitch, roll, tilt


def _leg_contacts(mj_model, data, floor_id: int, torso_id: int) -> int:
    """Leg geoms touching the floor (contacts of the last step's collision pass)."""
    n = 0
    for i in range(data.ncon):
        c = data.contact[i]
        if c.dist > 0:  # found early by the detection tolerance, not touching
            continue
        other = c.geom2 if c.geom1 == floor_id else c.geom1 if c.geom2 == floor_id else -1
        if other >= 0 and mj_model.geom_bodyid[other] != torso_id:
            n += 1
    return n


def trace(model: Morphology | str | os.PathLike, gait, *, duration_s: float = 20.0,
          pose_s: float | None = None, sample_s: float = 1.0 / 30.0, damage=None,
          servo_params: Mapping[str, Mapping[str, Any]] | None = None) -> Trace:
    """Replay ``gait`` on ``model`` and sample the torso every ``sample_s`` seconds.

    ``damage``: a ``gaitbot.twin.trials.Damage`` (limp / stuck joints) to replay on.
    ``servo_params``: measured servos by joint (see ``scene_spec``).
    """
    morph = as_morphology(model)
    ctrl, pose_s = replay_controls(morph, gait, pose_s)
    mj_model = with_damage(compiled_model(morph, servo_params), morph, damage)
    torso = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_BODY, "torso")
    floor = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    rows = []
    start = None
    for t, data in replay(mj_model, ctrl, pose_s=pose_s, duration_s=duration_s, frame_s=sample_s):
        pos = data.qpos[0:3].copy()  # the state itself (xpos lags one step behind after mj_step)
        start = pos if start is None else start
        rows.append((t, pos, *_torso_angles(data.qpos[3:7]), float(np.hypot(*(pos[:2] - start[:2]))),
                     _leg_contacts(mj_model, data, floor, torso)))
    pos = np.array([r[1] for r in rows])
    return Trace(t_s=np.array([r[0] for r in rows]), pos_m=pos, height_m=pos[:, 2].copy(),
                 pitch_deg=np.array([r[2] for r in rows]), roll_deg=np.array([r[3] for r in rows]),
                 tilt_deg=np.array([r[4] for r in rows]), distance_m=np.array([r[5] for r in rows]),
                 feet_down=np.array([r[6] for r in rows], dtype=int))


def with_damage(mj_model, morph: Morphology, damage):
    """``mj_model`` with ``damage`` (a ``gaitbot.twin.trials.Damage``) applied, or as it is."""
    if damage is None or not damage.active:
        return mj_model

    damage.check(morph)
    return damaged_model(mj_model, damage)
