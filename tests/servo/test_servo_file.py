"""Servo files (issue 32): a servo's physics as data on a catalog base, accepted wherever a servo name is."""

import dataclasses
import math

import numpy as np
import pytest

from gaitbot.cli import main
from gaitbot.errors import GaitbotError
from gaitbot.servo.servo_file import LogRecord, Provenance, get_servo, read_servo_file, write_servo_file

FIGURES = {"kt_nm_per_a": 0.2931, "resistance_ohm": 2.5, "armature_kg_m2": 0.00141, "friction_coulomb_nm": 0.031,
           "friction_viscous_nm_s_per_rad": 0.0021, "duty_knee": 0.21, "knee_slope": 0.47}
LOG = LogRecord(path="logs/a.json", kp=400.0, vin_v=7.4, mass_kg=0.49, arm_mass_kg=0.0, length_m=0.1,
                mae_before_mrad=85.5, mae_after_mrad=31.25, held_out=False)


def _write(tmp_path, name="bench-xl330", figures=FIGURES):
    prov = Provenance(command="gaitbot identify --bench xl330-m288 ...", fitted=tuple(figures), logs=(LOG,))
    return write_servo_file(tmp_path / f"{name}.servo.toml", name, "xl330-m288", figures, prov), prov


def test_a_servo_file_round_trips(tmp_path):
    path, prov = _write(tmp_path)
    model, got = read_servo_file(path)
    assert got == prov
    base = get_servo("xl330-m288")
    for k, v in FIGURES.items():
        assert getattr(model.physics, k) == v  # repr-exact floats
    # what is not physics, and the figures the file leaves out, come from the base
    assert (model.protocol, model.model_number, model.registers, model.default_kp) == \
        (base.protocol, base.model_number, base.registers, base.default_kp)
    assert model.physics.duty_per_kp_rad == base.physics.duty_per_kp_rad
    assert model.physics.supply_v == base.physics.supply_v
    assert model.name == "bench-xl330" and model.ref == str(path.resolve())
    assert get_servo(model.ref) == model and get_servo(str(path)) == model


def test_a_servo_file_is_read_once(tmp_path):
    path, _ = _write(tmp_path)
    assert get_servo(str(path)) is get_servo(str(path))


BAD = [
    ("not toml = [", "not valid TOML"),
    ('format = "gaitbot.servo/0"\nname = "a"\nbase = "xl330-m288"\n', "is not 'gaitbot.servo/1'"),
    ('format = "gaitbot.servo/1"\nname = "a"\nbase = "mg996r"\n', "base: 'mg996r' is not a catalog servo"),
    ('format = "gaitbot.servo/1"\nname = "a b"\nbase = "xl330-m288"\n', "name: 'a b' must be a name"),
    ('format = "gaitbot.servo/1"\nname = "a"\nbase = "xl330-m288"\n[physics]\nkt = 0.3\n',
     "physics.kt: unknown figure"),
    ('format = "gaitbot.servo/1"\nname = "a"\nbase = "xl330-m288"\n[physics]\nresistance_ohm = -2.0\n',
     "physics.resistance_ohm: -2.0 must be a positive number"),
    ('format = "gaitbot.servo/1"\nname = "a"\nbase = "xl330-m288"\n[physics]\nduty_knee = 1.5\n',
     "physics.duty_knee: 1.5 is above max_duty"),
    ('format = "gaitbot.servo/1"\nname = "a"\nbase = "xl330-m288"\nextra = 1\n', "extra: unknown field"),
]


