"""``gaitbot simulate GAIT.json``: play a saved gait in the twin; print its fitness and upright flag."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="play a gait file in the MuJoCo twin and print its fitness",
                       description="Play a gait file on its model in the twin (the same evaluation the "
                                   "GA uses) and print the fitness and whether it ended upright.")
    p.add_argument("gait", help="a gait file (gaitbot.gait/1 JSON)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="simulated seconds (default: the gait file's provenance.duration_s, else 20, the thesis)")
    p.add_argument("--fitness", choices=("distance", "forward"), default=None,
                   help="distance: planar displacement (thesis); forward: along the start heading "
                        "(default: the gait file's provenance.fitness, else distance)")
    p.add_argument("--model", help="evaluate on this model (built-in name or .toml) instead of the "
                                   "gait file's model")
    p.add_argument("--json", action="store_true", help="print the full result as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import json

    from gaitbot.gait import Gait
    from gaitbot.twin.evaluate import evaluate
    from gaitbot.twin.morphology import list_models, load_model

    gait = Gait.load(args.gait)
    model = args.model or gait.model
    if args.model is None and model not in list_models() and gait.provenance.get("model_file"):
        model = gait.provenance["model_file"]  # a gait evolved for a body described in a .toml file
    morph = load_model(model)
    # Replay a gait the way it was scored: a run's best.json records its settings.
    if args.duration is None:
        args.duration = float(gait.provenance.get("duration_s", 20.0))
    if args.fitness is None:
        args.fitness = str(gait.provenance.get("fitness", "distance"))
    res = evaluate(morph, [gait], duration_s=args.duration, fitness=args.fitness)
    row = res.row(0)
    if args.json:
        print(json.dumps({"gait": str(args.gait), "model": morph.name, **row}))
        return 0
    print(f"model: {morph.name}")
    print(f"fitness: {row['fitness']!r}  ({args.fitness}, m, {res.fitness_version}, {args.duration:g} s)")
    print(f"upright: {'yes' if row['upright'] else 'no'}")
    print(f"distance_m: {row['distance_m']!r}  forward_m: {row['forward_m']!r}  "
          f"min_height_m: {row['min_height_m']:.4f}")
    if not row["ok"]:
        print("warning: the simulation went unstable (MuJoCo warning); fitness set to 0")
    return 0
