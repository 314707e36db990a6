"""The thesis's experiment (THESIS.md §6): models 1, 2 and 3, several seeds, one figure.

Layout of an experiment folder::

    experiment.json          the design: models, seeds, generations, fitness, duration_s, pose_s,
                             reevaluate (every agent simulated every generation; default false)
    <model>/seed<k>/         one ordinary run folder per (model, seed), resumable on its own
    experiment.png           best-so-far per generation, one line per model (median over
                             seeds), a band from the lowest to the highest seed
    summary.json             per model and seed: generations done, final best, the upright flag
                             of the best gait; per model: median / mean / min / max over seeds;
                             the ranking by median final best

Runs go seed-major (every model's seed 0, then every model's seed 1, …), so a design cut
short by time still compares all models on the seeds it finished. The thesis's ranking to
compare against: model 2 > model 3 > model 1.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import statistics
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.evolve.ga import THESIS_GENERATIONS
from gaitbot.evolve.run import (
    CONFIG,
    GenerationStats,
    RunFolderError,
    RunResult,
    check_new_run_dir,
    checkpoint_generation,
    read_history,
    read_lineage,
)
from gaitbot.files import write_json_atomic

EXPERIMENT_FORMAT = "gaitbot.experiment/1"
THESIS_MODELS = ("thesis-1", "thesis-2", "thesis-3")
THESIS_RANKING = ("thesis-2", "thesis-3", "thesis-1")


def run_dir_of(out: Path, model: str, seed: int) -> Path:
    return out / model / f"seed{seed}"


def plan(out: str | os.PathLike, *, models: Sequence[str] = THESIS_MODELS, seeds: Sequence[int] = (0, 1, 2),
         generations: int = THESIS_GENERATIONS, fitness: str = "distance", duration_s: float = 20.0,
         pose_s: float = 1.0 / 3.0, reevaluate: bool = False) -> dict[str, Any]:
    """Make a new experiment folder with its experiment.json; refuses a non-empty folder.

    ``reevaluate``: every run simulates every agent every generation (``twin_backend.evolve``'s).
    """
    if not models:
        raise GaitbotError("models: empty; name at least one model")
    if not seeds or len(set(seeds)) != len(seeds):
        raise GaitbotError(f"seeds: {list(seeds)}; give distinct seeds")
    out = check_new_run_dir(out)
    design = {"format": EXPERIMENT_FORMAT, "models": list(models), "seeds": [int(s) for s in seeds],
              "generations": int(generations), "fitness": fitness, "duration_s": float(duration_s),
              "pose_s": float(pose_s), "reevaluate": bool(reevaluate), "thesis_ranking": list(THESIS_RANKING)}
    write_json_atomic(Path(out) / "experiment.json", design)
    return design


def load_design(out: str | os.PathLike) -> dict[str, Any]:
    path = Path(out) / "experiment.json"
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RunFolderError(f"{out}: no experiment.json, so not an experiment folder") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise RunFolderError(f"{path}: cannot read ({exc})") from None
    if d.get("format") != EXPERIMENT_FORMAT:
        raise RunFolderError(f"{path}: not a {EXPERIMENT_FORMAT} file")
    return d


def update_design(out: str | os.PathLike, *, generations: int | None = None,
                  seeds: int | None = None) -> dict[str, Any]:
    """Change an experiment's target: ``generations`` per run, and/or grow to ``seeds`` seeds.

    New seeds are the lowest integers not yet in the design (0, 1, 2, … for a design made by
    ``plan``). Returns the (rewritten, if changed) design. Seeds are only ever added: the runs
    already made stay part of the experiment, so asking for fewer seeds than it has is refused.
    """
    out = Path(out)
    d = load_design(out)
    changed = False
    if generations is not None and generations != d["generations"]:
        if generations < 1:
            raise GaitbotError(f"generations: {generations}; need at least 1")
        d["generations"] = int(generations)
        changed = True
    if seeds is not None:
        if seeds < len(d["seeds"]):
            raise GaitbotError(f"seeds: {seeds}; this experiment already has {len(d['seeds'])} "
                               f"({d['seeds']}), and seeds are only added, never dropped")
        added = [k for k in range(seeds) if k not in d["seeds"]][: seeds - len(d["seeds"])]
        if added:
            d["seeds"] = d["seeds"] + added
            changed = True
    if changed:
        write_json_atomic(out / "experiment.json", d)
    return d


def run_experiment(out: str | os.PathLike, *, generations: int | None = None, seeds: int | None = None,
                   nthread: int | None = None,
                   on_generation: Callable[[str, int, GenerationStats], None] | None = None,
                   should_stop: Callable[[], bool] | None = None, plot_every: int = 25) -> bool:
    """Run (or continue) every run of the design in ``out``; returns True when all are done.

    Each run is started or resumed exactly (see ``gaitbot.evolve.run``); the figure and the
    summary are redrawn after each run. ``generations`` and ``seeds`` change the design's
    target (see ``update_design``; a run already past a smaller target keeps its generations;
    summaries compare the first ``generations``). ``on_generation(model, seed, stats)`` reports
    progress.
    """
    out = Path(out)
    d = update_design(out, generations=generations, seeds=seeds)
    for seed in d["seeds"]:
        for model in d["models"]:
            cb = (lambda s, m=model, k=seed: on_generation(m, k, s)) if on_generation else None
            result = run_one(out, model, seed, d, nthread=nthread, on_generation=cb, should_stop=should_stop,
                             plot_every=plot_every)
            if result is None:  # its generations were complete already
                continue
            summarize(out)
            if result.interrupted:
                return False
    summarize(out)
    return True


def run_one(out: str | os.PathLike, model: str, seed: int, design: Mapping[str, Any], *,
            nthread: int | None = None, on_generation: Callable[[GenerationStats], None] | None = None,
            should_stop: Callable[[], bool] | None = None, plot_every: int = 25) -> RunResult | None:
    """One run of an experiment, the one way both backends run it (``run_experiment`` here,
    ``backends.sweep_run`` on a Ray worker): start it, or resume it from its checkpoint, to the
    design's generations; then its closing steps, ``execute.finish``'s, so that it ends as
    ``gaitbot evolve`` ends a run (a robot-default run's best.json is the held-out choice, with
    its transfer figure). No video: an experiment is read from its summary and figure, and a
    worker may have no OpenGL. Returns the generations' result (None: they were complete).
    """
    from gaitbot.evolve import execute, twin_backend

    rd = run_dir_of(Path(out), model, seed)
    result: RunResult | None = None
    if (rd / CONFIG).exists():
        if checkpoint_generation(rd) < int(design["generations"]):
            result = twin_backend.resume(rd, generations=int(design["generations"]), nthread=nthread,
                                         on_generation=on_generation, should_stop=should_stop,
                                         plot_every=plot_every)
    else:
        if rd.exists() and any(rd.iterdir()):
            raise RunFolderError(f"{rd}: not empty and holds no run; remove it and resume the experiment")
        result = twin_backend.evolve(model, out=rd, seed=seed, generations=int(design["generations"]),
                                     fitness=design["fitness"], duration_s=design["duration_s"],
                                     pose_s=design["pose_s"], nthread=nthread, on_generation=on_generation,
                                     should_stop=should_stop, plot_every=plot_every,
                                     reevaluate=bool(design.get("reevaluate", False)))
    if result is None or not result.interrupted:
        execute.finish(rd, nthread=nthread, render=False)
    return result


def model_summary(finals: Sequence[float], upright: Sequence[Any]) -> dict[str, Any]:
    """One model's part of summary.json: its seeds' final bests, their median / mean / min /
    max, and the upright flags of the best gaits (``summarize`` and ``rerecord`` both)."""
    finals = [float(f) for f in finals]
    return {"best_at_compared": finals, "median": statistics.median(finals), "mean": statistics.fmean(finals),
            "min": min(finals), "max": max(finals), "best_upright": list(upright)}


def models_ranking(models: dict[str, Any]) -> dict[str, Any]:
    """summary.json's comparison of the models (each a ``model_summary``): the ranking by
    median, the pairwise seed tests, and whether the ranking is the thesis's."""
    ranking = sorted(models, key=lambda m: -models[m]["median"])
    pairs = []
    for a, b in itertools.combinations(ranking, 2):
        share, p_value = compare_seeds(models[a]["best_at_compared"], models[b]["best_at_compared"])
        pairs.append({"ahead": a, "behind": b, "share_of_seed_pairs_won": share, "p_value": p_value})
    return {"ranking_by_median": ranking, "pairwise": pairs, "thesis_ranking": list(THESIS_RANKING),
            "agrees_with_thesis": ranking == list(THESIS_RANKING) if len(ranking) == 3 else None}


def summarize(out: str | os.PathLike, *, at: int | None = None) -> dict[str, Any]:
    """Write summary.json and experiment.png; returns the summary.

    Models are compared at generation count ``at``: every run that has reached it counts,
    each with its best so far after ``at`` generations. Default: the design's generations,
    or, while some model has no run that far, the most generations every model has at least
    one run at. Runs short of ``at`` are listed as left out.
    """
    from gaitbot.evolve.plot import plot_experiment

    out = Path(out)
    d = load_design(out)
    histories: dict[str, dict[int, list[dict[str, float]]]] = {}
    for model in d["models"]:
        histories[model] = {}
        for seed in d["seeds"]:
            rows = read_history(run_dir_of(out, model, seed))
            if rows:
                histories[model][seed] = rows
    reached = {m: max((len(r) for r in h.values()), default=0) for m, h in histories.items()}
    if at is None:
        at = min([d["generations"], *(v for v in reached.values() if v > 0)])
    if at < 1:
        at = 1
    per_model: dict[str, Any] = {}
    curves: dict[str, np.ndarray] = {}
    for model, runs in histories.items():
        used = {seed: rows for seed, rows in runs.items() if len(rows) >= at}
        if not used:
            continue
        curves[model] = np.array([[r["best_so_far"] for r in rows[:at]] for rows in used.values()])
        finals = [float(c[-1]) for c in curves[model]]
        tops = {}
        for seed in used:
            lineage = read_lineage(run_dir_of(out, model, seed))
            tops[seed] = max((a for g in lineage[:at] for a in g["agents"][:1]), key=lambda a: a["fitness"])
        per_model[model] = {
            "seeds": list(used), **model_summary(finals, [tops[s]["extras"].get("upright") for s in used]),
            "generation0_best": [float(used[s][0]["best"]) for s in used],   # best of 15 random gaits
            "non_physics_share": [_non_physics_share(used[s]) for s in used],
            "generations_done": {str(s): len(r) for s, r in runs.items()},
            "left_out_short": [s for s in runs if s not in used]}
    summary = {"design": d, "generations_compared": at, "models": per_model, **models_ranking(per_model)}
    write_json_atomic(out / "summary.json", summary)
    if curves:
        plot_experiment(curves, out / "experiment.png",
                        title=f"thesis GA, best {d['fitness']} so far per generation, "
                              f"{d['duration_s']:g} s evaluations",
                        ylabel=f"best {d['fitness']} so far (m)")
    return summary


EXACT_TEST_MAX_SPLITS = 200_000


def compare_seeds(a: Sequence[float], b: Sequence[float]) -> tuple[float, float | None]:
    """How clearly the runs ``a`` beat the runs ``b`` (final best distances, one per seed).

    Returns ``(share, p_value)``: ``share`` is the fraction of (seed of a, seed of b) pairs in
    which a's run went further (a tie counts half; the Mann-Whitney U over n·m); ``p_value`` is
    the exact two-sided permutation p of that U: the fraction of all ways to split the pooled
    runs into groups of len(a) and len(b) whose U is at least as far from n·m/2. With 3 seeds
    against 3 the smallest possible p is 0.1, with 5 against 5 it is 0.008. ``None`` when the
    splits exceed ``EXACT_TEST_MAX_SPLITS`` (no approximation is offered instead).
    """
    n, m = len(a), len(b)
    if not n or not m:
        raise GaitbotError("compare_seeds: both groups need at least one run")
    u = sum(1.0 if x > y else 0.5 if x == y else 0.0 for x in a for y in b)
    if math.comb(n + m, n) > EXACT_TEST_MAX_SPLITS:
        return u / (n * m), None
    pooled = [*a, *b]
    # mid-ranks (1-based), so ties give U's half points: U = rank sum of a's group - n(n+1)/2
    ranks = [sum(y < x for y in pooled) + (sum(y == x for y in pooled) + 1) / 2 for x in pooled]
    centre, offset = n * m / 2, n * (n + 1) / 2
    far = abs(u - centre) - 1e-9
    hits = total = 0
    for group in itertools.combinations(range(n + m), n):
        total += 1
        hits += abs(sum(ranks[g] for g in group) - offset - centre) >= far
    return u / (n * m), hits / total


def _non_physics_share(rows: Sequence[dict[str, float]]) -> float | None:
    """1 - (time inside the evaluator) / (run wall time), from history.csv's time columns."""
    if not rows or "evaluate_s" not in rows[0] or not rows[-1]["elapsed_s"]:
        return None
    return 1.0 - sum(r["evaluate_s"] for r in rows) / rows[-1]["elapsed_s"]


__all__ = ["plan", "load_design", "update_design", "run_experiment", "summarize", "compare_seeds",
           "THESIS_MODELS", "THESIS_RANKING", "run_dir_of"]
