"""The servo law: one DC-motor servo under its firmware's position loop (BAM's model "m1").

Pure numpy, no MuJoCo: the twin (``gaitbot.twin.build``) maps it onto MuJoCo joints and
actuators, the bench (``gaitbot.twin.bench``) checks that mapping against ``integrate``
here. Figures from the catalog (``gaitbot.servo.catalog.ServoPhysics``), per joint the
firmware P gain ``kp`` and the supply ``vin_v`` from the robot file.

Duclusaud & Passault, "Extended Friction Models for the Physics Simulation of Servo
Actuators" (2024), §III (github.com/Rhoban/bam, ``bam/actuator.py``
``VoltageControlledActuator``, ``bam/model.py`` m1, ``bam/simulate.py``)::

    duty     = clip(kp · g · (q* − q), −d_max, +d_max)             the firmware's P law
    τ_motor  = kt · (V · duty − kt · ω) / R                         DC motor with back-EMF
    τ_fric   = −sign(τ_stop) · min(|τ_stop|, Kc + Kv · |ω|)         Coulomb + viscous budget
    (I_load + armature) · dω/dt = τ_motor + τ_load + τ_fric

Measured servos (servo files, ``gaitbot.servo.servo_file``) may add a knee in the duty →
torque map (issue 32): the XL330-M288's present PWM is exactly kp·g·(q* − q) (BAM's logs
record it), yet the torque that PWM gives, regressed from the same logs, rises by only about
half as much per unit of duty above ~0.2 as below (at kp 100 and kp 400 alike)::

    duty_eff = sat(duty, d_k) + s · (duty − sat(duty, d_k))          d_k ``duty_knee``, s ``knee_slope``

and τ_motor = kt·(V·duty_eff − kt·ω)/R. Without a knee (every catalog servo) duty_eff = duty.
A servo file may also make the friction budget load-dependent (BAM's m3): Kc + Kv·|ω| +
r·|τ_drive|, r ``friction_load_ratio`` (0 for every catalog servo), and a load-dependent
stiction near standstill (the XL330's plateaus: under load the real arm stops dead while the
goal moves on): + r_s·|τ_drive|·exp(−(ω/ω_s)²), r_s ``stiction_load_ratio`` (0 for every
catalog servo), ω_s ``stiction_speed_rad_s``. Both load terms may take, in place of |τ_drive|,
the gearbox torque |w·τ_ext − τ_drive| (w ``friction_external_weight``, τ_ext the load's torque
on the joint; w = 1 is BAM's m3/m4 gearbox torque |τ_external − τ_motor|, bam/model.py
``compute_frictions``): a backdriven gearbox (the drive against the load) holds harder than
one the motor merely drives, and a limp one still rubs under its load. w = 0 (every catalog
servo and every file without the field): the drive alone.

with torque off: τ_motor = 0 (BAM's ``compute_torque`` multiplies by ``torque_enable``: the
H-bridge is open, so no back-EMF braking either); friction and armature stay. (A servo with
datasheet-derived figures has no friction figure and keeps its back-EMF damping when limp.) ``τ_stop`` is
the torque that would stop the joint within one step.

In MuJoCo terms, with A = kt·V/R (torque per unit duty) the motor torque is
A·clip(kp·g·(q* − q), ±d_max) − (kt²/R)·ω: a position actuator of gain A·kp·g and force
range ±A·d_max, plus joint damping kt²/R + Kv, joint frictionloss Kc and armature
(``mujoco_figures``). Exact: no approximation is made, the bench test shows the MuJoCo
joint and ``integrate`` agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.servo.catalog import BAM_M1 as CATALOG_BAM_M1
from gaitbot.servo.catalog import DATASHEET, ServoModel, ServoPhysics
from gaitbot.servo.catalog import DATASHEET_V1 as DATASHEET_V1  # re-exported: the twin reads them here
from gaitbot.servo.catalog import SERVO_MODELS as SERVO_MODELS
from gaitbot.servo.servo_file import get_servo

#: The versions of the twin's servo model (defined in the catalog, so the command line reads
#: them without numpy). ``datasheet-v1``: stall torque, no-load speed and the 10° / 20 ms
#: readings (the thesis twin, gaitbot.twin.build.gains_from); ``bam-m1``: this law.
BAM_M1 = CATALOG_BAM_M1  # the catalog's figures identified by BAM, under BAM's m1 law


@dataclass(frozen=True)
class ServoLaw:
    """One servo's law, resolved for a P gain and a supply voltage. SI units, gear side."""

    servo: str
    kp: float                      # firmware P-gain register
    vin_v: float                   # supply voltage
    torque_per_duty_nm: float      # A = kt·V/R
    duty_per_rad: float            # kp·g
    max_duty: float
    back_emf_nm_s_per_rad: float   # kt²/R
    friction_coulomb_nm: float     # Kc
    friction_viscous_nm_s_per_rad: float  # Kv
    armature_kg_m2: float
    source: str                    # catalog physics source: "bam-m1", "datasheet" or "servo-file"
    duty_knee: float | None = None  # the duty → torque knee (module doc); None: linear
    knee_slope: float = 1.0
    friction_load_ratio: float = 0.0  # friction budget + this × |τ_drive| (module doc)
    stiction_load_ratio: float = 0.0  # + this × |τ_drive| × exp(−(ω/stiction_speed)²) (module doc)
    stiction_speed_rad_s: float = 0.25
    friction_external_weight: float = 0.0  # the load terms on |w·τ_ext − τ_drive| (module doc)

    def friction_budget_nm(self, drive_nm: float, speed_rad_s: float, external_nm: float = 0.0) -> float:
        """Kc + (r + r_s·exp(−(ω/ω_s)²))·|w·τ_ext − τ_drive|: the friction one step may spend
        (module doc); ``external_nm`` the load's torque on the joint, weighed only when w > 0."""
        ratio = self.friction_load_ratio
        if self.stiction_load_ratio > 0.0:
            ratio += self.stiction_load_ratio * math.exp(-(speed_rad_s / self.stiction_speed_rad_s) ** 2)
        return self.friction_coulomb_nm + ratio * abs(self.friction_external_weight * external_nm - drive_nm)

    @property
    def has_knee(self) -> bool:
        """Whether the duty → torque map bends (a servo file's knee): MuJoCo's position
        actuator is linear, so ``mujoco_figures`` gives the twin's approximation of it."""
        return self.duty_knee is not None and self.duty_knee < self.max_duty and self.knee_slope != 1.0

    @property
    def stall_torque_nm(self) -> float:
        """The most torque it gives at standstill: A·d_max (with a knee, A·duty_eff(d_max))."""
        return self.torque_per_duty_nm * float(effective_duty(self, self.max_duty))


