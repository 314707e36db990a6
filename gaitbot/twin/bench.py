"""A virtual one-joint servo test bench, like BAM's pendulum (github.com/Rhoban/bam, bam/testbench.py).

A point mass ``mass_kg`` at ``length_m`` on an arm of ``arm_mass_kg`` (a uniform rod), hinge
horizontal. Angle 0 hangs the arm straight down, positive counter-clockwise; gravity's
torque is −(m + m_arm/2)·g·l·sin q, the inertia about the hinge m·l² + m_arm·l²/3.

The joint is built by the twin's own path (``gaitbot.twin.build.figures_class`` and
``add_servo_joint``, the world of ``gaitbot.twin.physics``) with the figures of
``gaitbot.servo.law.mujoco_figures`` (``bam-m1``) or of the datasheet-v1 twin
(``gains_from``), so it runs exactly what a creature's joints run. Torque off (a goal row
with ``torque_enable = 0``): the motor gives no torque (bam-m1: no back-EMF braking either,
as BAM's ``compute_torque``; datasheet-v1: the gearbox damping stays, the hil emulator's
reading); friction and rotor inertia stay.

Goals are held from their time until the next row's (zero-order hold on the 1/450 s
physics steps); the bench starts at rest at the first goal. Positions are reported at the
goal rows' times (linear between steps).
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.files import write_text_atomic
from gaitbot.servo.catalog import get_servo
from gaitbot.servo.law import BAM_M1, DATASHEET_V1, SERVO_MODELS, law_for, mujoco_figures
from gaitbot.twin import physics
from gaitbot.twin.build import add_servo_joint, figures_class, gains_from, set_model_servo
from gaitbot.twin.morphology import DEFAULT_SATURATION_DEG, DEFAULT_TIME_CONSTANT_S

JOINT = "servo"
GOAL_COLUMNS = ("t", "goal_rad", "torque_enable")
OUT_COLUMNS = ("t", "position_rad")
_MIN_INERTIA = 1e-9  # MuJoCo needs a positive body inertia; a bare point mass has none about its centre


class BenchError(GaitbotError):
    """Bad bench input: names the file, row or argument and the fix."""


@dataclass(frozen=True)
class Pendulum:
    """The bench's load: point mass ``mass_kg`` at ``length_m`` on an arm (rod) of ``arm_mass_kg``."""

    mass_kg: float
    arm_mass_kg: float
    length_m: float

    def __post_init__(self) -> None:
        for name in ("mass_kg", "arm_mass_kg", "length_m"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise BenchError(f"{name.removesuffix('_kg').removesuffix('_m').replace('_', '-')}: {v!r} "
                                 "must be a number ≥ 0")
        if self.length_m <= 0:
            raise BenchError(f"length: {self.length_m!r} must be a positive number of metres")
        if self.mass_kg + self.arm_mass_kg <= 0:
            raise BenchError("mass and arm-mass are both 0: give the pendulum some mass")

    @property
    def inertia_kg_m2(self) -> float:
        """About the hinge: m·l² + m_arm·l²/3."""
        return (self.mass_kg + self.arm_mass_kg / 3.0) * self.length_m ** 2

    @property
    def gravity_nm(self) -> float:
        """(m + m_arm/2)·g·l: gravity's torque is −this·sin q."""
        return (self.mass_kg + self.arm_mass_kg / 2.0) * physics.GRAVITY_M_S2 * self.length_m

    def load_torque_nm(self, q_rad, dq_rad_s=0.0):
        return -self.gravity_nm * np.sin(q_rad)


@dataclass(frozen=True)
class GoalLog:
    """Goal rows: times (s, strictly increasing), goal angles (rad), torque enable (bool)."""

    t_s: np.ndarray
    goal_rad: np.ndarray
    enable: np.ndarray

    def per_step(self, dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(step times, goal, enable) held over each physics step from t_s[0] to t_s[-1]."""
        n = max(1, int(math.ceil((self.t_s[-1] - self.t_s[0]) / dt_s - 1e-9)))
        times = self.t_s[0] + dt_s * np.arange(n)
        row = np.searchsorted(self.t_s, times + 1e-12, side="right") - 1
        return times, self.goal_rad[row], self.enable[row]


def read_goal_csv(path: str | os.PathLike) -> GoalLog:
    """A GOAL.csv: header ``t,goal_rad,torque_enable`` (extra columns ignored), one row a sample."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise BenchError(f"{path}: cannot read ({exc.strerror}); give a CSV with columns "
                         f"{','.join(GOAL_COLUMNS)}") from None
    rows = list(csv.reader(text.splitlines()))
    if not rows:
        raise BenchError(f"{path}: empty; expected a header {','.join(GOAL_COLUMNS)} and rows")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in GOAL_COLUMNS if c not in header]
    if missing:
        raise BenchError(f"{path}: header has no column {missing[0]!r}; expected {','.join(GOAL_COLUMNS)}")
    cols = [header.index(c) for c in GOAL_COLUMNS]
    data = []
    for n, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        try:
            vals = [float(row[c]) for c in cols]
        except (IndexError, ValueError):
            raise BenchError(f"{path}: line {n}: {','.join(row)!r} is not three numbers "
                             f"{','.join(GOAL_COLUMNS)}") from None
        if not all(math.isfinite(v) for v in vals):
            raise BenchError(f"{path}: line {n}: not a finite number")
        if vals[2] not in (0.0, 1.0):
            raise BenchError(f"{path}: line {n}: torque_enable {row[cols[2]]!r} must be 0 or 1")
        data.append(vals)
    if len(data) < 2:
        raise BenchError(f"{path}: {len(data)} data row(s); a bench run needs at least 2")
    arr = np.array(data)
    bad = np.flatnonzero(np.diff(arr[:, 0]) <= 0)
    if bad.size:
        raise BenchError(f"{path}: time does not increase at row {bad[0] + 2} "
                         f"({arr[bad[0], 0]:g} s then {arr[bad[0] + 1, 0]:g} s); sort the rows by t")
    return GoalLog(t_s=arr[:, 0], goal_rad=arr[:, 1], enable=arr[:, 2] > 0.5)


