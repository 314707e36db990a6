"""``gaitbot emulate``: serve emulated servos on a pseudo-terminal until Ctrl-C / SIGTERM.

The first line of stdout is the device path (``/dev/pts/N``), flushed, so a script can read
it and connect::

    gaitbot emulate --servo xl430-w250:1-8 --baud 1000000
"""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("emulate", help="serve emulated servos on a pty (prints its path first)",
                       description="Serve emulated servos on a pseudo-terminal; the first line "
                                   "of output is its path. Ctrl-C stops.")
    p.add_argument("--servo", action="append", required=True, metavar="MODEL:IDS",
                   help="catalog model and ids, e.g. xl430-w250:1-8 or sts3215:11,12 "
                        "(repeatable; one protocol family)")
    p.add_argument("--baud", type=int, default=1_000_000, help="baud rate (default 1000000)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import signal
    import sys
    import threading

    from gaitbot.servo.emulator import EmulatedServo, Emulator
    from gaitbot.servo.emulator.cli_spec import parse_servo_specs

    specs = parse_servo_specs(args.servo)
    protocol = specs[0][1].protocol
    emu = Emulator(protocol, [EmulatedServo(i, m.name) for i, m in specs], baud=args.baud)
    stop = threading.Event()
    old = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    path = emu.start_pty()
    try:
        print(path, flush=True)
        names = ", ".join(f"{i}:{m.name}" for i, m in specs)
        print(f"emulating {len(specs)} {protocol.value} servo(s) at {args.baud} bit/s: {names}; "
              "Ctrl-C stops", file=sys.stderr, flush=True)
        while not stop.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        emu.stop()
        signal.signal(signal.SIGTERM, old)
    return 0
