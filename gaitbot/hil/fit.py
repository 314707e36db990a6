"""Fit the twin's world to what a robot did: deploy telemetry (and taped distances) → a fitted robot file.

    from gaitbot.hil.fit import fit_twin, write_fitted
    res = fit_twin("robot.toml", ["walk.telemetry.csv"], distances_m=[1.42])
    write_fitted(res, "fitted.robot.toml")         # a robot file whose twin is the fitted one

What is fitted: the world factors (``gaitbot.world``: friction, mass, torque, …) under which
the twin, replaying each log's commands as the deploy played them (``gaitbot.hil.play``),
reproduces the logged present angles and loads, and the measured distances when given. The
error of one world (our choice of weights, written here once):

    E = mean over logs of  (rms angle error / 1°)² + (rms load error / load scale)²
                         + ((twin's travel − measured) / (2 cm + 3 % of measured))²

(load scale: 5 % of stall, or a tenth of the log's own load RMS if larger: a servo that
reports mA.) The distance term is as strong as a 1° angle error at 2 cm + 3 %: the angles pin
the servos, the distance what the angles barely see (the floor's friction, the tilt).

How (our reading of the field: simulators tuned by CMA-ES to real-versus-simulated distances):

1. **Screen** every factor asked for (``DEFAULT_FACTORS``): the error at the robot file's
   world and with that factor alone moved half its search range either way. A factor that
   moves E by less than ``SCREEN_REL`` is one the logs cannot identify: it stays at the robot
   file's value.
2. **CMA-ES** (``cma``) over the rest, each on a coordinate x ∈ [−1, 1] (``SEARCH``): a factor
   ``value × 2^x``, an offset ``value + x × span`` (deadband, backlash and latency kept ≥ 0),
   from the screen's guess (each factor at the best of its three probes, if that world beats
   the robot file's; else x = 0), σ0 = 0.3, every population's worlds replayed in parallel on
   ``workers`` processes; at most ``evaluations`` replays.
3. **Uncertainty** per fitted factor: the error at the best world ± ``UNCERTAINTY_STEP`` gives
   its curvature; the uncertainty is the half-width over which E rises by 10 % (+
   ``E_FLOOR``), in the factor's unit (at most the whole search range).

``noise_deg`` is never fitted: sensor noise is a random realization, which a replay cannot
match step for step (it shows as a floor under the angle error instead).
Deterministic: the same logs, robot file and ``seed`` give the same fit, however many workers.
"""

from __future__ import annotations

import math
import os
import shutil
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.hil.compare import CompareError
from gaitbot.hil.play import Log, load_log, replay_log
from gaitbot.robot import Calibration, load_robot_and_calibration, write_robot_file
from gaitbot.world import BY_NAME, NAMES, WorldError, check_world

#: Search coordinates: factor → ("log2", 1): value × 2^x; ("add", span): value + x × span.
SEARCH: Mapping[str, tuple[str, float]] = {
    "friction": ("log2", 1.0), "mass": ("log2", 1.0), "com_x_m": ("add", 0.02), "tilt_deg": ("add", 6.0),
    "contact_damping": ("log2", 1.0), "torque": ("log2", 1.0), "speed": ("log2", 1.0), "kp": ("log2", 1.0),
    "deadband_deg": ("add", 1.5), "backlash_deg": ("add", 3.0), "latency_s": ("add", 0.06),
}
#: Factors a replay cannot fit, and why.
NOT_FITTED = {"noise_deg": "sensor noise is a random realization: a replay cannot match it step for step"}
#: Fitted unless ``factors`` says otherwise (our choice, measured on benchmarks/bench_fit.py's
#: worlds): the seven that change a walk most. ``torque`` is left out because the logs cannot
#: tell it from ``mass``: every mass and every servo × a walks as before (gravity, inertia,
#: friction and the servos' force, gain, damping all scale by a; only the floor contact's
#: springiness does not), and reads the same load in % of stall; so ``mass`` stands for mass ÷
#: torque (fitted on both, they wandered along that line, spending replays). The other three
#: are weakly identified by joint logs and trade off against these (contact damping shows only
#: at impacts, a centre-of-mass shift against the tilt, a deadband against kp): fitted with
#: them, CMA-ES spent its replays moving them to absorb the walk's chaos. Ask with ``factors``.
DEFAULT_FACTORS = ("friction", "mass", "tilt_deg", "speed", "kp", "backlash_deg", "latency_s")
#: Why a factor is not fitted by default.
NOT_BY_DEFAULT = {n: "not fitted by default (weakly identified; ask with --factors)"
                  for n in NAMES if n not in DEFAULT_FACTORS and n not in NOT_FITTED}
