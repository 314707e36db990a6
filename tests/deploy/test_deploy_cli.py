"""``gaitbot deploy`` and ``gaitbot calibrate`` from the command line; end to end through a pty."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from deploy_helpers import CAL_DIR, example_gait

import gaitbot.servo.bus as bus_module
from gaitbot.cli import main
from gaitbot.deploy.telemetry import read_telemetry

ROBOT = CAL_DIR / "thesis-1-xl430.robot.toml"
JOINTS = ("fl_hip", "fl_knee", "fr_hip", "fr_knee", "rl_hip", "rl_knee", "rr_hip", "rr_knee")


@pytest.fixture
def gait_file(tmp_path):
    return example_gait("thesis-1", JOINTS).save(tmp_path / "best.json")


@pytest.fixture
def no_port(monkeypatch):
    """Record every attempt to open a port (none is expected)."""
    calls = []

    def refuse(*a, **kw):
        calls.append((a, kw))
        raise AssertionError("the port was opened")

    monkeypatch.setattr(bus_module, "open_bus", refuse)
    return calls


def test_dry_run_prints_schedule_and_ticks_without_a_port(gait_file, capsys, no_port):
    assert main(["deploy", str(gait_file), "--robot", str(ROBOT), "--dry-run", "--cycles", "2"]) == 0
    out = capsys.readouterr().out
    assert "16 switches, one every 333.3 ms" in out
    assert "110°=1252" in out and "230°=1479" in out  # fl_hip 110°; fr_hip (mirrored) 230°
    assert out.splitlines()[-1].startswith(f"next: gaitbot deploy {gait_file} --robot {ROBOT} --port PORT")
    assert no_port == []


def _bad_gait(path, **change):
    data = json.loads(Path(path).read_text())
    data.update(change)
    Path(path).write_text(json.dumps(data))
    return path


@pytest.mark.parametrize("case, message", [
    ("model", "gait is for model 'thesis-2'"),
    ("joints", "joints differ"),
    ("angle", r"angles_deg\[0\]\[0\]: 111° is off the angle grid"),
    ("calibration", r"joints\.fl_knee\.direction: 2 must be"),
    ("tempo", "tempo: -1.0 must be a positive number"),
    ("limits", r"joint rl_knee: 250° in pose 0 is tick 2844, outside its soft limits 1195\.\.2800"),
])
def test_bad_field_refused_before_the_port_is_opened(gait_file, tmp_path, capsys, no_port, case, message):
    args = ["deploy", str(gait_file), "--robot", str(ROBOT), "--no-twin-check", "--port", "/dev/ttyUSB9"]
    if case == "model":
        _bad_gait(gait_file, model="thesis-2")
    elif case == "joints":
        _bad_gait(gait_file, joints=[f"j{i}" for i in range(8)])
    elif case == "angle":
        data = json.loads(gait_file.read_text())
        data["angles_deg"][0][0] = 111
        del data["genome"]
        gait_file.write_text(json.dumps(data))
    elif case == "tempo":
        args += ["--tempo", "-1"]
    else:
        text = (CAL_DIR / "thesis-1-xl430.calibration.toml").read_text()
        if case == "calibration":
            text = text.replace("direction = 1", "direction = 2", 2).replace("direction = 2", "direction = 1", 1)
        else:
            text = text.replace("max_tick = 2901", "max_tick = 2800")
        (tmp_path / "cal.toml").write_text(text)
        args += ["--calibration", str(tmp_path / "cal.toml")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert re.search(message, err), err
    assert no_port == []


def test_missing_port_and_missing_calibration(gait_file, tmp_path, capsys, no_port):
    assert main(["deploy", str(gait_file), "--robot", str(ROBOT)]) == 2
    assert "--port: missing" in capsys.readouterr().err
    robot = tmp_path / "bot.robot.toml"
    robot.write_text(ROBOT.read_text())
    assert main(["deploy", str(gait_file), "--robot", str(robot), "--dry-run"]) == 2
    assert "no calibration file; run: gaitbot calibrate" in capsys.readouterr().err


def test_unopenable_port_is_a_one_line_error(gait_file, tmp_path, capsys):
    assert main(["deploy", str(gait_file), "--robot", str(ROBOT), "--no-twin-check", "--port", str(tmp_path / "ttyNONE"),
                 "--no-telemetry"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "ttyNONE" in err and "plugged in" in err


# --- end to end: `gaitbot emulate` in one process, `gaitbot deploy --port <pty>` in another ----------

def _gaitbot(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "gaitbot", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


@pytest.fixture
def emulator_pty():
    proc = _gaitbot("emulate", "--servo", "xl430-w250:1-8")
    try:
        path = proc.stdout.readline().strip()
        assert path.startswith("/dev/"), proc.stderr.read()
        yield path
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()


def _servo_state(path):
    from gaitbot.servo.bus import open_bus

    with open_bus(path, protocol="dynamixel2", servos={i: "xl430-w250" for i in range(1, 9)}) as bus:
        return ({i: bus.read(i, "torque_enable") for i in range(1, 9)},
                bus.sync_read("goal_position", range(1, 9)))


def test_end_to_end_through_a_pty(emulator_pty, gait_file, tmp_path):
    telemetry = tmp_path / "run.csv"
    proc = _gaitbot("deploy", str(gait_file), "--robot", str(ROBOT), "--no-twin-check", "--port", emulator_pty, "--cycles", "1",
                    "--tempo", "4", "--telemetry", str(telemetry))
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "stopped: finished: played 8 switches" in out and "torque off" in out
    assert "timing error p50" in out
    assert out.splitlines()[-1] == f"next: gaitbot compare {telemetry} --robot {ROBOT}   (the twin against this play, per joint)"
    assert "preflight: 8 servos answer with the right model, 11.1–11.1 V, 25–25 °C, no error bits" in out
    header, rows = read_telemetry(telemetry)
    assert len(rows) >= 8 and sorted(set(rows[:, 1].astype(int))) == list(range(8))
    # present positions follow the commands: by the end of each pose the servo is near it
    cmd = rows[:, 3:11]
    present = rows[:, 11:19]
    assert np.nanmin(np.abs(cmd - present)) < 1.0
    torque, goals = _servo_state(emulator_pty)
    assert set(torque.values()) == {0}
    assert set(goals.values()) == {2048}  # ended on the standing pose


def test_end_to_end_ctrl_c(emulator_pty, gait_file, tmp_path):
    proc = _gaitbot("deploy", str(gait_file), "--robot", str(ROBOT), "--no-twin-check", "--port", emulator_pty, "--cycles", "50",
                    "--no-telemetry")
    deadline = time.monotonic() + 30
    line = ""
    while "ramping" not in line and time.monotonic() < deadline:
        line = proc.stdout.readline()
    time.sleep(3.0)  # past the ramp, into the play
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "stopped: interrupted: stopped by Ctrl-C; stood, torque off" in err
    torque, goals = _servo_state(emulator_pty)
    assert set(torque.values()) == {0} and set(goals.values()) == {2048}


def test_end_to_end_blocked_horn_stops_the_play(gait_file):
    emu = _gaitbot("emulate", "--servo", "xl430-w250:1-8", "--blocked", "3")
    try:
        path = emu.stdout.readline().strip()
        proc = _gaitbot("deploy", str(gait_file), "--robot", str(ROBOT), "--no-twin-check", "--port", path, "--cycles", "20",
                        "--no-telemetry")
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == 1, out + err
        assert "stopped: stall: servo 3 (fr_hip) stalled:" in err and err.strip().endswith("torque off")
        torque, _ = _servo_state(path)
        assert set(torque.values()) == {0}
    finally:
        emu.send_signal(signal.SIGTERM)
        emu.wait(10)


def _emulated_open_bus(monkeypatch, emu):
    real = bus_module.open_bus

    def fake_open(port=None, **kw):
        kw.pop("latency_ms", None)
        return real(port_handler=emu.memory_port(), latency_ms=1.0, **kw)

    monkeypatch.setattr(bus_module, "open_bus", fake_open)


def test_calibrate_command_ctrl_c_at_a_prompt(monkeypatch, tmp_path, capsys, xl_cal):
    from deploy_helpers import make_emulator

    robot = tmp_path / "bot.robot.toml"
    robot.write_text(ROBOT.read_text().replace('name = "thesis-1-xl430"', 'name = "bot"'))
    emu = make_emulator(xl_cal)
    for s in emu.servos.values():
        s.set("torque_enable", 1)  # left on by an earlier session
    _emulated_open_bus(monkeypatch, emu)
    prompts = []

    def ctrl_c(prompt=""):
        prompts.append(prompt)
        raise KeyboardInterrupt

    monkeypatch.setattr("builtins.input", ctrl_c)
    assert main(["calibrate", "--port", "/dev/ttyFAKE", "--robot", str(robot)]) == 130
    assert prompts and "straight down" in prompts[0]
    assert "interrupted" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bot.robot.toml"]
    assert not any(s.torque_enabled for s in emu.servos.values())


def test_calibrate_command_refuses_a_wrong_model(monkeypatch, tmp_path, capsys, xl_cal):
    from gaitbot.servo.emulator import EmulatedServo, Emulator

    emu = Emulator("dynamixel2", [EmulatedServo(i, "xm430-w350" if i == 5 else "xl430-w250") for i in range(1, 9)])
    _emulated_open_bus(monkeypatch, emu)
    monkeypatch.setattr("builtins.input", lambda prompt="": pytest.fail("prompted"))
    assert main(["calibrate", "--port", "/dev/ttyFAKE", "--robot", str(ROBOT), "--out",
                 str(tmp_path / "c.toml")]) == 2
    err = capsys.readouterr().err
    assert "servo 5 (rl_hip) is xm430-w350 (1020), expected xl430-w250 (1060)" in err
    assert not (tmp_path / "c.toml").exists()


def test_default_telemetry_file_is_beside_the_gait_and_new_each_run():
    import datetime as dt

    from gaitbot.deploy.session import default_telemetry_path

    when = dt.datetime(2026, 12, 13, 10, 15, 0, tzinfo=dt.timezone.utc)
    assert default_telemetry_path("runs/x/best.json", now=when) == Path("runs/x/best.telemetry-20261213T101500Z.csv")


def _realtime():
    """preexec_fn: SCHED_FIFO where allowed (real servos answer whatever the host's CPU load)."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
    except (AttributeError, OSError):
        pass


def test_end_to_end_with_telemetry_under_cpu_load(gait_file, tmp_path):
    """Two CPU-bound busy loops compete with the player for the 2 cores: the play still finishes
    cleanly (late replies are read or retried, not counted as a gone servo). The emulator runs
    under SCHED_FIFO where allowed, as servos are hardware that never waits for a CPU; the
    player runs without (--no-realtime): its own scheduling is what is under test."""
    emu = subprocess.Popen([sys.executable, "-m", "gaitbot", "emulate", "--servo", "xl430-w250:1-8"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_realtime)
    path = emu.stdout.readline().strip()
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        telemetry = tmp_path / "run.csv"
        proc = _gaitbot("deploy", str(gait_file), "--robot", str(ROBOT), "--no-twin-check", "--port", path, "--cycles", "2",
                        "--tempo", "2", "--telemetry", str(telemetry), "--no-realtime")
        out, err = proc.communicate(timeout=120)
    finally:
        for h in hogs:
            h.kill()
            h.wait()
        emu.send_signal(signal.SIGTERM)
        emu.wait(10)
    assert proc.returncode == 0, out + err
    assert "stopped: finished" in out and "stopped answering" not in out + err
    _, rows = read_telemetry(telemetry)
    assert len(rows) >= 8  # rows are best effort (a read that would delay a switch is skipped)


def test_an_existing_telemetry_file_is_refused_unless_forced(gait_file, tmp_path, capsys, no_port):
    old = tmp_path / "old.csv"
    old.write_text("precious\n")
    assert main(["deploy", str(gait_file), "--robot", str(ROBOT), "--no-twin-check", "--port", "/dev/null", "--telemetry",
                 str(old)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--telemetry:" in err and "exists" in err and "--force" in err
    assert old.read_text() == "precious\n" and not no_port


@pytest.mark.parametrize("case", ["missing servos", "tempo"])
def test_a_deploy_refused_before_anything_moved_writes_no_telemetry(case, gait_file, monkeypatch, capsys):
    from gaitbot.servo.emulator import EmulatedServo, Emulator

    ids = range(1, 5) if case == "missing servos" else range(1, 9)  # the robot has 8
    _emulated_open_bus(monkeypatch, Emulator("dynamixel2", [EmulatedServo(i, "xl430-w250") for i in ids]))
    before = sorted(p.name for p in gait_file.parent.iterdir())
    args = ["deploy", str(gait_file), "--robot", str(ROBOT), "--port", "/dev/ttyFAKE", "--no-realtime",
            "--no-twin-check"]  # a synthetic gait: what is tested is preflight and tempo, not the twin's verdict
    assert main(args + (["--tempo", "2000"] if case == "tempo" else [])) == 2  # default telemetry beside the gait
    err = capsys.readouterr().err
    assert ("5 (rl_hip)" in err and "do not answer" in err) if case == "missing servos" else "lower --tempo" in err
    assert sorted(p.name for p in gait_file.parent.iterdir()) == before
