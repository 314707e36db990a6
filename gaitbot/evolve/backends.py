"""Evaluation backends: where a generation's evaluations run — this process, or a Ray cluster.

Two backends, one result. ``local`` (the default) is today's evaluation: the whole
population in one batch on this machine's threads (``TwinEvaluator``). ``ray`` splits each
generation's agents into chunks, sends every chunk to a Ray worker as a task, and joins the
results in agent order. The GA, the logs and the checkpoints stay in the driver (this
process), so resume, Ctrl-C and the determinism contract of ``gaitbot.evolve.run`` are the
same whichever backend evaluates.

Why the results are identical bit for bit (whatever the number of workers or the chunk
size): a gait's score in the twin is a function of the gait and the evaluation's
description only — every gait is its own simulation, the twin's batch is bit-identical to
a plain loop whatever the thread count and whatever else is in the batch — so evaluating
agents 0–3 in one process and 4–14 in another gives the same bits as all 15 together. The
worker rebuilds the evaluator from the run's plain-data description (config.json's
``evaluation``: the whole morphology, fitness, durations), never from a pickled compiled
model, builds the MuJoCo model once and keeps it for every later chunk (a per-process
cache keyed by the description's SHA-256). Each worker reports its gaitbot / MuJoCo / numpy
/ Python versions; a worker whose versions differ from the driver's is refused (a different
MuJoCo may round differently), with a message naming the node.

Faults: a chunk is a Ray task with ``max_retries``; a worker process killed mid-generation
(OOM, ``kill -9``, a node lost) is retried on another worker and, being a pure function of
its inputs, returns the same bits, so the history is unchanged. The driver killed mid-run
resumes from the run's checkpoint (``resume``) like a local run.

Sweeps (``run_experiment``): each run of an experiment design is one Ray task that runs
the ordinary local loop on one core in its own run folder; a sweep restarted skips finished
runs and resumes unfinished ones from their checkpoints (a retried task resumes too). The
experiment folder must be on a file system every node sees (one machine, or NFS).

Ray is optional (``pip install 'gaitbot[ray]'``) and imported only when the ray backend is
used. On a loopback address (127.0.0.1, localhost) the driver keeps Ray on loopback: Ray
would otherwise rewrite 127.0.0.1 to the machine's outward address (our reading of Ray
2.61's ``resolve_ip_for_localhost``; we set ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, which
makes Ray use the loopback address, before Ray is imported).
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import socket
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Protocol, Sequence

import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.evolve.ga import THESIS_GENERATIONS
from gaitbot.evolve.run import Evaluation, Evaluator, GenerationStats, RunResult

if TYPE_CHECKING:  # types only: this module loads without MuJoCo (a Ray driver, the CLI's parser)
    from gaitbot.evolve.cmaes import CMAESConfig
    from gaitbot.evolve.ga import GAConfig
    from gaitbot.evolve.twin_backend import TwinEvaluator
    from gaitbot.gait import Gait
    from gaitbot.twin.morphology import Morphology
    from gaitbot.twin.spec import EvaluationSpec

BACKENDS = ("local", "ray")
LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1", "[::1]")
_RAY_LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
STOP_FILE = ".stop"  # in an experiment folder: the sweep's runs stop after their next checkpoint


class BackendError(GaitbotError):
    """A backend that cannot be used (Ray missing, cluster unreachable, workers mismatched)."""


class Backend(Protocol):
    """Where evaluations run. ``evaluator(local)``: the evaluator the run loop calls, with the
    local twin evaluator's results bit for bit (``gaitbot.evolve.twin_backend.ScoreOn``)."""

    name: str

    def evaluator(self, local: TwinEvaluator) -> Evaluator: ...

    def run_experiment(self, out: str | os.PathLike, *, generations: int | None = None, seeds: int | None = None,
                       nthread: int | None = None, should_stop: Callable[[], bool] | None = None,
                       on_generation: Callable[[str, int, GenerationStats], None] | None = None,
                       on_run_done: Callable[[Mapping[str, Any]], None] | None = None,
                       on_progress: Callable[[int, int, int, int], None] | None = None) -> bool:
        """Run (or continue) every run of the experiment in ``out`` (``experiment.run_one`` each,
        the same folders and results on every backend); True when all are done. Each backend tells
        what it sees: here every generation (``on_generation(model, seed, stats)``), on Ray each
        run's end (``on_run_done``) and the runs' checkpoints (``on_progress``)."""
        ...

    def close(self) -> None: ...


