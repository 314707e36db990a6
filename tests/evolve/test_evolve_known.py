"""Known fitness reused (gaitbot.evolve.known): the same run as simulating everyone, fewer simulations.

Every comparison is against a run of the same seed with ``reevaluate=True`` (the thesis's
literal loop: every agent simulated every generation): lineage.jsonl byte for byte, history.csv
but its wall times, best.json, and checkpoint.json but its known scores (and the byte length of
history.csv, which holds wall times).
"""

import json
import math

import numpy as np
import pytest
from evolve_synthetic import GENOME_BITS, same_results, snapshot, weighted_bits, with_extras

from gaitbot.cli import main
from gaitbot.evolve import Evaluation, GAConfig, create_run, read_lineage, run_generations
from gaitbot.evolve.known import Deterministic
from gaitbot.evolve.twin_backend import evolve, resume

GENERATIONS = 40


def synthetic_run(path, evaluator, *, reevaluate=False, generations=GENERATIONS, **kw):
    """A synthetic run; returns the agents simulated per generation."""
    create_run(path, genome_bits=GENOME_BITS, seed=7, config=GAConfig(generations=generations),
               evaluation={"kind": "synthetic"}, reevaluate=reevaluate)
    sims = []
    run_generations(path, evaluator, plot_every=0, on_generation=lambda s: sims.append(s.simulated), **kw)
    return sims


def genome_sets(run_dir):
    return [[a["genome"] for a in g["agents"]] for g in read_lineage(run_dir)]


def test_known_scores_give_the_reevaluating_run_and_simulate_only_the_unknown(tmp_path):
    calls = []

    def recording(genomes):
        calls.append(["".join(map(str, g)) for g in genomes])
        return with_extras(genomes)

    sims = synthetic_run(tmp_path / "known", Deterministic(recording))
    ref_sims = synthetic_run(tmp_path / "all", Deterministic(with_extras), reevaluate=True)
    assert same_results(tmp_path / "known", tmp_path / "all")
    assert ref_sims == [15] * GENERATIONS
    assert sims[0] == 15 and sum(sims) < 0.6 * 15 * GENERATIONS   # the elites alone are 7 of 15
    gens = genome_sets(tmp_path / "known")
    assert len(calls) == GENERATIONS and [len(c) for c in calls] == sims
    for prev, gen, called in zip(gens, gens[1:], calls[1:]):
        assert len(set(called)) == len(called)                  # duplicates simulated once
        assert not set(called) & set(prev)                      # nothing known simulated again
        assert set(gen) == set(called) | (set(gen) & set(prev))  # everything unknown simulated
    ck = json.loads((tmp_path / "known" / "checkpoint.json").read_text())["known"]
    assert {e["genome"] for e in ck["entries"]} == set(gens[-1])  # the generation just scored


def test_an_evaluator_not_declared_deterministic_simulates_everyone(tmp_path):
    assert synthetic_run(tmp_path / "plain", with_extras, generations=6) == [15] * 6


def odd_extras(genomes):
    """Extras of every kind a checkpoint must carry exactly: NaN, ±inf, bools, ints, floats off the
    binary grid (f / 7)."""
    f = weighted_bits(genomes)
    return Evaluation(f, {"seventh": f / 7.0, "nan_or": np.where(f % 3 == 0, math.nan, f),
                          "inf": np.where(f > 0, math.inf, -math.inf), "even": f % 2 == 0,
                          "ones": np.asarray(genomes, dtype=np.int64).sum(axis=1)})


def test_stop_and_resume_with_known_scores_equals_reevaluating_uninterrupted(tmp_path):
    calls = {"n": 0}

    def stop_every_7():
        calls["n"] += 1
        return calls["n"] % 7 == 0

    d = tmp_path / "stopped"
    create_run(d, genome_bits=GENOME_BITS, seed=7, config=GAConfig(generations=GENERATIONS),
               evaluation={"kind": "synthetic"})
    stops = 0
    while not run_generations(d, Deterministic(odd_extras), plot_every=0, should_stop=stop_every_7).complete:
        stops += 1
    assert stops >= 4
    synthetic_run(tmp_path / "straight", Deterministic(odd_extras))
    synthetic_run(tmp_path / "all", Deterministic(odd_extras), reevaluate=True)
    assert snapshot(d) == snapshot(tmp_path / "straight")   # known scores in the checkpoint too
    assert same_results(d, tmp_path / "all")
    assert b"NaN" not in (d / "lineage.jsonl").read_bytes()  # NaN is null in the lineage, as before


