"""``gaitbot simulate GAIT.json``: play a saved gait in the twin; print its fitness and upright flag."""

from __future__ import annotations

import argparse

from gaitbot.cli.view_args import add_view_args


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="play a gait file in the MuJoCo twin and print its fitness",
                       description="Play a gait file on its model in the twin (the same evaluation the "
                                   "GA uses) and print the fitness and whether it ended upright. A run's "
                                   "best.json is replayed the way the run scored it (its fitness kind, "
                                   "trials, randomized conditions, rank and damage), to the same number.")
    p.add_argument("gait", help="a gait file (gaitbot.gait/1 JSON)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="simulated seconds (default: the gait file's provenance.duration_s, else 20, the thesis)")
    p.add_argument("--fitness", choices=("distance", "forward", "walk", "robot"), default=None,
                   help="distance: planar displacement (thesis); forward: along the start heading; "
                        "walk: walk-v1 (docs/beyond.md) (default: the gait file's provenance.fitness, "
                        "else distance)")
    p.add_argument("--model", help="evaluate on this model (built-in name or .toml) instead of the "
                                   "gait file's model")
    p.add_argument("--disable", action="append", default=None, metavar="JOINT",
                   help="play on a body whose JOINT servo is limp (repeatable; replaces the run's damage)")
    p.add_argument("--lock", action="append", default=None, metavar="JOINT=ANGLE",
                   help="play on a body whose JOINT servo is stuck at ANGLE degrees (repeatable; "
                        "replaces the run's damage)")
    p.add_argument("--robot", metavar="ROBOT",
                   help="play GAIT once in this robot file's twin (its servos, its [world], e.g. a fitted one from "
                        "gaitbot fit-twin) as gaitbot deploy --duration plays it (ramp, switches, stand, torque off); "
                        "distance_m is how far the robot would go (what gaitbot emulate reports, a tape measures)")
    p.add_argument("--json", action="store_true", help="print the full result as JSON")
    add_view_args(p, "the replay (bodies in 3D, joint angles, the torso's trace)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gaitbot.view.stream import target_from_args

    target = target_from_args(args)  # --record checked writable before any work
    if args.robot:
        if target.active:
            from gaitbot.errors import GaitbotError
            raise GaitbotError("--record/--view: not with --robot yet; record the twin's replay without --robot, "
                               "or the deploy itself (gaitbot deploy --record over gaitbot emulate --robot R)")
        return _on_robot(args)
    recording = None
    if target.active:  # started first: it imports Rerun while this one imports the twin and scores (docs/view.md)
        from gaitbot.view.commands import Background
        recording = Background(target)
    try:
        return _scored(args, recording)
    except BaseException:
        if recording is not None:
            recording.cancel()
        raise


def _scored(args: argparse.Namespace, recording) -> int:
    """Score the gait and print it; with ``recording``, hand it the replay and wait for its file last."""
    import json

    from gaitbot.evolve.replay import replay

    damage = None
    if args.disable is not None or args.lock is not None:
        from gaitbot.twin.trials import Damage
        damage = Damage.parse(disable=args.disable or (), lock=args.lock or ())
    r = replay(args.gait, model=args.model, duration_s=args.duration, fitness=args.fitness, damage=damage)
    if recording is not None:  # sent from a thread: the pipe may fill before the logging process reads
        from gaitbot.view.commands import simulation_replay
        recording.send(*simulation_replay(args.gait, model=args.model, duration_s=args.duration, damage=damage))
    row = r.row
    if args.json:
        print(json.dumps({"gait": str(args.gait), "model": r.model, "exact": r.exact, "how": r.how,
                          "version_note": r.version_note, **row}))
        if recording is not None:
            recording.wait()
        return 0
    if r.version_note:
        print(f"note: {r.version_note}")
    if r.note:
        print(f"note: {r.note}")
    print(f"model: {r.model}")
    print(f"fitness: {row['fitness']!r}  ({r.fitness}, m, {r.fitness_version}, {r.duration_s:g} s{r.how_text})")
    if r.recorded_fitness is not None and r.recorded_fitness != row["fitness"]:
        print(f"recorded: {r.recorded_fitness!r}  (the gait file's fitness)")
    print(f"upright: {'yes' if row['upright'] else 'no'}")
    if args.model is None:  # the robot's protections on the body the run scored it on (docs/hardware.md)
        from gaitbot.cli.twin_check import protection_line
        print(protection_line(args.gait))
    print(f"distance_m: {row['distance_m']!r}  forward_m: {row['forward_m']!r}  "
          f"min_height_m: {row['min_height_m']:.4f}")
    if not row["ok"]:
        print("warning: the simulation went unstable (MuJoCo warning); fitness set to 0")
    if recording is not None:
        recording.wait()
    return 0


def _on_robot(args: argparse.Namespace) -> int:
    """``--robot``: the gait as a deploy plays it, in the robot's twin (``gaitbot.hil.play``)."""
    import json

    from gaitbot.errors import GaitbotError
    from gaitbot.gait import Gait
    from gaitbot.hil.play import play_deploy
    from gaitbot.hil.servo_params import load_servo_params
    from gaitbot.robot import load_robot_and_calibration
    from gaitbot.world import world_text

    given = [f for f, on in (("--model", args.model), ("--fitness", args.fitness),
                             ("--disable", args.disable), ("--lock", args.lock)) if on]
    if given:
        raise GaitbotError(f"{given[0]} and --robot: give one; --robot plays the gait on the robot file's twin")
    gait = Gait.load(args.gait)
    cal = load_robot_and_calibration(args.robot)
    duration = args.duration if args.duration is not None else float(gait.provenance.get("duration_s", 20.0))
    if not duration > 0:
        raise GaitbotError(f"--duration: {duration!r}; expected seconds > 0")
    params = load_servo_params(args.robot, cal.robot.joint_names)
    played = play_deploy(cal, gait, duration_s=duration, servo_params=params)
    world = world_text(cal.robot.world)
    if args.json:
        print(json.dumps({"gait": str(args.gait), "robot": str(args.robot), "model": cal.robot.model,
                          "world": dict(cal.robot.world), "duration_s": duration,
                          "distance_m": played.travelled_m, "upright": played.upright}))
        return 0
    print(f"model: {cal.robot.model}  robot: {cal.robot.name}  world: {world}")
    print(f"played as gaitbot deploy --duration {duration:g} plays it (ramp in, {duration:g} s, stand, torque off)")
    print(f"upright: {'yes' if played.upright else 'no'}")
    print(f"distance_m: {played.travelled_m!r}")
    return 0
