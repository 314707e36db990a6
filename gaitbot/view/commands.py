"""What ``simulate``, ``evolve`` and ``adapt`` record: a twin replay each, on one timeline."""

from __future__ import annotations

import os
from typing import Callable

from gaitbot.view import paths
from gaitbot.view.blueprint import default_blueprint
from gaitbot.view.stream import Target, close_stream, open_stream
from gaitbot.view.twin_log import log_replay, log_text


def record_simulation(target: Target, gait_path: str | os.PathLike, *, model=None, duration_s: float,
                      damage=None, say: Callable[[str], None] | None = None) -> bool:
    """``simulate --record/--view``: the gait replayed in the twin it was scored on (bodies, joints,
    trace, poses) over ``duration_s``. Returns whether anything was recorded or shown."""
    from gaitbot.evolve.replay import gait_body
    from gaitbot.gait import Gait

    gait = Gait.load(gait_path)
    morph, servo_params = gait_body(gait, path=gait_path, model=model)
    rec = open_stream(target, "simulate", blueprint=default_blueprint(morph.joint_names), say=say)
    if rec is None:
        return False
    try:
        log_text(rec, 0.0, f"{gait_path}: {gait.n_poses}-pose gait on {morph.name}, {duration_s:g} s")
        log_replay(rec, morph, gait, duration_s=duration_s, servo_params=servo_params,
                   damage=damage)
    finally:
        close_stream(rec)
    return True


class BestSoFar:
    """``evolve --record/--view``: the best gait so far replayed each time it improves, one replay
    after another on the timeline (a text event names the generation and its fitness), and the
    best fitness per generation on the ``generation`` timeline."""

    def __init__(self, target: Target, run_dir: str | os.PathLike, *, say: Callable[[str], None] | None = None):
        from pathlib import Path
        self.target, self.run_dir, self.say = target, Path(run_dir), say
        self.rec = None
        self.best = float("-inf")
        self.t_s = 0.0
        self.replays = 0
        self._shapes = True

    def __call__(self, s) -> None:
        """Take a ``gaitbot.evolve.run.GenerationStats`` (after the generation's checkpoint)."""
        import rerun as rr

        from gaitbot.evolve.replay import gait_body
        from gaitbot.gait import Gait
        from gaitbot.twin.spec import EvaluationSpec

        best_path = self.run_dir / "best.json"
        if self.rec is None:
            if not best_path.exists():
                return
            gait = Gait.load(best_path)
            joints = gait.joints
            self.rec = open_stream(self.target, "evolve", blueprint=default_blueprint(joints, score=True), say=self.say)
            if self.rec is None:
                self.target = Target()  # nothing to send to (said why once)
                return
        if self.rec is None:
            return
        self.rec.set_time("generation", sequence=s.generation + 1)
        self.rec.log(f"{paths.SCORE}/best", rr.Scalars(s.best))
        self.rec.log(f"{paths.SCORE}/best_so_far", rr.Scalars(s.best_so_far))
        self.rec.reset_time()
        if s.best_so_far <= self.best:
            return
        self.best = s.best_so_far
        gait = Gait.load(best_path)
        morph, servo_params = gait_body(gait, path=best_path)
        spec = EvaluationSpec.from_dict(gait.provenance)
        log_text(self.rec, self.t_s, f"generation {s.generation + 1}: best so far {s.best_so_far:.3f} m")
        self.t_s = log_replay(self.rec, morph, gait, duration_s=spec.duration_s, servo_params=servo_params,
                              damage=spec.damage, t_offset_s=self.t_s, shapes=self._shapes,
                              label=f"gen {s.generation + 1}: ")
        self._shapes = False
        self.replays += 1

    def close(self) -> None:
        close_stream(self.rec)
        self.rec = None
