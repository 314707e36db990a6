"""``gaitbot repertoire``: a MAP-Elites archive of gaits (pyribs), resumable."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "repertoire", help="build a MAP-Elites repertoire of gaits (for gaitbot adapt; resumable)",
        description="Fill a grid of gait behaviours (direction of displacement × lowest torso height) with "
                    "the farthest gait of each cell, by MAP-Elites (pyribs). Writes DIR/repertoire.json, "
                    "state.json, archive.csv, elites/*.json (gait files) and archive.png. Ctrl-C or kill -9 "
                    "loses nothing: --resume DIR continues exactly (docs/optimizers.md).")
    p.add_argument("--model", default=None, help="built-in model name or a .toml body (default thesis-2, or "
                                                 "with --robot the robot file's model)")
    p.add_argument("--robot", default=None, help="a robot file: its servos as measured (as gaitbot evolve --robot)")
    # defaults None, filled in by run(): a flag given with --resume must be told apart (cli/settings.py)
    p.add_argument("--evaluations", type=int, default=None, help="gaits to play in all (default 3000)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="simulated seconds per gait (default 5; adapt plays the same)")
    p.add_argument("--seed", type=int, default=None, help="seed of every random choice (default 0)")
    p.add_argument("--threads", type=int, default=None, help="simulation threads (default: one per core)")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--out", metavar="DIR", help="new repertoire folder")
    where.add_argument("--resume", metavar="DIR", help="continue the repertoire in DIR (its settings are fixed)")
    p.set_defaults(func=run)


def _fixed_table():
    from gaitbot.cli.settings import Fixed
    return (Fixed("--model", "model", lambda m: m["evaluation"].get("model_file") or m["evaluation"]["model"]),
            Fixed("--evaluations", "evaluations", lambda m: m["settings"]["evaluations"]),
            Fixed("--duration", "duration", lambda m: m["evaluation"]["duration_s"]),
            Fixed("--seed", "seed", lambda m: m["seed"]))


def run(args: argparse.Namespace) -> int:
    import signal
    import sys
    from pathlib import Path

    from gaitbot.cli.settings import at_least
    from gaitbot.evolve import repertoire as rep
    from gaitbot.files import check_writable

    at_least("--evaluations", args.evaluations, 1)
    at_least("--threads", args.threads, 1, "one per core")
    if args.resume:
        from gaitbot.cli.settings import check_fixed
        from gaitbot.errors import GaitbotError
        folder = check_writable(args.resume, "--resume", folder=True)
        check_fixed(_fixed_table(), args, rep.load_meta(folder), what="repertoire")
        if args.robot:
            raise GaitbotError("--robot: a repertoire's body is fixed when it starts; leave --robot out with --resume")
    else:
        folder = check_writable(args.out, "--out", folder=True)
        servo_params, model = None, args.model or "thesis-2"
        if args.robot:
            from gaitbot.cli.evolve import robot_servos
            model, servo_params = robot_servos(args.robot)
        config = rep.RepertoireConfig(evaluations=3000 if args.evaluations is None else args.evaluations)
        rep.create(folder, model, seed=args.seed or 0, config=config, nthread=args.threads,
                   duration_s=5.0 if args.duration is None else args.duration, servo_params=servo_params)
    stop = {"asked": False}

    def on_sigint(signum, frame):
        if stop["asked"]:
            raise KeyboardInterrupt
        stop["asked"] = True

    def show(done, total, best, elites):
        print(f"batch {done}/{total}  best {best:.3f} m  elites {elites}", file=sys.stderr, flush=True)

    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        me = rep.run(folder, nthread=args.threads, on_iteration=show, should_stop=lambda: stop["asked"])
    except KeyboardInterrupt:
        print(f"gaitbot repertoire: interrupted; the last checkpoint is intact. Resume with: "
              f"gaitbot repertoire --resume {folder}", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGINT, previous)
    if stop["asked"]:
        print(f"gaitbot repertoire: stopped, checkpoint saved. Resume with: gaitbot repertoire --resume {folder}",
              file=sys.stderr)
        return 130
    print(f"{me.archive.stats.num_elites} elites, best {me.archive.stats.obj_max:.3f} m -> "
          f"{Path(folder) / rep.ARCHIVE}, {Path(folder) / rep.HEATMAP}")
    return 0
