"""`gaitbot scan --port P` with its defaults over one bus of 8 XL430s, timed end to end (issue 25:
≤ 20 s, no servo missed), against a baseline run on the same emulator in the same session.

    .venv/bin/python benchmarks/bench_scan.py [--repeats 3]

The emulator (`gaitbot emulate --servo xl430-w250:1-8 --baud 57600`, the XL430's factory rate)
runs in its own process on a pseudo-terminal; each scan is a fresh `gaitbot scan` process, so
start-up is counted. Baseline: the same scan with `--latency-ms 16` (every reply timeout
allowing for an FTDI adapter at its default latency timer, as every scan did before issue 25,
and as a scan still does on an adapter whose timer cannot be read). Medians of --repeats; the
machine's cores are shared, so compare the ratio.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _gaitbot(*args: str, **kw) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.Popen([sys.executable, "-m", "gaitbot", *args], env=env, text=True, **kw)


def scan_once(port: str, extra: list[str]) -> tuple[float, int]:
    t0 = time.monotonic()
    p = _gaitbot("scan", "--port", port, *extra, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    out, _ = p.communicate()
    wall = time.monotonic() - t0
    found = sum(1 for line in out.splitlines()[1:] if "xl430-w250" in line)
    return wall, found


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-baseline", action="store_true", help="time only the default scan")
    args = ap.parse_args()
    emu = _gaitbot("emulate", "--servo", "xl430-w250:1-8", "--baud", "57600",
                   stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    try:
        port = emu.stdout.readline().strip()
        runs = {"default": [], "baseline --latency-ms 16": []}
        for _ in range(args.repeats):
            runs["default"].append(scan_once(port, []))
            if not args.no_baseline:
                runs["baseline --latency-ms 16"].append(scan_once(port, ["--latency-ms", "16"]))
        for name, rs in runs.items():
            if rs:
                walls = [w for w, _ in rs]
                print(f"{name:28s} median {statistics.median(walls):6.1f} s  runs {', '.join(f'{w:.1f}' for w in walls)}"
                      f"  servos found {min(f for _, f in rs)}..{max(f for _, f in rs)} of 8")
        if runs["baseline --latency-ms 16"]:
            ratio = statistics.median(w for w, _ in runs["baseline --latency-ms 16"]) / \
                statistics.median(w for w, _ in runs["default"])
            print(f"default is {ratio:.1f}x faster than the baseline")
    finally:
        emu.terminate()
        emu.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
