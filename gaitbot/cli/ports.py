"""``gaitbot ports``: list serial ports with their USB descriptions."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("ports", help="list serial ports and their USB descriptions",
                       description="List serial ports (pyserial's list_ports) with their USB "
                                   "descriptions and, for FTDI adapters, the latency timer.")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gaitbot.servo.scan import latency_timer_ms, list_ports

    ports = list_ports()
    if not ports:
        print("no serial ports found; plug in the USB adapter (emulated servos: gaitbot emulate)")
        return 0
    for device, description, hwid in ports:
        latency = latency_timer_ms(device)
        extra = f"  latency timer {latency} ms" if latency is not None else ""
        print(f"{device}  {description}  [{hwid}]{extra}")
    return 0
