"""Exact early stopping (issue 31): selection, lineage's kept ranks and best.json are those of --exhaustive."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gaitbot.evolve import early_stop, twin_backend
from gaitbot.evolve.plan import plan_run

ROBOT = "calibration/thesis-2-xl430.robot.toml"


def test_decide_stops_only_agents_that_cannot_reach_the_kept_ranks():
    rng = np.random.default_rng(4)
    for _ in range(200):
        n, k, keep = int(rng.integers(3, 16)), int(rng.integers(2, 7)), int(rng.integers(1, 9))
        truth = np.round(rng.uniform(0, 3, (n, k)), 1)  # rounded: ties happen
        calls = []

        def play(agents, worlds, truth=truth, calls=calls):
            calls.append((list(agents), list(worlds)))
            block = truth[np.ix_(list(agents), list(worlds))]
            return block, {"distance_m": block * 2}

        scores, terms = early_stop.decide(play, n, k, keep)
        fitness, means, _, played = early_stop.summarize(scores, terms)
        exact = truth.min(axis=1)
        full = played == k
        assert np.array_equal(fitness[full], exact[full]) and np.all(fitness >= exact)
        assert np.array_equal(means["distance_m"][full], (truth * 2).mean(axis=1)[full])
        order = np.argsort(-exact, kind="stable")[:keep]  # the kept ranks of playing every world
        assert full[order].all()
        assert np.array_equal(np.argsort(-fitness, kind="stable")[:keep], order)
        assert len(calls) <= 3


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("early")
    plan = plan_run(robot=ROBOT, duration_s=3.0)
    for exhaustive in (False, True):
        twin_backend.evolve(plan.model, out=out / f"x{int(exhaustive)}", spec=plan.spec, seed=9, generations=4,
                            nthread=1, plot_every=0, exhaustive=exhaustive)
    return out / "x0", out / "x1"


def _lines(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_early_stopping_keeps_selection_lineage_and_best_of_playing_every_world(two_runs):
    early, every = two_runs
    assert json.loads((early / "config.json").read_text()).get("exhaustive", False) is False
    assert json.loads((every / "config.json").read_text())["exhaustive"] is True
    a, b = _lines(early / "lineage.jsonl"), _lines(every / "lineage.jsonl")
    stopped = [agent for rec in a for agent in rec["agents"] if "worlds" in agent]
    assert stopped, "no agent was stopped early: the test shows nothing"
    assert all(1 <= agent["worlds"] < 6 and agent["rank"] > 8 for agent in stopped)
    assert not any("worlds" in agent for rec in b for agent in rec["agents"])
    for ra, rb in zip(a, b, strict=True):
        assert ra["agents"][:8] == rb["agents"][:8]  # the ranks kept or bred from: identical
        exact = {agent["genome"]: agent["fitness"] for agent in rb["agents"]}
        assert all(agent["fitness"] >= exact[agent["genome"]] for agent in ra["agents"])  # a bound
    ca, cb = (json.loads((r / "checkpoint.json").read_text()) for r in two_runs)
    assert ca["population"] == cb["population"] and ca["origins"] == cb["origins"] and ca["rng"] == cb["rng"]
    ba, bb = (json.loads((r / "best.json").read_text()) for r in two_runs)
    ba["provenance"].pop("run"), bb["provenance"].pop("run")
    assert ba == bb
    ha = [row.split(",")[:2] for row in (early / "history.csv").read_text().splitlines()]
    hb = [row.split(",")[:2] for row in (every / "history.csv").read_text().splitlines()]
    assert ha == hb  # generation and best; mean, median, worst read over bounds (never lower)
