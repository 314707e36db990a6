"""The MuJoCo twin as the GA's evaluation, and the run entry points for a model.

``TwinEvaluator`` decodes genomes with the gait codec (``gaitbot.gait.decode_genome``) and
scores them with ``gaitbot.twin.evaluate``, all agents of a generation in one batch. Its
``description()`` — the model's whole morphology, the fitness kind, ``duration_s``,
``pose_s``, poses and angle levels — goes into config.json, and ``from_description``
rebuilds the identical evaluator on resume, even if the model file changed or is gone.

best.json is a ``gaitbot.gait/1`` file whose ``provenance`` holds everything needed to
replay it to the same number (``gaitbot simulate best.json``): ``fitness`` (the kind),
``duration_s``, ``pose_s``, ``model`` / ``model_file``, plus ``run`` (the run folder's
name), ``generation`` and ``seed``, and past the thesis ``trials``, ``randomize``, ``rank``,
``noise``, ``damage``, ``trials_seed`` and (randomized runs) ``conditions_key``, from which
``gaitbot.evolve.replay`` redraws the generation's conditions. Its top-level ``fitness`` is the
score the run saw.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from gaitbot.evolve import early_stop
from gaitbot.evolve.cmaes import CMAESConfig
from gaitbot.evolve.ga import THESIS_GENERATIONS, GAConfig
from gaitbot.evolve.run import (
    BEST,
    Evaluation,
    Evaluator,
    GenerationStats,
    RunFolderError,
    RunResult,
    create_run,
    lineage_of,
    load_config,
    run_generations,
    with_generations,
)
from gaitbot.evolve.versions import running_versions
from gaitbot.gait import THESIS_LEVELS, THESIS_POSES, Gait, decode_genome, genome_length
from gaitbot.twin import load_model, render, to_mjcf
from gaitbot.twin.build import check_servo_params
from gaitbot.twin.evaluate import gait_controls
from gaitbot.twin.morphology import Morphology, is_imported
from gaitbot.twin.spec import EvaluationSpec
from gaitbot.twin.trials import chunk_conditions, conditions_key, draw_conditions

VIDEO_S = 10.0  # at most this much of the best gait is rendered at the end of a run


class TwinEvaluator:
    """Scores genomes (n, L) uint8 in the twin: ``Evaluation`` with fitness (n,) and extras.

    ``model``: a built-in name, a .toml path or a ``Morphology``. ``fitness``: "distance"
    (planar torso displacement after ``duration_s``, the thesis) or "forward" (along the
    start heading), in metres, or "walk" (``gaitbot.twin.trials``, walk-v1). ``pose_s``:
    seconds per pose (thesis 1/3). ``nthread``: threads for the batch (None: the twin's
    default, one per core).

    Past the thesis (docs/beyond.md): ``trials`` simulations per agent under ``randomize``
    (a ``Randomize`` or its text form), combined by ``rank`` ("mean", "q25", "min");
    ``noise``: each agent draws its own conditions (the thesis's accident); ``damage``: a
    ``Damage`` (limp / stuck joints); ``seed``: the run seed the conditions are drawn from.
    ``servo_params``: measured servos by joint (``gaitbot.twin.evaluate``'s plain data, what
    ``gaitbot identify`` writes into a robot file); recorded in config.json when given.
    With the defaults the evaluation is ``gaitbot.twin.evaluate``'s, bit for bit.
    """

    def __init__(self, model: Morphology | str | os.PathLike, spec: EvaluationSpec | None = None, *,
                 n_poses: int = THESIS_POSES,
                 n_levels: int = THESIS_LEVELS, nthread: int | None = None,
                 model_file: str | None = None, **settings: Any) -> None:
        """``spec``: the evaluation, passed whole; or ``settings``, ``EvaluationSpec``'s fields
        (fitness, duration_s, pose_s, trials, randomize, rank, noise, damage, seed, servo_params)."""

        spec = EvaluationSpec.of(spec, **settings)
        if isinstance(model, Morphology) or is_imported(model):
            self.morphology = model
        else:
            self.morphology = load_model(model)
            text = os.fspath(model)
            if model_file is None and text != self.morphology.name:
                model_file = str(Path(text).resolve())
        self.model_file = model_file
        self.n_poses = int(n_poses)
        self.n_levels = int(n_levels)
        self.nthread = nthread
        self.genome_bits = genome_length(self.morphology.n_joints, self.n_poses, self.n_levels)
        # An imported body spreads each joint's levels over its own range (None: the thesis grid).
        self.levels_deg = self.morphology.levels_deg(self.n_levels) if is_imported(self.morphology) else None
        spec.damage.check(self.morphology)
        self.spec = spec.with_(servo_params=check_servo_params(self.morphology, spec.servo_params) or None)

    # the spec's settings, read where the run uses them (plots, videos, the Ray backend)
    fitness = property(lambda self: self.spec.fitness)
    duration_s = property(lambda self: self.spec.duration_s)
    pose_s = property(lambda self: self.spec.pose_s)
    trials = property(lambda self: self.spec.trials)
    randomize = property(lambda self: self.spec.randomize)
    rank = property(lambda self: self.spec.rank)
    noise = property(lambda self: self.spec.noise)
    damage = property(lambda self: self.spec.damage)
    seed = property(lambda self: self.spec.seed)
    servo_params = property(lambda self: self.spec.servo_params or {})
    plain = property(lambda self: self.spec.plain)
    fitness_version = property(lambda self: self.spec.fitness_version)

    def angles_deg(self, genomes: np.ndarray) -> np.ndarray:
        """Decode genomes (n, L) to angle tables (n, n_poses, n_joints) in degrees."""
        genomes = np.asarray(genomes, dtype=np.uint8)
        if genomes.ndim != 2 or genomes.shape[1] != self.genome_bits:
            raise ValueError(f"genomes: expected shape (n, {self.genome_bits}), got {genomes.shape}")
        nj = self.morphology.n_joints
        return np.stack([decode_genome(g, nj, self.n_poses, self.n_levels, self.levels_deg) for g in genomes])

    def __call__(self, genomes: np.ndarray, *, conditions: Mapping[str, Any] | None = None) -> Evaluation:
        """Score genomes (n, L) uint8. ``conditions``: for a chunk of a larger call, its share of
        the whole call's randomized conditions, ``chunk_conditions(population_conditions(all), a, b)``
        (None: draw them from these genomes, the local backend)."""
        angles = self.angles_deg(genomes)
        scores = self.spec.evaluate(self.morphology, angles, nthread=self.nthread, conditions=conditions)
        extras = dict(scores.extras)
        if self.spec.randomized:
            # what seeded this call's conditions (with the run seed): best.json keeps it, so
            # ``gaitbot simulate`` redraws the same conditions and replays the same number
            key = self.conditions_key(angles) if conditions is None else int(conditions["key"])
            extras["conditions_key"] = np.full(angles.shape[0], key, dtype=np.int64)
        return Evaluation(scores.fitness, extras)

    def reuse_scope(self, genomes: np.ndarray) -> str | None:
        """What an agent's score in a call on ``genomes`` depends on besides its genome, so the run
        reuses a known score only within the same scope (``gaitbot.evolve.known``); None: never.

        Without ``randomize`` the evaluation is a function of the genome alone ("nominal").
        With it, the K trial conditions come from the run seed and the ``conditions_key`` of the
        whole call (every genome, in order) and are common to all its agents: the scope is that
        key, so duplicates within a generation share a simulation but a score carries over to a
        later generation only if that generation's key is the same. With ``noise`` each agent
        draws its own conditions from the call's key and its index: None.
        """
        if self.noise:
            return None
        if self.plain or not self.randomize.active:
            return "nominal"
        return f"conditions {self.conditions_key(self.angles_deg(genomes))}"

    def score_rows(self, genomes: np.ndarray, rows: list[int], *, keep: int | None = None) -> Evaluation:
        """Score ``genomes[rows]`` as a call on all ``genomes`` scores them (that call's conditions).

        ``keep``: only ranks 1..keep of these rows matter (``stops_early``): the others may stop
        playing worlds once they cannot reach them (``gaitbot.evolve.early_stop``); their
        ``Evaluation.played`` says how many worlds they played."""
        genomes = np.asarray(genomes, dtype=np.uint8)
        if keep is not None and self.stops_early:
            return self._score_stopping(genomes, rows, keep)
        return self(genomes[rows], conditions=self.shared_conditions(genomes))

    @property
    def stops_early(self) -> bool:
        """Agents may stop early (``score_rows(keep=)``): ranked by the worst of K > 1 worlds
        common to every agent of a call (the robot default)."""
        return self.spec.randomized and not self.noise and self.rank == "min" and self.trials > 1

    def _score_stopping(self, genomes: np.ndarray, rows: list[int], keep: int) -> Evaluation:
        shared = self.shared_conditions(genomes)
        angles = self.angles_deg(genomes[rows])
        form: dict[str, Any] = {}

        def play(agents, worlds):
            cond = {"conditions": {name: np.asarray(v)[list(worlds)] for name, v in shared["conditions"].items()},
                    "sample_latency_s": shared["sample_latency_s"]}
            res = self.spec.with_(trials=len(worlds)).evaluate(self.morphology, angles[list(agents)],
                                                               nthread=self.nthread, conditions=cond).result
            form.setdefault("terms", list(res.terms))
            return res.per_trial, {**res.per_trial_terms, "ok": res.ok[:, None] * np.ones(len(worlds))}

        scores, terms = early_stop.decide(play, len(rows), self.trials, keep)
        fitness, means, sd, played = early_stop.summarize(scores, terms)
        extras: dict[str, np.ndarray] = {name: means[name] for name in form["terms"]}
        extras["fitness_sd"] = sd
        extras["ok"] = means["ok"] == 1.0
        extras["conditions_key"] = np.full(len(rows), int(shared["key"]), dtype=np.int64)
        return Evaluation(fitness, extras, played=played)

    def shared_conditions(self, genomes: np.ndarray) -> dict[str, Any] | None:
        """The randomized conditions every agent of a call on ``genomes`` meets, in ``__call__(conditions=)``'s
        form; None when nothing is randomized. Not for ``noise`` (each agent has its own)."""
        shipment = self.population_conditions(genomes)
        if shipment is not None and not shipment["common"]:
            raise ValueError("noise: every agent has its own conditions, none are shared")
        return self.chunk_conditions(shipment, 0, len(genomes))

    def population_conditions(self, genomes: np.ndarray) -> dict[str, Any] | None:
        """The randomized conditions of a call scoring all ``genomes`` (``twin.trials.draw_conditions``),
        drawn once on the driver and cut per chunk with ``chunk_conditions``; None when nothing is randomized."""

        if self.plain or not self.randomize.active:
            return None
        return draw_conditions(self.morphology, self.angles_deg(genomes), trials=self.trials,
                               randomize=self.randomize, seed=self.seed, common=not self.noise, pose_s=self.pose_s)

    @staticmethod
    def chunk_conditions(shipment: Mapping[str, Any] | None, a: int, b: int) -> dict[str, Any] | None:
        """Agents ``a:b``'s share of ``population_conditions`` (plain data, for ``__call__(conditions=)``)."""
        if shipment is None:
            return None
        return {"key": int(shipment["key"]), **chunk_conditions(shipment, a, b)}

    def conditions_key(self, angles: np.ndarray) -> int:
        """``twin.trials.conditions_key`` of a call scoring ``angles`` (n, n_poses, n_joints) deg."""
        return conditions_key(gait_controls(self.morphology, angles, pose_s=self.pose_s)[0])

    def fingerprint(self) -> dict[str, str]:
        """What identifies the twin's behaviour for this model.

        ``probe_sha256``: SHA-256 of the exact fitness bits of 3 fixed genomes played for 1 s;
        any change to the physics or the evaluation code changes it. ``mjcf_sha256``: SHA-256
        of the generated MJCF, for the record (it also changes with cosmetic edits such as
        colours, so a resume compares only the probe; see ``check_fingerprint``).
        """


        probe = np.random.default_rng(0).integers(0, 2, size=(3, self.genome_bits), dtype=np.uint8)
        fit = self.spec.with_(duration_s=1.0).evaluate(self.morphology, self.angles_deg(probe), nthread=1).fitness
        bits = np.asarray(fit, dtype="<f8").tobytes()
        mjcf = to_mjcf(self.morphology, servo_params=self.servo_params or None)
        return {"mjcf_sha256": hashlib.sha256(mjcf.encode("utf-8")).hexdigest(),
                "probe_sha256": hashlib.sha256(bits).hexdigest()}

    def check_fingerprint(self, recorded: Mapping[str, str] | None) -> None:
        """Refuse to go on with a twin that scores differently from the one the run began with."""
        if not recorded or "probe_sha256" not in recorded:
            return
        if self.fingerprint()["probe_sha256"] != recorded["probe_sha256"]:
            raise RunFolderError(
                "the twin changed since this run began (probe_sha256 differs: the same gaits score "
                "differently): resumed generations would not match the ones before; resume with the "
                "gaitbot version that started the run, or start a new run")

    def description(self) -> dict[str, Any]:
        """Plain data for config.json; ``from_description`` rebuilds this evaluator."""
        d = {"kind": "twin", "model": self.morphology.name, "morphology": self.morphology.to_dict(),
             **self.spec.to_dict(), "n_poses": self.n_poses, "n_levels": self.n_levels,
             "twin_fingerprint": self.fingerprint()}
        if self.model_file:
            d["model_file"] = self.model_file
        return d

    def beyond(self) -> dict[str, Any]:
        """The past-the-thesis settings that differ from the defaults (``EvaluationSpec.beyond``)."""
        return self.spec.beyond()

    @classmethod
    def from_description(cls, d: Mapping[str, Any], *, nthread: int | None = None) -> "TwinEvaluator":

        if d.get("kind") != "twin":
            raise RunFolderError(f"evaluation kind {d.get('kind')!r}: this run was not made by the twin "
                                 "backend; resume it from Python with its own evaluator")
        morph = Morphology.from_dict(d["morphology"], source="config.json morphology")
        return cls(morph, EvaluationSpec.from_dict(d), n_poses=d["n_poses"], n_levels=d["n_levels"],
                   nthread=nthread, model_file=d.get("model_file"))

    def gait(self, genome: str, *, fitness: float | None = None,
             provenance: Mapping[str, Any] | None = None) -> Gait:
        """The gait a genome encodes for this model."""
        return Gait.from_genome(genome, model=self.morphology.name, joints=self.morphology.joint_names,
                                n_poses=self.n_poses, pose_s=self.pose_s, n_levels=self.n_levels,
                                fitness=fitness, provenance=provenance, levels_deg=self.levels_deg)


def best_writer(run_dir: Path, evaluator: TwinEvaluator, seed: int) -> Callable[[Mapping[str, Any]], None]:
    version = evaluator.fitness_version

    def write(best: Mapping[str, Any]) -> None:
        prov: dict[str, Any] = {"run": run_dir.name, "generation": int(best["generation"]), "seed": seed,
                                "fitness": evaluator.fitness, "fitness_version": version,
                                "duration_s": evaluator.duration_s,
                                "pose_s": evaluator.pose_s, "model": evaluator.morphology.name}
        if evaluator.model_file:
            prov["model_file"] = evaluator.model_file
        prov.update(evaluator.beyond())
        prov.update(best.get("extras") or {})
        prov["versions"] = running_versions()  # what a replay compares with (evolve.versions)
        evaluator.gait(best["genome"], fitness=float(best["fitness"]), provenance=prov).save(run_dir / BEST)
    return write


#: Where a run's evaluations happen: the twin's evaluator → the one the loop calls (a
#: backend's ``evaluator``, ``gaitbot.evolve.backends``; None: the twin's itself, on this machine).
ScoreOn = Callable[["TwinEvaluator"], Evaluator]


def evolve(model: Morphology | str | os.PathLike, *, out: str | os.PathLike, spec: EvaluationSpec | None = None,
           seed: int = 0, generations: int = THESIS_GENERATIONS, config: GAConfig | CMAESConfig | None = None,
           nthread: int | None = None, on_generation: Callable[[GenerationStats], None] | None = None,
           should_stop: Callable[[], bool] | None = None, plot_every: int = 10,
           reevaluate: bool = False, exhaustive: bool = False, score_on: ScoreOn | None = None,
           **settings: Any) -> RunResult:
    """Start a new run of the thesis GA (or CMA-ES) on ``model`` in the new folder ``out``.

    ``spec``: the evaluation (``twin.spec.EvaluationSpec``; its seed becomes ``seed``), or
    ``settings``, its fields (fitness, duration_s, pose_s, trials, randomize, rank, noise,
    damage, servo_params). ``config``: GA settings (default: the thesis's, with
    ``generations``), or a ``CMAESConfig`` for ``--algorithm cmaes`` (``gaitbot.evolve.cmaes``).
    Returns when the run is complete or ``should_stop`` said stop (then ``resume(out)`` goes
    on exactly). ``reevaluate``: simulate every agent every generation, known scores too (the
    thesis's literal loop; the same results, slower; recorded in config.json). ``exhaustive``:
    every agent plays every world (no early stopping, ``evolve.early_stop``; recorded likewise).
    ``score_on``: where the evaluations run (``ScoreOn``; the results are the same bit for bit).
    """
    spec = EvaluationSpec.of(spec, **settings).with_(seed=seed)
    evaluator = TwinEvaluator(model, spec, nthread=nthread)
    ga = with_generations(config, generations)
    run_dir = create_run(out, genome_bits=evaluator.genome_bits, seed=seed, config=ga,
                         evaluation=evaluator.description(), reevaluate=reevaluate)
    return _go(run_dir, evaluator, _scorer(evaluator, score_on), seed, None, on_generation, should_stop,
               plot_every, reevaluate, exhaustive)


def resume(run_dir: str | os.PathLike, *, generations: int | None = None, nthread: int | None = None,
           on_generation: Callable[[GenerationStats], None] | None = None,
           should_stop: Callable[[], bool] | None = None, plot_every: int = 10,
           reevaluate: bool | None = None, exhaustive: bool | None = None,
           score_on: ScoreOn | None = None) -> RunResult:
    """Continue a twin run from its last checkpoint; ``generations`` may extend its target;
    ``reevaluate`` and ``exhaustive`` (None: the run's own) and ``score_on`` as ``evolve``'s, the
    first two recorded in config.json."""
    run_dir = Path(run_dir)
    cfg = load_config(run_dir)
    evaluator = TwinEvaluator.from_description(cfg["evaluation"], nthread=nthread)
    evaluator.check_fingerprint(cfg["evaluation"].get("twin_fingerprint"))
    return _go(run_dir, evaluator, _scorer(evaluator, score_on), int(cfg["seed"]), generations, on_generation,
               should_stop, plot_every, reevaluate, exhaustive)


def _scorer(evaluator: TwinEvaluator, score_on: ScoreOn | None) -> Evaluator:
    return evaluator if score_on is None else score_on(evaluator)


def plot_measure(spec: EvaluationSpec) -> str:
    """What a run's fitness plot shows, in words: ``fitness distance over 20 s``, or with trials
    ``fitness distance, min over 6 worlds of 20 s each``."""
    if spec.trials <= 1:
        return f"fitness {spec.fitness} over {spec.duration_s:g} s"
    return f"fitness {spec.fitness}, {spec.rank} over {spec.trials} worlds of {spec.duration_s:g} s each"


def _go(run_dir: Path, evaluator: TwinEvaluator, score: Evaluator, seed: int, generations: int | None,
        on_generation: Any, should_stop: Any, plot_every: int, reevaluate: bool | None = None,
        exhaustive: bool | None = None) -> RunResult:
    """The loop, scoring with ``score``; best.json, fitness.png and the plot titles from ``evaluator``."""
    title = f"{evaluator.morphology.name}, seed {seed}, {plot_measure(evaluator.spec)}"
    ylabel = {"distance": "distance travelled (m)", "forward": "forward distance (m)",
              "walk": "walk score (m)", "robot": "distance up to a trip (m)"}[evaluator.fitness]
    return run_generations(run_dir, score, generations=generations, should_stop=should_stop,
                           on_generation=on_generation, on_best=best_writer(run_dir, evaluator, seed),
                           plot_every=plot_every, plot_title=title, plot_ylabel=ylabel,
                           reevaluate=reevaluate, exhaustive=exhaustive)


def render_best(run_dir: str | os.PathLike, *, duration_s: float | None = None) -> Path:
    """Render a run's best.json into ``RUN/best.mp4`` (``.gif`` without ffmpeg); returns the path.

    Plays at most ``VIDEO_S`` seconds (default: the run's evaluation time, capped), on the
    run's body, damaged as the run's was. Raises ``RenderError`` when there is no OpenGL.
    """


    run_dir = Path(run_dir)
    evaluator = TwinEvaluator.from_description(load_config(run_dir)["evaluation"], nthread=1)
    problem = render.gl_problem()
    if problem:
        raise render.RenderError(problem)
    gait = Gait.load(run_dir / BEST)
    out = run_dir / ("best.mp4" if shutil.which("ffmpeg") else "best.gif")
    return render.render_gait(evaluator.morphology, gait, out, damage=evaluator.damage,
                              servo_params=evaluator.servo_params or None,
                              duration_s=min(duration_s or evaluator.duration_s, VIDEO_S))


def render_generation_strip(run_dir: str | os.PathLike, generation: int, *, n: int = 6) -> Path:
    """``RUN/strips/gen-NNNN.png``: the best agent of ``generation``, ``n`` frames over one cycle."""
    run_dir = Path(run_dir)
    evaluator = TwinEvaluator.from_description(load_config(run_dir)["evaluation"], nthread=1)
    genome = lineage_of(run_dir, generation)["agents"][0]["genome"]
    gait = evaluator.gait(genome)
    return render.render_strip(evaluator.morphology, gait, run_dir / "strips" / f"gen-{generation:04d}.png",
                               n=n, damage=evaluator.damage, servo_params=evaluator.servo_params or None)
