"""Pictures of a gait as files: videos, PNG frames and strips, each written atomically.

    render_gait("thesis-1", gait, "gait.mp4")          # or .gif; returns the path

Videos: ``.mp4`` (H.264, needs the ``ffmpeg`` program) or ``.gif`` (Pillow, no ffmpeg);
strips and single frames: ``.png``. Every file is written to a temp file beside the target
and renamed, so a crash or Ctrl-C never leaves half a video.
"""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping

import numpy as np
from PIL import Image

from gaitbot.files import give_usual_mode, write_bytes_atomic
from gaitbot.twin.morphology import Morphology
from gaitbot.twin.render.gl import frames, strip
from gaitbot.twin.render.tracing import RenderError

VIDEO_SUFFIXES = (".mp4", ".gif")
DEFAULT_FPS = {".mp4": 30.0, ".gif": 20.0}
DEFAULT_SIZE = {".mp4": (640, 480), ".gif": (480, 360), ".png": (320, 240)}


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


def render_strip(model: Morphology | str | os.PathLike, gait, out: str | os.PathLike, **kw) -> Path:
    """``strip`` written as a PNG; returns the path."""
    return write_png(strip(model, gait, **kw), out)
