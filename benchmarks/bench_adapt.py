"""Trials ``gaitbot adapt`` needs after each single-joint failure (limp) of a repertoire's body.

    .venv/bin/python benchmarks/bench_adapt.py REPERTOIRE_DIR [--share 0.5] [--out FILE.json]
    .venv/bin/python benchmarks/bench_adapt.py --plot docs/figures/adapt-thesis-2-2000.json \
        docs/figures/adapt-thesis-2-10k.json --png docs/figures/adapt-thesis-2.png

For every joint: disable it, run adapt (defaults: alpha 0.9, at most 20 trials), and count the
trials until a gait went ≥ ``share`` of the undamaged best (the repertoire's best, played as
long as the repertoire's gaits). Prints one line per joint and the median over the joints.
``--plot`` draws such ``--out`` files side by side (trials per joint, best share reached), no
simulation.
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
    p.add_argument("repertoire", nargs="?")
    p.add_argument("--share", type=float, default=0.5)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--alpha", type=float, default=0.9, help="adapt's stop share (1: go on to --max-trials)")
    p.add_argument("--max-trials", type=int, default=20)
    p.add_argument("--length-scale", type=float, default=ad.AdaptConfig.length_scale)
    p.add_argument("--out", default=None)
    p.add_argument("--plot", nargs="+", metavar="JSON", help="draw these --out files (no simulation)")
    p.add_argument("--png", default="adapt.png", help="--plot's figure")
    a = p.parse_args()
    if a.plot:
        _plot(a.plot, a.png)
        return 0
    if not a.repertoire:
        p.error("REPERTOIRE_DIR is needed unless --plot")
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


def _plot(files: list[str], png: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    data = [json.load(open(f, encoding="utf-8")) for f in files]
    joints = [r["joint"] for r in data[0]["joints"]]
    max_trials = max(r["trials"] for d in data for r in d["joints"])
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), dpi=110)
    width = 0.8 / len(data)
    for i, (f, d) in enumerate(zip(files, data)):
        x = np.arange(len(joints)) + (i - (len(data) - 1) / 2) * width
        rows = {r["joint"]: r for r in d["joints"]}
        label = f"{f.rsplit('/', 1)[-1].removesuffix('.json')} (median {d['median']:g})"
        n = [rows[j]["trials_to_share"] for j in joints]
        bars = axes[0].bar(x, [v if v is not None else max_trials for v in n], width, label=label,
                           color=f"C{i}", alpha=0.85)
        for b, v in zip(bars, n):
            if v is None:
                b.set_hatch("//")
                b.set_alpha(0.35)
        axes[1].bar(x, [rows[j]["best_m"] / rows[j]["undamaged_best_m"] for j in joints], width, color=f"C{i}",
                    alpha=0.85)
    share = data[0]["share"]
    axes[0].set_ylabel(f"trials to ≥ {share:.0%} of the undamaged best\n(hatched: not within the trials)")
    axes[1].set_ylabel("best reached ÷ undamaged best")
    axes[1].axhline(share, color="0.5", ls="--", lw=0.8)
    for ax in axes:
        ax.set_xticks(np.arange(len(joints)), joints, rotation=30)
        ax.set_xlabel("joint gone limp")
    axes[0].legend(fontsize=8)
    fig.suptitle("gaitbot adapt after one joint goes limp (benchmarks/bench_adapt.py)")
    fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
