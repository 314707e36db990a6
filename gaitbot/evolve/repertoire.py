"""A MAP-Elites gait repertoire (``gaitbot repertoire``), through ``ribs`` (pyribs).

The search space is CMA-ES's (``gaitbot.evolve.cmaes``): one continuous level per angle, in
[0, n_levels - 1], rounded to the grid. Each gait is played once, undamaged, in the twin; its
fitness is the thesis's distance (m), and its two **behaviour descriptors**, what a user can
read off the robot:

- ``direction_deg``: the direction of the torso's final displacement relative to the start
  heading, -180..180° (0: straight ahead, 90: to the left), 24 bins of 15°;
- ``min_height_m``: the lowest torso height seen during the gait, 0..the start height,
  8 bins (low: crawling or falling; high: walking tall).

MAP-Elites: a ``GridArchive`` of those 24 × 8 cells keeps the best gait of each cell; 4
``GaussianEmitter``s (σ 1.5 levels, 25 gaits each per iteration, bounds [0, 7]) perturb
elites drawn from the archive (the first iteration samples around the grid's centre, 3.5).
Every seed (archive, emitters) comes from the one ``--seed``.

The folder::

    repertoire.json  format, seed, settings, the evaluation (model morphology, duration_s, pose_s)
    state.json       every iteration's objectives and measures so far (the checkpoint)
    archive.csv      one row per elite: cell, direction_deg, min_height_m, fitness, genome
    elites/          one gait file per elite (cell-DDD-HH.json: DDD the direction bin, HH the height bin)
    archive.png      the archive as a heat map (fitness per cell)

Exact resume without pickle: the archive and emitters are rebuilt from the seed by replaying
ask/tell with the recorded objectives and measures (no simulation).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.evolve.cmaes import grid_genomes
from gaitbot.files import write_json_atomic, write_text_atomic
from gaitbot.gait import THESIS_LEVELS, THESIS_POSE_S, bits_per_angle

REPERTOIRE_FORMAT = "gaitbot.repertoire/1"
STATE_FORMAT = "gaitbot.repertoire-state/1"
META, STATE, ARCHIVE, ELITES, HEATMAP = "repertoire.json", "state.json", "archive.csv", "elites", "archive.png"
DESCRIPTORS = ("direction_deg", "min_height_m")


class RepertoireError(GaitbotError):
    """A repertoire folder that cannot be made, resumed or read; the message says what to do."""


@dataclass(frozen=True)
class RepertoireConfig:
    evaluations: int = 3000
    direction_bins: int = 24
    height_bins: int = 8
    emitters: int = 4
    batch_size: int = 25
    sigma: float = 1.5
    x0: float = 3.5
    n_levels: int = THESIS_LEVELS

    @property
    def per_iteration(self) -> int:
        return self.emitters * self.batch_size

    @property
    def iterations(self) -> int:
        return math.ceil(self.evaluations / self.per_iteration)


def _evaluator(model: Any, duration_s: float, pose_s: float, nthread: int | None, servo_params: Any):
    from gaitbot.evolve.twin_backend import TwinEvaluator

    return TwinEvaluator(model, duration_s=duration_s, pose_s=pose_s, nthread=nthread, servo_params=servo_params)


def start_frame(evaluator: Any) -> tuple[np.ndarray, np.ndarray]:
    """The torso's start position (3,) and heading (2,) (the twin's home keyframe, every gait's start)."""
    import mujoco

    from gaitbot.twin.build import HOME_KEY
    from gaitbot.twin.evaluate import compiled_model
    from gaitbot.twin.fitness import heading_xy

    m = compiled_model(evaluator.morphology, evaluator.servo_params or None)
    qpos = m.key_qpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, HOME_KEY)]
    return np.array(qpos[:3]), heading_xy(np.array(qpos[None, 3:7]))[0]


