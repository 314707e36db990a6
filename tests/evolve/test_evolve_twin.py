"""Short real runs in the twin, end to end: library, CLI, kill -9, Ctrl-C, best.json replay."""

import json
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from evolve_synthetic import same_results, snapshot

from gaitbot.errors import GaitbotError
from gaitbot.evolve import read_lineage
from gaitbot.evolve.ga import genomes_from_strs
from gaitbot.evolve.twin_backend import TwinEvaluator, evolve, resume
from gaitbot.gait import Gait
from gaitbot.twin import evaluate

DURATION_S = 1.0  # short simulated time keeps the suite fast; the machinery is the same


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("twin") / "run"
    result = evolve("thesis-2", out=d, seed=3, generations=4, duration_s=DURATION_S, nthread=1, plot_every=2)
    return d, result


def test_short_real_run_writes_a_trustworthy_folder(short_run):
    d, result = short_run
    assert result.complete and result.generations_done == 4
    for name in ("config.json", "history.csv", "lineage.jsonl", "checkpoint.json", "best.json", "fitness.png"):
        assert (d / name).is_file(), name
    cfg = json.loads((d / "config.json").read_text())
    ev = cfg["evaluation"]
    assert ev["kind"] == "twin" and ev["model"] == "thesis-2" and ev["duration_s"] == DURATION_S
    assert ev["fitness"] == "distance" and ev["fitness_version"] and ev["morphology"]["legs"]
    lin = read_lineage(d)
    agent = lin[0]["agents"][0]
    assert {"distance_m", "forward_m", "upright", "min_height_m"} <= set(agent["extras"])
    assert agent["fitness"] == agent["extras"]["distance_m"]


def test_best_json_replays_to_its_fitness_in_the_twin(short_run):
    d, result = short_run
    gait = Gait.load(d / "best.json")
    prov = gait.provenance
    assert (prov["run"], prov["seed"], prov["model"]) == ("run", 3, "thesis-2")
    assert prov["fitness"] == "distance" and prov["duration_s"] == DURATION_S
    assert prov["pose_s"] == gait.pose_s
    lin = read_lineage(d)
    best_logged = max(a["fitness"] for g in lin for a in g["agents"])
    assert gait.fitness == best_logged == result.best_fitness
    assert lin[prov["generation"]]["agents"][0]["genome"] == gait.genome
    replay = evaluate(prov["model"], gait.angles_deg[None], duration_s=prov["duration_s"],
                      pose_s=prov["pose_s"], fitness=prov["fitness"])
    assert float(replay.fitness[0]) == gait.fitness   # exactly, not approximately


def test_elites_score_the_same_when_evaluated_again(short_run):
    d, _ = short_run
    lin = read_lineage(d)
    for prev, gen in zip(lin, lin[1:]):
        for a in gen["agents"]:
            if a["origin"] == "elite":
                assert a["fitness"] == prev["agents"][a["previous_rank"] - 1]["fitness"]


def test_evaluator_rebuilt_from_config_scores_identically(short_run):
    d, _ = short_run
    cfg = json.loads((d / "config.json").read_text())
    rebuilt = TwinEvaluator.from_description(cfg["evaluation"])
    fresh = TwinEvaluator("thesis-2", duration_s=DURATION_S)
    genomes = genomes_from_strs([a["genome"] for a in read_lineage(d)[-1]["agents"][:3]])
    assert (rebuilt(genomes).fitness == fresh(genomes).fitness).all()
    assert rebuilt.description() == fresh.description()


def test_resume_of_a_finished_run_extends_it(tmp_path):
    d = tmp_path / "run"
    evolve("thesis-3", out=d, seed=1, generations=2, duration_s=0.5, nthread=1, plot_every=0)
    r = resume(d, generations=3, plot_every=0)
    assert r.generations_done == 3
    ref = tmp_path / "ref"
    evolve("thesis-3", out=ref, seed=1, generations=3, duration_s=0.5, nthread=1, plot_every=0)
    assert snapshot(d) == snapshot(ref)
    assert (d / "best.json").read_bytes().replace(b'"run": "run"', b'"run": "ref"') == (ref / "best.json").read_bytes()


# --- the command line --------------------------------------------------------------------

