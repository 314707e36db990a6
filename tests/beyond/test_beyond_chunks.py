"""Randomized trials scored in chunks (the Ray backend) equal the whole call, bit for bit.

The conditions of a call are drawn from all its genomes (``twin.trials.conditions_seed``);
the driver draws them once (``TwinEvaluator.population_conditions``) and ships each chunk
its share (``chunk_conditions``), so any chunking gives the local numbers.
"""

import numpy as np
import pytest

from gaitbot.evolve.twin_backend import TwinEvaluator

SETTINGS = {
    "common-q25-walk": dict(fitness="walk", trials=3, randomize="default", rank="q25"),
    "noise-walk": dict(fitness="walk", trials=2, noise=True),
    "damaged-latency": dict(trials=2, randomize="latency=0:0.05,jitter=3", damage={"disabled": ["fl_knee"]}),
}


def _chunked(ev, genomes, spans):
    ship = ev.population_conditions(genomes)
    parts = [ev(genomes[a:b], conditions=ev.chunk_conditions(ship, a, b)) for a, b in spans]
    fit = np.concatenate([p.fitness for p in parts])
    extras = {k: np.concatenate([p.extras[k] for p in parts]) for k in parts[0].extras}
    return fit, extras


@pytest.mark.parametrize("name", sorted(SETTINGS))
def test_any_chunking_gives_the_whole_call(name):
    ev = TwinEvaluator("thesis-2", duration_s=0.6, nthread=1, seed=3, **SETTINGS[name])
    genomes = np.random.default_rng(1).integers(0, 2, size=(7, ev.genome_bits), dtype=np.uint8)
    whole = ev(genomes)
    for spans in ([(0, 7)], [(0, 3), (3, 7)], [(i, i + 1) for i in range(7)]):
        fit, extras = _chunked(ev, genomes, spans)
        assert fit.tobytes() == whole.fitness.tobytes(), spans
        assert set(extras) == set(whole.extras)
        for k, v in whole.extras.items():
            assert np.asarray(extras[k]).tobytes() == np.asarray(v).tobytes(), (spans, k)
    # the test can fail: a chunk that draws its own conditions scores differently
    alone = ev(genomes[0:3])
    assert alone.fitness.tobytes() != whole.fitness[0:3].tobytes()


def test_nothing_is_shipped_without_randomization():
    ev = TwinEvaluator("thesis-2", duration_s=0.5, nthread=1, fitness="walk", trials=2)
    genomes = np.zeros((3, ev.genome_bits), dtype=np.uint8)
    assert ev.population_conditions(genomes) is None and ev.chunk_conditions(None, 0, 3) is None
    plain = TwinEvaluator("thesis-2", duration_s=0.5, nthread=1)
    assert plain.population_conditions(genomes) is None
