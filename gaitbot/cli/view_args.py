"""``--view [ADDRESS]`` and ``--record FILE.rrd``, the same on every command that has them (docs/view.md).

The Rerun SDK is imported by ``gaitbot.view`` only when a command runs (``gaitbot.view.stream``
imports nothing heavy).
"""

from __future__ import annotations

import argparse

from gaitbot.view.stream import DEFAULT_ADDRESS, SPAWN


def add_view_args(p: argparse.ArgumentParser, what: str = "the run") -> None:
    p.add_argument("--view", nargs="?", const=SPAWN, default=None, metavar="ADDRESS",
                   help=f"watch {what} live in the Rerun viewer: spawn one, or connect to one at ADDRESS "
                        f"(HOST:PORT or {DEFAULT_ADDRESS}); docs/view.md")
    p.add_argument("--record", metavar="FILE.rrd",
                   help=f"save {what} as a Rerun recording (open it with `rerun FILE.rrd`); docs/view.md")