NOT_BY_DEFAULT["torque"] = "not fitted by default: to the logs it is mass's inverse (mass stands for mass / torque)"
POS_SCALE_DEG = 1.0
LOAD_SCALE = 5.0
DIST_SCALE_M = 0.02
DIST_REL = 0.03
E_FLOOR = 0.01
SCREEN_X = 0.5
SCREEN_REL = 0.05
UNCERTAINTY_STEP = 0.25
UNCERTAINTY_RISE = 0.1
SIGMA0 = 0.3
#: Shortest log fit-twin accepts, seconds of walking (a few cycles of the gait).
MIN_LOG_S = 5.0
#: A logged present angle is a tick through the calibration, printed to 0.001°: it maps back
#: onto the robot's tick grid within this (a log from a robot with other servos does not).
GRID_TOL_DEG = 0.002
DEFAULT_EVALUATIONS = 400
BAD_ERROR = 1e6  # the error of a world the twin cannot play (unstable simulation)


class FitError(GaitbotError):
    """Input fit-twin cannot use (a log from another robot, too short, a factor that does not exist)."""


def to_value(name: str, base: float, x: float) -> float:
    """Factor ``name``'s value at search coordinate ``x`` around ``base`` (``SEARCH``)."""
    how, span = SEARCH[name]
    if how == "log2":
        return float(base * 2.0 ** (x * span))
    v = base + x * span
    return float(max(v, 0.0)) if name not in ("com_x_m", "tilt_deg") else float(v)


def _dvalue_dx(name: str, base: float, x: float) -> float:
    how, span = SEARCH[name]
    return abs(to_value(name, base, x) * math.log(2.0) * span) if how == "log2" else span


@dataclass(frozen=True)
class Error:
    """One world's error over the logs: ``total`` (E), and per log ``rms_deg``, ``rms_load``,
    ``travelled_m`` (the twin's) — lists in log order."""

    total: float
    rms_deg: list[float]
    rms_load: list[float]
    travelled_m: list[float]

    def to_dict(self) -> dict[str, Any]:
        return {"error": self.total, "rms_deg": self.rms_deg, "rms_load": self.rms_load,
                "travelled_m": self.travelled_m}


# --- one world's error (also in the worker processes) --------------------------------------

_STATE: dict[str, Any] = {}


def _setup(robot_path: str, calibration_path: str | None, log_paths: Sequence[str], pose_s: float | None,
           distances_m: Sequence[float | None]) -> None:
    cal = load_robot_and_calibration(robot_path, calibration_path)
    _STATE.update(cal=cal, logs=[load_log(p, cal, pose_s=pose_s) for p in log_paths],
                  distances=list(distances_m))


def _load_scale(log: Log) -> float:
    return max(LOAD_SCALE, 0.1 * float(np.sqrt(np.nanmean(log.load ** 2)))) if np.isfinite(log.load).any() \
        else LOAD_SCALE


