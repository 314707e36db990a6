"""Open a recording: to a file (``--record FILE.rrd``), a spawned viewer (``--view``) or a
viewer elsewhere (``--view ADDRESS``), or several at once.

Decisions: ``--view`` without a display (no ``DISPLAY`` / ``WAYLAND_DISPLAY`` on Linux) is not
an error: the command says so in one line and runs on (recording, if asked), because the run
is what the person came for. ``--record`` is checked writable before any work
(``check_record``) and the file is written by Rerun as the run goes (a crash leaves a file
Rerun still reads up to its last complete message).
"""

from __future__ import annotations

import os
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from gaitbot.errors import GaitbotError

#: The viewer's default gRPC address (what ``rerun`` listens on when started by hand).
DEFAULT_ADDRESS = "rerun+http://127.0.0.1:9876/proxy"
#: ``--view`` without an address: spawn a viewer here.
SPAWN = "spawn"


@dataclass(frozen=True)
class Target:
    """Where a recording goes: ``record`` (a .rrd path or None) and ``view`` (None, ``SPAWN``, or an address)."""

    record: Path | None = None
    view: str | None = None

    @property
    def active(self) -> bool:
        return self.record is not None or self.view is not None


def target_from_args(args) -> Target:
    """The checked target of ``--view``/``--record``; ``--record`` checked writable (one line, exit 2)."""
    record = getattr(args, "record", None)
    view = getattr(args, "view", None)
    if record is not None:
        record = check_record(record)
    if view is not None and view != SPAWN:
        view = address(view)
    return without_unviewable(Target(record=record, view=view))


def check_record(path: str | os.PathLike) -> Path:
    """``--record``'s path: ends in .rrd, its folder writable (made if missing)."""
    from gaitbot.files import check_writable

    p = Path(path)
    if p.suffix != ".rrd":
        raise GaitbotError(f"--record: {p} does not end in .rrd; give a file name like run.rrd")
    check_writable(p, "--record")
    return p


def address(text: str) -> str:
    """``HOST:PORT`` or a full ``rerun+http://…/proxy`` URL → the gRPC URL the SDK connects to."""
    text = text.strip()
    if "://" in text:
        if not text.startswith(("rerun://", "rerun+http://", "rerun+https://")):
            raise GaitbotError(f"--view: {text!r} is not a Rerun address; give HOST:PORT or {DEFAULT_ADDRESS}")
        return text
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit():
        raise GaitbotError(f"--view: {text!r} is not HOST:PORT (e.g. 127.0.0.1:9876) nor a Rerun URL")
    return f"rerun+http://{host}:{port}/proxy"


def display_problem() -> str | None:
    """Why a viewer cannot be spawned here (no display), or None."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "no display here (DISPLAY is not set)"
    return None


def viewer_executable() -> str | None:
    """The ``rerun`` viewer beside this Python (the venv's), else on PATH."""
    beside = Path(sys.executable).parent / "rerun"
    return str(beside) if beside.exists() else shutil.which("rerun")


def without_unviewable(target: Target, say: Callable[[str], None] | None = None) -> Target:
    """``target`` less a ``--view`` that cannot spawn here (no display, no viewer): one line says why."""
    if target.view != SPAWN:
        return target
    problem = display_problem()
    if problem is None and viewer_executable() is None:
        problem = "the `rerun` viewer is not installed (bash scripts/install.sh installs it)"
    if problem is None:
        return target
    say = say or (lambda line: print(line, file=sys.stderr, flush=True))
    say(f"--view: {problem}; not viewing. Record with --record FILE.rrd and open it with "
        f"`rerun FILE.rrd` where there is a display, or run `rerun` there and pass --view HOST:9876")
    return Target(record=target.record, view=None)


def open_stream(target: Target, application: str, *, blueprint=None,
                say: Callable[[str], None] | None = None):
    """A ``rerun.RecordingStream`` sending to the target's file and viewer; None when there is neither
    (``--view`` here without a display and no ``--record``: ``say`` gets the one line why)."""
    import rerun as rr

    sinks = []
    if target.record is not None:
        target.record.parent.mkdir(parents=True, exist_ok=True)
        sinks.append(rr.FileSink(str(target.record)))
    target = without_unviewable(target, say)
    if target.view == SPAWN:
        rr.spawn(connect=False, executable_path=viewer_executable(), hide_welcome_screen=True)
        sinks.append(rr.GrpcSink(DEFAULT_ADDRESS))
    elif target.view is not None:
        sinks.append(rr.GrpcSink(target.view))
    if not sinks:
        return None
    rec = rr.RecordingStream(f"gaitbot-{application}")
    rec.set_sinks(*sinks, default_blueprint=blueprint)
    return rec


def close_stream(rec) -> None:
    """Flush and close a stream from ``open_stream`` (the file gets its footer)."""
    if rec is not None:
        rec.flush()
        rec.disconnect()
