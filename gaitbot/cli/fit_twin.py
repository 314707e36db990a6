"""``gaitbot fit-twin TELEMETRY.csv [...] --robot R [--distance M ...] --out FITTED.robot.toml``.

Fits the world factors (friction, mass, servo torque, …) under which the twin, replaying each
deploy log's commands, reproduces the logged present angles and loads (and the distances you
measured with a tape); writes a robot file whose twin is the fitted one (docs/fit.md).
"""

from __future__ import annotations

import argparse

from gaitbot.cli.view_args import add_view_args


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "fit-twin", help="fit the twin's world to deploy telemetry (and measured distances): a fitted robot file",
        description="Replay the commands of gaitbot deploy telemetry logs in the robot's twin and fit, by "
                    "CMA-ES on every core, the world factors (friction, mass, com_x_m, tilt_deg, contact_damping, "
                    "torque, speed, kp, deadband_deg, backlash_deg, latency_s) under which the twin reproduces "
                    "the logged present angles and loads, and the distances the robot walked when given. "
                    "Factors the logs cannot identify keep the robot file's values. Writes a robot file "
                    "whose twin is the fitted one, with where it came from (docs/fit.md).")
    p.add_argument("telemetry", nargs="+", help="deploy telemetry CSVs (gaitbot deploy --telemetry), ≥ 5 s each")
    p.add_argument("--robot", required=True, metavar="ROBOT", help="the robot file the logs were deployed with")
    p.add_argument("--calibration", metavar="FILE", help="its calibration (default: beside the robot file)")
    p.add_argument("--distance", type=float, action="append", default=None, metavar="M",
                   help="how far the robot went in that deploy, metres (a tape, from where it stood at torque on "
                        "to where it stopped); one per log, in order (repeat the flag)")
    p.add_argument("--out", required=True, metavar="FITTED.robot.toml",
                   help="the fitted robot file to write (its calibration is copied beside it)")
    p.add_argument("--factors", metavar="NAME,...",
                   help="the factors to fit (default: friction, mass, tilt_deg, speed, kp, backlash_deg, "
                        "latency_s; docs/fit.md says why)")
    p.add_argument("--evaluations", type=int, default=None, metavar="N",
                   help="most replays CMA-ES may use (default 400)")
    p.add_argument("--workers", type=int, default=None, metavar="N", help="processes (default: one per core)")
    p.add_argument("--seed", type=int, default=0, help="CMA-ES's seed (default 0)")
    p.add_argument("--pose-s", type=float, metavar="S", help="seconds per pose as played (default: read off the log)")
    add_view_args(p, "the fit (logged angles, the twin before and after, the error per generation)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys

    from gaitbot.cli.settings import at_least
    from gaitbot.files import check_writable
    from gaitbot.hil.fit import DEFAULT_EVALUATIONS, check_factor_names, fit_twin, write_fitted
    from gaitbot.view.stream import target_from_args

    out = check_writable(args.out, "--out")
    target = target_from_args(args)
    at_least("--workers", args.workers, 1, "one per core")
    at_least("--evaluations", args.evaluations, 1, str(DEFAULT_EVALUATIONS))
    factors = None
    if args.factors is not None:
        factors = check_factor_names([f.strip() for f in args.factors.split(",") if f.strip()])
    say = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    recording = None
    if target.active:
        from gaitbot.view.fit import FitRecording
        recording = FitRecording(target, args.robot, args.calibration, pose_s=args.pose_s, say=say)
    try:
        res = fit_twin(args.robot, args.telemetry, distances_m=args.distance, calibration_path=args.calibration,
                       factors=factors, evaluations=args.evaluations or DEFAULT_EVALUATIONS, seed=args.seed,
                       workers=args.workers, pose_s=args.pose_s, say=say,
                       on_generation=recording.generation if recording else None)
        path = write_fitted(res, out)
        if recording is not None:
            recording.finish(res)
    finally:
        if recording is not None:
            recording.close()
    print(res.table())
    b, a = res.before, res.after
    print(f"error {b.total:.4g} -> {a.total:.4g}; angles rms {_deg(b.rms_deg)} -> {_deg(a.rms_deg)} deg; "
          f"loads rms {_deg(b.rms_load)} -> {_deg(a.rms_load)}")
    for k, d in enumerate(res.distances_m):
        if d is not None:
            print(f"log {k + 1}: measured {d:.3f} m; twin {b.travelled_m[k]:.3f} m before, "
                  f"{a.travelled_m[k]:.3f} m after")
    print(f"{res.evaluations} replays in {res.wall_s:.0f} s")
    print(f"wrote {path}")
    return 0


def _deg(values) -> str:
    return "/".join(f"{v:.3g}" for v in values)