def world_error(cal: Calibration, logs: Sequence[Log], distances_m: Sequence[float | None],
                world: Mapping[str, float]) -> Error:
    """E of ``world`` (module doc) over ``logs`` (with ``distances_m``, None where not measured)."""
    total, rms_deg, rms_load, travel = 0.0, [], [], []
    for log, dist in zip(logs, distances_m):
        r = replay_log(log, cal, world=world)
        d_deg = float(np.sqrt(np.mean((r.present_deg - log.present_deg) ** 2)))
        both = np.isfinite(log.load) & np.isfinite(r.load)
        d_load = float(np.sqrt(np.mean((r.load[both] - log.load[both]) ** 2))) if both.any() else 0.0
        e = (d_deg / POS_SCALE_DEG) ** 2 + (d_load / _load_scale(log)) ** 2
        if dist is not None:
            e += ((r.travelled_m - dist) / (DIST_SCALE_M + DIST_REL * dist)) ** 2
        total += e if math.isfinite(e) else BAD_ERROR
        rms_deg.append(d_deg)
        rms_load.append(d_load)
        travel.append(r.travelled_m)
    return Error(total / len(logs), rms_deg, rms_load, travel)


def _error_of(world: Mapping[str, float]) -> Error:
    return world_error(_STATE["cal"], _STATE["logs"], _STATE["distances"], world)


# --- the fit -------------------------------------------------------------------------------

@dataclass(frozen=True)
class FitResult:
    """A fit: the robot file and logs it used, the fitted ``world`` (every factor of the
    robot file's world, the fitted ones replaced), ``fitted`` (names), ``unidentified``
    (name → why), ``uncertainty`` (name → ± in its unit), the error before and after."""

    robot_path: str
    calibration_path: str | None
    logs: list[str]
    distances_m: list[float | None]
    base_world: dict[str, float]
    world: dict[str, float]
    fitted: list[str]
    unidentified: dict[str, str]
    uncertainty: dict[str, float]
    before: Error
    after: Error
    evaluations: int
    seed: int
    wall_s: float
    extra: dict[str, Any] = field(default_factory=dict)

    def provenance(self) -> dict[str, Any]:
        """The robot file's ``[world.fit]`` table (plain data)."""
        return {"by": "gaitbot fit-twin", "logs": [str(p) for p in self.logs],
                "distances_m": [d if d is not None else -1.0 for d in self.distances_m],
                "error_before": self.before.total, "error_after": self.after.total,
                "rms_deg_before": self.before.rms_deg, "rms_deg_after": self.after.rms_deg,
                "rms_load_before": self.before.rms_load, "rms_load_after": self.after.rms_load,
                "travelled_m_before": self.before.travelled_m, "travelled_m_after": self.after.travelled_m,
                "fitted": self.fitted, "unidentified": sorted(self.unidentified),
                "evaluations": self.evaluations, "seed": self.seed,
                "started_from": dict(self.base_world), "uncertainty": dict(self.uncertainty),
                "why_unidentified": dict(self.unidentified)}

    def table(self) -> str:
        """One line per factor: the robot file's value, the fitted one ± its uncertainty."""
        lines = [f"{'factor':<16} {'robot file':>10} {'fitted':>10} {'±':>9}"]
        for name in NAMES:
            base = self.base_world.get(name, BY_NAME[name].nominal)
            if name in self.fitted:
                u = self.uncertainty.get(name, math.nan)
                lines.append(f"{name:<16} {base:>10.4g} {self.world.get(name, base):>10.4g} {u:>9.2g}")
            else:
                why = self.unidentified.get(name, "not asked for")
                lines.append(f"{name:<16} {base:>10.4g} {'(kept)':>10}  {why}")
        return "\n".join(lines)


