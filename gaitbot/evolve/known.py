"""Known fitness: a deterministic evaluation's scores reused instead of simulated again.

The twin is deterministic: a genome scored under the same conditions gets the same fitness
and the same side results (extras) bit for bit. Yet the thesis's loop re-simulates the 7
elites every generation, and a child identical to a parent (no mutation, both parents the
same agent or the cut in a stretch where they agree) or to another child is simulated again:
about half of every generation's simulations recompute known numbers. So the run loop
(``gaitbot.evolve.run.evaluate_known``) simulates only the distinct genomes it does not
know, in one call, and fills in the rest from ``KnownScores``.

**When a known score is valid.** A score is reused only under the same *scope*, which the
evaluator names per call (``reuse_scope(genomes)``; see ``TwinEvaluator.reuse_scope``):

- the thesis's evaluation (and past it: ``walk``, ``--trials K`` without ``--randomize``,
  damage, measured servos): a function of the genome alone, one scope for the whole run;
- ``--randomize`` (common random numbers): the K trial conditions are drawn from the run seed
  and the ``conditions_key`` of the *whole call* (every genome of the generation, in order),
  and every agent of the call meets the same K conditions. So duplicates within a generation
  are simulated once, but a score is reused in a later generation only if that generation's
  key is the same (its population identical, in the same order): in practice never, so such
  runs simulate every distinct genome of every generation;
- ``--noise``: each agent draws its own conditions (from the call's key and its index), so
  no score is ever reused (scope None) and everyone is simulated, duplicates too.

An evaluator that is not a ``run.ReusingEvaluator`` (a plain Python callable) is always called on the whole
population; wrap a deterministic one in ``Deterministic`` to reuse its scores.

**What is kept.** The scores of the generation just evaluated (every agent of it, under its
scope): they cover the next generation's elites, every child identical to one of its parents
(ranks 1–8, the culled rank 8 included) and, within a generation, identical children. An
older genome reappearing is simulated again (measured on thesis-2: that saves under 1 % of the
simulations, benchmarks/bench_cache.py), and the checkpoint stays small (15 entries). The
known scores are part of checkpoint.json (``"known"``), so a resumed run reuses exactly what
the uninterrupted one would; an old checkpoint without them resumes with none (the results
are the same, only that generation simulates everyone).

**Exactness.** Each entry keeps the fitness and every extra as JSON numbers (floats by their
shortest repr, which parses back to the same bits; non-finite floats as "nan", "inf",
"-inf") and the arrays' dtypes and key order, so a generation assembled from known scores is
the ``Evaluation`` the simulation would return, and lineage.jsonl, history.csv and best.json
are byte for byte those of a run that simulates everyone (``--reevaluate``; tested).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np


class Deterministic:
    """A deterministic evaluation as a plain callable, declared so: its scores may be reused.

    ``fn``: genomes (n, L) uint8 → ``Evaluation`` or fitness (n,), a function of each genome
    alone (not of the other genomes of the call, nor of the call's order or time).
    """

    def __init__(self, fn: Callable[[np.ndarray], Any]) -> None:
        self.fn = fn

    def __call__(self, genomes: np.ndarray) -> Any:
        return self.fn(genomes)

    def reuse_scope(self, genomes: np.ndarray) -> str:
        return "genome"

    def score_rows(self, genomes: np.ndarray, rows: Sequence[int]) -> Any:
        return self.fn(np.asarray(genomes)[list(rows)])


def _to_json(x: Any) -> Any:
    """A numpy scalar as exact JSON data (floats that are not finite as text)."""
    x = x.item() if isinstance(x, np.generic) else x
    if isinstance(x, float) and not math.isfinite(x):
        return repr(x)  # "nan", "inf", "-inf": float() reads them back
    return x


def _from_json(x: Any, dtype: np.dtype) -> Any:
    return float(x) if isinstance(x, str) and dtype.kind == "f" else x


@dataclass
class KnownScores:
    """Scores already simulated, by (scope, genome): fitness and extras, exact.

    ``dtypes``: name → numpy dtype string of ``fitness`` then each extra, in the evaluator's
    order. ``entries``: (scope, genome as "0101…") → values in ``dtypes``' order.
    """

    dtypes: dict[str, str] = field(default_factory=dict)
    entries: dict[tuple[str, str], list[Any]] = field(default_factory=dict)

    def add(self, scope: str, genomes: Sequence[str], fitness: np.ndarray,
            extras: Mapping[str, np.ndarray]) -> None:
        """Record the scores of ``genomes`` (one simulation's results) under ``scope``."""
        arrays = {"fitness": np.asarray(fitness), **{k: np.asarray(v) for k, v in extras.items()}}
        found = {k: v.dtype.str for k, v in arrays.items()}
        if self.dtypes and found != self.dtypes:
            raise ValueError(f"evaluator: results changed form ({found} after {self.dtypes}); a reusable "
                             "evaluation must return the same fields every call")
        self.dtypes = found
        for i, g in enumerate(genomes):
            self.entries[(scope, g)] = [_to_json(v[i]) for v in arrays.values()]

    def evaluation(self, scope: str, genomes: Sequence[str]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(fitness (n,), extras) of ``genomes``, all known under ``scope``, as the simulation gave them."""
        rows = [self.entries[(scope, g)] for g in genomes]
        out = {}
        for j, (name, dt) in enumerate(self.dtypes.items()):
            dtype = np.dtype(dt)
            out[name] = np.array([_from_json(r[j], dtype) for r in rows], dtype=dtype)
        fitness = out.pop("fitness")
        return fitness, out

    def keep_only(self, scope: str, genomes: Sequence[str]) -> None:
        """Forget every entry but those of ``genomes`` under ``scope`` (the generation just scored)."""
        self.entries = {(scope, g): self.entries[(scope, g)] for g in dict.fromkeys(genomes)}

    def to_dict(self) -> dict[str, Any]:
        return {"dtypes": dict(self.dtypes),
                "entries": [{"scope": s, "genome": g, "values": v} for (s, g), v in self.entries.items()]}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None) -> "KnownScores":
        if d is None:
            return cls()
        n = len(d["dtypes"])
        entries = {}
        for e in d["entries"]:
            if len(e["values"]) != n:
                raise ValueError(f"known score of {e['genome'][:16]}…: {len(e['values'])} values, expected {n}")
            entries[(str(e["scope"]), str(e["genome"]))] = list(e["values"])
        return cls(dict(d["dtypes"]), entries)
