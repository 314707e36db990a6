"""The player: play a gait on real servos, safely, on an absolute schedule.

The steps, in order (``plan`` is pure and runs before any port is opened):

1. ``plan(gait, calibration, ...)`` (``gaitbot.deploy.plan``): the gait checked against the
   robot, every pose in ticks through the calibration, the schedule.
2. ``preflight(bus, robot)`` (``gaitbot.deploy.preflight``): every servo there and of the
   right model, voltage, temperature and error bits in range — before torque is enabled.
3. ``play(plan, bus, ...)`` (here, the loop): torque on; read the present pose; ramp slowly
   to the first pose (``ramp_steps``: a speed limit, at least a couple of seconds, never a
   jump); then switch goals step-wise, one sync write per switch, switch i at t0 + i ×
   pose_s / tempo; between switches read present positions and load into the telemetry CSV
   and check every servo's hardware-error register. ``realtime=True`` runs it under
   SCHED_FIFO (``gaitbot.deploy.realtime``).
4. Whatever ends the play, ``gaitbot.deploy.stop.safe_stop`` stands and relaxes (or holds),
   and ``play`` returns a ``PlayResult`` saying why it stopped.

The clock and the sleep are injectable, so the schedule is tested with a fake clock, and
the bus is any object with the ``gaitbot.servo.bus.ServoBus`` methods the player uses.
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from gaitbot.deploy.plan import Plan
from gaitbot.deploy.preflight import (
    READ_RETRIES,
    DeployError,
    preflight,
    preflight_summary,
    sync_position_gains,
    sync_position_limits,
)
from gaitbot.deploy.ramp import RAMP_MIN_S, RAMP_SPEED_DEG_S, RAMP_STEP_S, ramp_steps
from gaitbot.deploy.realtime import enter_realtime, leave_realtime
from gaitbot.deploy.schedule import wait_until
from gaitbot.deploy.stop import (
    FAULTS,
    FINISHED,
    HARDWARE_ERROR,
    INTERRUPTED,
    ON_EXIT,
    OVERLOAD,
    PORT_LOST,
    SERVO_GONE,
    STALL,
    PlayResult,
    port_words,
    safe_stop,
)
from gaitbot.deploy.telemetry import TelemetryWriter
from gaitbot.errors import PORT_FAILURES, GaitbotError
from gaitbot.protections import READ_PERIOD_S, StallLimits, StallWatch
from gaitbot.protections import STALL as TRIP_STALL
from gaitbot.servo.bus import ServoError
from gaitbot.servo.catalog import Reg

#: Default time between telemetry reads within a pose, seconds (50 Hz).
TELEMETRY_PERIOD_S = READ_PERIOD_S  # the rate the protections assume (gaitbot.protections)
#: Margin kept free before a switch: no read starts unless it should end this long before it.
SWITCH_GUARD_S = 0.001
#: Telemetry reads whose cost is remembered (the slowest of them is the budget).
COST_WINDOW = 16
#: The progress line (``play(progress=)``): how often, and how often temperatures are read for it.
PROGRESS_EVERY_S = 0.25
TEMPERATURE_EVERY_S = 1.0
#: Switch timing errors are counted in bins this wide (p99 so far without sorting), up to the last.
ERR_BIN_S = 1e-5
ERR_HIST_MAX_S = 0.1
#: Failed reads in a row after which a servo counts as gone (one lost reply is noise, not a stop).
MAX_MISSES = 3
#: A pose switch needs this many times its measured cost (the sync write's wire time plus the
#: after-switch fault read, median of SWITCH_COST_SAMPLES: one slow wake on a loaded machine is
#: not the bus's cost) of room, or the tempo is refused.
SWITCH_COST_MARGIN = 3.0
SWITCH_COST_SAMPLES = 5


class _Stop(Exception):
    """Internal: a fault ends the play (reason, message)."""

    def __init__(self, reason: str, message: str, servo_id: int | None = None):
        super().__init__(message)
        self.reason, self.message, self.servo_id = reason, message, servo_id


def play(p: Plan, bus, *, on_exit: str = "relax", telemetry: TelemetryWriter | None = None,
         telemetry_period_s: float = TELEMETRY_PERIOD_S, read_load: bool = True,
         ramp_speed_deg_s: float = RAMP_SPEED_DEG_S, ramp_min_s: float = RAMP_MIN_S,
         clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep,
         say: Callable[[str], None] = lambda s: None, reopen: Callable[[], object] | None = None,
         realtime: bool = False, stall_protection: bool = True,
         progress: Callable[[str], None] | None = None) -> PlayResult:
    """Play ``p`` on ``bus`` and stop safely; returns a ``PlayResult`` (never leaves torque on by accident).

    ``reopen``: called to get a fresh bus after the port was lost, to turn torque off.
    ``say``: progress lines for the user. ``clock``/``sleep``: seconds, injectable for tests.
    ``realtime``: run the calling thread under SCHED_FIFO (priority ``REALTIME_PRIORITY``)
    for the play where the OS allows it (Linux, root or an rtprio limit), else note why not.
    A loaded machine wakes an ordinary sleeper 2–3 ms late at p99; a SCHED_FIFO one ~0.05 ms.
    ``progress``: called with one status line (switch i/N, timing error p99 so far, hottest
    servo, highest load) every ``PROGRESS_EVERY_S`` of the play; temperatures are read for it
    once a second, only when the read fits before the next switch.
    ``stall_protection``: stop when a joint stalls (``robot.stall_limits``; on unless the robot
    file's ``[stall]`` says ``enabled = false``), reading positions and load between switches
    even without telemetry.
    """
    if on_exit not in ON_EXIT:
        raise GaitbotError(f"on_exit: {on_exit!r} is not one of {', '.join(ON_EXIT)}")
    robot = p.robot
    ids = list(robot.servo_ids)
    limits = robot.stall_limits
    runner = Runner(p, bus, clock=clock, sleep=sleep, telemetry=telemetry, period_s=telemetry_period_s,
                     read_load=read_load, say=say,
                     stall=limits if stall_protection and limits.enabled else None)
    runner.progress = progress
    healths = preflight(bus, robot)
    say(preflight_summary(healths))
    for line in sync_position_limits(bus, p.calibration) + sync_position_gains(bus, robot):
        say(line)
    runner.check_switch_cost(say)
    reason, message, fault_servo = FINISHED, "", None
    rt_note = enter_realtime() if realtime else None
    try:
        try:
            runner.torque_maybe_on = True  # before the write: a half-done write may have enabled some
            try:
                bus.set_torque(ids, True, num_retry=READ_RETRIES)  # reads torque back; refuses a servo in alarm
            except ServoError as exc:
                if exc.operation == "enable torque":
                    raise _Stop(HARDWARE_ERROR, f"servo {exc.servo_id} "
                                f"({robot.joint_of_id(exc.servo_id)}) would not hold torque: {exc}",
                                exc.servo_id) from None
                raise
            start = runner.read_positions()
            say(f"ramping to the first pose at ≤ {ramp_speed_deg_s:g}°/s")
            runner.ramp(start, p.goal_ticks[0], speed_deg_s=ramp_speed_deg_s, min_s=ramp_min_s)
            runner.run_schedule()
            message = (f"played {p.schedule.n_switches} switches ({p.schedule.cycles:g} cycles) "
                       f"in {p.schedule.duration_s:.2f} s")
        except ServoError as exc:
            raise runner.classify(exc) from None
        except PORT_FAILURES as exc:  # the bus's PortError; termios.error if anything bypassed it
            raise _Stop(PORT_LOST, f"lost the port ({port_words(exc)})") from None
    except KeyboardInterrupt:
        reason, message = INTERRUPTED, "stopped by Ctrl-C"
    except _Stop as stop:
        reason, message, fault_servo = stop.reason, stop.message, stop.servo_id
    result = PlayResult(reason=reason, message=message, switches=runner.switches,
                        switch_errors_s=np.array(runner.switch_errors), telemetry_rows=runner.rows,
                        t0_s=runner.t0, missed_reads=runner.missed_total,
                        fault_s=clock() if reason in FAULTS else None,
                        fault_servo=fault_servo if reason in FAULTS else None)
    if runner.missed_total:
        result.notes.append(f"{runner.missed_total} read(s) got no reply and were skipped")
    try:
        safe_stop(runner, result, on_exit=on_exit, ramp_speed_deg_s=ramp_speed_deg_s, reopen=reopen, say=say)
    finally:
        if realtime:
            leave_realtime(rt_note)
    if rt_note and not isinstance(rt_note, tuple):
        result.notes.append(rt_note)
    return result


class Runner:
    """The loop's state: last commanded ticks, timings, the telemetry writer."""

    def __init__(self, p: Plan, bus, *, clock, sleep, telemetry, period_s, read_load, say, stall=None):
        self.p, self.bus, self.clock, self.sleep = p, bus, clock, sleep
        self.telemetry, self.period_s, self.read_load, self.say = telemetry, period_s, read_load, say
        self.robot = p.robot
        self.cal = p.calibration
        self.ids = list(self.robot.servo_ids)
        self.switches = 0
        self.switch_errors: list[float] = []
        self.rows = 0
        self.commanded: np.ndarray | None = None  # last goal ticks sent, (n_joints,)
        self.torque_maybe_on = False
        self.read_cost_s = 0.0  # longest recent telemetry read, seconds
        self._recent: list[float] = []
        models = [j.servo_model for j in self.robot.joints]
        self.error_reg_ok = all(m.error_register is not None for m in models)
        self.load_scale = np.array([m.register(Reg.PRESENT_LOAD).scale for m in models])  # raw → %
        self.ticks_per_deg = np.array([m.ticks_per_rev / 360.0 for m in models])
        self.t0: float | None = None
        self.misses = 0  # failed reads in a row
        self.missed_total = 0
        self.stall: StallLimits | None = stall
        self.watch = StallWatch(len(self.ids), stall) if stall is not None else None  # gaitbot.protections
        self.reopened = False  # the one reopen after a lost port has been tried
        self.progress: Callable[[str], None] | None = None
        self._err_hist = np.zeros(int(ERR_HIST_MAX_S / ERR_BIN_S) + 1, dtype=np.int64)
        self._next_progress = self._next_temps = -np.inf
        self.temps: np.ndarray | None = None  # °C, latest, for the progress line
        self.last_load: np.ndarray | None = None  # %, latest
        self.temp_scale = np.array([m.register(Reg.PRESENT_TEMPERATURE).scale for m in models])

    # -- bus helpers ---------------------------------------------------------------------
    def read_positions(self, num_retry: int = 0) -> np.ndarray:
        got = self.bus.sync_read(Reg.PRESENT_POSITION, self.ids, num_retry=num_retry)
        return np.array([got[i] for i in self.ids], dtype=np.int64)

    def write_goals(self, ticks: np.ndarray) -> None:
        self.bus.sync_write(Reg.GOAL_POSITION, {i: int(t) for i, t in zip(self.ids, ticks)})
        self.commanded = np.asarray(ticks, dtype=np.int64).copy()

    def check_faults(self) -> None:
        """Raise _Stop when a servo reports a hardware error.

        Models with a hardware-error register: one sync read of it for every servo (the SDK's
        sync read drops status error bytes, so the register is the reliable source). Models
        without (AX-12A, Protocol 1.0): the alert bits of the status packets the per-servo
        reads just returned (``bus.alerts``).
        """
        got = self.tolerant(self.fault_read)
        if got is None:
            return
        if self.error_reg_ok:
            bad = {i: b for i, b in got.items() if b}
        else:  # one read per servo on Protocol 1.0, each status packet updating bus.alerts
            bad = {i: b for i, b in getattr(self.bus, "alerts", {}).items() if b and i in self.ids}
        if bad:
            parts = []
            for sid, b in sorted(bad.items()):
                m = self.robot.joint(self.robot.joint_of_id(sid)).servo_model
                parts.append(f"servo {sid} ({self.robot.joint_of_id(sid)}) reports "
                             f"{', '.join(m.decode_errors(b)) or b}")
            raise _Stop(HARDWARE_ERROR, "; ".join(parts), min(bad))

    def check_switch_cost(self, say) -> float:
        """Measure what one pose switch costs on this bus (before torque is on: reads only) and
        refuse (``DeployError``) a schedule whose period leaves less than ``SWITCH_COST_MARGIN``
        times that, unless the plan is forced (then a note). Returns the cost, seconds."""
        reads = []
        for _ in range(SWITCH_COST_SAMPLES):
            t = self.clock()
            self.fault_read()
            reads.append(self.clock() - t)
        cost = float(np.median(reads)) + self.bus.sync_write_wire_s(Reg.GOAL_POSITION, self.ids)
        period = self.p.schedule.period_s
        if period >= SWITCH_COST_MARGIN * cost:
            return cost
        fastest = self.p.gait.pose_s / (SWITCH_COST_MARGIN * cost)
        problem = (f"tempo: a switch every {period * 1000:.3g} ms, but one switch costs {cost * 1000:.2g} ms on this "
                   f"bus (measured: sync write + fault read), and needs {SWITCH_COST_MARGIN:g}× that; the fastest "
                   f"tempo here is about {fastest:.3g}")
        if not self.p.force:
            raise DeployError(f"{problem}: lower --tempo (or --force); nothing was moved")
        say(f"warning: {problem}; playing anyway (--force): switches will be late")
        return cost

    def fault_read(self):
        """The read ``check_faults`` does after every switch (no fault handling)."""
        if self.error_reg_ok:
            return self.bus.sync_read(Reg.HARDWARE_ERROR, self.ids, num_retry=READ_RETRIES)
        return self.read_positions(READ_RETRIES)

    def tolerant(self, read: Callable[[], dict]):
        """Run a read; a failed one returns None, until MAX_MISSES fail in a row (then it raises)."""
        try:
            out = read()
        except ServoError:
            self.misses += 1
            self.missed_total += 1
            if self.misses >= MAX_MISSES:
                raise
            return None
        self.misses = 0
        return out

    def classify(self, exc: Exception) -> _Stop:
        """A ServoError mid-play: one servo gone (others still answer a ping) or the whole bus lost."""
        sid = getattr(exc, "servo_id", None)
        others = [i for i in self.ids if i != sid]
        alive = False
        for i in others[:3]:
            try:
                self.bus.ping(i)
                alive = True
                break
            except ServoError:
                pass
            except OSError as port_exc:
                return _Stop(PORT_LOST, f"lost the port ({port_exc})")
        if alive and sid is not None:
            return _Stop(SERVO_GONE, f"servo {sid} ({self.robot.joint_of_id(sid)}) stopped answering ({exc})", sid)
        if alive:
            return _Stop(SERVO_GONE, f"a servo stopped answering ({exc})")
        return _Stop(PORT_LOST, f"no servo answers any more: port, cable or power lost ({exc})")

    # -- phases --------------------------------------------------------------------------
    def ramp(self, start: np.ndarray, goal: np.ndarray, *, speed_deg_s: float, min_s: float) -> None:
        times, ticks = ramp_steps(start, goal, self.ticks_per_deg, speed_deg_s=speed_deg_s, min_s=min_s,
                                  step_s=RAMP_STEP_S)
        t_start = self.clock()
        for t, row in zip(times, ticks):
            wait_until(t_start + t - RAMP_STEP_S, clock=self.clock, sleep=self.sleep)
            self.write_goals(row)
        wait_until(t_start + times[-1], clock=self.clock, sleep=self.sleep)

    def run_schedule(self) -> None:
        s, p = self.p.schedule, self.p
        t0 = self.clock() + 0.01
        self.t0 = t0
        for i in range(s.n_switches):
            deadline = t0 + s.time_s(i)
            if i:
                self._between(i - 1, deadline)
            now = wait_until(deadline, clock=self.clock, sleep=self.sleep)
            self.write_goals(p.goal_ticks[s.pose(i)])
            err = now - deadline if now >= deadline else 0.0
            self.switch_errors.append(err)
            self._err_hist[min(int(err / ERR_BIN_S), self._err_hist.size - 1)] += 1
            self.switches += 1
            self.check_faults()
            if self.progress is not None and (now >= self._next_progress or i == s.n_switches - 1):
                self._next_progress = now + PROGRESS_EVERY_S
                self.progress(self.progress_line())
        self._between(s.n_switches - 1, t0 + s.duration_s)
        wait_until(t0 + s.duration_s, clock=self.clock, sleep=self.sleep)

    def progress_line(self) -> str:
        """``switch i/N, timing error p99 so far, hottest servo, highest load`` (what is known)."""
        cum = np.cumsum(self._err_hist)
        p99_ms = int(np.searchsorted(cum, 0.99 * cum[-1])) * ERR_BIN_S * 1000 if cum[-1] else 0.0
        parts = [f"switch {self.switches}/{self.p.schedule.n_switches}", f"timing error p99 {p99_ms:.2f} ms"]
        if self.temps is not None:
            k = int(np.argmax(self.temps))
            parts.append(f"hottest servo {self.ids[k]} ({self.robot.joint_of_id(self.ids[k])}) {self.temps[k]:.0f} °C")
        if self.last_load is not None:
            k = int(np.argmax(np.abs(self.last_load)))
            parts.append(f"highest load servo {self.ids[k]} ({self.robot.joint_of_id(self.ids[k])}) "
                         f"{abs(self.last_load[k]):.0f} %")
        return ", ".join(parts)

    def check_stall(self, ticks: np.ndarray, load_pct: np.ndarray | None, now: float) -> None:
        """Raise _Stop when a joint trips the stall or the overload rule (``gaitbot.protections``:
        |load| ≥ ``stall.load_pct`` for longer than ``stall.timeout_s`` while the horn does not
        follow its goal, or for longer than ``stall.overload_s`` at all). A blocked horn sets no
        error bit: it just pushes and heats; goals passing near it do not restart the timer."""
        if self.watch is None or load_pct is None or self.commanded is None:
            return
        code = self.watch.update(now, load_pct, self.commanded / self.ticks_per_deg, ticks / self.ticks_per_deg)
        hit = np.flatnonzero(code)
        if not hit.size:
            return
        k = int(hit[0])
        sid, joint = self.ids[k], self.robot.joint_of_id(self.ids[k])
        err_deg = abs(int(ticks[k]) - int(self.commanded[k])) / self.ticks_per_deg[k]
        held = self.watch.strain_s(now)[k]
        if code[k] == TRIP_STALL:
            raise _Stop(STALL, f"servo {sid} ({joint}) stalled: at ≥ {self.stall.load_pct:g} % load for {held:.1f} s "
                               f"while its horn did not follow its goal (now {err_deg:.0f}° from it, "
                               f"{abs(load_pct[k]):.0f} % load; a blocked leg? free it; limits in the robot "
                               "file's [stall])", sid)
        raise _Stop(OVERLOAD, f"servo {sid} ({joint}) overloaded: at ≥ {self.stall.load_pct:g} % load for "
                              f"{held:.1f} s (a gait too heavy for it? evolve --robot for this robot; limits in "
                              "the robot file's [stall])", sid)

    def _between(self, i: int, deadline: float) -> None:
        """Telemetry and stall reads while pose switch i is in force, none that could delay the next switch."""
        if self.telemetry is None and self.stall is None:
            return
        s = self.p.schedule
        pose, cycle = s.pose(i), i // s.n_poses
        cmd = self.p.gait.angles_deg[pose]
        next_read = self.clock()
        while True:
            if next_read + self.read_cost_s + SWITCH_GUARD_S > deadline:
                return  # no time for another read before the switch: never wait past it
            now = wait_until(next_read, clock=self.clock, sleep=self.sleep)
            if now + self.read_cost_s + SWITCH_GUARD_S > deadline:
                return
            ticks = self.tolerant(lambda: self.read_positions(READ_RETRIES))
            load = None
            if ticks is not None and (self.read_load or self.stall is not None):
                got = self.tolerant(lambda: self.bus.sync_read(Reg.PRESENT_LOAD, self.ids, num_retry=READ_RETRIES))
                if got is not None:
                    load = np.array([got[k] for k in self.ids], dtype=float) * self.load_scale
                    self.last_load = load
            if ticks is not None and self.progress is not None and now >= self._next_temps \
                    and self.clock() + self.read_cost_s + SWITCH_GUARD_S <= deadline:
                self._next_temps = now + TEMPERATURE_EVERY_S
                got = self.tolerant(lambda: self.bus.sync_read(Reg.PRESENT_TEMPERATURE, self.ids,
                                                               num_retry=READ_RETRIES))
                if got is not None:
                    self.temps = np.array([got[k] for k in self.ids], dtype=float) * self.temp_scale
            done = self.clock()
            if ticks is not None:  # a read that timed out says nothing of what a read costs
                self._note_cost(done - now)
            if ticks is not None:
                if self.telemetry is not None:
                    self.telemetry.write(now - self.t0, pose, cycle, cmd, self.cal.ticks_to_angles(ticks),
                                         load if self.read_load else None)
                    self.rows += 1
                self.check_stall(ticks, load, done)
            next_read = max(next_read + self.period_s, done)

    def _note_cost(self, cost_s: float) -> None:
        """The cost a read is budgeted: the slowest of the last ``COST_WINDOW`` that succeeded
        (one slow read on a loaded machine skips reads for a few samples, not for a whole play)."""
        self._recent.append(cost_s)
        if len(self._recent) > COST_WINDOW:
            del self._recent[0]
        self.read_cost_s = max(self._recent)