@pytest.mark.parametrize("text, match", BAD)
def test_a_bad_servo_file_is_one_line_and_exit_2(tmp_path, capsys, text, match):
    path = tmp_path / "bad.servo.toml"
    path.write_text(text, encoding="utf-8")
    goal = tmp_path / "g.csv"
    goal.write_text("t,goal_rad,torque_enable\n0,0,1\n0.1,0.2,1\n")
    argv = ["bench-servo", str(path), "--goal", str(goal), "--mass", "0.2", "--arm-mass", "0", "--length", "0.1",
            "--out", str(tmp_path / "o.csv")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err, err
    assert not (tmp_path / "o.csv").exists()


def test_a_missing_servo_file_names_the_way_to_make_one(tmp_path):
    with pytest.raises(GaitbotError, match="no such servo file.*gaitbot identify --bench"):
        get_servo(str(tmp_path / "nope.servo.toml"))


def test_the_bench_plays_the_files_physics(tmp_path):
    from gaitbot.twin.bench import GoalLog, Pendulum, run_bench

    path, _ = _write(tmp_path)
    t = np.arange(0.0, 2.0, 0.01)
    log = GoalLog(t_s=t, goal_rad=np.where(t > 0.2, -1.2, 0.0), enable=np.ones(t.size, dtype=bool))
    pendulum = Pendulum(0.49, 0.0, 0.1)
    file_q = run_bench(str(path), log, pendulum, kp=400)
    same = run_bench("xl330-m288", log, pendulum, kp=400, measured=get_servo(str(path)).physics)
    base_q = run_bench("xl330-m288", log, pendulum, kp=400)
    assert np.array_equal(file_q, same)
    assert np.mean(np.abs(file_q - base_q)) > 0.01  # the knee and the figures change what it does


def test_a_knee_bench_is_the_law(tmp_path):
    # the bench's per-step control that makes MuJoCo's position actuator give the knee's torque,
    # against the law integrated in plain numpy (the friction constraint's softness aside)
    from gaitbot.servo.law import integrate, law_for
    from gaitbot.twin import physics
    from gaitbot.twin.bench import GoalLog, Pendulum, run_bench

    path, _ = _write(tmp_path, figures={**FIGURES, "friction_coulomb_nm": 0.0})
    t = np.arange(0.0, 2.0, 0.005)
    log = GoalLog(t_s=t, goal_rad=np.where(t > 0.2, -1.2, 0.3) * np.sin(3 * t), enable=t < 1.5)
    pendulum = Pendulum(0.49, 0.0, 0.1)
    got = run_bench(str(path), log, pendulum, kp=400, q0_rad=0.0)
    law = law_for(str(path), kp=400)
    assert law.has_knee
    times, goal, enable = log.per_step(physics.TIMESTEP_S)
    q = integrate(law, inertia_kg_m2=pendulum.inertia_kg_m2, load_torque=pendulum.load_torque_nm, goal_rad=goal,
                  enabled=enable, dt_s=physics.TIMESTEP_S)
    want = np.interp(t, np.append(times, times[-1] + physics.TIMESTEP_S), np.append(0.0, q))
    assert np.max(np.abs(got - want)) < 1e-6
    linear = run_bench(str(path), log, pendulum, kp=400, q0_rad=0.0, exact=False)
    assert np.max(np.abs(linear - want)) > 1e-3  # the twin's approximation is not the law


def test_a_catalog_servo_has_no_knee_and_its_stall_torque_is_unchanged():
    from gaitbot.servo.law import law_for, mujoco_figures

    for name in ("xl330-m288", "sts3215", "xl430-w250"):
        law = law_for(name)
        assert not law.has_knee
        assert mujoco_figures(law)["force_limit_nm"] == law.torque_per_duty_nm * law.max_duty


def test_a_robot_file_names_a_servo_file_beside_it(tmp_path):
    from gaitbot.robot import load_robot

    path, _ = _write(tmp_path, name="knee-sts")
    text = open("calibration/thesis-1-sts3215.robot.toml", encoding="utf-8").read()
    robot_path = tmp_path / "bot.robot.toml"
    # an STS robot naming an XL330 file must fail on the protocol, naming the joint
    robot_path.write_text(text.replace('fl_hip = { id = 1, servo = "sts3215" }',
                                       'fl_hip = { id = 1, servo = "knee-sts.servo.toml" }'), encoding="utf-8")
    with pytest.raises(GaitbotError, match="joints.fl_hip.servo: knee-sts speaks dynamixel2"):
        load_robot(robot_path)
    sts = dataclasses.asdict(get_servo("sts3215").physics)
    figures = {k: sts[k] * 1.1 for k in ("kt_nm_per_a", "resistance_ohm")}
    prov = Provenance(fitted=tuple(figures))
    write_servo_file(tmp_path / "my-sts.servo.toml", "my-sts", "sts3215", figures, prov)
    robot_path.write_text(text.replace('fl_hip = { id = 1, servo = "sts3215" }',
                                       'fl_hip = { id = 1, servo = "my-sts.servo.toml" }'), encoding="utf-8")
    robot = load_robot(robot_path)
    js = robot.joint("fl_hip")
    assert js.servo == str((tmp_path / "my-sts.servo.toml").resolve())
    assert js.servo_model.name == "my-sts"
    assert math.isclose(js.servo_model.physics.kt_nm_per_a, sts["kt_nm_per_a"] * 1.1)
    assert js.twin_servo()["servo"] == js.servo  # the twin names the same file
    assert robot.joint("fr_hip").servo_model.name == "sts3215"


def test_the_twin_builds_a_servo_file_joint_resolving_it_once(tmp_path, monkeypatch):
    # issue 28: check_servo_params resolves each joint's servo once and the build uses that
    # object (no second trip to the catalog); a checked table checked again is returned as is
    import mujoco

    from gaitbot.servo.law import law_for, mujoco_figures
    from gaitbot.twin import build, load_model, parts

    path, _ = _write(tmp_path)
    morph = load_model("thesis-1")
    table = {j: {"servo_model": "bam-m1", "servo": str(path), "kp": 200.0} for j in morph.joint_names[:3]}
    checked = build.check_servo_params(morph, table)
    assert build.check_servo_params(morph, checked) is checked
    calls = []
    real = build.get_servo
    for module in (build, parts):  # the box builder and the parts it is made of (twin.parts)
        monkeypatch.setattr(module, "get_servo", lambda name: calls.append(name) or real(name))
    m = build.build_model(morph, servo_params=checked)
    assert not [c for c in calls if c == str(path.resolve())], calls
    want = mujoco_figures(law_for(str(path), kp=200.0))
    a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, morph.joint_names[0])
    assert m.actuator_gainprm[a, 0] == want["kp_nm_per_rad"]
    assert m.actuator_forcerange[a, 1] == want["force_limit_nm"]


