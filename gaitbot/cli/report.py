"""``gaitbot report RUN``: one self-contained HTML page about a run folder."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "report", help="write one self-contained HTML page about a run (figures and video inline)",
        description="Write RUN/report.html: the run's configuration, fitness per generation, the best "
                    "gait's video (the run's best.mp4/.gif, or rendered now), its angle table as a chart, "
                    "its fitness terms and its torso height and pitch over the evaluation. Everything is "
                    "inline (base64), so the page is one file.")
    p.add_argument("run_dir", metavar="RUN", help="a run folder made by gaitbot evolve (or a gaitbot repertoire folder)")
    p.add_argument("--out", metavar="FILE", help="where to write the page (default RUN/report.html)")
    p.add_argument("--no-video", action="store_true", help="do not render a video when the run has none")
    p.add_argument("--video-s", type=float, default=10.0, metavar="S",
                   help="seconds of the best gait to render when the run has no video (default 10)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from gaitbot.errors import GaitbotError
    from gaitbot.files import check_writable
    from gaitbot.report import REPORT, write_report

    if not args.video_s > 0:
        raise GaitbotError(f"--video-s: {args.video_s:g}; need a positive number of seconds")
    if Path(args.run_dir).is_file():  # e.g. RUN/best.json: the folder is what is reported on
        raise GaitbotError(f"{args.run_dir}: a file, not a run folder; give the folder that holds it: "
                           f"gaitbot report {Path(args.run_dir).parent}")
    if args.out == "":
        raise GaitbotError("--out: empty; give a file name (default RUN/report.html when --out is left out)")
    check_writable(args.out or Path(args.run_dir) / REPORT, "--out")
    if (Path(args.run_dir) / "repertoire.json").is_file():  # a gaitbot repertoire folder
        from gaitbot.report import write_repertoire_report
        print(write_repertoire_report(args.run_dir, args.out))
        return 0
    print(f"reporting on {args.run_dir} ...", file=sys.stderr)
    path = write_report(args.run_dir, args.out, video=not args.no_video, video_s=args.video_s,
                        on_note=lambda note: print(f"note: {note}", file=sys.stderr),
                        on_step=lambda step: print(f"  {step} ...", file=sys.stderr, flush=True))
    print(path)
    return 0
