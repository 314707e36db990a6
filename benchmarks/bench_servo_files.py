"""Servo files from real bench logs (issue 32): fit on some logs, replay the held-out ones.

    nice -n 10 .venv/bin/python benchmarks/bench_servo_files.py                    # every experiment
    nice -n 10 .venv/bin/python benchmarks/bench_servo_files.py --only xl330 --max-evals 300
    nice -n 10 .venv/bin/python benchmarks/bench_servo_files.py --only xl330 --split up --starts 4

The logs are BAM's (Rhoban's "Better Actuator Models", Apache-2.0), recorded on real servos on
their pendulum bench, kept unchanged in ``../shared/data/servo-logs`` (``--data``; its README
gives source and format). Experiments (each a ``gaitbot.hil.servo_fit.identify_servo`` call,
what ``gaitbot identify --bench BASE --log ... --check ...`` runs):

* ``xl330``: the XL330-M288 at 7.4 V, 0.49 kg at 0.10 m. Fit on the four kp 400 logs and
  replay the four kp 100 logs; then the other way round (generalisation across gains, as the
  issue asks: the independent check fits on both and replays kp 200 and 800 logs).
* ``sts3250``: the STS3250 at 12 V (1.13 kg at 0.12 m, kp 32), identified from the catalog's
  ``sts3215-12v``: fit on three logs, replay the fourth, every rotation.
* ``probes`` (only with ``--only``): structure probes on the committed files, no refit: a
  goal-to-sample latency on the XL330 logs, and the STS3250's Coulomb friction, load ratio and
  armature on a grid, each log held out in turn (docs/twin.md).
* ``readings`` (only with ``--only``): what the XL330 logs' own registers say, no model: the
  present PWM against the P law on the logged goal (no firmware profile between them) and the
  bus voltage against the duty (no supply sag worth a law).

The XL330 fits use ``GEARBOX_FIT`` (the committed file's figures: the default's, the
load-dependent friction and BAM's gearbox torque); ``--fit`` with ``DEFAULT_FIT``'s names
gives the drive-only rows of docs/twin.md.

Printed: each log's mean absolute angle error (mrad) with the base's figures and with the
fitted ones; the held-out mean per experiment. ``--fit`` chooses the figures (default the
command's, ``gaitbot.twin.bench.DEFAULT_FIT``; ``--fit`` with ``STS_LOAD_FIT`` for the load-dependent friction). Each fit is a few minutes
on a free core.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from gaitbot.hil.servo_fit import identify_servo
from gaitbot.twin.bench import DEFAULT_FIT, GEARBOX_FIT, read_bench_log

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "servo-logs"
#: The committed STS3250 file's figures (its provenance): BAM's m1 five, a load-dependent
#: friction (m3) and the load-dependent stiction.
STS_LOAD_FIT = ("kt_nm_per_a", "resistance_ohm", "armature_kg_m2", "friction_coulomb_nm",
                "friction_viscous_nm_s_per_rad", "friction_load_ratio", "stiction_load_ratio",
                "stiction_speed_rad_s")


def perturbed_start(base: str, fields, seed: int):
    """``base`` with each fitted figure's start (the fitter's own, ``gaitbot.twin.bench.fit_bench``)
    scaled by e^U(−0.3, 0.3): how much a held-out figure owes to where the fit starts."""
    import dataclasses
    import math

    from gaitbot.servo.servo_file import get_servo
    from gaitbot.twin.bench import EXTERNAL_WEIGHT_START, KNEE_START, STICTION_START

    model = get_servo(base)
    start = {**KNEE_START, **STICTION_START, "friction_load_ratio": 0.1 if "friction_load_ratio" in fields else 0.0,
             "friction_external_weight": EXTERNAL_WEIGHT_START}
    rng = np.random.default_rng(seed)
    figures = {f: (start[f] if f in start else getattr(model.physics, f)) * math.exp(rng.uniform(-0.3, 0.3))
               for f in fields}
    return dataclasses.replace(model, measured=dataclasses.replace(model.physics, **figures))


def experiment(title: str, base, fit_paths, check_paths, fields, max_evals: int) -> float:
    logs = [read_bench_log(p) for p in fit_paths]
    checks = [read_bench_log(p) for p in check_paths]
    t0 = time.monotonic()
    res = identify_servo(base, logs, checks=checks, fields=fields, max_evals=max_evals)
    print(f"\n{title}  ({res.fit.evaluations} simulations, {time.monotonic() - t0:.0f} s)")
    for log, b, a in zip(logs, res.fit.log_mae_initial_rad, res.fit.log_mae_rad):
        print(f"  fitted    {Path(log.path).name}  kp {log.kp:g}: {1000 * b:6.1f} -> {1000 * a:6.1f} mrad")
    for log, b, a in zip(checks, res.check_mae_initial_rad, res.check_mae_rad):
        print(f"  held out  {Path(log.path).name}  kp {log.kp:g}: {1000 * b:6.1f} -> {1000 * a:6.1f} mrad")
    held = 1000 * float(np.mean(res.check_mae_rad))
    print(f"  held-out mean: {1000 * float(np.mean(res.check_mae_initial_rad)):.1f} -> {held:.1f} mrad")
    return held


def twin_cost(servo_file: Path, logs) -> None:
    """The committed file on every log: the bench's exact law against the twin's linear approximation."""
    from gaitbot.twin.bench import run_bench

    exact, twin = [], []
    for p in logs:
        log = read_bench_log(p)
        for out, flag in ((exact, True), (twin, False)):
            q = run_bench(str(servo_file), log.goals, log.pendulum, kp=log.kp, vin_v=log.vin_v,
                          q0_rad=float(log.position_rad[0]), exact=flag)
            out.append(1000 * float(np.mean(np.abs(q - log.position_rad))))
    print(f"\n{servo_file.name} on {len(logs)} logs, mrad: exact law {np.mean(exact):.1f} "
          f"({', '.join(f'{x:.1f}' for x in exact)}); the twin's approximation {np.mean(twin):.1f} "
          f"({', '.join(f'{x:.1f}' for x in twin)})")


def delayed(goals, samples: int):
    """``goals`` reaching the servo ``samples`` rows late (the first goal held meanwhile)."""
    from gaitbot.twin.bench import GoalLog

    if samples == 0:
        return goals
    pad = np.full(samples, goals.goal_rad[0]), np.full(samples, goals.enable[0])
    return GoalLog(goals.t_s, np.concatenate([pad[0], goals.goal_rad[:-samples]]),
                   np.concatenate([pad[1], goals.enable[:-samples]]))


def probes(data: Path) -> None:
    """Structure probes on the committed files (no refit): a goal-to-measurement latency on the
    XL330 logs; the STS3250's Coulomb friction, load ratio and armature on a grid, each log held
    out in turn (the grid point best on the other three, replayed on it)."""
    import dataclasses
    import itertools

    from gaitbot.servo.servo_file import get_servo
    from gaitbot.twin.bench import run_bench

    root = Path(__file__).resolve().parents[1] / "calibration" / "servos"

    def mae(servo, log, goals=None, physics=None):
        q = run_bench(servo, goals or log.goals, log.pendulum, kp=log.kp, vin_v=log.vin_v,
                      q0_rad=float(log.position_rad[0]), measured=physics)
        return 1000 * float(np.mean(np.abs(q - log.position_rad)))

    xl = [read_bench_log(p) for p in sorted((data / "xl330-m288").glob("*.json"))]
    xl_file = str(root / "xl330-m288-bench.servo.toml")
    for k in (0, 1, 2, 4, 6):
        errs = [mae(xl_file, lg, delayed(lg.goals, k)) for lg in xl]
        print(f"xl330 latency {5 * k:2d} ms: mean {np.mean(errs):.2f} mrad ({', '.join(f'{e:.1f}' for e in errs)})")
    sts = [read_bench_log(p) for p in sorted((data / "sts3250-12v").glob("*.json"))]
    sts_file = str(root / "sts3250-12v.servo.toml")
    phys = get_servo(sts_file).physics
    grid = list(itertools.product((0.06, 0.1, 0.15, 0.2, 0.286), (0.1, 0.15, 0.2), (0.004, 0.008, 0.013)))
    errs = np.array([[mae(sts_file, lg, physics=dataclasses.replace(
        phys, friction_coulomb_nm=kc, friction_load_ratio=kl, armature_kg_m2=arm)) for lg in sts] for kc, kl, arm in grid])
    print(f"sts3250 committed file: {', '.join(f'{mae(sts_file, lg):.1f}' for lg in sts)} mrad")
    best = int(np.argmin(errs.mean(axis=1)))
    print(f"sts3250 grid, best on all four {grid[best]}: {', '.join(f'{e:.1f}' for e in errs[best])} mrad")
    for held in range(len(sts)):
        others = [i for i in range(len(sts)) if i != held]
        j = int(np.argmin(errs[:, others].mean(axis=1)))
        print(f"sts3250 grid, hold out {Path(sts[held].path).name}: Kc, load ratio, armature {grid[j]} -> "
              f"{errs[j, held]:.1f} mrad (the other three {', '.join(f'{e:.1f}' for e in errs[j, others])})")


def readings(data: Path) -> None:
    """The XL330 logs' registers, no model. ``load`` is the present PWM (counts of 885, signed 16
    bits; BAM's processed logs interpolate across the sign wrap, so |PWM| > 885 rows are dropped).
    A trapezoidal profile (Profile Velocity / Acceleration) would put the firmware's P law on a
    ramped target, not on the logged goal; the supply, read as ``input_volts``, would sag with
    the duty if it limited the torque."""
    import json

    counts_per_rad = 4096 / (2 * np.pi) / 256  # the P law's duty per kp per rad, in PWM counts
    for p in sorted((data / "xl330-m288").glob("*.json")):
        d = json.loads(p.read_text())
        e = d["entries"]
        pwm = np.array([x["load"] for x in e], float)
        pwm = np.where(pwm > 32768, pwm - 65536, pwm)
        q, goal = np.array([x["position"] for x in e]), np.array([x["goal_position"] for x in e])
        volts = np.convolve([x["input_volts"] for x in e], np.ones(21) / 21, "same")  # 0.1 s mean
        ok = (np.abs(pwm) <= 885) & np.array([bool(x["torque_enable"]) for x in e])
        law = np.clip(d["kp"] * counts_per_rad * (goal - q), -885, 885)
        duty = np.abs(pwm) / 885
        bands = [(0.0, 0.2), (0.2, 0.8), (0.8, 1.01)]
        v = [f"{volts[ok & (duty >= a) & (duty < b)].mean():.2f}" if (ok & (duty >= a) & (duty < b)).any() else "-"
             for a, b in bands]
        print(f"{p.name} kp {d['kp']:3d} {d['trajectory']:15s} |PWM − P law| mean {np.abs(pwm - law)[ok].mean():4.1f} "
              f"(95 % {np.percentile(np.abs(pwm - law)[ok], 95):4.1f}) of mean |PWM| {np.abs(pwm[ok]).mean():5.1f}; "
              f"bus V at duty <0.2 / 0.2–0.8 / >0.8: {' / '.join(v)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA, help="the servo-logs folder")
    ap.add_argument("--only", choices=("xl330", "sts3250", "twin", "probes", "readings"), help="one experiment")
    ap.add_argument("--max-evals", type=int, default=300, help="simulations each fit may run")
    ap.add_argument("--fit", help="comma-separated figures to fit (default per servo, see the doc)")
    ap.add_argument("--starts", type=int, default=1, help="xl330: also fit from N−1 perturbed starts (seeds 1..N−1)")
    ap.add_argument("--split", choices=("both", "up", "down"), default="both",
                    help="xl330: fit kp 100 and hold out kp 400 (up), the other way (down), or both")
    args = ap.parse_args()
    fields = None if args.fit is None else tuple(args.fit.split(","))
    if args.only in (None, "xl330"):
        xl = sorted((args.data / "xl330-m288").glob("*.json"))
        by_kp = {kp: [p for p in xl if read_bench_log(p).kp == kp] for kp in (100.0, 400.0)}
        splits = {"up": ((100.0, 400.0),), "down": ((400.0, 100.0),),
                  "both": ((400.0, 100.0), (100.0, 400.0))}[args.split]
        for fit_kp, check_kp in splits:
            for seed in range(args.starts):
                base = "xl330-m288" if seed == 0 else perturbed_start("xl330-m288", fields or GEARBOX_FIT, seed)
                experiment(f"xl330-m288: fit on kp {fit_kp:g}, held out kp {check_kp:g}"
                           + (f" (start perturbed, seed {seed})" if seed else ""), base,
                           by_kp[fit_kp], by_kp[check_kp], fields or GEARBOX_FIT, args.max_evals)
    if args.only in (None, "sts3250"):
        sts = sorted((args.data / "sts3250-12v").glob("*.json"))
        worst = 0.0
        for held in sts:
            worst = max(worst, experiment(f"sts3250 from sts3215-12v: held out {held.name}", "sts3215-12v",
                                          [p for p in sts if p != held], [held], fields or DEFAULT_FIT, args.max_evals))
        print(f"\nsts3250: worst held-out rotation {worst:.1f} mrad")


    if args.only == "probes":
        probes(args.data)
    if args.only == "readings":
        readings(args.data)
    if args.only in (None, "twin"):
        root = Path(__file__).resolve().parents[1] / "calibration" / "servos"
        twin_cost(root / "xl330-m288-bench.servo.toml", sorted((args.data / "xl330-m288").glob("*.json")))
        twin_cost(root / "sts3250-12v.servo.toml", sorted((args.data / "sts3250-12v").glob("*.json")))


if __name__ == "__main__":
    main()
