"""End to end: a gait deployed over a pty to the twin-driven emulator walks as the twin evaluated it.

The emulator runs as a subprocess (``python -m gaitbot.hil ROBOT --faster``) on a virtual
clock that the player drives (``Lockstep``), so 6 s of walking take a few seconds of wall
time and every run is the same. See ``gaitbot.hil.agreement`` for how the two distances are
made comparable and for the tolerance.
"""

from __future__ import annotations

import pytest
from hil_helpers import DATA, LATENCY_MS, EmulatorProcess, copy_robot, mirrored_calibration

from gaitbot.deploy.session import deploy, prepare
from gaitbot.gait import Gait
from gaitbot.hil.agreement import GaitMismatch, bridge_agreement, check, fitness_agreement, predict_deploy
from gaitbot.hil.clock import Lockstep
from gaitbot.hil.twin_servos import displacement_between, travel_between
from gaitbot.robot import load_robot_and_calibration
from gaitbot.twin import evaluate

DURATION_S = 6.0


def walk_on_the_bus(robot, gait_path, tmp_path, *, host_calibration=None):
    """Deploy ``gait_path`` to the twin of ``robot`` for DURATION_S; (PlayResult, emulator exit info)."""
    emu = EmulatorProcess(robot, tmp=tmp_path)
    try:
        plan = prepare(gait_path, robot, calibration_path=host_calibration, duration_s=DURATION_S)
        ls = Lockstep(emu.clock)
        result = deploy(plan, emu.port, telemetry_path=tmp_path / "telemetry.csv", latency_ms=LATENCY_MS,
                        say=lambda s: None, clock=ls.now, sleep=ls.sleep, open_bus=ls.open_bus)
        out = emu.stop()
    finally:
        emu.kill()
    assert result.reason == "finished", result.message
    assert out["returncode"] == 0, out["stderr"]
    return result, out


@pytest.mark.parametrize("robot_name", ["thesis-1-xl430", "thesis-2-xl430", "thesis-3-xl430"])
def test_deployed_gait_walks_as_evaluated(robot_name, tmp_path):
    model = robot_name.rsplit("-", 1)[0]
    gait_path = DATA / f"{model}.gait.json"
    robot = copy_robot(robot_name, tmp_path)
    twin = evaluate(model, [Gait.load(gait_path)], duration_s=DURATION_S, nthread=1)
    assert twin.fitness[0] > 0.2  # a walker, so the comparison means something

    result, out = walk_on_the_bus(robot, gait_path, tmp_path)

    trace = out["trace"]
    bus_m = displacement_between(trace, result.t0_s, result.t0_s + DURATION_S)
    # 1. the bridge is exact: the walk on the bus is the twin's own prediction of this deploy
    predicted = predict_deploy(load_robot_and_calibration(robot), Gait.load(gait_path), duration_s=DURATION_S)
    assert check(bridge_agreement(bus_m, predicted)).gap_m < 0.002
    # 2. and the distance from the first pose switch is the recorded fitness, within the start's effect
    check(fitness_agreement(bus_m, twin.final_pos_m[0, :2]))
    # the exit lines: travel from where the world started (ramp, play, stop, relax) and upright
    whole = travel_between(trace, trace[0, 0], trace[-1, 0])
    assert out["travelled_m"] == pytest.approx(whole, abs=0.006)
    assert out["upright"] is True


@pytest.mark.parametrize("robot_name", ["thesis-1-xl430", "thesis-3-xl430"])
def test_mirrored_uncalibrated_joint_fails_loudly(robot_name, tmp_path):
    """fr_hip's servo is mounted mirrored (the twin's calibration says direction −1), but the host's
    calibration was never redone (direction +1): every tick goes the wrong way on that joint.
    The telemetry cannot show it (the host reads its own ticks back through the same mistake)."""
    model = robot_name.rsplit("-", 1)[0]
    gait_path = DATA / f"{model}.gait.json"
    robot = copy_robot(robot_name, tmp_path)
    wrong = mirrored_calibration(robot, "fr_hip", tmp_path / "uncalibrated.calibration.toml")

    result, out = walk_on_the_bus(robot, gait_path, tmp_path, host_calibration=wrong)

    bus_m = displacement_between(out["trace"], result.t0_s, result.t0_s + DURATION_S)
    predicted = predict_deploy(load_robot_and_calibration(robot), Gait.load(gait_path), duration_s=DURATION_S)
    with pytest.raises(GaitMismatch, match="mirrored servo"):
        check(bridge_agreement(bus_m, predicted))
    assert bridge_agreement(bus_m, predicted).gap_m > 0.1  # not a near miss: tens of centimetres


def test_gaitbot_deploy_walks_the_twin_in_real_time(tmp_path):
    """The user's path, unchanged: ``gaitbot deploy`` (wall clock) against the emulator on the wall clock."""
    import subprocess
    import sys

    from gaitbot.hil.compare import compare_telemetry
    from gaitbot.robot import load_robot_and_calibration

    robot = copy_robot("thesis-1-xl430", tmp_path)
    emu = EmulatorProcess(robot, tmp=tmp_path, faster=False)
    try:
        run = subprocess.run([sys.executable, "-m", "gaitbot", "deploy", "--no-twin-check", str(DATA / "thesis-1.gait.json"),
                              "--port", emu.port, "--robot", str(robot), "--duration", "2",
                              "--telemetry", str(tmp_path / "tel.csv"), "--latency-ms", str(LATENCY_MS)],
                             capture_output=True, text=True, timeout=60)
        out = emu.stop()
    finally:
        emu.kill()
    assert run.returncode == 0, run.stdout + run.stderr
    assert "stopped: finished" in run.stdout
    assert out["travelled_m"] > 0.05 and out["upright"] is True
    res = compare_telemetry(tmp_path / "tel.csv", load_robot_and_calibration(robot))
    # real time on a shared machine: the pty and the scheduler delay goals by a few ms, which at
    # ~300°/s is a few degrees; a broken mapping would be tens of degrees everywhere
    assert res.rms_deg.max() < 8.0, res.table()
