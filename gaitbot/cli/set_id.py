"""``gaitbot set-id --port PORT --from 1 --to 7``: give a servo a new id (every servo ships as id 1)."""

from __future__ import annotations

import argparse

from gaitbot.cli.bus_args import add_latency_arg, latency_ms


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("set-id", help="give a servo a new id (connect one servo at a time)",
                       description="Give the servo at id FROM the id TO: refuses if TO already answers, turns "
                                   "torque off, writes the ID register (Feetech: with the EEPROM unlocked) and "
                                   "pings the new id. Connect one new servo at a time: every servo ships as id 1.")
    p.add_argument("--port", required=True, help="serial device, e.g. /dev/ttyUSB0")
    p.add_argument("--from", dest="old", type=int, default=1, metavar="ID", help="the servo's id now (default 1)")
    p.add_argument("--to", dest="new", type=int, required=True, metavar="ID", help="the id it gets")
    p.add_argument("--protocol", choices=["dynamixel2", "dynamixel1", "feetech"], default="dynamixel2",
                   help="the servo's protocol (default dynamixel2)")
    p.add_argument("--baud", type=int, default=None,
                   help="the servo's baud rate (default: each factory rate of the protocol's servos in turn, "
                        "e.g. 57600 then 1000000 for dynamixel2: Dynamixel X ship at 57600, XL-320 at 1000000)")
    add_latency_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys

    from gaitbot.errors import GaitbotError
    from gaitbot.servo.bus import MAX_ID, open_bus, port_loss_guard
    from gaitbot.servo.catalog import factory_bauds
    from gaitbot.servo.scan import factory_baud_of, set_id

    for flag, value in (("--from", args.old), ("--to", args.new)):
        if not 0 <= value <= MAX_ID:
            raise GaitbotError(f"{flag}: {value} is not a servo id; give 0..{MAX_ID}")

    baud = args.baud
    if baud is None:  # a new servo: at its factory rate
        baud = factory_baud_of(args.port, args.protocol, args.old, latency_ms=latency_ms(args),
                               progress=lambda line: print(line, file=sys.stderr, flush=True))
        if baud is None:
            rates = ", ".join(map(str, factory_bauds(args.protocol)))
            raise GaitbotError(f"--from: no servo answers at id {args.old} at the factory rates of {args.protocol} "
                               f"({rates} bit/s); connect only that servo and check power and protocol, or give "
                               "--baud (`gaitbot scan --port PORT` finds it)")

    def _open():
        return open_bus(args.port, protocol=args.protocol, baud=baud, latency_ms=latency_ms(args))

    with port_loss_guard(_open, [args.old, args.new]), _open() as bus:
        name = set_id(bus, args.old, args.new)
    print(f"servo {args.old} ({name}) is now id {args.new}, at {baud} bit/s; torque off")
    return 0
