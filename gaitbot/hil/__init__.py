"""Hardware in the loop, with the twin as the hardware: emulated servos moved by MuJoCo.

    from gaitbot.hil import serve_robot, TwinServos, SharedClock
    serve_robot("calibration/thesis-1-xl430.robot.toml")        # gaitbot emulate --robot ...

Modules: ``twin_servos`` (the emulator's servos joined to a MuJoCo twin of the robot),
``serve`` (``serve_robot``: that on a pty until Ctrl-C), ``clock`` (wall clock or a virtual
clock shared with the client), ``servo_params`` (measured servo parameters: file and model),
``compare`` (a telemetry log replayed in the twin: the reality gap per joint), ``identify``
(step responses on one joint → fitted servo parameters), ``agreement`` (a deployed walk
against the twin's evaluation), ``play`` (a deploy played in the twin; a telemetry log
replayed), ``fit`` (``gaitbot fit-twin``: telemetry and distances → a fitted robot file).
Imports servo, twin, robot and world only (``compare`` and
``identify`` are imported by name, not here, to keep matplotlib out of ``import gaitbot.hil``).
"""

from gaitbot.hil.agreement import Agreement, GaitMismatch, bridge_agreement, check, fitness_agreement, predict_deploy
from gaitbot.hil.clock import Lockstep, SharedClock
from gaitbot.hil.serve import serve_robot
from gaitbot.hil.servo_params import ServoParams, load_servo_params, save_servo_params
from gaitbot.hil.twin_servos import TwinServos, displacement_between, read_trace, travel_between

__all__ = ["Agreement", "GaitMismatch", "bridge_agreement", "check", "fitness_agreement", "predict_deploy", "Lockstep", "SharedClock", "serve_robot",
           "ServoParams", "load_servo_params", "save_servo_params", "TwinServos", "displacement_between",
           "read_trace", "travel_between"]