# --- local ---------------------------------------------------------------------------------

class LocalBackend:
    """This process's threads: the evaluator as it is (the default, today's behaviour)."""

    name = "local"

    def evaluator(self, local: TwinEvaluator) -> TwinEvaluator:
        return local

    def run_experiment(self, out: str | os.PathLike, *, generations: int | None = None, seeds: int | None = None,
                       nthread: int | None = None, should_stop: Callable[[], bool] | None = None,
                       on_generation: Callable[[str, int, GenerationStats], None] | None = None,
                       on_run_done: Callable[[Mapping[str, Any]], None] | None = None,
                       on_progress: Callable[[int, int, int, int], None] | None = None) -> bool:
        """The runs one after another here (``experiment.run_experiment``); progress per generation."""
        from gaitbot.evolve import experiment

        return experiment.run_experiment(out, generations=generations, seeds=seeds, nthread=nthread,
                                         on_generation=on_generation, should_stop=should_stop)

    def close(self) -> None:
        pass


# --- ray: what runs on a worker ------------------------------------------------------------

_EVALUATORS: dict[str, TwinEvaluator] = {}   # description key -> evaluator, per worker process
_VERSIONS: dict[str, str] = {}


def description_key(description: Mapping[str, Any]) -> str:
    """SHA-256 of the description's canonical JSON: names one evaluator on every worker."""
    text = json.dumps(description, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def worker_versions() -> dict[str, str]:
    """gaitbot / MuJoCo / numpy / Python versions of this process (cached)."""
    if not _VERSIONS:
        from gaitbot.evolve.versions import running_versions
        _VERSIONS.update(running_versions())
    return dict(_VERSIONS)


def evaluate_chunk(key: str, description: Mapping[str, Any], genomes: np.ndarray,
                   conditions: Mapping[str, Any] | None = None,
                   ) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, str]]:
    """Score one chunk on this worker: (fitness (m,), extras {name: (m,)}, versions).

    ``conditions``: the chunk's share of the whole generation's randomized trial conditions,
    drawn on the driver (``TwinEvaluator.population_conditions`` / ``chunk_conditions``), so
    the chunk is scored as the whole population would be locally; None without randomization.

    Builds the evaluator (and so the MuJoCo model) from ``description`` the first time this
    process sees ``key``, checks that it behaves as the driver's (the description's twin
    fingerprint: the generated MJCF and a probe's exact fitness bits), and keeps it; one
    thread per task (Ray gives each task one CPU).
    """
    evaluator = _EVALUATORS.get(key)
    if evaluator is None:
        from gaitbot.evolve.twin_backend import TwinEvaluator
        evaluator = TwinEvaluator.from_description(description, nthread=1)
        recorded = description.get("twin_fingerprint")
        if recorded:
            now = evaluator.fingerprint()
            changed = sorted(k for k in recorded if now.get(k) != recorded[k])
            if changed:
                raise BackendError(f"the twin on Ray worker {socket.gethostname()} behaves differently from the "
                                   f"driver's ({', '.join(changed)} differ); install the driver's gaitbot on every node")
        if len(_EVALUATORS) >= 16:
            _EVALUATORS.clear()
        _EVALUATORS[key] = evaluator
    ev = evaluator(genomes, conditions=conditions) if conditions is not None else evaluator(genomes)
    return np.asarray(ev.fitness), {k: np.asarray(v) for k, v in ev.extras.items()}, worker_versions()


