"""Pictures of a gait in the twin: a replay frame by frame, its trace, frames, videos, strips.

    from gaitbot.twin.render import render_gait, trace
    render_gait("thesis-1", gait, "gait.mp4")          # or .gif; returns the path
    tr = trace("thesis-1", gait)                       # torso height, pitch … over time

The replay is the evaluation's own schedule (``gaitbot.twin.evaluate.schedule``) stepped on
one ``MjData``: the same controls at the same steps, so the creature in the video is the
one that was scored (tests/beyond/test_render.py checks that the replay ends on the exact
torso position ``evaluate`` reports).

Scene (added on top of ``build_spec``'s model, never changing its physics): a floor grid of
10 cm squares edged by darker lines so distance can be read, a sky, a sun light (no
shadows: they cost 2× in software GL and barely show under a high sun), and a camera ``follow`` that tracks the creature's centre of mass from behind
its left shoulder at a fixed world orientation (MuJoCo's ``trackcom`` mode). Each frame
carries the time and the planar distance from the start in its top-left corner.

OpenGL (our choice): frames are drawn offscreen with MuJoCo's classic renderer
(``MjrContext``, the same calls ``mujoco.Renderer`` makes). MuJoCo picks its ``GLContext``
from ``MUJOCO_GL`` when ``mujoco`` is first imported, which the twin does long before a
render is asked for; so this module opens its own context from ``MUJOCO_GL`` read at render
time: ``osmesa`` (the default: software, no GPU or display needed; Debian package
``libosmesa6``), ``egl`` (GPU, headless) or ``glfw`` (a desktop). ``gl_problem()`` says why
rendering cannot work here, or None.

Videos: ``.mp4`` (H.264, needs the ``ffmpeg`` program) or ``.gif`` (Pillow, no ffmpeg);
strips and single frames: ``.png``. Every file is written to a temp file beside the target
and renamed, so a crash or Ctrl-C never leaves half a video.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping, Sequence

import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.gait import Gait
from gaitbot.twin.morphology import Morphology, as_morphology, is_imported

GL_BACKENDS = ("osmesa", "egl", "glfw")
DEFAULT_GL = "osmesa"
CAMERA = "follow"
GRID_M = 0.1            # floor grid square, metres
VIDEO_SUFFIXES = (".mp4", ".gif")
DEFAULT_FPS = {".mp4": 30.0, ".gif": 20.0}
DEFAULT_SIZE = {".mp4": (640, 480), ".gif": (480, 360), ".png": (320, 240)}
SEGMENT_RGBA = ([0.22, 0.4, 0.72, 1.0], [0.35, 0.62, 0.85, 1.0], [0.2, 0.55, 0.5, 1.0])


class RenderError(GaitbotError):
    """Rendering cannot be done: no OpenGL, no ffmpeg, a bad size or output name."""


# --- the scene -------------------------------------------------------------------------

def scene_spec(model: Morphology | str | os.PathLike, *, width: int = 640, height: int = 480,
               servo_params: Mapping[str, Mapping[str, Any]] | None = None):
    """The twin's ``MjSpec`` of ``model`` with a grid floor, sky, sun and the ``follow`` camera.

    Only visual elements are added (textures, a material, colours, a light, a camera, the
    offscreen buffer size), so the compiled model steps exactly like ``build_model``'s.
    ``servo_params``: measured servos by joint, as ``gaitbot.twin.build`` takes them (the
    render functions below pass theirs here, so a video shows the servos a run scored with).
    """
    import mujoco

    from gaitbot.twin.build import build_spec

    morph = as_morphology(model)
    _check_size(width, height)
    spec = build_spec(morph, servo_params=servo_params)
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=512, height=512,
                     rgb1=[0.86, 0.87, 0.88], rgb2=[0.80, 0.81, 0.83],
                     mark=mujoco.mjtMark.mjMARK_EDGE, markrgb=[0.45, 0.47, 0.5])
    # texuniform: texrepeat counts repeats per metre; one repeat of the checker is 2 × 2 squares
    mat = spec.add_material(name="grid", texrepeat=[1.0 / (2 * GRID_M)] * 2, texuniform=True)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, width=256, height=256,
                     rgb1=[0.93, 0.95, 0.98], rgb2=[0.62, 0.72, 0.84])
    for leg in morph.legs:  # segments shaded from the torso down, so the joints can be seen
        for k, seg in enumerate(leg.segments):
            spec.geom(f"{leg.name}_{seg.name}").rgba = SEGMENT_RGBA[k % len(SEGMENT_RGBA)]
    floor = spec.geom("floor")
    floor.material = "grid"
    floor.rgba = [1.0, 1.0, 1.0, 1.0]
    spec.worldbody.add_light(name="sun", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                             pos=[0.0, 0.0, 4.0], dir=[0.35, 0.25, -1.0], castshadow=False,
                             diffuse=[0.65, 0.65, 0.62], specular=[0.1, 0.1, 0.1],
                             ambient=[0.25, 0.25, 0.27])
    spec.visual.headlight.diffuse = [0.35, 0.35, 0.35]
    spec.visual.headlight.ambient = [0.15, 0.15, 0.15]
    spec.visual.global_.offwidth = max(int(width), 64)
    spec.visual.global_.offheight = max(int(height), 64)
    spec.visual.quality.offsamples = 0  # no multisampling: 2.5× faster in software GL (osmesa)
    pos, quat = _camera_pose(morph)
    spec.body(morph.torso if is_imported(morph) else "torso").add_camera(name=CAMERA, mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
                                  pos=pos, quat=quat, fovy=40.0)
    return spec


def scene_model(model: Morphology | str | os.PathLike, *, width: int = 640, height: int = 480,
                servo_params: Mapping[str, Mapping[str, Any]] | None = None):
    """``scene_spec`` compiled: an ``MjModel`` with the same physics as ``build_model``."""
    return scene_spec(model, width=width, height=height, servo_params=servo_params).compile()


def _camera_pose(morph: Morphology) -> tuple[list[float], list[float]]:
    """Camera offset (m, torso frame at home) and orientation: behind the left shoulder, looking at the torso."""
    import mujoco

    if is_imported(morph):  # no box to measure: a hobby quadruped is about 1.5× as long as it stands tall
        span = 3.0 * morph.stand_height_m
    else:
        legs_x = [leg.attach_m[0] for leg in morph.legs] + [morph.torso.size_m[0] / 2, -morph.torso.size_m[0] / 2]
        span = max(max(legs_x) - min(legs_x), morph.torso.size_m[1], morph.stand_height_m * 2)
    dist = 2.8 * span + 0.25
    direction = np.array([-0.55, 0.75, 0.38])   # from the target towards the camera (behind, left, above)
    direction /= np.linalg.norm(direction)
    pos = direction * dist
    fwd = -direction                               # the camera looks along its -z
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    mat = np.stack([right, up, -fwd], axis=1)      # columns: camera x, y, z in the world
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, mat.ravel())
    return pos.tolist(), quat.tolist()


def _check_size(width: int, height: int) -> None:
    for name, v in (("width", width), ("height", height)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 16 <= v <= 4096:
            raise RenderError(f"{name}: {v!r} pixels, expected a whole number from 16 to 4096")


# --- replay ----------------------------------------------------------------------------

def _controls(morph: Morphology, gait, pose_s: float | None) -> tuple[np.ndarray, float]:
    """Servo targets (n_poses, n_joints) radians of one gait (a ``Gait`` or an angle table)."""
    from gaitbot.twin.evaluate import gait_controls

    if isinstance(gait, Gait):
        ctrl, pose_s = gait_controls(morph, [gait], pose_s=pose_s)
    else:
        angles = np.asarray(gait, dtype=float)
        if angles.ndim != 2:
            raise GaitbotError(f"gait: angle table of shape {angles.shape}, expected (n_poses, n_joints)")
        ctrl, pose_s = gait_controls(morph, angles[None], pose_s=pose_s)
    return ctrl[0], pose_s


def replay(mj_model, ctrl_rad: np.ndarray, *, pose_s: float, duration_s: float,
           frame_s: float) -> Iterator[tuple[float, object]]:
    """Step one creature through a gait; yield ``(t_s, data)`` at t = 0 and every ``frame_s``.

    ``mj_model``: a compiled twin model (``build_model`` or ``scene_model``). ``ctrl_rad``:
    servo targets (n_poses, n_joints) in radians (hinge qpos), as ``evaluate`` uses them.
    The steps and control changes are exactly ``evaluate``'s; the yielded ``MjData`` is
    live (copy what you keep).
    """
    import mujoco

    from gaitbot.twin.build import HOME_KEY
    from gaitbot.twin.rollout import schedule

    timestep = float(mj_model.opt.timestep)
    if not (isinstance(frame_s, (int, float)) and frame_s >= timestep):
        raise RenderError(f"frame_s: {frame_s!r}, expected at least one timestep ({timestep:g} s)")
    per_frame = max(1, int(round(frame_s / timestep)))
    data = mujoco.MjData(mj_model)
    mujoco.mj_resetDataKeyframe(mj_model, data, mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_KEY, HOME_KEY))
    mujoco.mj_forward(mj_model, data)
    yield 0.0, data
    steps, current = 0, -1
    for pose, nstep in schedule(duration_s, pose_s, timestep, ctrl_rad.shape[0], sample_s=per_frame * timestep):
        if pose != current:
            data.ctrl[:] = ctrl_rad[pose]
            current = pose
        for _ in range(nstep):
            mujoco.mj_step(mj_model, data)
        steps += nstep
        if steps % per_frame == 0:
            yield steps * timestep, data


@dataclass(frozen=True)
class Trace:
    """The torso over a replay, sampled every ``sample_s``; arrays of shape (n,) unless noted.

    ``t_s``: time, seconds. ``pos_m``: (n, 3) torso centre, metres. ``height_m``: its z.
    ``pitch_deg``: nose up positive (the torso's +x axis above the floor plane).
    ``roll_deg``: left side up positive. ``tilt_deg``: angle between the torso's up axis and
    vertical (0 upright, 180 upside down). ``distance_m``: planar distance from the start.
    ``feet_down``: (n,) number of leg segments touching the floor.
    """

    t_s: np.ndarray
    pos_m: np.ndarray
    height_m: np.ndarray
    pitch_deg: np.ndarray
    roll_deg: np.ndarray
    tilt_deg: np.ndarray
    distance_m: np.ndarray
    feet_down: np.ndarray

    def to_dict(self) -> dict:
        """Plain JSON-ready lists."""
        return {k: np.asarray(getattr(self, k)).tolist() for k in self.__dataclass_fields__}


def _torso_angles(quat: np.ndarray) -> tuple[float, float, float]:
    """Pitch, roll and tilt in degrees from the torso's unit quaternion (w, x, y, z)."""
    import mujoco

    r9 = np.zeros(9)
    mujoco.mju_quat2Mat(r9, np.asarray(quat, dtype=float))
    r = r9.reshape(3, 3)
    pitch = math.degrees(math.asin(max(-1.0, min(1.0, r[2, 0]))))
    roll = math.degrees(math.atan2(r[2, 1], r[2, 2]))
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, r[2, 2]))))
    return pitch, roll, tilt


