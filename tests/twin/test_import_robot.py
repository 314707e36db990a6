"""gaitbot import-robot (issue 20): a user's MJCF or URDF becomes a robot gaitbot evolves and deploys.

The fixtures (tests/twin/fixtures, made by make_fixtures.py) carry what real descriptions
carry: a xacro-made URDF with package:// meshes, placeholder inertias, a zero-mass link, an
empty root link and a fixed base; an MJCF with meshdir, OBJ and STL meshes, its own floor,
lights, pair, keyframe, free joint, actuators and sensors.
"""

import shutil
from pathlib import Path

import mujoco
import numpy as np
import pytest

from gaitbot.cli import main
from gaitbot.gait import Gait
from gaitbot.robot import load_robot_and_calibration
from gaitbot.servo.servo_file import get_servo
from gaitbot.twin import build_model, load_model
from gaitbot.twin.build import servo_gains
from gaitbot.twin.check import check_model
from gaitbot.twin.stability import CANDIDATE_STEPS

ROOT = Path(__file__).resolve().parents[2]
FIX = Path(__file__).resolve().parent / "fixtures"
URDF = FIX / "xacro_bot" / "urdf" / "xacro_bot.urdf"
MJCF = FIX / "mjcf_bot" / "mjcf_bot.xml"
EXAMPLE = ROOT / "calibration" / "pupper12" / "pupper12.xml"


def import_robot(body, out, *extra, servo="xl430-w250"):
    return main(["import-robot", str(body), "--servo", servo, "--out", str(out), *extra])


@pytest.fixture(scope="module")
def urdf_robot(tmp_path_factory):
    out = tmp_path_factory.mktemp("urdf")
    assert import_robot(URDF, out) == 0
    return out


@pytest.fixture(scope="module")
def mjcf_robot(tmp_path_factory):
    out = tmp_path_factory.mktemp("mjcf")
    assert import_robot(MJCF, out, "--name", "mbot", servo="sts3215") == 0
    return out


def test_urdf_import_fixes_what_xacro_left(tmp_path, capsys):
    assert import_robot(URDF, tmp_path) == 0
    out = capsys.readouterr().out
    assert "found 8 actuated hinge(s)" in out
    assert (f"wrote in {tmp_path}: xacro_bot.body.xml, xacro_bot.body.toml, xacro_bot.robot.toml, "
            "xacro_bot.calibration.toml, xacro_bot.meshes/") in out  # every file it made
    assert "dropped 9 URDF visual(s)" in out                 # package:// .dae visuals that do not exist
    assert "removed empty root link 'base_footprint'" in out
    assert "'rr_shin_link': no mass given" in out
    assert out.count("is impossible for") == 7              # 100 and 1000 kg·m² placeholders (rr_shin refilled)
    body = load_model(tmp_path / "xacro_bot.body.toml")
    m = build_model(body)
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE       # the fixed base got its free joint
    assert m.body(1).name == "base_link"
    legs = [b for b in range(2, m.nbody)]
    assert m.body_inertia[legs].max() < 1e-3                 # no placeholder left
    assert m.body_mass[legs].min() > 0.0
    shin = (tmp_path / "xacro_bot.meshes" / "00-shin.stl").read_bytes()
    assert (URDF.parents[1] / "meshes" / "collision" / "shin.stl").read_bytes().startswith(b"solid")
    assert not shin.startswith(b"solid") and len(shin) == 84 + 12 * 50   # made binary: 12 triangles


def test_mjcf_import_replaces_world_and_actuators_keeps_sensors(mjcf_robot):
    body = load_model(mjcf_robot / "mbot.body.toml")
    assert body.joint_names[:3] == ("fl_abduct", "fl_hip", "fl_knee") and body.n_joints == 12
    m = build_model(body)
    assert m.nlight == 0 and m.nkey == 1 and m.nu == 12
    planes = [g for g in range(m.ngeom) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE]
    assert [m.geom(g).name for g in planes] == ["floor"]
    g = servo_gains(get_servo("sts3215"), body.servo_response)
    assert np.allclose(m.actuator_gainprm[:, 0], g["kp_nm_per_rad"])     # not the file's kp = 20
    assert np.allclose(m.actuator_forcerange[:, 1], g["force_limit_nm"])
    sensors = {m.sensor(i).name for i in range(m.nsensor)}
    assert sensors == {"fl_knee_pos", "imu_quat"}          # the actuator's force sensor went with it
    # the step the import found stable (twin.stability: 1/225 s or the thesis's 1/450 s), not the file's 0.005 s
    assert m.opt.timestep == pytest.approx(body.timestep_s or 1 / 450)
    assert any(m.opt.timestep == pytest.approx(t) for t in CANDIDATE_STEPS)
    assert sorted(p.name for p in (mjcf_robot / "mbot.meshes").iterdir()) == ["00-torso.obj", "01-shin.stl"]


