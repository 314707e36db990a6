"""``gaitbot scan --port PORT``: find every servo over the protocols and common baud rates."""

from __future__ import annotations

import argparse

from gaitbot.cli.bus_args import add_latency_arg, latency_ms


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("scan", help="find every servo on a port (all protocols, common bauds)",
                       description="Find every servo on PORT over Dynamixel 2.0, 1.0 and Feetech "
                                   "at common baud rates; prints id, model, firmware, baud.")
    p.add_argument("--port", required=True, help="serial device, e.g. /dev/ttyUSB0 or /dev/pts/3")
    p.add_argument("--protocol", action="append", choices=["dynamixel2", "dynamixel1", "feetech"],
                   help="only this protocol (repeatable; default all)")
    p.add_argument("--baud", action="append", type=int,
                   help="only this baud rate (repeatable; default: every common rate of each protocol, "
                        "each named as it is scanned)")
    p.add_argument("--ids", default="0-252", help="ids to try (default 0-252), e.g. 1-20")
    add_latency_arg(p)  # scan's default: the adapter's own timer where it can be read (servo.scan)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys

    from gaitbot.servo.emulator.cli_spec import parse_ids
    from gaitbot.servo.scan import find_servos

    found = find_servos(args.port, protocols=args.protocol or ("dynamixel2", "dynamixel1", "feetech"),
                        bauds=args.baud, ids=parse_ids(args.ids),
                        latency_ms=None if args.latency_ms is None else latency_ms(args),
                        progress=lambda line: print(line, file=sys.stderr, flush=True))
    if not found:
        print(f"no servos answered on {args.port}; check power, cabling, ids and baud rates",
              file=sys.stderr)
        return 1
    print(f"{'id':>3}  {'model':<12} {'number':>6}  {'firmware':>8}  {'baud':>8}  protocol")
    for f in found:
        fw = "?" if f.firmware is None else str(f.firmware)
        print(f"{f.servo_id:>3}  {f.model or 'unknown':<12} {f.model_number:>6}  {fw:>8}  "
              f"{f.baud:>8}  {f.protocol.value}")
    return 0
