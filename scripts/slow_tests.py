"""Regenerate tests/slow_tests.txt from a timed run of the whole suite.

    .venv/bin/python -m pytest -q --durations=0 -p no:cacheprovider > durations.log
    .venv/bin/python scripts/slow_tests.py durations.log      # [--budget-s 25]

The fast tier keeps, first, the quickest test of every test file (so every file — and the
module it tests — still runs in the fast tier), then the quickest of the rest while their
setup + call + teardown times add up to at most ``--budget-s`` seconds; every other test is
listed, and tests/conftest.py marks every listed test ``slow``, so ``pytest -m "not slow"`` is
the fast tier (docs/DEVELOPING.md). A test the log does not time (under 5 ms) is fast.
"""

from __future__ import annotations

import argparse
import collections
import re
from pathlib import Path

ROW = re.compile(r"^(\d+\.\d+)s (?:call|setup|teardown)\s+(\S+)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log", type=Path)
    ap.add_argument("--budget-s", type=float, default=25.0)
    args = ap.parse_args()
    seconds: dict[str, float] = collections.defaultdict(float)
    for line in args.log.read_text(encoding="utf-8").splitlines():
        m = ROW.match(line)
        if m:
            seconds[m.group(2)] += float(m.group(1))
    slow = fast_tier_split(seconds, args.budget_s)
    out = Path(__file__).resolve().parents[1] / "tests" / "slow_tests.txt"
    out.write_text(f"# made by scripts/slow_tests.py (budget {args.budget_s:g} s); one test id a line\n"
                   + "".join(f"{n}\n" for n in sorted(slow)), encoding="utf-8")
    fast = sum(s for n, s in seconds.items() if n not in slow)
    print(f"{len(slow)} of {len(seconds)} timed tests slow; the fast tier's timed tests take {fast:.0f} s -> {out}")


def fast_tier_split(seconds: dict[str, float], budget_s: float) -> set[str]:
    """The slow test ids: all but each file's quickest and the quickest others within ``budget_s``."""
    by_time = sorted(seconds, key=lambda n: (seconds[n], n))
    keep: set[str] = set()
    files: set[str] = set()
    for n in by_time:  # the quickest of every file
        f = n.split("::", 1)[0]
        if f not in files:
            files.add(f)
            keep.add(n)
    used = sum(seconds[n] for n in keep)
    for n in by_time:
        if n not in keep and used + seconds[n] <= budget_s:
            keep.add(n)
            used += seconds[n]
    return set(seconds) - keep


if __name__ == "__main__":
    main()
