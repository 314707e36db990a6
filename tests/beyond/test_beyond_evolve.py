"""`gaitbot evolve` past the thesis: walk, trials, noise, damage, the end-of-run render."""

import json

import numpy as np

from gaitbot.cli import main
from gaitbot.evolve.twin_backend import TwinEvaluator, evolve, resume
from gaitbot.twin import evaluate, render

GL = render.gl_problem()
ARGS = ["--model", "thesis-3", "--generations", "3", "--duration", "0.5", "--threads", "1"]


def test_the_thesis_default_is_untouched(tmp_path):
    ev = TwinEvaluator("thesis-1", duration_s=0.5, nthread=1)
    assert ev.plain and ev.beyond() == {}
    genomes = np.random.default_rng(3).integers(0, 2, size=(5, ev.genome_bits), dtype=np.uint8)
    ref = evaluate("thesis-1", ev.angles_deg(genomes), duration_s=0.5, nthread=1)
    assert np.array_equal(ev(genomes).fitness, ref.fitness)
    assert main(["evolve", *ARGS, "--out", str(tmp_path / "d"), "--no-render"]) == 0
    keys = set(json.loads((tmp_path / "d" / "config.json").read_text())["evaluation"])
    assert not keys & {"trials", "randomize", "rank", "noise", "damage", "trials_seed"}


def test_walk_trials_and_damage_reach_the_run_folder(tmp_path, capsys):
    d = tmp_path / "w"
    assert main(["evolve", *ARGS, "--out", str(d), "--fitness", "walk", "--trials", "2", "--randomize",
                 "default", "--rank", "q25", "--disable", "fl_knee", "--strip-every", "2"]) == 0
    ev = json.loads((d / "config.json").read_text())["evaluation"]
    assert ev["fitness_version"] == "walk-v1" and ev["trials"] == 2 and ev["rank"] == "q25"
    assert ev["damage"] == {"disabled": ["fl_knee"], "locked": {}}
    assert ev["randomize"]["latency_s"] == [0.0, 0.04]
    best = json.loads((d / "best.json").read_text())["provenance"]
    for term in ("forward_m", "low_s", "tilt_s", "flipped", "airborne_s", "lateral_m", "turn_rad", "energy_j",
                 "fitness_sd"):
        assert term in best, term
    agent = json.loads((d / "lineage.jsonl").read_text().splitlines()[0])["agents"][0]
    assert "energy_j" in agent["extras"] and "airborne_s" in agent["extras"]
    if GL is None:
        assert (d / "best.mp4").exists() or (d / "best.gif").exists()
        assert (d / "strips" / "gen-0001.png").exists()
    else:
        assert "no video" in capsys.readouterr().err


def test_a_trials_run_resumes_exactly(tmp_path):
    kw = dict(seed=2, duration_s=0.5, nthread=1, plot_every=0, fitness="walk", trials=2,
              randomize="default", noise=True, damage={"disabled": ["fl_knee"]})
    evolve("thesis-3", out=tmp_path / "a", generations=3, **kw)
    evolve("thesis-3", out=tmp_path / "b", generations=2, **kw)
    resume(tmp_path / "b", generations=3, nthread=1, plot_every=0)
    assert (tmp_path / "a" / "lineage.jsonl").read_bytes() == (tmp_path / "b" / "lineage.jsonl").read_bytes()
    best = [json.loads((tmp_path / r / "best.json").read_text()) for r in "ab"]
    for b in best:
        b["provenance"].pop("run")  # the folder's name
    assert best[0] == best[1]


def test_bad_flags_are_one_line_errors(tmp_path, capsys):
    assert main(["evolve", *ARGS, "--out", str(tmp_path / "x"), "--disable", "fl_elbow"]) == 2
    assert main(["evolve", *ARGS, "--out", str(tmp_path / "y"), "--randomize", "gravity=1:2"]) == 2
    assert main(["evolve", *ARGS, "--out", str(tmp_path / "z"), "--trials", "0"]) == 2
    err = capsys.readouterr().err
    assert "joints:" in err and "NAME=LOW:HIGH" in err and "trials" in err