def _check_inputs(cal: Calibration, logs: Sequence[Log], distances_m, factors) -> None:
    for log in logs:
        if log.t_s.size < 10 or float(log.t_s.max()) < MIN_LOG_S:
            raise FitError(f"{log.path}: {float(log.t_s.max()):.1f} s of walking logged; fit-twin needs at least "
                           f"{MIN_LOG_S:g} s: deploy for longer (e.g. --duration 20)")
        # the present angles came from this robot's ticks: they fall on its tick grid
        back = np.array([cal.ticks_to_angles(cal.angles_to_ticks(row, check=False)) for row in log.present_deg])
        if float(np.median(np.abs(back - log.present_deg))) > GRID_TOL_DEG:
            raise FitError(f"{log.path}: its present angles do not fall on {cal.robot.name}'s servo ticks: "
                           "a log from another robot? pass the robot file it was deployed with")
    for d in distances_m:
        if d is not None and not (isinstance(d, (int, float)) and math.isfinite(d) and d >= 0):
            raise FitError(f"--distance: {d!r} is not a distance in metres (≥ 0)")
    for name in factors:
        if name not in BY_NAME:
            raise FitError(f"--factors: {name!r} is not a world factor; the factors: {', '.join(NAMES)}")
        if name in NOT_FITTED:
            raise FitError(f"--factors: {name} cannot be fitted ({NOT_FITTED[name]}); leave it out")


class _Evaluator:
    """Evaluates worlds, in ``workers`` processes (1: here), counting every replay."""

    def __init__(self, setup_args: tuple, workers: int) -> None:
        self.count = 0
        self.pool = None
        if workers > 1:
            import multiprocessing as mp

            # fork where there is one: no re-import of the caller's main module (a script, a test)
            method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
            self.pool = ProcessPoolExecutor(workers, mp_context=mp.get_context(method), initializer=_setup,
                                            initargs=setup_args)
        else:
            _setup(*setup_args)

    def __call__(self, worlds: Sequence[Mapping[str, float]]) -> list[Error]:
        self.count += len(worlds)
        if self.pool is None:
            return [_error_of(w) for w in worlds]
        return list(self.pool.map(_error_of, worlds))

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(cancel_futures=True)