def _leg_contacts(mj_model, data, floor_id: int, torso_id: int) -> int:
    """Leg geoms touching the floor (contacts of the last step's collision pass)."""
    n = 0
    for i in range(data.ncon):
        c = data.contact[i]
        if c.dist > 0:  # found early by the detection tolerance, not touching
            continue
        other = c.geom2 if c.geom1 == floor_id else c.geom1 if c.geom2 == floor_id else -1
        if other >= 0 and mj_model.geom_bodyid[other] != torso_id:
            n += 1
    return n


def trace(model: Morphology | str | os.PathLike, gait, *, duration_s: float = 20.0,
          pose_s: float | None = None, sample_s: float = 1.0 / 30.0, damage=None,
          servo_params: Mapping[str, Mapping[str, Any]] | None = None) -> Trace:
    """Replay ``gait`` on ``model`` and sample the torso every ``sample_s`` seconds.

    ``damage``: a ``gaitbot.twin.trials.Damage`` (limp / stuck joints) to replay on.
    ``servo_params``: measured servos by joint (see ``scene_spec``).
    """
    import mujoco

    from gaitbot.twin.evaluate import compiled_model

    morph = as_morphology(model)
    ctrl, pose_s = _controls(morph, gait, pose_s)
    mj_model = _damaged(compiled_model(morph, servo_params), morph, damage)
    torso = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_BODY, "torso")
    floor = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    rows = []
    start = None
    for t, data in replay(mj_model, ctrl, pose_s=pose_s, duration_s=duration_s, frame_s=sample_s):
        pos = data.qpos[0:3].copy()  # the state itself (xpos lags one step behind after mj_step)
        start = pos if start is None else start
        rows.append((t, pos, *_torso_angles(data.qpos[3:7]), float(np.hypot(*(pos[:2] - start[:2]))),
                     _leg_contacts(mj_model, data, floor, torso)))
    pos = np.array([r[1] for r in rows])
    return Trace(t_s=np.array([r[0] for r in rows]), pos_m=pos, height_m=pos[:, 2].copy(),
                 pitch_deg=np.array([r[2] for r in rows]), roll_deg=np.array([r[3] for r in rows]),
                 tilt_deg=np.array([r[4] for r in rows]), distance_m=np.array([r[5] for r in rows]),
                 feet_down=np.array([r[6] for r in rows], dtype=int))


