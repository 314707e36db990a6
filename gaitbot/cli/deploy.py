"""``gaitbot deploy GAIT --port PORT --robot ROBOT``: play a gait on real servos, safely, on time."""

from __future__ import annotations

import argparse

from gaitbot.cli.bus_args import add_latency_arg, latency_ms
from gaitbot.cli.view_args import add_view_args


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "deploy", help="play a gait on the robot's servos (ramp, absolute schedule, telemetry, safe stop)",
        description="Check the gait against the robot and its calibration, ping every servo, check model, "
                    "voltage and temperature, ramp slowly to the first pose, play the poses on an absolute "
                    "schedule and stop safely (standing pose, then torque off) on the end, Ctrl-C, a servo "
                    "error, a silent servo or a lost port.")
    p.add_argument("gait", help="a gait file (gaitbot.gait/1 JSON), e.g. runs/x/best.json")
    p.add_argument("--robot", required=True, metavar="ROBOT", help="the robot file (TOML), e.g. "
                   "calibration/thesis-1-xl430.robot.toml")
    p.add_argument("--port", metavar="PORT", help="serial port, e.g. /dev/ttyUSB0 (required unless --dry-run)")
    p.add_argument("--calibration", metavar="FILE", help="calibration file (default: NAME.calibration.toml "
                   "beside the robot file)")
    n = p.add_mutually_exclusive_group()
    n.add_argument("--cycles", type=int, metavar="N", help="whole cycles to play (default 10)")
    n.add_argument("--duration", type=float, metavar="S", help="seconds to play instead of --cycles")
    p.add_argument("--tempo", type=float, default=1.0, metavar="F",
                   help="speed factor: pose switch every pose_s / F seconds (default 1)")
    p.add_argument("--on-exit", choices=("relax", "hold"), default="relax",
                   help="after a normal end or Ctrl-C: relax = torque off (default), hold = keep standing "
                        "(after a servo fault torque is always turned off)")
    t = p.add_mutually_exclusive_group()
    t.add_argument("--telemetry", metavar="FILE",
                   help="telemetry CSV (default: GAIT_STEM.telemetry-UTCTIME.csv beside the gait file)")
    t.add_argument("--no-telemetry", action="store_true", help="write no telemetry")
    add_latency_arg(p)
    p.add_argument("--no-realtime", action="store_true",
                   help="do not ask the OS for real-time (SCHED_FIFO) scheduling of the play loop")
    p.add_argument("--dry-run", action="store_true", help="print the schedule and the ticks; open no port")
    p.add_argument("--force", action="store_true",
                   help="overwrite an existing --telemetry FILE, and play a schedule beyond the limits "
                        "(docs/hardware.md) or a gait the robot's twin predicts would trip a protection or "
                        "end flipped, with a warning")
    p.add_argument("--no-twin-check", action="store_true",
                   help="do not replay the gait in the robot's twin first (a bench test of the bus with a "
                        "synthetic gait; the protections on the bus still stop a stall, an overload or a fault)")
    add_view_args(p, "the play (commanded and present joints, load, the twin's ghost, faults)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys

    from gaitbot.cli.twin_check import check_in_twin
    from gaitbot.deploy.plan import format_plan
    from gaitbot.deploy.session import deploy, prepare
    from gaitbot.errors import GaitbotError
    from gaitbot.gait_transfer import transfer_lines

    p = prepare(args.gait, args.robot, calibration_path=args.calibration, tempo=args.tempo,
                cycles=args.cycles, duration_s=args.duration, force=args.force)
    for warning in p.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    # the twin's promise, with the plan (stdout: a plan, not an error; see docs/transfer.md)
    transfer_line, transfer_warning = transfer_lines(args.gait)
    transfer_text = transfer_line + (f"\nwarning: {transfer_warning}" if transfer_warning else "")

    def twin_check(say) -> None:  # before anything moves (docs/hardware.md "Protections")
        if args.no_twin_check:
            return
        check_in_twin(p.gait, p.calibration, robot_path=args.robot, switches=p.schedule.n_switches,
                      period_s=p.schedule.period_s, force=args.force, say=say, dry_run=args.dry_run)

    if args.dry_run:
        print(format_plan(p))
        print(transfer_text)
        twin_check(print)
        print(f"next: gaitbot deploy {args.gait} --robot {args.robot} --port PORT   (`gaitbot ports` lists them)")
        return 0
    if not args.port:
        raise GaitbotError("--port: missing; give the servo adapter's port (e.g. /dev/ttyUSB0; "
                           "`gaitbot ports` lists them) or use --dry-run")
    telemetry = _telemetry_path(args)
    from gaitbot.view.stream import target_from_args
    view = target_from_args(args)  # --record checked writable before any work
    twin_check(lambda line: print(line, file=sys.stderr if line.startswith("warning") else sys.stdout))
    recorder = None
    if view.active:  # a logging process, started (and the twin's ghost replayed) before any servo moves
        from gaitbot.view.recorder import DeployRecorder
        recorder = DeployRecorder(view, gait_path=args.gait, robot_path=args.robot, schedule=p.schedule,
                                  joints=p.robot.joint_names)
    live = []  # the live progress line is on screen (unterminated)

    def say(line: str) -> None:
        if live:
            live.clear()
            print()
        print(line, flush=True)
        if recorder is not None:
            recorder.text(line, "WARN" if line.startswith("warning") else "INFO")

    say(transfer_text)
    say(f"deploy: {p.gait.n_poses}-pose gait on {p.robot.name} at {args.port}, "
        f"{p.schedule.n_switches} switches every {p.schedule.period_s * 1000:.1f} ms")
    def progress(line: str) -> None:  # one live line, rewritten in place (a terminal only)
        live[:] = [line]
        print(f"\r{line}\033[K", end="", flush=True)

    try:
        result = deploy(p, args.port, on_exit=args.on_exit, telemetry_path=telemetry, latency_ms=latency_ms(args),
                        say=say, realtime=not args.no_realtime, progress=progress if sys.stdout.isatty() else None,
                        on_row=recorder.row if recorder is not None else None)
    finally:
        if recorder is not None and sys.exc_info()[0] is not None:
            recorder.text(f"stopped: {sys.exc_info()[1]}", "ERROR")
            recorder.close()
    if live:
        live.clear()
        print()
    return _report(args, result, telemetry, recorder, view, say)


def _telemetry_path(args: argparse.Namespace):
    """The telemetry CSV path (None with --no-telemetry), checked writable and not clobbered without --force."""
    import os

    from gaitbot.deploy.session import default_telemetry_path
    from gaitbot.errors import GaitbotError

    telemetry = None if args.no_telemetry else (args.telemetry or default_telemetry_path(args.gait))
    if telemetry is not None:
        from gaitbot.files import check_writable
        check_writable(telemetry, "--telemetry")
    if args.telemetry and os.path.exists(args.telemetry) and not args.force:
        raise GaitbotError(f"--telemetry: {args.telemetry} exists; give a new file name, or --force to overwrite it")
    return telemetry


def _report(args: argparse.Namespace, result, telemetry, recorder, view, say) -> int:
    """Say the play's timing, telemetry, notes, recording and stop line; return the exit code."""
    import sys

    from gaitbot.deploy.stop import FINISHED, INTERRUPTED

    errs = result.switch_errors_s * 1000
    if errs.size:
        import numpy as np

        say(f"pose switches: {errs.size}, timing error p50 {np.percentile(errs, 50):.3f} ms, "
            f"p99 {np.percentile(errs, 99):.3f} ms, max {errs.max():.3f} ms")
    if telemetry is not None:
        say(f"telemetry: {result.telemetry_rows} rows in {telemetry}" if result.telemetry_rows
            else "telemetry: none written (no row was logged)")
    for note in result.notes:
        say(f"note: {note}")
    if recorder is not None:
        dropped = recorder.finish(result)
        print(f"recording: {recorder.rows} rows" + (f" ({dropped} dropped: the recorder fell behind)" if dropped else "")
              + (f" in {view.record}" if view.record else ""), flush=True)
    line = f"stopped: {result.reason}: {result.message}; {'stood, ' if result.stood else ''}{result.torque_state}"
    if result.reason == FINISHED:
        say(line)
        if result.telemetry_rows:
            say(f"next: gaitbot compare {telemetry} --robot {args.robot}   (the twin against this play, per joint)")
        return 0
    print(f"gaitbot deploy: {line}", file=sys.stderr)
    return 130 if result.reason == INTERRUPTED else 1
