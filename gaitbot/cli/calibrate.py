"""``gaitbot calibrate --port PORT --robot ROBOT``: find each joint's neutral tick and direction by hand."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "calibrate", help="measure the robot's calibration by hand (torque off) and write it",
        description="Check every servo answers with the robot file's model, turn torque off, ask you to hold "
                    "every leg straight down (neutral ticks) and to swing each joint forward (direction), "
                    "show a summary and write the calibration file atomically. Ctrl-C at any prompt leaves "
                    "no file and no torque on.")
    p.add_argument("--robot", required=True, metavar="ROBOT", help="the robot file (TOML)")
    p.add_argument("--port", required=True, metavar="PORT", help="serial port, e.g. /dev/ttyUSB0")
    p.add_argument("--out", metavar="FILE", help="calibration file to write (default: NAME.calibration.toml "
                   "beside the robot file)")
    p.add_argument("--latency-ms", type=float, default=16.0, metavar="MS",
                   help="USB adapter latency timer the reply timeout allows for (default 16)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gaitbot.deploy.calibrate import calibrate
    from gaitbot.robot import load_robot
    from gaitbot.servo.bus import open_bus

    robot = load_robot(args.robot)
    from gaitbot.files import check_writable

    out = check_writable(args.out or robot.calibration_path(), "--out")
    with open_bus(args.port, protocol=robot.protocol, baud=robot.baud, servos=robot.servos,
                  latency_ms=args.latency_ms) as bus:
        calibrate(bus, robot, out)
    return 0
