"""The player: play a gait on real servos, safely, on an absolute schedule.

The steps, in order (``plan`` is pure and runs before any port is opened):

1. ``plan(gait, calibration, ...)``: refuse a gait for another model or with other joints,
   turn every pose into ticks through the calibration (a tick outside the soft limits is
   refused naming the joint, the angle and the pose), build the schedule.
2. ``preflight(bus, robot)``: ping every servo and check its model number (every missing or
   wrong servo named in one message), read voltage, temperature and hardware-error bits and
   refuse outside the catalog's safe range — all before torque is enabled.
3. ``play(plan, bus, ...)``: torque on; read the present pose; ramp slowly to the first pose
   (``ramp_steps``: a speed limit, at least a couple of seconds, never a jump); then switch
   goals step-wise, one sync write per switch, switch i at t0 + i × pose_s / tempo; between
   switches read present positions and load into the telemetry CSV and check every servo's
   hardware-error register.
4. Whatever ends the play — the last switch held its full period, Ctrl-C, a servo's
   hardware-error bit, a servo that stops answering, a lost port — the player moves to the
   neutral standing pose (every joint 180°) if the bus still works, then turns torque off
   (``on_exit="relax"``, the default) or keeps it holding the standing pose
   (``on_exit="hold"``, honoured only after a normal end or Ctrl-C: after a fault torque is
   always turned off), and returns a ``PlayResult`` saying why it stopped.

The clock and the sleep are injectable, so the schedule is tested with a fake clock, and
the bus is any object with the ``gaitbot.servo.bus.ServoBus`` methods the player uses.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from gaitbot.deploy.ramp import RAMP_MIN_S, RAMP_SPEED_DEG_S, RAMP_STEP_S, ramp_steps
from gaitbot.deploy.schedule import Schedule, make_schedule, wait_until
from gaitbot.deploy.telemetry import TelemetryWriter
from gaitbot.errors import PORT_FAILURES, TORQUE_UNKNOWN, GaitbotError
from gaitbot.gait import Gait
from gaitbot.robot import Calibration, Robot
from gaitbot.servo.catalog import Reg, StallLimits

#: How the play ended (``PlayResult.reason``).
FINISHED = "finished"
INTERRUPTED = "interrupted"
HARDWARE_ERROR = "hardware-error"
SERVO_GONE = "servo-gone"
PORT_LOST = "port-lost"
STALL = "stall"
#: Reasons after which torque always goes off (``on_exit="hold"`` is not honoured).
FAULTS = (HARDWARE_ERROR, SERVO_GONE, PORT_LOST, STALL)

ON_EXIT = ("relax", "hold")
#: Default time between telemetry reads within a pose, seconds (50 Hz).
TELEMETRY_PERIOD_S = 0.02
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
#: Minimum ramp to the standing pose when stopping, seconds.
STOP_MIN_S = 1.0
#: Failed reads in a row after which a servo counts as gone (one lost reply is noise, not a stop).
MAX_MISSES = 3
#: Each telemetry / fault read is sent again this many times after a reply timeout before it
#: counts as one miss (LeRobot's ``num_retry``): a reply late because the machine is loaded is
#: not a fault; a servo that is really gone misses every try and is still named.
READ_RETRIES = 1
#: A pose switch needs this many times its measured cost (the sync write's wire time plus the
#: after-switch fault read, median of SWITCH_COST_SAMPLES: one slow wake on a loaded machine is
#: not the bus's cost) of room, or the tempo is refused.
SWITCH_COST_MARGIN = 3.0
SWITCH_COST_SAMPLES = 5
#: After a fault the stand takes at most this long (faster than RAMP_SPEED_DEG_S if it must),
#: so torque is off within 3 s of the fault (detection ≤ one switch period + this + torque off).
FAULT_STAND_MAX_S = 1.0


class DeployError(GaitbotError):
    """A refusal before anything moved: a servo missing or of the wrong model, unsafe voltage, ..."""


# --- 1. the plan (pure) -----------------------------------------------------------------

@dataclass(frozen=True)
class Plan:
    """Everything the player needs, checked: the gait, the calibration, the schedule, the ticks.

    ``goal_ticks``: shape (n_poses, n_joints) int64, the gait's poses through the calibration.
    """

    gait: Gait
    calibration: Calibration
    schedule: Schedule
    goal_ticks: np.ndarray
    force: bool = False  # limits overridden (schedule, measured switch cost): warn, do not refuse
    warnings: tuple[str, ...] = ()

    @property
    def robot(self) -> Robot:
        return self.calibration.robot

    def goals(self, pose: int) -> dict[int, int]:
        """{servo id: goal tick} of pose ``pose``."""
        return {sid: int(t) for sid, t in zip(self.robot.servo_ids, self.goal_ticks[pose])}


def plan(gait: Gait, calibration: Calibration, *, tempo: float = 1.0, cycles: int | None = None,
         duration_s: float | None = None, force: bool = False) -> Plan:
    """Check the gait against the robot and its calibration and build the schedule. Opens nothing.

    ``force``: play beyond the limits (``schedule.MAX_PLAY_S``, ``MAX_POSES``, the bus's measured
    switch cost) with a warning (``Plan.warnings``, and ``play``'s notes) instead of refusing."""
    calibration.robot.check_gait(gait)
    warnings: list[str] = []
    schedule = make_schedule(gait, tempo=tempo, cycles=cycles, duration_s=duration_s, force=force,
                             warn=warnings.append)
    ticks = calibration.angles_to_ticks(gait.angles_deg)
    ticks.setflags(write=False)
    return Plan(gait=gait, calibration=calibration, schedule=schedule, goal_ticks=ticks, force=force,
                warnings=tuple(warnings))


def format_plan(p: Plan) -> str:
    """The dry run's text: the schedule and, per pose, every joint's angle and tick."""
    s, r = p.schedule, p.robot
    lines = [f"robot {r.name} ({r.model}, {r.protocol.value} at {r.baud} bit/s), gait of {p.gait.n_poses} poses",
             f"schedule: {s.n_switches} switches, one every {s.period_s * 1000:.1f} ms "
             f"({s.cycles:g} cycles, {s.duration_s:.2f} s), pose i at t0 + i × {s.period_s:.6f} s",
             "pose  t_s      " + "  ".join(f"{j}(id {sid})" for j, sid in zip(r.joint_names, r.servo_ids))]
    for i in range(p.gait.n_poses):
        cells = [f"{a:g}°={t}" for a, t in zip(p.gait.angles_deg[i], p.goal_ticks[i])]
        lines.append(f"{i:<5} {s.time_s(i):<8.4f} " + "  ".join(cells))
    lines.append("stand " + " " * 9 + "  ".join(f"180°={t}" for t in p.calibration.neutral_ticks().values()))
    return "\n".join(lines)


# --- 2. preflight ------------------------------------------------------------------------

def _twice(call):
    """``call()``, tried a second time if the first gets no reply (one lost reply is noise)."""
    from gaitbot.servo.bus import ServoError

    try:
        return call()
    except ServoError:
        return call()


def check_servos(bus, robot: Robot) -> None:
    """Ping every servo of ``robot`` and check its model; one ``DeployError`` naming every problem."""
    from gaitbot.servo.bus import ServoError
    from gaitbot.servo.scan import model_name

    problems: list[str] = []
    silent: list[str] = []
    said = ""
    for j in robot.joints:
        want = j.servo_model
        try:
            got = _twice(lambda j=j: bus.ping(j.servo_id))
        except ServoError as exc:
            silent.append(f"{j.servo_id} ({j.joint})")
            said = said or exc.sdk_message
            continue
        if got != want.model_number:
            name = model_name(robot.protocol, got)
            problems.append(f"servo {j.servo_id} ({j.joint}) is {name or 'an unknown model'} ({got}), "
                            f"expected {want.name} ({want.model_number})")
    if silent:
        who = "servo " + silent[0] + " does" if len(silent) == 1 else "servos " + ", ".join(silent) + " do"
        problems.insert(0, f"{who} not answer ({said})")
    if problems:
        raise DeployError("; ".join(problems) + f" — check power, cabling, ids, baud rate ({robot.baud}) and "
                          f"protocol ({robot.protocol.value}); `gaitbot scan --port PORT` lists what answers")


def preflight(bus, robot: Robot) -> dict[int, object]:
    """Ping every servo, check models, voltage, temperature and error bits. Returns {id: Health}.

    Raises ``DeployError`` listing every problem at once, before any torque is enabled.
    """
    from gaitbot.servo.bus import ServoError

    check_servos(bus, robot)
    problems: list[str] = []
    healths = {}
    for j in robot.joints:
        m = j.servo_model
        try:
            h = _twice(lambda j=j: bus.read_health(j.servo_id, num_retry=READ_RETRIES))
        except ServoError as exc:
            problems.append(f"servo {j.servo_id} ({j.joint}): cannot read health ({exc})")
            continue
        healths[j.servo_id] = h
        lo, hi = m.voltage_range_v
        if not lo <= h.voltage_v <= hi:
            problems.append(f"servo {j.servo_id} ({j.joint}) reads {h.voltage_v:.1f} V, outside {m.name}'s "
                            f"safe {lo:g}–{hi:g} V (check the power supply)")
        if h.temperature_c > m.max_temperature_c:
            problems.append(f"servo {j.servo_id} ({j.joint}) is at {h.temperature_c:.0f} °C, above {m.name}'s "
                            f"{m.max_temperature_c:g} °C (let it cool)")
        if h.error_bits:
            problems.append(f"servo {j.servo_id} ({j.joint}) reports {', '.join(h.errors)} "
                            "(power-cycle it or reboot it, and find the cause)")
    if problems:
        raise DeployError("; ".join(problems) + "; nothing was moved")
    return healths


def _preflight_summary(healths: dict) -> str:
    """One line: how many servos, the supply voltage and temperature ranges read."""
    volts = [h.voltage_v for h in healths.values()]
    temps = [h.temperature_c for h in healths.values()]
    return (f"preflight: {len(healths)} servos answer with the right model, {min(volts):.1f}–{max(volts):.1f} V, "
            f"{min(temps):.0f}–{max(temps):.0f} °C, no error bits")


def sync_position_limits(bus, cal: Calibration, *, always: bool = False) -> list[str]:
    """Make every servo's own position limits (Dynamixel P2 Min/Max Position Limit, P1 CW/CCW
    angle limits, Feetech min/max angle) the calibration's soft limits, so the servo itself
    refuses a goal outside them whatever the host sends. Reads them first and writes only those
    that differ (``always``: every one), with torque off and, on Feetech, the EEPROM unlocked
    (EEPROM writes). Returns one line per servo written, saying what changed."""
    from gaitbot.servo.scan import eeprom_unlocked

    lines = []
    for jc in cal.joints:
        sid = jc.servo_id
        have = (bus.read(sid, Reg.MIN_POSITION_LIMIT, num_retry=READ_RETRIES),
                bus.read(sid, Reg.MAX_POSITION_LIMIT, num_retry=READ_RETRIES))
        if have == (jc.min_tick, jc.max_tick) and not always:
            continue
        with eeprom_unlocked(bus, sid):  # torque off: EEPROM is locked while torque is on
            bus.write(sid, Reg.MIN_POSITION_LIMIT, jc.min_tick)
            bus.write(sid, Reg.MAX_POSITION_LIMIT, jc.max_tick)
        lines.append(f"servo {sid} ({jc.joint}): position limits set to the soft limits "
                     f"{jc.min_tick}..{jc.max_tick} (were {have[0]}..{have[1]}; torque off)")
    return lines


def sync_position_gains(bus, robot) -> list[str]:
    """Make every servo's firmware position P gain the one the twin assumed: the robot file's
    ``kp`` for that joint, else the servo's factory gain (``ServoModel.default_kp``), so the twin
    and the bench run the same controller (docs/twin.md, "servos as measured"). Reads first,
    writes only those that differ (torque off; Feetech's EEPROM unlocked), reads back and
    refuses a servo that does not keep it. Servos without a P-gain register (AX-12A) are left
    as they are. Returns one line per servo written."""
    from gaitbot.servo.scan import eeprom_unlocked

    lines = []
    for js in robot.joints:
        model = js.servo_model
        if Reg.POSITION_P_GAIN not in model.registers:
            continue
        want = int(round(js.kp if js.kp is not None else model.default_kp))
        have = bus.read(js.servo_id, Reg.POSITION_P_GAIN, num_retry=READ_RETRIES)
        if have == want:
            continue
        with eeprom_unlocked(bus, js.servo_id):
            bus.write(js.servo_id, Reg.POSITION_P_GAIN, want)
        now = bus.read(js.servo_id, Reg.POSITION_P_GAIN, num_retry=READ_RETRIES)
        if now != want:
            raise GaitbotError(f"servo {js.servo_id} ({js.joint}): position P gain reads {now} after writing "
                               f"{want}; the twin assumes {want}: check the servo's firmware, or set kp = {now} "
                               "in the robot file and evolve again")
        lines.append(f"servo {js.servo_id} ({js.joint}): position P gain set to {want} (was {have}; torque off)")
    return lines


# --- 3.–4. play and stop -----------------------------------------------------------------

@dataclass
class PlayResult:
    """How a play went.

    ``reason``: FINISHED, INTERRUPTED, HARDWARE_ERROR, SERVO_GONE or PORT_LOST; ``message``: one
    line for the user; ``notes``: further lines (a servo whose torque-off was not confirmed, ...). ``switch_errors_s``: shape (switches,), actual sync-write time minus its
    scheduled time, seconds. ``torque_off``: True when every servo confirmed torque off.
    """

    reason: str
    message: str
    switches: int = 0
    switch_errors_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    torque_off: bool = False
    stood: bool = False
    telemetry_rows: int = 0
    notes: list[str] = field(default_factory=list)
    t0_s: float | None = None  # clock time of switch 0 (telemetry's t_s = 0); None if never reached
    missed_reads: int = 0  # reads that got no reply and were skipped (fewer than MAX_MISSES in a row)
    holding: bool = False  # torque deliberately left on (on_exit="hold" after a normal end)
    fault_s: float | None = None  # clock time the fault that stopped the play was detected
    torque_off_s: float | None = None  # clock time torque off was confirmed on every servo

    @property
    def torque_state(self) -> str:
        """``torque off``, ``holding the standing pose`` or ``TORQUE_UNKNOWN``."""
        if self.torque_off:
            return "torque off"
        return "holding the standing pose" if self.holding else TORQUE_UNKNOWN

    @property
    def ok(self) -> bool:
        return self.reason == FINISHED


class _Stop(Exception):
    """Internal: a fault ends the play (reason, message)."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason, self.message = reason, message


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
    from gaitbot.servo.bus import ServoError

    robot = p.robot
    ids = list(robot.servo_ids)
    limits = robot.stall_limits
    runner = _Runner(p, bus, clock=clock, sleep=sleep, telemetry=telemetry, period_s=telemetry_period_s,
                     read_load=read_load, say=say,
                     stall=limits if stall_protection and limits.enabled else None)
    runner.progress = progress
    healths = preflight(bus, robot)
    say(_preflight_summary(healths))
    for line in sync_position_limits(bus, p.calibration) + sync_position_gains(bus, robot):
        say(line)
    runner.check_switch_cost(say)
    reason, message = FINISHED, ""
    rt_note = _enter_realtime() if realtime else None
    try:
        try:
            runner.torque_maybe_on = True  # before the write: a half-done write may have enabled some
            try:
                bus.set_torque(ids, True, num_retry=READ_RETRIES)  # reads torque back; refuses a servo in alarm
            except ServoError as exc:
                if exc.operation == "enable torque":
                    raise _Stop(HARDWARE_ERROR, f"servo {exc.servo_id} "
                                f"({robot.joint_of_id(exc.servo_id)}) would not hold torque: {exc}") from None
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
            raise _Stop(PORT_LOST, f"lost the port ({_port_words(exc)})") from None
    except KeyboardInterrupt:
        reason, message = INTERRUPTED, "stopped by Ctrl-C"
    except _Stop as stop:
        reason, message = stop.reason, stop.message
    result = PlayResult(reason=reason, message=message, switches=runner.switches,
                        switch_errors_s=np.array(runner.switch_errors), telemetry_rows=runner.rows,
                        t0_s=runner.t0, missed_reads=runner.missed_total,
                        fault_s=clock() if reason in FAULTS else None)
    if runner.missed_total:
        result.notes.append(f"{runner.missed_total} read(s) got no reply and were skipped")
    try:
        _safe_stop(runner, result, on_exit=on_exit, ramp_speed_deg_s=ramp_speed_deg_s, reopen=reopen, say=say)
    finally:
        if realtime:
            _leave_realtime(rt_note)
    if rt_note and not isinstance(rt_note, tuple):
        result.notes.append(rt_note)
    return result


#: SCHED_FIFO priority of the play loop with ``realtime=True`` (low among real-time tasks).
REALTIME_PRIORITY = 10


def _enter_realtime():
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


def _leave_realtime(old) -> None:
    if isinstance(old, tuple):
        try:
            os.sched_setscheduler(0, old[0], old[1])
        except OSError:
            pass


class _Runner:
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
        self.stall_since: list[float | None] = [None] * len(self.ids)  # when each joint began to strain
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
            raise _Stop(HARDWARE_ERROR, "; ".join(parts))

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
        from gaitbot.servo.bus import ServoError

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
        from gaitbot.servo.bus import ServoError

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
            return _Stop(SERVO_GONE, f"servo {sid} ({self.robot.joint_of_id(sid)}) stopped answering ({exc})")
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
        """Raise _Stop when a joint has stayed ``stall.error_deg`` from its goal while pushing at
        ``stall.load_pct`` or more for longer than ``stall.timeout_s`` (a blocked horn: the
        servo sets no error bit, it just pushes and heats)."""
        st = self.stall
        if st is None or load_pct is None or self.commanded is None:
            return
        err_deg = np.abs(ticks - self.commanded) / self.ticks_per_deg
        straining = (err_deg > st.error_deg) & (np.abs(load_pct) >= st.load_pct)
        for k, sid in enumerate(self.ids):
            if not straining[k]:
                self.stall_since[k] = None
                continue
            since = self.stall_since[k]
            if since is None:
                self.stall_since[k] = now
            elif now - since > st.timeout_s:
                joint = self.robot.joint_of_id(sid)
                raise _Stop(STALL, f"servo {sid} ({joint}) stalled: {err_deg[k]:.0f}° from its goal at "
                                   f"{abs(load_pct[k]):.0f} % load for {now - since:.1f} s (a blocked leg? free "
                                   "it; limits in the robot file's [stall])")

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


def _safe_stop(runner: _Runner, result: PlayResult, *, on_exit: str, ramp_speed_deg_s: float,
               reopen: Callable[[], object] | None, say: Callable[[str], None]) -> None:
    """Stand, then relax (or hold); records what happened in ``result``.

    After a lost port: one attempt to reopen it (``reopen``), then stand and relax through it.
    After a fault the stand takes at most ``FAULT_STAND_MAX_S``.
    """
    from gaitbot.servo.bus import ServoError

    fault = result.reason in FAULTS
    port_down = result.reason == PORT_LOST
    if port_down:
        port_down = not _reopen_once(runner, result, reopen, say)
    if runner.torque_maybe_on and not port_down:
        try:
            start = runner.commanded if runner.commanded is not None else runner.read_positions()
            neutral = np.array([runner.cal.neutral_ticks()[i] for i in runner.ids], dtype=np.int64)
            speed, least = ramp_speed_deg_s, STOP_MIN_S
            if fault:  # quick: torque must be off within seconds of the fault
                far_deg = float(np.max(np.abs(neutral - start) / runner.ticks_per_deg, initial=0.0))
                speed, least = max(speed, far_deg / FAULT_STAND_MAX_S), min(STOP_MIN_S, FAULT_STAND_MAX_S)
            say("moving to the standing pose (every joint 180°)")
            runner.ramp(start, neutral, speed_deg_s=speed, min_s=least)
            result.stood = True
        except KeyboardInterrupt:
            result.notes.append("second Ctrl-C: skipped the move to the standing pose")
        except ServoError as exc:
            result.notes.append(f"could not reach the standing pose ({exc})")
        except PORT_FAILURES as exc:
            result.notes.append(f"could not reach the standing pose: lost the port ({_port_words(exc)})")
            port_down = True
    if runner.torque_maybe_on and on_exit == "hold" and not fault:
        result.notes.append("torque left on, holding the standing pose (--on-exit hold)")
        result.holding = True
        return
    with _sigint_deferred(result):
        _relax(runner, result, reopen, say, port_down=port_down)
    if runner.reopened and runner.bus is not None:
        try:
            runner.bus.close()
        except Exception:  # noqa: BLE001 - best effort on a port that may be gone again
            pass


def _reopen_once(runner: _Runner, result: PlayResult, reopen, say) -> bool:
    """The one attempt to reopen a lost port; True when ``runner.bus`` is the reopened bus."""
    if reopen is None or runner.reopened:
        return False
    runner.reopened = True
    try:
        runner.bus = reopen()
    except (GaitbotError, *PORT_FAILURES) as exc:
        runner.bus = None
        result.notes.append(f"could not reopen the port ({_port_words(exc)})")
        return False
    say("reopened the port")
    return True


def _relax(runner: _Runner, result: PlayResult, reopen: Callable[[], object] | None, say, *,
           port_down: bool) -> None:
    """Torque off on every servo, read back; after a lost port through the one reopened port."""
    from gaitbot.servo.bus import relax_confirmed

    failed = {sid: "the port is gone" for sid in runner.ids} if runner.bus is None else \
        relax_confirmed(runner.bus, runner.ids)
    if failed and port_down and _reopen_once(runner, result, reopen, say):
        failed = relax_confirmed(runner.bus, runner.ids)
    if failed and len(failed) == len(runner.ids) and len(set(failed.values())) == 1:
        result.notes.append(f"no servo confirmed torque off ({next(iter(failed.values()))})")
    else:
        for sid, why in failed.items():
            result.notes.append(f"servo {sid} ({runner.robot.joint_of_id(sid)}): torque off not confirmed ({why})")
    result.torque_off = not failed
    if not failed:
        result.torque_off_s = runner.clock()


def _port_words(exc: BaseException) -> str:
    """What failed, in a few words: the port error's own message without the bus's fix."""
    from gaitbot.errors import describe_port_failure

    sdk = getattr(exc, "sdk_message", None)
    if sdk:
        return f"{sdk} during {exc.operation}"
    return describe_port_failure(exc)


@contextlib.contextmanager
def _sigint_deferred(result: PlayResult):
    """Hold off Ctrl-C while torque is being turned off (main thread only); a press is noted."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pressed = []
    old = signal.signal(signal.SIGINT, lambda *_: pressed.append(1))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
        if pressed:
            result.notes.append("Ctrl-C while turning torque off: finished turning it off first")


__all__ = ("Plan", "PlayResult", "DeployError", "plan", "format_plan", "check_servos", "preflight", "play", "FINISHED",
           "INTERRUPTED", "HARDWARE_ERROR", "SERVO_GONE", "PORT_LOST", "STALL", "FAULTS", "ON_EXIT")
