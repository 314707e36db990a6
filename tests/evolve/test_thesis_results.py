"""The thesis experiment's committed results (docs/results/thesis) still replay exactly.

The README and docs/evolve.md quote these 15 runs' final best distances. Each best.json,
with its run's config.json beside it, must replay in today's twin to the very fitness the run
recorded, and summary.json must hold those numbers; if the twin's physics changes, this fails
and the quoted figures must be remade: ``gaitbot rerecord docs/results`` after a version bump
(docs/DEVELOPING.md), ``gaitbot experiment thesis`` to redo the experiment.
"""

import json
from pathlib import Path

import pytest

from gaitbot.evolve.replay import replay
from gaitbot.gait import Gait

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results" / "thesis"
SUMMARY = json.loads((RESULTS / "summary.json").read_text(encoding="utf-8"))
RUNS = [(m, s) for m, v in SUMMARY["models"].items() for s in v["seeds"]]


def test_the_summary_is_the_full_design():
    design = SUMMARY["design"]
    assert design["models"] == ["thesis-1", "thesis-2", "thesis-3"]
    assert SUMMARY["generations_compared"] == design["generations"] == 500
    assert len(RUNS) == 15 and all(v["left_out_short"] == [] for v in SUMMARY["models"].values())


@pytest.mark.parametrize("model,seed", RUNS)
def test_each_best_gait_replays_to_its_recorded_distance(model, seed):
    path = RESULTS / model / f"seed{seed}" / "best.json"
    gait = Gait.load(path)
    m = SUMMARY["models"][model]
    assert gait.fitness == m["best_at_compared"][m["seeds"].index(seed)]
    r = replay(path, nthread=1)
    assert r.version_note is None, (f"{r.version_note}: install from requirements.lock "
                                    "(bash scripts/install.sh) or, after bumping it, gaitbot rerecord docs/results")
    assert r.exact and r.row["fitness"] == gait.fitness
