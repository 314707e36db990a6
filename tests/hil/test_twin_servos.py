"""The twin-driven emulator's joins: goals → targets, torque → limp, sensed state → registers."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hil_helpers import CALIBRATION, copy_robot

from gaitbot.hil.clock import Lockstep, SharedClock
from gaitbot.hil.servo_params import (
    ServoParams,
    apply_to_model,
    default_params,
    load_servo_params,
    save_servo_params,
)
from gaitbot.hil.twin_servos import THERMAL_RISE_C, THERMAL_TAU_S, TwinServos, servo_temperature_c
from gaitbot.robot import Calibration, load_robot, load_robot_and_calibration
from gaitbot.servo.bus import open_bus
from gaitbot.servo.catalog import Reg
from gaitbot.servo.servo_file import get_servo
from gaitbot.twin import build_model, load_model
from gaitbot.twin.build import servo_gains

ROBOT = CALIBRATION / "thesis-1-xl430.robot.toml"


class Clock:
    def __init__(self, t: float = 10.0) -> None:
        self.t = t

    def now(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += max(0.0, dt)


@pytest.fixture
def cal():
    return load_robot_and_calibration(ROBOT)


def bench(cal, *, held=True, params=None):
    clock = Clock()
    twin = TwinServos(cal, clock=clock.now, held=held, servo_params=params)
    bus = open_bus(protocol=cal.robot.protocol, baud=cal.robot.baud, servos=cal.robot.servos,
                   port_handler=twin.emulator.memory_port())
    return twin, bus, clock


def pose(**angles):
    names = load_model("thesis-1").joint_names
    return np.array([angles.get(n, 180.0) for n in names])


def test_goal_ticks_become_targets_through_the_inverse_calibration(cal):
    twin, bus, clock = bench(cal)
    bus.set_torque(list(cal.robot.servo_ids), True)
    want = pose(fl_hip=210.0, fr_hip=210.0, rl_knee=130.0)
    ticks = cal.angles_to_ticks(want)
    assert ticks[0] - 2048 == -(ticks[2] - 2048)  # fr_hip is mirrored: its ticks go the other way
    bus.sync_write(Reg.GOAL_POSITION, dict(zip(cal.robot.servo_ids, ticks.tolist())))
    bus.ping(1)  # the sync write has been handled
    ctrl = twin.data.ctrl[twin._act]
    np.testing.assert_allclose(np.degrees(ctrl) + 180.0, want, atol=360 / 4096)
    clock.sleep(1.5)
    present = bus.sync_read(Reg.PRESENT_POSITION, cal.robot.servo_ids)
    got = cal.present_angles(present)
    np.testing.assert_allclose(got, want, atol=1.5)  # held in the air: gravity sags a joint < 1.5°


def test_the_world_waits_for_the_first_torque_on(cal):
    twin, bus, clock = bench(cal, held=False)
    clock.sleep(5.0)
    bus.ping(1)
    assert twin.steps == 0 and twin.report()["sim_s"] == 0.0
    bus.set_torque([1], True)
    clock.sleep(0.5)
    bus.ping(1)
    assert twin.steps == round(0.5 / twin.dt_s)


def test_torque_off_goes_limp(cal):
    twin, bus, clock = bench(cal)
    ids = list(cal.robot.servo_ids)
    bus.set_torque(ids, True)
    bus.write(1, Reg.GOAL_POSITION, int(cal.angles_to_ticks(pose(fl_hip=240.0))[0]))
    clock.sleep(1.0)
    held_at = cal.joints[0].angle_deg(bus.read(1, Reg.PRESENT_POSITION))
    assert held_at == pytest.approx(240.0, abs=2.0)
    bus.set_torque([1], False)
    clock.sleep(3.0)
    dropped = cal.joints[0].angle_deg(bus.read(1, Reg.PRESENT_POSITION))
    assert dropped < held_at - 20.0  # the leg swings down under gravity
    bus.set_torque([1], True)
    clock.sleep(1.0)  # and holds again, at its goal
    assert cal.joints[0].angle_deg(bus.read(1, Reg.PRESENT_POSITION)) == pytest.approx(240.0, abs=2.0)


def test_velocity_load_temperature_and_moving_are_sensed(cal):
    twin, bus, clock = bench(cal)
    bus.set_torque([1], True)
    bus.write(1, Reg.GOAL_POSITION, int(cal.angles_to_ticks(pose(fl_hip=245.0))[0]))
    clock.sleep(0.05)
    model = cal.robot.joint("fl_hip").servo_model
    vel = bus.read(1, Reg.PRESENT_VELOCITY) * model.register(Reg.PRESENT_VELOCITY).scale  # rpm
    assert vel > 10.0 and bus.read(1, Reg.MOVING) == 1
    clock.sleep(1.0)
    assert bus.read(1, Reg.MOVING) == 0
    load_pct = bus.read_health(1).load_pct
    assert 1.0 < abs(load_pct) < 50.0  # holding the leg out against gravity
    assert bus.read_health(8).temperature_c == 25.0  # idle: room temperature
    twin.temperature_c[2] = 47.4  # the thermal model's state is what the register reports
    clock.sleep(0.01)
    assert bus.read_health(3).temperature_c == 47.0


def test_thermal_model():
    t = servo_temperature_c(np.array([25.0, 25.0]), np.array([0.0, 1.0]), THERMAL_TAU_S)
    np.testing.assert_allclose(t, [25.0, 25.0 + THERMAL_RISE_C * (1 - math.exp(-1))])
    hot = servo_temperature_c(np.array([60.0]), np.array([0.0]), 10 * THERMAL_TAU_S)
    assert hot[0] == pytest.approx(25.0, abs=0.01)  # cools back to room


def test_mirrored_servo_reads_back_mirrored(cal):
    """The twin's robot has fr_hip mounted mirrored; a host that believes direction +1 reads its
    own command back (the telemetry looks right) while the leg swings the other way."""
    twin, bus, clock = bench(cal)
    wrong = list(cal.joints)
    wrong[2] = dataclasses.replace(wrong[2], direction=1)
    host = Calibration(cal.robot, tuple(wrong))
    bus.set_torque(list(cal.robot.servo_ids), True)
    bus.write(3, Reg.GOAL_POSITION, int(host.angles_to_ticks(pose(fr_hip=220.0))[2]))
    clock.sleep(1.5)
    tick = bus.read(3, Reg.PRESENT_POSITION)
    assert host.joints[2].angle_deg(tick) == pytest.approx(220.0, abs=1.5)
    assert twin.joint_angles_deg()[2] == pytest.approx(140.0, abs=1.5)


def test_default_servo_params_reproduce_the_twin_build():
    morph = load_model("thesis-1")
    built = build_model(morph)
    changed = build_model(morph)
    changed.actuator_gainprm[:, 0] = 0.0  # scramble, then restore through apply_to_model
    changed.dof_damping[:] = 0.0
    stall = get_servo(morph.servo).stall_torque_nm
    for j in morph.joint_names:
        apply_to_model(changed, j, default_params(morph), stall)
    for field in ("actuator_gainprm", "actuator_biasprm", "actuator_forcerange", "dof_damping", "dof_armature"):
        np.testing.assert_allclose(getattr(changed, field), getattr(built, field), rtol=1e-12, err_msg=field)
    g = servo_gains(get_servo(morph.servo), morph.servo_response)
    assert default_params(morph).gains(stall) == pytest.approx(g)


def test_measured_params_change_the_twin(cal):
    slow = ServoParams(saturation_deg=10.0, speed_limit_deg_s=120.0, time_constant_s=0.02)
    times = {}
    for name, params in (("default", None), ("slow", {"fl_hip": slow})):
        twin, bus, clock = bench(cal, params=params)
        bus.set_torque([1], True)
        bus.write(1, Reg.GOAL_POSITION, int(cal.angles_to_ticks(pose(fl_hip=240.0))[0]))
        t = 0.0
        while cal.joints[0].angle_deg(bus.read(1, Reg.PRESENT_POSITION)) < 230.0:
            clock.sleep(0.002)
            t += 0.002
        times[name] = t
    # 50° at the speed limit: ~0.15 s for an XL430 (57 rpm), ~0.42 s at 120°/s
    assert times["slow"] > 2.0 * times["default"]
    assert times["slow"] == pytest.approx(50.0 / 120.0, rel=0.25)


def test_servo_params_file_round_trip(tmp_path):
    robot_path = copy_robot("thesis-1-xl430", tmp_path)
    before = robot_path.read_text()
    files_before = [p.name for p in tmp_path.iterdir()]
    names = load_robot(robot_path).joint_names
    assert load_servo_params(robot_path, names) == {}
    p = ServoParams(12.5, 300.0, 0.025)
    written = save_servo_params(robot_path, names, {"fl_knee": p})
    save_servo_params(robot_path, names, {"rr_hip": ServoParams(9.0, 320.0, 0.02)})
    got = load_servo_params(robot_path, names)
    assert got["fl_knee"] == p and set(got) == {"fl_knee", "rr_hip"}
    # the tables live in the robot file, and nowhere else; the rest of the file is as it was
    assert written == robot_path and sorted(p.name for p in tmp_path.iterdir()) == sorted(files_before)
    text = robot_path.read_text()
    assert "[servo_params.fl_knee]" in text and "[servo_params.rr_hip]" in text
    assert text.startswith(before.rstrip("\n"))
    assert load_robot(robot_path).servo_params.keys() == {"fl_knee", "rr_hip"}


def test_servo_params_are_validated(tmp_path):
    robot_path = copy_robot("thesis-1-xl430", tmp_path)
    names = load_robot(robot_path).joint_names
    with pytest.raises(Exception, match="saturation_deg"):
        ServoParams(-1.0, 300.0, 0.02)
    with robot_path.open("a") as f:
        f.write('\n[servo_params.nose]\nsaturation_deg = 9\nspeed_limit_deg_s = 300\ntime_constant_s = 0.02\n')
    with pytest.raises(Exception, match="nose: no such joint"):
        load_servo_params(robot_path, names)


def test_shared_clock_between_handles(tmp_path):
    a = SharedClock(tmp_path / "c.bin", create=True, start_s=5.0)
    b = SharedClock(tmp_path / "c.bin")
    a.sleep(0.25)
    assert b.now() == 5.25
    b.advance_to(4.0)  # never back
    assert a.now() == 5.25
    a.close()
    b.close()


def test_lockstep_pings_only_after_a_sync_write(cal, tmp_path):
    twin = TwinServos(cal, clock=None, held=True, background=False)
    ls = Lockstep(SharedClock(tmp_path / "c.bin", create=True))
    bus = ls.open_bus(protocol=cal.robot.protocol, baud=cal.robot.baud, servos=cal.robot.servos,
                      port_handler=twin.emulator.memory_port())
    n = twin.emulator.stats["packets"]
    ls.sleep(0.1)
    assert twin.emulator.stats["packets"] == n  # nothing was pending
    bus.sync_write(Reg.GOAL_POSITION, {1: 2048})
    ls.sleep(0.1)
    assert twin.emulator.stats["packets"] == n + 2  # the sync write, then the barrier ping
    assert math.isclose(ls.now(), 0.2)
