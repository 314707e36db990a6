"""Regenerate tests/slow_tests.txt from a timed run of the whole suite.

    .venv/bin/python -m pytest -q --durations=0 -p no:cacheprovider > durations.log
    .venv/bin/python scripts/slow_tests.py durations.log      # [--budget-s 25]
    .venv/bin/python -m pytest -q -m "not slow" --durations=0 -p no:cacheprovider > fast.log
    .venv/bin/python scripts/slow_tests.py durations.log fast.log   # again, until the tier holds

The fast tier keeps, first, the quickest test of every test file (so every file — and the
module it tests — still runs in the fast tier) unless even that one takes over
``--max-representative-s`` with its file's shared fixtures (6 s: a file whose every test needs a Ray cluster started, its
module covered by tests/ray/test_backends_no_cluster.py; the physics stability sweep), then the quickest of the rest while their
setup + call + teardown times add up to at most ``--budget-s`` seconds; every other test is
listed, and tests/conftest.py marks every listed test ``slow``, so ``pytest -m "not slow"`` is
the fast tier (docs/DEVELOPING.md). A test the log does not time (under 5 ms) is fast.
"""

from __future__ import annotations

import argparse
import collections
import re
from pathlib import Path

ROW = re.compile(r"^(\d+\.\d+)s (call|setup|teardown)\s+(.+?)\s*$")  # test ids may hold spaces


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log", type=Path, nargs="+",
                    help="timed runs: the whole suite, then (to charge shared fixtures to the tests that "
                         "pay for them in the fast tier) timed runs of the fast tier; a test's time is its "
                         "longest in any of them")
    ap.add_argument("--budget-s", type=float, default=25.0)
    ap.add_argument("--max-representative-s", type=float, default=6.0)
    args = ap.parse_args()
    seconds: dict[str, float] = collections.defaultdict(float)
    shared: dict[str, float] = collections.defaultdict(float)  # a file's longest setup or teardown
    for log in args.log:
        these: dict[str, float] = collections.defaultdict(float)
        for line in log.read_text(encoding="utf-8").splitlines():
            m = ROW.match(line)
            if m:
                these[m.group(3)] += float(m.group(1))
                if m.group(2) != "call":
                    f = m.group(3).split("::", 1)[0]
                    shared[f] = max(shared[f], float(m.group(1)))
        for n, t in these.items():
            seconds[n] = max(seconds[n], t)
    slow = fast_tier_split(seconds, args.budget_s, args.max_representative_s, shared)
    out = Path(__file__).resolve().parents[1] / "tests" / "slow_tests.txt"
    out.write_text(f"# made by scripts/slow_tests.py (budget {args.budget_s:g} s); one test id a line\n"
                   + "".join(f"{n}\n" for n in sorted(slow)), encoding="utf-8")
    fast = sum(s for n, s in seconds.items() if n not in slow)
    print(f"{len(slow)} of {len(seconds)} timed tests slow; the fast tier's timed tests take {fast:.0f} s -> {out}")


def fast_tier_split(seconds: dict[str, float], budget_s: float, max_representative_s: float,
                    shared: dict[str, float] | None = None) -> set[str]:
    """The slow test ids: all but each file's quickest (if it and the file's shared fixtures,
    ``shared``: its longest setup or teardown seen, take ≤ ``max_representative_s``) and the
    quickest others within ``budget_s``."""
    shared = shared or {}
    by_time = sorted(seconds, key=lambda n: (seconds[n], n))
    keep: set[str] = set()
    files: set[str] = set()
    for n in by_time:  # the quickest of every file
        f = n.split("::", 1)[0]
        if f not in files:
            files.add(f)
            cost = max(seconds[n], shared.get(f, 0.0))
            if cost <= max_representative_s:
                keep.add(n)
            else:
                print(f"no fast test in {f}: its quickest takes {cost:.1f} s with its fixtures")
    used = sum(seconds[n] for n in keep)
    for n in by_time:
        if n not in keep and used + seconds[n] <= budget_s:
            keep.add(n)
            used += seconds[n]
    return set(seconds) - keep


if __name__ == "__main__":
    main()
