"""The thesis's genetic algorithm (THESIS.md §5): its settings and its operators.

One generation, exactly as the thesis runs it (defaults are the thesis's numbers):

1. every agent of the population (15) is evaluated, the elites too;
2. the agents are ranked by fitness, best first;
3. ranks 1–7 (the "keep group", ``elites``) pass to the next generation unchanged;
4. 4 pairs of parents are drawn, each parent independently and with replacement from
   ranks 1–8 with odds 30/20/20/10/10/5/3/2 % (the same agent may be both parents);
5. each pair is crossed at one point to give 2 children;
6. each child, with probability 1/2, has k distinct bits flipped, k uniform in 2..30;
7. the 8 children replace ranks 8–15.

Choices where the thesis is silent, **(our reading)**:

- *Ties* in fitness are broken by the agent's index in the population, lower first. The
  population is stored elites first (in their previous rank order), then the children in
  the order they were made, so an incumbent keeps its place against a newcomer with the
  same score, and the ranking is a pure function of (fitness, order).
- A fitness that is NaN ranks below every number (it never happens with the twin; a
  broken evaluation must not win).
- The crossover cut is uniform in 1..L-1: child A is ``a[:cut] + b[cut:]``, child B is
  ``b[:cut] + a[cut:]``, so both children always mix both parents.
- Mutation is decided per child (not per pair).
- The order of random draws in one generation is fixed: the 8 parent ranks in one call
  (pair 1 parent A, pair 1 parent B, pair 2 parent A, …), then for each pair its cut, then
  for child A: mutate?, k, positions; then the same for child B.

Everything here is plain data: genomes are ``(n, L)`` arrays of ``uint8`` 0/1, fitness is
``(n,)`` float, and every random choice comes from the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from gaitbot.errors import GaitbotError

#: A run's default length, every entry point's (THESIS.md: the reported runs went past 500 generations).
THESIS_GENERATIONS = 500

THESIS_PARENT_ODDS_PCT = (30.0, 20.0, 20.0, 10.0, 10.0, 5.0, 3.0, 2.0)


class GAConfigError(GaitbotError):
    """A GA configuration that does not add up; the message names the setting."""


@dataclass(frozen=True)
class GAConfig:
    """Every number of the GA, each defaulting to the thesis's value.

    ``population``          agents per generation (thesis 15)
    ``elites``              ranks 1..elites kept unchanged (thesis 7); the rest are replaced
                            by children, so ``population - elites`` must be even (pairs)
    ``parent_odds_pct``     chance in % of drawing rank 1, 2, …; its length is the number of
                            parent candidates (thesis: ranks 1–8, 30/20/20/10/10/5/3/2)
    ``mutation_prob``       chance that a child is mutated (thesis 1/2)
    ``mutation_min_bits``,
    ``mutation_max_bits``   a mutated child has k distinct bits flipped, k uniform in
                            min..max inclusive (thesis 2..30)
    ``generations``         generations to evaluate, numbered 0..generations-1 (generation 0
                            is the random population); the thesis ran 500 and more
    """

    population: int = 15
    elites: int = 7
    parent_odds_pct: tuple[float, ...] = THESIS_PARENT_ODDS_PCT
    mutation_prob: float = 0.5
    mutation_min_bits: int = 2
    mutation_max_bits: int = 30
    generations: int = THESIS_GENERATIONS

    def __post_init__(self) -> None:
        object.__setattr__(self, "parent_odds_pct", tuple(float(x) for x in self.parent_odds_pct))
        _validate(self)

    @property
    def n_children(self) -> int:
        """Children made per generation: they replace ranks elites+1..population."""
        return self.population - self.elites

    @property
    def n_pairs(self) -> int:
        """Parent pairs drawn per generation (thesis 4)."""
        return self.n_children // 2

    @property
    def n_candidates(self) -> int:
        """Ranks 1..n_candidates may become parents (thesis 8)."""
        return len(self.parent_odds_pct)

    def parent_probabilities(self) -> np.ndarray:
        """The parent odds as probabilities, shape (n_candidates,), summing to 1."""
        p = np.asarray(self.parent_odds_pct, dtype=float) / 100.0
        return p / p.sum()

    def check_genome(self, genome_bits: int) -> None:
        """Refuse a genome length the mutation range or the crossover cannot work on."""
        if genome_bits < 2:
            raise GAConfigError(f"genome: {genome_bits} bits; one-point crossover needs at least 2")
        if self.mutation_max_bits > genome_bits:
            raise GAConfigError(f"mutation_max_bits: {self.mutation_max_bits} flips asked of a "
                                f"{genome_bits}-bit genome; use at most {genome_bits}")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready data."""
        d = asdict(self)
        d["parent_odds_pct"] = list(self.parent_odds_pct)
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "GAConfig":
        """Parse ``to_dict`` output; unknown keys are refused, naming the valid ones."""
        refuse_unknown(cls, data, "GA config", GAConfigError)
        kw = dict(data)
        if "parent_odds_pct" in kw:
            kw["parent_odds_pct"] = tuple(kw["parent_odds_pct"])
        return cls(**kw)


