"""A fitted robot file is a robot file (issue 27 item 4): ``evolve --robot FITTED`` evolves in its ``[world]``.

Every trial's nominal is the twin perturbed by the world (``twin.perturb.perturbed_model``, the
emulator's and fit-twin's one formula), the randomized worlds centred on it; config.json and
best.json record it; a replay, the held-out choice, resume and the closing transfer use it.
"""

from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import pytest

from gaitbot.cli import main
from gaitbot.errors import GaitbotError
from gaitbot.evolve.plan import plan_run
from gaitbot.evolve.replay import replay
from gaitbot.gait import Gait
from gaitbot.robot import load_robot
from gaitbot.twin.evaluate import compiled_model
from gaitbot.twin.morphology import load_model
from gaitbot.twin.perturb import perturbed_model
from gaitbot.twin.spec import EvaluationSpec
from gaitbot.twin.trials import Randomize, evaluate_trials, trial_conditions

ROBOT = "calibration/thesis-2-xl430.robot.toml"
WORLD = {"friction": 0.7, "mass": 1.2, "torque": 0.85, "latency_s": 0.02, "backlash_deg": 1.0}
ARGS = ["--generations", "2", "--duration", "1", "--threads", "1", "--plot-every", "0", "--no-render"]


def fitted_robot(tmp_path, world=WORLD):
    """thesis-2-xl430's robot file with a ``[world]`` (as gaitbot fit-twin writes one), in ``tmp_path``."""
    for suffix in (".robot.toml", ".calibration.toml"):
        shutil.copy(ROBOT.replace(".robot.toml", suffix), tmp_path / f"bot{suffix}")
    path = tmp_path / "bot.robot.toml"
    path.write_text(dataclasses.replace(load_robot(path), world=world).to_toml())
    return path


def gaits(n=3, seed=1):
    morph = load_model("thesis-2")
    return morph, np.random.default_rng(seed).uniform(110, 250, (n, 8, morph.n_joints))


def test_a_spec_without_a_world_serialises_as_before_and_one_with_it_round_trips():
    spec = EvaluationSpec(fitness="walk", trials=6, randomize="transfer", rank="min", seed=9)
    assert "world" not in spec.to_dict() and spec.with_(world={}).to_dict() == spec.to_dict()
    assert EvaluationSpec().plain and not EvaluationSpec(world={"friction": 0.7}).plain
    worldly = spec.with_(world=WORLD)
    assert worldly.to_dict() == {**spec.to_dict(), "world": WORLD}
    assert EvaluationSpec.from_dict(json.loads(json.dumps(worldly.to_dict()))) == worldly
    with pytest.raises(GaitbotError, match="'fricton' is not a world factor"):
        EvaluationSpec(world={"fricton": 0.7})
    with pytest.raises(GaitbotError, match="noise_deg is not played"):
        EvaluationSpec(world={"noise_deg": 0.3})


def test_the_world_is_the_nominal_and_the_drawn_worlds_are_centred_on_it():
    morph, angles = gaits()
    world = {"friction": 0.7, "mass": 1.2, "latency_s": 0.02}
    nominal = evaluate_trials(morph, angles, duration_s=1.0, trials=1, nthread=1)
    worldly = evaluate_trials(morph, angles, duration_s=1.0, trials=1, nthread=1, world=world)
    assert not np.allclose(worldly.fitness, nominal.fitness)  # evolving in a world is not the twin
    # the same simulations by hand: the twin perturbed by the world, its latency a trial's own
    base = perturbed_model(compiled_model(morph), world)
    cond = trial_conditions(morph, 1, np.random.default_rng(0), Randomize())
    cond["latency_s"] = np.array([0.02])
    by_hand = evaluate_trials(morph, angles, duration_s=1.0, trials=1, nthread=1, models=[base], conditions=cond)
    assert np.array_equal(worldly.fitness, by_hand.fitness)
    # randomized worlds around it: factors multiply the world's, latencies add to it
    r = Randomize(friction=(0.8, 0.8), latency_s=(0.01, 0.01))
    centred = evaluate_trials(morph, angles, duration_s=1.0, trials=1, randomize=r, nthread=1, world=world)
    cond["latency_s"] = np.array([0.03])
    around = evaluate_trials(morph, angles, duration_s=1.0, trials=1, nthread=1, conditions=cond,
                             models=[perturbed_model(compiled_model(morph), {**world, "friction": 0.7 * 0.8})])
    assert np.allclose(centred.fitness, around.fitness, rtol=0, atol=1e-9)
    # backlash plays as transfer's offsets
    lash = evaluate_trials(morph, angles, duration_s=1.0, trials=1, nthread=1, world={"backlash_deg": 2.0})
    assert not np.allclose(lash.fitness, nominal.fitness)


