"""A deploy played in the twin: what ``gaitbot deploy`` does to the robot, step for step.

Two uses, one timeline (the player's, mirrored as ``gaitbot.hil.compare`` mirrors it: hil does
not import deploy):

* ``play_deploy``: a gait played as ``gaitbot deploy --duration S`` plays it on the robot a
  calibration describes, in its twin (its servos, its ``[world]``): torque on, the ramp to
  pose 0, a switch every ``pose_s / tempo`` for ``ceil(S / period)`` switches, the move to the
  standing pose (≥ ``STOP_MIN_S``, ≤ 30°/s), torque off. ``travelled_m`` is what the
  twin-driven emulator reports for that deploy (``travelled X.XX m``: planar, from where the
  robot stood when torque came on to where it is at torque off) and what a tape measures on
  a bench. ``gaitbot simulate GAIT --robot R`` prints it as ``distance_m``.
* ``replay_log``: a deploy telemetry log's commands replayed the same way, with the twin's
  present angles and loads sampled at the log's rows, and the travel at torque off: what
  ``gaitbot fit-twin`` compares with the log and the measured distance.

With the twin-driven emulator on the virtual clock, both reproduce the deploy exactly
(``tests/hil/test_fit.py``): the same physics from the same start with the same command times.
The log does not record when the play ended: it is taken as its last switch's full period
(the schedule's ``duration_s = n_switches × period``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from gaitbot.gait import Gait
from gaitbot.hil.compare import STOP_MIN_S, _Clock, infer_pose_s, ramp_goals, ramp_in, read_log
from gaitbot.hil.twin_servos import TwinServos
from gaitbot.robot import Calibration


@dataclass(frozen=True)
class Played:
    """A deploy in the twin: ``travelled_m`` (planar, torque on → torque off, m), ``upright`` at
    the end, ``t0_s`` (first switch) and ``end_s`` (torque off), seconds after torque on."""

    travelled_m: float
    upright: bool
    t0_s: float
    end_s: float


def _stop(twin: TwinServos, clock: _Clock, t_end: float) -> Played:
    """The player's end: at ``t_end`` the move to the standing pose, then torque off."""
    neutral = twin.calibration.angles_to_ticks(np.full(twin.n_joints, 180.0), check=False)
    t_off = ramp_goals(twin, clock, t_end, neutral, min_s=STOP_MIN_S)
    clock.t = t_off
    twin.set_torque(False)
    rep = twin.report()
    twin.close()
    return Played(travelled_m=rep["travelled_m"], upright=rep["upright"], t0_s=math.nan, end_s=t_off)


def play_deploy(calibration: Calibration, gait: Gait, *, duration_s: float, tempo: float = 1.0,
                servo_params=None, world: Mapping[str, float] | None = None, seed: int = 0) -> Played:
    """``gait`` played as ``gaitbot deploy --duration duration_s --tempo tempo`` plays it, in the
    twin of the robot ``calibration`` describes (``world``: default the robot file's)."""
    calibration.robot.check_gait(gait)
    period = gait.pose_s / float(tempo)
    n = max(1, math.ceil(duration_s / period - 1e-9))
    ticks = calibration.angles_to_ticks(gait.angles_deg)
    clock = _Clock()
    twin = TwinServos(calibration, clock=clock.now, servo_params=servo_params, world=world, seed=seed,
                      background=False)
    twin.push_state = False  # no bus
    t0 = ramp_in(twin, clock, ticks[0])
    for i in range(n):
        clock.t = t0 + i * period
        twin.set_goals(ticks[i % gait.n_poses])
    p = _stop(twin, clock, t0 + n * period)
    return Played(p.travelled_m, p.upright, t0, p.end_s)


