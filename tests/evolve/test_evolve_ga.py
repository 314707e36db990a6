"""The GA's settings and operators against THESIS.md §5, exactly and statistically."""

import math

import numpy as np
import pytest
from evolve_synthetic import weighted_bits
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitbot.errors import GaitbotError
from gaitbot.evolve.ga import (
    THESIS_PARENT_ODDS_PCT,
    GAConfig,
    GAConfigError,
    Origin,
    breed,
    crossover,
    draw_parents,
    genome_to_str,
    genomes_from_strs,
    mutate,
    random_population,
    rank_order,
    rebuild_child,
)

L = 192


def chi2_critical(df: int, z: float = 3.0902) -> float:
    """Upper critical value of chi-square at p = 0.001 (Wilson–Hilferty; z is the normal 0.999 point)."""
    a = 2.0 / (9.0 * df)
    return df * (1.0 - a + z * math.sqrt(a)) ** 3


def chi2(observed: np.ndarray, expected: np.ndarray) -> float:
    return float(((observed - expected) ** 2 / expected).sum())


def test_chi2_critical_matches_tables():
    # Tabulated p = 0.001 values: df 7 → 24.32, df 28 → 56.89.
    assert chi2_critical(7) == pytest.approx(24.32, abs=0.25)
    assert chi2_critical(28) == pytest.approx(56.89, abs=0.15)


# --- the settings ------------------------------------------------------------------------

def test_defaults_are_the_thesis():
    c = GAConfig()
    assert (c.population, c.elites, c.n_children, c.n_pairs, c.n_candidates) == (15, 7, 8, 4, 8)
    assert c.parent_odds_pct == (30, 20, 20, 10, 10, 5, 3, 2)
    assert (c.mutation_prob, c.mutation_min_bits, c.mutation_max_bits) == (0.5, 2, 30)
    assert c.generations == 500
    assert GAConfig.from_dict(c.to_dict()) == c


@pytest.mark.parametrize("kw, words", [
    ({"parent_odds_pct": (30, 20, 20, 10, 10, 5, 3, 3)}, "sums to 101"),
    ({"elites": 15}, "elites"),
    ({"elites": 0}, "elites"),
    ({"elites": 6}, "odd"),
    ({"population": 6, "elites": 2}, "longer than the population"),
    ({"parent_odds_pct": (50, 60, -10)}, "negative"),
    ({"parent_odds_pct": ()}, "empty"),
    ({"mutation_prob": 1.5}, "probability"),
    ({"mutation_min_bits": 5, "mutation_max_bits": 4}, "1 ≤ min ≤ max"),
    ({"generations": 0}, "generations"),
    ({"population": 15.0}, "whole number"),
])
def test_a_config_that_does_not_add_up_is_refused(kw, words):
    with pytest.raises(GAConfigError, match=words):
        GAConfig(**kw)


def test_config_errors_are_user_errors_and_name_unknown_keys():
    with pytest.raises(GaitbotError, match="unknown setting.*elitez.*valid"):
        GAConfig.from_dict({"elitez": 3})
    with pytest.raises(GAConfigError, match="mutation_max_bits: 30 flips asked of a 16-bit genome"):
        GAConfig().check_genome(16)


# --- ranking -----------------------------------------------------------------------------

def test_rank_best_first_ties_by_index_nan_last():
    f = np.array([1.0, 3.0, np.nan, 3.0, -2.0, 1.0])
    assert rank_order(f).tolist() == [1, 3, 0, 5, 4, 2]


@given(st.lists(st.sampled_from([0.0, 1.0, 2.5, -1.0, float("nan"), 7.0]), min_size=1, max_size=20))
def test_rank_order_is_the_stable_sort(values):
    f = np.array(values)
    want = sorted(range(len(values)), key=lambda i: (math.isnan(values[i]),
                                                    -values[i] if not math.isnan(values[i]) else 0, i))
    assert rank_order(f).tolist() == want


# --- operators, exactly ------------------------------------------------------------------

def test_crossover_swaps_everything_past_the_cut():
    rng = np.random.default_rng(1)
    a = np.zeros(L, np.uint8)
    b = np.ones(L, np.uint8)
    for _ in range(50):
        ca, cb, cut = crossover(rng, a, b)
        assert 1 <= cut <= L - 1
        assert ca.tolist() == [0] * cut + [1] * (L - cut)
        assert cb.tolist() == [1] * cut + [0] * (L - cut)


def test_mutation_flips_exactly_the_recorded_distinct_bits():
    rng = np.random.default_rng(2)
    c = GAConfig()
    child = random_population(rng, 1, L)[0]
    for _ in range(200):
        out, flipped = mutate(rng, child, c)
        assert flipped == sorted(set(flipped))
        assert np.flatnonzero(out != child).tolist() == flipped
        assert len(flipped) == 0 or 2 <= len(flipped) <= 30


def _ranked_population(rng, c):
    pop = random_population(rng, c.population, L)
    return pop[rank_order(weighted_bits(pop))]


