"""``gaitbot evolve``: run the thesis's GA on a model in the twin, or resume a run."""

from __future__ import annotations

import argparse

from gaitbot.cli.view_args import add_view_args


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "evolve", help="evolve a gait with the thesis's genetic algorithm, or CMA-ES (resumable)",
        description="Evolve a gait for a model in the MuJoCo twin with the thesis's GA (15 agents, "
                    "7 elites, 8 children per generation), or with --algorithm cmaes. Writes a run folder (config.json, "
                    "history.csv, lineage.jsonl, checkpoint.json, best.json, fitness.png). "
                    "Ctrl-C (or kill -9) loses nothing: --resume DIR continues exactly.")
    p.add_argument("--model", default=None,
                   help="built-in model name or a .toml body description (default thesis-1, or with "
                        "--robot the robot file's model)")
    p.add_argument("--robot", default=None, metavar="ROBOT",
                   help="a robot file: evolve with its servos as measured (servo model bam-m1, "
                        "the robot file's kp and vin_v), or those gaitbot identify measured "
                        "([servo_params.JOINT] tables) for those joints")
    p.add_argument("--generations", type=int, default=None,
                   help="generations to evaluate in total (default 500, the thesis's; with --resume: "
                        "the run's own, a larger number extends it)")
    # Defaults are None here and filled in by run(): a flag given with --resume must be told apart
    # from one left out (see _fixed_table() and gaitbot/cli/settings.py).
    p.add_argument("--seed", type=int, default=None, help="seed of every random choice (default 0)")
    p.add_argument("--algorithm", choices=("thesis", "cmaes"), default=None,
                   help="thesis: the thesis's GA (default); cmaes: CMA-ES (package cma, population 15) over the "
                        "same grid, each angle a continuous level rounded to the grid (docs/optimizers.md)")
    p.add_argument("--fitness", choices=("distance", "forward", "walk", "robot"), default=None,
                   help="distance: planar displacement (thesis); forward: along the start heading; "
                        "walk: forward progress less posture, drift, jumping and energy penalties "
                        "(walk-v1, docs/beyond.md); robot: distance up to a trip of the robot's protections, "
                        "0 if it ends flipped (robot-v1, the --robot default; docs/hardware.md)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="simulated seconds per evaluation (default 20, the thesis's)")
    p.add_argument("--pose-s", type=float, default=None, metavar="S",
                   help="seconds per pose (default 1/3, the thesis's)")
    p.add_argument("--threads", type=int, default=None, help="simulation threads (default: one per core)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="where evaluations run: local (this machine's threads, default) or ray (a Ray "
                        "cluster; same results bit for bit; pip install 'gaitbot[ray]')")
    p.add_argument("--address", default=None, metavar="HOST:PORT",
                   help="with --backend ray: the cluster's head (e.g. 127.0.0.1:6379; default $RAY_ADDRESS, "
                        "else a private Ray on this machine)")
    p.add_argument("--reevaluate", action="store_true",
                   help="simulate every agent every generation, elites and known genomes too (the thesis's "
                        "literal loop; same results, 2–3× slower; recorded in config.json)")
    p.add_argument("--exhaustive", action="store_true",
                   help="play every world of every agent (a robot run otherwise stops an agent that cannot "
                        "reach the ranks selection keeps: same selection and best.json, docs/transfer.md)")
    p.add_argument("--plot-every", type=int, default=10, metavar="N",
                   help="redraw fitness.png every N generations (default 10; 0: never)")
    b = p.add_argument_group("past the thesis (docs/beyond.md); fixed at the start of a run")
    b.add_argument("--trials", type=int, default=None, metavar="K",
                   help="simulations per agent per generation, ranked by --rank (default 1; with --robot "
                        "6 worlds of --randomize transfer ranked by min: docs/transfer.md)")
    b.add_argument("--randomize", default=None, metavar="SPEC",
                   help="'default', 'transfer' (docs/transfer.md) or friction=LO:HI,mass=LO:HI,torque=LO:HI,speed=LO:HI,"
                        "latency=LO:HI,jitter=DEG,tilt=LO:HI (degrees); 'transfer,tilt=-3:3' adds to a preset")
    b.add_argument("--rank", choices=("mean", "q25", "min"), default=None,
                   help="how an agent's trials combine (default mean; q25: lower quartile)")
    b.add_argument("--noise", action="store_const", const=True, default=None,
                   help="each agent draws its own conditions every generation (the thesis's accident)")
    b.add_argument("--disable", action="append", default=None, metavar="JOINT",
                   help="evolve for a body whose JOINT servo is limp (repeatable)")
    b.add_argument("--lock", action="append", default=None, metavar="JOINT=ANGLE",
                   help="evolve for a body whose JOINT servo is stuck at ANGLE degrees (repeatable)")
    p.add_argument("--no-render", action="store_true",
                   help="do not render best.mp4 (or .gif) into the run folder at the end")
    p.add_argument("--strip-every", type=int, default=0, metavar="N",
                   help="every N generations, draw the generation's best agent to strips/gen-NNNN.png "
                        "(default 0: no strips)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--out", metavar="DIR", help="new run folder (default runs/MODEL-sSEED); "
                                                     "refused if it already holds anything")
    where.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its last checkpoint; the "
                                                        "run's settings are fixed (a flag given again must "
                                                        "have the recorded value), --generations may only grow")
    add_view_args(p, "the best gait so far, replayed in the twin each time it improves")
    p.set_defaults(func=run)


class Progress:
    """One live progress line on a stream: generation, best, mean, evaluations/s, ETA.

    On a terminal the line is rewritten in place; elsewhere (a log file) one line is
    printed every ``every`` generations and at the last.
    """

    def __init__(self, stream, *, every: int = 10, label: str = "") -> None:
        self.stream = stream
        self.every = every
        self.label = label
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self._busy_s = 0.0   # wall time of the generations seen, from their own stats
        self._gens = 0
        self._evals = 0
        self._open = False

    def update(self, s) -> None:
        """Take a ``gaitbot.evolve.GenerationStats``."""
        self._gens += 1
        self._evals += s.evaluations
        self._busy_s += s.generation_s
        dt = max(self._busy_s, 1e-9)
        left = s.generations - s.generation - 1
        eta = _duration(left * dt / self._gens)
        line = (f"{self.label}gen {s.generation + 1}/{s.generations}  best {s.best:.3f} m  "
                f"mean {s.mean:.3f} m  best so far {s.best_so_far:.3f} m  "
                f"{self._evals / dt:.1f} evals/s  ETA {eta}")
        if self.tty:
            self.stream.write("\r" + line.ljust(100))
            self._open = True
        elif (s.generation + 1) % self.every == 0 or left == 0 or self._gens == 1:
            self.stream.write(line + "\n")
        self.stream.flush()

    def finish(self) -> None:
        if self._open:
            self.stream.write("\n")
            self.stream.flush()
            self._open = False


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}h{m:02d}m" if h else f"{m}m{s:02d}s"


def _rec(name: str):
    """A reader of one recorded setting (``gaitbot.evolve.run.recorded_settings``)."""
    return lambda settings: settings[name]


def _model_given(text: str) -> str:
    from pathlib import Path
    return str(Path(text).resolve()) if text.endswith(".toml") else text


def _randomize_given(text: str):
    from gaitbot.twin.trials import Randomize
    r = Randomize.parse(text)
    return r.to_dict() if r.active else None


def _disabled_given(joints: list[str]) -> list[str]:
    return sorted(j.strip() for j in joints)


def _locked_given(items: list[str]) -> dict:
    from gaitbot.twin.trials import Damage
    return Damage.parse(lock=items).to_dict()["locked"]


def _robot_given(path: str):
    from gaitbot.evolve.plan import robot_world
    from gaitbot.hil.servo_params import robot_twin_servos
    from gaitbot.twin.morphology import model_name
    model, servo_params = robot_twin_servos(path)
    return {"model": model_name(model), "servo_params": servo_params, "world": robot_world(path, [])}


# The flags fixed for a run's life, and the recorded setting each must match (the library reads
# them from config.json: gaitbot.evolve.run.recorded_settings; gaitbot/cli/settings.py has the
# rule). Every other flag only says how this call runs. A new fixed flag: one more row.
def _fixed_table():
    from gaitbot.cli.settings import Fixed
    from gaitbot.world import world_text
    return (
        Fixed("--model", "model", lambda s: s["model_file"] or s["model"], _model_given),
        Fixed("--robot", "robot", lambda s: {"model": s["model"], "servo_params": s["servo_params"],
                                             "world": s["world"]}, _robot_given,
              lambda v: f"for model {v['model']} with " + (f"measured servos for {', '.join(v['servo_params'])}"
                                                           if v["servo_params"] else "the catalog's servos")
              + (f" in world {world_text(v['world'])}" if v.get("world") else "")),
        Fixed("--seed", "seed", _rec("seed")),
        Fixed("--algorithm", "algorithm", _rec("algorithm")),
        Fixed("--fitness", "fitness", _rec("fitness")),
        Fixed("--duration", "duration", _rec("duration_s")),
        Fixed("--pose-s", "pose_s", _rec("pose_s")),
        Fixed("--trials", "trials", _rec("trials")),
        Fixed("--randomize", "randomize", _rec("randomize"), _randomize_given,
              lambda v: f"with --randomize {v}" if v else "without --randomize"),
        Fixed("--rank", "rank", _rec("rank")),
        Fixed("--noise", "noise", _rec("noise"), shown=lambda v: "with --noise" if v else "without --noise"),
        Fixed("--disable", "disable", _rec("disabled"),
              _disabled_given, lambda v: "with --disable " + " --disable ".join(v) if v else "without --disable"),
        Fixed("--lock", "lock", _rec("locked"), _locked_given,
              lambda v: "with --lock " + " --lock ".join(f"{j}={a:g}" for j, a in v.items()) if v
              else "without --lock"),
    )


def _check_resume(args: argparse.Namespace, run_dir) -> bool:
    """Refuse what --resume cannot do; True when the run is already complete (nothing to do)."""
    import sys

    from gaitbot.cli.settings import check_fixed, check_grows
    from gaitbot.evolve.execute import pending_steps
    from gaitbot.evolve.run import checkpoint_generation, load_config, recorded_settings, target_generations
    from gaitbot.files import check_writable

    cfg = load_config(run_dir)
    check_fixed(_fixed_table(), args, recorded_settings(cfg))
    target = target_generations(cfg)
    check_grows("--generations", args.generations, target, "the run's target")
    check_writable(run_dir, "--resume", folder=True)
    done = checkpoint_generation(run_dir)
    if done >= max(target, args.generations or 0) and not pending_steps(run_dir, render=not args.no_render):
        print(f"gaitbot evolve: {run_dir} is complete ({done} of {target} generations); closing steps done, "
              f"nothing to do. Extend it with: gaitbot evolve --resume {run_dir} --generations N (N > {target})",
              file=sys.stderr)
        return True
    return False


def _on_generation(args: argparse.Namespace, run_dir, progress: Progress, keep_no_render: bool):
    """The per-generation callback: the progress line, a strip every --strip-every generations,
    and ``--no-render`` kept in config.json for ``--resume`` (once the run folder exists)."""
    if not args.strip_every and not keep_no_render:
        return progress.update

    def on_generation(s) -> None:
        import sys

        from gaitbot.errors import GaitbotError
        from gaitbot.evolve import twin_backend
        from gaitbot.evolve.run import record_choice
        if keep_no_render:
            record_choice(run_dir, "render", False)
        progress.update(s)
        if args.strip_every and (s.generation + 1) % args.strip_every == 0:
            try:
                twin_backend.render_generation_strip(run_dir, s.generation)
            except GaitbotError as exc:
                print(f"\ngaitbot evolve: no strip ({exc})", file=sys.stderr)
    return on_generation


def _new_run(args: argparse.Namespace):
    """(plan, run folder, seed, search settings) of a new run from the flags; notes to stderr."""
    import sys

    from gaitbot.evolve.cmaes import CMAESConfig
    from gaitbot.evolve.plan import plan_run
    from gaitbot.files import check_writable
    plan = plan_run(model=args.model, robot=args.robot, fitness=args.fitness, duration_s=args.duration,
                    pose_s=args.pose_s, trials=args.trials, randomize=args.randomize, rank=args.rank,
                    noise=bool(args.noise), disable=args.disable or (), lock=args.lock or ())
    for note in plan.notes:
        print(f"gaitbot evolve: {note}", file=sys.stderr)
    seed = 0 if args.seed is None else args.seed
    run_dir = check_writable(args.out or f"runs/{plan.model_tag}-s{seed}", "--out", folder=True)
    return plan, run_dir, seed, (CMAESConfig() if args.algorithm == "cmaes" else None)  # None: the thesis GA


def run(args: argparse.Namespace) -> int:
    import signal
    import sys
    from pathlib import Path

    from gaitbot.cli.settings import at_least, at_most
    from gaitbot.evolve import backends
    from gaitbot.evolve.execute import execute
    from gaitbot.evolve.run import MAX_GENERATIONS, load_config

    at_least("--generations", args.generations, 1)
    at_most("--generations", args.generations, MAX_GENERATIONS, "a generation takes about a second")
    at_least("--threads", args.threads, 1, "one per core")
    at_least("--plot-every", args.plot_every, 0)
    at_least("--strip-every", args.strip_every, 0)
    from gaitbot.view.stream import target_from_args

    view = target_from_args(args)  # --record checked writable before any work
    if args.resume:
        run_dir, plan, seed, search = Path(args.resume), None, 0, None
        if not args.no_render:  # a run started with --no-render keeps it
            args.no_render = load_config(run_dir).get("choices", {}).get("render") is False
        if _check_resume(args, run_dir):
            return 0
    else:
        plan, run_dir, seed, search = _new_run(args)
    asked_no_render = args.no_render
    _check_pictures(args)
    stop = {"asked": False}

    def on_sigint(signum, frame):  # first Ctrl-C: finish this generation's checkpoint, then stop
        if stop["asked"]:
            raise KeyboardInterrupt
        stop["asked"] = True
        print("\ngaitbot evolve: stopping after this generation's checkpoint (Ctrl-C again to stop now)",
              file=sys.stderr)

    backend = backends.get_backend(args.backend, address=args.address)  # an unreachable cluster fails here
    progress = Progress(sys.stderr)
    on_generation = _on_generation(args, run_dir, progress, asked_no_render)
    best_view = None
    if view.active:  # the best so far replayed as it improves (docs/view.md)
        from gaitbot.view.commands import BestSoFar
        best_view = BestSoFar(view, run_dir)
        on_generation = best_view.after(on_generation)
    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        outcome = execute(plan, out=None if args.resume else run_dir, resume=args.resume, backend=backend,
                          seed=seed, generations=args.generations, search=search, nthread=args.threads,
                          on_generation=on_generation,
                          should_stop=lambda: stop["asked"], plot_every=args.plot_every,
                          reevaluate=args.reevaluate or None, exhaustive=args.exhaustive or None,
                          render=not args.no_render,
                          on_step=lambda text: (progress.finish(), print(text, file=sys.stderr)))
    except KeyboardInterrupt:
        progress.finish()
        print(f"gaitbot evolve: interrupted; the last checkpoint (and every closing step done) is intact. "
              f"Resume with: gaitbot evolve --resume {run_dir}", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGINT, previous)
        backend.close()
        if best_view is not None:
            best_view.close()
    progress.finish()
    return _report(outcome, args.robot)


def _check_pictures(args: argparse.Namespace) -> None:
    """Strips and the video need a renderer: without one, say so in one line, once, and run on
    without them (``--strip-every 0 --no-render``)."""
    import sys

    if args.strip_every or not args.no_render:
        from gaitbot.twin.render import gl_problem
        problem = gl_problem()
        if problem:
            print(f"gaitbot evolve: no pictures ({problem}); the run goes on without them", file=sys.stderr)
            args.strip_every, args.no_render = 0, True


def _report(outcome, robot: str | None) -> int:
    """The run's last lines: how it ended and what best.json holds (generations counted from 1, as
    every line gaitbot prints; the files keep their 0-based ``generation``)."""
    import sys

    result, ending, run_dir, n = outcome.result, outcome.ending, outcome.run_dir, outcome.generations
    if ending is None:
        print(f"gaitbot evolve: stopped after generation {result.generations_done} of {result.generations}, "
              f"checkpoint saved. Resume with: gaitbot evolve --resume {run_dir}", file=sys.stderr)
        return 130
    h, r, best = ending.held_out, ending.transfer, run_dir / "best.json"
    where = f"generation {outcome.best_generation + 1} of {n}"
    if not h:
        print(f"best fitness {outcome.best_fitness:.4f} m ({where}) -> {best}")
    else:
        if result is not None:
            print(f"best in the training worlds: {result.best_fitness:.4f} m (generation "
                  f"{result.best_generation + 1} of {n}); best.json is chosen on held-out worlds:")
        print(f"best.json: the gait of {where} (the GA's number {h['ga_rank_of_choice']} of {h['candidates']} "
              f"candidates, {outcome.best_fitness:.4f} m in its training worlds), 10th percentile "
              f"{h['p10_m']:.3f} m on {h['worlds']} held-out worlds, nominal {h['nominal_m']:.3f} m -> {best}")
    if r is not None:
        from gaitbot.gait_transfer import summary_text
        print(f"transfer ({r['suite']}): {summary_text(r['summary'], len(r['samples']))} -> "
              f"{run_dir / 'transfer.json'}")
    if ending.video is not None:
        print(f"video: {ending.video}")
    elif ending.video_problem:
        print(f"gaitbot evolve: no video ({ending.video_problem}); the run is complete", file=sys.stderr)
    print(f"run folder: {run_dir}  (history.csv, lineage.jsonl, fitness.png)")
    print(f"next: gaitbot report {run_dir}, then gaitbot deploy {best} --robot {robot or 'ROBOT.robot.toml'} "
          "--dry-run")
    return 0
