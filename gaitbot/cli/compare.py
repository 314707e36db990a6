"""``gaitbot compare TELEMETRY.csv --robot ROBOT``: the reality gap, per joint, and a plot."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compare", help="replay a deploy telemetry log in the twin: per-joint tracking error and a plot",
        description="Replay the commanded angles of a gaitbot deploy telemetry log (from a robot or the "
                    "twin-driven emulator) in the MuJoCo twin of the robot and report, per joint, the RMS "
                    "and max difference between the logged present angles and the twin's, in degrees, "
                    "plus a PNG of both over time.")
    p.add_argument("telemetry", help="the telemetry CSV written by gaitbot deploy")
    p.add_argument("--robot", required=True, metavar="ROBOT", help="the robot file (TOML) the log came from")
    p.add_argument("--calibration", metavar="FILE", help="calibration file (default: beside the robot file)")
    p.add_argument("--out", metavar="PNG", help="where to draw the plot (default: TELEMETRY.compare.png)")
    p.add_argument("--plot", dest="out", help=argparse.SUPPRESS)  # the old spelling, still read
    p.add_argument("--no-plot", action="store_true", help="draw no plot")
    p.add_argument("--pose-s", type=float, metavar="S",
                   help="seconds per pose as played (default: read off the log)")
    p.add_argument("--json", action="store_true", help="print the numbers as JSON instead of a table")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from gaitbot.files import check_writable
    from gaitbot.hil.compare import compare_telemetry, plot_comparison
    from gaitbot.hil.servo_params import load_servo_params
    from gaitbot.robot import load_robot_and_calibration

    t = Path(args.telemetry)
    plot = None if args.no_plot else check_writable(args.out or t.with_name(t.stem + ".compare.png"), "--out")
    cal = load_robot_and_calibration(args.robot, args.calibration)
    params = load_servo_params(args.robot, cal.robot.joint_names)
    res = compare_telemetry(args.telemetry, cal, pose_s=args.pose_s, servo_params=params)
    if plot is not None:
        plot = plot_comparison(res, plot)
    if args.json:
        out = res.to_dict()
        out["plot"] = str(plot) if plot else None
        print(json.dumps(out, indent=2))
    else:
        print(f"{res.t_s.size} rows, pose every {res.pose_s * 1000:.1f} ms, replayed in the twin of "
              f"{cal.robot.name}; error = logged present − twin, degrees")
        print(res.table())
        if plot:
            print(f"plot: {plot}")
    return 0
