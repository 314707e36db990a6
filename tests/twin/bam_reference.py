"""An independent reference for the servo tests: BAM's published models, integrated in plain numpy.

Written from the equations of Duclusaud & Passault, "Extended Friction Models for the
Physics Simulation of Servo Actuators" (2024) and github.com/Rhoban/bam (bam/model.py,
bam/actuator.py, bam/simulate.py, bam/testbench.py, bam/trajectory.py), with the figures
of BAM's published parameter files typed in here, NOT read from gaitbot's catalog, so a
wrong catalog figure or a wrong mapping onto MuJoCo fails the tests.

Differences from gaitbot's model that this reference keeps (so they count in the error):
the STS3215 firmware's target speed limit (``max_velocity``), the XL-320's Stribeck
friction (BAM published m2 only for it), BAM's gravity 9.80665 m/s², explicit integration
at 1 ms.
"""

from __future__ import annotations

import math

import numpy as np

G_BAM = 9.80665  # bam/testbench.py Pendulum

# Published parameter files (params/<dir>/<model>.json) and the actuator classes' firmware
# figures (bam/feetech/actuator.py STS3215Actuator, bam/dynamixel/actuator.py XL320Actuator,
# XL330Actuator; "sts321512v" = STS3215Actuator at vin 12 V).
BAM = {
    "sts3215": dict(  # params/feetech_sts3215_7_4V/m1.json
        model="m1", kt=1.1825652989380575, R=2.7155614266127666, armature=0.027379432207727913,
        friction_base=0.06787034393446413, friction_viscous=0.04463218954431852,
        error_gain_ratio=1.028665200974065, max_velocity=5.242111707385247,
        vin=7.4, kp=32.0, error_gain=0.166, max_pwm=0.97),
    "sts3215-12v": dict(  # params/feetech_sts3215_12V/m1.json
        model="m1", kt=1.443985897804671, R=2.0295624974250366, armature=0.03245999409626578,
        friction_base=0.1958711784097532, friction_viscous=0.03047350651248057,
        error_gain_ratio=0.9754522802666795, max_velocity=14.597462818084868,
        vin=12.0, kp=32.0, error_gain=0.166, max_pwm=0.97),
    "xl330-m288": dict(  # params/xl330/m1.json
        model="m1", kt=0.30289755582162975, R=3.3684302037392664, armature=0.0017252511613451657,
        friction_base=0.02056180265843287, friction_viscous=0.007824871088049171,
        vin=7.5, kp=400.0, error_gain=(4096 / (2 * math.pi)) / (256 * 885), max_pwm=1.0),
    "xl-320": dict(  # params/xl320/m2.json
        model="m2", kt=0.9412943898835693, R=34.1760764247053, armature=0.0011083204599469999,
        friction_base=3.177176398057847e-13, friction_stribeck=0.029893896971168774,
        dtheta_stribeck=2.328630880018793, alpha=1.2291010093231018,
        friction_viscous=0.009148664963139992,
        vin=7.5, kp=32.0, error_gain=0.05048199, max_pwm=1.0),
}

# Bench loads used by the tests (our choice: about a third to a half of each servo's torque
# when horizontal, like BAM's benches): (mass kg, arm mass kg, length m).
BENCHES = {
    "sts3215": (0.5, 0.05, 0.15),
    "sts3215-12v": (1.0, 0.05, 0.15),
    "xl330-m288": (0.15, 0.02, 0.15),
    "xl-320": (0.05, 0.01, 0.10),
}


def _cubic(keys, t):
    """Hermite cubic through keyframes (t, x, x'), held outside (bam/trajectory.py cubic_interpolate)."""
    if t <= keys[0][0]:
        return keys[0][1]
    if t >= keys[-1][0]:
        return keys[-1][1]
    for (t0, x0, v0), (t1, x1, v1) in zip(keys, keys[1:]):
        if t0 <= t <= t1:
            h = t1 - t0
            s = (t - t0) / h
            h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
            h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
            return h00 * x0 + h10 * h * v0 + h01 * x1 + h11 * h * v1
    raise AssertionError(t)


def trajectory(name: str, t: float) -> tuple[float, bool]:
    """BAM's four standard 6 s trajectories: (goal rad, torque enable) at ``t``."""
    if name == "lift_and_drop":
        return _cubic([(0.0, 0.0, 0.0), (2.0, -math.pi / 2, 0.0)], t), t < 2.0
    if name == "sin_time_square":
        return math.sin(t * t), True
    if name == "up_and_down":
        return _cubic([(0.0, 0.0, 0.0), (3.0, math.pi / 2, 0.0), (6.0, 0.8 * math.pi / 2, 0.0)], t), True
    if name == "sin_sin":
        return math.sin(t) * math.pi / 2 + math.sin(5.0 * t) * 0.5 * math.sin(2.0 * t), True
    raise KeyError(name)


TRAJECTORIES = ("lift_and_drop", "sin_time_square", "up_and_down", "sin_sin")


def goal_rows(name: str, *, dt: float = 0.005, duration: float = 6.0):
    """(t, goal, enable) sampled every ``dt`` (BAM's processed logs: 5 ms)."""
    t = np.arange(int(round(duration / dt)) + 1) * dt
    g, e = zip(*(trajectory(name, float(x)) for x in t))
    return t, np.array(g), np.array(e, dtype=bool)


def simulate(servo: str, bench, t_goal, goal, enable, *, dt: float = 0.001) -> np.ndarray:
    """BAM's model of ``servo`` on the pendulum ``bench`` (m, m_arm, l): angle at each ``t_goal``.

    bam/simulate.py Simulator.step: motor torque (VoltageControlledActuator), friction budget
    (Model.compute_frictions, m1 or m2) clipped to the stopping torque, explicit update.
    """
    p = BAM[servo]
    mass, arm_mass, length = bench
    inertia = mass * length**2 + arm_mass / 3 * length**2 + p["armature"]
    n = int(round((t_goal[-1] - t_goal[0]) / dt))
    q = float(goal[0])
    dq = 0.0
    target = q  # the firmware's speed-limited internal target (STS3215)
    out_t, out_q = [t_goal[0]], [q]
    for k in range(n):
        t = t_goal[0] + k * dt
        i = int(np.searchsorted(t_goal, t + 1e-12, side="right") - 1)
        goal_k, on = float(goal[i]), bool(enable[i])
        if "max_velocity" in p:
            step = p["max_velocity"] * dt
            target = min(max(goal_k, target - step), target + step)
        else:
            target = goal_k
        bias = -(mass + arm_mass / 2) * G_BAM * length * math.sin(q)
        duty = (target - q) * p["kp"] * p["error_gain"] * p.get("error_gain_ratio", 1.0)
        duty = min(max(duty, -p["max_pwm"]), p["max_pwm"])
        volts = p["vin"] * duty
        motor = (p["kt"] * volts / p["R"] - p["kt"] ** 2 * dq / p["R"]) * on
        budget = p["friction_base"]
        if p["model"] == "m2":
            budget += math.exp(-abs(dq / p["dtheta_stribeck"]) ** p["alpha"]) * p["friction_stribeck"]
        budget += p["friction_viscous"] * abs(dq)
        net = motor + bias
        tau_stop = inertia / dt * dq + net
        net += -math.copysign(min(abs(tau_stop), budget), tau_stop)
        acc = net / inertia
        dq += acc * dt
        q += dq * dt + 0.5 * acc * dt * dt
        out_t.append(t + dt)
        out_q.append(q)
    return np.interp(t_goal, out_t, out_q)
