"""The player against the emulated servo bus (in memory, fake clock): ticks, ramp, schedule, stops."""

import numpy as np
import pytest
from deploy_helpers import CAL_DIR, FailingPort, FakeClock, GoalLog, example_gait, make_emulator, open_memory_bus

from gaitbot.deploy import (
    FINISHED,
    HARDWARE_ERROR,
    INTERRUPTED,
    PORT_LOST,
    SERVO_GONE,
    DeployError,
    plan,
    play,
    preflight,
)
from gaitbot.deploy.stop import STALL
from gaitbot.deploy.telemetry import TelemetryWriter, read_telemetry
from gaitbot.errors import TORQUE_UNKNOWN
from gaitbot.robot import load_robot_and_calibration

START = [1500, 2600, 2048, 2048, 1800, 2300, 2048, 2100]  # where the servos are before the ramp


def _setup(cal, *, cycles=2, tempo=1.0, clock=None, positions=START):
    clock = clock or FakeClock()
    emu = make_emulator(cal, clock=clock, positions=positions)
    bus = open_memory_bus(cal, emu)
    gait = example_gait(cal.robot.model, cal.robot.joint_names)
    return clock, emu, bus, plan(gait, cal, cycles=cycles, tempo=tempo)


def _torque(emu):
    return {sid: s.torque_enabled for sid, s in emu.servos.items()}


def test_every_sync_write_has_the_exact_ticks_on_the_absolute_schedule(xl_cal, tmp_path):
    clock, emu, bus, p = _setup(xl_cal)
    log = GoalLog(emu, clock)
    with TelemetryWriter(tmp_path / "t.csv", xl_cal.robot.joint_names) as tw:
        res = play(p, bus, telemetry=tw, clock=clock, sleep=clock.sleep)
    assert res.reason == FINISHED and res.switches == 16 and res.torque_off and res.stood
    assert all(not on for on in _torque(emu).values())
    for k, j in enumerate(xl_cal.robot.joints):
        rows = log.by_id(j.servo_id)
        ramp = [(t, v) for t, v in rows if t < res.t0_s]
        played = [(t, v) for t, v in rows if res.t0_s <= t < res.t0_s + p.schedule.duration_s]
        assert ramp[-1][1] == p.goal_ticks[0, k]  # the ramp ends on the first pose
        want = [int(p.goal_ticks[i % 8, k]) for i in range(16)]
        assert [v for _, v in played] == want, j.joint  # one goal per switch, exactly these ticks
        times = np.array([t for t, _ in played])
        np.testing.assert_allclose(times - res.t0_s, np.arange(16) / 3, atol=1e-9)
        # after the play: the stop ramp ends on the standing pose (neutral tick).
        assert rows[-1][1] == xl_cal.joints[k].neutral_tick
    # mirrored joints: fr_hip (id 3) commands the mirror of fl_hip (id 1) about 2048
    assert p.goal_ticks[0, 2] - 2048 == -(xl_cal.joints[0].tick(p.gait.angles_deg[0, 2]) - 2048)
    assert res.switch_errors_s.max() == 0.0  # a fake clock wakes exactly on time
    header, rows = read_telemetry(tmp_path / "t.csv")
    assert header[:3] == ["t_s", "pose", "cycle"] and len(rows) > 16 * 5
    assert set(rows[:, 1].astype(int)) == set(range(8))
    assert (np.diff(rows[:, 0]) > 0).all()


def test_ramp_is_slow_and_never_a_jump(xl_cal):
    clock, emu, bus, p = _setup(xl_cal, cycles=1)
    log = GoalLog(emu, clock)
    res = play(p, bus, clock=clock, sleep=clock.sleep, ramp_speed_deg_s=30.0, ramp_min_s=2.0)
    tpd = 4096 / 360
    for k, j in enumerate(xl_cal.robot.joints):
        rows = [(t, v) for t, v in log.by_id(j.servo_id) if t < res.t0_s]
        assert rows[-1][1] == p.goal_ticks[0, k]
        steps_deg = np.abs(np.diff([START[k]] + [v for _, v in rows])) / tpd
        assert steps_deg.max() <= 30.0 * 0.02 + 1 / tpd + 1e-9
        assert rows[-1][0] - rows[0][0] >= 2.0 - 0.02 - 1e-9


