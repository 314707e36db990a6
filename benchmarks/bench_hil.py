"""Benchmark: the twin on the bus against the twin alone.

For each built-in thesis robot (XL430 example files) and its fixture gait (tests/hil/data),
play ``DURATION_S`` of walking

* baseline: ``gaitbot.twin.evaluate`` (one gait, one thread): the twin alone;
* ``gaitbot deploy`` over a pty to ``python -m gaitbot.hil ROBOT --faster`` (lockstep
  virtual clock, telemetry at 50 Hz): the whole bus path, ramp and safe stop included;

and print wall times (median of ``REPEATS``), the ratio bus / twin, the simulated seconds per
wall second of the bus path, the distances (twin's fitness, on the bus from the first pose
switch), and the two checks of ``gaitbot.hil.agreement``: the bridge gap (bus vs the twin's
prediction of the deploy) and, once more with fr_hip mirrored but left uncalibrated, the
bridge gap that must fail. The machine is shared: the times are noisy, the distances are not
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
from gaitbot.hil.agreement import bridge_agreement, fitness_agreement, predict_deploy
from gaitbot.hil.clock import Lockstep, SharedClock
from gaitbot.hil.twin_servos import displacement_between, read_trace
from gaitbot.twin import evaluate

REPO = Path(__file__).resolve().parents[1]
DURATION_S = 6.0
REPEATS = 3


def bus_run(robot: Path, gait: Path, tmp: Path, *, mirror: str | None = None) -> tuple[float, np.ndarray, float]:
    """(wall s, displacement (2,) m from the first switch, simulated s) of one deploy to the twin;
    ``mirror``: deploy with that joint's direction flipped in the host's calibration."""
    for suffix in (".robot.toml", ".calibration.toml"):
        shutil.copy(REPO / "calibration" / (robot.name.replace(".robot.toml", "") + suffix), tmp)
    robot = tmp / robot.name
    host_cal = None
    if mirror:
        import dataclasses

        from gaitbot.robot import Calibration, load_robot_and_calibration

        cal = load_robot_and_calibration(robot)
        joints = list(cal.joints)
        k = cal.robot.joint_names.index(mirror)
        joints[k] = dataclasses.replace(joints[k], direction=-joints[k].direction)
        host_cal = Calibration(cal.robot, tuple(joints)).save(tmp / "wrong.calibration.toml")
    clock = SharedClock(tmp / "clock.bin", create=True, start_s=1000.0)
    t = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "gaitbot.hil", str(robot), "--faster", "--clock",
                             str(tmp / "clock.bin"), "--trace", str(tmp / "trace.csv")],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        port = proc.stdout.readline().strip()
        proc.stdout.readline()
        ls = Lockstep(clock)
        p = prepare(gait, robot, calibration_path=host_cal, duration_s=DURATION_S)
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
    print(f"{'robot':<16} {'twin_s':>7} {'bus_s':>7} {'ratio':>6} {'sim/wall':>8}  {'fitness_m':>9} {'bus_m':>6} "
          f"{'fit_gap':>7} {'bridge':>7} {'mirrored':>8}")
    from gaitbot.robot import load_robot_and_calibration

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
        with tempfile.TemporaryDirectory() as d:
            _, wrong, _ = bus_run(Path(name + ".robot.toml"), gait, Path(d), mirror="fr_hip")
        cal = load_robot_and_calibration(REPO / "calibration" / f"{name}.robot.toml")
        pred = predict_deploy(cal, g, duration_s=DURATION_S)
        f = fitness_agreement(disp, ev.final_pos_m[0, :2])
        b = bridge_agreement(disp, pred)
        m = bridge_agreement(wrong, pred)
        tw, bu = statistics.median(twin_t), statistics.median(bus_t)
        print(f"{name:<16} {tw:7.3f} {bu:7.3f} {bu / tw:6.1f} {statistics.median(sims):8.2f}  "
              f"{ev.fitness[0]:9.3f} {np.hypot(*disp):6.3f} {f.gap_m / np.hypot(*f.twin_m):6.0%} "
              f"{b.gap_m:7.4f} {m.gap_m:8.3f}")


if __name__ == "__main__":
    main()