@pytest.mark.parametrize("robot", ["urdf_robot", "mjcf_robot"])
def test_imported_robot_checks_and_its_grid_fits_its_calibration(robot, request):
    folder = request.getfixturevalue(robot)
    robot_file = next(folder.glob("*.robot.toml"))
    cal = load_robot_and_calibration(robot_file)
    body = load_model(next(folder.glob("*.body.toml")))
    assert cal.robot.joint_names == body.joint_names and cal.robot.servo_ids == tuple(range(1, body.n_joints + 1))
    grid = np.array(body.levels_deg()).T                   # (levels, joints): every level is a pose
    cal.angles_to_ticks(grid)                              # raises if any is outside the soft limits
    report = check_model(body)
    assert report.ok, report.findings


def test_soft_limits_are_the_joint_range_within_the_servo(mjcf_robot):
    cal = load_robot_and_calibration(mjcf_robot / "mbot.robot.toml")
    knee = next(j for j in cal.joints if j.joint == "fl_knee")     # range -140°..5° about the reference
    assert knee.neutral_tick == 2048 and knee.direction == 1
    lo, hi = knee.limits_deg
    assert lo == pytest.approx(40.0, abs=0.1) and hi == pytest.approx(185.0, abs=0.1)


def test_grid_spreads_eight_levels_over_each_joints_range(mjcf_robot):
    body = load_model(mjcf_robot / "mbot.body.toml")
    levels = dict(zip(body.joint_names, body.levels_deg()))
    assert levels["fl_abduct"] == pytest.approx(np.linspace(150, 210, 8))   # ±30°
    assert levels["fl_hip"] == pytest.approx(np.linspace(110, 250, 8))      # the thesis grid, ±80° clipped
    assert levels["fl_knee"] == pytest.approx(np.linspace(110, 185, 8))     # -140°..5°, clipped at 110°


def test_per_joint_gait_file_round_trips(tmp_path):
    grids = [tuple(np.linspace(150, 210, 8)), tuple(np.linspace(110, 250, 8))]
    rng = np.random.default_rng(3)
    genome = "".join(rng.choice(["0", "1"], 2 * 8 * 3))
    g = Gait.from_genome(genome, model="m", joints=["a", "b"], levels_deg=grids)
    assert g.genome == genome
    assert set(g.angles_deg[:, 0]) <= set(grids[0])
    back = Gait.load(g.save(tmp_path / "g.json"))
    assert back.genome == genome and np.array_equal(back.angles_deg, g.angles_deg)
    with pytest.raises(Exception, match="off the angle grid"):
        Gait(model="m", joints=("a", "b"), angles_deg=[[130.0, 130.0]], levels_deg=grids)


def test_self_collision_is_on_except_parent_child_and_reported(tmp_path):
    body_path = tmp_path / "hit.xml"
    body_path.write_text('''<mujoco><worldbody><body name="t"><freejoint/>
      <geom type="box" size="0.1 0.05 0.02"/>
      <body name="leg" pos="0.1 0 -0.02"><joint name="swing" axis="0 1 0" range="-60 60"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.1" size="0.01"/>
        <body name="shin" pos="0 0 -0.1"><joint name="knee" axis="0 1 0" range="-150 150"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.1" size="0.01"/></body></body>
      <body name="back" pos="-0.1 0 -0.02"><joint name="back" axis="0 1 0" range="-60 60"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.01"/></body></body></worldbody></mujoco>''')
    assert import_robot(body_path, tmp_path / "o") == 0
    body = load_model(tmp_path / "o" / "hit.body.toml")
    m = build_model(body)
    leg, shin = m.body("leg").id, m.body("shin").id
    assert m.geom_contype[m.body_geomadr[shin]] & m.geom_conaffinity[m.body_geomadr[leg]]  # bits on
    report = check_model(body)
    assert any(f.code == "legs-meet" and "'shin' and 't'" in f.message for f in report.findings), report.findings


