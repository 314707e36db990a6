"""Servo models against BAM's published ones (issue 15): the before/after MAE table of docs/twin.md.

    nice -n 10 .venv/bin/python benchmarks/bench_servo_models.py              # the table
    nice -n 10 .venv/bin/python benchmarks/bench_servo_models.py --logs DIR   # also BAM's runs as bench logs

Each servo of ``tests/twin/bam_reference.py`` (BAM's published figures and equations, in
plain numpy, independent of gaitbot's catalog) plays BAM's four 6 s trajectories on its
test bench there; gaitbot's bench (``gaitbot.twin.bench``, the twin's MuJoCo joint) plays
the same goals with the datasheet-v1 servo and with the bam-m1 servo. Printed: the mean
absolute angle error per trajectory and over the four, mrad. ``--logs DIR`` writes each
reference run as a bench log (t,goal_rad,torque_enable,position_rad), what
``gaitbot identify --bench`` fits.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "twin"))
import bam_reference as ref  # noqa: E402

from gaitbot.twin.bench import GoalLog, Pendulum, run_bench  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=Path, help="write BAM's reference runs as bench logs here")
    args = ap.parse_args()
    short = {"lift_and_drop": "lift&drop", "sin_time_square": "sin(t²)", "up_and_down": "up&down", "sin_sin": "sin·sin"}
    print("| servo | bench (m, m_arm, l) | model | " + " | ".join(short[t] for t in ref.TRAJECTORIES) + " | mean |")
    print("|---|---|---|" + "---|" * (len(ref.TRAJECTORIES) + 1))
    for servo, bench in ref.BENCHES.items():
        wants = {}
        for name in ref.TRAJECTORIES:
            t, g, e = ref.goal_rows(name)
            wants[name] = ref.simulate(servo, bench, t, g, e)
            if args.logs:
                args.logs.mkdir(parents=True, exist_ok=True)
                rows = "".join(f"{a:.6f},{b:.9f},{int(c)},{q:.9f}\n" for a, b, c, q in zip(t, g, e, wants[name]))
                (args.logs / f"{servo}-{name}.csv").write_text("t,goal_rad,torque_enable,position_rad\n" + rows)
        for model in ("datasheet-v1", "bam-m1"):
            errs = []
            for name in ref.TRAJECTORIES:
                t, g, e = ref.goal_rows(name)
                got = run_bench(servo, GoalLog(t, g, e), Pendulum(*bench), servo_model=model)
                errs.append(1000 * float(np.mean(np.abs(got - wants[name]))))
            cells = " | ".join(f"{x:.1f}" for x in errs)
            print(f"| {servo} | {bench[0]:g} kg, {bench[1]:g} kg, {bench[2]:g} m | {model} | {cells} | "
                  f"**{np.mean(errs):.1f}** |")


if __name__ == "__main__":
    main()
