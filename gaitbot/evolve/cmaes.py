"""CMA-ES over the gait grid (``gaitbot evolve --algorithm cmaes``), through the ``cma`` package.

The search space: one continuous coordinate per angle of the genome (thesis: 8 poses × 8
joints = 64), pose-major as the genome, bounded to [0, n_levels - 1] by cma's own bound
handling; an agent's gait is the vector rounded to the nearest level (``np.rint``, so 3.5 → 4
and 2.5 → 2), encoded as the genome bits the GA would have (``gaitbot.gait`` codec). The
evaluation is the run's, unchanged; cma minimizes, so it is told ``-fitness`` (a NaN fitness
is told as 1 worse than the worst finite one of its generation, or 0 when none is finite).

Settings (``CMAESConfig``, recorded in config.json's ``"cmaes"``): ``population`` (15, the
thesis GA's), ``sigma0`` (2.0 levels, about 2/7 of the [0, 7] range),
``x0`` (3.5, the centre of the grid, every coordinate), ``generations``. cma's termination
criteria are not used: a run goes for its generations (a flat or converged ES keeps sampling).

Determinism: cma draws from numpy's *global* RNG (``np.random``, seeded by its ``seed``
option). ``CMASearch`` keeps that stream to itself: it swaps its own global-RNG state in
around every call into cma and back out, so nothing else in the process can move it, and it
moves nothing else. cma's seed is ``run seed + 1`` (cma reads a seed of 0 as "the clock").

Exact resume without pickle: the checkpoint stores the fitness values told so far
(``told``), one list per generation; ``CMASearch.replay`` makes a fresh ES from the seed and
repeats ask/tell with those values, no simulation, which rebuilds the ES state bit for bit
(``state_digest`` compares two of them; the tests check it against an uninterrupted run).
"""

from __future__ import annotations

import contextlib
import hashlib
import math
from dataclasses import asdict, dataclass
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.evolve.ga import THESIS_GENERATIONS, refuse_unknown
from gaitbot.gait import THESIS_LEVELS, bits_per_angle

ALGORITHMS = ("thesis", "cmaes")


class CMAESConfigError(GaitbotError):
    """CMA-ES settings that do not add up; the message names the setting."""


