"""Re-record committed results under the versions that run now (after bumping the lock).

``requirements.lock`` pins the versions that recorded ``docs/results``; the suite replays
every committed gait to its exact recorded number. Upgrading MuJoCo (or changing the twin)
moves those numbers, because the physics is chaotic in small changes. ``rerecord`` makes
that one deliberate commit: it replays every ``best.json`` that has its run's config.json
beside it, exactly as the run scored it, and rewrites only what was *recorded*:

* best.json: ``fitness`` and the provenance's measured terms (distance, forward, upright,
  minimum height, …) and ``versions``;
* config.json: ``versions`` and ``evaluation.twin_fingerprint``;
* an experiment's summary.json (a folder with experiment.json): each model's final bests,
  their median / mean / min / max, upright flags, the ranking and the pairwise tests, plus a
  ``rerecorded`` note naming the versions.

The gaits stay the gaits the GA found under the old versions (re-running the evolution is
``gaitbot experiment``); history.csv and lineage.jsonl, where present, are left as the run
wrote them, and summary fields that come only from them (generation-0 bests, the non-physics
share) are kept.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

from gaitbot.errors import GaitbotError
from gaitbot.evolve.versions import running_versions
from gaitbot.files import write_json_atomic
from gaitbot.gait import Gait

# provenance keys that are measurements (rewritten from the replay), not settings
_MEASURED = ("distance_m", "forward_m", "upright", "min_height_m", "ok", "up_z", "fitness_sd", "per_trial")


@dataclass(frozen=True)
class Rerecorded:
    """One gait file: its path, the recorded fitness before, the replayed one now."""

    path: Path
    before: float | None
    after: float

    @property
    def changed(self) -> bool:
        return self.before != self.after


def _read(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise GaitbotError(f"{path}: cannot read it ({exc}); restore it from git") from None
    if not isinstance(data, dict):
        raise GaitbotError(f"{path}: not a JSON object; restore it from git")
    return data


def run_gaits(paths: Iterable[str | os.PathLike]) -> list[Path]:
    """Every best.json under ``paths`` (files or folders) that has its run's config.json beside it."""
    found: list[Path] = []
    for p in map(Path, paths):
        if not p.exists():
            raise GaitbotError(f"{p}: no such file or folder")
        candidates = [p] if p.is_file() else sorted(p.rglob("best.json"))
        found += [c for c in candidates if (c.parent / "config.json").is_file()]
    if not found:
        raise GaitbotError(f"no run's best.json (with config.json beside it) under {', '.join(map(str, paths))}")
    return found


def rerecord_gait(path: Path, *, write: bool = True) -> Rerecorded:
    """Replay one run's best.json as the run scored it; rewrite its recorded numbers and versions."""
    from gaitbot.evolve.replay import replay
    from gaitbot.evolve.run import load_config, record_versions
    from gaitbot.evolve.twin_backend import TwinEvaluator

    gait = Gait.load(path)
    r = replay(path, nthread=1)
    if r.note is not None:
        raise GaitbotError(f"{path}: cannot be replayed exactly ({r.note}); leave it out")
    if write:
        versions = running_versions()
        data = _read(path)
        prov = dict(data.get("provenance") or {})
        for key in _MEASURED:
            if key in prov and key in r.row:
                prov[key] = r.row[key]
        prov["versions"] = versions
        data["fitness"] = float(r.row["fitness"])
        data["provenance"] = prov
        write_json_atomic(path, data)
        ev = load_config(path.parent)["evaluation"]
        record_versions(path.parent, versions, twin_fingerprint=TwinEvaluator.from_description(ev, nthread=1)
                        .fingerprint() if "twin_fingerprint" in ev else None)
    return Rerecorded(path=path, before=gait.fitness, after=float(r.row["fitness"]))


def rerecord_summary(experiment_dir: Path) -> dict[str, Any]:
    """Rewrite an experiment's summary.json from its runs' (re-recorded) best.json files."""
    from gaitbot.evolve.experiment import model_summary, models_ranking, run_dir_of

    path = experiment_dir / "summary.json"
    summary = _read(path)
    for model, m in summary.get("models", {}).items():
        gaits = [Gait.load(run_dir_of(experiment_dir, model, s) / "best.json") for s in m["seeds"]]
        m.update(model_summary([g.fitness for g in gaits], [g.provenance.get("upright") for g in gaits]))
    summary.update(models_ranking(summary.get("models", {})))
    summary["rerecorded"] = {
        "versions": running_versions(),
        "what": "final bests replayed under these versions (gaitbot rerecord); the gaits, the "
                "generation-0 bests and the non-physics shares are the original run's"}
    write_json_atomic(path, summary)
    return summary


def rerecord(paths: Iterable[str | os.PathLike], *, write: bool = True,
             on_gait=None) -> list[Rerecorded]:
    """Re-record every run's best.json under ``paths``, then every experiment summary there.

    ``write=False``: replay only and report (nothing changes). ``on_gait(Rerecorded)`` is
    called after each gait (progress).
    """
    paths = list(paths)
    done = []
    for gait_path in run_gaits(paths):
        item = rerecord_gait(gait_path, write=write)
        done.append(item)
        if on_gait is not None:
            on_gait(item)
    if write:
        roots = {Path(p) for p in paths if Path(p).is_dir()}
        for root in roots:
            for exp in sorted(root.rglob("experiment.json")):
                if (exp.parent / "summary.json").is_file():
                    rerecord_summary(exp.parent)
    return done