def test_late_wakes_do_not_drift(xl_cal):
    clock = FakeClock(oversleep_s=0.003)
    clock, emu, bus, p = _setup(xl_cal, cycles=4, clock=clock)
    res = play(p, bus, clock=clock, sleep=clock.sleep)
    assert res.switches == 32
    np.testing.assert_allclose(res.switch_errors_s, 0.003, atol=1e-9)


class InterruptAt:
    """A sleep that raises KeyboardInterrupt (Ctrl-C), or runs ``action``, once the clock passes ``at_s``."""

    def __init__(self, clock, at_s, action=None):
        self.clock, self.at = clock, clock() + at_s
        self.action = action
        self.fired = False

    def __call__(self, s):
        self.clock.sleep(s)
        if not self.fired and self.clock() >= self.at:
            self.fired = True
            if self.action is None:
                raise KeyboardInterrupt
            self.action()


def test_ctrl_c_stands_then_turns_torque_off(xl_cal):
    clock, emu, bus, p = _setup(xl_cal, cycles=5)
    res = play(p, bus, clock=clock, sleep=InterruptAt(clock, 4.0))
    assert res.reason == INTERRUPTED and "Ctrl-C" in res.message
    assert 0 < res.switches < 40
    assert res.stood and res.torque_off
    assert all(not on for on in _torque(emu).values())
    assert all(s.goal_tick == 2048 for s in emu.servos.values())


def test_ctrl_c_with_hold_keeps_standing(xl_cal):
    clock, emu, bus, p = _setup(xl_cal, cycles=5)
    res = play(p, bus, clock=clock, sleep=InterruptAt(clock, 4.0), on_exit="hold")
    assert res.reason == INTERRUPTED and res.stood and not res.torque_off
    assert all(_torque(emu).values())
    assert any("--on-exit hold" in n for n in res.notes)


def test_hardware_error_bit_stops_and_relaxes_even_with_hold(xl_cal):
    clock, emu, bus, p = _setup(xl_cal, cycles=5)
    sleep = InterruptAt(clock, 4.0, action=lambda: emu.servos[4].inject_error("overheating"))
    res = play(p, bus, clock=clock, sleep=sleep, on_exit="hold")
    assert res.reason == HARDWARE_ERROR
    assert "servo 4 (fr_knee) reports overheating" in res.message
    assert res.torque_off and all(not on for on in _torque(emu).values())


class TorqueOffLog:
    """Clock time of each servo's last torque-enable = 0 accepted from the wire (the servo's side)."""

    def __init__(self, emu, clock):
        self.at: dict[int, float] = {}

        def note(sv, reg, v):
            if reg == "torque_enable" and v == 0:
                self.at[sv.servo_id] = clock()

        for servo in emu.servos.values():
            servo.listeners.append(note)

    def all_off_s(self):
        return max(self.at.values())


class FaultAt(InterruptAt):
    """InterruptAt that records when its action ran."""

    def __call__(self, s):
        was = self.fired
        super().__call__(s)
        if self.fired and not was:
            self.fired_s = self.clock()


def test_hardware_error_torque_off_within_3_s_of_the_fault(xl_cal):
    clock, emu, bus, p = _setup(xl_cal, cycles=5)
    sleep = FaultAt(clock, 6.0, action=lambda: emu.servos[2].inject_error("overload"))
    log = TorqueOffLog(emu, clock)
    res = play(p, bus, clock=clock, sleep=sleep)
    assert res.reason == HARDWARE_ERROR and res.stood and res.torque_off
    assert all(s.goal_tick == 2048 for sid, s in emu.servos.items() if sid != 2)  # the others stood
    assert set(log.at) == set(emu.servos) and 0 < log.all_off_s() - sleep.fired_s <= 3.0


