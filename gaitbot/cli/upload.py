"""``gaitbot upload GAIT --port PORT --robot ROBOT``: store a gait on the firmware board.

The gait goes through the robot's calibration into ticks on the PC, is uploaded in chunks,
committed to the board's EEPROM and verified with ``status``; the board then plays it by
itself at every power-on. The previous gait stays in force until the commit succeeds.
"""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "upload", help="convert a gait to ticks and store it on the firmware board (plays at power-on)",
        description="Convert the gait through the robot's calibration into goal ticks, upload the table to "
                    "the gaitbot firmware (firmware/), commit it to EEPROM and verify it. The board keeps its "
                    "previous gait until the commit succeeds.")
    p.add_argument("gait", help="a gait file (gaitbot.gait/1 JSON)")
    p.add_argument("--port", metavar="PORT", help="the board's serial port, e.g. /dev/ttyACM0 (required unless "
                   "--dry-run)")
    p.add_argument("--robot", required=True, metavar="ROBOT", help="the robot file (TOML)")
    p.add_argument("--calibration", metavar="FILE",
                   help="calibration file (default: NAME.calibration.toml beside the robot file)")
    p.add_argument("--ramp-ms", type=int, default=None, metavar="MS",
                   help="on play, move from the present pose to pose 0 over MS ms (default 1000; 0: none; "
                        "the board skips the ramp when a servo does not answer its read)")
    p.add_argument("--play", action="store_true", help="start playing right after the upload")
    p.add_argument("--timeout", type=float, default=1.0, metavar="S", help="seconds to wait for each reply (default 1)")
    p.add_argument("--boot-wait", type=float, default=0.0, metavar="S",
                   help="seconds to wait after opening the port (default 0; an Arduino resets on open: 2 is safe)")
    p.add_argument("--dry-run", action="store_true", help="print the gait table; open no port")
    p.add_argument("--force", action="store_true",
                   help="upload a gait the robot's twin predicts would trip a protection or end flipped, "
                        "with a warning")
    p.add_argument("--no-twin-check", action="store_true",
                   help="do not replay the gait in the robot's twin first (a bench test with a synthetic gait; "
                        "the board's fault watch still stops a stall, an overload or a silent servo)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:

    from gaitbot.board import DEFAULT_RAMP_MS, Board, board_loss_guard, table_from_calibration
    from gaitbot.gait import Gait
    from gaitbot.gait_transfer import transfer_lines
    from gaitbot.robot import load_robot_and_calibration

    gait = Gait.load(args.gait)
    cal = load_robot_and_calibration(args.robot, args.calibration)
    table = table_from_calibration(gait, cal, ramp_ms=DEFAULT_RAMP_MS if args.ramp_ms is None else args.ramp_ms)
    print(f"gait table: {table.n_joints} servos {list(table.servo_ids)} × {table.n_poses} poses of "
          f"{table.pose_ms} ms, ramp {table.ramp_ms} ms, {len(table.to_bytes())} bytes, protocol {table.protocol}, "
          f"{table.baud} bit/s")
    transfer_line, transfer_warning = transfer_lines(args.gait)
    print(transfer_line)
    if transfer_warning:
        print(f"warning: {transfer_warning}")  # with the table (stdout), not an error
    from gaitbot.cli.twin_check import check_in_twin
    from gaitbot.deploy.schedule import DEFAULT_CYCLES

    # the board loops the gait; the twin checks as many cycles as a deploy plays by default
    if not args.no_twin_check:
        check_in_twin(gait, cal, robot_path=args.robot, switches=DEFAULT_CYCLES * gait.n_poses,
                      period_s=table.pose_ms / 1000.0, force=args.force, say=print, dry_run=args.dry_run)
    if args.dry_run:
        for p, row in enumerate(table.ticks):
            print(f"  pose {p}: {' '.join(str(t) for t in row)}")
        return 0
    if not args.port:
        from gaitbot.errors import GaitbotError

        raise GaitbotError("--port: missing; give the board's serial port (e.g. /dev/ttyACM0; `gaitbot ports` "
                           "lists them) or use --dry-run")
    def _open():
        return Board(args.port, timeout_s=args.timeout, boot_wait_s=args.boot_wait)

    with board_loss_guard(_open), _open() as board:
        hello = board.hello()
        print(f"board: {hello.board}, firmware {hello.firmware}")

        def progress(sent: int, total: int) -> None:
            print(f"\ruploading {sent}/{total} bytes", end="", flush=True)

        status = board.upload(table, progress=progress)
        print()
        print(f"committed: {status.describe()}")
        # the servos set as deploy sets them: their own limits the soft limits, their P gain the twin's
        from gaitbot.board.table import servo_settings

        writes = servo_settings(cal)
        board.stop()  # servo writes only while idle
        for _, address, size, values in writes:
            board.servo_write(address, size, values)
        names = sorted({name for name, *_ in writes} - {"torque_enable", "eeprom_lock"})
        print(f"servos: {', '.join(names)} written through the board to every servo (torque off)")
        if args.play:
            board.play()
            print("playing")
    return 0
