"""MAP-Elites repertoire (ribs) and trial-and-error adaptation (a numpy GP) in the twin."""

import json
import subprocess
import sys

import numpy as np
import pytest

from gaitbot.evolve import adapt as ad
from gaitbot.evolve import repertoire as rep
from gaitbot.gait import Gait
from gaitbot.twin import evaluate

SMALL = rep.RepertoireConfig(evaluations=150, emitters=2, batch_size=25)


def _make(path, **kw):
    return rep.create(path, "thesis-2", seed=3, config=SMALL, duration_s=0.5, nthread=1, **kw)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = _make(tmp_path_factory.mktemp("rep") / "ref")
    rep.run(d, nthread=1)
    return d


def test_the_folder_holds_an_elite_per_cell_each_a_gait_that_replays(reference):
    rows = rep.read_archive(reference)
    assert 10 <= len(rows) <= SMALL.direction_bins * SMALL.height_bins
    assert len(set(r["cell"] for r in rows)) == len(rows)
    assert len(list((reference / "elites").glob("cell-*.json"))) == len(rows)
    assert (reference / "archive.png").stat().st_size > 10_000
    best = max(rows, key=lambda r: r["fitness"])
    g = Gait.load(reference / best["gait"])
    assert g.genome == best["genome"] and g.fitness == best["fitness"]
    again = evaluate("thesis-2", [g], duration_s=0.5, fitness="distance", nthread=1)
    assert float(again.fitness[0]) == best["fitness"]
    for r in rows:
        assert -180 <= r["direction_deg"] <= 180 and r["min_height_m"] >= 0


def test_stop_and_resume_gives_the_uninterrupted_archive(tmp_path, reference):
    d = _make(tmp_path / "run")
    calls = {"n": 0}

    def stop():
        calls["n"] += 1
        return calls["n"] == 2
    rep.run(d, nthread=1, should_stop=stop)
    assert len(json.loads((d / "state.json").read_text())["told"]) == 2 < SMALL.iterations
    me = rep.run(d, nthread=1)
    assert (d / "archive.csv").read_text() == (reference / "archive.csv").read_text()
    again, _ = rep._rebuild(d, rep.load_meta(d), 64)
    assert again.digest() == me.digest()


def test_another_seed_fills_another_archive(tmp_path, reference):
    d = rep.create(tmp_path / "s4", "thesis-2", seed=4, config=SMALL, duration_s=0.5, nthread=1)
    rep.run(d, nthread=1)
    assert (d / "archive.csv").read_text() != (reference / "archive.csv").read_text()


def test_the_gp_passes_through_what_it_saw_and_keeps_the_prior_far_away():
    pts = ad.behaviour_points(np.array([0.0, 90.0, -179.0, 179.0]), np.array([0.05, 0.05, 0.05, 0.05]), 0.1)
    prior = np.array([1.0, 2.0, 3.0, 3.0])
    cfg = ad.AdaptConfig(length_scale=0.1)
    mean, sd = ad.posterior(pts, prior, [2], [0.5], cfg, 3.0)
    assert mean[2] == pytest.approx(0.5, abs=1e-2) and sd[2] < 0.05 * sd[0]
    assert mean[3] < 1.0                                   # -179° and 179° are neighbours
    assert mean[1] == pytest.approx(2.0, abs=1e-3)          # 90° away: nearly the prior


def test_adapt_skips_what_failed_and_stops_at_alpha():
    rows = [{"cell": i, "direction_deg": d, "min_height_m": 0.05, "fitness": f, "genome": str(i)}
            for i, (d, f) in enumerate([(0, 3.0), (10, 2.9), (180, 2.0), (-90, 1.0)])]
    broken = {"0": 0.1, "1": 0.2, "2": 1.9, "3": 1.0}     # the ahead gaits broke with the damage
    res = ad.adapt(rows, 0.1, lambda g: broken[g], config=ad.AdaptConfig(length_scale=0.2))
    assert [t.cell for t in res.trials][:1] == [0] and res.best.cell == 2
    assert "0.9 ×" in res.stopped
    assert res.trials_to_reach(0.5) == next(t.number for t in res.trials if t.cell == 2)   # 1.9 ≥ 0.5 × 3.0
    assert res.trials_to_reach(0.99) is None


def gaitbot(*args):
    return subprocess.run([sys.executable, "-m", "gaitbot", *map(str, args)], capture_output=True, text=True,
                          timeout=300)


