"""The thesis GA against CMA-ES at equal evaluations, on thesis-1/2/3, several seeds each (issue 21, item 4).

    nice -n 10 .venv/bin/python benchmarks/bench_optimizers.py --seeds 5 --generations 200 --duration 20 \\
        --budgets 10,50,100,200 --threads 2 --runs /tmp/opt3000 --out docs/figures/optimizers-3000

Each run is a real ``gaitbot evolve`` run folder under ``--runs`` (population 15 for both, so a
generation is 15 evaluations; ``--threads`` each, default one), seed-major (every model and algorithm of seed 1,
then seed 2, …), so a benchmark cut short still has whole seeds. A run folder that already has
``--generations`` generations is kept, not run again, so an interrupted benchmark goes on from
where it stopped (``--analyse`` skips running altogether: the summary of the folders there).
``--models thesis-2`` runs and summarizes only some of the three.

For every run and budget B (generations, ``--budgets``) the best-so-far gait after B
generations is taken from lineage.jsonl (every agent's genome and fitness, each generation;
checked against history.csv's ``best_so_far``) and replayed under issue 14's seven one-factor
perturbations (``gaitbot.twin.transfer.probe``: timestep halved, friction ×0.7 and ×0.9, every
mass ×1.1, servo torque ×0.85, servo damping ×1.2, 20 ms command latency).

Prints, per model and budget: the median best distance of each algorithm over the seeds, the
exact permutation test of the bests (``gaitbot.evolve.experiment.compare_seeds``: share of
(CMA-ES seed, GA seed) pairs CMA-ES went farther, two-sided p), and the distance kept by each
algorithm's gaits: median and 10th percentile over its seeds × 7 perturbations, and the same
permutation test on each gait's median kept. Writes OUT.json
(every run's curve, best-so-far genome and kept values per budget) and OUT.png.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
from pathlib import Path

import numpy as np

from gaitbot.evolve.cmaes import CMAESConfig
from gaitbot.evolve.experiment import compare_seeds
from gaitbot.evolve.run import read_history, read_lineage
from gaitbot.evolve.twin_backend import TwinEvaluator, evolve, resume
from gaitbot.files import write_json_atomic
from gaitbot.twin.transfer import PROBE, probe

MODELS = ("thesis-1", "thesis-2", "thesis-3")
ALGORITHMS = {"thesis": None, "cmaes": CMAESConfig()}
POPULATION = 15


def best_so_far_genomes(run_dir: Path) -> list[tuple[str, float]]:
    """Per generation (0-based), the best (genome, fitness) of the run up to and including it.

    From lineage.jsonl; a later agent replaces the best only when strictly farther, as the
    run's own best-so-far. Checked against history.csv: a mismatch raises.
    """
    out: list[tuple[str, float]] = []
    best: tuple[str, float] | None = None
    for record in read_lineage(run_dir):
        for agent in record["agents"]:
            f = agent["fitness"]
            if f is not None and np.isfinite(f) and (best is None or f > best[1]):
                best = (agent["genome"], float(f))
        if best is None:
            raise RuntimeError(f"{run_dir}: generation {record['generation']} has no finite fitness")
        out.append(best)
    hist = [row["best_so_far"] for row in read_history(run_dir)]
    if [f for _, f in out] != hist[:len(out)] or len(out) != len(hist):
        raise RuntimeError(f"{run_dir}: lineage.jsonl's best so far does not match history.csv's")
    return out


def simulations(run_dir: Path) -> list[int]:
    """Per generation, the simulations the run made up to and including it: the distinct genomes
    of a generation not scored in the one before (``gaitbot.evolve.run.evaluate_known``'s reuse:
    the GA's elites are not played again)."""
    out, before, total = [], set(), 0
    for record in read_lineage(run_dir):
        now = {agent["genome"] for agent in record["agents"]}
        total += len(now - before)
        out.append(total)
        before = now
    return out


def _known_kept(path: Path, duration_s: float) -> dict:
    """(model, genome, best_m) → kept, from an earlier OUT.json of the same duration (a longer
    benchmark over the same run folders probes only its new budgets)."""
    if not path.exists():
        return {}
    old = json.loads(path.read_text(encoding="utf-8"))
    if old.get("duration_s") != duration_s or old.get("probe") != [label for label, _, _ in PROBE]:
        return {}
    return {(model, r["genome"], r["best_m"]): r["kept"] for model, algs in old["runs"].items()
            for rs in algs.values() for run in rs for r in run["budgets"].values()}


def run_all(a) -> None:
    for seed in range(1, a.seeds + 1):
        for model in a.models:
            for name, config in ALGORITHMS.items():
                d = a.runs / f"{model}-{name}-{seed}"
                done = len(read_history(d))
                if done >= a.generations:
                    continue
                if done:
                    r = resume(d, generations=a.generations, nthread=a.threads, plot_every=0)
                else:
                    if d.exists():  # created, no generation finished: start it again
                            shutil.rmtree(d)
                    r = evolve(model, out=d, seed=seed, generations=a.generations, duration_s=a.duration,
                               config=config, nthread=a.threads, plot_every=0)
                print(f"{model} {name} seed {seed}: {r.best_fitness:.3f} m", flush=True)


def analyse(a) -> dict:
    budgets = [int(b) for b in a.budgets.split(",")]
    runs: dict = {}
    known = _known_kept(Path(a.out + ".json"), a.duration)
    for model in a.models:
        for name in ALGORITHMS:
            for seed in range(1, a.seeds + 1):
                d = a.runs / f"{model}-{name}-{seed}"
                bsf = best_so_far_genomes(d)
                if len(bsf) < max(budgets):
                    print(f"{d}: {len(bsf)} generations, fewer than {max(budgets)}: left out", file=sys.stderr)
                    continue
                ev = TwinEvaluator(model, duration_s=a.duration)
                todo = [b for b in budgets if (model, *bsf[b - 1]) not in known]
                if todo:
                    nominal, new = probe(model, [ev.gait(bsf[b - 1][0]) for b in todo], duration_s=a.duration,
                                         nthread=a.threads)
                    for b, nom, k in zip(todo, nominal, new):
                        f = bsf[b - 1][1]
                        if abs(nom - f) > 1e-9:  # the replay is the run's own evaluation
                            raise RuntimeError(f"{d}: the best at {b} generations replays to {nom} m, the run says {f}")
                        known[(model, *bsf[b - 1])] = [None if np.isnan(x) else float(x) for x in k]
                kept = np.array([[np.nan if x is None else x for x in known[(model, *bsf[b - 1])]] for b in budgets])
                runs.setdefault(model, {}).setdefault(name, []).append({
                    "seed": seed, "curve": [f for _, f in bsf[:max(budgets)]],
                    "simulations": simulations(d)[:max(budgets)],
                    "budgets": {str(b): {"genome": bsf[b - 1][0], "best_m": bsf[b - 1][1],
                                         "kept": [None if np.isnan(k) else float(k) for k in kept[i]]}
                                for i, b in enumerate(budgets)}})
                print(f"probed {d.name}: kept at {budgets[-1]} generations "
                      + " ".join(f"{k:.2f}" for k in kept[-1]), file=sys.stderr, flush=True)
    summary: dict = {}
    for model in a.models:
        for b in budgets:
            row: dict = {"evaluations": b * POPULATION}
            bests = {}
            for name in ALGORITHMS:
                rs = runs.get(model, {}).get(name, [])
                bests[name] = [r["budgets"][str(b)]["best_m"] for r in rs]
                kept = [k for r in rs for k in r["budgets"][str(b)]["kept"] if k is not None]
                row[name] = {"seeds": len(rs), "median_best_m": statistics.median(bests[name]),
                             "median_kept": float(np.median(kept)), "p10_kept": float(np.percentile(kept, 10))}
            share, p = compare_seeds(bests["cmaes"], bests["thesis"])
            row.update(cmaes_wins_share=share, p=p)
            # each gait's median kept over the 7, one per seed: the same test of the two groups
            per_gait = {name: [float(np.nanmedian([np.nan if k is None else k for k in r["budgets"][str(b)]["kept"]]))
                               for r in runs[model][name]] for name in ALGORITHMS}
            k_share, k_p = compare_seeds(per_gait["cmaes"], per_gait["thesis"])
            row["kept_per_gait"] = {"thesis": per_gait["thesis"], "cmaes": per_gait["cmaes"],
                                    "cmaes_wins_share": k_share, "p": k_p}
            # the GA at as many simulations as CMA-ES made by this budget (where its runs got that far)
            cm_sims = statistics.median(r["simulations"][b - 1] for r in runs[model]["cmaes"])
            ga_eq = [max((f for f, s in zip(r["curve"], r["simulations"]) if s <= cm_sims), default=None)
                     for r in runs[model]["thesis"] if r["simulations"][-1] >= cm_sims]
            if len(ga_eq) == len(runs[model]["thesis"]) and None not in ga_eq:
                share_s, p_s = compare_seeds(bests["cmaes"], ga_eq)
                row["equal_simulations"] = {"simulations": cm_sims, "thesis_median_best_m": statistics.median(ga_eq),
                                            "cmaes_wins_share": share_s, "p": p_s}
            # and CMA-ES at as many simulations as the GA made by this budget (its elites are not replayed)
            ga_sims = statistics.median(r["simulations"][b - 1] for r in runs[model]["thesis"])
            cm_eq = [max((f for f, s in zip(r["curve"], r["simulations"]) if s <= ga_sims), default=0.0)
                     for r in runs[model]["cmaes"]]
            share_g, p_g = compare_seeds(cm_eq, bests["thesis"])
            row["ga_simulations"] = {"simulations": ga_sims, "cmaes_median_best_m": statistics.median(cm_eq),
                                     "cmaes_wins_share": share_g, "p": p_g}
            summary[f"{model}@{b * POPULATION}"] = row
            ga, cm = row["thesis"], row["cmaes"]
            print(f"{model}, {b * POPULATION:4d} evaluations of {a.duration:g} s: best GA {ga['median_best_m']:.3f} / "
                  f"CMA-ES {cm['median_best_m']:.3f} m, CMA-ES won {share:.0%} of seed pairs, p = {p:.3f}; "
                  f"kept median GA {ga['median_kept']:.2f} / CMA-ES {cm['median_kept']:.2f}, "
                  f"p10 GA {ga['p10_kept']:.2f} / CMA-ES {cm['p10_kept']:.2f} (per gait: CMA-ES kept more in "
                  f"{k_share:.0%} of seed pairs, p = {k_p:.3f})", flush=True)
            g = row["ga_simulations"]
            print(f"  the GA simulated {g['simulations']:g}; CMA-ES at as many: {g['cmaes_median_best_m']:.3f} m, "
                  f"won {g['cmaes_wins_share']:.0%}, p = {g['p']:.3f}", flush=True)
            if "equal_simulations" in row:
                e = row["equal_simulations"]
                print(f"  at equal simulations ({e['simulations']:g}): GA {e['thesis_median_best_m']:.3f} m, "
                      f"CMA-ES won {e['cmaes_wins_share']:.0%}, p = {e['p']:.3f}", flush=True)
    return {"command": " ".join(["benchmarks/bench_optimizers.py", *sys.argv[1:]]), "seeds": a.seeds,
            "generations": a.generations, "duration_s": a.duration, "population": POPULATION, "models": list(a.models),
            "budgets_generations": budgets, "probe": [label for label, _, _ in PROBE],
            "summary": summary, "runs": runs}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--models", default=",".join(MODELS), help="comma-separated, of " + ", ".join(MODELS))
    p.add_argument("--generations", type=int, default=50)
    p.add_argument("--budgets", default="10,25,50", help="budgets in generations, comma-separated")
    p.add_argument("--duration", type=float, default=20.0)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--runs", type=Path, default=Path("/tmp/gaitbot-optimizers"))
    p.add_argument("--out", default="docs/figures/optimizers-3000")
    p.add_argument("--analyse", action="store_true", help="do not run: summarize the run folders there")
    a = p.parse_args()
    a.models = tuple(m.strip() for m in a.models.split(",") if m.strip())
    unknown = [m for m in a.models if m not in MODELS]
    if unknown or not a.models:
        p.error(f"--models: {','.join(unknown) or 'none'}; expected some of {', '.join(MODELS)}")
    if not a.analyse:
        run_all(a)
    data = analyse(a)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(Path(a.out + ".json"), data)
    _plot(data, Path(a.out + ".png"))
    return 0


COLOURS = {"thesis": "tab:blue", "cmaes": "tab:orange"}
LABELS = {"thesis": "thesis GA", "cmaes": "CMA-ES"}


def _plot(data: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    budgets = data["budgets_generations"]
    models = data.get("models", MODELS)
    fig, axes = plt.subplots(2, len(models), figsize=(4.4 * len(models) + 0.4, 7), dpi=110, squeeze=False)
    for col, model in enumerate(models):
        ax = axes[0, col]
        for name in ALGORITHMS:
            rs = data["runs"].get(model, {}).get(name, [])
            if not rs:
                continue
            c = np.array([r["curve"] for r in rs])
            x = (np.arange(c.shape[1]) + 1) * POPULATION
            ax.plot(x, np.median(c, axis=0), color=COLOURS[name], label=f"{LABELS[name]} (median of {len(c)})")
            ax.fill_between(x, c.min(axis=0), c.max(axis=0), color=COLOURS[name], alpha=0.2)
        for b in budgets:
            row = data["summary"][f"{model}@{b * POPULATION}"]
            ax.axvline(b * POPULATION, color="0.8", lw=0.8, zorder=0)
            ax.annotate(f"p {row['p']:.2f} ", (b * POPULATION, 0.97), xycoords=("data", "axes fraction"),
                        ha="right", va="top", fontsize=8, color="0.4")
        ax.set_title(f"{model}: best distance so far (p: permutation test)", fontsize=10)
        ax.set_xlabel(f"evaluations ({data['duration_s']:g} s each)")
        ax.set_ylim(bottom=0)
        ax = axes[1, col]
        for i, name in enumerate(ALGORITHMS):
            rs = data["runs"].get(model, {}).get(name, [])
            groups = [[k for r in rs for k in r["budgets"][str(b)]["kept"] if k is not None] for b in budgets]
            pos = np.arange(len(budgets)) + (i - 0.5) * 0.35
            bp = ax.boxplot(groups, positions=pos, widths=0.3, whis=(10, 90), patch_artist=True,
                            showfliers=True, flierprops=dict(markersize=3),
                            medianprops=dict(color=COLOURS[name], lw=2.5))
            for patch in bp["boxes"]:
                patch.set_facecolor(COLOURS[name])
                patch.set_alpha(0.5)
        ax.axhline(1.0, color="0.6", lw=0.8, ls="--")
        ax.set_xticks(np.arange(len(budgets)), [str(b * POPULATION) for b in budgets])
        ax.set_xlabel("evaluation budget")
        ax.set_title(f"{model}: distance kept, {len(PROBE)} perturbations × {data['seeds']} seeds", fontsize=10)
    axes[0, 0].set_ylabel("best distance so far (m)")
    axes[1, 0].set_ylabel("kept (perturbed ÷ nominal)\nbox: quartiles, whiskers p10–p90")
    axes[0, 0].legend(loc="lower right", fontsize=8)
    handles = [matplotlib.patches.Patch(color=COLOURS[n], alpha=0.5, label=LABELS[n]) for n in ALGORITHMS]
    axes[1, 0].legend(handles=handles, loc="lower left", fontsize=8)
    fig.suptitle(f"thesis GA vs CMA-ES, population {POPULATION}, {data['seeds']} seeds per model and algorithm")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
