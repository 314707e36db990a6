"""How reliably K randomized worlds rank a population (issue 14, item 2: rank stability against K).

A population the GA really ranks (by default the final populations of the plain and the
robot-default thesis-2 XL430 runs of ``bench_transfer_tradeoff.py``, seed 9: 15 distinct
genomes, the run's last generation in lineage.jsonl topped up from the generations before it
when a converged population holds duplicates) is played once in a pool of worlds
on the robot's servos (``twin.trials.evaluate_trials`` with ``conditions=``, common to every
gait):

* the **selection pool**: the nominal twin and ``--pool`` worlds drawn from
  ``Randomize.transfer()`` (what ``gaitbot evolve --robot`` draws from), and
* the **reference**: ``--reference`` held-out worlds from the same ranges, drawn from another
  seed (no nominal twin among them).

Every gait is its own simulation (``evolve.backends``' determinism contract), so a gait's
score in a K-world call is its score in those K worlds of the pool. For each K, ``--draws``
independent K-world sets are taken as the GA takes them: the nominal twin plus K − 1 worlds
chosen at random from the pool (K = 1: the nominal twin alone, the same every draw). Each
draw ranks the population by the min (the robot default) and by the mean of its K worlds;
the Spearman rank correlation with the same statistic over the reference worlds, and with
the reference's 10th percentile (what held-out selection ranks by), is reported as the
median and the 10th / 25th / 75th / 90th percentiles over the draws. The reference's own
noise: split-half (``--reference``/2 worlds against the other half) Spearman, same statistic.

Writes ``OUT/rank_stability.json`` and ``OUT/rank_stability.png``. The committed result
(docs/results/transfer) comes from::

    nice -n 10 .venv/bin/python benchmarks/bench_rank_stability.py --pool 71 --reference 48 \\
        --draws 200 --seed 14

``--plot-only`` redraws the figure from the JSON.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results" / "transfer"
ROBOT = "thesis-2-xl430"
WORK = ROOT / "runs" / "bench-tradeoff"  # bench_transfer_tradeoff.py's run folders
RUNS = {"plain": "plain", "robot default": "robot"}
KS = (1, 2, 4, 6, 8, 12)
QUANTILES = (10, 25, 50, 75, 90)


def ranks(x: np.ndarray) -> np.ndarray:
    """Ranks of each row of ``x`` (d, n), ties sharing their average rank."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    out = np.empty_like(x)
    for i, v in enumerate(x):
        _, inv, counts = np.unique(v, return_inverse=True, return_counts=True)
        start = np.concatenate([[0], np.cumsum(counts)[:-1]])
        out[i] = (start + (counts - 1) / 2.0)[inv]
    return out


