"""The protection rules themselves (gaitbot.protections), read by read."""

import numpy as np

from gaitbot.protections import NONE, OVERLOAD, STALL, StallLimits, StallWatch, Trip, flipped, load_pct, upright

LIMITS = StallLimits(error_deg=10.0, load_pct=90.0, timeout_s=1.0)


def _run(watch, goals, positions, loads, dt=0.02):
    codes = []
    for i, (g, p, ld) in enumerate(zip(goals, positions, loads)):
        codes.append(watch.update(i * dt, [ld], [g], [p])[0])
    return np.array(codes)


def test_a_frozen_horn_whose_goals_swing_past_it_stalls_after_the_timeout():
    t = np.arange(100) * 0.02
    goals = np.where((t // 0.333) % 2 == 0, 172.0, 188.0)  # every goal 8° from the horn: never "far"
    codes = _run(StallWatch(1, LIMITS), goals, np.full(t.size, 180.0), np.full(t.size, 100.0))
    first = int(np.flatnonzero(codes)[0])
    assert codes[first] == STALL and 1.0 < t[first] <= 1.04
    assert (codes[first + 1:] == NONE).all()  # reported once


def test_a_horn_that_follows_its_goals_at_full_load_is_no_stall_but_overload_later():
    t = np.arange(200) * 0.02
    goals = np.where((t // 0.333) % 2 == 0, 150.0, 210.0)
    codes = _run(StallWatch(1, LIMITS), goals, goals - 5.0, np.full(t.size, 100.0))
    hit = np.flatnonzero(codes)
    assert codes[hit[0]] == OVERLOAD and 3.0 < t[hit[0]] <= 3.04


def test_a_far_goal_held_still_stalls_and_a_near_one_does_not():
    n = 80
    far = _run(StallWatch(1, LIMITS), np.full(n, 200.0), np.full(n, 180.0), np.full(n, 95.0))
    near = _run(StallWatch(1, LIMITS), np.full(n, 185.0), np.full(n, 180.0), np.full(n, 95.0))
    assert STALL in far and STALL not in near


def test_load_below_the_limit_restarts_the_timer():
    n = 100
    loads = np.full(n, 100.0)
    loads[::40] = 50.0  # relaxes every 0.8 s
    codes = _run(StallWatch(1, LIMITS), np.full(n, 220.0), np.full(n, 180.0), loads)
    assert (codes == NONE).all()


def test_disabled_limits_and_the_pure_helpers():
    assert np.allclose(load_pct([1.0, -0.5, 0.2], [1.0, 1.0, 0.0]), [100.0, -50.0, 0.0])
    assert upright([1.0, 0.5]).all() and not upright([0.49])[0]
    assert list(flipped([1.0, -1.0, 1.0], [0.1, 0.1, 0.01], 0.05)) == [False, True, True]
    assert Trip("stall", "fl_knee", 6.31).words() == "would trip fl_knee's stall guard at 6.3 s"
    assert Trip("flip", None, 20.0, up_z=-0.9).words() == "ends on its back"
    assert Trip.from_dict(Trip("overload", "rr_hip", 2.5).to_dict()) == Trip("overload", "rr_hip", 2.5)


def test_the_firmware_watch_applies_the_same_overload_time():
    """protections imports nothing of gaitbot; the firmware's copy comes from protocol.toml: tie them."""
    from gaitbot.board_protocol import WATCH_OVERLOAD_FACTOR
    from gaitbot.protections import OVERLOAD_FACTOR

    assert WATCH_OVERLOAD_FACTOR == OVERLOAD_FACTOR
