"""Before anything moves: what this robot's protections would do with a gait, in its twin.

    from gaitbot.hil.predict import predict_trip
    trip = predict_trip(calibration, gait, switches=80, period_s=1/3)   # None, or a protections.Trip

``gaitbot deploy`` and ``gaitbot upload`` call this (at the command-line floor: deploy imports
no twin, decision of issue 26) before a port is opened. It plays the deploy exactly as the
player will (``hil.compare.ramp_in``: torque on, the player's ramp to the first pose; then every
switch on the schedule) on the robot's twin-driven servos (``hil.twin_servos.TwinServos``, the
same servos ``gaitbot emulate --robot`` serves), reads every servo's load and position every
``protections.READ_PERIOD_S`` as the player does, and applies the robot file's ``[stall]``
limits with the same rule (``protections.StallWatch``). At the end: the flip rule on the torso
after the last switch's full period, then the player's move to the standing pose
(``hil.compare.ramp_goals``: every joint 180°, ≥ ``STOP_MIN_S``, ≤ 30°/s) and the flip rule
again. Measured (issue 26): the 5-generation pupper12 gait is upright at its last switch yet the
straight ramp to 180° tips it onto its side when the play stops at some poses
(``tests/hil/test_predict_stand.py``); the stand is part of the deploy, so the check replays it
and refuses that flip before anything moves, as it refuses a flip during the gait.
"""

from __future__ import annotations

import math

import numpy as np

from gaitbot.protections import READ_PERIOD_S, TRIP_NAMES, StallWatch, Trip, upright


def predict_trip(calibration, gait, *, switches: int, period_s: float, servo_params=None) -> Trip | None:
    """The first protection the robot ``calibration`` describes would trip playing ``gait`` for
    ``switches`` pose switches every ``period_s`` seconds (a deploy's schedule), or a flip at the
    end; None when it plays to the end upright. Times are seconds from the first switch."""
    from gaitbot.hil.compare import STOP_MIN_S, _Clock, ramp_goals, ramp_in
    from gaitbot.hil.twin_servos import TwinServos

    robot = calibration.robot
    robot.check_gait(gait)
    ticks = calibration.angles_to_ticks(gait.angles_deg)
    clock = _Clock()
    twin = TwinServos(calibration, clock=clock.now, servo_params=servo_params, background=False)
    try:
        t0 = ramp_in(twin, clock, ticks[0])
        limits = robot.stall_limits
        watch = StallWatch(len(robot.joints), limits) if limits.enabled else None
        tpd = np.abs(twin.ticks_per_deg)
        end = switches * period_s
        reads = int(math.floor(end / READ_PERIOD_S + 1e-9))
        pose = -1
        for r in range(reads + 1):
            t = r * READ_PERIOD_S
            due = min(switches - 1, int(math.floor(t / period_s + 1e-9)))
            while pose < due:  # the switches up to now, each at its own instant
                pose += 1
                clock.t = t0 + pose * period_s
                twin.set_goals(ticks[pose % gait.n_poses])
            clock.t = t0 + t
            with twin.lock:
                twin.sync()
                load, present, goal = twin.load_pct(), twin.present_ticks(), np.array(twin.goal_ticks)
            if watch is not None:
                code = watch.update(t, load, goal / tpd, present / tpd)
                if code.any():
                    k = int(np.flatnonzero(code)[0])
                    return Trip(TRIP_NAMES[int(code[k])], robot.joint_names[k], t)
        clock.t = t0 + end
        with twin.lock:
            twin.sync()
        up_z = float(twin.report()["up_z"])
        if not upright(up_z):
            return Trip("flip", None, end, up_z=up_z)
        neutral = calibration.angles_to_ticks(np.full(len(robot.joints), 180.0), check=False)
        clock.t = ramp_goals(twin, clock, t0 + end, neutral, min_s=STOP_MIN_S)
        with twin.lock:
            twin.sync()
        up_z = float(twin.report()["up_z"])
        if not upright(up_z):
            return Trip("flip", None, end, up_z=up_z, in_stand=True)
        return None
    finally:
        twin.close()
