"""The commands: emulate (a real subprocess on a pty), scan, ports."""

import os
import select
import signal
import subprocess
import sys

import pytest

from gaitbot.cli import main
from gaitbot.servo.bus import open_bus
from gaitbot.servo.emulator import EmulatedServo, Emulator


def test_emulate_prints_the_pty_first_and_serves_until_sigterm():
    proc = subprocess.Popen([sys.executable, "-m", "gaitbot", "emulate",
                             "--servo", "xl430-w250:1-6", "--servo", "xm430-w350:7-8"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 20.0)
        assert ready, "no output from gaitbot emulate"
        path = proc.stdout.readline().strip()
        assert path.startswith("/dev/pts/") and os.path.exists(path)
        with open_bus(path, protocol="dynamixel2") as bus:
            assert bus.scan(range(10)) == {**{i: 1060 for i in range(1, 7)}, 7: 1020, 8: 1020}
            bus.set_torque(range(1, 9), True)
            bus.sync_write("goal_position", {i: 2048 for i in range(1, 9)})
            assert bus.sync_read("goal_position", range(1, 9)) == {i: 2048 for i in range(1, 9)}
    finally:
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert "emulating 8 dynamixel2 servo(s)" in err


@pytest.mark.parametrize("args, message", [
    (["--servo", "xl430-w250:1-4", "--servo", "sts3215:5"], "one protocol family"),
    (["--servo", "xl430"], "expected MODEL:IDS"),
    (["--servo", "xl999:1"], "known models: xl430-w250"),
    (["--servo", "xl430-w250:1-4", "--servo", "xm430-w350:4"], "servo id 4 given twice"),
    (["--servo", "xl430-w250:8-1"], "ids run 0..252, low-high"),
    (["--servo", "xl430-w250:1-2", "--baud", "1234"], "--baud: 1234 bit/s is not a rate xl430-w250 supports"),
    (["--servo", "xl430-w250:1-2", "--blocked", "5"], "--blocked: servo 5 is not emulated"),
])
def test_emulate_refuses_bad_specs_in_one_line(capsys, args, message):
    assert main(["emulate", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_emulate_exits_130_on_ctrl_c():
    proc = subprocess.Popen([sys.executable, "-m", "gaitbot", "emulate", "--servo", "xl430-w250:1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().startswith("/dev/")
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=10) == 130


@pytest.mark.parametrize("command", [["scan", "--port", "/dev/null"],
                                     ["calibrate", "--port", "/dev/null", "--robot", "calibration/thesis-1-xl430.robot.toml"]])
@pytest.mark.parametrize("value", ["-5", "nan", "5000"])
def test_latency_ms_is_validated_in_one_line(capsys, command, value):
    assert main([*command, "--latency-ms", value]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--latency-ms:" in err and "open the bus" not in err


def test_one_latency_default_for_every_bus_command():
    from gaitbot.cli import build_parser
    from gaitbot.cli.bus_args import latency_ms
    from gaitbot.servo.catalog import DEFAULT_LATENCY_MS

    parser = build_parser()
    for cmd in (["scan", "--port", "P"], ["calibrate", "--port", "P", "--robot", "R"],
                ["identify", "--port", "P", "--robot", "R", "--joint", "J"], ["deploy", "G", "--robot", "R"]):
        assert latency_ms(parser.parse_args(cmd)) == DEFAULT_LATENCY_MS, cmd


def test_blocked_horn_freezes_position_and_reads_full_load():
    from gaitbot.servo.catalog import SERVOS

    for model in ("xl430-w250", "xm430-w350", "sts3215", "ax-12a"):
        m = SERVOS[model]
        emu = Emulator(m.protocol, [EmulatedServo(1, model)])
        bus = open_bus(protocol=m.protocol, servos={1: model}, port_handler=emu.memory_port(), latency_ms=1.0)
        emu.servos[1].block()
        start = bus.read(1, "present_position")
        bus.set_torque([1], True)
        bus.write(1, "goal_position", start + 100)
        assert bus.read(1, "present_position") == start
        assert abs(bus.read_health(1).load_pct - 100.0) < 1.0, model
        assert bus.read_health(1).error_bits == 0  # no error bit: only the load tells
        emu.servos[1].block(False)
        bus.set_torque([1], False)
        assert bus.read_health(1).load_pct == 0


def test_scan_finds_servos_names_them_once_across_p1_and_feetech(capsys):
    for model, protocol, ids in (("sts3215", "feetech", (1, 3)), ("ax-12a", "dynamixel1", (2,))):
        emu = Emulator(protocol, [EmulatedServo(i, model) for i in ids], baud=115_200)
        path = emu.start_pty()
        try:
            rc = main(["scan", "--port", path, "--protocol", "dynamixel1", "--protocol", "feetech",
                       "--baud", "115200", "--baud", "1000000", "--ids", "0-4"])
        finally:
            emu.stop()
        assert rc == 0
        out = capsys.readouterr().out.splitlines()
        rows = [line.split() for line in out[1:]]
        assert rows == [[str(i), model, str(emu.servos[i].model.model_number),
                         str(emu.servos[i].get("firmware_version")), "115200", protocol]
                        for i in ids]


def test_scan_dynamixel2_broadcast(capsys):
    emu = Emulator("dynamixel2", [EmulatedServo(i, "xl-320") for i in (4, 9)])
    path = emu.start_pty()
    try:
        assert main(["scan", "--port", path, "--protocol", "dynamixel2", "--baud", "1000000"]) == 0
    finally:
        emu.stop()
    rows = [line.split() for line in capsys.readouterr().out.splitlines()[1:]]
    assert [r[:2] for r in rows] == [["4", "xl-320"], ["9", "xl-320"]]


def test_scan_with_nothing_there_fails_with_advice(capsys):
    emu = Emulator("dynamixel2", [EmulatedServo(1, "xl430-w250")])
    path = emu.start_pty()
    try:
        assert main(["scan", "--port", path, "--protocol", "feetech", "--baud", "1000000",
                     "--ids", "0-2"]) == 1
    finally:
        emu.stop()
    assert "no servos answered" in capsys.readouterr().err


def test_ports_lists_or_says_none(capsys):
    assert main(["ports"]) == 0
    assert capsys.readouterr().out.strip()


@pytest.mark.parametrize("model", ["xl430-w250", "sts3215", "ax-12a"])
def test_set_id_renames_a_servo_and_refuses_a_taken_id(capsys, model):
    from gaitbot.servo.catalog import SERVOS

    proto = SERVOS[model].protocol.value
    emu = Emulator(proto, [EmulatedServo(1, model), EmulatedServo(7, model)])
    emu.servos[1].set("torque_enable", 1)
    path = emu.start_pty()
    try:
        base = ["set-id", "--port", path, "--protocol", proto, "--latency-ms", "4", "--baud", "1000000"]
        assert main([*base, "--from", "1", "--to", "7"]) == 2
        err = capsys.readouterr().err
        assert "--to: id 7 is taken by a " + model in err and err.count("\n") == 1
        assert set(emu.servos) == {1, 7}
        assert main([*base, "--from", "1", "--to", "3"]) == 0
        assert f"servo 1 ({model}) is now id 3" in capsys.readouterr().out
        assert set(emu.servos) == {3, 7} and not emu.servos[3].torque_enabled
        if "eeprom_lock" in SERVOS[model].registers:
            assert emu.servos[3].get("eeprom_lock") == 1  # locked again after the write
        assert main([*base, "--from", "1", "--to", "4"]) == 2
        assert "no servo answers at id 1" in capsys.readouterr().err
    finally:
        emu.stop()


def test_duplicate_id_in_a_robot_file_points_to_set_id(tmp_path):
    from gaitbot.robot import RobotError, load_robot

    src = open("calibration/thesis-1-xl430.robot.toml").read().replace("fr_knee = { id = 4,", "fr_knee = { id = 3,")
    path = tmp_path / "bot.robot.toml"
    path.write_text(src)
    with pytest.raises(RobotError, match="gaitbot set-id --port PORT --from OLD --to NEW"):
        load_robot(path)


def test_every_servo_has_a_factory_baud_it_can_be_set_to():
    from gaitbot.servo.catalog import FACTORY_BAUD, SERVOS, factory_bauds

    assert set(FACTORY_BAUD) == set(SERVOS)
    assert all(FACTORY_BAUD[n] in m.baud_codes for n, m in SERVOS.items())
    assert factory_bauds("dynamixel2") == (57600, 1_000_000)  # X series (3 models), then the XL-320
    assert factory_bauds("feetech") == (1_000_000,) and factory_bauds("dynamixel1") == (1_000_000,)


@pytest.mark.parametrize("model, baud", [("xl430-w250", 57600), ("xl-320", 1_000_000), ("sts3215", 1_000_000)])
def test_set_id_without_baud_reaches_a_factory_new_servo(capsys, model, baud):
    from gaitbot.servo.catalog import SERVOS

    proto = SERVOS[model].protocol.value
    emu = Emulator(proto, [EmulatedServo(1, model)], baud=baud)  # as it ships: id 1, factory rate
    path = emu.start_pty()
    try:
        assert main(["set-id", "--port", path, "--protocol", proto, "--to", "5"]) == 0
        out, err = capsys.readouterr()
        assert f"servo 1 ({model}) is now id 5, at {baud} bit/s" in out
        assert f"looking for servo 1 at {baud} bit/s" in err
        assert set(emu.servos) == {5}
        assert main(["set-id", "--port", path, "--protocol", proto, "--to", "6"]) == 2
        err = capsys.readouterr().err.splitlines()[-1]
        assert "no servo answers at id 1 at the factory rates" in err and "--baud" in err
    finally:
        emu.stop()
