"""``fit-twin LOG --record F.rrd``: the logged present angles (the telemetry's own numbers), the
twin's replay before and after the fit, the error per CMA-ES generation and the fitted factors,
read back with Rerun's own reader."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from rrd_read import columns, series, verify

from gaitbot.cli import main
from gaitbot.hil.play import load_log, replay_log
from gaitbot.robot import load_robot, load_robot_and_calibration

REPO = Path(__file__).resolve().parents[2]
LOG = REPO / "tests/hil/data/thesis-1.hidden.telemetry.csv"
ROBOT = REPO / "calibration/thesis-1-xl430.robot.toml"


@pytest.fixture(scope="module")
def fit(tmp_path_factory):
    d = tmp_path_factory.mktemp("fit")
    args = ["fit-twin", str(LOG), "--robot", str(ROBOT), "--factors", "friction,kp", "--evaluations", "12",
            "--workers", "1", "--out", str(d / "fitted.robot.toml"), "--record", str(d / "fit.rrd")]
    assert main(args) == 0
    return d / "fit.rrd", d / "fitted.robot.toml"


def test_the_recording_holds_the_log_and_both_replays_per_joint(fit):
    rrd, fitted = fit
    verify(rrd)
    with open(LOG, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    t_csv = np.array([float(r["t_s"]) for r in rows])
    order = np.argsort(t_csv, kind="stable")
    cal = load_robot_and_calibration(ROBOT)
    log = load_log(LOG, cal)
    world = load_robot(fitted).world
    assert world != cal.robot.world  # the fit moved something: the two replays differ
    before = replay_log(log, cal, world=cal.robot.world).present_deg
    after = replay_log(log, cal, world=world).present_deg
    gap = {"before": [], "after": []}
    for j, joint in enumerate(cal.robot.joint_names):
        leg = joint.rsplit("_", 1)[0]
        t, present = series(rrd, f"/joints/{leg}/{joint}/present")
        assert len(t) == len(rows)
        np.testing.assert_array_equal(t, np.round(t_csv[order] * 1e9).astype(np.int64))
        np.testing.assert_array_equal(present, [float(rows[i][f"present_{joint}_deg"]) for i in order])
        _, unfitted = series(rrd, f"/joints/{leg}/{joint}/twin_unfitted")
        _, fitted_deg = series(rrd, f"/joints/{leg}/{joint}/twin_fitted")
        np.testing.assert_array_equal(unfitted, before[:, j])
        np.testing.assert_array_equal(fitted_deg, after[:, j])
        gap["before"].append(np.mean((unfitted - present) ** 2))
        gap["after"].append(np.mean((fitted_deg - present) ** 2))
    assert np.mean(gap["after"]) < np.mean(gap["before"])  # the gap closes


def test_the_error_per_generation_and_the_factors_are_recorded(fit):
    rrd, fitted = fit
    cols = columns(rrd)
    err = cols["/fit/error"]
    gens = err["generation"]
    values = [x[0] for x in err["Scalars:scalars"]]
    assert gens[0] == 0 and gens == sorted(gens) and len(gens) >= 2
    assert all(b <= a for a, b in zip(values, values[1:]))  # the best so far never rises
    text = cols["/fit/factors"]["TextDocument:text"][0][0]
    world = load_robot(fitted).world
    assert "friction" in text and "kp" in text
    assert f"{world['friction']:.3g}" in text


def test_fit_twin_refuses_a_bad_record_path_before_the_fit(tmp_path, capsys):
    args = ["fit-twin", str(LOG), "--robot", str(ROBOT), "--out", str(tmp_path / "f.robot.toml")]
    assert main(args + ["--record", str(tmp_path / "fit.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--record" in err[0] and ".rrd" in err[0]
    assert not (tmp_path / "f.robot.toml").exists()
