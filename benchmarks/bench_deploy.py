"""Pose-switch timing of the player against the emulator on a pty, and the fastest tempo it sustains.

Run: ``.venv/bin/python benchmarks/bench_deploy.py [--repeats 3] [--switches 400]``

Setup: ``gaitbot emulate --servo xl430-w250:1-8`` in its own process (a pty, as a USB
adapter would be), the player in this one on the example robot ``thesis-1-xl430`` at 1 Mbps,
telemetry on (positions + load every 20 ms between switches, hardware-error check after every
switch). Each figure is the median over ``--repeats`` runs.

1. Timing error of every pose switch (sync-write time minus its scheduled time): p50, p99,
   max over ``--switches`` switches at tempo 8 (a switch every 41.7 ms), for the absolute
   schedule, next to a baseline loop in the same process that paces itself with summed
   sleeps (``sleep(period)`` after each switch), whose error grows with every switch.
2. The fastest tempo the loop sustains with telemetry on: the highest tempo (doubling, then
   bisecting) at which p99 switch error stays under 2 ms and every pose still gets at least
   one telemetry row; next to the wire's own limit at 1 Mbps (bytes × 10 bits / baud of
   one switch's sync write plus one error check and one telemetry read, no return delay),
   and the same with the XL430's default 500 µs return delay per reply.

The machine is shared (2 cores); numbers are noisy. Quote medians.
"""

from __future__ import annotations

import argparse
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gaitbot.deploy import plan, play  # noqa: E402
from gaitbot.deploy.realtime import enter_realtime, leave_realtime  # noqa: E402
from gaitbot.deploy.telemetry import TelemetryWriter  # noqa: E402
from gaitbot.gait import Gait  # noqa: E402
from gaitbot.robot import load_robot_and_calibration  # noqa: E402
from gaitbot.servo.bus import ServoError, open_bus  # noqa: E402
from gaitbot.servo.catalog import Reg  # noqa: E402

N = 8
BAUD = 1_000_000


def wire_s_per_switch(return_delay_s: float = 0.0) -> float:
    """Seconds on a 1 Mbps wire for one switch with telemetry: Protocol 2.0 packet sizes.

    sync write of 8 × 4 B goals: 14 + 8 × 5 = 54 B; sync read instruction 14 + 8 = 22 B,
    each status 11 + data B: positions (4 B) 22 + 8 × 15, load (2 B) 22 + 8 × 13, hardware
    error (1 B) 22 + 8 × 12. Each of the three sync reads waits ``return_delay_s`` per reply.
    """
    write = 14 + N * 5
    reads = [22 + N * (11 + size) for size in (4, 2, 1)]
    return (write + sum(reads)) * 10 / BAUD + 3 * N * return_delay_s


def start_emulator(*, realtime: bool):
    """``gaitbot emulate`` in its own process; under ``chrt -f 10`` when ``realtime`` (the servos
    are hardware on a real robot: they never wait for a CPU)."""
    cmd = [sys.executable, "-m", "gaitbot", "emulate", "--servo", "xl430-w250:1-8"]
    if realtime and shutil.which("chrt"):
        cmd = ["chrt", "-f", "10"] + cmd
    proc = subprocess.Popen(cmd,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=ROOT)
    path = proc.stdout.readline().strip()
    if not path.startswith("/dev/"):
        proc.kill()
        raise SystemExit("gaitbot emulate did not print a pty path")
    return proc, path


def example_gait(joints) -> Gait:
    grid = np.array([110, 130, 150, 170, 190, 210, 230, 250], dtype=float)
    angles = np.array([[grid[(p + 3 * j) % 8] for j in range(len(joints))] for p in range(8)])
    return Gait(model="thesis-1", joints=tuple(joints), angles_deg=angles)


REALTIME = True


def run_player(cal, path, *, tempo: float, switches: int, telemetry: bool = True, realtime: bool | None = None) -> dict:
    gait = example_gait(cal.robot.joint_names)
    p = plan(gait, cal, tempo=tempo, duration_s=switches * gait.pose_s / tempo - 1e-6)
    with open_bus(path, protocol=cal.robot.protocol, baud=cal.robot.baud, servos=cal.robot.servos) as bus:
        with tempfile.TemporaryDirectory() as tmp:
            tw = TelemetryWriter(Path(tmp) / "t.csv", cal.robot.joint_names) if telemetry else None
            try:
                res = play(p, bus, telemetry=tw, ramp_speed_deg_s=2000.0, ramp_min_s=0.1,
                           realtime=REALTIME if realtime is None else realtime)
            finally:
                if tw is not None:
                    tw.close()
    assert res.ok and res.torque_off, (res.reason, res.message, res.notes)
    if any("real-time" in n for n in res.notes):
        print("note:", [n for n in res.notes if "real-time" in n][0])
    e = res.switch_errors_s * 1000
    return {"p50": float(np.percentile(e, 50)), "p99": float(np.percentile(e, 99)), "max": float(e.max()),
            "rows_per_switch": res.telemetry_rows / max(1, res.switches), "switches": res.switches,
            "missed_reads": res.missed_reads}


