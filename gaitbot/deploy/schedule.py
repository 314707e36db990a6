"""The absolute schedule: pose switch i happens at t0 + i × pose_s / tempo, never by summed sleeps.

A sleep that wakes late delays one switch; the next is still aimed at its own absolute time,
so errors never add up into drift. This module is pure: the clock and the sleep are passed
in, so tests drive it with a fake clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from gaitbot.errors import GaitbotError
from gaitbot.gait import Gait

#: Cycles played when neither ``cycles`` nor ``duration_s`` is given.
DEFAULT_CYCLES = 10
#: The longest play accepted without ``force`` (seconds): an hour. Servos heat and batteries
#: sag over a longer run; a longer one is a deliberate choice (``--force``).
MAX_PLAY_S = 3600.0
#: The most poses a gait may have to be played without ``force``: evolved gaits have 8; a
#: table of thousands is a mistake (or a recording), not a gait.
MAX_POSES = 1000


class ScheduleError(GaitbotError):
    """A tempo, cycle count or duration that makes no schedule; names the option."""


@dataclass(frozen=True)
class Schedule:
    """``n_switches`` pose switches, switch i at ``i × period_s`` after t0, showing pose ``i mod n_poses``.

    ``period_s`` is the gait's ``pose_s`` divided by the tempo. The last pose is held a full
    period, so the whole play lasts ``duration_s = n_switches × period_s``.
    """

    n_poses: int
    period_s: float
    n_switches: int

    def time_s(self, i: int) -> float:
        """Seconds after t0 of switch ``i`` (computed from i, never accumulated)."""
        return i * self.period_s

    def pose(self, i: int) -> int:
        """Index of the pose that switch ``i`` commands."""
        return i % self.n_poses

    @property
    def duration_s(self) -> float:
        return self.n_switches * self.period_s

    @property
    def cycles(self) -> float:
        return self.n_switches / self.n_poses


def make_schedule(gait: Gait, *, tempo: float = 1.0, cycles: int | None = None,
                  duration_s: float | None = None, force: bool = False,
                  warn: Callable[[str], None] | None = None) -> Schedule:
    """The schedule for playing ``gait``: ``cycles`` whole cycles, or every switch before ``duration_s``.

    ``tempo`` > 1 plays faster (period = pose_s / tempo). Default: ``DEFAULT_CYCLES`` cycles.
    A play longer than ``MAX_PLAY_S`` or a gait of more than ``MAX_POSES`` poses is refused,
    unless ``force`` (then ``warn`` is told).
    """
    if isinstance(tempo, bool) or not isinstance(tempo, (int, float)) or not math.isfinite(tempo) or tempo <= 0:
        raise ScheduleError(f"tempo: {tempo!r} must be a positive number (1 = the gait's own pose_s, 2 = twice as fast)")
    if cycles is not None and duration_s is not None:
        raise ScheduleError("cycles and duration: give one or the other, not both")
    period = gait.pose_s / float(tempo)
    if duration_s is not None:
        if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s) and duration_s > 0):
            raise ScheduleError(f"duration: {duration_s!r} must be a positive number of seconds")
        n = max(1, math.ceil(duration_s / period - 1e-9))
    else:
        c = DEFAULT_CYCLES if cycles is None else cycles
        if isinstance(c, bool) or not isinstance(c, int) or c < 1:
            raise ScheduleError(f"cycles: {c!r} must be a whole number of cycles ≥ 1")
        n = c * gait.n_poses
    s = Schedule(n_poses=gait.n_poses, period_s=period, n_switches=n)
    problems = []
    if gait.n_poses > MAX_POSES:
        problems.append(f"gait: {gait.n_poses} poses, more than the {MAX_POSES} a gait may have")
    if s.duration_s > MAX_PLAY_S:
        what = "duration" if duration_s is not None else "cycles"
        problems.append(f"{what}: the play would last {s.duration_s:.4g} s, longer than the {MAX_PLAY_S:g} s "
                        "limit; play less (--cycles/--duration)")
    for problem in problems:
        if not force:
            raise ScheduleError(f"{problem}, or pass --force to play it anyway")
        if warn is not None:
            warn(f"{problem}; playing it anyway (--force)")
    return s


def wait_until(deadline_s: float, *, clock: Callable[[], float], sleep: Callable[[float], None]) -> float:
    """Sleep until ``clock() >= deadline_s``; returns the clock's time on waking.

    Sleeps in one call per remaining gap (an OS sleep may wake early on a signal, so loop).
    """
    while True:
        now = clock()
        left = deadline_s - now
        if left <= 0:
            return now
        sleep(left)
