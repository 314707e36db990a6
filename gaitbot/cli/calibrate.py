"""``gaitbot calibrate --port PORT --robot ROBOT``: find each joint's neutral tick and direction by hand."""

from __future__ import annotations

import argparse

from gaitbot.cli.bus_args import add_latency_arg, latency_ms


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
    add_latency_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gaitbot.deploy.calibrate import calibrate
    from gaitbot.robot import load_robot
    from gaitbot.servo.bus import open_bus, port_loss_guard

    robot = load_robot(args.robot)
    from gaitbot.files import check_writable

    out = check_writable(args.out or robot.calibration_path(), "--out")

    def _open():
        return open_bus(args.port, protocol=robot.protocol, baud=robot.baud, servos=robot.servos,
                        latency_ms=latency_ms(args))

    with port_loss_guard(_open, robot.servo_ids), _open() as bus:
        calibrate(bus, robot, out)
    return 0
