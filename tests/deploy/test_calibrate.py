"""``calibrate``: the interactive procedure driven by an injected ``ask``, against the emulator."""

import pytest
from deploy_helpers import make_emulator, open_memory_bus

from gaitbot.deploy.calibrate import CalibrationAborted, calibrate
from gaitbot.errors import GaitbotError
from gaitbot.robot import load_calibration

NEUTRAL = [2000, 2100, 1990, 2060, 2048, 1900, 2200, 2010]
# How the "user" swings each joint forward: +1 moves the tick up, -1 down (mirrored servos).
SWING = [+1, -1, -1, +1, +1, +1, -1, -1]


class Hands:
    """The user's hands and answers: moves the emulated servos as each prompt asks."""

    def __init__(self, emu, robot, *, answer="y", swing_deg=30.0, interrupt_at=None, small_first=0):
        self.emu, self.robot = emu, robot
        self.answer, self.swing_deg = answer, swing_deg
        self.interrupt_at = interrupt_at
        self.small_first = small_first  # this many swings of only 3° first
        self.prompts = []

    def __call__(self, prompt):
        self.prompts.append(prompt)
        if self.interrupt_at is not None and len(self.prompts) == self.interrupt_at:
            raise KeyboardInterrupt
        if prompt.startswith("Torque is off. Hold every leg straight down"):
            for k, j in enumerate(self.robot.joints):
                self.emu.servos[j.servo_id].set_present(position_tick=NEUTRAL[k])
            return ""
        if prompt.startswith("Swing "):
            name = prompt.split()[1]
            k = self.robot.joint_names.index(name)
            deg = 3.0 if self.small_first > 0 else self.swing_deg
            self.small_first -= 1
            sid = self.robot.joint(name).servo_id
            self.emu.servos[sid].set_present(position_tick=NEUTRAL[k] + SWING[k] * round(deg * 4096 / 360))
            return ""
        return self.answer


def test_calibrate_measures_neutral_and_direction_and_writes_atomically(xl_cal, tmp_path):
    emu = make_emulator(xl_cal)
    bus = open_memory_bus(xl_cal, emu)
    robot = xl_cal.robot
    bus.set_torque(list(robot.servo_ids), True)
    hands = Hands(emu, robot)
    out = tmp_path / "bot.calibration.toml"
    lines = []
    cal = calibrate(bus, robot, out, ask=hands, say=lines.append)
    assert out.exists() and not list(tmp_path.glob(".*tmp"))
    back = load_calibration(out, robot)
    assert [j.neutral_tick for j in back.joints] == NEUTRAL
    # forward is below 180°: a tick that rose when swung forward means direction -1
    assert [j.direction for j in back.joints] == [-s for s in SWING]
    assert back.joints == cal.joints
    assert all(j.min_tick == n - 853 and j.max_tick == n + 853 for j, n in zip(back.joints, NEUTRAL))
    assert not any(s.torque_enabled for s in emu.servos.values())
    assert len(hands.prompts) == 1 + 8 + 1 and hands.prompts[-1].startswith("Write ")
    table = next(line for line in lines if line.startswith("joint"))
    assert "\nfr_hip   3   1990     +1   1137  2843  105..255\n" in table


@pytest.mark.parametrize("at", [1, 2, 5, 10])
def test_ctrl_c_at_any_prompt_leaves_no_file_and_no_torque(xl_cal, tmp_path, at):
    emu = make_emulator(xl_cal)
    bus = open_memory_bus(xl_cal, emu)
    bus.set_torque(list(xl_cal.robot.servo_ids), True)
    out = tmp_path / "bot.calibration.toml"
    with pytest.raises(KeyboardInterrupt):
        calibrate(bus, xl_cal.robot, out, ask=Hands(emu, xl_cal.robot, interrupt_at=at), say=lambda s: None)
    assert list(tmp_path.iterdir()) == []
    assert not any(s.torque_enabled for s in emu.servos.values())


