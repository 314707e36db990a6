"""Exact early stopping: an agent ranked by the worst of its worlds stops playing once it cannot matter.

A robot run (``gaitbot evolve --robot``) scores every agent in K worlds and ranks it by the
worst of them (``rank="min"``). An agent's *running worst* — the minimum over the worlds it has
played so far — can only fall as it plays more, so it is an upper bound of its final score.
Of a generation, only the first ``keep`` ranks matter for selection: the thesis GA keeps ranks
1–7 and draws parents from ranks 1–8 (``keep = max(elites, parent candidates)``), the best so
far is rank 1, and a robot run's held-out choice takes its candidates from those ranks too
(``evolve.held_out``). So an agent whose running worst is already below the final score of
``keep`` other agents can never reach those ranks, and its remaining worlds are not simulated.

The order of play (``decide``), our choice:

1. the first ``keep`` agents of the call play all K worlds (the population is stored elites
   first, so these are last generation's best: likely the best again); their scores are exact;
2. every other agent plays the hardest world (the lowest mean score of the exact agents,
   ties by index) and stops if ``keep`` agents with exact scores are strictly above it;
3. the others play their remaining worlds and are exact too.

Three calls of the rollout, not one per world: a call has a fixed cost of its own (the
schedule's blocks are stepped for however few simulations it holds), measured on thesis-2 at
about four simulations' worth, so stopping after every world cost more than it saved.

What it changes, and what it does not. Ranks 1..``keep`` hold the same agents with the same
scores and terms bit for bit as playing every world (``--exhaustive``; each simulation is the
one the whole call would run: same conditions, same block edges, ``twin.trials``'s
``sample_latency_s``), so selection, lineage (parents, origins), best.json and the held-out
choice are identical. An agent stopped early is recorded with its running worst as its
fitness (an upper bound), its terms averaged over the worlds it played, and ``"worlds"`` (how
many) in lineage.jsonl; it ranks after the first ``keep`` either way, but the order among the
stopped agents, and history.csv's ``mean``, ``median`` and ``worst`` (taken over every agent's
recorded fitness) differ from an exhaustive run's: they read higher (never lower).
"""

from __future__ import annotations

from typing import Callable, Mapping, Sequence

import numpy as np

#: ``play(agents, worlds)`` → (scores (len(agents), len(worlds)), terms name → same shape):
#: each listed agent plays each listed world, exactly as in the whole call.
Play = Callable[[Sequence[int], Sequence[int]], tuple[np.ndarray, Mapping[str, np.ndarray]]]


def decide(play: Play, n: int, k: int, keep: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Play ``n`` agents in ``k`` worlds until ranks 1..``keep`` (by the worst world) are decided.

    Returns (scores (n, k), terms name → (n, k)); a world an agent did not play is NaN.
    """
    scores = np.full((n, k), np.nan)
    terms: dict[str, np.ndarray] = {}

    def record(agents: Sequence[int], worlds: Sequence[int]) -> None:
        s, t = play(agents, worlds)
        rows, cols = np.ix_(list(agents), list(worlds))
        scores[rows, cols] = s
        for name, v in t.items():
            terms.setdefault(name, np.full((n, k), np.nan))[rows, cols] = v

    first = list(range(min(keep, n)))
    record(first, list(range(k)))
    if n <= keep:
        return scores, terms
    order = [int(w) for w in np.argsort(scores[first].mean(axis=0), kind="stable")]
    rest = list(range(len(first), n))
    for worlds in (order[:1], order[1:]):
        rest = [i for i in rest if not stopped(scores, i, keep)]
        if not rest or not worlds:
            break
        record(rest, sorted(worlds))
    return scores, terms


def stopped(scores: np.ndarray, i: int, keep: int) -> bool:
    """Agent ``i`` cannot reach ranks 1..``keep``: that many agents that played every world
    score strictly above its running worst (the minimum over the worlds it played)."""
    played = ~np.isnan(scores[i])
    if not played.any():
        return False
    exact = ~np.isnan(scores).any(axis=1)
    return int((scores[exact].min(axis=1) > scores[i, played].min()).sum()) >= keep


def summarize(scores: np.ndarray, terms: Mapping[str, np.ndarray]) -> tuple[np.ndarray, dict[str, np.ndarray],
                                                                             np.ndarray, np.ndarray]:
    """(fitness (n,), terms name → (n,), fitness_sd (n,), worlds played (n,)) over each agent's
    played worlds: for an agent that played every world, exactly ``twin.trials``'s min, mean and
    standard deviation over its K worlds (the same reductions of the same numbers)."""
    n, k = scores.shape
    played = (~np.isnan(scores)).sum(axis=1)
    fitness, sd = np.empty(n), np.empty(n)
    out = {name: np.empty(n) for name in terms}
    full = played == k
    fitness[full] = scores[full].min(axis=1)
    sd[full] = scores[full].std(axis=1)
    part = ~full
    if part.any():
        fitness[part] = np.nanmin(scores[part], axis=1)
        sd[part] = np.nanstd(scores[part], axis=1)
    for name, v in terms.items():
        out[name][full] = v[full].mean(axis=1)
        if part.any():
            out[name][part] = np.nanmean(v[part], axis=1)
    return fitness, out, sd, played
