"""Replay a saved gait the way the run that made it scored it (``gaitbot simulate``).

A run's best.json records in its ``provenance`` how its fitness was measured: the fitness
kind, ``duration_s``, ``pose_s``, the model, and past the thesis (docs/beyond.md) ``trials``,
``randomize``, ``rank``, ``noise``, ``damage``, ``trials_seed`` and — for randomized trials —
``conditions_key``, the CRC-32 of the control table of the generation that scored it (with
the seed it redraws that generation's conditions, ``twin.trials.conditions_seed``). With
those, ``replay`` plays the one gait under the same K conditions (common to every agent of a
generation) and gets the run's number bit for bit.

Not exactly replayable (``Replay.exact`` False, ``Replay.note`` says why, the score printed
is the nominal one: no randomization, one trial, the run's fitness kind and damage):
``noise`` runs (each agent drew its own conditions from its whole generation, and the walk
terms were sampled at all of that generation's latencies), and randomized runs whose
best.json predates ``conditions_key``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from gaitbot.errors import GaitbotError
from gaitbot.evolve.run import config_beside
from gaitbot.evolve.twin_backend import TwinEvaluator
from gaitbot.evolve.versions import (
    physics_differs,
    recorded_versions,
    running_versions,
    version_note,
)
from gaitbot.gait import Gait
from gaitbot.twin.morphology import Morphology, list_models, load_model
from gaitbot.twin.spec import EvaluationSpec
from gaitbot.twin.trials import Randomize

NOISE_NOTE = ("this run used --noise: each agent's conditions were drawn from its whole generation, "
              "which one gait cannot redraw; printing the nominal score (no randomization, one trial)")
NO_KEY_NOTE = ("this gait file records randomized trials but no conditions_key (made before gaitbot "
               "recorded it); printing the nominal score (no randomization, one trial)")


@dataclass(frozen=True)
class Replay:
    """What ``replay`` measured.

    ``row``: plain data (fitness, distance_m, forward_m, upright, min_height_m, ok, …).
    ``exact``: the evaluation is the one the run used for that gait (its provenance's
    settings, no override, and for randomized trials the same conditions) under the versions
    and twin that recorded it. ``note``: why the evaluation could not be the run's, or None.
    ``version_note``: the one line saying that other versions (or another twin) run now, so
    the number will differ from the recorded one; None when they are the same.
    ``recorded_fitness``: the gait file's own fitness, or None.
    """

    row: Mapping[str, Any]
    model: str
    fitness: str
    fitness_version: str
    duration_s: float
    trials: int
    rank: str
    randomized: bool
    damaged: bool
    exact: bool
    note: str | None
    version_note: str | None = None
    recorded_fitness: float | None = None

    @property
    def how(self) -> str:
        parts = []
        if self.trials > 1 or self.randomized:
            parts.append(f"{self.trials} trial{'s' if self.trials > 1 else ''}"
                         f"{' randomized' if self.randomized else ''}, {self.rank}")
        if self.damaged:
            parts.append("damaged")
        return "; ".join(parts) or "nominal"

    @property
    def how_text(self) -> str:
        return "" if self.how == "nominal" else f", {self.how}"


def _run_evaluation(path: Path, gait: Gait) -> tuple[Mapping[str, Any], Any] | None:
    """The twin run's ``(evaluation, Morphology)`` from config.json beside best.json, or None."""
    cfg = config_beside(path, gait.provenance.get("run"))
    if cfg is None:
        return None
    try:
        ev = cfg.get("evaluation") or {}
        if ev.get("kind") != "twin" or ev.get("model") != gait.model:
            return None
        return ev, Morphology.from_dict(ev["morphology"], source=f"{path.parent / 'config.json'} morphology")
    except (ValueError, KeyError, TypeError, AttributeError):
        return None  # not a twin run's config: fall back to the gait's model


def recorded_note(gait: Gait, path: str | os.PathLike | None) -> str | None:
    """The one line a replay of ``gait`` (read from ``path``) prints when it cannot promise the
    recorded number: other MuJoCo / numpy, or another twin (``evolve.versions.version_note``).

    The twin fingerprint is compared (a 1 s probe) when the run's config.json is beside the file.
    """

    cfg = config_beside(path, gait.provenance.get("run")) if path is not None else None
    running = running_versions()
    recorded = recorded_versions(gait.provenance, cfg)
    for versions in recorded:  # another MuJoCo / numpy, in either record, says it all
        if physics_differs(versions, running):
            return version_note(versions, running)
    if not recorded:
        return None
    twin_changed = None
    ev = (cfg or {}).get("evaluation") or {}
    fingerprint = ev.get("twin_fingerprint") or {}
    if "probe_sha256" in fingerprint:
        try:
            now = TwinEvaluator.from_description(ev, nthread=1).fingerprint()
            twin_changed = now["probe_sha256"] != fingerprint["probe_sha256"]
        except GaitbotError:
            twin_changed = None  # a config this gaitbot cannot rebuild: say what the versions say
    return version_note(recorded[0], running, twin_changed=twin_changed)


