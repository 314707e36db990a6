"""``gaitbot adapt``: recover from damage by trial and error over a repertoire (IT&E's M-BOA)."""

from __future__ import annotations

import argparse

from gaitbot.cli.view_args import add_view_args


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "adapt", help="find a working gait for a damaged robot in a few trials, from a repertoire",
        description="Trial and error (Cully et al. 2015): a Gaussian process over the repertoire's behaviours, "
                    "prior = the recorded distances, picks the gait to try next; each trial plays it in the "
                    "damaged twin, or with --port on the robot itself (a deploy per trial; you type the distance "
                    "it walked). Stops when a gait reaches --alpha of the best prediction.")
    p.add_argument("--repertoire", required=True, metavar="DIR", help="a folder gaitbot repertoire made")
    p.add_argument("--model", default=None, help="the body (default: the repertoire's); must be the repertoire's")
    p.add_argument("--robot", default=None, help="a robot file: its servos as measured (its model must be the "
                                                 "repertoire's)")
    p.add_argument("--disable", action="append", default=[], metavar="JOINT", help="JOINT's servo is limp (repeatable)")
    p.add_argument("--lock", action="append", default=[], metavar="JOINT=ANGLE",
                   help="JOINT's servo is stuck at ANGLE degrees (repeatable)")
    p.add_argument("--port", default=None, metavar="PORT",
                   help="play each trial on the robot at PORT (needs --robot; the damage is the robot's own, so no "
                        "--disable/--lock); after each trial type the distance it walked, in metres")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="with --port: seconds each trial plays (default: the repertoire's evaluation time)")
    # None: the library's defaults (gaitbot.evolve.adapt.AdaptConfig), the one place they are kept
    p.add_argument("--alpha", type=float, default=None,
                   help="stop at this share of the best prediction (default: gaitbot.evolve.adapt.AdaptConfig.alpha)")
    p.add_argument("--max-trials", type=int, default=None,
                   help="give up after this many trials (default: gaitbot.evolve.adapt.AdaptConfig.max_trials)")
    p.add_argument("--threads", type=int, default=None, help="simulation threads (default: one per core)")
    p.add_argument("--out", default=None, metavar="FILE", help="write the trials as JSON to FILE")
    add_view_args(p, "every trial's gait, replayed in the twin one after another")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gaitbot.cli.settings import at_least
    from gaitbot.evolve import adapt as ad
    from gaitbot.files import check_writable

    at_least("--max-trials", args.max_trials, 1)
    out = check_writable(args.out, "--out") if args.out else None
    from gaitbot.view.stream import target_from_args
    view = target_from_args(args)  # --record checked writable before any work
    if args.port:
        from gaitbot.deploy.trial import RobotTrials
        play, rows, height_max, undamaged = _robot_trials(args)
        robot = RobotTrials(args.robot, args.port, say=lambda line: None)
    else:
        rows, height_max, play, undamaged = ad.damaged_player(args.repertoire, model=args.model, robot=args.robot,
                                                              disable=args.disable, lock=args.lock,
                                                              nthread=args.threads)

    def show(t):
        print(f"trial {t.number}: cell {t.cell} (direction {t.direction_deg:+.0f}°, lowest torso "
              f"{t.min_height_m:.3f} m) predicted {t.predicted_m:.3f} m, went {t.fitness_m:.3f} m "
              f"({t.fitness_m / undamaged:.0%} of the undamaged best)", flush=True)

    if view.active:
        from gaitbot.view.commands import Trials
        watched = Trials(view, args.repertoire, disable=args.disable, lock=args.lock, robot=args.robot)
        shown = show

        def show(t):  # noqa: F811 - the line first, then the replay
            shown(t)
            watched(t)
    given = {"alpha": args.alpha, "max_trials": args.max_trials}
    config = ad.AdaptConfig(**{k: v for k, v in given.items() if v is not None})
    if args.port:  # the port is opened once, for every trial
        with robot as trials:
            result = ad.adapt(rows, height_max, lambda genome: play(trials, genome), config=config, on_trial=show)
    else:
        result = ad.adapt(rows, height_max, play, config=config, on_trial=show)
    if view.active:
        watched.close()
    best = result.best
    print(f"stopped: {result.stopped}; best {best.fitness_m:.3f} m (trial {best.number}, "
          f"{best.fitness_m / undamaged:.0%} of the undamaged best {undamaged:.3f} m)")
    if out is not None:
        ad.write_adapt(out, result, config, repertoire=args.repertoire, disable=args.disable, lock=args.lock,
                       port=args.port, undamaged_best_m=undamaged)
    return 0


def _robot_trials(args: argparse.Namespace):
    """``--port``: each trial deploys the gait on the robot, then asks the distance it walked."""
    from gaitbot.cli.settings import at_least
    from gaitbot.deploy.trial import ask_distance
    from gaitbot.errors import GaitbotError
    from gaitbot.evolve import adapt as ad
    from gaitbot.robot import load_robot

    if not args.robot:
        raise GaitbotError("--port: give the robot file too (--robot ROBOT), so each trial knows its servos")
    if args.disable or args.lock:
        raise GaitbotError("--disable/--lock describe a damaged twin; on a real robot (--port) the damage is the "
                           "robot's own: leave them out")
    robot = load_robot(args.robot)
    rows, height_max, gait_of, undamaged, duration_s = ad.repertoire_gaits(args.repertoire, model=robot.model)
    if args.duration is not None:
        at_least("--duration", args.duration, 0.1)
        duration_s = args.duration
    print(f"adapt on {robot.name} at {args.port}: each trial plays {duration_s:g} s; put the robot on its start "
          "mark before each one", flush=True)

    def play(trials, genome: str) -> float:
        trials.play(gait_of(genome), duration_s=duration_s)
        return ask_distance("distance walked from the start mark (m): ")

    return play, rows, height_max, undamaged