def transfer_chunk(morph: Morphology, gait: Gait, conditions: Sequence[Mapping[str, float]], first: int,
                   options: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, dict[str, str]]:
    """Score one chunk of a transfer suite on this worker (``twin.transfer.condition_distances``,
    one thread): (distance (m,), upright (m,), versions)."""
    from gaitbot.twin.transfer import condition_distances

    dist, upright = condition_distances(morph, gait, conditions, first=first, nthread=1, **options)
    return dist, upright, worker_versions()


def sweep_run(out: str, model: str, seed: int, design: Mapping[str, Any], plot_every: int) -> dict[str, Any]:
    """One run of an experiment on a worker: start it, or resume it from its checkpoint, then its
    closing steps (``experiment.run_one``: the same ending as ``execute``'s, so a sweep's best.json
    is the one ``gaitbot evolve`` would write).

    Decides at run time (not when submitted), so a retried task resumes what the killed
    one left. Stops after a checkpoint when the experiment folder holds ``STOP_FILE``.
    """
    from gaitbot.evolve import experiment
    from gaitbot.evolve.run import CONFIG, checkpoint_generation

    root = Path(out)
    rd = experiment.run_dir_of(root, model, seed)
    stop = root / STOP_FILE

    def should_stop() -> bool:
        return stop.exists()

    if should_stop():  # a queued run reached after the sweep was told to stop
        done = checkpoint_generation(rd) if (rd / CONFIG).exists() else 0
        return {"model": model, "seed": seed, "generations_done": done, "interrupted": True,
                "versions": worker_versions()}
    result = experiment.run_one(root, model, seed, design, nthread=1, should_stop=should_stop,
                                plot_every=plot_every)  # its generations, then its closing steps
    done = checkpoint_generation(rd)
    interrupted = result is not None and result.interrupted
    return {"model": model, "seed": seed, "generations_done": done, "interrupted": interrupted,
            "versions": worker_versions()}


# --- ray: the driver side ------------------------------------------------------------------

def _import_ray(address: str | None):
    """Import Ray, keeping a loopback cluster on loopback (see the module docstring)."""
    if _is_loopback(address):
        os.environ.setdefault(_RAY_LOOPBACK_ENV, "0")
        if sys.modules.get("ray") is not None:  # imported before we could set the variable
            from ray._private import ray_constants
            ray_constants.ENABLE_RAY_CLUSTER = os.environ[_RAY_LOOPBACK_ENV] not in ("0", "false", "False")
    try:
        import ray
    except ImportError:
        raise BackendError("the ray backend needs Ray, which is not installed: pip install 'gaitbot[ray]' "
                           "(or pip install ray), or use --backend local") from None
    return ray


def _host_port(address: str) -> tuple[str, int | None]:
    """Host and port of a Ray address (``HOST:PORT``, ``ray://HOST:PORT``, ``[::1]:PORT``)."""
    text = address.split("://", 1)[-1].rstrip("/")
    if text.startswith("["):
        host, _, rest = text[1:].partition("]")
        port = rest.lstrip(":")
    else:
        host, _, port = text.rpartition(":") if ":" in text else (text, "", "")
    try:
        return host, int(port) if port else None
    except ValueError:
        raise BackendError(f"--address {address!r}: expected HOST:PORT (e.g. 127.0.0.1:6379)") from None


def _is_loopback(address: str | None) -> bool:
    if address is None:
        address = os.environ.get("RAY_ADDRESS")
    if not address:
        return True  # a private cluster started here binds loopback
    if address == "auto":
        return False
    host, _ = _host_port(address)
    return host in LOOPBACK_HOSTS or host.startswith("127.")


def _same_address(a: str, b: str) -> bool:
    (ha, pa), (hb, pb) = _host_port(a), _host_port(b)
    local = {"localhost", "::1", "[::1]"}
    return pa == pb and (ha == hb or (ha in local or ha.startswith("127.")) and (hb in local or hb.startswith("127.")))