def refuse_unknown(cls: type, data: Mapping[str, Any], what: str, error: type[Exception]) -> None:
    """Refuse keys of ``data`` that are not fields of the dataclass ``cls``, naming the valid ones."""
    valid = set(cls.__dataclass_fields__)
    unknown = sorted(set(data) - valid)
    if unknown:
        raise error(f"{what}: unknown setting(s) {unknown}; valid: {sorted(valid)}")


def _is_int(x: Any) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, bool)


def _validate(c: GAConfig) -> None:
    for name in ("population", "elites", "mutation_min_bits", "mutation_max_bits", "generations"):
        if not _is_int(getattr(c, name)):
            raise GAConfigError(f"{name}: {getattr(c, name)!r} is not a whole number")
    if c.population < 2:
        raise GAConfigError(f"population: {c.population} agents; need at least 2 (thesis 15)")
    if not 1 <= c.elites < c.population:
        raise GAConfigError(f"elites: {c.elites} elites in a population of {c.population}; "
                            f"need 1..{c.population - 1} (thesis 7 of 15)")
    if (c.population - c.elites) % 2:
        raise GAConfigError(f"elites: {c.population} - {c.elites} = {c.population - c.elites} children "
                            "is odd; children come in pairs, so population - elites must be even")
    odds = c.parent_odds_pct
    if not odds:
        raise GAConfigError("parent_odds_pct: empty; give the odds of ranks 1, 2, … (thesis 30/20/20/10/10/5/3/2)")
    if len(odds) > c.population:
        raise GAConfigError(f"parent_odds_pct: {len(odds)} odds but only {c.population} agents to draw "
                            "from; the table may not be longer than the population")
    if any(not math.isfinite(p) or p < 0 for p in odds):
        raise GAConfigError(f"parent_odds_pct: {list(odds)} has a negative or non-finite entry")
    if abs(sum(odds) - 100.0) > 1e-6:
        raise GAConfigError(f"parent_odds_pct: {list(odds)} sums to {sum(odds):g} %, expected 100")
    if not (isinstance(c.mutation_prob, (int, float)) and 0.0 <= c.mutation_prob <= 1.0):
        raise GAConfigError(f"mutation_prob: {c.mutation_prob!r} is not a probability in 0..1 (thesis 0.5)")
    if not 1 <= c.mutation_min_bits <= c.mutation_max_bits:
        raise GAConfigError(f"mutation_min_bits, mutation_max_bits: {c.mutation_min_bits}..{c.mutation_max_bits} "
                            "is not a range 1 ≤ min ≤ max (thesis 2..30)")
    if c.generations < 1:
        raise GAConfigError(f"generations: {c.generations}; need at least 1")


# --- the operators -----------------------------------------------------------------------

def random_population(rng: np.random.Generator, n_agents: int, genome_bits: int) -> np.ndarray:
    """``n_agents`` genomes of independent fair random bits, shape (n_agents, genome_bits), uint8."""
    return rng.integers(0, 2, size=(n_agents, genome_bits), dtype=np.uint8)


def rank_order(fitness: np.ndarray) -> np.ndarray:
    """Population indices best first, shape (n,): by fitness descending, NaN last, ties by index."""
    f = np.asarray(fitness, dtype=float)
    if f.ndim != 1:
        raise ValueError(f"fitness: expected shape (n,), got {f.shape}")
    key = np.where(np.isnan(f), -np.inf, f)
    nan_last = np.isnan(f).astype(np.int8)
    # lexsort sorts by the last key first: worse (higher) -key, then NaN flag, then index.
    return np.lexsort((np.arange(f.size), -key, nan_last))


def draw_parents(rng: np.random.Generator, config: GAConfig) -> np.ndarray:
    """Parent ranks for every pair, 0-based, shape (n_pairs, 2), drawn with replacement."""
    draws = rng.choice(config.n_candidates, size=2 * config.n_pairs, p=config.parent_probabilities())
    return draws.reshape(config.n_pairs, 2)


