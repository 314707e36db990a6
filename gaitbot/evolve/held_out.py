"""Choose a robot run's best gait on worlds the GA never saw (issue 14: selection vs report).

A run that evolves for transfer (``Randomize.transfer()``: K random worlds per generation, the
nominal twin among them) ranks every generation under that generation's worlds. Its best so
far is then the agent that was luckiest with its draw as much as the most robust one. So at
the end of such a run, the ``CANDIDATES`` best distinct genomes of the whole lineage (by the
fitness the GA gave them, among the ranks selection kept or could breed from: 1–8 of the thesis
GA, so an agent stopped early by ``evolve.early_stop`` is never a candidate) are replayed in ``WORLDS`` held-out worlds: the nominal twin and
each factor of the report's suite (transfer-v2's model factors and latency) alone near both ends of its range, and joint draws from a seed the
GA's draws never use (``held_out_models``). The candidate with the highest 10th percentile of
distance there becomes best.json, with the held-out figures in
its provenance (``held_out``); its own fitness and terms stay the ones the run recorded, so
``gaitbot simulate`` replays it exactly. Deterministic: the same run gives the same choice,
resumed or not (a resumed run re-selects at its end).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from gaitbot.evolve.ga import GAConfig
from gaitbot.evolve.run import load_config, read_lineage, search_config
from gaitbot.evolve.twin_backend import TwinEvaluator, best_writer
from gaitbot.twin.evaluate import compiled_model
from gaitbot.twin.perturb import model_part
from gaitbot.twin.transfer import NOMINAL, SUITE_VERSION, SUITES, perturbed_model
from gaitbot.twin.trials import Randomize, evaluate_trials, trial_conditions

CANDIDATES = 12
DRAWS = 6
CORNER = 0.8  # one-factor selection worlds sit 80 % of the way to the ends of the suite's ranges
SEED_SALT = 0x4E1D  # held-out draws: generator seeded [run seed, SEED_SALT], never the GA's
#: The suite whose factors the selection worlds vary: the report's own (``gaitbot transfer``'s
#: default), so no factor the transfer figure perturbs is one the choice never saw. Its model
#: factors and latency; backlash and sensor noise act on the commands, which ``evaluate_trials``
#: does not draw, so the selection leaves those two out.
SELECTION_SUITE = SUITE_VERSION


def selection_factors():
    """The factors ``held_out_models`` varies (``SELECTION_SUITE``'s model factors and latency)."""
    return [f for f in SUITES[SELECTION_SUITE] if f.kind == "model" or f.name == "latency_s"]


def evolves_for_transfer(evaluation: Mapping[str, Any]) -> bool:
    """The run's evaluation is the robot default (randomized worlds with the nominal twin)."""
    r = evaluation.get("randomize")
    return isinstance(r, Mapping) and bool(r.get("nominal_trial"))


def held_out_models(base, seed: int, draws: int = DRAWS) -> tuple[list[Any], list[float]]:
    """The selection worlds: the nominal twin; each factor of ``selection_factors`` alone at
    ``CORNER`` of the way from the twin to either end of its range; ``draws`` joint draws of
    all of them (from ``seed``, salted: never the GA's draws). The report (``gaitbot
    transfer``) uses the full ranges and its own seed, so it is not scored on these worlds."""

    rng = np.random.default_rng([int(seed), SEED_SALT])
    factors = selection_factors()
    worlds: list[dict[str, float]] = [{}]
    for f in factors:
        mid = NOMINAL[f.name]
        worlds += [{f.name: mid + CORNER * (end - mid)} for end in (f.low, f.high) if end != mid]
    worlds += [{f.name: float(rng.uniform(f.low, f.high)) for f in factors} for _ in range(draws)]
    return [perturbed_model(base, w) for w in worlds], [w.get("latency_s", 0.0) for w in worlds]


def world_count(draws: int = DRAWS) -> int:
    """How many selection worlds ``held_out_models`` makes (without building them)."""
    factors = selection_factors()
    return 1 + sum(end != NOMINAL[f.name] for f in factors for end in (f.low, f.high)) + draws


def select_best(run_dir: str | os.PathLike, *, candidates: int = CANDIDATES, draws: int = DRAWS,
                nthread: int | None = None) -> dict[str, Any]:
    """Replay the run's best distinct genomes in held-out worlds; write the winner to best.json.

    Returns the ``held_out`` record (also in best.json's provenance).
    """

    run_dir = Path(run_dir)
    cfg = load_config(run_dir)
    ev = TwinEvaluator.from_description(cfg["evaluation"], nthread=nthread)
    seen: dict[str, tuple[int, Mapping[str, Any]]] = {}
    ga = search_config(cfg)
    kept = max(ga.elites, ga.n_candidates) if isinstance(ga, GAConfig) else ga.population
    for record in read_lineage(run_dir):
        for agent in record["agents"][:kept]:  # the ranks selection kept or could breed from
            g = agent["genome"]
            if g not in seen or agent["fitness"] > seen[g][1]["fitness"]:
                seen[g] = (int(record["generation"]), agent)
    pool = sorted(seen.items(), key=lambda kv: -kv[1][1]["fitness"])[:candidates]
    if not pool:
        return {}
    genomes = [g for g, _ in pool]
    gaits = [ev.gait(g) for g in genomes]
    base = compiled_model(ev.morphology, ev.servo_params or None)
    world = dict(ev.spec.world or {})
    if world:  # a fitted robot's run: the held-out worlds are centred on its world, as its training worlds
        base = perturbed_model(base, model_part(world))
    models, latency = held_out_models(base, int(cfg["seed"]), draws)
    cond = trial_conditions(ev.morphology, len(models), np.random.default_rng(0), Randomize())
    cond["latency_s"] = np.asarray(latency)
    robot = ev.fitness == "robot"  # then a trip or a flip counts in the held-out worlds too
    res = evaluate_trials(ev.morphology, gaits, duration_s=ev.duration_s, pose_s=ev.pose_s,
                          fitness="robot" if robot else "distance", trials=len(models), conditions=cond,
                          models=models, nthread=nthread, servo_params=ev.servo_params or None,
                          protect=ev.spec.protect if robot else None, world=world)
    p10 = np.percentile(res.per_trial, 10, axis=1)  # a gait must walk in nearly every world
    i = int(np.argmax(p10))
    generation, agent = pool[i][1]
    record = {"candidates": len(pool), "worlds": len(models), "seed": [int(cfg["seed"]), SEED_SALT],
              "p10_m": float(p10[i]), "nominal_m": float(res.per_trial[i, 0]),
              "median_m": float(np.median(res.per_trial[i])), "ga_rank_of_choice": i + 1}
    best_writer(run_dir, ev, int(cfg["seed"]))({"generation": generation, "genome": genomes[i], "fitness": agent["fitness"],
                                                "extras": {**agent["extras"], "held_out": record}})
    return record

