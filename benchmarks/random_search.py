"""Random-search sanity figure: how far do random thesis gaits get in 20 s?

For each model, ``--n`` random gaits (every genome bit a fair coin, as the GA's first
generation) are scored with ``evaluate`` (distance fitness, 20 s). Prints the median, 95th
percentile and best distance and the share that ends upright, writes them as JSON and draws
a histogram, so later issues can show how far evolution beats chance.

    nice -n 10 .venv/bin/python benchmarks/random_search.py [--n 1000] [--seed 0] \
        [--models thesis-1 thesis-2 thesis-3] [--out docs/twin_random_search]

Writes ``OUT.json`` and ``OUT.png``. Deterministic: the gaits of a model flow from
(``--seed``, the model's name); chunking (``--chunk``) does not change any number.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from gaitbot.files import write_json_atomic
from gaitbot.twin import FITNESS_VERSIONS, evaluate, load_model


def random_angles(name: str, n_joints: int, n: int, seed: int) -> np.ndarray:
    """``n`` random thesis gaits for model ``name``, (n, 8, n_joints) degrees."""
    rng = np.random.default_rng([seed, *name.encode("utf-8")])
    return 110.0 + 20.0 * rng.integers(0, 8, size=(n, 8, n_joints))


def summarise(distance_m: np.ndarray, upright: np.ndarray, ok: np.ndarray) -> dict:
    """Median, 95th percentile and best distance (m); shares upright and clean."""
    d = distance_m
    return {"n": int(d.size), "median_m": float(np.median(d)), "p95_m": float(np.percentile(d, 95)),
            "best_m": float(d.max()), "upright_share": float(upright.mean()),
            "upright_median_m": float(np.median(d[upright])) if upright.any() else None,
            "ok_share": float(ok.mean())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--models", nargs="+", default=["thesis-1", "thesis-2", "thesis-3"])
    ap.add_argument("--chunk", type=int, default=100)
    ap.add_argument("--out", default="docs/twin_random_search")
    args = ap.parse_args(argv)

    summary: dict = {"n_per_model": args.n, "seed": args.seed, "duration_s": 20.0,
                     "fitness_version": FITNESS_VERSIONS["distance"], "models": {}}
    distances = {}
    for name in args.models:
        morph = load_model(name)
        angles = random_angles(name, morph.n_joints, args.n, args.seed)
        parts = []
        t0 = time.perf_counter()
        for start in range(0, args.n, args.chunk):
            parts.append(evaluate(morph, angles[start:start + args.chunk], duration_s=20.0))
            done = min(args.n, start + args.chunk)
            print(f"\r{name}: {done}/{args.n} gaits, {time.perf_counter() - t0:.0f} s", end="", file=sys.stderr)
        print(file=sys.stderr)
        dist = np.concatenate([p.distance_m for p in parts])
        upright = np.concatenate([p.upright for p in parts])
        ok = np.concatenate([p.ok for p in parts])
        s = summarise(dist, upright, ok)
        summary["models"][name] = s
        distances[name] = (dist, upright)
        print(f"{name}: median {s['median_m']:.3f} m, p95 {s['p95_m']:.3f} m, best {s['best_m']:.3f} m, "
              f"upright {100 * s['upright_share']:.1f} %")
    write_json_atomic(f"{args.out}.json", summary)
    _plot(distances, summary, f"{args.out}.png")
    print(f"wrote {args.out}.json and {args.out}.png")
    return 0


def _plot(distances, summary, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import os
    import tempfile

    import matplotlib.pyplot as plt

    names = list(distances)
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 3.4), sharey=True, squeeze=False)
    top = max(d.max() for d, _ in distances.values())
    bins = np.linspace(0, top * 1.02, 40)
    for ax, name in zip(axes[0], names):
        d, up = distances[name]
        s = summary["models"][name]
        ax.hist([d[~up], d[up]], bins=bins, stacked=True, color=["#b0b7c3", "#2a7ab0"],
                label=["fell over", "ended upright"])
        for value, style, label in ((s["median_m"], "-", "median"), (s["p95_m"], "--", "95th pct"),
                                    (s["best_m"], ":", "best")):
            ax.axvline(value, color="#c0392b", ls=style, lw=1.2, label=f"{label} {value:.2f} m")
        ax.set_title(f"{name}: {100 * s['upright_share']:.0f} % upright")
        ax.set_xlabel("planar distance after 20 s (m)")
        ax.legend(fontsize=7, loc="upper right")
    axes[0][0].set_ylabel(f"gaits (of {summary['n_per_model']})")
    fig.suptitle(f"Random thesis gaits in the twin ({summary['fitness_version']})", fontsize=10)
    fig.tight_layout()
    fd, tmp = tempfile.mkstemp(prefix=".random_search.", suffix=".png", dir=os.path.dirname(path) or ".")
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=110)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
