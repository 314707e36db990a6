"""What real clients (LeRobot's buses, DYNAMIXEL Wizard) rely on, emulated: homing offset, drive
mode, status return level, return delay, Feetech's EEPROM lock, EEPROM locked by torque."""

import pytest
from servo_helpers import make

from gaitbot.servo.bus import ServoError
from gaitbot.servo.catalog import SERVOS
from gaitbot.servo.emulator import EmulatedServo, Emulator


@pytest.mark.parametrize("model, sign", [("xl430-w250", +1), ("xm430-w350", +1), ("sts3215", -1)])
def test_homing_offset_shifts_present_position_by_the_familys_sign(model, sign):
    emu, bus = make(model, (1,))
    servo = emu.servos[1]
    servo.set_present(position_tick=2000)  # the shaft
    assert bus.read(1, "present_position") == 2000
    bus.write(1, "homing_offset", 100)
    assert bus.read(1, "homing_offset") == 100
    assert bus.read(1, "present_position") == 2000 + sign * 100  # X: actual + offset; STS: actual − offset
    assert servo.actual_tick == 2000
    servo.set_present(position_tick=1500)  # the shaft moves (by hand, or a twin)
    assert bus.read(1, "present_position") == 1500 + sign * 100
    # a goal is in the host's frame: the shaft goes to goal − sign × offset
    bus.set_torque([1], True)
    bus.write(1, "goal_position", 1800 + sign * 100)
    for _ in range(200):
        emu.clock.advance(0.01)
        bus.read(1, "present_position")
    assert servo.actual_tick == 1800


def test_homing_offset_is_eeprom_locked_while_torque_is_on_on_protocol_2():
    emu, bus = make("xl430-w250", (1,))
    bus.set_torque([1], True)
    with pytest.raises(ServoError, match="refused"):
        bus.write(1, "homing_offset", 100)


def test_drive_mode_reverse_mirrors_the_position():
    emu, bus = make("xl430-w250", (1,))
    emu.servos[1].set_present(position_tick=1000)
    bus.write(1, "drive_mode", 1)
    assert bus.read(1, "present_position") == 4096 - 1000
    bus.write(1, "homing_offset", 10)
    assert bus.read(1, "present_position") == 4096 - 1000 + 10 and emu.servos[1].actual_tick == 1000


@pytest.mark.parametrize("model, level, read_ok, write_ok", [
    ("xl430-w250", 2, True, True), ("xl430-w250", 1, True, False), ("xl430-w250", 0, False, False),
    ("ax-12a", 1, True, False), ("sts3215", 1, True, True), ("sts3215", 0, True, False)])
def test_status_return_level_decides_which_instructions_are_answered(model, level, read_ok, write_ok):
    emu, bus = make(model, (1,))
    emu.servos[1].set("status_return_level", level)
    assert bus.ping(1) == SERVOS[model].model_number  # a ping is always answered

    def answered(call):
        try:
            call()
            return True
        except ServoError as exc:
            assert "no status packet" in str(exc)
            return False

    assert answered(lambda: bus.read(1, "present_position")) is read_ok
    assert answered(lambda: bus.write(1, "goal_speed", 7)) is write_ok
    assert emu.servos[1].get("goal_speed") == 7  # carried out either way


def test_return_delay_time_delays_each_reply_on_a_timed_wire():
    emu = Emulator("dynamixel2", [EmulatedServo(1, "xl430-w250")])
    emu.servos[1].set("return_delay", 250)  # the factory value: 250 × 2 µs
    ping = bytes.fromhex("fffffd0001030001" "19 4e".replace(" ", ""))
    assert [d for d, _ in emu.receive(ping)] == [0.0]  # in memory: at once (deterministic)
    emu.timed = True  # the pty transport sets this
    assert [round(d, 6) for d, _ in emu.receive(ping)] == [0.0005]


def test_feetech_eeprom_lock_decides_what_survives_a_power_cycle():
    emu, bus = make("sts3215", (1,))
    servo = emu.servos[1]
    assert bus.read(1, "eeprom_lock") == 1  # ships locked
    bus.write(1, "max_position_limit", 3000)
    assert bus.read(1, "max_position_limit") == 3000  # in force now ...
    servo.power_cycle()
    assert bus.read(1, "max_position_limit") == 4095  # ... but not saved
    bus.write(1, "eeprom_lock", 0)
    bus.write(1, "max_position_limit", 3000)
    bus.write(1, "eeprom_lock", 1)
    servo.power_cycle()
    assert bus.read(1, "max_position_limit") == 3000 and bus.read(1, "eeprom_lock") == 1


def test_dynamixel_eeprom_writes_survive_a_power_cycle():
    emu, bus = make("xl430-w250", (1,))
    bus.write(1, "homing_offset", -50)
    emu.servos[1].set_present(position_tick=2000)
    emu.servos[1].power_cycle()
    assert bus.read(1, "homing_offset") == -50 and bus.read(1, "present_position") == 1950
    assert not emu.servos[1].torque_enabled