@pytest.mark.parametrize("tempo", [1.0, 0.25])
def test_blocked_horn_stalls_stands_and_relaxes_within_3_s(xl_cal, tempo):
    clock, emu, bus, p = _setup(xl_cal, cycles=5, tempo=tempo)
    sleep = FaultAt(clock, 6.0 / tempo, action=lambda: emu.servos[3].block())
    log = TorqueOffLog(emu, clock)
    res = play(p, bus, clock=clock, sleep=sleep)  # no telemetry: stall protection reads anyway
    assert res.reason == STALL, res.message
    assert res.message.startswith("servo 3 (fr_hip) stalled:") and "% load" in res.message
    assert res.stood and res.torque_off and all(not on for on in _torque(emu).values())
    assert 0 < log.all_off_s() - sleep.fired_s <= 3.0


def test_a_servo_that_merely_lags_is_not_a_stall(xl_cal):
    """Position error alone (load low) is not a stall: the emulator's servos lag each switch."""
    clock, emu, bus, p = _setup(xl_cal, cycles=3, tempo=4.0)
    res = play(p, bus, clock=clock, sleep=clock.sleep)
    assert res.reason == FINISHED


def test_stall_protection_off_in_the_robot_file_plays_on(xl_cal):
    import dataclasses

    from gaitbot.servo.catalog import StallLimits

    robot = dataclasses.replace(xl_cal.robot, stall=StallLimits(10.0, 90.0, 0.5, enabled=False))
    cal = dataclasses.replace(xl_cal, robot=robot)
    clock, emu, bus, p = _setup(cal, cycles=3)
    res = play(p, bus, clock=clock, sleep=InterruptAt(clock, 4.0, action=lambda: emu.servos[3].block()))
    assert res.reason == FINISHED


def test_servo_that_stops_answering(xl_cal):
    clock, emu, bus, p = _setup(xl_cal, cycles=5)
    res = play(p, bus, clock=clock, sleep=InterruptAt(clock, 4.0, action=lambda: emu.servos[6].set_absent()))
    assert res.reason == SERVO_GONE
    assert "servo 6 (rl_knee) stopped answering" in res.message
    assert not res.torque_off  # servo 6 cannot confirm
    assert any("servo 6 (rl_knee): torque off not confirmed" in n for n in res.notes)
    assert all(not s.torque_enabled for sid, s in emu.servos.items() if sid != 6)
    assert all(s.goal_tick == 2048 for sid, s in emu.servos.items() if sid != 6)


def test_lost_port_reopens_to_turn_torque_off(xl_cal):
    clock = FakeClock()
    emu = make_emulator(xl_cal, clock=clock, positions=START)
    port = FailingPort(emu.memory_port())
    bus = open_memory_bus(xl_cal, emu, port)
    p = plan(example_gait("thesis-1", xl_cal.robot.joint_names), xl_cal, cycles=5)
    reopened = []

    def reopen():
        reopened.append(1)
        return open_memory_bus(xl_cal, emu)

    res = play(p, bus, clock=clock, sleep=InterruptAt(clock, 4.0, action=port.fail), reopen=reopen)
    assert res.reason == PORT_LOST and "lost the port" in res.message
    assert reopened == [1] and res.torque_off and res.stood  # one reopen, then stood and relaxed
    assert all(not on for on in _torque(emu).values())
    assert all(s.goal_tick == 2048 for s in emu.servos.values())


def test_lost_port_that_stays_lost_says_torque_may_be_on(xl_cal):
    clock = FakeClock()
    emu = make_emulator(xl_cal, clock=clock, positions=START)
    port = FailingPort(emu.memory_port())
    bus = open_memory_bus(xl_cal, emu, port)
    p = plan(example_gait("thesis-1", xl_cal.robot.joint_names), xl_cal, cycles=5)

    tries = []

    def reopen():
        tries.append(1)
        raise OSError(2, "No such file or directory: '/dev/ttyUSB0'")

    res = play(p, bus, clock=clock, sleep=InterruptAt(clock, 4.0, action=port.fail), reopen=reopen)
    assert res.reason == PORT_LOST and not res.torque_off and tries == [1]
    assert res.torque_state == TORQUE_UNKNOWN
    assert any("could not reopen the port" in n for n in res.notes)


