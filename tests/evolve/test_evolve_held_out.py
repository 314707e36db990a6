"""A robot run's best is chosen on held-out worlds and still replays exactly (issue 14)."""

from __future__ import annotations

import json

import numpy as np

from gaitbot.cli import main
from gaitbot.evolve.held_out import held_out_models, select_best
from gaitbot.evolve.replay import replay
from gaitbot.gait import Gait
from gaitbot.twin.evaluate import compiled_model
from gaitbot.twin.morphology import load_model

ROBOT = "calibration/thesis-2-xl430.robot.toml"


def test_selection_worlds_hold_the_nominal_twin_and_corners():
    base = compiled_model(load_model("thesis-2"))
    models, latency = held_out_models(base, seed=3, draws=2)
    assert np.array_equal(models[0].actuator_gainprm, base.actuator_gainprm) and latency[0] == 0.0
    assert len(models) == 1 + 2 * 8 + 1 + 1 + 2  # nominal, 8 two-sided factors, deadband's and latency's one end, draws
    damped = [m for m in models[1:-2] if not np.array_equal(m.pair_solref, base.pair_solref)]
    assert len(damped) == 2  # transfer-v2's contact damping, at both ends, as the report perturbs it
    again, _ = held_out_models(base, seed=3, draws=2)
    assert all(np.array_equal(a.pair_friction, b.pair_friction) for a, b in zip(models, again))


def test_a_robot_run_writes_a_held_out_best_that_replays_exactly(tmp_path, capsys):
    run = tmp_path / "r"
    assert main(["evolve", "--robot", ROBOT, "--generations", "2", "--duration", "1", "--threads", "1",
                 "--plot-every", "0", "--no-render", "--out", str(run)]) == 0
    out = capsys.readouterr().out
    assert "held-out worlds" in out and "transfer (transfer-v2)" in out
    evaluation = json.loads((run / "config.json").read_text())["evaluation"]
    assert (evaluation["trials"], evaluation["rank"], evaluation["randomize"]["nominal_trial"]) == (6, "min", True)
    best = Gait.load(run / "best.json")
    record = best.provenance["held_out"]
    assert record["worlds"] == 25 and 1 <= record["ga_rank_of_choice"] <= record["candidates"]
    r = replay(run / "best.json", nthread=1)
    assert r.exact and r.row["fitness"] == best.fitness  # the run's own number for that genome
    transfer = json.loads((run / "transfer.json").read_text())
    assert transfer["suite"] == "transfer-v2"
    assert best.provenance["transfer"] == {"suite": "transfer-v2", "file": "transfer.json",
                                           "summary": transfer["summary"]}  # best.json records it
    before = json.loads((run / "best.json").read_text())
    select_best(run, nthread=1)  # chooses again (without measuring transfer again)
    after = json.loads((run / "best.json").read_text())
    before["provenance"].pop("transfer")
    assert after == before  # deterministic
