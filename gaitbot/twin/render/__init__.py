"""Pictures of a gait in the twin: a replay frame by frame, its trace, frames, videos, strips.

    from gaitbot.twin.render import render_gait, trace
    render_gait("thesis-1", gait, "gait.mp4")          # or .gif; returns the path
    tr = trace("thesis-1", gait)                       # torso height, pitch … over time

Rooms: ``tracing`` (the replay, stepped exactly as ``evaluate`` steps, and the torso's trace;
no OpenGL), ``gl`` (the scene, the offscreen OpenGL context, frames and strips) and ``media``
(videos and PNGs written atomically).
"""

from gaitbot.twin.render.gl import (
    CAMERA,
    DEFAULT_GL,
    GL_BACKENDS,
    FrameRenderer,
    frames,
    gl_backend,
    gl_problem,
    scene_model,
    scene_spec,
    strip,
)
from gaitbot.twin.render.media import (
    DEFAULT_FPS,
    DEFAULT_SIZE,
    VIDEO_SUFFIXES,
    render_gait,
    render_strip,
    write_png,
    write_video,
)
from gaitbot.twin.render.tracing import RenderError, Trace, replay, replay_controls, trace, with_damage

__all__ = ["CAMERA", "DEFAULT_GL", "GL_BACKENDS", "FrameRenderer", "frames", "gl_backend", "gl_problem",
           "scene_model", "scene_spec", "strip", "DEFAULT_FPS", "DEFAULT_SIZE", "VIDEO_SUFFIXES", "render_gait",
           "render_strip", "write_png", "write_video", "RenderError", "Trace", "replay", "replay_controls", "trace",
           "with_damage"]
