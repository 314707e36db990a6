"""deploy writes the firmware P gain the twin assumed and refuses a servo that does not keep it
(issue 15, item 2): against the byte-level emulator, through the real SDKs."""

from __future__ import annotations

import dataclasses

import pytest

from gaitbot.deploy.preflight import sync_position_gains
from gaitbot.errors import GaitbotError
from gaitbot.robot import load_robot
from gaitbot.servo.bus import open_bus
from gaitbot.servo.catalog import Reg
from gaitbot.servo.emulator import EmulatedServo, Emulator

ROBOTS = ["calibration/thesis-1-xl430.robot.toml", "calibration/thesis-1-sts3215.robot.toml"]


def _bus(robot):
    emu = Emulator(robot.protocol, [EmulatedServo(servo_id=j.servo_id, model=j.servo) for j in robot.joints],
                   baud=robot.baud)
    return emu, open_bus(protocol=robot.protocol, baud=robot.baud, servos=robot.servos,
                         port_handler=emu.memory_port(), latency_ms=1.0)


@pytest.mark.parametrize("path", ROBOTS)
def test_factory_gains_are_left_alone_and_a_robot_files_kp_is_written(path):
    robot = load_robot(path)
    emu, bus = _bus(robot)
    with bus:
        sync_position_gains(bus, robot)  # XL430: factory 640, the twin's default_kp 800 (issue 25)
        first = robot.joints[0]
        want = int(first.servo_model.default_kp) // 2
        robot = dataclasses.replace(robot, joints=(dataclasses.replace(first, kp=float(want)), *robot.joints[1:]))
        lines = sync_position_gains(bus, robot)
        assert len(lines) == 1 and f"set to {want}" in lines[0]
        assert bus.read(first.servo_id, Reg.POSITION_P_GAIN) == want
        assert bus.read(first.servo_id, Reg.TORQUE_ENABLE) == 0
        assert sync_position_gains(bus, robot) == []  # read back: nothing left to do


def test_a_gain_the_register_cannot_hold_is_refused_in_one_line():
    robot = load_robot(ROBOTS[0])
    first = robot.joints[0]
    robot = dataclasses.replace(robot, joints=(dataclasses.replace(first, kp=100000.0), *robot.joints[1:]))
    emu, bus = _bus(robot)
    with bus, pytest.raises(GaitbotError, match="position_p_gain=100000") as info:
        sync_position_gains(bus, robot)  # 100000 does not fit the 2-byte register
    assert "\n" not in str(info.value)