def _check_reachable(address: str, timeout_s: float) -> None:
    host, port = _host_port(address)
    if port is None:
        raise BackendError(f"--address {address!r}: no port; expected HOST:PORT (e.g. 127.0.0.1:6379)")
    try:
        with socket.create_connection((host.strip("[]"), port), timeout=timeout_s):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        how = (f"'bash scripts/ray-cluster.sh start --port {port}'" if _is_loopback(address)
               else f"'ray start --head --port {port}' on {host}")
        raise BackendError(f"Ray cluster at {address}: cannot connect ({reason}); start one with {how}, "
                           "or fix --address") from None


class RayBackend:
    """Evaluate on a Ray cluster: each generation's agents in chunks, one Ray task per chunk.

    ``address``: ``HOST:PORT`` of a running cluster's head (``ray start --head``), or
    ``ray://HOST:PORT`` for Ray Client; None: ``RAY_ADDRESS`` if set, else a private Ray
    started in this process on loopback with ``num_cpus`` CPUs (default: all). ``chunk_agents``:
    agents per task (None: spread a generation evenly over the cluster's CPUs). ``max_retries``:
    times Ray re-runs a chunk whose worker died. ``connect_timeout_s``: how long to wait for
    the head to answer. Connects on construction; ``close()`` disconnects.
    """

    name = "ray"

    def __init__(self, *, address: str | None = None, chunk_agents: int | None = None,
                 max_retries: int = 3, num_cpus: int | None = None, connect_timeout_s: float = 10.0) -> None:
        if chunk_agents is not None and (isinstance(chunk_agents, bool) or not isinstance(chunk_agents, int)
                                         or chunk_agents < 1):
            raise BackendError(f"chunk_agents: {chunk_agents!r}, expected a whole number ≥ 1 (or None)")
        if isinstance(max_retries, bool) or not isinstance(max_retries, int) or max_retries < 0:
            raise BackendError(f"max_retries: {max_retries!r}, expected a whole number ≥ 0")
        self.address = address if address is not None else os.environ.get("RAY_ADDRESS") or None
        self.chunk_agents = chunk_agents
        self.max_retries = max_retries
        self._ray = ray = _import_ray(self.address)
        self._owns_ray = False
        label = self.address or "a private local Ray"
        if self.address and self.address != "auto":
            _check_reachable(self.address, connect_timeout_s)
        if ray.is_initialized():  # this process already joined a cluster: only the same one will do
            joined = ray.get_runtime_context().gcs_address
            if self.address and self.address != "auto" and not _same_address(joined, self.address):
                raise BackendError(f"Ray cluster at {self.address}: this process is already joined to Ray at "
                                   f"{joined}; use that address, or start a new process")
        else:
            try:
                if self.address:
                    ray.init(address=self.address, logging_level=logging.WARNING, log_to_driver=True)
                else:
                    ray.init(num_cpus=num_cpus, include_dashboard=False, logging_level=logging.WARNING,
                             _node_ip_address="127.0.0.1")
            except Exception as exc:  # Ray raises ConnectionError, AuthenticationError, RuntimeError …
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                raise BackendError(f"Ray cluster at {label}: cannot join ({first}); check --address and that "
                                   "this machine has the cluster's token (ray get-auth-token)") from None
            self._owns_ray = True
        self._chunk = ray.remote(num_cpus=1, max_retries=max_retries, retry_exceptions=False)(evaluate_chunk)
        self._sweep = ray.remote(num_cpus=1, max_retries=max_retries, retry_exceptions=False)(sweep_run)
        self._transfer = ray.remote(num_cpus=1, max_retries=max_retries, retry_exceptions=False)(transfer_chunk)

    # --- cluster facts ---

    def cluster_cpus(self) -> int:
        """CPUs the cluster has now (at least 1)."""
        return max(1, int(self._ray.cluster_resources().get("CPU", 1)))

    def chunks(self, n: int) -> list[tuple[int, int]]:
        """Half-open agent ranges [(start, stop), …] covering 0..n in order."""
        size = self.chunk_agents or max(1, math.ceil(n / self.cluster_cpus()))
        return [(a, min(n, a + size)) for a in range(0, n, size)]

    # --- evaluation ---

    def evaluator(self, local: TwinEvaluator) -> "RayEvaluator":
        return RayEvaluator(self, local)

    def _get(self, refs: list) -> list:
        ray = self._ray
        try:
            return ray.get(refs)
        except ray.exceptions.RayTaskError as exc:
            cause = getattr(exc, "cause", None)
            if isinstance(cause, GaitbotError):
                raise type(cause)(str(cause)) from None
            raise BackendError(f"a Ray task failed: {str(exc).strip().splitlines()[0]}") from None
        except (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError,
                ray.exceptions.ObjectLostError) as exc:
            raise BackendError(f"Ray workers died {self.max_retries + 1} times on the same task "
                               f"({type(exc).__name__}); the run's last checkpoint is intact, resume it") from None

    def check_versions(self, seen: Sequence[Mapping[str, str]]) -> None:
        """Refuse workers whose versions differ from the driver's (they might round differently)."""
        mine = worker_versions()
        for v in seen:
            diff = {k: (v.get(k), mine[k]) for k in mine if v.get(k) != mine[k]}
            if diff:
                text = ", ".join(f"{k} {w} on a worker vs {d} here" for k, (w, d) in diff.items())
                raise BackendError(f"Ray workers run other versions ({text}); install the driver's versions "
                                   "on every node so results stay identical")

    # --- transfer ---

    def transfer_runner(self, morph: Morphology, gait: Gait, *,
                        servo_params: Mapping[str, Mapping[str, Any]] | None, duration_s: float,
                        seed: int) -> Callable[..., tuple[np.ndarray, np.ndarray]]:
        """``twin.transfer.transfer``'s ``run_chunks`` on this cluster: the suite's conditions in
        chunks, one task each, each scored with its index in the suite (sensor-noise seeds) and
        the whole suite's latencies (block edges), so the figure equals the local one bit for bit."""

        def run(conditions: Sequence[Mapping[str, float]], *, all_latencies_s: Sequence[float]):
            options = {"servo_params": servo_params, "duration_s": duration_s, "seed": seed,
                       "all_latencies_s": list(all_latencies_s)}
            refs = [self._transfer.remote(morph, gait, list(conditions[a:b]), a, options)
                    for a, b in self.chunks(len(conditions))]
            parts = self._get(refs)
            self.check_versions([p[2] for p in parts])
            return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])

        return run

    # --- sweeps ---

    def run_experiment(self, out: str | os.PathLike, *, generations: int | None = None,
                       seeds: int | None = None, nthread: int | None = None,
                       should_stop: Callable[[], bool] | None = None,
                       on_generation: Callable[[str, int, GenerationStats], None] | None = None,
                       on_run_done: Callable[[Mapping[str, Any]], None] | None = None,
                       on_progress: Callable[[int, int, int, int], None] | None = None,
                       plot_every: int = 25, poll_s: float = 0.5, progress_s: float = 5.0) -> bool:
        """Run every unfinished run of the experiment in ``out``, one Ray task each.

        Like ``gaitbot.evolve.experiment.run_experiment`` (same folders, same results) but
        concurrent: finished runs are skipped, unfinished ones resumed from their checkpoints.
        ``should_stop`` is polled every ``poll_s``; when True, every run stops after its next
        checkpoint. ``on_run_done(info)`` after each run's task ends (info: model, seed,
        generations_done, interrupted); ``on_progress(runs_done, runs, generations_done,
        generations)`` every ``progress_s`` seconds, read from the runs' checkpoints. Returns
        True when every run is complete; the summary is redrawn at the end. ``nthread`` and
        ``on_generation`` are the local backend's: a task uses one thread and its generations
        stay on its worker.
        """
        from gaitbot.evolve import experiment
        from gaitbot.evolve.run import CONFIG, checkpoint_generation

        root = Path(out)
        design = experiment.update_design(root, generations=generations, seeds=seeds)
        stop = root / STOP_FILE
        stop.unlink(missing_ok=True)
        ray = self._ray
        pending = {}
        for seed in design["seeds"]:        # seed-major, as the local experiment
            for model in design["models"]:
                rd = experiment.run_dir_of(root, model, seed)
                if (rd / CONFIG).exists() and checkpoint_generation(rd) >= design["generations"]:
                    continue
                ref = self._sweep.remote(str(root.resolve()), model, int(seed), design, plot_every)
                pending[ref] = (model, seed)
        all_done = True
        runs = [(m, k) for k in design["seeds"] for m in design["models"]]
        last_progress = 0.0
        try:
            while pending:
                if on_progress is not None and time.monotonic() - last_progress >= progress_s:
                    last_progress = time.monotonic()
                    gens = [min(design["generations"], _done(experiment.run_dir_of(root, m, k))) for m, k in runs]
                    on_progress(sum(g >= design["generations"] for g in gens), len(runs), sum(gens),
                                design["generations"] * len(runs))
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=poll_s)
                for ref in ready:
                    pending.pop(ref)
                    (info,) = self._get([ref])
                    self.check_versions([info["versions"]])
                    all_done &= info["generations_done"] >= design["generations"]
                    if on_run_done is not None:
                        on_run_done(info)
                if should_stop is not None and should_stop() and not stop.exists():
                    stop.write_text("stop after the next checkpoint\n", encoding="utf-8")
        finally:
            if pending:  # interrupted hard (second Ctrl-C): end the tasks; checkpoints are intact
                for ref in pending:
                    ray.cancel(ref, force=True)
                all_done = False
            stop.unlink(missing_ok=True)
        experiment.summarize(root)
        return all_done and not pending

    def close(self) -> None:
        if self._owns_ray and self._ray.is_initialized():
            self._ray.shutdown()
        self._owns_ray = False


