"""The loop closed (issue 27): a hidden world played by the emulator, fitted back from telemetry.

The fixture ``data/thesis-1.hidden.telemetry.csv``: ``gaitbot deploy`` of data/thesis-1.gait.json
for 8 s to the twin-driven emulator of calibration/thesis-1-xl430 playing the hidden world
``HIDDEN`` (virtual clock, in memory: ``hil_helpers.deploy_on_world``); it travelled
``HIDDEN_TRAVELLED_M``.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
import tomllib
from hil_helpers import CALIBRATION, DATA, REPO, copy_robot, deploy_on_world

from gaitbot.gait import Gait
from gaitbot.hil.fit import FitError, fit_twin, world_error, write_fitted
from gaitbot.hil.play import load_log, play_deploy, replay_log
from gaitbot.robot import Robot, RobotError, load_robot, load_robot_and_calibration
from gaitbot.world import NAMES, WorldError, parse_world

ROBOT = CALIBRATION / "thesis-1-xl430.robot.toml"
LOG = DATA / "thesis-1.hidden.telemetry.csv"
HIDDEN = {"torque": 0.75, "kp": 1.3, "friction": 0.7, "latency_s": 0.015}
HIDDEN_TRAVELLED_M = 0.32356763225156826


def gaitbot(*args, cwd=REPO):
    return subprocess.run([sys.executable, "-m", "gaitbot", *map(str, args)], capture_output=True, text=True,
                          timeout=600, cwd=cwd)


# --- the robot file's [world] ---------------------------------------------------------------

def test_a_world_and_its_provenance_round_trip_through_the_robot_file(tmp_path):
    robot = load_robot(ROBOT)
    assert robot.world == {} and "[world" not in robot.to_toml()  # a robot file without one is unchanged
    fit = {"logs": ["a.csv", "b.csv"], "error_after": 0.25, "fitted": ["friction"],
           "uncertainty": {"friction": 0.02}, "why_unidentified": {"noise_deg": "random"}}
    world = {"friction": 0.7, "mass": 1.3, "tilt_deg": -2.0, "latency_s": 0.02}
    path = tmp_path / "w.robot.toml"
    path.write_text(dataclasses.replace(robot, world=world, world_fit=fit).to_toml())
    back = load_robot(path)
    assert back.world == world and back.world_fit == fit
    assert back.to_toml() == path.read_text()


@pytest.mark.parametrize("table,needle", [
    ('[world]\nfricton = 0.7\n', "'fricton' is not a world factor"),
    ('[world]\nmass = -1.0\n', "world.mass: -1.0 must be a positive factor"),
    ('[world]\nlatency_s = "soon"\n', "world.latency_s: 'soon' is not a number"),
])
def test_a_bad_world_table_is_refused_naming_the_field(tmp_path, table, needle):
    text = ROBOT.read_text() + "\n" + table
    with pytest.raises(RobotError, match=needle):
        Robot.from_dict(tomllib.loads(text))


def test_world_names_are_transfers_factors():
    from gaitbot.twin.transfer import NOMINAL, SUITES

    assert set(NAMES) == {f.name for f in SUITES["transfer-v2"] if f.kind != "integrator"}
    assert {k: v for k, v in NOMINAL.items() if k in NAMES} == {n: NOMINAL[n] for n in NAMES}
    with pytest.raises(WorldError, match="'weight' is not a world factor"):
        parse_world("friction=0.7,weight=2")


def test_the_stop_mirrors_the_player():
    from gaitbot.deploy import ramp, stop
    from gaitbot.hil import compare

    assert compare.STOP_MIN_S == stop.STOP_MIN_S
    assert (compare.RAMP_SPEED_DEG_S, compare.RAMP_MIN_S, compare.RAMP_STEP_S) == \
        (ramp.RAMP_SPEED_DEG_S, ramp.RAMP_MIN_S, ramp.RAMP_STEP_S)


# --- the emulator's world, and the twin's prediction of a deploy ----------------------------

def test_the_fixture_is_what_the_emulator_does_on_the_hidden_world(tmp_path):
    """Regenerate the fixture: the same telemetry and distance (so the emulator's world is tested,
    and the fixture cannot drift from the code)."""
    result, rep = deploy_on_world(ROBOT, DATA / "thesis-1.gait.json", world=HIDDEN, duration_s=8.0,
                                  telemetry=tmp_path / "t.csv")
    assert result.ok
    assert rep["travelled_m"] == pytest.approx(HIDDEN_TRAVELLED_M, abs=1e-9)
    assert (tmp_path / "t.csv").read_text() == LOG.read_text()


def test_play_deploy_and_replay_log_reproduce_the_emulator_exactly():
    cal = load_robot_and_calibration(ROBOT)
    gait = Gait.load(DATA / "thesis-1.gait.json")
    assert play_deploy(cal, gait, duration_s=8.0, world=HIDDEN).travelled_m == pytest.approx(HIDDEN_TRAVELLED_M,
                                                                                            abs=1e-9)
    nominal = play_deploy(cal, gait, duration_s=8.0)
    assert abs(nominal.travelled_m - HIDDEN_TRAVELLED_M) > 0.05  # the hidden world walks otherwise
    log = load_log(LOG, cal)
    same = replay_log(log, cal, world=HIDDEN)
    assert np.abs(same.present_deg - log.present_deg).max() < 0.06  # half a tick, printed to 0.001°
    assert np.nanmax(np.abs(same.load - log.load)) < 0.11            # the register's 0.1 %
    other = replay_log(log, cal)
    assert np.sqrt(np.mean((other.present_deg - log.present_deg) ** 2)) > 1.0


def test_each_control_factor_changes_what_the_emulator_does():
    cal = load_robot_and_calibration(ROBOT)
    gait = Gait.load(DATA / "thesis-1.gait.json")
    nominal = play_deploy(cal, gait, duration_s=2.0).travelled_m
    for world in ({"latency_s": 0.03}, {"backlash_deg": 2.0}, {"noise_deg": 1.0}):
        assert play_deploy(cal, gait, duration_s=2.0, world=world).travelled_m != nominal, world
    noisy = [play_deploy(cal, gait, duration_s=2.0, world={"noise_deg": 1.0}, seed=s).travelled_m for s in (0, 0, 1)]
    assert noisy[0] == noisy[1] != noisy[2]  # from the seed


# --- the fit --------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def fitted():
    return fit_twin(ROBOT, [LOG], distances_m=[HIDDEN_TRAVELLED_M], factors=["torque", "kp", "friction",
                                                                             "latency_s"],
                    evaluations=60, workers=2, seed=0)


def test_a_fit_on_a_hidden_world_comes_closer_to_it_than_the_nominal_twin(fitted, tmp_path):
    res = fitted
    assert res.after.total < 0.5 * res.before.total
    # closer to the hidden world than the robot file's (nominal) world, factor by factor on the whole
    def gap(world):
        return sum(abs(np.log2(world.get(n, 1.0) / HIDDEN[n])) for n in ("torque", "kp", "friction"))
    assert gap(res.world) < gap({})
    assert abs(res.world["latency_s"] - HIDDEN["latency_s"]) < HIDDEN["latency_s"]
    # a DIFFERENT gait, predicted on the hidden world: the fitted twin closer than the nominal one
    out = write_fitted(res, tmp_path / "fitted.robot.toml")
    cal_fit, cal_nom = load_robot_and_calibration(out), load_robot_and_calibration(ROBOT)
    other = Gait.load(DATA / "thesis-1.gait.json")
    other = dataclasses.replace(other, angles_deg=np.roll(other.angles_deg, 1, axis=1)[:, ::-1].copy())
    truth = play_deploy(cal_nom, other, duration_s=8.0, world=HIDDEN).travelled_m
    fit_m = play_deploy(cal_fit, other, duration_s=8.0).travelled_m
    nom_m = play_deploy(cal_nom, other, duration_s=8.0).travelled_m
    assert abs(fit_m - truth) < abs(nom_m - truth)


def test_the_fitted_file_is_a_robot_file_with_its_provenance(fitted, tmp_path):
    out = write_fitted(fitted, tmp_path / "sub" / "fitted.robot.toml")
    robot = load_robot(out)
    assert robot.world == fitted.world and set(fitted.fitted) <= set(robot.world)
    prov = robot.world_fit
    assert prov["logs"] == [str(LOG)] and prov["error_after"] < prov["error_before"]
    assert set(prov["uncertainty"]) == set(fitted.fitted) and all(v > 0 for v in prov["uncertainty"].values())
    assert "noise_deg" in prov["unidentified"] or "noise_deg" not in fitted.fitted
    # compare against the fitted file shows the improvement
    cal = load_robot_and_calibration(out)
    log = load_log(LOG, cal)
    assert world_error(cal, [log], [None], robot.world).total < world_error(cal, [log], [None], {}).total


def test_a_fit_is_deterministic_whatever_the_workers(fitted):
    again = fit_twin(ROBOT, [LOG], distances_m=[HIDDEN_TRAVELLED_M], factors=["torque", "kp", "friction",
                                                                              "latency_s"],
                     evaluations=60, workers=1, seed=0)
    assert again.world == fitted.world and again.after.total == fitted.after.total


# --- bad input: one line, exit 2 ------------------------------------------------------------

def _one_line_exit_2(p, needle):
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert p.stderr.count("\n") == 1 and "Traceback" not in p.stderr, p.stderr
    assert needle in p.stderr, p.stderr


def test_fit_twin_refuses_a_factor_that_does_not_exist(tmp_path):
    p = gaitbot("fit-twin", LOG, "--robot", ROBOT, "--factors", "friction,gravity", "--out", tmp_path / "f.toml")
    _one_line_exit_2(p, "'gravity' is not a world factor")
    assert not (tmp_path / "f.toml").exists()


def test_fit_twin_refuses_too_short_a_log(tmp_path):
    lines = LOG.read_text().splitlines()
    short = tmp_path / "short.csv"
    short.write_text("\n".join(lines[:120]) + "\n")  # ~2.4 s
    p = gaitbot("fit-twin", short, "--robot", ROBOT, "--out", tmp_path / "f.toml", "--workers", "1")
    _one_line_exit_2(p, "fit-twin needs at least 5 s")


def test_fit_twin_refuses_a_log_from_another_robot(tmp_path):
    other = copy_robot("thesis-1-ax12a", tmp_path)    # same joints, other servos: other ticks
    p = gaitbot("fit-twin", LOG, "--robot", other, "--out", tmp_path / "f.toml", "--workers", "1")
    _one_line_exit_2(p, "a log from another robot?")
    hexapod = tmp_path / "hex.csv"
    hexapod.write_text(LOG.read_text().replace("fl_hip", "l1_hip"))
    p = gaitbot("fit-twin", hexapod, "--robot", ROBOT, "--out", tmp_path / "f.toml", "--workers", "1")
    _one_line_exit_2(p, "is this telemetry from this robot?")


def test_fit_twin_refuses_a_distance_count_that_does_not_match(tmp_path):
    p = gaitbot("fit-twin", LOG, "--robot", ROBOT, "--distance", "0.3", "--distance", "0.4",
                "--out", tmp_path / "f.toml", "--workers", "1")
    _one_line_exit_2(p, "--distance: 2 given for 1 log(s)")


def test_emulate_refuses_a_world_factor_that_does_not_exist():
    p = gaitbot("emulate", "--robot", ROBOT, "--world", "friction=0.7,gravity=2")
    _one_line_exit_2(p, "'gravity' is not a world factor")


def test_simulate_on_a_robot_prints_the_deploys_distance(tmp_path):
    robot = copy_robot("thesis-1-xl430", tmp_path)
    robot.write_text(robot.read_text() + "\n[world]\n" + "\n".join(f"{k} = {v}" for k, v in HIDDEN.items()) + "\n")
    p = gaitbot("simulate", DATA / "thesis-1.gait.json", "--robot", robot, "--duration", "8")
    assert p.returncode == 0, p.stderr
    line = next(ln for ln in p.stdout.splitlines() if ln.startswith("distance_m: "))
    assert float(line.split()[1]) == pytest.approx(HIDDEN_TRAVELLED_M, abs=1e-9)


def test_fit_error_is_a_gaitbot_error():
    from gaitbot.errors import GaitbotError

    assert issubclass(FitError, GaitbotError)


def test_transfer_on_a_robot_file_is_centred_on_its_world():
    from gaitbot.twin.perturb import centred
    from gaitbot.twin.transfer import transfer

    assert centred({"latency_s": 0.01, "noise_deg": 0.3}, {"latency_s": 0.02, "noise_deg": 0.4}) == \
        pytest.approx({"latency_s": 0.03, "backlash_deg": 0.0, "noise_deg": 0.5})
    gait = Gait.load(DATA / "thesis-1.gait.json")
    plain = transfer("thesis-1", gait, samples=1, duration_s=1.5, nthread=1)
    world = {"friction": 0.7, "tilt_deg": 2.0, "latency_s": 0.01}
    on = transfer("thesis-1", gait, samples=1, duration_s=1.5, nthread=1, world=world)
    assert on.nominal_m != plain.nominal_m
    assert on.to_dict()["world"] == world and "world" not in plain.to_dict()
    again = transfer("thesis-1", gait, samples=1, duration_s=1.5, nthread=1, world={})
    assert again.to_dict() == plain.to_dict()  # no world: exactly the twin's suite
