"""The absolute schedule, the ramp and the plan (pure; a fake clock, no bus)."""

import numpy as np
import pytest
from deploy_helpers import FakeClock, example_gait

from gaitbot.deploy import ScheduleError, format_plan, make_schedule, plan, ramp_steps, wait_until
from gaitbot.robot import RobotError, TickLimitError


def test_schedule_cycles_duration_tempo(xl_gait):
    s = make_schedule(xl_gait, cycles=3)
    assert s.n_switches == 24 and s.period_s == pytest.approx(1 / 3)
    assert [s.pose(i) for i in (0, 7, 8, 23)] == [0, 7, 0, 7]
    assert s.time_s(24) == pytest.approx(8.0)
    fast = make_schedule(xl_gait, cycles=1, tempo=2.0)
    assert fast.period_s == pytest.approx(1 / 6) and fast.duration_s == pytest.approx(8 / 6)
    d = make_schedule(xl_gait, duration_s=1.0)  # switches at 0, 1/3, 2/3 (1.0 is the end)
    assert d.n_switches == 3
    assert make_schedule(xl_gait, duration_s=1.1).n_switches == 4
    assert make_schedule(xl_gait).n_switches == 80  # default 10 cycles


@pytest.mark.parametrize("kw, message", [
    (dict(tempo=0), "tempo"), (dict(tempo=float("nan")), "tempo"), (dict(cycles=0), "cycles"),
    (dict(duration_s=-1.0), "duration"), (dict(cycles=2, duration_s=1.0), "one or the other"),
])
def test_schedule_refuses_bad_options(xl_gait, kw, message):
    with pytest.raises(ScheduleError, match=message):
        make_schedule(xl_gait, **kw)


def test_switch_time_is_absolute_not_summed():
    # Every sleep wakes 7 ms late; an absolute schedule stays 7 ms late at switch 300, a
    # summed one would be 300 × 7 ms = 2.1 s late.
    clock = FakeClock(oversleep_s=0.007)
    t0 = clock()
    period = 1 / 3
    woke = []
    for i in range(300):
        woke.append(wait_until(t0 + i * period, clock=clock, sleep=clock.sleep) - (t0 + i * period))
    assert max(woke) == pytest.approx(0.007, abs=1e-9)
    assert woke[0] == 0.0


def test_wait_until_loops_after_an_early_wake():
    clock = FakeClock()
    woke_early = iter([0.5, None])

    def sleep(s):
        frac = next(woke_early, None)
        clock.t += s * frac if frac else s

    assert wait_until(clock() + 1.0, clock=clock, sleep=sleep) == pytest.approx(101.0)


def test_ramp_respects_speed_and_minimum_and_ends_on_goal():
    start = np.array([1000, 2048, 3000])
    goal = np.array([2048, 2048, 2000])
    tpd = np.full(3, 4096 / 360)
    times, ticks = ramp_steps(start, goal, tpd, speed_deg_s=30.0, min_s=2.0, step_s=0.02)
    move_deg = 1048 / (4096 / 360)  # 92.1° → 3.07 s at 30°/s
    assert times[-1] == pytest.approx(move_deg / 30.0, abs=0.02)
    assert (ticks[-1] == goal).all()
    steps = np.abs(np.diff(np.vstack([start, ticks]), axis=0)) / tpd  # degrees per step
    assert steps.max() <= 30.0 * 0.02 + 360 / 4096 + 1e-9
    assert (ticks[:, 1] == 2048).all()
    # A small move still takes the minimum time, in small steps: never a jump.
    times, ticks = ramp_steps(np.array([2048]), np.array([2100]), np.array([4096 / 360]), min_s=2.0)
    assert times[-1] == pytest.approx(2.0) and len(ticks) == 100
    assert np.abs(np.diff(ticks[:, 0])).max() <= 1


def test_plan_has_the_exact_ticks_of_every_pose(xl_cal, xl_gait):
    p = plan(xl_gait, xl_cal, cycles=1)
    assert p.goal_ticks.shape == (8, 8)
    for pose in range(8):
        for j, jc in enumerate(xl_cal.joints):
            offset = jc.direction * (xl_gait.angles_deg[pose, j] - 180) * 4096 / 360
            want = 2048 + int(np.sign(offset) * np.floor(abs(offset) + 0.5))
            assert p.goal_ticks[pose, j] == want
    assert p.goals(0)[3] == p.goal_ticks[0, 2]  # id 3 is fr_hip, mirrored
    text = format_plan(p)
    assert "8 switches" in text and "fr_hip(id 3)" in text and f"={p.goal_ticks[1, 0]}" in text


def test_plan_refuses_before_anything_opens(xl_cal):
    with pytest.raises(RobotError, match="gait is for model 'thesis-2'"):
        plan(example_gait("thesis-2", xl_cal.robot.joint_names), xl_cal)
    with pytest.raises(RobotError, match="joints differ"):
        plan(example_gait("thesis-1", [f"j{i}" for i in range(8)]), xl_cal)
    narrow = xl_cal.joints[0].__class__(**{**xl_cal.joints[0].__dict__, "max_tick": 2100})
    cal = xl_cal.__class__(robot=xl_cal.robot, joints=(narrow,) + xl_cal.joints[1:])
    with pytest.raises(TickLimitError, match="joint fl_hip: 190° in pose 4"):
        plan(example_gait("thesis-1", xl_cal.robot.joint_names), cal)


def test_schedule_switches_poses_as_the_twin_does(xl_gait):
    s = make_schedule(xl_gait, cycles=3)
    assert [s.pose(i) for i in range(s.n_switches)] == \
        [xl_gait.pose_index_at(s.time_s(i)) for i in range(s.n_switches)]


def test_a_play_beyond_the_limits_is_refused_unless_forced():
    from gaitbot.deploy.schedule import MAX_PLAY_S, MAX_POSES

    gait = example_gait("thesis-1", ["a", "b"])
    with pytest.raises(ScheduleError, match=r"duration: the play would last 1e\+12 s, longer than the 3600 s limit"):
        make_schedule(gait, duration_s=1e12)
    with pytest.raises(ScheduleError, match="cycles: .*--force"):
        make_schedule(gait, cycles=int(MAX_PLAY_S))
    warned = []
    s = make_schedule(gait, duration_s=1e12, force=True, warn=warned.append)
    assert s.duration_s >= 1e12 and warned and "--force" in warned[0]
    from gaitbot.gait import Gait

    big = Gait(model="thesis-1", joints=("a", "b"), angles_deg=np.full((MAX_POSES + 1, 2), 170.0))
    with pytest.raises(ScheduleError, match=f"gait: {MAX_POSES + 1} poses, more than the {MAX_POSES}"):
        make_schedule(big, cycles=1)