def _positive(name: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise GaitbotError(f"{name}: {v!r} must be a positive number")
    return float(v)


def law_for(servo: str | ServoModel, *, kp: float | None = None, vin_v: float | None = None,
            physics: ServoPhysics | None = None) -> ServoLaw:
    """The law of ``servo`` (a catalog name, a servo file, or a resolved ``ServoModel``) at
    firmware gain ``kp`` (default its factory value) and supply ``vin_v`` (default the voltage
    its figures were identified at); ``physics`` replaces its figures (a fit in progress,
    ``gaitbot.twin.bench.fit_bench``)."""
    model = get_servo(servo)  # an unknown name raises, listing the catalog
    p = model.physics if physics is None else physics
    kp = model.default_kp if kp is None else _positive("kp", kp)
    vin = p.supply_v if vin_v is None else _positive("vin_v", vin_v)
    return ServoLaw(
        servo=model.name, kp=kp, vin_v=vin,
        torque_per_duty_nm=p.kt_nm_per_a * vin / p.resistance_ohm,
        duty_per_rad=kp * p.duty_per_kp_rad, max_duty=p.max_duty,
        back_emf_nm_s_per_rad=p.kt_nm_per_a ** 2 / p.resistance_ohm,
        friction_coulomb_nm=p.friction_coulomb_nm,
        friction_viscous_nm_s_per_rad=p.friction_viscous_nm_s_per_rad,
        armature_kg_m2=p.armature_kg_m2, source=p.source, duty_knee=p.duty_knee, knee_slope=p.knee_slope,
        friction_load_ratio=p.friction_load_ratio, stiction_load_ratio=p.stiction_load_ratio,
        stiction_speed_rad_s=p.stiction_speed_rad_s, friction_external_weight=p.friction_external_weight)


def effective_duty(law: ServoLaw, duty):
    """The duty after the knee (module doc): ``duty`` itself where the law has none."""
    if law.duty_knee is None:
        return duty
    below = np.clip(duty, -law.duty_knee, law.duty_knee)
    return below + law.knee_slope * (duty - below)


def _secant(law: ServoLaw) -> float:
    """1 without a knee; with one, the ratio that makes the twin's linear gain reach the stall
    torque at the error where the law reaches full duty (the knee law's secant)."""
    return 1.0 if not law.has_knee else float(effective_duty(law, law.max_duty)) / law.max_duty


def drive_torque_nm(law: ServoLaw, goal_rad, q_rad):
    """The firmware's drive, A·duty_eff(clip(kp·g·(q* − q), ±d_max)): the motor torque at standstill."""
    duty = np.clip(law.duty_per_rad * (np.asarray(goal_rad, dtype=float) - q_rad), -law.max_duty, law.max_duty)
    return law.torque_per_duty_nm * effective_duty(law, duty)


def motor_torque_nm(law: ServoLaw, goal_rad, q_rad, dq_rad_s, enabled=True):
    """τ_motor = A·clip(kp·g·(q* − q), ±d_max) − (kt²/R)·ω, zero where torque is off."""
    tau = drive_torque_nm(law, goal_rad, q_rad) - law.back_emf_nm_s_per_rad * np.asarray(dq_rad_s)
    return np.where(enabled, tau, 0.0)


def mujoco_figures(law: ServoLaw, *, enabled: bool = True) -> dict[str, float]:
    """The law as MuJoCo joint and actuator figures (see module doc).

    Keys: ``kp_nm_per_rad`` (position actuator gain), ``force_limit_nm`` (force range ±),
    ``damping_nm_s_per_rad``, ``frictionloss_nm``, ``armature_kg_m2``. Torque off: no gain, no
    force, damping only the viscous friction (no back-EMF braking, as BAM). A datasheet
    fallback (no friction figures) keeps its back-EMF damping when limp, as the datasheet-v1
    twin does (our reading: a backdriven geared servo is not free).

    A knee (``ServoLaw.has_knee``) is not a MuJoCo position actuator: the twin keeps the gain
    below the knee and the true stall torque as the force range (exact at small errors and at
    saturation, stronger between). Nor is a load-dependent friction a constant frictionloss:
    the twin keeps its constant part Kc. The bench plays the exact law (``gaitbot.twin.bench``).
    """
    a = law.torque_per_duty_nm
    brake = enabled or law.source == DATASHEET
    return {
        "kp_nm_per_rad": a * law.duty_per_rad * _secant(law) if enabled else 0.0,
        "force_limit_nm": law.stall_torque_nm if enabled else 0.0,
        "damping_nm_s_per_rad": law.friction_viscous_nm_s_per_rad + (law.back_emf_nm_s_per_rad if brake else 0.0),
        "frictionloss_nm": law.friction_coulomb_nm,
        "armature_kg_m2": law.armature_kg_m2,
    }


def integrate(law: ServoLaw, *, inertia_kg_m2: float, load_torque, goal_rad, enabled, dt_s: float,
              q0_rad: float = 0.0, dq0_rad_s: float = 0.0) -> np.ndarray:
    """Joint angle after each of ``len(goal_rad)`` steps of ``dt_s``, by plain numpy.

    ``load_torque(q, dq)`` the load's torque on the joint (N·m, e.g. gravity); ``goal_rad`` and
    ``enabled`` per step (held over the step). Semi-implicit Euler with the back-EMF and
    viscous damping taken implicitly (as MuJoCo's implicitfast), friction clipped to the
    torque that stops the joint within the step.
    """
    goal = np.asarray(goal_rad, dtype=float)
    on = np.broadcast_to(np.asarray(enabled, dtype=bool), goal.shape)
    m = inertia_kg_m2 + law.armature_kg_m2
    out = np.empty_like(goal)
    q, dq = float(q0_rad), float(dq0_rad_s)
    for k in range(goal.size):
        b = law.friction_viscous_nm_s_per_rad + (law.back_emf_nm_s_per_rad if on[k] or law.source == DATASHEET else 0.0)
        drive = float(drive_torque_nm(law, goal[k], q)) if on[k] else 0.0
        load = float(load_torque(q, dq))
        tau = drive + load
        mi = m + dt_s * b                      # implicit damping
        dq_free = (m * dq + dt_s * tau) / mi   # velocity without Coulomb friction
        limit = law.friction_budget_nm(drive, dq, load) * dt_s / mi
        dq = dq_free - math.copysign(min(abs(dq_free), limit), dq_free)
        q += dq * dt_s
        out[k] = q
    return out
