"""Trials ``gaitbot adapt`` needs after each single-joint failure (limp) of a repertoire's body.

    .venv/bin/python benchmarks/bench_adapt.py REPERTOIRE_DIR [--share 0.5] [--out FILE.json]

For every joint: disable it, run adapt (defaults: alpha 0.9, at most 20 trials), and count the
trials until a gait went ≥ ``share`` of the undamaged best (the repertoire's best, played as
long as the repertoire's gaits). Prints one line per joint and the median over the joints.
"""

from __future__ import annotations

import argparse
import json
import statistics

from gaitbot.evolve import adapt as ad
from gaitbot.evolve.repertoire import load_meta
from gaitbot.twin.morphology import Morphology


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("repertoire")
    p.add_argument("--share", type=float, default=0.5)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--alpha", type=float, default=0.9, help="adapt's stop share (1: go on to --max-trials)")
    p.add_argument("--max-trials", type=int, default=20)
    p.add_argument("--length-scale", type=float, default=ad.AdaptConfig.length_scale)
    p.add_argument("--out", default=None)
    a = p.parse_args()
    joints = Morphology.from_dict(load_meta(a.repertoire)["evaluation"]["morphology"]).joint_names
    rows_out, needed = [], []
    for joint in joints:
        rows, hmax, play, best = ad.damaged_player(a.repertoire, disable=[joint], nthread=a.threads)
        res = ad.adapt(rows, hmax, play, config=ad.AdaptConfig(alpha=a.alpha, max_trials=a.max_trials,
                                                                length_scale=a.length_scale))
        n = res.trials_to_reach(a.share)
        first = res.trials[0].fitness_m
        needed.append(n if n is not None else float("inf"))
        rows_out.append({"joint": joint, "trials_to_share": n, "trials": len(res.trials),
                         "first_m": first, "best_m": res.best.fitness_m, "undamaged_best_m": best,
                         "stopped": res.stopped})
        print(f"{joint:>12}: {n if n is not None else '>'+str(len(res.trials))} trial(s) to ≥{a.share:.0%} of "
              f"{best:.3f} m; first trial {first:.3f} m, best {res.best.fitness_m:.3f} m "
              f"({res.best.fitness_m / best:.0%}) in {len(res.trials)} trials", flush=True)
    med = statistics.median(needed)
    print(f"median trials to ≥{a.share:.0%} of the undamaged best over {len(joints)} joints: {med}")
    if a.out:
        with open(a.out, "w", encoding="utf-8") as fh:
            json.dump({"repertoire": a.repertoire, "share": a.share, "median": med, "joints": rows_out}, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