def _done(run_dir: Path) -> int:
    """Generations a run folder's checkpoint holds (0 while it has none or is being written)."""
    from gaitbot.evolve.run import checkpoint_generation
    try:
        return checkpoint_generation(run_dir)
    except GaitbotError:
        return 0


class RayEvaluator:
    """The local evaluator's results, computed on Ray: ``(n, L) uint8 → Evaluation``.

    A ``run.ReusingEvaluator``: the call, ``score_rows`` and ``reuse_scope`` (the local
    evaluator's). The run machinery (best.json, plots) reads the local ``TwinEvaluator``.
    """

    def __init__(self, backend: RayBackend, local: TwinEvaluator) -> None:
        self.backend = backend
        self.local = local
        self.evaluation = local.description()  # plain data, as config.json's "evaluation"
        self.key = description_key(self.evaluation)
        self._desc_ref = backend._ray.put(self.evaluation)
        self._checked = False

    def reuse_scope(self, genomes: np.ndarray) -> str | None:
        return self.local.reuse_scope(genomes)

    def __call__(self, genomes: np.ndarray) -> Evaluation:
        genomes = self._as_genomes(genomes)
        # randomized trials: the whole generation's conditions, drawn here once (they depend on
        # every genome of the call, twin.trials.conditions_seed) and cut per chunk
        shipment = self.local.population_conditions(genomes)
        return self._scatter(genomes, lambda a, b: self.local.chunk_conditions(shipment, a, b))

    def score_rows(self, genomes: np.ndarray, rows: list[int]) -> Evaluation:
        """``TwinEvaluator.score_rows`` on Ray: the agents not known yet, under the whole call's conditions."""
        genomes = self._as_genomes(genomes)
        shared = self.local.shared_conditions(genomes)
        return self._scatter(genomes[rows], lambda a, b: shared)

    def _as_genomes(self, genomes: np.ndarray) -> np.ndarray:
        genomes = np.ascontiguousarray(genomes, dtype=np.uint8)
        if genomes.ndim != 2 or genomes.shape[1] != self.local.genome_bits:
            raise ValueError(f"genomes: expected shape (n, {self.local.genome_bits}), got {genomes.shape}")
        return genomes

    def _scatter(self, genomes: np.ndarray, conditions_of: Callable[[int, int], Any]) -> Evaluation:
        """Score ``genomes`` in chunks, one Ray task each; ``conditions_of(a, b)``: chunk a:b's conditions."""
        spans = self.backend.chunks(genomes.shape[0])
        refs = [self.backend._chunk.remote(self.key, self._desc_ref, genomes[a:b], conditions_of(a, b))
                for a, b in spans]
        parts = self.backend._get(refs)
        if not self._checked:
            self.backend.check_versions([p[2] for p in parts])
            self._checked = True
        fitness = np.concatenate([p[0] for p in parts])
        extras = {k: np.concatenate([p[1][k] for p in parts]) for k in parts[0][1]}
        return Evaluation(fitness, extras)


