"""``simulate GAIT --record F.rrd``: the twin's bodies as 3D shapes with moving transforms, every
joint's angle as a series, read back with Rerun's own tools; bad paths refused in one line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from rrd_read import columns, series, verify

from gaitbot.cli import main
from gaitbot.gait import Gait

REPO = Path(__file__).resolve().parents[2]
GAIT = REPO / "docs/results/thesis/thesis-1/seed0/best.json"


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "sim.rrd"
    assert main(["simulate", str(GAIT), "--record", str(out), "--json"]) == 0
    return out


def test_simulate_records_every_joint_and_moving_bodies(recording, capsys):
    verify(recording)
    cols = columns(recording)
    joints = Gait.load(GAIT).joints
    for j in joints:
        leg = j.rsplit("_", 1)[0]
        for s in ("present", "commanded"):
            t, v = series(recording, f"/joints/{leg}/{j}/{s}")
            assert len(t) >= 100 and t[-1] - t[0] >= 19.9e9, (j, s, len(t))
            assert 100 <= v.min() and v.max() <= 260  # the gait's degrees (present: a little overshoot)
        t, cmd = series(recording, f"/joints/{leg}/{j}/commanded")
        gait_angles = set(np.round(Gait.load(GAIT).angles_deg[:, joints.index(j)], 6)) | {180.0}
        assert set(np.round(cmd, 6)) <= gait_angles  # the servo targets are the gait's poses (and home)
    bodies = [e for e in cols if e.startswith("/twin/bodies/") and e.count("/") == 3]
    assert len(bodies) >= 1 + len(joints)  # world, torso, one body per leg segment
    for b in bodies:
        if b.endswith("/world"):
            continue
        tr = np.array([x[0] for x in cols[b]["Transform3D:translation"]])
        assert len(tr) >= 100 and np.ptp(tr, axis=0).max() > 0.01, b  # it moves
    boxes = [e for e, c in cols.items() if "Boxes3D:half_sizes" in c and e.startswith("/twin/bodies/")]
    assert len(boxes) >= 1 + len(joints)  # torso + one box per leg segment (+ the floor)
    torso = np.array([x[0] for x in cols["/twin/bodies/torso"]["Transform3D:translation"]])
    moved = float(np.hypot(*(torso[-1, :2] - torso[0, :2])))
    assert moved == pytest.approx(Gait.load(GAIT).fitness, rel=0.02)  # the scored walk, not another
    assert cols["/events/poses"]["TextLog:text"][:2] == [["pose 0, cycle 0"], ["pose 1, cycle 0"]]


def test_record_refuses_unwritable_and_wrong_names_before_work(tmp_path, capsys):
    assert main(["simulate", str(GAIT), "--record", "/proc/x.rrd"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--record" in err[0] and "fitness" not in err[0]
    assert main(["simulate", str(GAIT), "--record", str(tmp_path / "x.csv")]) == 2
    assert ".rrd" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()


def test_view_without_a_display_says_so_in_one_line(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["simulate", str(GAIT), "--view", "--json"]) == 0
    cap = capsys.readouterr()
    lines = [ln for ln in cap.err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("--view: no display"), cap.err
    assert json.loads(cap.out)["fitness"] == Gait.load(GAIT).fitness


def test_view_address_is_checked(capsys):
    assert main(["simulate", str(GAIT), "--view", "nowhere"]) == 2
    assert "HOST:PORT" in capsys.readouterr().err
