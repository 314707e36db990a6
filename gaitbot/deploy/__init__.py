"""Play an evolved gait on real servos: plan, preflight, ramp, absolute schedule, telemetry, safe stop.

    from gaitbot.gait import Gait
    from gaitbot.robot import load_robot_and_calibration
    from gaitbot.deploy import plan, play
    from gaitbot.servo.bus import open_bus

    cal = load_robot_and_calibration("calibration/thesis-1-xl430.robot.toml")
    p = plan(Gait.load("best.json"), cal, cycles=4)          # checks everything, opens nothing
    bus = open_bus("/dev/ttyUSB0", protocol=cal.robot.protocol, baud=cal.robot.baud, servos=cal.robot.servos)
    result = play(p, bus)                                    # PlayResult: reason, message, timings
"""

from gaitbot.deploy.plan import Plan, format_plan, plan
from gaitbot.deploy.player import play
from gaitbot.deploy.preflight import DeployError, check_servos, preflight
from gaitbot.deploy.ramp import ramp_steps
from gaitbot.deploy.schedule import Schedule, ScheduleError, make_schedule, wait_until
from gaitbot.deploy.stop import FINISHED, HARDWARE_ERROR, INTERRUPTED, ON_EXIT, PORT_LOST, SERVO_GONE, PlayResult
from gaitbot.deploy.telemetry import TelemetryWriter, read_telemetry

__all__ = ("FINISHED", "HARDWARE_ERROR", "INTERRUPTED", "ON_EXIT", "PORT_LOST", "SERVO_GONE", "DeployError",
           "Plan", "PlayResult", "check_servos", "format_plan", "plan", "play", "preflight", "ramp_steps",
           "Schedule", "ScheduleError", "make_schedule", "wait_until", "TelemetryWriter", "read_telemetry")