def test_a_checkpoint_without_known_scores_resumes_to_the_same_run(tmp_path):
    d = tmp_path / "old"
    synthetic_run(d, Deterministic(with_extras), generations=15)
    ck = json.loads((d / "checkpoint.json").read_text())
    del ck["known"]                                  # as a checkpoint written before known scores
    (d / "checkpoint.json").write_text(json.dumps(ck))
    sims = []
    run_generations(d, Deterministic(with_extras), generations=GENERATIONS, plot_every=0,
                    on_generation=lambda s: sims.append(s.simulated))
    assert sims[0] == len(set(genome_sets(d)[15])) > sims[1]  # nothing known: every distinct genome
    synthetic_run(tmp_path / "all", Deterministic(with_extras), reevaluate=True)
    assert same_results(d, tmp_path / "all")


def test_reevaluate_is_recorded_and_can_be_switched_on_resume(tmp_path):
    d = tmp_path / "run"
    sims = synthetic_run(d, Deterministic(with_extras), generations=10)
    assert json.loads((d / "config.json").read_text())["reevaluate"] is False and min(sims) < 15
    more = []
    run_generations(d, Deterministic(with_extras), generations=15, plot_every=0, reevaluate=True,
                    on_generation=lambda s: more.append(s.simulated))
    assert more == [15] * 5 and json.loads((d / "config.json").read_text())["reevaluate"] is True
    assert json.loads((d / "checkpoint.json").read_text())["known"]["entries"] == []
    synthetic_run(tmp_path / "all", Deterministic(with_extras), generations=15, reevaluate=True)
    assert same_results(d, tmp_path / "all")


# --- the twin --------------------------------------------------------------------------

TWIN = {"plain": {},
        "walk-damaged": {"fitness": "walk", "trials": 2, "damage": {"disabled": ["fl_knee"]}},
        "randomized": {"trials": 2, "randomize": "default", "rank": "q25"},
        "noise": {"noise": True}}


@pytest.mark.parametrize("name", list(TWIN))
def test_twin_runs_equal_their_reevaluating_twins(tmp_path, name):
    kw = dict(seed=1, generations=6, duration_s=0.5, nthread=2, plot_every=0, **TWIN[name])
    sims = {}
    for reevaluate in (False, True):
        s = sims[reevaluate] = []
        evolve("thesis-2", out=tmp_path / str(reevaluate), reevaluate=reevaluate,
               on_generation=lambda st, s=s: s.append(st.simulated), **kw)
    assert same_results(tmp_path / "False", tmp_path / "True")
    best = [json.loads((tmp_path / r / "best.json").read_text()) for r in ("False", "True")]
    for b in best:
        b["provenance"].pop("run")  # the folder's name
    assert best[0] == best[1]
    assert sims[True] == [15] * 6
    distinct = [len(set(g)) for g in genome_sets(tmp_path / "False")]
    if name in ("plain", "walk-damaged"):  # a function of the genome: elites, children equal to a parent known
        assert sims[False][0] == 15 and max(sims[False][1:]) <= 15 - 7
    elif name == "randomized":   # new conditions each generation: every distinct genome, once
        assert sims[False] == distinct and min(distinct) < 15
    else:                        # noise: each agent its own conditions, duplicates simulated too
        assert sims[False] == [15] * 6 and min(distinct) < 15


def test_a_twin_run_stopped_and_resumed_equals_its_reevaluating_twin(tmp_path):
    kw = dict(seed=2, duration_s=0.5, nthread=2, plot_every=0)
    evolve("thesis-3", out=tmp_path / "a", generations=3, **kw)
    resume(tmp_path / "a", generations=6, nthread=2, plot_every=0)
    evolve("thesis-3", out=tmp_path / "b", generations=6, reevaluate=True, **kw)
    assert same_results(tmp_path / "a", tmp_path / "b")


def test_experiment_records_reevaluate_and_refuses_it_on_resume(tmp_path, capsys):
    from gaitbot.evolve import experiment

    experiment.plan(tmp_path / "e", reevaluate=True)
    assert json.loads((tmp_path / "e" / "experiment.json").read_text())["reevaluate"] is True
    assert main(["experiment", "thesis", "--resume", str(tmp_path / "e"), "--reevaluate"]) == 2
    err = capsys.readouterr().err
    assert "--reevaluate" in err and "--out" in err and err.strip().count("\n") == 0