def test_saying_no_or_ending_input_writes_nothing(xl_cal, tmp_path):
    emu = make_emulator(xl_cal)
    bus = open_memory_bus(xl_cal, emu)
    out = tmp_path / "bot.calibration.toml"
    out.write_text("old")
    with pytest.raises(CalibrationAborted, match="not written"):
        calibrate(bus, xl_cal.robot, out, ask=Hands(emu, xl_cal.robot, answer="n"), say=lambda s: None)
    assert out.read_text() == "old"

    def eof(prompt):
        raise EOFError

    with pytest.raises(CalibrationAborted, match="input ended"):
        calibrate(bus, xl_cal.robot, out, ask=eof, say=lambda s: None)
    assert out.read_text() == "old"


def test_a_joint_that_does_not_move_is_asked_again_then_refused(xl_cal, tmp_path):
    emu = make_emulator(xl_cal)
    bus = open_memory_bus(xl_cal, emu)
    lines = []
    hands = Hands(emu, xl_cal.robot, small_first=2)
    calibrate(bus, xl_cal.robot, tmp_path / "a.toml", ask=hands, say=lines.append)
    assert sum(p.startswith("Swing fl_hip") for p in hands.prompts) == 3
    assert any("moved only 3.0°" in line for line in lines)
    with pytest.raises(GaitbotError, match=r"joint fl_hip \(servo 1\) did not move 10° in 3 tries"):
        calibrate(bus, xl_cal.robot, tmp_path / "b.toml", ask=Hands(emu, xl_cal.robot, small_first=99),
                  say=lambda s: None)
    assert not (tmp_path / "b.toml").exists()


def test_wrong_or_missing_servo_is_refused_before_any_prompt(xl_cal, tmp_path):
    emu = make_emulator(xl_cal)
    emu.servos[4].set_absent()
    bus = open_memory_bus(xl_cal, emu)
    hands = Hands(emu, xl_cal.robot)
    with pytest.raises(GaitbotError, match=r"servo 4 \(fr_knee\) does not answer"):
        calibrate(bus, xl_cal.robot, tmp_path / "c.toml", ask=hands, say=lambda s: None)
    assert hands.prompts == []


def test_a_badly_seated_horn_is_told_at_once_and_can_be_redone(xl_cal, tmp_path):
    emu = make_emulator(xl_cal)
    bus = open_memory_bus(xl_cal, emu)
    robot = xl_cal.robot

    class BadHorn(Hands):
        def __call__(self, prompt):
            answer = super().__call__(prompt)
            if prompt.startswith("Torque is off. Hold every leg"):
                emu.servos[3].set_present(position_tick=300)  # fr_hip's horn a quarter turn off
            if prompt.startswith("Re-seat the horn of fr_hip"):
                emu.servos[3].set_present(position_tick=NEUTRAL[2])
            return answer

    hands, lines = BadHorn(emu, robot), []
    cal = calibrate(bus, robot, tmp_path / "a.toml", ask=hands, say=lines.append)
    redo = next(i for i, p in enumerate(hands.prompts) if p.startswith("Re-seat the horn of fr_hip (servo 3)"))
    assert not any(p.startswith("Swing") for p in hands.prompts[:redo])  # told before any swing
    assert any("joint fr_hip (servo 3): neutral tick 300 leaves less than 70°" in line for line in lines)
    assert cal.joints[2].neutral_tick == NEUTRAL[2]

    class NeverFixed(Hands):
        def __call__(self, prompt):
            answer = super().__call__(prompt)
            if prompt.startswith(("Torque is off", "Re-seat")):
                emu.servos[3].set_present(position_tick=300)
            return answer

    hands = NeverFixed(emu, robot)
    with pytest.raises(GaitbotError, match=r"fr_hip \(servo 3\).*still after 3 tries"):
        calibrate(bus, robot, tmp_path / "b.toml", ask=hands, say=lambda s: None)
    assert not any(p.startswith("Swing") for p in hands.prompts) and not (tmp_path / "b.toml").exists()


def test_calibrate_writes_the_soft_limits_into_every_servo(xl_cal, tmp_path):
    emu = make_emulator(xl_cal)
    bus = open_memory_bus(xl_cal, emu)
    lines = []
    cal = calibrate(bus, xl_cal.robot, tmp_path / "a.toml", ask=Hands(emu, xl_cal.robot), say=lines.append)
    for jc in cal.joints:
        s = emu.servos[jc.servo_id]
        assert (s.get("min_position_limit"), s.get("max_position_limit")) == (jc.min_tick, jc.max_tick)
    assert sum("position limits set to the soft limits" in line for line in lines) == 8
