"""The transfer figure of the committed thesis gaits, and how long ``gaitbot transfer`` takes.

For every committed best.json under docs/results/thesis (15 gaits: 3 models × 5 seeds),
``evolve.transfer_record.measure_transfer`` with ``--samples`` joint samples (default 64): prints per gait the
nominal distance, median / 10th percentile kept and the share of samples keeping ≥ 80 %, the
wall time of each (the "under 30 s on 2 cores" goal of issue 14), and the medians over gaits.
``--json FILE`` writes every figure.

    nice -n 10 .venv/bin/python benchmarks/bench_transfer.py [--samples 64] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from gaitbot.evolve.transfer_record import measure_transfer

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results" / "thesis"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=64)
    ap.add_argument("--limit", type=int, default=None, help="only the first N gaits")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    rows = []
    for path in sorted(RESULTS.glob("thesis-*/seed*/best.json"))[: args.limit]:
        t0 = time.perf_counter()
        r = measure_transfer(path, samples=args.samples)
        wall = time.perf_counter() - t0
        s = r.summary()
        rows.append({"gait": str(path.relative_to(RESULTS)), "nominal_m": r.nominal_m, "wall_s": wall, **s,
                     "factors": {f["name"]: [f["kept_low"], f["kept_high"]] for f in r.factors}})
        print(f"{rows[-1]['gait']:<24} nominal {r.nominal_m:5.2f} m  median kept {s['median_kept']:.2f}  "
              f"p10 {s['p10_kept']:.2f}  keep≥80% {s['share_keeping_80']:4.0%}  {wall:5.1f} s", flush=True)
    med = {k: statistics.median(r[k] for r in rows) for k in ("median_kept", "p10_kept", "share_keeping_80", "wall_s")}
    print(f"median over {len(rows)} gaits: median kept {med['median_kept']:.2f}, p10 kept {med['p10_kept']:.2f}, "
          f"samples keeping ≥ 80 % {med['share_keeping_80']:.0%}, {med['wall_s']:.1f} s per gait")
    if args.json:
        args.json.write_text(json.dumps({"samples": args.samples, "gaits": rows, "medians": med}, indent=1))


if __name__ == "__main__":
    main()