def spearman(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Spearman correlation of each row of ``a`` (d, n) with ``b`` (n,); nan where a row is constant."""
    ra, rb = ranks(a), ranks(b)[0]
    ra = ra - ra.mean(axis=1, keepdims=True)
    rb = rb - rb.mean()
    den = np.sqrt((ra ** 2).sum(axis=1) * (rb ** 2).sum())
    with np.errstate(invalid="ignore", divide="ignore"):
        return (ra @ rb) / den


def population(run_dir: Path, size: int = 15) -> list[str]:
    """``size`` distinct genomes the GA ranked last: the run's last generation (lineage.jsonl), in
    its rank order, then, when a converged population holds duplicates, the distinct agents of
    the generations before it, latest first."""
    from gaitbot.evolve.run import read_lineage

    seen: list[str] = []
    for record in reversed(read_lineage(run_dir)):
        for agent in record["agents"]:
            if agent["genome"] not in seen and len(seen) < size:
                seen.append(agent["genome"])
        if len(seen) >= size:
            break
    return seen


def play(robot: str, genomes: list[str], *, pool: int, reference: int, seed: int) -> tuple[np.ndarray, dict]:
    """Distances (n, 1 + pool + reference): the nominal twin, the pool, the reference worlds."""
    from gaitbot.cli.evolve import robot_servos
    from gaitbot.evolve.twin_backend import TwinEvaluator
    from gaitbot.twin.trials import Randomize, evaluate_trials, trial_conditions

    model, servo_params = robot_servos(str(ROOT / "calibration" / f"{robot}.robot.toml"))
    ev = TwinEvaluator(model, servo_params=servo_params, nthread=1)
    transfer = Randomize.transfer()
    sel = trial_conditions(ev.morphology, 1 + pool, np.random.default_rng([seed, 1]), transfer, trials=1 + pool)
    ref = trial_conditions(ev.morphology, reference, np.random.default_rng([seed, 2]),
                           dataclasses.replace(transfer, nominal_trial=False))
    cond = {k: np.concatenate([sel[k], ref[k]]) for k in sel}
    k = 1 + pool + reference
    res = evaluate_trials(ev.morphology, [ev.gait(g) for g in genomes], duration_s=ev.duration_s, pose_s=ev.pose_s,
                          fitness="distance", trials=k, randomize=transfer, conditions=cond, common=True,
                          nthread=1, servo_params=ev.servo_params or None)
    return res.per_trial, {"upright_share": float(res.per_trial_terms["upright"].mean())}


def stats(x: np.ndarray) -> dict:
    x = x[np.isfinite(x)]
    return {f"q{q}": float(np.percentile(x, q)) for q in QUANTILES} | {"n": int(x.size)}


def analyse(d: np.ndarray, *, pool: int, reference: int, draws: int, seed: int) -> dict:
    rng = np.random.default_rng([seed, 3])
    sel, ref = d[:, :1 + pool], d[:, 1 + pool:]
    refs = {"min": ref.min(axis=1), "mean": ref.mean(axis=1), "p10": np.percentile(ref, 10, axis=1)}
    out: dict = {"reference_split_half": {}, "by_k": {}}
    for name, f in (("min", np.min), ("mean", np.mean), ("p10", lambda a, axis: np.percentile(a, 10, axis=axis))):
        halves = []
        for _ in range(draws):
            perm = rng.permutation(reference)
            a, b = ref[:, perm[: reference // 2]], ref[:, perm[reference // 2:]]
            halves.append(spearman(f(a, axis=1)[None, :], f(b, axis=1))[0])
        out["reference_split_half"][name] = stats(np.array(halves))
    for k in KS:
        cols = np.stack([np.concatenate([[0], 1 + rng.choice(pool, k - 1, replace=False)]) for _ in range(draws)])
        scores = {"min": np.stack([sel[:, c].min(axis=1) for c in cols]),
                  "mean": np.stack([sel[:, c].mean(axis=1) for c in cols])}
        out["by_k"][str(k)] = {f"{rule} vs reference {ref_name}": stats(spearman(scores[rule], refs[ref_name]))
                               for rule in ("min", "mean") for ref_name in (rule, "p10")}
    return out


def plot(result: dict, path: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pops = result["populations"]
    fig, axes = plt.subplots(1, len(pops), figsize=(4.6 * len(pops), 3.8), squeeze=False, sharey=True)
    for ax, (name, p) in zip(axes[0], pops.items()):
        for rule, color in (("min", "tab:red"), ("mean", "tab:blue")):
            key = f"{rule} vs reference {rule}"
            ks = [int(k) for k in p["by_k"]]
            med = [p["by_k"][str(k)][key]["q50"] for k in ks]
            lo = [p["by_k"][str(k)][key]["q10"] for k in ks]
            hi = [p["by_k"][str(k)][key]["q90"] for k in ks]
            ax.plot(ks, med, marker="o", color=color, label=f"rank by {rule} of K (vs {rule} of "
                                                             f"{result['reference']})")
            ax.fill_between(ks, lo, hi, color=color, alpha=0.15)
            half = p["reference_split_half"][rule]["q50"]
            ax.axhline(half, color=color, ls=":", lw=0.9)
        ax.set_title(f"{name} run, last population: {p['gaits']} gaits", fontsize=10)
        ax.set_xlabel("K worlds per agent (nominal twin + K−1 drawn)")
        ax.set_xticks(ks)
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("Spearman ρ with the reference ranking")
    axes[0, 0].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"{result['robot']}: rank stability against K (median, 10–90 % band over {result['draws']} draws; "
                 "dotted: reference split-half)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pool", type=int, default=71, help="randomized selection worlds (besides the nominal twin)")
    ap.add_argument("--reference", type=int, default=48, help="held-out reference worlds")
    ap.add_argument("--draws", type=int, default=200, help="K-world sets drawn per K")
    ap.add_argument("--seed", type=int, default=14)
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--work", type=Path, default=WORK, help="bench_transfer_tradeoff.py's --work")
    ap.add_argument("--robot", default=ROBOT, help="the robot whose runs are ranked (default thesis-2-xl430)")
    ap.add_argument("--plot-only", action="store_true")
    args = ap.parse_args()
    path = args.out / "rank_stability.json"
    if not args.plot_only:
        result = {"benchmark": "benchmarks/bench_rank_stability.py", "robot": args.robot,
                  "pool": args.pool, "reference": args.reference, "draws": args.draws, "seed": args.seed,
                  "ks": list(KS), "populations": {}}
        for name, sub in RUNS.items():
            run_dir = args.work / args.robot / sub
            genomes = population(run_dir)
            t = time.process_time()
            d, extra = play(args.robot, genomes, pool=args.pool, reference=args.reference, seed=args.seed)
            cpu = time.process_time() - t
            a = analyse(d, pool=args.pool, reference=args.reference, draws=args.draws, seed=args.seed)
            result["populations"][name] = {
                "run": str(run_dir.relative_to(ROOT)) if run_dir.is_relative_to(ROOT) else str(run_dir), "gaits": len(genomes), "genomes": genomes, "cpu_s": cpu,
                "nominal_m": d[:, 0].tolist(), "reference_mean_m": d[:, 1 + args.pool:].mean(axis=1).tolist(),
                "reference_min_m": d[:, 1 + args.pool:].min(axis=1).tolist(), **extra, **a}
            print(f"{name}: {len(genomes)} gaits, {d.shape[1]} worlds, {cpu:.0f} CPU s", flush=True)
        args.out.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(result, indent=1) + "\n")
    result = json.loads(path.read_text())
    plot(result, args.out / "rank_stability.png")
    for name, p in result["populations"].items():
        print(f"\n{name} ({p['gaits']} gaits); reference split-half ρ: "
              + ", ".join(f"{r} {v['q50']:.2f}" for r, v in p["reference_split_half"].items()))
        keys = list(next(iter(p["by_k"].values())))
        print("K   " + "  ".join(f"{k:>26}" for k in keys))
        for k, row in p["by_k"].items():
            print(f"{k:<3} " + "  ".join(f"{row[c]['q50']:6.2f} [{row[c]['q25']:5.2f},{row[c]['q75']:5.2f}]".rjust(26)
                                         for c in keys))


if __name__ == "__main__":
    main()
