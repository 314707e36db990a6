"""The robot default against plain evolution at equal cost (issue 14, item 5).

For each robot file, two runs of the thesis GA from the same seed, on the robot's servos:

* **robot default** — what ``gaitbot evolve --robot R`` does: every agent plays
  ``ROBOT_EVALUATION``'s 6 worlds (``--randomize transfer``, the nominal twin first, common to
  a generation) ranked by the worst, and at the end the best is chosen on held-out worlds
  (``evolve.held_out.select_best``). It runs in stages (``--resume`` to a higher
  ``--generations``, as the CLI extends a run); after each stage the held-out selection is made
  as if the run ended there, so each checkpoint's gait is what ``gaitbot evolve --robot R
  --generations N`` would give.
* **plain** — ``gaitbot evolve --robot R --trials 1``: the single nominal twin. It is given the
  robot default's cost at each checkpoint (its GA seconds plus that checkpoint's selection
  seconds) and stops at the first generation past it, so it runs as many generations as that
  budget buys, measured, not assumed.

Cost is the process's CPU seconds on one thread (``nthread=1``; ``time.process_time``): on a
dedicated core that is the wall-clock time, and unlike the wall time of a shared, niced
machine it does not move with the neighbours' load. The wall seconds are recorded beside it.
At every checkpoint the best gait's transfer figure (``evolve.transfer_record.measure_transfer``,
``--samples`` joint samples, seed 0) gives its nominal distance and its 10th percentile kept;
measuring it is not charged to either run.

Writes one JSON per robot (``OUT/ROBOT.json``, with every checkpoint's gait beside it as
``OUT/ROBOT/MODE-genNNNN.json``), ``OUT/summary.json`` and the figure ``OUT/tradeoff.png``;
robots already in ``OUT`` are skipped (``--redo`` measures them again), ``--plot-only`` redraws.
The run folders go to ``--work`` (default runs/bench-tradeoff, git-ignored). The committed
results (docs/results/transfer/tradeoff) come from::

    nice -n 10 .venv/bin/python benchmarks/bench_transfer_tradeoff.py --generations 12 \\
        --stages 3 --samples 16 --seed 9

(to fit a deadline on a loaded machine, the committed robots ran in three such processes at
once, ``--robots thesis-3-sts3215 --work runs/bench-tradeoff-2`` and ``--robots thesis-3-xl430
--work runs/bench-tradeoff-3`` beside the plain command; each robot is independent and the
cost is each process's own CPU time). A robot's runs are deterministic; the plain run's
generation count at a checkpoint depends on the CPU seconds measured, so it moves by a few.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ("thesis-2-xl430", "thesis-2-sts3215", "thesis-3-xl430", "thesis-3-sts3215")
OUT = ROOT / "docs" / "results" / "transfer" / "tradeoff"
PLAIN_CAP = 100_000  # the plain run's target; it stops on its budget long before


class Clock:
    """CPU and wall seconds spent inside ``with clock:`` blocks, summed."""

    def __init__(self) -> None:
        self.cpu_s = 0.0
        self.wall_s = 0.0

    def __enter__(self) -> "Clock":
        self._c, self._w = time.process_time(), time.perf_counter()
        return self

    def __exit__(self, *exc) -> None:
        self.cpu_s += time.process_time() - self._c
        self.wall_s += time.perf_counter() - self._w

    def running_cpu_s(self) -> float:
        """CPU seconds so far, the open block included."""
        return self.cpu_s + time.process_time() - self._c


def transfer_row(gait_path: Path, samples: int) -> dict:
    from gaitbot.evolve.transfer_record import measure_transfer

    t = Clock()
    with t:
        r = measure_transfer(gait_path, samples=samples, nthread=1)
    return {"nominal_m": r.nominal_m, "nominal_upright": r.nominal_upright, **r.summary(),
            "factors": {f["name"]: [f["kept_low"], f["kept_high"]] for f in r.factors},
            "transfer_cpu_s": t.cpu_s}


def keep_gait(run_dir: Path, dest: Path) -> str:
    dest.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(run_dir / "best.json", dest)
    return str(dest.relative_to(ROOT)) if dest.is_relative_to(ROOT) else str(dest)


def run_stage(robot: str, run_dir: Path, first: bool, *, seed: int, generations: int | None = None,
              should_stop=None, **evaluation):
    """Start the run (``first``) as ``gaitbot evolve --robot R`` would, on one thread, or resume it."""
    from gaitbot.cli.evolve import robot_servos
    from gaitbot.evolve import backends

    if not first:
        return backends.resume(run_dir, generations=generations, nthread=1, plot_every=0, should_stop=should_stop)
    model, servo_params = robot_servos(str(ROOT / "calibration" / f"{robot}.robot.toml"))
    return backends.evolve(model, out=run_dir, seed=seed, generations=generations, nthread=1, plot_every=0,
                           servo_params=servo_params, should_stop=should_stop, **evaluation)


def show(robot: str, row: dict, note: str) -> None:
    print(f"{robot} {row['mode']:<6} gen {row['generations']:4d}  cpu {row['cpu_s']:7.1f} s ({note})  "
          f"wall {row['wall_s']:7.1f} s  nominal {row['nominal_m']:.2f} m  "
          f"median kept {row['median_kept']:.2f}  p10 {row['p10_kept']:.2f}", flush=True)


def robot_default_run(robot: str, work: Path, out: Path, *, seed: int, stages: list[int], samples: int) -> list[dict]:
    from gaitbot.evolve.held_out import select_best
    from gaitbot.evolve.run import read_history
    from gaitbot.evolve.transfer_record import ROBOT_EVALUATION

    run_dir = work / robot / "robot"
    ga = Clock()
    rows = []
    for k, gens in enumerate(stages):
        with ga:
            res = run_stage(robot, run_dir, k == 0, seed=seed, generations=gens, **ROBOT_EVALUATION)
        sel = Clock()
        with sel:  # as if the run ended here: the CLI selects at the end of every (resumed) run
            held = select_best(run_dir, nthread=1)
        gait = keep_gait(run_dir, out / robot / f"robot-gen{gens:04d}.json")
        row = {"mode": "robot", "checkpoint": k + 1, "generations": res.generations_done,
               "cpu_s": ga.cpu_s + sel.cpu_s, "wall_s": ga.wall_s + sel.wall_s,
               "ga_cpu_s": ga.cpu_s, "selection_cpu_s": sel.cpu_s, "selection_wall_s": sel.wall_s,
               "ga_best_m": res.best_fitness, "held_out": held, "gait": gait,
               **transfer_row(run_dir / "best.json", samples)}
        rows.append(row)
        show(robot, row, f"selection {sel.cpu_s:5.1f}")
    rows[-1]["history_best_m"] = [h["best"] for h in read_history(run_dir)]
    return rows


def plain_run(robot: str, work: Path, out: Path, *, seed: int, budgets_cpu_s: list[float], samples: int) -> list[dict]:
    run_dir = work / robot / "plain"
    ga = Clock()
    rows = []
    for k, budget in enumerate(budgets_cpu_s):
        def should_stop(budget=budget) -> bool:
            return ga.running_cpu_s() >= budget
        with ga:  # stops at the first checkpoint past the budget
            res = run_stage(robot, run_dir, k == 0, seed=seed, generations=PLAIN_CAP if k == 0 else None,
                            should_stop=should_stop, trials=1)
        gens = res.generations_done
        gait = keep_gait(run_dir, out / robot / f"plain-gen{gens:04d}.json")
        row = {"mode": "plain", "checkpoint": k + 1, "generations": gens, "budget_cpu_s": budget,
               "cpu_s": ga.cpu_s, "wall_s": ga.wall_s, "ga_best_m": res.best_fitness, "gait": gait,
               **transfer_row(run_dir / "best.json", samples)}
        rows.append(row)
        show(robot, row, f"budget {budget:7.1f}")
    return rows


def plot(results: dict[str, dict], path: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    robots = [r for r in ROBOTS if r in results]
    fig, axes = plt.subplots(3, len(robots), figsize=(3.6 * len(robots), 8.6), squeeze=False, sharex="col")
    style = {"plain": ("tab:blue", "o", "plain (--trials 1)"),
             "robot": ("tab:red", "s", "robot default (6 worlds, min, held-out)")}
    for c, robot in enumerate(robots):
        for mode in ("plain", "robot"):
            rows = results[robot][mode]
            x = [0.0] + [r["cpu_s"] for r in rows]
            color, marker, label = style[mode]
            for ax, key in ((axes[0, c], "nominal_m"), (axes[1, c], "p10_kept"), (axes[2, c], "p10_m")):
                y = [r["nominal_m"] * r["p10_kept"] if key == "p10_m" else r[key] for r in rows]
                ax.plot(x[1:], y, color=color, marker=marker, label=label)
                for xi, yi, r in zip(x[1:], y, rows):
                    ax.annotate(f"g{r['generations']}", (xi, yi), textcoords="offset points", xytext=(4, 4),
                                fontsize=7, color=color)
        axes[0, c].set_title(robot, fontsize=10)
        axes[2, c].set_xlabel("cost: CPU s of one core")
        axes[2, c].set_ylim(bottom=0)
        axes[1, c].axhline(0.75, color="grey", lw=0.8, ls=":")
        axes[1, c].set_ylim(-0.05, 1.1)
        axes[0, c].set_ylim(bottom=0)
    axes[0, 0].set_ylabel("best gait: nominal distance in 20 s (m)")
    axes[1, 0].set_ylabel("best gait: transfer-v1 p10 kept")
    axes[2, 0].set_ylabel("p10 distance = nominal × p10 kept (m)")
    axes[0, 0].legend(fontsize=7, loc="lower right")
    fig.suptitle("plain vs robot default at equal cost (seed 9; gN: generations done)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def summarize(out: Path, args) -> dict:
    results = {r: json.loads((out / f"{r}.json").read_text()) for r in ROBOTS if (out / f"{r}.json").exists()}
    table = []
    for robot, d in results.items():
        for mode in ("plain", "robot"):
            for r in d[mode]:
                table.append({"robot": robot, "mode": mode, "checkpoint": r["checkpoint"],
                              "generations": r["generations"], "cpu_s": round(r["cpu_s"], 1),
                              "wall_s": round(r["wall_s"], 1), "nominal_m": round(r["nominal_m"], 3),
                              "median_kept": round(r["median_kept"], 3), "p10_kept": round(r["p10_kept"], 3),
                              "p10_m": round(r["nominal_m"] * r["p10_kept"], 3),
                              "share_keeping_80": round(r["share_keeping_80"], 3)})
    summary = {"benchmark": "benchmarks/bench_transfer_tradeoff.py", "seed": args.seed,
               "robot_generations": args.generations, "stages": args.stages, "samples": args.samples,
               "cost": "process CPU seconds, one thread (nthread=1); wall seconds beside", "table": table}
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    if results:
        plot(results, out / "tradeoff.png")
    return summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=ROBOTS)
    ap.add_argument("--generations", type=int, default=12, help="the robot default's generations (default 12)")
    ap.add_argument("--stages", type=int, default=3, help="checkpoints per run, evenly spaced (default 3)")
    ap.add_argument("--samples", type=int, default=16, help="transfer joint samples per checkpoint (default 16)")
    ap.add_argument("--seed", type=int, default=9)
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--work", type=Path, default=ROOT / "runs" / "bench-tradeoff")
    ap.add_argument("--redo", action="store_true", help="measure robots already in OUT again")
    ap.add_argument("--plot-only", action="store_true")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if not args.plot_only:
        stages = sorted({max(1, round(args.generations * (k + 1) / args.stages)) for k in range(args.stages)})
        for robot in args.robots:
            if (args.out / f"{robot}.json").exists() and not args.redo:
                print(f"{robot}: already in {args.out}, skipped (--redo to measure again)")
                continue
            shutil.rmtree(args.work / robot, ignore_errors=True)
            t0 = time.perf_counter()
            robot_rows = robot_default_run(robot, args.work, args.out, seed=args.seed, stages=stages,
                                           samples=args.samples)
            plain_rows = plain_run(robot, args.work, args.out, seed=args.seed,
                                   budgets_cpu_s=[r["cpu_s"] for r in robot_rows], samples=args.samples)
            (args.out / f"{robot}.json").write_text(json.dumps(
                {"robot_file": f"calibration/{robot}.robot.toml", "seed": args.seed, "samples": args.samples,
                 "robot": robot_rows, "plain": plain_rows, "bench_wall_s": time.perf_counter() - t0},
                indent=1) + "\n")
    summary = summarize(args.out, args)
    for row in summary["table"]:
        print(f"{row['robot']:<17} {row['mode']:<6} gen {row['generations']:4d}  cpu {row['cpu_s']:7.1f} s  "
              f"nominal {row['nominal_m']:5.2f} m  median kept {row['median_kept']:.2f}  "
              f"p10 {row['p10_kept']:.2f}  keep≥80% {row['share_keeping_80']:.0%}")


if __name__ == "__main__":
    main()
