"""A robot run's closing steps are part of the run: Ctrl-C during one, then --resume, finishes them (issue 29)."""

from __future__ import annotations

import json

import pytest

from gaitbot.cli import main
from gaitbot.evolve import execute as execute_module
from gaitbot.evolve.execute import pending_steps
from gaitbot.gait import Gait

ROBOT = "calibration/thesis-2-xl430.robot.toml"
ARGS = ["--robot", ROBOT, "--generations", "2", "--duration", "1", "--threads", "1", "--plot-every", "0",
        "--no-render"]


def test_ctrl_c_in_the_transfer_step_then_resume_finishes_the_closing_steps(tmp_path, capsys, monkeypatch):
    run = tmp_path / "r"
    real = execute_module.record_transfer

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(execute_module, "record_transfer", interrupted)
    assert main(["evolve", *ARGS, "--out", str(run)]) == 130
    assert "Resume with: gaitbot evolve --resume" in capsys.readouterr().err
    assert pending_steps(run, render=False) == ["transfer"]
    chosen = json.loads((run / "best.json").read_text())
    assert "held_out" in chosen["provenance"] and not (run / "transfer.json").exists()

    monkeypatch.setattr(execute_module, "record_transfer", real)
    assert main(["evolve", "--resume", str(run), "--no-render"]) == 0
    out = capsys.readouterr().out
    best = Gait.load(run / "best.json")
    # the held-out choice was kept (the generations were not replayed over it), then measured
    assert best.provenance["held_out"] == chosen["provenance"]["held_out"]
    assert best.provenance["transfer"]["file"] == "transfer.json" and (run / "transfer.json").exists()
    generation = best.provenance["generation"] + 1  # counted from 1 in every printed line
    assert f"best.json: the gait of generation {generation} of 2" in out and "transfer (transfer-v2)" in out
    assert pending_steps(run, render=False) == []
    assert main(["evolve", "--resume", str(run), "--no-render"]) == 0
    assert "closing steps done, nothing to do" in capsys.readouterr().err


def test_closing_state_follows_the_generations(tmp_path):
    from gaitbot.evolve.run import RunFolderError, begin_closing, closing_state, record_closing

    (tmp_path / "checkpoint.json").write_text(json.dumps({"generation": 3}))
    assert begin_closing(tmp_path, ["held_out", "transfer"]) == (["held_out", "transfer"], [])
    record_closing(tmp_path, "held_out")
    assert begin_closing(tmp_path, ["held_out", "transfer", "video"]) == (["held_out", "transfer"], ["held_out"])
    (tmp_path / "checkpoint.json").write_text(json.dumps({"generation": 5}))  # extended: redo them
    assert closing_state(tmp_path) is None
    (tmp_path / "closing.json").write_text("{")
    with pytest.raises(RunFolderError, match="delete it and resume"):
        closing_state(tmp_path)


def test_a_sweep_run_ends_a_robot_run_as_execute_does(tmp_path):
    # issue 28: the sweep's worker function (what each Ray task runs) does execute's closing
    # steps, so a robot-default run's best.json is the held-out choice either way, byte for byte
    from gaitbot.evolve import backends, experiment
    from gaitbot.evolve.execute import execute
    from gaitbot.evolve.plan import plan_run

    plan = plan_run(robot=ROBOT, duration_s=1.0)
    alone = tmp_path / "execute" / "seed0"  # named as the sweep names its run (best.json records it)
    straight = execute(plan, out=alone, generations=2, nthread=1, plot_every=0, render=False)
    assert straight.ending is not None and straight.ending.held_out is not None

    root = tmp_path / "sweep"
    rd = experiment.run_dir_of(root, plan.model, 0)
    backends.evolve(plan.model, out=rd, spec=plan.spec, seed=0, generations=1, nthread=1, plot_every=0)
    design = {"generations": 2, "fitness": None, "duration_s": None, "pose_s": None}  # a resume reads config.json
    row = backends.sweep_run(str(root), plan.model, 0, design, plot_every=0)
    assert row["generations_done"] == 2 and not row["interrupted"]
    assert (rd / "best.json").read_bytes() == (alone / "best.json").read_bytes()
    assert (rd / "transfer.json").exists() and pending_steps(rd, render=False) == []
