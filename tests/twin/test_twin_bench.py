"""Servos as measured (issue 15): the law, its MuJoCo mapping, the bench against BAM's published models."""

import math

import bam_reference as ref
import mujoco
import numpy as np
import pytest

from gaitbot.cli import main
from gaitbot.errors import GaitbotError
from gaitbot.servo.law import integrate, law_for, mujoco_figures
from gaitbot.twin import build_model, evaluate, load_model, physics
from gaitbot.twin.bench import GoalLog, Pendulum, run_bench

MAE_GOAL_RAD = 0.025  # the goal, per servo over BAM's four trajectories
BAM_SERVOS = ("sts3215", "sts3215-12v", "xl330-m288", "xl-320")


def _mae_vs_bam(servo: str, servo_model: str) -> float:
    bench = ref.BENCHES[servo]
    errs = []
    for name in ref.TRAJECTORIES:
        t, g, e = ref.goal_rows(name)
        want = ref.simulate(servo, bench, t, g, e)
        got = run_bench(servo, GoalLog(t, g, e), Pendulum(*bench), servo_model=servo_model)
        errs.append(np.mean(np.abs(got - want)))
    return float(np.mean(errs))


@pytest.mark.parametrize("servo", BAM_SERVOS)
def test_the_measured_servo_follows_bams_published_model(servo):
    assert _mae_vs_bam(servo, "bam-m1") <= MAE_GOAL_RAD


def test_the_xl320_fit_holds_on_a_bench_it_was_not_fitted_on(monkeypatch):
    # the XL-320's m1 friction was fitted to BAM's m2 on BENCHES["xl-320"]; twice the load:
    monkeypatch.setitem(ref.BENCHES, "xl-320", (0.1, 0.02, 0.1))
    assert _mae_vs_bam("xl-320", "bam-m1") <= MAE_GOAL_RAD


@pytest.mark.parametrize("servo", ("sts3215", "xl-320", "xl330-m288"))
def test_the_datasheet_servo_does_not(servo):
    assert _mae_vs_bam(servo, "datasheet-v1") > 2 * MAE_GOAL_RAD


def _numpy_twin(servo, pendulum, log):
    law = law_for(servo)
    times, goal, enable = log.per_step(physics.TIMESTEP_S)
    q = integrate(law, inertia_kg_m2=pendulum.inertia_kg_m2, load_torque=pendulum.load_torque_nm,
                  goal_rad=goal, enabled=enable, dt_s=physics.TIMESTEP_S, q0_rad=log.goal_rad[0])
    return np.interp(log.t_s, np.append(times, times[-1] + physics.TIMESTEP_S), np.append(log.goal_rad[0], q))


