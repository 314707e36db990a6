"""Real-time scheduling of the play loop (``play(realtime=True)``): SCHED_FIFO where the OS allows it.

A loaded machine wakes an ordinary sleeper 2–3 ms late at p99; a SCHED_FIFO one ~0.05 ms.
On Linux it needs root or an rtprio limit (docs/hardware.md); elsewhere, or when refused,
``enter_realtime`` returns a note saying why, and the play goes on at normal priority.
"""

from __future__ import annotations

import os

#: SCHED_FIFO priority of the play loop with ``realtime=True`` (low among real-time tasks).
REALTIME_PRIORITY = 10


def enter_realtime():
    """Switch this thread to SCHED_FIFO; returns the old (policy, param) or a note saying why not."""
    if not hasattr(os, "sched_setscheduler"):
        return "real-time scheduling is not available on this OS; switch timing may jitter under load"
    try:
        old = (os.sched_getscheduler(0), os.sched_getparam(0))
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(REALTIME_PRIORITY))
        return old
    except OSError as exc:
        return (f"real-time scheduling not permitted ({exc.strerror}); switch timing may jitter under load "
                "— see docs/hardware.md (rtprio)")


def leave_realtime(old) -> None:
    """Back to the scheduling ``enter_realtime`` found (``old``: what it returned; a note: nothing to undo)."""
    if isinstance(old, tuple):
        try:
            os.sched_setscheduler(0, old[0], old[1])
        except OSError:
            pass
