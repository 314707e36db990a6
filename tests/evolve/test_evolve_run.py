"""The run folder, checkpoints and exact resume, with the synthetic fitness (no physics)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from evolve_synthetic import GENOME_BITS, ones_count, snapshot, weighted_bits, with_extras

from gaitbot.evolve import GAConfig, RunFolderError, create_run, read_history, read_lineage, run_generations
from gaitbot.evolve.ga import Origin, genomes_from_strs, rebuild_child

HERE = Path(__file__).parent


def new_run(path, generations=20, seed=7, evaluator=with_extras, **kw):
    create_run(path, genome_bits=GENOME_BITS, seed=seed, config=GAConfig(generations=generations),
               evaluation={"kind": "synthetic"})
    return run_generations(path, evaluator, plot_every=0, **kw)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("ref") / "run"
    new_run(d, generations=40)
    return d


def test_the_folder_holds_every_file_and_history_matches_lineage(reference):
    names = set(os.listdir(reference))
    assert {"config.json", "history.csv", "lineage.jsonl", "checkpoint.json"} <= names
    assert not any(n.endswith(".tmp") for n in names)
    cfg = json.loads((reference / "config.json").read_text())
    assert cfg["seed"] == 7 and cfg["ga"]["elites"] == 7 and cfg["genome_bits"] == 192
    assert {"gaitbot", "mujoco", "numpy"} <= set(cfg["versions"])
    hist = read_history(reference)
    lin = read_lineage(reference)
    assert [int(r["generation"]) for r in hist] == list(range(40)) == [g["generation"] for g in lin]
    best_so_far = -np.inf
    for row, gen in zip(hist, lin):
        fit = np.array([a["fitness"] for a in gen["agents"]])
        genomes = genomes_from_strs([a["genome"] for a in gen["agents"]])
        assert (fit == weighted_bits(genomes)).all()          # the logged fitness is the genome's
        assert [a["rank"] for a in gen["agents"]] == list(range(1, 16))
        assert (np.diff(fit) <= 0).all()                      # rank order
        best_so_far = max(best_so_far, fit[0])
        assert (row["best"], row["worst"], row["best_so_far"]) == (fit[0], fit[-1], best_so_far)
        assert row["mean"] == pytest.approx(fit.mean(), rel=1e-12)
        assert all(a["extras"]["ones"] == int(g.sum()) for a, g in zip(gen["agents"], genomes))
    # wall time, written to the millisecond: a toy generation may take less (0.000), none goes back
    elapsed = [r["elapsed_s"] for r in hist]
    assert elapsed[0] >= 0 and (np.diff(elapsed) >= 0).all() and elapsed[-1] > 0


def test_lineage_audits_against_the_thesis(reference):
    lin = read_lineage(reference)
    assert {a["origin"] for a in lin[0]["agents"]} == {"random"}
    for prev, gen in zip(lin, lin[1:]):
        prev_genomes = genomes_from_strs([a["genome"] for a in prev["agents"]])
        kinds = [a["origin"] for a in gen["agents"]]
        assert kinds.count("elite") == 7 and kinds.count("child") == 8
        for a in gen["agents"]:
            g = genomes_from_strs([a["genome"]])[0]
            if a["origin"] == "elite":   # ranks 1-7 unchanged
                assert (g == prev_genomes[a["previous_rank"] - 1]).all() and a["previous_rank"] <= 7
            else:                         # children of ranks 1-8, rebuilt from the record
                o = Origin.from_dict(a)
                pa, pb = a["parents"]
                assert max(pa, pb) <= 8
                assert (rebuild_child(prev_genomes[pa - 1], prev_genomes[pb - 1], o) == g).all()


def test_same_seed_same_run_other_seed_other_run(tmp_path, reference):
    new_run(tmp_path / "again", generations=40)
    assert snapshot(tmp_path / "again") == snapshot(reference)
    new_run(tmp_path / "other", generations=40, seed=8)
    assert snapshot(tmp_path / "other")["lineage"] != snapshot(reference)["lineage"]


def test_stop_and_resume_equals_an_uninterrupted_run(tmp_path, reference):
    calls = {"n": 0}

    def stop_after_13():
        calls["n"] += 1
        return calls["n"] >= 13

    d = tmp_path / "run"
    r = new_run(d, generations=40, should_stop=stop_after_13)
    assert r.interrupted and r.generations_done == 13 and not r.complete
    r = run_generations(d, with_extras, plot_every=0)
    assert r.complete and not r.interrupted
    assert snapshot(d) == snapshot(reference)


def test_a_crash_between_log_append_and_checkpoint_never_duplicates_rows(tmp_path, reference):
    d = tmp_path / "run"
    new_run(d, generations=17)
    old_ck = (d / "checkpoint.json").read_bytes()
    run_generations(d, with_extras, generations=21, plot_every=0)
    # the logs ran 4 generations past a checkpoint: what a crash before the commit leaves
    (d / "checkpoint.json").write_bytes(old_ck)
    assert len(read_history(d)) == 21
    run_generations(d, with_extras, generations=40, plot_every=0)
    assert snapshot(d) == snapshot(reference)


def test_extending_a_finished_run_equals_running_longer(tmp_path, reference):
    d = tmp_path / "run"
    r = new_run(d, generations=25)
    assert r.complete
    r2 = run_generations(d, with_extras, plot_every=0)     # nothing left to do
    assert r2.generations_done == 25 and r2.evaluate_s == 0
    run_generations(d, with_extras, generations=40, plot_every=0)
    assert snapshot(d) == snapshot(reference)
    assert json.loads((d / "config.json").read_text())["ga"]["generations"] == 40


def test_a_crash_during_create_resumes_from_the_seed(tmp_path, reference):
    d = tmp_path / "run"
    create_run(d, genome_bits=GENOME_BITS, seed=7, config=GAConfig(generations=40))
    (d / "checkpoint.json").unlink()
    (d / "history.csv").unlink(missing_ok=True)
    run_generations(d, with_extras, plot_every=0)
    assert snapshot(d) == snapshot(reference)


def test_out_onto_an_existing_run_or_a_full_folder_is_refused(tmp_path, reference):
    before = {p: p.read_bytes() for p in reference.iterdir()}
    with pytest.raises(RunFolderError, match="already holds a run.*--resume"):
        create_run(reference, genome_bits=GENOME_BITS, seed=1)
    assert {p: p.read_bytes() for p in reference.iterdir()} == before
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "notes.txt").write_text("mine")
    with pytest.raises(RunFolderError, match="not empty"):
        create_run(tmp_path / "full", genome_bits=GENOME_BITS, seed=1)
    create_run(tmp_path / "empty", genome_bits=GENOME_BITS, seed=1)  # an empty or new folder is fine


def test_resume_refuses_what_cannot_be_resumed_exactly(tmp_path):
    with pytest.raises(RunFolderError, match="not a gaitbot run folder"):
        run_generations(tmp_path, with_extras)
    d = tmp_path / "run"
    new_run(d, generations=5)
    hist = (d / "history.csv").read_bytes()
    (d / "history.csv").write_bytes(hist[:-30])
    with pytest.raises(RunFolderError, match="shorter than"):
        run_generations(d, with_extras, generations=6)
    (d / "history.csv").write_bytes(hist)
    (d / "checkpoint.json").write_text("{not json")
    with pytest.raises(RunFolderError, match="damaged checkpoint"):
        run_generations(d, with_extras, generations=6)


def test_ties_rank_incumbents_first(tmp_path):
    d = tmp_path / "run"
    new_run(d, generations=30, evaluator=ones_count)
    lin = read_lineage(d)
    for gen in lin[1:]:
        agents = gen["agents"]
        for a, b in zip(agents, agents[1:]):
            if a["fitness"] == b["fitness"] and a["origin"] != b["origin"]:
                assert a["origin"] == "elite"     # an elite keeps its place against an equal child


def test_evaluator_shape_is_checked(tmp_path):
    create_run(tmp_path / "r", genome_bits=GENOME_BITS, seed=1, config=GAConfig(generations=2))
    with pytest.raises(ValueError, match="shape"):
        run_generations(tmp_path / "r", lambda g: np.zeros(3))


def test_fitness_png_is_drawn(tmp_path):
    d = tmp_path / "run"
    create_run(d, genome_bits=GENOME_BITS, seed=1, config=GAConfig(generations=12))
    run_generations(d, with_extras, plot_every=5)
    png = (d / "fitness.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000


# --- kill -9 at arbitrary points ---------------------------------------------------------

def _script(*args):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")])}
    return subprocess.Popen([sys.executable, str(HERE / "evolve_synthetic.py"), *map(str, args)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _rows(d):
    try:
        return max(0, (d / "history.csv").read_text().count("\n") - 1)
    except FileNotFoundError:
        return 0


@pytest.mark.parametrize("mode", ["plain", "known"])
def test_kill_9_anywhere_then_resume_gives_the_uninterrupted_history(tmp_path, mode):
    generations = 150
    ref = tmp_path / "ref"
    p = _script(ref, generations, 5, mode)
    assert p.wait(timeout=120) == 0, p.stderr.read()
    d = tmp_path / "killed"
    rng = np.random.default_rng(0)
    kills = 0
    while True:
        proc = _script(d, generations, 5, mode)
        # wait for it to make progress, then kill -9 it a random moment later, wherever it is
        # (inside an evaluation, a log append, a checkpoint rename, or the plain exit)
        start_rows = _rows(d)
        while proc.poll() is None and _rows(d) <= start_rows:
            time.sleep(0.002)
        time.sleep(rng.uniform(0.0, 0.15))
        if proc.poll() is not None:
            assert proc.returncode == 0, proc.stderr.read()
            break
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        kills += 1
    assert kills >= 3
    assert _rows(d) == generations
    assert snapshot(d) == snapshot(ref)
    assert not [n for n in os.listdir(d) if n.endswith(".tmp")]  # stale temps of killed writes are swept


def _origin_named_extras(genomes):
    """Extras named like every Origin field (the walk measure has one: "flipped")."""
    from gaitbot.evolve import Evaluation

    f = weighted_bits(genomes)
    n = len(f)
    return Evaluation(f, {k: np.full(n, 0.5) for k in ("flipped", "parents", "crossover", "side", "origin",
                                                          "previous_rank", "rank", "genome", "fitness")})


def test_an_extra_named_like_an_origin_field_keeps_both(tmp_path):
    d = tmp_path / "run"
    new_run(d, generations=3, evaluator=_origin_named_extras)
    lin = read_lineage(d)
    raw = json.loads((d / "lineage.jsonl").read_text().splitlines()[1])
    assert raw["format"] == "gaitbot.lineage/2"
    prev_genomes = genomes_from_strs([a["genome"] for a in lin[0]["agents"]])
    children = [a for a in lin[1]["agents"] if a["origin"] == "child"]
    assert children
    for a in children:  # the mutated bits survive the walk term and rebuild the child
        assert isinstance(a["flipped"], list) and a["extras"]["flipped"] == 0.5
        pa, pb = a["parents"]
        child = rebuild_child(prev_genomes[pa - 1], prev_genomes[pb - 1], Origin.from_dict(a))
        assert (child == genomes_from_strs([a["genome"]])[0]).all()
    for a in lin[1]["agents"]:
        assert a["extras"] == {k: 0.5 for k in a["extras"]} and len(a["extras"]) == 9
        assert isinstance(a["rank"], int) and a["genome"].strip("01") == ""


def test_a_flat_lineage_1_line_reads_in_the_nested_shape(tmp_path):
    d = tmp_path / "old"
    d.mkdir()
    child = {"rank": 1, "genome": "01", "fitness": 2.0, "origin": "child", "parents": [1, 2], "crossover": 1,
             "side": 0, "flipped": [0], "distance_m": 2.0}
    walk = {"rank": 2, "genome": "10", "fitness": 1.0, "origin": "elite", "previous_rank": 1, "flipped": 1.0}
    (d / "lineage.jsonl").write_text(json.dumps({"generation": 0, "agents": [child, walk]}) + "\n")
    a, b = read_lineage(d)[0]["agents"]
    assert a["flipped"] == [0] and a["extras"] == {"distance_m": 2.0}
    assert "flipped" not in b and b["extras"] == {"flipped": 1.0} and b["previous_rank"] == 1