@pytest.mark.parametrize("servo", BAM_SERVOS + ("xl430-w250",))
def test_mujocos_joint_torque_is_the_law_at_any_state(servo):
    from gaitbot.servo.law import motor_torque_nm
    from gaitbot.twin.bench import bench_model, servo_figures

    law = law_for(servo)
    m = bench_model(servo_figures(servo)[0], Pendulum(0.2, 0.05, 0.1))
    d = mujoco.MjData(m)
    for goal, q, dq in np.random.default_rng(0).uniform(-2.0, 2.0, size=(50, 3)):
        d.qpos[0], d.qvel[0], d.ctrl[0] = q, dq, goal
        mujoco.mj_forward(m, d)
        want = motor_torque_nm(law, goal, q, dq) - law.friction_viscous_nm_s_per_rad * dq
        assert d.qfrc_actuator[0] + d.qfrc_damper[0] == pytest.approx(want, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("name", ref.TRAJECTORIES)
def test_the_mujoco_joint_is_the_law_exactly_without_friction(name):
    # xl430-w250 has no BAM figures: its datasheet-derived law has no friction, so MuJoCo's
    # joint (position actuator + damping + armature) and plain numpy must agree to rounding.
    pendulum = Pendulum(0.3, 0.05, 0.15)
    log = GoalLog(*ref.goal_rows(name))
    got = run_bench("xl430-w250", log, pendulum)
    assert np.max(np.abs(got - _numpy_twin("xl430-w250", pendulum, log))) < 1e-6


@pytest.mark.parametrize("servo", BAM_SERVOS)
def test_the_mujoco_joint_is_the_law_with_friction(servo):
    # with Coulomb friction MuJoCo's (stiffened) soft friction constraint differs from the hard
    # clip by a fraction of a mrad (measured: ≤ 0.073 mrad mean, the XL-320's lift-and-drop)
    pendulum = Pendulum(*ref.BENCHES[servo])
    for name in ref.TRAJECTORIES:
        log = GoalLog(*ref.goal_rows(name))
        got = run_bench(servo, log, pendulum)
        assert np.mean(np.abs(got - _numpy_twin(servo, pendulum, log))) < 0.0005, name


def test_the_law_from_the_catalog():
    law = law_for("sts3215")
    assert law.kp == 32 and law.vin_v == 7.4
    assert law.torque_per_duty_nm == pytest.approx(1.1825652989380575 * 7.4 / 2.7155614266127666)
    f = mujoco_figures(law)
    assert f["kp_nm_per_rad"] == pytest.approx(law.torque_per_duty_nm * 32 * 0.166 * 1.028665200974065)
    assert f["force_limit_nm"] == pytest.approx(law.torque_per_duty_nm * 0.97)
    assert f["damping_nm_s_per_rad"] == pytest.approx(1.1825652989380575 ** 2 / 2.7155614266127666
                                                      + 0.04463218954431852)
    assert f["frictionloss_nm"] == pytest.approx(0.06787034393446413)
    limp = mujoco_figures(law, enabled=False)
    assert limp["kp_nm_per_rad"] == 0 and limp["force_limit_nm"] == 0
    assert limp["damping_nm_s_per_rad"] == pytest.approx(0.04463218954431852)
    # the gain and the supply are settings: twice the gain, twice the stiffness; 12 V, more torque
    assert mujoco_figures(law_for("sts3215", kp=64))["kp_nm_per_rad"] == pytest.approx(2 * f["kp_nm_per_rad"])
    assert law_for("sts3215", vin_v=6.0).stall_torque_nm < law.stall_torque_nm
    with pytest.raises(GaitbotError, match="kp: -1"):
        law_for("sts3215", kp=-1)


def test_the_datasheet_fallback_keeps_the_datasheet_servo():
    # a servo BAM has not measured: its law at the factory gain is the datasheet-v1 servo
    law = law_for("xl430-w250")
    f = mujoco_figures(law)
    assert law.stall_torque_nm == pytest.approx(1.4)
    assert f["kp_nm_per_rad"] == pytest.approx(1.4 / math.radians(10.0))
    assert f["damping_nm_s_per_rad"] == pytest.approx(1.4 / (57.0 * 2 * math.pi / 60))
    assert f["frictionloss_nm"] == 0.0 and law.source == "datasheet"


def test_bam_m1_joints_in_the_twin():
    morph = load_model("thesis-1")
    entry = {"servo_model": "bam-m1", "servo": "sts3215", "kp": 16}
    m = build_model(morph, servo_params={"fl_hip": entry})
    base = build_model(morph)
    f = mujoco_figures(law_for("sts3215", kp=16))
    a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "fl_hip")
    dof = m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "fl_hip")]
    assert m.actuator_gainprm[a, 0] == pytest.approx(f["kp_nm_per_rad"])
    assert m.actuator_forcerange[a, 1] == pytest.approx(f["force_limit_nm"])
    assert m.dof_damping[dof] == pytest.approx(f["damping_nm_s_per_rad"])
    assert m.dof_frictionloss[dof] == pytest.approx(f["frictionloss_nm"])
    assert m.dof_armature[dof] == pytest.approx(f["armature_kg_m2"])
    # the other joints keep the datasheet-v1 servo, bit for bit
    other = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "fr_hip")
    assert m.actuator_gainprm[other, 0] == base.actuator_gainprm[other, 0]
    assert base.dof_frictionloss.max() == 0.0
    gaits = np.random.default_rng(3).uniform(110.0, 250.0, size=(2, 4, 8))
    res = evaluate(morph, gaits, duration_s=1.0, nthread=1, servo_params={"fl_hip": entry})
    assert res.ok.all()


