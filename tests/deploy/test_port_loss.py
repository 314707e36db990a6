"""Every command that opens a servo bus survives the port vanishing mid-run.

`gaitbot emulate` runs in its own process on a pty; the command under test runs in another;
the emulator is SIGKILLed mid-run (the pty disappears: reads fail with EIO, tcflush with
termios.error, reopening with ENOENT). Each command must print one line naming what happened,
try once to reopen, say the torque state is unknown, and exit 1 — no traceback.
"""

import signal
import subprocess
import sys
import threading
import time

import pytest
from deploy_helpers import CAL_DIR, example_gait

from gaitbot.errors import TORQUE_UNKNOWN

ROBOT = CAL_DIR / "thesis-1-xl430.robot.toml"
JOINTS = ("fl_hip", "fl_knee", "fr_hip", "fr_knee", "rl_hip", "rl_knee", "rr_hip", "rr_knee")


class Proc:
    """A gaitbot subprocess whose stdout is collected by a thread (prompts end without newline)."""

    def __init__(self, *args):
        self.p = subprocess.Popen([sys.executable, "-m", "gaitbot", *args], stdin=subprocess.PIPE,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, bufsize=1)
        self.out = ""
        self._t = threading.Thread(target=self._read, daemon=True)
        self._t.start()

    def _read(self):
        while True:
            c = self.p.stdout.read(1)
            if not c:
                return
            self.out += c

    def wait_for(self, text, timeout=60):
        deadline = time.monotonic() + timeout
        while text not in self.out:
            assert self.p.poll() is None, f"exited {self.p.returncode} before {text!r}: {self.out}{self.p.stderr.read()}"
            assert time.monotonic() < deadline, f"no {text!r} in {self.out!r}"
            time.sleep(0.02)

    def finish(self, timeout=60):
        err = self.p.communicate(timeout=timeout)[1]
        self._t.join(5)
        return self.p.returncode, self.out, err


@pytest.fixture
def emulator():
    proc = subprocess.Popen([sys.executable, "-m", "gaitbot", "emulate", "--servo", "xl430-w250:1-8"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    path = proc.stdout.readline().strip()
    assert path.startswith("/dev/"), proc.stderr.read()

    def kill():
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)

    yield path, kill
    if proc.poll() is None:
        kill()


def _one_fault_line(rc, out, err):
    assert rc == 1, out + err
    assert "Traceback" not in out + err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    return lines[0]


def test_deploy_survives_the_emulator_killed(emulator, tmp_path):
    path, kill = emulator
    gait = example_gait("thesis-1", JOINTS).save(tmp_path / "g.json")
    cmd = Proc("deploy", str(gait), "--robot", str(ROBOT), "--no-twin-check", "--port", path, "--cycles", "50",
               "--telemetry", str(tmp_path / "t.csv"))
    cmd.wait_for("ramping")
    time.sleep(3.0)  # into the play
    kill()
    line = _one_fault_line(*cmd.finish())
    assert "stopped: port-lost: lost the port" in line and line.endswith(TORQUE_UNKNOWN)


def test_calibrate_survives_the_emulator_killed(emulator, tmp_path):
    path, kill = emulator
    out = tmp_path / "bot.calibration.toml"
    cmd = Proc("calibrate", "--robot", str(ROBOT), "--port", path, "--out", str(out))
    cmd.wait_for("press Enter")
    kill()
    cmd.p.stdin.write("\n")
    cmd.p.stdin.flush()
    line = _one_fault_line(*cmd.finish())
    assert "lost the port" in line and "reopening it failed" in line and line.endswith(TORQUE_UNKNOWN)
    assert not out.exists()


def test_identify_survives_the_emulator_killed(emulator):
    path, kill = emulator
    cmd = Proc("identify", "--robot", str(ROBOT), "--port", path, "--joint", "fl_knee", "--no-write")
    cmd.wait_for("keep the robot held")
    time.sleep(2.0)  # ramping / stepping, torque on
    kill()
    line = _one_fault_line(*cmd.finish())
    # the read in flight when the emulator died times out (a silent bus) or fails (a gone port)
    assert ("lost the port" in line or "the bus failed" in line) and line.endswith(TORQUE_UNKNOWN)


def test_scan_survives_the_emulator_killed(emulator):
    path, kill = emulator
    cmd = Proc("scan", "--port", path, "--protocol", "dynamixel1", "--baud", "1000000", "--baud", "57600")
    time.sleep(2.5)  # pinging id by id
    kill()
    rc, out, err = cmd.finish()
    assert rc == 1 and "Traceback" not in out + err, out + err
    last = err.strip().splitlines()[-1]
    assert "port" in last and ("went away" in last or "lost the port" in last), err


def test_deploy_survives_a_hung_emulator(tmp_path):
    """SIGSTOP: the pty stays, nothing answers, writes pile up (a wedged adapter): the play stops
    (no servo answers), one reopen, and the torque state is said to be unknown, exit 1."""
    proc = subprocess.Popen([sys.executable, "-m", "gaitbot", "emulate", "--servo", "xl430-w250:1-8"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        path = proc.stdout.readline().strip()
        gait = example_gait("thesis-1", JOINTS).save(tmp_path / "g.json")
        cmd = Proc("deploy", str(gait), "--robot", str(ROBOT), "--no-twin-check", "--port", path, "--cycles", "50", "--no-telemetry")
        cmd.wait_for("ramping")
        time.sleep(3.0)
        proc.send_signal(signal.SIGSTOP)
        line = _one_fault_line(*cmd.finish(timeout=120))
        assert "stopped: port-lost:" in line and line.endswith(TORQUE_UNKNOWN)
    finally:
        proc.send_signal(signal.SIGCONT)
        proc.kill()
        proc.wait(10)