def test_preflight_refuses_wrong_model_low_voltage_hot_or_faulted_servo(xl_cal):
    from gaitbot.servo.emulator import EmulatedServo, Emulator

    servos = [EmulatedServo(servo_id=j.servo_id, model="xm430-w350" if j.servo_id in (2, 7) else j.servo)
              for j in xl_cal.robot.joints[:-1]]  # id 8 missing
    emu = Emulator(xl_cal.robot.protocol, servos, baud=1_000_000)
    bus = open_memory_bus(xl_cal, emu)
    with pytest.raises(DeployError) as info:
        preflight(bus, xl_cal.robot)
    msg = str(info.value)
    assert "servo 2 (fl_knee) is xm430-w350 (1020), expected xl430-w250 (1060)" in msg
    assert "servo 7 (rr_hip) is xm430-w350 (1020)" in msg and "servo 8 (rr_knee) does not answer" in msg

    clock, emu, bus, p = _setup(xl_cal)
    emu.servos[3].set_present(voltage_v=5.0)
    emu.servos[5].set_present(temperature_c=80)
    emu.servos[1].inject_error("input voltage")
    with pytest.raises(DeployError) as info:
        play(p, bus, clock=clock, sleep=clock.sleep)
    msg = str(info.value)
    assert "servo 3 (fr_hip) reads 5.0 V, outside xl430-w250's safe 6.5–12 V" in msg
    assert "servo 5 (rl_hip) is at 80 °C" in msg and "servo 1 (fl_hip) reports input voltage" in msg
    assert not any(_torque(emu).values())
    assert all(s.goal_tick == START[k] for k, s in enumerate(emu.servos.values()))


@pytest.mark.parametrize("robot", ["thesis-3-sts3215", "thesis-1-ax12a"])
def test_other_protocols_play_exact_ticks_and_stop(robot):
    cal = load_robot_and_calibration(CAL_DIR / f"{robot}.robot.toml")
    clock = FakeClock()
    emu = make_emulator(cal, clock=clock)
    bus = open_memory_bus(cal, emu)
    p = plan(example_gait(cal.robot.model, cal.robot.joint_names), cal, cycles=1)
    log = GoalLog(emu, clock)
    res = play(p, bus, clock=clock, sleep=clock.sleep)
    assert res.reason == FINISHED and res.torque_off
    for k, j in enumerate(cal.robot.joints):
        values = [v for _, v in log.by_id(j.servo_id)]
        want = [int(x) for x in p.goal_ticks[:, k]]
        start = max(i for i in range(len(values) - 7) if values[i:i + 8] == want)
        assert values[start:start + 8] == want
    # a hardware error on Protocol 1.0 (status byte, no register) / Feetech (status register)
    emu2 = make_emulator(cal, clock=clock)
    bus2 = open_memory_bus(cal, emu2)
    sleep = InterruptAt(clock, 3.5, action=lambda: emu2.servos[2].inject_error("overload"))
    res = play(plan(p.gait, cal, cycles=3), bus2, clock=clock, sleep=sleep)
    assert res.reason == HARDWARE_ERROR and "servo 2 (fl_knee) reports overload" in res.message
    assert all(not s.torque_enabled for s in emu2.servos.values())


def test_one_lost_reply_is_skipped_not_a_stop(xl_cal):
    clock, emu, bus, p = _setup(xl_cal, cycles=3)
    res = play(p, bus, clock=clock, sleep=InterruptAt(clock, 3.0, action=lambda: emu.servos[2].silence(4)))
    assert res.reason == FINISHED and res.torque_off
    # every read is sent twice before it counts as a miss: 4 lost replies are 2 misses in a row
    assert res.missed_reads == 2 and any("2 read(s) got no reply" in n for n in res.notes)
    assert bus.retries >= 2


