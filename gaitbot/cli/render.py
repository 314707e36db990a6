"""``gaitbot render GAIT.json --out gait.mp4``: a video (or a PNG strip) of a gait in the twin."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "render", help="render a gait file in the twin to .mp4, .gif or a .png strip",
        description="Play a gait file on its model in the MuJoCo twin and draw it offscreen, the "
                    "camera following the creature over a 10 cm floor grid. .mp4 needs ffmpeg; "
                    ".gif and .png do not. OpenGL: MUJOCO_GL=osmesa (default, software) or egl.")
    p.add_argument("gait", help="a gait file (gaitbot.gait/1 JSON), e.g. a run's best.json")
    p.add_argument("--out", required=True, metavar="FILE",
                   help="FILE.mp4 or FILE.gif (a video), or FILE.png (a strip of frames)")
    p.add_argument("--duration", type=float, default=10.0, metavar="S",
                   help="simulated seconds to show (default 10)")
    p.add_argument("--fps", type=float, default=None,
                   help="frames per second (default 30 for .mp4, 20 for .gif)")
    p.add_argument("--size", default=None, metavar="WxH",
                   help="frame size in pixels (default 640x480 .mp4, 480x360 .gif, 320x240 per .png frame)")
    p.add_argument("--frames", type=int, default=None, metavar="N",
                   help=".png only (refused for a video): frames in the strip, evenly over --duration (default 6)")
    p.add_argument("--model", help="play on this model (built-in name or .toml, catalog servos) instead of the "
                                   "gait's own body (a run's best.json: its body and measured servos)")
    p.add_argument("--no-overlay", action="store_true", help="leave out the time/distance text")
    p.add_argument("--disable", action="append", default=[], metavar="JOINT",
                   help="play on a body whose JOINT servo is limp (repeatable)")
    p.add_argument("--lock", action="append", default=[], metavar="JOINT=ANGLE",
                   help="play on a body whose JOINT servo is stuck at ANGLE degrees (repeatable)")
    p.set_defaults(func=run)


def parse_size(text: str | None) -> tuple[int | None, int | None]:
    """``"640x480"`` → (640, 480); None → (None, None)."""
    from gaitbot.errors import GaitbotError
    from gaitbot.twin.render.gl import FRAME_PX

    if text is None:
        return None, None
    w, sep, h = text.lower().partition("x")
    lo, hi = FRAME_PX
    if not sep or not w.isdigit() or not h.isdigit() or not (lo <= int(w) <= hi and lo <= int(h) <= hi):
        raise GaitbotError(f"--size: {text!r}, expected WIDTHxHEIGHT in pixels, each from {lo} to {hi}, e.g. 640x480")
    return int(w), int(h)


def run(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from gaitbot.errors import GaitbotError
    from gaitbot.evolve.replay import gait_body, recorded_note
    from gaitbot.files import check_writable
    from gaitbot.gait import Gait
    from gaitbot.twin import render
    from gaitbot.twin.trials import Damage

    out = Path(args.out)
    suffix = out.suffix.lower()
    if suffix not in (".mp4", ".gif", ".png"):
        raise GaitbotError(f"--out {out}: expected a name ending in .mp4, .gif or .png")
    if not args.duration > 0:
        raise GaitbotError(f"--duration: {args.duration:g}; need a positive number of seconds")
    width, height = parse_size(args.size)
    if args.frames is not None and suffix != ".png":
        raise GaitbotError(f"--frames: only for a .png strip; --out {out} is a video (its frames: --fps, --duration)")
    if args.frames is not None and args.frames < 1:
        raise GaitbotError(f"--frames: {args.frames}; need at least 1")
    check_writable(out, "--out")
    gait = Gait.load(args.gait)
    morph, servo_params = gait_body(gait, path=args.gait, model=args.model)
    note = recorded_note(gait, args.gait)
    if note:
        print(f"note: {note}", file=sys.stderr)
    damage = Damage.parse(disable=args.disable, lock=args.lock)
    damage.check(morph)
    problem = render.gl_problem()
    if problem:
        raise GaitbotError(problem)
    print(f"rendering {args.gait} on {morph.name}, {args.duration:g} s -> {out}", file=sys.stderr)
    if suffix == ".png":
        render.render_strip(morph, gait, out, n=args.frames or 6, duration_s=args.duration,
                            width=width or 320, height=height or 240, damage=damage, servo_params=servo_params)
    else:
        tty = sys.stderr.isatty()

        def progress(done: int, total: int) -> None:
            if tty:
                sys.stderr.write(f"\rframe {done}/{total}")
                if done >= total:
                    sys.stderr.write("\n")
            elif done == total or done % 100 == 0:
                sys.stderr.write(f"frame {done}/{total}\n")
            sys.stderr.flush()

        render.render_gait(morph, gait, out, duration_s=args.duration, fps=args.fps, width=width,
                           height=height, overlay=not args.no_overlay, on_frame=progress, damage=damage,
                           servo_params=servo_params)
    print(out)
    return 0
