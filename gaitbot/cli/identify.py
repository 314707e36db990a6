"""``gaitbot identify --port PORT --robot ROBOT --joint NAME``: fit one servo's response for the twin."""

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
    p.add_argument("--port", required=True, metavar="PORT", help="serial port, e.g. /dev/ttyUSB0")
    p.add_argument("--robot", required=True, metavar="ROBOT", help="the robot file (TOML)")
    p.add_argument("--joint", required=True, metavar="NAME", help="the joint to identify, e.g. fl_hip")
    p.add_argument("--calibration", metavar="FILE", help="calibration file (default: beside the robot file)")
    add_latency_arg(p)
    p.add_argument("--no-write", action="store_true", help="fit and print, but write nothing")
    p.add_argument("--clock", metavar="FILE", help="drive the virtual clock of `gaitbot emulate --robot R --faster` "
                   "(lockstep with the twin-driven emulator; for tests)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gaitbot.hil.identify import fit_servo, run_steps
    from gaitbot.hil.servo_params import load_servo_params, save_servo_params
    from gaitbot.robot import load_robot_and_calibration
    from gaitbot.servo.bus import open_bus, port_loss_guard

    cal = load_robot_and_calibration(args.robot, args.calibration)
    robot = cal.robot
    js = robot.joint(args.joint)  # a wrong name fails here, listing the joints, before the port opens
    stored = load_servo_params(args.robot, robot.joint_names)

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
