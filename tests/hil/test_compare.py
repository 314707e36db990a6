"""``gaitbot compare``: near zero on the twin-driven emulator's own telemetry, large where the servo differs."""

from __future__ import annotations

import numpy as np
import pytest
from hil_helpers import CALIBRATION, DATA

from gaitbot.cli import main
from gaitbot.deploy import TelemetryWriter, plan, play
from gaitbot.gait import Gait
from gaitbot.hil.compare import CompareError, compare_telemetry, infer_pose_s
from gaitbot.hil.servo_params import ServoParams
from gaitbot.hil.twin_servos import TwinServos
from gaitbot.robot import load_robot_and_calibration
from gaitbot.servo.bus import open_bus

ROBOT = CALIBRATION / "thesis-1-xl430.robot.toml"


class Clock:
    def __init__(self) -> None:
        self.t = 7.0

    def now(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += max(0.0, dt)


def telemetry_from_twin(path, *, servo_params=None, duration_s=3.0, tempo=1.0):
    """Deploy the fixture gait to an in-memory twin-driven emulator, logging telemetry to ``path``."""
    cal = load_robot_and_calibration(ROBOT)
    clock = Clock()
    twin = TwinServos(cal, clock=clock.now, servo_params=servo_params)
    bus = open_bus(protocol=cal.robot.protocol, baud=cal.robot.baud, servos=cal.robot.servos,
                   port_handler=twin.emulator.memory_port())
    with TelemetryWriter(path, cal.robot.joint_names) as w:
        r = play(plan(Gait.load(DATA / "thesis-1.gait.json"), cal, duration_s=duration_s, tempo=tempo), bus,
                 clock=clock.now, sleep=clock.sleep, telemetry=w)
    assert r.reason == "finished" and r.telemetry_rows >= 40 * duration_s, r.message
    return cal


def test_compare_is_near_zero_on_the_emulators_own_telemetry(tmp_path, capsys):
    tel = tmp_path / "tel.csv"
    telemetry_from_twin(tel)
    code = main(["compare", str(tel), "--robot", str(ROBOT), "--plot", str(tmp_path / "c.png")])
    out = capsys.readouterr().out
    assert code == 0
    res = compare_telemetry(tel, load_robot_and_calibration(ROBOT))
    # what is left is the present tick's rounding: half a tick, 0.044° on a 4096-tick servo
    assert res.max_deg.max() < 360.0 / 4096
    assert res.pose_s == pytest.approx(1 / 3, abs=1e-5)
    assert "fl_hip" in out and "<- largest gap" not in out
    assert (tmp_path / "c.png").stat().st_size > 10_000


def test_compare_names_the_joint_whose_servo_differs(tmp_path):
    tel = tmp_path / "tel.csv"
    slow = ServoParams(saturation_deg=25.0, speed_limit_deg_s=150.0, time_constant_s=0.04)
    cal = telemetry_from_twin(tel, servo_params={"rr_knee": slow})
    res = compare_telemetry(tel, cal)
    assert res.joints[int(np.argmax(res.rms_deg))] == "rr_knee"
    assert res.rms_deg.max() > 5.0
    assert "rr_knee" in [line.split()[0] for line in res.table().splitlines() if "largest gap" in line]


def test_pose_period_is_read_off_the_log(tmp_path):
    tel = tmp_path / "tel.csv"
    telemetry_from_twin(tel, duration_s=2.0, tempo=1.25)
    from gaitbot.hil.compare import read_log

    t, switch, _, _ = read_log(tel, load_robot_and_calibration(ROBOT).robot.joint_names)
    assert infer_pose_s(t, switch) == pytest.approx(1 / 3 / 1.25, abs=1e-5)


def test_bad_telemetry_is_one_clear_error(tmp_path, capsys):
    cal = load_robot_and_calibration(ROBOT)
    wrong = tmp_path / "other.csv"
    wrong.write_text("t_s,pose,cycle,cmd_a_deg,present_a_deg,load_a_pct\n0,0,0,180,180,\n")
    with pytest.raises(CompareError, match="no column 'cmd_fl_hip_deg'"):
        compare_telemetry(wrong, cal)
    cut = tmp_path / "cut.csv"
    telemetry_from_twin(cut, duration_s=1.0)
    cut.write_text(cut.read_text()[:-40])  # a log cut off mid-row
    code = main(["compare", str(cut), "--robot", str(ROBOT), "--no-plot"])
    assert code == 2 and "is not a row of numbers" in capsys.readouterr().err
    assert main(["compare", str(tmp_path / "missing.csv"), "--robot", str(ROBOT)]) == 2
