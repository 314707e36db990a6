"""Frames of a gait drawn with OpenGL: the scene, the offscreen context, frames and strips.

    for image in frames("thesis-1", gait, duration_s=2.0):   # (height, width, 3) uint8
        ...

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
``libosmesa6``), ``egl`` (GPU, headless; Mesa's EGL also renders in software) or ``glfw`` (a
desktop). With ``MUJOCO_GL`` unset and no OSMesa library on the machine, EGL is used when its
library is there (our choice: a user who never heard of OSMesa still gets pictures, and
``MUJOCO_GL`` set by hand is always obeyed). ``gl_problem()`` says why rendering cannot work
here, or None, in one line.
"""

from __future__ import annotations

import ctypes.util
import os
from typing import Any, Iterator, Mapping, Sequence

import mujoco
import numpy as np

from gaitbot.twin.build import build_spec
from gaitbot.twin.morphology import Morphology, as_morphology, is_imported
from gaitbot.twin.render.tracing import RenderError, replay, replay_controls, with_damage

GL_BACKENDS = ("osmesa", "egl", "glfw")
DEFAULT_GL = "osmesa"
CAMERA = "follow"
GRID_M = 0.1            # floor grid square, metres
SEGMENT_RGBA = ([0.22, 0.4, 0.72, 1.0], [0.35, 0.62, 0.85, 1.0], [0.2, 0.55, 0.5, 1.0])


# --- the scene -------------------------------------------------------------------------

def scene_spec(model: Morphology | str | os.PathLike, *, width: int = 640, height: int = 480,
               servo_params: Mapping[str, Mapping[str, Any]] | None = None):
    """The twin's ``MjSpec`` of ``model`` with a grid floor, sky, sun and the ``follow`` camera.

    Only visual elements are added (textures, a material, colours, a light, a camera, the
    offscreen buffer size), so the compiled model steps exactly like ``build_model``'s.
    ``servo_params``: measured servos by joint, as ``gaitbot.twin.build`` takes them (the
    render functions below pass theirs here, so a video shows the servos a run scored with).
    """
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


FRAME_PX = (16, 4096)  # the smallest and largest frame side, pixels


def _check_size(width: int, height: int) -> None:
    lo, hi = FRAME_PX
    for name, v in (("width", width), ("height", height)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
            raise RenderError(f"{name}: {v!r} pixels, expected a whole number from {lo} to {hi}")


# --- OpenGL ----------------------------------------------------------------------------

def gl_backend() -> str:
    """The OpenGL backend a render will use: ``MUJOCO_GL`` if set, else osmesa, or egl where
    the machine has no OSMesa library but has EGL's."""
    name = os.environ.get("MUJOCO_GL", "").strip().lower()
    if not name:
        absent = ctypes.util.find_library("OSMesa") is None
        name = "egl" if absent and ctypes.util.find_library("EGL") is not None else DEFAULT_GL
    if name not in GL_BACKENDS:
        raise RenderError(f"MUJOCO_GL={name!r} cannot render offscreen here; use one of {', '.join(GL_BACKENDS)}")
    return name


def _gl_context(width: int, height: int):
    backend = gl_backend()
    hint = {"osmesa": "install OSMesa (Debian: apt-get install libosmesa6), or try MUJOCO_GL=egl",
            "egl": "install EGL and a GPU driver, or use MUJOCO_GL=osmesa",
            "glfw": "run on a desktop with a display, or use MUJOCO_GL=osmesa"}[backend]
    if backend == "egl" and not os.environ.get("MUJOCO_GL", "").strip():  # chosen here: OSMesa is absent
        hint = "no OSMesa library either: install OSMesa (Debian: apt-get install libosmesa6)"
    try:
        if backend == "osmesa":
            from mujoco.osmesa import GLContext
        elif backend == "egl":
            from mujoco.egl import GLContext
        else:
            from mujoco.glfw import GLContext
        ctx = GLContext.__new__(GLContext)
        ctx._context = None  # so a context failing half-way frees quietly (its __del__ reads _context)
        ctx.__init__(width, height)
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
    ctrl, pose_s = replay_controls(morph, gait, pose_s)
    mj_model = with_damage(scene_model(morph, width=width, height=height, servo_params=servo_params), morph, damage)
    with FrameRenderer(mj_model, width=width, height=height, overlay=overlay) as fr:
        start = None
        for t, data in replay(mj_model, ctrl, pose_s=pose_s, duration_s=duration_s, frame_s=1.0 / fps):
            pos = data.qpos[0:2]
            start = pos.copy() if start is None else start
            dist = float(np.hypot(*(pos - start)))
            yield fr.render(data, text=f"{morph.name}\ntime\ndistance\t\n{t:.2f} s\n{dist:.2f} m")


def strip(model: Morphology | str | os.PathLike, gait, *, times_s: Sequence[float] | None = None,
          n: int = 6, duration_s: float | None = None, width: int = 320, height: int = 240,
          pose_s: float | None = None, damage=None, servo_params: Mapping[str, Mapping[str, Any]] | None = None) -> np.ndarray:
    """Frames at ``times_s`` (default: ``n`` evenly over one gait cycle) side by side, (height, n·width, 3).

    Times are rounded to the nearest multiple of the twin's timestep.
    """
    morph = as_morphology(model)
    ctrl, pose_s = replay_controls(morph, gait, pose_s)
    if times_s is None:
        span = duration_s if duration_s is not None else ctrl.shape[0] * pose_s
        times_s = [span * k / max(n - 1, 1) for k in range(n)] if n > 1 else [0.0]
    times = sorted(float(t) for t in times_s)
    if not times or times[0] < 0:
        raise RenderError(f"times_s: {times_s!r}, expected one or more times ≥ 0 s")
    mj_model = with_damage(scene_model(morph, width=width, height=height, servo_params=servo_params), morph, damage)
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
