"""Servo identification: step responses on one joint, robot held in the air, fitted for the twin.

    from gaitbot.hil.identify import run_steps, fit_servo
    log = run_steps(bus, cal, "fl_hip")              # torque on, steps, torque off
    fit = fit_servo(log, cal)                        # FitResult: params, rms_deg, evaluations
    save_servo_params(robot_path, cal.robot.joint_names, {"fl_hip": fit.params})

The experiment (``run_steps``): every servo holds where it is (goal = present, then torque
on); the tested joint ramps slowly to 180° and settles, then takes the steps
``STEPS_DEG`` (goal angles, each held ``HOLD_S``): a small one that stays in the servo's
linear range and large ones that saturate its torque, both ways; its present position is
read every ``SAMPLE_S``. Torque goes off on every servo at the end, on Ctrl-C and on error.

The fit (``fit_servo``, output-error identification): the twin held in the air (fixed
torso, ``build_model(..., fixed_base=True)``) replays the same goals at the same times, the
other joints holding their logged angles; Nelder–Mead on the logarithms of the three
``ServoParams`` (saturation, speed limit, time constant) minimises the RMS difference
between the logged and simulated angle. The stall torque stays the catalog's (see
``gaitbot.hil.servo_params``). Sampling matters: the time constant (~20 ms) needs reads
every few ms: on an FTDI adapter set its latency timer to 1 ms (``--latency-ms 1``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import mujoco
import numpy as np

from gaitbot.errors import TORQUE_UNKNOWN, GaitbotError, HardwareFault
from gaitbot.hil.servo_params import FIELDS, ServoParams, apply_to_model, default_params
from gaitbot.robot import Calibration
from gaitbot.servo.catalog import Reg
from gaitbot.twin.bench import nelder_mead as _nelder_mead
from gaitbot.twin.build import angle_to_qpos_rad, build_model, qpos_to_angle_deg

#: Goal angles of the steps, degrees (180° straight down): small (linear), then large both ways.
STEPS_DEG = (186.0, 180.0, 220.0, 180.0, 125.0, 180.0)
HOLD_S = 0.6
SAMPLE_S = 0.004
SETTLE_S = 0.5
RAMP_DEG_S = 30.0
#: Nelder–Mead budget and stop rule.
MAX_EVALS = 160
F_TOL_DEG = 1e-4


class IdentifyError(GaitbotError):
    """An identification that cannot run or did not fit; names the joint and the fix."""


@dataclass(frozen=True)
class StepLog:
    """One joint's step responses. Times in seconds from the first step's goal write.

    ``t_s`` (n,), ``angle_deg`` (n,) the joint's present angle; ``goal_t_s`` (m,),
    ``goal_deg`` (m,) each goal written and when; ``start_deg`` the angle before the first
    step; ``hold_deg``: joint → angle every other joint held (degrees).
    """

    joint: str
    t_s: np.ndarray
    angle_deg: np.ndarray
    goal_t_s: np.ndarray
    goal_deg: np.ndarray
    start_deg: float
    hold_deg: Mapping[str, float]


@dataclass(frozen=True)
class FitResult:
    """Fitted ``params``; ``rms_deg`` of logged − simulated angle at the fit (and
    ``rms_initial_deg`` at the starting guess ``initial``); ``evaluations`` simulations run."""

    joint: str
    params: ServoParams
    initial: ServoParams
    rms_deg: float
    rms_initial_deg: float
    evaluations: int

    def summary(self, stall_torque_nm: float) -> str:
        g = self.params.gains(stall_torque_nm)
        p, q = self.params, self.initial
        return "\n".join([
            f"joint {self.joint}: fit rms {self.rms_deg:.3f}° (twin defaults: {self.rms_initial_deg:.3f}°), "
            f"{self.evaluations} simulations",
            f"  effective gain   saturation {p.saturation_deg:.2f}° (was {q.saturation_deg:.2f}°)  "
            f"= kp {g['kp_nm_per_rad']:.3f} N·m/rad at {stall_torque_nm:g} N·m stall",
            f"  speed limit      {p.speed_limit_deg_s:.1f}°/s (was {q.speed_limit_deg_s:.1f}°/s)  "
            f"= damping {g['damping_nm_s_per_rad']:.4f} N·m·s/rad",
            f"  time constant    {p.time_constant_s * 1000:.1f} ms (was {q.time_constant_s * 1000:.1f} ms)  "
            f"= armature {g['armature_kg_m2']:.2e} kg·m²"])


# --- the experiment -----------------------------------------------------------------------

def run_steps(bus, calibration: Calibration, joint: str, *, steps_deg: Sequence[float] = STEPS_DEG,
              hold_s: float = HOLD_S, sample_s: float = SAMPLE_S, clock: Callable[[], float] = time.monotonic,
              sleep: Callable[[float], None] = time.sleep, say: Callable[[str], None] = lambda s: None) -> StepLog:
    """Command the steps on ``joint`` and log its response (see module doc). Torque is off at the end."""
    from gaitbot.servo.bus import ServoError, relax_confirmed

    robot = calibration.robot
    js = robot.joint(joint)  # raises listing the joints
    k = robot.joint_names.index(joint)
    jc = calibration.joints[k]
    goals = [float(a) for a in steps_deg]
    goal_ticks = [jc.tick(a) for a in goals]  # the one mapping, soft limits checked before anything moves
    ids = list(robot.servo_ids)
    sid = js.servo_id
    try:
        for i in ids:
            got = bus.ping(i)
            want = robot.joint(robot.joint_of_id(i)).servo_model
            if got != want.model_number:
                raise IdentifyError(f"servo {i} ({robot.joint_of_id(i)}) is model number {got}, expected "
                                    f"{want.name}; check the robot file")
        present = bus.sync_read(Reg.PRESENT_POSITION, ids)
        hold = {c.joint: float(c.angle_deg(present[c.servo_id])) for c in calibration.joints if c.servo_id != sid}
        here = jc.angle_deg(present[sid])
        n = max(1, math.ceil(abs(180.0 - here) / RAMP_DEG_S / 0.02))
        ramp_ticks = [jc.tick(here + (180.0 - here) * s / n) for s in range(1, n + 1)]  # checked, torque still off
        bus.sync_write(Reg.GOAL_POSITION, present)  # hold where they are
        bus.set_torque(ids, True)
        say(f"{joint}: ramping from {here:.1f}° to 180° at ≤ {RAMP_DEG_S:g}°/s, every other joint holding")
        t = clock()
        for s, tick in enumerate(ramp_ticks, 1):
            _wait(t + s * 0.02, clock, sleep)
            bus.write(sid, Reg.GOAL_POSITION, tick)
        _wait(clock() + SETTLE_S, clock, sleep)
        start = jc.angle_deg(bus.read(sid, Reg.PRESENT_POSITION))
        say(f"{joint}: {len(goals)} steps of {hold_s:g} s ({', '.join(f'{a:g}°' for a in goals)}), "
            f"reading every {sample_s * 1000:g} ms")
        t_log, a_log, g_t, g_a = [], [], [], []
        t0 = clock()
        for i, a in enumerate(goals):
            due = t0 + i * hold_s
            _wait(due, clock, sleep)
            bus.write(sid, Reg.GOAL_POSITION, goal_ticks[i])
            g_t.append(clock() - t0)
            g_a.append(a)
            nxt = due
            while True:
                nxt += sample_s
                if nxt >= t0 + (i + 1) * hold_s - 1e-9:
                    break
                _wait(nxt, clock, sleep)
                tick = bus.read(sid, Reg.PRESENT_POSITION)
                t_log.append(clock() - t0)
                a_log.append(jc.angle_deg(tick))
    except ServoError as exc:  # a hardware fault mid-run: say whether torque is off, exit 1
        failed = relax_confirmed(bus, ids)
        raise HardwareFault(f"{joint}: the bus failed during the steps ({exc}); "
                            f"{TORQUE_UNKNOWN if failed else 'torque off on every servo'}") from None
    finally:
        relax_confirmed(bus, ids)  # every way out: torque off, confirmed where the bus still works
    return StepLog(joint=joint, t_s=np.array(t_log), angle_deg=np.array(a_log), goal_t_s=np.array(g_t),
                   goal_deg=np.array(g_a), start_deg=float(start), hold_deg=hold)


def _wait(deadline: float, clock, sleep) -> None:
    while True:
        left = deadline - clock()
        if left <= 0:
            return
        sleep(left)


# --- the fit ------------------------------------------------------------------------------

class _Bench:
    """The twin held in the air, replaying one joint's goals; angles at the log's sample times."""

    def __init__(self, log: StepLog, calibration: Calibration, others: Mapping[str, ServoParams]) -> None:
        from gaitbot.hil.twin_servos import robot_morphology

        robot = calibration.robot
        morph = robot_morphology(robot)
        self.model = build_model(morph, fixed_base=True)
        self.data = mujoco.MjData(self.model)
        self.stall = robot.joint(log.joint).servo_model.stall_torque_nm
        for js in robot.joints:
            if js.joint != log.joint:
                apply_to_model(self.model, js.joint, others.get(js.joint) or default_params(morph, js.servo),
                               js.servo_model.stall_torque_nm)
        self.joint = log.joint
        self.act = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, log.joint)
        jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, log.joint)
        self.qadr = int(self.model.jnt_qposadr[jid])
        self.q0 = np.zeros(self.model.nq)
        self.ctrl0 = np.zeros(self.model.nu)
        for name, a in log.hold_deg.items():
            j = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)
            u = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
            self.q0[self.model.jnt_qposadr[j]] = angle_to_qpos_rad(a)
            self.ctrl0[u] = angle_to_qpos_rad(a)
        self.q0[self.qadr] = angle_to_qpos_rad(log.start_deg)
        self.ctrl0[self.act] = angle_to_qpos_rad(180.0)
        dt = float(self.model.opt.timestep)
        self.dt = dt
        self.switch_step = np.rint(log.goal_t_s / dt).astype(int)
        self.goal_rad = angle_to_qpos_rad(log.goal_deg)
        self.t_s = log.t_s
        self.n_steps = int(math.ceil(max(log.t_s.max(initial=0.0), log.goal_t_s.max(initial=0.0)) / dt)) + 2
        self.log_deg = log.angle_deg
        controls = np.tile(self.ctrl0, (self.n_steps, 1))
        for step, goal in sorted(zip(self.switch_step.tolist(), self.goal_rad.tolist())):
            controls[max(step, 0):, self.act] = goal
        self.controls = controls

    def simulate(self, p: ServoParams) -> np.ndarray:
        """The tested joint's angle (n,) degrees at the log's sample times."""
        from mujoco import rollout

        m, d = self.model, self.data
        apply_to_model(m, self.joint, p, self.stall)
        mujoco.mj_resetData(m, d)
        d.qpos[:] = self.q0
        d.ctrl[:] = self.ctrl0
        mujoco.mj_step(m, d, nstep=int(0.3 / self.dt))  # settle under gravity, holding
        d.time = 0.0
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        state0 = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, state0, spec)
        states, _ = rollout.rollout(m, d, state0[None], self.controls[None])
        q = np.concatenate([[d.qpos[self.qadr]], states[0, :, 1 + self.qadr]])  # qpos follows time
        times = np.arange(self.n_steps + 1) * self.dt
        return qpos_to_angle_deg(np.interp(self.t_s, times, q))

    def rms(self, p: ServoParams) -> float:
        e = self.simulate(p) - self.log_deg
        return float(np.sqrt(np.mean(e * e)))


def fit_servo(log: StepLog, calibration: Calibration, *, initial: ServoParams | None = None,
              others: Mapping[str, ServoParams] | None = None, max_evals: int = MAX_EVALS) -> FitResult:
    """Fit ``ServoParams`` for ``log.joint`` to its step responses (see module doc)."""
    from gaitbot.hil.twin_servos import robot_morphology

    if log.t_s.size < 20:
        raise IdentifyError(f"{log.joint}: only {log.t_s.size} samples; the bus is too slow or the steps "
                            "too short (lower --latency-ms, or the adapter's latency timer)")
    robot = calibration.robot
    js = robot.joint(log.joint)
    if initial is None:
        initial = default_params(robot_morphology(robot), js.servo)
    bench = _Bench(log, calibration, dict(others or {}))
    cache: dict[tuple, float] = {}

    def f(x: np.ndarray) -> float:
        key = tuple(np.round(x, 9))
        if key not in cache:
            try:
                rms = bench.rms(ServoParams.from_array(np.exp(x)))
            except GaitbotError:  # figures out of range (an overflowing candidate) score badly
                rms = math.inf
            cache[key] = rms if math.isfinite(rms) else math.inf  # an unstable run (NaN) too; a bug still raises
        return cache[key]

    x0 = np.log(initial.as_array())
    best, fbest = _nelder_mead(f, x0, step=math.log(1.4), max_evals=max_evals, f_tol=F_TOL_DEG)
    return FitResult(joint=log.joint, params=ServoParams.from_array(np.exp(best)), initial=initial,
                     rms_deg=fbest, rms_initial_deg=f(x0), evaluations=len(cache))


__all__ = ("STEPS_DEG", "StepLog", "FitResult", "IdentifyError", "run_steps", "fit_servo", "FIELDS")
