"""Benchmark of known fitness: simulations and wall time per generation, default vs ``--reevaluate``.

For each case (thesis-1, thesis-2, thesis-3 with the thesis's evaluation, and a robust run of
thesis-2: ``--trials 4 --randomize default --rank q25``) two runs of the same seed, one that
reuses known scores (the default) and one that simulates every agent every generation
(``reevaluate=True``), side by side: interleaved, the order swapped every repeat, so both see
the same load. Each pair is checked to give the same run (lineage.jsonl byte for byte,
history.csv but its wall times). Per generation: agents simulated, and wall time (the whole
generation: evaluation, GA, logs, checkpoint; from ``GenerationStats.generation_s``, so the
one-off start of a run, model compile and fingerprint, is left out). Medians over repeats.

Then (``--trajectory N``) one default thesis-2 run of N generations: its simulations per
generation over the run (the share of known agents grows as the population converges), what
an unbounded store of every genome ever scored would have saved beyond the previous
generation's (what the run keeps), and the 500-generation projection from its time per
generation.

The machine's 2 cores are shared: run it niced and quote medians.

    nice -n 10 .venv/bin/python benchmarks/bench_cache.py [--generations 15] [--repeats 3]
        [--robust-generations 8] [--trajectory 100] [--duration 20] [--models thesis-1,thesis-2,thesis-3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

ROBUST = {"trials": 4, "randomize": "default", "rank": "q25"}


def timed_run(out: Path, model: str, generations: int, duration_s: float, threads: int | None,
              reevaluate: bool, kw: dict) -> tuple[list[float], list[int]]:
    """(wall seconds per generation, agents simulated per generation) of one run in ``out``."""
    from gaitbot.evolve.twin_backend import evolve

    secs: list[float] = []
    sims: list[int] = []

    def on_generation(s):
        secs.append(s.generation_s)
        sims.append(s.simulated)

    evolve(model, out=out, seed=0, generations=generations, duration_s=duration_s, nthread=threads,
           plot_every=0, reevaluate=reevaluate, on_generation=on_generation, **kw)
    return secs, sims


def same_run(a: Path, b: Path) -> bool:
    from gaitbot.evolve import deterministic_history

    return ((a / "lineage.jsonl").read_bytes() == (b / "lineage.jsonl").read_bytes()
            and deterministic_history(a) == deterministic_history(b))


def lineage_study(run_dir: Path) -> tuple[list[int], list[int]]:
    """Per generation: distinct genomes not in the previous generation (what the run simulates),
    and distinct genomes never scored before (what an unbounded store would simulate)."""
    from gaitbot.evolve import read_lineage

    last: list[int] = []
    ever: list[int] = []
    prev: set[str] = set()
    seen: set[str] = set()
    for gen in read_lineage(run_dir):
        genomes = {a["genome"] for a in gen["agents"]}
        last.append(len(genomes - prev))
        ever.append(len(genomes - seen))
        prev, seen = genomes, seen | genomes
    return last, ever


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", default="thesis-1,thesis-2,thesis-3")
    ap.add_argument("--generations", type=int, default=15, help="generations per timed thesis run")
    ap.add_argument("--robust-generations", type=int, default=8, help="generations per timed robust run (0: none)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--trajectory", type=int, default=100, help="generations of the default thesis-2 run (0: none)")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--threads", type=int, default=None)
    args = ap.parse_args()

    from gaitbot.evolve.twin_backend import TwinEvaluator

    cases = [(m, m, args.generations, {}) for m in args.models.split(",")]
    if args.robust_generations:
        cases.append(("thesis-2 robust", "thesis-2", args.robust_generations, ROBUST))
    for _, model, _, kw in cases:  # compile every model once, outside the timings
        ev = TwinEvaluator(model, duration_s=0.1, **kw)
        ev(np.zeros((1, ev.genome_bits), dtype=np.uint8))
    results: dict[str, dict[bool, list[tuple[float, float]]]] = {c[0]: {False: [], True: []} for c in cases}
    print(f"{time.strftime('%H:%M:%S')} UTC start, load {open('/proc/loadavg').read().split()[0]}", flush=True)
    for rep in range(args.repeats):
        for name, model, gens, kw in cases:
            order = (False, True) if rep % 2 == 0 else (True, False)
            with tempfile.TemporaryDirectory() as tmp:
                for reevaluate in order:
                    secs, sims = timed_run(Path(tmp) / str(reevaluate), model, gens, args.duration, args.threads,
                                           reevaluate, kw)
                    results[name][reevaluate].append((sum(secs) / gens, sum(sims) / gens))
                if not same_run(Path(tmp) / "False", Path(tmp) / "True"):
                    raise SystemExit(f"{name}: the default run differs from --reevaluate: a bug")
            d, r = results[name][False][-1], results[name][True][-1]
            print(f"repeat {rep + 1} {name:16s} default {d[0]:.3f} s/gen ({d[1]:.2f} sims/gen)  "
                  f"reevaluate {r[0]:.3f} s/gen ({r[1]:.2f})  ratio {d[0] / r[0]:.3f}  "
                  f"[{time.strftime('%H:%M:%S')}, load {open('/proc/loadavg').read().split()[0]}]", flush=True)

    med = statistics.median
    print()
    print(f"{args.duration:g} s evaluations, same seed both ways, medians of {args.repeats} interleaved repeats; "
          f"wall time per generation")
    print("| case | generations | sims/gen default | sims/gen --reevaluate | s/gen default | s/gen --reevaluate "
          "| ratio (median of pairs) |")
    print("|---|---|---|---|---|---|---|")
    for name, _model, gens, _kw in cases:
        d, r = results[name][False], results[name][True]
        ratios = [a[0] / b[0] for a, b in zip(d, r)]
        print(f"| {name} | {gens} | {med(x[1] for x in d):.2f} | {med(x[1] for x in r):.2f} | "
              f"{med(x[0] for x in d):.3f} | {med(x[0] for x in r):.3f} | **{med(ratios):.3f}** |")

    if args.trajectory:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "t2"
            secs, sims = timed_run(out, "thesis-2", args.trajectory, args.duration, args.threads, False, {})
            last, ever = lineage_study(out)
        assert last == sims
        n = args.trajectory
        print()
        print(f"default thesis-2 run, {n} generations of {args.duration:g} s, seed 0:")
        for a in range(0, n, max(1, n // 5)):
            b = min(n, a + max(1, n // 5))
            print(f"  generations {a}-{b - 1}: {sum(sims[a:b]) / (b - a):.2f} sims/gen, "
                  f"{sum(secs[a:b]) / (b - a):.3f} s/gen")
        print(f"  all: {sum(sims) / n:.2f} sims/gen (an unbounded store of every genome ever scored: "
              f"{sum(ever) / n:.2f}, {100 * (1 - sum(ever) / sum(last)):.2f} % fewer), {sum(secs) / n:.3f} s/gen "
              f"-> {500 * sum(secs) / n / 60:.1f} min for 500 generations at this load")
    print(f"{time.strftime('%H:%M:%S')} UTC end, load {open('/proc/loadavg').read().split()[0]}")


if __name__ == "__main__":
    main()