def write_positions_csv(path: str | os.PathLike, t_s: np.ndarray, position_rad: np.ndarray) -> Path:
    """OUT.csv: ``t,position_rad``, written atomically."""
    lines = [",".join(OUT_COLUMNS)] + [f"{t:.9g},{q:.9g}" for t, q in zip(t_s, position_rad)]
    return write_text_atomic(Path(path), "\n".join(lines) + "\n")


def servo_figures(servo: str, *, servo_model: str = BAM_M1, kp: float | None = None,
                  vin_v: float | None = None) -> tuple[dict[str, float], dict[str, float]]:
    """(torque on, torque off) MuJoCo figures of ``servo`` under ``servo_model``."""
    if servo_model == BAM_M1:
        law = law_for(servo, kp=kp, vin_v=vin_v)
        return mujoco_figures(law), mujoco_figures(law, enabled=False)
    if servo_model != DATASHEET_V1:
        raise BenchError(f"servo model {servo_model!r}: known: {', '.join(SERVO_MODELS)}")
    m = get_servo(servo)
    on = gains_from(m.stall_torque_nm, saturation_rad=math.radians(DEFAULT_SATURATION_DEG),
                    speed_rad_s=m.no_load_speed_rad_s, time_constant_s=DEFAULT_TIME_CONSTANT_S)
    return on, {**on, "kp_nm_per_rad": 0.0, "force_limit_nm": 0.0}


def bench_model(figures: dict[str, float], pendulum: Pendulum, name: str = "bench") -> mujoco.MjModel:
    """The one-joint bench: the twin's world, a servo joint with ``figures``, the pendulum."""
    spec = mujoco.MjSpec()
    spec.modelname = f"bench-{name}"
    spec.compiler.degree = False
    physics.apply_options(spec)
    cls = figures_class(spec, name, figures, ctrl_range_rad=(-4.0 * math.pi, 4.0 * math.pi), joint_range_rad=None)
    arm = spec.worldbody.add_body(name=JOINT, pos=[0.0, 0.0, 0.0])
    add_servo_joint(spec, arm, JOINT, cls)
    total = pendulum.mass_kg + pendulum.arm_mass_kg
    c = (pendulum.mass_kg * pendulum.length_m + pendulum.arm_mass_kg * pendulum.length_m / 2.0) / total
    i_c = max(pendulum.inertia_kg_m2 - total * c * c, _MIN_INERTIA)  # about the centre of mass
    arm.explicitinertial = True
    arm.mass = total
    arm.ipos = [0.0, 0.0, -c]
    arm.inertia = [i_c, i_c, i_c]
    return spec.compile()


def run_bench(servo: str, goals: GoalLog, pendulum: Pendulum, *, servo_model: str = BAM_M1,
              kp: float | None = None, vin_v: float | None = None, q0_rad: float | None = None) -> np.ndarray:
    """Play ``goals`` on the bench; the joint angle (rad) at each goal row's time."""
    on, off = servo_figures(servo, servo_model=servo_model, kp=kp, vin_v=vin_v)
    m = bench_model(on, pendulum, name=get_servo(servo).name)
    d = mujoco.MjData(m)
    dt = float(m.opt.timestep)
    times, goal, enable = goals.per_step(dt)
    d.qpos[0] = goals.goal_rad[0] if q0_rad is None else q0_rad
    q = np.empty(times.size + 1)
    q[0] = d.qpos[0]
    state = True
    for k in range(times.size):
        if enable[k] != state:
            state = bool(enable[k])
            set_model_servo(m, JOINT, on if state else off)
        d.ctrl[0] = goal[k]
        mujoco.mj_step(m, d)
        q[k + 1] = d.qpos[0]
    if not np.isfinite(q).all():
        raise BenchError(f"{servo}: the bench simulation diverged; check the masses and length")
    return np.interp(goals.t_s, np.append(times, times[-1] + dt), q)
