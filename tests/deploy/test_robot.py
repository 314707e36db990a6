"""The robot file, the calibration file and the one angle ↔ tick mapping (gaitbot/robot.py)."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gaitbot.gait import THESIS_LEVELS_DEG, Gait
from gaitbot.robot import (
    Calibration,
    JointCalibration,
    RobotError,
    TickLimitError,
    calibration_from_neutrals,
    default_calibration_path,
    load_calibration,
    load_robot,
    load_robot_and_calibration,
    round_half_away,
)
from gaitbot.twin.morphology import load_model

CAL_DIR = Path(__file__).resolve().parents[2] / "calibration"
EXAMPLES = sorted(CAL_DIR.glob("*.robot.toml"))


def test_every_example_robot_and_calibration_loads():
    names = {p.name for p in EXAMPLES}
    for model in ("thesis-1", "thesis-2", "thesis-3"):
        for tag in ("xl430", "sts3215"):
            assert f"{model}-{tag}.robot.toml" in names
    assert "thesis-1-ax12a.robot.toml" in names
    for path in EXAMPLES:
        cal = load_robot_and_calibration(path)
        morph = load_model(cal.robot.model)
        assert cal.robot.joint_names == morph.joint_names
        assert len(set(cal.robot.servo_ids)) == len(morph.joint_names)
        # 110°..250° must fit inside every example's soft limits.
        cal.angles_to_ticks(np.array([[110.0] * morph.n_joints, [250.0] * morph.n_joints]))


def test_default_calibration_path():
    assert default_calibration_path("a/b/x.robot.toml") == Path("a/b/x.calibration.toml")
    assert default_calibration_path("x.toml") == Path("x.calibration.toml")


def test_mapping_exact_ticks_mirrored_and_ax12():
    xl = load_robot_and_calibration(CAL_DIR / "thesis-1-xl430.robot.toml")
    # fl_hip direction +1, fr_hip direction -1, neutral 2048, 4096 ticks/rev:
    # 190° → 10° × 4096/360 = 113.78 → 114 ticks; 110° → -70° → -796.44 → -796.
    pose = np.array([190, 190, 190, 190, 110, 110, 250, 250], dtype=float)
    ticks = xl.angles_to_ticks(pose)
    assert ticks.tolist() == [2162, 2162, 1934, 1934, 1252, 1252, 2048 - 796, 2048 - 796]
    ax = load_robot_and_calibration(CAL_DIR / "thesis-1-ax12a.robot.toml")
    # 1024 ticks over 300° → 1228.8 ticks/rev; 190° → 34.13 → 34; 250° → 70° → 238.93 → 239.
    assert ax.angles_to_ticks(pose).tolist() == [546, 546, 478, 478, 512 - 239, 512 - 239, 512 - 239, 512 - 239]
    assert ax.joints[0].tick(250) == 751


def test_inverse_and_present_angles():
    cal = load_robot_and_calibration(CAL_DIR / "thesis-1-xl430.robot.toml")
    table = np.array([THESIS_LEVELS_DEG] * 8, dtype=float).T  # 8 poses × 8 joints, every grid angle
    back = cal.ticks_to_angles(cal.angles_to_ticks(table))
    assert np.abs(back - table).max() <= 0.5 * 360 / 4096 + 1e-12
    by_id = dict(zip(cal.robot.servo_ids, [2048 + 1024] * 8))
    angles = cal.present_angles(by_id)
    assert angles[0] == pytest.approx(270.0) and angles[2] == pytest.approx(90.0)


@given(st.floats(min_value=105, max_value=255, allow_nan=False), st.integers(min_value=900, max_value=3200))
def test_mirrored_joint_is_the_exact_mirror(angle, neutral):
    a = JointCalibration("a", 1, neutral, 1, 0, 4095, 4096.0)
    b = JointCalibration("b", 2, neutral, -1, 0, 4095, 4096.0)
    assert a.tick(angle) - neutral == -(b.tick(angle) - neutral)
    assert abs(a.angle_deg(a.tick(angle)) - angle) <= 0.5 * 360 / 4096 + 1e-9


def test_round_half_away():
    assert round_half_away(np.array([0.5, -0.5, 1.5, -2.5, 0.49])).tolist() == [1, -1, 2, -3, 0]


def test_tick_outside_soft_limits_names_joint_angle_and_pose():
    cal = load_robot_and_calibration(CAL_DIR / "thesis-1-xl430.robot.toml")
    table = np.full((3, 8), 180.0)
    table[2, 5] = 260.0  # rl_knee
    with pytest.raises(TickLimitError, match=r"joint rl_knee: 260° in pose 2 is tick \d+, outside"):
        cal.angles_to_ticks(table)
    with pytest.raises(TickLimitError, match="joint fr_hip"):
        cal.goal_ticks([180, 180, 100, 180, 180, 180, 180, 180])


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


ROBOT = """format = "gaitbot.robot/1"
model = "thesis-3"
[bus]
protocol = "dynamixel2"
baud = 1000000
[joints]
fl_hip = { id = 1, servo = "xl430-w250" }
fl_knee = { id = 2, servo = "xl430-w250" }
fr_hip = { id = 3, servo = "xl430-w250" }
fr_knee = { id = 4, servo = "xl430-w250" }
r_hip = { id = 5, servo = "xl430-w250" }
r_knee = { id = 6, servo = "xl430-w250" }
"""


def test_robot_file_good_and_ordered_by_model(tmp_path):
    reordered = ROBOT.replace('fl_hip = { id = 1, servo = "xl430-w250" }\n', "") + \
        'fl_hip = { id = 1, servo = "xl430-w250" }\n'
    r = load_robot(_write(tmp_path, "bot.robot.toml", reordered))
    assert r.name == "bot" and r.model == "thesis-3"
    assert r.joint_names == ("fl_hip", "fl_knee", "fr_hip", "fr_knee", "r_hip", "r_knee")
    assert r.servos == {i: "xl430-w250" for i in range(1, 7)}
    assert r.joint_of_id(5) == "r_hip"


@pytest.mark.parametrize("edit, message", [
    (("fr_knee = { id = 4,", "fr_knee = { id = 3,"), "joints.fr_knee.id: id 3 is also fr_hip's"),
    (('r_knee = { id = 6, servo = "xl430-w250" }\n', ""), "no servo for r_knee"),
    (('r_knee = { id = 6', 'rr_knee = { id = 6'), "joints.rr_knee: model 'thesis-3' has no such joint"),
    (('id = 6, servo = "xl430-w250"', 'id = 6, servo = "xl430"'), "joints.r_knee.servo: 'xl430' is not a known"),
    (('id = 6, servo = "xl430-w250"', 'id = 6, servo = "sts3215"'), "sts3215 speaks feetech"),
    (("baud = 1000000", "baud = 1234"), "bus.baud: 1234 bit/s is not a rate"),
    (('protocol = "dynamixel2"', 'protocol = "can"'), "bus.protocol: 'can' is not a protocol"),
    # a missing key is named as missing, never as None (issue 29)
    (('id = 6, servo = "xl430-w250"', 'id = 6'), "joints.r_knee.servo: missing; give its model, one of xl430-w250"),
    (('r_knee = { id = 6, servo', 'r_knee = { servo'), "joints.r_knee.id: missing; give the servo's id"),
    (('protocol = "dynamixel2"', ''), "bus.protocol: missing; give one of dynamixel1, dynamixel2"),
    (('model = "thesis-3"', 'model = "thesis-9"'), "model: unknown model 'thesis-9'"),
    (("id = 1,", "id = 254,"), "off the bus's id range"),
    (('format = "gaitbot.robot/1"', 'format = "gaitbot.robot/9"'), "format:"),
    (("[bus]", "colour = 3\n[bus]"), "colour: unknown field"),
    (("[bus]", "[stall]\nload_pct = 150\n[bus]"), "stall.load_pct: 150 is not percent"),
    (("[bus]", "[stall]\ntimeout = 1\n[bus]"), "stall.timeout: unknown field"),
    (("[bus]", "[stall]\nenabled = 1\n[bus]"), "stall.enabled: 1 is not true or false"),
])
def test_robot_file_bad_fields(tmp_path, edit, message):
    path = _write(tmp_path, "bot.robot.toml", ROBOT.replace(*edit))
    with pytest.raises(RobotError, match=message.replace("(", r"\(").replace(".", r"\.")):
        load_robot(path)


def test_stall_limits_default_per_family_and_from_the_robot_file(tmp_path):
    from gaitbot.servo.catalog import STALL_DEFAULTS, Protocol

    r = load_robot(_write(tmp_path, "bot.robot.toml", ROBOT))
    assert r.stall is None and r.stall_limits == STALL_DEFAULTS[Protocol.DXL2]
    r = load_robot(_write(tmp_path, "bot.robot.toml", ROBOT.replace("[bus]", "[stall]\ntimeout_s = 1.5\n[bus]")))
    assert r.stall_limits.timeout_s == 1.5 and r.stall_limits.load_pct == STALL_DEFAULTS[Protocol.DXL2].load_pct
    again = load_robot(_write(tmp_path, "again.robot.toml", r.to_toml()))
    assert again.stall == r.stall


def test_robot_file_not_toml(tmp_path):
    with pytest.raises(RobotError, match="not valid TOML"):
        load_robot(_write(tmp_path, "bot.robot.toml", "format = \n"))
    with pytest.raises(RobotError, match="no such robot file"):
        load_robot(tmp_path / "none.robot.toml")


def _cal_text(robot, **override):
    cal = calibration_from_neutrals(robot, {j: 2048 for j in robot.joint_names},
                                    {j: 1 for j in robot.joint_names})
    text = cal.to_toml()
    for old, new in override.items():
        text = text.replace(old.replace("__", " = "), new, 1)
    return text


@pytest.mark.parametrize("old, new, message", [
    ("direction = 1", "direction = 0", r"joints\.fl_hip\.direction: 0 must be \+1 or -1"),
    ("neutral_tick = 2048", "neutral_tick = 5000", r"joints\.fl_hip\.neutral_tick: 5000 is off xl430-w250's range"),
    ("neutral_tick = 2048", "neutral_tick = 1000", r"neutral_tick: 1000 is outside the soft limits"),
    ("min_tick = 1195", "min_tick = 2950", "min_tick 2950 must be below max_tick"),
    ("neutral_tick = 2048", "neutral_tick = 2048.5", r"neutral_tick: 2048\.5 is not an integer"),
    ('robot = "bot"', 'robot = "other"', "calibration is for robot 'other'"),
    ("[joints.fl_hip]", "[joints.zz]\nneutral_tick = 1\n[joints.fl_hip]", "joints.zz: robot 'bot' has no such joint"),
])
def test_calibration_bad_fields(tmp_path, old, new, message):
    robot = load_robot(_write(tmp_path, "bot.robot.toml", ROBOT))
    text = _cal_text(robot).replace(old, new, 1)
    assert text != _cal_text(robot)
    with pytest.raises(RobotError, match=message):
        load_calibration(_write(tmp_path, "bot.calibration.toml", text), robot)


def test_calibration_missing_joint_and_file(tmp_path):
    robot = load_robot(_write(tmp_path, "bot.robot.toml", ROBOT))
    text = _cal_text(robot)
    cut = text.index("[joints.r_knee]")
    with pytest.raises(RobotError, match="no calibration for r_knee"):
        load_calibration(_write(tmp_path, "bot.calibration.toml", text[:cut]), robot)
    with pytest.raises(RobotError, match="no calibration file; run: gaitbot calibrate"):
        load_calibration(tmp_path / "none.calibration.toml", robot)


def test_calibration_round_trips_through_its_file(tmp_path):
    robot = load_robot(_write(tmp_path, "bot.robot.toml", ROBOT))
    cal = calibration_from_neutrals(robot, dict(zip(robot.joint_names, [2000, 2100, 1900, 2048, 1500, 2600])),
                                    dict(zip(robot.joint_names, [1, -1, -1, 1, 1, -1])))
    path = cal.save(tmp_path / "bot.calibration.toml")
    back = load_calibration(path, robot)
    assert back.joints == cal.joints


def test_soft_limits_refuse_a_horn_seated_off_centre(tmp_path):
    robot = load_robot(_write(tmp_path, "bot.robot.toml", ROBOT))
    with pytest.raises(RobotError, match=r"joint fl_knee \(servo 2\): neutral tick 300 leaves less than 70°"):
        calibration_from_neutrals(robot, dict(zip(robot.joint_names, [2048, 300, 2048, 2048, 2048, 2048])),
                                  {j: 1 for j in robot.joint_names})


def test_gait_for_another_model_or_other_joints_is_refused():
    robot = load_robot(CAL_DIR / "thesis-1-xl430.robot.toml")
    joints = robot.joint_names
    angles = np.full((8, 8), 170.0)
    robot.check_gait(Gait(model="thesis-1", joints=joints, angles_deg=angles))
    with pytest.raises(RobotError, match="gait is for model 'thesis-2'"):
        robot.check_gait(Gait(model="thesis-2", joints=joints, angles_deg=angles))
    with pytest.raises(RobotError, match="another order"):
        robot.check_gait(Gait(model="thesis-1", joints=joints[::-1], angles_deg=angles))
    with pytest.raises(RobotError, match=r"missing \['rr_knee'\], unknown \['tail'\]"):
        robot.check_gait(Gait(model="thesis-1", joints=joints[:-1] + ("tail",), angles_deg=angles))


def test_calibration_joint_order_must_match_robot():
    cal = load_robot_and_calibration(CAL_DIR / "thesis-1-xl430.robot.toml")
    with pytest.raises(RobotError, match="differ from robot"):
        Calibration(robot=cal.robot, joints=cal.joints[::-1])


def test_robot_file_carries_measured_servo_params(tmp_path):
    text = ROBOT + "\n[servo_params.fl_hip]\nsaturation_deg = 9.5\n"
    r = load_robot(_write(tmp_path, "bot.robot.toml", text))
    assert r.servo_params == {"fl_hip": {"saturation_deg": 9.5}}
    with pytest.raises(RobotError, match="servo_params.tail: model 'thesis-3' has no such joint"):
        load_robot(_write(tmp_path, "bad.robot.toml", ROBOT + "\n[servo_params.tail]\nsaturation_deg = 9.5\n"))
    assert load_robot(_write(tmp_path, "again.robot.toml", r.to_toml())).servo_params == r.servo_params


def test_the_one_robot_file_writer_writes_a_robot_or_an_edited_text(tmp_path):
    from gaitbot.robot import write_robot_file

    r = load_robot(_write(tmp_path, "bot.robot.toml", ROBOT + "\n[servo_params.fl_hip]\nsaturation_deg = 9.5\n"))
    path = write_robot_file(tmp_path / "new" / "bot.robot.toml", r)       # its folder is made
    again = load_robot(path)
    assert (again.joints, again.protocol, again.baud, again.servo_params) == (r.joints, r.protocol, r.baud,
                                                                             r.servo_params)
    edited = ROBOT.replace("[bus]", "# a comment the user keeps\n[bus]")
    assert write_robot_file(path, edited).read_text() == edited
    assert [p.name for p in path.parent.iterdir()] == ["bot.robot.toml"]  # no temp file left
