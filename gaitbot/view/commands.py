"""What ``simulate``, ``evolve`` and ``adapt`` record: a twin replay each, on one timeline."""

from __future__ import annotations

import os
from typing import Callable

from gaitbot.view import paths
from gaitbot.view.blueprint import default_blueprint
from gaitbot.view.stream import Target, close_stream, open_stream
from gaitbot.view.twin_log import collect_replay, log_replay, log_text, send_replay


def simulation_replay(gait_path: str | os.PathLike, *, model=None, duration_s: float | None = None,
                      damage=None) -> tuple[dict, dict]:
    """``simulate --record/--view``'s content: the gait replayed in the twin it was scored on
    (bodies, joints, trace, poses) over ``duration_s`` (None: the gait's provenance, else 20 s);
    ``damage`` None: the run's own. Returns ``(header, arrays)`` for ``gaitbot.view.wire``."""
    from gaitbot.evolve.replay import gait_body
    from gaitbot.gait import Gait
    from gaitbot.twin.spec import EvaluationSpec
    from gaitbot.view import wire
    from gaitbot.view.scene import shape_list

    gait = Gait.load(gait_path)
    spec = EvaluationSpec.from_dict(gait.provenance)
    duration_s = spec.duration_s if duration_s is None else duration_s
    morph, servo_params = gait_body(gait, path=gait_path, model=model)
    frames, pose_s = collect_replay(morph, gait, duration_s=duration_s, servo_params=servo_params,
                                    damage=spec.damage if damage is None else damage)
    shapes, arrays = wire.pack_shapes(shape_list(frames.model))
    arrays.update({f"frames.{k}": v for k, v in frames.arrays().items()})
    header = {"joints": list(morph.joint_names), "duration_s": duration_s, "pose_s": pose_s,
              "n_poses": frames.n_poses, "frames": frames.meta(), "shapes": shapes,
              "text": f"{gait_path}: {gait.n_poses}-pose gait on {morph.name}, {duration_s:g} s"}
    return header, arrays


class Background:
    """``simulate --record/--view``: a logging process started before the scoring. It imports
    Rerun (and warms pyarrow) while this process scores the gait; this process then replays the
    gait in the twin it already loaded and ``send``s the frames; the logging process writes them
    (it never imports MuJoCo). ``wait()`` returns once the file is complete; a failure is one
    ``GaitbotError`` line."""

    def __init__(self, target: Target):
        import subprocess
        import sys

        self.target = target
        self._sender = None  # the thread writing into the pipe, once ``send`` started it
        self.proc = subprocess.Popen([sys.executable, "-m", "gaitbot.view.commands"], stdin=subprocess.PIPE,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)

    def send(self, header: dict, arrays: dict) -> None:
        """Hand over ``simulation_replay``'s result, from a thread (the pipe holds 64 KiB and the
        logging process reads once Rerun is imported; this process prints meanwhile). A dead
        logging process: ``wait`` says why."""
        import threading

        from gaitbot.view import wire

        tg = {"record": str(self.target.record) if self.target.record else None, "view": self.target.view}

        def write() -> None:
            try:
                wire.send(self.proc.stdin, {"target": tg, **header}, arrays)
                self.proc.stdin.close()
            except (BrokenPipeError, OSError, ValueError):
                pass  # the process died or was cancelled; wait() or the caller's error says why
        self._sender = threading.Thread(target=write, name="recording pipe", daemon=True)
        self._sender.start()

    def _finish(self) -> bytes:
        """Close our end of the pipe, wait for the process; its stderr."""
        if self._sender is not None and self.proc.poll() is None:
            self._sender.join()
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        err = self.proc.stderr.read()
        self.proc.stderr.close()
        self.proc.wait()
        return err

    def cancel(self) -> None:
        """Stop the recording (this process failed; its error is the one to show)."""
        self.proc.kill()
        self._finish()

    def wait(self) -> None:
        from gaitbot.errors import GaitbotError

        err = self._finish()
        if self.proc.returncode != 0:
            last = (err.decode(errors="replace").strip().splitlines() or ["no message"])[-1]
            raise GaitbotError(f"--record/--view: the recording failed ({last})")


