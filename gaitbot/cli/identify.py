"""``gaitbot identify --port PORT --robot ROBOT --joint NAME``: fit one servo's response for the twin.

``gaitbot identify --bench SERVO --log LOG.csv ... --mass KG --arm-mass KG --length M``: fit a
servo's physics (kt, R, armature, friction) to logged pendulum-bench runs (``gaitbot.twin.bench``)."""

from __future__ import annotations

import argparse

from gaitbot.cli.bus_args import add_latency_arg, latency_ms


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "identify", help="step one joint (robot held in the air) and fit its servo's gain, speed, time constant",
        description="Hold the robot in the air, legs free. Every servo holds its place; the joint NAME ramps "
                    "to 180°, then takes a few steps (a small one and large ones both ways) while its "
                    "position is logged; torque goes off at the end. The twin (held in the air too) is "
                    "fitted to the log: effective gain (saturation angle), speed limit and time constant, "
                    "written into the robot's servo parameters so later evolution and emulation use them.")
    p.add_argument("--port", metavar="PORT", help="serial port, e.g. /dev/ttyUSB0")
    p.add_argument("--robot", metavar="ROBOT", help="the robot file (TOML)")
    p.add_argument("--joint", metavar="NAME", help="the joint to identify, e.g. fl_hip")
    b = p.add_argument_group("bench identification (no robot, no port)")
    b.add_argument("--bench", metavar="SERVO", help="fit catalog servo SERVO's physics to bench logs instead")
    b.add_argument("--log", action="append", default=[], metavar="LOG.csv",
                   help="a bench log, t,goal_rad,torque_enable,position_rad (repeatable; all on one bench)")
    b.add_argument("--mass", type=float, metavar="KG", help="bench point mass")
    b.add_argument("--arm-mass", type=float, default=0.0, metavar="KG", help="bench arm mass (default 0)")
    b.add_argument("--length", type=float, metavar="M", help="bench arm length")
    b.add_argument("--kp", type=float, metavar="K", help="firmware P gain of the logs (default factory)")
    b.add_argument("--vin", type=float, metavar="V", help="supply voltage of the logs (default the catalog's)")
    b.add_argument("--fit", default=",".join(("kt_nm_per_a", "resistance_ohm", "armature_kg_m2",
                                              "friction_coulomb_nm", "friction_viscous_nm_s_per_rad")),
                   metavar="FIELDS", help="comma-separated figures to fit (default: all five, %(default)s)")
    p.add_argument("--calibration", metavar="FILE", help="calibration file (default: beside the robot file)")
    add_latency_arg(p)
    p.add_argument("--no-write", action="store_true", help="fit and print, but write nothing")
    p.add_argument("--clock", metavar="FILE", help="drive the virtual clock of `gaitbot emulate --robot R --faster` "
                   "(lockstep with the twin-driven emulator; for tests)")
    p.set_defaults(func=run)


def run_bench_fit(args: argparse.Namespace) -> int:
    from gaitbot.errors import GaitbotError
    from gaitbot.twin.bench import Pendulum, fit_bench, read_log_csv

    if not args.log or args.mass is None or args.length is None:
        raise GaitbotError("--bench needs --log LOG.csv (one or more), --mass KG and --length M")
    pendulum = Pendulum(mass_kg=args.mass, arm_mass_kg=args.arm_mass, length_m=args.length)
    logs = [read_log_csv(path, pendulum) for path in args.log]
    fields = [f.strip() for f in args.fit.split(",") if f.strip()]
    print(f"fitting {', '.join(fields)} of {args.bench} to {len(logs)} bench log(s) ...", flush=True)
    fit = fit_bench(args.bench, logs, fields=fields, kp=args.kp, vin_v=args.vin)
    print(fit.summary())
    return 0


def run(args: argparse.Namespace) -> int:
    if args.bench:
        return run_bench_fit(args)
    from gaitbot.errors import GaitbotError
    from gaitbot.hil.identify import fit_servo, run_steps
    from gaitbot.hil.servo_params import load_servo_params, save_servo_params
    from gaitbot.robot import load_robot_and_calibration
    from gaitbot.servo.bus import open_bus, port_loss_guard

    missing = [f"--{n}" for n in ("port", "robot", "joint") if not getattr(args, n)]
    if missing:
        raise GaitbotError(f"identify needs {', '.join(missing)} (or --bench SERVO with bench logs)")
    cal = load_robot_and_calibration(args.robot, args.calibration)
    robot = cal.robot
    js = robot.joint(args.joint)  # a wrong name fails here, listing the joints, before the port opens
    stored = load_servo_params(args.robot, robot.joint_names)
    if not args.no_write:  # the fit goes into the robot file's folder: refuse now, not after the steps
        from gaitbot.files import check_writable
        check_writable(args.robot, "--robot")

    def say(line: str) -> None:
        print(line, flush=True)

    say(f"identify {args.joint} (servo {js.servo_id}) on {robot.name}: keep the robot held in the air")
    def _open():
        return open_bus(args.port, protocol=robot.protocol, baud=robot.baud, servos=robot.servos,
                        latency_ms=latency_ms(args))

    with port_loss_guard(_open, robot.servo_ids):
        bus = _open()
        clock = None
        try:
            kw = {}
            if args.clock:
                from gaitbot.hil.clock import Lockstep, SharedClock

                clock = SharedClock(args.clock)
                ls = Lockstep(clock)
                ls.attach(bus, js.servo_id)
                kw = {"clock": ls.now, "sleep": ls.sleep}
            log = run_steps(bus, cal, args.joint, say=say, **kw)
        finally:
            bus.close()
            if clock is not None:
                clock.close()
    say(f"fitting the twin to {log.t_s.size} samples ...")
    others = {j: p for j, p in stored.items() if j != args.joint}
    fit = fit_servo(log, cal, others=others)
    say(fit.summary(js.servo_model.stall_torque_nm))
    if args.no_write:
        say("not written (--no-write)")
        return 0
    path = save_servo_params(args.robot, robot.joint_names, {args.joint: fit.params},
                             notes={args.joint: f"fit rms {fit.rms_deg:.3f} deg over {log.t_s.size} samples"})
    say(f"written: {path}")
    return 0
