"""The twin on the bus: an ``Emulator`` whose servos are moved by a MuJoCo twin of the robot.

    from gaitbot.robot import load_robot_and_calibration
    from gaitbot.hil import TwinServos

    twin = TwinServos(load_robot_and_calibration("calibration/thesis-1-xl430.robot.toml"))
    path = twin.emulator.start_pty()      # any client: gaitbot deploy --port PATH ...
    ...
    twin.report()                          # {"travelled_m": ..., "upright": ..., ...}

What joins what (our reading of the issue, documented in docs/hil.md):

* **Goals → targets.** A goal position the host writes becomes that joint's actuator target
  through the *inverse* of the calibration (``Calibration.ticks_to_angles``, the one mapping
  in ``gaitbot.robot``), so a wrong neutral tick or direction in the calibration the host
  used shows up as a wrong pose in the twin, as on the robot.
* **Torque off → limp.** Torque enable 0 zeroes that joint's actuator (gain and bias); the
  joint keeps its rotor inertia and friction (a backdriven geared servo is not free). A servo
  as measured by BAM loses its back-EMF damping (BAM: the H-bridge is open); a measured
  (identify) or datasheet-derived one keeps its damping (``gaitbot.servo.law.mujoco_figures``).
* **Servos.** A joint with a ``gaitbot identify`` table gets it; every other joint its servo
  as measured (``bam-m1``, the robot file's ``kp`` and ``vin_v``), as ``gaitbot evolve
  --robot`` scores it.
* **Sensing.** Before each packet is answered, the twin is stepped up to the clock's time and
  every servo's present position (ticks, through the calibration), velocity, load (actuator
  torque over stall torque, in the register's units), temperature (a first-order model:
  ``THERMAL_RISE_C`` at continuous stall, ``THERMAL_TAU_S`` time constant) and moving flag
  are written into its control table.
* **Time.** The world stands still, held in its home pose (every joint 180°, feet on the
  floor), until the host first turns torque on (our reading: the robot is set down when it is
  powered), then runs on ``clock``: the wall clock (``time.monotonic``; a background thread
  keeps it stepping between packets) or a ``SharedClock`` the client advances (lockstep).
  A packet's goals take effect from the physics step in force when it arrives
  (``physics.TIMESTEP_S`` = 1/450 s grid).
* **World.** ``world`` (``gaitbot.world``'s factors, as ``gaitbot emulate --world`` and a
  robot file's ``[world]`` give them) makes the twin's world another: the model factors
  through ``gaitbot.twin.perturb.perturbed_model`` (the one formula transfer and trials use),
  the control factors here, on the servo's side of the bus: ``latency_s`` delays every goal
  by that much (it takes effect from the physics step in force then), ``backlash_deg`` makes a
  joint's target lag half the play behind its goal, against the direction its goal last
  moved, and ``noise_deg`` adds fresh Gaussian noise (σ) to every target every
  ``NOISE_STEPS`` physics steps (1/150 s), drawn from ``seed``. The limp damping (torque off)
  stays the servo's own.
* **Travel.** Planar torso displacement from where the world started, metres; upright as in
  ``gaitbot.twin.evaluate`` (torso up axis within 60° of vertical). ``trace`` keeps the torso
  at every advance so a test can measure between any two times (e.g. from the first pose
  switch).
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections import deque
from pathlib import Path
from typing import Callable, Mapping

import mujoco
import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.hil.servo_params import ServoParams, apply_to_model
from gaitbot.protections import UPRIGHT_MIN_COS, load_pct
from gaitbot.robot import Calibration, Robot
from gaitbot.servo import codec
from gaitbot.servo.catalog import Reg
from gaitbot.servo.emulator import EmulatedServo, Emulator
from gaitbot.servo.law import law_for, mujoco_figures
from gaitbot.twin.build import HOME_KEY, angle_to_qpos_rad, build_model, qpos_to_angle_deg, set_model_servo
from gaitbot.twin.morphology import Morphology, load_model
from gaitbot.twin.perturb import perturbed_model
from gaitbot.world import BY_NAME, check_world

#: Temperature rise above room at continuous stall torque, °C (our reading: a rough first-order model).
THERMAL_RISE_C = 50.0
#: Thermal time constant of a small servo's motor and case, seconds.
THERMAL_TAU_S = 120.0
ROOM_C = 25.0
#: Speed above which the moving flag reads 1 (Dynamixel X default moving threshold, 2.29 rpm), rad/s.
MOVING_RAD_S = 0.24
#: Background stepping period with the wall clock, seconds.
WALL_STEP_PERIOD_S = 0.005
#: Keep a trace row at most this often, seconds (sim time).
TRACE_MIN_DT_S = 0.001
#: Sensor noise (``noise_deg``) is drawn anew every this many physics steps (1/150 s), as in
#: ``gaitbot.twin.transfer``.
NOISE_STEPS = 3


def robot_morphology(robot: Robot) -> Morphology:
    """The twin body of ``robot``: its built-in model, or its model file (relative to the robot file)."""
    src = robot.model_source or robot.model
    if src.endswith(".toml") and robot.path is not None and not os.path.isabs(src):
        src = str(Path(robot.path).parent / src)
    return load_model(src)


def servo_temperature_c(temperature_c, load_frac, dt_s: float):
    """Temperature (°C) after ``dt_s`` seconds at ``load_frac`` of stall torque (arrays alike):
    first order toward ``ROOM_C + THERMAL_RISE_C × load_frac²`` with time constant ``THERMAL_TAU_S``."""
    target = ROOM_C + THERMAL_RISE_C * np.square(load_frac)
    return temperature_c + (target - temperature_c) * (1.0 - math.exp(-dt_s / THERMAL_TAU_S))


class _TwinMotion:
    """The emulator's motion model for every servo: steps the shared twin to the clock's time."""

    def __init__(self, twin: "TwinServos") -> None:
        self.twin = twin

    def update(self, servo: EmulatedServo, dt_s: float) -> None:
        self.twin.sync()


class TwinServos:
    """An ``Emulator`` for ``calibration.robot`` whose servos a MuJoCo twin moves.

    ``calibration``: how the servos are mounted on this (twin) robot: the truth the host's
    own calibration is tested against. ``clock``: seconds (default the wall clock; pass a
    ``SharedClock``'s ``now`` for lockstep). ``held``: the torso welded in the air, legs clear
    of the floor (``gaitbot identify``'s bench). ``servo_params``: joint → ``ServoParams``
    measured for that joint (others: the twin's defaults). ``baud``: the bus rate (default
    the robot file's). ``world``: factor name → value (``gaitbot.world``; default the robot
    file's ``[world]``, else the twin's own); ``seed``: the sensor noise's.
    """

    def __init__(self, calibration: Calibration, *, clock: Callable[[], float] | None = None,
                 held: bool = False, servo_params: Mapping[str, ServoParams] | None = None,
                 baud: int | None = None, background: bool | None = None,
                 world: Mapping[str, float] | None = None, seed: int = 0) -> None:
        self.calibration = calibration
        self.robot = robot = calibration.robot
        self.morphology = morph = robot_morphology(robot)
        if tuple(morph.joint_names) != robot.joint_names:
            raise GaitbotError(f"robot {robot.name!r}: joints {list(robot.joint_names)} differ from model "
                               f"{morph.name!r}'s {list(morph.joint_names)}")
        self.held = bool(held)
        self.model = build_model(morph, fixed_base=self.held)  # our own copy: we change gains
        self.data = mujoco.MjData(self.model)
        key = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, HOME_KEY)
        mujoco.mj_resetDataKeyframe(self.model, self.data, key)
        mujoco.mj_forward(self.model, self.data)
        self.dt_s = float(self.model.opt.timestep)
        n = len(robot.joints)
        self.n_joints = n
        self._act = np.array([mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, j)
                              for j in robot.joint_names])
        jids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in robot.joint_names]
        self._qadr = np.array([self.model.jnt_qposadr[j] for j in jids])
        self._vadr = np.array([self.model.jnt_dofadr[j] for j in jids])
        limp_damping = self._apply_servo_params(servo_params)
        self.world = check_world(robot.world if world is None else world)
        if any(BY_NAME[name].applies == "model" for name in self.world):
            self.model = perturbed_model(self.model, self.world)
            self.data = mujoco.MjData(self.model)
            mujoco.mj_resetDataKeyframe(self.model, self.data, key)
            mujoco.mj_forward(self.model, self.data)
        self._set_world_controls(seed)
        self._pending: deque[tuple[int, int, float]] = deque()  # (physics step, joint, target rad)
        self._target = self.data.ctrl[self._act].copy()  # what each servo aims at, rad (noise aside)
        self._side = np.zeros(n)  # direction each goal last moved (backlash)
        self._noise = np.zeros(n)
        self._noise_step = -1
        self._gain = self.model.actuator_gainprm[self._act, 0].copy()
        self._stall = self.model.actuator_forcerange[self._act, 1].copy()  # present load's 100 %: the joint's own
        self._damping = self.model.dof_damping[self._vadr].copy()
        self._limp_damping = limp_damping
        # the mapping, via gaitbot.robot only: ticks ↔ angles, and its slope (ticks per degree, signed)
        neutral = calibration.angles_to_ticks(np.full(n, 180.0), check=False)
        self._ticks_per_deg = 1.0 / (calibration.ticks_to_angles(neutral + 1) - calibration.ticks_to_angles(neutral))
        models = [js.servo_model for js in robot.joints]
        self._max_tick = np.array([m.max_tick for m in models])
        servos = []
        home_ticks = self._present_ticks()
        for js, t in zip(robot.joints, home_ticks):
            s = EmulatedServo(js.servo_id, js.servo, position_tick=int(t), motion=_TwinMotion(self))
            s.listeners.append(self._on_write)
            servos.append(s)
        self.servos = servos
        self._index = {s.servo_id: k for k, s in enumerate(servos)}
        self._goal_ticks = home_ticks.astype(float)
        self._torque = np.zeros(n, dtype=bool)
        self._set_limp_all()
        self.clock = clock or time.monotonic
        self.emulator = Emulator(robot.protocol, servos, baud=baud or robot.baud, clock=self.clock)
        self.lock = self.emulator.lock
        self.temperature_c = np.full(n, ROOM_C)
        self.t_start: float | None = None  # clock time the world started (first torque on)
        self._last_now: float | None = None
        self.steps = 0
        self.start_pos_m = self._torso()[0].copy()
        self.trace: list[tuple[float, ...]] = []  # (clock s, x m, y m, z m, up_z, yaw rad)
        self.push_state = True  # False: the control table is not kept up to date (a bus-less replay)
        self._record()
        self._push_state()
        self._thread = None
        self._stop = threading.Event()
        if background is None:
            background = clock is None
        if background:
            self._thread = threading.Thread(target=self._run_wall, name="hil twin", daemon=True)
            self._thread.start()

    def _apply_servo_params(self, servo_params: Mapping[str, ServoParams] | None) -> np.ndarray:
        """Give every joint its servo's figures in the model; return each joint's limp damping (N·m·s/rad)."""
        robot = self.robot
        params = dict(servo_params or {})
        unknown = sorted(set(params) - set(robot.joint_names))
        if unknown:
            raise GaitbotError(f"servo_params: no joint {unknown[0]!r}; the joints: {', '.join(robot.joint_names)}")
        # Every joint gets its own servo's figures (the robot's servos may differ from the model's):
        # measured by gaitbot identify (datasheet-v1 fields), else the servo as measured (bam-m1,
        # the robot file's kp and vin_v), as gaitbot evolve --robot scores it.
        self.servo_params = {}
        limp_damping = self.model.dof_damping[self._vadr].copy()
        for k, js in enumerate(robot.joints):
            p = params.get(js.joint)
            if p is not None:
                apply_to_model(self.model, js.joint, p, js.servo_model.stall_torque_nm)
                self.servo_params[js.joint] = p
                limp_damping[k] = self.model.dof_damping[self._vadr[k]]  # the gearbox's damping stays
            else:
                law = law_for(js.servo, kp=js.kp, vin_v=js.vin_v)
                set_model_servo(self.model, js.joint, mujoco_figures(law))
                limp_damping[k] = mujoco_figures(law, enabled=False)["damping_nm_s_per_rad"]  # no back-EMF
        return limp_damping

    def _set_world_controls(self, seed: int) -> None:
        """The world's control factors on the servo's side of the bus (latency s, half play rad, noise rad)."""
        self._latency_s = self.world.get("latency_s", 0.0)
        self._half_play_rad = math.radians(self.world.get("backlash_deg", 0.0)) / 2.0
        self._noise_rad = math.radians(self.world.get("noise_deg", 0.0))
        self._plain = not (self._latency_s or self._half_play_rad or self._noise_rad)
        self._rng = np.random.default_rng([int(seed), 0x7EA5, 2])

    # --- the host's writes ----------------------------------------------------------------
    def _on_write(self, servo: EmulatedServo, reg: Reg, value: int) -> None:
        k = self._index.get(servo.servo_id)
        if k is None:  # the host renamed a servo: find it again
            self._index = {s.servo_id: i for i, s in enumerate(self.servos)}
            k = self._index[servo.servo_id]
        if reg == Reg.GOAL_POSITION:
            self._set_goal(k, value)
        elif reg == Reg.TORQUE_ENABLE:
            self._set_torque(k, bool(value))

    def _set_goal(self, k: int, tick: float) -> None:
        before = self.calibration.ticks_to_angles(self._goal_ticks)[k]
        self._goal_ticks[k] = tick
        self._apply_goal(k, before, self.calibration.ticks_to_angles(self._goal_ticks)[k])

    def _apply_goal(self, k: int, before_deg: float, angle_deg: float) -> None:
        """Joint ``k``'s goal moved from ``before_deg`` to ``angle_deg``: its servo's target."""
        if self._plain:
            self.data.ctrl[self._act[k]] = angle_to_qpos_rad(angle_deg)
            return
        if angle_deg != before_deg:
            self._side[k] = math.copysign(1.0, angle_deg - before_deg)
        q = float(angle_to_qpos_rad(angle_deg)) - self._side[k] * self._half_play_rad
        if self._latency_s and self.t_start is not None:
            due = int(math.floor((self.clock() + self._latency_s - self.t_start) / self.dt_s + 1e-9))
            self._pending.append((due, k, q))
        else:
            self._target[k] = q
            self.data.ctrl[self._act[k]] = q + self._noise[k]

    def _set_torque(self, k: int, on: bool) -> None:
        self._torque[k] = on
        a = self._act[k]
        g = self._gain[k] if on else 0.0
        self.model.actuator_gainprm[a, 0] = g
        self.model.actuator_biasprm[a, 1] = -g
        self.model.dof_damping[self._vadr[k]] = self._damping[k] if on else self._limp_damping[k]
        if on and self.t_start is None:
            self.t_start = self.clock()

    def set_goals(self, ticks) -> None:
        """Set every joint's goal (n_joints,) ticks at the clock's time, as a host's goal writes
        would (the twin is first stepped up to now; no bus)."""
        with self.lock:
            self.sync()
            before = self.calibration.ticks_to_angles(self._goal_ticks)
            self._goal_ticks[:] = np.asarray(ticks, dtype=float).reshape(self.n_joints)
            after = self.calibration.ticks_to_angles(self._goal_ticks)
            for k in range(self.n_joints):
                self._apply_goal(k, before[k], after[k])

    @property
    def goal_ticks(self) -> np.ndarray:
        """Every joint's goal (n_joints,) ticks, as last written (a read-only view)."""
        v = self._goal_ticks.view()
        v.setflags(write=False)
        return v

    @property
    def ticks_per_deg(self) -> np.ndarray:
        """Signed ticks per degree (n_joints,) of the calibration (negative: a mirrored servo)."""
        return self._ticks_per_deg.copy()

    def set_torque(self, on: bool) -> None:
        """Torque on or off on every joint at the clock's time, as a host's write would (no bus)."""
        with self.lock:
            self.sync()
            for k in range(self.n_joints):
                self._set_torque(k, bool(on))

    def _set_limp_all(self) -> None:
        self.model.actuator_gainprm[self._act, 0] = 0.0
        self.model.actuator_biasprm[self._act, 1] = 0.0
        self.model.dof_damping[self._vadr] = self._limp_damping

    # --- time ----------------------------------------------------------------------------
    def sync(self) -> None:
        """Step the twin up to the clock's time and push the servos' sensed state.

        Called by every servo's motion model before each packet; does nothing when the clock
        has not moved since the last call (the other servos of the same packet)."""
        now = self.clock()
        if now == self._last_now or self.t_start is None:
            return
        self._last_now = now
        target = int(math.floor((now - self.t_start) / self.dt_s + 1e-9))
        n = target - self.steps
        if n > 0:
            if self._plain:
                mujoco.mj_step(self.model, self.data, nstep=n)
                self.steps = target
            else:
                self._advance(target)
            self._heat(n * self.dt_s)
            self._record()
            self._push_state()

    def _advance(self, target: int) -> None:
        """Step to physics step ``target`` under the world's control factors: delayed goals take
        effect at their step, the sensor noise is redrawn every ``NOISE_STEPS`` steps."""
        ctrl = self.data.ctrl
        while self.steps < target:
            while self._pending and self._pending[0][0] <= self.steps:
                _, k, q = self._pending.popleft()
                self._target[k] = q
                ctrl[self._act[k]] = q + self._noise[k]
            stop = min(target, self._pending[0][0]) if self._pending else target
            if self._noise_rad:
                if self.steps % NOISE_STEPS == 0 and self._noise_step != self.steps:
                    self._noise_step = self.steps
                    self._noise = self._rng.normal(0.0, self._noise_rad, self.n_joints)
                    ctrl[self._act] = self._target + self._noise
                stop = min(stop, (self.steps // NOISE_STEPS + 1) * NOISE_STEPS)
            mujoco.mj_step(self.model, self.data, nstep=stop - self.steps)
            self.steps = stop

    def _run_wall(self) -> None:
        while not self._stop.wait(WALL_STEP_PERIOD_S):
            with self.lock:
                self.sync()

    def close(self) -> None:
        """Stop the background stepping (if any) and the pty (if started)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.emulator.stop()

    # --- sensing -------------------------------------------------------------------------
    def joint_angles_deg(self) -> np.ndarray:
        """Present joint angles (n_joints,), degrees (gait convention)."""
        return qpos_to_angle_deg(self.data.qpos[self._qadr])

    def present_load(self) -> np.ndarray:
        """Every joint's present load (n_joints,) as a host reads and logs it: the register's
        raw value × its scale (% of maximum torque; mA where the servo reports current; NaN
        where a servo has no load register), from the twin's state now."""
        out = np.full(self.n_joints, np.nan)
        for k, (s, raw) in enumerate(zip(self.servos, self._load_raw())):
            if raw is not None:
                out[k] = raw * s.model.registers[Reg.PRESENT_LOAD].scale
        return out

    def _present_ticks(self) -> np.ndarray:
        ticks = self.calibration.angles_to_ticks(self.joint_angles_deg(), check=False)
        return np.clip(ticks, 0, self._max_tick)

    def load_pct(self) -> np.ndarray:
        """Every servo's load (n_joints,) %, in the joint's sense: what its present-load register
        reports and what the twin's protections read (``gaitbot.protections.load_pct``)."""
        return load_pct(self.data.actuator_force[self._act], self._stall)

    def present_ticks(self) -> np.ndarray:
        """Every servo's present position (n_joints,) ticks, as its register reports it."""
        return self._present_ticks()

    def _heat(self, dt_s: float) -> None:
        frac = self.load_pct() / 100.0
        self.temperature_c = servo_temperature_c(self.temperature_c, frac, dt_s)

    def _load_raw(self) -> list[int | None]:
        """Each servo's present-load register value: actuator torque over stall, in its units."""
        frac = self.load_pct() / 100.0 * np.sign(self._ticks_per_deg)
        out: list[int | None] = []
        for k, s in enumerate(self.servos):
            m = s.model
            load_reg = m.registers.get(Reg.PRESENT_LOAD)
            load = None
            if load_reg is not None:
                if load_reg.unit == "mA" and m.stall_current_a:
                    raw = frac[k] * m.stall_current_a * 1000.0 / load_reg.scale
                else:  # "%" of maximum torque
                    raw = frac[k] * 100.0 / load_reg.scale
                lo, hi = codec.value_range(load_reg)
                load = int(max(lo, min(hi, round(raw))))
            out.append(load)
        return out

    def _push_state(self) -> None:
        if not self.push_state:  # a replay without a bus reads the twin directly
            return
        ticks = self._present_ticks()
        vel_rad_s = self.data.qvel[self._vadr]
        vel_ticks_s = np.degrees(vel_rad_s) * self._ticks_per_deg
        for k, (s, load) in enumerate(zip(self.servos, self._load_raw())):
            s.set_present(position_tick=int(ticks[k]), velocity=s.speed_raw(float(vel_ticks_s[k])),
                          load=load, temperature_c=float(self.temperature_c[k]),
                          moving=bool(abs(vel_rad_s[k]) > MOVING_RAD_S))

    # --- the torso -----------------------------------------------------------------------
    def _torso(self) -> tuple[np.ndarray, float, float]:
        """Torso centre (3,) m, z of its up axis, heading (yaw of its +x axis on the floor, rad)."""
        if self.held:
            return np.zeros(3), 1.0, 0.0
        q = self.data.qpos
        w, x, y, z = q[3:7]
        yaw = math.atan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z))
        return q[0:3], 1.0 - 2.0 * (x * x + y * y), yaw

    def _record(self) -> None:
        pos, up, yaw = self._torso()
        t = self.clock() if self.t_start is None else self.t_start + self.steps * self.dt_s
        row = (t, float(pos[0]), float(pos[1]), float(pos[2]), float(up), float(yaw))
        if self.trace and t - self.trace[-1][0] < TRACE_MIN_DT_S:
            self.trace[-1] = row
        else:
            self.trace.append(row)

    def report(self) -> dict:
        """Plain data: ``travelled_m`` (planar, from where the world started), ``upright``,
        ``up_z``, ``sim_s`` (seconds simulated), ``torso_m`` (3,)."""
        with self.lock:
            pos, up, _ = self._torso()
            d = pos[:2] - self.start_pos_m[:2]
            return {"travelled_m": float(math.hypot(d[0], d[1])), "upright": bool(up >= UPRIGHT_MIN_COS),
                    "up_z": float(up), "sim_s": self.steps * self.dt_s, "torso_m": [float(v) for v in pos]}

    def write_trace(self, path: str | os.PathLike) -> Path:
        """The torso trace as CSV: ``t_s`` (clock seconds), ``x_m``, ``y_m``, ``z_m``, ``up_z``, ``yaw_rad``."""
        from gaitbot.files import write_text_atomic

        with self.lock:
            rows = list(self.trace)
        lines = ["t_s,x_m,y_m,z_m,up_z,yaw_rad"] + [",".join(f"{v:.6f}" for v in row) for row in rows]
        return write_text_atomic(path, "\n".join(lines) + "\n")


def read_trace(path: str | os.PathLike) -> np.ndarray:
    """A trace CSV as an array (n_rows, 6): t_s, x_m, y_m, z_m, up_z, yaw_rad."""
    lines = Path(path).read_text(encoding="utf-8").splitlines()[1:]
    return np.array([[float(c) for c in line.split(",")] for line in lines if line]).reshape(-1, 6)


def _row(trace: np.ndarray, t_s: float) -> int:
    return max(int(np.searchsorted(trace[:, 0], t_s + 1e-9, side="right")) - 1, 0)


def displacement_between(trace: np.ndarray, t_from_s: float, t_to_s: float) -> np.ndarray:
    """Planar torso displacement (2,) metres between clock times ``t_from_s`` and ``t_to_s`` of a
    trace (n, 6), in the torso's heading frame at ``t_from_s`` (x forward, y left): so it
    compares with ``evaluate``'s, whose creature starts facing +x. Each time is taken as the
    last trace row at or before it."""
    a, b = trace[_row(trace, t_from_s)], trace[_row(trace, t_to_s)]
    d = b[1:3] - a[1:3]
    c, s = math.cos(a[5]), math.sin(a[5])
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])


def travel_between(trace: np.ndarray, t_from_s: float, t_to_s: float) -> float:
    """Planar torso displacement, metres, between clock times ``t_from_s`` and ``t_to_s`` of a
    trace (n, 6) (each taken as the last row at or before that time)."""
    return float(np.hypot(*displacement_between(trace, t_from_s, t_to_s)))
