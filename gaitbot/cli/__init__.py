"""The ``gaitbot`` command: a thin layer over the library.

Each subcommand lives in its own module here with two functions::

    def register(sub: argparse._SubParsersAction) -> None   # adds its parser, sets func=run
    def run(args: argparse.Namespace) -> int                # calls the library; returns exit code

Command modules import only ``argparse`` (and this package) at the top and the library
inside ``run``, so ``gaitbot --help`` stays fast. Errors a user can cause are
``GaitbotError``: printed as one line, exit code 2. Ctrl-C exits 130.

A closed standard output (``gaitbot simulate best.json | head -1``) ends the command quietly
with exit code 141, what a shell reports for a Unix tool that SIGPIPE stopped (128 + 13):
no traceback, and nothing more is written. Files being written are left as their atomic
writers leave them (the old file or the new one).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# One line per command module, in the order ``gaitbot --help`` lists them.
COMMANDS = (
    "gaitbot.cli.models",
    "gaitbot.cli.export_mjcf",
    "gaitbot.cli.simulate",
    "gaitbot.cli.evolve",
    "gaitbot.cli.repertoire",
    "gaitbot.cli.adapt",
    "gaitbot.cli.experiment",
    "gaitbot.cli.rerecord",
    "gaitbot.cli.render",
    "gaitbot.cli.report",
    "gaitbot.cli.transfer",
    "gaitbot.cli.check_model",
    "gaitbot.cli.import_robot",
    "gaitbot.cli.calibrate",
    "gaitbot.cli.deploy",
    "gaitbot.cli.emulate",
    "gaitbot.cli.compare",
    "gaitbot.cli.fit_twin",
    "gaitbot.cli.identify",
    "gaitbot.cli.bench_servo",
    "gaitbot.cli.ports",
    "gaitbot.cli.scan",
    "gaitbot.cli.set_id",
    "gaitbot.cli.upload",
    "gaitbot.cli.board",
)


def build_parser() -> argparse.ArgumentParser:
    from gaitbot import __version__

    parser = argparse.ArgumentParser(
        prog="gaitbot",
        description="Evolve gaits in a MuJoCo twin and play them on Dynamixel / Feetech servos.")
    parser.add_argument("--version", action="version", version=f"gaitbot {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        importlib.import_module(name).register(sub)
    return parser


EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, as a shell reports `yes | head -1`'s yes


def main(argv: list[str] | None = None) -> int:
    try:
        try:
            return _main(argv)
        finally:  # also after --help's SystemExit: a pipe closed early fails here, not at exit
            sys.stdout.flush()
    except BrokenPipeError:
        return _stdout_closed()


def _main(argv: list[str] | None) -> int:
    from gaitbot.errors import GaitbotError

    args = build_parser().parse_args(argv)  # --help writes here too
    try:
        return int(args.func(args) or 0)
    except GaitbotError as exc:
        print(f"gaitbot {args.command}: error: {exc}", file=sys.stderr)
        return getattr(exc, "exit_code", 2)  # HardwareFault: 1
    except KeyboardInterrupt:
        print(f"gaitbot {args.command}: interrupted", file=sys.stderr)
        return 130


def _stdout_closed() -> int:
    """The reader of stdout went away: point stdout at /dev/null (so the flush at exit is quiet)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass
    return EXIT_BROKEN_PIPE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
