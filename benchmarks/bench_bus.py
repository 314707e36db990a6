"""Sync writes and sync reads per second for 8 servos through the bus API, over a pty to an
emulator in another process, against the wire's own limit at 1 Mbps (bytes × 10 bits / baud).

    nice -n 10 .venv/bin/python benchmarks/bench_bus.py [--repeats 5] [--seconds 1.0]

Baselines run in the same process: the wire limit (computed from the bytes each transaction
puts on the wire, both ways) and the unmodified SDK doing the same transactions over the
same pty without the bus. Each figure is the median of ``--repeats`` runs of ``--seconds``.
The machine's cores are shared: the numbers are noisy; compare ratios, not absolutes.
"""

from __future__ import annotations

import argparse
import json
import select
import signal
import statistics
import subprocess
import sys
import time

import dynamixel_sdk as dxl
import scservo_sdk as scs

from gaitbot.servo.bus import open_bus
from gaitbot.servo.catalog import SERVOS, Protocol, Reg

IDS = list(range(1, 9))
BAUD = 1_000_000


def wire_bytes(protocol: Protocol, size: int, n: int) -> tuple[int, int]:
    """(sync write bytes, sync read bytes out + in) for ``n`` servos of ``size``-byte data."""
    if protocol is Protocol.DXL2:
        write = 14 + n * (1 + size)
        read = (14 + n) + n * (11 + size)
    else:  # Protocol-1.0 framing (Feetech)
        write = 8 + n * (1 + size)
        read = (8 + n) + n * (6 + size)
    return write, read


