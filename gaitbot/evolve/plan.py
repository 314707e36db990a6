"""What a new run will do: its body, its ``EvaluationSpec`` and what to tell the user first.

``plan_run`` is where ``gaitbot evolve``'s options become one ``EvaluationSpec`` (built here,
once, then passed whole to the backends, the evaluator and the run folder). ``--robot R``
means "for this physical robot": the robot file's model, its servos as measured
(``hil.servo_params.robot_twin_servos``), and — unless ``--trials 1`` — the robot evaluation
of ``transfer_record.ROBOT_EVALUATION`` (6 randomized worlds of transfer-v1, ranked by the
worst), in the robot file's ``[world]`` when it has one (a fitted file's: ``robot_world``).
At its end such a run chooses the best gait on held-out worlds (``evolve.held_out``) and records
its transfer figure beside it (``record_transfer``; the order is ``evolve.execute``'s).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

from gaitbot.errors import GaitbotError
from gaitbot.evolve.transfer_record import ROBOT_EVALUATION, write_transfer
from gaitbot.gait import Gait
from gaitbot.gait_transfer import TRANSFER_JSON
from gaitbot.hil.servo_params import robot_twin_servos
from gaitbot.robot import load_robot
from gaitbot.servo.catalog import BAM_M1
from gaitbot.twin.morphology import model_name
from gaitbot.twin.spec import EvaluationSpec
from gaitbot.twin.transfer import TransferResult
from gaitbot.twin.trials import Damage
from gaitbot.world import world_text

DEFAULT_MODEL = "thesis-1"


@dataclass(frozen=True)
class RunPlan:
    """``model``: a built-in name or .toml path; ``spec``: the evaluation; ``notes``: lines for
    the user (stderr) before the run starts."""

    model: str
    spec: EvaluationSpec
    notes: tuple[str, ...] = ()

    @property
    def model_tag(self) -> str:
        """The model as a folder-name part (``runs/MODEL-sSEED``)."""
        return Path(self.model).stem if self.model.endswith(".toml") else self.model


def plan_run(*, model: str | None = None, robot: str | os.PathLike | None = None, fitness: str | None = None,
             duration_s: float | None = None, pose_s: float | None = None, trials: int | None = None,
             randomize: str | None = None, rank: str | None = None, noise: bool = False,
             disable: Sequence[str] = (), lock: Sequence[str] = ()) -> RunPlan:
    """The plan of a new run from ``gaitbot evolve``'s options (None: the default).

    ``robot``: a robot file; ``model`` must then be its model or None. ``disable`` /
    ``lock``: ``--disable JOINT`` / ``--lock JOINT=ANGLE`` strings.
    """
    notes: list[str] = []
    servo_params = protect = world = None
    if robot is not None:
        robot_model, servo_params = robot_twin_servos(robot)
        world = robot_world(robot, notes)
        fitness = fitness or "robot"  # what the robot can play: distance up to a trip of its protections, 0 if flipped
        if fitness == "robot":
            protect = load_robot(robot).stall_limits
        if model is not None and model_name(model) != model_name(robot_model):
            other = Path(model).stem if model.endswith(".toml") else model
            raise GaitbotError(f"--model {model}: the robot file {robot} is for model {model_name(robot_model)}; "
                               f"leave --model out (the robot file names its model) or give a robot file for "
                               f"{other}")
        model = robot_model
        unmeasured = [j for j, e in servo_params.items() if e.get("servo_model") == BAM_M1]
        if unmeasured:
            notes.append(f"{robot}: {len(unmeasured)} of {len(servo_params)} joints have no gaitbot identify "
                         "table; their servos run as the catalog measured them (bam-m1)")
        if trials != 1:  # for a physical robot: evolve for transfer unless told otherwise
            given = {"trials": trials, "randomize": randomize, "rank": rank}
            trials, randomize, rank = (ROBOT_EVALUATION[k] if given[k] is None else given[k] for k in given)
            notes.append(f"for a robot, each agent plays {trials} worlds (--randomize {randomize}, ranked by "
                         f"{rank}); --trials 1 for the single twin")
    spec = EvaluationSpec.of(fitness=fitness, duration_s=duration_s, pose_s=pose_s, trials=trials,
                             randomize=randomize, rank=rank, noise=bool(noise),
                             damage=Damage.parse(disable=disable or (), lock=lock or ()),
                             servo_params=servo_params, protect=protect, world=world)
    return RunPlan(model=model or DEFAULT_MODEL, spec=spec, notes=tuple(notes))


def robot_world(robot: str | os.PathLike, notes: list[str]) -> dict[str, float] | None:
    """The world a robot run evolves in: the robot file's ``[world]`` (a fitted one's; None when it
    has none). Its sensor noise is left out, with a note: a replay could not redraw it."""
    world = dict(load_robot(robot).world)
    if world.pop("noise_deg", 0.0):
        notes.append(f"{robot}: [world] noise_deg is not played in evolution (sensor noise cannot be replayed); "
                     "the rest of the world is")
    if world:
        notes.append(f"{robot}: evolving in its [world] {world_text(world)} (every trial's nominal; the "
                     "randomized worlds are centred on it)")
    return world or None


def record_transfer(gait_path: str | os.PathLike, *, samples: int = 64, nthread: int | None = None
                    ) -> TransferResult:
    """Measure a run's best gait's transfer figure, write it beside it (transfer.json, .png) and
    record its summary in the gait file (the last closing step of a robot run, ``evolve.execute``)."""
    r, _, _ = write_transfer(gait_path, samples=samples, nthread=nthread)
    # best.json records its transfer figure too (the summary; every number is in transfer.json).
    # A replay ignores it: it is not an evaluation setting (twin.spec.EvaluationSpec.from_dict).
    gait = Gait.load(gait_path)
    replace(gait, provenance={**gait.provenance, "transfer": {"suite": r.suite, "file": TRANSFER_JSON,
                                                                "summary": r.summary()}}).save(gait_path)
    return r
