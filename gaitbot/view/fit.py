"""``fit-twin --record/--view``: the fit as a recording.

On the ``time`` timeline, per joint (one plot per leg): the logged present angle (``present``,
the telemetry's own numbers), the twin's replay of the log's commands in the robot file's world
(``twin_unfitted``) and in the fitted world (``twin_fitted``), so the gap closing is visible;
several logs play one after another (a text event names each). On the ``generation`` timeline:
the best error after each CMA-ES generation (0: where CMA-ES started). The fitted factors as a
text document (``fit/factors``) and one line in the event log.

The stream opens before the fit (a live viewer watches the error fall), the replays are logged
after it: two more replays per log, a small cost beside the fit's hundreds.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from gaitbot.view import paths
from gaitbot.view.blueprint import default_blueprint
from gaitbot.view.stream import Target, close_stream, open_stream
from gaitbot.view.twin_log import log_text


class FitRecording:
    """Open on ``robot_path``'s joints; ``generation`` per CMA-ES generation; ``finish`` with the result."""

    def __init__(self, target: Target, robot_path, calibration_path=None, *, pose_s: float | None = None,
                 say: Callable[[str], None] | None = None):
        from gaitbot.robot import load_robot_and_calibration

        self.cal = load_robot_and_calibration(robot_path, calibration_path)
        self.pose_s = pose_s
        self.joints = list(self.cal.robot.joint_names)
        self.rec = open_stream(target, "fit-twin", blueprint=default_blueprint(self.joints, fit=True), say=say)

    def generation(self, generation: int, error: float) -> None:
        """The best error so far after CMA-ES generation ``generation`` (0: the start)."""
        import rerun as rr

        if self.rec is None:
            return
        self.rec.reset_time()
        self.rec.set_time(paths.GENERATION, sequence=generation)
        self.rec.log(paths.FIT_ERROR, rr.Scalars(error))
        self.rec.reset_time()

    def finish(self, res) -> None:
        """Log each log's present angles and the unfitted and fitted replays; the factors as text."""
        import rerun as rr

        from gaitbot.hil.play import load_log, replay_log

        if self.rec is None:
            return
        t0 = 0.0
        for k, path in enumerate(res.logs):
            log = load_log(path, self.cal, pose_s=self.pose_s)
            log_text(self.rec, t0, f"log {k + 1}: {path}")
            t = rr.TimeColumn(paths.TIMELINE, duration=t0 + log.t_s)
            series = {paths.PRESENT: log.present_deg,
                      paths.UNFITTED: replay_log(log, self.cal, world=res.base_world).present_deg,
                      paths.FITTED: replay_log(log, self.cal, world=res.world).present_deg}
            for name, angles in series.items():
                for j, joint in enumerate(self.joints):
                    self.rec.send_columns(paths.joint_path(joint, name), indexes=[t],
                                          columns=rr.Scalars.columns(scalars=np.asarray(angles[:, j], dtype=float)))
            t0 += float(log.duration_s)
        b, a = res.before, res.after
        summary = (f"error {b.total:.4g} -> {a.total:.4g} after {res.evaluations} replays; "
                   f"fitted {', '.join(res.fitted) or 'nothing'}")
        self.rec.log(paths.FIT_FACTORS, rr.TextDocument(res.table() + "\n\n" + summary), static=True)
        log_text(self.rec, t0, summary)

    def close(self) -> None:
        close_stream(self.rec)
        self.rec = None
