"""``gaitbot board --port PORT play|stop|status``: control the firmware board's stored gait."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("board", help="play, stop or ask the status of the gait stored on the firmware board",
                       description="Talk to a board running the gaitbot firmware (firmware/): play or stop "
                                   "its stored gait, or print what it is doing and what it has stored.")
    p.add_argument("action", choices=("play", "stop", "status"), help="what to do")
    p.add_argument("--port", required=True, metavar="PORT", help="the board's serial port, e.g. /dev/ttyACM0")
    p.add_argument("--timeout", type=float, default=1.0, metavar="S", help="seconds to wait for each reply (default 1)")
    p.add_argument("--boot-wait", type=float, default=0.0, metavar="S",
                   help="seconds to wait after opening the port (default 0; an Arduino resets on open: 2 is safe)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gaitbot.board import Board, board_loss_guard

    def _open():
        return Board(args.port, timeout_s=args.timeout, boot_wait_s=args.boot_wait)

    with board_loss_guard(_open), _open() as board:
        hello = board.hello()
        if args.action == "play":
            board.play()
        elif args.action == "stop":
            board.stop()
        status = board.status()
        print(f"{hello.board} firmware {hello.firmware}: {status.describe()}")
        if args.action == "status" and status.stored != "ok":
            return 1
    return 0