def crossover(rng: np.random.Generator, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """One-point crossover at a cut uniform in 1..L-1: (a[:cut]+b[cut:], b[:cut]+a[cut:], cut)."""
    cut = int(rng.integers(1, a.size))
    return np.concatenate([a[:cut], b[cut:]]), np.concatenate([b[:cut], a[cut:]]), cut


def mutate(rng: np.random.Generator, child: np.ndarray, config: GAConfig) -> tuple[np.ndarray, list[int]]:
    """With probability ``mutation_prob`` flip k distinct random bits, k uniform in min..max.

    Returns the (new) child and the sorted flipped positions (empty when not mutated).
    """
    if rng.random() >= config.mutation_prob:
        return child, []
    k = int(rng.integers(config.mutation_min_bits, config.mutation_max_bits + 1))
    positions = np.sort(rng.choice(child.size, size=k, replace=False))
    out = child.copy()
    out[positions] ^= 1
    return out, [int(p) for p in positions]


@dataclass(frozen=True)
class Origin:
    """Where an agent of a generation came from, for the lineage log.

    ``kind`` is "random" (generation 0), "sample" (drawn by CMA-ES, ``gaitbot.evolve.cmaes``:
    no parents), "elite" (``previous_rank`` is its 1-based rank in
    the previous generation) or "child" (``parents`` are 1-based ranks in the previous
    generation, ``crossover`` the cut index, ``flipped`` the mutated bit positions,
    ``side`` 0 for a[:cut]+b[cut:], 1 for b[:cut]+a[cut:]).
    """

    kind: str
    previous_rank: int | None = None
    parents: tuple[int, int] | None = None
    crossover: int | None = None
    side: int | None = None
    flipped: tuple[int, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"origin": self.kind}
        if self.kind == "elite":
            d["previous_rank"] = self.previous_rank
        if self.kind == "child":
            d["parents"] = list(self.parents or ())
            d["crossover"] = self.crossover
            d["side"] = self.side
            d["flipped"] = list(self.flipped)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Origin":
        kind = d["origin"]
        if kind == "elite":
            return cls("elite", previous_rank=int(d["previous_rank"]))
        if kind == "child":
            a, b = d["parents"]
            return cls("child", parents=(int(a), int(b)), crossover=int(d["crossover"]),
                       side=int(d["side"]), flipped=tuple(int(x) for x in d["flipped"]))
        if kind in ("random", "sample"):
            return cls(kind)
        raise ValueError(f"origin: unknown kind {kind!r} (expected random, sample, elite or child)")


def breed(rng: np.random.Generator, ranked: np.ndarray, config: GAConfig) -> tuple[np.ndarray, list[Origin]]:
    """The next population from one ranked best first, shape (population, L).

    Returns the new population, elites first (ranks 1..elites unchanged, in rank order),
    then the children in the order they were made, and one ``Origin`` per agent.
    """
    ranked = np.asarray(ranked, dtype=np.uint8)
    if ranked.shape[0] != config.population:
        raise ValueError(f"ranked: {ranked.shape[0]} agents, expected {config.population}")
    new = np.empty_like(ranked)
    origins: list[Origin] = []
    new[:config.elites] = ranked[:config.elites]
    origins += [Origin("elite", previous_rank=r + 1) for r in range(config.elites)]
    pairs = draw_parents(rng, config)
    slot = config.elites
    for ra, rb in pairs:
        child_a, child_b, cut = crossover(rng, ranked[ra], ranked[rb])
        for side, child in enumerate((child_a, child_b)):
            child, flipped = mutate(rng, child, config)
            new[slot] = child
            origins.append(Origin("child", parents=(int(ra) + 1, int(rb) + 1), crossover=cut,
                                  side=side, flipped=tuple(flipped)))
            slot += 1
    return new, origins


def rebuild_child(parent_a: np.ndarray, parent_b: np.ndarray, origin: Origin) -> np.ndarray:
    """Re-derive a child from its parents and its recorded origin (for auditing a lineage)."""
    cut = origin.crossover
    first, second = (parent_a, parent_b) if origin.side == 0 else (parent_b, parent_a)
    child = np.concatenate([first[:cut], second[cut:]]).astype(np.uint8)
    child[list(origin.flipped)] ^= 1
    return child


def genome_to_str(bits: np.ndarray) -> str:
    """A genome as a string of '0'/'1' (the gait file's genome field)."""
    return (np.asarray(bits, dtype=np.uint8) + ord("0")).tobytes().decode("ascii")


def genomes_from_strs(strings: Sequence[str]) -> np.ndarray:
    """Genome strings back to an (n, L) uint8 array; raises if they differ in length or hold non-bits."""
    if not strings:
        raise ValueError("genomes: empty list")
    lengths = {len(s) for s in strings}
    if len(lengths) != 1:
        raise GaitbotError(f"genomes: lengths {sorted(lengths)} differ; every genome must have the same length")
    out = np.frombuffer("".join(strings).encode("ascii"), dtype=np.uint8).reshape(len(strings), -1) - ord("0")
    if out.size and out.max() > 1:
        raise GaitbotError("genomes: a genome holds characters other than 0 and 1")
    return out.astype(np.uint8)
