"""Benchmark: the loop closed (issue 27). Does a twin fitted to one deploy predict another gait?

For each hidden world of ``WORLDS`` (several factors at once, each within ±40 % or a few
degrees / tens of ms), on the robot ``ROBOT``:

1. serve the robot's servos with ``python -m gaitbot.hil ROBOT --faster --world W`` (what
   ``gaitbot emulate --robot ROBOT --world W`` serves, on the virtual clock) and deploy gait A
   for 20 s over its pty (``gaitbot.deploy.session.deploy`` with ``gaitbot.hil.Lockstep``),
   with telemetry; the emulator's ``travelled`` is the measured distance;
2. ``gaitbot fit-twin`` that one log with ``--distance`` (timed: the ≤ 5 min goal, on
   ``--workers`` processes);
3. deploy a DIFFERENT gait B the same way on the same hidden world: its ``travelled`` is the
   truth; ``gaitbot simulate B --robot FITTED`` and ``--robot ROBOT`` are the fitted and the
   unfitted twin's predictions; pass: the fitted within 10 % + 5 cm, and closer than the unfitted;
4. ``gaitbot compare`` of gait A's log against ROBOT and against FITTED: the largest and mean
   per-joint RMS, before and after (the goal: at least halved).

Prints one block per world and a summary. The virtual clock makes every distance repeat
exactly; the fit's wall time depends on the machine (shared with other work: say so).

    .venv/bin/python benchmarks/bench_fit.py [--workers 2] [--evaluations 240]
"""

from __future__ import annotations

import argparse
import json
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ROBOT_NAME = "thesis-2-xl430"
GAIT_A = REPO / "tests" / "hil" / "data" / "thesis-2.gait.json"
GAIT_B = REPO / "docs" / "results" / "thesis" / "thesis-2" / "seed1" / "best.json"
DURATION_S = 20.0
WORLDS = (
    "friction=0.7,mass=1.3,torque=0.8,kp=1.2,latency_s=0.02",
    "friction=1.35,mass=0.75,speed=0.7,torque=1.25,backlash_deg=1.0,tilt_deg=2",
)


def deploy_on_emulator(robot: Path, gait: Path, world: str, tmp: Path, telemetry: Path | None) -> float:
    """Deploy ``gait`` for DURATION_S to ``python -m gaitbot.hil ROBOT --faster --world WORLD``;
    the emulator's ``travelled`` (m)."""
    from gaitbot.deploy.session import deploy, prepare
    from gaitbot.hil.clock import Lockstep, SharedClock

    clock_path = tmp / "clock.bin"
    clock = SharedClock(clock_path, create=True, start_s=1000.0)
    proc = subprocess.Popen([sys.executable, "-m", "gaitbot.hil", str(robot), "--faster", "--clock", str(clock_path),
                             "--world", world], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            cwd=REPO)
    try:
        port = proc.stdout.readline().strip()
        proc.stdout.readline()  # clock PATH
        ls = Lockstep(clock)
        r = deploy(prepare(gait, robot, duration_s=DURATION_S), port, telemetry_path=telemetry, latency_ms=60.0,
                   say=lambda s: None, clock=ls.now, sleep=ls.sleep, open_bus=ls.open_bus)
        assert r.ok, r.message
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        clock.close()
    return float(next(line.split()[1] for line in out.splitlines() if line.startswith("travelled ")))


def _children_cpu_s() -> float:
    """CPU seconds (user + system) of every finished child process so far (fit-twin and its workers)."""
    import resource

    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def gaitbot(*args: object) -> str:
    p = subprocess.run([sys.executable, "-m", "gaitbot", *map(str, args)], capture_output=True, text=True, cwd=REPO)
    if p.returncode != 0:
        raise SystemExit(f"gaitbot {' '.join(map(str, args))}: {p.stderr.strip()}")
    return p.stdout


def simulated_m(gait: Path, robot: Path) -> float:
    out = gaitbot("simulate", gait, "--robot", robot, "--duration", DURATION_S, "--json")
    return float(json.loads(out)["distance_m"])


def compare_rms(log: Path, robot: Path) -> tuple[float, float]:
    d = json.loads(gaitbot("compare", log, "--robot", robot, "--json", "--no-plot"))
    rms = [j["rms_deg"] for j in d["joints"].values()]
    return max(rms), sum(rms) / len(rms)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--evaluations", type=int, default=None)
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for suffix in (".robot.toml", ".calibration.toml"):
            shutil.copy(REPO / "calibration" / f"{ROBOT_NAME}{suffix}", tmp)
        robot = tmp / f"{ROBOT_NAME}.robot.toml"
        for k, world in enumerate(WORLDS, start=1):
            log = tmp / f"a{k}.telemetry.csv"
            measured_a = deploy_on_emulator(robot, GAIT_A, world, tmp, log)
            fitted = tmp / f"fitted{k}.robot.toml"
            extra = ["--evaluations", args.evaluations] if args.evaluations else []
            t, cpu = time.perf_counter(), _children_cpu_s()
            fit_out = gaitbot("fit-twin", log, "--robot", robot, "--distance", f"{measured_a:.4f}", "--out", fitted,
                              "--workers", args.workers, *extra)
            fit_s, fit_cpu_s = time.perf_counter() - t, _children_cpu_s() - cpu
            truth_b = deploy_on_emulator(robot, GAIT_B, world, tmp, None)
            fit_b, nom_b = simulated_m(GAIT_B, fitted), simulated_m(GAIT_B, robot)
            before, after = compare_rms(log, robot), compare_rms(log, fitted)
            ok = abs(fit_b - truth_b) <= 0.10 * truth_b + 0.05 and abs(fit_b - truth_b) < abs(nom_b - truth_b)
            rows.append((world, fit_s, truth_b, fit_b, nom_b, before, after, ok))
            print(f"world {k}: {world}")
            print("\n".join("  " + line for line in fit_out.splitlines()))
            print(f"  gait A measured {measured_a:.3f} m; fit-twin {fit_s:.0f} s wall on {args.workers} workers, "
                  f"{fit_cpu_s:.0f} CPU-s (÷ {args.workers} = {fit_cpu_s / args.workers:.0f} s on {args.workers} free cores)")
            print(f"  gait B on the hidden world {truth_b:.3f} m; fitted twin {fit_b:.3f} m "
                  f"({(fit_b - truth_b) / truth_b:+.1%}); unfitted twin {nom_b:.3f} m "
                  f"({(nom_b - truth_b) / truth_b:+.1%}); {'PASS' if ok else 'FAIL'} (10 % + 5 cm, closer)")
            print(f"  compare, gait A's log: max joint rms {before[0]:.2f}° -> {after[0]:.2f}°, "
                  f"mean {before[1]:.2f}° -> {after[1]:.2f}° (x{after[1] / before[1]:.2f})", flush=True)
    print("summary: " + "; ".join(f"world {k}: B {r[3]:.3f} vs {r[2]:.3f} m ({'pass' if r[7] else 'FAIL'}), "
                                  f"fit {r[1]:.0f} s, rms x{r[6][1] / r[5][1]:.2f}" for k, r in enumerate(rows, 1)))
    return 0 if all(r[7] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
