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

``fit_bench`` (``gaitbot identify --bench``) fits a servo's physics to logged bench runs:
Nelder–Mead on the logarithms of the chosen ``ServoPhysics`` figures, minimising the mean
absolute angle error (BAM's criterion), every candidate played on this same bench.

Goals are held from their time until the next row's (zero-order hold on the 1/450 s
physics steps); the bench starts at rest at the first goal. Positions are reported at the
goal rows' times (linear between steps).
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import mujoco
import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.files import write_text_atomic
from gaitbot.servo.catalog import ServoPhysics, get_servo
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
        """Gravity's torque on the joint (N·m) at angle ``q_rad``; ``dq_rad_s`` is taken because
        ``servo.law.integrate`` calls a load as ``load_torque(q, dq)``, and gravity ignores it."""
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
    try:
        return write_text_atomic(Path(path), "\n".join(lines) + "\n")
    except OSError as exc:
        raise BenchError(f"{path}: cannot write ({exc.strerror}); choose another --out") from None


def servo_figures(servo: str, *, servo_model: str = BAM_M1, kp: float | None = None,
                  vin_v: float | None = None, measured: ServoPhysics | None = None
                  ) -> tuple[dict[str, float], dict[str, float]]:
    """(torque on, torque off) MuJoCo figures of ``servo`` under ``servo_model`` (``measured``:
    figures in place of the catalog's, bam-m1 only)."""
    if servo_model == BAM_M1:
        law = law_for(servo, kp=kp, vin_v=vin_v, physics=measured)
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
              kp: float | None = None, vin_v: float | None = None, q0_rad: float | None = None,
              measured: ServoPhysics | None = None) -> np.ndarray:
    """Play ``goals`` on the bench; the joint angle (rad) at each goal row's time."""
    on, off = servo_figures(servo, servo_model=servo_model, kp=kp, vin_v=vin_v, measured=measured)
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


# --- identification from bench logs -------------------------------------------------------

LOG_COLUMNS = GOAL_COLUMNS + ("position_rad",)
#: ``ServoPhysics`` figures ``fit_bench`` can fit (the duty gain and supply are settings, not fitted).
FIT_FIELDS = ("kt_nm_per_a", "resistance_ohm", "armature_kg_m2", "friction_coulomb_nm",
              "friction_viscous_nm_s_per_rad")
FIT_MAX_EVALS = 200
FIT_F_TOL_RAD = 1e-6


@dataclass(frozen=True)
class BenchLog:
    """A logged bench run: the goals played, the bench, and the measured angle at each goal row."""

    goals: GoalLog
    pendulum: Pendulum
    position_rad: np.ndarray


@dataclass(frozen=True)
class BenchFit:
    """``physics`` fitted from ``initial``; mean absolute error (rad) at both; simulations run."""

    servo: str
    physics: ServoPhysics
    initial: ServoPhysics
    fields: tuple[str, ...]
    mae_rad: float
    mae_initial_rad: float
    evaluations: int

    def summary(self) -> str:
        lines = [f"{self.servo}: mean absolute error {1000 * self.mae_rad:.2f} mrad "
                 f"(catalog figures: {1000 * self.mae_initial_rad:.2f} mrad), {self.evaluations} simulations"]
        for f in self.fields:
            lines.append(f"  {f:<31} {getattr(self.physics, f):.6g} (was {getattr(self.initial, f):.6g})")
        return "\n".join(lines)


def read_log_csv(path: str | os.PathLike, pendulum: Pendulum) -> BenchLog:
    """A bench log: GOAL.csv's columns plus ``position_rad`` (the measured angle)."""
    goals = read_goal_csv(path)
    rows = list(csv.reader(Path(path).read_text(encoding="utf-8").splitlines()))
    header = [h.strip() for h in rows[0]]
    if "position_rad" not in header:
        raise BenchError(f"{path}: header has no column 'position_rad'; a bench log has {','.join(LOG_COLUMNS)}")
    c = header.index("position_rad")
    try:
        q = np.array([float(r[c]) for r in rows[1:] if r and any(x.strip() for x in r)])
    except (IndexError, ValueError):
        raise BenchError(f"{path}: a position_rad value is not a number") from None
    if not np.isfinite(q).all():
        raise BenchError(f"{path}: a position_rad value is not finite")
    return BenchLog(goals=goals, pendulum=pendulum, position_rad=q)


