"""Fixtures for the deploy tests: the example XL430 robot and a gait for it."""

import pytest
from deploy_helpers import CAL_DIR, example_gait

from gaitbot.robot import load_robot_and_calibration


@pytest.fixture
def xl_cal():
    return load_robot_and_calibration(CAL_DIR / "thesis-1-xl430.robot.toml")


@pytest.fixture
def xl_gait(xl_cal):
    return example_gait("thesis-1", xl_cal.robot.joint_names)
