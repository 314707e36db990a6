"""Measured servos (``servo_params``, what ``gaitbot identify`` fits) reach the twin and evolution."""

import json

import mujoco
import numpy as np
import pytest

from gaitbot.cli import main
from gaitbot.errors import GaitbotError
from gaitbot.hil.servo_params import ServoParams, apply_to_model
from gaitbot.servo.servo_file import get_servo
from gaitbot.twin import build_model, evaluate, load_model
from gaitbot.twin.evaluate import SAMPLE_S, gait_controls
from gaitbot.twin.rollout import Torso, rollout

MEASURED = {"fl_hip": {"saturation_deg": 14.0, "speed_limit_deg_s": 250.0, "time_constant_s": 0.03},
            "rr_knee": {"saturation_deg": 6.5, "speed_limit_deg_s": 420.0, "time_constant_s": 0.012}}
SERVO_ARRAYS = ("actuator_gainprm", "actuator_biasprm", "actuator_forcerange", "dof_damping", "dof_armature")


def _gaits(n=3):
    return np.random.default_rng(7).uniform(110.0, 250.0, size=(n, 4, 8))


def test_measured_servos_change_the_score_and_agree_with_apply_to_model():
    morph = load_model("thesis-1")
    angles = _gaits()
    base = evaluate(morph, angles, duration_s=1.0, nthread=1)
    measured = evaluate(morph, angles, duration_s=1.0, nthread=1, servo_params=MEASURED)
    assert not np.array_equal(base.fitness, measured.fitness)
    assert np.array_equal(base.fitness, evaluate(morph, angles, duration_s=1.0, nthread=1).fitness)

    # the other path: the catalog model, its joints set in place by gaitbot.hil (the emulator's way)
    built = build_model(morph, servo_params=MEASURED)
    patched = build_model(morph)
    stall = get_servo(morph.servo).stall_torque_nm
    for joint, p in MEASURED.items():
        apply_to_model(patched, joint, ServoParams(**p), stall)
    for name in SERVO_ARRAYS:
        assert np.array_equal(getattr(built, name), getattr(patched, name)), name
    mujoco.mj_setConst(patched, mujoco.MjData(patched))  # derived constants, as the compiler sets them
    ctrl, pose_s = gait_controls(morph, angles)
    run = rollout(patched, ctrl, duration_s=1.0, pose_s=pose_s, measures=[Torso()],
                  sample_steps=int(round(SAMPLE_S / patched.opt.timestep)))
    end = run.measured["end_pos_m"]
    assert np.allclose(end, measured.final_pos_m, rtol=0, atol=1e-9)


def test_an_unknown_joint_is_refused_in_one_line_listing_the_joints():
    with pytest.raises(GaitbotError) as exc:
        evaluate("thesis-1", _gaits(1), duration_s=1.0, servo_params={"nose": MEASURED["fl_hip"]})
    msg = str(exc.value)
    assert "\n" not in msg and "'nose'" in msg and "fl_hip" in msg and "rr_knee" in msg
    with pytest.raises(GaitbotError, match="saturation_deg"):
        build_model("thesis-1", servo_params={"fl_hip": {**MEASURED["fl_hip"], "saturation_deg": -1.0}})


