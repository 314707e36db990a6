"""What recording costs (issue 30): ``simulate`` with and without ``--record``, and deploy's pose-switch
timing with and without the recorder.

Run: ``.venv/bin/python benchmarks/bench_view.py [--repeats 3] [--switches 200]``

1. ``gaitbot simulate GAIT`` and ``gaitbot simulate GAIT --record F.rrd`` as a user runs them
   (whole commands, fresh processes, alternated), a 20 s thesis-1 gait: median wall seconds
   and their ratio. The goal: under 2×.
2. Deploy's switch timing against ``gaitbot emulate --servo xl430-w250:1-8`` on a pty (the
   setup of ``bench_deploy.py``, telemetry on), alternated with and without the recorder
   (``gaitbot.view.recorder.DeployRecorder``: its logging process, the twin's ghost, every
   row piped): p50 / p99 / max timing error over ``--switches`` switches at tempo 4 (a switch
   every 83 ms), and the rows the recording holds against telemetry's. The goal: p99 < 2 ms
   with the recorder, and no worse than without it.

The machine is shared (2 cores); numbers are noisy. Quote medians.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_deploy import start_emulator  # noqa: E402

from gaitbot.deploy import plan, play  # noqa: E402
from gaitbot.deploy.telemetry import TelemetryWriter  # noqa: E402
from gaitbot.gait import Gait  # noqa: E402
from gaitbot.robot import load_robot_and_calibration  # noqa: E402
from gaitbot.servo.bus import open_bus  # noqa: E402
from gaitbot.view.recorder import DeployRecorder  # noqa: E402
from gaitbot.view.stream import Target  # noqa: E402

GAIT = ROOT / "docs/results/thesis/thesis-1/seed0/best.json"
ROBOT = ROOT / "calibration/thesis-1-xl430.robot.toml"


def simulate_s(record: Path | None) -> tuple[float, float]:
    """(wall s, CPU s of the command and its children) of one ``gaitbot simulate``."""
    import resource

    cmd = [sys.executable, "-m", "gaitbot", "simulate", str(GAIT)] + (["--record", str(record)] if record else [])
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def deploy_timing(path: str, *, record: Path | None, switches: int, tempo: float = 4.0) -> dict:
    cal = load_robot_and_calibration(ROBOT)
    gait = Gait.load(GAIT)
    p = plan(gait, cal, tempo=tempo, duration_s=switches * gait.pose_s / tempo - 1e-6)
    rec = None
    if record is not None:
        rec = DeployRecorder(Target(record=record), gait_path=GAIT, robot_path=ROBOT, schedule=p.schedule,
                             joints=cal.robot.joint_names)
    with open_bus(path, protocol=cal.robot.protocol, baud=cal.robot.baud, servos=cal.robot.servos) as bus:
        with tempfile.TemporaryDirectory() as tmp:
            with TelemetryWriter(Path(tmp) / "t.csv", cal.robot.joint_names,
                                 on_row=rec.row if rec else None) as tw:
                res = play(p, bus, telemetry=tw, ramp_speed_deg_s=2000.0, ramp_min_s=0.1, realtime=True)
    dropped = rec.finish(res) if rec else 0
    assert res.ok, (res.reason, res.message)
    e = res.switch_errors_s * 1000
    return {"p50": float(np.percentile(e, 50)), "p99": float(np.percentile(e, 99)), "max": float(e.max()),
            "rows": res.telemetry_rows, "recorded": (rec.rows if rec else 0), "dropped": dropped}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--switches", type=int, default=200)
    ap.add_argument("--skip-simulate", action="store_true")
    ap.add_argument("--skip-deploy", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rrd = Path(tmp) / "r.rrd"
        if not args.skip_simulate:
            plain, rec = [], []
            simulate_s(None)  # warm the file cache
            for _ in range(args.repeats):
                plain.append(simulate_s(None))
                rec.append(simulate_s(rrd))
            for i, what in ((0, "wall"), (1, "CPU")):
                a, b = statistics.median(x[i] for x in plain), statistics.median(x[i] for x in rec)
                print(f"simulate 20 s, {what}: {a:.2f} s, with --record {b:.2f} s (median of {args.repeats}); "
                      f"ratio {b / a:.2f}× (runs: {[round(x[i], 2) for x in plain]} / {[round(x[i], 2) for x in rec]})",
                      flush=True)
        if args.skip_deploy:
            return
        proc, path = start_emulator(realtime=True)
        try:
            rows = {"off": [], "on": []}
            for _ in range(args.repeats):
                rows["off"].append(deploy_timing(path, record=None, switches=args.switches))
                rows["on"].append(deploy_timing(path, record=rrd, switches=args.switches))
        finally:
            proc.terminate()
            proc.wait()
        for k, label in (("off", "without the recorder"), ("on", "with the recorder")):
            r = rows[k]
            med = {m: statistics.median(x[m] for x in r) for m in ("p50", "p99", "max")}
            extra = ""
            if k == "on":
                share = min(x["recorded"] / max(1, x["rows"]) for x in r)
                extra = f"; rows recorded / telemetry rows ≥ {share:.1%}, dropped {sum(x['dropped'] for x in r)}"
            print(f"deploy {args.switches} switches at tempo 4, {label}: timing error p50 {med['p50']:.3f} ms, "
                  f"p99 {med['p99']:.3f} ms, max {med['max']:.3f} ms (median of {args.repeats}; p99 runs "
                  f"{[round(x['p99'], 3) for x in r]}){extra}", flush=True)


if __name__ == "__main__":
    main()
