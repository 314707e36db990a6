"""A gait replayed in the twin, logged: bodies moving, joint angles commanded and present, the
torso's trace, pose switches as events. ``simulate --record``, evolve's best-so-far, adapt's
trials and deploy's ghost all log through ``log_replay``.

The replay is ``twin.render.tracing.replay``: the evaluation's own schedule on one ``MjData``
(the creature logged is the one that was scored), sampled every ``frame_s``.
"""

from __future__ import annotations

import numpy as np

from gaitbot.view import paths
from gaitbot.view.scene import Frames, log_shapes, send_shapes

#: Frames logged per simulated second (600 over the thesis's 20 s).
FRAME_HZ = 30.0


def log_pose_events(rec, *, n_switches: int, n_poses: int, period_s: float, t_offset_s: float = 0.0,
                    label: str = "") -> None:
    """One text event per pose switch (switch i at i × period_s): ``pose p, cycle c``."""
    import rerun as rr

    if n_switches <= 0:
        return
    i = np.arange(n_switches)
    texts = [f"{label}pose {k % n_poses}, cycle {k // n_poses}" for k in i]
    rec.send_columns(paths.POSES, indexes=[rr.TimeColumn(paths.TIMELINE, duration=t_offset_s + i * period_s)],
                     columns=rr.TextLog.columns(text=texts, level=["INFO"] * n_switches))


def log_text(rec, t_s: float, text: str, level: str = "INFO", path: str = paths.LOG) -> None:
    """One line in the event log at ``t_s`` (levels: INFO, WARN, ERROR)."""
    import rerun as rr

    rec.set_time(paths.TIMELINE, duration=t_s)
    rec.log(path, rr.TextLog(text, level=level))


def collect_replay(morph, gait, *, duration_s: float, servo_params=None, damage=None, pose_s: float | None = None,
                   t_offset_s: float = 0.0, series: str = paths.PRESENT, commanded: bool = True,
                   frame_hz: float = FRAME_HZ, model=None) -> tuple[Frames, float]:
    """Replay ``gait`` (a ``Gait`` or an angle table) on ``morph``; its frames (not yet logged) and pose_s.

    Imports no Rerun: it may run in a thread while Rerun loads (MuJoCo steps without the GIL).
    """
    from gaitbot.twin.evaluate import compiled_model
    from gaitbot.twin.render.tracing import replay, replay_controls, with_damage

    ctrl, pose_s = replay_controls(morph, gait, pose_s)
    if model is None:
        model = with_damage(compiled_model(morph, servo_params), morph, damage)
    frames = Frames(model, morph.joint_names, series=series, commanded=commanded, t_offset_s=t_offset_s)
    for t, data in replay(model, ctrl, pose_s=pose_s, duration_s=duration_s, frame_s=1.0 / frame_hz):
        frames.add(t, data)
    frames.n_poses = ctrl.shape[0]
    return frames, pose_s


def send_replay(rec, frames: Frames, *, duration_s: float, pose_s: float, shapes: bool | list = True,
                pose_events: bool = True, label: str = "") -> float:
    """Log a ``collect_replay``'s frames (and the bodies' shapes, the pose switches); returns the end time, s.

    ``shapes``: True logs the shapes of ``frames.model``; a ``scene.shape_list`` logs those (frames
    from another process carry no model); False none."""
    if shapes is True:
        log_shapes(rec, frames.model)
    elif shapes:
        send_shapes(rec, shapes)
    frames.send(rec)
    if pose_events:
        log_pose_events(rec, n_switches=int(np.ceil(duration_s / pose_s - 1e-9)), n_poses=frames.n_poses,
                        period_s=pose_s, t_offset_s=frames.t_offset_s, label=label)
    return frames.t_offset_s + duration_s


def log_replay(rec, morph, gait, *, duration_s: float, shapes: bool = True, label: str = "",
               pose_events: bool = True, **replay_kw) -> float:
    """Replay ``gait`` on ``morph`` and log it (``collect_replay`` then ``send_replay``; the same options).

    ``pose_s``: seconds a pose is held (default the gait's; deploy's ghost passes pose_s / tempo).
    ``series``: the name of the twin's joint angle series (``present``; ``twin`` for the ghost).
    ``shapes``: log the bodies' shapes first (once per recording). Returns the end time, s.
    """
    frames, pose_s = collect_replay(morph, gait, duration_s=duration_s, **replay_kw)
    return send_replay(rec, frames, duration_s=duration_s, pose_s=pose_s, shapes=shapes, pose_events=pose_events,
                       label=label)