# --- choosing a backend, and the run entry points ------------------------------------------

def get_backend(name: str = "local", *, address: str | None = None, chunk_agents: int | None = None,
                max_retries: int = 3) -> Backend:
    """The backend called ``name`` ("local" or "ray"); ``address`` only for ray."""
    if name == "local":
        if address is not None:
            raise BackendError("--address: only with --backend ray")
        return LocalBackend()
    if name == "ray":
        return RayBackend(address=address, chunk_agents=chunk_agents, max_retries=max_retries)
    raise BackendError(f"backend: {name!r} is not a backend; choose one of {', '.join(BACKENDS)}")


def evolve(model: Morphology | str | os.PathLike, *, out: str | os.PathLike, backend: Backend | None = None,
           spec: EvaluationSpec | None = None, seed: int = 0, generations: int = THESIS_GENERATIONS,
           config: GAConfig | CMAESConfig | None = None, nthread: int | None = None,
           on_generation: Callable[[GenerationStats], None] | None = None,
           should_stop: Callable[[], bool] | None = None, plot_every: int = 10,
           reevaluate: bool = False, exhaustive: bool = False, **settings: Any) -> RunResult:
    """``twin_backend.evolve`` with the evaluations on ``backend`` (None: this machine's).

    ``spec`` / ``settings``: the evaluation, as ``twin_backend.evolve``; on Ray the randomized
    conditions are drawn on the driver from the whole generation and shipped with each chunk,
    so the results equal the local backend's bit for bit.
    """
    from gaitbot.evolve import twin_backend

    return twin_backend.evolve(model, out=out, spec=spec, seed=seed, generations=generations, config=config,
                               nthread=nthread, on_generation=on_generation, should_stop=should_stop,
                               plot_every=plot_every, reevaluate=reevaluate, exhaustive=exhaustive,
                               score_on=(backend or LocalBackend()).evaluator, **settings)


def resume(run_dir: str | os.PathLike, *, backend: Backend | None = None, generations: int | None = None,
           nthread: int | None = None, on_generation: Callable[[GenerationStats], None] | None = None,
           should_stop: Callable[[], bool] | None = None, plot_every: int = 10,
           reevaluate: bool | None = None, exhaustive: bool | None = None) -> RunResult:
    """``twin_backend.resume`` with the evaluations on ``backend`` (None: this machine's)."""
    from gaitbot.evolve import twin_backend

    return twin_backend.resume(run_dir, generations=generations, nthread=nthread, on_generation=on_generation,
                               should_stop=should_stop, plot_every=plot_every, reevaluate=reevaluate,
                               exhaustive=exhaustive, score_on=(backend or LocalBackend()).evaluator)


__all__ = ["BACKENDS", "Backend", "BackendError", "LocalBackend", "RayBackend", "RayEvaluator",
           "description_key", "evaluate_chunk", "evolve", "get_backend", "resume", "sweep_run", "transfer_chunk"]
