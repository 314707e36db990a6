import math

import mujoco
import numpy as np
import pytest

from gaitbot.servo.servo_file import get_servo
from gaitbot.twin import build_model, load_model, to_mjcf
from gaitbot.twin.build import JOINT_STOP_DEG, angle_to_qpos_rad, qpos_to_angle_deg
from gaitbot.twin.morphology import Morphology


def _home(model):
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    return data


def _lowest_point_z(model, data, geom):
    """Lowest world z of a box geom's 8 corners."""
    half = model.geom_size[geom]
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    world = data.geom_xpos[geom] + corners @ data.geom_xmat[geom].reshape(3, 3).T
    return world[:, 2].min()


@pytest.mark.parametrize("name", ["thesis-1", "thesis-2", "thesis-3"])
def test_home_pose_stands_straight_with_feet_on_the_floor(name):
    morph = load_model(name)
    model = build_model(morph)
    assert model.nu == model.njnt - 1 == morph.n_joints
    assert [model.actuator(i).name for i in range(model.nu)] == list(morph.joint_names)
    data = _home(model)
    assert data.qpos[2] == pytest.approx(morph.stand_height_m)
    for leg in morph.legs:
        foot = model.geom(f"{leg.name}_{leg.segments[-1].name}").id
        assert _lowest_point_z(model, data, foot) == pytest.approx(0.0, abs=1e-12)
        for seg in leg.segments:  # every segment hangs straight down
            axis = data.geom_xmat[model.geom(f"{leg.name}_{seg.name}").id].reshape(3, 3)[:, 2]
            np.testing.assert_allclose(axis, [0, 0, 1], atol=1e-12)
    assert model.body("torso").mass[0] == pytest.approx(morph.torso.mass_kg)
    assert sum(model.body_mass) == pytest.approx(morph.mass_kg)


def test_angle_convention_180_down_110_forward_relative_to_parent():
    model = build_model(load_model("thesis-1"), fixed_base=True)
    data = mujoco.MjData(model)

    def foot_offset(hip_deg, knee_deg):
        data.qpos[:] = 0
        data.qpos[model.joint("fl_hip").qposadr[0]] = angle_to_qpos_rad(hip_deg)
        data.qpos[model.joint("fl_knee").qposadr[0]] = angle_to_qpos_rad(knee_deg)
        mujoco.mj_kinematics(model, data)
        hip = data.xpos[model.body("fl_hip").id]
        knee_axis = data.xmat[model.body("fl_knee").id].reshape(3, 3)[:, 2]
        return data.xpos[model.body("fl_knee").id] - hip, -knee_axis  # -z: along the segment, downwards

    knee, down = foot_offset(180, 180)
    np.testing.assert_allclose(knee, [0, 0, -0.09], atol=1e-12)
    knee, _ = foot_offset(110, 180)  # 70° from straight down, forward (+x) and up
    np.testing.assert_allclose(knee, 0.09 * np.array([math.sin(math.radians(110)), 0, math.cos(math.radians(110))]),
                               atol=1e-12)
    knee, _ = foot_offset(250, 180)
    assert knee[0] < 0
    # the knee angle is relative to the upper segment: hip 110 + knee 250 points the shank straight down
    _, direction = foot_offset(110, 250)
    np.testing.assert_allclose(direction, [0, 0, -1], atol=1e-12)


def test_commanded_range_is_exactly_110_to_250_and_angles_are_radians():
    model = build_model(load_model("thesis-2"))
    np.testing.assert_allclose(qpos_to_angle_deg(model.actuator_ctrlrange), [[110.0, 250.0]] * model.nu,
                               rtol=0, atol=1e-12)
    assert model.actuator_ctrllimited.all()
    # compiled in radians (MjSpec compiles degrees by default): a ±135° stop is ±2.356 rad
    np.testing.assert_allclose(model.jnt_range[1:], [[-math.radians(JOINT_STOP_DEG), math.radians(JOINT_STOP_DEG)]]
                               * model.nu)


@pytest.mark.parametrize("servo", ["xl430-w250", "ax-12a", "xl-320", "sts3215", "scs0009"])
def test_servo_figures_come_from_the_catalog(servo):
    d = load_model("thesis-1").to_dict()
    d["servo"] = servo
    model = build_model(Morphology.from_dict(d))
    s = get_servo(servo)
    np.testing.assert_allclose(model.actuator_forcerange, [[-s.stall_torque_nm, s.stall_torque_nm]] * model.nu)
    np.testing.assert_allclose(model.dof_damping[6:], s.stall_torque_nm / s.no_load_speed_rad_s)
    assert (model.dof_armature[6:] > 0).all()


def test_exported_mjcf_compiles_to_the_same_model():
    morph = load_model("thesis-3")
    xml = to_mjcf(morph)
    assert "<mujoco" in xml and 'model="thesis-3"' in xml
    again = mujoco.MjModel.from_xml_string(xml)
    model = build_model(morph)
    for field in ("nq", "nv", "nu", "npair", "ngeom", "nbody"):
        assert getattr(again, field) == getattr(model, field), field
    for field in ("body_mass", "actuator_forcerange", "actuator_ctrlrange", "dof_damping", "pair_solref",
                  "pair_gap", "pair_margin", "jnt_range"):
        np.testing.assert_allclose(getattr(again, field), getattr(model, field), rtol=1e-5, err_msg=field)
    assert again.opt.timestep == pytest.approx(model.opt.timestep, rel=1e-5)
