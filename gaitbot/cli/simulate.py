"""``gaitbot simulate GAIT.json``: play a saved gait in the twin; print its fitness and upright flag."""

from __future__ import annotations

import argparse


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
    p.add_argument("--json", action="store_true", help="print the full result as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import json

    from gaitbot.evolve.replay import replay

    damage = None
    if args.disable is not None or args.lock is not None:
        from gaitbot.twin.trials import Damage
        damage = Damage.parse(disable=args.disable or (), lock=args.lock or ())
    r = replay(args.gait, model=args.model, duration_s=args.duration, fitness=args.fitness, damage=damage)
    row = r.row
    if args.json:
        print(json.dumps({"gait": str(args.gait), "model": r.model, "exact": r.exact, "how": r.how,
                          "version_note": r.version_note, **row}))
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
    return 0
