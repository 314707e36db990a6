"""The README's "beyond the thesis" measurements: walk vs distance, plain vs robust, intact vs damaged.

    nice -n 10 .venv/bin/python benchmarks/bench_beyond.py walk    [--generations 60]
    nice -n 10 .venv/bin/python benchmarks/bench_beyond.py robust  [--generations 40]
    nice -n 10 .venv/bin/python benchmarks/bench_beyond.py damage  [--generations 60]
    nice -n 10 .venv/bin/python benchmarks/bench_beyond.py noise   --model thesis-1 --generations 40
    nice -n 10 .venv/bin/python benchmarks/bench_beyond.py figures
    nice -n 10 .venv/bin/python benchmarks/bench_beyond.py render  [--repeats 20]

Each experiment runs the thesis GA (15 agents, 7 elites, thesis operators) through
``gaitbot.evolve.run`` with an evaluator from ``gaitbot.twin.trials``, into run folders under
``--runs`` (default /tmp/gaitbot-beyond), then writes its numbers to ``RUNS/NAME.json``;
``figures`` draws docs/beyond/*.png from those files. Wall times are this machine's, on 2
cores shared with other work: noisy, quote them as such.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from gaitbot.evolve.ga import GAConfig
from gaitbot.evolve.run import Evaluation, create_run, run_generations
from gaitbot.evolve.twin_backend import TwinEvaluator
from gaitbot.files import write_json_atomic
from gaitbot.gait import Gait
from gaitbot.twin.trials import Damage, Randomize, evaluate_trials

ROOT = Path(__file__).resolve().parents[1]
FIGS = ROOT / "docs" / "beyond"


class TrialsEvaluator:
    """genomes (n, L) → Evaluation through ``evaluate_trials``; extras are the mean terms."""

    def __init__(self, model, *, seed, duration_s, fitness="distance", trials=1, randomize=None,
                 damage=None, rank="mean", common=True, nthread=None):
        self.codec = TwinEvaluator(model, duration_s=duration_s)
        self.kw = dict(duration_s=duration_s, fitness=fitness, trials=trials, randomize=randomize,
                       damage=damage, rank=rank, common=common, seed=seed, nthread=nthread)
        self.morph = self.codec.morphology
        self.evals = 0

    def __call__(self, genomes):
        res = evaluate_trials(self.morph, self.codec.angles_deg(genomes), **self.kw)
        self.evals += len(genomes) * self.kw["trials"]
        extras = {k: np.asarray(v, dtype=float) for k, v in res.terms.items()}
        extras["fitness_sd"] = res.per_trial.std(axis=1)
        return Evaluation(np.asarray(res.fitness, dtype=float), extras)

    def description(self):
        d = {k: (v.to_dict() if hasattr(v, "to_dict") else v) for k, v in self.kw.items() if k != "nthread"}
        return {"kind": "trials", "model": self.morph.name, "morphology": self.morph.to_dict(), **d,
                "fitness_version": {"walk": "walk-v1"}.get(self.kw["fitness"], f"{self.kw['fitness']}-v1"),
                "pose_s": self.codec.pose_s, "n_poses": self.codec.n_poses, "n_levels": self.codec.n_levels}


def evolve_one(run_dir: Path, model, *, seed, generations, **kw) -> dict:
    """One GA run; returns best gait, best-so-far per generation and wall time per generation."""
    if run_dir.exists():
        shutil.rmtree(run_dir)
    ev = TrialsEvaluator(model, seed=seed, **kw)
    ga = GAConfig.from_dict({**GAConfig().to_dict(), "generations": generations})
    create_run(run_dir, genome_bits=ev.codec.genome_bits, seed=seed, config=ga, evaluation=ev.description())
    walls = []
    t0 = time.perf_counter()

    def on_best(best):
        prov = {"run": run_dir.name, "generation": best["generation"], "seed": seed, **kw_plain(kw),
                **(best.get("extras") or {})}
        ev.codec.gait(best["genome"], fitness=float(best["fitness"]), provenance=prov).save(run_dir / "best.json")

    def on_gen(s):
        walls.append(time.perf_counter() - t0)
        if (s.generation + 1) % 10 == 0 or s.generation + 1 == s.generations:
            print(f"  {run_dir.name}: gen {s.generation + 1}/{s.generations} best {s.best:.3f} "
                  f"so far {s.best_so_far:.3f} ({walls[-1]:.0f} s)", file=sys.stderr, flush=True)

    result = run_generations(run_dir, ev, on_best=on_best, on_generation=on_gen, plot_every=0)
    hist = [float(r.split(",")[5]) for r in (run_dir / "history.csv").read_text().splitlines()[1:]]
    return {"run": str(run_dir), "best_fitness": result.best_fitness, "best_generation": result.best_generation,
            "best_so_far": hist, "wall_s": walls, "evaluations": ev.evals,
            "best_gait": json.loads((run_dir / "best.json").read_text())}


def kw_plain(kw):
    return {k: (v.to_dict() if hasattr(v, "to_dict") else v) for k, v in kw.items() if k != "nthread"}


def cmd_walk(a):
    out = {"command": " ".join(sys.argv), "model": a.model, "seed": a.seed, "generations": a.generations,
           "duration_s": a.duration}
    for fit in ("distance", "walk"):
        out[fit] = evolve_one(a.runs / f"walk-{fit}", a.model, seed=a.seed, generations=a.generations,
                              duration_s=a.duration, fitness=fit, nthread=a.threads)
        gait = Gait.from_dict(out[fit]["best_gait"])
        res = evaluate_trials(a.model, [gait], duration_s=a.duration, fitness="walk", nthread=a.threads)
        out[fit]["walk_terms"] = {k: float(v[0]) for k, v in res.terms.items()}
        out[fit]["walk_score"] = float(res.fitness[0])
    write_json_atomic(a.runs / "walk.json", out)


def cmd_robust(a):
    rnd = Randomize.default()
    out = {"command": " ".join(sys.argv), "model": a.model, "seed": a.seed, "generations": a.generations,
           "duration_s": a.duration, "randomize": rnd.to_dict(), "trials": a.trials, "rank": "q25"}
    runs = {"plain": dict(trials=1), "robust": dict(trials=a.trials, randomize=rnd, rank="q25")}
    for name, kw in runs.items():
        out[name] = evolve_one(a.runs / f"robust-{name}", a.model, seed=a.seed, generations=a.generations,
                               duration_s=a.duration, fitness="distance", nthread=a.threads, **kw)
        gait = Gait.from_dict(out[name]["best_gait"])
        t = time.perf_counter()
        res = evaluate_trials(a.model, [gait], duration_s=a.duration, trials=100, randomize=rnd,
                              seed=12345, nthread=a.threads)  # the same 100 conditions for both gaits
        out[name]["test_100"] = res.per_trial[0].tolist()
        out[name]["test_100_s"] = time.perf_counter() - t
        out[name]["nominal_m"] = float(evaluate_trials(a.model, [gait], duration_s=a.duration).fitness[0])
    write_json_atomic(a.runs / "robust.json", out)


def cmd_damage(a):
    dmg = Damage.parse(disable=a.disable)
    out = {"command": " ".join(sys.argv), "model": a.model, "seed": a.seed, "generations": a.generations,
           "duration_s": a.duration, "damage": dmg.to_dict()}
    out["intact"] = evolve_one(a.runs / "damage-intact", a.model, seed=a.seed, generations=a.generations,
                               duration_s=a.duration, nthread=a.threads)
    intact_gait = Gait.from_dict(out["intact"]["best_gait"])
    on_damaged = evaluate_trials(a.model, [intact_gait], duration_s=a.duration, damage=dmg).fitness[0]
    out["intact_gait_on_damaged_m"] = float(on_damaged)
    out["damaged"] = evolve_one(a.runs / "damage-evolved", a.model, seed=a.seed + 1, generations=a.generations,
                                duration_s=a.duration, damage=dmg, nthread=a.threads)
    bsf, wall = np.array(out["damaged"]["best_so_far"]), np.array(out["damaged"]["wall_s"])
    for frac in (1.0, 0.8):
        target = frac * out["intact"]["best_fitness"]
        hit = np.flatnonzero(bsf >= target)
        out[f"time_to_{int(frac * 100)}pct_intact_s"] = float(wall[hit[0]]) if hit.size else None
        out[f"gens_to_{int(frac * 100)}pct_intact"] = int(hit[0]) + 1 if hit.size else None
    hit = np.flatnonzero(bsf > on_damaged)
    out["time_to_beat_intact_gait_s"] = float(wall[hit[0]]) if hit.size else None
    out["gens_to_beat_intact_gait"] = int(hit[0]) + 1 if hit.size else None
    write_json_atomic(a.runs / "damage.json", out)


def cmd_noise(a):
    """The thesis's accident: with noisy evaluation, elites are re-scored and can be culled."""
    noise = Randomize(latency_s=(0.0, 0.02), jitter_deg=2.0)
    out = {"command": " ".join(sys.argv), "model": a.model, "seed": a.seed, "generations": a.generations,
           "duration_s": a.duration, "randomize": noise.to_dict()}
    for name, kw in (("deterministic", {}), ("noise", dict(randomize=noise, common=False))):
        run = evolve_one(a.runs / f"noise-{name}", a.model, seed=a.seed, generations=a.generations,
                         duration_s=a.duration, nthread=a.threads, **kw)
        lineage = [json.loads(x) for x in (a.runs / f"noise-{name}" / "lineage.jsonl").read_text().splitlines()]
        best = [g["agents"][0]["fitness"] for g in lineage]
        lost = 0
        for prev, cur in zip(lineage[:-1], lineage[1:]):
            champion = prev["agents"][0]["genome"]
            ranks = [ag["rank"] for ag in cur["agents"] if ag["genome"] == champion]
            lost += (not ranks) or min(ranks) > 7
        run.update(best_of_generation=best, champion_culled=int(lost))
        out[name] = run
    write_json_atomic(a.runs / "noise.json", out)