def bench_mae_rad(servo: str, logs: Sequence[BenchLog], *, kp: float | None = None, vin_v: float | None = None,
                  measured: ServoPhysics | None = None) -> float:
    """Mean over ``logs`` of each run's mean absolute angle error, the bench started where the log starts."""
    errs = [np.mean(np.abs(run_bench(servo, log.goals, log.pendulum, kp=kp, vin_v=vin_v, measured=measured,
                                     q0_rad=float(log.position_rad[0])) - log.position_rad)) for log in logs]
    return float(np.mean(errs))


def fit_bench(servo: str, logs: Sequence[BenchLog], *, fields: Sequence[str] = FIT_FIELDS,
              kp: float | None = None, vin_v: float | None = None, max_evals: int = FIT_MAX_EVALS) -> BenchFit:
    """Fit ``fields`` of ``servo``'s physics to bench ``logs`` (see module doc); starts from the catalog.

    A figure that is 0 in the catalog (the datasheet fallback's friction) starts at 1 % of the
    stall torque (Coulomb) or of the back-EMF damping (viscous).
    """
    fields = tuple(fields)
    bad = [f for f in fields if f not in FIT_FIELDS]
    if bad or not fields:
        raise BenchError(f"fit: {bad[0] if bad else 'nothing'} is not a figure to fit; choose from {', '.join(FIT_FIELDS)}")
    if not logs:
        raise BenchError("fit: no bench log; give at least one --log")
    start = get_servo(servo).physics
    floor = {"friction_coulomb_nm": 0.01 * start.stall_torque_nm,
             "friction_viscous_nm_s_per_rad": 0.01 * start.kt_nm_per_a ** 2 / start.resistance_ohm}
    initial = dataclasses.replace(start, **{f: max(getattr(start, f), floor.get(f, 0.0)) for f in fields})
    cache: dict[tuple, float] = {}

    def candidate(x: np.ndarray) -> ServoPhysics:
        return dataclasses.replace(initial, **dict(zip(fields, np.exp(x).tolist())), cite=f"fitted by gaitbot identify --bench from {initial.cite}")

    def f(x: np.ndarray) -> float:
        key = tuple(np.round(x, 9))
        if key not in cache:
            try:
                cache[key] = bench_mae_rad(servo, logs, kp=kp, vin_v=vin_v, measured=candidate(x))
            except BenchError:  # a diverging candidate scores badly, never stops the fit
                cache[key] = math.inf
        return cache[key]

    x0 = np.log([getattr(initial, k) for k in fields])
    best, fbest = nelder_mead(f, x0, step=math.log(1.5), max_evals=max_evals, f_tol=FIT_F_TOL_RAD)
    return BenchFit(servo=get_servo(servo).name, physics=candidate(best), initial=start, fields=fields,
                    mae_rad=fbest, mae_initial_rad=bench_mae_rad(servo, logs, kp=kp, vin_v=vin_v),
                    evaluations=len(cache))


def nelder_mead(f: Callable[[np.ndarray], float], x0: np.ndarray, *, step: float, max_evals: int,
                f_tol: float) -> tuple[np.ndarray, float]:
    """Minimise ``f`` from ``x0`` (standard coefficients 1, 2, ½, ½); returns (x, f(x))."""
    n = x0.size
    pts = [x0.copy()] + [x0 + step * np.eye(n)[i] for i in range(n)]
    vals = [f(p) for p in pts]
    evals = n + 1
    while evals < max_evals:
        order = np.argsort(vals)
        pts = [pts[i] for i in order]
        vals = [vals[i] for i in order]
        if abs(vals[-1] - vals[0]) < f_tol:
            break
        centroid = np.mean(pts[:-1], axis=0)
        xr = centroid + (centroid - pts[-1])
        fr = f(xr)
        evals += 1
        if fr < vals[0]:
            xe = centroid + 2.0 * (centroid - pts[-1])
            fe = f(xe)
            evals += 1
            pts[-1], vals[-1] = (xe, fe) if fe < fr else (xr, fr)
        elif fr < vals[-2]:
            pts[-1], vals[-1] = xr, fr
        else:
            xc = centroid + 0.5 * (pts[-1] - centroid)
            fc = f(xc)
            evals += 1
            if fc < vals[-1]:
                pts[-1], vals[-1] = xc, fc
            else:
                for i in range(1, n + 1):
                    pts[i] = pts[0] + 0.5 * (pts[i] - pts[0])
                    vals[i] = f(pts[i])
                    evals += 1
    i = int(np.argmin(vals))
    return pts[i], vals[i]
