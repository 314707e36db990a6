"""``gaitbot experiment thesis``: the thesis's models 1–3 over several seeds, one figure."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "experiment", help="reproduce the thesis experiment: thesis-1/2/3 × seeds, one figure",
        description="Evolve thesis-1, thesis-2 and thesis-3 with the thesis's GA over several seeds "
                    "(one ordinary run folder each, seed-major order), then draw experiment.png "
                    "(best distance so far per generation, one line per model, the spread over seeds) "
                    "and write summary.json with the ranking. Resumable like gaitbot evolve.")
    p.add_argument("name", choices=("thesis",), help="the experiment (only: thesis)")
    p.add_argument("--generations", type=int, default=None,
                   help="generations per run (default 500; with --resume: a larger number extends every run)")
    p.add_argument("--seeds", type=int, default=None,
                   help="seeds 0..N-1 per model (default 3); with --resume, grow the experiment to N seeds")
    # Defaults None, filled in by run(): with --resume a given flag must match the design (FIXED)
    p.add_argument("--models", default=None,
                   help="comma-separated models (default thesis-1,thesis-2,thesis-3)")
    p.add_argument("--fitness", choices=("distance", "forward"), default=None, help="(default distance)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="simulated seconds per evaluation (default 20)")
    p.add_argument("--threads", type=int, default=None, help="simulation threads (default: one per core)")
    p.add_argument("--reevaluate", action="store_true",
                   help="with --out: simulate every agent every generation, known scores too (the thesis's "
                        "literal loop; same results, 2–3× slower)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="where runs go: local (one after another here, default) or ray (each run a Ray task on "
                        "a cluster; same results bit for bit; pip install 'gaitbot[ray]')")
    p.add_argument("--address", default=None, metavar="HOST:PORT",
                   help="with --backend ray: the cluster's head (e.g. 127.0.0.1:6379; default $RAY_ADDRESS, "
                        "else a private Ray on this machine)")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--out", metavar="DIR", help="new experiment folder (refused if not empty)")
    where.add_argument("--resume", metavar="DIR", help="continue the experiment in DIR (its design is fixed: "
                                                        "--generations and --seeds may only grow)")
    where.add_argument("--summarize", metavar="DIR", help="only redraw the figure and summary of DIR")
    p.add_argument("--at", type=int, default=None, metavar="N",
                   help="with --summarize: compare the models after N generations (default: the design's, "
                        "or the most that every model has reached)")
    p.set_defaults(func=run)


def _models(text: str) -> list[str]:
    return [m.strip() for m in text.split(",") if m.strip()]


def _fixed_table():
    """The design's fixed flags and where experiment.json records them (gaitbot/cli/settings.py)."""
    from gaitbot.cli.settings import Fixed
    return (
        Fixed("--models", "models", lambda d: d["models"], _models),
        Fixed("--fitness", "fitness", lambda d: d["fitness"]),
        Fixed("--duration", "duration", lambda d: d["duration_s"]),
    )


def run(args: argparse.Namespace) -> int:
    import sys

    from gaitbot.evolve import experiment

    if args.summarize:
        _print_summary(experiment.summarize(args.summarize, at=args.at))
        return 0
    out = _checked_out(args)
    from gaitbot.evolve import backends
    from gaitbot.evolve.ga import THESIS_GENERATIONS

    backend = backends.get_backend(args.backend, address=args.address)  # an unreachable cluster fails here,
    if args.out:                                                          # before a folder is made
        experiment.plan(args.out, models=_models(args.models or ",".join(experiment.THESIS_MODELS)),
                        seeds=range(3 if args.seeds is None else args.seeds),
                        generations=THESIS_GENERATIONS if args.generations is None else args.generations,
                        fitness=args.fitness or "distance", duration_s=20.0 if args.duration is None else args.duration,
                        reevaluate=args.reevaluate)
    if not _sweep(args, backend, out):
        print(f"gaitbot experiment: interrupted; every run's last checkpoint is intact. "
              f"Resume with: gaitbot experiment thesis --resume {out}", file=sys.stderr)
        return 130
    _print_summary(experiment.summarize(out))
    print(f"figure: {out}/experiment.png  summary: {out}/summary.json")
    return 0


