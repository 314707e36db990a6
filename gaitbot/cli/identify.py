"""``gaitbot identify --port PORT --robot ROBOT --joint NAME``: fit one servo's response for the twin.

``gaitbot identify --bench BASE --log LOG ... --out NAME.servo.toml``: fit a servo's physics
(kt, R, armature, friction, the duty → torque knee) to logged pendulum-bench runs, all together,
each at its own gain and load (``gaitbot.twin.bench``); writes a servo file
(``gaitbot.servo.servo_file``) and a PNG of measured against fitted, one panel per log, beside it.
A LOG is a BAM JSON log (it carries its bench, gain and supply) or a bench CSV (with
``--mass --length [--arm-mass --kp --vin]``). ``--check LOG`` replays held-out logs with the
fitted figures (not fitted to; their errors are printed and recorded too)."""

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
    b.add_argument("--bench", metavar="BASE", help="fit the physics of BASE (a catalog servo or a servo file) "
                   "to bench logs instead")
    b.add_argument("--log", action="append", default=[], metavar="LOG",
                   help="a BAM log (.json, read as is: it carries mass, arm_mass, length, kp, vin) or a bench "
                        "CSV t,goal_rad,torque_enable,position_rad (with --mass, --length); repeatable, logs at "
                        "different gains and loads are fitted together")
    b.add_argument("--check", action="append", default=[], metavar="LOG",
                   help="a held-out log: replayed with the fitted figures, not fitted to (repeatable)")
    b.add_argument("--out", metavar="NAME.servo.toml", help="the servo file to write (and NAME.servo.png beside it)")
    b.add_argument("--name", metavar="NAME", help="the servo's name in the file (default from --out)")
    b.add_argument("--mass", type=float, metavar="KG", help="CSV logs: bench point mass")
    b.add_argument("--arm-mass", type=float, default=None, metavar="KG", help="CSV logs: bench arm mass (default 0)")
    b.add_argument("--length", type=float, metavar="M", help="CSV logs: bench arm length")
    b.add_argument("--kp", type=float, metavar="K", help="CSV logs: firmware P gain (default factory)")
    b.add_argument("--vin", type=float, metavar="V", help="CSV logs: supply voltage (default the base's)")
    b.add_argument("--fit", default=None, metavar="FIELDS",
                   help="comma-separated figures to fit (default: kt, R, armature, both frictions, the knee and the "
                        "stiction; add friction_load_ratio,friction_external_weight for BAM's gearbox torque)")
    b.add_argument("--max-evals", type=int, default=None, metavar="N",
                   help="simulations of all logs the fit may run (default 300)")
    p.add_argument("--calibration", metavar="FILE", help="calibration file (default: beside the robot file)")
    add_latency_arg(p)
    p.add_argument("--no-write", action="store_true", help="fit and print, but write nothing")
    p.add_argument("--clock", metavar="FILE", help="drive the virtual clock of `gaitbot emulate --robot R --faster` "
                   "(lockstep with the twin-driven emulator; for tests)")
    p.set_defaults(func=run)


def run_bench_fit(args: argparse.Namespace) -> int:
    import shlex
    import sys
    import time

    from gaitbot.errors import GaitbotError
    from gaitbot.files import check_writable
    from gaitbot.hil.servo_fit import identify_servo, plot_path
    from gaitbot.servo.servo_file import get_servo
    from gaitbot.twin.bench import DEFAULT_FIT, FIT_MAX_EVALS, Pendulum, read_bench_log

    if not args.log:
        raise GaitbotError("--bench needs --log LOG (one or more BAM .json logs or bench CSVs)")
    if args.out:
        check_writable(args.out, "--out")
        check_writable(plot_path(args.out), "--out")
    base = get_servo(args.bench)  # an unknown name: one line listing the catalog
    pendulum = None
    if args.mass is not None or args.length is not None or args.arm_mass is not None:
        if args.mass is None or args.length is None:
            raise GaitbotError("--mass and --length go together (the bench of the CSV logs)")
        pendulum = Pendulum(mass_kg=args.mass, arm_mass_kg=args.arm_mass or 0.0, length_m=args.length)

    def read(path: str):
        if path.lower().endswith(".json"):
            return read_bench_log(path)  # a BAM log carries its own bench
        return read_bench_log(path, pendulum=pendulum, kp=args.kp, vin_v=args.vin)

    logs = [read(p) for p in args.log]
    checks = [read(p) for p in args.check]
    fields = DEFAULT_FIT if args.fit is None else tuple(f.strip() for f in args.fit.split(",") if f.strip())
    max_evals = FIT_MAX_EVALS if args.max_evals is None else args.max_evals
    if max_evals < 2 * (len(fields) + 1):
        raise GaitbotError(f"--max-evals {max_evals}: the fit needs at least {2 * (len(fields) + 1)} for {len(fields)} figures")
    print(f"fitting {', '.join(fields)} of {base.name} to {len(logs)} bench log(s)"
          + (f", {len(checks)} held out" if checks else "") + f" (up to {max_evals} simulations of them) ...", flush=True)
    t0 = time.monotonic()
    shown = [t0]

    def progress(n: int, best: float) -> None:
        if time.monotonic() - shown[0] >= 5.0:
            shown[0] = time.monotonic()
            print(f"... {n} simulations, best {1000 * best:.1f} mrad ({shown[0] - t0:.0f} s)", flush=True)

    command = "gaitbot identify " + " ".join(shlex.quote(a) for a in sys.argv[2:]) if sys.argv[1:2] == ["identify"] else ""
    res = identify_servo(base, logs, checks=checks, fields=fields, max_evals=max_evals, out=args.out,
                         name=args.name, command=command, progress=progress)
    fit = res.fit
    print(fit.summary())
    print("per log, mean absolute error (mrad), base figures -> fitted:")
    for log, b, a in zip(logs, fit.log_mae_initial_rad, fit.log_mae_rad):
        print(f"fitted to {log.path}: {1000 * b:.1f} -> {1000 * a:.1f}")
    for log, b, a in zip(checks, res.check_mae_initial_rad, res.check_mae_rad):
        print(f"held out  {log.path}: {1000 * b:.1f} -> {1000 * a:.1f}")
    if checks:
        print(f"held out: {1000 * sum(res.check_mae_initial_rad) / len(checks):.1f} -> "
              f"{1000 * sum(res.check_mae_rad) / len(checks):.1f} mrad")
    if res.servo_file is not None:
        print(f"written: {res.servo_file} (use it wherever a servo name goes), {res.plot}")
    else:
        print("not written (no --out)")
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