@dataclass(frozen=True)
class Log:
    """A deploy telemetry log, read once: ``t_s`` (n,) s after t0, ``switch`` (n,) index,
    ``cmd_deg``, ``present_deg``, ``load`` (n, J) (load as logged; NaN where not read),
    ``pose_s`` the period, the commands per switch in ticks (``cmd_ticks``: switch → (J,))."""

    path: str
    t_s: np.ndarray
    switch: np.ndarray
    cmd_deg: np.ndarray
    present_deg: np.ndarray
    load: np.ndarray
    pose_s: float
    cmd_ticks: Mapping[int, np.ndarray]

    @property
    def n_switches(self) -> int:
        return int(self.switch.max()) + 1

    @property
    def duration_s(self) -> float:
        return self.n_switches * self.pose_s


def read_loads(path: str | os.PathLike, joints, n_rows: int) -> np.ndarray:
    """The ``load_*_pct`` columns (n_rows, J) of a telemetry CSV, NaN where empty or absent,
    in file order (``read_log`` has checked the rows)."""
    lines = [ln for ln in open(path, encoding="utf-8").read().splitlines()[1:] if ln.strip()]
    header = open(path, encoding="utf-8").readline().strip().split(",")
    out = np.full((n_rows, len(joints)), np.nan)
    for k, j in enumerate(joints):
        name = f"load_{j}_pct"
        if name not in header:
            continue
        c = header.index(name)
        for r, line in enumerate(lines[:n_rows]):
            cell = line.split(",")[c]
            if cell:
                out[r, k] = float(cell)
    return out


def load_log(path: str | os.PathLike, calibration: Calibration, *, pose_s: float | None = None) -> Log:
    """Read a telemetry log for ``calibration.robot`` (``gaitbot.hil.compare.read_log``'s checks)."""
    joints = calibration.robot.joint_names
    t_s, switch, cmd, present = read_log(path, joints)
    load = read_loads(path, joints, t_s.size)
    pose_s = infer_pose_s(t_s, switch) if pose_s is None else float(pose_s)
    order = np.argsort(t_s, kind="stable")
    cmd_ticks = {int(i): calibration.angles_to_ticks(cmd[switch == i][0], check=False) for i in np.unique(switch)}
    return Log(path=str(path), t_s=t_s[order], switch=switch[order], cmd_deg=cmd[order],
               present_deg=present[order], load=load[order], pose_s=pose_s, cmd_ticks=cmd_ticks)


@dataclass(frozen=True)
class Replayed:
    """A log replayed in the twin: ``present_deg``, ``load`` (n, J) at the log's rows, and the
    deploy's ``travelled_m`` / ``upright`` at torque off."""

    present_deg: np.ndarray
    load: np.ndarray
    travelled_m: float
    upright: bool


def replay_log(log: Log, calibration: Calibration, *, world: Mapping[str, Any] | None = None,
               servo_params=None, seed: int = 0) -> Replayed:
    """Replay ``log``'s commands in the twin (``world``: default the robot file's): the deploy's
    timeline (module doc), the twin's present angles and loads sampled at every row."""
    clock = _Clock()
    twin = TwinServos(calibration, clock=clock.now, servo_params=servo_params, world=world, seed=seed,
                      background=False)
    twin.push_state = False  # no bus: the twin is read directly
    t0 = ramp_in(twin, clock, log.cmd_ticks[min(log.cmd_ticks)])
    events = [(t0 + i * log.pose_s, 0, i) for i in log.cmd_ticks] + [(t0 + t, 1, n) for n, t in enumerate(log.t_s)]
    events.sort()
    present = np.empty_like(log.present_deg)
    load = np.empty_like(log.load)
    for t, kind, i in events:
        clock.t = t
        if kind == 0:
            twin.set_goals(log.cmd_ticks[i])
        else:
            with twin.lock:
                twin.sync()
                present[i] = twin.joint_angles_deg()
                load[i] = twin.present_load()
    p = _stop(twin, clock, t0 + log.duration_s)
    return Replayed(present_deg=present, load=load, travelled_m=p.travelled_m, upright=p.upright)