def _damaged(mj_model, morph: Morphology, damage):
    """``mj_model`` with ``damage`` (a ``gaitbot.twin.trials.Damage``) applied, or as it is."""
    if damage is None or not damage.active:
        return mj_model
    from gaitbot.twin.trials import damaged_model

    damage.check(morph)
    return damaged_model(mj_model, morph, damage)


# --- OpenGL ----------------------------------------------------------------------------

def gl_backend() -> str:
    """The OpenGL backend a render will use: ``MUJOCO_GL`` if set, else osmesa."""
    name = os.environ.get("MUJOCO_GL", "").strip().lower() or DEFAULT_GL
    if name not in GL_BACKENDS:
        raise RenderError(f"MUJOCO_GL={name!r} cannot render offscreen here; use one of {', '.join(GL_BACKENDS)}")
    return name


def _gl_context(width: int, height: int):
    backend = gl_backend()
    hint = {"osmesa": "install OSMesa (Debian: apt-get install libosmesa6)",
            "egl": "install EGL and a GPU driver, or use MUJOCO_GL=osmesa",
            "glfw": "run on a desktop with a display, or use MUJOCO_GL=osmesa"}[backend]
    try:
        if backend == "osmesa":
            from mujoco.osmesa import GLContext
        elif backend == "egl":
            from mujoco.egl import GLContext
        else:
            from mujoco.glfw import GLContext
        ctx = GLContext(width, height)
        ctx.make_current()
        return ctx
    except Exception as exc:  # ImportError, OSError from ctypes, RuntimeError from the context
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise RenderError(f"no OpenGL for offscreen rendering with MUJOCO_GL={backend} ({text}); {hint}") from None


