"""Trial-and-error recovery from damage (``gaitbot adapt``): Cully et al. 2015's M-BOA.

A Gaussian process over the repertoire's behaviour space predicts how well each elite walks
on the damaged body. Its prior mean is the fitness the repertoire recorded (undamaged); its
kernel is Matérn 5/2 (ν = 5/2) with length-scale ``length_scale`` in the normalized behaviour
space, where a gait is (cos d / 2, sin d / 2, h / h_max) for direction d and lowest torso
height h (the direction is an angle, so -180° and 180° are neighbours). Kernel variance
(``signal`` × the repertoire's best)², observation noise ``noise`` × that.

Each trial: play the elite with the highest upper confidence bound μ + κσ (κ ``kappa``) once
on the damaged body, add the outcome, update the GP. Stop when the best outcome so far
reaches ``alpha`` of the highest prediction μ over all elites (IT&E: 0.9), or after
``max_trials``. The GP is a few lines of numpy (Cholesky); every step is deterministic.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.files import write_json_atomic
from gaitbot.gait import Gait
from gaitbot.twin.morphology import model_name


@dataclass(frozen=True)
class AdaptConfig:
    length_scale: float = 0.12
    kappa: float = 0.05
    signal: float = 0.5
    noise: float = 1e-3
    alpha: float = 0.9
    max_trials: int = 20


@dataclass
class Trial:
    number: int
    cell: int
    direction_deg: float
    min_height_m: float
    predicted_m: float
    fitness_m: float
    genome: str


@dataclass
class AdaptResult:
    trials: list[Trial] = field(default_factory=list)
    stopped: str = ""
    undamaged_best_m: float = math.nan

    @property
    def best(self) -> Trial:
        return max(self.trials, key=lambda t: t.fitness_m)

    def trials_to_reach(self, share: float) -> int | None:
        """Trials until one went ≥ ``share`` of the undamaged best (None: none did)."""
        for t in self.trials:
            if t.fitness_m >= share * self.undamaged_best_m:
                return t.number
        return None


#: The record of one adaptation (``gaitbot adapt --out``), written by ``write_adapt``.
ADAPT_FORMAT = "gaitbot.adapt/1"


def write_adapt(path: str | os.PathLike, result: AdaptResult, config: AdaptConfig, *, repertoire: str,
                disable: Sequence[str] | None, lock: Sequence[str] | None, port: str | None,
                undamaged_best_m: float) -> Path:
    """Write an adaptation's record atomically (``ADAPT_FORMAT``): the repertoire folder, the
    twin's damage as given (``disable`` joints, ``lock`` JOINT=DEG) or the robot's ``port``, the
    ``settings`` (``AdaptConfig``), ``undamaged_best_m`` (the intact body's best, metres), why it
    ``stopped`` and every trial in order."""
    path = Path(path)
    write_json_atomic(path, {"format": ADAPT_FORMAT, "repertoire": str(repertoire), "disable": disable,
                             "lock": lock, "port": port, "settings": asdict(config),
                             "undamaged_best_m": undamaged_best_m, "stopped": result.stopped,
                             "trials": [asdict(t) for t in result.trials]})
    return path


def behaviour_points(direction_deg: np.ndarray, min_height_m: np.ndarray, height_max_m: float) -> np.ndarray:
    d = np.radians(np.asarray(direction_deg, dtype=float))
    return np.stack([np.cos(d) / 2, np.sin(d) / 2, np.asarray(min_height_m, dtype=float) / height_max_m], axis=1)


def matern52(a: np.ndarray, b: np.ndarray, length_scale: float) -> np.ndarray:
    r = np.sqrt(np.maximum(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1), 0.0)) / length_scale
    s5 = math.sqrt(5.0) * r
    return (1.0 + s5 + 5.0 / 3.0 * r * r) * np.exp(-s5)


def posterior(points: np.ndarray, prior: np.ndarray, tried: list[int], observed: list[float],
              config: AdaptConfig, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """GP mean and standard deviation at every point, given outcomes at ``tried``."""
    var = (config.signal * scale) ** 2
    if not tried:
        return prior.copy(), np.full(len(points), math.sqrt(var))
    x = points[tried]
    k = var * matern52(x, x, config.length_scale) + config.noise * var * np.eye(len(tried))
    chol = np.linalg.cholesky(k)
    ks = var * matern52(points, x, config.length_scale)
    resid = np.asarray(observed) - prior[tried]
    alpha = np.linalg.solve(chol.T, np.linalg.solve(chol, resid))
    mean = prior + ks @ alpha
    v = np.linalg.solve(chol, ks.T)
    sd = np.sqrt(np.maximum(var - (v * v).sum(0), 0.0))
    return mean, sd


def adapt(rows: list[dict[str, Any]], height_max_m: float, play: Callable[[str], float], *,
          config: AdaptConfig = AdaptConfig(), on_trial: Callable[[Trial], None] | None = None) -> AdaptResult:
    """Search the repertoire ``rows`` (``repertoire.read_archive``) with ``play(genome) -> fitness``."""
    if not rows:
        raise GaitbotError("repertoire: no elites; run gaitbot repertoire to fill it first")
    points = behaviour_points([r["direction_deg"] for r in rows], [r["min_height_m"] for r in rows], height_max_m)
    prior = np.array([r["fitness"] for r in rows], dtype=float)
    scale = float(prior.max()) if prior.max() > 0 else 1.0
    result = AdaptResult(undamaged_best_m=float(prior.max()))
    tried: list[int] = []
    observed: list[float] = []
    while True:
        mean, sd = posterior(points, prior, tried, observed, config, scale)
        if tried and max(observed) >= config.alpha * float(mean.max()):
            result.stopped = f"best {max(observed):.3f} m ≥ {config.alpha:g} × the best prediction {mean.max():.3f} m"
            break
        if len(tried) >= config.max_trials:
            result.stopped = f"{config.max_trials} trials (--max-trials)"
            break
        ucb = mean + config.kappa * sd
        ucb[tried] = -np.inf          # a gait is played once: its outcome is known
        if not np.isfinite(ucb).any():
            result.stopped = "every elite tried"
            break
        i = int(np.argmax(ucb))       # ties: the first (archive order)
        f = float(play(rows[i]["genome"]))
        tried.append(i)
        observed.append(f)
        t = Trial(len(tried), rows[i]["cell"], rows[i]["direction_deg"], rows[i]["min_height_m"],
                  float(mean[i]), f, rows[i]["genome"])
        result.trials.append(t)
        if on_trial is not None:
            on_trial(t)
    return result


def repertoire_gaits(folder: Any, *, model: str | None = None
                     ) -> tuple[list[dict[str, Any]], float, Callable[[str], Gait], float, float]:
    """The repertoire in ``folder`` as gaits to play elsewhere (on the robot, ``deploy.trial``).

    Returns (elites, the start height, gait_of(genome) -> Gait, the undamaged best, the
    repertoire's seconds per evaluation). ``model``: must be the repertoire's (one-line refusal).
    """
    from gaitbot.evolve import repertoire as rep
    from gaitbot.evolve.twin_backend import TwinEvaluator

    meta = rep.load_meta(folder)
    ev = meta["evaluation"]
    _check_model(folder, ev, model)
    rows = rep.read_archive(folder)
    if not rows:
        raise GaitbotError(f"--repertoire {folder}: holds no elites; fill it with gaitbot repertoire --resume {folder}")
    body = TwinEvaluator.from_description(ev, nthread=1)
    return rows, float(meta["height_max_m"]), body.gait, max(r["fitness"] for r in rows), float(ev["duration_s"])


def _check_model(folder: Any, ev: dict[str, Any], model: str | None) -> None:
    if model is not None:
        name = model_name(model)
        if name != ev["model"]:
            raise GaitbotError(f"--repertoire {folder}: made for model {ev['model']}, not {name}; "
                               f"build a repertoire for {name} with gaitbot repertoire --model {model}")


def damaged_player(folder: Any, *, model: str | None = None, robot: str | None = None,
                   disable: list[str] = (), lock: list[str] = (), nthread: int | None = None
                   ) -> tuple[list[dict[str, Any]], float, Callable[[str], float], float]:
    """The repertoire in ``folder`` and a ``play(genome) -> distance`` on the damaged body.

    Returns (elites, the start height, play, the undamaged best). The body is the repertoire's
    (a ``--model`` or ``--robot`` for another body is refused in one line), played as the
    repertoire's gaits were (duration, pose time, fitness distance), with ``disable`` / ``lock``.
    """
    from gaitbot.evolve import repertoire as rep
    from gaitbot.evolve.twin_backend import TwinEvaluator
    from gaitbot.twin.trials import Damage

    meta = rep.load_meta(folder)
    ev = meta["evaluation"]
    servo_params = ev.get("servo_params")
    if robot is not None:
        from gaitbot.hil.servo_params import robot_twin_servos
        robot_model, servo_params = robot_twin_servos(robot)
        model = model or robot_model
    _check_model(folder, ev, model)
    rows = rep.read_archive(folder)
    if not rows:
        raise GaitbotError(f"--repertoire {folder}: holds no elites; fill it with gaitbot repertoire --resume {folder}")
    damage = Damage.parse(disable=disable, lock=lock)
    body = TwinEvaluator.from_description({**ev, "damage": damage, "servo_params": servo_params}, nthread=nthread)

    def play(genome: str) -> float:
        g = np.frombuffer(genome.encode("ascii"), dtype=np.uint8)[None] - ord("0")
        return float(body(g).fitness[0])
    return rows, float(meta["height_max_m"]), play, max(r["fitness"] for r in rows)