@pytest.mark.parametrize("case, text, needle", [
    ("nohinge.xml", ("<mujoco><worldbody><body><freejoint/><geom type='box' size='.1 .1 .1'/>"
                     "<body><geom type='box' size='.1 .1 .1'/></body></body></worldbody></mujoco>"),
     "no actuated hinge"),
    ("broken.xml", "<mujoco><worldbody>", "MuJoCo cannot read it"),
    ("broken.urdf", "<robot name='r'><link name='a'>", "not well-formed XML"),
    ("nomesh.urdf", ("<robot name='r'><link name='a'><collision><geometry><mesh filename='package://p/m.stl'/>"
                     "</geometry></collision></link></robot>"), "collision mesh 'package://p/m.stl' not found"),
    ("dae.urdf", ("<robot name='r'><link name='a'><collision><geometry><mesh filename='m.dae'/>"
                  "</geometry></collision></link></robot>"), "MuJoCo reads STL, OBJ or MSH"),
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, case, text, needle):
    src = tmp_path / case
    src.write_text(text)
    (tmp_path / "m.dae").write_text("not a mesh")
    out = tmp_path / "out"
    assert import_robot(src, out) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1, err
    assert not out.exists() or list(out.iterdir()) == []


def test_unknown_servo_is_one_line(tmp_path, capsys):
    assert import_robot(EXAMPLE, tmp_path / "out", servo="mg996r") == 2
    err = capsys.readouterr().err
    assert "mg996r" in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists() or list((tmp_path / "out").iterdir()) == []


def test_example_evolves_and_its_best_gait_deploys_dry(tmp_path, capsys):
    shutil.copy(EXAMPLE, tmp_path / "pupper12.xml")
    assert import_robot(tmp_path / "pupper12.xml", tmp_path / "r", servo="sts3215") == 0
    robot = tmp_path / "r" / "pupper12.robot.toml"
    assert main(["check-model", str(robot)]) == 0
    run = tmp_path / "run"
    assert main(["evolve", "--robot", str(robot), "--generations", "2", "--duration", "1", "--trials", "1",
                 "--threads", "1", "--plot-every", "0", "--no-render", "--out", str(run)]) == 0
    gait = Gait.load(run / "best.json")
    body = load_model(tmp_path / "r" / "pupper12.body.toml")
    assert gait.joints == body.joint_names and gait.levels_deg == body.levels_deg()
    capsys.readouterr()
    assert main(["deploy", str(run / "best.json"), "--robot", str(robot), "--dry-run"]) == 0
    assert "stand" in capsys.readouterr().out


def test_twin_driven_emulator_moves_an_imported_robot(mjcf_robot):
    # gaitbot emulate --robot: goals written as ticks reach the imported body's joints
    from gaitbot.hil.twin_servos import TwinServos

    cal = load_robot_and_calibration(mjcf_robot / "mbot.robot.toml")
    now = {"t": 0.0}
    twin = TwinServos(cal, clock=lambda: now["t"], held=True, background=False)
    try:
        pose = np.full(cal.robot.joint_names.__len__(), 180.0)
        pose[cal.robot.joint_names.index("fl_knee")] = 140.0
        pose[cal.robot.joint_names.index("rr_abduct")] = 200.0
        twin.set_torque(True)
        twin.set_goals(cal.angles_to_ticks(pose))
        now["t"] = 1.0
        twin.sync()
        assert np.allclose(twin.joint_angles_deg(), pose, atol=2.0), twin.joint_angles_deg()
    finally:
        twin.close()


def test_ros_leftovers_are_handled(tmp_path, capsys):
    assert import_robot(FIX / "ros_bits" / "ros_bits.urdf", tmp_path) == 0
    out = capsys.readouterr().out
    assert "removed empty root link 'world' (floating joint to 'base')" in out
    assert "link 'motor': no mass and no geometry, but a joint" in out
    assert "link 'leg2': no <inertial>" in out
    body = load_model(tmp_path / "ros_bits.body.toml")
    assert body.joint_names == ("m", "j1", "j2") and body.torso == "base"
    assert build_model(body).jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert check_model(body).ok


def test_stand_pose_reposes_the_body_exactly(tmp_path, mjcf_robot):
    # --stand: the re-posed body at its new reference pose is the original body at the stand angles
    stand = {"fl_hip": 25.0, "fl_knee": -50.0, "rr_abduct": 10.0}
    args = [a for j, d in stand.items() for a in ("--stand", f"{j}={d:g}")]
    assert import_robot(MJCF, tmp_path, "--name", "mbot", *args, servo="sts3215") == 0
    plain, posed = (load_model(f / "mbot.body.toml") for f in (mjcf_robot, tmp_path))
    worlds = []
    for body, qpos_deg in ((plain, stand), (posed, {})):
        m = build_model(body, fixed_base=True)
        d = mujoco.MjData(m)
        for j, deg in qpos_deg.items():
            d.qpos[m.jnt_qposadr[m.joint(j).id]] = np.deg2rad(deg)
        mujoco.mj_kinematics(m, d)
        worlds.append(d.geom_xpos[1:] - d.xpos[1])         # every geom but the floor, from the torso
    assert np.allclose(worlds[0], worlds[1], atol=1e-9)
    knee = next(j for j in posed.joints if j.name == "fl_knee")
    assert knee.limit_deg == pytest.approx((-90.0, 55.0)) and knee.stand_deg == -50.0
    assert main(["import-robot", str(MJCF), "--servo", "sts3215", "--out", str(tmp_path / "x"),
                 "--stand", "nosuch=3"]) == 2


@pytest.mark.parametrize("key, needle", [("mass_kg", "mass_kg: missing; expected a positive number"),
                                         ("grid_deg", "grid_deg: missing; expected [low, high]")])
def test_a_missing_body_field_is_named_missing_not_none(mjcf_robot, tmp_path, capsys, key, needle):
    import re
    import shutil

    folder = tmp_path / "b"
    shutil.copytree(mjcf_robot, folder)
    body = folder / "mbot.body.toml"
    text = body.read_text()
    cut = re.sub(rf"(?m)^{key} = .*\n", "", text, count=1)
    assert cut != text
    body.write_text(cut)
    assert main(["check-model", str(body)]) == 2
    err = capsys.readouterr().err
    assert needle in err and "None" not in err and err.count("\n") == 1


@pytest.mark.parametrize("command", [["models"], ["export-mjcf", "--out", "-"], ["check-model"]])
def test_every_model_command_takes_a_robot_file(mjcf_robot, capsys, command):
    robot = str(mjcf_robot / "mbot.robot.toml")
    args = [command[0], robot, *command[1:]]
    assert main(args) in (0, 1), capsys.readouterr().err  # check-model: 1 is a finding, not a refusal
    out = capsys.readouterr().out
    assert ("mbot" in out) and ("<mujoco" in out if command[0] == "export-mjcf" else True)


def test_collision_primitives_replace_meshes_in_contacts_only(tmp_path, capsys, mjcf_robot):
    """``--collision primitives``: each collision mesh gets a fitted box or capsule that collides
    in its place, one line each; masses and inertias stay the meshes' to the last digit."""
    assert import_robot(MJCF, tmp_path, "--name", "mbot", "--collision", "primitives", servo="sts3215") == 0
    out = capsys.readouterr().out
    fitted = build_model(load_model(tmp_path / "mbot.body.toml"))
    meshed = build_model(load_model(mjcf_robot / "mbot.body.toml"))
    np.testing.assert_array_equal(fitted.body_mass, meshed.body_mass)
    np.testing.assert_array_equal(fitted.body_inertia, meshed.body_inertia)
    np.testing.assert_array_equal(fitted.body_ipos, meshed.body_ipos)
    G = mujoco.mjtGeom
    colliding = [g for g in range(fitted.ngeom) if fitted.geom_contype[g] or fitted.geom_conaffinity[g]]
    assert colliding and all(fitted.geom_type[g] != G.mjGEOM_MESH for g in colliding)
    meshes = [g for g in range(meshed.ngeom) if meshed.geom_type[g] == G.mjGEOM_MESH
              and (meshed.geom_contype[g] or meshed.geom_conaffinity[g])]
    assert len(meshes) == 5 and out.count("collision mesh ") == len(meshes)
    for g in meshes:  # each fit spans its mesh's bounding box along the mesh's longest axis
        name = meshed.geom(g).name
        f = fitted.geom(f"{name}-fit").id
        longest = 2 * meshed.geom_aabb[g][3:].max()
        size = fitted.geom_size[f]
        span = 2 * (size[0] + size[1]) if fitted.geom_type[f] == G.mjGEOM_CAPSULE else 2 * size.max()
        assert span == pytest.approx(longest, rel=1e-6), name
    assert fitted.geom_type[fitted.geom("trunk_mesh-fit").id] == G.mjGEOM_BOX  # a plate, not a rod
    assert fitted.geom_type[fitted.geom("fl_shin-geom0-fit").id] == G.mjGEOM_CAPSULE
    assert fitted.geom_group[fitted.geom("fl_shin-geom0-fit").id] == 3  # hidden in pictures
