"""Replay, trace and offscreen rendering of a gait in the twin."""

import shutil
import subprocess

import numpy as np
import pytest

from gaitbot.cli import main
from gaitbot.gait import THESIS_LEVELS_DEG, Gait
from gaitbot.twin import load_model, render
from gaitbot.twin.evaluate import compiled_model, evaluate
from gaitbot.twin.render.tracing import _torso_angles

GL = render.gl_problem()
needs_gl = pytest.mark.skipif(GL is not None, reason=f"no OpenGL for offscreen rendering: {GL}")
needs_ffmpeg = pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not installed (.mp4 needs it)")


def random_gait(model="thesis-1", seed=3):
    m = load_model(model)
    rng = np.random.default_rng(seed)
    angles = np.asarray(THESIS_LEVELS_DEG)[rng.integers(0, 8, (8, m.n_joints))]
    return m, Gait(model=m.name, joints=m.joint_names, angles_deg=angles)


def test_replay_ends_where_evaluate_says_bit_for_bit():
    m, g = random_gait()
    res = evaluate(m, [g], duration_s=3.0, nthread=1)
    tr = render.trace(m, g, duration_s=3.0)
    assert np.array_equal(tr.pos_m[-1], res.final_pos_m[0])
    assert tr.height_m.min() == res.min_height_m[0]
    assert tr.t_s[0] == 0.0 and tr.t_s[-1] == pytest.approx(3.0)


def test_scene_model_steps_exactly_like_the_twin_model():
    m, g = random_gait("thesis-2", seed=5)
    ctrl, pose_s = render.replay_controls(m, g, None)
    ends = []
    for mj_model in (compiled_model(m), render.scene_model(m, width=64, height=48)):
        *_, (_, data) = render.replay(mj_model, ctrl, pose_s=pose_s, duration_s=2.0, frame_s=0.5)
        ends.append(data.qpos.copy())
    assert np.array_equal(ends[0], ends[1])
    scene = render.scene_model(m)
    assert scene.ncam == 1 and scene.nlight >= 1 and scene.ntex >= 2  # the additions are there


def test_trace_of_standing_still_stays_level_and_upside_down_reads_180():
    m = load_model("thesis-1")
    stand = Gait(model=m.name, joints=m.joint_names, angles_deg=np.full((8, m.n_joints), 170.0))
    tr = render.trace(m, stand, duration_s=2.0)
    assert tr.tilt_deg.max() < 15 and abs(tr.height_m[-1] - tr.height_m[0]) < 0.03
    assert tr.feet_down[-1] >= 4
    r = _torso_angles(np.array([0.0, 1.0, 0.0, 0.0]))  # 180° about x: upside down
    assert r[2] == pytest.approx(180.0)
    pitch = _torso_angles(np.array([np.cos(np.pi / 12), 0.0, -np.sin(np.pi / 12), 0.0]))[0]
    assert pitch == pytest.approx(30.0)  # -30° about +y raises the nose by 30°


def orange_centroid(img):
    r, g, b = (img[..., k].astype(int) for k in range(3))
    mask = (r > 150) & (g > 70) & (g < 190) & (b < 90)  # the torso's orange
    ys, xs = np.nonzero(mask)
    return (xs.mean() / img.shape[1], ys.mean() / img.shape[0], mask.sum()) if xs.size else None


@needs_gl
def test_camera_follows_the_creature_and_the_floor_has_a_grid():
    import mujoco

    m = load_model("thesis-1")
    model = render.scene_model(m, width=160, height=120)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    with render.FrameRenderer(model, width=160, height=120, overlay=False) as fr:
        near = fr.render(data)
        data.qpos[0] += 3.05  # carry the creature 3.05 m forward (not a whole number of grid squares)
        far = fr.render(data)
    c_near, c_far = orange_centroid(near), orange_centroid(far)
    assert c_near is not None and c_near[2] > 100, "torso not in view"
    assert 0.35 < c_near[0] < 0.65 and 0.3 < c_near[1] < 0.7
    # followed: same place, same size 3 m later (a camera fixed in the world loses it entirely)
    assert c_far is not None and c_far[:2] == pytest.approx(c_near[:2], abs=0.02)
    assert abs(int(c_far[2]) - int(c_near[2])) < 0.1 * c_near[2]
    floor = near[100:, :, :].astype(float).mean(axis=2)
    assert floor.std() > 3  # grid lines and checks, not a flat colour
    assert not np.array_equal(near[100:], far[100:])  # the grid slides past: distance is visible


