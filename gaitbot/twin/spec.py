"""``EvaluationSpec``: what an evaluation is, one value passed whole from a run to the physics.

    from gaitbot.twin.spec import EvaluationSpec
    spec = EvaluationSpec(fitness="walk", trials=6, randomize="transfer", rank="min", seed=9)
    scores = spec.evaluate(morph, angles_deg)     # .fitness (n,), .extras name → (n,)
    spec.to_dict()      # config.json's "evaluation" settings, best.json's provenance settings
    EvaluationSpec.from_dict(cfg["evaluation"])           # the same spec back

It holds every setting that changes a score: the fitness kind (and so its version), the
simulated time, the pose period, the trials per agent, the randomized ranges, how trials are
ranked, per-agent noise, damage, the seed the trial conditions are drawn from, measured
servos and the world (a fitted robot file's ``[world]``: every trial's nominal is the twin in
that world, ``twin.trials.evaluate_trials``'s ``world``; recorded as ``world`` only when given).
Its ``to_dict`` *is* the settings part of config.json's evaluation and of best.json's provenance
(the keys runs have always written: a thesis run records only ``fitness``, ``fitness_version``,
``duration_s`` and ``pose_s``; the rest only when they differ from the thesis),
so runs recorded before it existed read back to the same spec.

``evaluate`` is the one place the choice is made between the thesis's plain evaluation
(``twin.evaluate``: one nominal world, distance or forward) and randomized / damaged / walk
trials (``twin.trials.evaluate_trials``); with the defaults it is ``twin.evaluate``'s, bit
for bit.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any, Mapping

import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.gait import THESIS_POSE_S
from gaitbot.protections import StallLimits
from gaitbot.twin.build import CheckedServoParams
from gaitbot.twin.evaluate import evaluate as plain_evaluate
from gaitbot.twin.fitness import FITNESS_KINDS, FITNESS_VERSIONS, PLAIN_KINDS
from gaitbot.twin.trials import RANKS, Damage, Randomize, conditions_seed, evaluate_trials
from gaitbot.world import check_world

# --noise with no --randomize: small per-agent perturbations, the thesis's own nondeterminism
NOISE_RANDOMIZE = "latency=0:0.02,jitter=2"
PLAIN_EXTRAS = ("distance_m", "forward_m", "upright", "min_height_m", "ok")


def _randomize(value: object) -> Randomize:
    if isinstance(value, Randomize):
        return value
    if isinstance(value, (str, type(None))):
        return Randomize.parse(value)
    if isinstance(value, Mapping):
        return Randomize.from_dict(value)
    raise GaitbotError(f"randomize: {value!r}; expected ranges such as 'friction=0.7:1.3' or 'transfer'")


def _damage(value: object) -> Damage:
    if isinstance(value, Damage):
        return value
    if value is None:
        return Damage()
    if isinstance(value, Mapping):
        return Damage.from_dict(value)
    raise GaitbotError(f"damage: {value!r}; expected {{'disabled': [JOINT…], 'locked': {{JOINT: DEG}}}}")


@dataclass(frozen=True)
class EvaluationSpec:
    """Every setting of an evaluation (see the module docstring); frozen, plain data in ``to_dict``.

    ``fitness``: "distance" (thesis), "forward" or "walk" (``twin.fitness``). ``duration_s``:
    simulated seconds per agent (thesis 20). ``pose_s``: seconds per pose (thesis 1/3).
    ``trials``: simulations per agent (K). ``randomize``: a ``Randomize`` (or its text or dict
    form). ``rank``: how the K trials combine ("mean", "q25", "min"). ``noise``: each agent
    draws its own conditions (with no ``randomize``: ``NOISE_RANDOMIZE``). ``damage``: a
    ``Damage`` (or its dict). ``seed``: the seed trial conditions are drawn from (a run's
    seed). ``servo_params``: measured servos by joint (``twin.evaluate.evaluate``'s form).
    ``world``: ``gaitbot.world`` factors every trial is centred on (None: the twin's own).
    """

    fitness: str = "distance"
    duration_s: float = 20.0
    pose_s: float = THESIS_POSE_S
    trials: int = 1
    randomize: Randomize = field(default_factory=Randomize)  # text, a dict or None: converted
    rank: str = "mean"
    noise: bool = False
    damage: Damage = field(default_factory=Damage)  # a dict or None: converted
    seed: int = 0
    servo_params: Mapping[str, Mapping[str, Any]] | None = None
    protect: StallLimits | None = None  # the robot's protections, for fitness "robot" (its [stall])
    world: Mapping[str, float] | None = None  # a robot file's [world] every trial is centred on

    def __post_init__(self) -> None:
        if self.fitness not in FITNESS_KINDS:
            raise GaitbotError(f"fitness: {self.fitness!r} is not a fitness kind; choose one of "
                               f"{', '.join(FITNESS_KINDS)}")
        for name, what in (("duration_s", "seconds (thesis 20)"), ("pose_s", "seconds (thesis 1/3)")):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
                raise GaitbotError(f"{name}: {v!r} must be a positive number of {what}")
            object.__setattr__(self, name, float(v))
        if isinstance(self.trials, bool) or not isinstance(self.trials, int) or not 1 <= self.trials <= 1000:
            raise GaitbotError(f"trials: {self.trials!r}; expected a whole number from 1 to 1000")
        if self.rank not in RANKS:
            raise GaitbotError(f"rank: {self.rank!r}; expected one of {', '.join(RANKS)}")
        randomize = _randomize(self.randomize)
        if self.noise and not randomize.active:
            randomize = Randomize.parse(NOISE_RANDOMIZE)
        randomize.check()
        object.__setattr__(self, "randomize", randomize)
        object.__setattr__(self, "damage", _damage(self.damage))
        object.__setattr__(self, "noise", bool(self.noise))
        object.__setattr__(self, "seed", int(self.seed))
        if self.servo_params is not None and not isinstance(self.servo_params, CheckedServoParams):
            # a checked table (its servos resolved once) is kept as it is, so nothing below checks again
            object.__setattr__(self, "servo_params", {j: dict(v) for j, v in self.servo_params.items()} or None)
        if isinstance(self.protect, Mapping):
            object.__setattr__(self, "protect", StallLimits(**self.protect))
        if self.world is not None:
            world = check_world(self.world, what="evaluation world")
            if world.get("noise_deg", 0.0):
                raise GaitbotError("evaluation world: noise_deg is not played in evolution (a replay cannot "
                                   "redraw sensor noise); leave it out")
            object.__setattr__(self, "world", world or None)

    @classmethod
    def of(cls, spec: "EvaluationSpec | None" = None, **settings: Any) -> "EvaluationSpec":
        """``spec`` itself, or one made of ``settings`` (field names; None values: the default).
        Giving both is a mistake (``TypeError``): a spec is passed whole."""
        if spec is not None:
            if settings:
                raise TypeError(f"give an EvaluationSpec or its settings, not both ({', '.join(settings)})")
            return spec
        return cls(**{k: v for k, v in settings.items() if v is not None})

    # --- what it is ------------------------------------------------------------------

    @property
    def fitness_version(self) -> str:
        return FITNESS_VERSIONS[self.fitness]

    @property
    def plain(self) -> bool:
        """The thesis's evaluation: one nominal world, an intact body, distance or forward."""
        return (self.fitness in PLAIN_KINDS and self.trials == 1 and not self.noise
                and not self.randomize.active and not self.damage.active and not self.world)

    @property
    def randomized(self) -> bool:
        return not self.plain and self.randomize.active

    def with_(self, **changes: Any) -> "EvaluationSpec":
        """A copy with ``changes`` (field names)."""
        return replace(self, **changes)

    # --- plain data ------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The settings as runs record them (config.json evaluation, best.json provenance)."""
        d: dict[str, Any] = {"fitness": self.fitness, "fitness_version": self.fitness_version,
                             "duration_s": self.duration_s, "pose_s": self.pose_s}
        d.update(self.beyond())
        return d

    def beyond(self) -> dict[str, Any]:
        """The past-the-thesis settings that differ from the defaults (none for a thesis run)."""
        d: dict[str, Any] = {}
        if self.trials != 1:
            d["trials"] = self.trials
        if self.randomize.active:
            d["randomize"] = self.randomize.to_dict()
        if self.rank != "mean":
            d["rank"] = self.rank
        if self.noise:
            d["noise"] = True
        if self.damage.active:
            d["damage"] = self.damage.to_dict()
        if not self.plain:
            d["trials_seed"] = self.seed
        if self.servo_params:
            d["servo_params"] = {j: dict(v) for j, v in self.servo_params.items()}
        if self.protect is not None:
            d["protect"] = asdict(self.protect)
        if self.world:
            d["world"] = dict(self.world)  # absent: the twin's own (every run before worlds)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "EvaluationSpec":
        """The spec of a config.json evaluation or a best.json provenance (absent keys: the
        thesis's values; ``trials_seed`` falls back to the provenance's run ``seed``)."""
        try:
            return cls(fitness=str(d.get("fitness", "distance")), duration_s=d.get("duration_s", 20.0),
                       pose_s=d.get("pose_s", THESIS_POSE_S), trials=int(d.get("trials", 1)),
                       randomize=d.get("randomize"), rank=str(d.get("rank", "mean")),
                       noise=bool(d.get("noise", False)), damage=d.get("damage"),
                       seed=int(d.get("trials_seed", d.get("seed", 0))), servo_params=d.get("servo_params"),
                       protect=d.get("protect"), world=d.get("world"))
        except (TypeError, ValueError) as exc:
            raise GaitbotError(f"evaluation settings: {exc}; the file is not one gaitbot wrote") from None

    # --- the evaluation --------------------------------------------------------------

    def evaluate(self, morph: Any, angles_deg: np.ndarray, *, nthread: int | None = None,
                 conditions: Mapping[str, Any] | None = None,
                 conditions_key: int | None = None) -> "Scores":
        """Score angle tables (n, n_poses, n_joints) degrees (or ``Gait`` values) on ``morph``.

        Returns ``Scores``: ``fitness`` (n,); ``extras`` name → (n,) measured terms
        (``PLAIN_EXTRAS`` for a plain evaluation, the trials' terms otherwise, with
        ``fitness_sd`` and ``ok``); ``per_trial`` (n, K) or None. ``conditions``: a chunk's share of a larger call's conditions
        (``{"key", "conditions", "sample_latency_s"}``, the Ray backend). ``conditions_key``:
        redraw the conditions of the call that had this key (a replay of one gait).
        """
        if self.plain:
            res = plain_evaluate(morph, angles_deg, duration_s=self.duration_s, pose_s=self.pose_s,
                                 fitness=self.fitness, nthread=nthread, servo_params=self.servo_params)
            extras = {k: np.asarray(getattr(res, k)) for k in PLAIN_EXTRAS}
            return Scores(np.asarray(res.fitness, dtype=float), extras, None, res.fitness_version, res)
        given: dict[str, Any] = {}
        if conditions is not None:
            given = {"conditions": conditions["conditions"], "sample_latency_s": conditions["sample_latency_s"]}
        elif conditions_key is not None and self.randomize.active:
            given = {"rng": conditions_seed(self.seed, int(conditions_key))}
        res = evaluate_trials(morph, angles_deg, duration_s=self.duration_s, pose_s=self.pose_s,
                              fitness=self.fitness, trials=self.trials, randomize=self.randomize,
                              damage=self.damage, rank=self.rank, common=not self.noise, seed=self.seed,
                              nthread=nthread, servo_params=self.servo_params, protect=self.protect,
                              world=self.world, **given)
        extras = {k: np.asarray(v, dtype=float) for k, v in res.terms.items()}
        extras["fitness_sd"] = res.per_trial.std(axis=1)
        extras["ok"] = res.ok
        return Scores(np.asarray(res.fitness, dtype=float), extras, res.per_trial, res.fitness_version, res)


@dataclass(frozen=True)
class Scores:
    """What ``EvaluationSpec.evaluate`` measured: ``fitness`` (n,) metres, ``extras`` name → (n,),
    ``per_trial`` (n, K) each trial's score (None for a plain evaluation), ``fitness_version``;
    ``result``: the underlying ``twin.evaluate.EvalResult`` or ``twin.trials.TrialResult``."""

    fitness: np.ndarray
    extras: Mapping[str, np.ndarray]
    per_trial: np.ndarray | None
    fitness_version: str
    result: Any = None
