"""``gaitbot identify`` recovers deliberately different servo parameters from the twin-driven emulator."""

from __future__ import annotations

import numpy as np
import pytest
from hil_helpers import LATENCY_MS, EmulatorProcess, copy_robot

from gaitbot.cli import main
from gaitbot.hil.identify import IdentifyError, fit_servo, run_steps
from gaitbot.hil.servo_params import ServoParams, load_servo_params, save_servo_params
from gaitbot.hil.twin_servos import TwinServos
from gaitbot.robot import load_robot, load_robot_and_calibration
from gaitbot.servo.bus import open_bus

#: What the emulated servos really are: each field well away from the twin's defaults
#: (XL430: saturation 10°, speed limit 342°/s, time constant 20 ms).
TRUTH = {"fl_hip": ServoParams(saturation_deg=14.0, speed_limit_deg_s=250.0, time_constant_s=0.030),
         "rr_knee": ServoParams(saturation_deg=6.5, speed_limit_deg_s=420.0, time_constant_s=0.012)}


def assert_recovered(got: ServoParams, want: ServoParams, rel: float = 0.15) -> None:
    errors = got.relative_error(want)
    assert max(errors.values()) <= rel, f"fit {got} vs truth {want}: relative errors {errors}"


def test_identify_cli_recovers_servo_params_over_a_pty(tmp_path, capsys):
    truth_robot = copy_robot("thesis-1-xl430", tmp_path / "truth")
    names = load_robot(truth_robot).joint_names
    save_servo_params(truth_robot, names, {"fl_hip": TRUTH["fl_hip"]})
    fit_robot = copy_robot("thesis-1-xl430", tmp_path / "fit")
    emu = EmulatorProcess(truth_robot, tmp=tmp_path, held=True)
    try:
        code = main(["identify", "--port", emu.port, "--robot", str(fit_robot), "--joint", "fl_hip",
                     "--latency-ms", str(LATENCY_MS), "--clock", str(emu.clock.path)])
        emu.stop()
    finally:
        emu.kill()
    out = capsys.readouterr().out
    assert code == 0, out
    assert "written:" in out and "speed limit" in out
    got = load_servo_params(fit_robot, names)
    assert set(got) == {"fl_hip"}
    assert_recovered(got["fl_hip"], TRUTH["fl_hip"])
    load_robot(fit_robot)  # the robot file still loads for every other command


def test_identify_a_mirrored_knee_in_memory():
    """rr_knee's servo is mounted mirrored (direction −1): the fit works in joint angles."""
    cal = load_robot_and_calibration("calibration/thesis-1-xl430.robot.toml")
    assert cal.joints[7].direction == -1

    class Clock:
        t = 3.0

        def now(self):
            return self.t

        def sleep(self, dt):
            self.t += max(0.0, dt)

    clock = Clock()
    twin = TwinServos(cal, clock=clock.now, held=True, servo_params={"rr_knee": TRUTH["rr_knee"]})
    bus = open_bus(protocol=cal.robot.protocol, baud=cal.robot.baud, servos=cal.robot.servos,
                   port_handler=twin.emulator.memory_port())
    log = run_steps(bus, cal, "rr_knee", clock=clock.now, sleep=clock.sleep)
    assert not any(twin._torque)  # torque off everywhere at the end
    moved = log.angle_deg.max() - log.angle_deg.min()
    assert moved > 80.0  # 125° .. 220°
    fit = fit_servo(log, cal)
    assert fit.rms_deg < 0.2 < fit.rms_initial_deg
    assert_recovered(fit.params, TRUTH["rr_knee"])


def test_identify_refuses_an_unknown_joint_before_opening_the_port(capsys):
    code = main(["identify", "--port", "/dev/nonexistent", "--robot", "calibration/thesis-1-xl430.robot.toml",
                 "--joint", "nose"])
    err = capsys.readouterr().err
    assert code == 2 and "no joint 'nose'" in err and "fl_hip" in err


def test_fit_refuses_a_log_too_short():
    cal = load_robot_and_calibration("calibration/thesis-1-xl430.robot.toml")
    from gaitbot.hil.identify import StepLog

    log = StepLog("fl_hip", np.arange(5) * 0.03, np.full(5, 180.0), np.zeros(1), np.array([186.0]), 180.0, {})
    with pytest.raises(IdentifyError, match="only 5 samples"):
        fit_servo(log, cal)


def test_identify_checks_every_tick_against_the_soft_limits_before_torque_on(tmp_path):
    """A step beyond the soft limits, or a joint resting beyond them (its ramp back to 180°
    would start there), is refused before any goal is written or torque enabled."""
    from gaitbot.hil.clock import SharedClock
    from gaitbot.robot import TickLimitError
    from gaitbot.servo.catalog import Reg
    from gaitbot.twin.build import angle_to_qpos_rad

    cal = load_robot_and_calibration("calibration/thesis-1-xl430.robot.toml")
    lo_deg, hi_deg = cal.joints[0].limits_deg
    clock = SharedClock(tmp_path / "clock", create=True, start_s=1.0)
    twin = TwinServos(cal, clock=clock.now, held=True)
    bus = open_bus(protocol=cal.robot.protocol, baud=cal.robot.baud, servos=cal.robot.servos,
                   port_handler=twin.emulator.memory_port())
    writes = []
    for s in twin.servos:
        s.listeners.append(lambda servo, reg, v: writes.append((servo.servo_id, reg)))
    with pytest.raises(TickLimitError, match=rf"joint fl_hip: {hi_deg + 5:g}° is tick \d+, outside its soft limits"):
        run_steps(bus, cal, "fl_hip", steps_deg=(186.0, hi_deg + 5), clock=clock.now, sleep=clock.sleep)
    twin.data.qpos[twin._qadr[0]] = angle_to_qpos_rad(lo_deg - 3.0)   # resting beyond the low limit
    twin._push_state()
    with pytest.raises(TickLimitError, match="joint fl_hip: .* outside its soft limits"):
        run_steps(bus, cal, "fl_hip", clock=clock.now, sleep=clock.sleep)
    assert not any(reg == Reg.GOAL_POSITION for _, reg in writes) and not any(twin._torque)
    twin.close()
    clock.close()