@needs_gl
def test_gif_has_the_frames_and_rate_asked(tmp_path):
    from PIL import Image

    m, g = random_gait()
    out = render.render_gait(m, g, tmp_path / "g.gif", duration_s=0.5, fps=10, width=96, height=72)
    with Image.open(out) as im:
        assert im.size == (96, 72) and im.n_frames == 6
        assert im.info["duration"] == 100
    assert not list(tmp_path.glob(".*.tmp*"))


@needs_gl
@needs_ffmpeg
def test_mp4_has_the_frames_asked(tmp_path):
    m, g = random_gait()
    out = render.render_gait(m, g, tmp_path / "g.mp4", duration_s=1.0, fps=10, width=96, height=72)
    probe = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0",
                            "-show_entries", "stream=nb_read_frames,width,height", "-of", "csv=p=0", str(out)],
                           capture_output=True, text=True, check=True).stdout.strip()
    assert probe == "96,72,11"


def test_video_errors_name_the_problem(tmp_path):
    frame = np.zeros((9, 16, 3), np.uint8)
    with pytest.raises(render.RenderError, match="mp4 or .gif"):
        render.write_video([frame], tmp_path / "x.avi", fps=10)
    if shutil.which("ffmpeg"):
        with pytest.raises(render.RenderError, match="even width and height"):
            render.write_video([frame], tmp_path / "x.mp4", fps=10)
    with pytest.raises(render.RenderError, match="no frames"):
        render.write_video([], tmp_path / "x.gif", fps=10)
    with pytest.raises(render.RenderError, match="width"):
        render.scene_model("thesis-1", width=8, height=48)
    assert not list(tmp_path.iterdir())  # nothing half-written


def test_a_crash_mid_video_leaves_no_file(tmp_path):
    def frames():
        yield np.zeros((16, 16, 3), np.uint8)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        render.write_video(frames(), tmp_path / "x.gif", fps=10)
    assert not list(tmp_path.iterdir())


@needs_gl
def test_strip_has_one_frame_per_time():
    m, g = random_gait()
    img = render.strip(m, g, n=3, duration_s=1.0, width=64, height=48)
    assert img.shape == (48, 192, 3)
    assert not np.array_equal(img[:, :64], img[:, 128:])  # the creature moved


@needs_gl
def test_cli_render_and_its_errors(tmp_path, capsys):
    m, g = random_gait()
    path = g.save(tmp_path / "g.json")
    assert main(["render", str(path), "--out", str(tmp_path / "g.gif"), "--duration", "0.3",
                 "--size", "64x48", "--fps", "10"]) == 0
    assert (tmp_path / "g.gif").stat().st_size > 0
    assert main(["render", str(path), "--out", str(tmp_path / "s.png"), "--duration", "0.6",
                 "--frames", "2", "--size", "64x48"]) == 0
    assert main(["render", str(path), "--out", str(tmp_path / "g.avi")]) == 2
    assert main(["render", str(path), "--out", str(tmp_path / "g.gif"), "--size", "big"]) == 2
    assert main(["render", str(tmp_path / "none.json"), "--out", str(tmp_path / "n.gif")]) == 2
    err = capsys.readouterr().err
    assert "WIDTHxHEIGHT" in err and ".mp4, .gif or .png" in err and "no such gait file" in err


def test_a_damaged_replay_ends_where_the_damaged_evaluation_says():
    from gaitbot.twin.trials import Damage, evaluate_trials

    m, g = random_gait(seed=8)
    damage = Damage(disabled=("fl_knee",), locked={"rr_hip": 150.0})
    res = evaluate_trials(m, [g], duration_s=2.0, damage=damage, nthread=1)
    tr = render.trace(m, g, duration_s=2.0, damage=damage)
    assert tr.distance_m[-1] == res.fitness[0]
    assert tr.distance_m[-1] != render.trace(m, g, duration_s=2.0).distance_m[-1]