def test_plan_run_of_a_fitted_robot_file_evolves_in_its_world(tmp_path):
    plain = plan_run(robot=ROBOT, duration_s=1.0)
    assert plain.spec.world is None and "world" not in plain.spec.to_dict()  # no [world]: as before
    plan = plan_run(robot=fitted_robot(tmp_path), duration_s=1.0)
    assert plan.spec.world == WORLD and plan.spec.to_dict()["world"] == WORLD
    assert any("evolving in its [world]" in n for n in plan.notes)
    assert plan.spec.with_(world=None) == plain.spec
    noisy = plan_run(robot=fitted_robot(tmp_path, {"friction": 0.7, "noise_deg": 0.3}), duration_s=1.0)
    assert noisy.spec.world == {"friction": 0.7} and any("noise_deg is not played" in n for n in noisy.notes)


def test_a_run_of_a_fitted_file_records_replays_and_resumes_in_its_world(tmp_path, capsys):
    robot = fitted_robot(tmp_path)
    run = tmp_path / "run"
    assert main(["evolve", "--robot", str(robot), *ARGS, "--out", str(run)]) == 0
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["evaluation"]["world"] == WORLD
    best = Gait.load(run / "best.json")
    assert best.provenance["world"] == WORLD
    # the best's replay (gaitbot simulate) is in that world: the recorded fitness, exactly
    r = replay(run / "best.json")
    assert r.exact and r.row["fitness"] == best.fitness
    # ... and not the twin's own
    nominal = EvaluationSpec.from_dict(best.provenance).with_(world=None, servo_params=cfg["evaluation"].get(
        "servo_params")).evaluate(load_model("thesis-2"), [best], nthread=1,
                                  conditions_key=best.provenance["conditions_key"])
    assert float(nominal.fitness[0]) != best.fitness
    # the closing transfer figure is centred on the world
    transfer = json.loads((run / "transfer.json").read_text())
    assert transfer["world"] == WORLD
    # resume rebuilds the world: two more generations equal a straight 4-generation run
    assert main(["evolve", "--resume", str(run), "--generations", "4", "--threads", "1", "--no-render"]) == 0
    straight = tmp_path / "straight"
    assert main(["evolve", "--robot", str(robot), *ARGS[:1], "4", *ARGS[2:], "--out", str(straight)]) == 0
    def scores(folder):  # generation, best, mean, median, worst, best so far (not the timings)
        return [row.split(",")[:6] for row in (folder / "history.csv").read_text().splitlines()]
    assert scores(run) == scores(straight) and len(scores(run)) == 5
    a, b = (json.loads((f / "best.json").read_text()) for f in (run, straight))
    a["provenance"].pop("run"), b["provenance"].pop("run")
    assert a == b
    # a robot file refitted since is another world: refused on resume, in one line
    capsys.readouterr()
    text = robot.read_text()
    assert "\nfriction = 0.7\n" in text
    robot.write_text(text.replace("\nfriction = 0.7\n", "\nfriction = 0.75\n"))
    assert main(["evolve", "--resume", str(run), "--robot", str(robot), "--generations", "5"]) == 2
    assert "--robot" in capsys.readouterr().err
