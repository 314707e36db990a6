"""How fast deploy's protections turn torque off after a fault, on the wall clock (issue 26).

A real play (``gaitbot.deploy.play``) on 8 emulated XL430s served on a pty (the SDK's own
timeouts, a 60 ms latency allowance as the pty tests use), real time, optionally with busy-loop processes
competing for the cores. At ``FAULT_AT_S`` into the schedule one servo gets a fault:

* ``overload``: its hardware-error register says overload (the servo's own shutdown);
* ``silent``: it stops answering;
* ``blocked``: its horn freezes at full load between goals that pass within 10° of it.

Printed per case (median of ``--repeats``): detection after the fault, the faulted servo's
torque-off after detection, every answering servo's torque off after the fault (the emulator's
side: the last torque-enable = 0 it accepted). Goals: ≤ 0.5 s and ≤ 3 s.

    .venv/bin/python benchmarks/bench_protections.py --repeats 3 --busy 2
"""

from __future__ import annotations

import argparse
import multiprocessing
import statistics
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
ROBOT = ROOT / "calibration" / "thesis-1-xl430.robot.toml"
FAULT_AT_S = 3.0
#: The adapter latency the reply timeouts allow for: a loaded machine answers a pty late (as tests/hil).
LATENCY_MS = 60.0


def _busy(stop) -> None:
    while not stop.is_set():
        pass


def _gait(cal):
    from gaitbot.gait import Gait

    grid = np.array([110, 130, 150, 170, 190, 210, 230, 250], dtype=float)
    a = np.array([[grid[(p + 3 * j) % 8] for j in range(8)] for p in range(8)])
    a[:, 2] = [170.0 if p % 2 else 190.0 for p in range(8)]  # servo 3's goals pass near 180°
    return Gait(model=cal.robot.model, joints=cal.robot.joint_names, angles_deg=a)


def one(case: str) -> dict:
    from gaitbot.deploy import plan, play
    from gaitbot.robot import load_robot_and_calibration
    from gaitbot.servo.bus import open_bus
    from gaitbot.servo.emulator import EmulatedServo, Emulator

    cal = load_robot_and_calibration(ROBOT)
    servos = [EmulatedServo(servo_id=j.servo_id, model=j.servo) for j in cal.robot.joints]
    emu = Emulator(cal.robot.protocol, servos, baud=cal.robot.baud)
    path = emu.start_pty()
    off: dict[int, float] = {}
    for s in servos:
        s.listeners.append(lambda sv, reg, v: off.__setitem__(sv.servo_id, time.monotonic())
                           if reg == "torque_enable" and v == 0 else None)
    bus = open_bus(path, protocol=cal.robot.protocol, baud=cal.robot.baud, servos=cal.robot.servos,
                   latency_ms=LATENCY_MS)
    target = emu.servos[3]
    fired: list[float] = []

    def fault() -> None:
        if case == "overload":
            target.inject_error("overload")
        elif case == "silent":
            target.set_absent()
        else:
            target.block()
            full = round(100.0 / target.model.register("present_load").scale)
            target._strain = lambda: target.set_present(position_tick=2049, load=full, velocity=0, moving=False)
        fired.append(time.monotonic())

    def at_start(line: str) -> None:
        if line.startswith("ramping"):
            threading.Timer(FAULT_AT_S + 2.5, fault).start()  # the ramp takes ~2.5 s here

    try:
        res = play(plan(_gait(cal), cal, cycles=6), bus, say=at_start)
    finally:
        bus.close()
        emu.stop()
    t = fired[0]
    answering = [sid for sid in off if not (case == "silent" and sid == 3)]
    return {"reason": res.reason, "detect_s": res.fault_s - t,
            "faulted_off_s": (res.faulted_off_s - res.fault_s) if res.faulted_off_s else float("nan"),
            "all_off_s": max(off[sid] for sid in answering if off[sid] > t) - t}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--busy", type=int, default=2, help="busy-loop processes competing for the cores")
    args = ap.parse_args()
    stop = multiprocessing.Event()
    hogs = [multiprocessing.Process(target=_busy, args=(stop,), daemon=True) for _ in range(args.busy)]
    for h in hogs:
        h.start()
    try:
        for case in ("overload", "silent", "blocked"):
            rows = [one(case) for _ in range(args.repeats)]
            med = {k: statistics.median(r[k] for r in rows) for k in ("detect_s", "faulted_off_s", "all_off_s")}
            worst = max(r["all_off_s"] for r in rows)
            print(f"{case:<9} reasons {sorted({r['reason'] for r in rows})}: detection {med['detect_s']:.2f} s, "
                  f"faulted servo off {med['faulted_off_s']:.3f} s after it, every answering servo off "
                  f"{med['all_off_s']:.2f} s after the fault (worst {worst:.2f} s; median of {args.repeats}, "
                  f"{args.busy} busy processes)")
    finally:
        stop.set()


if __name__ == "__main__":
    main()