def cmd_render(a):
    """Median ms per 640×480 frame: the render module's scene vs the same with shadows and 4× multisampling."""
    import statistics

    import mujoco

    from gaitbot.twin import render

    rows = {}
    for label, shadows, samples in (("gaitbot scene (no shadows, no multisampling)", False, 0),
                                    ("baseline: shadows + 4x multisampling", True, 4)):
        spec = render.scene_spec(a.model, width=640, height=480)
        spec.light("sun").castshadow = shadows
        spec.visual.quality.offsamples = samples
        m = spec.compile()
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        times = []
        with render.FrameRenderer(m, width=640, height=480) as fr:
            fr.render(d)
            for _ in range(a.repeats):
                t = time.perf_counter()
                fr.render(d, text="time\t1.00 s")
                times.append(time.perf_counter() - t)
        rows[label] = statistics.median(times) * 1000
    base = rows["baseline: shadows + 4x multisampling"]
    for label, ms in rows.items():
        print(f"{label:48s} {ms:7.1f} ms/frame  ({base / ms:.2f}x the baseline's speed)")
    print(f"MUJOCO_GL={render.gl_backend()}; median of {a.repeats}; cores shared with other work: noisy")


def _fig(w, h):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=110)
    FigureCanvasAgg(fig)
    return fig


