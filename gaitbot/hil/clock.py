"""Clocks for the twin-driven emulator: the wall clock, or a virtual clock shared between processes.

``SharedClock`` is the faster-than-real-time mode (``gaitbot emulate --robot R --faster``):
time lives in an 8-byte file (a float64 of seconds) that the *client* advances. The
client's ``sleep(dt)`` moves the clock on at once instead of waiting, and the emulator
steps its twin up to the clock's time before it answers each packet, so the exchange is
in lockstep and as fast as the CPU allows. A client that does not drive the clock sees a
frozen world: only clients that accept an injected ``clock`` / ``sleep`` (the Python API:
``gaitbot.deploy.play(..., clock=c.now, sleep=c.sleep)``, ``gaitbot.hil.identify``) can use it.

Ordering: a packet is handled at the clock's time when the emulator reads it. A reply
proves its request was handled, but a sync write gets none: a client that wrote one and
then moved the clock on could have it handled late. ``Lockstep`` closes that gap: before
it moves the clock after a sync write it pings a servo, and the ping's reply (the stream
is in order) proves every earlier packet was handled at the earlier time.
"""

from __future__ import annotations

import mmap
import os
import struct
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


class Lockstep:
    """A client's side of the virtual clock: ``now``, ``sleep`` and ``open_bus`` for
    ``gaitbot.deploy.session.deploy(..., open_bus=ls.open_bus, clock=ls.now, sleep=ls.sleep)``.

    ``sleep`` pings a servo first when a sync write went out since the last sleep (see the
    module doc), then moves the clock on.
    """

    def __init__(self, clock: SharedClock) -> None:
        self.clock = clock
        self.bus = None
        self._ping_id: int | None = None
        self._dirty = False

    def now(self) -> float:
        return self.clock.now()

    def open_bus(self, *args, **kwargs):
        """``gaitbot.servo.bus.open_bus``, with the bus's sync writes noted for ``sleep``."""
        from gaitbot.servo.bus import open_bus

        bus = open_bus(*args, **kwargs)
        self.attach(bus, min(kwargs.get("servos") or {1: None}))
        return bus

    def attach(self, bus, ping_id: int) -> None:
        """Note ``bus``'s sync writes; ``ping_id`` answers the barrier pings."""
        inner = bus.sync_write

        def sync_write(*a, **kw):
            self._dirty = True
            return inner(*a, **kw)

        bus.sync_write = sync_write
        self.bus, self._ping_id = bus, ping_id

    def sleep(self, dt_s: float) -> None:
        if self._dirty and self.bus is not None:
            self._dirty = False
            self.bus.ping(self._ping_id)
        self.clock.sleep(dt_s)