def play(evaluator: Any, genomes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Play genomes undamaged: fitness (n,) and descriptors (n, 2) (direction_deg, min_height_m)."""
    from gaitbot.twin import evaluate

    res = evaluate(evaluator.morphology, evaluator.angles_deg(genomes), duration_s=evaluator.duration_s,
                   pose_s=evaluator.pose_s, fitness="distance", nthread=evaluator.nthread,
                   servo_params=evaluator.servo_params or None)
    start, heading = start_frame(evaluator)
    d = res.final_pos_m[:, :2] - start[:2]
    fwd = d @ heading
    left = d[:, 1] * heading[0] - d[:, 0] * heading[1]
    direction = np.degrees(np.arctan2(left, fwd))
    height = np.clip(res.min_height_m, 0.0, start[2])
    meas = np.stack([direction, height], axis=1)
    ok = np.asarray(res.ok) & np.isfinite(meas).all(axis=1)
    meas[~ok] = 0.0
    return np.where(ok, np.asarray(res.fitness, dtype=float), 0.0), meas


class MapElites:
    """The ribs archive and emitters of a repertoire, rebuilt from the seed (``replay``)."""

    def __init__(self, config: RepertoireConfig, seed: int, n_vars: int, height_max_m: float) -> None:
        from ribs.archives import GridArchive
        from ribs.emitters import GaussianEmitter
        from ribs.schedulers import Scheduler

        self.config = config
        hi = float(config.n_levels - 1)
        self.archive = GridArchive(solution_dim=n_vars, dims=[config.direction_bins, config.height_bins],
                                   ranges=[(-180.0, 180.0), (0.0, float(height_max_m))], seed=seed)
        emitters = [GaussianEmitter(self.archive, sigma=config.sigma, x0=np.full(n_vars, config.x0),
                                    bounds=[(0.0, hi)] * n_vars, batch_size=config.batch_size,
                                    seed=seed * 1000 + 1 + i) for i in range(config.emitters)]
        self.scheduler = Scheduler(self.archive, emitters)
        self._asked: np.ndarray | None = None

    def ask(self) -> np.ndarray:
        if self._asked is None:
            self._asked = np.asarray(self.scheduler.ask(), dtype=float)
        return self._asked

    def tell(self, objective: np.ndarray, measures: np.ndarray) -> None:
        self.ask()
        self.scheduler.tell(np.asarray(objective, dtype=float), np.asarray(measures, dtype=float))
        self._asked = None

    def digest(self) -> str:
        d = self.archive.data()
        h = hashlib.sha256()
        for k in ("index", "objective", "measures", "solution"):
            h.update(np.ascontiguousarray(d[k]).tobytes())
        return h.hexdigest()


def create(out: str | os.PathLike, model: Any, *, seed: int = 0, config: RepertoireConfig = RepertoireConfig(),
           duration_s: float = 5.0, pose_s: float = THESIS_POSE_S, nthread: int | None = None,
           servo_params: Any = None) -> Path:
    """A new repertoire folder (repertoire.json and an empty state); ``run`` fills it."""
    from gaitbot.evolve.run import check_new_run_dir
    from gaitbot.evolve.versions import running_versions

    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise RepertoireError(f"--seed: {seed!r} is not a whole number ≥ 0")
    if config.evaluations < 1:
        raise RepertoireError(f"--evaluations: {config.evaluations}; need at least 1")
    ev = _evaluator(model, duration_s, pose_s, nthread, servo_params)
    out = check_new_run_dir(out)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / META, {"format": REPERTOIRE_FORMAT, "seed": seed, "settings": asdict(config),
                                   "descriptors": list(DESCRIPTORS), "evaluation": ev.description(),
                                   "height_max_m": float(start_frame(ev)[0][2]),
                                   "versions": running_versions(),
                                   "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
    write_json_atomic(out / STATE, {"format": STATE_FORMAT, "told": []})
    return out


def load_meta(folder: str | os.PathLike) -> dict[str, Any]:
    path = Path(folder) / META
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RepertoireError(f"{folder}: no {META}, so not a gaitbot repertoire; make one with "
                              "gaitbot repertoire --out DIR") from None
    except (OSError, ValueError) as exc:
        raise RepertoireError(f"{path}: cannot read ({exc}); make a new repertoire") from None
    if not isinstance(meta, dict) or meta.get("format") != REPERTOIRE_FORMAT:
        raise RepertoireError(f"{path}: not a {REPERTOIRE_FORMAT} file; make a repertoire with gaitbot repertoire")
    return meta


def _rebuild(folder: Path, meta: Mapping[str, Any], n_vars: int) -> tuple[MapElites, list]:
    """The archive after the recorded iterations, by replaying ask/tell (no simulation)."""
    try:
        told = json.loads((folder / STATE).read_text(encoding="utf-8"))["told"]
    except (OSError, ValueError, KeyError) as exc:
        raise RepertoireError(f"{folder / STATE}: damaged ({exc}); the repertoire cannot be resumed, "
                              "make a new one") from None
    me = MapElites(RepertoireConfig(**meta["settings"]), int(meta["seed"]), n_vars, float(meta["height_max_m"]))
    for row in told:
        me.tell(np.array(row["objective"]), np.array(row["measures"]))
    return me, told


def run(folder: str | os.PathLike, *, nthread: int | None = None,
        on_iteration: Callable[[int, int, float, int], None] | None = None,
        should_stop: Callable[[], bool] | None = None) -> MapElites:
    """Run (or resume) the repertoire in ``folder`` to its evaluations; returns the archive."""
    from gaitbot.evolve.twin_backend import TwinEvaluator

    folder = Path(folder)
    meta = load_meta(folder)
    ev = TwinEvaluator.from_description(meta["evaluation"], nthread=nthread)
    me, told = _rebuild(folder, meta, ev.genome_bits // bits_per_angle(ev.n_levels))
    config = me.config
    while len(told) < config.iterations:
        xs = me.ask()
        fitness, meas = play(ev, grid_genomes(xs, config.n_levels))
        me.tell(fitness, meas)
        told.append({"objective": [float(f) for f in fitness], "measures": meas.tolist()})
        write_json_atomic(folder / STATE, {"format": STATE_FORMAT, "told": told})  # the commit point
        if on_iteration is not None:
            on_iteration(len(told), config.iterations, float(me.archive.stats.obj_max or 0.0),
                         int(me.archive.stats.num_elites))
        if should_stop is not None and len(told) < config.iterations and should_stop():
            break
    write_archive(folder, me, ev, meta)
    return me


def write_archive(folder: Path, me: MapElites, ev: Any, meta: Mapping[str, Any]) -> None:
    """archive.csv, one gait file per elite, and the heat map, from the archive as it stands."""
    d = me.archive.data()
    order = np.argsort(d["index"])
    elites = folder / ELITES
    elites.mkdir(exist_ok=True)
    lines = ["cell,direction_bin,height_bin,direction_deg,min_height_m,fitness,genome,gait"]
    names = set()
    for i in order:
        a, b = np.unravel_index(int(d["index"][i]), me.archive.dims)
        genome = "".join(map(str, grid_genomes(d["solution"][i][None], me.config.n_levels)[0]))
        name = f"cell-{a:03d}-{b:02d}.json"
        names.add(name)
        prov = {"repertoire": folder.name, "seed": int(meta["seed"]), "fitness": "distance",
                "duration_s": ev.duration_s, "pose_s": ev.pose_s, "model": ev.morphology.name,
                "direction_deg": float(d["measures"][i][0]), "min_height_m": float(d["measures"][i][1])}
        ev.gait(genome, fitness=float(d["objective"][i]), provenance=prov).save(elites / name)
        lines.append(f"{int(d['index'][i])},{a},{b},{float(d['measures'][i][0])!r},{float(d['measures'][i][1])!r},"
                     f"{float(d['objective'][i])!r},{genome},{ELITES}/{name}")
    for stale in elites.glob("cell-*.json"):
        if stale.name not in names:
            stale.unlink()
    write_text_atomic(folder / ARCHIVE, "\n".join(lines) + "\n")
    plot_archive(folder, me, meta)


def read_archive(folder: str | os.PathLike) -> list[dict[str, Any]]:
    """archive.csv as rows: direction_deg, min_height_m, fitness (float), genome, cell (int)."""
    import csv

    path = Path(folder) / ARCHIVE
    if not path.exists():
        raise RepertoireError(f"{folder}: no {ARCHIVE}; finish it with gaitbot repertoire --resume {folder}")
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    return [{"cell": int(r["cell"]), "direction_deg": float(r["direction_deg"]),
             "min_height_m": float(r["min_height_m"]), "fitness": float(r["fitness"]),
             "genome": r["genome"], "gait": r["gait"]} for r in rows]


def plot_archive(folder: Path, me: MapElites, meta: Mapping[str, Any]) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = np.full(me.archive.dims, np.nan)
    d = me.archive.data()
    for idx, f in zip(d["index"], d["objective"]):
        grid[np.unravel_index(int(idx), me.archive.dims)] = f
    fig, ax = plt.subplots(figsize=(8, 3.6), dpi=110)
    hmax = float(meta["height_max_m"])
    im = ax.imshow(grid.T, origin="lower", aspect="auto", extent=(-180, 180, 0, hmax), cmap="viridis")
    fig.colorbar(im, ax=ax, label="distance (m)")
    ax.set_xlabel("direction of displacement (° from the start heading; + is left)")
    ax.set_ylabel("lowest torso height (m)")
    ax.set_xticks(range(-180, 181, 45))
    ev = meta["evaluation"]
    ax.set_title(f"{ev['model']}: {len(d['index'])} elites of {grid.size} cells, "
                 f"{sum(len(r['objective']) for r in json.loads((folder / STATE).read_text())['told'])} "
                 f"evaluations of {ev['duration_s']:g} s")
    fig.tight_layout()
    out = folder / HEATMAP
    tmp = folder / f".{HEATMAP}.tmp.png"
    fig.savefig(tmp)
    plt.close(fig)
    os.replace(tmp, out)
    return out