def test_breed_keeps_elites_and_children_replace_ranks_8_to_15():
    rng = np.random.default_rng(3)
    c = GAConfig()
    for _ in range(100):
        ranked = _ranked_population(rng, c)
        new, origins = breed(rng, ranked, c)
        assert new.shape == ranked.shape and new.dtype == np.uint8
        assert (new[:7] == ranked[:7]).all()
        assert [o.kind for o in origins] == ["elite"] * 7 + ["child"] * 8
        assert [o.previous_rank for o in origins[:7]] == list(range(1, 8))
        for i, o in enumerate(origins[7:], start=7):
            pa, pb = o.parents
            assert 1 <= pa <= 8 and 1 <= pb <= 8
            assert (rebuild_child(ranked[pa - 1], ranked[pb - 1], o) == new[i]).all()
        # the two children of a pair share parents and cut, one of each side
        for k in range(4):
            a, b = origins[7 + 2 * k], origins[8 + 2 * k]
            assert (a.parents, a.crossover, a.side, b.side) == (b.parents, b.crossover, 0, 1)


def test_breed_is_a_pure_function_of_the_rng_state():
    c = GAConfig()
    ranked = _ranked_population(np.random.default_rng(4), c)
    r1, r2 = np.random.default_rng(9), np.random.default_rng(9)
    n1, o1 = breed(r1, ranked, c)
    n2, o2 = breed(r2, ranked, c)
    assert (n1 == n2).all() and o1 == o2
    assert r1.bit_generator.state == r2.bit_generator.state


def test_origin_round_trips_as_json_data():
    for o in (Origin("random"), Origin("elite", previous_rank=3),
              Origin("child", parents=(1, 1), crossover=17, side=1, flipped=(2, 40))):
        assert Origin.from_dict(o.to_dict()) == o


def test_genome_strings_round_trip_and_refuse_garbage():
    pop = random_population(np.random.default_rng(5), 4, 24)
    assert (genomes_from_strs([genome_to_str(g) for g in pop]) == pop).all()
    with pytest.raises(GaitbotError, match="lengths"):
        genomes_from_strs(["0101", "01"])
    with pytest.raises(GaitbotError, match="other than 0 and 1"):
        genomes_from_strs(["0121"])


# --- operators, statistically over many generations --------------------------------------

@pytest.fixture(scope="module")
def many_generations():
    """3000 generations of breeding on the synthetic fitness: every origin recorded."""
    rng = np.random.default_rng(11)
    c = GAConfig()
    pop = random_population(rng, c.population, L)
    origins_all = []
    for _ in range(3000):
        ranked = pop[rank_order(weighted_bits(pop))]
        pop, origins = breed(rng, ranked, c)
        origins_all.append(origins)
    return origins_all


def test_parent_ranks_follow_the_thesis_odds(many_generations):
    ranks = np.array([p for gen in many_generations for o in gen[7::2] for p in o.parents])
    assert ranks.size == 3000 * 8
    observed = np.bincount(ranks - 1, minlength=8)
    expected = np.array(THESIS_PARENT_ODDS_PCT) / 100 * ranks.size
    assert chi2(observed, expected) < chi2_critical(7)
    # the same test rejects a uniform draw from ranks 1-8, and nothing is drawn from 9-15
    assert chi2(observed, np.full(8, ranks.size / 8)) > 10 * chi2_critical(7)
    assert ranks.max() <= 8


def test_mutation_is_zero_half_the_time_else_uniform_2_to_30(many_generations):
    k = np.array([len(o.flipped) for gen in many_generations for o in gen[7:]])
    n = k.size
    zeros = int((k == 0).sum())
    assert abs(zeros - n / 2) < 4.5 * math.sqrt(n / 4)
    nz = k[k > 0]
    assert nz.min() >= 2 and nz.max() <= 30
    observed = np.bincount(nz - 2, minlength=29)
    assert observed.size == 29
    assert chi2(observed, np.full(29, nz.size / 29)) < chi2_critical(28)
    # a draw of k uniform in 1..30 (an off-by-one) would show up: no k == 1 ever
    assert not (k == 1).any()


def test_crossover_cut_is_uniform_over_1_to_L_minus_1(many_generations):
    cuts = np.array([o.crossover for gen in many_generations for o in gen[7::2]])
    assert cuts.min() >= 1 and cuts.max() <= L - 1
    observed = np.bincount(cuts - 1, minlength=L - 1)
    assert chi2(observed, np.full(L - 1, cuts.size / (L - 1))) < chi2_critical(L - 2)


def test_mutated_bit_positions_cover_the_genome_evenly(many_generations):
    pos = np.array([p for gen in many_generations for o in gen[7:] for p in o.flipped])
    observed = np.bincount(pos, minlength=L)
    assert chi2(observed, np.full(L, pos.size / L)) < chi2_critical(L - 1)


@settings(max_examples=30, deadline=None)
@given(st.integers(2, 12).flatmap(lambda e: st.tuples(st.just(e), st.integers(e + 2, 30).filter(
    lambda p: (p - e) % 2 == 0))), st.integers(0, 2**32 - 1))
def test_breed_works_for_other_valid_settings(ep, seed):
    elites, population = ep
    odds = tuple([100.0 / min(population, 5)] * min(population, 5))
    c = GAConfig(population=population, elites=elites, parent_odds_pct=odds)
    rng = np.random.default_rng(seed)
    ranked = random_population(rng, population, 40)
    new, origins = breed(rng, ranked, c)
    assert (new[:elites] == ranked[:elites]).all()
    assert sum(o.kind == "child" for o in origins) == population - elites
    assert all(max(o.parents) <= len(odds) for o in origins if o.kind == "child")


def test_draw_parents_shape():
    p = draw_parents(np.random.default_rng(0), GAConfig())
    assert p.shape == (4, 2) and p.min() >= 0 and p.max() <= 7
