"""``gaitbot emulate``: serve emulated servos on a pseudo-terminal until Ctrl-C / SIGTERM.

The first line of stdout is the device path (``/dev/pts/N``), flushed, so a script can read
it and connect::

    gaitbot emulate --servo xl430-w250:1-8 --baud 1000000
    gaitbot emulate --robot calibration/thesis-1-xl430.robot.toml   # servos moved by the MuJoCo twin
    gaitbot emulate --robot R --world friction=0.7,mass=1.3,latency_s=0.02   # a robot unlike its twin
"""

from __future__ import annotations

import argparse

from gaitbot.cli.view_args import add_view_args


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("emulate", help="serve emulated servos on a pty (prints its path first)",
                       description="Serve emulated servos on a pseudo-terminal; the first line "
                                   "of output is its path. Ctrl-C stops.")
    p.add_argument("--servo", action="append", metavar="MODEL:IDS",
                   help="catalog model and ids, e.g. xl430-w250:1-8 or sts3215:11,12 "
                        "(repeatable; one protocol family)")
    p.add_argument("--baud", type=int, default=None,
                   help="baud rate (default 1000000, or the robot file's with --robot)")
    p.add_argument("--robot", metavar="ROBOT",
                   help="serve this robot file's servos, moved by its MuJoCo twin in real time")
    p.add_argument("--calibration", metavar="FILE",
                   help="with --robot: how the twin's servos are mounted (default: beside the robot file)")
    p.add_argument("--faster", action="store_true",
                   help="with --robot: a virtual clock that the client advances (lockstep, for tests)")
    p.add_argument("--held", action="store_true",
                   help="with --robot: the robot held in the air (for gaitbot identify)")
    p.add_argument("--trace", metavar="FILE", help="with --robot: write the torso trace CSV on exit")
    p.add_argument("--world", metavar="NAME=VALUE,...",
                   help="with --robot: play a world unlike the twin's, to practise gaitbot fit-twin on: "
                        "friction, mass, com_x_m, tilt_deg, contact_damping, torque, speed, kp, deadband_deg, "
                        "backlash_deg, noise_deg, latency_s (factors ×, or offsets in their unit; docs/fit.md), "
                        "e.g. friction=0.7,mass=1.3,latency_s=0.02 (over the robot file's [world])")
    p.add_argument("--seed", type=int, default=0, help="with --world noise_deg: the noise's seed (default 0)")
    p.add_argument("--blocked", metavar="IDS", help="with --servo: these servos' horns are blocked (position "
                   "frozen, load 100 %% toward the goal while torque is on), e.g. 3 or 1-2")
    add_view_args(p, "with --robot: the twin the servos live in (bodies, joints, load, temperature)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import signal
    import sys
    import threading

    from gaitbot.view.stream import target_from_args
    view = target_from_args(args)  # --record checked writable before any work
    if args.robot:
        if args.servo:
            from gaitbot.errors import GaitbotError
            raise GaitbotError("--servo and --robot: give one; --robot takes its servos from the robot file")
        if args.trace:
            from gaitbot.files import check_writable
            check_writable(args.trace, "--trace")
        from gaitbot.hil import serve_robot
        from gaitbot.world import parse_world

        world = parse_world(args.world) if args.world else None

        if args.baud is not None:
            from gaitbot.errors import GaitbotError
            from gaitbot.robot import load_robot

            for problem in dict.fromkeys(j.servo_model.baud_problem(args.baud) for j in load_robot(args.robot).joints):
                if problem:
                    raise GaitbotError(f"--baud: {problem}")
        watch = None
        if view.active:
            from gaitbot.view.emulate import TwinWatch
            watch = lambda twin: TwinWatch(view, twin)
        return serve_robot(args.robot, calibration=args.calibration, faster=args.faster, held=args.held,
                           baud=args.baud, trace_path=args.trace, world=world, seed=args.seed, watch=watch)
    if not args.servo:
        from gaitbot.errors import GaitbotError
        raise GaitbotError("--servo or --robot: give servos (e.g. --servo xl430-w250:1-8) or a robot file")
    given = [f for f, on in (("--faster", args.faster), ("--held", args.held), ("--calibration", args.calibration),
                             ("--trace", args.trace), ("--world", args.world), ("--record", args.record),
                             ("--view", args.view)) if on]
    if given:  # these move a twin, which only --robot has
        from gaitbot.errors import GaitbotError
        raise GaitbotError(f"{given[0]}: only with --robot (the servos moved by the robot's twin); "
                           f"add --robot ROBOT or leave {given[0]} out")
    args.baud = args.baud or 1_000_000

    from gaitbot.errors import GaitbotError
    from gaitbot.servo.emulator import EmulatedServo, Emulator
    from gaitbot.servo.emulator.cli_spec import parse_ids, parse_servo_specs

    specs = parse_servo_specs(args.servo)
    for problem in dict.fromkeys(m.baud_problem(args.baud) for _, m in specs):
        if problem:
            raise GaitbotError(f"--baud: {problem}")
    protocol = specs[0][1].protocol
    emu = Emulator(protocol, [EmulatedServo(i, m) for i, m in specs], baud=args.baud)
    for sid in parse_ids(args.blocked) if args.blocked else ():
        if sid not in emu.servos:
            raise GaitbotError(f"--blocked: servo {sid} is not emulated; give ids of --servo")
        emu.servos[sid].block()
    stop = threading.Event()
    old = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    path = emu.start_pty()
    code = 0
    try:
        print(path, flush=True)
        names = ", ".join(f"{i}:{m.name}" for i, m in specs)
        print(f"emulating {len(specs)} {protocol.value} servo(s) at {args.baud} bit/s: {names}; "
              "Ctrl-C stops", file=sys.stderr, flush=True)
        while not stop.wait(0.5):
            pass
    except KeyboardInterrupt:
        code = 130  # stopped by Ctrl-C, as every gaitbot command (SIGTERM: 0, a clean stop)
    finally:
        emu.stop()
        signal.signal(signal.SIGTERM, old)
    return code