def test_a_retried_read_is_not_a_miss(xl_cal):
    clock, emu, bus, p = _setup(xl_cal, cycles=3)
    res = play(p, bus, clock=clock, sleep=InterruptAt(clock, 3.0, action=lambda: emu.servos[2].silence(1)))
    assert res.reason == FINISHED and res.missed_reads == 0 and bus.retries == 1


def test_nothing_on_the_port_is_one_short_line_naming_every_missing_id(xl_cal):
    from gaitbot.deploy import check_servos

    clock, emu, bus, p = _setup(xl_cal)
    for s in emu.servos.values():
        s.set_absent()
    with pytest.raises(DeployError) as info:
        check_servos(bus, xl_cal.robot)
    msg = str(info.value)
    assert msg.startswith("servos 1 (fl_hip), 2 (fl_knee), 3 (fr_hip)") and "8 (rr_knee) do not answer" in msg
    assert msg.count("gaitbot scan") == 1 and msg.count("There is no status packet") == 1 and len(msg) < 400


def test_a_tempo_the_bus_cannot_sustain_is_refused_before_torque_on(xl_cal):
    import time

    emu = make_emulator(xl_cal, positions=START)
    bus = open_memory_bus(xl_cal, emu)
    gait = example_gait(xl_cal.robot.model, xl_cal.robot.joint_names)
    log = GoalLog(emu, time.monotonic)
    with pytest.raises(DeployError, match=r"tempo: a switch every .* ms, but one switch costs .* the fastest tempo"):
        play(plan(gait, xl_cal, cycles=10, tempo=1e6), bus)  # a switch every 0.33 µs
    assert not any(_torque(emu).values()) and log.rows == []  # nothing moved, nothing written
    said = []
    res = play(plan(gait, xl_cal, cycles=1, tempo=1e6, force=True), bus, say=said.append, ramp_min_s=0.1)
    assert res.reason == FINISHED and any(s.startswith("warning: tempo:") for s in said)
    res = play(plan(gait, xl_cal, cycles=1, tempo=4.0), bus, ramp_min_s=0.1)  # 83 ms: plenty
    assert res.reason == FINISHED


@pytest.mark.parametrize("robot", ["thesis-1-xl430", "thesis-1-sts3215", "thesis-1-ax12a"])
def test_deploy_makes_the_servos_own_limits_the_soft_limits_and_says_so(robot):
    cal = load_robot_and_calibration(CAL_DIR / f"{robot}.robot.toml")
    clock, emu, bus, p = _setup(cal, cycles=1, positions=[j.neutral_tick for j in cal.joints])
    said = []
    res = play(p, bus, clock=clock, sleep=clock.sleep, say=said.append)
    assert res.reason == FINISHED
    assert sum("position limits set to the soft limits" in s for s in said) == len(cal.joints)
    for jc in cal.joints:
        s = emu.servos[jc.servo_id]
        assert (s.get("min_position_limit"), s.get("max_position_limit")) == (jc.min_tick, jc.max_tick)
        if "eeprom_lock" in s.model.registers:
            assert s.get("eeprom_lock") == 1  # locked again after the write
    said.clear()
    res = play(p, bus, clock=clock, sleep=clock.sleep, say=said.append)
    assert res.reason == FINISHED and not any("position limits" in s for s in said)  # already right


def test_progress_line_names_switch_p99_hottest_servo_and_highest_load(xl_cal, tmp_path):
    clock, emu, bus, p = _setup(xl_cal, cycles=2)
    emu.servos[5].set_present(temperature_c=47.0)
    emu.servos[2].set_present(load=-420)  # 42 %
    lines, said = [], []
    with TelemetryWriter(tmp_path / "t.csv", xl_cal.robot.joint_names) as tw:
        res = play(p, bus, clock=clock, sleep=clock.sleep, telemetry=tw, progress=lines.append, say=said.append)
    assert res.reason == FINISHED and len(lines) >= 8
    assert lines[-1].startswith("switch 16/16, timing error p99 0.00 ms")
    assert "hottest servo 5 (rl_hip) 47 °C" in lines[-1] and "highest load servo 2 (fl_knee) 42 %" in lines[-1]
    assert any(s.startswith("preflight: 8 servos answer with the right model, 11.1–11.1 V, 25–47 °C") for s in said)


