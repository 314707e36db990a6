"""Regenerate tests/slow_tests.txt from a timed run of the whole suite.

    .venv/bin/python -m pytest -q --durations=0 -p no:cacheprovider > durations.log
    .venv/bin/python scripts/slow_tests.py durations.log      # [--threshold-s 0.75]

A test whose setup + call + teardown took at least the threshold is listed; tests/conftest.py
marks every listed test ``slow``, so ``pytest -m "not slow"`` is the fast tier (docs/DEVELOPING.md).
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
    ap.add_argument("--threshold-s", type=float, default=0.75)
    args = ap.parse_args()
    seconds: dict[str, float] = collections.defaultdict(float)
    for line in args.log.read_text(encoding="utf-8").splitlines():
        m = ROW.match(line)
        if m:
            seconds[m.group(2)] += float(m.group(1))
    slow = sorted(n for n, s in seconds.items() if s >= args.threshold_s)
    out = Path(__file__).resolve().parents[1] / "tests" / "slow_tests.txt"
    out.write_text(f"# made by scripts/slow_tests.py (threshold {args.threshold_s:g} s); one test id a line\n"
                   + "".join(f"{n}\n" for n in slow), encoding="utf-8")
    fast = sum(s for s in seconds.values() if s < args.threshold_s)
    print(f"{len(slow)} of {len(seconds)} tests slow; the fast tier's tests take {fast:.0f} s -> {out}")


if __name__ == "__main__":
    main()
