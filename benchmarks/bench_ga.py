"""Benchmark of a GA run: wall time per generation, and the share of it that is not physics.

In one process, for one model (default thesis-1, the thesis's 15 agents × 20 s):

1. physics alone: ``gaitbot.twin.evaluate`` of 15 random gaits, the baseline;
2. a real run: ``gaitbot.evolve.twin_backend.evolve`` for G generations in a temp folder
   (evaluation + GA + lineage/history appends with fsync + atomic checkpoint + best.json +
   fitness.png every 10 generations); its wall time per generation and the time spent
   inside the evaluator;
3. the GA machinery alone: the same run loop with a free evaluator (fitness from the bits),
   so its cost per generation is measured without physics noise.

Prints medians over ``--repeats`` and the ratios: the run's non-physics share
(1 - evaluate time / run wall time; target < 5 %) and the machinery's cost as a share of
one generation of physics. The machine's 2 cores are shared: numbers are noisy, run it
niced and quote medians.

    .venv/bin/python benchmarks/bench_ga.py [--model thesis-1] [--generations 10] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", default="thesis-1")
    ap.add_argument("--generations", type=int, default=10, help="generations per timed real run")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--threads", type=int, default=None)
    args = ap.parse_args()

    from gaitbot.evolve import GAConfig, create_run, run_generations
    from gaitbot.evolve.twin_backend import TwinEvaluator, evolve

    ev = TwinEvaluator(args.model, duration_s=args.duration, nthread=args.threads)
    rng = np.random.default_rng(0)
    genomes = rng.integers(0, 2, size=(15, ev.genome_bits), dtype=np.uint8)
    ev(genomes[:1])  # compile and warm the model cache

    physics, run_gen, run_eval, share, machinery = [], [], [], [], []
    for rep in range(args.repeats):
        t = time.perf_counter()
        ev(genomes)
        physics.append(time.perf_counter() - t)

        with tempfile.TemporaryDirectory() as tmp:
            # reevaluate: all 15 agents simulated every generation, like the baseline (known
            # scores would skip most of them: benchmarks/bench_cache.py measures that)
            r = evolve(args.model, out=Path(tmp) / "run", seed=rep, generations=args.generations,
                       duration_s=args.duration, nthread=args.threads, plot_every=10, reevaluate=True)
            run_gen.append(r.wall_s / args.generations)
            run_eval.append(r.evaluate_s / args.generations)
            share.append(1.0 - r.evaluate_s / r.wall_s)

        with tempfile.TemporaryDirectory() as tmp:
            n = 200
            create_run(Path(tmp) / "free", genome_bits=ev.genome_bits, seed=rep, config=GAConfig(generations=n))
            w = rng.integers(-9, 10, size=ev.genome_bits)
            r = run_generations(Path(tmp) / "free", lambda g, w=w: (g.astype(np.int64) @ w).astype(float),
                                plot_every=10)
            machinery.append(r.wall_s / n)
        print(f"repeat {rep + 1}: physics {physics[-1]:.3f} s/gen, run {run_gen[-1]:.3f} s/gen "
              f"(evaluate {run_eval[-1]:.3f}), non-physics {100 * share[-1]:.2f} %, "
              f"GA machinery {1000 * machinery[-1]:.2f} ms/gen", flush=True)

    med = statistics.median
    p, g, m = med(physics), med(run_gen), med(machinery)
    print()
    print(f"model {args.model}, 15 agents x {args.duration:g} s, {args.generations}-generation runs, "
          f"median of {args.repeats}")
    print(f"physics alone (evaluate, baseline): {p:.3f} s per generation")
    print(f"real run:                           {g:.3f} s per generation "
          f"-> {500 * g / 60:.1f} min for 500 generations")
    print(f"  ratio run / physics:              {g / p:.3f}")
    print(f"  non-physics share of this short run: {100 * med(share):.2f} %  "
          f"(includes one-off start costs: matplotlib import, the final plot)")
    print(f"GA + logs + checkpoint + plot alone: {1000 * m:.2f} ms per generation "
          f"= {100 * m / p:.2f} % of one generation's physics")
    print(f"projected non-physics share of a 500-generation run: {100 * m / (m + p):.2f} %  (target < 5 %)")


if __name__ == "__main__":
    main()