def _checked_out(args: argparse.Namespace) -> str:
    """The experiment folder, after every flag is checked (and, resuming, held to the recorded design)."""
    from gaitbot.cli.settings import at_least, check_fixed, check_grows
    from gaitbot.errors import GaitbotError
    from gaitbot.evolve import experiment
    from gaitbot.files import check_writable

    if args.at is not None:
        raise GaitbotError("--at: only with --summarize DIR (it picks the generation the summary compares)")
    at_least("--generations", args.generations, 1)
    from gaitbot.cli.settings import at_most
    from gaitbot.evolve.run import MAX_GENERATIONS
    at_most("--generations", args.generations, MAX_GENERATIONS, "a generation takes about a second")
    at_least("--seeds", args.seeds, 1)
    at_least("--threads", args.threads, 1, "one per core")
    out = args.resume or args.out
    if args.resume:
        design = experiment.load_design(args.resume)
        check_fixed(_fixed_table(), args, design, what="experiment")
        check_grows("--generations", args.generations, int(design["generations"]), "the experiment's target")
    if args.reevaluate and not args.out:
        raise GaitbotError("--reevaluate: fixed when an experiment starts; give it with --out")
    check_writable(out, "--resume" if args.resume else "--out", folder=True)
    return out


def _sweep(args: argparse.Namespace, backend, out: str) -> bool:
    """Run (or resume) every run of the experiment in ``out`` with progress on stderr; Ctrl-C
    stops after the running generations' checkpoints. True when every run is complete."""
    import signal
    import sys

    from gaitbot.cli.evolve import Progress

    stop = {"asked": False}

    def on_sigint(signum, frame):
        if stop["asked"]:
            raise KeyboardInterrupt
        stop["asked"] = True
        print("\ngaitbot experiment: stopping after this generation's checkpoint", file=sys.stderr)

    bars: dict = {}

    def on_generation(model, seed, stats):
        key = (model, seed)
        if key not in bars:
            for bar in bars.values():
                bar.finish()
            bars[key] = Progress(sys.stderr, every=25, label=f"{model} seed {seed}: ")
        bars[key].update(stats)

    def on_run_done(info):
        print(f"{info['model']} seed {info['seed']}: {'stopped' if info['interrupted'] else 'done'} at "
              f"{info['generations_done']} generations", file=sys.stderr)

    def on_progress(runs_done, runs, gens_done, gens):
        print(f"runs done {runs_done}/{runs}, generations {gens_done}/{gens}", file=sys.stderr)

    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        return backend.run_experiment(out, generations=args.generations if args.resume else None,
                                      seeds=args.seeds if args.resume else None, nthread=args.threads,
                                      should_stop=lambda: stop["asked"], on_generation=on_generation,
                                      on_run_done=on_run_done, on_progress=on_progress)
    except KeyboardInterrupt:
        return False
    finally:
        signal.signal(signal.SIGINT, previous)
        backend.close()
        for bar in bars.values():
            bar.finish()


def _print_summary(summary: dict) -> None:
    for model, m in summary["models"].items():
        print(f"{model}: best {summary['design']['fitness']} after {summary['generations_compared']} generations over "
              f"{len(m['seeds'])} seed(s): median {m['median']:.3f} m, min {m['min']:.3f}, max {m['max']:.3f}")
    print("ranking (by median): " + " > ".join(summary["ranking_by_median"])
          + "   thesis: " + " > ".join(summary["thesis_ranking"]))
    for pair in summary.get("pairwise", []):
        p = "n/a" if pair["p_value"] is None else f"{pair['p_value']:.3f}"
        print(f"  {pair['ahead']} vs {pair['behind']}: further in {pair['share_of_seed_pairs_won']:.0%} of seed pairs, "
              f"exact permutation p = {p}")
