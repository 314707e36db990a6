"""``gaitbot rerecord PATH…``: replay committed results under today's versions; rewrite their numbers."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("rerecord", help="replay committed results under the running versions and "
                                        "rewrite their recorded fitness and versions",
                       description="After bumping requirements.lock (a new MuJoCo, …): replay every run's "
                                   "best.json under PATH (with its config.json beside it) exactly as the "
                                   "run scored it, and rewrite only the recorded fitness, measured terms, "
                                   "versions and twin fingerprint, and any experiment summary.json there. "
                                   "The gaits themselves are kept. See docs/DEVELOPING.md, 'Upgrading the lock'.")
    p.add_argument("paths", nargs="+", metavar="PATH", help="result folders or best.json files, e.g. docs/results")
    p.add_argument("--check", action="store_true",
                   help="replay and report only; exit 1 if any recorded number would change")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gaitbot.evolve.rerecord import rerecord
    from gaitbot.evolve.versions import running_versions

    v = running_versions()
    print(f"replaying under mujoco {v['mujoco']}, numpy {v['numpy']}, gaitbot {v['gaitbot']}")

    def show(item) -> None:
        before = "none" if item.before is None else f"{item.before:.6f}"
        mark = "changed" if item.changed else "same"
        print(f"{item.path}: {before} -> {item.after:.6f} m ({mark})", flush=True)

    done = rerecord(args.paths, write=not args.check, on_gait=show)
    changed = sum(item.changed for item in done)
    if args.check:
        print(f"{changed} of {len(done)} recorded numbers would change"
              + ("; run gaitbot rerecord without --check and commit the result" if changed else ""))
        return 1 if changed else 0
    print(f"re-recorded {len(done)} gaits ({changed} changed); now update the figures quoted in "
          "README.md and docs/ from the summary files, and commit both with the lock")
    return 0
