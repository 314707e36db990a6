"""``python -m gaitbot.hil ROBOT [--calibration FILE] [--faster] ...``: ``serve_robot`` from a shell.

The same as ``gaitbot emulate --robot ROBOT`` once that flag is wired in; kept for tests and scripts.
"""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m gaitbot.hil",
                                description="Serve a robot's servos, moved by its MuJoCo twin, on a pty.")
    p.add_argument("robot", help="the robot file (TOML)")
    p.add_argument("--calibration", metavar="FILE", help="how the twin's servos are mounted (default: beside the robot)")
    p.add_argument("--faster", action="store_true", help="virtual clock the client advances (lockstep)")
    p.add_argument("--clock", metavar="FILE", help="the virtual clock's file (with --faster)")
    p.add_argument("--held", action="store_true", help="robot held in the air (for gaitbot identify)")
    p.add_argument("--baud", type=int, help="bit/s (default: the robot file's)")
    p.add_argument("--trace", metavar="FILE", help="write the torso trace CSV here on exit")
    p.add_argument("--world", metavar="NAME=VALUE,...", help="a hidden world (gaitbot.world's factors)")
    args = p.parse_args(argv)
    from gaitbot.errors import GaitbotError
    from gaitbot.hil.serve import serve_robot

    try:
        from gaitbot.world import parse_world

        world = parse_world(args.world) if args.world else None
        return serve_robot(args.robot, calibration=args.calibration, faster=args.faster, clock_path=args.clock,
                           held=args.held, baud=args.baud, trace_path=args.trace, world=world)
    except GaitbotError as exc:
        print(f"gaitbot emulate: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
