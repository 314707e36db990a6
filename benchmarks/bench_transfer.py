"""The transfer figure of the committed thesis gaits, and how long ``gaitbot transfer`` takes.

For every committed best.json under docs/results/thesis (15 gaits: 3 models × 5 seeds),
``evolve.transfer_record.measure_transfer`` with ``--samples`` joint samples (default 64): prints per gait the
nominal distance, median / 10th percentile kept and the share of samples keeping ≥ 80 %, the
wall time of each (the "under 30 s on 2 cores" goal of issue 14), and the medians over gaits.
``--json FILE`` writes every figure. ``--suite`` picks the suite (default transfer-v2).

``--gait PATH [PATH …]`` measures those gait files instead, and also prints the distance
they keep under the seven one-factor perturbations of issue 14 (``twin.transfer.PROBE``:
timestep halved, friction ×0.7 and ×0.9, every mass +10 %, servo torque −15 %, servo damping
+20 %, 20 ms command latency):

    nice -n 10 .venv/bin/python benchmarks/bench_transfer.py [--samples 64] [--suite S] [--json FILE]
    nice -n 10 .venv/bin/python benchmarks/bench_transfer.py --gait runs/r/best.json
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from gaitbot.evolve.replay import gait_body
from gaitbot.evolve.transfer_record import measure_transfer
from gaitbot.gait import Gait
from gaitbot.twin.transfer import PROBE, SUITE_VERSION, probe

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results" / "thesis"
def seven_kept(path: Path) -> dict[str, float]:
    """Distance kept (÷ nominal) by the gait file under issue 14's seven (``twin.transfer.probe``)."""
    gait = Gait.load(path)
    morph, servo_params = gait_body(gait, path=path)
    _, kept = probe(morph, [gait], servo_params=servo_params, duration_s=float(gait.provenance.get("duration_s", 20.0)))
    return {label: float(k) for (label, _, _), k in zip(PROBE, kept[0])}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=64)
    ap.add_argument("--limit", type=int, default=None, help="only the first N gaits")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--suite", default=SUITE_VERSION)
    ap.add_argument("--gait", type=Path, nargs="+", default=None, help="these gait files (and the seven)")
    args = ap.parse_args()
    rows = []
    paths = args.gait or sorted(RESULTS.glob("thesis-*/seed*/best.json"))[: args.limit]
    for path in paths:
        if args.gait:
            kept = seven_kept(path)
            print(f"{path}: the seven one-factor perturbations: median kept {np.median(list(kept.values())):.2f}, "
                  f"p10 {np.percentile(list(kept.values()), 10):.2f}; "
                  + ", ".join(f"{k} {v:.2f}" for k, v in kept.items()), flush=True)
        t0 = time.perf_counter()
        r = measure_transfer(path, samples=args.samples, suite=args.suite)
        wall = time.perf_counter() - t0
        s = r.summary()
        name = str(path.relative_to(RESULTS)) if path.is_relative_to(RESULTS) else str(path)
        rows.append({"gait": name, "suite": r.suite, "nominal_m": r.nominal_m, "wall_s": wall, **s,
                     "factors": {f["name"]: [f["kept_low"], f["kept_high"]] for f in r.factors}})
        print(f"{rows[-1]['gait']:<24} nominal {r.nominal_m:5.2f} m  median kept {s['median_kept']:.2f}  "
              f"p10 {s['p10_kept']:.2f}  keep≥80% {s['share_keeping_80']:4.0%}  {wall:5.1f} s", flush=True)
    med = {k: statistics.median(r[k] for r in rows) for k in ("median_kept", "p10_kept", "share_keeping_80", "wall_s")}
    print(f"median over {len(rows)} gaits: median kept {med['median_kept']:.2f}, p10 kept {med['p10_kept']:.2f}, "
          f"samples keeping ≥ 80 % {med['share_keeping_80']:.0%}, {med['wall_s']:.1f} s per gait")
    if args.json:
        args.json.write_text(json.dumps({"samples": args.samples, "suite": args.suite, "gaits": rows,
                                         "medians": med}, indent=1))


if __name__ == "__main__":
    main()