def run_summed_sleeps(cal, path, *, tempo: float, switches: int) -> dict:
    """Baseline: the same sync writes paced by sleep(period) after each, no absolute clock."""
    gait = example_gait(cal.robot.joint_names)
    p = plan(gait, cal, tempo=tempo, cycles=1)
    period = gait.pose_s / tempo
    ids = list(cal.robot.servo_ids)
    rt = enter_realtime() if REALTIME else None
    with open_bus(path, protocol=cal.robot.protocol, baud=cal.robot.baud, servos=cal.robot.servos) as bus:
        bus.set_torque(ids, True)
        t0 = time.monotonic()
        errs = []
        for i in range(switches):
            errs.append(time.monotonic() - (t0 + i * period))
            bus.sync_write(Reg.GOAL_POSITION, p.goals(i % 8))
            try:
                bus.sync_read(Reg.HARDWARE_ERROR, ids)
            except ServoError:  # a lost reply: the player skips one too (see missed_reads)
                pass
            time.sleep(period)
        bus.set_torque(ids, False)
    leave_realtime(rt)
    e = np.array(errs) * 1000
    return {"p50": float(np.percentile(e, 50)), "p99": float(np.percentile(e, 99)), "max": float(e.max())}


def sustains(r: dict) -> bool:
    return r["p99"] < 2.0 and r["rows_per_switch"] >= 1.0


def fastest_tempo(cal, path, *, switches: int) -> tuple[float, dict]:
    best, best_r = None, None
    tempo = 8.0
    while tempo <= 1024:
        r = run_player(cal, path, tempo=tempo, switches=switches)
        if not sustains(r):
            break
        best, best_r = tempo, r
        tempo *= 2
    if best is None:
        return 0.0, {}
    lo, hi = best, tempo
    for _ in range(4):
        mid = (lo + hi) / 2
        r = run_player(cal, path, tempo=mid, switches=switches)
        if sustains(r):
            lo, best_r = mid, r
        else:
            hi = mid
    return lo, best_r


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--switches", type=int, default=400)
    ap.add_argument("--no-realtime", action="store_true",
                    help="ordinary scheduling for the player and the emulator (default: SCHED_FIFO where allowed)")
    args = ap.parse_args()
    global REALTIME
    REALTIME = not args.no_realtime
    cal = load_robot_and_calibration(ROOT / "calibration" / "thesis-1-xl430.robot.toml")
    proc, path = start_emulator(realtime=REALTIME)
    try:
        runs, plain, base, tempos = [], [], [], []
        for k in range(args.repeats):
            runs.append(run_player(cal, path, tempo=8.0, switches=args.switches))
            if REALTIME:
                plain.append(run_player(cal, path, tempo=8.0, switches=args.switches, realtime=False))
            base.append(run_summed_sleeps(cal, path, tempo=8.0, switches=args.switches))
            tempos.append(fastest_tempo(cal, path, switches=200))
            print(f"repeat {k + 1}: absolute p50/p99/max {runs[-1]['p50']:.3f}/{runs[-1]['p99']:.3f}/"
                  f"{runs[-1]['max']:.3f} ms, summed sleeps max {base[-1]['max']:.1f} ms, "
                  f"fastest tempo {tempos[-1][0]:.1f}", flush=True)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=10)

    def med(rows, key):
        return statistics.median(r[key] for r in rows)

    print()
    print(f"pose-switch timing error, {args.switches} switches at tempo 8 (every {1000 / 3 / 8:.1f} ms), "
          f"telemetry on, {'SCHED_FIFO' if REALTIME else 'ordinary scheduling'}, median of {args.repeats} runs:")
    print(f"  absolute schedule : p50 {med(runs, 'p50'):.3f} ms  p99 {med(runs, 'p99'):.3f} ms  "
          f"max {med(runs, 'max'):.3f} ms  ({med(runs, 'rows_per_switch'):.1f} telemetry rows/switch, "
          f"{sum(r['missed_reads'] for r in runs)} lost replies in all runs)")
    if plain:
        print(f"  same, no SCHED_FIFO: p50 {med(plain, 'p50'):.3f} ms  p99 {med(plain, 'p99'):.3f} ms  "
              f"max {med(plain, 'max'):.3f} ms  (player without real-time scheduling)")
    print(f"  summed sleeps     : p50 {med(base, 'p50'):.3f} ms  p99 {med(base, 'p99'):.3f} ms  "
          f"max {med(base, 'max'):.3f} ms  (baseline, same process)")
    print(f"  max error ratio summed/absolute: {med(base, 'max') / max(med(runs, 'max'), 1e-6):.0f}×")
    t = statistics.median(x[0] for x in tempos)
    period_ms = 1000 / 3 / t if t else float("nan")
    wire = wire_s_per_switch()
    wire_rd = wire_s_per_switch(500e-6)
    print(f"fastest tempo sustained (p99 < 2 ms, ≥ 1 telemetry row per pose): {t:.1f}× "
          f"(a switch every {period_ms:.2f} ms, {1000 / period_ms:.0f} switches/s)")
    print(f"  wire limit at 1 Mbps: {wire * 1000:.2f} ms per switch → tempo {1 / 3 / wire:.0f}× "
          f"({1 / wire:.0f} switches/s); with the XL430 default 500 µs return delay: "
          f"{wire_rd * 1000:.2f} ms → tempo {1 / 3 / wire_rd:.0f}×")
    print(f"  measured / wire limit: {(1 / 3 / wire) and t / (1 / 3 / wire):.2f}")


if __name__ == "__main__":
    main()
