"""Deploy's recording: every telemetry row's commanded and present angles and load, read back with
Rerun's reader, equal to telemetry.csv exactly; the twin's ghost beside them; the stop as text."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "hil"))

import numpy as np
import pytest
from rrd_read import columns, series, verify
from test_compare import Clock  # noqa: E402

from gaitbot.deploy import TelemetryWriter, plan, play
from gaitbot.deploy.telemetry import read_telemetry
from gaitbot.gait import Gait
from gaitbot.hil.twin_servos import TwinServos
from gaitbot.robot import load_robot_and_calibration
from gaitbot.servo.bus import open_bus
from gaitbot.view.recorder import DeployRecorder
from gaitbot.view.stream import Target

REPO = Path(__file__).resolve().parents[2]
ROBOT = REPO / "calibration/thesis-1-xl430.robot.toml"
GAIT = REPO / "docs/results/thesis/thesis-1/seed0/best.json"


@pytest.fixture(scope="module")
def played(tmp_path_factory):
    """A 3 s play on the in-memory twin-driven emulator, telemetry to CSV and recorder at once."""
    tmp = tmp_path_factory.mktemp("dep")
    cal = load_robot_and_calibration(ROBOT)
    clock = Clock()  # seconds that move only when the player sleeps (hil's own test clock)
    twin = TwinServos(cal, clock=clock.now)
    bus = open_bus(protocol=cal.robot.protocol, baud=cal.robot.baud, servos=cal.robot.servos,
                   port_handler=twin.emulator.memory_port())
    p = plan(Gait.load(GAIT), cal, duration_s=3.0)
    rec = DeployRecorder(Target(record=tmp / "dep.rrd"), gait_path=GAIT, robot_path=ROBOT, schedule=p.schedule,
                         joints=cal.robot.joint_names)
    with TelemetryWriter(tmp / "tel.csv", cal.robot.joint_names, on_row=rec.row) as w:
        r = play(p, bus, clock=clock.now, sleep=clock.sleep, telemetry=w)
    assert r.reason == "finished", r.message
    assert rec.finish(r) == 0  # nothing dropped
    return tmp / "dep.rrd", tmp / "tel.csv", cal.robot.joint_names, r


def test_every_row_is_in_the_recording_exactly(played):
    rrd, tel, joints, r = played
    verify(rrd)
    header, rows = read_telemetry(tel)
    assert len(rows) == r.telemetry_rows >= 100
    t_ns = np.round(rows[:, 0] * 1e9).astype(np.int64)
    for j in joints:
        leg = j.rsplit("_", 1)[0]
        for series_name, col in (("commanded", f"cmd_{j}_deg"), ("present", f"present_{j}_deg")):
            t, v = series(rrd, f"/joints/{leg}/{j}/{series_name}")
            assert np.array_equal(t, t_ns), (j, series_name)
            assert np.array_equal(v, rows[:, header.index(col)]), (j, series_name)
        t, v = series(rrd, f"/load/{leg}/{j}")
        assert np.array_equal(v, rows[:, header.index(f"load_{j}_pct")])


def test_the_twin_ghost_plays_the_same_commands_beside_them(played):
    rrd, tel, joints, r = played
    cols = columns(rrd)
    for j in joints:
        t, v = series(rrd, f"/joints/{j.rsplit('_', 1)[0]}/{j}/twin")
        assert len(t) >= 3 * 30 and t[-1] >= 2.9e9  # 30 frames a second over the play
    torso = np.array([x[0] for x in cols["/twin/bodies/torso"]["Transform3D:translation"]])
    assert np.ptp(torso, axis=0).max() > 0.005
    texts = [x[0] for x in cols["/events/log"]["TextLog:text"]]
    assert any(tx.startswith("stopped: finished") for tx in texts)
    poses = [x[0] for x in cols["/events/poses"]["TextLog:text"]]
    assert poses[0] == "pose 0, cycle 0" and len(poses) == r.switches


def test_a_recorder_that_cannot_start_is_one_clear_error(tmp_path, monkeypatch):
    from gaitbot.errors import GaitbotError

    monkeypatch.setattr(sys, "executable", "/bin/false")
    s = plan(Gait.load(GAIT), load_robot_and_calibration(ROBOT), duration_s=1.0).schedule
    with pytest.raises(GaitbotError, match="recorder did not start"):
        DeployRecorder(Target(record=tmp_path / "x.rrd"), gait_path=GAIT, robot_path=ROBOT, schedule=s,
                       joints=["a"])
