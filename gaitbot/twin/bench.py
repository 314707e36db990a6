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
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import mujoco
import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.files import write_text_atomic
from gaitbot.servo.catalog import ServoModel, ServoPhysics
from gaitbot.servo.law import BAM_M1, DATASHEET_V1, SERVO_MODELS, law_for, mujoco_figures
from gaitbot.servo.servo_file import get_servo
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


def servo_figures(servo: str | ServoModel, *, servo_model: str = BAM_M1, kp: float | None = None,
                  vin_v: float | None = None, measured: ServoPhysics | None = None
                  ) -> tuple[dict[str, float], dict[str, float]]:
    """(torque on, torque off) MuJoCo figures of ``servo`` (a catalog name, a servo file or a
    ``ServoModel``) under ``servo_model`` (``measured``: figures in place of its own, bam-m1 only)."""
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


def run_bench(servo: str | ServoModel, goals: GoalLog, pendulum: Pendulum, *, servo_model: str = BAM_M1,
              kp: float | None = None, vin_v: float | None = None, q0_rad: float | None = None,
              measured: ServoPhysics | None = None, exact: bool = True) -> np.ndarray:
    """Play ``goals`` on the bench; the joint angle (rad) at each goal row's time.

    A law with a knee (``ServoLaw.has_knee``) is played exactly when ``exact``: each step the
    position actuator's control is set so that its force is the law's drive torque
    (MuJoCo's position force is gain·(ctrl − q) at the step's q); ``exact=False`` plays the
    twin's linear approximation (``mujoco_figures``), to measure what the twin gives up.
    """
    model = get_servo(servo)
    law = law_for(model, kp=kp, vin_v=vin_v, physics=measured) if servo_model == BAM_M1 else None
    on, off = servo_figures(model, servo_model=servo_model, kp=kp, vin_v=vin_v, measured=measured)
    m = bench_model(on, pendulum, name=model.name)
    d = mujoco.MjData(m)
    dt = float(m.opt.timestep)
    times, goal, enable = goals.per_step(dt)
    d.qpos[0] = goals.goal_rad[0] if q0_rad is None else q0_rad
    q = np.empty(times.size + 1)
    q[0] = d.qpos[0]
    state = True
    per_step = law is not None and exact and (law.has_knee or law.friction_load_ratio > 0.0
                                              or law.stiction_load_ratio > 0.0)
    if per_step:  # drive_torque_nm, scalar: the same formula without numpy's per-call cost
        g, dmax, gain, a = law.duty_per_rad, law.max_duty, on["kp_nm_per_rad"], law.torque_per_duty_nm
        dk = law.duty_knee if law.has_knee else dmax
        s = law.knee_slope if law.has_knee else 1.0
        kc, kl = law.friction_coulomb_nm, law.friction_load_ratio
        ks, ws = law.stiction_load_ratio, law.stiction_speed_rad_s
        wg = law.friction_external_weight * pendulum.gravity_nm  # |w·τ_ext − τ_drive|, τ_ext = −m·g·l·sin q
    goal_list, enable_list = goal.tolist(), enable.tolist()
    for k in range(times.size):
        if enable_list[k] != state:
            state = bool(enable_list[k])
            set_model_servo(m, JOINT, on if state else off)
        if per_step and state:
            qk = float(d.qpos[0])
            duty = min(max(g * (goal_list[k] - qk), -dmax), dmax)
            below = min(max(duty, -dk), dk)
            drive = a * (below + s * (duty - below))
            d.ctrl[0] = qk + drive / gain
            load = abs(wg * math.sin(qk) + drive) if wg else abs(drive)
            if ks > 0.0:  # the friction constraint's budget this step (MuJoCo's frictionloss)
                m.dof_frictionloss[0] = kc + (kl + ks * math.exp(-(float(d.qvel[0]) / ws) ** 2)) * load
            elif kl > 0.0:
                m.dof_frictionloss[0] = kc + kl * load
        else:
            d.ctrl[0] = goal_list[k]
            if per_step and (kl > 0.0 or ks > 0.0):  # limp: only the load's torque loads the gearbox
                load = abs(wg * math.sin(float(d.qpos[0])))
                m.dof_frictionloss[0] = kc + (kl + ks * math.exp(-(float(d.qvel[0]) / ws) ** 2)) * load if wg else kc
        mujoco.mj_step(m, d)
        q[k + 1] = d.qpos[0]
    if not np.isfinite(q).all():
        raise BenchError(f"{model.name}: the bench simulation diverged; check the masses and length")
    return np.interp(goals.t_s, np.append(times, times[-1] + dt), q)