def fit_twin(robot_path: str | os.PathLike, logs: Sequence[str | os.PathLike], *,
             distances_m: Sequence[float | None] | None = None, calibration_path: str | os.PathLike | None = None,
             factors: Sequence[str] | None = None, evaluations: int = DEFAULT_EVALUATIONS, seed: int = 0,
             workers: int | None = None, pose_s: float | None = None,
             say: Callable[[str], None] = lambda s: None,
             on_generation: Callable[[int, float], None] | None = None) -> FitResult:
    """Fit ``robot_path``'s world to ``logs`` (deploy telemetry CSVs) and ``distances_m`` (one per
    log, metres, None where not measured): see the module doc. ``factors``: the names to fit
    (default ``DEFAULT_FACTORS``). ``workers``: processes (default one per core).
    ``evaluations``: most replays CMA-ES may use. ``say``: progress lines. ``on_generation``:
    called with (generation, best error so far): 0 for the start CMA-ES begins from, then each
    CMA-ES generation (``fit-twin --record`` logs them)."""
    t_start = time.perf_counter()
    logs = [str(p) for p in logs]
    if not logs:
        raise FitError("give at least one telemetry log (gaitbot deploy --telemetry FILE)")
    distances = list(distances_m) if distances_m is not None else [None] * len(logs)
    if len(distances) != len(logs):
        raise FitError(f"--distance: {len(distances)} given for {len(logs)} log(s); give one per log, in order")
    if isinstance(evaluations, bool) or not isinstance(evaluations, int) or evaluations < 1:
        raise FitError(f"--evaluations: {evaluations!r}; expected a whole number ≥ 1")
    factors = list(DEFAULT_FACTORS if factors is None else factors)
    cal = load_robot_and_calibration(robot_path, calibration_path)
    try:
        read = [load_log(p, cal, pose_s=pose_s) for p in logs]
    except CompareError as exc:
        raise FitError(str(exc)) from None
    _check_inputs(cal, read, distances, factors)
    base = check_world(cal.robot.world, what="world")
    say(f"fitting the twin of {cal.robot.name} to {len(logs)} log(s) ...")
    workers = _worker_count(workers)
    setup_args = (str(robot_path), None if calibration_path is None else str(calibration_path), logs, pose_s,
                  distances)
    ev = _Evaluator(setup_args, workers)
    try:
        def world_at(names: Sequence[str], x: Sequence[float]) -> dict[str, float]:
            w = dict(base)
            for n, xi in zip(names, x):
                w[n] = to_value(n, base.get(n, BY_NAME[n].nominal), float(xi))
            return w

        # 1. screen
        probes = [dict(base)] + [world_at([n], [s]) for n in factors for s in (-SCREEN_X, SCREEN_X)]
        got = ev(probes)
        before = got[0]
        say(f"error at the robot file's world: {before.total:.4g} (angles {_fmt(before.rms_deg)}°, "
            f"loads {_fmt(before.rms_load)}); screening {len(factors)} factors ...")
        active, unidentified = _screen(factors, got, before, say)

        # 2. CMA-ES, from the screen's best guess: each factor at the best of its three probes
        guess = np.array([(0.0, -SCREEN_X, SCREEN_X)[int(np.argmin([before.total, got[1 + 2 * factors.index(n)].total,
                                                                    got[2 + 2 * factors.index(n)].total]))]
                          for n in active])
        start = before
        if guess.any():
            tried = ev([world_at(active, guess)])[0]
            if tried.total < before.total:
                start = tried
            else:
                guess = np.zeros(len(active))
        best_x, best = guess, start
        if on_generation is not None:
            on_generation(0, start.total)
        if active:
            best_x, best = _cma(ev, active, world_at, guess, start, evaluations, seed, say, on_generation)

        # 3. uncertainty: the curvature of E along each fitted factor at the best world
        uncertainty = _uncertainty(ev, active, world_at, best_x, best, base)
        world = world_at(active, best_x)
        after = best
    finally:
        ev.close()
    return FitResult(robot_path=str(robot_path), calibration_path=None if calibration_path is None
                     else str(calibration_path), logs=logs, distances_m=distances, base_world=base,
                     world=world, fitted=list(active), unidentified=unidentified, uncertainty=uncertainty,
                     before=before, after=after, evaluations=ev.count, seed=int(seed),
                     wall_s=time.perf_counter() - t_start)


def _worker_count(workers: int | None) -> int:
    """Processes to replay with: ``workers``, else one per core, clamped to 1..32."""
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(int(workers), 32))


def _screen(factors: Sequence[str], got: Sequence[Error], before: Error,
            say: Callable[[str], None]) -> tuple[list[str], dict[str, str]]:
    """Split ``factors`` by their ±SCREEN_X probes into the fitted and the unidentified (name → why)."""
    unidentified: dict[str, str] = {n: why for n, why in {**NOT_FITTED, **NOT_BY_DEFAULT}.items()
                                    if n not in factors}
    active = []
    for i, n in enumerate(factors):
        lo, hi = got[1 + 2 * i].total, got[2 + 2 * i].total
        if max(abs(lo - before.total), abs(hi - before.total)) < SCREEN_REL * (before.total + E_FLOOR):
            unidentified[n] = "the logs do not change when it does"
        else:
            active.append(n)
    by_why: dict[str, list[str]] = {}
    for n, why in unidentified.items():
        by_why.setdefault(why, []).append(n)
    say(f"fitting {', '.join(active) or 'nothing'}"
        + "".join(f"; kept {', '.join(ns)} ({why})" for why, ns in by_why.items()))
    return active, unidentified