def _background_main() -> int:
    """The logging process of ``Background``: Rerun in, frames from stdin, a recording out."""
    import sys
    from pathlib import Path

    import numpy as np
    import rerun as rr

    from gaitbot.view import wire
    from gaitbot.view.scene import Frames

    rr.Scalars.columns(scalars=np.zeros(1))  # pyarrow's first array imports pandas: now, while the parent scores
    got = wire.receive(sys.stdin.buffer)
    if got is None:
        return 0  # the scoring failed; nothing to record
    header, arrays = got
    tg = header["target"]
    target = Target(record=Path(tg["record"]) if tg["record"] else None, view=tg["view"])
    rec = open_stream(target, "simulate", blueprint=default_blueprint(header["joints"]))
    if rec is None:
        return 0
    try:
        log_text(rec, 0.0, header["text"])
        frames = Frames.received(header["frames"], {k[len("frames."):]: v for k, v in arrays.items()
                                                    if k.startswith("frames.")})
        frames.n_poses = header["n_poses"]
        send_replay(rec, frames, duration_s=header["duration_s"], pose_s=header["pose_s"],
                    shapes=wire.unpack_shapes(header["shapes"], arrays))
    finally:
        close_stream(rec)
    return 0


class Trials:
    """``adapt --record/--view``: every trial's gait replayed in the twin, one after another on the
    timeline (a text event per trial: cell, prediction, distance), on the damaged body the trials
    were played on (``disable``/``lock``), or on the repertoire's body when the trials were on
    the robot (``--port``: the twin's promise beside what the person measured)."""

    def __init__(self, target: Target, repertoire, *, disable=(), lock=(), robot=None,
                 say: Callable[[str], None] | None = None):
        from gaitbot.evolve import repertoire as rep
        from gaitbot.evolve.twin_backend import TwinEvaluator
        from gaitbot.twin.trials import Damage

        ev = dict(rep.load_meta(repertoire)["evaluation"])
        if robot is not None:
            from gaitbot.hil.servo_params import robot_twin_servos
            ev["servo_params"] = robot_twin_servos(robot)[1]
        self.damage = Damage.parse(disable=list(disable or ()), lock=list(lock or ()))
        self.body = TwinEvaluator.from_description({**ev, "damage": self.damage}, nthread=1)
        morph = self.body.morphology
        self.rec = open_stream(target, "adapt", blueprint=default_blueprint(morph.joint_names), say=say)
        self.t_s = 0.0
        self._shapes = True

    def __call__(self, trial) -> None:
        """Take a ``gaitbot.evolve.adapt.Trial`` (after it was played)."""
        if self.rec is None:
            return
        spec = self.body.spec
        log_text(self.rec, self.t_s, f"trial {trial.number}: cell {trial.cell}, predicted {trial.predicted_m:.3f} m, "
                                     f"went {trial.fitness_m:.3f} m")
        self.t_s = log_replay(self.rec, self.body.morphology, self.body.gait(trial.genome), duration_s=spec.duration_s,
                              servo_params=spec.servo_params, damage=self.damage, t_offset_s=self.t_s,
                              shapes=self._shapes, label=f"trial {trial.number}: ")
        self._shapes = False

    def close(self) -> None:
        close_stream(self.rec)
        self.rec = None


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
        self.rec.reset_time()  # the score is on the generation timeline only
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

    def after(self, on_generation: Callable) -> Callable:
        """``on_generation`` then this (evolve's progress line first, the replay after)."""
        def both(s) -> None:
            on_generation(s)
            self(s)
        return both

    def close(self) -> None:
        close_stream(self.rec)
        self.rec = None


if __name__ == "__main__":
    import sys

    sys.exit(_background_main())