def gaitbot(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "gaitbot", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def rows(d):
    try:
        return max(0, (d / "history.csv").read_text().count("\n") - 1)
    except FileNotFoundError:
        return 0


CLI_ARGS = ("--model", "thesis-1", "--generations", "8", "--duration", "0.5", "--seed", "4", "--threads", "1")


@pytest.fixture(scope="module")
def cli_reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli") / "run"
    p = gaitbot("evolve", *CLI_ARGS, "--out", d)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    assert "best fitness" in out and "best.json" in out
    assert re.search(r"gen 8/8 .*evals/s.*ETA", err)     # the progress line
    return d


def _interrupt_then_resume(d, sig):
    p = gaitbot("evolve", *CLI_ARGS, "--out", d)
    while p.poll() is None and rows(d) < 3:
        time.sleep(0.01)
    p.send_signal(sig)
    out, err = p.communicate(timeout=300)
    return p.returncode, err


def test_cli_kill_9_then_resume_equals_uninterrupted(tmp_path, cli_reference):
    d = tmp_path / "run"
    rc, _ = _interrupt_then_resume(d, signal.SIGKILL)
    assert rc == -signal.SIGKILL
    assert 3 <= rows(d) < 8
    p = gaitbot("evolve", "--resume", d)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    assert snapshot(d) == snapshot(cli_reference)
    assert (d / "best.json").read_bytes() == (cli_reference / "best.json").read_bytes()


def test_cli_ctrl_c_checkpoints_says_how_to_resume_and_exits_130(tmp_path, cli_reference):
    d = tmp_path / "run"
    rc, err = _interrupt_then_resume(d, signal.SIGINT)
    assert rc == 130, err
    assert f"gaitbot evolve --resume {d}" in err
    assert "Traceback" not in err
    done = json.loads((d / "checkpoint.json").read_text())["generation"]
    assert done == rows(d) >= 3                      # the stop came after a whole checkpoint
    p = gaitbot("evolve", "--resume", d)
    p.communicate(timeout=300)
    assert p.returncode == 0
    assert snapshot(d) == snapshot(cli_reference)


def test_cli_reevaluate_simulates_everyone_and_gives_the_same_run(tmp_path, cli_reference):
    d = tmp_path / "run"
    p = gaitbot("evolve", *CLI_ARGS, "--reevaluate", "--out", d)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    assert json.loads((d / "config.json").read_text())["reevaluate"] is True
    assert json.loads((cli_reference / "config.json").read_text())["reevaluate"] is False
    assert same_results(d, cli_reference)
    assert (d / "best.json").read_bytes() == (cli_reference / "best.json").read_bytes()


def test_cli_refuses_out_onto_an_existing_run(cli_reference):
    before = (cli_reference / "lineage.jsonl").read_bytes()
    p = gaitbot("evolve", *CLI_ARGS, "--out", cli_reference)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 2
    assert err.strip().count("\n") == 0 and "--resume" in err
    assert (cli_reference / "lineage.jsonl").read_bytes() == before


def test_cli_rejects_bad_input_in_one_line(tmp_path):
    for args, words in ((("--model", "thesis-9", "--out", tmp_path / "a"), "thesis-1"),
                        (("--generations", "0", "--out", tmp_path / "b"), "--generations"),
                        (("--resume", tmp_path / "nothing"), "not a gaitbot run folder")):
        p = gaitbot("evolve", *args)
        out, err = p.communicate(timeout=120)
        assert p.returncode == 2, err
        assert words in err and "Traceback" not in err


def _simulated_fitness(*args) -> float:
    p = gaitbot("simulate", *args)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    m = re.search(r"^fitness: (\S+)", out, re.M)
    assert m, out
    return float(m.group(1))


def test_gaitbot_simulate_prints_exactly_best_json_fitness(tmp_path, cli_reference):
    # a run with the thesis's settings (20 s, distance): simulate's defaults replay it as is
    d = tmp_path / "thesis-settings"
    evolve("thesis-1", out=d, seed=2, generations=1, nthread=1, plot_every=0)
    best = json.loads((d / "best.json").read_text())
    assert best["provenance"]["duration_s"] == 20.0
    assert _simulated_fitness(d / "best.json") == best["fitness"]
    # a short run: the settings recorded in provenance replay it
    best = json.loads((cli_reference / "best.json").read_text())
    prov = best["provenance"]
    assert _simulated_fitness(cli_reference / "best.json", "--duration", repr(prov["duration_s"]),
                              "--fitness", prov["fitness"]) == best["fitness"]


def test_resume_refuses_a_twin_that_changed(tmp_path):
    d = tmp_path / "run"
    evolve("thesis-3", out=d, seed=1, generations=1, duration_s=0.3, nthread=1, plot_every=0)
    cfg = json.loads((d / "config.json").read_text())
    assert set(cfg["evaluation"]["twin_fingerprint"]) == {"mjcf_sha256", "probe_sha256"}
    cfg["evaluation"]["twin_fingerprint"]["probe_sha256"] = "0" * 64   # as if the physics had changed
    (d / "config.json").write_text(json.dumps(cfg))
    from gaitbot.evolve import RunFolderError
    with pytest.raises(RunFolderError, match="twin changed.*probe_sha256"):
        resume(d, generations=2)
    assert json.loads((d / "checkpoint.json").read_text())["generation"] == 1


def test_thesis_experiment_runs_resumes_and_summarizes(tmp_path):
    from gaitbot.evolve import experiment

    out = tmp_path / "exp"
    experiment.plan(out, models=("thesis-1", "thesis-3"), seeds=(0, 1), generations=2, duration_s=0.3)
    with pytest.raises(Exception, match="not empty"):
        experiment.plan(out, models=("thesis-1",), seeds=(0,), generations=2)
    seen = []
    assert experiment.run_experiment(out, nthread=1, on_generation=lambda m, s, st: seen.append((m, s)))
    # seed-major order: every model's seed 0 before any seed 1
    order = list(dict.fromkeys(seen))
    assert order == [("thesis-1", 0), ("thesis-3", 0), ("thesis-1", 1), ("thesis-3", 1)]
    summary = json.loads((out / "summary.json").read_text())
    for model in ("thesis-1", "thesis-3"):
        m = summary["models"][model]
        finals = [read_history_last(out / model / f"seed{s}") for s in (0, 1)]
        assert m["best_at_compared"] == finals and m["median"] == float(np.median(finals))
    assert summary["generations_compared"] == 2
    assert summary["ranking_by_median"] == sorted(summary["models"], key=lambda k: -summary["models"][k]["median"])
    (pair,) = summary["pairwise"]
    ahead, behind = summary["ranking_by_median"]
    assert (pair["ahead"], pair["behind"]) == (ahead, behind)
    assert pair["share_of_seed_pairs_won"] == experiment.compare_seeds(
        summary["models"][ahead]["best_at_compared"], summary["models"][behind]["best_at_compared"])[0]
    assert (out / "experiment.png").read_bytes()[:4] == b"\x89PNG"
    # a longer target resumes every run exactly where it stopped
    assert experiment.run_experiment(out, generations=3, nthread=1)
    assert all(len(read_lineage(out / m / f"seed{s}")) == 3 for m in ("thesis-1", "thesis-3") for s in (0, 1))
    assert json.loads((out / "summary.json").read_text())["generations_compared"] == 3
    # compared earlier on request: the best so far after 1 generation
    s1 = experiment.summarize(out, at=1)
    assert s1["models"]["thesis-3"]["best_at_compared"] == [
        read_lineage(out / "thesis-3" / f"seed{s}")[0]["agents"][0]["fitness"] for s in (0, 1)]
    # more seeds later: the new seed's runs are made, the old ones untouched; never fewer seeds
    before = (out / "thesis-1" / "seed0" / "lineage.jsonl").read_bytes()
    with pytest.raises(GaitbotError, match="seeds: 1; this experiment already has 2"):
        experiment.update_design(out, seeds=1)
    assert experiment.run_experiment(out, seeds=3, nthread=1)
    assert json.loads((out / "experiment.json").read_text())["seeds"] == [0, 1, 2]
    assert (out / "thesis-1" / "seed0" / "lineage.jsonl").read_bytes() == before
    assert all(len(read_lineage(out / m / "seed2")) == 3 for m in ("thesis-1", "thesis-3"))
    assert json.loads((out / "summary.json").read_text())["models"]["thesis-1"]["seeds"] == [0, 1, 2]


def read_history_last(run_dir):
    from gaitbot.evolve import read_history
    return read_history(run_dir)[-1]["best_so_far"]


def test_a_model_file_is_recorded_whole_and_replays(tmp_path):
    from importlib import resources
    text = (resources.files("gaitbot.twin") / "models" / "thesis-3.toml").read_text()
    toml = tmp_path / "mybot.toml"
    toml.write_text(text.replace('name = "thesis-3"', 'name = "mybot"'))
    d = tmp_path / "run"
    evolve(toml, out=d, seed=0, generations=1, duration_s=0.3, nthread=1, plot_every=0)
    cfg = json.loads((d / "config.json").read_text())
    assert cfg["evaluation"]["model"] == "mybot" and cfg["evaluation"]["model_file"] == str(toml.resolve())
    gait = Gait.load(d / "best.json")
    assert gait.model == "mybot" and gait.provenance["model_file"] == str(toml.resolve())
    toml.unlink()   # the run carries the whole morphology: it still resumes
    r = resume(d, generations=2, plot_every=0)
    assert r.generations_done == 2


def test_experiment_command_grows_seeds_on_resume(tmp_path, capsys):
    from gaitbot.cli import main

    out = tmp_path / "exp"
    common = ["experiment", "thesis", "--threads", "1"]
    assert main(common + ["--out", str(out), "--models", "thesis-3", "--generations", "1", "--seeds", "1",
                          "--duration", "0.3"]) == 0
    assert "thesis-3: best distance after 1 generations over 1 seed(s)" in capsys.readouterr().out
    assert main(common + ["--resume", str(out), "--seeds", "2", "--generations", "2"]) == 0
    assert "over 2 seed(s)" in capsys.readouterr().out
    assert json.loads((out / "experiment.json").read_text())["seeds"] == [0, 1]
    assert [len(read_lineage(out / "thesis-3" / f"seed{s}")) for s in (0, 1)] == [2, 2]
    assert main(common + ["--resume", str(out), "--seeds", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "seeds are only added, never dropped" in err


def test_the_plot_title_says_how_trials_combine():
    from gaitbot.evolve.twin_backend import plot_measure
    from gaitbot.twin.spec import EvaluationSpec

    robot = EvaluationSpec(trials=6, randomize="transfer", rank="min", duration_s=20.0)
    assert plot_measure(robot) == "fitness distance, min over 6 worlds of 20 s each"
    assert plot_measure(EvaluationSpec(duration_s=20.0)) == "fitness distance over 20 s"
