"""The twin check replays deploy's move to the standing pose too (issue 26).

Measured: the imported pupper12's 5-generation robot-default gait (``data/pupper12-5gen.gait.json``,
``gaitbot evolve --robot calibration/pupper12/pupper12.robot.toml --generations 5``) is upright at
its last switch whichever pose the play stops on, but deploy's straight ramp to every joint 180°
tips it onto its side or back when the play stops after 63 switches (pose 6 held). Played the
default 10 cycles (80 switches, pose 7 held) the stand leaves it upright.
"""

from pathlib import Path

import pytest

from gaitbot.cli.twin_check import check_in_twin
from gaitbot.errors import GaitbotError
from gaitbot.gait import Gait
from gaitbot.hil.play import play_deploy
from gaitbot.hil.predict import predict_trip
from gaitbot.hil.servo_params import load_servo_params
from gaitbot.robot import load_robot_and_calibration

ROBOT = Path(__file__).parents[2] / "calibration" / "pupper12" / "pupper12.robot.toml"
GAIT = Path(__file__).parent / "data" / "pupper12-5gen.gait.json"


@pytest.fixture(scope="module")
def pupper():
    cal = load_robot_and_calibration(ROBOT)
    return cal, Gait.load(GAIT), load_servo_params(ROBOT, cal.robot.joint_names)


def test_a_flip_in_the_move_to_the_standing_pose_is_predicted(pupper):
    cal, gait, params = pupper
    # deploy in the twin (what the twin-driven emulator reproduces): the stand ends it flipped
    assert not play_deploy(cal, gait, duration_s=63 * gait.pose_s, servo_params=params).upright
    trip = predict_trip(cal, gait, switches=63, period_s=gait.pose_s, servo_params=params)
    assert trip is not None and trip.kind == "flip" and trip.in_stand
    assert "after the move to the standing pose" in trip.words()


def test_the_default_deploy_stands_upright_and_passes(pupper):
    cal, gait, params = pupper
    assert play_deploy(cal, gait, duration_s=80 * gait.pose_s, servo_params=params).upright
    assert predict_trip(cal, gait, switches=80, period_s=gait.pose_s, servo_params=params) is None


def test_deploy_refuses_it_naming_the_stand(pupper):
    cal, gait, _ = pupper
    with pytest.raises(GaitbotError) as err:
        check_in_twin(gait, cal, robot_path=ROBOT, switches=63, period_s=gait.pose_s, force=False, say=print)
    assert "after the move to the standing pose" in str(err.value) and "nothing was moved" in str(err.value)