def start_emulator(model: str) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([sys.executable, "-m", "gaitbot", "emulate", "--servo",
                             f"{model}:1-8", "--baud", str(BAUD)],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    ready, _, _ = select.select([proc.stdout], [], [], 30.0)
    if not ready:
        proc.kill()
        raise SystemExit("gaitbot emulate printed no pty path within 30 s")
    return proc, proc.stdout.readline().strip()


def rate(fn, seconds: float) -> tuple[float, list[float]]:
    """Calls per second of ``fn`` over ``seconds``, and each call's duration (s)."""
    times = []
    end = time.perf_counter() + seconds
    while True:
        t0 = time.perf_counter()
        fn()
        t1 = time.perf_counter()
        times.append(t1 - t0)
        if t1 >= end:
            break
    return len(times) / sum(times), times


def catch_up(bus) -> None:
    """After a burst of sync writes: let the emulator work through what the OS queued (the
    writes returned long before; timing is the caller's job)."""
    bus.drain()
    for _ in range(200):
        try:
            bus.ping(1)
            return
        except Exception:
            continue
    raise RuntimeError("the emulator never caught up")


def sdk_ops(path: str, model: str):
    """The same sync write / sync read with the bare SDK (no bus), on its own port."""
    m = SERVOS[model]
    sdk = scs if m.protocol is Protocol.FEETECH else dxl
    ph = scs.PacketHandler(0) if sdk is scs else dxl.PacketHandler(2.0)
    port = sdk.PortHandler(path)
    port.setBaudRate(BAUD)
    goal, present = m.register(Reg.GOAL_POSITION), m.register(Reg.PRESENT_POSITION)

    def write():
        g = sdk.GroupSyncWrite(port, ph, goal.address, goal.size)
        for i in IDS:
            g.addParam(i, list((2048).to_bytes(goal.size, "little")))
        g.txPacket()

    def read():
        g = sdk.GroupSyncRead(port, ph, present.address, present.size)
        for i in IDS:
            g.addParam(i)
        if g.txRxPacket() != sdk.COMM_SUCCESS:
            raise RuntimeError("bare SDK sync read failed")

    return port, write, read


def bench_model(model: str, repeats: int, seconds: float) -> dict:
    m = SERVOS[model]
    proc, path = start_emulator(model)
    try:
        goal = m.register(Reg.GOAL_POSITION)
        w_bytes, r_bytes = wire_bytes(m.protocol, goal.size, len(IDS))
        wire_w, wire_r = BAUD / (w_bytes * 10), BAUD / (r_bytes * 10)
        results = {"model": model, "wire_write_per_s": wire_w, "wire_read_per_s": wire_r,
                   "write_bytes": w_bytes, "read_bytes": r_bytes}
        bus = open_bus(path, protocol=m.protocol, baud=BAUD, servos={i: model for i in IDS})
        port, sdk_write, sdk_read = sdk_ops(path, model)
        bus.set_torque(IDS, True)
        goals = {i: 2048 for i in IDS}
        runs = {"bus_write": [], "bus_read": [], "sdk_write": [], "sdk_read": []}
        read_times: list[float] = []
        for _ in range(repeats):
            runs["bus_write"].append(rate(lambda: bus.sync_write(Reg.GOAL_POSITION, goals),
                                          seconds)[0])
            catch_up(bus)
            r, t = rate(lambda: bus.sync_read(Reg.PRESENT_POSITION, IDS), seconds)
            runs["bus_read"].append(r)
            read_times += t
            runs["sdk_write"].append(rate(sdk_write, seconds)[0])
            catch_up(bus)
            runs["sdk_read"].append(rate(sdk_read, seconds)[0])
        for k, v in runs.items():
            results[k + "_per_s"] = statistics.median(v)
        read_times.sort()
        results["bus_read_p50_ms"] = 1000 * read_times[len(read_times) // 2]
        results["bus_read_p99_ms"] = 1000 * read_times[int(len(read_times) * 0.99)]
        # A missing servo: wall and CPU time of one failed ping, bus vs bare SDK.
        cpu0, t0 = time.process_time(), time.perf_counter()
        for _ in range(5):
            try:
                bus.ping(42)
            except Exception:
                pass
        results["bus_missing_ms"] = (time.perf_counter() - t0) / 5 * 1000
        results["bus_missing_cpu_ms"] = (time.process_time() - cpu0) / 5 * 1000
        ph = scs.PacketHandler(0) if m.protocol is Protocol.FEETECH else dxl.PacketHandler(2.0)
        cpu0, t0 = time.process_time(), time.perf_counter()
        for _ in range(5):
            ph.ping(port, 42)
        results["sdk_missing_ms"] = (time.perf_counter() - t0) / 5 * 1000
        results["sdk_missing_cpu_ms"] = (time.process_time() - cpu0) / 5 * 1000
        bus.set_torque(IDS, False)
        bus.close()
        port.closePort()
        return results
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=10)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--json", help="also write the figures to this JSON file")
    args = ap.parse_args()
    rows = [bench_model(model, args.repeats, args.seconds) for model in ("xl430-w250", "sts3215")]
    print(f"8 servos, {BAUD} bit/s, pty to `gaitbot emulate` in another process; "
          f"median of {args.repeats} × {args.seconds} s")
    for r in rows:
        print(f"\n{r['model']}: sync write {r['write_bytes']} B, sync read {r['read_bytes']} B "
              "(out + in)")
        print(f"  sync write/s  bus {r['bus_write_per_s']:8.0f}   bare SDK {r['sdk_write_per_s']:8.0f}"
              f"   wire limit {r['wire_write_per_s']:6.0f}   bus/wire {r['bus_write_per_s'] / r['wire_write_per_s']:5.1f}"
              f"   bus/SDK {r['bus_write_per_s'] / r['sdk_write_per_s']:4.2f}")
        print(f"  sync read/s   bus {r['bus_read_per_s']:8.0f}   bare SDK {r['sdk_read_per_s']:8.0f}"
              f"   wire limit {r['wire_read_per_s']:6.0f}   bus/wire {r['bus_read_per_s'] / r['wire_read_per_s']:5.1f}"
              f"   bus/SDK {r['bus_read_per_s'] / r['sdk_read_per_s']:4.2f}")
        print(f"  sync read latency p50 {r['bus_read_p50_ms']:.3f} ms  p99 {r['bus_read_p99_ms']:.3f} ms")
        print(f"  missing servo: bus {r['bus_missing_ms']:.1f} ms wall / {r['bus_missing_cpu_ms']:.1f} ms CPU;"
              f" bare SDK {r['sdk_missing_ms']:.1f} ms wall / {r['sdk_missing_cpu_ms']:.1f} ms CPU")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