def test_cli_adapt_prints_each_trial_and_refuses_a_foreign_or_empty_repertoire(tmp_path, reference):
    p = gaitbot("adapt", "--repertoire", reference, "--disable", "fl_hip", "--max-trials", "3", "--threads", "1",
                "--out", tmp_path / "a.json")
    assert p.returncode == 0, p.stderr
    assert "trial 1: cell" in p.stdout and "stopped:" in p.stdout
    record = json.loads((tmp_path / "a.json").read_text())
    assert record["format"] == ad.ADAPT_FORMAT and record["disable"] == ["fl_hip"] and record["trials"]
    assert len(record["trials"]) <= 3 and record["settings"]["max_trials"] == 3
    p = gaitbot("adapt", "--repertoire", reference, "--model", "thesis-1")
    assert p.returncode == 2 and "made for model thesis-2, not thesis-1" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    empty = _make(tmp_path / "empty")
    (empty / "archive.csv").write_text("cell,direction_bin,height_bin,direction_deg,min_height_m,fitness,genome,gait\n")
    p = gaitbot("adapt", "--repertoire", empty, "--disable", "fl_hip")
    assert p.returncode == 2 and "holds no elites" in p.stderr and len(p.stderr.strip().splitlines()) == 1
    p = gaitbot("adapt", "--repertoire", tmp_path)
    assert p.returncode == 2 and "not a gaitbot repertoire" in p.stderr


def test_cli_repertoire_kill_9_then_resume_equals_uninterrupted_and_settings_are_fixed(tmp_path, reference):
    import signal
    import time

    args = ("repertoire", "--model", "thesis-2", "--evaluations", "150", "--duration", "0.5", "--seed", "3",
            "--threads", "1")
    d = tmp_path / "r"
    # the CLI's default emitters (4 × 25) differ from SMALL's, so compare CLI with CLI
    ref = tmp_path / "ref"
    assert gaitbot(*args, "--out", ref).returncode == 0
    p = subprocess.Popen([sys.executable, "-m", "gaitbot", *map(str, args), "--out", d],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    while p.poll() is None and not (d / "state.json").exists() or \
            p.poll() is None and not json.loads((d / "state.json").read_text() or '{"told": []}')["told"]:
        time.sleep(0.02)
    p.send_signal(signal.SIGKILL)
    p.communicate(timeout=60)
    assert p.returncode == -signal.SIGKILL
    assert len(json.loads((d / "state.json").read_text())["told"]) < 2     # killed before the end
    r = gaitbot("repertoire", "--resume", d, "--seed", "4")
    assert r.returncode == 2 and "--seed: the repertoire was started with --seed 3" in r.stderr
    r = gaitbot("repertoire", "--resume", d, "--evaluations", "150")
    assert r.returncode == 0, r.stderr
    assert (d / "archive.csv").read_text() == (ref / "archive.csv").read_text()


def test_cli_report_of_a_repertoire_shows_the_heat_map_and_the_best_elites(reference):
    p = gaitbot("report", reference)
    assert p.returncode == 0, p.stderr
    page = (reference / "report.html").read_text()
    assert "data:image/png;base64," in page and "The 10 farthest elites" in page
    best = max(rep.read_archive(reference), key=lambda r: r["fitness"])
    assert f"{best['fitness']:.3f}" in page and best["gait"] in page


def test_cli_adapt_on_the_robot_deploys_each_trial_and_asks_its_distance(tmp_path, reference):
    """``--port``: every trial is a deploy on the servos (here the emulator) and the user's typed
    distance is what the search learns from; a bad answer is asked again, no answer stops it."""
    emu = subprocess.Popen([sys.executable, "-m", "gaitbot", "emulate", "--servo", "xl430-w250:1-8"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = emu.stdout.readline().strip()
        assert port.startswith("/dev/"), emu.stderr.read()
        robot = "calibration/thesis-2-xl430.robot.toml"
        common = ["adapt", "--repertoire", reference, "--robot", robot, "--port", port, "--duration", "0.5",
                  "--max-trials", "3", "--out", tmp_path / "a.json"]
        p = subprocess.run([sys.executable, "-m", "gaitbot", *map(str, common)], input="0.02\nfar\n0.01\n0.03\n",
                           capture_output=True, text=True, timeout=300)
        assert p.returncode == 0, p.stdout + p.stderr
        assert p.stdout.count("distance walked from the start mark (m):") == 4  # "far" was asked again
        assert "'far' is not a distance" in p.stdout
        trials = json.loads((tmp_path / "a.json").read_text())["trials"]
        assert [t["fitness_m"] for t in trials] == [0.02, 0.01, 0.03]  # what was typed, in order
        assert len({t["cell"] for t in trials}) == 3  # the GP moved on after each poor outcome
        p = subprocess.run([sys.executable, "-m", "gaitbot", *map(str, common)], input="", capture_output=True,
                           text=True, timeout=300)
        assert p.returncode == 2 and "no distance given" in p.stderr and "Traceback" not in p.stderr
        p = subprocess.run([sys.executable, "-m", "gaitbot", *map(str, common), "--disable", "fl_hip"],
                           capture_output=True, text=True, timeout=60)
        assert p.returncode == 2 and "damage is the robot's own" in p.stderr
    finally:
        emu.terminate()
        emu.wait(timeout=10)
