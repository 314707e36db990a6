"""`--resume` keeps a run's settings: the same value is accepted, another refused in one line.

Also: --generations only grows, a complete run says so, a lost checkpoint is refused, --robot
with another --model is refused, and count flags are checked (issue 17).
"""

import shutil
from pathlib import Path

import pytest

from gaitbot.cli import main

ROBOT = str(Path(__file__).resolve().parents[2] / "calibration" / "thesis-1-xl430.robot.toml")
START = ["--model", "thesis-1", "--generations", "2", "--duration", "0.3", "--seed", "7", "--threads", "1",
         "--plot-every", "0", "--no-render"]


def folder_bytes(d):
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


@pytest.fixture(scope="module")
def run2(tmp_path_factory):
    d = tmp_path_factory.mktemp("resume") / "A2"
    assert main(["evolve", *START, "--out", str(d)]) == 0
    return d


@pytest.fixture
def run_copy(run2, tmp_path):
    d = tmp_path / "A2"
    shutil.copytree(run2, d)
    return d


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("flags, recorded", [
    (["--seed", "3"], "with --seed 7"),
    (["--seed", "0"], "with --seed 7"),               # the default, given explicitly, is still a value
    (["--fitness", "walk"], "with --fitness distance"),
    (["--duration", "5"], "with --duration 0.3"),
    (["--pose-s", "0.25"], "with --pose-s 0.333333"),
    (["--model", "thesis-2"], "with --model thesis-1"),
    (["--trials", "4"], "with --trials 1"),
    (["--rank", "q25"], "with --rank mean"),
    (["--randomize", "default"], "without --randomize"),
    (["--noise"], "without --noise"),
    (["--disable", "fl_knee"], "without --disable"),
    (["--lock", "fl_knee=190"], "without --lock"),
    (["--generations", "9", "--fitness", "walk"], "with --fitness distance"),
])
def test_a_different_setting_is_refused_naming_the_flag_and_the_recorded_value(run2, capsys, flags, recorded):
    before = folder_bytes(run2)
    assert main(["evolve", "--resume", str(run2), *flags]) == 2
    err = one_line_error(capsys)
    flag = recorded.split("--")[1].split()[0]
    assert f"error: --{flag}: the run was started {recorded}," in err, err
    assert folder_bytes(run2) == before


def test_the_same_settings_are_accepted_and_generations_grow(run_copy, capsys):
    assert main(["evolve", "--resume", str(run_copy), *START[:2], "--seed", "7", "--duration", "0.3",
                 "--fitness", "distance", "--generations", "3", "--threads", "1", "--no-render"]) == 0
    assert len((run_copy / "lineage.jsonl").read_text().splitlines()) == 3
    out = capsys.readouterr().out
    assert "generation" in out
    assert out.splitlines()[-1] == (f"next: gaitbot report {run_copy}, then gaitbot deploy {run_copy / 'best.json'} "
                                    "--robot ROBOT.robot.toml --dry-run")


def test_no_render_is_kept_across_resume(run_copy, capsys):
    import json

    assert json.loads((run_copy / "config.json").read_text())["choices"] == {"render": False}
    assert main(["evolve", "--resume", str(run_copy), "--generations", "3", "--threads", "1"]) == 0  # no --no-render
    out, err = capsys.readouterr()
    assert "video:" not in out and "no video" not in err and "no pictures" not in err
    assert not list(run_copy.glob("best.mp4")) + list(run_copy.glob("best.gif"))


def test_fewer_generations_are_refused_and_a_complete_run_says_so(run2, capsys):
    before = folder_bytes(run2)
    assert main(["evolve", "--resume", str(run2), "--generations", "1"]) == 2
    err = one_line_error(capsys)
    assert "--generations 1" in err and "already 2" in err and "only grow" in err
    assert main(["evolve", "--resume", str(run2)]) == 0
    err = capsys.readouterr().err
    assert "complete (2 of 2 generations)" in err and "--generations N" in err
    assert folder_bytes(run2) == before


def test_a_lost_checkpoint_is_refused_not_restarted(run_copy, capsys):
    (run_copy / "checkpoint.json").unlink()
    before = folder_bytes(run_copy)
    assert main(["evolve", "--resume", str(run_copy), "--generations", "4"]) == 2
    err = one_line_error(capsys)
    assert "checkpoint.json: missing" in err and "2 generation(s)" in err
    assert folder_bytes(run_copy) == before          # config.json's target untouched too