def _frozen_at_full_load(servo, tick: int) -> None:
    """An independent responder's blocked horn: position frozen at ``tick``, present load 100 %
    whatever the goal, no error bit (issue 26)."""
    servo.block()
    full = round(100.0 / servo.model.register("present_load").scale)
    servo._strain = lambda: servo.set_present(position_tick=tick, load=full, velocity=0, moving=False)


def _near_gait(cal, joint: int, around_deg: float = 180.0, swing_deg: float = 10.0):
    """The example gait with ``joint``'s goals alternating around_deg ± swing_deg: goals that pass
    within swing_deg of a horn frozen at around_deg at every switch."""
    from gaitbot.gait import Gait

    g = example_gait(cal.robot.model, cal.robot.joint_names)
    a = g.angles_deg.copy()
    a[:, joint] = [around_deg + (swing_deg if p % 2 else -swing_deg) for p in range(a.shape[0])]
    return Gait(model=g.model, joints=g.joints, angles_deg=a)


def test_a_blocked_horn_whose_goals_pass_near_it_still_stalls(xl_cal):
    """The old rule (error > 10° for a whole second) never fires here: every other switch's goal
    (190°, tick 2162) is 9.9° from the horn frozen at tick 2049."""
    clock = FakeClock()
    emu = make_emulator(xl_cal, clock=clock, positions=START)
    bus = open_memory_bus(xl_cal, emu)
    p = plan(_near_gait(xl_cal, 2), xl_cal, cycles=5)
    sleep = FaultAt(clock, 4.0, action=lambda: _frozen_at_full_load(emu.servos[3], 2049))
    log = TorqueOffLog(emu, clock)
    res = play(p, bus, clock=clock, sleep=sleep)
    assert res.reason == STALL, res.message
    assert res.message.startswith("servo 3 (fr_hip) stalled:")
    assert res.torque_off and res.fault_servo == 3
    assert res.faulted_off_s - res.fault_s <= 0.5
    assert 0 < log.all_off_s() - sleep.fired_s <= 3.0


def test_the_faulted_servo_goes_limp_before_the_stand(xl_cal):
    clock, emu, bus, p = _setup(xl_cal, cycles=5)
    order = []
    sleep = FaultAt(clock, 4.0, action=lambda: emu.servos[5].inject_error("overload"))

    def note(sv, reg, v):  # after the fault: torque-offs and the stand's goals
        if sleep.fired and ((reg == "torque_enable" and v == 0) or (reg == "goal_position" and v == 2048)):
            order.append((sv.servo_id, reg))

    for servo in emu.servos.values():
        servo.listeners.append(note)
    res = play(p, bus, clock=clock, sleep=sleep)
    assert res.reason == HARDWARE_ERROR and res.fault_servo == 5
    first_stand = next(i for i, (_, reg) in enumerate(order) if reg == "goal_position")
    assert (5, "torque_enable") in order[:first_stand]
    assert all(sid == 5 for sid, reg in order[:first_stand])


def test_full_load_while_following_the_goal_is_not_a_stall_until_overload(xl_cal):
    """Load at the limit while the horn follows its goal is no stall; held long enough it is overload."""
    from gaitbot.deploy.stop import OVERLOAD

    clock, emu, bus, p = _setup(xl_cal, cycles=3)
    servo = emu.servos[4]
    full = round(100.0 / servo.model.register("present_load").scale)
    real = servo.set_present

    def heavy(**kw):
        kw["load"] = full
        real(**kw)
    sleep = FaultAt(clock, 4.0, action=lambda: setattr(servo, "set_present", heavy))
    res = play(p, bus, clock=clock, sleep=sleep)
    assert res.reason == OVERLOAD, res.message
    assert res.message.startswith("servo 4 (fr_knee) overloaded:")