# --- identification from bench logs -------------------------------------------------------

LOG_COLUMNS = GOAL_COLUMNS + ("position_rad",)
#: ``ServoPhysics`` figures ``fit_bench`` can fit (the duty gain and supply are settings, not fitted).
FIT_FIELDS = ("kt_nm_per_a", "resistance_ohm", "armature_kg_m2", "friction_coulomb_nm",
              "friction_viscous_nm_s_per_rad", "duty_knee", "knee_slope", "friction_load_ratio",
              "stiction_load_ratio", "stiction_speed_rad_s", "friction_external_weight")
#: What ``gaitbot identify --bench`` fits by default: the five figures of BAM's m1, the knee
#: and the load-dependent stiction (docs/twin.md: it pays off on held-out gains both ways).
DEFAULT_FIT = FIT_FIELDS[:7] + FIT_FIELDS[8:10]
#: The XL330 file's figures (docs/twin.md, issue 32): the default's, with the load-dependent
#: friction, both load terms on BAM's gearbox torque (``friction_external_weight`` from 1).
GEARBOX_FIT = DEFAULT_FIT + ("friction_load_ratio", "friction_external_weight")
#: Where a fitted knee starts when the base has none (XL330-M288's knee, regressed from the
#: present-PWM readings of its kp 100 and kp 400 logs: docs/twin.md).
KNEE_START = {"duty_knee": 0.2, "knee_slope": 0.5}
#: Where a load-dependent friction starts when the base has none (BAM's m3 figures are of this order).
LOAD_FRICTION_START = 0.1
#: Where a load-dependent stiction starts when the base has none (ratio, speed rad/s).
STICTION_START = {"stiction_load_ratio": 0.1, "stiction_speed_rad_s": 0.3}
#: Where a fitted external weight starts when the base has none: BAM's gearbox torque (w = 1).
EXTERNAL_WEIGHT_START = 1.0
FIT_MAX_EVALS = 300
FIT_F_TOL_RAD = 1e-6


@dataclass(frozen=True)
class BenchLog:
    """A logged bench run: the goals played, the bench, the measured angle at each goal row,
    and the firmware gain and supply it ran at (None: the servo's factory gain / figures' supply)."""

    goals: GoalLog
    pendulum: Pendulum
    position_rad: np.ndarray
    kp: float | None = None
    vin_v: float | None = None
    path: str = ""


@dataclass(frozen=True)
class BenchFit:
    """``physics`` fitted from ``initial`` on ``logs``; each log's mean absolute error (rad)
    with both (``mae_initial_rad``, ``mae_rad``: their means); simulations run."""

    servo: str
    physics: ServoPhysics
    initial: ServoPhysics
    fields: tuple[str, ...]
    log_mae_initial_rad: tuple[float, ...]
    log_mae_rad: tuple[float, ...]
    evaluations: int

    @property
    def mae_rad(self) -> float:
        return float(np.mean(self.log_mae_rad))

    @property
    def mae_initial_rad(self) -> float:
        return float(np.mean(self.log_mae_initial_rad))

    def figures(self) -> dict[str, float | None]:
        """The fitted figures (a servo file's [physics])."""
        return {f: getattr(self.physics, f) for f in self.fields}

    def summary(self) -> str:
        lines = [f"{self.servo}: mean absolute error {1000 * self.mae_rad:.2f} mrad "
                 f"(base figures: {1000 * self.mae_initial_rad:.2f} mrad), {self.evaluations} simulations"]
        for f in self.fields:
            was = getattr(self.initial, f)
            lines.append(f"  {f:<31} {getattr(self.physics, f):.6g} (was {'none' if was is None else f'{was:.6g}'})")
        return "\n".join(lines)


