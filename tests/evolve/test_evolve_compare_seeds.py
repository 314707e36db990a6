"""compare_seeds: the share of seed pairs won and its exact permutation p, checked by brute force."""

import itertools

import numpy as np
import pytest

from gaitbot.errors import GaitbotError
from gaitbot.evolve.experiment import compare_seeds


def brute_force(a, b):
    """U by direct pair counting for every split of the pooled runs (no ranks)."""
    def u_of(x, y):
        return sum(1.0 if p > q else 0.5 if p == q else 0.0 for p in x for q in y)
    pooled, n, m = [*a, *b], len(a), len(b)
    u = u_of(a, b)
    us = []
    for idx in itertools.combinations(range(n + m), n):
        x = [pooled[i] for i in idx]
        y = [pooled[i] for i in range(n + m) if i not in idx]
        us.append(u_of(x, y))
    far = abs(u - n * m / 2)
    return u / (n * m), sum(abs(v - n * m / 2) >= far - 1e-9 for v in us) / len(us)


def test_hand_checked_values():
    assert compare_seeds([3, 4, 5], [0, 1, 2]) == (1.0, pytest.approx(2 / 20))   # 2 of C(6,3) splits
    assert compare_seeds([0, 1, 2], [3, 4, 5]) == (0.0, pytest.approx(2 / 20))
    assert compare_seeds([5, 4, 3, 2, 1], [0.5, 0.4, 0.3, 0.2, 0.1])[1] == pytest.approx(2 / 252)
    assert compare_seeds([1, 2], [1, 2]) == (0.5, 1.0)


@pytest.mark.parametrize("seed", range(20))
def test_matches_brute_force_with_ties(seed):
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(1, 6)), int(rng.integers(1, 6))
    values = rng.integers(0, 4, size=n + m).astype(float)      # few levels: many ties
    a, b = list(values[:n]), list(values[n:])
    share, p = compare_seeds(a, b)
    want_share, want_p = brute_force(a, b)
    assert share == pytest.approx(want_share) and p == pytest.approx(want_p)


def test_too_many_splits_gives_no_p_and_empty_is_refused():
    share, p = compare_seeds(list(range(20)), list(range(20, 40)))
    assert share == 0.0 and p is None
    with pytest.raises(GaitbotError):
        compare_seeds([], [1.0])
