"""The twin's joints move like the catalog's servos: datasheet speed unloaded, no lift past stall."""

import math

import mujoco
import pytest
from twin_rigs import bench_arm

from gaitbot.servo.catalog import SERVOS as CATALOG
from gaitbot.servo.servo_file import get_servo
from gaitbot.twin import build_model
from gaitbot.twin.build import angle_to_qpos_rad, qpos_to_angle_deg

SERVOS = list(CATALOG)  # every servo of the catalog: a new one is tested the day it is added


@pytest.mark.parametrize("servo", SERVOS)
def test_unloaded_full_swing_takes_the_datasheet_time(servo):
    # unloaded: no gravity, only a light 2 cm, 5 g horn on the output shaft
    model = build_model(bench_arm(servo, length_m=0.02, mass_kg=0.005), fixed_base=True)
    model.opt.gravity[:] = 0
    data = mujoco.MjData(model)
    data.qpos[0] = angle_to_qpos_rad(110.0)
    data.ctrl[0] = angle_to_qpos_rad(250.0)
    arrive = angle_to_qpos_rad(249.0)  # within 1° of the goal
    t_s = None
    while data.time < 3.0:
        mujoco.mj_step(model, data)
        if data.qpos[0] >= arrive:
            t_s = data.time
            break
    s = get_servo(servo)
    datasheet_s = math.radians(140.0) / s.no_load_speed_rad_s
    assert t_s is not None, "never reached the goal"
    assert abs(t_s - datasheet_s) <= 0.15 * datasheet_s, (t_s, datasheet_s)


@pytest.mark.parametrize("servo", ["xl430-w250", "sts3215"])
@pytest.mark.parametrize("load", [0.5, 1.5, 3.0])
def test_cannot_lift_a_load_past_stall_torque(servo, load):
    """An arm whose weight makes ``load`` × stall torque when horizontal, hanging down, is
    commanded to 250° (70° up): it stops where gravity's torque equals the stall torque."""
    s = get_servo(servo)
    length = 0.1
    mass = load * s.stall_torque_nm / (9.81 * length / 2)
    model = build_model(bench_arm(servo, length_m=length, mass_kg=mass, thickness_m=0.005), fixed_base=True)
    data = mujoco.MjData(model)
    data.ctrl[0] = angle_to_qpos_rad(250.0)
    peak_torque = 0.0
    while data.time < 4.0:
        mujoco.mj_step(model, data)
        peak_torque = max(peak_torque, abs(data.actuator_force[0]))
    assert abs(data.qvel[0]) < 1e-3  # settled
    reached_from_down_deg = qpos_to_angle_deg(data.qpos[0]) - 180.0
    gravity_torque = 9.81 * mass * length / 2 * math.sin(math.radians(reached_from_down_deg))
    assert peak_torque <= s.stall_torque_nm * (1 + 1e-9)
    assert gravity_torque <= s.stall_torque_nm * 1.001
    if load > 1.0:  # stalls where m g r sin φ = τs
        assert reached_from_down_deg == pytest.approx(math.degrees(math.asin(1.0 / load)), abs=0.5)
    else:  # lifts it, short of the goal only by the servo's proportional band
        assert reached_from_down_deg > 70.0 - 10.0 * load * math.sin(math.radians(70.0)) - 1.0
