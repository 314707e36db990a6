"""``gaitbot check-model FILE``: what is wrong with a body description, computed in the twin."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "check-model", help="report what is wrong with a model file (overlapping legs, short legs, weak servos)",
        description="Check a body description in the twin: legs that overlap standing or can swing into "
                    "each other, a leg that cannot reach the floor, a body that tips over, a servo too "
                    "weak to hold the body up standing straight or on bent legs. Exit 0: no errors "
                    "(warnings allowed); 1: errors found; 2: the file itself is malformed.")
    p.add_argument("model", metavar="FILE", help="a .toml body description, a robot file (NAME.robot.toml: its "
                                                 "body) or a built-in model name")
    p.add_argument("--bend", type=float, default=30.0, metavar="DEG",
                   help="fold of the bent stance: first joint DEG forward, the rest zigzag (default 30)")
    p.add_argument("--json", action="store_true", help="print the full report as JSON")
    p.add_argument("--gait", metavar="GAIT", default=None,
                   help="also play this gait file in the twin and say whether the robot's protections would "
                        "stop it (stall, overload) or it ends flipped; with a robot file: as deploy plays it "
                        "there (docs/hardware.md, Protections)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import json

    from gaitbot.robot import model_given
    from gaitbot.twin.check import check_model
    from gaitbot.twin.morphology import is_imported, load_model

    morph = load_model(model_given(args.model))
    report = check_model(morph, bend_deg=args.bend)
    if args.json:
        print(json.dumps(report.to_dict(), indent=2))
        return 0 if report.ok else 1
    parts = f"imported body, {morph.n_bodies} links" if is_imported(morph) else f"{len(morph.legs)} legs"
    print(f"model {morph.name}: {parts}, {morph.n_joints} joints, {morph.mass_kg:.3f} kg, servo {morph.servo}")
    for label, st in report.stances.items():
        print(f"  stance {label}: torso at {st['height_m']:.3f} m, highest servo load "
              f"{st['max_load'] * 100:.0f}% of stall{', torso on the floor' if st['torso_on_floor'] else ''}")
    for f in report.findings:
        print(f"{f.level}: {f.code}: {f.message}")
    n_err, n_warn = len(report.errors), len(report.findings) - len(report.errors)
    print(f"{'OK' if report.ok else 'FAILED'}: {n_err} error(s), {n_warn} warning(s)")
    if args.gait is not None:
        from gaitbot.cli.twin_check import protection_line
        print(protection_line(args.gait, robot_path=args.model if args.model.endswith(".robot.toml") else None))
    if report.ok:
        given = "--robot" if args.model.endswith(".robot.toml") else "--model"
        print(f"next: gaitbot evolve {given} {args.model} --generations 40 --out runs/{morph.name}")
    return 0 if report.ok else 1

