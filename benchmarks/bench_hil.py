"""Benchmark: the twin on the bus against the twin alone.

For each built-in thesis robot (XL430 example files) and its fixture gait (tests/hil/data),
play ``DURATION_S`` of walking

* baseline: ``gaitbot.twin.evaluate`` (one gait, one thread): the twin alone;
* ``gaitbot deploy`` over a pty to ``python -m gaitbot.hil ROBOT --faster`` (lockstep
  virtual clock, telemetry at 50 Hz): the whole bus path, ramp and safe stop included;

and print wall times (median of ``REPEATS``), the ratio bus / twin, the simulated seconds per
wall second of the bus path, and the two displacements with their gap (see
``gaitbot.hil.agreement``). The machine is shared: the times are noisy, the distances are not
(lockstep is deterministic).

    .venv/bin/python benchmarks/bench_hil.py
"""

from __future__ import annotations

import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gaitbot.deploy.session import deploy, prepare
from gaitbot.gait import Gait
from gaitbot.hil.agreement import agreement
from gaitbot.hil.clock import Lockstep, SharedClock
from gaitbot.hil.twin_servos import displacement_between, read_trace
from gaitbot.twin import evaluate

REPO = Path(__file__).resolve().parents[1]
DURATION_S = 6.0
REPEATS = 3


def bus_run(robot: Path, gait: Path, tmp: Path) -> tuple[float, np.ndarray, float]:
    """(wall s, displacement (2,) m from the first switch, simulated s) of one deploy to the twin."""
    for suffix in (".robot.toml", ".calibration.toml"):
        shutil.copy(REPO / "calibration" / (robot.name.replace(".robot.toml", "") + suffix), tmp)
    robot = tmp / robot.name
    clock = SharedClock(tmp / "clock.bin", create=True, start_s=1000.0)
    t = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "gaitbot.hil", str(robot), "--faster", "--clock",
                             str(tmp / "clock.bin"), "--trace", str(tmp / "trace.csv")],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        port = proc.stdout.readline().strip()
        proc.stdout.readline()
        ls = Lockstep(clock)
        p = prepare(gait, robot, duration_s=DURATION_S)
        r = deploy(p, port, telemetry_path=tmp / "tel.csv", latency_ms=60.0, say=lambda s: None,
                   clock=ls.now, sleep=ls.sleep, open_bus=ls.open_bus)
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    wall = time.perf_counter() - t
    sim = clock.now() - 1000.0
    clock.close()
    trace = read_trace(tmp / "trace.csv")
    return wall, displacement_between(trace, r.t0_s, r.t0_s + DURATION_S), sim


def main() -> None:
    print(f"{DURATION_S:g} s of walking, median of {REPEATS}; the machine is shared, times are noisy")
    print(f"{'robot':<16} {'twin_s':>7} {'bus_s':>7} {'ratio':>6} {'sim/wall':>8}  "
          f"{'twin_m':>7} {'bus_m':>7} {'gap_m':>6} {'allowed':>7}")
    for name in ("thesis-1-xl430", "thesis-2-xl430", "thesis-3-xl430"):
        model = name.rsplit("-", 1)[0]
        gait = REPO / "tests" / "hil" / "data" / f"{model}.gait.json"
        g = Gait.load(gait)
        twin_t, bus_t, sims = [], [], []
        for _ in range(REPEATS):
            t = time.perf_counter()
            ev = evaluate(model, [g], duration_s=DURATION_S, nthread=1)
            twin_t.append(time.perf_counter() - t)
            with tempfile.TemporaryDirectory() as d:
                wall, disp, sim = bus_run(Path(name + ".robot.toml"), gait, Path(d))
            bus_t.append(wall)
            sims.append(sim / wall)
        a = agreement(disp, ev.final_pos_m[0, :2])
        tw, bu = statistics.median(twin_t), statistics.median(bus_t)
        print(f"{name:<16} {tw:7.3f} {bu:7.3f} {bu / tw:6.1f} {statistics.median(sims):8.2f}  "
              f"{np.hypot(*a.twin_m):7.3f} {np.hypot(*a.bus_m):7.3f} {a.gap_m:6.3f} {a.tolerance_m:7.3f}")


if __name__ == "__main__":
    main()