def cmd_figures(a):
    from gaitbot.twin import render

    FIGS.mkdir(parents=True, exist_ok=True)
    if (a.runs / "walk.json").exists():
        d = json.loads((a.runs / "walk.json").read_text())
        fig = _fig(8, 5)
        ax1, ax2 = fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2)
        for fit, color in (("distance", "C3"), ("walk", "C0")):
            gait = Gait.from_dict(d[fit]["best_gait"])
            tr = render.trace(d["model"], gait, duration_s=d["duration_s"])
            lab = f"best '{fit}' gait ({d[fit]['best_gait']['fitness']:.2f} {fit})"
            ax1.plot(tr.t_s, tr.height_m, color=color, lw=1.1, label=lab)
            ax2.plot(tr.t_s, tr.pitch_deg, color=color, lw=1.1, label=f"{fit}: pitch")
            ax2.plot(tr.t_s, tr.tilt_deg, color=color, lw=0.8, ls=":", label=f"{fit}: tilt from upright")
            render.render_strip(d["model"], gait, FIGS / f"walk-{fit}-strip.png", n=6,
                                duration_s=min(d["duration_s"], 5.0), width=240, height=180)
        from gaitbot.twin import load_model
        h = load_model(d["model"]).stand_height_m
        ax1.axhline(0.6 * h, color="0.5", lw=0.7, ls="--", label="walk: 'low' threshold")
        ax1.set_ylabel("torso height (m)")
        ax1.legend(fontsize=7, frameon=False, loc="lower right")
        ax1.set_title(f"{d['model']}, seed {d['seed']}, {d['generations']} generations, "
                      f"{d['duration_s']:g} s evaluations", fontsize=9)
        ax2.set_ylabel("degrees")
        ax2.set_xlabel("time (s)")
        ax2.legend(fontsize=7, frameon=False, ncol=2)
        for ax in (ax1, ax2):
            ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(FIGS / "walk-vs-distance.png")
    if (a.runs / "robust.json").exists():
        d = json.loads((a.runs / "robust.json").read_text())
        fig = _fig(7, 3.8)
        ax = fig.add_subplot(1, 1, 1)
        data = [np.array(d["plain"]["test_100"]), np.array(d["robust"]["test_100"])]
        ax.boxplot(data, showmeans=True)
        ax.set_xticks([1, 2], ["plain (1 trial, nominal twin)", f"robust ({d['trials']} randomized trials, q25)"])
        for k, arr in enumerate(data, 1):
            ax.scatter(np.full(arr.size, k) + np.random.default_rng(k).uniform(-0.12, 0.12, arr.size), arr,
                       s=6, alpha=0.45, color=f"C{k - 1}")
        ax.scatter([1, 2], [d["plain"]["nominal_m"], d["robust"]["nominal_m"]], marker="x", s=70, color="k",
                   zorder=5, label="the same gait in the nominal twin")
        ax.legend(fontsize=8, frameon=False, loc="lower center")
        ax.set_ylabel("distance in 100 randomized trials (m)")
        ax.set_title(f"{d['model']}: best gait of each run, the same 100 randomized worlds", fontsize=9)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(FIGS / "plain-vs-robust.png")
    if (a.runs / "damage.json").exists():
        d = json.loads((a.runs / "damage.json").read_text())
        fig = _fig(7, 3.8)
        ax = fig.add_subplot(1, 1, 1)
        for name, color, label in (("intact", "C0", "intact body"),
                                   ("damaged", "C3", f"damaged: {', '.join(d['damage']['disabled'])} limp")):
            wall = d[name]["wall_s"][-1]
            ax.plot(np.arange(1, len(d[name]["best_so_far"]) + 1), d[name]["best_so_far"], color=color,
                    label=f"{label} ({len(d[name]['best_so_far'])} generations in {wall / 60:.1f} min)")
        ax.axhline(d["intact_gait_on_damaged_m"], color="C0", ls=":", lw=1,
                   label="intact body's best gait, on the damaged body")
        ax.set_xlabel("generation (wall times: this machine, 2 cores shared with other work)")
        ax.set_ylabel("best distance so far (m)")
        ax.legend(fontsize=8, frameon=False)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(FIGS / "intact-vs-damaged.png")
        gait = Gait.from_dict(d["damaged"]["best_gait"])
        # strip of the limping gait on the damaged body (rendered on the damaged model)
        render.render_strip(d["model"], gait, FIGS / "damaged-strip.png", n=6, duration_s=4.0,
                            width=240, height=180, damage=Damage.parse(disable=d["damage"]["disabled"]))
    if (a.runs / "noise.json").exists():
        d = json.loads((a.runs / "noise.json").read_text())
        fig = _fig(7, 3.6)
        ax = fig.add_subplot(1, 1, 1)
        for name, color in (("deterministic", "C0"), ("noise", "C3")):
            g = np.arange(len(d[name]["best_of_generation"]))
            ax.plot(g, d[name]["best_of_generation"], color=color, lw=1.1,
                    label=f"{name}: best of generation (champion culled {d[name]['champion_culled']}×)")
            ax.plot(g, d[name]["best_so_far"], color=color, lw=0.8, ls=":")
        ax.set_xlabel("generation")
        ax.set_ylabel("distance (m); dotted: best so far")
        ax.set_title(f"{d['model']}: the thesis's accident, elites re-scored under noise", fontsize=9)
        ax.legend(fontsize=8, frameon=False)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(FIGS / "noise.png")
    for model in ("hexapod", "quad-3seg"):
        from gaitbot.twin import load_model
        m = load_model(model)
        from gaitbot.twin.check import stance_deg
        stand = stance_deg(m, 25.0)[None]  # the bent stance, so the joints show
        render.write_png(render.strip(m, stand, times_s=[1.0], width=320, height=240), FIGS / f"{model}.png")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("what", choices=("walk", "robust", "damage", "noise", "figures", "render"))
    p.add_argument("--repeats", type=int, default=20, help="render: frames timed")
    p.add_argument("--model", default="thesis-2")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--generations", type=int, default=40)
    p.add_argument("--duration", type=float, default=10.0)
    p.add_argument("--trials", type=int, default=4)
    p.add_argument("--disable", nargs="*", default=["fl_knee"])
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--runs", type=Path, default=Path("/tmp/gaitbot-beyond"))
    a = p.parse_args()
    a.runs.mkdir(parents=True, exist_ok=True)
    {"walk": cmd_walk, "robust": cmd_robust, "damage": cmd_damage, "noise": cmd_noise,
     "figures": cmd_figures, "render": cmd_render}[a.what](a)


if __name__ == "__main__":
    main()