def gl_problem() -> str | None:
    """Why offscreen rendering cannot work in this process, or None when it can."""
    try:
        ctx = _gl_context(64, 64)
    except RenderError as exc:
        return str(exc)
    ctx.free()
    return None


class FrameRenderer:
    """Draws ``MjData`` of one compiled scene model to RGB arrays (height, width, 3) uint8.

    ``camera``: a camera name in the model (default ``follow``, from ``scene_spec``).
    ``overlay``: draw the time and distance in the top-left corner. Use as a context
    manager, or call ``close``.
    """

    def __init__(self, mj_model, *, width: int = 640, height: int = 480, camera: str = CAMERA,
                 overlay: bool = True) -> None:
        import mujoco

        _check_size(width, height)
        if width > mj_model.vis.global_.offwidth or height > mj_model.vis.global_.offheight:
            raise RenderError(f"{width}×{height} is larger than the model's offscreen buffer "
                              f"({mj_model.vis.global_.offwidth}×{mj_model.vis.global_.offheight}); "
                              "build it with scene_model(width=, height=)")
        cam_id = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cam_id < 0:
            names = [mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(mj_model.ncam)]
            raise RenderError(f"camera {camera!r} is not in the model; cameras: {', '.join(map(str, names)) or 'none'}")
        self.model, self.width, self.height, self.overlay = mj_model, int(width), int(height), overlay
        self._ctx = _gl_context(self.width, self.height)
        self._scene = mujoco.MjvScene(mj_model, maxgeom=2000)
        self._opt = mujoco.MjvOption()
        self._pert = mujoco.MjvPerturb()
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = cam_id
        self._con = mujoco.MjrContext(mj_model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._buf = np.empty((self.height, self.width, 3), dtype=np.uint8)
        self._data = mujoco.MjData(mj_model)

    def render(self, data, *, text: str = "") -> np.ndarray:
        """One frame of the state in ``data`` (a fresh array, rows top to bottom).

        The pose drawn is ``data``'s qpos (positions recomputed on a private copy, since
        after ``mj_step`` MuJoCo's derived positions lag one step). ``text``: overlay drawn
        top-left, a tab separating its left and right columns.
        """
        import mujoco

        self._data.qpos[:] = data.qpos
        self._data.time = data.time
        mujoco.mj_kinematics(self.model, self._data)
        mujoco.mj_comPos(self.model, self._data)
        mujoco.mj_camlight(self.model, self._data)
        self._ctx.make_current()
        mujoco.mjv_updateScene(self.model, self._data, self._opt, self._pert, self._cam,
                               mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        mujoco.mjr_render(self._rect, self._scene, self._con)
        if self.overlay and text:
            left, _, right = text.partition("\t")
            mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_TOPLEFT, self._rect,
                               left, right, self._con)
        mujoco.mjr_readPixels(self._buf, None, self._rect, self._con)
        return np.flipud(self._buf).copy()

    def close(self) -> None:
        if self._con is not None:
            self._ctx.make_current()
            self._con.free()
            self._con = None
            self._ctx.free()

    def __enter__(self) -> "FrameRenderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def frames(model: Morphology | str | os.PathLike, gait, *, duration_s: float = 10.0, fps: float = 30.0,
           width: int = 640, height: int = 480, pose_s: float | None = None,
           overlay: bool = True, damage=None, servo_params: Mapping[str, Mapping[str, Any]] | None = None) -> Iterator[np.ndarray]:
    """Frames (height, width, 3) uint8 of ``gait`` played on ``model``, ``fps`` per second.

    ``damage``: a ``gaitbot.twin.trials.Damage`` to play the gait on a damaged body.
    ``servo_params``: measured servos by joint (see ``scene_spec``).
    """
    morph = as_morphology(model)
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not 0 < fps <= 120:
        raise RenderError(f"fps: {fps!r}, expected a frame rate above 0 and at most 120")
    ctrl, pose_s = _controls(morph, gait, pose_s)
    mj_model = _damaged(scene_model(morph, width=width, height=height, servo_params=servo_params), morph, damage)
    with FrameRenderer(mj_model, width=width, height=height, overlay=overlay) as fr:
        start = None
        for t, data in replay(mj_model, ctrl, pose_s=pose_s, duration_s=duration_s, frame_s=1.0 / fps):
            pos = data.qpos[0:2]
            start = pos.copy() if start is None else start
            dist = float(np.hypot(*(pos - start)))
            yield fr.render(data, text=f"{morph.name}\ntime\ndistance\t\n{t:.2f} s\n{dist:.2f} m")


