"""Options every command that opens a servo bus shares, defined once (imports only argparse).

``add_latency_arg(p)`` adds ``--latency-ms``; ``latency_ms(args)`` returns it checked (one
line naming the flag and the fix, exit 2) or the one default,
``gaitbot.servo.catalog.DEFAULT_LATENCY_MS``.
"""

from __future__ import annotations

import argparse


def add_latency_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--latency-ms", type=float, default=None, metavar="MS",
                   help="USB adapter latency timer the reply timeout allows for (default 16, FTDI's "
                        "default; set the adapter to 1 ms and pass 1 for fast replies)")


def latency_ms(args: argparse.Namespace) -> float:
    """``--latency-ms`` checked, or the default."""
    import math

    from gaitbot.errors import GaitbotError
    from gaitbot.servo.catalog import DEFAULT_LATENCY_MS, MAX_LATENCY_MS

    value = args.latency_ms
    if value is None:
        return DEFAULT_LATENCY_MS
    if not math.isfinite(value) or not 0 <= value <= MAX_LATENCY_MS:
        raise GaitbotError(f"--latency-ms: {value:g} is not a latency timer in ms; give 0..{MAX_LATENCY_MS:g} "
                           f"(16 for an FTDI adapter at its default, 1 after setting its latency timer to 1)")
    return value
