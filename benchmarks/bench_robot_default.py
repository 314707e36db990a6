"""The robot default's cost (issue 31): generations and closing steps, before and after, side by side.

    .venv/bin/python benchmarks/bench_robot_default.py [--generations 4] [--repeats 3] [--robot FILE ...]

For each robot file (default: the thesis-2 XL430 robot and the imported pupper) it runs the
robot default (6 worlds per agent, ranked by the worst) twice per repeat, interleaved:

- **before**: every agent plays every world (``exhaustive=True``) and an imported body runs at
  the thesis's 1/450 s (its body file's ``timestep_s`` removed);
- **after**: exact early stopping (``evolve.early_stop``) and the body's own step (1/225 s for
  the pupper, ``twin.stability``).

It prints, per arm, the median over repeats of: wall seconds per generation, simulations per
generation (worlds actually played, from lineage.jsonl), wall seconds of the closing steps
(held-out choice and transfer figure, no video), and the projection of a 40-generation run
(40 × per generation + closing), the CPU seconds of the whole arm (all threads) and the share of
the machine's time the hypervisor stole while it ran (``steal`` in /proc/stat: a shared virtual
machine stretches wall times by up to 1 / (1 − share)), with the after/before ratio. Wall times on a shared machine
swing by 2×: quote the ratios, measured side by side, and the simulation counts (exact).
The seed is fixed (9), so the selection of both arms is identical (``--exhaustive``'s test).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

ROBOTS = (ROOT / "calibration" / "thesis-2-xl430.robot.toml", ROOT / "calibration" / "pupper12" / "pupper12.robot.toml")


_STAT = [0, 0]


def _steal_share() -> float:
    """The share of CPU time the hypervisor took (``steal`` in /proc/stat) since the last call:
    on a virtual machine wall times stretch by up to 1 / (1 − share); 0 where unknown."""
    try:
        fields = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]]
    except (OSError, ValueError):
        return 0.0
    total, steal = sum(fields), fields[7]
    d_total, d_steal = total - _STAT[0], steal - _STAT[1]
    _STAT[:] = [total, steal]
    return d_steal / d_total if d_total > 0 else 0.0


def one_arm(robot: Path, generations: int, out: Path, *, after: bool) -> dict[str, float]:
    from gaitbot.evolve import execute
    from gaitbot.evolve.plan import plan_run
    from gaitbot.evolve.run import read_history, read_lineage
    from gaitbot.twin.morphology import is_imported, load_model

    plan = plan_run(robot=robot)
    model = plan.model
    body = load_model(model)
    if not after and is_imported(body):
        model = replace(body, timestep_s=None)  # the thesis's step
    plan = replace(plan, model=model)
    _steal_share()  # from here
    t0, c0 = time.perf_counter(), time.process_time()
    outcome = execute.execute(plan, out=out, seed=9, generations=generations, plot_every=0,
                              exhaustive=not after, render=False)
    total, cpu = time.perf_counter() - t0, time.process_time() - c0
    gens = read_history(out)[-1]["elapsed_s"]  # the generations' wall time (closing steps excluded)
    sims = 0  # worlds played: each distinct genome of a generation once, its "worlds" if stopped early
    for rec in read_lineage(out):
        distinct = {a["genome"]: a for a in rec["agents"]}
        sims += sum(a.get("worlds", 6) for a in distinct.values())
    per_gen = gens / generations
    closing = total - gens
    summary = outcome.ending.transfer["summary"]
    steal = _steal_share()
    return {"gen_s": per_gen, "sims_per_gen": sims / generations, "closing_s": closing,
            "projected_40_s": 40 * per_gen + closing, "cpu_s": cpu, "steal_share": steal, "median_kept": summary["median_kept"],
            "p10_kept": summary["p10_kept"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generations", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--robot", action="append", type=Path, default=None)
    ap.add_argument("--arm", choices=("before", "after"), action="append", default=None,
                    help="run only this arm (repeatable; default both, side by side)")
    args = ap.parse_args()
    for robot in args.robot or ROBOTS:
        arms: dict[str, list[dict[str, float]]] = {name: [] for name in (args.arm or ("before", "after"))}
        with tempfile.TemporaryDirectory() as tmp:
            for rep in range(args.repeats):
                for name in arms:
                    arms[name].append(one_arm(robot, args.generations, Path(tmp) / f"{name}{rep}",
                                              after=name == "after"))
                    print(f"{robot.name} {name} {rep}: " + ", ".join(f"{k} {v:.3f}" for k, v in arms[name][-1].items()),
                          flush=True)
        print(f"\n{robot.name}: {args.generations} generations, seed 9, {args.repeats} repeats (medians)")
        med = {name: {k: statistics.median(r[k] for r in runs) for k in runs[0]} for name, runs in arms.items()}
        for key in ("gen_s", "sims_per_gen", "closing_s", "projected_40_s", "cpu_s", "steal_share", "median_kept",
                    "p10_kept"):
            if len(med) == 1:
                (name, m), = med.items()
                print(f"  {key:15s} {name} {m[key]:9.2f}")
                continue
            b, a = med["before"][key], med["after"][key]
            ratio = f"{a / b:5.2f}" if b else "  -"
            print(f"  {key:15s} before {b:9.2f}   after {a:9.2f}   after/before {ratio}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
