"""Benchmark of the randomized-trials path: one batch of n agents × K trials vs K batches of n.

``gaitbot.twin.trials.evaluate_trials`` builds one model per condition set (K with common
random numbers, shared by the n agents that meet it: ``condition_model`` is called K times,
not n·K) and steps all n·K simulations as one ``mujoco.batch.Batch`` on every core. The
alternative it replaces: one batch of the n agents per trial, K batches one after another.
Both score the same conditions (drawn once with ``draw_conditions``; each of the K batches
gets its trial's row and the whole call's latencies as sampling instants), so the per-trial
scores must agree bit for bit (checked), and only the time differs: one batch has one Python
step loop (a block every 3 steps for the walk terms) instead of K, and n·K simulations to
spread over the threads instead of n.

Interleaved, the order swapped every repeat; medians. The machine's 2 cores are shared:
run it niced.

    nice -n 10 .venv/bin/python benchmarks/bench_trials.py [--model thesis-2] [--trials 4]
        [--duration 20] [--repeats 3] [--threads N]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", default="thesis-2")
    ap.add_argument("--trials", type=int, default=4)
    ap.add_argument("--agents", type=int, default=15)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=None)
    args = ap.parse_args()

    from gaitbot.evolve.twin_backend import TwinEvaluator
    from gaitbot.twin.trials import Randomize, chunk_conditions, draw_conditions, evaluate_trials

    ev = TwinEvaluator(args.model)
    angles = ev.angles_deg(np.random.default_rng(0).integers(0, 2, (args.agents, ev.genome_bits), dtype=np.uint8))
    randomize = Randomize.default()
    k = args.trials
    ship = draw_conditions(ev.morphology, angles, trials=k, randomize=randomize, seed=0)
    given = chunk_conditions(ship, 0, args.agents)
    kw = dict(duration_s=args.duration, fitness="distance", randomize=randomize, nthread=args.threads,
              sample_latency_s=given["sample_latency_s"])

    def one_batch() -> np.ndarray:
        return evaluate_trials(ev.morphology, angles, trials=k, conditions=given["conditions"], **kw).per_trial

    def k_batches() -> np.ndarray:
        cols = [evaluate_trials(ev.morphology, angles, trials=1,
                                conditions={name: v[j:j + 1] for name, v in given["conditions"].items()},
                                **kw).per_trial for j in range(k)]
        return np.concatenate(cols, axis=1)

    evaluate_trials(ev.morphology, angles[:1], trials=1, duration_s=0.1, randomize=randomize)  # compile
    times: dict[str, list[float]] = {"one batch": [], "K batches": []}
    runs = {"one batch": one_batch, "K batches": k_batches}
    for rep in range(args.repeats):
        order = ["one batch", "K batches"] if rep % 2 == 0 else ["K batches", "one batch"]
        out = {}
        for name in order:
            t = time.perf_counter()
            out[name] = runs[name]()
            times[name].append(time.perf_counter() - t)
        if not np.array_equal(out["one batch"], out["K batches"]):
            raise SystemExit("one batch and K batches scored differently: a bug")
        print(f"repeat {rep + 1}: one batch {times['one batch'][-1]:.2f} s, K batches {times['K batches'][-1]:.2f} s "
              f"[load {open('/proc/loadavg').read().split()[0]}]", flush=True)
    med = statistics.median
    a, b = med(times["one batch"]), med(times["K batches"])
    ratios = [x / y for x, y in zip(times["one batch"], times["K batches"])]
    print(f"{args.model}, {args.agents} agents × {k} randomized trials × {args.duration:g} s, medians of {args.repeats}: "
          f"one batch of {args.agents * k} {a:.2f} s, {k} batches of {args.agents} {b:.2f} s, "
          f"ratio {med(ratios):.3f} (same scores bit for bit)")


if __name__ == "__main__":
    main()
