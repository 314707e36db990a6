"""A GA run and its folder: the loop, the logs, checkpoints and exact resume.

The run folder (every file written atomically or appended and fsynced)::

    config.json      every GA setting, the seed, the evaluation's full description (for the
                     twin: the model's whole morphology, fitness kind, duration_s, pose_s),
                     gaitbot / mujoco / numpy / python versions
    history.csv      one row per generation: generation,best,mean,median,worst,best_so_far,elapsed_s,
                     evaluate_s (elapsed_s: run wall time so far; evaluate_s: this generation's
                     wall time inside the evaluator, i.e. physics; both vary from run to run)
    lineage.jsonl    one line per generation: {"format": "gaitbot.lineage/2", "generation": g,
                     "agents": [...]}, agents in rank order after evaluation, each {"rank", "genome",
                     "fitness", the ``Origin`` fields (ga.py), "extras": {the evaluation's terms}};
                     the extras are nested so a term named like an Origin field (the walk's
                     "flipped", the mutated bits' "flipped") keeps both. ``read_lineage`` reads
                     the flat /1 lines of runs made before it in the same shape
    checkpoint.json  the next generation to evaluate, its population and origins, the RNG's
                     bit-generator state, the best so far, the byte length of the two logs, and
                     the known scores of the generation just evaluated (``known``, below); a
                     CMA-ES run (``--algorithm cmaes``) has ``rng`` null and ``cmaes_told``, the
                     fitness told so far, from which ``gaitbot.evolve.cmaes`` replays the ES
    best.json        the best gait so far (a ``gaitbot.gait/1`` file; written by the backend)
    fitness.png      best and mean fitness per generation, redrawn every few generations

One generation g: evaluate the population, rank it, append lineage line g and history row
g, breed population g+1, then write checkpoint g+1 (atomic rename: the commit point).
A crash anywhere (Ctrl-C, ``kill -9``, power loss) leaves the last checkpoint intact; on
resume the logs are cut back to the byte lengths that checkpoint recorded, so a crash
between a log append and the checkpoint never duplicates a row, and the run goes on with
the same population and RNG state. Hence the **determinism contract**: the same seed and
version give byte-identical ``lineage.jsonl``, ``best.json`` and every column of
``history.csv`` except its wall times ``elapsed_s`` and ``evaluate_s``, whether or not the run was interrupted
and resumed. ``deterministic_history`` returns the comparable part.

The evaluation is injected: any callable ``genomes (n, L) uint8 -> Evaluation`` (or a bare
fitness array), so this module knows nothing of the twin.

Known fitness (``gaitbot.evolve.known``): when the evaluator says its scores are reusable
(``reuse_scope``), an agent whose genome was scored in the previous generation under the same
scope (an elite, a child identical to a parent) is not simulated again, and duplicates within
a generation are simulated once; the results, and so every file above, are the same as when
everyone is simulated (``reevaluate=True``, config.json's ``"reevaluate"``, the thesis's literal
loop).
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Protocol, Sequence, runtime_checkable

import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.evolve.cmaes import CMAESConfig, CMASearch, cma_version
from gaitbot.evolve.ga import GAConfig, Origin, breed, genome_to_str, genomes_from_strs, random_population, rank_order
from gaitbot.evolve.known import KnownScores
from gaitbot.evolve.versions import running_versions
from gaitbot.files import write_json_atomic

RUN_FORMAT = "gaitbot.run/1"
LINEAGE_FORMAT = "gaitbot.lineage/2"  # /1 (no "format" key): extras flat beside the Origin fields
CHECKPOINT_FORMAT = "gaitbot.checkpoint/1"
HISTORY_COLUMNS = ("generation", "best", "mean", "median", "worst", "best_so_far", "elapsed_s", "evaluate_s")
TIME_COLUMNS = ("elapsed_s", "evaluate_s")
CONFIG, HISTORY, LINEAGE, CHECKPOINT, BEST, PLOT, CLOSING = (
    "config.json", "history.csv", "lineage.jsonl", "checkpoint.json", "best.json", "fitness.png", "closing.json")
CLOSING_FORMAT = "gaitbot.closing/1"
#: The most generations a run may aim for: a thesis generation takes 0.1–2 s, so a million is
#: days to weeks of a machine; more is a typo (``--generations 99999999999``), refused at once.
MAX_GENERATIONS = 1_000_000
PLOT_BUDGET = 50.0  # redraw fitness.png only after 50× the last redraw's time (≤ 2 % of the run)
RUN_FILES = (CONFIG, HISTORY, LINEAGE, CHECKPOINT, BEST, PLOT, CLOSING)


class RunFolderError(GaitbotError):
    """A run folder that cannot be created, resumed or read; the message says what to do."""


@dataclass(frozen=True)
class Evaluation:
    """What an evaluation returns for n genomes.

    ``fitness``: shape (n,), higher is better. ``extras``: per-agent side results, each
    shape (n,) (e.g. ``distance_m``, ``upright``), logged with the agent in lineage.jsonl.
    """

    fitness: np.ndarray
    extras: Mapping[str, np.ndarray] = field(default_factory=dict)
    #: (n,) worlds each agent played, when the evaluator stopped some early
    #: (``gaitbot.evolve.early_stop``; their fitness is then an upper bound); None: every agent played all
    played: np.ndarray | None = None


class Evaluator(Protocol):
    """What the loop scores a generation with: genomes (n, L) uint8 → ``Evaluation`` or fitness (n,).

    A plain function is one. An evaluator that is also a ``ReusingEvaluator`` may have known
    scores reused (``evaluate_known``); one that is not is called on every generation whole.
    """

    def __call__(self, genomes: np.ndarray) -> Evaluation | np.ndarray: ...


@runtime_checkable
class ReusingEvaluator(Evaluator, Protocol):
    """An evaluator whose scores may be reused across generations (``gaitbot.evolve.known``).

    ``reuse_scope(genomes)``: the scope the call's scores are valid in, None for a call whose
    scores are never reused (e.g. noise). ``score_rows(genomes, rows)``: ``genomes[rows]``
    scored exactly as the call on all ``genomes`` scores them (the same randomized conditions).
    ``TwinEvaluator``, the Ray backend's ``RayEvaluator`` and ``known.Deterministic`` are ones.
    """

    def reuse_scope(self, genomes: np.ndarray) -> str | None: ...

    def score_rows(self, genomes: np.ndarray, rows: Sequence[int]) -> Evaluation | np.ndarray: ...


def reuse_scope(evaluate: Evaluator, genomes: np.ndarray) -> str | None:
    """The evaluator's scope for a call on ``genomes`` (None: its scores are never reused)."""
    return evaluate.reuse_scope(genomes) if isinstance(evaluate, ReusingEvaluator) else None


