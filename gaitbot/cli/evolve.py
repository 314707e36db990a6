"""``gaitbot evolve``: run the thesis's GA on a model in the twin, or resume a run."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "evolve", help="evolve a gait with the thesis's genetic algorithm (resumable)",
        description="Evolve a gait for a model in the MuJoCo twin with the thesis's GA (15 agents, "
                    "7 elites, 8 children per generation). Writes a run folder (config.json, "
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
    p.add_argument("--seed", type=int, default=0, help="seed of every random choice (default 0)")
    p.add_argument("--fitness", choices=("distance", "forward", "walk"), default="distance",
                   help="distance: planar displacement (thesis); forward: along the start heading; "
                        "walk: forward progress less posture, drift, jumping and energy penalties "
                        "(walk-v1, docs/beyond.md)")
    p.add_argument("--duration", type=float, default=20.0, metavar="S",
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
    p.add_argument("--plot-every", type=int, default=10, metavar="N",
                   help="redraw fitness.png every N generations (default 10; 0: never)")
    b = p.add_argument_group("past the thesis (docs/beyond.md); fixed at the start of a run")
    b.add_argument("--trials", type=int, default=1, metavar="K",
                   help="simulations per agent per generation, ranked by --rank (default 1)")
    b.add_argument("--randomize", default=None, metavar="SPEC",
                   help="'default' or friction=LO:HI,mass=LO:HI,torque=LO:HI,speed=LO:HI,latency=LO:HI,jitter=DEG")
    b.add_argument("--rank", choices=("mean", "q25", "min"), default="mean",
                   help="how an agent's trials combine (default mean; q25: lower quartile)")
    b.add_argument("--noise", action="store_true",
                   help="each agent draws its own conditions every generation (the thesis's accident)")
    b.add_argument("--disable", action="append", default=[], metavar="JOINT",
                   help="evolve for a body whose JOINT servo is limp (repeatable)")
    b.add_argument("--lock", action="append", default=[], metavar="JOINT=ANGLE",
                   help="evolve for a body whose JOINT servo is stuck at ANGLE degrees (repeatable)")
    p.add_argument("--no-render", action="store_true",
                   help="do not render best.mp4 (or .gif) into the run folder at the end")
    p.add_argument("--strip-every", type=int, default=0, metavar="N",
                   help="every N generations, draw the generation's best agent to strips/gen-NNNN.png")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--out", metavar="DIR", help="new run folder (default runs/MODEL-sSEED); "
                                                     "refused if it already holds anything")
    where.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its last checkpoint")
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


def run(args: argparse.Namespace) -> int:
    import signal
    import sys
    from pathlib import Path

    from gaitbot.errors import GaitbotError
    from gaitbot.evolve import backends
    from gaitbot.gait import THESIS_POSE_S

    if args.generations is not None and args.generations < 1:
        raise GaitbotError(f"--generations: {args.generations}; need at least 1")
    if args.plot_every < 0:
        raise GaitbotError(f"--plot-every: {args.plot_every}; need 0 or more")
    if args.strip_every < 0:
        raise GaitbotError(f"--strip-every: {args.strip_every}; need 0 or more")
    beyond = {"trials": args.trials != 1, "randomize": args.randomize is not None, "rank": args.rank != "mean",
              "noise": args.noise, "disable": bool(args.disable), "lock": bool(args.lock)}
    if args.resume and args.robot:
        raise GaitbotError("--robot: fixed when a run starts; --resume continues with the run's own servos")
    servo_params = None
    if args.robot:
        from gaitbot.hil.servo_params import as_plain, load_servo_params
        from gaitbot.robot import load_robot

        robot = load_robot(args.robot)
        if args.model is None:
            src = robot.model_source or robot.model
            args.model = str(Path(args.robot).parent / src) if src.endswith(".toml") else src
        measured = as_plain(load_servo_params(args.robot, robot.joint_names))
        for joint, entry in measured.items():  # the stall torque is the joint's own servo's
            entry["servo"] = robot.joint(joint).servo
        # every other joint: its servo as measured (bam-m1) with the robot file's gain and supply
        servo_params = {js.joint: measured.get(js.joint) or js.twin_servo() for js in robot.joints}
    if args.model is None:
        args.model = "thesis-1"
    if args.resume and any(beyond.values()):
        given = ", ".join(f"--{k}" for k, v in beyond.items() if v)
        raise GaitbotError(f"{given}: fixed when a run starts; --resume continues with the run's own settings")
    from gaitbot.evolve import twin_backend
    from gaitbot.twin.trials import Damage
    damage = Damage.parse(disable=args.disable, lock=args.lock)
    stop = {"asked": False}

    def on_sigint(signum, frame):  # first Ctrl-C: finish this generation's checkpoint, then stop
        if stop["asked"]:
            raise KeyboardInterrupt
        stop["asked"] = True
        print("\ngaitbot evolve: stopping after this generation's checkpoint (Ctrl-C again to stop now)",
              file=sys.stderr)

    backend = backends.get_backend(args.backend, address=args.address)  # an unreachable cluster fails here
    progress = Progress(sys.stderr)
    on_generation = progress.update
    if args.strip_every:
        def on_generation(s, _update=progress.update):  # noqa: E306
            _update(s)
            if (s.generation + 1) % args.strip_every == 0:
                try:
                    twin_backend.render_generation_strip(run_dir, s.generation)
                except GaitbotError as exc:
                    print(f"\ngaitbot evolve: no strip ({exc})", file=sys.stderr)
    previous = signal.signal(signal.SIGINT, on_sigint)
    if args.resume:
        run_dir = Path(args.resume)
    else:
        model_tag = Path(args.model).stem if args.model.endswith(".toml") else args.model
        run_dir = Path(args.out or f"runs/{model_tag}-s{args.seed}")
    try:
        if args.resume:
            result = backends.resume(run_dir, backend=backend, generations=args.generations, nthread=args.threads,
                                     on_generation=on_generation, should_stop=lambda: stop["asked"],
                                     plot_every=args.plot_every)
        else:  # past-the-thesis settings run on either backend (ray: bit-identical to local)
            result = backends.evolve(
                args.model, out=run_dir, backend=backend, seed=args.seed,
                generations=500 if args.generations is None else args.generations,
                fitness=args.fitness, duration_s=args.duration,
                pose_s=THESIS_POSE_S if args.pose_s is None else args.pose_s, nthread=args.threads,
                on_generation=on_generation, should_stop=lambda: stop["asked"],
                plot_every=args.plot_every, trials=args.trials, randomize=args.randomize, rank=args.rank,
                noise=args.noise, damage=damage, servo_params=servo_params)
    except KeyboardInterrupt:
        progress.finish()
        print(f"gaitbot evolve: interrupted; the last checkpoint is intact. "
              f"Resume with: gaitbot evolve --resume {run_dir}", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGINT, previous)
        backend.close()
    progress.finish()
    if result.interrupted:
        print(f"gaitbot evolve: stopped after generation {result.generations_done - 1} "
              f"({result.generations_done}/{result.generations} done), checkpoint saved. "
              f"Resume with: gaitbot evolve --resume {run_dir}", file=sys.stderr)
        return 130
    print(f"best fitness {result.best_fitness:.4f} m (generation {result.best_generation}) "
          f"-> {run_dir / 'best.json'}")
    if not args.no_render:
        try:
            print(f"video: {twin_backend.render_best(run_dir)}")
        except GaitbotError as exc:
            print(f"gaitbot evolve: no video ({exc}); the run is complete", file=sys.stderr)
    print(f"run folder: {run_dir}  (history.csv, lineage.jsonl, fitness.png)")
    return 0
