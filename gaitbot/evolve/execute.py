"""A run from its first generation to its last closing step: what ``gaitbot evolve`` does, as a library call.

``execute`` starts a run (``backends.evolve``) or resumes one (``backends.resume``), then does
its **closing steps** (``finish``), so a Python caller, a Ray sweep and the command line end
with the same best.json:

- a run that evolves for transfer (the robot default, ``held_out.evolves_for_transfer``):
  ``held_out`` — best.json chosen on held-out worlds (``held_out.select_best``); ``transfer`` —
  its transfer figure (transfer.json, transfer.png, and a summary in best.json); then ``video``;
- any other run (the thesis's): ``video`` only (best.mp4, or .gif without ffmpeg).

Each step is recorded in closing.json when it is done (``run.record_closing``), with the
generation count it followed. Ctrl-C (or a crash) during a step loses only that step:
``--resume`` of a run whose generations are complete goes straight to its pending steps
(the generations are not touched, so best.json stays the held-out choice once made); a run
extended by more generations does them all again. The steps are planned when the closing
begins (``render=False``: no video) and kept for its resumes. A video that cannot be made (no
OpenGL) is told once and counts as done.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

from gaitbot.errors import GaitbotError
from gaitbot.evolve import backends, held_out, twin_backend
from gaitbot.evolve.ga import THESIS_GENERATIONS
from gaitbot.evolve.plan import RunPlan, record_transfer
from gaitbot.evolve.run import (
    BEST,
    CLOSING,
    GenerationStats,
    RunResult,
    begin_closing,
    checkpoint_generation,
    closing_state,
    load_config,
    read_history,
    read_lineage,
    record_closing,
    target_generations,
)
from gaitbot.gait import Gait
from gaitbot.gait_transfer import TRANSFER_JSON
from gaitbot.twin.transfer import SUITE_VERSION, SUITES

TRANSFER_SAMPLES = 64  # joint draws of the closing transfer figure (``gaitbot transfer``'s default)


@dataclass(frozen=True)
class Ending:
    """What the closing steps found: the held-out record (best.json's ``held_out``), the transfer
    figure (transfer.json's content, ``TransferResult.to_dict``), the video's path, or why there is
    none (``video_problem``)."""

    held_out: Mapping[str, Any] | None = None
    transfer: Mapping[str, Any] | None = None
    video: Path | None = None
    video_problem: str | None = None


@dataclass(frozen=True)
class Outcome:
    """``result``: the generations' (None: they were complete already); ``ending``: the closing
    steps' (None: the run stopped before them, ``should_stop`` or Ctrl-C, and resumes there)."""

    run_dir: Path
    result: RunResult | None
    ending: Ending | None
    generations: int = 0  # the run's target
    best_generation: int = -1  # best.json's generation (0-based, as the files count)
    best_fitness: float = float("nan")  # best.json's fitness (the run's score of it)


def closing_steps(evaluation: Mapping[str, Any], *, render: bool = True) -> list[str]:
    """The closing steps of a run with config.json's ``evaluation``, in order."""
    steps = ["held_out", "transfer"] if held_out.evolves_for_transfer(evaluation) else []
    return steps + ["video"] * bool(render)


def pending_steps(run_dir: str | os.PathLike, *, render: bool = True) -> list[str]:
    """The closing steps still to do: all of them (``render`` says whether a video is one) until
    the generations are complete; then those planned when the closing began and not done. A
    complete run with no closing.json (made before it existed) has none pending."""
    cfg = load_config(run_dir)
    if checkpoint_generation(run_dir) < target_generations(cfg):
        return closing_steps(cfg["evaluation"], render=render)
    state = closing_state(run_dir)
    if state is None:
        return closing_steps(cfg["evaluation"], render=render) if (Path(run_dir) / CLOSING).exists() else []
    planned, done = state
    return [s for s in planned if s not in done]


def execute(plan: RunPlan | None = None, *, out: str | os.PathLike | None = None,
            resume: str | os.PathLike | None = None, backend: Any = None, seed: int = 0,
            generations: int | None = None, search: Any = None, nthread: int | None = None,
            on_generation: Callable[[GenerationStats], None] | None = None,
            should_stop: Callable[[], bool] | None = None, plot_every: int = 10,
            reevaluate: bool | None = None, exhaustive: bool | None = None, render: bool = True,
            on_step: Callable[[str], None] | None = None) -> Outcome:
    """Run ``plan`` into the new folder ``out``, or continue the run in ``resume``; then its closing steps.

    ``generations``: a new run's total (None: 500, the thesis's) or a resumed run's new target
    (None: its own). ``search``: a ``CMAESConfig`` (None: the thesis GA). ``backend``: where the
    evaluations run (None: here). ``on_step(text)``: told each closing step, with its size and
    expected time, as it starts. The rest as ``twin_backend.evolve``.
    """
    backend = backend or backends.LocalBackend()
    common = dict(backend=backend, nthread=nthread, on_generation=on_generation, should_stop=should_stop,
                  plot_every=plot_every, reevaluate=reevaluate, exhaustive=exhaustive)
    result = None
    if resume is not None:
        run_dir = Path(resume)
        if checkpoint_generation(run_dir) < max(target_generations(load_config(run_dir)), generations or 0):
            result = backends.resume(run_dir, generations=generations, **common)
    else:
        if plan is None or out is None:
            raise TypeError("execute: give a plan and out (a new run), or resume (a run folder)")
        run_dir = Path(out)
        common["reevaluate"], common["exhaustive"] = bool(reevaluate), bool(exhaustive)
        result = backends.evolve(plan.model, out=run_dir, spec=plan.spec, seed=seed, config=search,
                                 generations=THESIS_GENERATIONS if generations is None else generations, **common)
    if result is not None and result.interrupted:
        return Outcome(run_dir, result, None)
    ending = finish(run_dir, nthread=nthread, render=render, on_step=on_step)
    best = Gait.load(run_dir / BEST)
    return Outcome(run_dir, result, ending, target_generations(load_config(run_dir)),
                   int(best.provenance.get("generation", -1)), float(best.fitness))


def finish(run_dir: str | os.PathLike, *, nthread: int | None = None, render: bool = True,
           on_step: Callable[[str], None] | None = None) -> Ending:
    """Do a complete run's pending closing steps (``closing_steps``), recording each; an ``Ending``
    of all of them (the steps done before read back from best.json and transfer.json)."""
    run_dir = Path(run_dir)
    cfg = load_config(run_dir)
    steps, done = begin_closing(run_dir, closing_steps(cfg["evaluation"], render=render))
    per_sim = _seconds_per_simulation(run_dir, int(cfg["evaluation"].get("trials", 1)))
    found: dict[str, Any] = {}
    for i, step in enumerate(steps, 1):
        if step in done:
            found[step] = _recorded(run_dir, step)
            continue
        if on_step is not None:
            on_step(f"closing step {i} of {len(steps)}: {_describe(step, per_sim)} ...")
        found[step] = _do(run_dir, step, nthread)
        record_closing(run_dir, step)
    video = found.get("video")
    return Ending(held_out=found.get("held_out"), transfer=found.get("transfer"),
                  video=video if isinstance(video, Path) else None,
                  video_problem=video if isinstance(video, str) else None)


def _do(run_dir: Path, step: str, nthread: int | None) -> Any:
    if step == "held_out":
        return held_out.select_best(run_dir, nthread=nthread)
    if step == "transfer":
        return record_transfer(run_dir / BEST, samples=TRANSFER_SAMPLES, nthread=nthread).to_dict()
    try:
        return twin_backend.render_best(run_dir)
    except GaitbotError as exc:  # no OpenGL: told once, and the run is complete without it
        return str(exc)


def _recorded(run_dir: Path, step: str) -> Any:
    """A step done before, as the files hold it."""
    if step == "held_out":
        return Gait.load(run_dir / BEST).provenance.get("held_out")
    if step == "transfer":
        import json
        return json.loads((run_dir / TRANSFER_JSON).read_text(encoding="utf-8"))
    found = [p for p in (run_dir / "best.mp4", run_dir / "best.gif") if p.exists()]
    return found[0] if found else "not made"


def _describe(step: str, per_sim_s: float | None) -> str:
    """A closing step as a person reads it, with its size and (from the run's own speed) its time."""
    if step == "held_out":
        n = held_out.CANDIDATES * held_out.world_count()
        what = (f"choosing best.json on {held_out.world_count()} held-out worlds "
                f"({held_out.CANDIDATES} candidates, {n} simulations")
    elif step == "transfer":
        factors = SUITES[SUITE_VERSION]
        n = 1 + sum(2 if f.kind != "integrator" else 1 for f in factors) + TRANSFER_SAMPLES
        what = f"measuring its transfer figure ({SUITE_VERSION}, {n} simulations"
    else:
        return "rendering its video (best.mp4)"
    return what + (f", about {_duration(n * per_sim_s)})" if per_sim_s else ")")


def _seconds_per_simulation(run_dir: Path, trials: int) -> float | None:
    """Wall seconds per simulation of the run's last generation (history's evaluate_s over the
    worlds its distinct agents played); None without one."""
    rows, lineage = read_history(run_dir), read_lineage(run_dir)
    if not rows or not lineage or not rows[-1].get("evaluate_s"):
        return None
    agents = {a["genome"]: a for a in lineage[-1]["agents"]}
    sims = sum(int(a.get("worlds", trials)) for a in agents.values())
    return float(rows[-1]["evaluate_s"]) / max(sims, 1)


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 60}m{seconds % 60:02d}s" if seconds >= 60 else f"{seconds} s"
