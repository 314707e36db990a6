"""``gaitbot bench-servo SERVO --goal GOAL.csv ...``: a servo on a virtual one-joint pendulum bench."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    from gaitbot.servo.catalog import BAM_M1, SERVO_MODELS  # plain data, no numpy

    p = sub.add_parser("bench-servo", help="play a goal trajectory on a virtual one-joint servo test bench",
                       description="Play GOAL.csv (t,goal_rad,torque_enable) on a pendulum bench like "
                                   "BAM's: a point mass on an arm, hinge horizontal, angle 0 hanging down, "
                                   "positive counter-clockwise. The joint is the twin's (same MuJoCo build, "
                                   "same servo law); writes t,position_rad at the goal rows' times.")
    p.add_argument("servo", help="a catalog servo (e.g. sts3215, xl330-m288, xl-320) or a NAME.servo.toml "
                   "servo file (gaitbot identify --bench)")
    p.add_argument("--goal", required=True, metavar="GOAL.csv", help="header t,goal_rad,torque_enable")
    p.add_argument("--mass", required=True, type=float, metavar="KG", help="point mass at the arm's end")
    p.add_argument("--arm-mass", type=float, default=0.0, metavar="KG",
                   help="the arm's own mass, a rod (default 0, as gaitbot identify --bench)")
    p.add_argument("--length", required=True, type=float, metavar="M", help="hinge to point mass")
    p.add_argument("--kp", type=float, default=None, metavar="K",
                   help="firmware P gain (register units; default the servo's factory value)")
    p.add_argument("--vin", type=float, default=None, metavar="V",
                   help="supply voltage (default the voltage the catalog's figures were identified at)")
    p.add_argument("--servo-model", choices=SERVO_MODELS, default=BAM_M1,
                   help="bam-m1: the servo as measured (default); datasheet-v1: the thesis twin's servo")
    p.add_argument("--out", required=True, metavar="OUT.csv", help="where to write t,position_rad")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gaitbot.files import check_writable
    from gaitbot.servo.servo_file import get_servo
    from gaitbot.twin.bench import Pendulum, read_goal_csv, run_bench, write_positions_csv

    check_writable(args.out, "--out")
    servo = get_servo(args.servo)  # an unknown name or a bad servo file: one line
    pendulum = Pendulum(mass_kg=args.mass, arm_mass_kg=args.arm_mass, length_m=args.length)
    goals = read_goal_csv(args.goal)
    q = run_bench(servo, goals, pendulum, servo_model=args.servo_model, kp=args.kp, vin_v=args.vin)
    out = write_positions_csv(args.out, goals.t_s, q)
    print(f"{servo.name} ({args.servo_model}) on a {args.mass:g} kg + {args.arm_mass:g} kg arm of {args.length:g} m: "
          f"{goals.t_s.size} positions -> {out}")
    return 0