def test_evolve_with_a_robot_file_records_its_servos_and_simulate_replays_them(tmp_path, capsys):
    robot = tmp_path / "bot.robot.toml"
    text = open("calibration/thesis-1-xl430.robot.toml", encoding="utf-8").read()
    robot.write_text(text + "\n[servo_params.fl_hip]\nsaturation_deg = 14.0\nspeed_limit_deg_s = 250.0\n"
                            "time_constant_s = 0.03\n", encoding="utf-8")
    common = ["--generations", "1", "--duration", "1", "--no-render", "--threads", "1", "--plot-every", "0"]
    assert main(["evolve", "--robot", str(robot), "--out", str(tmp_path / "run"), *common]) == 0
    assert main(["evolve", "--out", str(tmp_path / "plain"), *common]) == 0
    cfg = json.loads((tmp_path / "run" / "config.json").read_text(encoding="utf-8"))["evaluation"]
    assert cfg["model"] == "thesis-1"
    bam = {"servo_model": "bam-m1", "servo": "xl430-w250"}  # the other joints: the servo as measured
    assert cfg["servo_params"] == {"fl_hip": {**MEASURED["fl_hip"], "servo": "xl430-w250"},
                                   **{j: bam for j in load_model("thesis-1").joint_names[1:]}}
    plain = json.loads((tmp_path / "plain" / "config.json").read_text(encoding="utf-8"))["evaluation"]
    assert "servo_params" not in plain
    assert cfg["twin_fingerprint"]["probe_sha256"] != plain["twin_fingerprint"]["probe_sha256"]
    capsys.readouterr()

    best = json.loads((tmp_path / "run" / "best.json").read_text(encoding="utf-8"))
    assert main(["simulate", str(tmp_path / "run" / "best.json"), "--json"]) == 0
    row = json.loads(capsys.readouterr().out)
    assert row["fitness"] == best["fitness"] and row["exact"]
    # the same gait on the catalog's servos scores differently: the replay did use the measured ones
    assert main(["simulate", str(tmp_path / "run" / "best.json"), "--json", "--model", "thesis-1"]) == 0
    assert json.loads(capsys.readouterr().out)["fitness"] != best["fitness"]


def test_the_evaluator_carries_the_servos_through_its_description():
    from gaitbot.evolve.twin_backend import TwinEvaluator

    ev = TwinEvaluator("thesis-1", duration_s=1.0, nthread=1, servo_params=MEASURED)
    d = ev.description()
    again = TwinEvaluator.from_description(json.loads(json.dumps(d)), nthread=1)
    assert again.servo_params == ev.servo_params == MEASURED
    assert again.fingerprint() == d["twin_fingerprint"]
    assert "servo_params" not in TwinEvaluator("thesis-1", duration_s=1.0, nthread=1).description()


def test_videos_and_traces_play_on_the_measured_servos():
    from gaitbot.gait import Gait
    from gaitbot.twin import render

    morph = load_model("thesis-1")
    angles = np.random.default_rng(3).choice(np.linspace(110.0, 250.0, 8), size=(8, 8))
    gait = Gait(model="thesis-1", joints=morph.joint_names, angles_deg=angles)
    measured = evaluate(morph, [gait], duration_s=2.0, nthread=1, servo_params=MEASURED)
    catalog = evaluate(morph, [gait], duration_s=2.0, nthread=1)
    assert not np.array_equal(measured.final_pos_m, catalog.final_pos_m)
    tr = render.trace(morph, gait, duration_s=2.0, servo_params=MEASURED)
    assert np.array_equal(tr.pos_m[-1], measured.final_pos_m[0])
    # the video's scene model (what render_gait / render_strip draw) steps like the measured twin
    ctrl, pose_s = render.replay_controls(morph, gait, None)
    scene = render.scene_model(morph, width=64, height=48, servo_params=MEASURED)
    *_, (_, data) = render.replay(scene, ctrl, pose_s=pose_s, duration_s=2.0, frame_s=1.0)
    assert np.array_equal(data.qpos[0:3], measured.final_pos_m[0])


def test_the_body_of_a_robot_run_is_its_measured_one(tmp_path):
    from gaitbot.evolve.replay import gait_body
    from gaitbot.gait import Gait

    robot = tmp_path / "bot.robot.toml"
    text = open("calibration/thesis-1-xl430.robot.toml", encoding="utf-8").read()
    robot.write_text(text + "\n[servo_params.fl_hip]\nsaturation_deg = 14.0\nspeed_limit_deg_s = 250.0\n"
                            "time_constant_s = 0.03\n", encoding="utf-8")
    assert main(["evolve", "--robot", str(robot), "--out", str(tmp_path / "run"), "--generations", "1",
                 "--duration", "0.5", "--no-render", "--threads", "1", "--plot-every", "0"]) == 0
    best = tmp_path / "run" / "best.json"
    morph, params = gait_body(Gait.load(best), path=best)
    assert morph.name == "thesis-1" and params["fl_hip"] == {**MEASURED["fl_hip"], "servo": "xl430-w250"}
    assert params["fr_hip"] == {"servo_model": "bam-m1", "servo": "xl430-w250"}
    assert gait_body(Gait.load(best), path=best, model="thesis-1")[1] is None    # --model: catalog servos