@pytest.mark.parametrize("entry, match", [
    ({"servo_model": "bam-m2"}, "not a servo model"),
    ({"servo_model": "bam-m1", "kp": 0}, "kp: 0 must be a positive"),
    ({"servo_model": "bam-m1", "gain": 3}, "gain: unknown field"),
    ({"servo_model": "bam-m1", "servo": "nope"}, "unknown servo model 'nope'"),
])
def test_bad_bam_entries_are_refused(entry, match):
    with pytest.raises(GaitbotError, match=match):
        build_model(load_model("thesis-1"), servo_params={"fl_hip": entry})


# --- the command ----------------------------------------------------------------------

def _goal_csv(path, name="up_and_down"):
    t, g, e = ref.goal_rows(name)
    path.write_text("t,goal_rad,torque_enable\n" + "".join(f"{a:.6f},{b:.9f},{int(c)}\n" for a, b, c in zip(t, g, e)))
    return t, g, e


def test_bench_servo_writes_the_bench_run(tmp_path, capsys):
    goal, out = tmp_path / "goal.csv", tmp_path / "out.csv"
    t, g, e = _goal_csv(goal, "lift_and_drop")
    assert main(["bench-servo", "sts3215", "--goal", str(goal), "--mass", "0.5", "--arm-mass", "0.05",
                 "--length", "0.15", "--out", str(out)]) == 0
    rows = out.read_text().splitlines()
    assert rows[0] == "t,position_rad" and len(rows) == t.size + 1
    got = np.array([[float(x) for x in r.split(",")] for r in rows[1:]])
    assert np.allclose(got[:, 0], t)
    assert np.allclose(got[:, 1], run_bench("sts3215", GoalLog(t, g, e), Pendulum(0.5, 0.05, 0.15)), atol=1e-8)
    # dropped at -90°: it falls back and comes to rest below the horizontal
    assert got[-1, 1] > -math.pi / 2 + 0.2
    assert main(["bench-servo", "sts3215", "--goal", str(goal), "--mass", "0.5", "--arm-mass", "0.05",
                 "--length", "0.15", "--kp", "8", "--vin", "6", "--out", str(tmp_path / "soft.csv")]) == 0
    soft = np.loadtxt(tmp_path / "soft.csv", delimiter=",", skiprows=1)
    assert np.max(np.abs(soft[:, 1] - got[:, 1])) > 0.05  # the gain and supply reach the joint
    assert main(["bench-servo", "sts3215", "--goal", str(goal), "--mass", "0.5", "--length", "0.15",
                 "--out", str(tmp_path / "bare.csv")]) == 0  # --arm-mass defaults to 0, as identify's
    bare = np.loadtxt(tmp_path / "bare.csv", delimiter=",", skiprows=1)
    assert np.allclose(bare[:, 1], run_bench("sts3215", GoalLog(t, g, e), Pendulum(0.5, 0.0, 0.15)), atol=1e-8)


@pytest.mark.parametrize("content, args, match", [
    (None, ["nope"], "unknown servo model 'nope'"),
    (None, ["--mass", "-1"], "mass: -1.0 must be a number ≥ 0"),
    (None, ["--length", "0"], "length: 0.0 must be a positive"),
    ("t,goal_rad\n0,0\n1,0\n", [], "no column 'torque_enable'"),
    ("t,goal_rad,torque_enable\n0,0,1\n0.2,0,1\n0.1,0,1\n", [], "time does not increase at row 3"),
    ("t,goal_rad,torque_enable\n0,0,1\n0.1,x,1\n", [], "line 3"),
    ("t,goal_rad,torque_enable\n0,0,1\n0.1,0,2\n", [], "torque_enable '2' must be 0 or 1"),
    ("t,goal_rad,torque_enable\n0,0,1\n", [], "at least 2"),
])
def test_bench_servo_bad_input_is_one_line_and_exit_2(tmp_path, capsys, content, args, match):
    goal = tmp_path / "goal.csv"
    if content is None:
        _goal_csv(goal)
    else:
        goal.write_text(content)
    argv = {"servo": "sts3215", "--mass": "0.5", "--arm-mass": "0.05", "--length": "0.15"}
    rest = list(args)
    if rest and not rest[0].startswith("--"):
        argv["servo"] = rest.pop(0)
    for k, v in zip(rest[::2], rest[1::2]):
        argv[k] = v
    cmd = ["bench-servo", argv.pop("servo"), "--goal", str(goal), "--out", str(tmp_path / "o.csv")]
    for k, v in argv.items():
        cmd += [k, v]
    assert main(cmd) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err, err
    assert not (tmp_path / "o.csv").exists()


