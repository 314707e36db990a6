"""Clocks for the twin-driven emulator: the wall clock, or a virtual clock shared between processes.

``SharedClock`` is the faster-than-real-time mode (``gaitbot emulate --robot R --faster``):
time lives in an 8-byte file (a float64 of seconds) that the *client* advances. The
client's ``sleep(dt)`` moves the clock on at once instead of waiting, and the emulator
steps its twin up to the clock's time before it answers each packet, so the exchange is
in lockstep and as fast as the CPU allows. A client that does not drive the clock sees a
frozen world: only clients that accept an injected ``clock`` / ``sleep`` (the Python API:
``gaitbot.deploy.play(..., clock=c.now, sleep=c.sleep)``, ``gaitbot.hil.identify``) can use it.

Ordering: the client writes the clock before it sends a packet and the emulator reads it
after it received that packet; the pty's write/read pair orders the two.
"""

from __future__ import annotations

import mmap
import os
import struct
import time
from pathlib import Path

_FMT = "<d"


class SharedClock:
    """A virtual clock, seconds as a float64 in the file ``path`` (made with ``create``)."""

    def __init__(self, path: str | os.PathLike, *, create: bool = False, start_s: float = 0.0) -> None:
        self.path = Path(path)
        if create:
            with open(self.path, "wb") as fh:
                fh.write(struct.pack(_FMT, float(start_s)))
        self._fd = os.open(self.path, os.O_RDWR)
        self._mm = mmap.mmap(self._fd, 8)

    def now(self) -> float:
        """The clock's time, seconds."""
        return struct.unpack_from(_FMT, self._mm, 0)[0]

    def sleep(self, dt_s: float) -> None:
        """Move the clock on by ``dt_s`` seconds (at once; negative or zero does nothing)."""
        if dt_s > 0:
            struct.pack_into(_FMT, self._mm, 0, self.now() + float(dt_s))

    def advance_to(self, t_s: float) -> None:
        """Move the clock on to ``t_s`` (never back)."""
        if t_s > self.now():
            struct.pack_into(_FMT, self._mm, 0, float(t_s))

    def close(self) -> None:
        try:
            self._mm.close()
        finally:
            os.close(self._fd)

    def __enter__(self) -> "SharedClock":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def wall_clock() -> float:
    """The system's monotonic clock, seconds (the same base in every process on Linux)."""
    return time.monotonic()