# --- files -----------------------------------------------------------------------------

def _temp_beside(path: Path) -> Path:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
    os.close(fd)
    return Path(tmp)


def write_video(frame_iter: Iterable[np.ndarray], path: str | os.PathLike, *, fps: float) -> Path:
    """Write frames (height, width, 3) uint8 as ``.mp4`` (ffmpeg, H.264) or ``.gif`` (Pillow), atomically."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise RenderError(f"{path}: a video must end in {' or '.join(VIDEO_SUFFIXES)}")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise RenderError("ffmpeg not found for .mp4; install it (Debian: apt-get install ffmpeg) "
                          "or write a .gif instead")
    from gaitbot.files import give_usual_mode

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temp_beside(path)
    try:
        n = _write_mp4(frame_iter, tmp, fps) if suffix == ".mp4" else _write_gif(frame_iter, tmp, fps)
        if n == 0:
            raise RenderError(f"{path}: no frames to write")
        give_usual_mode(tmp)  # as write_bytes_atomic does: 0644 with the usual umask, not mkstemp's 0600
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _write_mp4(frame_iter: Iterable[np.ndarray], tmp: Path, fps: float) -> int:
    proc = None
    n = 0
    try:
        for frame in frame_iter:
            if proc is None:
                h, w = frame.shape[:2]
                if h % 2 or w % 2:
                    raise RenderError(f"{w}×{h}: an .mp4 needs an even width and height")
                proc = subprocess.Popen(
                    ["ffmpeg", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24",
                     "-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "-", "-an", "-c:v", "libx264",
                     "-pix_fmt", "yuv420p", "-crf", "23", "-movflags", "+faststart", "-f", "mp4", str(tmp)],
                    stdin=subprocess.PIPE, stderr=subprocess.PIPE)
            proc.stdin.write(np.ascontiguousarray(frame, dtype=np.uint8).tobytes())
            n += 1
        if proc is not None:
            _, err = proc.communicate()
            if proc.returncode != 0:
                raise RenderError(f"ffmpeg failed ({err.decode(errors='replace').strip().splitlines()[-1:]})")
    except BaseException:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        raise
    return n


def _write_gif(frame_iter: Iterable[np.ndarray], tmp: Path, fps: float) -> int:
    from PIL import Image

    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frame_iter]
    if not images:
        return 0
    # one shared palette from the first frame: stable colours, smaller file
    first = images[0].quantize(colors=128, method=Image.Quantize.MEDIANCUT)
    pal = [first] + [im.quantize(palette=first, dither=Image.Dither.NONE) for im in images[1:]]
    pal[0].save(tmp, format="GIF", save_all=True, append_images=pal[1:],
                duration=int(round(1000.0 / fps)), loop=0, optimize=False)
    return len(images)


def write_png(image: np.ndarray, path: str | os.PathLike) -> Path:
    """Write an RGB array (height, width, 3) uint8 as a PNG, atomically."""
    import io

    from PIL import Image

    from gaitbot.files import write_bytes_atomic

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    Image.fromarray(np.asarray(image, dtype=np.uint8)).save(buf, format="PNG")
    return write_bytes_atomic(path, buf.getvalue())


def render_gait(model: Morphology | str | os.PathLike, gait, out: str | os.PathLike, *,
                duration_s: float = 10.0, fps: float | None = None, width: int | None = None,
                height: int | None = None, pose_s: float | None = None, overlay: bool = True,
                on_frame: Callable[[int, int], None] | None = None, damage=None,
                servo_params: Mapping[str, Mapping[str, Any]] | None = None) -> Path:
    """Render ``gait`` on ``model`` into ``out`` (.mp4 or .gif); returns the path.

    ``fps``/``width``/``height`` default by format: mp4 30 fps 640×480, gif 20 fps 480×360.
    ``on_frame(done, total)`` is called after each frame (progress display).
    """
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise RenderError(f"--out {out}: expected a file ending in .mp4 or .gif")
    fps = DEFAULT_FPS[suffix] if fps is None else fps
    w, h = DEFAULT_SIZE[suffix]
    it = frames(model, gait, duration_s=duration_s, fps=fps, width=width or w, height=height or h,
                pose_s=pose_s, overlay=overlay, damage=damage, servo_params=servo_params)
    if on_frame is not None:
        it = _counted(it, int(duration_s * fps + 1e-9) + 1, on_frame)
    return write_video(it, out, fps=fps)


def _counted(it: Iterable[np.ndarray], total: int, on_frame: Callable[[int, int], None]) -> Iterator[np.ndarray]:
    for k, frame in enumerate(it, 1):
        yield frame
        on_frame(k, total)


def strip(model: Morphology | str | os.PathLike, gait, *, times_s: Sequence[float] | None = None,
          n: int = 6, duration_s: float | None = None, width: int = 320, height: int = 240,
          pose_s: float | None = None, damage=None, servo_params: Mapping[str, Mapping[str, Any]] | None = None) -> np.ndarray:
    """Frames at ``times_s`` (default: ``n`` evenly over one gait cycle) side by side, (height, n·width, 3).

    Times are rounded to the nearest multiple of the twin's timestep.
    """
    morph = as_morphology(model)
    ctrl, pose_s = _controls(morph, gait, pose_s)
    if times_s is None:
        span = duration_s if duration_s is not None else ctrl.shape[0] * pose_s
        times_s = [span * k / max(n - 1, 1) for k in range(n)] if n > 1 else [0.0]
    times = sorted(float(t) for t in times_s)
    if not times or times[0] < 0:
        raise RenderError(f"times_s: {times_s!r}, expected one or more times ≥ 0 s")
    mj_model = _damaged(scene_model(morph, width=width, height=height, servo_params=servo_params), morph, damage)
    step = float(mj_model.opt.timestep)
    wanted = [int(round(t / step)) for t in times]
    picture = []
    with FrameRenderer(mj_model, width=width, height=height) as fr:
        k = 0
        for t, data in replay(mj_model, ctrl, pose_s=pose_s, duration_s=max(times[-1], step),
                              frame_s=step):
            i = int(round(t / step))
            while k < len(wanted) and wanted[k] == i:
                picture.append(fr.render(data, text=f"time\t{t:.2f} s"))
                k += 1
            if k == len(wanted):
                break
    return np.concatenate(picture, axis=1)


def render_strip(model: Morphology | str | os.PathLike, gait, out: str | os.PathLike, **kw) -> Path:
    """``strip`` written as a PNG; returns the path."""
    return write_png(strip(model, gait, **kw), out)