# A machine without a working OSMesa, made in a child process by a sitecustomize: "broken" makes
# OSMesa's context creation fail as a missing library does (the half-made GLContext that printed
# "AttributeError: 'GLContext' object has no attribute '_context'"); "absent" hides the OSMesa
# library from the library search, as on a machine without libosmesa6, and makes MuJoCo's OSMesa
# context unimportable (so pictures can only come from EGL).
_NO_OSMESA = {
    "broken": "import os\nos.environ['PYOPENGL_PLATFORM'] = 'osmesa'\nfrom OpenGL import error, osmesa\n"
              "def _missing(*a, **k):\n    raise error.NullFunctionError('OSMesaCreateContextExt')\n"
              "osmesa.OSMesaCreateContextExt = _missing\n",
    "absent": "import ctypes.util\n_find = ctypes.util.find_library\n"
              "ctypes.util.find_library = lambda name: None if name == 'OSMesa' else _find(name)\n"
              "import sys\nsys.modules['mujoco.osmesa'] = None\n",
}
_NO_OSMESA["neither"] = _NO_OSMESA["absent"] + "sys.modules['mujoco.egl'] = None\n"  # and EGL fails too


def _evolve_without_osmesa(case, tmp_path):
    import os
    import sys
    from pathlib import Path

    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(_NO_OSMESA[case])
    root = Path(__file__).resolve().parents[2]
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env["PYTHONPATH"] = f"{site}{os.pathsep}{root}"
    return subprocess.run([sys.executable, "-m", "gaitbot", "evolve", "--model", "thesis-1", "--generations", "2",
                           "--duration", "0.2", "--threads", "1", "--plot-every", "0", "--strip-every", "1",
                           "--out", str(tmp_path / "run")], capture_output=True, text=True, timeout=300, env=env,
                          cwd=tmp_path)


def test_a_broken_osmesa_costs_one_line_and_nothing_else(tmp_path):
    p = _evolve_without_osmesa("broken", tmp_path)
    assert p.returncode == 0, p.stderr
    pictures = [line for line in p.stderr.splitlines() if "OpenGL" in line or "pictures" in line]
    assert len(pictures) == 1 and "MUJOCO_GL=egl" in pictures[0] and "libosmesa6" in pictures[0], p.stderr
    assert "Traceback" not in p.stderr and "Exception ignored" not in p.stderr and "no strip" not in p.stderr
    assert (tmp_path / "run" / "best.json").exists() and not (tmp_path / "run" / "strips").exists()
    assert not list((tmp_path / "run").glob("best.mp4")) + list((tmp_path / "run").glob("best.gif"))


def test_without_osmesa_and_egl_the_one_line_says_install_osmesa(tmp_path):
    p = _evolve_without_osmesa("neither", tmp_path)
    assert p.returncode == 0, p.stderr
    pictures = [line for line in p.stderr.splitlines() if "pictures" in line]
    assert len(pictures) == 1 and "MUJOCO_GL=egl" in pictures[0] and "libosmesa6" in pictures[0], p.stderr
    assert "Traceback" not in p.stderr


@needs_gl
def test_without_the_osmesa_library_pictures_come_from_egl(tmp_path):
    p = _evolve_without_osmesa("absent", tmp_path)
    assert p.returncode == 0, p.stderr
    assert "pictures" not in p.stderr and "Traceback" not in p.stderr, p.stderr
    strips = sorted((tmp_path / "run" / "strips").iterdir())
    assert len(strips) == 2 and all(f.read_bytes().startswith(b"\x89PNG") for f in strips)


@pytest.mark.parametrize("size", ["8x8", "5000x480", "0x0"])
def test_a_size_off_the_limits_is_refused_before_any_work_and_the_message_names_them(size, tmp_path, capsys):
    m, g = random_gait()
    path = g.save(tmp_path / "g.json")
    assert main(["render", str(path), "--out", str(tmp_path / "g.gif"), "--size", size]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "each from 16 to 4096" in err and "rendering" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.json"]