def _uncertainty(ev: _Evaluator, active: Sequence[str], world_at, best_x: np.ndarray, best: Error,
                 base: Mapping[str, float]) -> dict[str, float]:
    """Each fitted factor's half-width (its units) from the curvature of E around the best world."""
    uncertainty: dict[str, float] = {}
    h = UNCERTAINTY_STEP
    steps = []
    for i in range(len(active)):
        for s in (-h, h):
            x = best_x.copy()
            x[i] = x[i] + s
            steps.append(world_at(active, x))
    around = ev(steps) if steps else []
    rise = UNCERTAINTY_RISE * best.total + E_FLOOR
    for i, n in enumerate(active):
        curv = (around[2 * i].total + around[2 * i + 1].total - 2 * best.total) / h ** 2
        half_x = min(math.sqrt(rise / curv), 2.0) if curv > 0 else 2.0  # 2: the whole range
        uncertainty[n] = half_x * _dvalue_dx(n, base.get(n, BY_NAME[n].nominal), float(best_x[i]))
    return uncertainty


def _fmt(values: Sequence[float]) -> str:
    return ", ".join(f"{v:.3g}" for v in values)


def _cma(ev: _Evaluator, names: list[str], world_at, x0: np.ndarray, start: Error, evaluations: int, seed: int,
         say: Callable[[str], None], on_generation: Callable[[int, float], None] | None = None,
         ) -> tuple[np.ndarray, Error]:
    """CMA-ES over ``names``' coordinates; the best x and its error. cma draws from numpy's global
    generator: it is seeded here and put back afterwards (as ``gaitbot.evolve.cmaes`` does)."""
    import cma

    saved = np.random.get_state()
    try:
        es = cma.CMAEvolutionStrategy(np.asarray(x0, dtype=float), SIGMA0,
                                      {"bounds": [-1.0, 1.0], "seed": int(seed) + 1, "verbose": -9,
                                       "maxfevals": evaluations, "tolfun": 1e-4, "tolx": 1e-3})
        best_x, best = np.asarray(x0, dtype=float), start
        used = 0
        while not es.stop() and used < evaluations:
            xs = es.ask()
            errs = ev([world_at(names, x) for x in xs])
            used += len(xs)
            es.tell(xs, [e.total for e in errs])
            k = int(np.argmin([e.total for e in errs]))
            if errs[k].total < best.total:
                best_x, best = np.array(xs[k], dtype=float), errs[k]
            say(f"generation {es.countiter}: best error {best.total:.4g} after {used} replays")
            if on_generation is not None:
                on_generation(int(es.countiter), best.total)
    finally:
        np.random.set_state(saved)
    return best_x, best


def write_fitted(res: FitResult, out: str | os.PathLike) -> Path:
    """A robot file at ``out`` whose twin is the fitted one: the robot file's content with the
    fitted ``[world]`` and its provenance ``[world.fit]``; its calibration copied beside it
    (``NAME.calibration.toml``) unless it is already there. A model file given by a relative
    path is re-pointed from ``out``'s folder."""
    import dataclasses

    from gaitbot.robot import default_calibration_path, load_robot

    robot = load_robot(res.robot_path)
    out = Path(out)
    src = robot.model_source
    if src.endswith(".toml") and not os.path.isabs(src) and robot.path is not None:
        src = os.path.relpath(Path(robot.path).parent / src, out.parent.resolve())
    world = {n: v for n, v in res.world.items()}
    fitted = dataclasses.replace(robot, world=world, world_fit=res.provenance(), model_source=src)
    cal_src = Path(res.calibration_path) if res.calibration_path else default_calibration_path(res.robot_path)
    cal_dst = default_calibration_path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if cal_src.resolve() != cal_dst.resolve():
        shutil.copyfile(cal_src, cal_dst)
    return write_robot_file(out, fitted)


def check_factor_names(names: Sequence[str], *, what: str = "--factors") -> list[str]:
    """``names`` checked against ``gaitbot.world`` (one line naming the bad one and the factors)."""
    try:
        check_world({n: BY_NAME[n].nominal if n in BY_NAME else 0.0 for n in names}, what=what)
    except WorldError as exc:
        raise FitError(str(exc)) from None
    return list(names)