def test_a_load_dependent_stiction_holds_a_loaded_arm_at_rest(tmp_path):
    """Issue 32's plateaus: a servo file's stiction (a friction budget of r_s·|τ_drive| near
    standstill) keeps a loaded, driven arm where it stopped while the goal creeps on; without it
    the same figures let the arm follow. Catalog servos have none."""
    from gaitbot.servo.law import law_for
    from gaitbot.twin.bench import GoalLog, Pendulum, run_bench

    plain, _ = _write(tmp_path, name="plain")
    sticky, _ = _write(tmp_path, name="sticky", figures={**FIGURES, "stiction_load_ratio": 0.6,
                                                          "stiction_speed_rad_s": 0.2})
    model, _ = read_servo_file(sticky)
    assert (model.physics.stiction_load_ratio, model.physics.stiction_speed_rad_s) == (0.6, 0.2)
    t = np.arange(0.0, 2.0, 0.005)
    # held at 0.6 rad under gravity, then the goal creeps 0.15 rad on
    log = GoalLog(t_s=t, goal_rad=0.6 + 0.15 * np.clip(t - 1.0, 0.0, 1.0), enable=np.ones_like(t, dtype=bool))
    pendulum = Pendulum(0.49, 0.0, 0.1)
    free = run_bench(str(plain), log, pendulum, kp=400, q0_rad=0.6)
    held = run_bench(str(sticky), log, pendulum, kp=400, q0_rad=0.6)
    creep = (t > 1.0) & (t < 1.9)
    assert np.ptp(free[creep]) > 0.03  # without stiction the arm follows the goal (0.046 rad)
    assert np.ptp(held[creep]) < 0.2 * np.ptp(free[creep])  # with it, it stops dead (0.0003 rad)
    for name in ("xl330-m288", "sts3215", "xl430-w250"):
        assert law_for(name).stiction_load_ratio == 0.0


def test_the_gearbox_torque_loads_a_backdriven_and_a_limp_gearbox(tmp_path):
    """Issue 32: ``friction_external_weight`` = 1 puts the load terms on BAM's gearbox torque
    |τ_ext − τ_drive|: the bench (MuJoCo, per step) plays what the numpy law integrates, and
    the weight changes the replay driven (the drive against gravity) and limp (gravity alone
    loads the gearbox, where the drive-only law leaves Kc). Catalog servos weigh nothing."""
    from gaitbot.servo.law import integrate, law_for
    from gaitbot.twin import physics
    from gaitbot.twin.bench import GoalLog, Pendulum, run_bench

    loaded = {**FIGURES, "friction_load_ratio": 0.05, "stiction_load_ratio": 0.1, "stiction_speed_rad_s": 0.3}
    drive_only, _ = _write(tmp_path, name="drive-only", figures=loaded)
    gearbox, _ = _write(tmp_path, name="gearbox", figures={**loaded, "friction_external_weight": 1.0})
    assert read_servo_file(gearbox)[0].physics.friction_external_weight == 1.0
    t = np.arange(0.0, 3.0, 0.005)
    log = GoalLog(t_s=t, goal_rad=np.where(t > 0.2, -1.2, 0.3) * np.sin(3 * t), enable=t < 1.5)
    pendulum = Pendulum(0.49, 0.0, 0.1)
    got = run_bench(str(gearbox), log, pendulum, kp=400, q0_rad=0.0)
    law = law_for(str(gearbox), kp=400)
    times, goal, enable = log.per_step(physics.TIMESTEP_S)
    q = integrate(law, inertia_kg_m2=pendulum.inertia_kg_m2, load_torque=pendulum.load_torque_nm, goal_rad=goal,
                  enabled=enable, dt_s=physics.TIMESTEP_S)
    want = np.interp(t, np.append(times, times[-1] + physics.TIMESTEP_S), np.append(0.0, q))
    assert np.mean(np.abs(got - want)) < 1e-3  # the friction constraint's softness aside
    other = run_bench(str(drive_only), log, pendulum, kp=400, q0_rad=0.0)
    for phase in (t < 1.5, t > 1.5):  # driven, then limp
        assert np.mean(np.abs(got[phase] - other[phase])) > 5e-3
    for name in ("xl330-m288", "sts3215", "xl430-w250"):
        assert law_for(name).friction_external_weight == 0.0
