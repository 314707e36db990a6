"""The plan: a gait checked against a robot and its calibration, turned into ticks and a schedule.

Pure: ``plan`` opens no port. It refuses a gait for another model or with other joints,
turns every pose into ticks through the calibration (the one angle → tick mapping; a tick
outside the soft limits is refused naming the joint, the angle and the pose) and builds the
absolute schedule (``gaitbot.deploy.schedule``). ``format_plan`` is the dry run's text.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitbot.deploy.schedule import Schedule, make_schedule
from gaitbot.gait import Gait
from gaitbot.robot import Calibration, Robot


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


