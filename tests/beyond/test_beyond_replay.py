"""`gaitbot simulate best.json` replays every kind of run to the fitness the run recorded, bit for bit."""

import json

import pytest

from gaitbot.cli import main
from gaitbot.gait import Gait
from gaitbot.twin import evaluate
from gaitbot.twin.trials import Damage, evaluate_trials

ARGS = ["--model", "thesis-2", "--generations", "2", "--duration", "1", "--threads", "1", "--no-render",
        "--plot-every", "0"]


def _simulate(path, capsys, *extra):
    capsys.readouterr()
    assert main(["simulate", str(path), "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("name, flags", [
    ("walk", ["--fitness", "walk"]),
    ("damaged", ["--disable", "fl_knee", "--lock", "rr_hip=200"]),
    ("trials", ["--trials", "3", "--randomize", "default", "--rank", "q25", "--seed", "4"]),
    ("walk-trials-damaged", ["--fitness", "walk", "--trials", "2", "--randomize", "friction=0.5:1,latency=0:0.03",
                             "--rank", "min", "--disable", "rl_knee"]),
])
def test_simulate_replays_the_run_exactly(tmp_path, capsys, name, flags):
    run = tmp_path / name
    assert main(["evolve", *ARGS, *flags, "--out", str(run)]) == 0
    best = json.loads((run / "best.json").read_text())
    got = _simulate(run / "best.json", capsys)
    assert got["exact"] is True
    assert got["fitness"] == best["fitness"]  # bit for bit, not approximately
    # the text output prints the same number
    capsys.readouterr()
    assert main(["simulate", str(run / "best.json")]) == 0
    assert f"fitness: {best['fitness']!r}" in capsys.readouterr().out


def test_the_recorded_conditions_are_what_makes_the_replay_exact(tmp_path, capsys):
    run = tmp_path / "r"
    assert main(["evolve", *ARGS, "--trials", "3", "--randomize", "default", "--out", str(run)]) == 0
    best = json.loads((run / "best.json").read_text())
    assert isinstance(best["provenance"]["conditions_key"], int)
    other = dict(best, provenance={**best["provenance"], "conditions_key": best["provenance"]["conditions_key"] ^ 1})
    (tmp_path / "other.json").write_text(json.dumps(other))
    assert _simulate(tmp_path / "other.json", capsys)["fitness"] != best["fitness"]
    old = dict(best, provenance={k: v for k, v in best["provenance"].items() if k != "conditions_key"})
    (tmp_path / "old.json").write_text(json.dumps(old))
    capsys.readouterr()
    assert main(["simulate", str(tmp_path / "old.json")]) == 0
    out = capsys.readouterr().out
    assert "note:" in out and "nominal score" in out
    nominal = evaluate("thesis-2", [Gait.load(tmp_path / "old.json")], duration_s=1.0).fitness[0]
    assert f"fitness: {float(nominal)!r}" in out


def test_a_noise_run_says_it_prints_the_nominal_score(tmp_path, capsys):
    run = tmp_path / "n"
    assert main(["evolve", *ARGS, "--noise", "--out", str(run)]) == 0
    capsys.readouterr()
    assert main(["simulate", str(run / "best.json")]) == 0
    out = capsys.readouterr().out
    assert out.count("note:") == 1 and "--noise" in out
    nominal = evaluate("thesis-2", [Gait.load(run / "best.json")], duration_s=1.0).fitness[0]
    assert f"fitness: {float(nominal)!r}" in out
    assert _simulate(run / "best.json", capsys)["exact"] is False


def test_ad_hoc_damage_and_walk_flags(tmp_path, capsys):
    run = tmp_path / "t"
    assert main(["evolve", *ARGS, "--out", str(run)]) == 0
    gait = Gait.load(run / "best.json")
    plain = _simulate(run / "best.json", capsys)
    assert plain["fitness"] == gait.fitness and plain["exact"] is True
    hurt = _simulate(run / "best.json", capsys, "--disable", "fl_knee", "--lock", "fr_knee=180")
    ref = evaluate_trials("thesis-2", [gait], duration_s=1.0,
                          damage=Damage(disabled=("fl_knee",), locked={"fr_knee": 180.0}))
    assert hurt["fitness"] == float(ref.fitness[0]) and hurt["exact"] is False
    assert hurt["fitness"] != plain["fitness"]
    walk = _simulate(run / "best.json", capsys, "--fitness", "walk")
    assert walk["fitness"] == float(evaluate_trials("thesis-2", [gait], duration_s=1.0, fitness="walk").fitness[0])
    capsys.readouterr()
    assert main(["simulate", str(run / "best.json"), "--disable", "nope"]) == 2
    assert "nope" in capsys.readouterr().err
