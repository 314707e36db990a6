"""``emulate --robot --record``: the twin the emulated servos live in, watched while a client drives it."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from rrd_read import columns, series, verify

from gaitbot.hil.twin_servos import TwinServos
from gaitbot.robot import load_robot_and_calibration
from gaitbot.view.emulate import FRAME_HZ, TwinWatch
from gaitbot.view.stream import Target

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "hil"))
from test_compare import Clock  # noqa: E402

ROBOT = Path(__file__).resolve().parents[2] / "calibration/thesis-1-xl430.robot.toml"


def test_the_watch_records_goals_angles_load_temperature_and_bodies(tmp_path):
    cal = load_robot_and_calibration(ROBOT)
    clock = Clock()
    twin = TwinServos(cal, clock=clock.now)
    watch = TwinWatch(Target(record=tmp_path / "emu.rrd"), twin)
    watch._stop.set()  # this test samples by hand, on its own clock
    watch._thread.join()
    twin.set_torque(True)
    goal_deg = np.full(len(cal.robot.joints), 180.0)
    goal_deg[0] = 150.0
    twin.set_goals(cal.angles_to_ticks(goal_deg))
    for _ in range(60):  # two seconds of the twin's clock
        clock.sleep(1.0 / FRAME_HZ)
        with twin.lock:
            twin.sync()
        watch.sample()
    watch.close()
    verify(tmp_path / "emu.rrd")
    t, present = series(tmp_path / "emu.rrd", "/joints/fl/fl_hip/present")
    _, cmd = series(tmp_path / "emu.rrd", "/joints/fl/fl_hip/commanded")
    assert len(t) >= 55 and abs(present[-1] - 150.0) < 3.0 and abs(cmd[-1] - 150.0) < 0.1
    assert np.allclose(present[-1], twin.joint_angles_deg()[0], atol=0.5)
    cols = columns(tmp_path / "emu.rrd")
    assert len(cols["/load/fl/fl_hip"]["Scalars:scalars"]) == len(t)
    temps = np.array(cols["/temperature/fl_hip"]["Scalars:scalars"])
    assert temps.min() >= 20 and temps.max() < 90
    assert "Boxes3D:half_sizes" in cols["/twin/bodies/torso/torso"] or any(
        "Boxes3D:half_sizes" in c for e, c in cols.items() if e.startswith("/twin/bodies/torso/"))