def test_robot_for_another_model_is_refused(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["evolve", "--robot", ROBOT, "--model", "thesis-2", "--out", str(out)]) == 2
    err = one_line_error(capsys)
    assert "--model thesis-2" in err and "thesis-1" in err and ROBOT in err
    assert not out.exists()


def test_robot_on_resume_is_refused_for_a_run_on_the_catalogs_servos(run2, capsys):
    # the run was thesis-1 on the thesis twin's servos (datasheet-v1); a robot file means its
    # servos as measured (bam-m1 per joint): another body, so refused
    assert main(["evolve", "--resume", str(run2), "--robot", ROBOT]) == 2
    assert "--robot" in one_line_error(capsys)


def test_robot_with_measured_servos_must_be_the_same_on_resume(tmp_path, capsys):
    for suffix in (".robot.toml", ".calibration.toml"):
        shutil.copy(ROBOT.replace(".robot.toml", suffix), tmp_path / f"bot{suffix}")
    robot = tmp_path / "bot.robot.toml"
    with open(robot, "a") as fh:
        fh.write("\n[servo_params.fl_hip]\nsaturation_deg = 12.5\nspeed_limit_deg_s = 300.0\n"
                 "time_constant_s = 0.03\n")
    run = tmp_path / "run"
    assert main(["evolve", "--robot", str(robot), "--generations", "1", "--duration", "0.2", "--threads", "1",
                 "--plot-every", "0", "--no-render", "--out", str(run)]) == 0
    assert main(["evolve", "--resume", str(run), "--robot", str(robot)]) == 0      # the same servos
    capsys.readouterr()
    robot.write_text(robot.read_text().replace("12.5", "13.5"))                   # re-identified since
    assert main(["evolve", "--resume", str(run), "--robot", str(robot), "--generations", "2"]) == 2
    assert "--robot: the run was started for model thesis-1 with measured servos for fl_hip" in one_line_error(capsys)
    assert main(["evolve", "--resume", str(run), "--robot", ROBOT, "--generations", "2"]) == 2   # catalog servos
    one_line_error(capsys)
    assert len((run / "lineage.jsonl").read_text().splitlines()) == 1


@pytest.mark.parametrize("flag", ["--threads", "--generations"])
def test_zero_counts_name_the_flag(tmp_path, capsys, flag):
    assert main(["evolve", flag, "0", "--out", str(tmp_path / "z")]) == 2
    err = one_line_error(capsys)
    assert f"{flag}: 0; must be ≥ 1" in err and "nthread" not in err


@pytest.mark.parametrize("command", [["evolve"], ["experiment", "thesis"]])
def test_an_absurd_generation_count_is_refused_at_once(tmp_path, capsys, command):
    assert main([*command, "--generations", "99999999999", "--out", str(tmp_path / "g")]) == 2
    assert "--generations: 99999999999; must be ≤ 1000000" in one_line_error(capsys)
    assert list(tmp_path.iterdir()) == []


def test_experiment_design_is_fixed_on_resume(tmp_path, capsys):
    out = tmp_path / "exp"
    assert main(["experiment", "thesis", "--out", str(out), "--models", "thesis-3", "--generations", "1",
                 "--seeds", "1", "--duration", "0.2", "--threads", "1"]) == 0
    capsys.readouterr()
    before = (out / "experiment.json").read_bytes()
    for flags, words in ((["--duration", "5"], "--duration 0.2"), (["--models", "thesis-1"], "--models thesis-3"),
                         (["--fitness", "forward"], "--fitness distance"),
                         (["--generations", "0"], "--generations: 0")):
        assert main(["experiment", "thesis", "--resume", str(out), *flags]) == 2
        assert words in one_line_error(capsys)
    # the same design given again is accepted (nothing left to do: it is complete)
    assert main(["experiment", "thesis", "--resume", str(out), "--models", "thesis-3", "--duration", "0.2",
                 "--generations", "1", "--threads", "1"]) == 0
    assert (out / "experiment.json").read_bytes() == before