def read_log_csv(path: str | os.PathLike, pendulum: Pendulum, *, kp: float | None = None,
                 vin_v: float | None = None) -> BenchLog:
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
    return BenchLog(goals=goals, pendulum=pendulum, position_rad=q, kp=kp, vin_v=vin_v, path=str(path))


def read_bam_log(path: str | os.PathLike) -> BenchLog:
    """A BAM log (github.com/Rhoban/bam, its JSON as recorded): ``mass``, ``length``, ``kp``,
    ``vin`` and optional ``arm_mass`` (absent = 0), and ``entries`` with ``timestamp`` (s),
    ``goal_position`` and ``position`` (rad) and ``torque_enable``. Read as it is."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise BenchError(f"{path}: cannot read ({exc.strerror}); give a BAM log (.json) or a bench CSV") from None
    except json.JSONDecodeError as exc:
        raise BenchError(f"{path}: not valid JSON ({exc.msg}, line {exc.lineno}); is this a BAM log?") from None
    if not isinstance(data, dict):
        raise BenchError(f"{path}: a BAM log is a JSON object with mass, length, kp, vin and entries")
    missing = [k for k in ("mass", "length", "kp", "entries") if k not in data]
    if missing:
        raise BenchError(f"{path}: BAM log has no {missing[0]!r}; expected mass, length, kp, vin and entries")
    entries = data["entries"]
    if not isinstance(entries, list) or len(entries) < 2:
        raise BenchError(f"{path}: entries: a bench run needs at least 2 entries")
    cols = ("timestamp", "goal_position", "position", "torque_enable")
    try:
        arr = np.array([[float(e[c]) for c in cols] for e in entries])
    except (KeyError, TypeError, ValueError):
        raise BenchError(f"{path}: an entry lacks a number for one of {', '.join(cols)}") from None
    if not np.isfinite(arr).all():
        raise BenchError(f"{path}: an entry holds a value that is not finite")
    bad = np.flatnonzero(np.diff(arr[:, 0]) <= 0)
    if bad.size:
        raise BenchError(f"{path}: timestamps do not increase at entry {bad[0] + 1}")
    for k in ("kp", "vin"):
        v = data.get(k)
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0):
            raise BenchError(f"{path}: {k}: {v!r} must be a positive number")
    pendulum = Pendulum(mass_kg=data["mass"], arm_mass_kg=data.get("arm_mass", 0.0), length_m=data["length"])
    goals = GoalLog(t_s=arr[:, 0], goal_rad=arr[:, 1], enable=arr[:, 3] > 0.5)
    vin = data.get("vin")
    return BenchLog(goals=goals, pendulum=pendulum, position_rad=arr[:, 2], kp=float(data["kp"]),
                    vin_v=None if vin is None else float(vin), path=str(path))


def read_bench_log(path: str | os.PathLike, *, pendulum: Pendulum | None = None, kp: float | None = None,
                   vin_v: float | None = None) -> BenchLog:
    """A ``.json`` BAM log (it carries its own bench, gain and supply: the flags must not be given)
    or a bench CSV (``pendulum`` required, ``kp`` and ``vin_v`` its settings)."""
    if str(path).lower().endswith(".json"):
        if pendulum is not None or kp is not None or vin_v is not None:
            raise BenchError(f"{path}: a BAM log carries its own mass, length, kp and vin; "
                             "give the bench flags only with CSV logs")
        return read_bam_log(path)
    if pendulum is None:
        raise BenchError(f"{path}: a bench CSV needs the bench: --mass KG and --length M (and --kp, --vin)")
    return read_log_csv(path, pendulum, kp=kp, vin_v=vin_v)


def log_mae_rad(servo: str | ServoModel, log: BenchLog, *, measured: ServoPhysics | None = None) -> float:
    """Mean absolute angle error of one log replayed at its own gain and supply, started where it starts."""
    q = run_bench(servo, log.goals, log.pendulum, kp=log.kp, vin_v=log.vin_v, measured=measured,
                  q0_rad=float(log.position_rad[0]))
    return float(np.mean(np.abs(q - log.position_rad)))


def bench_mae_rad(servo: str | ServoModel, logs: Sequence[BenchLog], *, measured: ServoPhysics | None = None) -> float:
    """Mean over ``logs`` of each run's mean absolute angle error (``log_mae_rad``)."""
    return float(np.mean([log_mae_rad(servo, log, measured=measured) for log in logs]))