# --- identify --bench ----------------------------------------------------------------------

def test_identify_bench_recovers_the_figures_that_made_the_logs(tmp_path, capsys):
    import dataclasses

    from gaitbot.servo.servo_file import get_servo

    # ground truth: the STS3215 with 1.6× its Coulomb friction and 1.4× its rotor inertia
    truth = dataclasses.replace(get_servo("sts3215").physics, friction_coulomb_nm=0.0679 * 1.6,
                                armature_kg_m2=0.02738 * 1.4)
    pendulum = Pendulum(0.5, 0.05, 0.15)
    argv = ["identify", "--bench", "sts3215", "--mass", "0.5", "--arm-mass", "0.05", "--length", "0.15",
            "--fit", "friction_coulomb_nm,armature_kg_m2"]
    for name in ("lift_and_drop", "sin_time_square"):
        t, g, e = ref.goal_rows(name, dt=0.01)
        q = run_bench("sts3215", GoalLog(t, g, e), pendulum, measured=truth)
        path = tmp_path / f"{name}.csv"
        path.write_text("t,goal_rad,torque_enable,position_rad\n"
                        + "".join(f"{a:.6f},{b:.9f},{int(c)},{x:.9f}\n" for a, b, c, x in zip(t, g, e, q)))
        argv += ["--log", str(path)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    got = {line.split()[0]: float(line.split()[1]) for line in out.splitlines() if line.startswith("  ")}
    assert got["friction_coulomb_nm"] == pytest.approx(0.0679 * 1.6, rel=0.05)
    assert got["armature_kg_m2"] == pytest.approx(0.02738 * 1.4, rel=0.05)


def test_identify_needs_a_robot_or_bench_logs(tmp_path, capsys):
    assert main(["identify", "--bench", "sts3215", "--mass", "0.5", "--length", "0.1"]) == 2
    assert "--bench needs --log" in capsys.readouterr().err
    assert main(["identify", "--port", "/dev/null"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--robot, --joint" in err
    log = tmp_path / "l.csv"
    log.write_text("t,goal_rad,torque_enable\n0,0,1\n0.1,0,1\n")
    assert main(["identify", "--bench", "sts3215", "--mass", "0.5", "--length", "0.1", "--log", str(log)]) == 2
    assert "no column 'position_rad'" in capsys.readouterr().err


# --- the robot file's firmware settings reach the twin -------------------------------------

def _sts_robot(tmp_path, extra: str):
    text = open("calibration/thesis-1-sts3215.robot.toml", encoding="utf-8").read()
    text = text.replace('fl_hip = { id = 1, servo = "sts3215" }', f'fl_hip = {{ id = 1, servo = "sts3215"{extra} }}')
    path = tmp_path / "bot.robot.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_the_robot_file_names_each_servos_gain_and_supply(tmp_path):
    from gaitbot.robot import Robot, load_robot

    robot = load_robot(_sts_robot(tmp_path, ", kp = 16, vin_v = 7.0"))
    js = robot.joint("fl_hip")
    assert (js.kp, js.vin_v) == (16.0, 7.0) and robot.joint("fl_knee").kp is None
    assert js.twin_servo() == {"servo_model": "bam-m1", "servo": "sts3215", "kp": 16.0, "vin_v": 7.0}
    assert robot.joint("fl_knee").twin_servo() == {"servo_model": "bam-m1", "servo": "sts3215"}
    again = Robot.from_dict(__import__("tomllib").loads(robot.to_toml()), path=robot.path)
    assert again.joints == robot.joints
    m = build_model(load_model("thesis-1"), servo_params={j.joint: j.twin_servo() for j in robot.joints})
    a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "fl_hip")
    k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "fl_knee")
    assert m.actuator_gainprm[a, 0] == pytest.approx(mujoco_figures(law_for("sts3215", kp=16, vin_v=7.0))["kp_nm_per_rad"])
    assert m.actuator_gainprm[k, 0] == pytest.approx(mujoco_figures(law_for("sts3215"))["kp_nm_per_rad"])


@pytest.mark.parametrize("extra, match", [(", kp = -3", "joints.fl_hip.kp: -3 must be a positive number"),
                                          (", vin_v = \"12\"", "joints.fl_hip.vin_v: '12' must be a positive"),
                                          (", gain = 3", "joints.fl_hip.gain: unknown field")])
def test_bad_servo_settings_are_refused(tmp_path, extra, match):
    from gaitbot.robot import RobotError, load_robot

    with pytest.raises(RobotError, match=match):
        load_robot(_sts_robot(tmp_path, extra))


def test_evolve_with_a_robot_uses_the_servos_as_measured_and_replays(tmp_path, capsys):
    import json

    robot = _sts_robot(tmp_path, ", kp = 20")
    common = ["--generations", "1", "--duration", "0.5", "--no-render", "--threads", "1", "--plot-every", "0"]
    assert main(["evolve", "--robot", str(robot), "--out", str(tmp_path / "run"), *common]) == 0
    cfg = json.loads((tmp_path / "run" / "config.json").read_text(encoding="utf-8"))["evaluation"]
    assert cfg["servo_params"]["fl_hip"] == {"servo_model": "bam-m1", "servo": "sts3215", "kp": 20.0}
    assert cfg["servo_params"]["rr_knee"] == {"servo_model": "bam-m1", "servo": "sts3215"}
    capsys.readouterr()
    best = json.loads((tmp_path / "run" / "best.json").read_text(encoding="utf-8"))
    assert main(["simulate", str(tmp_path / "run" / "best.json"), "--json"]) == 0
    row = json.loads(capsys.readouterr().out)
    assert row["fitness"] == best["fitness"] and row["exact"]


@pytest.mark.parametrize("servo, pendulum", [("sts3215", (0.1, 0.0, 0.1)), ("xl-320", (0.03, 0.0, 0.1))])
def test_a_limp_joint_held_by_friction_stays(servo, pendulum):
    # torque off at 0.5 rad, gravity (0.047 / 0.014 N·m) below the Coulomb friction: it must hold
    t = np.linspace(0.0, 3.0, 301)
    q = run_bench(servo, GoalLog(t, np.full_like(t, 0.5), np.zeros_like(t, dtype=bool)), Pendulum(*pendulum))
    assert abs(q[100] - q[-1]) / 2.0 < 0.0005  # rad/s, after the first second


def test_the_emulator_runs_the_servos_evolve_scores(tmp_path):
    # gaitbot emulate --robot and gaitbot evolve --robot: the same joints, figure for figure
    import shutil

    from gaitbot.hil.twin_servos import TwinServos
    from gaitbot.robot import load_robot_and_calibration

    robot_path = _sts_robot(tmp_path, ", kp = 20, vin_v = 7.0")
    shutil.copy("calibration/thesis-1-sts3215.calibration.toml", tmp_path / "bot.calibration.toml")
    cal = load_robot_and_calibration(robot_path)
    twin = TwinServos(cal, clock=lambda: 0.0, background=False)
    twin.set_torque(True)
    scored = build_model(load_model("thesis-1"), servo_params={j.joint: j.twin_servo() for j in cal.robot.joints})
    for name in ("actuator_gainprm", "actuator_biasprm", "actuator_forcerange", "dof_damping", "dof_armature",
                 "dof_frictionloss", "dof_solref", "dof_solimp"):
        assert np.allclose(getattr(twin.model, name), getattr(scored, name), rtol=1e-12, atol=0), name
    twin.close()