@dataclass(frozen=True)
class CMAESConfig:
    """Every number of the CMA-ES run (see the module docstring)."""

    population: int = 15
    sigma0: float = 2.0
    x0: float = 3.5
    generations: int = THESIS_GENERATIONS
    n_levels: int = THESIS_LEVELS

    def __post_init__(self) -> None:
        for name in ("population", "generations", "n_levels"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise CMAESConfigError(f"{name}: {v!r} is not a whole number")
        if self.population < 2:
            raise CMAESConfigError(f"population: {self.population}; need at least 2 (default 15)")
        if self.generations < 1:
            raise CMAESConfigError(f"generations: {self.generations}; need at least 1")
        if self.n_levels < 2:
            raise CMAESConfigError(f"n_levels: {self.n_levels}; need at least 2")
        if not (math.isfinite(self.sigma0) and self.sigma0 > 0):
            raise CMAESConfigError(f"sigma0: {self.sigma0!r}; need a number > 0 (default 2 levels)")
        if not (math.isfinite(self.x0) and 0 <= self.x0 <= self.n_levels - 1):
            raise CMAESConfigError(f"x0: {self.x0!r}; need a level in 0..{self.n_levels - 1} (default 3.5)")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "CMAESConfig":
        refuse_unknown(cls, data, "CMA-ES config", CMAESConfigError)
        return cls(**dict(data))


def cma_version() -> str:
    import cma

    return str(cma.__version__).split()[0]


def grid_genomes(xs: np.ndarray, n_levels: int) -> np.ndarray:
    """Continuous levels (n, n_vars) → genomes (n, n_vars × bits) uint8: rounded, clipped, MSB first."""
    xs = np.asarray(xs, dtype=float)
    b = bits_per_angle(n_levels)
    levels = np.clip(np.rint(xs), 0, n_levels - 1).astype(np.int64)
    shifts = np.arange(b - 1, -1, -1)
    return ((levels[..., None] >> shifts) & 1).reshape(len(xs), -1).astype(np.uint8)


def told_value(fitness: Sequence[float]) -> np.ndarray:
    """The values cma is told for a generation's fitness: ``-fitness``, NaN → 1 worse than the worst."""
    f = -np.asarray(fitness, dtype=float)
    finite = f[np.isfinite(f)]
    worst = float(finite.max()) + 1.0 if finite.size else 0.0
    return np.where(np.isfinite(f), f, worst)


class CMASearch:
    """A cma ``CMAEvolutionStrategy`` over ``genome_bits`` bits of ``n_levels``-level angles.

    ``ask()`` gives the next generation's genomes, (population, genome_bits) uint8;
    ``tell(fitness)`` (higher is better, as the run's) updates the ES and records the values.
    """

    def __init__(self, config: CMAESConfig, seed: int, genome_bits: int) -> None:
        import cma

        self.config = config
        self.bits = bits_per_angle(config.n_levels)
        if genome_bits % self.bits:
            raise CMAESConfigError(f"genome: {genome_bits} bits is not a whole number of "
                                   f"{self.bits}-bit angles ({config.n_levels} levels)")
        self.n_vars = genome_bits // self.bits
        self.told: list[list[float | None]] = []
        self._xs: list[np.ndarray] | None = None
        saved = np.random.get_state()
        try:
            self.es = cma.CMAEvolutionStrategy(
                [float(config.x0)] * self.n_vars, float(config.sigma0),
                {"popsize": int(config.population), "bounds": [0.0, float(config.n_levels - 1)],
                 "seed": int(seed) + 1, "verbose": -9, "verb_disp": 0, "verb_log": 0,
                 "verb_filenameprefix": "", "termination_callback": [], "maxiter": math.inf,
                 "tolfun": -math.inf, "tolfunhist": -math.inf, "tolflatfitness": math.inf,
                 "tolx": -math.inf, "tolstagnation": math.inf, "tolupsigma": math.inf,
                 "tolconditioncov": math.inf})
            self._rng_state = np.random.get_state()
        finally:
            np.random.set_state(saved)

    @contextlib.contextmanager
    def _own_rng(self) -> Iterator[None]:
        saved = np.random.get_state()
        np.random.set_state(self._rng_state)
        try:
            yield
        finally:
            self._rng_state = np.random.get_state()
            np.random.set_state(saved)

    def ask(self) -> np.ndarray:
        """The next generation's genomes; asking twice without a tell returns the same ones."""
        if self._xs is None:
            with self._own_rng():
                self._xs = [np.asarray(x, dtype=float) for x in self.es.ask()]
        return grid_genomes(np.array(self._xs), self.config.n_levels)


    def tell(self, fitness: Sequence[float]) -> None:
        self.ask()
        values = told_value(fitness)
        if values.shape != (self.config.population,):
            raise ValueError(f"tell: {values.shape} values, expected ({self.config.population},)")
        with self._own_rng():
            self.es.tell(self._xs, [float(v) for v in values])
        self._xs = None
        self.told.append([float(x) if math.isfinite(x) else None for x in np.asarray(fitness, dtype=float)])

    @classmethod
    def replay(cls, config: CMAESConfig, seed: int, genome_bits: int,
               told: Sequence[Sequence[float | None]]) -> "CMASearch":
        """The ES after the generations ``told`` recorded, rebuilt by ask/tell without simulating."""
        s = cls(config, seed, genome_bits)
        for row in told:
            s.tell([math.nan if v is None else float(v) for v in row])
        return s

    def state_digest(self) -> str:
        """SHA-256 of the ES's numbers (mean, sigma, covariance, paths, RNG): equal iff the state is."""
        es = self.es
        h = hashlib.sha256()
        parts = [np.asarray(es.mean), np.asarray([es.sigma, es.countiter, es.countevals]),
                 np.asarray(es.sm.C), np.asarray(es.pc), np.asarray(es.adapt_sigma.ps)
                 if hasattr(es.adapt_sigma, "ps") else np.zeros(0), self._rng_state[1]]
        for p in parts:
            h.update(np.ascontiguousarray(p, dtype=np.float64 if p.dtype.kind == "f" else p.dtype).tobytes())
        return h.hexdigest()