def fit_bench(servo: str | ServoModel, logs: Sequence[BenchLog], *, fields: Sequence[str] = DEFAULT_FIT,
              max_evals: int = FIT_MAX_EVALS, progress: Callable[[int, float], None] | None = None) -> BenchFit:
    """Fit ``fields`` of ``servo``'s physics to bench ``logs``, each at its own gain, supply and
    bench, all together (see module doc); starts from the servo's own figures.

    A figure that is 0 in the catalog (the datasheet fallback's friction) starts at 1 % of the
    stall torque (Coulomb) or of the back-EMF damping (viscous); a knee the base lacks starts
    at ``KNEE_START``. Nelder–Mead runs half its budget, then restarts from its best point.
    ``progress(evaluations, best_mae_rad)`` is told after each simulation of all logs.
    """
    fields = tuple(fields)
    bad = [f for f in fields if f not in FIT_FIELDS]
    if bad or not fields:
        raise BenchError(f"fit: {bad[0] if bad else 'nothing'} is not a figure to fit; choose from {', '.join(FIT_FIELDS)}")
    if not logs:
        raise BenchError("fit: no bench log; give at least one --log")
    model = get_servo(servo)
    start = model.physics
    floor = {"friction_coulomb_nm": 0.01 * start.stall_torque_nm,
             "friction_viscous_nm_s_per_rad": 0.01 * start.kt_nm_per_a ** 2 / start.resistance_ohm}
    first = {f: (KNEE_START[f] if f in KNEE_START and start.duty_knee is None else getattr(start, f)) for f in fields}
    if "friction_load_ratio" in fields and start.friction_load_ratio == 0.0:
        first["friction_load_ratio"] = LOAD_FRICTION_START
    if start.stiction_load_ratio == 0.0:
        first.update({f: v for f, v in STICTION_START.items() if f in fields})
    if "friction_external_weight" in fields and start.friction_external_weight == 0.0:
        first["friction_external_weight"] = EXTERNAL_WEIGHT_START
    initial = dataclasses.replace(start, **{f: max(v, floor.get(f, 0.0)) for f, v in first.items()})
    cache: dict[tuple, float] = {}
    best = [math.inf]

    def candidate(x: np.ndarray) -> ServoPhysics:
        return dataclasses.replace(initial, **dict(zip(fields, np.exp(x).tolist())),
                                   cite=f"fitted by gaitbot identify --bench from {initial.cite}")

    def f(x: np.ndarray) -> float:
        key = tuple(np.round(x, 9))
        if key not in cache:
            p = candidate(x)
            if p.duty_knee is not None and (p.duty_knee > p.max_duty or p.knee_slope > 1.0):
                cache[key] = math.inf  # outside the law's range: a knee above full duty, a convex bend
            else:
                try:
                    cache[key] = bench_mae_rad(model, logs, measured=p)
                except BenchError:  # a diverging candidate scores badly, never stops the fit
                    cache[key] = math.inf
            best[0] = min(best[0], cache[key])
            if progress is not None:
                progress(len(cache), best[0])
        return cache[key]

    x0 = np.log([getattr(initial, k) for k in fields])
    x1, _ = nelder_mead(f, x0, step=math.log(1.5), max_evals=max_evals // 2, f_tol=FIT_F_TOL_RAD)
    xb, _ = nelder_mead(f, x1, step=math.log(1.2), max_evals=max_evals - max_evals // 2, f_tol=FIT_F_TOL_RAD)
    fitted = candidate(xb)
    return BenchFit(servo=model.name, physics=fitted, initial=start, fields=fields,
                    log_mae_initial_rad=tuple(log_mae_rad(model, log) for log in logs),
                    log_mae_rad=tuple(log_mae_rad(model, log, measured=fitted) for log in logs),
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