def gait_body(gait: Gait, *, path: str | os.PathLike | None = None, model: Any = None
              ) -> tuple[Any, Mapping[str, Mapping[str, float]] | None]:
    """The body a gait was scored on: ``(Morphology, servo_params or None)``.

    ``model`` (a built-in name, .toml path or ``Morphology``) overrides it, with catalog servos.
    Otherwise: the run's body and measured servos from config.json beside ``path`` (the gait
    file), else the gait's model (or ``provenance.model_file``) with the provenance's
    ``servo_params``. Replays, videos and torso traces all use this, so they show the servos
    the fitness was measured with.
    """
    morph, servo_params = _body(gait, path, model)
    if gait.joints != morph.joint_names:  # named here, where the file's name is known
        where = f"{path}: " if path is not None else ""
        if gait.model != morph.name:
            raise GaitbotError(f"{where}a gait for model {gait.model} ({', '.join(gait.joints)}) does not fit "
                               f"model {morph.name} ({', '.join(morph.joint_names)}); play it on {gait.model}")
        unknown = [j for j in gait.joints if j not in morph.joint_names]
        problem = (f"joint {unknown[0]!r} is not a joint of model {morph.name}" if unknown else
                   f"joints {', '.join(gait.joints)} are not model {morph.name}'s, in its order")
        raise GaitbotError(f"{where}{problem} ({', '.join(morph.joint_names)}); fix the joints in the file "
                           "or choose the model with --model")
    return morph, servo_params


def gait_world(gait: Gait) -> dict[str, float]:
    """The world a gait was scored in: its run's evaluation ``world`` (a fitted robot file's
    ``[world]``, recorded in best.json's provenance; {}: the twin's own, every run before)."""
    return dict(EvaluationSpec.from_dict(gait.provenance).world or {})


def _body(gait: Gait, path: str | os.PathLike | None, model: Any):

    if isinstance(model, Morphology):
        return model, None
    if model is not None:
        return load_model(model), None
    prov = gait.provenance
    run = _run_evaluation(Path(path), gait) if path is not None else None
    if run is not None:
        ev, morph = run
        return morph, ev.get("servo_params")
    name = gait.model
    if name not in list_models() and prov.get("model_file"):
        name = prov["model_file"]  # a gait evolved for a body described in a .toml file
    return load_model(name), prov.get("servo_params")


def replay(gait: Gait | str | os.PathLike, *, model: Any = None, duration_s: float | None = None,
           fitness: str | None = None, damage: Any = None, nthread: int | None = None) -> Replay:
    """Play ``gait`` (a ``Gait`` or a gait file) as its run scored it; options override the run's.

    ``model``: a built-in name, .toml path or ``Morphology`` (default: the run's body from
    config.json beside the file, else the gait's model / ``provenance.model_file``).
    ``duration_s``, ``fitness`` ("distance", "forward", "walk"): default the provenance's
    (else 20 s, distance). ``damage``: a ``twin.trials.Damage`` replacing the run's. The run's
    measured servos (``servo_params`` in config.json, else in the provenance) are used unless
    ``model`` is given.
    """
    overridden = duration_s is not None or fitness is not None or damage is not None or model is not None
    path = None
    if not isinstance(gait, Gait):
        path = Path(gait)
        gait = Gait.load(path)
    prov = gait.provenance
    morph, servo_params = gait_body(gait, path=path, model=model)
    spec = EvaluationSpec.from_dict(prov).with_(servo_params=servo_params)
    if duration_s is not None:
        spec = spec.with_(duration_s=float(duration_s))
    if fitness is not None:
        spec = spec.with_(fitness=fitness)
    if damage is not None:
        spec = spec.with_(damage=damage)
    key = prov.get("conditions_key")
    note = None
    if spec.randomize.active and (spec.noise or key is None):
        note = NOISE_NOTE if spec.noise else NO_KEY_NOTE
        spec = spec.with_(trials=1, randomize=Randomize(), noise=False)
    version_note = recorded_note(gait, path)
    exact = note is None and not overridden and version_note is None

    scores = spec.evaluate(morph, [gait], nthread=nthread, conditions_key=key)
    if spec.plain:
        row = dict(scores.result.row(0))
    else:
        terms = {k: float(v[0]) for k, v in scores.extras.items() if k not in ("ok", "fitness_sd")}
        row = {"fitness": float(scores.fitness[0]), "fitness_kind": spec.fitness,
               "fitness_version": spec.fitness_version,
               **terms, "upright": bool(terms["upright"] >= 0.5), "ok": bool(scores.extras["ok"][0]),
               "fitness_sd": float(scores.extras["fitness_sd"][0]),
               "per_trial": [float(x) for x in scores.per_trial[0]], "trials": spec.trials, "rank": spec.rank,
               "duration_s": spec.duration_s}
    trials, rank, randomize, damage = spec.trials, spec.rank, spec.randomize, spec.damage
    fitness, duration_s, version = spec.fitness, spec.duration_s, spec.fitness_version
    return Replay(row=row, model=morph.name, fitness=fitness, fitness_version=version, duration_s=duration_s,
                  trials=trials, rank=rank, randomized=randomize.active, damaged=damage.active,
                  exact=exact, note=note, version_note=version_note,
                  recorded_fitness=gait.fitness)
