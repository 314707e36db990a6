"""``gaitbot transfer GAIT.json``: how much of its distance a gait keeps in worlds near the twin."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("transfer", help="measure how much of its distance a gait keeps under "
                                        "perturbations of the world, the servos and the integrator",
                       description="Replay a gait (on the body and servos its run scored it on) under the "
                                   "versioned perturbation suite (default transfer-v2): each factor alone at both ends "
                                   "of its range, then --samples worlds with every factor drawn at once. "
                                   "Prints the distance kept (perturbed / nominal) per factor and the summary; "
                                   "writes transfer.json and transfer.png beside the gait file. The suite's "
                                   "factors and why each range is what it is: docs/transfer.md.")
    p.add_argument("gait", help="a gait file (gaitbot.gait/1), e.g. a run's best.json")
    p.add_argument("--samples", type=int, default=64, metavar="N",
                   help="joint random samples (default 64)")
    p.add_argument("--seed", type=int, default=0, help="seed of the joint samples (default 0)")
    p.add_argument("--suite", default=None, metavar="NAME",
                   help="the perturbation suite (default transfer-v2; transfer-v1: the first version, without "
                        "contact damping, deadband, backlash and sensor noise)")
    p.add_argument("--threads", type=int, default=None, help="simulation threads (default: one per core)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="where the replays run: local (this machine's threads, default) or ray (a Ray cluster; "
                        "the same figure bit for bit)")
    p.add_argument("--address", default=None, metavar="HOST:PORT",
                   help="with --backend ray: the cluster's head (default $RAY_ADDRESS, else a private Ray here)")
    p.add_argument("--robot", metavar="ROBOT", help="replay on this robot file's twin (its body, servos and "
                                                    "[world]: the suite centred on a fitted world, docs/fit.md)")
    p.add_argument("--out", metavar="DIR", help="folder for transfer.json and transfer.png "
                                                "(default: the gait file's folder)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from gaitbot.cli.settings import at_least
    from gaitbot.evolve.backends import get_backend
    from gaitbot.evolve.replay import recorded_note
    from gaitbot.evolve.transfer_record import write_transfer
    from gaitbot.files import check_writable
    from gaitbot.gait import Gait
    from gaitbot.twin.transfer import SUITE_VERSION, SUITES, TransferError, check_samples

    at_least("--threads", args.threads, 1, "one per core")
    check_samples(args.samples)
    suite = args.suite or SUITE_VERSION
    if suite not in SUITES:
        raise TransferError(f"--suite {suite}: not a suite; choose one of {', '.join(SUITES)}")
    out = check_writable(Path(args.out) if args.out else Path(args.gait).parent, "--out", folder=True)
    gait = Gait.load(args.gait)
    note = recorded_note(gait, args.gait)
    if note:
        print(f"note: {note}")
    backend = get_backend(args.backend, address=args.address)
    print(f"replaying {args.gait} under {suite} and {args.samples} joint samples ...", file=sys.stderr)
    start = "\r" if sys.stderr.isatty() else ""

    def progress(done: int, total: int) -> None:  # one line rewritten on a terminal, else a line each
        print(f"{start}  simulation {done} of {total}", end="" if start and done < total else "\n",
              file=sys.stderr, flush=True)
    try:
        r, path, fig = write_transfer(args.gait, out, samples=args.samples, seed=args.seed, nthread=args.threads,
                                      suite=suite, backend=backend, progress=progress, robot=args.robot)
    finally:
        backend.close()
    print(f"{r.suite}: nominal {r.nominal_m:.3f} m in {r.duration_s:g} s"
          f"{'' if r.nominal_upright else ' (ends fallen over)'}")
    print(f"{'factor':<12} {'low':>9} {'high':>9} {'kept low':>9} {'kept high':>9}")
    for f in r.factors:
        high = "" if f["high"] is None else f"{f['high']:g}"
        kept_high = "" if f["kept_high"] is None else f"{f['kept_high']:.2f}"
        print(f"{f['name']:<12} {f['low']:>9g} {high:>9} {f['kept_low']:>9.2f} {kept_high:>9}")
    print(r.summary_text())
    from gaitbot.cli.twin_check import protection_line
    print(protection_line(args.gait))
    print(f"wrote {path} and {fig}")
    return 0
