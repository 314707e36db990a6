"""``gaitbot export-mjcf MODEL``: write the generated MJCF, to open in MuJoCo's viewer."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export-mjcf", help="write a model's generated MJCF (for MuJoCo's viewer)",
                       description="Write the MJCF gaitbot generates for a model. Open it with "
                                   "`python -m mujoco.viewer --mjcf FILE`.")
    p.add_argument("model", help="a built-in model name (see `gaitbot models`), a .toml body file or a robot file")
    p.add_argument("--out", metavar="FILE", help="file to write (default: MODEL.xml in the current folder; "
                                                 "- for standard output)")
    p.add_argument("-o", "--output", dest="out", help=argparse.SUPPRESS)  # the old spelling, still read
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys

    from gaitbot.files import check_writable, write_text_atomic
    from gaitbot.robot import model_given
    from gaitbot.twin.build import to_mjcf
    from gaitbot.twin.morphology import load_model

    morph = load_model(model_given(args.model))
    if args.out == "-":
        sys.stdout.write(to_mjcf(morph))
        return 0
    path = write_text_atomic(check_writable(args.out or f"{morph.name}.xml", "--out"), to_mjcf(morph))
    print(f"wrote {path} ({morph.name}, {morph.n_joints} joints); view it with: "
          f"python -m mujoco.viewer --mjcf {path}")
    return 0
