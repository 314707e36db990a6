"""CMA-ES (``--algorithm cmaes``): the grid mapping, the replayed state, the run folder, exact resume."""

import json
import signal
import time

import numpy as np
import pytest
from evolve_synthetic import GENOME_BITS, snapshot, weighted_bits, with_extras
from test_evolve_twin import gaitbot, rows

from gaitbot.errors import GaitbotError
from gaitbot.evolve import create_run, run_generations
from gaitbot.evolve.cmaes import CMAESConfig, CMAESConfigError, CMASearch
from gaitbot.gait import genome_to_levels

CFG = CMAESConfig(generations=12)


def _run_search(seed, generations, *, disturb=False):
    s = CMASearch(CFG, seed, GENOME_BITS)
    for _ in range(generations):
        genomes = s.ask()
        if disturb:  # other users of numpy's global RNG must not move cma's stream
            np.random.seed(123)
            np.random.rand(7)
        s.tell(weighted_bits(genomes))
    return s


def test_genomes_are_the_rounded_clipped_levels_of_the_samples():
    s = CMASearch(CFG, 0, GENOME_BITS)
    genomes = s.ask()
    xs = np.array(s._xs)
    for g, x in zip(genomes, xs):
        want = np.clip(np.rint(x), 0, 7).reshape(8, 8)
        assert (genome_to_levels(g, 8) == want).all()
    assert xs.min() >= 0 and xs.max() <= 7                 # cma's bounds hold the samples in the grid


def test_replay_rebuilds_the_uninterrupted_state_bit_for_bit():
    a = _run_search(5, 9)
    b = CMASearch.replay(CFG, 5, GENOME_BITS, a.told)
    assert b.state_digest() == a.state_digest()
    assert np.array_equal(b.ask(), a.ask())
    assert np.array_equal(b.es.sm.C, a.es.sm.C) and np.array_equal(b.es.mean, a.es.mean)
    told = [list(r) for r in a.told]
    told[4].reverse()                                        # another ranking: another state
    assert CMASearch.replay(CFG, 5, GENOME_BITS, told).state_digest() != a.state_digest()


def test_the_es_keeps_its_random_stream_to_itself():
    assert _run_search(2, 6, disturb=True).state_digest() == _run_search(2, 6).state_digest()
    assert _run_search(3, 6).state_digest() != _run_search(2, 6).state_digest()


def test_a_nan_fitness_is_told_as_worst_and_recorded_as_null():
    s = CMASearch(CFG, 1, GENOME_BITS)
    f = weighted_bits(s.ask())
    f[3] = np.nan
    s.tell(f)
    assert s.told[0][3] is None
    assert CMASearch.replay(CFG, 1, GENOME_BITS, s.told).state_digest() == s.state_digest()


def test_settings_that_do_not_add_up_are_refused():
    with pytest.raises(CMAESConfigError, match="sigma0"):
        CMAESConfig(sigma0=0)
    with pytest.raises(CMAESConfigError, match="unknown"):
        CMAESConfig.from_dict({"popsize": 4})
    with pytest.raises(CMAESConfigError, match="whole number of 3-bit"):
        CMASearch(CFG, 0, 191)


def _new(path, generations=12):
    return create_run(path, genome_bits=GENOME_BITS, seed=7, config=CMAESConfig(generations=generations),
                      evaluation={"kind": "synthetic-weighted-bits"})


def test_run_folder_records_the_algorithm_and_improves(tmp_path):
    d = _new(tmp_path / "run")
    cfg = json.loads((d / "config.json").read_text())
    assert cfg["algorithm"] == "cmaes" and cfg["cmaes"]["population"] == 15 and "ga" not in cfg
    assert cfg["cma_version"]
    r = run_generations(d, with_extras, plot_every=0)
    assert r.complete
    lines = [json.loads(x) for x in (d / "lineage.jsonl").read_text().splitlines()]
    assert {a["origin"] for gen in lines for a in gen["agents"]} == {"sample"}
    assert lines[-1]["agents"][0]["fitness"] > lines[0]["agents"][0]["fitness"]


def test_stop_and_resume_equals_an_uninterrupted_run(tmp_path):
    ref = _new(tmp_path / "ref")
    run_generations(ref, with_extras, plot_every=0)
    d = _new(tmp_path / "run")
    calls = {"n": 0}

    def stop():
        calls["n"] += 1
        return calls["n"] == 5
    assert run_generations(d, with_extras, plot_every=0, should_stop=stop).interrupted
    run_generations(d, with_extras, plot_every=0)
    assert snapshot(d) == snapshot(ref)
    ck = json.loads((d / "checkpoint.json").read_text())
    assert ck["rng"] is None and len(ck["cmaes_told"]) == 12


def test_extending_a_finished_run_equals_running_longer(tmp_path):
    ref = _new(tmp_path / "ref", 12)
    run_generations(ref, with_extras, plot_every=0)
    d = _new(tmp_path / "run", 7)
    run_generations(d, with_extras, plot_every=0)
    run_generations(d, with_extras, plot_every=0, generations=12)
    assert snapshot(d) == snapshot(ref)


def test_a_checkpoint_whose_replay_disagrees_is_refused(tmp_path):
    d = _new(tmp_path / "run")
    run_generations(d, with_extras, plot_every=0, generations=3)
    ck = json.loads((d / "checkpoint.json").read_text())
    ck["cmaes_told"][1].reverse()                            # cma ranks: another order, another ES
    (d / "checkpoint.json").write_text(json.dumps(ck))
    with pytest.raises(GaitbotError, match="replaying cma"):
        run_generations(d, with_extras, plot_every=0)


# --- the command line, in the twin --------------------------------------------------------

CLI = ("evolve", "--algorithm", "cmaes", "--model", "thesis-1", "--generations", "8", "--duration", "0.5",
       "--seed", "4", "--threads", "1", "--no-render")


@pytest.fixture(scope="module")
def cli_reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("cma") / "run"
    p = gaitbot(*CLI, "--out", d)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    assert "gen 8/8" in err and "best fitness" in out
    return d


def test_cli_kill_9_then_resume_equals_uninterrupted(tmp_path, cli_reference):
    d = tmp_path / "run"
    p = gaitbot(*CLI, "--out", d)
    while p.poll() is None and rows(d) < 3:
        time.sleep(0.01)
    p.send_signal(signal.SIGKILL)
    p.communicate(timeout=300)
    assert p.returncode == -signal.SIGKILL
    assert 3 <= rows(d) < 8
    p = gaitbot("evolve", "--resume", d, "--no-render")
    _, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    assert snapshot(d) == snapshot(cli_reference)
    assert ((d / "best.json").read_bytes().replace(b'"run": "run"', b'"run": "ref"')
            == (cli_reference / "best.json").read_bytes().replace(b'"run": "run"', b'"run": "ref"'))


def test_cli_resume_refuses_another_algorithm_in_one_line(cli_reference):
    p = gaitbot("evolve", "--resume", cli_reference, "--algorithm", "thesis", "--generations", "9")
    _, err = p.communicate(timeout=120)
    assert p.returncode == 2
    assert "--algorithm: the run was started with --algorithm cmaes" in err and len(err.strip().splitlines()) == 1


def test_cli_report_names_cma_es_and_its_settings(cli_reference):
    p = gaitbot("report", cli_reference, "--no-video")
    p.communicate(timeout=300)
    assert p.returncode == 0
    html = (cli_reference / "report.html").read_text()
    assert "CMA-ES (cma " in html and "8 of 8" in html and "Genetic algorithm" not in html
