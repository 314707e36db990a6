"""The thesis GA against CMA-ES at equal evaluations, on thesis-1/2/3, several seeds each.

    .venv/bin/python benchmarks/bench_optimizers.py [--seeds 5] [--generations 20] [--duration 1]
                                                    [--out docs/figures/optimizers]

Each run is a real ``gaitbot evolve`` run folder (population 15 for both, so a generation is 15
evaluations), in a temporary folder. Prints, per model and evaluation budget, the median best
distance of each algorithm over the seeds and the exact permutation test of the final bests
(``gaitbot.evolve.experiment.compare_seeds``: share of seed pairs CMA-ES won, two-sided p);
writes OUT.json (every run's best-so-far curve) and OUT.png.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from pathlib import Path

from gaitbot.evolve.cmaes import CMAESConfig
from gaitbot.evolve.experiment import compare_seeds
from gaitbot.evolve.run import read_history
from gaitbot.evolve.twin_backend import evolve

MODELS = ("thesis-1", "thesis-2", "thesis-3")
ALGORITHMS = {"thesis": None, "cmaes": CMAESConfig()}


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--generations", type=int, default=20)
    p.add_argument("--duration", type=float, default=1.0)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", default="docs/figures/optimizers")
    a = p.parse_args()
    curves: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        for model in MODELS:
            for name, config in ALGORITHMS.items():
                for seed in range(1, a.seeds + 1):
                    d = Path(tmp) / f"{model}-{name}-{seed}"
                    evolve(model, out=d, seed=seed, generations=a.generations, duration_s=a.duration,
                           config=config, nthread=a.threads, plot_every=0)
                    curves.setdefault(model, {}).setdefault(name, []).append(
                        [row["best_so_far"] for row in read_history(d)])
                    print(f"{model} {name} seed {seed}: {curves[model][name][-1][-1]:.3f} m", flush=True)
    budgets = sorted({max(1, a.generations // 4), max(1, a.generations // 2), a.generations})
    summary = {}
    for model in MODELS:
        for g in budgets:
            ga = [c[g - 1] for c in curves[model]["thesis"]]
            cm = [c[g - 1] for c in curves[model]["cmaes"]]
            share, pv = compare_seeds(cm, ga)
            summary[f"{model}@{g * 15}"] = {"thesis_median_m": statistics.median(ga),
                                            "cmaes_median_m": statistics.median(cm),
                                            "cmaes_wins_share": share, "p": pv}
            print(f"{model}, {g * 15:5d} evaluations of {a.duration:g} s: GA median {statistics.median(ga):.3f} m, "
                  f"CMA-ES median {statistics.median(cm):.3f} m; CMA-ES won {share:.0%} of seed pairs, p = {pv:.3f}")
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out + ".json").write_text(json.dumps({"seeds": a.seeds, "generations": a.generations,
                                                 "duration_s": a.duration, "population": 15,
                                                 "summary": summary, "curves": curves}, indent=1))
    _plot(curves, a, Path(a.out + ".png"))
    return 0


def _plot(curves, a, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(1, len(MODELS), figsize=(12, 3.6), dpi=110, sharey=False)
    for ax, model in zip(axes, MODELS):
        for name, colour in (("thesis", "tab:blue"), ("cmaes", "tab:orange")):
            c = np.array(curves[model][name])
            x = (np.arange(c.shape[1]) + 1) * 15
            ax.plot(x, np.median(c, axis=0), color=colour, label=f"{name} (median of {len(c)})")
            ax.fill_between(x, c.min(axis=0), c.max(axis=0), color=colour, alpha=0.2)
        ax.set_title(model)
        ax.set_xlabel(f"evaluations ({a.duration:g} s each)")
    axes[0].set_ylabel("best distance so far (m)")
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
