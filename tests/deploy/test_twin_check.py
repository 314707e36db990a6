"""deploy and upload replay the gait in the robot's twin before anything moves (issue 26)."""

import numpy as np
from deploy_helpers import CAL_DIR, example_gait

from gaitbot.cli import main
from gaitbot.gait import Gait
from gaitbot.hil.predict import predict_trip
from gaitbot.robot import load_robot_and_calibration

ROBOT = CAL_DIR / "thesis-1-xl430.robot.toml"
JOINTS = ("fl_hip", "fl_knee", "fr_hip", "fr_knee", "rl_hip", "rl_knee", "rr_hip", "rr_knee")


def test_a_gait_that_flips_in_the_twin_is_refused_before_the_port_opens(tmp_path, capsys):
    gait = example_gait("thesis-1", JOINTS).save(tmp_path / "best.json")
    missing = tmp_path / "ttyNONE"  # were the port opened, the error would be about it
    assert main(["deploy", str(gait), "--robot", str(ROBOT), "--port", str(missing), "--cycles", "3"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ends on its back after" in err[0] and "thesis-1-xl430's twin" in err[0]
    assert f"gaitbot evolve --robot {ROBOT}" in err[0] and "--force" in err[0] and "ttyNONE" not in err[0]
    # --force plays it anyway, with a warning: here the next thing is the missing port
    assert main(["deploy", str(gait), "--robot", str(ROBOT), "--port", str(missing), "--cycles", "3",
                 "--force", "--no-telemetry"]) == 2
    out = capsys.readouterr()
    assert "warning: in thesis-1-xl430's twin this gait ends on its back" in out.err
    assert "ttyNONE" in out.err


def test_upload_refuses_it_too(tmp_path, capsys):
    gait = example_gait("thesis-1", JOINTS).save(tmp_path / "best.json")
    assert main(["upload", str(gait), "--robot", str(ROBOT), "--port", str(tmp_path / "ttyNONE")]) == 2
    err = capsys.readouterr().err
    assert "ends on its back" in err and "nothing was moved" in err


def test_a_gait_that_stands_still_plays_to_the_end_upright():
    cal = load_robot_and_calibration(ROBOT)
    still = Gait(model="thesis-1", joints=JOINTS, angles_deg=np.full((8, 8), 170.0))
    assert predict_trip(cal, still, switches=12, period_s=1 / 3) is None
