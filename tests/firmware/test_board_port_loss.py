"""`gaitbot upload` and `gaitbot board` survive the board's port vanishing mid-run: gaitsim (the
firmware in simavr on a pty, a real subprocess) is SIGKILLed after the command opened the port."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gaitbot.errors import TORQUE_UNKNOWN
from gaitbot.gait import Gait

ROOT = Path(__file__).resolve().parents[2]
ROBOT = ROOT / "calibration" / "thesis-1-xl430.robot.toml"
JOINTS = ("fl_hip", "fl_knee", "fr_hip", "fr_knee", "rl_hip", "rl_knee", "rr_hip", "rr_knee")


def _run_and_kill(board, *args, first_line=False):
    proc = subprocess.Popen([sys.executable, "-m", "gaitbot", *args, "--port", board.port, "--boot-wait", "3"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if first_line:  # upload prints the table before it opens the port
        assert proc.stdout.readline().startswith("gait table:")
    time.sleep(1.5)  # the command has opened the port and waits out the boot time
    os.kill(board.proc.pid, signal.SIGKILL)
    board.proc.wait(10)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, out + err
    assert "Traceback" not in out + err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "lost the board's port" in lines[0] and lines[0].endswith(TORQUE_UNKNOWN)


@pytest.mark.parametrize("action", ["play", "status"])
def test_board_command_survives_the_board_killed(tmp_path, sim_board, action):
    _run_and_kill(sim_board(tmp_path / "board.eeprom"), "board", action)


def test_upload_survives_the_board_killed(tmp_path, sim_board):
    import numpy as np

    gait = Gait(model="thesis-1", joints=JOINTS, angles_deg=np.full((8, 8), 170.0)).save(tmp_path / "g.json")
    _run_and_kill(sim_board(tmp_path / "board.eeprom"), "upload", str(gait), "--robot", str(ROBOT), "--no-twin-check",
                  first_line=True)