@dataclass(frozen=True)
class GenerationStats:
    """Handed to ``on_generation`` after each generation's checkpoint."""

    generation: int          # the generation just evaluated, 0-based
    generations: int         # the run's target number of generations
    best: float
    mean: float
    best_so_far: float
    evaluations: int         # agents evaluated this generation
    evaluate_s: float        # wall time inside the evaluator this generation
    generation_s: float      # wall time of the whole generation (evaluate + GA + logs + checkpoint)
    elapsed_s: float         # run wall time so far, across resumes
    simulated: int = -1      # agents simulated this generation (the rest had known scores)


@dataclass(frozen=True)
class RunResult:
    """The outcome of ``run_generations``."""

    run_dir: Path
    generations_done: int    # generations in the logs now
    generations: int         # the target
    interrupted: bool        # stopped early by ``should_stop``
    best_fitness: float
    best_genome: str
    best_generation: int
    evaluate_s: float        # this call's wall time inside the evaluator
    wall_s: float            # this call's wall time, all of it

    @property
    def complete(self) -> bool:
        return self.generations_done >= self.generations


# --- creating and reading a run folder ---------------------------------------------------

def check_new_run_dir(out_dir: str | os.PathLike) -> Path:
    """Refuse an ``--out`` that exists and is not empty (another run, or anything else)."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise RunFolderError(f"{out}: exists and is not a folder; choose another --out")
    if out.is_dir() and any(out.iterdir()):
        if (out / CONFIG).exists():
            raise RunFolderError(f"{out}: already holds a run; continue it with --resume {out} "
                                 "or choose another --out")
        raise RunFolderError(f"{out}: folder is not empty; choose a new or empty folder for --out")
    return out


def create_run(out_dir: str | os.PathLike, *, genome_bits: int, seed: int,
               config: GAConfig | CMAESConfig = GAConfig(), evaluation: Mapping[str, Any] | None = None,
               reevaluate: bool = False) -> Path:
    """Make a new run folder: config.json, empty logs, and checkpoint 0 (the random population).

    ``config``: a ``GAConfig`` (the thesis GA, config.json's ``"ga"``) or a ``CMAESConfig``
    (``gaitbot.evolve.cmaes``: config.json's ``"algorithm": "cmaes"``, ``"cmaes"`` and the
    ``cma_version``; checkpoint 0 is then the ES's first sample).

    ``evaluation`` is the evaluator's plain-data description (kept in config.json so a resume
    can rebuild it). ``reevaluate``: simulate every agent every generation, known scores
    or not (the thesis's literal loop; same results, slower). Refuses a folder that exists
    and is not empty.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise RunFolderError(f"seed: {seed!r} is not a whole number ≥ 0")
    out = check_new_run_dir(out_dir)
    if isinstance(config, CMAESConfig):
        CMASearch(config, int(seed), int(genome_bits))  # refuses a genome it cannot cut into angles
        search: dict[str, Any] = {"algorithm": "cmaes", "cmaes": config.to_dict(), "cma_version": cma_version()}
    else:
        config.check_genome(genome_bits)
        search = {"algorithm": "thesis", "ga": config.to_dict()}
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / CONFIG, {
        "format": RUN_FORMAT,
        "seed": int(seed),
        "genome_bits": int(genome_bits),
        **search,
        "evaluation": dict(evaluation or {}),
        "reevaluate": bool(reevaluate),
        "versions": running_versions(),
        "history_columns": list(HISTORY_COLUMNS),
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    })
    _write_checkpoint(out, _initial_state(int(seed), int(genome_bits), config))
    return out


def search_config(config: Mapping[str, Any]) -> GAConfig | CMAESConfig:
    """A run's search settings from its config.json: ``GAConfig`` (``"ga"``) or ``CMAESConfig``."""
    if config.get("algorithm", "thesis") == "cmaes":
        return CMAESConfig.from_dict(config["cmaes"])
    return GAConfig.from_dict(config["ga"])


def with_generations(config: GAConfig | CMAESConfig | None, generations: int) -> GAConfig | CMAESConfig:
    """``config`` (None: the thesis GA's) with its ``generations`` set."""
    config = config or GAConfig()
    return type(config).from_dict({**config.to_dict(), "generations": int(generations)})


def target_generations(config: Mapping[str, Any]) -> int:
    """The generations a run's config.json aims at, whichever the algorithm."""
    return search_config(config).generations


def _config_key(search: GAConfig | CMAESConfig) -> str:
    return "cmaes" if isinstance(search, CMAESConfig) else "ga"


def load_config(run_dir: str | os.PathLike) -> dict[str, Any]:
    """Read a run's config.json; a missing or broken one is a one-line ``RunFolderError``."""
    path = Path(run_dir) / CONFIG
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RunFolderError(f"{Path(run_dir)}: no {CONFIG}, so not a gaitbot run folder; "
                             "start a run with --out instead") from None
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RunFolderError(f"{path}: cannot read run config ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != RUN_FORMAT:
        raise RunFolderError(f"{path}: not a {RUN_FORMAT} config")
    return data


def recorded_settings(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The settings a run's config.json (``load_config``) fixes for the run's life, by name: what
    ``--resume`` holds a command line to (``gaitbot.cli.settings``). ``model`` (its name),
    ``model_file`` (None: built in), ``servo_params`` (None: the catalog's), ``seed``, ``algorithm``,
    ``fitness``, ``duration_s``, ``pose_s``, ``trials``, ``randomize`` (its dict; None: none),
    ``rank``, ``noise``, ``disabled`` (sorted joints), ``locked`` (joint → degrees), ``world`` (a
    robot file's ``[world]`` the run evolves in; None: the twin's own). A field an
    older run did not record reads as the value it ran with."""
    ev = cfg["evaluation"]
    damage = ev.get("damage") or {}
    return {"model": ev["model"], "model_file": ev.get("model_file"), "servo_params": ev.get("servo_params"),
            "seed": cfg["seed"], "algorithm": cfg.get("algorithm", "thesis"), "fitness": ev.get("fitness"),
            "duration_s": ev.get("duration_s"), "pose_s": ev.get("pose_s"), "trials": ev.get("trials", 1),
            "randomize": ev.get("randomize"), "rank": ev.get("rank", "mean"), "noise": ev.get("noise", False),
            "disabled": sorted(damage.get("disabled", [])), "locked": damage.get("locked", {}),
            "world": ev.get("world")}
def config_beside(path: str | os.PathLike, run_name: Any) -> dict[str, Any] | None:
    """config.json of the run folder holding the gait file ``path``, if the gait is that run's
    (its ``provenance.run`` names the folder) and the config reads, else None."""
    folder = Path(path).parent
    if run_name != folder.name or not (folder / CONFIG).is_file():
        return None
    try:
        return load_config(folder)
    except RunFolderError:
        return None


def record_versions(run_dir: str | os.PathLike, versions: Mapping[str, str], *,
                    twin_fingerprint: str | None = None) -> dict[str, Any]:
    """Rewrite config.json's ``versions`` (and ``evaluation.twin_fingerprint``, where it has
    one) after a re-recording under other versions (``gaitbot rerecord``); returns the config."""
    config = load_config(run_dir)
    config["versions"] = dict(versions)
    evaluation = config.get("evaluation") or {}
    if twin_fingerprint is not None and "twin_fingerprint" in evaluation:
        evaluation["twin_fingerprint"] = twin_fingerprint
    write_json_atomic(Path(run_dir) / CONFIG, config)
    return config


def record_choice(run_dir: str | os.PathLike, key: str, value: Any) -> None:
    """Keep one of a command's choices for the run's life, in config.json's ``"choices"``
    (``gaitbot evolve --no-render``: ``"render": false``), so a ``--resume`` keeps it too.
    Unlike the settings, a choice changes no result; it is written only when it changes."""
    config = load_config(run_dir)
    if config.get("choices", {}).get(key, object()) != value:
        config.setdefault("choices", {})[key] = value
        write_json_atomic(Path(run_dir) / CONFIG, config)


def read_history(run_dir: str | os.PathLike) -> list[dict[str, float]]:
    """history.csv as a list of rows (column → number); a row cut short by a crash is left out
    (the checkpoint cuts it on resume). The one reader of the file (report, experiment, plots)."""
    path = Path(run_dir) / HISTORY
    if not path.exists():
        return []
    rows = []
    with open(path, newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            try:
                rows.append({k: float(v) for k, v in row.items() if k and v not in (None, "")})
            except (TypeError, ValueError):
                continue
    return rows


def read_lineage(run_dir: str | os.PathLike) -> list[dict[str, Any]]:
    """lineage.jsonl as a list of generation records (each agent's terms under ``"extras"``);
    a line cut short by a crash is left out. A ``gaitbot.lineage/1`` line (extras flat beside
    the Origin fields) is read into the same shape; where its walk term "flipped" overwrote a
    child's mutated bits, the bits are lost and the term is kept."""
    path = Path(run_dir) / LINEAGE
    if not path.exists():
        return []
    out = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(rec, dict):
            out.append(rec if "format" in rec else _lineage_v1(rec))
    return out


_AGENT_FIELDS = ("rank", "genome", "fitness", "origin", "previous_rank", "parents", "crossover", "side", "flipped")


def _lineage_agent(rank: int, genome: str, fitness: Any, origin: Origin, extras: Mapping[str, Any]) -> dict[str, Any]:
    """One agent of a lineage line: its place, its origin's fields, and its terms nested."""
    return {"rank": rank, "genome": genome, "fitness": fitness, **origin.to_dict(), "extras": dict(extras)}


def _lineage_v1(rec: dict[str, Any]) -> dict[str, Any]:
    agents = []
    for a in rec.get("agents", []):
        if not isinstance(a, dict):
            continue
        bits = a.get("origin") == "child" and isinstance(a.get("flipped"), list)
        agents.append({**{k: v for k, v in a.items() if k in _AGENT_FIELDS and (k != "flipped" or bits)},
                       "extras": {k: v for k, v in a.items() if k not in _AGENT_FIELDS
                                  or (k == "flipped" and not isinstance(v, list))}})
    return {**rec, "agents": agents}


def lineage_of(run_dir: str | os.PathLike, generation: int) -> dict[str, Any]:
    """The lineage record of one generation (0-based), or a one-line ``RunFolderError``."""
    for rec in reversed(read_lineage(run_dir)):
        if rec.get("generation") == generation:
            return rec
    raise RunFolderError(f"{Path(run_dir) / LINEAGE}: no generation {generation}")


def deterministic_history(run_dir: str | os.PathLike) -> str:
    """history.csv without its wall-time column(s): the part the determinism contract covers."""
    path = Path(run_dir) / HISTORY
    lines = path.read_text(encoding="utf-8").splitlines()
    if not lines:
        return ""
    header = lines[0].split(",")
    keep = [i for i, name in enumerate(header) if name not in TIME_COLUMNS]
    return "\n".join(",".join(line.split(",")[i] for i in keep) for line in lines) + "\n"


# --- the state and its checkpoint --------------------------------------------------------

@dataclass
class _State:
    generation: int                    # next generation to evaluate
    population: np.ndarray             # (population, L) uint8, in index order
    origins: list[Origin]
    rng: np.random.Generator
    best: dict[str, Any] | None        # {"generation", "fitness", "genome", "extras"}
    elapsed_s: float
    history_bytes: int
    lineage_bytes: int
    known: KnownScores                 # scores of the generation just evaluated (gaitbot.evolve.known)
    search: CMASearch | None = None    # --algorithm cmaes: the ES (rng is then unused)


def _header() -> str:
    return ",".join(HISTORY_COLUMNS) + "\n"


def _initial_state(seed: int, genome_bits: int, config: GAConfig | CMAESConfig,
                   told: list | None = None) -> _State:
    rng = np.random.default_rng(seed)
    if isinstance(config, CMAESConfig):
        search = CMASearch.replay(config, seed, genome_bits, told or [])
        return _State(len(told or []), search.ask(), [Origin("sample")] * config.population, rng, None, 0.0,
                      len(_header().encode("utf-8")), 0, KnownScores(), search)
    pop = random_population(rng, config.population, genome_bits)
    return _State(0, pop, [Origin("random")] * config.population, rng, None, 0.0,
                  len(_header().encode("utf-8")), 0, KnownScores())


def _next_population(s: _State, ranked: np.ndarray, fitness: np.ndarray,
                     config: GAConfig | CMAESConfig) -> tuple[np.ndarray, list[Origin]]:
    """Generation g+1 from generation g: the GA breeds from the ranked agents; CMA-ES is told
    the fitness (in population order, as it asked) and asked again."""
    if s.search is None:
        return breed(s.rng, ranked, config)
    s.search.tell(fitness)
    return s.search.ask(), [Origin("sample")] * config.population


def _write_checkpoint(run_dir: Path, s: _State) -> None:
    write_json_atomic(run_dir / CHECKPOINT, {
        "format": CHECKPOINT_FORMAT,
        "generation": s.generation,
        "population": [genome_to_str(g) for g in s.population],
        "origins": [o.to_dict() for o in s.origins],
        "rng": None if s.search else s.rng.bit_generator.state,
        "cmaes_told": s.search.told if s.search else None,
        "best": s.best,
        "elapsed_s": s.elapsed_s,
        "history_bytes": s.history_bytes,
        "lineage_bytes": s.lineage_bytes,
        "known": s.known.to_dict(),
    })


def _read_checkpoint(run_dir: Path, config: dict[str, Any]) -> _State:
    path = run_dir / CHECKPOINT
    ga = search_config(config)
    if not path.exists():
        logged = _logged_generations(run_dir)
        if logged:  # starting again from generation 0 would silently throw those away
            raise RunFolderError(f"{path}: missing, but the logs hold {logged} generation(s), so the run cannot "
                                 "be resumed exactly; restore checkpoint.json, or start a new run with --out")
        # nothing logged (a crash during create_run): generation 0 is a function of the seed
        return _initial_state(int(config["seed"]), int(config["genome_bits"]), ga)
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
        if d.get("format") != CHECKPOINT_FORMAT:
            raise ValueError(f"format {d.get('format')!r}, expected {CHECKPOINT_FORMAT!r}")
        pop = genomes_from_strs(d["population"])
        origins = [Origin.from_dict(o) for o in d["origins"]]
        if pop.shape != (ga.population, int(config["genome_bits"])) or len(origins) != ga.population:
            raise ValueError(f"population of shape {pop.shape}, expected "
                             f"({ga.population}, {config['genome_bits']})")
        if isinstance(ga, CMAESConfig):
            s = _initial_state(int(config["seed"]), int(config["genome_bits"]), ga, list(d["cmaes_told"]))
            if s.generation != int(d["generation"]) or not np.array_equal(s.population, pop):
                raise ValueError(f"replaying cma {cma_version()} gave another population than the "
                                 f"checkpoint's (recorded under cma {config.get('cma_version')})")
            rng = s.rng
        else:
            s = None
            bitgen = getattr(np.random, d["rng"]["bit_generator"])()
            bitgen.state = d["rng"]
            rng = np.random.Generator(bitgen)
        return _State(int(d["generation"]), pop, origins, rng, d["best"],
                      float(d["elapsed_s"]), int(d["history_bytes"]), int(d["lineage_bytes"]),
                      KnownScores.from_dict(d.get("known")), s.search if s else None)
    except (ValueError, KeyError, TypeError, AttributeError, GaitbotError) as exc:
        raise RunFolderError(f"{path}: damaged checkpoint ({exc}); the run cannot be resumed exactly, "
                             "start a new one") from None


def _logged_generations(run_dir: Path) -> int:
    """Generations lineage.jsonl holds (0 when it is absent)."""
    try:
        return sum(1 for line in (run_dir / LINEAGE).read_text(encoding="utf-8").splitlines() if line)
    except FileNotFoundError:
        return 0


def _truncate_log(path: Path, length: int, header: str = "") -> None:
    """Cut a log back to ``length`` bytes (what the checkpoint saw); create it if absent."""
    if not path.exists():
        if length != len(header.encode("utf-8")):
            raise RunFolderError(f"{path}: missing but the checkpoint expects {length} bytes; "
                                 "the run cannot be resumed exactly")
        path.write_text(header, encoding="utf-8")
        return
    size = path.stat().st_size
    if size < length:
        raise RunFolderError(f"{path}: {size} bytes, shorter than the {length} the checkpoint "
                             "recorded; the log was edited or lost, the run cannot be resumed exactly")
    if size > length:
        with open(path, "r+b") as fh:
            fh.truncate(length)
            fh.flush()
            os.fsync(fh.fileno())


def _sweep_temps(run_dir: Path) -> None:
    """Remove temp files an atomic write left when the process was killed mid-write."""
    for name in RUN_FILES:
        for tmp in run_dir.glob(f".{name}.*.tmp"):
            tmp.unlink(missing_ok=True)


def _append(path: Path, text: str) -> int:
    """Append text, fsync, and return the file's new length in bytes."""
    with open(path, "ab") as fh:
        fh.write(text.encode("utf-8"))
        fh.flush()
        os.fsync(fh.fileno())
        return fh.tell()


def _num(x: Any) -> Any:
    """A per-agent value as plain JSON data (numpy scalars, NaN → null)."""
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    x = float(x)
    return x if math.isfinite(x) else None


def _as_evaluation(raw: Any, n: int) -> Evaluation:
    ev = raw if isinstance(raw, Evaluation) else Evaluation(np.asarray(raw))
    fit = np.asarray(ev.fitness, dtype=float)
    if fit.shape != (n,):
        raise ValueError(f"evaluator: returned fitness of shape {fit.shape}, expected ({n},)")
    extras = {}
    for k, v in ev.extras.items():
        v = np.asarray(v)
        if v.shape != (n,):
            raise ValueError(f"evaluator: extra {k!r} has shape {v.shape}, expected ({n},)")
        extras[k] = v
    return Evaluation(fit, extras, None if ev.played is None else np.asarray(ev.played, dtype=int))


def stops_early(evaluate: Any) -> bool:
    """The evaluator's class declares it can stop agents early (``score_rows(keep=)``) and it does here."""
    return isinstance(getattr(type(evaluate), "stops_early", None), property) and bool(evaluate.stops_early)


def evaluate_known(evaluate: Evaluator, genomes: np.ndarray, known: KnownScores | None,
                   keep: int | None = None) -> tuple[Evaluation, int]:
    """Score a generation, simulating only what ``known`` does not hold: (Evaluation, agents simulated).

    ``known`` None (``reevaluate``) or an evaluator whose scores are not reusable (scope None,
    e.g. ``--noise``): the whole population in one call, as the thesis. Otherwise the distinct
    genomes unknown under the call's scope go to ``evaluate.score_rows(genomes, rows)`` in one
    call (scored as a call on all ``genomes`` scores them: the same randomized conditions), are
    added to ``known``, and the generation's scores are read back from it; ``known`` then keeps
    only this generation's (see ``gaitbot.evolve.known``). ``keep``: the ranks that matter for
    selection, for an evaluator that ``stops_early`` (``gaitbot.evolve.early_stop``); an agent
    it stopped is not kept as known (its fitness is only a bound).
    """
    n = genomes.shape[0]
    scope = None if known is None else reuse_scope(evaluate, genomes)
    if scope is None:
        return _as_evaluation(evaluate(genomes), n), n
    keys = [genome_to_str(g) for g in genomes]
    todo: dict[str, int] = {}  # unknown genome → its first row
    for i, k in enumerate(keys):
        if (scope, k) not in known.entries and k not in todo:
            todo[k] = i
    partial: dict[str, int] = {}  # genome → worlds played, for agents stopped early
    if todo:
        stop = keep is not None and stops_early(evaluate)
        raw = evaluate.score_rows(genomes, list(todo.values()), keep=keep) if stop else \
            evaluate.score_rows(genomes, list(todo.values()))
        fresh = _as_evaluation(raw, len(todo))
        known.add(scope, list(todo), fresh.fitness, fresh.extras)
        if fresh.played is not None:
            worlds = int(fresh.played.max(initial=0))
            partial = {k: int(p) for k, p in zip(todo, fresh.played) if p < worlds}
    fitness, extras = known.evaluation(scope, keys)
    known.keep_only(scope, [k for k in keys if k not in partial])
    played = None if not partial else np.array([partial.get(k, worlds) for k in keys])
    return Evaluation(fitness, extras, played), len(todo)


# --- the loop ----------------------------------------------------------------------------

def run_generations(run_dir: str | os.PathLike, evaluate: Evaluator, *,
                    generations: int | None = None,
                    should_stop: Callable[[], bool] | None = None,
                    on_generation: Callable[[GenerationStats], None] | None = None,
                    on_best: Callable[[dict[str, Any]], None] | None = None,
                    plot_every: int = 10, plot_title: str = "",
                    plot_ylabel: str = "fitness", reevaluate: bool | None = None,
                    exhaustive: bool | None = None) -> RunResult:
    """Run (or resume) the GA in ``run_dir`` up to ``generations`` generations in total.

    ``evaluate``: genomes (n, L) uint8 → ``Evaluation`` or fitness (n,); it must be the one
    the run was made with (the twin backend rebuilds it from config.json).
    ``generations``: the target, default config.json's; a larger one extends a finished run
    (config.json is updated). ``should_stop`` is polled after each checkpoint; when it says
    True the loop ends cleanly (``RunResult.interrupted``). ``on_best(record)`` is called when
    the best so far improves (the backend writes best.json there). ``plot_every``: redraw
    fitness.png at most every this many generations, and at the end (0: never); a redraw
    also waits until the run has spent 50 times the last redraw's time since it, so the
    figure costs at most 2 % of the run however fast the generations are. ``reevaluate``:
    simulate every agent every generation (True) or reuse known scores (False); None keeps
    config.json's (a change is recorded there; the results are the same either way).
    ``exhaustive``: play every world of every agent (True) or let an evaluator that
    ``stops_early`` stop agents that cannot matter for selection (False, ``early_stop``);
    None keeps config.json's. Selection, lineage and best.json are the same either way.
    """
    t_call = time.perf_counter()
    run_dir = Path(run_dir)
    ga, state, reuse, keep = _open_run(run_dir, generations, reevaluate, exhaustive)
    if state.best is not None and on_best is not None:
        on_best(state.best)  # idempotent: rewrites best.json as of the checkpoint
    plot = _Plot(run_dir, plot_every, plot_title, plot_ylabel)
    evaluate_s = 0.0
    interrupted = False
    while state.generation < ga.generations:
        t0 = time.perf_counter()
        elapsed_before = state.elapsed_s
        ev, simulated = evaluate_known(evaluate, state.population, state.known if reuse else None, keep)
        t_eval = time.perf_counter() - t0
        evaluate_s += t_eval
        g = state.generation
        order = rank_order(ev.fitness)
        agents = _ranked_agents(state, ev, order)
        if math.isfinite(ev.fitness[order[0]]) and (state.best is None
                                                    or ev.fitness[order[0]] > state.best["fitness"]):
            state.best = {"generation": g, "fitness": float(ev.fitness[order[0]]), "genome": agents[0]["genome"],
                          "extras": {k: _num(v[order[0]]) for k, v in ev.extras.items()}}
            if on_best is not None:
                on_best(state.best)
        stats = _generation_stats(ev.fitness[order])
        new_pop, new_origins = _next_population(state, state.population[order], ev.fitness, ga)
        elapsed = state.elapsed_s + (time.perf_counter() - t0)
        best_so_far = float(state.best["fitness"]) if state.best else math.nan
        row = [str(g)] + [repr(x) for x in stats] + [repr(best_so_far), f"{elapsed:.3f}", f"{t_eval:.4f}"]
        state.lineage_bytes = _append(run_dir / LINEAGE, json.dumps(
            {"format": LINEAGE_FORMAT, "generation": g, "agents": agents}, separators=(",", ":")) + "\n")
        state.history_bytes = _append(run_dir / HISTORY, ",".join(row) + "\n")
        state.generation, state.population, state.origins = g + 1, new_pop, new_origins
        state.elapsed_s = elapsed
        _write_checkpoint(run_dir, state)  # the commit point of generation g
        plot.add(g, stats, best_so_far, last=state.generation >= ga.generations)
        t_gen = time.perf_counter() - t0
        state.elapsed_s = elapsed_before + t_gen  # the checkpoint and the plot count too
        if on_generation is not None:
            on_generation(GenerationStats(g, ga.generations, stats[0], stats[1], best_so_far, ga.population,
                                          t_eval, t_gen, state.elapsed_s, simulated))
        if should_stop is not None and state.generation < ga.generations and should_stop():
            interrupted = True
            break

    best = state.best or {"fitness": math.nan, "genome": "", "generation": -1}
    return RunResult(run_dir, state.generation, ga.generations, interrupted, float(best["fitness"]),
                     best["genome"], int(best["generation"]), evaluate_s, time.perf_counter() - t_call)


def _open_run(run_dir: Path, generations: int | None, reevaluate: bool | None,
              exhaustive: bool | None) -> tuple[GAConfig | CMAESConfig, _State, bool, int | None]:
    """Read the run folder for ``run_generations``; record a new target, ``reevaluate`` or
    ``exhaustive`` in config.json; cut the logs back to the checkpoint. Returns (search
    settings, state, reuse known scores, ranks that matter for early stopping or None)."""
    config = load_config(run_dir)
    ga = search_config(config)
    state = _read_checkpoint(run_dir, config)  # refuses a run it cannot continue before anything is written
    if generations is not None:
        if generations < 1:
            raise RunFolderError(f"generations: {generations}; need at least 1")
        if generations != ga.generations:
            key = _config_key(ga)
            ga = type(ga).from_dict({**config[key], "generations": int(generations)})
            config[key] = ga.to_dict()
            write_json_atomic(run_dir / CONFIG, config)
    for name, value in (("reevaluate", reevaluate), ("exhaustive", exhaustive)):
        if value is not None and bool(value) != config.get(name, False):
            config[name] = bool(value)
            write_json_atomic(run_dir / CONFIG, config)
    reuse = not config.get("reevaluate", False)  # a run made before known scores: reuse (same results)
    _sweep_temps(run_dir)
    _truncate_log(run_dir / HISTORY, state.history_bytes, _header())
    _truncate_log(run_dir / LINEAGE, state.lineage_bytes)
    if not reuse:
        state.known = KnownScores()  # the checkpoints of a reevaluating run hold none
    keep = None
    if isinstance(ga, GAConfig) and not config.get("exhaustive", False):
        keep = max(ga.elites, ga.n_candidates)  # kept unchanged, or may become parents
    return ga, state, reuse, keep


def _ranked_agents(state: _State, ev: Evaluation, order: np.ndarray) -> list[dict[str, Any]]:
    """lineage.jsonl's agents of one generation, best first: rank, genome, fitness, origin,
    extras, and ``worlds`` for an agent stopped early (``Evaluation.played``)."""
    full = None if ev.played is None else int(ev.played.max())
    agents = []
    for r, i in enumerate(order):
        agent = _lineage_agent(r + 1, genome_to_str(state.population[i]), _num(ev.fitness[i]), state.origins[i],
                               {k: _num(v[i]) for k, v in ev.extras.items()})
        if full is not None and ev.played[i] < full:
            agent["worlds"] = int(ev.played[i])
        agents.append(agent)
    return agents


def _generation_stats(fit: np.ndarray) -> tuple[float, float, float, float]:
    """history.csv's best, mean, median, worst of fitness ranked best first (NaN left out)."""
    finite = fit[np.isfinite(fit)]
    if not finite.size:
        return float(fit[0]), math.nan, math.nan, math.nan
    return float(fit[0]), float(finite.mean()), float(np.median(finite)), float(finite.min())


class _Plot:
    """fitness.png, redrawn every ``every`` generations within ``PLOT_BUDGET`` and at the end."""

    def __init__(self, run_dir: Path, every: int, title: str, ylabel: str) -> None:
        self.path, self.every, self.title, self.ylabel = run_dir / PLOT, every, title, ylabel
        self.rows = read_history(run_dir) if every else []
        self.last_at, self.last_s = time.perf_counter(), 0.0

    def add(self, g: int, stats: tuple[float, ...], best_so_far: float, *, last: bool) -> None:
        if not self.every:
            return
        self.rows.append({"generation": g, "best": stats[0], "mean": stats[1], "best_so_far": best_so_far})
        now = time.perf_counter()
        due = (g + 1) % self.every == 0 and now - self.last_at >= PLOT_BUDGET * self.last_s
        if due or last:
            from gaitbot.evolve.plot import plot_run
            plot_run(self.rows, self.path, title=self.title, ylabel=self.ylabel)
            self.last_at = time.perf_counter()
            self.last_s = self.last_at - now


# --- the closing steps --------------------------------------------------------------------

def closing_state(run_dir: str | os.PathLike) -> tuple[list[str], list[str]] | None:
    """(steps planned, steps done) of the closing steps (``gaitbot.evolve.execute``) that followed
    the run's last generation; None when none began since (no closing.json, or one written before
    the run was extended by more generations: its best.json is the loop's again)."""
    path = Path(run_dir) / CLOSING
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:
        raise RunFolderError(f"{path}: damaged ({exc}); delete it and resume to redo the closing steps") from None
    if not isinstance(d, dict) or d.get("format") != CLOSING_FORMAT:
        raise RunFolderError(f"{path}: not a {CLOSING_FORMAT} file; delete it and resume to redo the closing steps")
    if d.get("generations") != checkpoint_generation(run_dir):
        return None
    return list(d["steps"]), list(d["done"])


def begin_closing(run_dir: str | os.PathLike, steps: list[str]) -> tuple[list[str], list[str]]:
    """Record the closing steps planned after the run's last generation (kept if already begun);
    returns (planned, done)."""
    state = closing_state(run_dir)
    if state is None:
        state = (list(steps), [])
        _write_closing(run_dir, *state)
    return state


def record_closing(run_dir: str | os.PathLike, step: str) -> None:
    """Record closing step ``step`` as done (atomically: a step cut short is done again on resume)."""
    planned, done = closing_state(run_dir) or ([step], [])
    _write_closing(run_dir, planned, done + [step] * (step not in done))


def _write_closing(run_dir: str | os.PathLike, planned: list[str], done: list[str]) -> None:
    write_json_atomic(Path(run_dir) / CLOSING, {"format": CLOSING_FORMAT, "generations": checkpoint_generation(run_dir),
                                                "steps": planned, "done": done})


def checkpoint_generation(run_dir: str | os.PathLike) -> int:
    """Generations completed according to the checkpoint (0 if there is none yet)."""
    path = Path(run_dir) / CHECKPOINT
    if not path.exists():
        return 0
    try:
        return int(json.loads(path.read_text(encoding="utf-8"))["generation"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise RunFolderError(f"{path}: damaged checkpoint ({exc})") from None
